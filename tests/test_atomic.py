"""Atomic outputs: a failure or Ctrl-C leaves the old output (or nothing), never a part.

In-process for atomic_path / atomic_dir, and through the command line: a `frog disparity`
whose image writes block (tests/interrupted_frog.py) gets SIGINT in the middle of an
output and must exit 130 with the old output untouched and no temporary files left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from frogcli.io.atomic import atomic_dir, atomic_path

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "data" / "samples" / "calib-opencv"
HELPER = Path(__file__).with_name("interrupted_frog.py")


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".")
                  and ".tmp" in p.name)


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_atomic_path_keeps_the_old_file(tmp_path: Path, error: BaseException) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(type(error)), atomic_path(target, force=True) as tmp:
        tmp.write_text("new, half writ")
        raise error
    assert target.read_text() == "old"
    assert _temporaries(tmp_path) == []


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_atomic_dir_keeps_the_old_folder(tmp_path: Path, error: BaseException) -> None:
    target = tmp_path / "out"
    target.mkdir()
    (target / "a.txt").write_text("old")
    with pytest.raises(type(error)), atomic_dir(target, force=True) as tmp:
        (tmp / "b.txt").write_text("new")
        raise error
    assert sorted(p.name for p in target.iterdir()) == ["a.txt"]
    assert (target / "a.txt").read_text() == "old"
    assert _temporaries(tmp_path) == []


def _interrupted(cases: list[tuple[list[object], Path, str]]) -> list[tuple[int, str]]:
    """Run the helper once per ``(args, folder, pattern)`` case, all at once (each spends
    ~3 s importing); SIGINT each when a temporary ``pattern`` appears in its ``folder``
    (bounded waits). Returns ``(exit code, stderr)`` per case."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, str(HELPER), *map(str, args)], cwd=folder,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for args, folder, _ in cases]
    results = []
    try:
        deadline = time.monotonic() + 90
        for proc, (_, folder, pattern) in zip(procs, cases, strict=True):
            while not any(folder.glob(pattern)):
                assert proc.poll() is None, f"frog ended before writing: {proc.communicate()}"
                assert time.monotonic() < deadline, f"no {pattern} appeared in {folder}"
                time.sleep(0.05)
            time.sleep(0.2)   # let the blocked writer finish its file
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            results.append((proc.wait(timeout=30), proc.communicate()[1]))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    return results


def test_ctrl_c_keeps_old_outputs_and_removes_partial_ones(tmp_path: Path) -> None:
    """SIGINT to `frog disparity --force` while it writes (1) out.png over an existing pair
    of files, (2) out.png with no earlier output, (3) a folder over an existing one: exit
    130 each time; (1) keeps the old out.png, (2) leaves nothing, not even its finished PFM,
    (3) keeps the old folder as it was; no temporary file or folder is left."""
    pair = ["disparity", "--rectified", "--max-disparity", 32, "--force",
            SAMPLES / "left01.jpg", SAMPLES / "right01.jpg", "-o", "out.pfm"]
    old_pair, fresh, folder = (tmp_path / name for name in ("old-pair", "fresh", "folder"))
    for path in (old_pair, fresh, folder / "disp"):
        path.mkdir(parents=True)
    (old_pair / "out.pfm").write_bytes(b"old pfm")
    (old_pair / "out.png").write_bytes(b"old png")
    (folder / "disp" / "left01.pfm").write_bytes(b"old pfm")
    (folder / "disp" / "notes.txt").write_text("old")
    results = _interrupted([
        (pair, old_pair, ".out.png.*.tmp*"),
        (pair, fresh, ".out.png.*.tmp*"),
        ([*pair[:5], "--stereo-dir", SAMPLES, "-o", "disp"], folder, ".disp.*.tmp/*.png")])
    for code, stderr in results:
        assert code == 130, stderr
        assert "interrupted" in stderr
    assert (old_pair / "out.png").read_bytes() == b"old png"
    assert sorted(p.name for p in fresh.iterdir()) == []
    assert sorted(p.name for p in (folder / "disp").iterdir()) == ["left01.pfm", "notes.txt"]
    assert (folder / "disp" / "left01.pfm").read_bytes() == b"old pfm"
    for path in (old_pair, folder):
        assert _temporaries(path) == []

"""`frog synth headpose`, `frog train-headpose`, `frog headpose` and `frog eval` on a Biwi
folder: outputs, JSON keys, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from frogcli.commands import headpose as headpose_cmd
from frogcli.commands import train_headpose as train_cmd
from frogcli.io.biwi import KINECT, read_depth_bin, read_pose_txt, write_intrinsics
from tests.cli_helpers import assert_one_line_error, run

# frog headpose / train-headpose are registered in frogcli/cli.py by its owner; until then
# the tests mount them on an app of their own, exactly as cli.py will.
_app = typer.Typer()
headpose_cmd.register(_app)
train_cmd.register(_app)
_runner = CliRunner()

FAST = ["--set", "forest.n_trees=2", "--set", "forest.max_depth=8", "--set",
        "forest.n_tests=40", "--set", "forest.n_thresholds=3", "--set", "patches.n_head=25",
        "--set", "patches.n_other=25", "--set", "synth.yaw_deg=40", "--set",
        "synth.pitch_deg=25", "--set", "synth.roll_deg=15"]


def frog(*args: object):
    return _runner.invoke(_app, [str(a) for a in args])


@pytest.fixture(scope="module")
def renders(tmp_path_factory: pytest.TempPathFactory, shared_data: Path) -> Path:
    out = tmp_path_factory.mktemp("hp") / "renders"
    result = run("synth", "headpose", "-o", out, "--frames", 4, "--seed", 3)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def forest(tmp_path_factory: pytest.TempPathFactory, shared_data: Path) -> Path:
    out = tmp_path_factory.mktemp("forest") / "forest.h5"
    result = frog("train-headpose", "--synthetic", 12, "--seed", 1, "-o", out, "--json",
                  *FAST)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["provenance"]["synthetic_frames"] == 12
    assert summary["provenance"]["patches"] > 400
    return out


@pytest.mark.shared_data
def test_synth_headpose_writes_biwi(renders: Path) -> None:
    names = sorted(p.name for p in renders.iterdir())
    assert names[:3] == ["depth.cal", "frame_00001_depth.bin", "frame_00001_pose.txt"]
    assert len([n for n in names if n.endswith("_depth.bin")]) == 4
    depth = read_depth_bin(renders / "frame_00002_depth.bin")
    assert depth.shape == (480, 640) and (depth > 0).mean() > 0.5
    pose = read_pose_txt(renders / "frame_00002_pose.txt")
    assert 700 <= pose.center_mm[2] <= 1600
    provenance = json.loads((renders / "provenance.json").read_text())
    assert provenance["seed"] == 3 and provenance["frames"] == 4
    again = run("synth", "headpose", "-o", renders, "--frames", 4, "--seed", 3)
    assert_one_line_error(again, "already exists", "--force")


@pytest.mark.shared_data
def test_train_then_run_then_eval(forest: Path, renders: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = frog("headpose", "--model", forest, "--biwi-dir", renders, "-o", out,
                  "--annotate", "--stride", "6,10")
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in (out / "headpose.jsonl").read_text().splitlines()]
    assert len(lines) == 8 and {rec["stride"] for rec in lines} == {6, 10}
    first = lines[0]
    assert first["frame"] == "frame_00001" and "truth" in first
    for head in first["heads"]:
        assert set(head) == {"center_mm", "pitch_deg", "yaw_deg", "roll_deg", "votes"}
    assert len(list((out / "annotated").glob("*.png"))) == 8
    assert (out / "stride_sweep.png").stat().st_size > 1000
    assert "stride 6" in result.stdout and "stride 10" in result.stdout
    # frog eval: the kind is recognised from the folder
    result = run("eval", "--dataset", renders, "--model", forest, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    for key in ("n_frames", "detection_rate", "yaw_mae", "pitch_mae", "roll_mae",
                "center_mae_mm", "ms_per_frame"):
        assert key in summary
    assert summary["n_frames"] == 4 and 0 <= summary["detection_rate"] <= 1


@pytest.mark.shared_data
def test_headpose_png_frames_to_stdout(forest: Path, renders: Path, tmp_path: Path) -> None:
    """Depth PNGs with an intrinsics YAML; JSON lines on stdout; bad inputs in one line."""
    depth = read_depth_bin(renders / "frame_00001_depth.bin")
    cv2.imwrite(str(tmp_path / "a.png"), depth)
    write_intrinsics(tmp_path / "k.yaml", KINECT)
    result = frog("headpose", "--model", forest, tmp_path / "a.png", "--intrinsics",
                  tmp_path / "k.yaml", "-q")
    assert result.exit_code == 0, result.output
    record = json.loads(result.stdout.splitlines()[0])
    assert record["frame"] == "a" and "truth" not in record
    cv2.imwrite(str(tmp_path / "grey.png"), (depth // 8).astype(np.uint8))
    bad = frog("headpose", "--model", forest, tmp_path / "grey.png", "--intrinsics",
               tmp_path / "k.yaml")
    assert_one_line_error(bad, "grey.png is a 1-channel uint8 image")
    (tmp_path / "frame_00001_depth.bin").write_bytes(
        (renders / "frame_00001_depth.bin").read_bytes()[:5000])
    bad = frog("headpose", "--model", forest, tmp_path / "frame_00001_depth.bin",
               "--intrinsics", tmp_path / "k.yaml")
    assert_one_line_error(bad, "frame_00001_depth.bin is truncated at byte 5000")


@pytest.mark.shared_data
def test_headpose_compares_fanelli_on_the_same_frames(shared_data: Path, forest: Path,
                                                      tmp_path: Path) -> None:
    root = shared_data / "headpose"
    result = frog("headpose", "--model", forest, "--fanelli-trees", root / "fanelli-forest",
                  "--biwi-dir", root / "fanelli-frames", "--json")
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)
    assert [r["model"] for r in rows] == [str(forest), "fanelli"]
    fanelli = rows[1]
    assert fanelli["detection_rate"] == 1.0
    assert fanelli["yaw_mae"] == pytest.approx(19.15 - 16.60, abs=0.02)
    # frog eval passes the stride sweep and Fanelli's trees to the head-pose kind
    result = run("eval", "--dataset", root / "fanelli-frames", "--model", forest,
                 "--fanelli-trees", root / "fanelli-forest", "--stride", "8,10", "--json")
    assert result.exit_code == 0, result.output
    sweep = json.loads(result.stdout)["sweep"]
    assert [(r["model"], r["stride"]) for r in sweep] == [
        (str(forest), 8), ("fanelli", 8), (str(forest), 10), ("fanelli", 10)]
    assert sweep[1]["yaw_mae"] == pytest.approx(19.15 - 16.60, abs=0.02)
    assert_one_line_error(run("eval", "--dataset", root / "fanelli-frames", "--stride", "x"),
                          "--stride 'x'")


def test_headpose_errors(tmp_path: Path) -> None:
    assert_one_line_error(frog("headpose", "--model", tmp_path / "none.h5", "--biwi-dir",
                               tmp_path), "holds no frame_NNNNN_depth.bin")
    (tmp_path / "seq").mkdir()
    (tmp_path / "seq" / "frame_00001_depth.bin").write_bytes(b"\x04\0\0\0\x02\0\0\0\x01")
    assert_one_line_error(frog("headpose", "--model", tmp_path / "none.h5", "--biwi-dir",
                               tmp_path / "seq"), "seq has no depth.cal", "--intrinsics")
    write_intrinsics(tmp_path / "seq" / "intrinsics.yaml", KINECT)
    assert_one_line_error(frog("headpose", "--model", tmp_path / "none.h5", "--biwi-dir",
                               tmp_path / "seq"), "artefact", "does not exist")
    assert_one_line_error(frog("headpose", "--stride", "0", "--biwi-dir", tmp_path),
                          "--stride '0'")
    assert_one_line_error(frog("headpose"), "needs --biwi-dir DIR or depth images")
    assert_one_line_error(frog("train-headpose", "-o", tmp_path / "f.h5"),
                          "nothing to train on")
    assert_one_line_error(frog("train-headpose", "-o", tmp_path / "f.h5", "--synthetic", 1,
                               "--weighting", "cubic"), "forest.weighting 'cubic'")
    for args in (["headpose", "--help"], ["train-headpose", "--help"]):
        result = frog(*args)
        assert result.exit_code == 0 and "Example" in result.stdout

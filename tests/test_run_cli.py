"""frog run end to end on a small generated sequence: outputs against the schema, a
corrupt pair mid-sequence, the monocular paths, Ctrl-C, the WebSocket stream, and the
one-line errors of bad inputs."""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from frogcli.io.run_outputs import detections_schema
from frogcli.synth.people import write_peds_folders
from frogcli.synth.sequence import write_stereo_sequence
from tests.cli_helpers import assert_one_line_error, run

REPO = Path(__file__).resolve().parents[1]
FROG = [sys.executable, "-m", "frogcli"]


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runseq")
    people = write_peds_folders(root / "peds", n_per_orientation=6, n_negatives=2)
    return write_stereo_sequence(people["viper"], root / "seq", 8, 5, size=(320, 240)).path


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]


def test_run_writes_every_frame_and_survives_a_corrupt_pair(sequence: Path, tmp_path: Path):
    seq = tmp_path / "seq"
    shutil.copytree(sequence, seq)
    (seq / "right" / "000003.png").write_bytes(b"not a png")
    out = tmp_path / "out"
    result = run("run", "--stereo-dir", seq, "--rectified", "-o", out, "--annotate",
                 "--json", "--set", "threads=1")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["frames"] == 8 and summary["errors"] == 1 and summary["mode"] == "stereo"
    records = _records(out)
    assert [r["frame"] for r in records] == list(range(8))
    assert [r["frame_number"] for r in records] == list(range(1, 9))
    assert "000003.png" in records[2]["error"] and records[2]["tracks"] == []
    schema = detections_schema()
    for record in records:
        jsonschema.validate(record, schema)
    assert np.allclose(np.diff([r["timestamp"] for r in records]), 0.1)
    # something was found and tracked on the generated people
    assert sum(len(r["detections"]) for r in records) > 0
    assert any(r["tracks"] for r in records)
    for record in records:
        for track in record["tracks"]:
            assert sum(track["orientation_pdf"]) == pytest.approx(1.0, abs=1e-4)
            assert track["ground"] is not None and track["ground"][1] > 0
    lines = (out / "tracks.txt").read_text().splitlines()
    assert len(lines) == sum(len(r["tracks"]) for r in records)
    for line in lines:
        cols = line.split(",")
        assert len(cols) == 10 and cols[7:] == ["-1", "-1", "-1"]
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["frames"] == 8 and run_json["interrupted"] is False
    assert set(run_json["stages_ms"]) >= {"disparity", "classify", "nms", "track", "total"}
    assert len(list((out / "frames").glob("*.png"))) == 8
    assert not list(tmp_path.glob(".out.*"))


def test_run_refuses_an_existing_output_and_replaces_it_with_force(sequence, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("keep")
    result = run("run", "--stereo-dir", sequence, "--rectified", "-o", out, "--max-frames", 1)
    assert_one_line_error(result, str(out), "--force")
    assert (out / "old.txt").read_text() == "keep"
    result = run("run", "--stereo-dir", sequence, "--rectified", "-o", out, "--max-frames", 2,
                 "--force", "--quiet")
    assert result.exit_code == 0, result.output
    assert not (out / "old.txt").exists() and len(_records(out)) == 2


def test_monocular_with_and_without_ground(sequence, tmp_path):
    out = tmp_path / "mono"
    result = run("run", "--images", sequence / "left", "--ground", sequence / "ground.yaml",
                 "-o", out, "--max-frames", 3, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["mode"] == "mono-ground"
    for record in _records(out):
        jsonschema.validate(record, detections_schema())
        assert all(d["ground_stereo"] is None for d in record["detections"])
    out2 = tmp_path / "dense"
    result = run("run", "--images", sequence / "left", "-o", out2, "--max-frames", 2, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["mode"] == "mono"
    for record in _records(out2):
        assert all(d["ground"] is None for d in record["detections"])


@pytest.mark.parametrize("case", ["no-pairs", "rig-size", "ground-camera", "experts-kind",
                                  "port", "no-ground"])
def test_bad_inputs_are_one_line_and_write_nothing(sequence, tmp_path, case):
    seq = tmp_path / "seq"
    shutil.copytree(sequence, seq)
    args = ["run", "--stereo-dir", seq, "--rectified", "-o", tmp_path / "out"]
    fragment = ""
    sock = None
    if case == "no-pairs":
        empty = tmp_path / "empty"
        empty.mkdir()
        args[2] = empty
        fragment = "no stereo pairs"
    elif case == "rig-size":
        text = (seq / "rig.yaml").read_text().replace("image_width: 320", "image_width: 640")
        (seq / "rig.yaml").write_text(text)
        fragment = "rig"
    elif case == "ground-camera":
        text = (seq / "ground.yaml").read_text()
        (seq / "ground.yaml").write_text(text.replace("width: 320", "width: 321"))
        fragment = "another camera"
    elif case == "experts-kind":
        args += ["--experts", REPO / "frogcli" / "resources" / "models" / "drmf-default.h5"]
        fragment = "drmf-default.h5"
    elif case == "port":
        sock = socket.socket()
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        args += ["--serve", f"127.0.0.1:{sock.getsockname()[1]}"]
        fragment = "cannot listen"
    elif case == "no-ground":
        (seq / "ground.yaml").unlink()
        fragment = "ground"
    try:
        result = run(*args)
    finally:
        if sock is not None:
            sock.close()
    assert_one_line_error(result, fragment)
    assert not (tmp_path / "out").exists()
    assert not list(tmp_path.glob(".out.*"))


def test_ctrl_c_finishes_the_frame_and_keeps_the_outputs(sequence, tmp_path):
    """SIGINT to a running frog run: exit 130, every written line whole, run.json says
    interrupted."""
    out = tmp_path / "out"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen([*FROG, "run", "--stereo-dir", str(sequence), "--rectified",
                             "-o", str(out), "--annotate"], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        tmp = list(tmp_path.glob(".out.*.tmp"))
        if tmp and (tmp[0] / "detections.jsonl").exists() and \
                (tmp[0] / "detections.jsonl").stat().st_size > 0:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    if proc.poll() is not None:
        pytest.skip("the run ended before the signal could be sent")
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    records = _records(out)
    assert 1 <= len(records) < 8
    assert json.loads((out / "run.json").read_text())["interrupted"] is True
    assert not list(tmp_path.glob(".out.*"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_streams_the_records_over_websocket(sequence, tmp_path):
    """A real client on 127.0.0.1 receives the hello, then frame records with their JPEG;
    the last hello it got names the run's mode."""
    from websockets.asyncio.client import connect

    port = _free_port()
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen([*FROG, "run", "--stereo-dir", str(sequence), "--rectified",
                             "-o", str(tmp_path / "out"), "--serve", f"127.0.0.1:{port}",
                             "--set", "detect.orientation_per_frame=0"],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    async def receive() -> tuple[dict, list[dict], int]:
        deadline = time.monotonic() + 60
        while True:
            try:
                async with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=2) as ws:
                    hello = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    frames, jpegs = [], 0
                    try:
                        while True:
                            message = await asyncio.wait_for(ws.recv(), 30)
                            if isinstance(message, bytes):
                                jpegs += message[:2] == b"\xff\xd8"
                            elif (record := json.loads(message))["type"] == "hello":
                                # a client that came before the run knew its rig gets a
                                # hello with info null, then a new one (the protocol)
                                hello = record
                            else:
                                frames.append(record)
                    except Exception:  # the run ended and closed the socket
                        return hello, frames, jpegs
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise
                await asyncio.sleep(0.05)

    try:
        hello, frames, jpegs = asyncio.run(receive())
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == 0
    assert hello["type"] == "hello" and hello["info"]["mode"] == "stereo"
    assert frames and all(f["type"] == "frame" for f in frames)
    assert jpegs == len(frames)
    numbers = [f["frame_number"] for f in frames]
    assert numbers == sorted(numbers) and numbers[-1] == 8


def test_rois_without_valid_disparity_go_unverified_and_stereo_depth_needs_its_depth(sequence):
    """A ROI whose box is mostly holes (hidden from the right camera) is kept, flagged
    unverified; one with valid disparity at other depths is not kept; a box whose valid
    pixels are all at other depths gets no stereo depth, and is flagged when they are many."""
    from frogcli.config import load_config
    from frogcli.io.ground import read_ground
    from frogcli.io.rig import read_rig
    from frogcli.models.experts import OrientationExperts
    from frogcli.pipelines.run import RunConfig, RunPipeline, _median_disparity

    config = load_config(RunConfig, "run", None, ["threads=1"])
    plane = read_ground(sequence / "ground.yaml")
    pipeline = RunPipeline(config, OrientationExperts.load("default"),
                           read_rig(sequence / "rig.yaml"), plane, rectified=True)
    grid = pipeline.grid
    width, height = plane.camera.width, plane.camera.height
    near = np.full((height, width), 1000.0, np.float32)  # valid, nearer than 2 m everywhere
    kept, unverified = pipeline.support_filter(near)
    assert kept.size == 0 and unverified.size == 0
    holes = near.copy()
    holes[:, : width // 2] = np.nan                       # the left half has no disparity
    kept, unverified = pipeline.support_filter(holes)
    assert kept.size > 0 and unverified.all()
    boxes = grid.roi_box
    centre_x = boxes[:, 0] + boxes[:, 2] / 2
    assert set(kept) <= set(grid.roi_window[centre_x < width / 2])
    off = replace_config(config, "support", min_valid=0.0)
    kept, _ = RunPipeline(off, pipeline.experts, pipeline.rig, plane,
                          rectified=True).support_filter(holes)
    assert kept.size == 0

    box = (40.0, 40.0, 40.0, 100.0)
    person = np.full((200, 200), np.nan, np.float32)
    person[40:140, 50:70] = 20.0
    assert _median_disparity(person, box, 0.4, (0.1, 0.9), 20.0) == (20.0, False)
    elsewhere = np.where(np.isfinite(person), 40.0, np.nan).astype(np.float32)
    assert _median_disparity(elsewhere, box, 0.4, (0.1, 0.9), 20.0) == (None, True)
    sparse = np.full((200, 200), np.nan, np.float32)
    sparse[40:140:10, 50:70] = 40.0                       # 10 % valid, at another depth
    assert _median_disparity(sparse, box, 0.4, (0.1, 0.9), 20.0) == (None, False)
    assert _median_disparity(sparse, box, 0.4, (0.1, 0.9)) == (40.0, False)


def replace_config(config, section: str, **changes):
    from dataclasses import replace

    return replace(config, **{section: replace(getattr(config, section), **changes)})


def test_monocular_keeps_windows_inside_the_sides_and_reports_short_coasts(sequence):
    """Stereo windows reach past the sides (the verify stage judges them), monocular ones
    do not; monocular tracks are reported for at most detect.mono_report_misses misses."""
    from frogcli.config import load_config
    from frogcli.io.ground import read_ground
    from frogcli.io.rig import read_rig
    from frogcli.models.experts import OrientationExperts
    from frogcli.pipelines.run import RunConfig, RunPipeline

    config = load_config(RunConfig, "run", None, ["threads=1"])
    plane = read_ground(sequence / "ground.yaml")
    experts = OrientationExperts.load("default")
    stereo = RunPipeline(config, experts, read_rig(sequence / "rig.yaml"), plane,
                         rectified=True)
    mono = RunPipeline(config, experts, None, plane, stereo=False)
    assert (stereo.grid.window_x0 < 0).any() and (mono.grid.window_x0 >= 0).all()
    assert stereo.tracker.config.report_misses is None
    assert mono.tracker.config.report_misses == config.detect.mono_report_misses == 4
    capped = load_config(RunConfig, "run", None, ["tracker.report_misses=2"])
    assert RunPipeline(capped, experts, None, plane, stereo=False).tracker.config \
        .report_misses == 2


def test_report_misses_hides_coasting_tracks_but_keeps_them_alive(sequence, tmp_path):
    """With tracker.report_misses=0 only tracks matched this frame are reported, the same
    tracks (ids) as with every coast reported; some coasting track exists to be hidden."""
    def frames(extra: list[str]) -> list[dict]:
        out = tmp_path / f"out{len(extra)}"
        result = run("run", "--stereo-dir", sequence, "--rectified", "-o", out,
                     "--set", "threads=1", "--set", "support.min_share=0.1",
                     "--set", "nms.min_probability=0.2", "--set", "tracker.birth_probability=0.2",
                     *extra)
        assert result.exit_code == 0, result.output
        return _records(out)

    def iou(a, b):
        iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
        ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
        return iw * ih / (a[2] * a[3] + b[2] * b[3] - iw * ih)

    every, matched_only = frames([]), frames(["--set", "tracker.report_misses=0"])
    hidden = 0
    for all_rec, rec in zip(every, matched_only, strict=True):
        ids = {t["id"] for t in rec["tracks"]}
        assert ids <= {t["id"] for t in all_rec["tracks"]}
        hidden += len(all_rec["tracks"]) - len(ids)
        for t in rec["tracks"]:
            assert any(iou(t["box"], d["box"]) > 0.3 for d in rec["detections"])
    assert hidden > 0

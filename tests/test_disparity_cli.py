"""`frog disparity` and `frog eval` on stereo scenes: outputs, JSON, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.evaluation.stereo import find_scenes
from frogcli.geometry.ground import GroundCamera
from frogcli.io.pfm import read_pfm, write_pfm
from frogcli.io.rig import write_rig
from frogcli.synth.ground import Box, FloorScene, render_pair, synthetic_rig
from tests.cli_helpers import assert_one_line_error, run

CAMERA = GroundCamera(300.0, 160.0, 120.0, 0.1, 320, 240)


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("stereo")
    pairs = root / "pairs"
    pairs.mkdir()
    truths = {}
    for i, seed in enumerate((1, 2)):
        scene = FloorScene(boxes=(Box(-0.8 + i, 3.0), Box(0.7, 5.0)))
        left, right, truth = render_pair(scene, CAMERA, seed=seed)
        cv2.imwrite(str(pairs / f"left0{i}.png"), left)
        cv2.imwrite(str(pairs / f"right0{i}.png"), right)
        truths[i] = (left, right, truth)
    # Middlebury 2014 layout, with calib.txt and a mask.
    left, right, truth = truths[0]
    mb = root / "scenes" / "synth-a"
    mb.mkdir(parents=True)
    cv2.imwrite(str(mb / "im0.png"), left)
    cv2.imwrite(str(mb / "im1.png"), right)
    write_pfm(mb / "disp0.pfm", truth)
    (mb / "calib.txt").write_text("cam0=[300 0 160; 0 300 120; 0 0 1]\nndisp=48\n")
    mask = np.where(np.isfinite(truth), 255, 0).astype(np.uint8)
    mask[:, :5] = 128
    cv2.imwrite(str(mb / "mask0nocc.png"), mask)
    # The older naming, ground truth stored times 2 in an 8-bit PNG.
    left, right, truth = truths[1]
    old = root / "scenes" / "synth-b"
    old.mkdir()
    cv2.imwrite(str(old / "synthL.png"), left)
    cv2.imwrite(str(old / "synthR.png"), right)
    cv2.imwrite(str(old / "synthGT.png"),
                np.where(np.isfinite(truth), np.rint(2 * truth), 0).astype(np.uint8))
    rig = root / "rig.yaml"
    write_rig(rig, synthetic_rig(CAMERA))
    small = root / "rig-small.yaml"
    write_rig(small, synthetic_rig(GroundCamera(150.0, 80.0, 60.0, 0.1, 160, 120)))
    return {"pairs": pairs, "mb": mb, "old": old, "scenes": root / "scenes", "rig": rig,
            "small_rig": small}


def test_single_pair_json(scene_files, tmp_path: Path) -> None:
    pairs = scene_files["pairs"]
    out = tmp_path / "d.pfm"
    result = run("disparity", "--rectified", pairs / "left00.png", pairs / "right00.png",
                 "-o", out, "--max-disparity", 48, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["method"] == "frog" and data["shape"] == [240, 320]
    assert 0 < data["seconds"] < 10
    disparity = read_pfm(out)
    assert disparity.shape == (240, 320) and np.isfinite(disparity).any()
    legend = cv2.imread(str(tmp_path / "d.png"))
    assert legend.shape[1] == 320 and legend.shape[0] > 240
    again = run("disparity", "--rectified", pairs / "left00.png", pairs / "right00.png",
                "-o", out)
    assert_one_line_error(again, "already exists", "--force")


def test_folder_with_rig_and_depth(scene_files, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = run("disparity", "--rig", scene_files["rig"], "--stereo-dir",
                 scene_files["pairs"], "-o", out, "--depth", "--method", "sgbm",
                 "--max-disparity", 48, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert [p["name"] for p in data["pairs"]] == ["left00.png", "left01.png"]
    depth = cv2.imread(str(out / "left00.depth.png"), cv2.IMREAD_UNCHANGED)
    disp = read_pfm(out / "left00.pfm")
    assert depth.dtype == np.uint16
    ok = np.isfinite(disp) & (disp > 1)
    expected = 300.0 * 0.1 * 1000 / disp[ok]
    assert np.allclose(depth[ok], np.clip(expected, 0, 65535), atol=0.6)


def test_rig_size_mismatch_writes_nothing(scene_files, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = run("disparity", "--rig", scene_files["small_rig"], "--stereo-dir",
                 scene_files["pairs"], "-o", out)
    assert_one_line_error(result, "320x240", "160x120")
    assert not out.exists() and not list(tmp_path.iterdir())


def test_unrectified_pair_warns(scene_files, tmp_path: Path) -> None:
    pairs = scene_files["pairs"]
    right = cv2.imread(str(pairs / "right00.png"), cv2.IMREAD_GRAYSCALE)
    shifted = np.roll(right, 6, axis=0)
    cv2.imwrite(str(tmp_path / "right.png"), shifted)
    result = run("disparity", "--rectified", pairs / "left00.png", tmp_path / "right.png",
                 "-o", tmp_path / "d.pfm", "--max-disparity", 48)
    assert result.exit_code == 0, result.output
    assert "does not look rectified" in " ".join(result.stderr.split())
    good = run("disparity", "--rectified", pairs / "left00.png", pairs / "right00.png",
               "-o", tmp_path / "e.pfm", "--max-disparity", 48)
    assert "does not look rectified" not in good.stderr


@pytest.mark.parametrize("args, fragments", [
    (["--stereo-dir", "PAIRS", "-o", "OUT"], ["--rig", "--rectified"]),
    (["-o", "OUT"], ["--stereo-dir"]),
    (["--rectified", "--stereo-dir", "PAIRS", "-o", "OUT", "--method", "elas"], ["elas"]),
    (["--rectified", "--stereo-dir", "PAIRS", "-o", "OUT", "--depth"], ["--depth", "--rig"]),
])
def test_bad_options(scene_files, tmp_path: Path, args: list[str], fragments: list[str]
                     ) -> None:
    args = [str(scene_files["pairs"]) if a == "PAIRS" else str(tmp_path / "o") if a == "OUT"
            else a for a in args]
    assert_one_line_error(run("disparity", *args), *fragments)
    assert not (tmp_path / "o").exists()


def test_scenes_are_recognised(scene_files) -> None:
    scenes = find_scenes(scene_files["scenes"])
    assert [s.name for s in scenes] == ["synth-a", "synth"]
    assert scenes[0].ndisp == 48 and scenes[0].mask is not None
    assert find_scenes(scene_files["pairs"]) == []


def test_eval_one_scene_json(scene_files, tmp_path: Path) -> None:
    result = run("eval", "--dataset", scene_files["mb"], "--json", "-o", tmp_path / "rep")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["scene"] == "synth-a" and data["default_method"] == "frog"
    assert [m["method"] for m in data["methods"]] == ["frog", "sgbm"]
    for m in data["methods"]:
        assert {"method", "bad1", "bad2", "bad4", "avgerr", "invalid", "seconds"} <= set(m)
        assert 0 <= m["bad4"] <= m["bad2"] <= m["bad1"] <= 1
        assert "bad2_nonocc" in m
    frog, sgbm = data["methods"]
    assert frog["bad2"] < 0.03 < sgbm["bad2"]
    assert (tmp_path / "rep" / "synth-a-errors.png").is_file()
    assert (tmp_path / "rep" / "metrics.csv").is_file()


def test_eval_folder_of_scenes(scene_files) -> None:
    result = run("eval", "--dataset", scene_files["scenes"], "--json", "--method", "sgbm")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert isinstance(data, list) and [d["scene"] for d in data] == ["synth-a", "synth"]
    assert [m["method"] for m in data[1]["methods"]] == ["sgbm"]
    # The x2 PNG ground truth was recognised: SGBM's valid pixels are mostly right.
    sgbm = data[1]["methods"][0]
    assert sgbm["avgerr"] < 1.0


def test_eval_bad_method(scene_files) -> None:
    assert_one_line_error(run("eval", "--dataset", scene_files["mb"], "--method", "elas"),
                          "elas")


@pytest.mark.parametrize("command", ["disparity", "ground-plane"])
def test_help(command: str) -> None:
    result = run(command, "--help")
    assert result.exit_code == 0
    assert "Example:" in result.output


def test_eval_lists_stereo_kind() -> None:
    result = run("eval", "--list-kinds")
    assert result.exit_code == 0 and "stereo-disparity" in result.output

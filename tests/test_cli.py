"""Every command's --help, and bad input: one line, exit 2, nothing written."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.errors import FrogError
from tests.cli_helpers import assert_one_line_error, run

COMMANDS = ["calibrate", "rectify", "disparity", "ground-plane", "train-experts", "classify",
            "train-drmf", "fit", "info", "eval"]


def test_top_level_help_lists_commands() -> None:
    result = run("--help")
    assert result.exit_code == 0
    for command in COMMANDS:
        assert command in result.output


@pytest.mark.parametrize("command", COMMANDS)
def test_command_help(command: str) -> None:
    result = run(command, "--help")
    assert result.exit_code == 0
    assert "Example:" in result.output


def test_version() -> None:
    result = run("--version")
    assert result.exit_code == 0 and result.output.startswith("frog ")


def test_calibrate_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    result = run("calibrate", "--stereo-dir", tmp_path / "empty", "--board", "9x6",
                 "-o", tmp_path / "rig.yaml")
    assert_one_line_error(result, "no stereo pairs found", "empty")
    assert not (tmp_path / "rig.yaml").exists()


def test_calibrate_missing_folder(tmp_path: Path) -> None:
    result = run("calibrate", "--stereo-dir", tmp_path / "nope", "--board", "9x6",
                 "-o", tmp_path / "rig.yaml")
    assert_one_line_error(result, "does not exist")


def test_calibrate_no_board_found(tmp_path: Path) -> None:
    noise = np.random.default_rng(0).integers(0, 255, (120, 160), dtype=np.uint8)
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"left{i:02d}.png"), noise)
        cv2.imwrite(str(tmp_path / f"right{i:02d}.png"), noise)
    result = run("calibrate", "--stereo-dir", tmp_path, "--board", "9x6",
                 "-o", tmp_path / "rig.yaml")
    assert_one_line_error(result, "no 9x6 chessboard found", "--board")
    assert not (tmp_path / "rig.yaml").exists()


def test_calibrate_different_sizes(sample_copy: Path, tmp_path: Path) -> None:
    right = cv2.imread(str(sample_copy / "right03.jpg"))
    cv2.imwrite(str(sample_copy / "right03.jpg"), cv2.resize(right, (320, 240)))
    result = run("calibrate", "--stereo-dir", sample_copy, "--board", "9x6",
                 "-o", tmp_path / "rig.yaml")
    assert_one_line_error(result, "left03.jpg", "320x240", "same image size")
    assert not (tmp_path / "rig.yaml").exists()


@pytest.mark.parametrize("board, fragment", [("8x6", "pass --board 9x6"),
                                             ("10x7", "pass --board 9x6"),
                                             ("nine", "expected COLSxROWS"),
                                             ("6x6", "square board")])
def test_calibrate_wrong_board(sample_copy: Path, tmp_path: Path, board: str,
                               fragment: str) -> None:
    result = run("calibrate", "--stereo-dir", sample_copy, "--board", board,
                 "-o", tmp_path / "rig.yaml")
    assert_one_line_error(result, fragment)
    assert not (tmp_path / "rig.yaml").exists()


def test_calibrate_output_exists(sample_copy: Path, tmp_path: Path) -> None:
    out = tmp_path / "rig.yaml"
    out.write_text("keep me")
    result = run("calibrate", "--stereo-dir", sample_copy, "--board", "9x6", "-o", out)
    assert_one_line_error(result, "already exists", "--force")
    assert out.read_text() == "keep me"


def test_calibrate_unknown_config_key(sample_copy: Path, tmp_path: Path) -> None:
    result = run("calibrate", "--stereo-dir", sample_copy, "--board", "9x6", "-o",
                 tmp_path / "rig.yaml", "--set", "rectify.alfa=1")
    assert_one_line_error(result, "rectify.alfa", "rectify.alpha")


def test_corrupt_image(sample_copy: Path, tmp_path: Path) -> None:
    (sample_copy / "left02.jpg").write_bytes(b"")
    result = run("calibrate", "--stereo-dir", sample_copy, "--board", "9x6", "-o",
                 tmp_path / "rig.yaml")
    assert_one_line_error(result, "left02.jpg", "empty")


def test_calibrate_rectify_info_eval(sample_pairs: Path, tmp_path: Path) -> None:
    """The whole first-day flow through the CLI on the shipped pairs."""
    rig = tmp_path / "rig.yaml"
    result = run("calibrate", "--stereo-dir", sample_pairs, "--board", "9x6", "-o", rig,
                 "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    for key in ("model", "rms_stereo", "rectified_dy_rms", "views_used", "views_rejected",
                "baseline"):
        assert key in summary
    assert summary["model"] == "pinhole"
    assert summary["rms_stereo"] < 0.25 and summary["rectified_dy_rms"] < 0.15
    assert summary["baseline"] == pytest.approx(0.083, rel=0.02)

    info = run("info", rig, "--json")
    assert info.exit_code == 0
    assert json.loads(info.stdout)["rig"]["model"] == "pinhole"

    out = tmp_path / "rect"
    result = run("rectify", "--rig", rig, "--stereo-dir", sample_pairs, "-o", out, "--preview")
    assert result.exit_code == 0, result.output
    assert len(list(out.glob("left*.png"))) == 13 and len(list((out / "preview").glob("*.png")))
    again = run("rectify", "--rig", rig, "--stereo-dir", sample_pairs, "-o", out)
    assert_one_line_error(again, "already exists", "--force")

    result = run("eval", "--dataset", sample_pairs, "--rig", rig, "--json")
    assert result.exit_code == 0, result.output
    checked = json.loads(result.stdout)
    assert checked["kind"] == "stereo-chessboard" and checked["pairs_used"] == 13
    assert checked["rectified_dy_rms"] < 0.2


def test_rectify_wrong_size(sample_pairs: Path, tmp_path: Path) -> None:
    """A rig of another resolution is refused before anything is written."""
    from frogcli.io.rig import write_rig
    from tests.test_rig import _rig  # a 640x480 rig

    rig = tmp_path / "rig.yaml"
    write_rig(rig, _rig())
    small = tmp_path / "small"
    small.mkdir()
    for name in ("left01.jpg", "right01.jpg"):
        cv2.imwrite(str(small / name), cv2.resize(cv2.imread(str(sample_pairs / name)),
                                                  (320, 240)))
    result = run("rectify", "--rig", rig, "--stereo-dir", small, "-o", tmp_path / "out")
    assert_one_line_error(result, "320x240", "640x480")
    assert not (tmp_path / "out").exists()


def test_info_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 10)
    assert_one_line_error(run("info", bad), "truncated or corrupt")
    assert_one_line_error(run("info", tmp_path / "none.h5"), "does not exist")


def test_eval_unknown_kind(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("nothing here")
    assert_one_line_error(run("eval", "--dataset", tmp_path), "no dataset kind", "--kind")
    assert_one_line_error(run("eval", "--dataset", tmp_path, "--kind", "stereo-chesboard"),
                          "stereo-chessboard")
    assert_one_line_error(run("eval"), "--dataset")


def test_eval_chessboard_needs_rig(sample_copy: Path) -> None:
    assert_one_line_error(run("eval", "--dataset", sample_copy), "--rig")


def test_debug_shows_traceback(tmp_path: Path) -> None:
    """--debug lets the library error itself through (a traceback); without it the same
    error ends as one line and SystemExit(2)."""
    result = run("--debug", "info", tmp_path / "none.h5")
    assert isinstance(result.exception, FrogError), repr(result.exception)
    assert "does not exist" in str(result.exception)
    plain = run("info", tmp_path / "none.h5")
    assert isinstance(plain.exception, SystemExit) and plain.exit_code == 2


def test_calibrate_list_and_alpha(sample_pairs: Path, tmp_path: Path) -> None:
    """`--list` calibrates on the listed pairs only, and `--alpha 1` keeps every source
    pixel: the raw border of both images lands inside the rectified images (at alpha 0 it
    falls up to ~40 px outside). Seven of the thirteen pairs, one refinement, no
    fronto-parallel pass: a few seconds."""
    from frogcli.io.rig import read_rig

    listed = ["01", "03", "05", "07", "09", "12", "14"]
    names = "".join(f'"left{i}.jpg"\n"right{i}.jpg"\n' for i in listed)
    (tmp_path / "list.xml").write_text(f'<?xml version="1.0"?>\n<opencv_storage>\n'
                                       f"<imagelist>\n{names}</imagelist>\n</opencv_storage>\n")
    rig_path = tmp_path / "rig.yaml"
    result = run("calibrate", "--stereo-dir", sample_pairs, "--list", tmp_path / "list.xml",
                 "--board", "9x6", "-o", rig_path, "--model", "pinhole", "--alpha", "1",
                 "--set", "corners.refinements=[subpix:0.25]",
                 "--set", "corners.frontal_refinement=false", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["views_used"] == [f"left{i}.jpg" for i in listed]
    assert summary["pairs_total"] == 7
    assert summary["rectified_dy_rms"] < 0.15     # 0.106 px measured
    rig = read_rig(rig_path)
    assert rig.alpha == 1.0
    w, h = rig.image_size
    t = np.linspace(0.0, 1.0, 50)
    border = np.vstack([np.c_[t * (w - 1), np.zeros(50)], np.c_[t * (w - 1), np.full(50, h - 1)],
                        np.c_[np.zeros(50), t * (h - 1)], np.c_[np.full(50, w - 1), t * (h - 1)]])
    for side in ("left", "right"):
        rect = rig.rectify_points(border, side)
        assert (rect >= -0.5).all() and (rect <= [w - 0.5, h - 0.5]).all(), (
            side, rect.min(axis=0), rect.max(axis=0))

"""Rectification of rigs with two distinct cameras: both remap tables, alpha, `frog rectify`.

The rendered rigs of :func:`frogcli.synth.chessboard.default_rig` have different focal
lengths, principal points and distortions in the two cameras and a rotation between them,
so the left and the right remap tables differ: rectifying the right image with the left
camera's tables leaves the board's corners rows apart (0.8-2.9 px RMS measured), where the
right tables bring them within a few hundredths of a pixel.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.geometry.calibration import StereoFit, essential_fundamental, rectify
from frogcli.geometry.rig import StereoRig
from frogcli.io.images import read_image
from frogcli.io.rig import write_rig
from frogcli.pipelines.rectify import Rectifier
from frogcli.synth.chessboard import (
    StereoRigTruth,
    default_rig,
    render_stereo_set,
    write_stereo_set,
)
from tests.cli_helpers import run

BOARD = (9, 6)
SIZE = (640, 480)


def _rig(truth: StereoRigTruth, alpha: float) -> StereoRig:
    """The rig of the true cameras, rectified by the library with ``alpha``."""
    distortion = "plumb_bob" if truth.model == "pinhole" else "equidistant"
    fit = StereoFit(distortion, truth.K1, truth.D1, truth.K2, truth.D2, truth.R, truth.T,
                    np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0.0)
    R1, R2, P1, P2, Q, roi1, roi2 = rectify(fit, truth.image_size, alpha)
    E, F = essential_fundamental(fit)
    return StereoRig(model=truth.model, distortion=distortion, image_size=truth.image_size,
                     K1=truth.K1, D1=truth.D1, K2=truth.K2, D2=truth.D2, R=truth.R, T=truth.T,
                     E=E, F=F, R1=R1, R2=R2, P1=P1, P2=P2, Q=Q, roi1=roi1, roi2=roi2,
                     alpha=alpha, board=BOARD, square_size=0.025)


def _row_errors(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``y_left - y_right`` (px) of the board's inner corners found in a rectified pair."""
    found = []
    for image in (left, right):
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        ok, corners = cv2.findChessboardCornersSB(gray, BOARD, flags=cv2.CALIB_CB_ACCURACY)
        assert ok, "the board was not found in a rectified image"
        found.append(corners.reshape(-1, 2))
    return found[0][:, 1] - found[1][:, 1]


@pytest.fixture(scope="module")
def pinhole_pair() -> tuple[StereoRigTruth, np.ndarray, np.ndarray]:
    truth = default_rig("pinhole", SIZE)
    ((left, right),) = render_stereo_set(truth, 1, noise_sigma=2.0, seed=1)
    return truth, left, right


def test_rectified_board_corners_share_rows(pinhole_pair) -> None:
    """Rectifier applies each camera's own tables: corners on the same rows, < 0.1 px
    (measured: 0.034 px at most, 0.016 px RMS; the left tables on the right image: 1.7 px)."""
    truth, left, right = pinhole_pair
    rect_left, rect_right = Rectifier(_rig(truth, 0.0))(left, right)
    dy = _row_errors(rect_left, rect_right)
    assert np.abs(dy).max() < 0.1, f"rows differ by up to {np.abs(dy).max():.3f} px"
    # unrectified, the same corners are rows apart: the check has something to find
    assert np.abs(_row_errors(left, right)).max() > 1.0


def test_frog_rectify_output_shares_rows(pinhole_pair, tmp_path: Path) -> None:
    """What `frog rectify` writes is rectified with both cameras' tables."""
    truth, left, right = pinhole_pair
    pairs = tmp_path / "pairs"
    write_stereo_set([(left, right)], pairs)
    write_rig(tmp_path / "rig.yaml", _rig(truth, 0.0))
    out = tmp_path / "rect"
    result = run("rectify", "--rig", tmp_path / "rig.yaml", "--stereo-dir", pairs, "-o", out)
    assert result.exit_code == 0, result.output
    dy = _row_errors(read_image(out / "left01.png"), read_image(out / "right01.png"))
    assert np.abs(dy).max() < 0.1, f"rows differ by up to {np.abs(dy).max():.3f} px"


def _border(size: tuple[int, int], n: int = 100) -> np.ndarray:
    """(4n, 2) pixel centres along the four edges of an image of ``size`` (w, h)."""
    w, h = size
    xs, ys = np.linspace(0, w - 1, n), np.linspace(0, h - 1, n)
    return np.vstack([np.c_[xs, np.zeros(n)], np.c_[xs, np.full(n, h - 1.0)],
                      np.c_[np.zeros(n), ys], np.c_[np.full(n, w - 1.0), ys]])


def _inside(mx: np.ndarray, my: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    return (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)


@pytest.mark.parametrize("model", ["pinhole", "fisheye"])
def test_alpha_zero_keeps_only_valid_pixels(model: str) -> None:
    """alpha 0: every rectified pixel of both images comes from inside its source image
    (measured: all but 9 of 307200 pixels of the right image, on its first row) and the
    valid rectangles cover the image."""
    rig = _rig(default_rig(model, SIZE), 0.0)
    m1x, m1y, m2x, m2y = rig.rectification_maps()
    for mx, my, roi in ((m1x, m1y, rig.roi1), (m2x, m2y, rig.roi2)):
        assert _inside(mx, my, SIZE).mean() > 0.999
        assert roi[2] * roi[3] >= 0.99 * SIZE[0] * SIZE[1], roi


@pytest.mark.parametrize("model", ["pinhole", "fisheye"])
def test_alpha_one_keeps_every_source_pixel(model: str) -> None:
    """alpha 1: the border of both raw images lands inside the rectified images (so every
    source pixel is kept), the rectified camera zooms out and black corners appear (valid
    share measured: pinhole 0.89 / 0.87, fisheye 0.42 / 0.40; at alpha 0 the raw border falls
    up to 38 px (pinhole) and 394 px (fisheye) outside the image)."""
    truth = default_rig(model, SIZE)
    zoomed, whole = _rig(truth, 0.0), _rig(truth, 1.0)
    border = _border(SIZE)
    w, h = SIZE
    for side in ("left", "right"):
        kept = whole.rectify_points(border, side)
        assert (kept >= -0.5).all() and (kept <= [w - 0.5, h - 0.5]).all(), side
        cut = zoomed.rectify_points(border, side)
        assert ((cut < -5) | (cut > [w + 4, h + 4])).any(), side
    assert whole.P1[0, 0] < 0.95 * zoomed.P1[0, 0]
    m1x, m1y, m2x, m2y = whole.rectification_maps()
    for mx, my, roi in ((m1x, m1y, whole.roi1), (m2x, m2y, whole.roi2)):
        assert 0.3 < _inside(mx, my, SIZE).mean() < 0.95
        assert roi[2] * roi[3] < 0.95 * w * h, roi


@pytest.mark.parametrize("model", ["pinhole", "fisheye"])
@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_remap_tables_of_both_cameras_agree_with_points(model: str, alpha: float) -> None:
    """Each camera's remap table sends the rectified position of a raw pixel back to that
    pixel (bilinear reading of the table), for both lens models and both alphas."""
    rig = _rig(default_rig(model, SIZE), alpha)
    m1x, m1y, m2x, m2y = rig.rectification_maps()
    # inside what the fisheye's zoomed (alpha 0) rectification keeps
    raw = np.array([[200.5, 150.25], [320.0, 240.0], [450.0, 330.0], [240.0, 320.0]])
    for side, mx, my in (("left", m1x, m1y), ("right", m2x, m2y)):
        for (u, v), (x, y) in zip(rig.rectify_points(raw, side), raw, strict=True):
            assert 0 <= u < SIZE[0] - 1 and 0 <= v < SIZE[1] - 1, (side, u, v)
            back_x = cv2.getRectSubPix(mx, (1, 1), (float(u), float(v)))[0, 0]
            back_y = cv2.getRectSubPix(my, (1, 1), (float(u), float(v)))[0, 0]
            # fisheye tables are steep at alpha 1 (a rectified px spans ~3 raw px near the
            # edge): bilinear reading of the table is good to a tenth of a pixel there
            assert abs(back_x - x) < 0.1 and abs(back_y - y) < 0.1, (side, back_x, back_y)

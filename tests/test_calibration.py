"""Calibration building blocks, and a regression on the shipped real pairs."""

import numpy as np
import pytest

from frogcli.geometry.calibration import (
    RejectConfig,
    board_object_points,
    choose_model,
    is_degenerate_projection,
    reject_views,
)
from frogcli.geometry.corners import match_corner_order, square_size_px


def test_board_points_row_major() -> None:
    obj = board_object_points((9, 6), 0.025)
    assert obj.shape == (54, 3)
    np.testing.assert_allclose(obj[1], [0.025, 0, 0])
    np.testing.assert_allclose(obj[9], [0, 0.025, 0])
    np.testing.assert_allclose(obj[-1], [8 * 0.025, 5 * 0.025, 0])


def test_corner_order_flip_is_detected() -> None:
    grid = board_object_points((9, 6), 30.0)[:, :2] + [100, 50]
    right = grid + np.array([-40.0, 1.5])  # the same corners seen shifted by a disparity
    same, flipped = match_corner_order(grid, right)
    assert not flipped and np.array_equal(same, right)
    fixed, flipped = match_corner_order(grid, right[::-1])
    assert flipped and np.allclose(fixed, right)
    assert square_size_px(grid, (9, 6)) == pytest.approx(30.0)


def test_reject_views_drops_only_far_outliers() -> None:
    rms = np.array([0.20, 0.22, 0.19, 0.21, 0.25, 0.23, 0.20, 0.95, 0.18, 0.24])
    drop = reject_views(rms, RejectConfig())
    assert drop.tolist() == [i == 7 for i in range(10)]
    assert not reject_views(rms[:7], RejectConfig()).any()
    # Never more than max_fraction of the views, never below min_views.
    many = np.array([0.2] * 6 + [2.0] * 4)
    assert reject_views(many, RejectConfig(max_fraction=0.25)).sum() == 2
    assert reject_views(many, RejectConfig(min_views=9)).sum() == 1


def test_choose_model_prefers_simpler_within_tolerance() -> None:
    assert choose_model({"plumb_bob": 0.202, "rational": 0.200, "equidistant": 0.25},
                        0.03) == "plumb_bob"
    assert choose_model({"plumb_bob": 0.26, "rational": 0.2231, "equidistant": 0.2233},
                        0.03) == "equidistant"
    assert choose_model({"plumb_bob": 0.5, "rational": 0.2, "equidistant": 0.4},
                        0.03) == "rational"


def test_degenerate_projection() -> None:
    K = np.diag([530.0, 530.0, 1.0])
    assert is_degenerate_projection(np.diag([0.0013, 0.0013, 1.0, 0])[:3], K)
    assert not is_degenerate_projection(np.hstack([np.diag([516.0, 516.0, 1.0]),
                                                   np.zeros((3, 1))]), K)


def test_sample_pairs_regression(sample_calibration) -> None:
    """The 13 OpenCV sample pairs: numbers measured when the method was written, with a
    tolerance that fails if corner refinement or the fit gets worse."""
    result = sample_calibration.result
    rig = result.rig
    assert rig.model == "pinhole"
    assert result.pairs_found == 13 and len(rig.views_used) >= 12
    assert rig.rms_stereo < 0.20           # measured 0.180; OpenCV's best recipe 0.268
    assert rig.rectified_dy_rms < 0.12     # measured 0.102; OpenCV's best recipe 0.183
    assert rig.baseline == pytest.approx(0.0832, rel=0.01)
    assert rig.K1[0, 0] == pytest.approx(533.5, rel=0.01)
    assert not is_degenerate_projection(rig.P1, rig.K1)
    assert rig.roi1[2] > 500 and rig.roi1[3] > 380
    assert set(result.cv_errors) == {"plumb_bob", "rational", "equidistant"}


def _checkerboard(origin: np.ndarray, angle: float, square: float = 30.0,
                  shape: tuple[int, int] = (200, 240)) -> tuple[np.ndarray, np.ndarray]:
    """A rotated, blurred 4x3-square board (3x2 inner corners) and its true corners (px)."""
    import cv2

    s = 8  # supersampling; pixel (i, j) covers [j, j+1) x [i, i+1) so centres are +0.5
    yy, xx = (np.mgrid[0:shape[0] * s, 0:shape[1] * s] + 0.5) / s
    c, n = np.cos(angle), np.sin(angle)
    u = ((xx - origin[0]) * c + (yy - origin[1]) * n) / square
    v = (-(xx - origin[0]) * n + (yy - origin[1]) * c) / square
    inside = (u > -1) & (u < 3) & (v > -1) & (v < 2)
    board = np.where((np.floor(u) + np.floor(v)) % 2 == 0, 30.0, 220.0)
    fine = np.where(inside, board, 128.0)
    image = cv2.resize(fine, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
    image = cv2.GaussianBlur(image, (0, 0), 1.0).astype(np.uint8)
    grid = np.array([[i, j] for j in range(2) for i in range(3)], dtype=np.float64) * square
    rot = np.array([[c, -n], [n, c]])
    corners = grid @ rot.T + origin - 0.5  # pixel centres at integers (OpenCV convention)
    return image, corners


@pytest.mark.parametrize("spec", ["subpix:0.25", "saddle:0.15:0.03", "saddle:0.25:0.03"])
def test_refinement_finds_the_true_corner(spec: str) -> None:
    from frogcli.geometry.corners import refine_corners

    rng = np.random.default_rng(1)
    for _ in range(4):
        origin = rng.uniform(70, 80, 2)
        image, truth = _checkerboard(origin, rng.uniform(-0.4, 0.4))
        start = truth + rng.uniform(-1.5, 1.5, truth.shape)
        refined = refine_corners(image, start, (3, 2), spec)
        error = np.linalg.norm(refined - truth, axis=1)
        assert error.max() < 0.05, (spec, error)
        assert np.array_equal(refine_corners(image, start, (3, 2), "detector"), start)


def test_refinement_spec_errors() -> None:
    from frogcli.geometry.corners import parse_refinement

    assert parse_refinement("saddle:0.15:0.03") == ("saddle", 0.15, 0.03)
    assert parse_refinement("detector") == ("detector", 0.0, 0.0)
    for bad in ("magic:1", "subpix", "subpix:-1", "saddle:a"):
        with pytest.raises(ValueError):
            parse_refinement(bad)


def test_rank_models_falls_back_by_error() -> None:
    from frogcli.geometry.calibration import rank_models

    assert rank_models({"plumb_bob": 0.30, "rational": 0.20, "equidistant": 0.205}, 0.03) == [
        "equidistant", "rational", "plumb_bob"]


@pytest.mark.shared_data
def test_wide_angle_rig_needs_no_flags(shared_data) -> None:
    """calib-mynteye (strong wide-angle distortion, where a plain pinhole fails) comes out
    right with the defaults: measured fisheye, rms 0.173 px, dy 0.070 px (OpenCV's best
    recipe 0.251 / 0.107)."""
    from frogcli.geometry.calibration import CalibrateConfig
    from frogcli.pipelines.calibrate import calibrate_folder

    run = calibrate_folder(shared_data / "stereo" / "calib-mynteye", (9, 6), 0.025,
                           CalibrateConfig())
    rig = run.result.rig
    assert rig.model == "fisheye"
    assert rig.rms_stereo < 0.20 and rig.rectified_dy_rms < 0.10
    assert len(rig.views_used) >= 30
    assert rig.P1[0, 0] / rig.K1[0, 0] == pytest.approx(0.9, abs=0.1)
    assert rig.roi1[2] > 1200 and rig.roi1[3] > 680

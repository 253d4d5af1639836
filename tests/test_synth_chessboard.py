"""Tests for :mod:`frogcli.synth.chessboard` (synthetic stereo chessboards)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from frogcli.synth.chessboard import (
    StereoRigTruth,
    board_points,
    default_rig,
    random_board_poses,
    render_stereo_set,
    render_view,
    write_stereo_set,
)

BOARD = (9, 6)
SQUARE = 0.025
MODELS = ("pinhole", "fisheye")


def _right_pose(rig: StereoRigTruth, rvec: np.ndarray, tvec: np.ndarray):
    R_board, _ = cv2.Rodrigues(rvec)
    rvec_r, _ = cv2.Rodrigues(rig.R @ R_board)
    return rvec_r.reshape(3), rig.R @ tvec + rig.T


def _cameras(rig: StereoRigTruth, rvec: np.ndarray, tvec: np.ndarray):
    """(K, D, rvec, tvec) of the board in the left and in the right camera."""
    rvec_r, tvec_r = _right_pose(rig, rvec, tvec)
    return [(rig.K1, rig.D1, rvec, tvec), (rig.K2, rig.D2, rvec_r, tvec_r)]


def _cv_project(model: str, K, D, rvec, tvec) -> np.ndarray:
    """Inner corners projected by OpenCV itself, shape (N, 2)."""
    obj = board_points(BOARD, SQUARE)
    if model == "pinhole":
        img, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    else:
        img, _ = cv2.fisheye.projectPoints(obj.reshape(-1, 1, 3), rvec, tvec, K, D)
    return img.reshape(-1, 2)


def _rms_allowing_reversal(found: np.ndarray, expected: np.ndarray) -> float:
    found = found.reshape(-1, 2)
    rms = [np.sqrt(np.mean(np.sum((f - expected) ** 2, axis=1))) for f in (found, found[::-1])]
    return float(min(rms))


@pytest.fixture(scope="module")
def pinhole_pairs() -> list[tuple[np.ndarray, np.ndarray]]:
    return render_stereo_set(default_rig("pinhole"), 2, seed=3)


# ---------------------------------------------------------------------------
# Rig and board geometry
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("model", MODELS)
def test_default_rig_is_plausible(model: str) -> None:
    rig = default_rig(model)
    assert rig.model == model
    assert rig.image_size == (640, 480)
    n_dist = 5 if model == "pinhole" else 4
    for K, D in ((rig.K1, rig.D1), (rig.K2, rig.D2)):
        assert K.shape == (3, 3) and D.shape == (n_dist,)
        assert abs(K[0, 2] - 320) < 10 and abs(K[1, 2] - 240) < 10
        assert K[0, 2] != 320 and K[1, 2] != 240
    assert not np.allclose(rig.K1, rig.K2)
    assert rig.R.shape == (3, 3) and rig.T.shape == (3,)
    np.testing.assert_allclose(rig.R @ rig.R.T, np.eye(3), atol=1e-12)
    angle = np.degrees(np.linalg.norm(cv2.Rodrigues(rig.R)[0]))
    assert 0.5 < angle < 1.5
    assert rig.baseline == pytest.approx(0.06, rel=0.02)
    assert (-rig.R.T @ rig.T)[0] > 0  # right camera centre is to the right
    if model == "pinhole":
        assert 0.85 * 640 < rig.K1[0, 0] < 0.95 * 640
    else:  # 120-150 degrees diagonal field of view
        corners = np.array([[[0.0, 0.0]], [[639.0, 479.0]]])
        xy = cv2.fisheye.undistortPoints(corners, rig.K1, rig.D1).reshape(-1, 2)
        fov = np.degrees(np.arctan(np.hypot(xy[:, 0], xy[:, 1]))).sum()
        assert 120 < fov < 150


def test_board_points_order() -> None:
    pts = board_points((4, 3), 0.5)
    assert pts.shape == (12, 3) and pts.dtype == np.float64
    np.testing.assert_array_equal(
        pts[:5], [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [1.5, 0, 0], [0, 0.5, 0]]
    )
    np.testing.assert_array_equal(pts[-1], [1.5, 1.0, 0.0])


# ---------------------------------------------------------------------------
# Rendering is geometrically exact
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("supersample", [1, 2])
def test_fronto_parallel_edges_are_area_exact(supersample: int) -> None:
    """Pixel coverage puts an axis-aligned edge where it projects, to << 0.1 px.

    (Each sample is averaged over its own footprint, so edge positions are
    not quantised to 1/supersample px.)
    """
    K = np.array([[576.0, 0, 320.3], [0, 576.0, 240.1], [0, 0, 1]])
    rvec, tvec = np.zeros(3), np.array([-0.1013, -0.0607, 0.5])
    img = render_view(
        K,
        np.zeros(5),
        "pinhole",
        (640, 480),
        BOARD,
        SQUARE,
        rvec,
        tvec,
        supersample=supersample,
        noise_sigma=0.0,
        rng=np.random.default_rng(0),
    ).astype(float)
    px_per_square = SQUARE * K[0, 0] / tvec[2]
    v = int(np.rint(K[1, 1] * (0.5 * SQUARE + tvec[1]) / tvec[2] + K[1, 2]))
    for i in range(1, BOARD[0] - 1):
        edge_u = K[0, 0] * (i * SQUARE + tvec[0]) / tvec[2] + K[0, 2]
        ua = int(np.rint(edge_u - 0.5 * px_per_square))
        ub = int(np.rint(edge_u + 0.5 * px_per_square))
        frac = (img[v, ua : ub + 1] - img[v, ub]) / (img[v, ua] - img[v, ub])  # 1 = left colour
        assert ua - 0.5 + frac.sum() == pytest.approx(edge_u, abs=0.02)


@pytest.mark.parametrize("model", MODELS)
def test_detected_corners_match_true_projection(model: str) -> None:
    rig = default_rig(model)
    poses = random_board_poses(4, rig, BOARD, SQUARE, np.random.default_rng(123))
    rng = np.random.default_rng(0)
    for rvec, tvec in poses:
        for K, D, rv, tv in _cameras(rig, rvec, tvec):
            img = render_view(K, D, model, rig.image_size, BOARD, SQUARE, rv, tv, rng=rng)
            assert img.shape == (480, 640) and img.dtype == np.uint8
            ok, found = cv2.findChessboardCornersSB(img, BOARD, flags=cv2.CALIB_CB_ACCURACY)
            assert ok, "chessboard not detected"
            assert _rms_allowing_reversal(found, _cv_project(model, K, D, rv, tv)) < 0.3


# ---------------------------------------------------------------------------
# Reproducibility
# ---------------------------------------------------------------------------


def test_same_seed_gives_identical_images(pinhole_pairs) -> None:
    again = render_stereo_set(default_rig("pinhole"), 2, seed=3)
    assert len(again) == len(pinhole_pairs) == 2
    for (l1, r1), (l2, r2) in zip(pinhole_pairs, again, strict=True):
        assert l1.dtype == np.uint8 and l1.shape == (480, 640) and r1.shape == (480, 640)
        np.testing.assert_array_equal(l1, l2)
        np.testing.assert_array_equal(r1, r2)


def test_different_seed_gives_different_images(pinhole_pairs) -> None:
    other = render_stereo_set(default_rig("pinhole"), 2, seed=4)
    for (l1, r1), (l2, r2) in zip(pinhole_pairs, other, strict=True):
        assert not np.array_equal(l1, l2)
        assert not np.array_equal(r1, r2)


def test_random_board_poses_reproducible() -> None:
    rig = default_rig("fisheye")
    a = random_board_poses(5, rig, BOARD, SQUARE, np.random.default_rng(9))
    b = random_board_poses(5, rig, BOARD, SQUARE, np.random.default_rng(9))
    for (ra, ta), (rb, tb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)


# ---------------------------------------------------------------------------
# Poses
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("model", MODELS)
def test_random_board_poses_visible_in_both_images(model: str) -> None:
    rig = default_rig(model)
    w, h = rig.image_size
    poses = random_board_poses(18, rig, BOARD, SQUARE, np.random.default_rng(5))
    assert len(poses) == 18
    seen = [[], []]
    for rvec, tvec in poses:
        assert rvec.shape == (3,) and tvec.shape == (3,)
        for cam, (K, D, rv, tv) in enumerate(_cameras(rig, rvec, tvec)):
            R_board, _ = cv2.Rodrigues(rv)
            depth = (board_points(BOARD, SQUARE) @ R_board.T + tv)[:, 2]
            assert np.all(depth > 0)
            uv = _cv_project(model, K, D, rv, tv)
            assert np.all(uv >= 5) and np.all(uv[:, 0] <= w - 6) and np.all(uv[:, 1] <= h - 6)
            extent = (uv.max(axis=0) - uv.min(axis=0)) * np.array([10 / 8, 7 / 5]) / (w, h)
            assert 0.2 < extent.max() < 0.85  # checker spans ~30-70 % of the image
            seen[cam].append(uv)
    for uv in seen:  # together the views cover the images, edges and corners included
        uv = np.concatenate(uv)
        assert np.ptp(uv[:, 0]) > 0.75 * w and np.ptp(uv[:, 1]) > 0.8 * h
        near_corner = [np.hypot(*(uv - c).T).min() for c in [(0, 0), (w, 0), (0, h), (w, h)]]
        assert sorted(near_corner)[1] < 0.3 * np.hypot(w, h)


def test_render_view_rejects_bad_arguments() -> None:
    rig = default_rig("pinhole")
    rng = np.random.default_rng(0)
    args = (rig.image_size, BOARD, SQUARE, np.zeros(3), np.array([0, 0, 0.5]))
    with pytest.raises(ValueError):
        render_view(rig.K1, rig.D1, "orthographic", *args, rng=rng)
    with pytest.raises(ValueError):
        render_view(rig.K1, rig.D1, "fisheye", *args, rng=rng)  # 5 coefficients


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


def test_write_stereo_set_writes_and_refuses_to_overwrite(pinhole_pairs, tmp_path: Path) -> None:
    folder = tmp_path / "set"
    paths = write_stereo_set(pinhole_pairs, folder)
    assert [(p.name, q.name) for p, q in paths] == [
        ("left01.png", "right01.png"),
        ("left02.png", "right02.png"),
    ]
    for (left, right), (lp, rp) in zip(pinhole_pairs, paths, strict=True):
        np.testing.assert_array_equal(cv2.imread(str(lp), cv2.IMREAD_UNCHANGED), left)
        np.testing.assert_array_equal(cv2.imread(str(rp), cv2.IMREAD_UNCHANGED), right)
    before = {p: p.stat().st_mtime_ns for pair in paths for p in pair}
    with pytest.raises(FileExistsError):
        write_stereo_set(pinhole_pairs, folder)
    assert {p: p.stat().st_mtime_ns for pair in paths for p in pair} == before

    # One clash anywhere: nothing at all is written.
    other = tmp_path / "other"
    other.mkdir()
    (other / "right02.png").write_bytes(b"not an image")
    with pytest.raises(FileExistsError):
        write_stereo_set(pinhole_pairs, other)
    assert sorted(p.name for p in other.iterdir()) == ["right02.png"]

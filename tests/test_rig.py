from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frogcli.errors import ArtefactError, DataError, OutputExistsError
from frogcli.geometry.calibration import StereoFit, essential_fundamental, project, rectify
from frogcli.geometry.rig import StereoRig
from frogcli.io.rig import read_rig, write_rig

K = np.array([[800.0, 0, 330], [0, 801, 245], [0, 0, 1]])


def _fit(distortion: str = "plumb_bob") -> StereoFit:
    D = {"plumb_bob": np.array([-0.2, 0.05, 0.001, -0.001, 0.0]),
         "equidistant": np.array([-0.02, 0.005, -0.001, 0.0002])}[distortion]
    R, _ = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))
    return StereoFit(distortion, K, D, K * [[1.01], [1.01], [1]], D * 0.9, R,
                     np.array([-0.12, 0.002, 0.001]), np.zeros((0, 3)), np.zeros((0, 3)),
                     np.zeros(0), 0.0)


def _rig(distortion: str = "plumb_bob") -> StereoRig:
    fit = _fit(distortion)
    R1, R2, P1, P2, Q, roi1, roi2 = rectify(fit, (640, 480), 0.0)
    E, F = essential_fundamental(fit)
    return StereoRig(model=fit.model, distortion=distortion, image_size=(640, 480), K1=fit.K1,
                     D1=fit.D1, K2=fit.K2, D2=fit.D2, R=fit.R, T=fit.T, E=E, F=F, R1=R1, R2=R2,
                     P1=P1, P2=P2, Q=Q, roi1=roi1, roi2=roi2, rms_stereo=0.2,
                     rectified_dy_rms=0.1, per_view_rms=np.array([0.1, 0.2]),
                     views_used=("left01.jpg", "left02.jpg"), views_rejected=("left03.jpg",),
                     board=(9, 6), square_size=0.025, corner_refinement="saddle:0.15:0.03")


def _assert_same(a: StereoRig, b: StereoRig) -> None:
    for key in ("K1", "D1", "K2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q",
                "per_view_rms"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=1e-12, atol=1e-12)
    for key in ("model", "distortion", "image_size", "roi1", "roi2", "views_used",
                "views_rejected", "board", "square_size", "rms_stereo", "rectified_dy_rms",
                "corner_refinement"):
        assert getattr(a, key) == getattr(b, key), key


@pytest.mark.parametrize("suffix", [".yaml", ".h5", ".xml"])
@pytest.mark.parametrize("distortion", ["plumb_bob", "equidistant"])
def test_round_trip(tmp_path: Path, suffix: str, distortion: str) -> None:
    rig = _rig(distortion)
    path = tmp_path / f"rig{suffix}"
    write_rig(path, rig)
    _assert_same(rig, read_rig(path))
    with pytest.raises(OutputExistsError):
        write_rig(path, rig)


def test_older_h5_rig_is_refused(tmp_path: Path) -> None:
    """One format per kind: an HDF5 rig older than RIG_FORMAT_VERSION is one line naming
    both versions and how to re-create it."""
    import h5py

    path = tmp_path / "rig.h5"
    write_rig(path, _rig())
    with h5py.File(path, "r+") as h5:
        h5.attrs["frog_format_version"] = 0
    with pytest.raises(ArtefactError, match=r"'stereo-rig' format version 0, this frog .* "
                                            r"reads version 1: re-create it with frog calibrate"):
        read_rig(path)


def test_yaml_is_plain_opencv(tmp_path: Path) -> None:
    """OpenCV users read the keys the issue names with cv2.FileStorage alone."""
    path = tmp_path / "rig.yaml"
    write_rig(path, _rig())
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    for key in ("K1", "D1", "K2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q"):
        assert fs.getNode(key).mat() is not None, key
    assert fs.getNode("model").string() == "pinhole"
    assert int(fs.getNode("image_width").real()) == 640
    assert fs.getNode("board").string() == "9x6"
    assert fs.getNode("views_rejected").at(0).string() == "left03.jpg"
    assert fs.getNode("per_view_rms").mat().shape == (2, 1)
    for key in ("rms_stereo", "rectified_dy_rms", "square_size", "views_used"):
        assert not fs.getNode(key).empty(), key
    fs.release()


def test_missing_key(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("K1", K)
    fs.release()
    with pytest.raises(DataError, match="lacks key"):
        read_rig(path)


def test_fundamental_matrix_constraint() -> None:
    """x_r^T F x_l = 0 for the undistorted projections of any 3-D point."""
    fit = replace(_fit(), D1=np.zeros(5), D2=np.zeros(5))
    _, F = essential_fundamental(fit)
    pts = np.random.default_rng(0).uniform([-1, -1, 2], [1, 1, 6], (50, 3))
    xl = project("plumb_bob", pts, np.zeros(3), np.zeros(3), fit.K1, fit.D1)
    xr = project("plumb_bob", pts, cv2.Rodrigues(fit.R)[0], fit.T, fit.K2, fit.D2)
    h = np.hstack
    residual = np.sum(h([xr, np.ones((50, 1))]) @ F * h([xl, np.ones((50, 1))]), axis=1)
    assert np.abs(residual).max() < 1e-6


@pytest.mark.parametrize("distortion", ["plumb_bob", "equidistant"])
@settings(max_examples=25, deadline=None)
@given(x=st.floats(-0.6, 0.6), y=st.floats(-0.4, 0.4), z=st.floats(1.0, 8.0))
def test_rectified_rows_agree_and_depth_returns(distortion: str, x: float, y: float,
                                                z: float) -> None:
    """A 3-D point seen by both cameras lands on the same rectified row, and Q maps its
    rectified disparity back to its depth."""
    rig = _rig(distortion)
    point = np.array([[x, y, z]])
    left = project(distortion, point, np.zeros(3), np.zeros(3), rig.K1, rig.D1)
    right = project(distortion, point, cv2.Rodrigues(rig.R)[0], rig.T, rig.K2, rig.D2)
    rl = rig.rectify_points(left, "left")[0]
    rr = rig.rectify_points(right, "right")[0]
    assert abs(rl[1] - rr[1]) < 1e-6
    X = rig.Q @ np.array([rl[0], rl[1], rl[0] - rr[0], 1.0])
    rect_point = rig.R1 @ point[0]
    np.testing.assert_allclose(X[:3] / X[3], rect_point, rtol=1e-6)


def test_rectification_maps_agree_with_points() -> None:
    """The written remap tables send a rectified pixel back to the raw pixel rectify_points
    came from (what `frog rectify` shows is what rectified_dy_rms measured)."""
    rig = _rig()
    mx, my, _, _ = rig.rectification_maps()
    raw = np.array([[100.5, 80.25], [320.0, 240.0], [600.0, 400.0]])
    rect = rig.rectify_points(raw, "left")
    for (u, v), (x, y) in zip(rect, raw, strict=True):
        iu, iv = round(float(u)), round(float(v))
        # Bilinear interpolation of the map at the exact rectified position.
        back_x = cv2.getRectSubPix(mx, (1, 1), (float(u), float(v)))[0, 0]
        back_y = cv2.getRectSubPix(my, (1, 1), (float(u), float(v)))[0, 0]
        assert 0 <= iu < 640 and 0 <= iv < 480
        assert abs(back_x - x) < 0.05 and abs(back_y - y) < 0.05

"""One lens model fitted to the chessboard corners of one or two cameras.

The board's corner points, projection through a camera, OpenCV's mono and stereo calibration
wrapped alike for the pinhole, rational and fisheye models (:class:`MonoFit`,
:class:`StereoFit`), board poses and the reprojection errors every later step scores with.
The ground floor of the package: choosing the corners and the lens model, rectifying and the
end-to-end calibration all build on these fits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.geometry.rig import DISTORTIONS

_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-10)


@dataclass(frozen=True)
class StereoFit:
    """A joint stereo fit of one lens model on a set of views.

    Attributes
    ----------
    distortion : str
        Lens model (see :data:`frogcli.geometry.rig.DISTORTIONS`).
    K1, D1, K2, D2, R, T : ndarray
        Intrinsics and extrinsics (``T`` in square units).
    rvecs, tvecs : (V, 3) float64
        Board pose in the left camera for each view.
    per_view_rms : (V,) float64
        RMS reprojection error over both images of each view (px).
    rms : float
        RMS over all points of both cameras (px), as ``cv2.stereoCalibrate`` reports it.
    """

    distortion: str
    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    rvecs: np.ndarray
    tvecs: np.ndarray
    per_view_rms: np.ndarray
    rms: float

    @property
    def model(self) -> str:
        return DISTORTIONS[self.distortion][0]


def board_object_points(board: tuple[int, int], square: float) -> np.ndarray:
    """Inner-corner coordinates ``(cols*rows, 3)`` float64 of a board, row-major, z = 0."""
    cols, rows = board
    grid = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(np.float64)
    return np.hstack([grid * square, np.zeros((len(grid), 1))])


def project(distortion: str, obj: np.ndarray, rvec: np.ndarray, tvec: np.ndarray,
            K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Project 3-D points ``(N, 3)`` through a camera; returns ``(N, 2)`` px."""
    rvec = np.asarray(rvec, np.float64).reshape(3, 1)
    tvec = np.asarray(tvec, np.float64).reshape(3, 1)
    if distortion == "equidistant":
        pts, _ = cv2.fisheye.projectPoints(obj.reshape(-1, 1, 3), rvec, tvec, K, D)
    else:
        pts, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    return pts.reshape(-1, 2)


def stereo_residuals(fit: StereoFit, obj: np.ndarray, left: Sequence[np.ndarray],
                     right: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per-point reprojection errors ``(V, N)`` in px of the left and right images."""
    err_l, err_r = [], []
    for i, (pl, pr) in enumerate(zip(left, right, strict=True)):
        proj_l = project(fit.distortion, obj, fit.rvecs[i], fit.tvecs[i], fit.K1, fit.D1)
        proj_r = project(fit.distortion, obj, *right_pose(fit, i), fit.K2, fit.D2)
        err_l.append(np.linalg.norm(proj_l - pl, axis=1))
        err_r.append(np.linalg.norm(proj_r - pr, axis=1))
    return np.array(err_l), np.array(err_r)


def calibrate_mono(distortion: str, obj: np.ndarray, points: Sequence[np.ndarray],
                   size: tuple[int, int]
                   ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
    """Calibrate one camera.

    Returns
    -------
    K : (3, 3), D : (n,), rms : float (px), rvecs, tvecs : (V, 3)
        Intrinsics, RMS error and the board pose of every view.
    """
    if distortion == "equidistant":
        objs = [obj.reshape(1, -1, 3)] * len(points)
        imgs = [p.reshape(1, -1, 2) for p in points]
        flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
        try:
            rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
                objs, imgs, size, None, None, flags=flags | cv2.fisheye.CALIB_CHECK_COND,
                criteria=_CRITERIA)
        except cv2.error:
            # CHECK_COND rejects ill-conditioned views by raising; without it the solver still
            # converges on reasonable data and the joint fit and rejection handle the rest.
            rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(objs, imgs, size, None, None,
                                                            flags=flags, criteria=_CRITERIA)
        return K, D.reshape(-1), float(rms), _stack(rvecs), _stack(tvecs)
    objs32 = [obj.astype(np.float32)] * len(points)
    imgs32 = [p.astype(np.float32).reshape(-1, 1, 2) for p in points]
    K0 = cv2.initCameraMatrix2D(objs32, imgs32, size)
    rms, K, D, rvecs, tvecs = cv2.calibrateCamera(objs32, imgs32, size, K0, None,
                                                  flags=cv2.CALIB_USE_INTRINSIC_GUESS,
                                                  criteria=_CRITERIA)
    if distortion == "rational":
        # From scratch the rational model can diverge on wide-angle lenses; started from the
        # five-coefficient solution it converges.
        D8 = np.zeros(8)
        D8[:5] = D.reshape(-1)[:5]
        rms, K, D, rvecs, tvecs = cv2.calibrateCamera(objs32, imgs32, size, K, D8,
                                                      flags=cv2.CALIB_RATIONAL_MODEL
                                                      | cv2.CALIB_USE_INTRINSIC_GUESS,
                                                      criteria=_CRITERIA)
    n = 8 if distortion == "rational" else 5
    return K, D.reshape(-1)[:n], float(rms), _stack(rvecs), _stack(tvecs)


def _stack(vectors: Sequence[np.ndarray]) -> np.ndarray:
    return np.array([np.asarray(v, np.float64).reshape(3) for v in vectors])


@dataclass(frozen=True)
class MonoFit:
    """A fit of one lens model to one camera: as :class:`StereoFit`, for a single camera."""

    distortion: str
    K: np.ndarray
    D: np.ndarray
    rvecs: np.ndarray
    tvecs: np.ndarray
    per_view_rms: np.ndarray
    rms: float

    @property
    def model(self) -> str:
        return DISTORTIONS[self.distortion][0]


def fit_mono(distortion: str, obj: np.ndarray, points: Sequence[np.ndarray],
             size: tuple[int, int]) -> MonoFit:
    """Fit one lens model to one camera (as :func:`fit_stereo` for one camera).

    Raises
    ------
    DataError
        The optimiser fails (too few or degenerate views).
    """
    try:
        K, D, _, rvecs, tvecs = calibrate_mono(distortion, obj, points, size)
    except cv2.error as exc:
        raise _fit_failed(distortion, len(points), exc) from None
    err = np.array([np.linalg.norm(project(distortion, obj, rvecs[i], tvecs[i], K, D) - pts,
                                   axis=1) for i, pts in enumerate(points)])
    return MonoFit(distortion, K, D, rvecs, tvecs, np.sqrt(np.mean(err**2, axis=1)),
                   float(np.sqrt(np.mean(err**2))))


def _fit_failed(distortion: str, views: int, exc: cv2.error) -> DataError:
    message = str(exc).strip().splitlines()[-1] if str(exc).strip() else "cv2.error"
    return DataError(f"the {distortion} calibration failed on {views} views ({message}): add "
                     "views with the board tilted and in the image corners")


def fit_stereo(distortion: str, obj: np.ndarray, left: Sequence[np.ndarray],
               right: Sequence[np.ndarray], size: tuple[int, int]) -> StereoFit:
    """Fit one lens model jointly to both cameras (see the module docstring).

    Parameters
    ----------
    distortion : {"plumb_bob", "rational", "equidistant"}
    obj : (N, 3) float64
        Board corner coordinates (square units).
    left, right : sequences of (N, 2) float64
        Corner pixels per view, same order as ``obj``.
    size : (int, int)
        ``(width, height)`` px.

    Raises
    ------
    DataError
        The optimiser fails (too few or degenerate views).
    """
    try:
        K1, D1, *_ = calibrate_mono(distortion, obj, left, size)
        K2, D2, *_ = calibrate_mono(distortion, obj, right, size)
        if distortion == "equidistant":
            fit = _fit_fisheye_stereo(obj, left, right, size, K1, D1, K2, D2)
        else:
            fit = _fit_pinhole_stereo(distortion, obj, left, right, size, K1, D1, K2, D2)
    except cv2.error as exc:
        raise _fit_failed(distortion, len(left), exc) from None
    err_l, err_r = stereo_residuals(fit, obj, left, right)
    per_view = np.sqrt((np.mean(err_l**2, axis=1) + np.mean(err_r**2, axis=1)) / 2)
    rms = float(np.sqrt((np.sum(err_l**2) + np.sum(err_r**2)) / (err_l.size + err_r.size)))
    return replace(fit, per_view_rms=per_view, rms=rms)


def _fit_pinhole_stereo(distortion: str, obj: np.ndarray, left: Sequence[np.ndarray],
                        right: Sequence[np.ndarray], size: tuple[int, int], K1: np.ndarray,
                        D1: np.ndarray, K2: np.ndarray, D2: np.ndarray) -> StereoFit:
    objs32 = [obj.astype(np.float32)] * len(left)
    l32 = [p.astype(np.float32).reshape(-1, 1, 2) for p in left]
    r32 = [p.astype(np.float32).reshape(-1, 1, 2) for p in right]
    flags = cv2.CALIB_USE_INTRINSIC_GUESS
    if distortion == "rational":
        flags |= cv2.CALIB_RATIONAL_MODEL
    out = cv2.stereoCalibrateExtended(objs32, l32, r32, K1.copy(), D1.copy(), K2.copy(),
                                      D2.copy(), size, None, None, flags=flags,
                                      criteria=_CRITERIA)
    _, K1, D1, K2, D2, R, T, _, _, rvecs, tvecs, _ = out
    n = 8 if distortion == "rational" else 5
    return StereoFit(distortion, K1, D1.reshape(-1)[:n], K2, D2.reshape(-1)[:n], R,
                     T.reshape(3), np.array([r.reshape(3) for r in rvecs]),
                     np.array([t.reshape(3) for t in tvecs]), np.zeros(0), float("nan"))


def _fit_fisheye_stereo(obj: np.ndarray, left: Sequence[np.ndarray],
                        right: Sequence[np.ndarray], size: tuple[int, int], K1: np.ndarray,
                        D1: np.ndarray, K2: np.ndarray, D2: np.ndarray) -> StereoFit:
    objs = [obj.reshape(1, -1, 3)] * len(left)
    l64 = [p.reshape(1, -1, 2) for p in left]
    r64 = [p.reshape(1, -1, 2) for p in right]
    base = cv2.fisheye.CALIB_FIX_SKEW
    attempts = (base | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS,
                base | cv2.fisheye.CALIB_FIX_INTRINSIC)
    last: cv2.error | None = None
    for flags in attempts:
        try:
            out = cv2.fisheye.stereoCalibrate(objs, l64, r64, K1.copy(), D1.copy(), K2.copy(),
                                              D2.copy(), size, flags=flags, criteria=_CRITERIA)
        except cv2.error as exc:
            last = exc
            continue
        _, k1, d1, k2, d2, R, T, rvecs, tvecs = out
        return StereoFit("equidistant", k1, d1.reshape(-1), k2, d2.reshape(-1), R,
                         T.reshape(3), np.array([np.asarray(r).reshape(3) for r in rvecs]),
                         np.array([np.asarray(t).reshape(3) for t in tvecs]), np.zeros(0),
                         float("nan"))
    assert last is not None
    raise last


def board_pose(distortion: str, obj: np.ndarray, points: np.ndarray, K: np.ndarray,
               D: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Board pose ``(rvec (3,), tvec (3,))`` from one view with the intrinsics fixed.

    Returns ``None`` when PnP fails.
    """
    if distortion == "equidistant":
        ok, rvec, tvec = cv2.fisheye.solvePnP(obj.reshape(-1, 1, 3), points.reshape(-1, 1, 2),
                                              K, D)
    else:
        ok, rvec, tvec = cv2.solvePnP(obj, points, K, D, flags=cv2.SOLVEPNP_ITERATIVE)
        if ok:
            rvec, tvec = cv2.solvePnPRefineLM(obj, points, K, D, rvec, tvec)
    return (rvec.reshape(3), tvec.reshape(3)) if ok else None


def right_pose(fit: StereoFit, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Board pose ``(rvec, tvec)`` of view ``i`` in the right camera."""
    rot_l, _ = cv2.Rodrigues(fit.rvecs[i].reshape(3, 1))
    rvec, _ = cv2.Rodrigues(fit.R @ rot_l)
    return rvec.reshape(3), fit.R @ fit.tvecs[i].reshape(3) + fit.T.reshape(3)


def mono_rms(distortion: str, obj: np.ndarray, views: Sequence[Sequence[np.ndarray]],
              size: tuple[int, int]) -> float:
    """Combined mono reprojection error of every camera (``inf`` when a fit fails): how well
    one lens model explains a set of corners, to compare corner sets under equal freedom."""
    try:
        return float(np.linalg.norm([calibrate_mono(distortion, obj, points, size)[2]
                                     for points in views]))
    except cv2.error:
        return float("inf")


def essential_fundamental(fit: StereoFit) -> tuple[np.ndarray, np.ndarray]:
    """Essential ``E = [T]x R`` and fundamental ``F = K2^-T E K1^-1`` (normalised, F[2,2]=1)."""
    t = fit.T.reshape(3)
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    E = tx @ fit.R
    F = np.linalg.inv(fit.K2).T @ E @ np.linalg.inv(fit.K1)
    if abs(F[2, 2]) > 1e-12:
        F = F / F[2, 2]
    return E, F

"""Stereo and single-camera calibration from chessboard corners.

The camera model is chosen by cross-validation: each candidate lens model is fitted on some
views and scored by the reprojection error of the views left out (their board pose re-estimated
with the intrinsics fixed), so a model with more coefficients wins only when it predicts unseen
views better. The chosen model is then fitted jointly on all views (both cameras' intrinsics,
the stereo extrinsics and every board pose, by ``stereoCalibrate`` seeded with the mono
solutions), views whose error is far above the rest are dropped and named, and the fit repeats.
A single camera goes through the same steps (:func:`calibrate_camera`), with its pinhole camera
(:func:`pinhole_camera`, by the rule of the rectification) instead of a rectification.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.corners import PairCorners, ViewCorners, parse_refinement, refine_corners
from frogcli.geometry.ground import GroundCamera
from frogcli.geometry.rig import DISTORTIONS, StereoRig, rectify_points

Distortion = Literal["plumb_bob", "rational", "equidistant"]
MODEL_NAMES = {"pinhole": "plumb_bob", "rational": "rational", "fisheye": "equidistant"}
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-10)
# Preferred first: within the tolerance of the best held-out error the earlier one wins. The
# five-coefficient pinhole is the common case, fisheye has the fewest coefficients of the rest.
_SIMPLICITY = ("plumb_bob", "equidistant", "rational")


@dataclass(frozen=True)
class CornerConfig:
    """Corner detection."""

    use_sb: bool = True
    fallback: bool = True
    workers: int = 2
    # Corner refinements tried (see frogcli.geometry.corners.refine_corners: window and blur
    # are fractions of the square size); the corners the lens models fit best win.
    refinements: tuple[str, ...] = (
        "detector", "subpix:0.15", "subpix:0.25", "subpix:0.35", "subpix:0.5",
        "saddle:0.1:0.03", "saddle:0.15:0.03", "saddle:0.25:0.03")
    # Re-locate corners in a fronto-parallel view of the board (Datta et al. 2009), sampled
    # at frontal_px_per_square, with each of these refinements; the best is kept when it
    # lowers the stereo reprojection error.
    frontal_refinement: bool = True
    frontal_px_per_square: int = 60
    frontal_refinements: tuple[str, ...] = (
        "subpix:0.3", "subpix:0.4", "subpix:0.3:0.033", "subpix:0.4:0.033",
        "saddle:0.15:0.03", "saddle:0.25:0.03")


@dataclass(frozen=True)
class ModelConfig:
    """Choice of the lens model."""

    candidates: tuple[str, ...] = ("pinhole", "rational", "fisheye")
    cv_folds: int = 5
    # A more complex model must beat a simpler one's held-out error by this fraction.
    simpler_tolerance: float = 0.03


@dataclass(frozen=True)
class RejectConfig:
    """Dropping views whose error is far above the rest."""

    max_ratio: float = 3.0
    mad_factor: float = 6.0
    max_fraction: float = 0.25
    min_views: int = 5
    rounds: int = 3


@dataclass(frozen=True)
class RectifyConfig:
    """Stereo rectification."""

    # 0: every rectified pixel is valid (zoomed in); 1: every source pixel is kept.
    alpha: float = 0.0


@dataclass(frozen=True)
class CalibrateConfig:
    """Everything ``frog calibrate`` can be configured with (``configs/calibrate.yaml``)."""

    corners: CornerConfig = field(default_factory=CornerConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    reject: RejectConfig = field(default_factory=RejectConfig)
    rectify: RectifyConfig = field(default_factory=RectifyConfig)

    def __post_init__(self) -> None:
        for name in self.model.candidates:
            if name not in MODEL_NAMES:
                raise ConfigError(f"model.candidates: unknown model {name!r} "
                                 f"(choose from {', '.join(MODEL_NAMES)})")
        if not self.model.candidates:
            raise ConfigError("model.candidates must name at least one model")
        if not self.corners.refinements:
            raise ConfigError("corners.refinements must name at least one refinement")
        for spec in (*self.corners.refinements, *self.corners.frontal_refinements):
            try:
                parse_refinement(spec)
            except ValueError as exc:
                raise ConfigError(f"corners: {exc}") from None
        if self.model.cv_folds < 2:
            raise ConfigError("model.cv_folds must be at least 2")
        if not -1.0 <= self.rectify.alpha <= 1.0:
            raise ConfigError(f"rectify.alpha {self.rectify.alpha}: must be in [-1, 1] "
                              "(0 keeps valid pixels only, 1 keeps all)")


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


@dataclass(frozen=True)
class CalibrationResult:
    """What ``calibrate_stereo`` found: the rig, and how it got there."""

    rig: StereoRig
    fit: StereoFit
    cv_errors: dict[str, float]
    rejected: dict[str, float]
    pairs_found: int
    pairs_total: int
    flipped: tuple[str, ...]
    not_found: tuple[str, ...]
    refinement: str = "detector"
    frontal: str = ""
    skipped_models: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class CameraCalibrationResult:
    """What ``calibrate_camera`` found: the camera, and how it got there."""

    camera: MonoCamera
    fit: MonoFit
    cv_errors: dict[str, float]
    rejected: dict[str, float]
    views_found: int
    views_total: int
    not_found: tuple[str, ...]
    refinement: str = "detector"
    frontal: str = ""
    skipped_models: dict[str, str] = field(default_factory=dict)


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


def held_out_error(distortion: str, obj: np.ndarray, train: Sequence[np.ndarray],
                   test: Sequence[np.ndarray], size: tuple[int, int]) -> np.ndarray:
    """Squared reprojection errors of ``test`` views with intrinsics fitted on ``train``.

    Each held-out view's board pose is re-estimated (PnP, intrinsics fixed), so the error
    measures how well the lens model predicts the image of an unseen pose.
    """
    K, D, *_ = calibrate_mono(distortion, obj, train, size)
    errors = []
    for pts in test:
        pose = board_pose(distortion, obj, pts, K, D)
        if pose is None:
            errors.append(np.full(len(obj), 1e12))
            continue
        squared = np.sum((project(distortion, obj, *pose, K, D) - pts) ** 2, axis=1)
        errors.append(np.where(np.isfinite(squared), squared, 1e12))
    return np.concatenate(errors)


def cross_validate(distortion: str, obj: np.ndarray, views: Sequence[Sequence[np.ndarray]],
                   size: tuple[int, int], folds: int) -> float:
    """Held-out RMS reprojection error (px) of a lens model, ``folds``-fold over views.

    ``views`` holds one sequence of ``(N, 2)`` corner arrays per camera; each camera is
    cross-validated on its own and the squared errors pooled.
    """
    squared = []
    for points in views:
        n = len(points)
        k = min(folds, n)
        index = np.arange(n)
        for fold in range(k):
            test = index % k == fold
            train_pts = [points[i] for i in index[~test]]
            test_pts = [points[i] for i in index[test]]
            try:
                squared.append(held_out_error(distortion, obj, train_pts, test_pts, size))
            except cv2.error:
                squared.append(np.full(len(test_pts) * len(obj), 1e12))
    return float(np.sqrt(np.mean(np.concatenate(squared))))


def choose_model(cv_errors: dict[str, float], tolerance: float) -> str:
    """The preferred lens model whose held-out error is within ``tolerance`` of the best."""
    best = min(cv_errors.values())
    for name in _SIMPLICITY:
        if name in cv_errors and cv_errors[name] <= best * (1 + tolerance):
            return name
    return min(cv_errors, key=cv_errors.__getitem__)


def rank_models(cv_errors: dict[str, float], tolerance: float) -> list[str]:
    """:func:`choose_model`'s pick first, then the others by held-out error."""
    first = choose_model(cv_errors, tolerance)
    return [first, *sorted((m for m in cv_errors if m != first), key=cv_errors.__getitem__)]


def frontal_refine(gray: np.ndarray, distortion: str, obj: np.ndarray, board: tuple[int, int],
                   square: float, K: np.ndarray, D: np.ndarray, rvec: np.ndarray,
                   tvec: np.ndarray, px_per_square: int = 60,
                   refinement: str = "subpix:0.3") -> np.ndarray | None:
    """Re-locate the corners of one view in a fronto-parallel image of the board.

    The image is resampled onto the board plane through the current calibration, where every
    corner is an undistorted, unforeshortened saddle; ``cornerSubPix`` finds it there without
    perspective or lens bias, and the result is projected back (Datta, Kim and Kanade,
    "Accurate camera calibration using iterative refinement of control points", 2009).

    Returns
    -------
    (N, 2) float64 refined image corners, or ``None`` when the refinement moved a corner by
    more than half a square (the calibration is too far off to trust the resampling).
    """
    cols, rows = board
    width, height = (cols + 1) * px_per_square, (rows + 1) * px_per_square
    # The board-to-image map is smooth: project a grid every `step` px and interpolate it
    # bilinearly (exact at the grid nodes), 16x fewer projections than pixel by pixel.
    step = 4
    uc, vc = np.meshgrid(np.arange(0, width + step, step, dtype=np.float64),
                         np.arange(0, height + step, step, dtype=np.float64))
    plane = np.stack([(uc.ravel() / px_per_square - 1) * square,
                      (vc.ravel() / px_per_square - 1) * square, np.zeros(uc.size)], axis=1)
    coarse = project(distortion, plane, rvec, tvec, K, D).reshape(*uc.shape, 2)
    u, v = np.meshgrid(np.arange(width, dtype=np.float32) / step,
                       np.arange(height, dtype=np.float32) / step)
    maps = cv2.remap(coarse.astype(np.float32), u, v, cv2.INTER_LINEAR)
    frontal = cv2.remap(gray, np.ascontiguousarray(maps[..., 0]),
                        np.ascontiguousarray(maps[..., 1]), cv2.INTER_CUBIC,
                        borderMode=cv2.BORDER_REPLICATE)
    start = (obj[:, :2] / square + 1) * px_per_square
    found = refine_corners(frontal, start, board, refinement)
    if np.abs(found - start).max() > 0.5 * px_per_square:
        return None
    on_board = np.hstack([(found / px_per_square - 1) * square, np.zeros((len(found), 1))])
    return project(distortion, on_board, rvec, tvec, K, D)


def right_pose(fit: StereoFit, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Board pose ``(rvec, tvec)`` of view ``i`` in the right camera."""
    rot_l, _ = cv2.Rodrigues(fit.rvecs[i].reshape(3, 1))
    rvec, _ = cv2.Rodrigues(fit.R @ rot_l)
    return rvec.reshape(3), fit.R @ fit.tvecs[i].reshape(3) + fit.T.reshape(3)


def reject_views(per_view_rms: np.ndarray, config: RejectConfig) -> np.ndarray:
    """Boolean mask of views to drop: far above the median, at most ``max_fraction`` of them."""
    rms = np.asarray(per_view_rms, dtype=np.float64)
    median = float(np.median(rms))
    mad = float(np.median(np.abs(rms - median))) * 1.4826
    limit = max(config.max_ratio * median, median + config.mad_factor * mad)
    worst_first = np.argsort(-rms)
    budget = min(int(config.max_fraction * len(rms)), len(rms) - config.min_views)
    drop = np.zeros(len(rms), dtype=bool)
    for i in worst_first[:max(budget, 0)]:
        if rms[i] > limit:
            drop[i] = True
    return drop


def rectify(fit: StereoFit, size: tuple[int, int], alpha: float
            ) -> tuple[np.ndarray, ...]:
    """Rectification ``R1, R2, P1, P2, Q, roi1, roi2`` of a fit (OpenCV conventions).

    The rotations come from ``cv2.stereoRectify`` (they depend only on ``R`` and ``T``). The
    projections are computed here, for every lens model alike, from where the image borders
    land after exact (iterated) undistortion (:func:`rectified_projections`): OpenCV's own
    (``cv2.stereoRectify`` undistorts the border with five iterations,
    ``cv2.fisheye.stereoRectify`` has its own rule) agree with it on mild lenses but can
    collapse or explode the focal length under strong distortion (seen here: 0.0013 px and
    2527 px for cameras of 530 and 710 px), and the rectified camera should not depend on
    which lens model won. Raises :class:`DataError` if the result is degenerate.
    """
    R1, R2, *_ = cv2.stereoRectify(fit.K1, None, fit.K2, None, size, fit.R,
                                   fit.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY,
                                   alpha=alpha)
    P1, P2, Q = rectified_projections(fit, size, R1, R2, alpha)
    if is_degenerate_projection(P1, fit.K1):
        raise DataError(f"the rectified focal length {P1[0, 0]:.4g} px is implausible for a "
                        f"camera of {fit.K1[0, 0]:.4g} px: add views covering the whole image, "
                        "or try --alpha 0.5")
    roi1 = valid_roi(fit, size, (R1, R2, P1, P2), "left")
    roi2 = valid_roi(fit, size, (R1, R2, P1, P2), "right")
    return R1, R2, P1, P2, Q, roi1, roi2


def is_degenerate_projection(P: np.ndarray, K: np.ndarray) -> bool:
    """Whether a rectified projection's focal length is implausibly far from the camera's.

    A collapsed focal length maps every point to nearly one row, which makes the rectified
    y error look tiny while the rectification is useless.
    """
    ratio = float(P[0, 0]) / float(K[0, 0])
    return not (0.2 <= ratio <= 5.0) or not np.isfinite(P).all()


def _border_points(size: tuple[int, int], n: int = 64) -> dict[str, np.ndarray]:
    w, h = size
    t = np.linspace(0.0, 1.0, n)
    xs, ys = t * (w - 1), t * (h - 1)
    return {"top": np.c_[xs, np.zeros(n)], "bottom": np.c_[xs, np.full(n, h - 1.0)],
            "left": np.c_[np.zeros(n), ys], "right": np.c_[np.full(n, w - 1.0), ys]}


def rectified_projections(fit: StereoFit, size: tuple[int, int], R1: np.ndarray,
                          R2: np.ndarray, alpha: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shared rectified camera ``P1, P2, Q`` from where both images' borders land.

    Border pixels of each raw image are undistorted into the rectified, normalised frame
    (:func:`undistorted_extent`); the box inside both cameras' borders and the box around
    them give the camera (:func:`projection_for_extent`).
    """
    inner = [-np.inf, -np.inf, np.inf, np.inf]   # x0, y0, x1, y1
    outer = [np.inf, np.inf, -np.inf, -np.inf]
    for K, D, Rr in ((fit.K1, fit.D1, R1), (fit.K2, fit.D2, R2)):
        cam_inner, cam_outer = undistorted_extent(fit.distortion, K, D, Rr, size)
        inner = [max(inner[0], cam_inner[0]), max(inner[1], cam_inner[1]),
                 min(inner[2], cam_inner[2]), min(inner[3], cam_inner[3])]
        outer = [min(outer[0], cam_outer[0]), min(outer[1], cam_outer[1]),
                 max(outer[2], cam_outer[2]), max(outer[3], cam_outer[3])]
    f, cx, cy = projection_for_extent(inner, outer, size, alpha)
    P1 = np.array([[f, 0, cx, 0], [0, f, cy, 0], [0, 0, 1, 0]], dtype=np.float64)
    # After rectification the baseline lies along x: T_rect = R2 @ T (for the right camera).
    tx = float((R2 @ fit.T.reshape(3))[0])
    P2 = P1.copy()
    P2[0, 3] = f * tx
    Q = np.array([[1, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, -1 / tx, 0]],
                 dtype=np.float64)
    return P1, P2, Q


def undistorted_extent(distortion: str, K: np.ndarray, D: np.ndarray, Rr: np.ndarray,
                       size: tuple[int, int]) -> tuple[list[float], list[float]]:
    """Where the border of a raw image lands after exact undistortion and rotation ``Rr``.

    Returns
    -------
    inner, outer : [x0, y0, x1, y1]
        In normalised coordinates: the box inside the undistorted border and the box around
        it. Rays beyond ~80° off axis (fisheye) are clipped since a pinhole cannot show them.

    Raises
    ------
    DataError
        The lens model cannot be inverted along a whole border.
    """
    model = DISTORTIONS[distortion][0]
    limit = np.tan(np.deg2rad(80.0))
    edges = {}
    for name, pts in _border_points(size).items():
        norm = rectify_points(model, pts, K, D, Rr, np.eye(3))
        # Beyond the range where the lens polynomial is invertible the undistortion fails
        # (OpenCV marks such points with -1e6) or folds back; keep border points whose
        # ray projects back onto them.
        rays = np.hstack([norm, np.ones((len(norm), 1))]) @ Rr  # rectified -> camera
        with np.errstate(all="ignore"):
            back = project(distortion, rays, np.zeros(3), np.zeros(3), K, D)
            ok = (np.isfinite(norm).all(axis=1) & (np.abs(norm) < 1e4).all(axis=1)
                  & (rays[:, 2] > 0) & (np.linalg.norm(back - pts, axis=1) < 0.5))
        edges[name] = np.clip(norm[ok], -limit, limit)
    if any(len(e) == 0 for e in edges.values()):
        raise DataError("the lens model cannot be inverted along a whole image border: "
                        "add views with the board near the image edges")
    inner = [edges["left"][:, 0].max(), edges["top"][:, 1].max(),
             edges["right"][:, 0].min(), edges["bottom"][:, 1].min()]
    every = np.vstack(list(edges.values()))
    outer = [every[:, 0].min(), every[:, 1].min(), every[:, 0].max(), every[:, 1].max()]
    return [float(x) for x in inner], [float(x) for x in outer]


def projection_for_extent(inner: Sequence[float], outer: Sequence[float],
                          size: tuple[int, int], alpha: float) -> tuple[float, float, float]:
    """Focal length and principal point ``(f, cx, cy)`` (px) of an ideal camera of ``size``.

    ``alpha = 0`` scales so that the ``inner`` box fills the image (every pixel valid);
    ``alpha = 1`` so that the ``outer`` box fits (every source pixel kept); values between
    interpolate the scale, as ``cv2.stereoRectify`` does.
    """
    w, h = size
    if inner[2] <= inner[0] or inner[3] <= inner[1]:
        inner = outer
    s_in = max((w - 1) / (inner[2] - inner[0]), (h - 1) / (inner[3] - inner[1]))
    s_out = min((w - 1) / (outer[2] - outer[0]), (h - 1) / (outer[3] - outer[1]))
    a = float(np.clip(alpha, 0.0, 1.0)) if alpha >= 0 else 0.0
    f = s_in * (1 - a) + s_out * a
    centre = np.array([(inner[0] + inner[2]) / 2, (inner[1] + inner[3]) / 2]) * (1 - a) + \
        np.array([(outer[0] + outer[2]) / 2, (outer[1] + outer[3]) / 2]) * a
    return float(f), float((w - 1) / 2 - f * centre[0]), float((h - 1) / 2 - f * centre[1])


def pinhole_camera(distortion: str, K: np.ndarray, D: np.ndarray, size: tuple[int, int],
                   alpha: float = 0.0) -> GroundCamera:
    """The ideal pinhole camera a single camera's images are undistorted to.

    Chosen by the rule of the stereo rectification (:func:`rectified_projections`) with no
    rotation: square pixels, the raw image's size, and at ``alpha = 0`` every pinhole pixel
    sees the raw image (no black border for a detector to find edges in). OpenCV's
    ``getOptimalNewCameraMatrix`` is not used: it undistorts the border with five iterations
    and has collapsed or exploded the focal length of strong lenses here (see
    :func:`rectify`).

    Raises
    ------
    DataError
        The lens cannot be inverted along a border, or the focal length is implausible.
    """
    f, cx, cy = projection_for_extent(*undistorted_extent(distortion, K, D, np.eye(3), size),
                                      size, alpha)
    P = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1]])
    if is_degenerate_projection(P, K):
        raise DataError(f"the pinhole focal length {f:.4g} px is implausible for a camera of "
                        f"{K[0, 0]:.4g} px: add views covering the whole image, or try "
                        "--alpha 0.5")
    return GroundCamera(f, cx, cy, 0.0, int(size[0]), int(size[1]))


def valid_roi(fit: StereoFit, size: tuple[int, int], rect: tuple[np.ndarray, ...],
              side: str) -> tuple[int, int, int, int]:
    """Largest centred rectangle of a rectified image whose pixels all map inside the source."""
    R1, R2, P1, P2 = rect
    K, D, Rr, P = ((fit.K1, fit.D1, R1, P1) if side == "left" else (fit.K2, fit.D2, R2, P2))
    init = (cv2.fisheye.initUndistortRectifyMap if fit.distortion == "equidistant"
            else cv2.initUndistortRectifyMap)
    mx, my = init(K, D, Rr, P, size, cv2.CV_32FC1)
    w, h = size
    valid = (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)
    x0, y0, x1, y1 = 0, 0, w - 1, h - 1
    while x0 < x1 and y0 < y1:
        edges = {"top": valid[y0, x0:x1 + 1].all(), "bottom": valid[y1, x0:x1 + 1].all(),
                 "left": valid[y0:y1 + 1, x0].all(), "right": valid[y0:y1 + 1, x1].all()}
        if all(edges.values()):
            return (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
        if not edges["top"]:
            y0 += 1
        if not edges["bottom"]:
            y1 -= 1
        if not edges["left"]:
            x0 += 1
        if not edges["right"]:
            x1 -= 1
    return (0, 0, 0, 0)


def rectified_dy(rig: StereoRig, left: Sequence[np.ndarray], right: Sequence[np.ndarray]
                 ) -> np.ndarray:
    """``y_left - y_right`` (px) of every corner after undistortion and rectification."""
    dys = []
    for pl, pr in zip(left, right, strict=True):
        yl = rectify_points(rig.model, pl, rig.K1, rig.D1, rig.R1, rig.P1)[:, 1]
        yr = rectify_points(rig.model, pr, rig.K2, rig.D2, rig.R2, rig.P2)[:, 1]
        dys.append(yl - yr)
    return np.concatenate(dys) if dys else np.zeros(0)


def calibrate_stereo(corners: Sequence[PairCorners], board: tuple[int, int], square: float,
                     config: CalibrateConfig,
                     progress: Callable[[str, int, int], None] | None = None
                     ) -> CalibrationResult:
    """Calibrate a stereo rig from detected corners.

    Steps: refine the corners with each refinement of the config and keep the set the lens
    models fit best; choose the lens model by cross-validation over views; fit it jointly,
    dropping views far above the rest; re-locate corners fronto-parallel and refit when that
    lowers the error; rectify. A model whose fit or rectification fails yields to the next
    in the ranking (recorded in ``skipped_models``).

    Parameters
    ----------
    corners : sequence of PairCorners
        Detection results of every pair (pairs without the board in both images are skipped);
        the grey images must be attached for refinement.
    board : (int, int)
        Inner corners ``(cols, rows)``.
    square : float
        Side of a square; ``T`` and the baseline come out in its unit.
    config : CalibrateConfig
    progress : callable, optional
        ``progress(stage, done, total)``.

    Raises
    ------
    DataError
        Fewer than three usable pairs, or the optimiser fails.
    """
    usable = [c for c in corners if c.ok]
    not_found = tuple(c.name for c in corners if not c.ok)
    if len(usable) < 3:
        raise DataError(f"the {board[0]}x{board[1]} board was found in both images of only "
                        f"{len(usable)} of {len(corners)} pairs; at least 3 are needed: check "
                        "--board (inner corners) and add pairs")
    size = usable[0].size
    obj = board_object_points(board, square)
    names = [c.name for c in usable]
    report = _reporter(progress)
    images = ([c.left_image for c in usable], [c.right_image for c in usable])
    refinement, (left, right) = choose_corners(
        images, ([c.left for c in usable], [c.right for c in usable]), board, obj, size,
        config, report)
    cv_errors, ranking = choose_lens_model(obj, (left, right), size, config, report)
    total = config.reject.rounds + 2

    def attempt(chosen: str) -> tuple:
        return _fit_stereo_model(chosen, images, obj, board, square, left, right, names, size,
                                 config, lambda done: report("fitting", done, total))

    (fit, keep, rejected, left, right, frontal, rectification), skipped = _first_fitting(
        ranking, attempt)
    report("fitting", total, total)
    R1, R2, P1, P2, Q, roi1, roi2 = rectification
    E, F = essential_fundamental(fit)
    used_left = [p for p, k in zip(left, keep, strict=True) if k]
    used_right = [p for p, k in zip(right, keep, strict=True) if k]
    rig = StereoRig(model=fit.model, distortion=fit.distortion, image_size=size,
                    K1=fit.K1, D1=fit.D1, K2=fit.K2, D2=fit.D2, R=fit.R, T=fit.T, E=E, F=F,
                    R1=R1, R2=R2, P1=P1, P2=P2, Q=Q, roi1=roi1, roi2=roi2,
                    alpha=config.rectify.alpha, rms_stereo=fit.rms,
                    per_view_rms=fit.per_view_rms,
                    views_used=tuple(n for n, k in zip(names, keep, strict=True) if k),
                    views_rejected=tuple(rejected), board=board, square_size=square,
                    corner_refinement=refinement)
    dy = rectified_dy(rig, used_left, used_right)
    rig = replace(rig, rectified_dy_rms=float(np.sqrt(np.mean(dy**2))))
    return CalibrationResult(rig=rig, fit=fit, cv_errors=cv_errors, rejected=rejected,
                             pairs_found=len(usable), pairs_total=len(corners),
                             flipped=tuple(c.name for c in usable if c.flipped),
                             not_found=not_found, refinement=refinement, frontal=frontal,
                             skipped_models=skipped)


def calibrate_camera(corners: Sequence[ViewCorners], board: tuple[int, int], square: float,
                     config: CalibrateConfig,
                     progress: Callable[[str, int, int], None] | None = None
                     ) -> CameraCalibrationResult:
    """Calibrate a single camera from detected corners.

    The steps of :func:`calibrate_stereo` for one camera (corner refinement and lens model
    chosen from the data, views far above the rest dropped, fronto-parallel corners when they
    lower the error); instead of the rectification, the pinhole camera of
    :func:`pinhole_camera` at ``config.rectify.alpha``.

    Parameters
    ----------
    corners : sequence of ViewCorners
        Detection results of every image (images without the board are skipped), the grey
        images attached.
    board : (int, int)
        Inner corners ``(cols, rows)``.
    square : float
        Side of a square (m).
    config : CalibrateConfig
    progress : callable, optional
        ``progress(stage, done, total)``.

    Raises
    ------
    DataError
        Fewer than three usable images, or the optimiser fails.
    """
    usable = [c for c in corners if c.ok]
    if len(usable) < 3:
        raise DataError(f"the {board[0]}x{board[1]} board was found in only {len(usable)} of "
                        f"{len(corners)} images; at least 3 are needed: check --board (inner "
                        "corners) and add images")
    size = usable[0].size
    obj = board_object_points(board, square)
    names = [c.name for c in usable]
    report = _reporter(progress)
    images = ([c.image for c in usable],)
    refinement, (points,) = choose_corners(images, ([c.points for c in usable],), board, obj,
                                           size, config, report)
    cv_errors, ranking = choose_lens_model(obj, (points,), size, config, report)
    total = config.reject.rounds + 2

    def attempt(chosen: str) -> tuple:
        def fit_views(kept: np.ndarray) -> MonoFit:
            return fit_mono(chosen, obj, [points[i] for i in kept], size)

        fit, keep, rejected = _fit_rejecting(fit_views, names, config.reject,
                                             lambda done: report("fitting", done, total))
        kept = np.flatnonzero(keep)
        poses = ([(fit.K, fit.D, fit.rvecs[j], fit.tvecs[j]) for j in range(len(kept))],)
        fit, _, frontal = _try_frontal(
            fit, chosen, images, (points,), kept, poses, obj, board, square, size,
            config.corners, lambda views: fit_mono(chosen, obj, views[0], size))
        pinhole = pinhole_camera(chosen, fit.K, fit.D, size, config.rectify.alpha)
        return fit, keep, rejected, frontal, pinhole

    (fit, keep, rejected, frontal, pinhole), skipped = _first_fitting(ranking, attempt)
    report("fitting", total, total)
    camera = MonoCamera(model=fit.model, distortion=fit.distortion, K=fit.K, D=fit.D,
                        image_size=size, pinhole=pinhole, alpha=config.rectify.alpha,
                        rms=fit.rms, per_view_rms=fit.per_view_rms,
                        views_used=tuple(n for n, k in zip(names, keep, strict=True) if k),
                        views_rejected=tuple(rejected), board=board, square_size=square,
                        corner_refinement=refinement)
    return CameraCalibrationResult(camera=camera, fit=fit, cv_errors=cv_errors,
                                   rejected=rejected, views_found=len(usable),
                                   views_total=len(corners),
                                   not_found=tuple(c.name for c in corners if not c.ok),
                                   refinement=refinement, frontal=frontal,
                                   skipped_models=skipped)


def _reporter(progress: Callable[[str, int, int], None] | None
              ) -> Callable[[str, int, int], None]:
    def report(stage: str, done: int, total: int) -> None:
        if progress is not None:
            progress(stage, done, total)

    return report


def choose_corners(images: Sequence[Sequence[np.ndarray]],
                   corners: Sequence[Sequence[np.ndarray]], board: tuple[int, int],
                   obj: np.ndarray, size: tuple[int, int], config: CalibrateConfig,
                   report: Callable[[str, int, int], None]
                   ) -> tuple[str, list[list[np.ndarray]]]:
    """The corner refinement the lens models fit best, and every camera's refined corners.

    All refinements are compared under the same lens models (same degrees of freedom), so the
    lowest reprojection error means the corners closest to where a lens put them.

    Parameters
    ----------
    images, corners : one sequence per camera
        Grey images and detected ``(N, 2)`` corners of every view.
    """
    refinements = list(config.corners.refinements)
    candidates = [MODEL_NAMES[m] for m in config.model.candidates]
    by_refinement = {r: [[refine_corners(image, pts, board, r)
                          for image, pts in zip(cam_images, cam_corners, strict=True)]
                         for cam_images, cam_corners in zip(images, corners, strict=True)]
                     for r in refinements}
    jobs = [(r, m) for r in refinements for m in candidates]
    fitted: dict[tuple[str, str], float] = {}

    def score(job: tuple[str, str]) -> float:
        return _mono_rms(job[1], obj, by_refinement[job[0]], size)

    with ThreadPoolExecutor(max_workers=max(1, config.corners.workers)) as pool:
        for i, (job, value) in enumerate(zip(jobs, pool.map(score, jobs), strict=True)):
            fitted[job] = value
            report("refining corners", i + 1, len(jobs))
    refinement = min(refinements, key=lambda r: min(fitted[(r, m)] for m in candidates))
    return refinement, by_refinement[refinement]


def choose_lens_model(obj: np.ndarray, views: Sequence[Sequence[np.ndarray]],
                      size: tuple[int, int], config: CalibrateConfig,
                      report: Callable[[str, int, int], None]
                      ) -> tuple[dict[str, float], list[str]]:
    """Held-out errors of the candidate lens models and their ranking, best first.

    Cross-validated over views, so extra coefficients must earn their place by predicting
    views they were not fitted to; a single candidate is not cross-validated.
    """
    candidates = [MODEL_NAMES[m] for m in config.model.candidates]
    if len(candidates) == 1:
        return {}, candidates
    cv_errors: dict[str, float] = {}

    def held_out(model: str) -> float:
        return cross_validate(model, obj, views, size, config.model.cv_folds)

    with ThreadPoolExecutor(max_workers=max(1, config.corners.workers)) as pool:
        for i, (model, value) in enumerate(zip(candidates, pool.map(held_out, candidates),
                                               strict=True)):
            cv_errors[model] = value
            report("choosing the lens model", i + 1, len(candidates))
    return cv_errors, rank_models(cv_errors, config.model.simpler_tolerance)


def _first_fitting(ranking: Sequence[str], attempt: Callable[[str], tuple]
                   ) -> tuple[tuple, dict[str, str]]:
    """``attempt(model)`` for the models in ranking order until one does not raise."""
    skipped: dict[str, str] = {}
    for chosen in ranking:
        try:
            return attempt(chosen), skipped
        except DataError as exc:
            # A lens model that cannot be inverted over the image, or rectifies to nonsense,
            # does not describe this camera: fall back to the next best one.
            if chosen == ranking[-1]:
                raise
            skipped[chosen] = str(exc)
    raise AssertionError("no lens model to fit")


def _fit_stereo_model(chosen: str, images: tuple[list[np.ndarray], list[np.ndarray]],
                      obj: np.ndarray, board: tuple[int, int], square: float,
                      left: list[np.ndarray], right: list[np.ndarray], names: Sequence[str],
                      size: tuple[int, int], config: CalibrateConfig,
                      progress: Callable[[int], None]) -> tuple:
    """Fit one lens model with view rejection, try fronto-parallel corners, rectify.

    Returns ``(fit, keep, rejected, left, right, frontal, rectification)``.
    """
    def fit_views(kept: np.ndarray) -> StereoFit:
        return fit_stereo(chosen, obj, [left[i] for i in kept], [right[i] for i in kept], size)

    fit, keep, rejected = _fit_rejecting(fit_views, names, config.reject, progress)
    kept = np.flatnonzero(keep)
    poses = ([(fit.K1, fit.D1, fit.rvecs[j], fit.tvecs[j]) for j in range(len(kept))],
             [(fit.K2, fit.D2, *right_pose(fit, j)) for j in range(len(kept))])
    fit, (left, right), frontal = _try_frontal(
        fit, chosen, images, (left, right), kept, poses, obj, board, square, size,
        config.corners, lambda views: fit_stereo(chosen, obj, views[0], views[1], size))
    rectification = rectify(fit, size, config.rectify.alpha)
    return fit, keep, rejected, left, right, frontal, rectification


def _mono_rms(distortion: str, obj: np.ndarray, views: Sequence[Sequence[np.ndarray]],
              size: tuple[int, int]) -> float:
    """Combined mono reprojection error of every camera (``inf`` when a fit fails): how well
    one lens model explains a set of corners, to compare corner sets under equal freedom."""
    try:
        return float(np.linalg.norm([calibrate_mono(distortion, obj, points, size)[2]
                                     for points in views]))
    except cv2.error:
        return float("inf")


def _try_frontal(fit: StereoFit | MonoFit, distortion: str,
                 images: Sequence[Sequence[np.ndarray]], views: Sequence[list[np.ndarray]],
                 kept: np.ndarray, poses: Sequence[Sequence[tuple]], obj: np.ndarray,
                 board: tuple[int, int], square: float, size: tuple[int, int],
                 config: CornerConfig, refit: Callable[[list[list[np.ndarray]]], Any]
                 ) -> tuple[Any, Sequence[list[np.ndarray]], str]:
    """Fronto-parallel re-localisation through the fitted cameras.

    The variant whose corners every camera fits best is refitted (``refit`` of the kept views
    of each camera) and kept if the error drops. ``poses`` holds, per camera, ``(K, D, rvec,
    tvec)`` of each kept view. Returns ``(fit, views, variant)``, ``variant`` empty when the
    corners stay as they were.
    """
    if not (config.frontal_refinement and config.frontal_refinements):
        return fit, views, ""

    def kept_views(all_views: Sequence[list[np.ndarray]]) -> list[list[np.ndarray]]:
        return [[v[i] for i in kept] for v in all_views]

    def variant(spec: str) -> tuple[float, list[list[np.ndarray]]]:
        new = _frontal_views(images, views, kept, poses, distortion, obj, board, square,
                             config, spec)
        return _mono_rms(distortion, obj, kept_views(new), size), new

    variants = list(config.frontal_refinements)
    with ThreadPoolExecutor(max_workers=max(1, config.workers)) as pool:
        tried = dict(zip(variants, pool.map(variant, variants), strict=True))
    best = min(tried, key=lambda v: tried[v][0])
    new = tried[best][1]
    refitted = refit(kept_views(new))
    if refitted.rms < fit.rms:
        return refitted, new, best
    return fit, views, ""


def _frontal_views(images: Sequence[Sequence[np.ndarray]], views: Sequence[list[np.ndarray]],
                   kept: np.ndarray, poses: Sequence[Sequence[tuple]], distortion: str,
                   obj: np.ndarray, board: tuple[int, int], square: float,
                   config: CornerConfig, spec: str) -> list[list[np.ndarray]]:
    """Corners of the kept views re-located fronto-parallel in every camera (a view keeps
    its corners in all cameras when one fails; other views unchanged)."""
    new = [list(v) for v in views]
    for j, i in enumerate(kept):
        found = [frontal_refine(images[c][i], distortion, obj, board, square, *poses[c][j],
                                config.frontal_px_per_square, spec) for c in range(len(views))]
        if all(p is not None for p in found):
            for c, p in enumerate(found):
                new[c][i] = p
    return new


def _fit_rejecting(fit_views: Callable[[np.ndarray], Any], names: Sequence[str],
                   config: RejectConfig, progress: Callable[[int], None]
                   ) -> tuple[Any, np.ndarray, dict[str, float]]:
    """Fit (``fit_views(kept indices)``, a fit with ``per_view_rms``), drop views far above
    the rest, refit; returns the fit, the kept mask and the dropped views' RMS by name."""
    keep = np.ones(len(names), dtype=bool)
    rejected: dict[str, float] = {}
    for round_ in range(config.rounds + 1):
        progress(round_)
        kept = np.flatnonzero(keep)
        fit = fit_views(kept)
        if round_ == config.rounds:
            break
        budget = replace(config, max_fraction=max(0.0, config.max_fraction
                                                  - len(rejected) / len(names)))
        drop = reject_views(fit.per_view_rms, budget)
        if not drop.any():
            break
        for j in np.flatnonzero(drop):
            rejected[names[kept[j]]] = float(fit.per_view_rms[j])
            keep[kept[j]] = False
    return fit, keep, rejected


def essential_fundamental(fit: StereoFit) -> tuple[np.ndarray, np.ndarray]:
    """Essential ``E = [T]x R`` and fundamental ``F = K2^-T E K1^-1`` (normalised, F[2,2]=1)."""
    t = fit.T.reshape(3)
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    E = tx @ fit.R
    F = np.linalg.inv(fit.K2).T @ E @ np.linalg.inv(fit.K1)
    if abs(F[2, 2]) > 1e-12:
        F = F / F[2, 2]
    return E, F

"""The calibration end to end: :func:`calibrate_stereo` and :func:`calibrate_camera` run the
steps of the other modules (corners, lens model, joint fit with views far above the rest
dropped, fronto-parallel corners, rectification or pinhole camera) and report how they got
there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from frogcli.errors import DataError
from frogcli.geometry.calibration.config import CalibrateConfig, RejectConfig
from frogcli.geometry.calibration.fit import (
    MonoFit,
    StereoFit,
    board_object_points,
    essential_fundamental,
    fit_mono,
    fit_stereo,
    right_pose,
)
from frogcli.geometry.calibration.lens_model import choose_lens_model
from frogcli.geometry.calibration.rectify import pinhole_camera, rectified_dy, rectify
from frogcli.geometry.calibration.refine import choose_corners, try_frontal
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.corners import PairCorners, ViewCorners
from frogcli.geometry.rig import StereoRig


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
        fit, _, frontal = try_frontal(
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
    fit, (left, right), frontal = try_frontal(
        fit, chosen, images, (left, right), kept, poses, obj, board, square, size,
        config.corners, lambda views: fit_stereo(chosen, obj, views[0], views[1], size))
    rectification = rectify(fit, size, config.rectify.alpha)
    return fit, keep, rejected, left, right, frontal, rectification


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

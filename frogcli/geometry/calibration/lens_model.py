"""Choosing the lens model by cross-validation over views.

Each candidate is fitted on some views and scored by the reprojection error of the views left
out (their board pose re-estimated with the intrinsics fixed); a model with more coefficients
wins only when it predicts unseen views better than a simpler one by a tolerance.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from frogcli.geometry.calibration.config import MODEL_NAMES, CalibrateConfig
from frogcli.geometry.calibration.fit import board_pose, calibrate_mono, project

# Preferred first: within the tolerance of the best held-out error the earlier one wins. The
# five-coefficient pinhole is the common case, fisheye has the fewest coefficients of the rest.
_SIMPLICITY = ("plumb_bob", "equidistant", "rational")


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

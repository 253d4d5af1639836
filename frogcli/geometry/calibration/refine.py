"""Where the corners are: the corner refinement the lens models fit best, and corners
re-located in a fronto-parallel view of the board through a fitted calibration (Datta, Kim
and Kanade 2009), kept when they lower the error.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import cv2
import numpy as np

from frogcli.geometry.calibration.config import MODEL_NAMES, CalibrateConfig, CornerConfig
from frogcli.geometry.calibration.fit import MonoFit, StereoFit, mono_rms, project
from frogcli.geometry.corners import refine_corners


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
        return mono_rms(job[1], obj, by_refinement[job[0]], size)

    with ThreadPoolExecutor(max_workers=max(1, config.corners.workers)) as pool:
        for i, (job, value) in enumerate(zip(jobs, pool.map(score, jobs), strict=True)):
            fitted[job] = value
            report("refining corners", i + 1, len(jobs))
    refinement = min(refinements, key=lambda r: min(fitted[(r, m)] for m in candidates))
    return refinement, by_refinement[refinement]


def try_frontal(fit: StereoFit | MonoFit, distortion: str,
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
        return mono_rms(distortion, obj, kept_views(new), size), new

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

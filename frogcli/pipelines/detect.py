"""The detection stages of the pedestrian pipeline: windows -> P(person) -> NMS -> people.

P(person) of the orientation experts is a logistic of a linear function of the window's HOG
(Platt scaling of linear SVM scores), so it is one linear filter: it is evaluated on one
HOG block grid per scale level (:mod:`frogcli.features.scan`), for the ROIs of the ground
plane or for a dense sliding window. The orientation term, most of the experts' cost, runs
only on the windows NMS keeps.
"""

from __future__ import annotations

from concurrent.futures import Executor

import cv2
import numpy as np

from frogcli.features.hog import WindowConvention
from frogcli.features.scan import BlockGrid, LinearWindowScorer, Octaves
from frogcli.geometry.rois import RoiGrid
from frogcli.models.experts import OrientationExperts


def person_scorer(experts: OrientationExperts) -> LinearWindowScorer:
    """The experts' P(person) logit as one linear filter on a window's HOG.

    ``logit = (HOG · coef_ᵀ + intercept_) · person_coef_ + person_intercept_`` for the
    ``n_svm_`` SVM rows (the four experts and the shared term) is linear in the HOG.
    """
    n = experts.n_svm_
    coef = np.asarray(experts.coef_[:n], np.float64)
    weights = coef.T @ np.asarray(experts.person_coef_, np.float64)
    bias = float(np.asarray(experts.intercept_[:n], np.float64) @ experts.person_coef_
                 + experts.person_intercept_)
    return LinearWindowScorer(weights, bias, experts.window, experts.config.hog)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(z, np.float64)))


def _runs(values: np.ndarray, gap: int) -> list[np.ndarray]:
    """Indices of ``values`` split where sorted neighbours are more than ``gap`` apart."""
    order = np.argsort(values, kind="stable")
    cuts = np.flatnonzero(np.diff(values[order]) > gap) + 1
    return np.split(order, cuts)


def score_roi_windows(image: np.ndarray, grid: RoiGrid, windows: np.ndarray,
                      scorer: LinearWindowScorer, executor: Executor | None = None
                      ) -> np.ndarray:
    """P(person) of the ROI windows ``windows`` (indices into the grid's windows).

    Per scale level, the windows are split into runs along x (a gap of more than a window
    width starts a new one); each run's bounding rectangle of the level image is made once
    (from the image's octave pyramid, :class:`frogcli.features.scan.Octaves`), its HOG
    block grid computed once and every window of the run scored on it.

    Returns
    -------
    (len(windows),) float
    """
    windows = np.asarray(windows, np.int64)
    out = np.zeros(len(windows))
    if windows.size == 0:
        return out
    ww, wh = grid.window.width, grid.window.height
    stride = scorer.params.stride
    jobs: list[tuple[np.ndarray, float, int, int, int, int]] = []
    level = grid.window_level[windows]
    for lv in np.unique(level):
        sel = np.flatnonzero(level == lv)
        x0s = grid.window_x0[windows[sel]]
        for run in _runs(x0s, ww):
            idx = sel[run]
            xs, ys = grid.window_x0[windows[idx]], grid.window_y0[windows[idx]]
            jobs.append((idx, float(grid.scales[lv]), int(xs.min()), int(ys.min()),
                         int(xs.max()) + ww, int(ys.max()) + wh))

    def run_job(job: tuple[np.ndarray, float, int, int, int, int]) -> tuple[np.ndarray,
                                                                              np.ndarray]:
        idx, scale, x0, y0, x1, y1 = job
        blocks = BlockGrid(octaves.level_image(scale, x0, y0, x1, y1), scorer.params)
        bx = (grid.window_x0[windows[idx]] - x0) // stride
        by = (grid.window_y0[windows[idx]] - y0) // stride
        return idx, scorer.score(blocks, bx, by)

    octaves = Octaves(image, max(job[1] for job in jobs))
    results = executor.map(run_job, jobs) if executor is not None else map(run_job, jobs)
    for idx, logit in results:
        out[idx] = _sigmoid(logit)
    return out


def dense_windows(image: np.ndarray, scorer: LinearWindowScorer, window: WindowConvention,
                  scale_step: float = 1.1, min_height: float | None = None,
                  max_height: float | None = None, executor: Executor | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """P(person) of every window of a multi-scale sliding window over the image pyramid.

    Parameters
    ----------
    image : (H, W, 3) uint8
    scorer : LinearWindowScorer
    window : WindowConvention
    scale_step : float
        Ratio of consecutive pyramid levels.
    min_height, max_height : float, optional
        Window heights (px) scanned (default: the model height up to the image height).

    Returns
    -------
    windows : (N, 4) float
        ``[x, y, w, h]`` input px.
    probability : (N,) float
    """
    h, w = image.shape[:2]
    lo = max(min_height or window.height, 1.0) / window.height
    hi = min(max_height or h, h) / window.height
    scales = []
    s = lo
    while s <= hi * (1 + 1e-9):
        scales.append(s)
        s *= scale_step
    stride = scorer.params.stride

    def run_level(scale: float) -> tuple[np.ndarray, np.ndarray]:
        lw, lh = int(w / scale), int(h / scale)
        if lw < window.width or lh < window.height:
            return np.zeros((0, 4)), np.zeros(0)
        level = image if scale == 1.0 else cv2.resize(
            image, (lw, lh), interpolation=cv2.INTER_AREA if scale > 1 else cv2.INTER_LINEAR)
        logits = scorer.score_map(BlockGrid(level, scorer.params))
        bx, by = np.meshgrid(np.arange(logits.shape[0]), np.arange(logits.shape[1]),
                             indexing="ij")
        boxes = np.stack([bx.ravel() * stride * scale, by.ravel() * stride * scale,
                          np.full(bx.size, window.width * scale),
                          np.full(bx.size, window.height * scale)], axis=1)
        return boxes, _sigmoid(logits.ravel())

    results = list(executor.map(run_level, scales) if executor is not None
                   else map(run_level, scales))
    if not results:
        return np.zeros((0, 4)), np.zeros(0)
    return (np.concatenate([r[0] for r in results]),
            np.concatenate([r[1] for r in results]))


def crop_windows(image: np.ndarray, boxes: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Windows ``[x, y, w, h]`` (float px) of ``image`` resampled to ``size = (W, H)``.

    Sub-pixel exact (an affine warp), area-averaged when shrinking, the border replicated
    where a window leaves the image.

    Returns
    -------
    (N, H, W, 3) uint8
    """
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    out_w, out_h = size
    out = np.empty((len(boxes), out_h, out_w, 3), np.uint8)
    colour = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    for i, (x, y, bw, bh) in enumerate(boxes):
        sx, sy = bw / out_w, bh / out_h
        src = colour
        ox, oy = x, y
        if sx > 1.5:
            # Shrink by an integer factor first (area), then warp the rest.
            f = int(sx)
            x0, y0 = max(int(x) - f, 0), max(int(y) - f, 0)
            x1 = min(int(np.ceil(x + bw)) + f, colour.shape[1])
            y1 = min(int(np.ceil(y + bh)) + f, colour.shape[0])
            if x1 - x0 >= f and y1 - y0 >= f:
                part = colour[y0:y1, x0:x1]
                src = cv2.resize(part, ((x1 - x0) // f, (y1 - y0) // f),
                                 interpolation=cv2.INTER_AREA)
                ox, oy = (x - x0) / f, (y - y0) / f
                sx, sy = sx / f, sy / f
        m = np.array([[1 / sx, 0, -ox / sx], [0, 1 / sy, -oy / sy]], np.float64)
        out[i] = cv2.warpAffine(src, m, (out_w, out_h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
    return out


"""Training of DRMF's refinement stages from DRMF fits of the training faces.

The stages in the box's canvas (``refine.n_stages``) and those in the aligned canvas
(``refine.aligned_stages``, with the mirrored reading) learn, one stage after the other, a
ridge map from the inputs of a :class:`~frogcli.models.drmf.refine.Refiner` to the points'
remaining error, from fits made exactly as at test time and moved copies of them (see
:class:`~frogcli.models.drmf.config.RefineConfig` for why the copies).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from frogcli.io.landmarks import landmark_box
from frogcli.models.drmf.config import RefineConfig
from frogcli.models.drmf.model import DRMF
from frogcli.models.drmf.refine import Refiner
from frogcli.models.drmf.train_cascade import Sample, StageCallback, fit_regressor
from frogcli.models.patch_experts import PatchGeometry, mirrored_descriptors, point_descriptors
from frogcli.models.pdm import mirror_points


def train_refiner(model: DRMF, samples: list[Sample], images: list[np.ndarray],
                  rng: np.random.Generator, report: StageCallback) -> dict[str, Any]:
    """Fit ``model.refiner_`` and ``model.aligned_`` (see :class:`RefineConfig`) on DRMF
    fits of the training faces from jittered tight boxes, fitted exactly as at test time
    (the views must be trained).

    Returns the refinement's metrics: fits, training rows (with the copies), the RMSE
    (canvas pixels) of the fits and after each stage, the ridge weight chosen per stage, and
    the same for the aligned stages under ``"aligned"`` ({} without stages).
    """
    cfg = model.config.refine
    if not cfg.n_stages and not cfg.aligned_stages:
        return {}
    g, n_lm = model.geometry, model.pdm_.n_points
    jobs = [s for s in samples for _ in range(cfg.n_fits)]
    points = np.empty((len(jobs), n_lm, 2))
    truth = np.empty_like(points)
    descriptors = np.empty((len(jobs), n_lm, g.dim), np.float32)
    frames = []
    for i, s in enumerate(jobs):
        x, y, w, h = landmark_box(s.points)
        d = rng.normal(0.0, cfg.jitter, 3)
        box = np.array([x + d[0] * w, y + d[1] * h, w * (1.0 + d[2]), h * (1.0 + d[2])])
        frame, fmap = model.box_canvas(images[s.image], box, s.flip_width)
        frames.append(frame)
        points[i] = model.pdm_.project(model.fit_canvas(fmap, box)[0])
        truth[i] = model.canvas_points(s.points, frames[-1])
        descriptors[i] = point_descriptors(fmap, points[i], g)
        report("refinement fits", i + 1, len(jobs))
    n = len(jobs)
    metrics: dict[str, Any] = {"n_samples": n}
    if cfg.n_stages:
        owner, current, groups = _moved_copies(points, truth, jobs, cfg, rng)
        descriptors = np.concatenate([descriptors, np.empty((n * cfg.augment, n_lm, g.dim),
                                                            np.float32)])
        model.refiner_ = _new_refiner(descriptors[:n], points, cfg, rng)
        rmse = [_point_rmse(points, truth)]
        alphas = []
        for stage in range(cfg.n_stages):
            first = n if stage == 0 else 0  # the fits' own descriptors are read already
            if first < len(owner):
                for i, s in enumerate(jobs):
                    fmap = model.features(images[s.image], frames[i], s.flip_width)
                    _read_rows(descriptors, fmap, current, range(first + i, len(owner), n), g)
                    report(f"refinement stage {stage + 1}", i + 1, n)
            current, alpha = _refine_stage(model, model.refiner_, descriptors, current,
                                           truth[owner], groups)
            rmse.append(_point_rmse(current[:n], truth))
            alphas.append(alpha)
        points = current[:n]
        metrics.update(n_rows=len(owner), rmse_px=[round(v, 3) for v in rmse], alphas=alphas)
    del descriptors
    if cfg.aligned_stages:
        image_points = [model.image_points(p, f) for p, f in zip(points, frames, strict=True)]
        metrics["aligned"] = _train_aligned(model, jobs, images, image_points, rng, report)
    return metrics


def _train_aligned(model: DRMF, jobs: list[Sample], images: list[np.ndarray],
                   points: list[np.ndarray], rng: np.random.Generator, report: StageCallback
                   ) -> dict[str, Any]:
    """Fit ``model.aligned_`` from the refined training fits ``points`` (image px) of
    ``jobs``: each fit and ``refine.augment`` copies of it moved by ``refine.augment_scale``
    times another fit's error, in the fit's aligned canvas; with ``refine.aligned_mirror``
    also the mirror of every such row (the mirrored canvas's descriptors at the mirrored
    points, the mirrored target), each stage moving the rows as at test time (the mean of
    a row's two moves). Returns the rows, the RMSE (aligned canvas px) of the fits
    themselves before and after each stage and the ridge weight chosen per stage."""
    cfg, g = model.config.refine, model.aligned_geometry
    size, n, n_lm = model.aligned_size, len(jobs), model.pdm_.n_points
    canvases, start, truth = [], np.empty((n, n_lm, 2)), np.empty((n, n_lm, 2))
    for i, s in enumerate(jobs):
        frame, canvas = model.aligned_canvas(images[s.image], points[i], s.flip_width)
        canvases.append(canvas)
        start[i] = model.canvas_points(points[i], frame, size)
        truth[i] = model.canvas_points(s.points, frame, size)
        report("aligned canvases", i + 1, n)
    owner, current, groups = _moved_copies(start, truth, jobs, cfg, rng)
    target = truth[owner]
    side = size[1]
    if cfg.aligned_mirror:  # the rows' mirrors, in the mirrored canvases
        target = np.concatenate([target, mirror_points(target, side)])
        groups = np.concatenate([groups, groups])
    rows = len(target)
    rmse, alphas, model.aligned_ = [_point_rmse(current[:n], truth)], [], []
    descriptors = np.empty((rows, n_lm, g.dim), np.float32)
    for stage in range(cfg.aligned_stages):
        if cfg.aligned_mirror:
            current = np.concatenate([current, mirror_points(current, side)])
        for i in range(n):
            fmap = model.aligned_map(canvases[i])
            _read_rows(descriptors, fmap, current, range(i, len(owner), n), g)
            if cfg.aligned_mirror:
                for row in range(len(owner) + i, rows, n):
                    descriptors[row] = mirrored_descriptors(fmap, current[row], g)
            report(f"aligned stage {stage + 1}", i + 1, n)
        refiner = _new_refiner(descriptors, current, cfg, rng)
        current, alpha = _refine_stage(model, refiner, descriptors, current, target, groups)
        if cfg.aligned_mirror:  # the mean of each row's two moves
            current = 0.5 * (current[:len(owner)]
                             + mirror_points(current[len(owner):], side))
        model.aligned_.append(refiner)
        rmse.append(_point_rmse(current[:n], truth))
        alphas.append(alpha)
    return {"n_samples": rows, "rmse_px": [round(v, 3) for v in rmse], "alphas": alphas}


def _moved_copies(start: np.ndarray, truth: np.ndarray, jobs: list[Sample],
                  cfg: RefineConfig, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training rows of a refinement: each fit's points ``start`` ``(n, L, 2)`` and
    ``cfg.augment`` copies moved by ``cfg.augment_scale`` times another fit's error
    (``truth - start``); row ``c n + i`` is copy ``c`` of fit ``i`` (copy 0: the fit).

    Returns each row's fit, the rows' points and each row's image (the groups that
    :func:`fit_regressor` holds out)."""
    n = len(start)
    owner = np.tile(np.arange(n), 1 + cfg.augment)
    error = truth - start
    current = np.concatenate([start] + [start + cfg.augment_scale * error[rng.permutation(n)]
                                        for _ in range(cfg.augment)])
    return owner, current, np.array([s.image for s in jobs])[owner]


def _read_rows(descriptors: np.ndarray, fmap: np.ndarray, points: np.ndarray,
               rows: range, geometry: PatchGeometry) -> None:
    """Fill ``descriptors[row]`` with :func:`point_descriptors` of ``fmap`` at
    ``points[row]`` for the ``rows`` (those of one fit, which share its canvas map)."""
    for row in rows:
        descriptors[row] = point_descriptors(fmap, points[row], geometry)


def _point_rmse(points: np.ndarray, truth: np.ndarray) -> float:
    """Root mean squared point-to-point distance."""
    return float(np.sqrt(np.square(points - truth).sum(axis=2).mean()))


def _new_refiner(descriptors: np.ndarray, points: np.ndarray, cfg: RefineConfig,
                 rng: np.random.Generator) -> Refiner:
    """A refiner without stages for training rows of descriptors ``(N, L, dim)`` at points
    ``(N, L, 2)``: whitened per-landmark PCA (``cfg.components``, of at most 3000 rows) and
    the shape standardisation."""
    n, n_lm, dim = descriptors.shape
    sub = descriptors[np.sort(rng.choice(n, min(n, 3000), replace=False))]
    mean = sub.mean(axis=0, dtype=np.float64)
    k = min(cfg.components, dim, len(sub))
    comps = np.zeros((n_lm, k, dim))
    for lm in range(n_lm):
        _, sig, vt = np.linalg.svd(sub[:, lm].astype(np.float64) - mean[lm],
                                   full_matrices=False)
        vt = vt[:k] * np.where(vt[np.arange(k), np.abs(vt[:k]).argmax(axis=1)] < 0, -1.0,
                               1.0)[:, None]
        comps[lm, :len(vt)] = vt / np.maximum(sig[:k] / np.sqrt(len(sub)), 1e-6)[:, None]
    flat = points.reshape(n, -1)
    shape_sd = float((flat - flat.mean(axis=0)).std())
    return Refiner(mean=mean.astype(np.float32), components=comps.astype(np.float32),
                   shape_mean=flat.mean(axis=0),
                   shape_scale=shape_sd / cfg.shape_weight if cfg.shape_weight else np.inf,
                   weights=np.zeros((0, n_lm * k + 2 * n_lm, 2 * n_lm)),
                   bias=np.zeros((0, 2 * n_lm)))


def _refine_stage(model: DRMF, refiner: Refiner, descriptors: np.ndarray, points: np.ndarray,
                  truth: np.ndarray, groups: np.ndarray) -> tuple[np.ndarray, float]:
    """Append one stage to ``refiner``: the ridge map (weight chosen on held-out images,
    ``groups``) from its inputs at ``points`` to ``truth - points``. Returns the moved
    points and the chosen weight."""
    ridge = dataclasses.replace(model.config.cascade, regressor="ridge",
                                alphas=model.config.refine.alphas)
    X = refiner.inputs(descriptors, points)
    W, b, alpha = fit_regressor(X, (truth - points).reshape(len(points), -1), ridge,
                                 model.config.seed, groups)
    refiner.weights = np.concatenate([refiner.weights, W[None]])
    refiner.bias = np.concatenate([refiner.bias, b[None]])
    return points + (X @ W + b).reshape(points.shape), alpha


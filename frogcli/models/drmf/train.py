"""Training of a multiview DRMF model, and the seeded validation split of face images.

:func:`train_drmf` reads the training faces and their mirrors, builds the PDM, learns the
yaw and roll regressors that choose the views and rotate the canvas, trains each view
(:mod:`~frogcli.models.drmf.train_cascade`), the refinement stages
(:mod:`~frogcli.models.drmf.train_refine`) and the face detector stored with the model.
"""

from __future__ import annotations

import hashlib
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from frogcli.errors import DataError
from frogcli.io.landmarks import landmark_box
from frogcli.models.drmf.config import VIEW_NAMES, DRMFConfig
from frogcli.models.drmf.model import DRMF
from frogcli.models.drmf.train_cascade import Sample, StageCallback, sample_canvas, train_view
from frogcli.models.drmf.train_refine import train_refiner
from frogcli.models.drmf.views import r2, yaw_features
from frogcli.models.face_detector import FaceDetector
from frogcli.models.pdm import PDM, mirror_points


def split_group(image_path: Path) -> str:
    """The group a face image belongs to for splitting: crops of one source photo
    (``NNN_1``, ``NNN_2`` in AFW / HELEN) share a group."""
    stem = Path(image_path).stem
    match = re.fullmatch(r"(\d+)_\d+", stem)
    return f"{Path(image_path).parent.name}/{match.group(1) if match else stem}"


def is_validation(image_path: Path, fraction: float, seed: int) -> bool:
    """Seeded, order-independent split by source image: a hash of (seed, group)."""
    digest = hashlib.sha256(f"{seed}:{split_group(image_path)}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2.0 ** 64 < fraction


def train_drmf(records: Sequence[Any], config: DRMFConfig | None = None,
               progress: StageCallback | None = None) -> DRMF:
    """Train a multiview DRMF model.

    Parameters
    ----------
    records : sequence of FaceRecord
        Training faces (``image_path``, ``points`` (68, 2) 0-based).
    config : DRMFConfig, optional
    progress : callable(stage, done, total), optional

    Returns
    -------
    DRMF
        Fitted, with ``provenance_`` and ``metrics_`` (per-stage RMSE, sample counts).

    Raises
    ------
    DataError
        Too few faces, an unreadable image, or a view without training faces.
    """
    from frogcli.io.images import read_image

    config = config or DRMFConfig()
    report = progress or (lambda stage, done, total: None)
    rng = np.random.default_rng(config.seed)
    started = time.perf_counter()
    records = list(records)
    if config.max_faces and len(records) > config.max_faces:
        keep = np.sort(rng.choice(len(records), config.max_faces, replace=False))
        records = [records[i] for i in keep]
    if len(records) < 4:
        raise DataError(f"train-drmf needs at least 4 annotated faces, got {len(records)}: "
                        "check the --data folders")
    images = []
    for i, rec in enumerate(records):
        images.append(read_image(rec.image_path, gray=True))
        report("reading images", i + 1, len(records))

    model = DRMF(config)
    samples: list[Sample] = []
    for i, rec in enumerate(records):
        pts = np.asarray(rec.points, np.float64)
        samples.append(Sample(i, None, pts, pts, pts))
        if config.mirror:
            w = images[i].shape[1]
            samples.append(Sample(i, w, mirror_points(pts, w), pts, pts))
    report("point distribution model", 0, 1)
    model.pdm_ = PDM.build(np.stack([s.points for s in samples]), config.pdm.variance,
                           config.pdm.max_modes)
    report("point distribution model", 1, 1)
    k = min(config.cascade.n_nonrigid, model.pdm_.n_modes)
    yaws = np.empty(len(samples))
    for j, s in enumerate(samples):
        s.p_full = model.pdm_.fit(s.points, reg=1e-5, yaw_starts=(-0.6, 0.0, 0.6), n_iter=15)
        s.p_reg = model.pdm_.fit(s.points, n_modes=k, reg=1e-5, yaw_starts=(s.p_full[2],),
                                 n_iter=15)
        yaws[j] = s.p_full[2]
        report("shape parameters", j + 1, len(samples))

    metrics: dict[str, Any] = {"pdm_modes": model.pdm_.n_modes, "views": {}}
    metrics["yaw_regressor"] = _fit_yaw_regressor(model, samples, images, yaws, report)
    metrics["roll_regressor"] = _fit_roll_regressor(model, samples, images, report)
    views = []
    half = np.radians(config.views.half_width_deg)
    for name, yaw_deg in zip(VIEW_NAMES, config.views.yaw_deg, strict=True):
        yaw = np.radians(yaw_deg)
        members = [s for s, y in zip(samples, yaws, strict=True) if abs(y - yaw) <= half]
        if len(members) < 4:
            raise DataError(f"view {name}: only {len(members)} training faces within "
                            f"{config.views.half_width_deg} deg of yaw {yaw_deg}: add faces or "
                            "widen views.half_width_deg")
        view, view_metrics = train_view(model, name, yaw, members, images, k, rng, report)
        views.append(view)
        metrics["views"][name] = view_metrics
    model.views_ = views
    metrics["refine"] = train_refiner(model, samples, images, rng, report)

    if config.detector.enabled:
        report("face detector", 0, 1)
        detector = FaceDetector(max_fit_images=config.detector.max_fit_images,
                                seed=config.seed)
        model.detector = detector.fit(images, [landmark_box(r.points) for r in records])
        report("face detector", 1, 1)
    metrics["train_seconds"] = round(time.perf_counter() - started, 1)
    model.metrics_ = metrics
    model.provenance_ = {
        "n_faces": len(records), "n_samples": len(samples), "seed": config.seed,
        "data": sorted({str(Path(r.image_path).parent) for r in records}),
        "data_terms": "300-W annotations of LFPW / HELEN / AFW: research use only",
    }
    return model


def _fit_yaw_regressor(model: DRMF, samples: list[Sample], images: list[np.ndarray],
                       yaws: np.ndarray, report: StageCallback) -> dict[str, float]:
    """Fit ``model.yaw_coef_``: ridge from the pooled canvas HOG of each sample's tight box to
    the yaw of its PDM fit. Returns its in-sample mean absolute error (degrees)."""
    pool = model.config.views.yaw_pool_px
    rows = []
    for j, s in enumerate(samples):
        rows.append(yaw_features(sample_canvas(model, s, images)[1], pool))
        report("yaw regressor", j + 1, len(samples))
    model.yaw_coef_, model.yaw_intercept_, metrics = _fit_angle_ridge(
        np.stack(rows), yaws, model.config.views.yaw_ridge)
    return metrics


def _fit_roll_regressor(model: DRMF, samples: list[Sample], images: list[np.ndarray],
                        report: StageCallback) -> dict[str, float]:
    """Fit ``model.roll_coef_``: ridge from the pooled HOG of the canvas of each sample's
    tight box, and of ``views.roll_copies`` copies of the face rotated about its centroid by
    a uniform angle within ``views.roll_range_deg`` (each in the rotated face's tight box), to
    the roll of its PDM fit plus that angle. The angles come from their own generator (seed
    of the config), so the other stages' draws do not depend on this one's settings.
    Returns its in-sample mean absolute error (degrees) and sample count."""
    v = model.config.views
    rng = np.random.default_rng([model.config.seed, 6])
    rows, rolls = [], []
    for j, s in enumerate(samples):
        centre = s.points.mean(axis=0)
        for rotated_copy in range(1 + v.roll_copies):  # 0: the face as annotated
            angle = (np.radians(rng.uniform(-v.roll_range_deg, v.roll_range_deg))
                     if rotated_copy else 0.0)
            rotated = (s.points - centre) @ r2(angle).T + centre
            frame = model.init_params(landmark_box(rotated), 0.0, 0)
            # the canvas of the rotated image's box, read from the image itself
            frame[4:6] = r2(-angle) @ (frame[4:6] - centre) + centre
            frame[3] = -angle
            rows.append(yaw_features(model.features(images[s.image], frame, s.flip_width),
                                     v.yaw_pool_px))
            rolls.append(s.p_full[3] + angle)
        report("roll regressor", j + 1, len(samples))
    model.roll_coef_, model.roll_intercept_, metrics = _fit_angle_ridge(
        np.stack(rows), np.array(rolls), v.roll_ridge)
    return metrics


def _fit_angle_ridge(x: np.ndarray, angles: np.ndarray, alpha: float
                     ) -> tuple[np.ndarray, float, dict[str, float]]:
    """Ridge (weight ``alpha``) from feature rows ``x`` to ``angles`` (radians): its
    coefficients, intercept, and in-sample mean absolute error (degrees) and row count."""
    from sklearn.linear_model import Ridge

    ridge = Ridge(alpha=alpha).fit(x, angles)
    coef, intercept = np.asarray(ridge.coef_, np.float64), float(ridge.intercept_)
    error = np.degrees(np.abs(x @ coef + intercept - angles))
    return coef, intercept, {"train_mae_deg": round(float(error.mean()), 2),
                             "n_samples": len(x)}



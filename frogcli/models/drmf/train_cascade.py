"""Training of one DRMF view (the paper's Algorithm 1), and what every training stage shares.

:func:`train_view` learns a view's patch experts at the true points, its response-map
dictionary and appearance PCA, and its cascade of linear regressors from perturbed
initialisations fitted exactly as at test time. :class:`Sample` (a training face or its
mirror, with its PDM fits), :func:`sample_canvas` and the linear regression of
:func:`fit_regressor` serve the refinement's training and :func:`~frogcli.models.drmf.train.
train_drmf` too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from frogcli.io.landmarks import landmark_box
from frogcli.models.drmf.config import CascadeConfig, DictionaryConfig, geometry_of
from frogcli.models.drmf.model import DRMF
from frogcli.models.drmf.views import ViewModel, box_features, compose, update_target
from frogcli.models.patch_experts import PatchExperts, descriptors_at, gather_regions
from frogcli.models.pdm import N_RIGID

StageCallback = Callable[[str, int, int], None]


@dataclass
class Sample:
    """A training face (or its mirror) and its PDM fits."""

    image: int
    flip_width: int | None
    points: np.ndarray      # (68, 2) in the sample's (possibly mirrored) image
    p_full: np.ndarray      # PDM fit with all modes
    p_reg: np.ndarray       # PDM fit with the regressed modes (the regression target)


def sample_canvas(model: DRMF, s: Sample, images: list[np.ndarray]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The canvas the fitter sees for a sample's face, its tight landmark box's frame
    (upright, box scale): the frame parameters and the canvas HOG map."""
    frame = model.init_params(landmark_box(s.points), 0.0, 0)
    return frame, model.features(images[s.image], frame, s.flip_width)


def train_view(model: DRMF, name: str, yaw: float, members: list[Sample],
               images: list[np.ndarray], k: int, rng: np.random.Generator,
               report: StageCallback) -> tuple[ViewModel, dict[str, Any]]:
    """Train the view ``name`` (centre ``yaw``, radians) on its ``members`` with ``k``
    regressed modes (see the module docstring); returns it and its metrics (samples, the
    RMSE before and after each stage, the ridge weight chosen, converged samples)."""
    cfg = model.config
    g = model.geometry
    # ---- patch experts at the true points
    n_exp = min(len(members), cfg.experts.max_samples)
    chosen = np.sort(rng.choice(len(members), n_exp, replace=False))
    offsets = g.offsets()
    far = np.flatnonzero(np.hypot(offsets[:, 0], offsets[:, 1]) >= cfg.experts.negative_min_px)
    n_lm = model.pdm_.n_points
    pos = np.empty((n_exp, n_lm, g.dim), np.float16)
    neg = np.empty((n_exp * cfg.experts.n_negatives, n_lm, g.dim), np.float16)
    centre = np.full((n_lm, 1), (g.window * g.window) // 2)
    for row, j in enumerate(chosen):
        s = members[j]
        p, fmap = sample_canvas(model, s, images)
        regions = gather_regions(fmap, model.canvas_points(s.points, p), g)
        pos[row] = descriptors_at(regions, centre, g)[:, 0]
        picks = rng.choice(far, (n_lm, cfg.experts.n_negatives))
        nd = descriptors_at(regions, picks, g)           # (L, n_neg, dim)
        neg[row * cfg.experts.n_negatives:(row + 1) * cfg.experts.n_negatives] = \
            nd.transpose(1, 0, 2)
        report(f"{name}: expert samples", row + 1, n_exp)
    experts = PatchExperts(g, C=cfg.experts.C)
    report(f"{name}: patch experts", 0, 1)
    experts.fit(pos, neg)
    report(f"{name}: patch experts", 1, 1)
    c = cfg.cascade
    n_app = cfg.dictionary.appearance_components if c.appearance_stages else 0
    # appearance PCA from the expert samples: aligned descriptors and one misaligned per face
    app_mean, app_comp = _fit_appearance(pos, neg[::cfg.experts.n_negatives], n_app)
    app_scaled = False

    # ---- cascade (Algorithm 1)
    n_per = c.n_perturbations
    if len(members) * n_per > c.max_samples:
        n_per = max(1, c.max_samples // len(members))
    owners = np.repeat(np.arange(len(members)), n_per)
    image_of = np.array([members[j].image for j in owners])

    boxes = [landmark_box(s.points) for s in members]

    init_coef = _fit_init(model, members, boxes, yaw, k)

    def perturb(j: int) -> tuple[np.ndarray, np.ndarray]:
        """A perturbed frame (the canvas a detector's box would give) and the view's
        initial parameters in it, as at test time plus non-rigid noise."""
        delta = np.zeros(N_RIGID)
        delta[0] = rng.uniform(-c.scale, c.scale)
        delta[3] = np.radians(rng.uniform(-c.rotation_deg, c.rotation_deg))
        delta[4:6] = rng.uniform(-c.translation_px, c.translation_px, 2)
        frame = compose(model.init_params(boxes[j], 0.0, 0), delta, cfg.reference.face_size)
        p0 = box_features(boxes[j]) @ init_coef
        p0[N_RIGID:] += rng.normal(0.0, c.nonrigid_sd, k) * np.sqrt(model.pdm_.eigenvalues[:k])
        return frame, p0

    drawn = [perturb(j) for j in owners]
    frames = [f for f, _ in drawn]
    params = [p0 for _, p0 in drawn]
    stages_w, stages_b, stage_metrics = [], [], []
    pca = None
    face = cfg.reference.face_size
    app_flags = np.arange(c.n_stages) >= c.n_stages - c.appearance_stages
    fine_flags = np.arange(c.n_stages) >= c.n_stages - c.fine_stages
    fine_experts = experts.with_geometry(geometry_of(cfg, fine=True)) if c.fine_stages else None
    fine_pca = None
    for stage in range(c.n_stages):
        fine = bool(fine_flags[stage])
        stage_experts = fine_experts if fine else experts
        sg = stage_experts.geometry
        resp = np.empty((len(params), n_lm, sg.window, sg.window), np.float32)
        app = np.empty((len(params), n_lm * n_app if app_flags[stage] else 0), np.float32)
        app_view = ViewModel(name, yaw, experts, *(pca or (0, 0, 0)), np.zeros((0, 1, 1)),
                             np.zeros((0, 1)), app_mean, app_comp)
        for i, (j, p) in enumerate(zip(owners, params, strict=True)):
            s = members[j]
            fmap = model.features(images[s.image], frames[i], s.flip_width)
            regions = gather_regions(fmap, model.pdm_.project(p), sg)
            resp[i] = stage_experts.responses(regions)
            if app_flags[stage]:
                app[i] = app_view.appearance(descriptors_at(regions, centre, sg)[:, 0])
            report(f"{name}: stage {stage + 1} responses", i + 1, len(params))
        if pca is None:
            pca = _fit_dictionary(resp, cfg.dictionary, rng)
        if fine and fine_pca is None:
            fine_pca = _fit_dictionary(resp, cfg.dictionary, rng)
        view = ViewModel(name, yaw, experts, *(fine_pca if fine else pca), np.zeros((0, 1, 1)),
                         np.zeros((0, 1)))
        X = view.project(resp).astype(np.float64)
        if app_flags[stage]:
            if not app_scaled:  # give the appearance inputs the responses' mean variance
                ratio = np.sqrt(X.var(axis=0).mean() / max(app.var(axis=0).mean(), 1e-12))
                app_comp = (app_comp * ratio).astype(np.float32)
                app_scaled = True
            else:
                ratio = 1.0
            X = np.hstack([X, app.astype(np.float64) * ratio])
        Y = np.stack([update_target(p, model.to_canvas(members[j].p_reg, frames[i]), face)
                      for i, (j, p) in enumerate(zip(owners, params, strict=True))])
        W, b, alpha = fit_regressor(X, Y, c, cfg.seed, image_of)
        stages_w.append(W)
        stages_b.append(b)
        before = _rmse(model, params, frames, owners, members)
        params = [compose(p, x @ W + b, face) for p, x in zip(params, X, strict=True)]
        after = _rmse(model, params, frames, owners, members)
        converged = np.flatnonzero(after < c.converged_rmse_px)
        stage_metrics.append({"samples": len(params), "rmse_before_px": float(before.mean()),
                              "rmse_after_px": float(after.mean()), "alpha": alpha,
                              "converged": len(converged)})
        if stage + 1 < c.n_stages:
            for i in converged:  # Algorithm 1: converged samples leave, fresh ones replace them
                frames[i], params[i] = perturb(int(owners[i]))
    width = max(len(w) for w in stages_w)
    weights = np.stack([np.vstack([w, np.zeros((width - len(w), w.shape[1]))])
                        for w in stages_w])
    view = ViewModel(name, yaw, experts, pca[0], pca[1], pca[2], weights, np.stack(stages_b),
                     app_mean, app_comp, app_flags, init_coef)
    if fine_pca is not None:
        view.fine_experts = fine_experts
        view.fine_pca_mean, view.fine_pca_components, view.fine_n_components = fine_pca
    view.stage_fine = fine_flags
    return view, {"n_samples": len(members), "n_expert_samples": n_exp,
                  "n_components_mean": float(pca[2].mean()), "stages": stage_metrics}


def _fit_init(model: DRMF, members: list[Sample], boxes: list[np.ndarray], yaw: float,
              k: int) -> np.ndarray:
    """``init_coef`` of a view: least squares from ``[1, log(w / h)]`` of each member's
    landmark box to its regression target in the box's canvas (``views.init = "learnt"``),
    or the view's mean placed in the box (``"box"``).

    Returns
    -------
    (2, 6 + k) float64
    """
    if model.config.views.init == "box":
        return model.box_init(yaw, k)
    A = np.stack([box_features(b) for b in boxes])
    T = np.stack([model.to_canvas(s.p_reg, model.init_params(b, 0.0, 0))
                  for s, b in zip(members, boxes, strict=True)])
    coef, *_ = np.linalg.lstsq(A, T, rcond=None)
    return coef


def _rmse(model: DRMF, params: list[np.ndarray], frames: list[np.ndarray], owners: np.ndarray,
          members: list[Sample]) -> np.ndarray:
    """RMSE of each sample's shape to its true points, in reference-frame pixels."""
    face = model.config.reference.face_size
    out = np.empty(len(params))
    for i, (j, p) in enumerate(zip(owners, params, strict=True)):
        p_img = model.from_canvas(p, frames[i])
        d = model.pdm_.project(p_img) - members[j].points
        out[i] = np.sqrt(np.square(d).sum(axis=1).mean()) * face / p_img[0]
    return out


def _fit_appearance(positives: np.ndarray, negatives: np.ndarray, n_components: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per-landmark PCA of HOG descriptors (aligned and misaligned samples).

    Parameters
    ----------
    positives, negatives : (n, L, dim) and (m, L, dim) float
    n_components : int
        Components kept per landmark (0: none, empty arrays).

    Returns
    -------
    mean : (L, dim) float32, components : (L, n_components, dim) float32
    """
    n_lm, dim = positives.shape[1:]
    if n_components == 0:
        return np.zeros((n_lm, dim), np.float32), np.zeros((n_lm, 0, dim), np.float32)
    data = np.concatenate([positives, negatives]).astype(np.float64)
    mean = data.mean(axis=0)
    comps = np.zeros((n_lm, n_components, dim))
    for lm in range(n_lm):
        _, _, vt = np.linalg.svd(data[:, lm] - mean[lm], full_matrices=False)
        vt = vt[:n_components]
        vt *= np.where(vt[np.arange(len(vt)), np.abs(vt).argmax(axis=1)] < 0, -1.0, 1.0)[:, None]
        comps[lm, :len(vt)] = vt
    return mean.astype(np.float32), comps.astype(np.float32)


def _fit_dictionary(resp: np.ndarray, cfg: DictionaryConfig, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-landmark PCA of response maps keeping ``cfg.variance`` of the variance."""
    n, n_lm = resp.shape[:2]
    if n > cfg.max_samples:
        resp = resp[np.sort(rng.choice(n, cfg.max_samples, replace=False))]
    flat = resp.reshape(len(resp), n_lm, -1).astype(np.float64)
    mean = flat.mean(axis=0)
    comps, counts = [], []
    for lm in range(n_lm):
        _, sig, vt = np.linalg.svd(flat[:, lm] - mean[lm], full_matrices=False)
        var = np.square(sig)
        share = np.cumsum(var) / max(var.sum(), 1e-12)
        kk = int(np.searchsorted(share, cfg.variance) + 1)
        comps.append(vt[:kk])
        counts.append(kk)
    kmax = max(counts)
    components = np.zeros((n_lm, kmax, flat.shape[2]))
    for lm, comp in enumerate(comps):
        components[lm, :len(comp)] = comp
    return mean.astype(np.float32), components.astype(np.float32), np.array(counts)


def fit_regressor(X: np.ndarray, Y: np.ndarray, cfg: CascadeConfig, seed: int,
                  groups: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Linear map ``Y ~ X @ W + b``: ridge (closed form) or a linear SVR per output.

    The ridge weight is chosen from ``cfg.alphas`` (relative to the mean eigenvalue of
    ``X^T X``) by the standardised error on a fifth of the images held out (``groups``
    gives each row's image), then the map is refitted on all rows.

    Returns
    -------
    W : (D, P) float, b : (P,) float, alpha : float (the chosen one; 0 for SVR)
    """
    if cfg.regressor == "svr":
        from sklearn.svm import LinearSVR

        x_mean, y_mean = X.mean(axis=0), Y.mean(axis=0)
        Xc, Yc = X - x_mean, Y - y_mean
        scale = Yc.std(axis=0) + 1e-12
        W = np.empty((X.shape[1], Y.shape[1]))
        for o in range(Y.shape[1]):
            svr = LinearSVR(C=cfg.svr_C, epsilon=cfg.svr_epsilon, loss="epsilon_insensitive",
                            dual=True, fit_intercept=False, random_state=seed, max_iter=5000)
            svr.fit(Xc, Yc[:, o] / scale[o])
            W[:, o] = svr.coef_ * scale[o]
        return W, y_mean - x_mean @ W, 0.0
    held = (groups % 5) == 0
    alpha = cfg.alphas[0]
    if len(cfg.alphas) > 1 and held.any() and (~held).sum() > 1:
        Xt, Yt = X[~held], Y[~held]
        xm, ym = Xt.mean(axis=0), Yt.mean(axis=0)
        G = (Xt - xm).T @ (Xt - xm)
        evals, evecs = np.linalg.eigh(G)
        proj = evecs.T @ ((Xt - xm).T @ (Yt - ym))
        Xh, Yh = X[held] - xm, Y[held] - ym
        sd = Y.std(axis=0) + 1e-12
        best = np.inf
        for a in cfg.alphas:
            lam = a * max(evals.mean(), 1e-12)
            W = evecs @ (proj / (np.maximum(evals, 0.0) + lam)[:, None])
            err = float(np.square((Xh @ W - Yh) / sd).mean())
            if err < best:
                best, alpha = err, a
    x_mean, y_mean = X.mean(axis=0), Y.mean(axis=0)
    Xc, Yc = X - x_mean, Y - y_mean
    G = Xc.T @ Xc
    lam = alpha * max(np.trace(G) / len(G), 1e-12)
    W = np.linalg.solve(G + lam * np.eye(len(G)), Xc.T @ Yc)
    return W, y_mean - x_mean @ W, float(alpha)

"""What DRMF learnt per view, and the algebra of its parameter updates.

:class:`ViewModel` holds one view's patch experts, response-map dictionary and cascade of
linear regressors (and how a stage turns response maps into an update); :func:`compose` and
:func:`update_target` are the exact composition of a reference-frame update with the PDM
parameters, shared by fitting and training; :func:`yaw_features` and :func:`box_features`
are what the view choice and the learnt initialisation read of a canvas and a box.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from frogcli.models.patch_experts import PatchExperts, descriptors_at
from frogcli.models.pdm import N_RIGID


def yaw_features(fmap: np.ndarray, pool: int) -> np.ndarray:
    """What the yaw regressor reads of a canvas HOG map: the map averaged over ``pool`` ×
    ``pool`` squares (cropped to a multiple of ``pool``), square-rooted and L2-normalised.

    Parameters
    ----------
    fmap : (H, W, C) or (N, H, W, C) float
    pool : int

    Returns
    -------
    (D,) or (N, D) float64, ``D = (H // pool) * (W // pool) * C``
    """
    fmap = np.asarray(fmap, np.float32)
    if fmap.ndim == 4:
        return np.stack([yaw_features(f, pool) for f in fmap])
    h, w = fmap.shape[:2]
    ny, nx = h // pool, w // pool
    # square means by OpenCV's area resampling (an integer factor: exact box means)
    x = cv2.resize(np.ascontiguousarray(fmap[:ny * pool, :nx * pool]), (nx, ny),
                   interpolation=cv2.INTER_AREA).reshape(ny * nx * fmap.shape[2])
    x = np.sqrt(np.maximum(x.astype(np.float64), 0.0))
    return x / (np.linalg.norm(x) + 1e-6)


def box_features(box: Sequence[float]) -> np.ndarray:
    """What the learnt initialisation reads of a box (x, y, w, h): ``[1, log(w / h)]``."""
    return np.array([1.0, np.log(box[2] / box[3])])


@dataclass
class ViewModel:
    """What was learnt for one view.

    Attributes
    ----------
    name : str
    yaw : float
        Yaw of the view's initial shape, radians.
    experts : PatchExperts
    pca_mean : (L, window^2) float32
        Mean response map per landmark.
    pca_components : (L, K, window^2) float32
        Orthonormal rows, zero-padded past each landmark's ``n_components``.
    n_components : (L,) int
    stage_weights : (S, L*K + L*Ka, 6 + n_nonrigid) float64
        Rows past ``L*K`` weigh the appearance inputs (zero in stages without them).
    stage_bias : (S, 6 + n_nonrigid) float64
    app_mean : (L, dim) float32
        Mean HOG descriptor per landmark (the appearance PCA).
    app_components : (L, Ka, dim) float32
        Appearance PCA rows, scaled so that the appearance inputs have the response inputs'
        mean variance (``Ka = 0`` without appearance stages).
    stage_appearance : (S,) bool
        Stages that also regress from the appearance inputs.
    init_coef : (2, 6 + n_nonrigid) float64
        Initial parameters in the canvas of a box ``(x, y, w, h)``:
        ``[1, log(w / h)] @ init_coef``.
    fine_experts : PatchExperts or None
        The same classifiers with the fine stages' geometry (None without fine stages).
    fine_pca_mean, fine_pca_components, fine_n_components
        The fine stages' response dictionary (as ``pca_*``; empty without fine stages).
    stage_fine : (S,) bool
        Stages that read fine maps.
    """

    name: str
    yaw: float
    experts: PatchExperts
    pca_mean: np.ndarray
    pca_components: np.ndarray
    n_components: np.ndarray
    stage_weights: np.ndarray
    stage_bias: np.ndarray
    app_mean: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.float32))
    app_components: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 0, 0), np.float32))
    stage_appearance: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    init_coef: np.ndarray = field(default_factory=lambda: np.zeros((2, N_RIGID)))
    fine_experts: PatchExperts | None = None
    fine_pca_mean: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.float32))
    fine_pca_components: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 0, 0), np.float32))
    fine_n_components: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    stage_fine: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def is_fine(self, stage: int) -> bool:
        """Whether ``stage`` reads fine maps."""
        return bool(len(self.stage_fine) and self.stage_fine[stage])

    def experts_at(self, stage: int) -> PatchExperts:
        """The patch experts (with the geometry) of ``stage``'s maps."""
        return self.fine_experts if self.is_fine(stage) else self.experts

    def initial(self, box: np.ndarray, n_params: int) -> np.ndarray:
        """Initial canvas parameters for a box (x, y, w, h), zero-padded to ``n_params``."""
        out = np.zeros(n_params)
        p0 = box_features(box) @ self.init_coef
        out[:min(n_params, len(p0))] = p0[:n_params]
        return out

    def appearance(self, descriptors: np.ndarray) -> np.ndarray:
        """Concatenated appearance projections, (L, dim) -> (L*Ka,) or batched."""
        proj = np.einsum("...ld,lkd->...lk", descriptors - self.app_mean, self.app_components)
        return proj.reshape(*proj.shape[:-2], -1)

    def update(self, responses: np.ndarray, regions: np.ndarray, stage: int) -> np.ndarray:
        """The parameter update of ``stage`` from the maps and regions at the current points.

        Parameters
        ----------
        responses : (L, W, W) float32
        regions : (L, G, G, C) float32
            The HOG regions the maps were computed from (their centre descriptors are the
            appearance inputs).
        stage : int

        Returns
        -------
        (6 + n_nonrigid,) float64
        """
        x = self.project(responses, self.is_fine(stage))
        W = self.stage_weights[stage]
        delta = x @ W[:len(x)] + self.stage_bias[stage]
        if len(self.stage_appearance) and self.stage_appearance[stage]:
            g = self.experts_at(stage).geometry
            centre = np.full((len(regions), 1), (g.window * g.window) // 2)
            app = self.appearance(descriptors_at(regions, centre, g)[:, 0])
            delta += app @ W[len(x):len(x) + len(app)]
        return delta

    def project(self, responses: np.ndarray, fine: bool = False) -> np.ndarray:
        """Concatenated PCA projections of response maps, (L, W, W) -> (L*K,) or batched
        (``fine``: through the fine stages' dictionary)."""
        mean, comps = ((self.fine_pca_mean, self.fine_pca_components) if fine
                       else (self.pca_mean, self.pca_components))
        flat = responses.reshape(*responses.shape[:-3], responses.shape[-3], -1)
        proj = np.einsum("...lw,lkw->...lk", flat - mean, comps)
        return proj.reshape(*proj.shape[:-2], -1)


def r2(angle: float) -> np.ndarray:
    """The (2, 2) rotation by ``angle`` (radians; clockwise in an image whose y points
    down)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def compose(p: np.ndarray, delta: np.ndarray, face_size: float) -> np.ndarray:
    """Apply a reference-frame update ``[ds/s, drx, dry, drz, dtx, dty, dq...]`` to ``p``.

    ``dq`` may be shorter than ``p``'s modes (only the first ones move).
    """
    out = np.array(p, np.float64)
    out[4:6] = p[4:6] + (p[0] / face_size) * r2(p[3]) @ delta[4:6]
    out[0] = p[0] * (1.0 + delta[0])
    out[1:4] = p[1:4] + delta[1:4]
    k = len(delta) - N_RIGID
    out[N_RIGID:N_RIGID + k] += delta[N_RIGID:]
    return out


def update_target(p: np.ndarray, p_true: np.ndarray, face_size: float) -> np.ndarray:
    """The update that :func:`compose` turns ``p`` into ``p_true`` with (same length)."""
    delta = np.empty(len(p_true))
    delta[0] = p_true[0] / p[0] - 1.0
    delta[1:4] = p_true[1:4] - p[1:4]
    delta[3] = (delta[3] + np.pi) % (2 * np.pi) - np.pi
    delta[4:6] = (face_size / p[0]) * r2(-p[3]) @ (p_true[4:6] - p[4:6])
    delta[N_RIGID:] = p_true[N_RIGID:] - p[N_RIGID:len(p_true)]
    return delta



"""Discriminative Response Map Fitting (Asthana et al., CVPR 2013) and the RLMS baseline.

The model (what was learnt) is a 3-D :class:`~frogcli.models.pdm.PDM` shared by three view
models (left, frontal, right by yaw). Each view has HOG patch experts, a per-landmark PCA
dictionary of response maps, and a cascade of linear regressors from the concatenated
projected responses to the update of 16 parameters (6 rigid + the first 10 non-rigid).

Fitting happens in a canvas: the image is warped once per face so that the frontal mean
placed in the face box has the reference face size (``reference.face_size`` pixels: the larger
side of the frontal mean's landmark box), upright, its model origin at the canvas centre, and
the dense HOG of that canvas is computed once. Every view and iteration reads response maps
from it around the current points; DRMF regresses the parameter update from them, RLMS
(Saragih et al. 2011) moves each point by a kernel mean-shift over its map and solves a
regularised Gauss-Newton step of the PDM. The DRMF update ``[ds/s, drx, dry, drz, dtx, dty,
dq]`` is composed exactly (``s``, ``rz``, ``t`` are a 2-D similarity on top of the rest, see
:mod:`frogcli.models.pdm`). Which views run is chosen from the box: a ridge regressor from the
pooled HOG of the canvas estimates the face's yaw, and the ``views.keep`` views whose centres
are nearest it are fitted (with ``views.select_after`` N, only one of them goes on after N
iterations: the best-scoring one, or the one whose yaw centre is nearest the yaw the
best-scoring fit estimates, ``views.select``). The fits that reach the end are combined
(``views.combine``): the best-scoring one, or the average of their parameters (the views
share the PDM) weighted by the softmax of score / ``views.temperature``. The 16-parameter
result can be polished by a few RLMS iterations over all modes (``rlms.polish_sigmas_px``),
and the polished points freed from the PDM by linear refinement stages (``refine``, SDM-like:
a ridge map from the HOG descriptors at all the points, read from the same canvas map, and
from the current shape to every point's move; learnt from DRMF fits of the training faces),
then by more such stages in a finer canvas aligned to the refined points. When a ridge
regressor reads a large roll from the upright canvas, the canvas is rotated by it first.

Training follows the paper's Algorithm 1: perturbed initialisations (translation, rotation,
scale at the reference size, applied to the canvas frame as a detector's box error would be,
plus non-rigid noise) of every training image, fitted exactly as at test time; after each
stage, the samples whose RMSE fell below ``cascade.converged_rmse_px`` leave and are replaced
by fresh perturbations of the same images.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from frogcli.config import config_to_dict
from frogcli.errors import ArtefactError, ConfigError, DataError, NotFittedError
from frogcli.features.hog_maps import hog_map
from frogcli.io.artefacts import (
    SHIPPED_MODELS,
    Artefact,
    read_artefact,
    resolve_model_path,
    write_artefact,
)
from frogcli.io.landmarks import landmark_box
from frogcli.models.patch_experts import (
    PatchExperts,
    PatchGeometry,
    SampledMap,
    descriptors_at,
    gather_regions,
    mirrored_descriptors,
    point_descriptors,
)
from frogcli.models.pdm import N_RIGID, PDM, mirror_points

FORMAT = "drmf"
FORMAT_VERSION = 7  # 2: per-stage appearance inputs (version 1 files read as response-only);
# 3: learnt initial parameters per view (older files start from the mean placed in the box)
# and fine stages (maps at a finer step, their own response dictionary); 4: the yaw
# regressor that chooses the views to fit (older files fit every view, the best score wins);
# 5: the free-landmark refinement stages (older files end with the PDM fit); 6: refinement
# stages in the canvas aligned to the refined points, the roll regressor and one view for a
# yaw near a view's centre (older files have none and keep views.keep views); 7: the aligned
# stages read a canvas placed by the mirror-symmetric template and average every move with the
# mirrored canvas's (older files: the mean's similarity, one reading)
VIEW_NAMES = ("left", "frontal", "right")
FITTERS = ("drmf", "rlms", "mean-shape")
DEFAULT_MODEL = SHIPPED_MODELS / "drmf-default.h5"
_HINT = "train one with `frog train-drmf --data DIR -o drmf.h5` or use --model default"

StageCallback = Callable[[str, int, int], None]


# ----------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ReferenceConfig:
    """The normalised frame: face size (pixels) and the square canvas the face is warped to."""

    face_size: float = 100.0
    canvas: int = 176


@dataclass(frozen=True)
class PDMConfig:
    """Point distribution model: share of variance kept, upper bound on the modes."""

    variance: float = 0.95
    max_modes: int = 40


@dataclass(frozen=True)
class ExpertsConfig:
    """HOG patch experts (see :class:`~frogcli.models.patch_experts.PatchGeometry`)."""

    cell: int = 6
    n_bins: int = 9
    patch_cells: int = 5
    window: int = 11
    step: int = 2
    C: float = 0.5
    n_negatives: int = 12
    negative_min_px: float = 4.0
    max_samples: int = 2000


@dataclass(frozen=True)
class DictionaryConfig:
    """Response-map PCA: share of variance kept per landmark, samples it is learnt from; and
    the components per landmark of the HOG-descriptor PCA of the appearance stages."""

    variance: float = 0.85
    max_samples: int = 3000
    appearance_components: int = 16


@dataclass(frozen=True)
class CascadeConfig:
    """Regression cascade and the perturbations of Algorithm 1 (reference-frame pixels).

    The last ``appearance_stages`` stages (all if there are fewer) regress from the projected
    response maps plus the PCA-projected HOG descriptors at the current points (still one
    linear map per stage). The last ``fine_stages`` stages read their response maps
    ``fine_step`` pixels apart (the same window, so a smaller search range) through a response
    dictionary of their own: coarse to fine.
    """

    n_stages: int = 5
    n_nonrigid: int = 10
    regressor: Literal["ridge", "svr"] = "ridge"
    alphas: tuple[float, ...] = (0.01, 0.1, 1.0, 10.0, 100.0)
    svr_C: float = 0.1
    svr_epsilon: float = 0.1
    n_perturbations: int = 4
    translation_px: float = 10.0
    rotation_deg: float = 5.0
    scale: float = 0.1
    nonrigid_sd: float = 0.5
    converged_rmse_px: float = 1.5
    max_samples: int = 16000
    appearance_stages: int = 0
    fine_stages: int = 0
    fine_step: int = 1


@dataclass(frozen=True)
class ViewsConfig:
    """Views by yaw: centres (degrees), the half width of each view's training range, after
    how many iterations only one view goes on (0: the kept views all go to the end) and which
    (``"score"``: the best-scoring one; ``"yaw"``: the one whose centre is nearest the yaw the
    best-scoring one estimates); the initial shape (``"box"``: the view's mean placed in the
    box; ``"learnt"``: the least-squares map from the box's aspect ratio to the view's
    training parameters).

    ``keep``: views fitted per face, those whose centres are nearest the yaw that a ridge
    regressor (weight ``yaw_ridge``) estimates from the canvas HOG pooled over
    ``yaw_pool_px`` squares (0: all views). ``combine``: what the fits that reach the end
    give (``"best"``: the best-scoring fit; ``"average"``: their parameters weighted by the
    softmax of score / ``temperature``). ``single_within_deg``: a face whose estimated yaw is
    this near a view's centre is fitted with that view only (about half the time of two
    views; on the validation faces 5 deg fits 73 of 191 faces with one view: 2.4 ms/face
    less on average, for 0.04 points more inter-pupil NME, 5.52 against 5.48 %).

    Roll: the box is upright, but the cascade learnt to undo only ``cascade.rotation_deg`` of
    in-plane rotation. A ridge regressor (weight ``roll_ridge``, the same pooled canvas HOG as
    the yaw's) estimates the face's roll from the box's canvas; beyond ``roll_min_deg`` the
    canvas is rotated by it about the box centre (one more features pass) before fitting. It
    learns from every training face's canvas and ``roll_copies`` copies of the face rotated
    by up to ``roll_range_deg`` (uniform), each in the tight box of the rotated face. On the
    validation faces it errs by 3.7 deg on average (6.0 for "always upright"), rotates 47 of
    191 canvases, and the fits improve from 5.70 to 5.52 % inter-pupil NME (one face that
    leant 25 deg went from 41 % to 6 %)."""

    yaw_deg: tuple[float, float, float] = (-30.0, 0.0, 30.0)
    half_width_deg: float = 25.0
    select_after: int = 0
    select: Literal["score", "yaw"] = "score"
    init: Literal["box", "learnt"] = "learnt"
    keep: int = 2
    combine: Literal["best", "average"] = "average"
    temperature: float = 2.0
    yaw_pool_px: int = 8
    yaw_ridge: float = 0.1
    single_within_deg: float = 5.0
    roll_min_deg: float = 8.0
    roll_ridge: float = 0.3
    roll_copies: int = 2
    roll_range_deg: float = 40.0


@dataclass(frozen=True)
class RLMSConfig:
    """RLMS fitter: kernel widths per iteration (reference pixels), shape-prior weight (px^2);
    and the kernel widths and shape-prior weight of the RLMS iterations over all modes that
    polish a DRMF fit (no widths: the 16-parameter cascade alone)."""

    sigmas_px: tuple[float, ...] = (6.0, 4.0, 3.0, 2.0, 2.0)
    reg: float = 5.0
    polish_sigmas_px: tuple[float, ...] = (2.0,)
    polish_reg: float = 2.0


@dataclass(frozen=True)
class RefineConfig:
    """Free-landmark refinement of a DRMF fit (after the polish; SDM-like, still linear).

    Each of ``n_stages`` stages moves every point by a linear map of the HOG descriptors at
    all the current points (per landmark PCA, ``components`` whitened projections: the
    patch experts' descriptor layout, read from the fit's canvas HOG map, so it costs no
    extra features pass) and of the current shape (standardised, times ``shape_weight``:
    the weaker regularisation of the 136 shape inputs). The ridge weight is chosen from
    ``alphas`` (relative to the mean eigenvalue) on held-out training images. It learns
    from ``n_fits`` DRMF fits of every training face (and mirror) from its tight box
    shifted and scaled by a relative sd ``jitter`` (0 stages: the PDM fit is the result).
    The fits it learns from should err as the fits it will refine. On the validation faces,
    fitted from tight boxes, jitter 0 gave 5.78 % inter-pupil NME, 0.015 5.84 %, 0.03 5.89 %
    and 0.06 7.31 % (it learns to undo larger errors than it meets); fitted from detector
    boxes, jitter 0 made the fits worse than no refinement (inter-ocular 6.32 % against
    5.90 %) and 0.03 better (5.75 %): 0.03 serves both.

    Every stage (these and the aligned ones below) also learns from ``augment`` copies of
    each fit whose points are moved by ``augment_scale`` times another fit's error: the
    training faces' fits are in-sample and err less than fits of new faces (RMSE 4.3 against
    5.3 px in the aligned canvas), so without the copies the stages learn too small moves and
    a too weak regularisation. For this stage the copies took the validation fits from 5.55
    to 5.51 % (median 4.97 to 4.87 %).

    Then ``aligned_stages`` stages of the same kind read a second, finer canvas: the image
    warped by the similarity that places the frontal mean on the refined points, at
    ``aligned_face_size`` px in an ``aligned_canvas`` px square, HOG cells of
    ``aligned_cell`` px (the box's canvas has the reference size and the experts' cells).
    Each stage has its own descriptor PCA. They learn from the same fits, refined (the
    fits, not their copies), with copies of their own.

    With ``aligned_mirror`` the aligned canvas is placed by a mirror-symmetric template
    (:meth:`PDM.symmetric_frontal`), so the mirror of a face's aligned canvas is the aligned
    canvas of the mirrored face, which the stages learnt from too (training adds every
    face's mirror). Each aligned stage then also reads the mirrored canvas at the mirrored
    points, from the same HOG map (:func:`mirrored_descriptors`: no second features pass),
    and moves the points by the mean of its two moves (the mirrored one mirrored back). It
    learns from the rows of both readings. On the validation faces this took the shipped
    model from 5.51 to 5.41 % inter-pupil (outer-corner AUC 0.511 to 0.520) for about
    0.5 ms/face. In a prototype that retrained only these stages, the template alone changed
    nothing (5.49 %), reading the mirror at test time only gave 5.41 % and learning from
    both readings 5.38 %.
    """

    n_stages: int = 1
    components: int = 24
    shape_weight: float = 10.0
    alphas: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0)
    n_fits: int = 2
    jitter: float = 0.03
    aligned_stages: int = 2
    aligned_face_size: float = 150.0
    aligned_canvas: int = 190
    aligned_cell: int = 4
    augment: int = 2
    augment_scale: float = 0.7
    aligned_mirror: bool = True


@dataclass(frozen=True)
class DetectorConfig:
    """Store a face detector (A's FaceDetector, fitted on the training images) in the model."""

    enabled: bool = True
    max_fit_images: int = 400


@dataclass(frozen=True)
class DRMFConfig:
    """Configuration of ``frog train-drmf`` (documented in ``configs/drmf.yaml``)."""

    seed: int = 0
    mirror: bool = True
    max_faces: int = 0
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    pdm: PDMConfig = field(default_factory=PDMConfig)
    experts: ExpertsConfig = field(default_factory=ExpertsConfig)
    dictionary: DictionaryConfig = field(default_factory=DictionaryConfig)
    cascade: CascadeConfig = field(default_factory=CascadeConfig)
    views: ViewsConfig = field(default_factory=ViewsConfig)
    rlms: RLMSConfig = field(default_factory=RLMSConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)

    def __post_init__(self) -> None:
        if self.cascade.n_stages < 1 or self.cascade.n_nonrigid < 0:
            raise ConfigError("cascade: n_stages must be >= 1 and n_nonrigid >= 0")
        if not 0 <= self.cascade.fine_stages < self.cascade.n_stages:
            raise ConfigError("cascade.fine_stages must be >= 0 and below cascade.n_stages")
        if self.cascade.fine_step < 1 or self.experts.cell % self.cascade.fine_step:
            raise ConfigError(f"cascade.fine_step {self.cascade.fine_step}: must divide "
                              f"experts.cell ({self.experts.cell})")
        if self.cascade.appearance_stages < 0 or self.dictionary.appearance_components < 1:
            raise ConfigError("cascade.appearance_stages must be >= 0 and "
                              "dictionary.appearance_components >= 1")
        if not 0 < self.pdm.variance <= 1 or not 0 < self.dictionary.variance <= 1:
            raise ConfigError("pdm.variance and dictionary.variance must be in (0, 1]")
        v = self.views
        if v.keep < 0 or v.select_after < 0 or v.temperature <= 0 or v.yaw_ridge <= 0:
            raise ConfigError("views: keep and select_after must be >= 0, temperature and "
                              "yaw_ridge > 0")
        if (v.single_within_deg < 0 or v.roll_min_deg < 0 or v.roll_ridge <= 0
                or v.roll_copies < 0 or not 0 <= v.roll_range_deg <= 90):
            raise ConfigError("views: single_within_deg, roll_min_deg and roll_copies must be "
                              ">= 0, roll_ridge > 0, roll_range_deg in [0, 90]")
        r = self.refine
        if (r.n_stages < 0 or r.components < 1 or r.shape_weight < 0 or r.n_fits < 1
                or r.jitter < 0 or not r.alphas or min(r.alphas) <= 0):
            raise ConfigError("refine: n_stages must be >= 0, components and n_fits >= 1, "
                              "shape_weight and jitter >= 0, alphas positive")
        if (r.aligned_stages < 0 or r.aligned_face_size < 8 or r.aligned_cell < 1
                or r.aligned_canvas < r.aligned_face_size or r.augment < 0
                or r.augment_scale < 0):
            raise ConfigError("refine: aligned_stages and augment must be >= 0, "
                              "aligned_face_size >= 8, aligned_canvas >= aligned_face_size, "
                              "aligned_cell >= 1, augment_scale >= 0")
        if not 1 <= v.yaw_pool_px <= self.reference.canvas // 2:
            raise ConfigError(f"views.yaw_pool_px {v.yaw_pool_px}: expected 1 .. "
                              f"{self.reference.canvas // 2} (half the canvas)")


def geometry_of(config: DRMFConfig, fine: bool = False) -> PatchGeometry:
    """The patch geometry of a configuration (``fine``: of its fine stages)."""
    e = config.experts
    return PatchGeometry(cell=e.cell, n_bins=e.n_bins, patch_cells=e.patch_cells,
                         window=e.window, step=config.cascade.fine_step if fine else e.step)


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


def _config_from_dict(cls: type, data: dict[str, Any]) -> Any:
    kwargs = {}
    hints = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in data.items():
        if key not in hints:
            continue
        default = hints[key].default_factory if hints[key].default_factory is not \
            dataclasses.MISSING else None
        sub = default() if default is not None else None
        if sub is not None and dataclasses.is_dataclass(sub):
            kwargs[key] = _config_from_dict(type(sub), value)
        else:
            kwargs[key] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


# ---------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class FitResult:
    """One fitted face.

    Attributes
    ----------
    points : (68, 2) float64
        0-based (x, y) pixels in the image.
    pose_deg : (3,) float64
        Pitch, yaw, roll in degrees (yaw > 0: the face turns towards the image's right edge;
        roll > 0: clockwise in the image, whose y axis points down).
    score : float
        Sum over the landmarks of the patch experts' probability at the fitted points.
    view : str
        ``"left"``, ``"frontal"`` or ``"right"``: the best-scoring view (whose experts
        scored an average of several views' fits).
    n_iter : int
        Iterations (cascade stages for DRMF).
    """

    points: np.ndarray
    pose_deg: np.ndarray
    score: float
    view: str
    n_iter: int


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


@dataclass
class Refiner:
    """What the refinement stages learnt (see :class:`RefineConfig`), in canvas pixels.

    Attributes
    ----------
    mean : (L, dim) float32
        Mean descriptor per landmark.
    components : (L, K, dim) float32
        Per-landmark PCA rows divided by their sd (whitened projections).
    shape_mean : (2L,) float64
        Mean canvas shape ``(x0, y0, x1, ...)`` of the training fits.
    shape_scale : float
        Divisor of the centred shape (its sd / ``shape_weight``).
    weights : (S, L*K + 2L, 2L) float64
        Per stage: from the inputs (:meth:`inputs`) to the points' moves.
    bias : (S, 2L) float64
    """

    mean: np.ndarray
    components: np.ndarray
    shape_mean: np.ndarray
    shape_scale: float
    weights: np.ndarray
    bias: np.ndarray

    def inputs(self, descriptors: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The regression inputs of descriptors ``(..., L, dim)`` at points ``(..., L, 2)``:
        ``(..., L*K + 2L)`` (the whitened projections, then the scaled centred shape)."""
        app = np.einsum("...ld,lkd->...lk", descriptors - self.mean, self.components)
        flat = points.reshape(*points.shape[:-2], -1)
        return np.concatenate([app.reshape(*app.shape[:-2], -1),
                               (flat - self.shape_mean) / self.shape_scale], axis=-1)

    def step(self, fmap: np.ndarray, points: np.ndarray, geometry: PatchGeometry,
             stage: int, mirror_width: int | None = None) -> np.ndarray:
        """The points ``(L, 2)`` moved by ``stage``, reading the canvas HOG map ``fmap``.
        ``mirror_width``: the canvas's width; the move is the mean of this one and the
        move read in the mirrored canvas at the mirrored points, mirrored back."""
        descriptors = point_descriptors(fmap, points, geometry)
        if mirror_width is not None:  # both readings in one batch
            flipped = mirror_points(points, mirror_width)
            descriptors = np.stack([descriptors,
                                    mirrored_descriptors(fmap, flipped, geometry)])
            points = np.stack([points, flipped])
        x = self.inputs(descriptors, points)
        moved = points + (x @ self.weights[stage] + self.bias[stage]).reshape(points.shape)
        if mirror_width is None:
            return moved
        return 0.5 * (moved[0] + mirror_points(moved[1], mirror_width))

    def to_arrays(self, prefix: str) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """The artefact arrays (keys under ``prefix``) and their units."""
        arrays = {prefix + "mean": self.mean, prefix + "components": self.components,
                  prefix + "shape_mean": self.shape_mean,
                  prefix + "shape_scale": np.array(self.shape_scale),
                  prefix + "weights": self.weights, prefix + "bias": self.bias}
        units = {prefix + "shape_mean": "canvas px", prefix + "shape_scale": "canvas px",
                 prefix + "weights": "canvas px per input", prefix + "bias": "canvas px"}
        return arrays, units

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str, n_points: int, dim: int,
                    n_stages: int) -> Refiner:
        """Read :meth:`to_arrays`; ValueError (KeyError if missing) unless the arrays match
        ``n_points`` landmarks, descriptors of ``dim`` and ``n_stages`` stages."""
        r = cls(mean=np.asarray(arrays[prefix + "mean"], np.float32),
                components=np.asarray(arrays[prefix + "components"], np.float32),
                shape_mean=np.asarray(arrays[prefix + "shape_mean"], np.float64),
                shape_scale=float(arrays[prefix + "shape_scale"]),
                weights=np.asarray(arrays[prefix + "weights"], np.float64),
                bias=np.asarray(arrays[prefix + "bias"], np.float64))
        n_in = r.components.shape[0] * r.components.shape[1] + 2 * n_points
        if (r.mean.shape != (n_points, dim) or r.components.shape[0] != n_points
                or r.weights.shape != (n_stages, n_in, 2 * n_points)
                or r.bias.shape != (n_stages, 2 * n_points)):
            raise ValueError(f"the {prefix.rstrip('/')} arrays do not match the landmarks, "
                             "the descriptor and the refine stages")
        return r


# ------------------------------------------------------------------------------- geometry
def _r2(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def compose(p: np.ndarray, delta: np.ndarray, face_size: float) -> np.ndarray:
    """Apply a reference-frame update ``[ds/s, drx, dry, drz, dtx, dty, dq...]`` to ``p``.

    ``dq`` may be shorter than ``p``'s modes (only the first ones move).
    """
    out = np.array(p, np.float64)
    out[4:6] = p[4:6] + (p[0] / face_size) * _r2(p[3]) @ delta[4:6]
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
    delta[4:6] = (face_size / p[0]) * _r2(-p[3]) @ (p_true[4:6] - p[4:6])
    delta[N_RIGID:] = p_true[N_RIGID:] - p[N_RIGID:len(p_true)]
    return delta


# ----------------------------------------------------------------------------------- model
@dataclass
class _FitState:
    """One view being fitted: its canvas parameters and latest score."""

    view: ViewModel
    p: np.ndarray
    score: float = -np.inf


class DRMF:
    """Multiview DRMF face model (see the module docstring).

    Parameters
    ----------
    config : DRMFConfig, optional

    Attributes
    ----------
    pdm_ : PDM
    views_ : list of ViewModel
        In the order left, frontal, right.
    yaw_coef_ : (D,) float64 or None
        Ridge regressor from :func:`yaw_features` of the box's canvas to the face's yaw
        (radians), with ``yaw_intercept_``; None in models before format 4 (every view is
        fitted).
    refiner_ : Refiner or None
        The free-landmark refinement of a DRMF fit (None without refinement stages or in
        models before format 5).
    roll_coef_ : (D,) float64 or None
        Ridge regressor from :func:`yaw_features` of the box's canvas to the face's roll
        (radians), with ``roll_intercept_``; None in models before format 6 (the canvas stays
        upright).
    aligned_ : list of Refiner
        One single-stage refiner per refinement stage in the aligned canvas (see
        ``refine.aligned_stages``; none in models before format 6).
    detector : FaceDetector or None
        Maps OpenCV detections to tight landmark boxes (None when trained without).
    provenance_, metrics_ : dict
    """

    def __init__(self, config: DRMFConfig | None = None) -> None:
        self.config = config or DRMFConfig()
        self.refiner_: Refiner | None = None
        self.aligned_: list[Refiner] = []
        self.detector: Any = None
        self.yaw_coef_: np.ndarray | None = None
        self.yaw_intercept_ = 0.0
        self.roll_coef_: np.ndarray | None = None
        self.roll_intercept_ = 0.0
        self.provenance_: dict[str, Any] = {}
        self.metrics_: dict[str, Any] = {}

    # ---- frames and features
    @property
    def geometry(self) -> PatchGeometry:
        return geometry_of(self.config)

    def _check(self) -> None:
        if not hasattr(self, "views_"):
            raise NotFittedError("DRMF used before fit or load: " + _HINT)

    @property
    def aligned_size(self) -> tuple[float, int]:
        """Face size and canvas side (px) of the aligned canvas (``refine.aligned_*``)."""
        r = self.config.refine
        return r.aligned_face_size, r.aligned_canvas

    @property
    def aligned_geometry(self) -> PatchGeometry:
        """The descriptor layout read in the aligned canvas: the experts' descriptor with
        ``refine.aligned_cell`` px cells."""
        cell = self.config.refine.aligned_cell
        return dataclasses.replace(self.geometry, cell=cell, step=cell)

    def _affine(self, p: np.ndarray, flip_width: int | None = None,
                size: tuple[float, int] | None = None) -> np.ndarray:
        """(2, 3) map from canvas pixels to image pixels for parameters ``p``: the reference
        canvas, or the canvas of ``size`` (face size, canvas side)."""
        ref = self.config.reference
        face, side = size or (ref.face_size, ref.canvas)
        c = (side - 1) / 2.0
        A = (p[0] / face) * _r2(p[3])
        b = p[4:6] - A @ np.array([c, c])
        M = np.hstack([A, b[:, None]])
        if flip_width is not None:  # the sample lives in the mirrored image
            M = np.array([[-1.0, 0.0, flip_width - 1.0], [0.0, 1.0, 0.0]]) @ np.vstack(
                [M, [0.0, 0.0, 1.0]])
        return M

    def image_points(self, points: np.ndarray, frame: np.ndarray,
                     size: tuple[float, int] | None = None) -> np.ndarray:
        """Canvas points ``(N, 2)`` of ``frame`` (and ``size``, as in :meth:`_affine`) in the
        image (its frame's coordinates)."""
        M = self._affine(frame, size=size)
        return points @ M[:, :2].T + M[:, 2]

    def canvas_points(self, points: np.ndarray, frame: np.ndarray,
                      size: tuple[float, int] | None = None) -> np.ndarray:
        """Inverse of :meth:`image_points`."""
        inverse = cv2.invertAffineTransform(self._affine(frame, size=size))
        return points @ inverse[:, :2].T + inverse[:, 2]

    def _warp(self, gray: np.ndarray, frame: np.ndarray, flip_width: int | None = None,
              size: tuple[float, int] | None = None) -> np.ndarray:
        side = (size or (0.0, self.config.reference.canvas))[1]
        return cv2.warpAffine(gray, self._affine(frame, flip_width, size), (side, side),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)

    def aligned_canvas(self, gray: np.ndarray, points: np.ndarray,
                       flip_width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The aligned canvas of image points ``(68, 2)``: the frame of the similarity that
        places the frontal mean (with ``refine.aligned_mirror``: the symmetric template) on
        them, and the image warped to it (:attr:`aligned_size`)."""
        frame = self.pdm_.similarity_init(points, n_modes=0,
                                          symmetric=self.config.refine.aligned_mirror)
        return frame, self._warp(gray, frame, flip_width, self.aligned_size)

    def aligned_map(self, canvas: np.ndarray) -> np.ndarray:
        """Dense HOG map of an aligned canvas (``refine.aligned_cell`` px cells)."""
        g = self.aligned_geometry
        return hog_map(canvas, cell=g.cell, n_bins=g.n_bins)

    def _hog(self, canvas: np.ndarray) -> np.ndarray:
        g = self.geometry
        return hog_map(canvas, cell=g.cell, n_bins=g.n_bins)

    def features(self, gray: np.ndarray, frame: np.ndarray, flip_width: int | None = None
                 ) -> np.ndarray:
        """Dense HOG of the canvas of ``frame`` (warp + HOG: the "features" stage).

        Parameters
        ----------
        gray : (H, W) uint8
        frame : (>= 6,) float
            Parameters whose ``(s, rz, tx, ty)`` define the canvas: the face of scale ``s``
            appears with the reference face size, upright, its model origin at the centre.
        flip_width : int, optional
            Read the horizontally mirrored image of this width (training on mirrors).

        Returns
        -------
        (canvas, canvas, n_bins) float32
        """
        return self._hog(self._warp(gray, frame, flip_width))

    def to_canvas(self, p: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Image parameters ``p`` expressed in the canvas of ``frame``."""
        ref = self.config.reference
        c = (ref.canvas - 1) / 2.0
        out = np.array(p, np.float64)
        out[0] = p[0] * ref.face_size / frame[0]
        out[3] = p[3] - frame[3]
        out[4:6] = (ref.face_size / frame[0]) * _r2(-frame[3]) @ (p[4:6] - frame[4:6]) + c
        return out

    def from_canvas(self, p: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_canvas`."""
        ref = self.config.reference
        c = (ref.canvas - 1) / 2.0
        out = np.array(p, np.float64)
        out[0] = p[0] * frame[0] / ref.face_size
        out[3] = p[3] + frame[3]
        out[4:6] = (frame[0] / ref.face_size) * _r2(frame[3]) @ (p[4:6] - c) + frame[4:6]
        return out

    def canvas_init(self, yaw: float, n_modes: int) -> np.ndarray:
        """The mean at ``yaw`` placed in a box, in the canvas of the box's frontal frame (the
        same for every square box: the canvas is defined by the box)."""
        face = self.config.reference.face_size
        frame = self.init_params((0.0, 0.0, face, face), 0.0, 0)
        return self.to_canvas(self.init_params((0.0, 0.0, face, face), yaw, n_modes), frame)

    def box_init(self, yaw: float, n_modes: int) -> np.ndarray:
        """``init_coef`` (2, 6 + n_modes) of ``views.init = "box"``: :meth:`canvas_init`,
        whatever the box's aspect ratio."""
        return np.vstack([self.canvas_init(yaw, n_modes), np.zeros(N_RIGID + n_modes)])

    # ---- initialisation
    def init_params(self, box: Sequence[float], yaw: float, n_modes: int) -> np.ndarray:
        """The mean shape at ``yaw`` (radians) placed in a tight landmark box (x, y, w, h)."""
        base = np.zeros(N_RIGID + n_modes)
        base[0], base[2] = 1.0, yaw
        pts = self.pdm_.project(base)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        x, y, w, h = (float(v) for v in box)
        scale = 0.5 * (w / (hi[0] - lo[0]) + h / (hi[1] - lo[1]))
        base[0] = scale
        base[4:6] = np.array([x + w / 2.0, y + h / 2.0]) - scale * (lo + hi) / 2.0
        return base

    # ---- fitting
    def fit(self, image: np.ndarray, box: Sequence[float], fitter: str = "drmf") -> FitResult:
        """Fit the 68 landmarks of the face in ``box``.

        The image is warped once to the canvas of the box (the frontal mean in the box
        appears at the reference size; rotated by the estimated roll if it is large, see
        :meth:`box_canvas`); every view and iteration reads that HOG map.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) uint8
            Gray or BGR image.
        box : (x, y, w, h) float
            Tight bounding box of the 68 landmarks, pixels.
        fitter : {"drmf", "rlms", "mean-shape"}
            ``"mean-shape"``: the frontal view's initial shape in the box, no iterations
            (``views.init``: its mean training shape by the learnt box map, or the PDM mean
            placed in the box).

        Returns
        -------
        FitResult
            The fits of the views kept for the box (:meth:`kept_views`) combined at the end
            (:meth:`combine`; ``view`` is the best-scoring one), or the view chosen after
            ``views.select_after`` iterations (:meth:`select_view`), polished and (DRMF
            only) refined (:meth:`refine`, then :meth:`refine_aligned`; the pose and score
            are the PDM fit's);
            ``"mean-shape"``: the frontal view.
        """
        self._check()
        if fitter not in FITTERS:
            raise ConfigError(f"fitter {fitter!r}: choose one of {', '.join(FITTERS)}")
        box = np.asarray(box, np.float64).ravel()
        if box.shape != (4,) or not np.isfinite(box).all() or box[2] <= 1 or box[3] <= 1:
            raise DataError(f"face box {box.tolist()}: expected (x, y, w, h) with w, h > 1")
        gray = _gray(image)
        frame, fmap = self.box_canvas(gray, box, upright=fitter == "mean-shape")
        p, points, score, view, n_iter = self.fit_canvas(fmap, box, fitter)
        result = self._result(p, points, frame, score, view, n_iter)
        if fitter != "drmf" or not self.aligned_:
            return result
        return dataclasses.replace(result, points=self.refine_aligned(gray, result.points),
                                   n_iter=n_iter + len(self.aligned_))

    def box_canvas(self, gray: np.ndarray, box: Sequence[float], flip_width: int | None = None,
                   upright: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The canvas a box is fitted in: its frame and HOG map (the "features" stage).

        The frontal mean placed in the box appears at the reference size; if the roll that
        :meth:`estimate_roll` reads from that canvas exceeds ``views.roll_min_deg`` (and not
        ``upright``), the canvas is rotated by it about the box centre and computed again.
        ``flip_width``: the box is in the mirrored image (as in :meth:`features`).
        """
        box = np.asarray(box, np.float64)
        frame = self.init_params(box, 0.0, 0)
        fmap = self.features(gray, frame, flip_width)
        roll = np.nan if upright else self.estimate_roll(fmap)
        if not abs(roll) > np.radians(self.config.views.roll_min_deg):  # NaN: no regressor
            return frame, fmap
        centre = box[:2] + box[2:] / 2.0
        frame[3] = roll
        frame[4:6] = centre + _r2(roll) @ (frame[4:6] - centre)
        return frame, self.features(gray, frame, flip_width)

    def fit_canvas(self, fmap: np.ndarray, box: np.ndarray, fitter: str = "drmf"
                   ) -> tuple[np.ndarray, np.ndarray | None, float, str, int]:
        """:meth:`fit` in the canvas of ``box`` whose HOG map is ``fmap``.

        Returns
        -------
        p : (6 + k,) float64
            Canvas parameters.
        points : (68, 2) float64 or None
            Canvas points moved by the refinement stages (None without them: the
            projection of ``p``).
        score : float
        view : str
        n_iter : int
        """
        if fitter == "mean-shape":
            view = self.views_[len(self.views_) // 2]
            p = view.initial(box, view.stage_bias.shape[1])
            regions = gather_regions(fmap, self.pdm_.project(p), self.geometry)
            score = float(view.experts.centre_response(regions).sum())
            return p, None, score, view.name, 0
        views = self.kept_views(fmap)
        maps = SampledMap(fmap)
        if fitter == "drmf":
            states = [_FitState(v, v.initial(box, v.stage_bias.shape[1])) for v in views]
            n_iter = len(views[0].stage_weights)
            step = self._drmf_step
        else:
            states = [_FitState(v, v.initial(box, N_RIGID + self.pdm_.n_modes))
                      for v in views]
            n_iter = len(self.config.rlms.sigmas_px)
            step = self._rlms_iteration
        select = self.config.views.select_after
        for it in range(n_iter):
            for state in states:
                step(maps, state, it)
            if it + 1 == select and len(states) > 1:
                states = [self.select_view(states)]
        best = self.combine(states)
        if fitter == "drmf":
            n_iter += self.polish(maps, best)
        if not np.isfinite(best.score):  # an average that no polish has scored
            responses, pts, _ = self._maps(maps, best, best.view.experts)
            best.score = self._score_at(responses, pts, pts, best.view.experts.geometry)
        points = None
        if fitter == "drmf" and self.refiner_ is not None:
            points = self.refine(fmap, self.pdm_.project(best.p))
            n_iter += len(self.refiner_.weights)
        return best.p, points, best.score, best.view.name, n_iter

    def refine(self, fmap: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Canvas points ``(68, 2)`` moved by every refinement stage (``refiner_``)."""
        assert self.refiner_ is not None
        for stage in range(len(self.refiner_.weights)):
            points = self.refiner_.step(fmap, points, self.geometry, stage)
        return points

    def refine_aligned(self, gray: np.ndarray, points: np.ndarray,
                       flip_width: int | None = None) -> np.ndarray:
        """Image points ``(68, 2)`` moved by every stage in their aligned canvas
        (``aligned_``; ``flip_width``: of the mirrored image, as in :meth:`features`)."""
        if not self.aligned_:
            return points
        frame, canvas = self.aligned_canvas(gray, points, flip_width)
        fmap, size = self.aligned_map(canvas), self.aligned_size
        moved = self.canvas_points(points, frame, size)
        mirror = size[1] if self.config.refine.aligned_mirror else None
        for refiner in self.aligned_:
            moved = refiner.step(fmap, moved, self.aligned_geometry, 0, mirror)
        return self.image_points(moved, frame, size)

    def estimate_yaw(self, fmap: np.ndarray) -> float:
        """The face's yaw (radians) estimated from the HOG map of its box's canvas (see
        ``yaw_coef_``); NaN for a model without the regressor."""
        if self.yaw_coef_ is None:
            return float("nan")
        x = yaw_features(fmap, self.config.views.yaw_pool_px)
        return float(x @ self.yaw_coef_ + self.yaw_intercept_)

    def estimate_roll(self, fmap: np.ndarray) -> float:
        """The face's roll (radians, the PDM's ``rz``) estimated from the HOG map of its
        box's canvas (see ``roll_coef_``); NaN for a model without the regressor."""
        if self.roll_coef_ is None:
            return float("nan")
        x = yaw_features(fmap, self.config.views.yaw_pool_px)
        return float(x @ self.roll_coef_ + self.roll_intercept_)

    def kept_views(self, fmap: np.ndarray) -> list[ViewModel]:
        """The views fitted to the face of this canvas HOG map: the ``views.keep`` whose
        centres are nearest :meth:`estimate_yaw`, in model order (all of them with keep 0,
        at least as many as views, or no regressor); only the nearest if it is within
        ``views.single_within_deg``."""
        keep = self.config.views.keep
        if not keep or keep >= len(self.views_) or self.yaw_coef_ is None:
            return list(self.views_)
        yaw = self.estimate_yaw(fmap)
        distance = np.array([abs(v.yaw - yaw) for v in self.views_])
        order = np.argsort(distance, kind="stable")
        if distance[order[0]] < np.radians(self.config.views.single_within_deg):
            keep = 1
        return [self.views_[i] for i in sorted(order[:keep])]

    def combine(self, states: list[_FitState]) -> _FitState:
        """What the fits that reached the end give (``views.combine``): the best-scoring one,
        or a new state whose parameters are theirs weighted by softmax(score / temperature),
        on the best one's view (the views share the PDM), not scored yet (score -inf)."""
        best = max(states, key=lambda s: s.score)
        if self.config.views.combine == "best" or len(states) == 1:
            return best
        scores = np.array([s.score for s in states])
        w = np.exp((scores - scores.max()) / self.config.views.temperature)
        p = np.tensordot(w / w.sum(), np.stack([s.p for s in states]), axes=1)
        return _FitState(best.view, p)

    def polish(self, maps: SampledMap, state: _FitState) -> int:
        """Polish a DRMF fit in place by ``rlms.polish_sigmas_px`` RLMS iterations over all
        modes (on the fine stages' maps if the view has them); returns their number."""
        rlms = self.config.rlms
        if rlms.polish_sigmas_px:
            state.p = np.concatenate([state.p, np.zeros(N_RIGID + self.pdm_.n_modes
                                                        - len(state.p))])
            experts = state.view.fine_experts or state.view.experts
            for sigma in rlms.polish_sigmas_px:
                self._rlms_step(maps, state, sigma, rlms.polish_reg, experts)
        return len(rlms.polish_sigmas_px)

    def select_view(self, states: list[_FitState]) -> _FitState:
        """The view fit that goes on after ``views.select_after`` iterations: the best-scoring
        one, or (``views.select = "yaw"``) the one whose view centre is nearest the yaw the
        best-scoring fit estimates."""
        best = max(states, key=lambda s: s.score)
        if self.config.views.select == "score":
            return best
        return min(states, key=lambda s: abs(s.view.yaw - best.p[2]))

    def _result(self, p_canvas: np.ndarray, points: np.ndarray | None, frame: np.ndarray,
                score: float, view: str, n_iter: int) -> FitResult:
        p = self.from_canvas(p_canvas, frame)
        points = self.pdm_.project(p) if points is None else self.image_points(points, frame)
        return FitResult(points=points, pose_deg=np.degrees(p[1:4]),
                         score=score, view=view, n_iter=n_iter)

    def _maps(self, maps: SampledMap, state: _FitState, experts: PatchExperts
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pts = self.pdm_.project(state.p)
        regions = maps.regions(pts, experts.geometry)
        return experts.responses(regions), pts, regions

    def _drmf_step(self, maps: SampledMap, state: _FitState, it: int) -> None:
        experts = state.view.experts_at(it)
        responses, pts, regions = self._maps(maps, state, experts)
        delta = state.view.update(responses, regions, it)
        state.p = compose(state.p, delta, self.config.reference.face_size)
        state.score = self._score_at(responses, pts, self.pdm_.project(state.p),
                                     experts.geometry)

    def _rlms_iteration(self, maps: SampledMap, state: _FitState, it: int) -> None:
        rlms = self.config.rlms
        self._rlms_step(maps, state, rlms.sigmas_px[it], rlms.reg, state.view.experts)

    def _rlms_step(self, maps: SampledMap, state: _FitState, sigma: float, reg: float,
                   experts: PatchExperts) -> None:
        responses, pts, _ = self._maps(maps, state, experts)
        grid = np.rint(pts)[:, None, :] + experts.geometry.offsets()[None]    # (L, W*W, 2)
        d2 = np.square(grid - pts[:, None, :]).sum(axis=2)
        w = responses.reshape(len(pts), -1) * np.exp(-d2 / (2.0 * sigma ** 2))
        target = (w[:, :, None] * grid).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-12)[:, None]
        prior = np.concatenate([np.zeros(N_RIGID), reg / self.pdm_.eigenvalues])
        J = self.pdm_.jacobian(state.p)
        H = J.T @ J + np.diag(prior) + 1e-6 * np.eye(len(state.p))
        state.p = state.p + np.linalg.solve(H, J.T @ (target - pts).ravel() - prior * state.p)
        state.score = self._score_at(responses, pts, self.pdm_.project(state.p),
                                     experts.geometry)

    def _score_at(self, responses: np.ndarray, map_pts: np.ndarray, pts: np.ndarray,
                  g: PatchGeometry) -> float:
        """Sum of the responses at ``pts``, read bilinearly from the maps (of geometry ``g``)
        computed around ``map_pts`` (no extra feature pass); points off the maps read their
        border."""
        pos = np.clip((pts - np.rint(map_pts)) / g.step + g.window // 2, 0, g.window - 1)
        x0 = np.minimum(np.floor(pos).astype(int), g.window - 2)
        f = pos - x0
        lm = np.arange(len(pts))
        r = responses
        val = (r[lm, x0[:, 1], x0[:, 0]] * (1 - f[:, 0]) * (1 - f[:, 1])
               + r[lm, x0[:, 1], x0[:, 0] + 1] * f[:, 0] * (1 - f[:, 1])
               + r[lm, x0[:, 1] + 1, x0[:, 0]] * (1 - f[:, 0]) * f[:, 1]
               + r[lm, x0[:, 1] + 1, x0[:, 0] + 1] * f[:, 0] * f[:, 1])
        return float(val.sum())

    # ---- persistence
    def to_artefact(self) -> Artefact:
        """The model as a ``"drmf"`` artefact."""
        self._check()
        arrays: dict[str, np.ndarray] = dict(self.pdm_.to_arrays("pdm/"))
        units = {"pdm/mean": "model units (frontal landmark box side = 1)",
                 "pdm/modes": "model units", "pdm/eigenvalues": "model units^2"}
        for view in self.views_:
            pre = f"views/{view.name}/"
            arrays.update(view.experts.to_arrays(pre + "experts/"))
            arrays[pre + "yaw"] = np.array(view.yaw)
            units[pre + "yaw"] = "rad"
            arrays[pre + "pca/mean"] = view.pca_mean
            arrays[pre + "pca/components"] = view.pca_components
            arrays[pre + "pca/n_components"] = view.n_components
            arrays[pre + "cascade/weights"] = view.stage_weights
            arrays[pre + "cascade/bias"] = view.stage_bias
            arrays[pre + "cascade/appearance"] = view.stage_appearance.astype(np.uint8)
            arrays[pre + "appearance/mean"] = view.app_mean
            arrays[pre + "appearance/components"] = view.app_components
            arrays[pre + "init"] = view.init_coef
            arrays[pre + "cascade/fine"] = view.stage_fine.astype(np.uint8)
            arrays[pre + "pca_fine/mean"] = view.fine_pca_mean
            arrays[pre + "pca_fine/components"] = view.fine_pca_components
            arrays[pre + "pca_fine/n_components"] = view.fine_n_components
            units[pre + "init"] = "canvas parameters per [1, log(box w / h)]"
        if self.yaw_coef_ is not None:
            arrays["yaw/coef"] = self.yaw_coef_
            arrays["yaw/intercept"] = np.array(self.yaw_intercept_)
            units["yaw/coef"] = "rad per unit of the normalised pooled canvas HOG"
            units["yaw/intercept"] = "rad"
        if self.roll_coef_ is not None:
            arrays["roll/coef"] = self.roll_coef_
            arrays["roll/intercept"] = np.array(self.roll_intercept_)
            units["roll/coef"] = "rad per unit of the normalised pooled canvas HOG"
            units["roll/intercept"] = "rad"
        refiners = [("refine/", self.refiner_)] if self.refiner_ is not None else []
        refiners += [(f"refine/aligned/{k}/", r) for k, r in enumerate(self.aligned_)]
        for prefix, refiner in refiners:
            more, more_units = refiner.to_arrays(prefix)
            arrays.update(more)
            units.update(more_units)
        if self.detector is not None:
            for key, value in self.detector.to_arrays().items():
                arrays[f"detector/{key}"] = value
        return Artefact(format=FORMAT, format_version=FORMAT_VERSION, arrays=arrays,
                        units=units, config=config_to_dict(self.config),
                        provenance=self.provenance_, metrics=self.metrics_,
                        attrs={"views": ",".join(v.name for v in self.views_)})

    def save(self, path: str | Path, force: bool = False) -> None:
        """Write the model as an HDF5 artefact (atomic; ``force`` to overwrite)."""
        write_artefact(Path(path), self.to_artefact(), force)

    @classmethod
    def load(cls, path: str | Path) -> DRMF:
        """Read a model written by :meth:`save`; ``"default"`` is the shipped model.

        Raises
        ------
        ArtefactError
            Missing file, another format, a newer version, or missing arrays.
        """
        path = resolve_model_path(path, DEFAULT_MODEL.name, "DRMF", "frog train-drmf --data DIR")
        art = read_artefact(path, FORMAT, FORMAT_VERSION, hint=_HINT)
        try:
            config = _config_from_dict(DRMFConfig, art.config)
            if art.format_version < 2:  # trained before appearance stages existed
                config = dataclasses.replace(config, cascade=dataclasses.replace(
                    config.cascade, appearance_stages=0))
            if art.format_version < 3:  # fitted as before learnt inits, yaw selection, polish
                config = dataclasses.replace(
                    config, views=dataclasses.replace(config.views, init="box", select="score"),
                    rlms=dataclasses.replace(config.rlms, polish_sigmas_px=()))
            if art.format_version < 4:  # every view fitted, the best score wins
                config = dataclasses.replace(config, views=dataclasses.replace(
                    config.views, keep=0, combine="best"))
            if art.format_version < 5:  # the PDM fit is the result
                config = dataclasses.replace(config, refine=dataclasses.replace(
                    config.refine, n_stages=0))
            if art.format_version < 6:  # no aligned stages, one view only by keep
                config = dataclasses.replace(
                    config, refine=dataclasses.replace(config.refine, aligned_stages=0),
                    views=dataclasses.replace(config.views, single_within_deg=0.0))
            if art.format_version < 7:  # the mean's similarity places the aligned canvas
                config = dataclasses.replace(config, refine=dataclasses.replace(
                    config.refine, aligned_mirror=False))
            model = cls(config)
            a = art.arrays
            model.pdm_ = PDM.from_arrays(a, "pdm/")
            geometry = geometry_of(config)
            names = [n for n in str(art.attrs.get("views", "")).split(",") if n]
            model.views_ = []
            for name in names:
                pre = f"views/{name}/"
                n_stages = len(a[pre + "cascade/weights"])
                if art.format_version >= 2:
                    appearance = dict(
                        app_mean=np.asarray(a[pre + "appearance/mean"], np.float32),
                        app_components=np.asarray(a[pre + "appearance/components"],
                                                  np.float32),
                        stage_appearance=np.asarray(a[pre + "cascade/appearance"]).astype(bool))
                    if len(appearance["stage_appearance"]) != n_stages:
                        raise ValueError(f"{pre}cascade/appearance has the wrong length")
                else:  # version 1: response maps only
                    appearance = dict(stage_appearance=np.zeros(n_stages, bool))
                view = ViewModel(
                    name=name, yaw=float(a[pre + "yaw"]),
                    experts=PatchExperts.from_arrays(a, pre + "experts/", geometry),
                    pca_mean=np.asarray(a[pre + "pca/mean"], np.float32),
                    pca_components=np.asarray(a[pre + "pca/components"], np.float32),
                    n_components=np.asarray(a[pre + "pca/n_components"]),
                    stage_weights=np.asarray(a[pre + "cascade/weights"], np.float64),
                    stage_bias=np.asarray(a[pre + "cascade/bias"], np.float64),
                    **appearance)
                if art.format_version >= 3:
                    view.init_coef = np.asarray(a[pre + "init"], np.float64)
                    if view.init_coef.shape != (2, view.stage_bias.shape[1]):
                        raise ValueError(f"{pre}init has the wrong shape")
                    view.stage_fine = np.asarray(a[pre + "cascade/fine"]).astype(bool)
                    if len(view.stage_fine) != n_stages:
                        raise ValueError(f"{pre}cascade/fine has the wrong length")
                    view.fine_pca_mean = np.asarray(a[pre + "pca_fine/mean"], np.float32)
                    view.fine_pca_components = np.asarray(a[pre + "pca_fine/components"],
                                                          np.float32)
                    view.fine_n_components = np.asarray(a[pre + "pca_fine/n_components"])
                    if view.stage_fine.any():
                        view.fine_experts = view.experts.with_geometry(
                            geometry_of(config, fine=True))
                else:  # before version 3: the view's mean placed in the box
                    view.init_coef = model.box_init(view.yaw, view.stage_bias.shape[1] - N_RIGID)
                model.views_.append(view)
            if not model.views_:
                raise KeyError("views")
            if art.format_version >= 4:
                model.yaw_coef_ = np.asarray(a["yaw/coef"], np.float64)
                model.yaw_intercept_ = float(a["yaw/intercept"])
                side = config.reference.canvas // config.views.yaw_pool_px
                if model.yaw_coef_.shape != (side * side * geometry.n_bins,):
                    raise ValueError("yaw/coef does not match the canvas and yaw_pool_px")
            if art.format_version >= 6:
                model.roll_coef_ = np.asarray(a["roll/coef"], np.float64)
                model.roll_intercept_ = float(a["roll/intercept"])
                if model.roll_coef_.shape != model.yaw_coef_.shape:
                    raise ValueError("roll/coef does not match the canvas and yaw_pool_px")
            n_lm = model.pdm_.n_points
            if config.refine.n_stages:
                model.refiner_ = Refiner.from_arrays(a, "refine/", n_lm, geometry.dim,
                                                     config.refine.n_stages)
            model.aligned_ = [
                Refiner.from_arrays(a, f"refine/aligned/{k}/", n_lm,
                                    model.aligned_geometry.dim, 1)
                for k in range(config.refine.aligned_stages)]
            det = {k[len("detector/"):]: v for k, v in a.items() if k.startswith("detector/")}
            if det:
                from frogcli.pipelines.face_detect import FaceDetector

                model.detector = FaceDetector.from_arrays(det)
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtefactError(f"{path} is a 'drmf' artefact but incomplete or inconsistent "
                                f"({exc}): {_HINT}") from None
        model.provenance_ = art.provenance
        model.metrics_ = art.metrics
        return model


def _gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if img.ndim != 2:
        raise DataError(f"image of shape {img.shape}: expected (H, W) or (H, W, 3)")
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    return img


# --------------------------------------------------------------------------- validation split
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


# ---------------------------------------------------------------------------------- training
@dataclass
class _Sample:
    image: int
    flip_width: int | None
    points: np.ndarray      # (68, 2) in the sample's (possibly mirrored) image
    p_full: np.ndarray      # PDM fit with all modes
    p_reg: np.ndarray       # PDM fit with the regressed modes (the regression target)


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
    samples: list[_Sample] = []
    for i, rec in enumerate(records):
        pts = np.asarray(rec.points, np.float64)
        samples.append(_Sample(i, None, pts, pts, pts))
        if config.mirror:
            w = images[i].shape[1]
            samples.append(_Sample(i, w, mirror_points(pts, w), pts, pts))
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
        view, view_metrics = _train_view(model, name, yaw, members, images, k, rng, report)
        views.append(view)
        metrics["views"][name] = view_metrics
    model.views_ = views
    metrics["refine"] = _train_refiner(model, samples, images, rng, report)

    if config.detector.enabled:
        from frogcli.pipelines.face_detect import FaceDetector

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


def _box_canvas(model: DRMF, s: _Sample, images: list[np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray]:
    """The canvas the fitter sees for a sample's face, its tight landmark box's frame
    (upright, box scale): the frame parameters and the canvas HOG map."""
    frame = model.init_params(landmark_box(s.points), 0.0, 0)
    return frame, model.features(images[s.image], frame, s.flip_width)


def _train_refiner(model: DRMF, samples: list[_Sample], images: list[np.ndarray],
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


def _train_aligned(model: DRMF, jobs: list[_Sample], images: list[np.ndarray],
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


def _moved_copies(start: np.ndarray, truth: np.ndarray, jobs: list[_Sample],
                  cfg: RefineConfig, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training rows of a refinement: each fit's points ``start`` ``(n, L, 2)`` and
    ``cfg.augment`` copies moved by ``cfg.augment_scale`` times another fit's error
    (``truth - start``); row ``c n + i`` is copy ``c`` of fit ``i`` (copy 0: the fit).

    Returns each row's fit, the rows' points and each row's image (the groups that
    :func:`_fit_regressor` holds out)."""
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
    W, b, alpha = _fit_regressor(X, (truth - points).reshape(len(points), -1), ridge,
                                 model.config.seed, groups)
    refiner.weights = np.concatenate([refiner.weights, W[None]])
    refiner.bias = np.concatenate([refiner.bias, b[None]])
    return points + (X @ W + b).reshape(points.shape), alpha


def _fit_yaw_regressor(model: DRMF, samples: list[_Sample], images: list[np.ndarray],
                       yaws: np.ndarray, report: StageCallback) -> dict[str, float]:
    """Fit ``model.yaw_coef_``: ridge from the pooled canvas HOG of each sample's tight box to
    the yaw of its PDM fit. Returns its in-sample mean absolute error (degrees)."""
    pool = model.config.views.yaw_pool_px
    rows = []
    for j, s in enumerate(samples):
        rows.append(yaw_features(_box_canvas(model, s, images)[1], pool))
        report("yaw regressor", j + 1, len(samples))
    model.yaw_coef_, model.yaw_intercept_, metrics = _fit_angle_ridge(
        np.stack(rows), yaws, model.config.views.yaw_ridge)
    return metrics


def _fit_roll_regressor(model: DRMF, samples: list[_Sample], images: list[np.ndarray],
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
            rotated = (s.points - centre) @ _r2(angle).T + centre
            frame = model.init_params(landmark_box(rotated), 0.0, 0)
            # the canvas of the rotated image's box, read from the image itself
            frame[4:6] = _r2(-angle) @ (frame[4:6] - centre) + centre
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


def _train_view(model: DRMF, name: str, yaw: float, members: list[_Sample],
                images: list[np.ndarray], k: int, rng: np.random.Generator,
                report: StageCallback) -> tuple[ViewModel, dict[str, Any]]:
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
        p, fmap = _box_canvas(model, s, images)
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
        W, b, alpha = _fit_regressor(X, Y, c, cfg.seed, image_of)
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


def _fit_init(model: DRMF, members: list[_Sample], boxes: list[np.ndarray], yaw: float,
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
          members: list[_Sample]) -> np.ndarray:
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


def _fit_regressor(X: np.ndarray, Y: np.ndarray, cfg: CascadeConfig, seed: int,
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

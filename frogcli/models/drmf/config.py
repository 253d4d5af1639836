"""DRMF's configuration: one frozen dataclass per section of ``configs/drmf.yaml``.

Separate from the model because the training command, the YAML defaults test and the
artefact reader need the settings without the fitting code; what each setting does and the
measurements that chose its default are in the docstrings here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from frogcli.errors import ConfigError
from frogcli.models.patch_experts import PatchGeometry

VIEW_NAMES = ("left", "frontal", "right")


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
    """Store a face detector (:class:`~frogcli.models.face_detector.FaceDetector`, fitted
    on at most ``max_fit_images`` of the training images) in the model."""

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


def config_from_dict(cls: type, data: dict[str, Any]) -> Any:
    """The dataclass ``cls`` of a stored configuration (nested sections too; lists become
    tuples, keys ``cls`` does not know are skipped)."""
    kwargs = {}
    hints = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in data.items():
        if key not in hints:
            continue
        default = hints[key].default_factory if hints[key].default_factory is not \
            dataclasses.MISSING else None
        sub = default() if default is not None else None
        if sub is not None and dataclasses.is_dataclass(sub):
            kwargs[key] = config_from_dict(type(sub), value)
        else:
            kwargs[key] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


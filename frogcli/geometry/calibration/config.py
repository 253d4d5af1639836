"""The options of ``frog calibrate`` (``configs/calibrate.yaml``): corner detection and
refinement, the candidate lens models, view rejection and rectification.

Data only, validated when built; the other modules of the package read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from frogcli.errors import ConfigError
from frogcli.geometry.corners import parse_refinement

Distortion = Literal["plumb_bob", "rational", "equidistant"]
MODEL_NAMES = {"pinhole": "plumb_bob", "rational": "rational", "fisheye": "equidistant"}


@dataclass(frozen=True)
class CornerConfig:
    """Corner detection."""

    use_sb: bool = True
    fallback: bool = True
    workers: int = 2
    # Corner refinements tried (see frogcli.geometry.corners.refine_corners: window and blur
    # are fractions of the square size); the corners the lens models fit best win.
    refinements: tuple[str, ...] = (
        "detector", "subpix:0.15", "subpix:0.25", "subpix:0.35", "subpix:0.5",
        "saddle:0.1:0.03", "saddle:0.15:0.03", "saddle:0.25:0.03")
    # Re-locate corners in a fronto-parallel view of the board (Datta et al. 2009), sampled
    # at frontal_px_per_square, with each of these refinements; the best is kept when it
    # lowers the stereo reprojection error.
    frontal_refinement: bool = True
    frontal_px_per_square: int = 60
    frontal_refinements: tuple[str, ...] = (
        "subpix:0.3", "subpix:0.4", "subpix:0.3:0.033", "subpix:0.4:0.033",
        "saddle:0.15:0.03", "saddle:0.25:0.03")


@dataclass(frozen=True)
class ModelConfig:
    """Choice of the lens model."""

    candidates: tuple[str, ...] = ("pinhole", "rational", "fisheye")
    cv_folds: int = 5
    # A more complex model must beat a simpler one's held-out error by this fraction.
    simpler_tolerance: float = 0.03


@dataclass(frozen=True)
class RejectConfig:
    """Dropping views whose error is far above the rest."""

    max_ratio: float = 3.0
    mad_factor: float = 6.0
    max_fraction: float = 0.25
    min_views: int = 5
    rounds: int = 3


@dataclass(frozen=True)
class RectifyConfig:
    """Stereo rectification."""

    # 0: every rectified pixel is valid (zoomed in); 1: every source pixel is kept.
    alpha: float = 0.0


@dataclass(frozen=True)
class CalibrateConfig:
    """Everything ``frog calibrate`` can be configured with (``configs/calibrate.yaml``)."""

    corners: CornerConfig = field(default_factory=CornerConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    reject: RejectConfig = field(default_factory=RejectConfig)
    rectify: RectifyConfig = field(default_factory=RectifyConfig)

    def __post_init__(self) -> None:
        for name in self.model.candidates:
            if name not in MODEL_NAMES:
                raise ConfigError(f"model.candidates: unknown model {name!r} "
                                 f"(choose from {', '.join(MODEL_NAMES)})")
        if not self.model.candidates:
            raise ConfigError("model.candidates must name at least one model")
        if not self.corners.refinements:
            raise ConfigError("corners.refinements must name at least one refinement")
        for spec in (*self.corners.refinements, *self.corners.frontal_refinements):
            try:
                parse_refinement(spec)
            except ValueError as exc:
                raise ConfigError(f"corners: {exc}") from None
        if self.model.cv_folds < 2:
            raise ConfigError("model.cv_folds must be at least 2")
        if not -1.0 <= self.rectify.alpha <= 1.0:
            raise ConfigError(f"rectify.alpha {self.rectify.alpha}: must be in [-1, 1] "
                              "(0 keeps valid pixels only, 1 keeps all)")

"""Orientation experts: P(person) and a 360-bin body-orientation pdf for person windows.

Enzweiler & Gavrila (CVPR 2010, "Integrated pedestrian classification and orientation
estimation"): four linear-SVM experts on HOG, one per body orientation (front 0°, right 90°,
back 180°, left 270°), each trained on its orientation's people against background. They
and an orientation term give

- ``P(person | x)`` (Platt scaling of the expert scores and of a shared person/background
  term trained on every person, fitted on held-out people and background),
- the mixture weights ``w_i = P(ω_i | x)``: by default the posteriors of an orientation term,
  a multinomial logistic over eight 45° sectors on the additive-χ² map of HOG, signed HOG
  and the head's HOG and colour (:mod:`frogcli.features.orientation`), mixed with a term
  on learned patch features (:mod:`frogcli.features.learned`), at a temperature fitted for
  the ML orientation's error, a diagonal's probability split half to each neighbouring
  expert; or (``calibration.weights = "experts"``) a multinomial Platt scaling of the four
  expert scores on held-out orientation-labelled people, and
- the orientation pdf ``p(θ | x) = Σ_i w_i N_wrapped(θ; μ_i, σ = 45°)`` over 360 one-degree
  bins, normalised to sum 1; the maximum-likelihood orientation is its argmax.

Angles are degrees here (people-facing outputs): 0 = facing the camera, 90 = facing the
image's right edge, 180 = back to the camera.

The package, one module per concern (each imports only those before it):
:mod:`~frogcli.models.experts.config` (the training and calibration settings),
:mod:`~frogcli.models.experts.mixture` (the experts' angles, the output record, the
wrapped-Gaussian pdf), :mod:`~frogcli.models.experts.orientation_term` (the term's logistics
and temperature), :mod:`~frogcli.models.experts.train` (bootstrapped SVMs and calibration),
:mod:`~frogcli.models.experts.artefact` (the file) and :mod:`~frogcli.models.experts.model`
(:class:`OrientationExperts`).
"""

from frogcli.models.experts.artefact import DEFAULT_FILE, EXPERTS_FORMAT, EXPERTS_FORMAT_VERSION
from frogcli.models.experts.config import (
    CalibrationSection,
    ExpertsModelConfig,
    StageProgress,
    TrainSection,
)
from frogcli.models.experts.mixture import (
    EXPERT_ANGLES_DEG,
    EXPERT_NAMES,
    N_BINS,
    ExpertsOutput,
    angular_difference_deg,
    wrapped_gaussian_pdf,
)
from frogcli.models.experts.model import CHUNK, OrientationExperts
from frogcli.models.experts.orientation_term import mixture_temperature, pdf_temperature
from frogcli.models.experts.train import shift_windows

__all__ = [
    "CHUNK",
    "DEFAULT_FILE",
    "EXPERTS_FORMAT",
    "EXPERTS_FORMAT_VERSION",
    "EXPERT_ANGLES_DEG",
    "EXPERT_NAMES",
    "N_BINS",
    "CalibrationSection",
    "ExpertsModelConfig",
    "ExpertsOutput",
    "OrientationExperts",
    "StageProgress",
    "TrainSection",
    "angular_difference_deg",
    "mixture_temperature",
    "pdf_temperature",
    "shift_windows",
    "wrapped_gaussian_pdf",
]

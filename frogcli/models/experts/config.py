"""The settings of the orientation experts: how they are trained and calibrated.

The frozen dataclasses ``frog train-experts`` fills from ``configs/experts.yaml`` (the
``train`` and ``calibration`` sections) and the part of them the model keeps
(:class:`ExpertsModelConfig`: window convention, HOG layout, pdf width, seed). Apart from the
model so that a reader finds every training option and its measured reason in one place.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from frogcli.errors import ConfigError
from frogcli.features.hog import HogParams, WindowConvention
from frogcli.features.learned import PatchDictionaryParams

#: ``progress(stage, done, total)`` of the training.
StageProgress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class TrainSection:
    """How the experts are trained.

    Attributes
    ----------
    C : float
        LinearSVC regularisation (all experts and the shared term).
    random_negatives : int
        Background windows sampled at random scales from the training images.
    max_rounds : int
        Bootstrapping rounds at most (each: retrain, then mine the training images densely).
    min_fp_drop : float
        Stop bootstrapping when the mined false positives fall by less than this share.
    mine_threshold : float
        SVM margin at or above which a background window is a hard negative.
    max_per_image : int
        Hard negatives kept per image and round (the highest-scoring): a cap, so that no one
        texture of the ~460 images of four negative sources fills the training set.
    stride, scale_step : int, float
        Dense scan of the negative images: grid step (px) and pyramid factor.
    diagonals : {"drop", "both"}
        Diagonal people (45°, 135°, ...): left out of the experts, or positives of both
        neighbouring experts.
    others_weight : float
        People facing at least 90° away from an expert are negatives of that expert with
        this sample weight (background windows weigh 1; 0: background only), which makes
        the expert scores tell orientations apart.
    shared_term : bool
        A fifth SVM of all people (INRIA included) against background enters P(person).
    orientation_term : bool
        Four linear orientation experts trained jointly among the labelled people (a
        multinomial logistic, one row per orientation, orientations balanced, diagonals as
        half targets of both neighbours), on HOG and, with ``orientation_signed``, signed HOG.
        Their scores give the mixture weights (``calibration.weights = "term"``) or enter the
        mixture-weight calibration next to the SVM expert scores (``"experts"``).
    orientation_signed : bool
        Add the signed-gradient HOG of the same layout (18 bins over 0..360°, 3960 dims) to
        the orientation term's features: unsigned HOG cannot tell a face from the back of a
        head, the main error of the SVM experts (val MAE 35.5° -> 27.4°).
    orientation_head : bool
        Add the head's HOG (unsigned and signed) and its colour (skin share, Lab), read at
        ``orientation_detail``, to the term's features (``frogcli.features.orientation``):
        the back of a head taken for a face was the main error left (5-fold CV by person on
        VIPeR: front / back accuracy 86.5 % -> 90.5 %).
    orientation_colour_weight : float
        Scale of the head colour block in those features.
    orientation_detail : int
        The head blocks read the window at this multiple of the model size, resampled from
        the input image (1: the 48×96 model window itself, where the head is 24 px wide).
        At 2 a VIPeR crop keeps its own resolution (5-fold CV by person on VIPeR: MAE
        19.8° -> 18.5°).
    orientation_classes : {4, 8}
        Classes of the term: the four experts (diagonals as half targets of both
        neighbours), or eight 45° sectors whose probabilities are split onto the four
        experts' weights (a diagonal's half to each neighbour).
    orientation_map : {"linear", "chi2"}
        The term is linear on the features, or on their explicit additive-χ² map
        (``2 * orientation_map_steps - 1`` times the dims; the histogram kernel of HOG,
        still a linear model).
    orientation_map_steps : int
        Frequencies the χ² map samples (2: three times the dims; 3, five times, a closer
        kernel: 5-fold CV by person on VIPeR, with C 0.5 -> 0.3, MAE 17.6° -> 17.3°).
    orientation_C : float
        Its inverse regularisation.
    orientation_temperature_folds : int
        Fit a temperature of the term's posteriors (and the learned term's weight) by this
        many folds over its people, grouped by person, for ``orientation_objective`` (< 2:
        none, and the learned term's weight is 1/2).
    orientation_objective : {"error", "likelihood"}
        What the folds fit the temperature (and the learned term's weight) for: the mean
        angular error of the ML orientation (the pdf's argmax), or the pdf's likelihood at
        the labelled orientations. The likelihood leaves the pdf flat between two experts,
        so a diagonal person's maximum slides to a cardinal (5-fold CV by person on VIPeR,
        with the learned term: MAE 15.3° at the likelihood's temperature, 14.3° at the
        error's, which sharpens the weights: the pdf then says less about its own spread).
    orientation_learned : bool
        A second orientation term on learned features (:mod:`frogcli.features.learned`: a
        k-means dictionary of colour patches, Coates et al. 2011) read from the term's detail
        window: per box of ``orientation_learned_boxes`` a dictionary and a multinomial
        logistic on its codes. The boxes' logits are averaged and added to the HOG term's
        with a weight fitted by the folds (the posteriors' weighted geometric mean). 5-fold
        CV by person on VIPeR, at the error's temperature: MAE 16.5° -> 14.0°, 8-class
        77.3 % -> 79.4 %. Needs ``calibration.weights = term``.
    orientation_learned_centroids, orientation_learned_patch : int
        Dictionary size and patch side (px).
    orientation_learned_width : int
        Each box is read at this width (height twice it).
    orientation_learned_boxes : list of (x0, y0, x1, y1)
        The parts of the window read, as fractions of its width and height: the person's
        box (where a padded tight crop has its pixels: the padding's replicated rows and
        columns are no evidence of anything, and a window cut from a real image has
        background there; 5-fold CV with the upper body, 14.3° for the whole window -> 14.0°),
        and the upper body (head to hips).
    orientation_learned_grids : list of (rows, cols)
        Pooling grids of the codes (4×8: coarse rows of narrow columns; 8×4).
    orientation_learned_samples : int
        Patches drawn to learn the dictionary.
    orientation_learned_C : float
        Inverse regularisation of its logistic (on standardised codes).
    orientation_with_calib : bool
        The term also learns from the labelled calibration people. Nothing of the
        orientation is calibrated on them (the term's posteriors are the weights), so they
        are free to use; the validation split: MAE 22.1° -> 20.8°.
    shift_copies, shift_px : int
        Shift augmentation: this many extra copies of every person, each moved by a random
        offset of up to ``shift_px`` px in x and ``2 * shift_px`` px in y (replicated border).
    max_iter : int
        LinearSVC iterations.
    """

    C: float = 0.1
    random_negatives: int = 12000
    max_rounds: int = 4
    min_fp_drop: float = 0.1
    mine_threshold: float = -1.0
    max_per_image: int = 300
    stride: int = 8
    scale_step: float = 1.2
    diagonals: Literal["drop", "both"] = "drop"
    others_weight: float = 1.0
    shared_term: bool = True
    orientation_term: bool = True
    orientation_signed: bool = True
    orientation_head: bool = True
    orientation_colour_weight: float = 10.0
    orientation_detail: int = 2
    orientation_classes: int = 8
    orientation_map: Literal["linear", "chi2"] = "chi2"
    orientation_map_steps: int = 3
    orientation_C: float = 0.3
    orientation_with_calib: bool = True
    orientation_temperature_folds: int = 3
    orientation_objective: Literal["error", "likelihood"] = "error"
    orientation_learned: bool = True
    orientation_learned_centroids: int = 256
    orientation_learned_patch: int = 6
    orientation_learned_width: int = 64
    orientation_learned_boxes: tuple[tuple[float, float, float, float], ...] = (
        (0.219, 0.125, 0.781, 0.875), (0.1667, 0.0833, 0.8333, 0.75))
    orientation_learned_grids: tuple[tuple[int, int], ...] = ((4, 8), (8, 4))
    orientation_learned_samples: int = 200_000
    orientation_learned_C: float = 0.03
    shift_copies: int = 1
    shift_px: int = 2
    max_iter: int = 3000

    def __post_init__(self) -> None:
        if self.C <= 0 or self.random_negatives < 100 or self.max_rounds < 0:
            raise ConfigError("train.C must be > 0, train.random_negatives >= 100, "
                              "train.max_rounds >= 0")
        if self.orientation_classes not in (4, 8):
            raise ConfigError(f"train.orientation_classes {self.orientation_classes}: "
                              "expected 4 or 8")
        if not 1 <= self.orientation_detail <= 4:
            raise ConfigError(f"train.orientation_detail {self.orientation_detail}: expected "
                              "1..4 (times the model window size)")
        if self.orientation_map not in ("linear", "chi2"):
            raise ConfigError(f"train.orientation_map {self.orientation_map!r}: expected "
                              "linear or chi2")
        if not 1 <= self.orientation_map_steps <= 5:
            raise ConfigError(f"train.orientation_map_steps {self.orientation_map_steps}: "
                              "expected 1..5")
        if self.orientation_objective not in ("error", "likelihood"):
            raise ConfigError(f"train.orientation_objective {self.orientation_objective!r}: "
                              "expected error or likelihood")
        if self.orientation_learned_C <= 0:
            raise ConfigError("train.orientation_learned_C must be > 0")
        if not self.orientation_learned_boxes:
            raise ConfigError("train.orientation_learned_boxes: expected at least one box")
        try:
            self.learned_params  # noqa: B018 (validates the layouts)
        except ValueError as exc:
            raise ConfigError(f"train.orientation_learned_*: {exc}") from None

    @property
    def learned_params(self) -> list[PatchDictionaryParams]:
        """The layouts of the learned term's features, one per box."""
        return [PatchDictionaryParams(
            centroids=self.orientation_learned_centroids, patch=self.orientation_learned_patch,
            width=self.orientation_learned_width, box=tuple(box),
            grids=tuple(tuple(g) for g in self.orientation_learned_grids),
            samples=self.orientation_learned_samples) for box in self.orientation_learned_boxes]

    @property
    def term_reads_head(self) -> bool:
        """Whether the orientation term has the head blocks (they come with signed HOG)."""
        return self.orientation_term and self.orientation_head and self.orientation_signed

    @property
    def term_detail(self) -> int:
        """The multiple of the model size the term's head blocks read (1 without them)."""
        return self.orientation_detail if self.term_reads_head else 1


@dataclass(frozen=True)
class CalibrationSection:
    """Held-out calibration.

    Attributes
    ----------
    random_negatives : int
        Background windows sampled from the calibration images.
    mine_threshold : float
        Hard background windows of the calibration images (margin at or above) are added,
        so the person calibration sees the tail the detector meets.
    C : float
        Inverse regularisation of the (multinomial) logistic Platt scalings.
    balanced : bool
        Weigh the four orientations equally in the mixture-weight calibration (the labelled
        people face the camera twice as often as away from it).
    diagonals : {"soft", "drop"}
        Diagonal people in the mixture-weight fit: targets (1/2, 1/2) of the two neighbouring
        experts, or left out.
    weights : {"term", "experts"}
        Where the mixture weights come from: the orientation term's own multinomial
        posteriors (needs ``train.orientation_term``), or a multinomial Platt scaling of the
        SVM expert scores (and the term's, when there is one) on the calibration people.
    """

    random_negatives: int = 10000
    mine_threshold: float = -1.0
    C: float = 1.0
    balanced: bool = True
    diagonals: Literal["soft", "drop"] = "drop"
    weights: Literal["term", "experts"] = "term"


@dataclass(frozen=True)
class ExpertsModelConfig:
    """The parts of the experts configuration the model itself uses."""

    window: WindowConvention = field(default_factory=WindowConvention)
    hog: HogParams = field(default_factory=HogParams)
    train: TrainSection = field(default_factory=TrainSection)
    calibration: CalibrationSection = field(default_factory=CalibrationSection)
    sigma_deg: float = 45.0
    seed: int = 0

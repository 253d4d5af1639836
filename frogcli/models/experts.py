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
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold
from sklearn.svm import LinearSVC

from frogcli.errors import ArtefactError, ConfigError, DataError, NotFittedError
from frogcli.features.hog import HogFeatures, HogParams, WindowConvention, to_model_windows
from frogcli.features.learned import PatchDictionary, PatchDictionaryParams
from frogcli.features.orientation import (
    OrientationFeatures,
    additive_chi2_map,
    orientation_classes,
    split_diagonals,
)
from frogcli.features.windows import mine_hard_negatives, sample_windows
from frogcli.io.artefacts import (
    Artefact,
    read_artefact,
    resolve_model_path,
    write_artefact,
)
from frogcli.io.peds import PersonWindows

EXPERTS_FORMAT = "orientation-experts"
EXPERTS_FORMAT_VERSION = 5  # 5: the learned term; 4: orientation_map_steps (older files: 2)
#: File name of the shipped default model in the package's resources/models/.
DEFAULT_FILE = "experts-default.h5"
EXPERT_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
EXPERT_NAMES = ("front", "right", "back", "left")
N_BINS = 360
#: Windows scored at once (bounds the memory of the orientation term's features).
CHUNK = 2048
#: Rows mapped at once by the χ² map (its output stays in the cache: 3-5× faster).
_MAP_CHUNK = 64
#: Logit of an orientation class the term never saw in training (probability ~1e-22).
_ABSENT_LOGIT = -50.0
#: Temperatures the term's posteriors are tried at (``_fit_temperature``): for the pdf's
#: likelihood, and (a wider grid: the error keeps falling past 4) for the ML orientation's error.
_TEMPERATURES = np.round(np.geomspace(0.5, 4.0, 31), 4)
_TEMPERATURES_ERROR = np.round(np.geomspace(0.5, 16.0, 41), 4)
#: Weights of the learned term's logits against the HOG term's tried by ``_fit_temperature``.
_LEARNED_WEIGHTS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
_FIX = "train one with frog train-experts -o experts.h5, or pass --experts default"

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
    max_per_image: int = 100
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


@dataclass(frozen=True)
class ExpertsOutput:
    """What the experts say about N windows.

    Attributes
    ----------
    person_probability : (N,) float
    orientation_deg : (N,) float
        Maximum-likelihood orientation (argmax of the pdf), degrees.
    weights : (N, 4) float
        Mixture weights of the front, right, back, left experts (sum 1).
    pdf : (N, 360) float
        Orientation pdf over one-degree bins (bin k = k degrees), each row sums to 1.
    """

    person_probability: np.ndarray
    orientation_deg: np.ndarray
    weights: np.ndarray
    pdf: np.ndarray


def shift_windows(windows: np.ndarray, copies: int, max_px: int,
                  rng: np.random.Generator) -> np.ndarray:
    """``copies`` shifted versions of each window, offsets uniform in ±max_px (x), ±2·max_px (y).

    Returns
    -------
    shifted : (copies * N, H, W, 3) uint8, copy-major
    """
    n, h, w = windows.shape[:3]
    out = np.empty((copies * n, h, w, 3), np.uint8)
    for c in range(copies):
        dx = rng.integers(-max_px, max_px + 1, n)
        dy = rng.integers(-2 * max_px, 2 * max_px + 1, n)
        for i in range(n):
            m = np.float32([[1, 0, dx[i]], [0, 1, dy[i]]])
            out[c * n + i] = cv2.warpAffine(windows[i], m, (w, h),
                                            borderMode=cv2.BORDER_REPLICATE)
    return out


def wrapped_gaussian_pdf(weights: np.ndarray, means_deg: Sequence[float] = EXPERT_ANGLES_DEG,
                         sigma_deg: float = 45.0, n_bins: int = N_BINS) -> np.ndarray:
    """Mixture of wrapped Gaussians on ``n_bins`` one-degree bins, rows normalised to sum 1.

    Parameters
    ----------
    weights : (N, K) float
        Non-negative mixture weights.
    means_deg : (K,) float
    sigma_deg : float

    Returns
    -------
    pdf : (N, n_bins) float
    """
    basis = _wrapped_basis(np.asarray(means_deg, float), sigma_deg, n_bins)
    pdf = np.asarray(weights, float) @ basis
    return pdf / np.maximum(pdf.sum(axis=1, keepdims=True), 1e-300)


def _wrapped_basis(means_deg: np.ndarray, sigma_deg: float, n_bins: int) -> np.ndarray:
    """(K, n_bins) wrapped Gaussians (wraps -2..2 turns), each summing to 1 over the bins."""
    theta = np.arange(n_bins) * (360.0 / n_bins)
    d = theta[None, :] - means_deg[:, None]
    g = sum(np.exp(-0.5 * ((d + 360.0 * k) / sigma_deg) ** 2) for k in range(-2, 3))
    return g / g.sum(axis=1, keepdims=True)


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def angular_difference_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Absolute difference of angles in degrees, in [0, 180]."""
    d = np.mod(np.asarray(a, float) - np.asarray(b, float), 360.0)
    return np.minimum(d, 360.0 - d)


class OrientationExperts:
    """Four orientation experts with calibrated mixture weights and P(person).

    Parameters
    ----------
    config : ExpertsModelConfig, optional
        Window convention, HOG layout, training and calibration settings.

    Attributes
    ----------
    coef_ : (M, D) float32
        Linear weights on HOG: the four expert SVMs (front, right, back, left), then the
        shared person/background SVM when trained with one (``n_svm_`` rows in all).
    intercept_ : (M,) float32
    term_coef_, term_intercept_ : (K, D') float32, (K,) float32 or None
        The orientation term (K = 4 or 8 classes) on the model features (HOG, then signed
        HOG when ``orientation_signed_``, then the head blocks when ``term_head_``), or on
        their additive-χ² map when ``term_map_ == "chi2"``; its scores follow the SVM scores.
    orientation_signed_ : bool
        Whether the model features include the signed HOG.
    term_head_ : bool
        Whether they include the head HOG and colour.
    term_detail_ : int
        The head blocks read the input window at this multiple of the model size (1: the
        model window; see ``detail_windows``).
    term_temperature_ : float
        Temperature of the term's posteriors (fitted by ``_fit_temperature``; with
        ``calibration.weights = term`` it is ``orient_coef_``'s diagonal).
    learned_ : list of PatchDictionary
        The learned term's features, one dictionary per box (read from the detail window,
        see ``detail_windows``); empty without the term.
    learned_coef_, learned_intercept_ : lists of (K, F) float32, (K,) float32
        Per box, a multinomial logistic on its codes (their standardisation folded in); the
        boxes' K scores follow the HOG term's.
    learned_weight_ : float
        The weight ``a`` of the boxes' mean logits in the mixture weights ``softmax(t ((1 -
        a) term + a mean(learned)))`` (``orient_coef_`` holds it all, times t).
    term_map_ : {"linear", "chi2"}
    term_map_steps_ : int
        Frequencies of the χ² map (``2 * steps - 1`` output blocks per feature).
    person_coef_, person_intercept_ : (n_svm_,) float, float
        Platt scaling of the SVM scores to P(person).
    orient_rows_ : (K,) int
        Rows of the scores that enter the mixture weights (the experts, the orientation term).
    orient_coef_, orient_intercept_ : (C, K) float, (C,) float
        Multinomial Platt scaling of those scores to C class probabilities.
    orient_split_ : (C, 4) float
        Class probabilities -> the four mixture weights (identity for C = 4; with 8 classes
        a diagonal's probability goes half to each neighbouring expert).
    metrics_ : dict
        Training counts and bootstrapping history.
    """

    def __init__(self, config: ExpertsModelConfig | None = None) -> None:
        self.config = config or ExpertsModelConfig()
        self._hog: HogFeatures | None = None
        self._basis_cache: np.ndarray | None = None
        self._term_features: OrientationFeatures | None = None
        self.term_coef_: np.ndarray | None = None
        self.term_intercept_: np.ndarray | None = None
        self.orientation_signed_ = False
        self.term_head_ = False
        self.term_colour_weight_ = 10.0
        self.term_detail_ = 1
        self.term_temperature_ = 1.0
        self.term_map_ = "linear"
        self.term_map_steps_ = 2
        self.orient_split_ = np.eye(4)
        self.learned_: list[PatchDictionary] = []
        self.learned_coef_: list[np.ndarray] = []
        self.learned_intercept_: list[np.ndarray] = []
        self.learned_weight_ = 0.0

    # ----------------------------------------------------------------- features and scores
    @property
    def window(self) -> WindowConvention:
        """The window convention of the model."""
        return self.config.window

    def _features(self) -> HogFeatures:
        if self._hog is None:
            self._hog = HogFeatures(self.config.window, self.config.hog)
        return self._hog

    def _check_fitted(self) -> None:
        if getattr(self, "coef_", None) is None:
            raise NotFittedError("these orientation experts are not trained: call fit() or "
                                 "OrientationExperts.load(path)")

    def prepare(self, windows: Sequence[np.ndarray] | np.ndarray, strict: bool = False,
                names: Sequence[str] | None = None) -> np.ndarray:
        """Input windows of any size -> model-size windows (see ``to_model_windows``)."""
        if isinstance(windows, np.ndarray) and windows.ndim == 4 and \
                windows.shape[1:3] == (self.window.height, self.window.width):
            return windows
        return to_model_windows(list(windows), self.window, strict, names)

    def detail_windows(self, windows: Sequence[np.ndarray] | np.ndarray, strict: bool = False,
                       names: Sequence[str] | None = None) -> np.ndarray | None:
        """Input windows of any size -> the larger windows the orientation term's head blocks
        read (``term_detail_`` × the model size), or None when it reads the model windows.
        Windows already at the model size can only be upsampled: pass the source images."""
        if not self.term_head_ or self.term_detail_ == 1:
            return None
        large = self.window.scaled(self.term_detail_)
        if isinstance(windows, np.ndarray) and windows.ndim == 4 and \
                windows.shape[1:3] == (large.height, large.width):
            return windows
        return to_model_windows(list(windows), large, strict, names)

    def _orientation_features(self) -> OrientationFeatures:
        if self._term_features is None:
            self._term_features = OrientationFeatures(self.config.window, self.config.hog,
                                                      self.term_head_, self.term_colour_weight_)
        return self._term_features

    def features(self, windows: Sequence[np.ndarray] | np.ndarray,
                 orientation: bool = True, detail: np.ndarray | None = None) -> np.ndarray:
        """Model features of the windows: HOG ``(N, D)`` float32, then (with ``orientation``
        and a term that uses them) the signed HOG and the head blocks of the term, read from
        ``detail`` (any size, see ``detail_windows``; default: made from ``windows``)."""
        model_windows = self.prepare(windows)
        hog = self._features().compute(model_windows)
        if not orientation or not (self.orientation_signed_ or self.learned_):
            return hog
        detail = self.detail_windows(windows if detail is None else detail)
        blocks = [self._orientation_features().compute(model_windows, hog, detail)
                  if self.orientation_signed_ else hog]
        blocks += [d.encode(model_windows if detail is None else detail) for d in self.learned_]
        return np.hstack(blocks) if len(blocks) > 1 else blocks[0]

    def _term_input(self, features: np.ndarray) -> np.ndarray:
        if self.term_map_ != "chi2":
            return features
        return additive_chi2_map(features, self.term_map_steps_)

    def svm_scores(self, features: np.ndarray) -> np.ndarray:
        """Raw scores ``(N, M [+ K])`` of model features ``(N, D [+ D'])``: the SVM rows on
        the HOG part, then the orientation term's K rows when the features hold all the
        term needs (HOG alone suffices for P(person) and for mining)."""
        self._check_fitted()
        d, t = self.coef_.shape[1], self.term_dims_
        scores = features[:, :d] @ self.coef_.T + self.intercept_
        if self.term_coef_ is not None and features.shape[1] == t + self.learned_dims_:
            term = np.vstack([self._term_input(features[i:i + _MAP_CHUNK, :t])
                              @ self.term_coef_.T
                              for i in _chunk_starts(len(features), _MAP_CHUNK)])
            parts = [scores, term + self.term_intercept_]
            for dictionary, coef, intercept in zip(self.learned_, self.learned_coef_,
                                                   self.learned_intercept_, strict=True):
                parts.append(features[:, t:t + dictionary.n_features] @ coef.T + intercept)
                t += dictionary.n_features
            scores = np.hstack(parts)
        return scores

    @property
    def learned_dims_(self) -> int:
        """Length of the learned term's codes at the end of the features (0: none)."""
        return sum(d.n_features for d in self.learned_)

    @property
    def term_dims_(self) -> int:
        """Length of the raw feature vector the orientation term reads (0: no term)."""
        if self.term_coef_ is None:
            return 0
        mapped = self.term_coef_.shape[1]
        return mapped // (2 * self.term_map_steps_ - 1) if self.term_map_ == "chi2" else mapped

    def _person(self, scores: np.ndarray) -> np.ndarray:
        logit = scores[:, :self.n_svm_] @ self.person_coef_ + self.person_intercept_
        return 1.0 / (1.0 + np.exp(-logit))

    def person_margin(self, scores: np.ndarray) -> np.ndarray:
        """The largest person/background SVM score of each row of ``scores`` (N, M)."""
        return scores[:, :self.n_svm_].max(axis=1)

    def outputs_from_scores(self, scores: np.ndarray) -> ExpertsOutput:
        """P(person), weights, pdf and ML orientation from SVM scores ``(N, M)``."""
        person = self._person(scores)
        weights = _softmax(scores[:, self.orient_rows_] @ self.orient_coef_.T
                           + self.orient_intercept_) @ self.orient_split_
        pdf = weights @ self._basis()
        pdf /= pdf.sum(axis=1, keepdims=True)
        return ExpertsOutput(person, pdf.argmax(axis=1).astype(float), weights, pdf)

    def _basis(self) -> np.ndarray:
        if self._basis_cache is None:
            self._basis_cache = _wrapped_basis(np.asarray(EXPERT_ANGLES_DEG), self.config.sigma_deg,
                                               N_BINS)
        return self._basis_cache

    # ------------------------------------------------------------------------ public API
    def predict(self, windows: Sequence[np.ndarray] | np.ndarray,
                detail: np.ndarray | None = None) -> ExpertsOutput:
        """Everything about each window.

        Parameters
        ----------
        windows : list of (H, W, 3) uint8 BGR, or (N, H, W, 3) uint8
            1:2 windows in the model's convention, any size (INRIA 96×160 crops too).
        detail : list or (N, H', W', 3) uint8, optional
            The same windows larger (e.g. ``PersonWindows.detail``), when ``windows`` are
            already model-size; brought to the term's size by ``detail_windows`` (default:
            made from ``windows``).
        """
        self._check_fitted()
        detail = self.detail_windows(windows if detail is None else detail)
        windows = self.prepare(windows)
        parts = [self.outputs_from_scores(self.svm_scores(self.features(
                     windows[i:i + CHUNK], detail=None if detail is None
                     else detail[i:i + CHUNK])))
                 for i in _chunk_starts(len(windows), CHUNK)]
        if len(parts) == 1:
            return parts[0]
        return ExpertsOutput(*(np.concatenate([getattr(p, f) for p in parts])
                               for f in ("person_probability", "orientation_deg", "weights",
                                         "pdf")))

    def person_probability(self, windows: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """P(person) of each window: ``(N,)`` float in [0, 1]. Needs only the window HOG
        and the SVMs (the orientation term is not computed)."""
        self._check_fitted()
        return self._person(self.svm_scores(self.features(windows, orientation=False)))

    def orientation_pdf(self, windows: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Body-orientation pdf of each window: ``(N, 360)``, bin k = k degrees, rows sum 1."""
        return self.predict(windows).pdf

    def orientation_weights(self, windows: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Mixture weights ``(N, 4)`` of the front, right, back, left experts."""
        return self.predict(windows).weights

    # ------------------------------------------------------------------------- training
    def fit(self, people: PersonWindows, negative_images: list[np.ndarray],
            calib_people: PersonWindows, calib_negative_images: list[np.ndarray],
            progress: StageProgress | None = None,
            term_people: PersonWindows | None = None) -> OrientationExperts:
        """Train the experts with bootstrapping, then calibrate them on held-out data.

        Parameters
        ----------
        people : PersonWindows
            Training people, model-size windows; ``angles_deg`` NaN where unknown (those
            train only the shared term).
        negative_images : list of (H, W, 3) uint8
            Person-free training images (random windows, then hard negatives).
        calib_people : PersonWindows
            Held-out people for the calibrations (labelled ones fit the mixture weights).
        calib_negative_images : list of (H, W, 3) uint8
            Held-out person-free images for the P(person) calibration.
        progress : callable, optional
            ``progress(stage, done, total)``.
        term_people : PersonWindows, optional
            More labelled people for the orientation term alone (e.g. the training people
            pasted onto other backgrounds); the SVMs and calibrations do not see them.

        Returns
        -------
        self
        """
        cfg, tr = self.config, self.config.train
        report = progress or (lambda stage, done, total: None)
        rng = np.random.default_rng(cfg.seed)
        if cfg.calibration.weights == "term" and not tr.orientation_term:
            raise ConfigError("calibration.weights = term needs train.orientation_term = true "
                              "(or set calibration.weights = experts)")
        if tr.orientation_term and tr.orientation_learned and cfg.calibration.weights != "term":
            raise ConfigError("train.orientation_learned needs calibration.weights = term "
                              "(or set train.orientation_learned = false)")
        labelled = ~np.isnan(people.angles_deg)
        if labelled.sum() < 8 or len(people) < 8:
            raise DataError(f"training needs orientation-labelled people: got {len(people)} "
                            f"people, {int(labelled.sum())} labelled")
        if not negative_images or not calib_negative_images:
            raise DataError("training needs person-free images for training and calibration")
        hog = self._features()
        report("HOG of people", 0, 1)
        shifted = shift_windows(people.windows, tr.shift_copies, tr.shift_px, rng)
        x_people = hog.compute(np.concatenate([people.windows, shifted]))
        angles = np.tile(people.angles_deg, 1 + tr.shift_copies)
        report("HOG of people", 1, 1)
        x_neg = hog.compute(sample_windows(negative_images, tr.random_negatives, cfg.window,
                                           rng))
        positives, extra_negatives = self._expert_targets(angles)
        history: list[int] = []
        rounds = 0
        self._fit_svms(x_people, x_neg, positives, extra_negatives,
                       lambda d, t: report("SVMs, round 0", d, t))
        while rounds < tr.max_rounds:
            hard = mine_hard_negatives(
                negative_images, hog, lambda f: self.person_margin(self.svm_scores(f)),
                tr.mine_threshold, tr.max_per_image, tr.stride, tr.scale_step,
                lambda d, t, r=rounds: report(f"mining, round {r}", d, t))
            history.append(len(hard))
            if len(hard) == 0:
                break
            x_neg = np.vstack([x_neg, hog.compute(hard)])
            rounds += 1
            self._fit_svms(x_people, x_neg, positives, extra_negatives,
                           lambda d, t, r=rounds: report(f"SVMs, round {r}", d, t))
            # the false-positive rate has stopped falling: more rounds would not pay
            if len(history) > 1 and history[-1] > (1 - tr.min_fp_drop) * history[-2]:
                break
        if tr.orientation_term:
            report("orientation term", 0, 1)
            parts = [people, calib_people] if tr.orientation_with_calib else [people]
            if term_people is not None and len(term_people):
                parts.append(term_people)
            self._fit_orientation_term(PersonWindows.concat([p for p in parts if len(p)]))
            report("orientation term", 1, 1)
        report("calibration", 0, 1)
        calib = self._calibrate(calib_people, calib_negative_images, rng)
        report("calibration", 1, 1)
        self.metrics_ = {
            "people": len(people), "labelled_people": int(labelled.sum()),
            "shifted_copies": len(shifted),
            "expert_positives": [int(p.sum()) for p in positives],
            "negatives": len(x_neg), "random_negatives": tr.random_negatives,
            "bootstrap_rounds": rounds, "hard_negatives_per_round": history,
            "orientation_classes_seen": getattr(self, "term_classes_seen_", []),
            "orientation_temperature": self.term_temperature_,
            "orientation_learned_weight": self.learned_weight_,
            "orientation_extra_people": 0 if term_people is None else len(term_people),
            **calib,
        }
        return self

    def _expert_targets(self, angles: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per expert: which people are positives, and which are extra negatives."""
        tr = self.config.train
        labelled = ~np.isnan(angles)
        positives, negatives = [], []
        for mu in EXPERT_ANGLES_DEG:
            d = np.where(labelled, angular_difference_deg(np.nan_to_num(angles), mu), 999.0)
            reach = 1.0 if tr.diagonals == "drop" else 46.0
            positives.append(d < reach)
            negatives.append((d >= 89.0) & labelled if tr.others_weight > 0
                             else np.zeros(len(angles), bool))
        if tr.shared_term:
            positives.append(np.ones(len(angles), bool))
            negatives.append(np.zeros(len(angles), bool))
        return positives, negatives

    def _fit_svms(self, x_people: np.ndarray, x_neg: np.ndarray,
                  positives: list[np.ndarray], extra_negatives: list[np.ndarray],
                  progress: Callable[[int, int], None]) -> None:
        tr = self.config.train
        coefs, intercepts = [], []
        for k, (pos, neg) in enumerate(zip(positives, extra_negatives, strict=True)):
            x = np.vstack([x_people[pos], x_neg, x_people[neg]])
            y = np.r_[np.ones(int(pos.sum())), np.zeros(len(x_neg) + int(neg.sum()))]
            weight = np.r_[np.ones(int(pos.sum()) + len(x_neg)),
                           np.full(int(neg.sum()), tr.others_weight)]
            svm = LinearSVC(C=tr.C, random_state=self.config.seed, max_iter=tr.max_iter,
                            dual=True).fit(x, y, sample_weight=weight)
            coefs.append(svm.coef_.ravel())
            intercepts.append(svm.intercept_[0])
            progress(k + 1, len(positives))
        self.coef_ = np.asarray(coefs, np.float32)
        self.intercept_ = np.asarray(intercepts, np.float32)
        self.n_svm_ = len(coefs)
        self.orient_rows_ = np.arange(4)

    def _fit_orientation_term(self, people: PersonWindows) -> None:
        """Fit the orientation term (see ``TrainSection``) on the labelled ``people``.

        The training (and calibration) people are not shifted: shifted copies blur the head,
        measured worse. People without an orientation (NaN) are left out.
        """
        tr = self.config.train
        angles = people.angles_deg
        n_classes = tr.orientation_classes
        if n_classes == 4:
            rows, labels, weights = _orientation_targets(angles, soft_diagonals=True)
        else:
            rows = np.flatnonzero(~np.isnan(angles))
            labels = orientation_classes(angles[rows], n_classes)
            weights = np.ones(len(rows))
        totals = np.bincount(labels, weights=weights, minlength=n_classes)
        seen = np.flatnonzero(totals > 0)
        if len(seen) < 2:
            raise DataError("the orientation term needs labelled people of at least two "
                            "orientations")
        balance = totals.sum() / (len(seen) * totals[labels])  # orientations weigh the same
        self.orientation_signed_ = bool(tr.orientation_signed)
        self.term_head_ = tr.term_reads_head
        self.term_colour_weight_ = float(tr.orientation_colour_weight)
        self.term_detail_ = tr.term_detail
        self.term_map_ = tr.orientation_map
        self.term_map_steps_ = int(tr.orientation_map_steps)
        self._term_features = None
        self.learned_, self.learned_coef_, self.learned_intercept_ = [], [], []
        self.learned_weight_ = 0.0
        kept = np.unique(rows)
        labelled = people.subset(kept)
        rows = np.searchsorted(kept, rows)
        x = self._term_input(self.features(labelled.windows,
                                           detail=labelled.detail)[rows])
        self.term_coef_, self.term_intercept_ = _multinomial_term(
            x, labels, weights * balance, n_classes, tr.orientation_C)
        self.term_classes_seen_ = [int(k) for k in seen]
        codes = []
        if tr.orientation_learned:
            model_windows = self.prepare(labelled.windows)
            detail = self.detail_windows(labelled.windows if labelled.detail is None
                                         else labelled.detail)
            source = model_windows if detail is None else detail
            for params in tr.learned_params:
                dictionary = PatchDictionary.fit(source, params, self.config.seed)
                codes.append(dictionary.encode(source)[rows])
                coef, intercept = _standardised_term(codes[-1], labels, weights * balance,
                                                     n_classes, tr.orientation_learned_C)
                self.learned_.append(dictionary)
                self.learned_coef_.append(coef)
                self.learned_intercept_.append(intercept)
        self.term_temperature_, self.learned_weight_ = self._fit_temperature(
            x, codes, labels, weights, balance, labelled.groups[rows],
            labelled.angles_deg[rows])
        self.orient_rows_ = np.r_[np.arange(4), self.coef_.shape[0] + np.arange(n_classes)]

    def _fit_temperature(self, x: np.ndarray, codes: list[np.ndarray], labels: np.ndarray,
                         weights: np.ndarray, balance: np.ndarray, groups: np.ndarray,
                         angles: np.ndarray) -> tuple[float, float]:
        """The temperature t of the term's posteriors and the learned term's weight a (0
        without ``codes``, the learned term's codes per box): fitted on the labelled people
        the terms did not learn from (grouped K-fold) for ``train.orientation_objective``,
        over a grid. (1, 1/2) without ``train.orientation_temperature_folds`` or enough
        people (1, 0 without codes).

        The eight-sector posteriors are calibrated for the sectors; split onto four experts
        45° apart their pdf is flatter than the data say, so its maximum drifts from a
        diagonal towards a cardinal. Sharper posteriors keep it on the diagonal (5-fold CV
        on VIPeR, HOG term alone: MAE 18.1° at t = 1, 17.6° at the likelihood's t ~1.5,
        16.5° at the error's).
        """
        tr = self.config.train
        folds, n_classes = tr.orientation_temperature_folds, self.term_coef_.shape[0]
        fallback = (1.0, 0.5 if codes else 0.0)
        if folds < 2 or len(np.unique(groups)) < folds:
            return fallback
        splits = list(GroupKFold(folds).split(x, groups=groups))
        if any(len(np.unique(labels[fit_rows])) < 2 for fit_rows, _ in splits):
            return fallback  # too few people: a fold would learn one orientation
        logits = np.zeros((len(x), n_classes))
        learned = np.zeros((len(x), n_classes))
        for fit_rows, held_rows in splits:
            sample_weight = (weights * balance)[fit_rows]
            coef, intercept = _multinomial_term(x[fit_rows], labels[fit_rows], sample_weight,
                                                n_classes, tr.orientation_C)
            logits[held_rows] = x[held_rows] @ coef.T + intercept
            for box_codes in codes:  # the mean of the boxes' logits
                coef, intercept = _standardised_term(box_codes[fit_rows], labels[fit_rows],
                                                     sample_weight, n_classes,
                                                     tr.orientation_learned_C)
                learned[held_rows] += (box_codes[held_rows] @ coef.T + intercept) / len(codes)
        class_pdfs = split_diagonals(n_classes) @ self._basis()
        if not codes:
            return pdf_temperature(logits, class_pdfs, angles, weights,
                                   tr.orientation_objective), 0.0
        return mixture_temperature(logits, learned, class_pdfs, angles, weights,
                                   tr.orientation_objective)

    def _calibrate(self, people: PersonWindows, negative_images: list[np.ndarray],
                   rng: np.random.Generator) -> dict[str, float | int]:
        cfg = self.config
        hog = self._features()
        # the person calibration reads the SVM scores only; the orientation terms' scores are
        # needed just for a Platt scaling of the weights (with term weights, the learned
        # term alone would cost some 27 ms per calibration person)
        s_pos = self.svm_scores(self.features(people.windows, detail=people.detail,
                                              orientation=cfg.calibration.weights != "term"))
        negs = sample_windows(negative_images, cfg.calibration.random_negatives, cfg.window, rng)
        hard = mine_hard_negatives(negative_images, hog,
                                   lambda f: self.person_margin(self.svm_scores(f)),
                                   cfg.calibration.mine_threshold, cfg.train.max_per_image,
                                   cfg.train.stride, cfg.train.scale_step)
        s_neg = self.svm_scores(hog.compute(np.concatenate([negs, hard])))
        person = LogisticRegression(C=cfg.calibration.C, max_iter=5000)
        person.fit(np.vstack([s_pos[:, :self.n_svm_], s_neg[:, :self.n_svm_]]),
                   np.r_[np.ones(len(s_pos)), np.zeros(len(s_neg))])
        self.person_coef_ = person.coef_.ravel().astype(float)
        self.person_intercept_ = float(person.intercept_[0])
        rows, labels, weights = _orientation_targets(people.angles_deg,
                                                     cfg.calibration.diagonals == "soft")
        if cfg.calibration.weights == "term":
            # the term's multinomial posteriors are the weights, at its fitted temperature;
            # with the learned term, the posterior of both logits' weighted sum
            n_classes, t = self.term_coef_.shape[0], self.term_temperature_
            self.orient_rows_ = self.coef_.shape[0] + np.arange(n_classes)
            self.orient_coef_ = t * np.eye(n_classes)
            if self.learned_:
                a, boxes = self.learned_weight_, len(self.learned_)
                self.orient_rows_ = np.concatenate([self.orient_rows_ + k * n_classes
                                                    for k in range(1 + boxes)])
                self.orient_coef_ = np.hstack([(1.0 - a) * self.orient_coef_]
                                              + [a / boxes * t * np.eye(n_classes)] * boxes)
            self.orient_intercept_ = np.zeros(n_classes)
            self.orient_split_ = split_diagonals(n_classes)
        else:
            self.orient_split_ = np.eye(4)
            self._fit_weight_calibration(s_pos, rows, labels, weights)
        return {"calibration_people": len(people), "calibration_labelled": len(np.unique(rows)),
                "calibration_negatives": len(s_neg), "calibration_hard_negatives": len(hard)}

    def _fit_weight_calibration(self, s_pos: np.ndarray, rows: np.ndarray, labels: np.ndarray,
                                weights: np.ndarray) -> None:
        """Multinomial Platt scaling of the ``orient_rows_`` scores of held-out people."""
        cfg = self.config
        if len(np.unique(labels)) < 4:
            raise DataError("the calibration people lack one of the four orientations "
                            "(0, 90, 180, 270°): use more labelled people")
        if cfg.calibration.balanced:
            totals = np.bincount(labels, weights=weights, minlength=4)
            weights = weights * (totals.sum() / (4 * totals[labels]))
        orient = LogisticRegression(C=cfg.calibration.C, max_iter=5000)
        orient.fit(s_pos[rows][:, self.orient_rows_], labels, sample_weight=weights)
        self.orient_coef_ = orient.coef_.astype(float)
        self.orient_intercept_ = orient.intercept_.astype(float)

    # ------------------------------------------------------------------------ artefact
    def to_artefact(self, provenance: dict | None = None, metrics: dict | None = None,
                    config: dict | None = None) -> Artefact:
        """The trained model as an :class:`Artefact` (weights, convention, HOG, calibration)."""
        self._check_fitted()
        cfg = self.config
        arrays = {"svm/coef": self.coef_, "svm/intercept": self.intercept_,
                  "calibration/orient_rows": np.asarray(self.orient_rows_, np.int64),
                  "calibration/person_coef": self.person_coef_,
                  "calibration/person_intercept": np.asarray([self.person_intercept_]),
                  "calibration/orient_coef": self.orient_coef_,
                  "calibration/orient_intercept": self.orient_intercept_,
                  "calibration/orient_split": self.orient_split_,
                  "experts/angles_deg": np.asarray(EXPERT_ANGLES_DEG),
                  "experts/names": np.asarray(EXPERT_NAMES, dtype=object)}
        if self.term_coef_ is not None:
            arrays["orientation/coef"] = self.term_coef_
            arrays["orientation/intercept"] = self.term_intercept_
        learned_attrs = {}
        for k, (d, coef, intercept) in enumerate(zip(self.learned_, self.learned_coef_,
                                                     self.learned_intercept_, strict=True)):
            arrays.update({f"learned/{k}/mean": d.mean, f"learned/{k}/whiten": d.whiten,
                           f"learned/{k}/centroids": d.centroids, f"learned/{k}/coef": coef,
                           f"learned/{k}/intercept": intercept,
                           f"learned/{k}/box": np.asarray(d.params.box, float),
                           f"learned/{k}/grids": np.asarray(d.params.grids, np.int64)})
        if self.learned_:  # the boxes share the rest of their layout (one config)
            lp = self.learned_[0].params
            learned_attrs = {"learned_boxes": len(self.learned_),
                             "learned_centroids": lp.centroids, "learned_patch": lp.patch,
                             "learned_width": lp.width, "learned_contrast_eps": lp.contrast_eps,
                             "learned_whiten_eps": lp.whiten_eps,
                             "learned_samples": lp.samples,
                             "learned_weight": float(self.learned_weight_)}
        units = {"svm/coef": "1/HOG unit", "experts/angles_deg": "deg"}
        attrs = {"window_width": cfg.window.width, "window_height": cfg.window.height,
                 "window_person_fraction": cfg.window.person_fraction,
                 "window_aspect_tolerance": cfg.window.aspect_tolerance,
                 "hog_block": cfg.hog.block, "hog_stride": cfg.hog.stride,
                 "hog_cell": cfg.hog.cell, "hog_nbins": cfg.hog.nbins,
                 "sigma_deg": cfg.sigma_deg, "seed": cfg.seed,
                 "shared_term": bool(cfg.train.shared_term),
                 "n_svm": int(self.n_svm_),
                 "orientation_signed": bool(self.orientation_signed_),
                 "orientation_head": bool(self.term_head_),
                 "orientation_colour_weight": float(self.term_colour_weight_),
                 "orientation_detail": int(self.term_detail_),
                 "orientation_map": self.term_map_,
                 "orientation_map_steps": int(self.term_map_steps_), **learned_attrs}
        return Artefact(format=EXPERTS_FORMAT, format_version=EXPERTS_FORMAT_VERSION,
                        arrays=arrays, units=units, attrs=attrs, config=config or {},
                        provenance=provenance or {},
                        metrics={**getattr(self, "metrics_", {}), **(metrics or {})})

    def save(self, path: Path, force: bool = False, provenance: dict | None = None,
             metrics: dict | None = None, config: dict | None = None) -> None:
        """Write the model as an ``orientation-experts`` HDF5 artefact (atomic)."""
        write_artefact(Path(path), self.to_artefact(provenance, metrics, config), force)

    @classmethod
    def load(cls, path: Path | str) -> OrientationExperts:
        """Read an ``orientation-experts`` artefact (``"default"``: the shipped model).

        Raises
        ------
        ArtefactError
            Missing, foreign or newer file, or missing arrays.
        """
        path = resolve_model_path(path, DEFAULT_FILE, "experts", "frog train-experts")
        art = read_artefact(path, EXPERTS_FORMAT, EXPERTS_FORMAT_VERSION, hint=_FIX)
        try:
            a, arr = art.attrs, art.arrays
            window = WindowConvention(int(a["window_width"]), int(a["window_height"]),
                                      float(a["window_person_fraction"]),
                                      float(a["window_aspect_tolerance"]))
            hog = HogParams(int(a["hog_block"]), int(a["hog_stride"]), int(a["hog_cell"]),
                            int(a["hog_nbins"]))
            model = cls(ExpertsModelConfig(window=window, hog=hog,
                                           sigma_deg=float(a["sigma_deg"]),
                                           seed=int(a["seed"])))
            model.coef_ = np.asarray(arr["svm/coef"], np.float32)
            model.intercept_ = np.asarray(arr["svm/intercept"], np.float32)
            model.n_svm_ = int(a["n_svm"])
            model.orient_rows_ = np.asarray(arr["calibration/orient_rows"], int)
            model.person_coef_ = np.asarray(arr["calibration/person_coef"], float)
            model.person_intercept_ = float(np.ravel(arr["calibration/person_intercept"])[0])
            model.orient_coef_ = np.asarray(arr["calibration/orient_coef"], float)
            model.orient_intercept_ = np.asarray(arr["calibration/orient_intercept"], float)
            if "calibration/orient_split" in arr:  # absent in format 1: four classes
                model.orient_split_ = np.asarray(arr["calibration/orient_split"], float)
            if "orientation/coef" in arr:
                model.term_coef_ = np.asarray(arr["orientation/coef"], np.float32)
                model.term_intercept_ = np.asarray(arr["orientation/intercept"], np.float32)
                model.orientation_signed_ = bool(a.get("orientation_signed", False))
                model.term_head_ = bool(a.get("orientation_head", False))
                model.term_colour_weight_ = float(a.get("orientation_colour_weight", 5.0))
                model.term_map_ = str(a.get("orientation_map", "linear"))
                model.term_detail_ = int(a.get("orientation_detail", 1))
                model.term_map_steps_ = int(a.get("orientation_map_steps", 2))
            for k in range(int(a.get("learned_boxes", 0))):  # format 5
                params = PatchDictionaryParams(
                    centroids=int(a["learned_centroids"]), patch=int(a["learned_patch"]),
                    width=int(a["learned_width"]),
                    box=tuple(float(v) for v in arr[f"learned/{k}/box"]),
                    grids=tuple((int(r), int(c)) for r, c in arr[f"learned/{k}/grids"]),
                    contrast_eps=float(a["learned_contrast_eps"]),
                    whiten_eps=float(a["learned_whiten_eps"]),
                    samples=int(a["learned_samples"]))
                model.learned_.append(PatchDictionary(
                    params, np.asarray(arr[f"learned/{k}/mean"], np.float32),
                    np.asarray(arr[f"learned/{k}/whiten"], np.float32),
                    np.asarray(arr[f"learned/{k}/centroids"], np.float32)))
                model.learned_coef_.append(np.asarray(arr[f"learned/{k}/coef"], np.float32))
                model.learned_intercept_.append(
                    np.asarray(arr[f"learned/{k}/intercept"], np.float32))
                model.learned_weight_ = float(a["learned_weight"])
        except (KeyError, ConfigError, ValueError) as exc:
            raise ArtefactError(f"{path} is an incomplete orientation-experts artefact "
                                f"({exc}): {_FIX}") from None
        if model.coef_.shape[1] != model._features().n_features:
            raise ArtefactError(f"{path}: SVM weights have {model.coef_.shape[1]} dims, the HOG "
                                f"layout gives {model._features().n_features}: {_FIX}")
        for d, coef in zip(model.learned_, model.learned_coef_, strict=True):
            if coef.shape[1] != d.n_features:
                raise ArtefactError(f"{path}: a box of the learned term has {coef.shape[1]} "
                                    f"weights per class, its codes {d.n_features} dims: {_FIX}")
        model.metrics_ = dict(art.metrics)
        model.term_temperature_ = float(model.metrics_.get("orientation_temperature", 1.0))
        model.provenance_ = dict(art.provenance)
        return model


def _chunk_starts(n: int, size: int) -> range:
    """First rows of the chunks of ``size`` rows over ``n``: one (empty) chunk when ``n`` is
    0, so that chunked results still stack to ``(0, ...)`` arrays."""
    return range(0, max(n, 1), size)


def pdf_temperature(logits: np.ndarray, class_pdfs: np.ndarray, angles_deg: np.ndarray,
                    weights: np.ndarray | None = None,
                    objective: Literal["likelihood", "error"] = "likelihood") -> float:
    """The temperature t at which the pdfs ``softmax(t * logits) @ class_pdfs`` are most
    likely at the labelled angles (weighted mean log density; t on a grid over 0.5..4), or
    (``objective="error"``) at which their maxima are nearest to them (weighted mean
    angular error; t over 0.5..16, the smallest of equal errors).

    Parameters
    ----------
    logits : (N, K) float
        Held-out class scores.
    class_pdfs : (K, 360) float
        Each class's pdf over one-degree bins (the split onto the experts times their
        wrapped Gaussians).
    angles_deg : (N,) float
    weights : (N,) float, optional
    objective : {"likelihood", "error"}
    """
    return _best_temperature(logits, class_pdfs, angles_deg, weights, objective)[0]


def mixture_temperature(logits: np.ndarray, learned: np.ndarray, class_pdfs: np.ndarray,
                        angles_deg: np.ndarray, weights: np.ndarray | None = None,
                        objective: Literal["likelihood", "error"] = "error"
                        ) -> tuple[float, float]:
    """The temperature t and weight a (on ``_LEARNED_WEIGHTS``) of two terms' logits whose
    pdfs ``softmax(t ((1 - a) logits + a learned)) @ class_pdfs`` best meet ``objective``
    (see ``pdf_temperature``) at the labelled angles. Ties keep the smaller a, then t."""
    best = (1.0, 0.0, -np.inf)
    for a in _LEARNED_WEIGHTS:
        t, score = _best_temperature((1.0 - a) * logits + a * learned, class_pdfs, angles_deg,
                                     weights, objective)
        if score > best[2]:
            best = (t, float(a), score)
    return best[0], best[1]


def _best_temperature(logits: np.ndarray, class_pdfs: np.ndarray, angles_deg: np.ndarray,
                      weights: np.ndarray | None, objective: str) -> tuple[float, float]:
    """(t, score) of ``pdf_temperature``: the score is the mean log density or minus the
    mean angular error (higher is better)."""
    if objective not in ("likelihood", "error"):
        raise ValueError(f"objective {objective!r}: expected likelihood or error")
    bins = np.round(np.mod(angles_deg, 360.0)).astype(int) % class_pdfs.shape[1]
    rows = np.arange(len(logits))
    best, best_score = 1.0, -np.inf
    for t in _TEMPERATURES if objective == "likelihood" else _TEMPERATURES_ERROR:
        pdf = _softmax(t * logits) @ class_pdfs
        if objective == "likelihood":
            density = pdf[rows, bins] / pdf.sum(axis=1)
            score = float(np.average(np.log(np.maximum(density, 1e-300)), weights=weights))
        else:
            error = angular_difference_deg(pdf.argmax(axis=1).astype(float), angles_deg)
            score = -float(np.average(error, weights=weights))
        if score > best_score:
            best, best_score = float(t), score
    return best, best_score


def _standardised_term(x: np.ndarray, labels: np.ndarray, weights: np.ndarray,
                       n_classes: int, C: float) -> tuple[np.ndarray, np.ndarray]:
    """``_multinomial_term`` on ``x`` standardised per column (columns without spread are
    left centred), the standardisation folded into the returned weights and intercepts."""
    mean = x.mean(axis=0, dtype=np.float64)
    scale = x.std(axis=0, dtype=np.float64)
    scale[scale < 1e-12] = 1.0
    coef, intercept = _multinomial_term(((x - mean) / scale).astype(np.float32), labels,
                                        weights, n_classes, C)
    folded = coef.astype(np.float64) / scale
    return folded.astype(np.float32), (intercept - folded @ mean).astype(np.float32)


def _multinomial_term(x: np.ndarray, labels: np.ndarray, weights: np.ndarray, n_classes: int,
                      C: float) -> tuple[np.ndarray, np.ndarray]:
    """A multinomial logistic of ``labels`` (0..n_classes-1) on ``x``: ``(n_classes, D)``
    float32 weights and intercepts; classes without people (e.g. no diagonals) get a logit
    of ``_ABSENT_LOGIT`` (probability ~0)."""
    seen = np.unique(labels)
    term = LogisticRegression(C=C, max_iter=5000).fit(x, labels, sample_weight=weights)
    coef = np.zeros((n_classes, x.shape[1]), np.float32)
    intercept = np.full(n_classes, _ABSENT_LOGIT, np.float32)
    if len(seen) == 2:  # binary: one row, the second class's logit
        coef[seen[1]], intercept[seen] = term.coef_[0], (0.0, term.intercept_[0])
    else:
        coef[seen], intercept[seen] = term.coef_, term.intercept_
    return coef, intercept


def _orientation_targets(angles_deg: np.ndarray, soft_diagonals: bool
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, expert labels (0..3) and sample weights for the mixture-weight calibration.

    A cardinal person (0/90/180/270°) is one row of its expert with weight 1; a diagonal one
    (45°, ...) is, with ``soft_diagonals``, two rows (both neighbouring experts) of weight 1/2:
    the cross-entropy with the target (1/2, 1/2), so a diagonal's weights come out balanced and
    the pdf peaks between the two experts. Unlabelled people are left out.
    """
    rows, labels, weights = [], [], []
    for i, angle in enumerate(np.asarray(angles_deg, float)):
        if np.isnan(angle):
            continue
        q = np.mod(angle, 360.0) / 90.0
        low = int(np.floor(q + 1e-9)) % 4
        frac = q - np.floor(q + 1e-9)
        if abs(frac) < 1e-6:
            rows.append(i)
            labels.append(low)
            weights.append(1.0)
        elif soft_diagonals:
            rows += [i, i]
            labels += [low, (low + 1) % 4]
            weights += [1.0 - frac, frac]
    return np.asarray(rows, int), np.asarray(labels, int), np.asarray(weights, float)



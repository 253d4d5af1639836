"""The orientation experts as a trained model: window in, P(person) and orientation out.

:class:`OrientationExperts` holds what was learnt and scores windows: the model windows and
the larger ones the orientation term's head blocks read, their features (HOG, signed HOG, the
head's HOG and colour, the learned term's codes), the SVM and term scores, and from them
P(person), the mixture weights and the 360-bin pdf. Its training is
:mod:`~frogcli.models.experts.train`, its file :mod:`~frogcli.models.experts.artefact`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from frogcli.errors import NotFittedError
from frogcli.features.hog import HogFeatures, WindowConvention, to_model_windows
from frogcli.features.learned import PatchDictionary
from frogcli.features.orientation import OrientationFeatures, additive_chi2_map
from frogcli.io.artefacts import Artefact, write_artefact
from frogcli.io.peds import PersonWindows
from frogcli.models.experts.artefact import experts_artefact, read_experts
from frogcli.models.experts.config import ExpertsModelConfig, StageProgress
from frogcli.models.experts.mixture import (
    EXPERT_ANGLES_DEG,
    N_BINS,
    ExpertsOutput,
    _softmax,
    _wrapped_basis,
)
from frogcli.models.experts.train import fit_experts

#: Windows scored at once (bounds the memory of the orientation term's features).
CHUNK = 2048
#: Rows mapped at once by the χ² map (its output stays in the cache: 3-5× faster).
_MAP_CHUNK = 64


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
        return fit_experts(self, people, negative_images, calib_people, calib_negative_images,
                           progress, term_people)

    # ------------------------------------------------------------------------ artefact
    def to_artefact(self, provenance: dict | None = None, metrics: dict | None = None,
                    config: dict | None = None) -> Artefact:
        """The trained model as an :class:`Artefact` (weights, convention, HOG, calibration)."""
        return experts_artefact(self, provenance, metrics, config)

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
            Missing or foreign file, another format version than this frog's (one line
            naming both, and how to retrain), or missing arrays.
        """
        return read_experts(path, cls)


def _chunk_starts(n: int, size: int) -> range:
    """First rows of the chunks of ``size`` rows over ``n``: one (empty) chunk when ``n`` is
    0, so that chunked results still stack to ``(0, ...)`` arrays."""
    return range(0, max(n, 1), size)

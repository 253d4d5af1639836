"""The orientation term: the multinomial logistics that give the mixture weights.

Its targets (eight 45° sectors, or the four experts with diagonals as half targets of both
neighbours), the logistic on the χ² map of the orientation features and the one per box of the
learned term, and the temperature (and the learned term's weight) fitted by folds over the
labelled people for the ML orientation's error or the pdf's likelihood. Separate from the SVM
training (:mod:`~frogcli.models.experts.train`): it learns from other people (the calibration
people too, pasted ones) and alone decides the orientation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold

from frogcli.errors import DataError
from frogcli.features.learned import PatchDictionary
from frogcli.features.orientation import orientation_classes, split_diagonals
from frogcli.io.peds import PersonWindows
from frogcli.models.experts.mixture import _softmax, angular_difference_deg

if TYPE_CHECKING:
    from frogcli.models.experts.model import OrientationExperts

#: Logit of an orientation class the term never saw in training (probability ~1e-22).
_ABSENT_LOGIT = -50.0
#: Temperatures the term's posteriors are tried at (``_fit_temperature``): for the pdf's
#: likelihood, and (a wider grid: the error keeps falling past 4) for the ML orientation's error.
_TEMPERATURES = np.round(np.geomspace(0.5, 4.0, 31), 4)
_TEMPERATURES_ERROR = np.round(np.geomspace(0.5, 16.0, 41), 4)
#: Weights of the learned term's logits against the HOG term's tried by ``_fit_temperature``.
_LEARNED_WEIGHTS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)


def fit_orientation_term(model: OrientationExperts, people: PersonWindows) -> None:
    """Fit ``model``'s orientation term (see ``TrainSection``) on the labelled ``people``.

    The training (and calibration) people are not shifted: shifted copies blur the head,
    measured worse. People without an orientation (NaN) are left out.
    """
    tr = model.config.train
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
    model.orientation_signed_ = bool(tr.orientation_signed)
    model.term_head_ = tr.term_reads_head
    model.term_colour_weight_ = float(tr.orientation_colour_weight)
    model.term_detail_ = tr.term_detail
    model.term_map_ = tr.orientation_map
    model.term_map_steps_ = int(tr.orientation_map_steps)
    model._term_features = None
    model.learned_, model.learned_coef_, model.learned_intercept_ = [], [], []
    model.learned_weight_ = 0.0
    kept = np.unique(rows)
    labelled = people.subset(kept)
    rows = np.searchsorted(kept, rows)
    x = model._term_input(model.features(labelled.windows, detail=labelled.detail)[rows])
    model.term_coef_, model.term_intercept_ = _multinomial_term(
        x, labels, weights * balance, n_classes, tr.orientation_C)
    model.term_classes_seen_ = [int(k) for k in seen]
    codes = []
    if tr.orientation_learned:
        model_windows = model.prepare(labelled.windows)
        detail = model.detail_windows(labelled.windows if labelled.detail is None
                                      else labelled.detail)
        source = model_windows if detail is None else detail
        for params in tr.learned_params:
            dictionary = PatchDictionary.fit(source, params, model.config.seed)
            codes.append(dictionary.encode(source)[rows])
            coef, intercept = _standardised_term(codes[-1], labels, weights * balance,
                                                 n_classes, tr.orientation_learned_C)
            model.learned_.append(dictionary)
            model.learned_coef_.append(coef)
            model.learned_intercept_.append(intercept)
    model.term_temperature_, model.learned_weight_ = _fit_temperature(
        model, x, codes, labels, weights, balance, labelled.groups[rows],
        labelled.angles_deg[rows])
    model.orient_rows_ = np.r_[np.arange(4), model.coef_.shape[0] + np.arange(n_classes)]


def _fit_temperature(model: OrientationExperts, x: np.ndarray, codes: list[np.ndarray],
                     labels: np.ndarray, weights: np.ndarray, balance: np.ndarray,
                     groups: np.ndarray, angles: np.ndarray) -> tuple[float, float]:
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
    tr = model.config.train
    folds, n_classes = tr.orientation_temperature_folds, model.term_coef_.shape[0]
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
    class_pdfs = split_diagonals(n_classes) @ model._basis()
    if not codes:
        return pdf_temperature(logits, class_pdfs, angles, weights,
                               tr.orientation_objective), 0.0
    return mixture_temperature(logits, learned, class_pdfs, angles, weights,
                               tr.orientation_objective)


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

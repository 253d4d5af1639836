"""The training of the orientation experts: bootstrapped linear SVMs, then calibration.

Enzweiler & Gavrila's recipe: four linear SVMs on HOG, one per body orientation, each of its
orientation's people (shifted copies added) against background, plus a shared SVM of all
people; retrained on the hard negatives mined from the person-free training images until
their count stops falling. Then the orientation term is fitted, and P(person) and the mixture
weights are calibrated on held-out people and images. Functions of the model they train
(:meth:`OrientationExperts.fit` calls :func:`fit_experts`), apart from what a trained model
needs to score windows.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import cv2
import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.svm import LinearSVC

from frogcli.errors import ConfigError, DataError
from frogcli.features.orientation import split_diagonals
from frogcli.features.windows import mine_hard_negatives, sample_windows
from frogcli.io.peds import PersonWindows
from frogcli.models.experts.config import StageProgress, TrainSection
from frogcli.models.experts.mixture import EXPERT_ANGLES_DEG, angular_difference_deg
from frogcli.models.experts.orientation_term import _orientation_targets, fit_orientation_term

if TYPE_CHECKING:
    from frogcli.models.experts.model import OrientationExperts


def fit_experts(model: OrientationExperts, people: PersonWindows,
                negative_images: list[np.ndarray], calib_people: PersonWindows,
                calib_negative_images: list[np.ndarray], progress: StageProgress | None = None,
                term_people: PersonWindows | None = None) -> OrientationExperts:
    """Train ``model`` (:meth:`OrientationExperts.fit`, which documents the arguments).

    The SVMs with bootstrapping: random background windows, then rounds of hard negatives
    mined densely from the training images until their count stops falling; the orientation
    term (:mod:`~frogcli.models.experts.orientation_term`); then P(person) and the mixture
    weights calibrated on the held-out people and images.
    """
    cfg, tr = model.config, model.config.train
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
    hog = model._features()
    report("HOG of people", 0, 1)
    shifted = shift_windows(people.windows, tr.shift_copies, tr.shift_px, rng)
    x_people = hog.compute(np.concatenate([people.windows, shifted]))
    angles = np.tile(people.angles_deg, 1 + tr.shift_copies)
    report("HOG of people", 1, 1)
    x_neg = hog.compute(sample_windows(negative_images, tr.random_negatives, cfg.window,
                                       rng))
    positives, extra_negatives = _expert_targets(tr, angles)
    history: list[int] = []
    rounds = 0
    _fit_svms(model, x_people, x_neg, positives, extra_negatives,
              lambda d, t: report("SVMs, round 0", d, t))
    while rounds < tr.max_rounds:
        hard = mine_hard_negatives(
            negative_images, hog, lambda f: model.person_margin(model.svm_scores(f)),
            tr.mine_threshold, tr.max_per_image, tr.stride, tr.scale_step,
            lambda d, t, r=rounds: report(f"mining, round {r}", d, t))
        history.append(len(hard))
        if len(hard) == 0:
            break
        x_neg = np.vstack([x_neg, hog.compute(hard)])
        rounds += 1
        _fit_svms(model, x_people, x_neg, positives, extra_negatives,
                  lambda d, t, r=rounds: report(f"SVMs, round {r}", d, t))
        # the false-positive rate has stopped falling: more rounds would not pay
        if len(history) > 1 and history[-1] > (1 - tr.min_fp_drop) * history[-2]:
            break
    if tr.orientation_term:
        report("orientation term", 0, 1)
        parts = [people, calib_people] if tr.orientation_with_calib else [people]
        if term_people is not None and len(term_people):
            parts.append(term_people)
        fit_orientation_term(model, PersonWindows.concat([p for p in parts if len(p)]))
        report("orientation term", 1, 1)
    report("calibration", 0, 1)
    calib = _calibrate(model, calib_people, calib_negative_images, rng)
    report("calibration", 1, 1)
    model.metrics_ = {
        "people": len(people), "labelled_people": int(labelled.sum()),
        "shifted_copies": len(shifted),
        "expert_positives": [int(p.sum()) for p in positives],
        "negatives": len(x_neg), "random_negatives": tr.random_negatives,
        "bootstrap_rounds": rounds, "hard_negatives_per_round": history,
        "orientation_classes_seen": getattr(model, "term_classes_seen_", []),
        "orientation_temperature": model.term_temperature_,
        "orientation_learned_weight": model.learned_weight_,
        "orientation_extra_people": 0 if term_people is None else len(term_people),
        **calib,
    }
    return model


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


def _expert_targets(tr: TrainSection, angles: np.ndarray
                    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per expert: which people are positives, and which are extra negatives."""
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


def _fit_svms(model: OrientationExperts, x_people: np.ndarray, x_neg: np.ndarray,
              positives: list[np.ndarray], extra_negatives: list[np.ndarray],
              progress: Callable[[int, int], None]) -> None:
    tr = model.config.train
    coefs, intercepts = [], []
    for k, (pos, neg) in enumerate(zip(positives, extra_negatives, strict=True)):
        x = np.vstack([x_people[pos], x_neg, x_people[neg]])
        y = np.r_[np.ones(int(pos.sum())), np.zeros(len(x_neg) + int(neg.sum()))]
        weight = np.r_[np.ones(int(pos.sum()) + len(x_neg)),
                       np.full(int(neg.sum()), tr.others_weight)]
        svm = LinearSVC(C=tr.C, random_state=model.config.seed, max_iter=tr.max_iter,
                        dual=True).fit(x, y, sample_weight=weight)
        coefs.append(svm.coef_.ravel())
        intercepts.append(svm.intercept_[0])
        progress(k + 1, len(positives))
    model.coef_ = np.asarray(coefs, np.float32)
    model.intercept_ = np.asarray(intercepts, np.float32)
    model.n_svm_ = len(coefs)
    model.orient_rows_ = np.arange(4)


def _calibrate(model: OrientationExperts, people: PersonWindows,
               negative_images: list[np.ndarray], rng: np.random.Generator
               ) -> dict[str, float | int]:
    """P(person) by a Platt scaling of the SVM scores of held-out people and background
    (random and hard windows), and the mixture weights: the term's posteriors, or a
    multinomial Platt scaling of the expert scores."""
    cfg = model.config
    hog = model._features()
    # the person calibration reads the SVM scores only; the orientation terms' scores are
    # needed just for a Platt scaling of the weights (with term weights, the learned
    # term alone would cost some 27 ms per calibration person)
    s_pos = model.svm_scores(model.features(people.windows, detail=people.detail,
                                            orientation=cfg.calibration.weights != "term"))
    negs = sample_windows(negative_images, cfg.calibration.random_negatives, cfg.window, rng)
    hard = mine_hard_negatives(negative_images, hog,
                               lambda f: model.person_margin(model.svm_scores(f)),
                               cfg.calibration.mine_threshold, cfg.train.max_per_image,
                               cfg.train.stride, cfg.train.scale_step)
    s_neg = model.svm_scores(hog.compute(np.concatenate([negs, hard])))
    person = LogisticRegression(C=cfg.calibration.C, max_iter=5000)
    person.fit(np.vstack([s_pos[:, :model.n_svm_], s_neg[:, :model.n_svm_]]),
               np.r_[np.ones(len(s_pos)), np.zeros(len(s_neg))])
    model.person_coef_ = person.coef_.ravel().astype(float)
    model.person_intercept_ = float(person.intercept_[0])
    rows, labels, weights = _orientation_targets(people.angles_deg,
                                                 cfg.calibration.diagonals == "soft")
    if cfg.calibration.weights == "term":
        # the term's multinomial posteriors are the weights, at its fitted temperature;
        # with the learned term, the posterior of both logits' weighted sum
        n_classes, t = model.term_coef_.shape[0], model.term_temperature_
        model.orient_rows_ = model.coef_.shape[0] + np.arange(n_classes)
        model.orient_coef_ = t * np.eye(n_classes)
        if model.learned_:
            a, boxes = model.learned_weight_, len(model.learned_)
            model.orient_rows_ = np.concatenate([model.orient_rows_ + k * n_classes
                                                 for k in range(1 + boxes)])
            model.orient_coef_ = np.hstack([(1.0 - a) * model.orient_coef_]
                                           + [a / boxes * t * np.eye(n_classes)] * boxes)
        model.orient_intercept_ = np.zeros(n_classes)
        model.orient_split_ = split_diagonals(n_classes)
    else:
        model.orient_split_ = np.eye(4)
        _fit_weight_calibration(model, s_pos, rows, labels, weights)
    return {"calibration_people": len(people), "calibration_labelled": len(np.unique(rows)),
            "calibration_negatives": len(s_neg), "calibration_hard_negatives": len(hard)}


def _fit_weight_calibration(model: OrientationExperts, s_pos: np.ndarray, rows: np.ndarray,
                            labels: np.ndarray, weights: np.ndarray) -> None:
    """Multinomial Platt scaling of the ``orient_rows_`` scores of held-out people."""
    cfg = model.config
    if len(np.unique(labels)) < 4:
        raise DataError("the calibration people lack one of the four orientations "
                        "(0, 90, 180, 270°): use more labelled people")
    if cfg.calibration.balanced:
        totals = np.bincount(labels, weights=weights, minlength=4)
        weights = weights * (totals.sum() / (4 * totals[labels]))
    orient = LogisticRegression(C=cfg.calibration.C, max_iter=5000)
    orient.fit(s_pos[rows][:, model.orient_rows_], labels, sample_weight=weights)
    model.orient_coef_ = orient.coef_.astype(float)
    model.orient_intercept_ = orient.intercept_.astype(float)

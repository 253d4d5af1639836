"""Miss rate vs false positives per window (FPPW), the window-level pedestrian curve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MissRateCurve:
    """Miss rate as a function of FPPW, one point per distinct threshold.

    Attributes
    ----------
    fppw : (K,) float
        False positives per window (share of negative windows at or above the threshold),
        increasing.
    miss_rate : (K,) float
        Share of person windows below the threshold.
    thresholds : (K,) float
        Score thresholds, decreasing.
    """

    fppw: np.ndarray
    miss_rate: np.ndarray
    thresholds: np.ndarray

    def miss_at(self, fppw: float) -> float:
        """Miss rate at the lowest threshold whose FPPW does not exceed ``fppw``."""
        ok = np.flatnonzero(self.fppw <= fppw)
        return float(self.miss_rate[ok[-1]]) if ok.size else 1.0

    def auc(self, low: float = 1e-4, high: float = 1e-1) -> float:
        """Area under miss rate vs log10 FPPW between ``low`` and ``high``, over the decades.

        0 is perfect, 1 misses everything; a step curve (miss rate held until the next point).
        """
        grid = np.logspace(np.log10(low), np.log10(high), 200)
        miss = np.array([self.miss_at(f) for f in grid])
        logs = np.log10(grid)
        return float(np.trapezoid(miss, logs) / (logs[-1] - logs[0]))


def miss_rate_curve(pos_scores: np.ndarray, neg_scores: np.ndarray) -> MissRateCurve:
    """The miss rate vs FPPW curve of person scores against negative-window scores.

    Parameters
    ----------
    pos_scores : (P,) float
        Scores of person windows (higher = person).
    neg_scores : (N,) float
        Scores of person-free windows.

    Returns
    -------
    MissRateCurve
    """
    pos = np.sort(np.asarray(pos_scores, float))
    neg = np.sort(np.asarray(neg_scores, float))
    thresholds = np.unique(np.concatenate([pos, neg]))[::-1]
    fp = len(neg) - np.searchsorted(neg, thresholds, side="left")
    missed = np.searchsorted(pos, thresholds, side="left")
    return MissRateCurve(fp / max(len(neg), 1), missed / max(len(pos), 1), thresholds)


def daimler_scores(features: np.ndarray) -> np.ndarray:
    """OpenCV's Daimler people detector on 48×96 Daimler-layout HOG features.

    ``cv2.HOGDescriptor_getDaimlerPeopleDetector()`` holds 1980 weights then the bias
    (OpenCV's ``rho``, added: ``s = rho + w·x``, a hit when ``s >= hitThreshold``).

    Parameters
    ----------
    features : (N, 1980) float32
        HOG of ``HOGDescriptor((48, 96), (16, 16), (8, 8), (8, 8), 9)``.

    Returns
    -------
    scores : (N,) float
    """
    import cv2

    w = np.asarray(cv2.HOGDescriptor_getDaimlerPeopleDetector(), np.float32).ravel()
    return features @ w[:-1] + w[-1]

"""Platt scaling: classifier scores -> probabilities, fitted on held-out data."""

from __future__ import annotations

import numpy as np

from frogcli.errors import DataError


def platt_fit(scores: np.ndarray, labels: np.ndarray, max_iter: int = 100) -> tuple[float, float]:
    """Fit ``P(y=1 | s) = 1 / (1 + exp(A s + B))`` by Platt's method.

    Uses Platt's smoothed targets ``(N+ + 1) / (N+ + 2)`` and ``1 / (N- + 2)`` and the
    Newton iteration with backtracking of Lin, Lin & Weng (2007).

    Parameters
    ----------
    scores : (N,) float
        Decision values on held-out data.
    labels : (N,) bool or {0, 1}
    max_iter : int

    Returns
    -------
    A, B : float
        ``A < 0`` when higher scores mean the positive class.

    Raises
    ------
    DataError
        Only one class present.
    """
    s = np.asarray(scores, float).ravel()
    y = np.asarray(labels).astype(bool).ravel()
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        raise DataError(f"Platt scaling needs both classes, got {n_pos} positive and {n_neg} "
                        "negative scores")
    t = np.where(y, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))
    a, b = 0.0, float(np.log((n_neg + 1.0) / (n_pos + 1.0)))

    def objective(a_: float, b_: float) -> float:
        f = s * a_ + b_
        return float(np.sum(np.where(f >= 0, t * f + np.log1p(np.exp(-f)),
                                     (t - 1) * f + np.log1p(np.exp(f)))))

    value = objective(a, b)
    for _ in range(max_iter):
        f = s * a + b
        p = np.where(f >= 0, np.exp(-f) / (1 + np.exp(-f)), 1 / (1 + np.exp(f)))
        q = 1 - p
        d2 = p * q
        h11 = float(np.sum(s * s * d2)) + 1e-12
        h22 = float(np.sum(d2)) + 1e-12
        h21 = float(np.sum(s * d2))
        d1 = t - p
        g1, g2 = float(np.sum(s * d1)), float(np.sum(d1))
        if abs(g1) < 1e-5 and abs(g2) < 1e-5:
            break
        det = h11 * h22 - h21 * h21
        da = -(h22 * g1 - h21 * g2) / det
        db = -(-h21 * g1 + h11 * g2) / det
        gd = g1 * da + g2 * db
        step = 1.0
        while step >= 1e-10:
            new = objective(a + step * da, b + step * db)
            if new < value + 1e-4 * step * gd:
                a, b, value = a + step * da, b + step * db, new
                break
            step /= 2
        else:
            break
    return float(a), float(b)


def platt_apply(scores: np.ndarray, a: float, b: float) -> np.ndarray:
    """``1 / (1 + exp(A s + B))`` evaluated stably; same shape as ``scores``."""
    f = np.asarray(scores, float) * a + b
    out = np.empty_like(f)
    pos = f >= 0
    e = np.exp(-f[pos])
    out[pos] = e / (1 + e)
    out[~pos] = 1 / (1 + np.exp(f[~pos]))
    return out

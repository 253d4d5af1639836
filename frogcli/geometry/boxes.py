"""Axis-aligned boxes ``[x, y, w, h]`` (px): pairwise intersection areas, the one piece
IoU (tracking evaluation, the face detector) and cover shares (the tracker's occlusion
test) are made of."""

from __future__ import annotations

import numpy as np


def box_intersections(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N, M)`` intersection area (px², float64) of every box of ``a`` ``(N, 4)`` with every
    box of ``b`` ``(M, 4)``; 0 where they do not overlap."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 0] + a[:, None, 2], b[None, :, 0] + b[None, :, 2])
    y1 = np.minimum(a[:, None, 1] + a[:, None, 3], b[None, :, 1] + b[None, :, 3])
    return np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)

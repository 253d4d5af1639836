"""Mean-shift non-maximum suppression of window detections (Dalal 2006, ch. 5.1).

Detections are points ``(x, y, log s)`` (window centre in px, log of the window's scale
relative to the model window) with weights ``P(person)``. Each point carries the bandwidth
``H_i = diag((s_i σx)², (s_i σy)², σs²)``, so the kernel widens with the window. Every point
climbs to a mode of the weighted density by the variable-bandwidth mean-shift iteration
``y ← (Σ ω_i H_i⁻¹)⁻¹ Σ ω_i H_i⁻¹ p_i`` with
``ω_i ∝ w_i |H_i|^{-1/2} exp(-½ (y - p_i)ᵀ H_i⁻¹ (y - p_i))``; points whose modes coincide form
one detection at the mode, which keeps its members' largest ``P(person)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.errors import ConfigError


@dataclass(frozen=True)
class NmsConfig:
    """Mean-shift NMS (``configs/run.yaml``, section ``nms``).

    Attributes
    ----------
    sigma_x, sigma_y : float
        Bandwidth in x and y (px of a model-size window; Dalal's 8 and 16 for 64×128, here
        for 48×96).
    sigma_log_scale : float
        Bandwidth in log scale (Dalal: log 1.3).
    min_probability : float
        Windows below this P(person) do not enter.
    iterations : int
        Mean-shift iterations at most.
    merge_distance : float
        Modes closer than this (Mahalanobis, in bandwidths) are one detection.
    max_inside : float
        A mode whose window lies at least this share inside the window of a more probable,
        larger mode is dropped: a person's legs, torso or head scored as a smaller person
        (1: keep every mode).
    """

    sigma_x: float = 6.0
    sigma_y: float = 12.0
    sigma_log_scale: float = 0.2624  # log 1.3
    min_probability: float = 0.5
    iterations: int = 50
    merge_distance: float = 1.0
    max_inside: float = 1.0

    def __post_init__(self) -> None:
        if min(self.sigma_x, self.sigma_y, self.sigma_log_scale) <= 0:
            raise ConfigError("nms.sigma_x, sigma_y and sigma_log_scale must be positive")
        if not 0 <= self.min_probability <= 1:
            raise ConfigError(f"nms.min_probability {self.min_probability}: expected 0..1")


@dataclass(frozen=True)
class NmsResult:
    """Modes of the detections.

    Attributes
    ----------
    centres : (K, 2) float
        Window centres ``(x, y)`` (px).
    scales : (K,) float
        Window scale (window height / model height).
    probability : (K,) float
        Largest P(person) of each mode's members.
    members : (N,) int
        Mode of each input point (-1 for points below ``min_probability``).
    """

    centres: np.ndarray
    scales: np.ndarray
    probability: np.ndarray
    members: np.ndarray


def mean_shift_nms(centres: np.ndarray, scales: np.ndarray, probability: np.ndarray,
                   config: NmsConfig | None = None, window_size: tuple[int, int] = (48, 96)
                   ) -> NmsResult:
    """Mean-shift NMS of window detections.

    Parameters
    ----------
    centres : (N, 2) float
        Window centres ``(x, y)`` (px).
    scales : (N,) float
        Window scale (window height / model height), > 0.
    probability : (N,) float
        P(person), the points' weights.
    config : NmsConfig, optional
    window_size : (int, int)
        The model window ``(W, H)`` px at scale 1 (for ``max_inside``).

    Returns
    -------
    NmsResult
        Modes sorted by decreasing probability.
    """
    config = config or NmsConfig()
    centres = np.asarray(centres, np.float64).reshape(-1, 2)
    scales = np.asarray(scales, np.float64).ravel()
    probability = np.asarray(probability, np.float64).ravel()
    members = np.full(len(probability), -1, np.int64)
    keep = np.flatnonzero(probability >= config.min_probability)
    if keep.size == 0:
        return NmsResult(np.zeros((0, 2)), np.zeros(0), np.zeros(0), members)
    s = scales[keep]
    points = np.column_stack([centres[keep], np.log(s)])
    inv_var = np.column_stack([1 / (s * config.sigma_x) ** 2, 1 / (s * config.sigma_y) ** 2,
                               np.full(len(s), 1 / config.sigma_log_scale ** 2)])
    # w_i |H_i|^{-1/2}, the constant part of each point's kernel weight.
    base = probability[keep] * np.sqrt(inv_var.prod(axis=1))
    modes = points.copy()
    active = np.ones(len(points), bool)
    for _ in range(config.iterations):
        if not active.any():
            break
        y = modes[active]
        d2 = (((y[:, None, :] - points[None, :, :]) ** 2) * inv_var[None]).sum(axis=2)
        omega = base[None, :] * np.exp(-0.5 * (d2 - d2.min(axis=1, keepdims=True)))
        num = omega @ (inv_var * points)
        den = omega @ inv_var
        new = num / den
        step = (((new - y) ** 2) * (den / omega.sum(axis=1, keepdims=True))).sum(axis=1)
        modes[active] = new
        still = np.flatnonzero(active)
        active[still[step < 1e-6]] = False
    # Merge modes within merge_distance of each other (in the bandwidth of the mode).
    order = np.argsort(-probability[keep], kind="stable")
    labels = np.full(len(points), -1, np.int64)
    mode_pos: list[np.ndarray] = []
    for i in order:
        m = modes[i]
        inv = np.array([1 / (np.exp(m[2]) * config.sigma_x) ** 2,
                        1 / (np.exp(m[2]) * config.sigma_y) ** 2, 1 / config.sigma_log_scale ** 2])
        for k, other in enumerate(mode_pos):
            if (((m - other) ** 2) * inv).sum() < config.merge_distance ** 2:
                labels[i] = k
                break
        else:
            labels[i] = len(mode_pos)
            mode_pos.append(m)
    found = np.array(mode_pos)
    best = np.zeros(len(found))
    np.maximum.at(best, labels, probability[keep])
    rank = np.argsort(-best, kind="stable")
    relabel = np.empty_like(rank)
    relabel[rank] = np.arange(len(rank))
    members[keep] = relabel[labels]
    found = found[rank]
    best = best[rank]
    keep_mode = _not_inside(found, config.max_inside, window_size)
    if not keep_mode.all():
        relabel = np.cumsum(keep_mode) - 1
        members = np.where(members >= 0, np.where(keep_mode[np.maximum(members, 0)],
                                                  relabel[np.maximum(members, 0)], -1), -1)
        found, best = found[keep_mode], best[keep_mode]
    return NmsResult(found[:, :2], np.exp(found[:, 2]), best, members)


def _not_inside(modes: np.ndarray, max_inside: float, window_size: tuple[int, int]
                ) -> np.ndarray:
    """Which modes (sorted by decreasing probability) are not mostly inside the window of a
    more probable, larger one."""
    keep = np.ones(len(modes), bool)
    if max_inside >= 1.0 or len(modes) < 2:
        return keep
    s = np.exp(modes[:, 2])
    half = s[:, None] * (np.asarray(window_size, np.float64) / 2)
    lo, hi = modes[:, :2] - half, modes[:, :2] + half
    area = (2 * half).prod(axis=1)
    for i in range(1, len(modes)):
        bigger = np.flatnonzero(keep[:i] & (s[:i] > s[i]))
        if bigger.size == 0:
            continue
        inter = np.prod(np.maximum(np.minimum(hi[bigger], hi[i]) - np.maximum(lo[bigger], lo[i]),
                                   0.0), axis=1)
        keep[i] = not np.any(inter >= max_inside * area[i])
    return keep

"""Depth support of ROIs: the share of a person box whose disparity fits the ROI's depth.

Per depth level ``Z_k`` a binary image marks the pixels whose disparity lies within the
level's tolerance of ``f B / Z_k``; its integral image gives any box's count in four
look-ups, so tens of thousands of ROIs are checked in a millisecond. The maps are made at a
reduced resolution (``downscale``): support is a share, and a person box is tens of pixels
even there.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from frogcli.errors import ConfigError


@dataclass(frozen=True)
class SupportConfig:
    """Depth support (``configs/run.yaml``, section ``support``).

    Attributes
    ----------
    min_share : float
        Keep ROIs with at least this share of supported pixels in their box.
    tolerance_px : float
        Disparity tolerance (full-resolution px) at every depth: the matcher's noise.
    body_depth_m : float
        Depth tolerance (m) around the foot depth: a body's front, back and a pitched
        camera's view of the head lie this much nearer or farther than the feet.
    downscale : int
        The support maps are made at 1/downscale of the disparity's resolution.
    inner_width : float
        Share of the person box's width (centred) that is checked: a person fills the
        middle of the box, the box's sides are mostly background.
    min_valid : float
        A ROI whose checked box has less than this share of valid disparity (a person
        hidden from the right camera by someone nearer, a textureless coat against a dark
        wall) is not judged by depth: it goes to the classifier unverified (0: never).
    unverified_probability : float
        P(person) an unverified ROI needs to count (as without stereo: the monocular
        floor ``detect.mono_min_probability``).
    """

    min_share: float = 0.3
    tolerance_px: float = 1.0
    body_depth_m: float = 0.35
    downscale: int = 4
    inner_width: float = 0.6
    min_valid: float = 0.3
    unverified_probability: float = 0.9

    def __post_init__(self) -> None:
        if not 0 <= self.min_share <= 1:
            raise ConfigError(f"support.min_share {self.min_share}: expected 0..1")
        if self.downscale < 1:
            raise ConfigError(f"support.downscale {self.downscale}: must be at least 1")
        if not 0 < self.inner_width <= 1:
            raise ConfigError(f"support.inner_width {self.inner_width}: expected 0..1")
        if not 0 <= self.min_valid <= 1:
            raise ConfigError(f"support.min_valid {self.min_valid}: expected 0..1")
        if not 0 <= self.unverified_probability <= 1:
            raise ConfigError(f"support.unverified_probability {self.unverified_probability}: "
                              "expected 0..1")


def disparity_bounds(depths_m: np.ndarray, focal_px: float, baseline_m: float,
                     config: SupportConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` disparity (px) accepted at each depth level ``(K,)``."""
    depths = np.asarray(depths_m, np.float64)
    fb = focal_px * baseline_m
    near = np.maximum(depths - config.body_depth_m, 1e-3)
    far = depths + config.body_depth_m
    return fb / far - config.tolerance_px, fb / near + config.tolerance_px


def support_integrals(disparity: np.ndarray, low: np.ndarray, high: np.ndarray,
                      downscale: int) -> np.ndarray:
    """Integral images of the per-level support maps.

    Parameters
    ----------
    disparity : (H, W) float32
        px, non-finite where invalid.
    low, high : (K,) float
        Accepted disparity range of each level (px).
    downscale : int
        Subsampling step of the maps.

    Returns
    -------
    (K, H' + 1, W' + 1) int32
        ``I[k, y, x]`` = supported pixels of level ``k`` above and left of ``(x, y)`` in
        the subsampled map (``H' = ceil(H / downscale)``).
    """
    small = np.asarray(disparity, np.float32)[::downscale, ::downscale]
    small = np.where(np.isfinite(small), small, -1e9).astype(np.float32)
    out = np.empty((len(low), small.shape[0] + 1, small.shape[1] + 1), np.int32)
    for k, (lo, hi) in enumerate(zip(low, high, strict=True)):
        mask = ((small >= lo) & (small <= hi)).astype(np.uint8)
        out[k] = cv2.integral(mask, sdepth=cv2.CV_32S)
    return out


def valid_integral(disparity: np.ndarray, downscale: int) -> np.ndarray:
    """Integral image ``(1, H' + 1, W' + 1)`` of the valid (finite) disparity of the
    subsampled map, for :func:`box_shares` with level 0."""
    small = np.asarray(disparity, np.float32)[::downscale, ::downscale]
    mask = np.isfinite(small).astype(np.uint8)
    return cv2.integral(mask, sdepth=cv2.CV_32S)[None]


def box_shares(integrals: np.ndarray, levels: np.ndarray, boxes: np.ndarray,
               downscale: int, inner_width: float = 1.0, empty: float = 0.0) -> np.ndarray:
    """Supported share of each box in its level's map.

    Parameters
    ----------
    integrals : (K, H' + 1, W' + 1) int
        From :func:`support_integrals`.
    levels : (N,) int
        Depth level of each box.
    boxes : (N, 4) float
        ``[x, y, w, h]`` in full-resolution px (clipped to the image here).
    downscale : int
    inner_width : float
        Share of each box's width (centred) that counts.
    empty : float
        The share given to a box with no pixel in the map (outside the image, or narrower
        than one map cell).

    Returns
    -------
    (N,) float
        Supported pixels / pixels of the clipped box.
    """
    boxes = np.asarray(boxes, np.float64)
    _, hh, ww = integrals.shape
    cx = boxes[:, 0] + boxes[:, 2] / 2
    half = boxes[:, 2] * inner_width / 2
    x0 = np.clip(np.round((cx - half) / downscale), 0, ww - 1).astype(np.int64)
    x1 = np.clip(np.round((cx + half) / downscale), 0, ww - 1).astype(np.int64)
    y0 = np.clip(np.round(boxes[:, 1] / downscale), 0, hh - 1).astype(np.int64)
    y1 = np.clip(np.round((boxes[:, 1] + boxes[:, 3]) / downscale), 0, hh - 1).astype(np.int64)
    lv = np.asarray(levels, np.int64)
    count = (integrals[lv, y1, x1] - integrals[lv, y0, x1] - integrals[lv, y1, x0]
             + integrals[lv, y0, x0]).astype(np.float64)
    area = ((x1 - x0) * (y1 - y0)).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(area > 0, count / np.maximum(area, 1), empty)


@dataclass(frozen=True)
class VerifyConfig:
    """Stereo check of a detection's extent (``configs/run.yaml``, section ``verify``).

    A person is an object of person height standing at its depth: the top of its box (the
    head) has pixels at that depth, and the band just above the head has few (something
    at the same depth there is taller than a person: a pole, a column, a wall). Both are
    measured in the central column of the box (``inner_width`` of its width), in the
    detection's disparity range (its median disparity ± the support tolerances).

    Attributes
    ----------
    enabled : bool
    min_head_share : float
        Share of the head band (the box's top ``head_band``) at the detection's depth.
    max_above_share : float
        Share of the band above the head (from ``above_band`` to 5 % of the box height
        above its top) at the detection's depth.
    head_band, above_band : float
        Band heights as shares of the box height.
    inner_width : float
        Share of the box width (centred) that is checked.
    refine_top : bool
        Move each box's top to the top of the pixels at its depth (:func:`refine_tops`).
    max_head_ratio : float
        Largest width of the object at its depth in the head band (top 10 % of the box)
        relative to its width at the shoulders (20-40 %): a head is narrower than the
        shoulders, a column or a sign is not (generated scenes: people 0.35-0.76 for 10-90 %
        of them, clutter 0.78-1.08; 1 or more: no check). Measured over 1.5 box widths.
    shape_min_height_px : float
        The head check needs this box height (px): a far person's head is a few pixels of
        disparity.
    min_valid : float
        A band is judged on its valid disparity only, and not at all (it does not count
        against the box) when less than this share of it is valid.
    """

    enabled: bool = True
    min_head_share: float = 0.2
    max_above_share: float = 0.5
    head_band: float = 0.15
    above_band: float = 0.3
    inner_width: float = 0.4
    refine_top: bool = True
    max_head_ratio: float = 0.85
    shape_min_height_px: float = 60.0
    min_valid: float = 0.3


def extent_shares(disparity: np.ndarray, boxes: np.ndarray, low: np.ndarray,
                  high: np.ndarray, config: VerifyConfig) -> tuple[np.ndarray, np.ndarray]:
    """Shares of the head band and of the band above the head at each box's depth.

    Parameters
    ----------
    disparity : (H, W) float32
        px, non-finite where invalid.
    boxes : (N, 4) float
        Person boxes ``[x, y, w, h]`` (px).
    low, high : (N,) float
        Accepted disparity range of each box (px).
    config : VerifyConfig

    Returns
    -------
    head, above : (N,) float
        Shares of the band's valid pixels; NaN where the band lies outside the image or has
        too little valid disparity (then it does not count against the box).
    """
    h_img, w_img = disparity.shape
    head = np.full(len(boxes), np.nan)
    above = np.full(len(boxes), np.nan)

    def share(x0: float, x1: float, y0: float, y1: float, lo: float, hi: float) -> float:
        xa, xb = int(max(x0, 0)), int(min(x1, w_img))
        ya, yb = int(max(y0, 0)), int(min(y1, h_img))
        if xb <= xa or yb <= ya:
            return float("nan")
        patch = disparity[ya:yb, xa:xb]
        valid = np.isfinite(patch)
        if valid.mean() < config.min_valid:
            return float("nan")  # a hole (occluded in the right image) is no evidence
        return float(np.sum((patch >= lo) & (patch <= hi)) / valid.sum())

    for i, (x, y, w, h) in enumerate(np.asarray(boxes, np.float64).reshape(-1, 4)):
        cx, half = x + w / 2, config.inner_width * w / 2
        head[i] = share(cx - half, cx + half, y, y + config.head_band * h, low[i], high[i])
        above[i] = share(cx - half, cx + half, y - config.above_band * h, y - 0.05 * h,
                         low[i], high[i])
    return head, above


def refine_tops(disparity: np.ndarray, boxes: np.ndarray, low: np.ndarray,
                high: np.ndarray, band: float = 0.3, min_share: float = 0.3,
                reach_up: float = 0.35, reach_down: float = 0.2) -> np.ndarray:
    """Boxes whose top is moved to the top of the object at their depth.

    A classifier window's scale is coarse (a scale level, the NMS mode), but the head of a
    person standing at a known depth is where the pixels of that depth end: in the central
    ``band`` of the box's width, the first row from above (from ``reach_up`` of the box
    height above its top to ``reach_down`` below it) in which at least ``min_share`` of
    the pixels lie in ``[low, high]`` becomes the top; the bottom (the feet) stays, the
    width keeps the aspect. An object that goes on above the searched rows (a pole, a
    wall) gets the highest row: the band above it then shows the object too.

    Parameters
    ----------
    disparity : (H, W) float32
    boxes : (N, 4) float
        ``[x, y, w, h]`` px.
    low, high : (N,) float
        Each box's disparity range (px).

    Returns
    -------
    (N, 4) float
        Refined boxes (unchanged where no row qualifies).
    """
    h_img, w_img = disparity.shape
    out = np.array(boxes, np.float64, copy=True).reshape(-1, 4)
    for i, (x, y, w, h) in enumerate(out.copy()):
        cx = x + w / 2
        xa, xb = int(max(cx - band * w / 2, 0)), int(min(cx + band * w / 2 + 1, w_img))
        ya, yb = int(max(y - reach_up * h, 0)), int(min(y + reach_down * h, h_img))
        if xb <= xa or yb <= ya:
            continue
        patch = disparity[ya:yb, xa:xb]
        rows = np.mean((patch >= low[i]) & (patch <= high[i]), axis=1)
        hit = np.flatnonzero(rows >= min_share)
        if hit.size == 0:
            continue
        top = ya + hit[0]
        bottom = y + h
        new_h = bottom - top
        if new_h <= 0:
            continue
        new_w = w * new_h / h
        out[i] = (cx - new_w / 2, top, new_w, new_h)
    return out


def head_ratios(disparity: np.ndarray, boxes: np.ndarray, low: np.ndarray,
                high: np.ndarray, span: float = 1.5) -> np.ndarray:
    """Width of each box's object at its depth in the head band (top 10 %) over its width
    at the shoulders (20-40 % of the height), both as mean pixels per row within ``span``
    box widths around the box centre.

    Returns
    -------
    (N,) float
        NaN where a band is outside the image or the shoulders have no pixel at the depth.
    """
    h_img, w_img = disparity.shape
    out = np.full(len(boxes), np.nan)
    for i, (x, y, w, h) in enumerate(np.asarray(boxes, np.float64).reshape(-1, 4)):
        cx = x + w / 2
        xa, xb = int(max(cx - span * w / 2, 0)), int(min(cx + span * w / 2 + 1, w_img))

        def width(f0: float, f1: float, i: int = i, y: float = y, h: float = h,
                  xa: int = xa, xb: int = xb) -> float:
            ya, yb = int(max(y + f0 * h, 0)), int(min(y + f1 * h, h_img))
            if xb <= xa or yb <= ya:
                return float("nan")
            patch = disparity[ya:yb, xa:xb]
            return float(((patch >= low[i]) & (patch <= high[i])).sum(axis=1).mean())

        head, shoulders = width(0.0, 0.1), width(0.2, 0.4)
        if shoulders > 0:
            out[i] = head / shoulders
    return out

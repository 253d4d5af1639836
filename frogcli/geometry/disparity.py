"""Dense disparity of rectified stereo pairs.

Three methods, chosen by name (:data:`METHODS`):

``sgbm``
    OpenCV's semi-global block matching (3-way mode) with the usual tuned parameters; it
    leaves the left ``max_disparity`` columns and every uncertain pixel invalid.
``frog`` (the default)
    The same matcher on grey levels, run on images padded on the left so that the left
    border is matched too, with OpenCV's left-right consistency check, uniqueness and
    speckle filtering; then every rejected pixel is filled from its nearest valid neighbours
    along the row with the smaller (farther, background) disparity (left of a row's first
    match, out of the right view, along the line of the next matches), because rejected pixels
    are mostly occlusions, which belong to the background (Hirschmüller 2008); a median
    2 % of the image width wide over the filled pixels breaks up the streaks a row-wise fill
    leaves, and a 5x5 median over everything removes the rest. Optionally it runs at a
    reduced resolution for speed (``downscale``).
``frog-fast``
    ``frog`` at half resolution (``downscale`` 2 at least): for the real-time pipeline.

Disparities are float32 pixels of the left image (``x_right = x_left - d``), ``inf`` where
invalid.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError


@dataclass(frozen=True)
class SgbmConfig:
    """OpenCV ``StereoSGBM`` parameters.

    Attributes
    ----------
    block_size : int
        Odd matching window side (px).
    p1, p2 : int
        Smoothness penalties per channel and window pixel (OpenCV's ``P1 = p1 * cn * bs²``).
    uniqueness : int
        Percent by which the best cost must beat the second best.
    disp12_max_diff : int
        Left-right consistency tolerance (px); negative disables the check.
    speckle_window : int
        Largest blob (px) removed as a speckle; 0 disables.
    speckle_range : int
        Disparity variation (px) within one blob.
    pre_filter_cap : int
        Clip of the x-derivative prefilter.
    mode : {"sgbm_3way", "sgbm", "hh", "hh4"}
    """

    block_size: int = 5
    p1: int = 8
    p2: int = 32
    uniqueness: int = 10
    disp12_max_diff: int = 1
    speckle_window: int = 100
    speckle_range: int = 2
    pre_filter_cap: int = 63
    mode: str = "sgbm_3way"


@dataclass(frozen=True)
class FrogConfig:
    """Parameters of the default method (matcher, then fill).

    Attributes
    ----------
    matcher : SgbmConfig
        The matcher run on the padded pair.
    pad_left : bool
        Pad both images on the left by the disparity range so the left border is matched.
    border_window : float
        Pixels left of a row's first match (out of the right camera's view) are extrapolated
        along the line fitted to the matches in the next ``border_window`` of the image width
        (surfaces are mostly planar there: a slanted wall or floor keeps its slope), when
        that line fits (see :func:`extrapolate_left_border`); 0: plain fill.
    fill : bool
        Fill rejected pixels (background side along the row).
    fill_median : float
        Side of a median that smooths the filled pixels only, as a share of the image width
        (so it means the same at any resolution); it breaks up the streaks a row-wise fill
        leaves in large holes (0: none).
    median : int
        Median filter side after filling (0, 3 or 5).
    downscale : int
        Match at 1/downscale of the resolution (1: full), then upsample.
    gray : bool
        Match grey levels (colour triples the matching cost for no gain in our checks).
    """

    matcher: SgbmConfig = field(default_factory=lambda: SgbmConfig(block_size=3))
    pad_left: bool = True
    border_window: float = 0.025
    fill: bool = True
    fill_median: float = 0.02
    median: int = 5
    downscale: int = 1
    gray: bool = True


@dataclass(frozen=True)
class DisparityConfig:
    """Configuration of :func:`compute_disparity`.

    Attributes
    ----------
    method : str
        A key of :data:`METHODS`.
    max_disparity : int
        Disparity range searched, ``[0, max_disparity)`` px; rounded up to a multiple of 16.
    sgbm : SgbmConfig
        Parameters of the ``sgbm`` method.
    frog : FrogConfig
        Parameters of the ``frog`` method.
    """

    method: str = "frog"
    max_disparity: int = 128
    sgbm: SgbmConfig = field(default_factory=SgbmConfig)
    frog: FrogConfig = field(default_factory=FrogConfig)


_MODES = {"sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY, "sgbm": cv2.STEREO_SGBM_MODE_SGBM,
          "hh": cv2.STEREO_SGBM_MODE_HH, "hh4": cv2.STEREO_SGBM_MODE_HH4}


def round_disparity_range(max_disparity: float) -> int:
    """``max_disparity`` rounded up to a positive multiple of 16 (what SGBM accepts)."""
    return max(16, math.ceil(float(max_disparity) / 16.0) * 16)


def _as_matchable(image: np.ndarray) -> np.ndarray:
    if image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return image


def sgbm_raw(left: np.ndarray, right: np.ndarray, max_disparity: int,
             config: SgbmConfig) -> np.ndarray:
    """OpenCV SGBM disparity of the left image.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) uint8
        Rectified images.
    max_disparity : int
        Multiple of 16.
    config : SgbmConfig

    Returns
    -------
    (H, W) float32
        Disparity (px), ``inf`` where SGBM rejected the pixel.
    """
    if config.mode not in _MODES:
        raise ConfigError(f"sgbm mode {config.mode!r} is unknown: use one of "
                          f"{', '.join(_MODES)}")
    if config.block_size < 1 or config.block_size % 2 == 0:
        raise ConfigError(f"block_size {config.block_size} must be odd and positive")
    channels = 1 if left.ndim == 2 else left.shape[2]
    area = channels * config.block_size ** 2
    matcher = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=int(max_disparity), blockSize=config.block_size,
        P1=config.p1 * area, P2=config.p2 * area, disp12MaxDiff=config.disp12_max_diff,
        preFilterCap=config.pre_filter_cap, uniquenessRatio=config.uniqueness,
        speckleWindowSize=config.speckle_window, speckleRange=config.speckle_range,
        mode=_MODES[config.mode])
    if left.shape[1] <= max_disparity:
        # No pixel can be matched over the whole range (and OpenCV would fail).
        return np.full(left.shape[:2], np.inf, np.float32)
    try:
        raw = matcher.compute(left, right)
    except cv2.error:
        raise DataError(f"OpenCV SGBM failed on a {left.shape[1]}x{left.shape[0]} pair with "
                        f"{max_disparity} disparities: use a smaller --max-disparity") from None
    disparity = raw.astype(np.float32) * np.float32(1.0 / 16.0)
    disparity[raw < 0] = np.inf
    return disparity


def fill_background(disparity: np.ndarray) -> np.ndarray:
    """Fill invalid pixels with the smaller of the nearest valid disparities along the row.

    Parameters
    ----------
    disparity : (H, W) float32
        ``inf`` (or NaN) where invalid.

    Returns
    -------
    (H, W) float32
        Invalid pixels replaced by ``min(nearest valid to the left, nearest valid to the
        right)``; a pixel with a valid neighbour on one side only takes that one; rows with
        no valid pixel stay ``inf``.
    """
    disparity = np.asarray(disparity, dtype=np.float32)
    h, w = disparity.shape
    valid = np.isfinite(disparity)
    cols = np.arange(w, dtype=np.int32)
    left_idx = np.maximum.accumulate(np.where(valid, cols, -1), axis=1)
    right_idx = np.minimum.accumulate(np.where(valid, cols, w)[:, ::-1], axis=1)[:, ::-1]
    padded = np.concatenate([np.full((h, 1), np.inf, np.float32),
                             np.where(valid, disparity, np.inf).astype(np.float32),
                             np.full((h, 1), np.inf, np.float32)], axis=1)
    from_left = np.take_along_axis(padded, left_idx + 1, axis=1)
    from_right = np.take_along_axis(padded, right_idx + 1, axis=1)
    return np.where(valid, disparity, np.minimum(from_left, from_right)).astype(np.float32)


def extrapolate_left_border(disparity: np.ndarray, window: int, max_rms: float = 0.5,
                            max_slope: float = 0.5) -> np.ndarray:
    """Extrapolate each row's first matches leftwards along their fitted line.

    Parameters
    ----------
    disparity : (H, W) float32
        ``inf`` where invalid.
    window : int
        Columns (px) from a row's first valid pixel whose valid values are fitted with a line.
    max_rms : float
        Largest residual RMS (px) of a usable line (else the row is left alone).
    max_slope : float
        Largest usable slope (px of disparity per px).

    Returns
    -------
    (H, W) float32
        The pixels left of each row's first valid one set to the line (at least 0) where the
        fit is good and holds at least ``window / 2`` pixels; all else unchanged.
    """
    disparity = np.asarray(disparity, dtype=np.float32)
    h, w = disparity.shape
    valid = np.isfinite(disparity)
    has = valid.any(axis=1)
    first = np.where(has, valid.argmax(axis=1), w)
    cols = first[:, None] + np.arange(window)[None, :]
    inside = cols < w
    cols = np.minimum(cols, w - 1)
    values = disparity[np.arange(h)[:, None], cols]
    ok = inside & np.isfinite(values)
    n = ok.sum(axis=1).astype(np.float64)
    xs = np.where(ok, cols, 0).astype(np.float64)
    ys = np.where(ok, values, 0).astype(np.float64)
    sx, sy = xs.sum(axis=1), ys.sum(axis=1)
    sxx, sxy = (xs * xs).sum(axis=1), (xs * ys).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (n * sxy - sx * sy) / (n * sxx - sx * sx)
        offset = (sy - slope * sx) / n
        resid = np.where(ok, ys - (offset[:, None] + slope[:, None] * xs), 0.0)
        rms = np.sqrt((resid ** 2).sum(axis=1) / n)
    good = (has & (n >= window / 2) & np.isfinite(slope) & (np.abs(slope) <= max_slope)
            & (rms <= max_rms))
    x = np.arange(w)[None, :]
    region = (x < first[:, None]) & good[:, None]
    line = np.maximum(offset[:, None] + slope[:, None] * x, 0.0)
    out = disparity.copy()
    out[region] = line[region]
    return out


def fill_background_reference(disparity: np.ndarray) -> np.ndarray:
    """Plain-loop reference of :func:`fill_background` (for tests; slow)."""
    disparity = np.asarray(disparity, dtype=np.float32)
    out = disparity.copy()
    h, w = disparity.shape
    for y in range(h):
        row = disparity[y]
        for x in range(w):
            if np.isfinite(row[x]):
                continue
            left = next((row[i] for i in range(x - 1, -1, -1) if np.isfinite(row[i])), np.inf)
            right = next((row[i] for i in range(x + 1, w) if np.isfinite(row[i])), np.inf)
            out[y, x] = min(left, right)
    return out


def smooth_filled(disparity: np.ndarray, filled: np.ndarray, size: int,
                  max_disparity: int) -> np.ndarray:
    """Replace the ``filled`` pixels by the median of a ``size`` square of the map.

    Parameters
    ----------
    disparity : (H, W) float32
        A filled map (``inf`` only where nothing could be filled).
    filled : (H, W) bool
        Pixels that were filled (the others keep their matched values).
    size : int
        Odd window side (px).
    max_disparity : int
        Disparity range; the median runs on 8-bit levels of ``max_disparity / 255`` px
        (OpenCV's large medians are 8-bit only), precise enough for filled pixels.

    Returns
    -------
    (H, W) float32
    """
    step = max(float(max_disparity), 1.0) / 255.0
    finite = np.isfinite(disparity)
    levels = np.clip(np.rint(np.where(finite, disparity, 0) / step), 0, 255).astype(np.uint8)
    smooth = cv2.medianBlur(levels, int(size)).astype(np.float32) * np.float32(step)
    return np.where(filled & finite, smooth, disparity).astype(np.float32)


def median_finite(disparity: np.ndarray, size: int) -> np.ndarray:
    """Median filter of side ``size`` (3 or 5; 0 or 1: none) that keeps ``inf`` pixels."""
    if size <= 1:
        return disparity
    if size not in (3, 5):
        raise ConfigError(f"median size {size} must be 0, 3 or 5")
    valid = np.isfinite(disparity)
    out = cv2.medianBlur(np.where(valid, disparity, 0).astype(np.float32), size)
    out[~valid] = np.inf
    return out


def _sgbm(left: np.ndarray, right: np.ndarray, config: DisparityConfig) -> np.ndarray:
    return sgbm_raw(left, right, round_disparity_range(config.max_disparity), config.sgbm)


def _frog(left: np.ndarray, right: np.ndarray, config: DisparityConfig) -> np.ndarray:
    cfg = config.frog
    if cfg.downscale < 1:
        raise ConfigError(f"frog.downscale {cfg.downscale} must be 1 or more")
    if cfg.gray and left.ndim == 3:
        left = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
        right = cv2.cvtColor(right, cv2.COLOR_BGR2GRAY)
    h, w = left.shape[:2]
    scale = int(cfg.downscale)
    if scale > 1:
        size = (max(1, w // scale), max(1, h // scale))
        left = cv2.resize(left, size, interpolation=cv2.INTER_AREA)
        right = cv2.resize(right, size, interpolation=cv2.INTER_AREA)
    n = round_disparity_range(config.max_disparity / scale)
    if cfg.pad_left:
        left_p = cv2.copyMakeBorder(left, 0, 0, n, 0, cv2.BORDER_REPLICATE)
        right_p = cv2.copyMakeBorder(right, 0, 0, n, 0, cv2.BORDER_REPLICATE)
        disparity = sgbm_raw(left_p, right_p, n, cfg.matcher)[:, n:]
        # A match beyond the left edge of the right image is impossible.
        disparity[disparity > np.arange(disparity.shape[1], dtype=np.float32)[None, :]] = \
            np.inf
    else:
        disparity = sgbm_raw(left, right, n, cfg.matcher)
    if cfg.fill:
        rejected = ~np.isfinite(disparity)
        window = round(cfg.border_window * disparity.shape[1])
        if window >= 4:
            disparity = extrapolate_left_border(disparity, window)
        disparity = fill_background(disparity)
        size = round(cfg.fill_median * disparity.shape[1])
        if size >= 3:
            disparity = smooth_filled(disparity, rejected, size | 1, n)
    disparity = median_finite(disparity, cfg.median)
    if scale > 1:
        valid = cv2.resize(np.isfinite(disparity).astype(np.uint8), (w, h),
                           interpolation=cv2.INTER_NEAREST).astype(bool)
        disparity = cv2.resize(np.where(np.isfinite(disparity), disparity, 0), (w, h),
                               interpolation=cv2.INTER_LINEAR) * np.float32(scale)
        disparity[~valid] = np.inf
    return disparity.astype(np.float32)


def _frog_fast(left: np.ndarray, right: np.ndarray, config: DisparityConfig) -> np.ndarray:
    scale = max(2, config.frog.downscale)
    return _frog(left, right, replace(config, frog=replace(config.frog, downscale=scale)))


Method = Callable[[np.ndarray, np.ndarray, DisparityConfig], np.ndarray]

METHODS: dict[str, Method] = {"frog": _frog, "frog-fast": _frog_fast, "sgbm": _sgbm}
DEFAULT_METHOD = "frog"


def compute_disparity(left: np.ndarray, right: np.ndarray,
                      config: DisparityConfig | None = None) -> np.ndarray:
    """Dense disparity of the left image of a rectified pair.

    Parameters
    ----------
    left, right : (H, W) or (H, W, 3) array
        Rectified images of the same size (uint8, or any numeric type, then normalised).
    config : DisparityConfig, optional
        Method and range (defaults: :class:`DisparityConfig`).

    Returns
    -------
    (H, W) float32
        Disparity in px (``x_right = x_left - d``), ``inf`` where invalid.

    Raises
    ------
    DataError
        The images differ in size or channels.
    ConfigError
        Unknown method or bad parameters.
    """
    config = config or DisparityConfig()
    if config.method not in METHODS:
        raise ConfigError(f"disparity method {config.method!r} is unknown: use one of "
                          f"{', '.join(METHODS)}")
    if left.shape != right.shape:
        raise DataError(f"left image is {left.shape[1]}x{left.shape[0]} but right is "
                        f"{right.shape[1]}x{right.shape[0]}: give a rectified pair of one rig")
    if config.max_disparity < 1:
        raise ConfigError(f"max_disparity {config.max_disparity} must be positive")
    return METHODS[config.method](_as_matchable(left), _as_matchable(right), config)


def with_method(config: DisparityConfig, method: str | None = None,
                max_disparity: int | None = None) -> DisparityConfig:
    """``config`` with the method and/or range replaced (``None`` keeps them)."""
    changes: dict[str, object] = {}
    if method is not None:
        changes["method"] = method
    if max_disparity is not None:
        changes["max_disparity"] = int(max_disparity)
    return replace(config, **changes)

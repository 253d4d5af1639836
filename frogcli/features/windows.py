"""Windows cut from person-free images: random multi-scale samples and dense pyramid scans."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from frogcli.features.hog import HogFeatures, WindowConvention


@dataclass(frozen=True)
class PyramidLevel:
    """One level of a dense scan.

    Attributes
    ----------
    image : (h, w, 3) uint8
        The source image resized by ``scale``.
    scale : float
        Level size / source size.
    origins : (M, 2) int
        Top-left corner ``(x, y)`` of each window in ``image`` (px), in OpenCV's
        ``HOGDescriptor.compute`` order.
    """

    image: np.ndarray
    scale: float
    origins: np.ndarray


def sample_windows(images: list[np.ndarray], count: int, convention: WindowConvention,
                   rng: np.random.Generator, min_height: int = 48) -> np.ndarray:
    """Random 1:2 windows at random scales and positions, resized to the model size.

    The window height is drawn log-uniformly between ``min_height`` px and the image height;
    the images are drawn uniformly.

    Returns
    -------
    windows : (count, convention.height, convention.width, 3) uint8
    """
    out = np.empty((count, convention.height, convention.width, 3), np.uint8)
    which = rng.integers(0, len(images), count)
    for i, k in enumerate(which):
        image = images[k]
        h, w = image.shape[:2]
        top = min(h, 2 * w)
        wh = int(np.exp(rng.uniform(np.log(min(min_height, top)), np.log(top))))
        ww = max(wh // 2, 1)
        x = int(rng.integers(0, w - ww + 1))
        y = int(rng.integers(0, h - wh + 1))
        crop = image[y:y + wh, x:x + ww]
        interp = cv2.INTER_AREA if wh > convention.height else cv2.INTER_LINEAR
        out[i] = cv2.resize(crop, (convention.width, convention.height), interpolation=interp)
    return out


def pyramid(image: np.ndarray, convention: WindowConvention, stride: int = 8,
            scale_step: float = 1.2, min_scale: float = 0.05) -> Iterator[PyramidLevel]:
    """Levels of a dense scan, the image shrunk by ``scale_step`` until a window no longer fits.

    Levels start at scale 1 (smallest people = model size) and stop below ``min_scale``.
    """
    h, w = image.shape[:2]
    scale = 1.0
    while scale >= min_scale:
        lw, lh = round(w * scale), round(h * scale)
        if lw < convention.width or lh < convention.height:
            break
        level = image if scale == 1.0 else cv2.resize(image, (lw, lh),
                                                       interpolation=cv2.INTER_AREA)
        nx = (lw - convention.width) // stride + 1
        ny = (lh - convention.height) // stride + 1
        ys, xs = np.mgrid[0:ny, 0:nx]
        origins = np.stack([xs.ravel(), ys.ravel()], axis=1) * stride
        yield PyramidLevel(level, scale, origins)
        scale /= scale_step


def dense_hog(level: PyramidLevel, features: HogFeatures, stride: int = 8) -> np.ndarray:
    """HOG of every window of ``level`` in one OpenCV call.

    Returns
    -------
    features : (M, D) float32, rows in the order of ``level.origins``
    """
    desc = features.descriptor.compute(level.image, winStride=(stride, stride),
                                       padding=(0, 0))
    return desc.reshape(len(level.origins), -1)


def mine_hard_negatives(images: list[np.ndarray], features: HogFeatures,
                        score: Callable[[np.ndarray], np.ndarray], threshold: float,
                        max_per_image: int, stride: int = 8,
                        scale_step: float = 1.2,
                        progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """Windows of person-free images that ``score`` rates at or above ``threshold``.

    Parameters
    ----------
    images : list of (H, W, 3) uint8
        Person-free images.
    features : HogFeatures
    score : callable
        ``score(features (M, D)) -> (M,)``, higher = more person-like.
    threshold : float
        Windows scoring at least this are false positives.
    max_per_image : int
        At most this many per image, the highest-scoring.
    stride, scale_step : int, float
        Dense scan grid step (px at each level) and pyramid factor.
    progress : callable, optional
        ``progress(done, total)`` per image.

    Returns
    -------
    windows : (K, H, W, 3) uint8
        The false-positive windows, model size.
    """
    found: list[np.ndarray] = []
    for i, image in enumerate(images):
        crops, scores = [], []
        for level in pyramid(image, features.window, stride, scale_step):
            s = score(dense_hog(level, features, stride))
            hit = np.flatnonzero(s >= threshold)
            for j in hit:
                x, y = level.origins[j]
                crops.append(level.image[y:y + features.window.height,
                                         x:x + features.window.width])
                scores.append(s[j])
        if crops:
            order = np.argsort(-np.asarray(scores), kind="stable")[:max_per_image]
            found.extend(np.ascontiguousarray(crops[j]) for j in order)
        if progress is not None:
            progress(i + 1, len(images))
    shape = (0, features.window.height, features.window.width, 3)
    return np.stack(found) if found else np.empty(shape, np.uint8)

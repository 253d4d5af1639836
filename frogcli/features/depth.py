"""Depth features of the head-pose forest: integral images and rectangle-pair tests.

A binary test of a node compares two rectangles inside an image patch: the mean depth over
the valid pixels of rectangle 1 minus that of rectangle 2, in µm (depth in mm × 1000, the
unit of Fanelli's trees), against the node's threshold. Means come from two integral images,
of the depth and of the valid-pixel mask, so a rectangle costs 8 look-ups whatever its size.

Rectangles are ``(x, y, w, h)`` in px relative to the patch's top-left corner and cover
columns ``x .. x+w-1`` and rows ``y .. y+h-1``. A rectangle without valid pixels has mean 0
(Fanelli's code divides by ``max(1, count)``).

Training draws its tests from a pool of random rectangles (:func:`random_rects`): each
training patch keeps the mean depth of every pool rectangle (:func:`rect_means`), a few KB,
instead of its integral images (52 KB at 80 × 80 px), and a test is a pair of pool
rectangles, two look-ups per patch instead of sixteen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Depth unit of the tests: µm per mm of depth.
DEPTH_SCALE = 1000.0


@dataclass(frozen=True)
class Integrals:
    """Integral images of depth and of the valid mask, for one image or a stack of patches.

    Attributes
    ----------
    depth : (S, H+1, W+1) float64 or int32
        Cumulative sums of the depth (mm) with a zero first row and column.
    count : (S, H+1, W+1) float64 or int16/int32
        Cumulative sums of the valid mask (depth > 0).
    """

    depth: np.ndarray
    count: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the images the integrals were made from."""
        return self.depth.shape[1] - 1, self.depth.shape[2] - 1


def integral_images(depth: np.ndarray, dtype: type = np.float64) -> Integrals:
    """Integral images of ``depth`` and of its valid mask.

    Parameters
    ----------
    depth : (H, W) or (S, H, W) array
        Depth in mm, 0 = none.
    dtype : numpy dtype
        Of the sums: float64 (images) or float32 (stacks of training patches: exact while a
        patch sums to less than 2**24 mm, e.g. 80 x 80 px up to 2.6 m).

    Returns
    -------
    Integrals with arrays (S, H+1, W+1).
    """
    depth = np.asarray(depth)
    if depth.ndim == 2:
        depth = depth[None]
    s, h, w = depth.shape
    out_d = np.zeros((s, h + 1, w + 1), dtype=dtype)
    out_c = np.zeros((s, h + 1, w + 1), dtype=dtype)
    np.cumsum(np.cumsum(depth, axis=1, dtype=dtype), axis=2, out=out_d[:, 1:, 1:])
    np.cumsum(np.cumsum(depth > 0, axis=1, dtype=out_c.dtype), axis=2, out=out_c[:, 1:, 1:])
    return Integrals(out_d, out_c)


def rect_sums(table: np.ndarray, source: np.ndarray, y0: np.ndarray, x0: np.ndarray,
              rect: np.ndarray) -> np.ndarray:
    """Sums of ``table``'s image over rectangles, by the 4 corners of its integral.

    Parameters
    ----------
    table : (S, H+1, W+1) array
        An integral image stack.
    source, y0, x0 : int arrays, broadcastable together
        Image index in the stack and the patch's top-left corner (px).
    rect : (..., 4) int array
        ``(x, y, w, h)`` relative to the corner, broadcastable with ``y0``.

    Returns
    -------
    float64 array of the broadcast shape.
    """
    h1, w1 = table.shape[1], table.shape[2]
    flat = table.reshape(-1)
    xa = x0 + rect[..., 0]
    ya = y0 + rect[..., 1]
    xb = xa + rect[..., 2]
    yb = ya + rect[..., 3]
    base = source * (h1 * w1)
    top = base + ya * w1
    bottom = base + yb * w1
    total = (flat[bottom + xb].astype(np.float64) - flat[top + xb]
             - flat[bottom + xa] + flat[top + xa])
    return total


def rect_pair_values(integrals: Integrals, source: np.ndarray, y0: np.ndarray, x0: np.ndarray,
                rects: np.ndarray) -> np.ndarray:
    """The rectangle-pair test values: mean depth of rectangle 1 − rectangle 2 (µm).

    Parameters
    ----------
    integrals : Integrals
    source, y0, x0 : int arrays, broadcastable
        Image in the stack and the patch's top-left corner (px).
    rects : (..., 8) int array
        ``(x1, y1, w1, h1, x2, y2, w2, h2)``, broadcastable with ``y0``.

    Returns
    -------
    float64 array of the broadcast shape, in µm.
    """
    r1, r2 = rects[..., :4], rects[..., 4:]
    s1 = rect_sums(integrals.depth, source, y0, x0, r1)
    n1 = rect_sums(integrals.count, source, y0, x0, r1)
    s2 = rect_sums(integrals.depth, source, y0, x0, r2)
    n2 = rect_sums(integrals.count, source, y0, x0, r2)
    return DEPTH_SCALE * (s1 / np.maximum(n1, 1.0) - s2 / np.maximum(n2, 1.0))


def corner_offsets(rects: np.ndarray, row_stride: int) -> np.ndarray:
    """Flat offsets of the 8 integral-image corners of rectangle pairs from a patch corner.

    Parameters
    ----------
    rects : (N, 8) int
        ``(x1, y1, w1, h1, x2, y2, w2, h2)``.
    row_stride : int
        Row length of the integral image (image width + 1).

    Returns
    -------
    (N, 8) int64: per rectangle ``top-left, top-right, bottom-left, bottom-right``.
    """
    r = np.asarray(rects, np.int64).reshape(-1, 2, 4)
    x, y, w, h = r[..., 0], r[..., 1], r[..., 2], r[..., 3]
    tl = y * row_stride + x
    corners = np.stack([tl, tl + w, tl + h * row_stride, tl + h * row_stride + w], axis=2)
    return corners.reshape(-1, 8)


def random_rects(rng: np.random.Generator, count: int, patch: int, max_rect: int
                 ) -> np.ndarray:
    """Random rectangles inside a ``patch × patch`` square.

    Parameters
    ----------
    rng : numpy.random.Generator
    count : int
    patch, max_rect : int
        Square side and largest rectangle side (px); sides are uniform in ``1..max_rect``,
        positions uniform where the rectangle fits.

    Returns
    -------
    (count, 4) int64 ``(x, y, w, h)`` (px, relative to the square's top-left corner).
    """
    size = rng.integers(1, max_rect + 1, size=(count, 2))
    pos = (rng.random((count, 2)) * (patch - size + 1)).astype(np.int64)
    return np.concatenate([pos, size], axis=1)


def rect_means(integrals: Integrals, y0: np.ndarray, x0: np.ndarray, rects: np.ndarray
               ) -> np.ndarray:
    """Mean depth over the valid pixels of every rectangle at every patch corner of image 0.

    Parameters
    ----------
    integrals : Integrals
        Of one depth image (mm).
    y0, x0 : (n,) int
        Patch top-left corners (px).
    rects : (R, 4) int
        ``(x, y, w, h)`` relative to the corner.

    Returns
    -------
    (n, R) float64 mean depth (mm); 0 where a rectangle has no valid pixel.
    """
    w1 = integrals.depth.shape[2]
    r = np.asarray(rects, np.int64)
    tl = r[:, 1] * w1 + r[:, 0]
    bl = tl + r[:, 3] * w1
    corners = np.stack([tl, tl + r[:, 2], bl, bl + r[:, 2]], axis=1)        # (R, 4)
    idx = (np.asarray(y0, np.int64) * w1 + np.asarray(x0, np.int64))[:, None, None] + corners
    s = integrals.depth[0].reshape(-1)[idx]
    n = integrals.count[0].reshape(-1)[idx]
    total = s[..., 3] - s[..., 1] - s[..., 2] + s[..., 0]
    valid = n[..., 3] - n[..., 1] - n[..., 2] + n[..., 0]
    return total / np.maximum(valid, 1.0)

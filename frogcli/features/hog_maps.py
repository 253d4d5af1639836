"""Dense HOG feature maps (one descriptor per pixel), computed with OpenCV box filters.

A HOG cell here is a ``cell x cell`` box sum of gradient magnitude split into unsigned
orientation bins (linear interpolation between the two nearest bins); every pixel gets the
cell centred on it, so a patch descriptor is the stack of cells sampled every ``cell`` pixels.
Each cell is divided by the gradient energy of the ``2 cell`` neighbourhood around it (the
block normalisation of Dalal & Triggs, made dense), then clipped. No Python loop touches
pixels: the work is ``n_bins`` box filters over the image.
"""

from __future__ import annotations

import cv2
import numpy as np


def orientation_channels(gray: np.ndarray, n_bins: int = 9) -> np.ndarray:
    """Gradient magnitude split into unsigned orientation bins.

    Parameters
    ----------
    gray : (H, W) float32 or uint8
        Intensity image (uint8 is scaled to [0, 1]).
    n_bins : int
        Orientation bins over [0, pi).

    Returns
    -------
    (H, W, n_bins) float32
        Magnitude (intensity units per pixel) in each bin, linearly shared between the two
        nearest bin centres.
    """
    img = np.asarray(gray)
    img = img.astype(np.float32) / 255.0 if img.dtype == np.uint8 else img.astype(np.float32)
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=1)
    mag, ang = cv2.cartToPolar(gx, gy)  # ang in [0, 2 pi]
    # ang mod pi by an exact subtraction (np.mod is slow, and so is a masked subtract); the
    # same bins as fmod, also at ang = 2 pi, where this gives pi: bin n_bins with weight 0
    # beyond, wrapped to 0 below
    half_turn = np.float32(np.pi)
    np.subtract(ang, half_turn * (ang >= half_turn), out=ang)
    pos = ang * np.float32(n_bins / np.pi)  # in [0, n_bins]; n_bins wraps to bin 0 below
    low = pos.astype(np.int32)  # the floor: pos >= 0
    frac = pos - low
    low[low == n_bins] = 0  # ang == pi (integer % is slow)
    high = low + 1
    high[high == n_bins] = 0
    n_px = img.size
    flat = np.zeros(n_px * n_bins, np.float32)
    first = np.arange(0, n_px * n_bins, n_bins).reshape(img.shape)  # each pixel's bin 0
    flat[first + low] = mag * (1.0 - frac)  # flat indices: faster than (row, bin) pairs
    flat[first + high] = mag * frac  # high != low: no collision
    return flat.reshape(*img.shape, n_bins)


def hog_map(gray: np.ndarray, cell: int = 4, n_bins: int = 9, clip: float = 0.4,
              eps: float = 0.05) -> np.ndarray:
    """Dense HOG map: the normalised orientation histogram of the cell centred on each pixel.

    Parameters
    ----------
    gray : (H, W) uint8 or float32
        Intensity image.
    cell : int
        Cell side in pixels.
    n_bins : int
        Unsigned orientation bins.
    clip : float
        Upper bound of a normalised bin (as in HOG's L2-Hys).
    eps : float
        Added to the block energy so that flat regions stay near zero.

    Returns
    -------
    (H, W, n_bins) float32
        Values in [0, clip].
    """
    channels = orientation_channels(gray, n_bins)
    cells = cv2.boxFilter(channels, -1, (cell, cell), normalize=False,
                          borderType=cv2.BORDER_REFLECT)
    energy = cv2.boxFilter(np.einsum("ijk,ijk->ij", cells, cells), -1, (2 * cell + 1, 2 * cell + 1),
                           normalize=True, borderType=cv2.BORDER_REFLECT)
    norm = np.sqrt(np.maximum(energy, 0.0) * n_bins) + np.float32(eps)
    out = np.divide(cells, norm[..., None], out=cells)  # in place: the box sums are not reused
    return np.minimum(out, np.float32(clip), out=out)

"""Features of the body-orientation term: what tells a face from the back of a head.

The person experts see the whole window in the Daimler HOG layout, where the head is a few
cells wide. Telling front from back — the main orientation error of HOG on 48×96 windows —
needs the head: its HOG (unsigned and signed gradients) and its colour (skin where a face
is, hair where the back of the head is). The regions are fixed in the window convention
(person 3/4 of the window height, centred), given at the 48×96 reference size and scaled
with the window; the model reads them from the window at twice its size (``detail``), so the
head keeps the input's resolution.

An explicit additive-χ² feature map (Vedaldi & Zisserman, PAMI 2012) lets a linear model on
these histograms act like an additive-kernel one: measured on the VIPeR orientation crops,
it is the larger part of the gain of the orientation term over a linear one.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from frogcli.features.hog import HogFeatures, HogParams, WindowConvention, descriptor_of_size

#: Window width at which the regions below are given (px); they scale with the window.
REFERENCE_WIDTH = 48
#: Head and shoulders at the reference size: x0, y0, x1, y1 (px) — the person's head top
#: is at y = 12 in a 48×96 window.
HEAD_BOX = (8, 8, 40, 40)
#: Side of the resampled head region (px) and its HOG layout (block, stride, cell).
HEAD_SIZE = 64
HEAD_HOG = (16, 8, 8)
#: Head colour cells at the reference size: row ranges × column ranges (px).
COLOUR_ROWS = ((10, 16), (14, 20), (18, 24), (22, 30))
COLOUR_COLS = ((16, 22), (20, 28), (26, 32))
#: Skin in YCrCb (Chai & Ngan 1999): Cr in (133, 173), Cb in (77, 127).
SKIN_CR = (133, 173)
SKIN_CB = (77, 127)


def head_colour_features(windows: np.ndarray) -> np.ndarray:
    """Skin share and mean Lab colour of 12 small cells over the head.

    Parameters
    ----------
    windows : (N, H, W, 3) uint8
        BGR model windows.

    Returns
    -------
    features : (N, 48) float32
        Per cell: skin share in [0, 1], then L, a, b scaled to [0, 1].
    """
    n, _, width = windows.shape[:3]
    if n == 0:  # OpenCV's colour conversions refuse empty images
        return np.zeros((0, 4 * len(COLOUR_ROWS) * len(COLOUR_COLS)), np.float32)
    scale = width / REFERENCE_WIDTH
    top, bottom = round(COLOUR_ROWS[0][0] * scale), round(COLOUR_ROWS[-1][1] * scale)
    left, right = round(COLOUR_COLS[0][0] * scale), round(COLOUR_COLS[-1][1] * scale)
    # one colour conversion of the head regions of all windows stacked (a per-pixel map)
    region = np.ascontiguousarray(windows[:, top:bottom, left:right])
    h, w = region.shape[1:3]
    tall = region.reshape(n * h, w, 3)
    ycc = cv2.cvtColor(tall, cv2.COLOR_BGR2YCrCb).reshape(n, h, w, 3)
    lab = cv2.cvtColor(tall, cv2.COLOR_BGR2LAB).reshape(n, h, w, 3)
    cr, cb = ycc[..., 1], ycc[..., 2]
    skin = (cr > SKIN_CR[0]) & (cr < SKIN_CR[1]) & (cb > SKIN_CB[0]) & (cb < SKIN_CB[1])
    values = np.concatenate([skin[..., None], lab * (1.0 / 255.0)], axis=3, dtype=np.float32)
    # integral image: every cell mean from four corners
    integral = np.zeros((n, h + 1, w + 1, 4), np.float64)
    integral[:, 1:, 1:] = values.cumsum(axis=1).cumsum(axis=2)
    blocks = []
    for y0, y1 in COLOUR_ROWS:
        for x0, x1 in COLOUR_COLS:
            a, b = round(y0 * scale) - top, round(y1 * scale) - top
            c, d = round(x0 * scale) - left, round(x1 * scale) - left
            total = integral[:, b, d] - integral[:, a, d] - integral[:, b, c] + integral[:, a, c]
            blocks.append(np.maximum(total, 0.0) / ((b - a) * (d - c)))  # no -1e-17
    return np.hstack(blocks).astype(np.float32)


class HeadHog:
    """Unsigned and signed HOG of the head and shoulders, resampled to 64×64 grey."""

    def __init__(self, nbins: int = 9) -> None:
        params = HogParams(*HEAD_HOG, nbins=nbins)
        size = (HEAD_SIZE, HEAD_SIZE)
        self._unsigned = descriptor_of_size(size, params)
        self._signed = descriptor_of_size(size, params, signed=True)

    @property
    def n_features(self) -> int:
        """Descriptor length (unsigned + signed)."""
        return int(self._unsigned.getDescriptorSize() + self._signed.getDescriptorSize())

    def compute(self, windows: np.ndarray) -> np.ndarray:
        """``(N, n_features)`` float32 of ``(N, H, W, 3)`` uint8 BGR model windows."""
        n, _, width = windows.shape[:3]
        scale = width / REFERENCE_WIDTH
        x0, y0, x1, y1 = (round(v * scale) for v in HEAD_BOX)
        d_u = int(self._unsigned.getDescriptorSize())
        out = np.empty((n, self.n_features), np.float32)
        for i in range(n):
            grey = cv2.cvtColor(windows[i, y0:y1, x0:x1], cv2.COLOR_BGR2GRAY)
            head = cv2.resize(grey, (HEAD_SIZE, HEAD_SIZE), interpolation=cv2.INTER_LINEAR)
            out[i, :d_u] = self._unsigned.compute(head).ravel()
            out[i, d_u:] = self._signed.compute(head).ravel()
        return out


class OrientationFeatures:
    """The orientation term's input: signed HOG of the window, then (with ``head``) the head
    HOG and the weighted head colour. The window's unsigned HOG, which the experts compute
    anyway, is passed in and put first.

    Parameters
    ----------
    window : WindowConvention
    hog : HogParams
        Layout of the window HOG (signed: ``2 * nbins`` bins over 0..360°).
    head : bool
        Add the head blocks.
    colour_weight : float
        Scale of the head colour block (its 48 values against thousands of HOG bins).
    """

    def __init__(self, window: WindowConvention, hog: HogParams, head: bool,
                 colour_weight: float = 10.0) -> None:
        self.signed = HogFeatures(window, hog, signed=True)
        self.head = HeadHog(hog.nbins) if head else None
        self.colour_weight = float(colour_weight)

    def compute(self, windows: np.ndarray, hog: np.ndarray,
                detail: np.ndarray | None = None) -> np.ndarray:
        """Term features ``(N, D)`` float32.

        Parameters
        ----------
        windows : (N, H, W, 3) uint8
            Model windows.
        hog : (N, D0) float32
            Their unsigned window HOG.
        detail : (N, kH, kW, 3) uint8, optional
            The same windows at a larger size, read from the source images: the head blocks
            look at these (default: the model windows).
        """
        blocks = [hog, self.signed.compute(windows)]
        if self.head is not None:
            head = windows if detail is None else detail
            blocks += [self.head.compute(head),
                       self.colour_weight * head_colour_features(head)]
        return np.hstack(blocks)


def additive_chi2_map(x: np.ndarray, steps: int = 2, interval: float = 0.5) -> np.ndarray:
    """Explicit feature map of the additive χ² kernel (Vedaldi & Zisserman 2012).

    The same map as scikit-learn's ``AdditiveChi2Sampler(sample_steps=steps,
    sample_interval=interval)``, in float32 and without a fitted object. Callers map large
    batches in chunks of some hundred rows: the output is ``2 * steps - 1`` times the input.

    Parameters
    ----------
    x : (N, D) float, non-negative
    steps : int
        Frequencies sampled (output dims ``(2 * steps - 1) * D``).
    interval : float
        Sampling period ``L``.

    Returns
    -------
    mapped : (N, (2 * steps - 1) * D) float32
        ``sqrt(x L)``, then per frequency ``j`` the blocks ``sqrt(2 x L / cosh(π j L))``
        times ``cos(j L log x)`` and ``sin(j L log x)``; zeros stay zeros.
    """
    x = np.asarray(x, np.float32)
    if (x < 0).any():
        raise ValueError("the additive chi2 map needs non-negative features")
    n, d = x.shape
    out = np.empty((n, 2 * steps - 1, d), np.float32)
    np.sqrt(x * interval, out=out[:, 0])
    # log of the zeros is never used (their factor is 0); the floor keeps it finite
    log_x = np.log(np.maximum(x, 1e-30))
    for j in range(1, steps):
        # Python floats keep the arrays float32 (a NumPy float64 scalar would upcast)
        factor = np.sqrt(x * (2.0 * interval / math.cosh(math.pi * j * interval)))
        phase = log_x * (j * interval)
        cos, sin = out[:, 2 * j - 1], out[:, 2 * j]
        np.cos(phase, out=cos)
        np.sin(phase, out=sin)
        cos *= factor
        sin *= factor
    return out.reshape(n, (2 * steps - 1) * d)


def split_diagonals(n_classes: int) -> np.ndarray:
    """``(n_classes, 4)`` map from orientation-class probabilities to the four experts'
    mixture weights: with 8 classes (45° apart) a diagonal's probability goes half to each
    neighbouring expert (a person at 45° is as much front as right); with 4, the identity."""
    if n_classes == 4:
        return np.eye(4)
    if n_classes != 8:
        raise ValueError(f"orientation classes must be 4 or 8, got {n_classes}")
    split = np.zeros((8, 4))
    for k in range(8):
        split[k, k // 2] += 1.0 if k % 2 == 0 else 0.5
        if k % 2:
            split[k, (k // 2 + 1) % 4] += 0.5
    return split


def orientation_classes(angles_deg: np.ndarray, n_classes: int) -> np.ndarray:
    """Class of each angle among ``n_classes`` equal sectors centred on 0°: ``(N,)`` int."""
    step = 360.0 / n_classes
    return np.round(np.mod(np.asarray(angles_deg, float), 360.0) / step).astype(int) % n_classes


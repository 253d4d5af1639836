"""HOG of person windows, and the window convention that turns crops into model inputs.

The convention (stored in every experts artefact): a 1:2 window in which the person is about
``person_fraction`` (3/4) of the height and centred — the INRIA 64×128 convention — resized to
``width × height`` (48×96). Crops in other conventions are converted at the boundary:

- INRIA crops (96×160: the 64×128 window with a 16 px border): the central 64×128.
- Tight crops (the person fills the height, e.g. VIPeR 48×128): padded by replicating the
  border until the person is ``person_fraction`` of the height and the window is 1:2.
- Any 1:2 window of any size: resized.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError

#: Size of an INRIA crop with its 16 px border (width, height) and of the window inside.
INRIA_CROP = (96, 160)
INRIA_WINDOW = (64, 128)


@dataclass(frozen=True)
class WindowConvention:
    """How a person sits in a model window.

    Attributes
    ----------
    width, height : int
        Model window size in px (1:2).
    person_fraction : float
        Person height / window height (INRIA: 96 / 128 = 0.75).
    aspect_tolerance : float
        Relative deviation of width / height from 1/2 still accepted as a 1:2 window.
    """

    width: int = 48
    height: int = 96
    person_fraction: float = 0.75
    aspect_tolerance: float = 0.08

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height != 2 * self.width:
            raise ConfigError(f"window {self.width}x{self.height}: the window must be 1:2, "
                              "e.g. 48x96")
        if not 0.3 <= self.person_fraction <= 1.0:
            raise ConfigError(f"window.person_fraction {self.person_fraction}: expected "
                              "0.3..1.0 (INRIA: 0.75)")

    def to_dict(self) -> dict[str, float | int]:
        """The convention as a JSON-ready dict."""
        return asdict(self)

    def scaled(self, factor: int) -> WindowConvention:
        """The same convention at ``factor`` times the window size (e.g. 96×192 for 2)."""
        return replace(self, width=self.width * factor, height=self.height * factor)


@dataclass(frozen=True)
class HogParams:
    """OpenCV ``HOGDescriptor`` layout on the model window.

    Attributes
    ----------
    block, stride, cell : int
        Block size, block stride and cell size in px (square).
    nbins : int
        Orientation bins of unsigned gradients (0..180°).
    """

    block: int = 16
    stride: int = 8
    cell: int = 8
    nbins: int = 9

    def __post_init__(self) -> None:
        if self.block % self.cell or self.block % self.stride or self.stride <= 0:
            raise ConfigError(f"hog block {self.block}, stride {self.stride}, cell {self.cell}: "
                              "the block must be a multiple of the cell and of the stride")


def hog_descriptor(window: WindowConvention, params: HogParams,
                   signed: bool = False) -> cv2.HOGDescriptor:
    """The OpenCV descriptor of ``params`` on ``window`` (L2-Hys, gamma correction).

    With ``signed``, gradients keep their sign: ``2 * params.nbins`` bins over 0..360°
    (a light face on dark hair and a dark back of the head then differ).
    """
    return descriptor_of_size((window.width, window.height), params, signed)


def descriptor_of_size(size: tuple[int, int], params: HogParams,
                       signed: bool = False) -> cv2.HOGDescriptor:
    """:func:`hog_descriptor` on a ``(width, height)`` px window of any shape (e.g. the
    square head region of the orientation term)."""
    block, stride, cell = (params.block,) * 2, (params.stride,) * 2, (params.cell,) * 2
    if not signed:
        return cv2.HOGDescriptor(size, block, stride, cell, params.nbins)
    return cv2.HOGDescriptor(size, block, stride, cell, 2 * params.nbins, 1, -1.0,
                             cv2.HOGDescriptor_L2Hys, 0.2, True, 64, True)


class HogFeatures:
    """Batch HOG of model-size windows.

    Parameters
    ----------
    window : WindowConvention
    params : HogParams
    signed : bool
        Signed gradients (``2 * nbins`` bins over 0..360°), see :func:`hog_descriptor`.
    """

    def __init__(self, window: WindowConvention, params: HogParams, signed: bool = False) -> None:
        self.window = window
        self.params = params
        self.signed = signed
        self._hog = hog_descriptor(window, params, signed)

    @property
    def descriptor(self) -> cv2.HOGDescriptor:
        """The OpenCV descriptor (for dense scans with ``compute(image, winStride)``)."""
        return self._hog

    @property
    def n_features(self) -> int:
        """Descriptor length."""
        return int(self._hog.getDescriptorSize())

    def compute(self, windows: np.ndarray | Sequence[np.ndarray]) -> np.ndarray:
        """HOG of each window.

        Parameters
        ----------
        windows : (N, H, W, 3) uint8 or sequence of (H, W, 3) uint8
            BGR windows already at the model size (see :func:`to_model_windows`).

        Returns
        -------
        features : (N, D) float32
        """
        n = len(windows)
        out = np.empty((n, self.n_features), np.float32)
        compute = self._hog.compute
        for i in range(n):
            out[i] = compute(windows[i]).ravel()
        return out


def inria_crop_to_window(image: np.ndarray) -> np.ndarray:
    """The central 64×128 window of a 96×160 INRIA crop (any scale of it).

    Parameters
    ----------
    image : (H, W, 3) uint8
        A crop of 96:160 proportions.

    Returns
    -------
    window : (h, w, 3) uint8, 1:2
    """
    h, w = image.shape[:2]
    ww = round(w * INRIA_WINDOW[0] / INRIA_CROP[0])
    wh = round(h * INRIA_WINDOW[1] / INRIA_CROP[1])
    x0, y0 = (w - ww) // 2, (h - wh) // 2
    return image[y0:y0 + wh, x0:x0 + ww]


def tight_crop_to_window(image: np.ndarray, person_fraction: float = 0.75) -> np.ndarray:
    """Pad a tight person crop (person fills the height) to the 1:2 window convention.

    The border is replicated (reflection would mirror limbs into the background).

    Parameters
    ----------
    image : (H, W, 3) uint8
        Crop whose height is the person's height.
    person_fraction : float
        Person height / window height after padding.

    Returns
    -------
    window : (H', W', 3) uint8 with H' = round(H / person_fraction), W' = H' / 2
    """
    h, w = image.shape[:2]
    wh = max(round(h / person_fraction), h)
    ww = max(wh // 2, w)
    wh = 2 * ww
    top, left = (wh - h) // 2, (ww - w) // 2
    return cv2.copyMakeBorder(image, top, wh - h - top, left, ww - w - left,
                              cv2.BORDER_REPLICATE)


def window_aspect_ok(image: np.ndarray, convention: WindowConvention) -> bool:
    """Whether ``image`` is a 1:2 window (width / height within the tolerance of 1/2)."""
    h, w = image.shape[:2]
    return abs(w / h - 0.5) <= 0.5 * convention.aspect_tolerance


def is_inria_crop(image: np.ndarray) -> bool:
    """Whether ``image`` has the 96:160 proportions of an INRIA crop with border."""
    h, w = image.shape[:2]
    return abs(w / h - INRIA_CROP[0] / INRIA_CROP[1]) < 0.01 and h >= INRIA_CROP[1] // 2


def to_model_window(image: np.ndarray, convention: WindowConvention, strict: bool = False,
                    name: str = "window") -> np.ndarray:
    """One input image -> one model-size BGR window.

    A 1:2 window of any size is resized; an INRIA 96×160 crop is cut to its central window;
    with ``strict`` false, any other aspect is padded (replicated border) to 1:2 around its
    centre, which assumes a tight crop of the person.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8
    convention : WindowConvention
    strict : bool
        Reject anything that is neither 1:2 nor an INRIA crop.
    name : str
        Used in error messages (the file name).

    Returns
    -------
    window : (convention.height, convention.width, 3) uint8

    Raises
    ------
    DataError
        Empty image, or a wrong aspect with ``strict``.
    """
    image = np.asarray(image)
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or image.size == 0:
        raise DataError(f"{name}: expected a BGR uint8 image, got shape {image.shape} "
                        f"{image.dtype}")
    if is_inria_crop(image):
        image = inria_crop_to_window(image)
    elif not window_aspect_ok(image, convention):
        h, w = image.shape[:2]
        if strict:
            raise DataError(f"{name} is {w}x{h}, not a 1:2 window (e.g. "
                            f"{convention.width}x{convention.height}) nor a 96x160 INRIA crop: "
                            "crop it to 1:2 or drop --strict")
        image = tight_crop_to_window(image, convention.person_fraction) if w / h < 0.5 else \
            _pad_to_half(image)
    size = (convention.width, convention.height)
    if image.shape[1::-1] == size:
        return np.ascontiguousarray(image)
    interp = cv2.INTER_AREA if image.shape[0] > convention.height else cv2.INTER_LINEAR
    return cv2.resize(image, size, interpolation=interp)


def _pad_to_half(image: np.ndarray) -> np.ndarray:
    """Pad a too-wide image vertically (replicated border) until it is 1:2."""
    h, w = image.shape[:2]
    extra = 2 * w - h
    top = extra // 2
    return cv2.copyMakeBorder(image, top, extra - top, 0, 0, cv2.BORDER_REPLICATE)


def to_model_windows(images: Sequence[np.ndarray], convention: WindowConvention,
                     strict: bool = False, names: Sequence[str] | None = None) -> np.ndarray:
    """Several input images -> ``(N, height, width, 3)`` uint8 model windows.

    See :func:`to_model_window`.
    """
    out = np.empty((len(images), convention.height, convention.width, 3), np.uint8)
    for i, image in enumerate(images):
        label = names[i] if names is not None else f"window {i}"
        out[i] = to_model_window(image, convention, strict, label)
    return out

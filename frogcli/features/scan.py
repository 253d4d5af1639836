"""Scoring many windows of one scale with one HOG pass.

OpenCV's HOG descriptor of a window is the concatenation of its blocks' normalised
histograms (blocks ordered column-major: x outer, y inner), and a block's histogram does
not depend on the window it belongs to. So the HOG of a level image computed as one large
"window" holds every block once, and the descriptor of any window whose origin lies on the
block grid is a slice of it — the same numbers, bit for bit, as OpenCV's per-window
``compute`` (tested). A linear score of a window is then a sum over its blocks of
block · weight-block products: one matrix product of the block grid with the weights cut
into blocks, and a sum of shifted slices.
"""

from __future__ import annotations

import cv2
import numpy as np

from frogcli.features.hog import HogParams, WindowConvention


class BlockGrid:
    """HOG blocks of an image on the block-stride grid.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR (or (H, W) grey)
        At least one window in size.
    params : HogParams

    Attributes
    ----------
    blocks : (nbx, nby, D_block) float32
        ``blocks[i, j]`` is the block whose top-left corner is ``(i, j) * stride`` px.
    """

    def __init__(self, image: np.ndarray, params: HogParams) -> None:
        h, w = image.shape[:2]
        stride, block = params.stride, params.block
        nbx = (w - block) // stride + 1
        nby = (h - block) // stride + 1
        size = (block + stride * (nbx - 1), block + stride * (nby - 1))
        hog = cv2.HOGDescriptor(size, (block, block), (stride, stride),
                                (params.cell, params.cell), params.nbins)
        # One window at the origin of the whole image: pixels past the grid still give the
        # last blocks' gradients, as in a per-window compute.
        flat = hog.compute(np.ascontiguousarray(image), winStride=(stride, stride),
                           padding=(0, 0), locations=((0, 0),))
        self.blocks = flat.reshape(nbx, nby, -1)
        self.stride = stride

    @property
    def shape(self) -> tuple[int, int]:
        """``(nbx, nby)``."""
        return int(self.blocks.shape[0]), int(self.blocks.shape[1])

    def descriptors(self, bx: np.ndarray, by: np.ndarray, window_blocks: tuple[int, int]
                    ) -> np.ndarray:
        """``(N, D)`` float32 descriptors of the windows whose first block is ``(bx, by)``."""
        nx, ny = window_blocks
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        cells = self.blocks[np.asarray(bx)[:, None, None] + ii, np.asarray(by)[:, None, None]
                            + jj]
        return cells.reshape(len(bx), -1)


class LinearWindowScorer:
    """A linear function ``w · HOG(window) + b`` of model-size windows, evaluated on block
    grids.

    Parameters
    ----------
    weights : (D,) float
        On the window's HOG descriptor (OpenCV's layout for ``window`` and ``params``).
    bias : float
    window : WindowConvention
    params : HogParams
    """

    def __init__(self, weights: np.ndarray, bias: float, window: WindowConvention,
                 params: HogParams) -> None:
        self.params = params
        stride, block = params.stride, params.block
        self.window_blocks = ((window.width - block) // stride + 1,
                              (window.height - block) // stride + 1)
        nx, ny = self.window_blocks
        weights = np.asarray(weights, np.float32).ravel()
        if weights.size % (nx * ny):
            raise ValueError(f"weights of length {weights.size} do not fit {nx}x{ny} blocks")
        self.block_dims = weights.size // (nx * ny)
        # (D_block, nx * ny): column i * ny + j is the weight of block (i, j) of a window.
        self._w = weights.reshape(nx * ny, self.block_dims).T.copy()
        self.bias = float(bias)

    def _parts(self, grid: BlockGrid) -> np.ndarray:
        """``(nbx, nby, nx * ny)``: every block times every weight block of a window."""
        nbx, nby = grid.shape
        return (grid.blocks.reshape(-1, self.block_dims) @ self._w).reshape(nbx, nby, -1)

    def score_map(self, grid: BlockGrid) -> np.ndarray:
        """Scores of every window of the grid: ``(nbx - nx + 1, nby - ny + 1)`` float32,
        ``[i, j]`` the window whose first block is ``(i, j)`` (empty when none fits)."""
        nbx, nby = grid.shape
        nx, ny = self.window_blocks
        out_x, out_y = nbx - nx + 1, nby - ny + 1
        if out_x <= 0 or out_y <= 0:
            return np.zeros((max(out_x, 0), max(out_y, 0)), np.float32)
        parts = self._parts(grid)
        out = np.full((out_x, out_y), self.bias, np.float32)
        for i in range(nx):
            for j in range(ny):
                out += parts[i:i + out_x, j:j + out_y, i * ny + j]
        return out

    def score(self, grid: BlockGrid, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
        """``(N,)`` scores of the windows whose first block is ``(bx, by)``."""
        bx, by = np.asarray(bx, np.int64), np.asarray(by, np.int64)
        if bx.size == 0:
            return np.zeros(0, np.float32)
        nbx, nby = grid.shape
        # The block products are made once; a window's score gathers one per block.
        if 2 * bx.size >= nbx * nby:
            return self.score_map(grid)[bx, by]
        nx, ny = self.window_blocks
        parts = self._parts(grid)
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        k = (ii * ny + jj).ravel()
        picked = parts[bx[:, None] + ii.ravel(), by[:, None] + jj.ravel(), k]
        return picked.sum(axis=1, dtype=np.float32) + np.float32(self.bias)


class Octaves:
    """An image and its successive halvings (``cv2.pyrDown``: a 5×5 Gaussian, then every
    other pixel): a scale level is resampled from the octave just above it, so the last
    step shrinks by less than 2 and bilinear resampling does not alias.

    Parameters
    ----------
    image : (H, W, 3) uint8
    max_scale : float
        The largest scale that will be asked for (the octaves are all made here, so
        :meth:`level_image` may be called from several threads).
    """

    def __init__(self, image: np.ndarray, max_scale: float) -> None:
        self._levels = [image]
        while len(self._levels) <= self._octave(max_scale) and min(
                self._levels[-1].shape[:2]) >= 2:
            self._levels.append(cv2.pyrDown(self._levels[-1]))

    @staticmethod
    def _octave(scale: float) -> int:
        return max(int(np.floor(np.log2(max(scale, 1.0)) + 1e-9)), 0)

    def level_image(self, scale: float, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """:func:`level_image` of the original image, from the nearest larger octave."""
        octave = min(self._octave(scale), len(self._levels) - 1)
        return level_image(self._levels[octave], scale / 2 ** octave, x0, y0, x1, y1,
                           cv2.INTER_LINEAR)


def level_image(image: np.ndarray, scale: float, x0: int, y0: int, x1: int, y1: int,
                interpolation: int | None = None) -> np.ndarray:
    """The part ``[x0, x1) × [y0, y1)`` (level px) of ``image`` scaled by ``1 / scale``.

    The source rectangle is resampled to exactly ``(x1 - x0, y1 - y0)`` px (by default area
    averaging when shrinking, bilinear when enlarging); rows above the image (``y0 < 0``)
    replicate the top row, as may columns and rows past the other borders.
    """
    h, w = image.shape[:2]
    sx0, sx1 = x0 * scale, x1 * scale
    sy0, sy1 = y0 * scale, y1 * scale
    ix0, iy0 = max(int(np.floor(sx0)), 0), max(int(np.floor(sy0)), 0)
    ix1, iy1 = min(int(np.ceil(sx1)), w), min(int(np.ceil(sy1)), h)
    crop = image[iy0:iy1, ix0:ix1]
    # Size of the level rectangle covered by the clipped source crop.
    out_w, out_h = x1 - x0, y1 - y0
    cw = round((ix1 - ix0) / scale)
    ch = round((iy1 - iy0) / scale)
    cw, ch = max(1, min(cw, out_w)), max(1, min(ch, out_h))
    if interpolation is None:
        interpolation = cv2.INTER_AREA if scale > 1 else cv2.INTER_LINEAR
    small = cv2.resize(crop, (cw, ch), interpolation=interpolation)
    top = min(max(round((iy0 - sy0) / scale), 0), out_h - ch)
    left = min(max(round((ix0 - sx0) / scale), 0), out_w - cw)
    if (cw, ch) == (out_w, out_h):
        return small
    return cv2.copyMakeBorder(small, top, out_h - ch - top, left, out_w - cw - left,
                              cv2.BORDER_REPLICATE)

"""Chessboard corner detection for calibration.

``findChessboardCornersSB`` (sector-based, accurate) first, then the classic detector with
``cornerSubPix`` as a fallback. A pair is usable only when both images show the board; the
180° ambiguity of a board's corner order (a 9×6 grid maps onto itself when rotated) is
resolved per pair so that corner ``i`` is the same physical corner in both images.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.io.images import read_image
from frogcli.io.stereo import StereoPair

# No CALIB_CB_ACCURACY: it costs 4x the time and calibration refines every corner with a
# cornerSubPix window chosen by cross-validation anyway, which measured more accurate.
_SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE
_CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE


@dataclass(frozen=True)
class PairCorners:
    """Corners of one stereo pair.

    Attributes
    ----------
    name : str
        The pair's name (left image path relative to the folder).
    left, right : (N, 2) float64 or None
        Corner ``(x, y)`` pixels, ``None`` where the board was not found.
    detector : str
        ``"sb"``, ``"classic"`` or a mix such as ``"sb/classic"`` (left/right).
    flipped : bool
        Whether the right corner order was reversed to match the left.
    size : (int, int)
        ``(width, height)`` of the images.
    left_image, right_image : (H, W) uint8 or None
        The grey images, kept for sub-pixel refinement of the corners.
    """

    name: str
    left: np.ndarray | None
    right: np.ndarray | None
    detector: str
    flipped: bool
    size: tuple[int, int]
    left_image: np.ndarray | None = field(default=None, repr=False)
    right_image: np.ndarray | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.left is not None and self.right is not None


def detect_board(gray: np.ndarray, board: tuple[int, int], use_sb: bool = True,
                 fallback: bool = True) -> tuple[np.ndarray | None, str]:
    """Find the inner corners of a ``board = (cols, rows)`` chessboard.

    Returns
    -------
    corners : (cols*rows, 2) float64 or None
        Row-major corner pixels, ``None`` if not found.
    detector : str
        ``"sb"`` or ``"classic"`` (``""`` when not found).
    """
    if use_sb:
        found, corners = cv2.findChessboardCornersSB(gray, board, flags=_SB_FLAGS)
        if found:
            return corners.reshape(-1, 2).astype(np.float64), "sb"
        if not fallback:
            return None, ""
    found, corners = cv2.findChessboardCorners(gray, board, flags=_CLASSIC_FLAGS)
    if not found:
        return None, ""
    # The refinement window must stay inside one square: scale it with the corner spacing.
    pts = corners.reshape(-1, 2)
    spacing = float(np.median(np.linalg.norm(np.diff(pts.reshape(board[1], board[0], 2),
                                                      axis=1), axis=2)))
    half = int(np.clip(spacing * 0.4, 3, 11))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    refined = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64), "classic"


def square_size_px(corners: np.ndarray, board: tuple[int, int]) -> float:
    """Median distance (px) between neighbouring corners of one view, the smaller direction."""
    grid = corners.reshape(board[1], board[0], 2)
    along_rows = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    along_cols = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    return float(min(np.median(along_rows), np.median(along_cols)))


def refine_corners(gray: np.ndarray, corners: np.ndarray, board: tuple[int, int],
                   window_fraction: float) -> np.ndarray:
    """``cornerSubPix`` with a half-window of ``window_fraction`` times the square size.

    The best window depends on blur, noise and distortion (small for sharp, small boards;
    large for blurred wide-angle images), which is why calibration chooses it from data.

    Returns
    -------
    (N, 2) float64 refined corners.
    """
    half = int(max(2, round(window_fraction * square_size_px(corners, board))))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    refined = cv2.cornerSubPix(gray, corners.astype(np.float32).reshape(-1, 1, 2),
                               (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def match_corner_order(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, bool]:
    """Reverse ``right`` when its corner order is rotated by 180° relative to ``left``.

    Both cameras see the board from nearly the same side, so after removing the centroids the
    corner offsets of the two images nearly agree; in the reversed order they point the other
    way (a 180° rotation), so the order with the smaller summed squared difference wins.
    """
    def residual(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.sum(((a - a.mean(axis=0)) - (b - b.mean(axis=0))) ** 2))

    reversed_right = right[::-1].copy()
    if residual(left, reversed_right) < residual(left, right):
        return reversed_right, True
    return right, False


def detect_pair(pair: StereoPair, board: tuple[int, int], use_sb: bool = True,
                fallback: bool = True) -> PairCorners:
    """Detect the board in both images of ``pair`` and align the corner orders.

    Raises
    ------
    DataError
        An image cannot be read, or the left and right images differ in size.
    """
    left = read_image(pair.left, gray=True)
    right = read_image(pair.right, gray=True)
    if left.shape != right.shape:
        raise DataError(f"pair {pair.name}: left {pair.left.name} is {left.shape[1]}x"
                        f"{left.shape[0]} but right {pair.right.name} is {right.shape[1]}x"
                        f"{right.shape[0]}: both cameras must have the same image size")
    size = (left.shape[1], left.shape[0])
    pts_l, det_l = detect_board(left, board, use_sb, fallback)
    pts_r, det_r = (detect_board(right, board, use_sb, fallback) if pts_l is not None
                    else (None, ""))
    flipped = False
    if pts_l is not None and pts_r is not None:
        pts_r, flipped = match_corner_order(pts_l, pts_r)
    detector = det_l if det_l == det_r else f"{det_l or '-'}/{det_r or '-'}"
    ok = pts_l is not None and pts_r is not None
    return PairCorners(pair.name, pts_l, pts_r, detector, flipped, size,
                       left if ok else None, right if ok else None)


def detect_pairs(pairs: Sequence[StereoPair], board: tuple[int, int], use_sb: bool = True,
                 fallback: bool = True, workers: int = 2,
                 progress: Callable[[int, int], None] | None = None) -> list[PairCorners]:
    """Detect corners in all ``pairs`` on ``workers`` threads (OpenCV releases the GIL).

    Returns the results in the order of ``pairs``; raises :class:`DataError` when images of
    different pairs differ in size.
    """
    results: list[PairCorners] = []
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = [pool.submit(detect_pair, p, board, use_sb, fallback) for p in pairs]
        for i, future in enumerate(futures):
            results.append(future.result())
            if progress is not None:
                progress(i + 1, len(pairs))
    sizes = {r.size for r in results}
    if len(sizes) > 1:
        first = results[0]
        other = next(r for r in results if r.size != first.size)
        raise DataError(f"pairs differ in image size: {first.name} is {first.size[0]}x"
                        f"{first.size[1]} but {other.name} is {other.size[0]}x{other.size[1]}: "
                        "calibrate one camera resolution at a time")
    return results


def larger_board(gray: np.ndarray, board: tuple[int, int], extra: int = 3
                 ) -> tuple[int, int] | None:
    """A board with more inner corners than ``board`` visible in ``gray``, or ``None``.

    The sector-based detector also finds a smaller grid inside a larger board, which would
    silently pair different physical corners across views; a larger board found means
    ``--board`` is wrong.
    """
    cols, rows = board
    candidates = [(c, r) for c in range(cols, cols + extra + 1)
                  for r in range(rows, rows + extra + 1) if (c, r) != (cols, rows)]
    for cand in sorted(candidates, key=lambda b: -b[0] * b[1]):
        found, _ = cv2.findChessboardCorners(gray, cand, flags=_CLASSIC_FLAGS
                                             | cv2.CALIB_CB_FAST_CHECK)
        if found:
            return cand
    return None


def suggest_board(gray: np.ndarray, board: tuple[int, int]) -> tuple[int, int] | None:
    """Try nearby board sizes on one image; the first that is found, or ``None``."""
    cols, rows = board
    candidates = {(c, r) for c in range(max(3, cols - 2), cols + 3)
                  for r in range(max(3, rows - 2), rows + 3)} | {
        (9, 6), (8, 6), (7, 6), (9, 7), (7, 5), (11, 8), (10, 7), (8, 5), (6, 4)}
    candidates.discard((cols, rows))
    candidates.discard((rows, cols))
    for cand in sorted(candidates, key=lambda b: (abs(b[0] - cols) + abs(b[1] - rows), b)):
        found, _ = cv2.findChessboardCorners(gray, cand, flags=_CLASSIC_FLAGS
                                             | cv2.CALIB_CB_FAST_CHECK)
        if found:
            return cand
    return None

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
from pathlib import Path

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


@dataclass(frozen=True)
class ViewCorners:
    """Corners of one image of a single camera.

    Attributes
    ----------
    name : str
        The image's name (file name).
    points : (N, 2) float64 or None
        Corner ``(x, y)`` pixels, ``None`` where the board was not found.
    detector : str
        ``"sb"`` or ``"classic"`` (``""`` when not found).
    size : (int, int)
        ``(width, height)`` of the image.
    image : (H, W) uint8 or None
        The grey image, kept for sub-pixel refinement of the corners.
    """

    name: str
    points: np.ndarray | None
    detector: str
    size: tuple[int, int]
    image: np.ndarray | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.points is not None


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
    half = int(np.clip(square_size_px(corners.reshape(-1, 2), board) * 0.4, 3, 11))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    refined = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64), "classic"


def square_size_px(corners: np.ndarray, board: tuple[int, int]) -> float:
    """Median distance (px) between neighbouring corners of one view, the smaller direction."""
    grid = corners.reshape(board[1], board[0], 2)
    along_rows = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    along_cols = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    return float(min(np.median(along_rows), np.median(along_cols)))


def parse_refinement(spec: str) -> tuple[str, float, float]:
    """``"saddle:0.15:0.03"`` -> ``("saddle", 0.15, 0.03)``; see :func:`refine_corners`.

    Raises
    ------
    ValueError
        Unknown method or a non-positive window.
    """
    method, *numbers = spec.split(":")
    if method == "detector" and not numbers:
        return method, 0.0, 0.0
    if method not in ("subpix", "saddle") or not 1 <= len(numbers) <= 2:
        raise ValueError(f"corner refinement {spec!r}: expected 'detector', "
                         "'subpix:WINDOW[:BLUR]' or 'saddle:WINDOW[:BLUR]'")
    try:
        window, blur = float(numbers[0]), float(numbers[1]) if len(numbers) == 2 else 0.0
    except ValueError:
        raise ValueError(f"corner refinement {spec!r}: WINDOW and BLUR must be numbers") from None
    if window <= 0 or blur < 0:
        raise ValueError(f"corner refinement {spec!r}: WINDOW must be > 0 and BLUR >= 0")
    return method, window, blur


def refine_corners(gray: np.ndarray, corners: np.ndarray, board: tuple[int, int],
                   spec: str) -> np.ndarray:
    """Sub-pixel corners by one refinement ``spec`` (window and blur as fractions of a square).

    - ``detector``: the corners as detected.
    - ``subpix:W[:B]``: ``cv2.cornerSubPix`` with half-window ``W`` after a Gaussian pre-blur
      of sigma ``B``.
    - ``saddle:W[:B]``: the saddle point of a quadratic surface fitted (Gaussian-weighted least
      squares) to the blurred image in a half-window ``W``, iterated (:func:`saddle_refine`).

    The best choice depends on blur, noise, compression and distortion, which is why
    calibration picks it from the data.

    Returns
    -------
    (N, 2) float64 corners.
    """
    method, window, blur = parse_refinement(spec)
    if method == "detector":
        return np.asarray(corners, dtype=np.float64)
    square = square_size_px(corners, board)
    if method == "saddle":
        return saddle_refine(gray, corners, window * square, blur * square)
    half = int(max(2, round(window * square)))
    if blur > 0:
        gray = cv2.GaussianBlur(gray, (0, 0), blur * square)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    refined = cv2.cornerSubPix(gray, corners.astype(np.float32).reshape(-1, 1, 2),
                               (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def saddle_refine(gray: np.ndarray, corners: np.ndarray, half_window: float,
                  blur_sigma: float, iterations: int = 3) -> np.ndarray:
    """Chessboard corners as saddle points of a locally fitted quadratic surface.

    Around each corner the blurred image is fitted by ``a x² + b xy + c y² + d x + e y + f``
    (least squares, Gaussian weights); the saddle, where the gradient vanishes, is the new
    corner; repeated ``iterations`` times. All corners are sampled in one ``cv2.remap``
    per iteration. A step that leaves the window, or a surface that is not a saddle,
    keeps the previous position.

    Parameters
    ----------
    gray : (H, W) uint8
    corners : (N, 2) float
        Starting ``(x, y)`` px, within about a third of the window of the truth.
    half_window, blur_sigma : float
        px.

    Returns
    -------
    (N, 2) float64 refined corners.
    """
    h = max(2, round(float(half_window)))
    image = gray.astype(np.float32)
    if blur_sigma > 0:
        image = cv2.GaussianBlur(image, (0, 0), max(0.5, blur_sigma))
    yy, xx = np.mgrid[-h:h + 1, -h:h + 1].astype(np.float64)
    x, y = xx.ravel(), yy.ravel()
    weights = np.exp(-(x**2 + y**2) / (2 * (h / 1.5) ** 2))
    design = np.stack([x**2, x * y, y**2, x, y, np.ones_like(x)], axis=1)
    weighted = design * weights[:, None]
    solve = np.linalg.solve(design.T @ weighted, weighted.T)  # (6, n): coefficients per patch
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 2).copy()
    n = len(pts)
    for _ in range(iterations):
        map_x = (pts[:, 0:1] + x[None, :]).astype(np.float32)
        map_y = (pts[:, 1:2] + y[None, :]).astype(np.float32)
        patches = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        a, b, c, d, e, _ = solve @ patches.T  # each (n,)
        det = 4 * a * c - b * b
        saddle = det < -1e-9  # a saddle has a Hessian of negative determinant
        safe = np.where(saddle, det, 1.0)
        dx = (-2 * c * d + b * e) / safe
        dy = (b * d - 2 * a * e) / safe
        ok = saddle & (np.abs(dx) < h) & (np.abs(dy) < h)
        pts[ok] += np.stack([dx[ok], dy[ok]], axis=1)
        if n and np.max(np.abs(np.where(ok, dx, 0))) < 1e-3:
            break
    return pts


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


def detect_view(path: Path, board: tuple[int, int], use_sb: bool = True,
                fallback: bool = True) -> ViewCorners:
    """Detect the board in one image of a single camera.

    Raises
    ------
    DataError
        The image cannot be read.
    """
    gray = read_image(path, gray=True)
    points, detector = detect_board(gray, board, use_sb, fallback)
    return ViewCorners(Path(path).name, points, detector, (gray.shape[1], gray.shape[0]),
                       gray if points is not None else None)


def detect_pairs(pairs: Sequence[StereoPair], board: tuple[int, int], use_sb: bool = True,
                 fallback: bool = True, workers: int = 2,
                 progress: Callable[[int, int], None] | None = None) -> list[PairCorners]:
    """Detect corners in all ``pairs`` on ``workers`` threads (OpenCV releases the GIL).

    Returns the results in the order of ``pairs``; raises :class:`DataError` when images of
    different pairs differ in size.
    """
    return _detect_all(detect_pair, pairs, board, use_sb, fallback, workers, progress, "pairs")


def detect_views(paths: Sequence[Path], board: tuple[int, int], use_sb: bool = True,
                 fallback: bool = True, workers: int = 2,
                 progress: Callable[[int, int], None] | None = None) -> list[ViewCorners]:
    """Detect corners in the images of one camera, as :func:`detect_pairs` does for pairs."""
    return _detect_all(detect_view, paths, board, use_sb, fallback, workers, progress,
                       "images")


def _detect_all(detect: Callable, items: Sequence, board: tuple[int, int], use_sb: bool,
                fallback: bool, workers: int, progress: Callable[[int, int], None] | None,
                what: str) -> list:
    results = []
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = [pool.submit(detect, item, board, use_sb, fallback) for item in items]
        for i, future in enumerate(futures):
            results.append(future.result())
            if progress is not None:
                progress(i + 1, len(items))
    sizes = {r.size for r in results}
    if len(sizes) > 1:
        first = results[0]
        other = next(r for r in results if r.size != first.size)
        raise DataError(f"{what} differ in image size: {first.name} is {first.size[0]}x"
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

"""Calibration from a folder of chessboard images: pairs to a rig, or one camera's images to
a camera."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frogcli.errors import DataError
from frogcli.geometry.calibration import (
    CalibrateConfig,
    CalibrationResult,
    CameraCalibrationResult,
    calibrate_camera,
    calibrate_stereo,
)
from frogcli.geometry.corners import detect_pairs, detect_views, larger_board, suggest_board
from frogcli.io.images import images_in, read_image
from frogcli.io.stereo import StereoPairSet, find_stereo_pairs


@dataclass(frozen=True)
class CalibrationRun:
    """A calibration and the pairs it came from."""

    result: CalibrationResult
    pairs: StereoPairSet


def calibrate_folder(stereo_dir: Path, board: tuple[int, int], square: float,
                     config: CalibrateConfig, list_file: Path | None = None,
                     progress: Callable[[str, int, int], None] | None = None) -> CalibrationRun:
    """Find pairs, detect the board in both images of each, and calibrate the rig.

    Raises
    ------
    DataError
        No pairs, images of different sizes, or the board found in too few pairs (with the
        board size that was found instead, when a nearby one is).
    """
    pairs = find_stereo_pairs(stereo_dir, list_file)
    corners = detect_pairs(pairs.pairs, board, config.corners.use_sb, config.corners.fallback,
                           config.corners.workers, _detection_progress(progress))
    _check_board(board, [c.left_image for c in corners if c.ok], pairs.pairs[0].left,
                 [c.name for c in corners if c.ok], f"{len(pairs.pairs)} pairs in {stereo_dir}")
    result = calibrate_stereo(corners, board, square, config, progress)
    return CalibrationRun(result, pairs)


def calibrate_camera_folder(mono_dir: Path, board: tuple[int, int], square: float,
                            config: CalibrateConfig,
                            progress: Callable[[str, int, int], None] | None = None
                            ) -> CameraCalibrationResult:
    """Detect the board in every image of ``mono_dir`` and calibrate the camera.

    Raises
    ------
    DataError
        No images, images of different sizes, or the board found in too few images (with
        the board size that was found instead, when a nearby one is).
    """
    mono_dir = Path(mono_dir)
    if not mono_dir.is_dir():
        raise DataError(f"image folder {mono_dir} does not exist: check --mono-dir")
    paths = images_in(mono_dir)
    if not paths:
        raise DataError(f"no images found in {mono_dir}: --mono-dir needs a folder of "
                        "chessboard images of one camera")
    corners = detect_views(paths, board, config.corners.use_sb, config.corners.fallback,
                           config.corners.workers, _detection_progress(progress))
    _check_board(board, [c.image for c in corners if c.ok], paths[0],
                 [c.name for c in corners if c.ok], f"{len(paths)} images in {mono_dir}")
    return calibrate_camera(corners, board, square, config, progress)


def _detection_progress(progress: Callable[[str, int, int], None] | None
                        ) -> Callable[[int, int], None]:
    def detection_progress(done: int, total: int) -> None:
        if progress is not None:
            progress("finding corners", done, total)

    return detection_progress


def _check_board(board: tuple[int, int], found_images: Sequence[np.ndarray], first: Path,
                 found_names: Sequence[str], where: str) -> None:
    """Raise :class:`DataError` when no view shows the board, or views show a larger one."""
    if not found_images:
        other = suggest_board(read_image(first, gray=True), board)
        hint = (f"{first.name} shows a {other[0]}x{other[1]} board: pass --board "
                f"{other[0]}x{other[1]}" if other else
                "check --board (inner corners per row x per column, e.g. 9x6)")
        raise DataError(f"no {board[0]}x{board[1]} chessboard found in any of the {where}: "
                        f"{hint}")
    # The sector detector also finds a smaller grid inside a larger board; look at a few views.
    votes = [(name, larger_board(image, board))
             for name, image in zip(found_names[:3], found_images[:3], strict=True)]
    bigger = [(name, b) for name, b in votes if b is not None]
    if len(bigger) >= max(1, (len(votes) + 1) // 2):
        name, (cols, rows) = bigger[0]
        raise DataError(f"{name} shows a {cols}x{rows} board, larger than --board "
                        f"{board[0]}x{board[1]}: pass --board {cols}x{rows} (inner corners)")

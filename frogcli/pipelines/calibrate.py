"""Stereo calibration from a folder of chessboard pairs to a rig."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from frogcli.errors import DataError
from frogcli.geometry.calibration import CalibrateConfig, CalibrationResult, calibrate_stereo
from frogcli.geometry.corners import detect_pairs, larger_board, suggest_board
from frogcli.io.images import read_image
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

    def detection_progress(done: int, total: int) -> None:
        if progress is not None:
            progress("finding corners", done, total)

    corners = detect_pairs(pairs.pairs, board, config.corners.use_sb, config.corners.fallback,
                           config.corners.workers, detection_progress)
    if not any(c.ok for c in corners):
        first = pairs.pairs[0].left
        other = suggest_board(read_image(first, gray=True), board)
        hint = (f"{first.name} shows a {other[0]}x{other[1]} board: pass --board "
                f"{other[0]}x{other[1]}" if other else
                "check --board (inner corners per row x per column, e.g. 9x6)")
        raise DataError(f"no {board[0]}x{board[1]} chessboard found in any of the "
                        f"{len(pairs.pairs)} pairs in {stereo_dir}: {hint}")
    # The sector detector also finds a smaller grid inside a larger board; look at a few views.
    sample = [c for c in corners if c.ok][:3]
    votes = [(c.name, larger_board(c.left_image, board)) for c in sample]
    bigger = [(name, b) for name, b in votes if b is not None]
    if len(bigger) >= max(1, (len(votes) + 1) // 2):
        name, (cols, rows) = bigger[0]
        raise DataError(f"{name} shows a {cols}x{rows} board, larger than --board "
                        f"{board[0]}x{board[1]}: pass --board {cols}x{rows} (inner corners)")
    result = calibrate_stereo(corners, board, square, config, progress)
    return CalibrationRun(result, pairs)

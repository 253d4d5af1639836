"""Stereo sets: chessboard pairs of a rig in random poses, and writing them as
``leftNN.png`` / ``rightNN.png`` (the folder ``frog calibrate --stereo-dir`` reads).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from frogcli.synth.chessboard.camera import StereoRigTruth
from frogcli.synth.chessboard.poses import random_board_poses
from frogcli.synth.chessboard.render import render_view


def render_stereo_set(
    rig: StereoRigTruth,
    n_views: int,
    *,
    board: tuple[int, int] = (9, 6),
    square: float = 0.025,
    noise_sigma: float = 2.0,
    seed: int = 0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Render stereo pairs of a chessboard in random poses.

    Parameters
    ----------
    rig : StereoRigTruth
        The cameras.
    n_views : int
        Number of pairs.
    board : tuple of int, optional
        ``(cols, rows)`` inner corners.
    square : float, optional
        Square side, board units (metres for :func:`default_rig`).
    noise_sigma : float, optional
        Image noise standard deviation, grey levels.
    seed : int, optional
        Seed of ``numpy.random.default_rng``; the same seed (and arguments)
        gives identical images.

    Returns
    -------
    list of tuple of numpy.ndarray
        ``n_views`` pairs ``(left, right)``, uint8, shape ``(height, width)``.
        The board poses are those of ``random_board_poses(n_views, rig, board,
        square, numpy.random.default_rng(seed))``.
    """
    rng = np.random.default_rng(seed)
    poses = random_board_poses(n_views, rig, board, square, rng)
    R_lr = np.asarray(rig.R, float).reshape(3, 3)
    T_lr = np.asarray(rig.T, float).reshape(3)
    pairs = []
    for rvec, tvec in poses:
        Rb, _ = cv2.Rodrigues(rvec)
        rvec_r, _ = cv2.Rodrigues(R_lr @ Rb)
        tvec_r = R_lr @ tvec + T_lr
        common = dict(noise_sigma=noise_sigma, rng=rng)
        left = render_view(
            rig.K1, rig.D1, rig.model, rig.image_size, board, square, rvec, tvec, **common
        )
        right = render_view(
            rig.K2, rig.D2, rig.model, rig.image_size, board, square, rvec_r, tvec_r, **common
        )
        pairs.append((left, right))
    return pairs


def write_stereo_set(
    pairs: Sequence[tuple[np.ndarray, np.ndarray]],
    folder: Path,
    ext: str = ".png",
) -> list[tuple[Path, Path]]:
    """Write stereo pairs as ``left01.png``, ``right01.png``, ...

    Parameters
    ----------
    pairs : sequence of tuple of numpy.ndarray
        ``(left, right)`` images, as from :func:`render_stereo_set`.
    folder : pathlib.Path
        Output folder; created if missing.
    ext : str, optional
        File extension understood by ``cv2.imwrite`` (``".png"``, ``"png"``).

    Returns
    -------
    list of tuple of pathlib.Path
        ``(left_path, right_path)`` per pair, numbered from 01.

    Raises
    ------
    FileExistsError
        If any target file already exists; nothing is written then.
    OSError
        If OpenCV fails to write a file.
    """
    folder = Path(folder)
    ext = ext if ext.startswith(".") else "." + ext
    paths = [
        (folder / f"left{i:02d}{ext}", folder / f"right{i:02d}{ext}")
        for i in range(1, len(pairs) + 1)
    ]
    for pair in paths:
        for p in pair:
            if p.exists():
                raise FileExistsError(f"refusing to overwrite {p}")
    folder.mkdir(parents=True, exist_ok=True)
    for (left, right), (lp, rp) in zip(pairs, paths, strict=True):
        for img, p in ((left, lp), (right, rp)):
            if not cv2.imwrite(str(p), img):
                raise OSError(f"cv2.imwrite failed for {p}")
    return paths

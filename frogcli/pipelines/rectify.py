"""Rectifying folders of stereo pairs with a calibrated rig."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.geometry.rig import StereoRig
from frogcli.io.atomic import atomic_dir
from frogcli.io.images import read_image, write_image
from frogcli.io.stereo import StereoPair, find_stereo_pairs


class Rectifier:
    """Rectifies pairs of one rig; the remap tables are computed once.

    Parameters
    ----------
    rig : StereoRig
    interpolation : int
        OpenCV interpolation flag for ``cv2.remap``.
    """

    def __init__(self, rig: StereoRig, interpolation: int = cv2.INTER_LINEAR) -> None:
        self.rig = rig
        self.interpolation = interpolation
        m1x, m1y, m2x, m2y = rig.rectification_maps(cv2.CV_32FC1)
        # Fixed-point maps remap about twice as fast with the same result to 1/32 px.
        self._left = cv2.convertMaps(m1x, m1y, cv2.CV_16SC2)
        self._right = cv2.convertMaps(m2x, m2y, cv2.CV_16SC2)

    def check(self, image: np.ndarray, name: str) -> None:
        """Raise :class:`DataError` when ``image`` is not the rig's size."""
        h, w = image.shape[:2]
        if (w, h) != tuple(self.rig.image_size):
            raise DataError(f"{name} is {w}x{h} but the rig was calibrated at "
                            f"{self.rig.width}x{self.rig.height}: use the rig of this camera "
                            "or images at its resolution")

    def __call__(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectified ``(left, right)`` images, same size and type as the inputs."""
        out_l = cv2.remap(left, *self._left, self.interpolation)
        out_r = cv2.remap(right, *self._right, self.interpolation)
        return out_l, out_r


def preview_image(left: np.ndarray, right: np.ndarray, spacing: int = 32) -> np.ndarray:
    """Side-by-side BGR image with horizontal lines every ``spacing`` px (epipolar check)."""
    both = np.hstack([left, right])
    if both.ndim == 2:
        both = cv2.cvtColor(both, cv2.COLOR_GRAY2BGR)
    colours = ((0, 255, 0), (0, 200, 255), (255, 128, 0))
    for i, y in enumerate(range(spacing // 2, both.shape[0], spacing)):
        cv2.line(both, (0, y), (both.shape[1] - 1, y), colours[i % 3], 1, cv2.LINE_AA)
    return both


@dataclass(frozen=True)
class RectifiedPair:
    pair: StereoPair
    left: Path
    right: Path
    preview: Path | None


def rectify_folder(rig: StereoRig, stereo_dir: Path, out_dir: Path, preview: bool = False,
                   force: bool = False, list_file: Path | None = None,
                   progress: Callable[[int, int], None] | None = None) -> list[RectifiedPair]:
    """Rectify every pair of ``stereo_dir`` into ``out_dir`` (PNG, same base names).

    ``out_dir`` is written as a whole (a temporary folder renamed at the end), so an error
    leaves no partial output. ``preview`` adds ``preview/NAME.png`` side-by-side images.
    """
    pairs = find_stereo_pairs(stereo_dir, list_file).pairs
    rectifier = Rectifier(rig)
    written: list[RectifiedPair] = []
    with atomic_dir(out_dir, force) as tmp:
        for i, pair in enumerate(pairs):
            left = read_image(pair.left)
            right = read_image(pair.right)
            rectifier.check(left, str(pair.left))
            rectifier.check(right, str(pair.right))
            out_l, out_r = rectifier(left, right)
            rel_l = Path(pair.left.relative_to(stereo_dir) if pair.left.is_relative_to(
                stereo_dir) else pair.left.name).with_suffix(".png")
            rel_r = Path(pair.right.relative_to(stereo_dir) if pair.right.is_relative_to(
                stereo_dir) else pair.right.name).with_suffix(".png")
            for rel, image in ((rel_l, out_l), (rel_r, out_r)):
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                write_image(tmp / rel, image)
            preview_rel = None
            if preview:
                preview_rel = Path("preview") / f"{rel_l.stem}.png"
                (tmp / preview_rel).parent.mkdir(parents=True, exist_ok=True)
                write_image(tmp / preview_rel, preview_image(out_l, out_r))
            written.append(RectifiedPair(pair, out_dir / rel_l, out_dir / rel_r,
                                         None if preview_rel is None else out_dir / preview_rel))
            if progress is not None:
                progress(i + 1, len(pairs))
    return written

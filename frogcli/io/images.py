"""Image files: reading with clear errors, listing folders."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import DataError

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm",
                            ".pnm", ".webp"})


def is_image_path(path: Path) -> bool:
    """Whether ``path`` has an image file suffix (case-insensitive)."""
    return Path(path).suffix.lower() in IMAGE_SUFFIXES


def images_in(folder: Path) -> list[Path]:
    """Image files directly in ``folder`` (not recursive), sorted by name."""
    return sorted(p for p in Path(folder).iterdir() if p.is_file() and is_image_path(p))


def read_image(path: Path, gray: bool = False) -> np.ndarray:
    """Read an image file.

    Parameters
    ----------
    path : Path
        Image file in any format OpenCV reads.
    gray : bool
        Return a single-channel ``(H, W)`` uint8 image instead of ``(H, W, 3)`` BGR.

    Returns
    -------
    image : (H, W) or (H, W, 3) uint8

    Raises
    ------
    DataError
        Missing, empty or undecodable file.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"image {path} does not exist: check the path")
    if path.stat().st_size == 0:
        raise DataError(f"image {path} is empty (0 bytes): re-copy or remove it")
    data = np.fromfile(path, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
    if image is None:
        raise DataError(f"image {path} could not be decoded (corrupt or not an image): "
                        "re-copy or remove it")
    return image


def write_image(path: Path, image: np.ndarray) -> None:
    """Write an image with OpenCV, raising :class:`DataError` when it fails."""
    path = Path(path)
    ok = cv2.imwrite(str(path), image)
    if not ok:
        raise DataError(f"could not write image {path}: check the folder and the extension")

"""PFM files (Portable Float Map), as Middlebury and ETH3D store disparities.

Layout: a header line ``Pf`` (one channel) or ``PF`` (three), a line ``WIDTH HEIGHT``, a line
with the scale whose sign gives the byte order (negative: little endian), then float32 rows
from the bottom of the image to the top. ``inf`` marks unknown disparities.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from frogcli.errors import DataError
from frogcli.io.atomic import atomic_path

_HEADER = re.compile(rb"^(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s")


def read_pfm(path: Path) -> np.ndarray:
    """Read a PFM file.

    Parameters
    ----------
    path : Path

    Returns
    -------
    (H, W) or (H, W, 3) float32
        Row 0 is the top of the image (the file's bottom-to-top order is undone).

    Raises
    ------
    DataError
        Missing file, bad header or truncated data.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"PFM file {path} does not exist: check the path")
    data = path.read_bytes()
    match = _HEADER.match(data[:256])
    if match is None:
        raise DataError(f"{path} is not a PFM file (expected a 'Pf' or 'PF' header): re-export "
                        "it as PFM")
    kind, width, height, scale = match.group(1), int(match.group(2)), int(match.group(3)), \
        float(match.group(4))
    channels = 3 if kind == b"PF" else 1
    count = width * height * channels
    body = data[match.end():]
    if len(body) < 4 * count:
        raise DataError(f"PFM file {path} is truncated: {width}x{height}x{channels} floats need "
                        f"{4 * count} bytes, found {len(body)}")
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    values = np.frombuffer(body[:4 * count], dtype=dtype).astype(np.float32)
    shape = (height, width, 3) if channels == 3 else (height, width)
    return np.ascontiguousarray(values.reshape(shape)[::-1])


def write_pfm(path: Path, image: np.ndarray, force: bool = False) -> None:
    """Write a float image as PFM (little endian, bottom row first), atomically.

    Parameters
    ----------
    path : Path
    image : (H, W) or (H, W, 3) float
        Row 0 is the top of the image; ``inf`` marks unknown values.
    force : bool
        Overwrite an existing file.
    """
    image = np.asarray(image, dtype=np.float32)
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"PFM holds (H, W) or (H, W, 3) images, got shape {image.shape}")
    kind = "PF" if image.ndim == 3 else "Pf"
    header = f"{kind}\n{image.shape[1]} {image.shape[0]}\n-1\n".encode("ascii")
    with atomic_path(Path(path), force) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(header)
            fh.write(np.ascontiguousarray(image[::-1]).astype("<f4").tobytes())

"""Frame sequences for ``frog run``: stereo pairs in a folder, images in a folder, a video.

Every frame gets a 0-based ``index`` (input order), a ``number`` (the MOTChallenge frame
number written to ``tracks.txt``: the number in the file name where the names carry distinct
increasing numbers, as ``img1/000001.jpg`` does — sequences can miss a file, so it never
comes from the position in the folder — else ``index + 1``) and a ``timestamp`` in seconds
(from the file name when it holds one, else ``index / rate``).

A timestamp in a file name is a decimal number with a fraction (``frame_12.345.png``,
``1699999999.250.png``) or an integer of 10, 13, 16 or 19 digits (Unix time in s, ms, µs,
ns: ``left_1699999999250.png``).
"""

from __future__ import annotations

import configparser
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.io.images import images_in, is_image_path
from frogcli.io.stereo import find_stereo_pairs

_DECIMAL = re.compile(r"(?<![\d.])(\d+\.\d+)(?![\d.])")
_LONG_INT = re.compile(r"(?<!\d)(\d{10}|\d{13}|\d{16}|\d{19})(?!\d)")
_INT = re.compile(r"\d+")
VIDEO_SUFFIXES = frozenset({".avi", ".mp4", ".mov", ".mkv", ".mpg", ".mpeg", ".webm", ".m4v"})


@dataclass(frozen=True)
class FrameRef:
    """Where one frame comes from.

    Attributes
    ----------
    index : int
        0-based position in the input.
    number : int
        Frame number for MOTChallenge outputs.
    timestamp : float
        Seconds.
    name : str
        The left (or only) image's path as found, or ``VIDEO#N``.
    left : Path or None
        Image file (None for a video frame).
    right : Path or None
        Right image of a stereo pair.
    """

    index: int
    number: int
    timestamp: float
    name: str
    left: Path | None
    right: Path | None = None


def timestamp_from_name(stem: str) -> float | None:
    """Seconds encoded in a file name's stem, or None (see the module docstring)."""
    decimal = _DECIMAL.findall(stem)
    if decimal:
        return float(decimal[-1])
    long_int = _LONG_INT.findall(stem)
    if long_int:
        digits = long_int[-1]
        return int(digits) / 10 ** (len(digits) - 10)
    return None


def _numbers(stems: list[str]) -> list[int] | None:
    """Frame numbers from the last integer of each stem, when they are distinct and
    increasing in input order; None otherwise."""
    found = []
    for stem in stems:
        ints = [m for m in _INT.findall(stem) if len(m) < 10]
        if not ints:
            return None
        found.append(int(ints[-1]))
    if len(found) > 1 and np.any(np.diff(found) <= 0):
        return None
    return found


def read_rate(folder: Path) -> float | None:
    """``frameRate`` of a MOTChallenge ``seqinfo.ini`` in ``folder`` (or its parent)."""
    for candidate in (folder / "seqinfo.ini", folder.parent / "seqinfo.ini"):
        if candidate.is_file():
            parser = configparser.ConfigParser()
            try:
                parser.read(candidate, encoding="utf-8")
                rate = float(parser["Sequence"]["frameRate"])
            except (configparser.Error, KeyError, ValueError):
                return None
            return rate if rate > 0 else None
    return None


def _refs(stems: list[str], names: list[str], lefts: list[Path | None],
          rights: list[Path | None], rate: float) -> list[FrameRef]:
    numbers = _numbers(stems) or list(range(1, len(stems) + 1))
    stamps = [timestamp_from_name(s) for s in stems]
    if any(s is None for s in stamps) or (len(stamps) > 1 and np.any(np.diff(stamps) <= 0)):
        stamps = [i / rate for i in range(len(stems))]
    return [FrameRef(i, int(numbers[i]), float(stamps[i]), names[i], lefts[i], rights[i])
            for i in range(len(stems))]


def stereo_frames(stereo_dir: Path, rate: float) -> list[FrameRef]:
    """The stereo pairs of ``stereo_dir`` (layouts of :func:`find_stereo_pairs`) as frames.

    Raises
    ------
    DataError
        No folder or no pairs in it.
    """
    pairs = find_stereo_pairs(Path(stereo_dir)).pairs
    return _refs([p.left.stem for p in pairs], [p.name for p in pairs],
                 [p.left for p in pairs], [p.right for p in pairs],
                 read_rate(Path(stereo_dir)) or rate)


def is_video(path: Path) -> bool:
    """Whether ``path`` names a video file (by suffix)."""
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


def image_frames(source: Path, rate: float) -> list[FrameRef]:
    """The images of a folder (sorted by name; ``img1/`` of a MOTChallenge folder too).

    Raises
    ------
    DataError
        Missing folder or no images.
    """
    source = Path(source)
    if not source.exists():
        raise DataError(f"{source} does not exist: give a folder of images or a video file")
    if source.is_file():
        if not is_image_path(source):
            raise DataError(f"{source} is neither a video nor an image folder: give a folder "
                            "of images or a video (.mp4, .avi, ...)")
        files = [source]
    else:
        folder = source / "img1" if (source / "img1").is_dir() else source
        files = images_in(folder)
        if not files:
            raise DataError(f"no images in {folder}: give a folder of images (png, jpg, ...) "
                            "or a video file")
    return _refs([p.stem for p in files], [str(p) for p in files], list(files),
                 [None] * len(files), read_rate(files[0].parent) or rate)


def video_frames(path: Path, rate: float | None = None,
                 max_frames: int | None = None) -> Iterator[tuple[FrameRef, np.ndarray]]:
    """Frames of a video file with their images (BGR), read in order.

    Raises
    ------
    DataError
        The file cannot be opened as a video.
    """
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DataError(f"video {path} could not be opened (missing, corrupt or an unknown "
                        "codec): convert it to MP4 (H.264) or give a folder of images")
    fps = rate or cap.get(cv2.CAP_PROP_FPS) or 25.0
    try:
        index = 0
        while max_frames is None or index < max_frames:
            ok, image = cap.read()
            if not ok:
                break
            yield FrameRef(index, index + 1, index / fps, f"{Path(path).name}#{index + 1}",
                           None), image
            index += 1
    finally:
        cap.release()

"""Finding stereo pairs on disk.

Recognised layouts, in order:

- ``left/`` and ``right/`` subfolders whose files match by name (or by name with the words
  left/right swapped);
- files whose names carry ``left``/``right`` as a prefix or suffix in one folder:
  ``left01.jpg``/``right01.jpg``, ``left-0001.png``/``right-0001.png``,
  ``0001_left.png``/``0001_right.png`` (case-insensitive);
- an explicit image list (OpenCV's ``stereo_calib.xml``: ``<imagelist>`` with left and right
  paths alternating).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import cv2

from frogcli.errors import DataError
from frogcli.io.images import images_in

_SIDE = re.compile(r"(?i)^(left|right)(.*)$|^(.*?)(left|right)$")
LAYOUTS_HELP = ("leftNN.*/rightNN.*, left-NNNN.*/right-NNNN.*, NNNN_left.*/NNNN_right.*, "
                "left/ + right/ subfolders, or --list FILE")


@dataclass(frozen=True)
class StereoPair:
    """One stereo pair: a display ``name`` and the two image paths."""

    name: str
    left: Path
    right: Path


@dataclass(frozen=True)
class StereoPairSet:
    """The pairs found in a folder and the image files that had no partner."""

    pairs: list[StereoPair]
    unpaired: list[Path] = field(default_factory=list)


def _natural_key(text: str) -> list[object]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", text)]


def _split_side(stem: str) -> tuple[str, str] | None:
    """``("left", key)`` for ``left01`` / ``0001_left``; ``None`` when no side word."""
    match = _SIDE.match(stem)
    if match is None:
        return None
    if match.group(1):
        return match.group(1).lower(), match.group(2).lstrip("-_ .")
    return match.group(4).lower(), match.group(3).rstrip("-_ .")


def _pair_by_side_words(files: list[Path], root: Path) -> StereoPairSet:
    sides: dict[str, dict[str, Path]] = {"left": {}, "right": {}}
    other: list[Path] = []
    for path in files:
        split = _split_side(path.stem)
        if split is None:
            other.append(path)
            continue
        side, key = split
        sides[side].setdefault(key, path)
    keys = sorted(set(sides["left"]) & set(sides["right"]), key=_natural_key)
    pairs = [StereoPair(_rel(sides["left"][k], root), sides["left"][k], sides["right"][k])
             for k in keys]
    unpaired = sorted([p for s in sides.values() for k, p in s.items() if k not in keys])
    return StereoPairSet(pairs, unpaired)


def _rel(path: Path, root: Path) -> str:
    try:
        return path.relative_to(root).as_posix()
    except ValueError:
        return path.as_posix()


def _images_in(folder: Path) -> list[Path]:
    return sorted(images_in(folder), key=lambda p: _natural_key(p.name))


def _pair_subfolders(root: Path) -> StereoPairSet | None:
    subs = {p.name.lower(): p for p in root.iterdir() if p.is_dir()}
    if "left" not in subs or "right" not in subs:
        return None
    lefts = {p.stem: p for p in _images_in(subs["left"])}
    rights = {p.stem: p for p in _images_in(subs["right"])}
    common = set(lefts) & set(rights)
    if not common:
        # Names may carry the side word too: left/left01.png + right/right01.png.
        lefts = {(_split_side(s) or ("", s))[1]: p for s, p in lefts.items()}
        rights = {(_split_side(s) or ("", s))[1]: p for s, p in rights.items()}
        common = set(lefts) & set(rights)
    keys = sorted(common, key=_natural_key)
    pairs = [StereoPair(_rel(lefts[k], root), lefts[k], rights[k]) for k in keys]
    unpaired = sorted([p for k, p in lefts.items() if k not in common]
                      + [p for k, p in rights.items() if k not in common])
    return StereoPairSet(pairs, unpaired)


def read_image_list(list_file: Path, search_dirs: tuple[Path, ...] = ()) -> StereoPairSet:
    """Pairs from an OpenCV image list (``<imagelist>`` of alternating left, right paths).

    Relative paths are resolved against the list's folder, then each of ``search_dirs``.
    """
    list_file = Path(list_file)
    if not list_file.is_file():
        raise DataError(f"image list {list_file} does not exist: check the path given to --list")
    try:
        fs = cv2.FileStorage(str(list_file), cv2.FILE_STORAGE_READ)
    except cv2.error:
        fs = None
    if fs is None or not fs.isOpened():
        raise DataError(f"image list {list_file} is not an OpenCV XML/YAML file: expected "
                        "<imagelist> with left and right image paths alternating")
    node = fs.getNode("imagelist")
    if node.isSeq():
        names = [node.at(i).string() for i in range(node.size())]
    else:
        names = [node.string()] if node.isString() else []
    fs.release()
    if not names or len(names) % 2:
        raise DataError(f"image list {list_file} must hold an even, non-zero number of paths in "
                        f"<imagelist> (left, right, left, right, ...), found {len(names)}")
    roots = (list_file.parent, *search_dirs, Path.cwd())

    def resolve(name: str) -> Path:
        candidate = Path(name)
        if candidate.is_absolute():
            return candidate
        for root in roots:
            if (root / candidate).is_file():
                return root / candidate
        raise DataError(f"image {name} listed in {list_file} was not found next to the list "
                        f"or in {', '.join(str(r) for r in search_dirs) or 'the current folder'}")

    pairs = []
    for left_name, right_name in zip(names[0::2], names[1::2], strict=True):
        left, right = resolve(left_name), resolve(right_name)
        pairs.append(StereoPair(Path(left_name).name, left, right))
    return StereoPairSet(pairs)


def find_stereo_pairs(folder: Path, list_file: Path | None = None) -> StereoPairSet:
    """Find the stereo pairs of a folder (see the module docstring for layouts).

    Raises
    ------
    DataError
        The folder does not exist or holds no recognisable pair.
    """
    folder = Path(folder)
    if list_file is not None:
        result = read_image_list(list_file, (folder,))
    else:
        if not folder.is_dir():
            raise DataError(f"stereo folder {folder} does not exist: check --stereo-dir")
        result = _pair_subfolders(folder) or _pair_by_side_words(_images_in(folder), folder)
    if not result.pairs:
        raise DataError(f"no stereo pairs found in {folder}: expected {LAYOUTS_HELP}")
    return result

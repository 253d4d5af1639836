"""Readers of the pedestrian data: person crops, orientation labels, person-free images.

Each reader returns model-size windows in the convention of :mod:`frogcli.features.hog`
together with the group each crop belongs to (source image or person), so validation splits
never share a person or a source image with training.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from frogcli.errors import DataError
from frogcli.features.hog import (
    WindowConvention,
    inria_crop_to_window,
    tight_crop_to_window,
    to_model_window,
)
from frogcli.io.images import images_in, read_image

LABELS_FILE = "labels.csv"
LABEL_COLUMNS = ("file", "orientation_deg")
#: Our body-orientation annotation of INRIA Person crops (``file, orientation_deg``; see
#: ``data/README.md``): the people whose orientation is clear, most of them facing the camera
#: or away from it.
INRIA_ORIENTATIONS = Path(__file__).resolve().parent.parent / "resources" / "labels" / \
    "inria-orientation.csv"
_INRIA_PREFIX = "inria:"
_INRIA_NAME = re.compile(r"(.*\d)[a-z]*\.[^.]+$", re.IGNORECASE)


@dataclass(frozen=True)
class PersonWindows:
    """Person windows with their groups and (maybe) orientations.

    Attributes
    ----------
    windows : (N, H, W, 3) uint8
        Model-size BGR windows.
    groups : (N,) str
        Source image or person of each window (split key).
    angles_deg : (N,) float
        Body orientation in degrees (0 = facing the camera, 90 = facing image right), NaN
        where unknown.
    names : (N,) str
        File names.
    detail : (N, kH, kW, 3) uint8, optional
        The same windows at ``k`` times the model size, read from the source crops (what the
        orientation term's head blocks look at); None when not read.
    """

    windows: np.ndarray
    groups: np.ndarray
    angles_deg: np.ndarray
    names: np.ndarray
    detail: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.windows)

    def subset(self, mask: np.ndarray) -> PersonWindows:
        """The windows where ``mask`` (bool or index array) selects."""
        return PersonWindows(self.windows[mask], self.groups[mask], self.angles_deg[mask],
                             self.names[mask],
                             None if self.detail is None else self.detail[mask])

    def flipped(self) -> PersonWindows:
        """Mirror images: x flipped, angle -> (360 - angle) mod 360."""
        return PersonWindows(np.ascontiguousarray(self.windows[:, :, ::-1]), self.groups,
                             np.mod(360.0 - self.angles_deg, 360.0), self.names,
                             None if self.detail is None
                             else np.ascontiguousarray(self.detail[:, :, ::-1]))

    @staticmethod
    def concat(parts: list[PersonWindows]) -> PersonWindows:
        """All windows of ``parts`` in order (``detail`` only when every part has it)."""
        details = [p.detail for p in parts]
        return PersonWindows(np.concatenate([p.windows for p in parts]),
                             np.concatenate([p.groups for p in parts]),
                             np.concatenate([p.angles_deg for p in parts]),
                             np.concatenate([p.names for p in parts]),
                             None if any(d is None for d in details)
                             else np.concatenate(details))


def list_images(folder: Path) -> list[Path]:
    """Image files directly in ``folder``, sorted by name.

    Raises
    ------
    DataError
        ``folder`` is missing or holds no image.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder} is not a folder: check the path")
    files = images_in(folder)
    if not files:
        raise DataError(f"{folder} holds no image files (png, jpg, ...): check the path")
    return files


def inria_group(name: str) -> str:
    """Split group of an INRIA crop: its source image, the name without the person letter
    (``crop001001a.png``, ``crop001001c.png`` -> ``inria:crop001001``; ``person_044a.png`` ->
    ``inria:person_044``), else the file's own stem."""
    match = _INRIA_NAME.match(name)
    return f"{_INRIA_PREFIX}{match.group(1) if match else Path(name).stem}"


def from_inria(groups: np.ndarray) -> np.ndarray:
    """Which of the split ``groups`` (``PersonWindows.groups``) are INRIA crops': bool."""
    return np.char.startswith(np.asarray(groups).astype(str), _INRIA_PREFIX)


def read_inria_crops(folder: Path, convention: WindowConvention, detail: int = 1
                     ) -> PersonWindows:
    """INRIA person crops (96×160 with a 16 px border) -> windows grouped by source image.

    Crops are grouped by source image: the file name without its trailing person letter(s)
    (``crop001001a.png`` and ``crop001001c.png`` come from one image). With ``detail`` > 1
    the windows are also kept at that multiple of the model size.
    """
    files = list_images(folder)
    windows = _Windows(len(files), convention, detail)
    groups = []
    for i, path in enumerate(files):
        windows.put(i, inria_crop_to_window(read_image(path)), False, str(path))
        groups.append(inria_group(path.name))
    return PersonWindows(windows.model, np.asarray(groups), np.full(len(files), np.nan),
                         np.asarray([p.name for p in files]), windows.detail)


def read_orientation_labels(folder: Path) -> list[dict[str, str]]:
    """Rows of ``folder/labels.csv`` (``file, orientation_deg`` and optional ``person_id``).

    Raises
    ------
    DataError
        Missing file or columns, bad angle, listed image missing.
    """
    path = Path(folder) / LABELS_FILE
    if not path.is_file():
        raise DataError(f"{folder} has no {LABELS_FILE}: expected columns file, person_id, "
                        "camera, orientation_deg")
    rows = _label_rows(path, "file, person_id, camera, orientation_deg")
    for line, row in enumerate(rows, start=2):
        if not (Path(folder) / row["file"]).is_file():
            raise DataError(f"{path} line {line}: {row['file']} does not exist in {folder}")
    return rows


def with_orientations(people: PersonWindows, path: Path, strict: bool = True
                      ) -> PersonWindows:
    """``people`` with the body orientations a CSV ``file, orientation_deg`` gives them by
    file name (e.g. ``INRIA_ORIENTATIONS`` for INRIA crops); the others keep theirs.

    Parameters
    ----------
    people : PersonWindows
    path : Path
        The CSV; angles in degrees (0 = facing the camera, 90 = facing image right).
    strict : bool
        Every listed file must be among ``people.names`` (else only those present are read).

    Raises
    ------
    DataError
        Missing file or columns, bad angle; with ``strict``, a listed crop not in ``people``.
    """
    labels = read_orientation_list(path)
    present = set(people.names.tolist())
    missing = [name for name in labels if name not in present]
    if strict and missing:
        raise DataError(f"{path}: {len(missing)} listed crop(s) are not in the set, e.g. "
                        f"{missing[0]}: list only crops of that folder")
    angles = people.angles_deg.copy()
    for i, name in enumerate(people.names.tolist()):
        if name in labels:
            angles[i] = np.mod(labels[name], 360.0)
    return replace(people, angles_deg=angles)


def read_orientation_list(path: Path) -> dict[str, float]:
    """File name -> orientation (degrees) of a CSV ``file, orientation_deg``.

    Raises
    ------
    DataError
        Missing file or columns, bad angle.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"orientation list {path} does not exist: give a CSV with columns "
                        "file, orientation_deg (or '' for none)")
    return {row["file"]: float(row["orientation_deg"])
            for row in _label_rows(path, "file, orientation_deg")}


def _label_rows(path: Path, expected: str) -> list[dict[str, str]]:
    """Rows of the orientation CSV ``path`` with a numeric ``orientation_deg`` each
    (``expected`` names the columns in the messages)."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        columns = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in LABEL_COLUMNS if c not in columns]
        if missing:
            raise DataError(f"{path} lacks column(s) {', '.join(missing)}: expected {expected}")
        rows = [{k.strip(): (v or "").strip() for k, v in row.items() if k} for row in reader]
    if not rows:
        raise DataError(f"{path} lists no crops: add rows {expected.replace(', ', ',')}")
    for line, row in enumerate(rows, start=2):
        try:
            float(row["orientation_deg"])
        except ValueError:
            raise DataError(f"{path} line {line}: orientation_deg {row['orientation_deg']!r} "
                            "is not a number of degrees") from None
    return rows


def read_orientation_crops(folder: Path, convention: WindowConvention,
                           tight: bool = True, strict: bool = False, detail: int = 1
                           ) -> PersonWindows:
    """Orientation-labelled person crops (a folder with ``labels.csv``) -> windows.

    Parameters
    ----------
    folder : Path
    convention : WindowConvention
    tight : bool
        The crops are tight around the person (VIPeR): pad them to the convention. Crops that
        already are 1:2 windows or INRIA crops are taken as they are.
    strict : bool
        Reject crops that are not 1:2 windows (only with ``tight`` false).
    detail : int
        Also keep the windows at this multiple of the model size (``PersonWindows.detail``).
    """
    rows = read_orientation_labels(folder)
    windows = _Windows(len(rows), convention, detail)
    for i, row in enumerate(rows):
        path = Path(folder) / row["file"]
        image = read_image(path)
        h, w = image.shape[:2]
        if tight and w / h < 0.5 * (1 - 0.5 * convention.aspect_tolerance):
            image = tight_crop_to_window(image, convention.person_fraction)
        windows.put(i, image, strict and not tight, str(path))
    groups = np.asarray([viper_group(r) for r in rows])
    angles = np.mod(np.asarray([float(r["orientation_deg"]) for r in rows]), 360.0)
    return PersonWindows(windows.model, groups, angles, np.asarray([r["file"] for r in rows]),
                         windows.detail)


def viper_group(row: dict[str, str]) -> str:
    """The split group of an orientation-labelled crop: its person (both crops of a VIPeR
    person go to the same part), or the file when the row names no person."""
    return f"person:{row.get('person_id') or row['file']}"


class _Windows:
    """Model-size windows being read, and (``detail`` > 1) the same at ``detail``× the size."""

    def __init__(self, n: int, convention: WindowConvention, detail: int) -> None:
        self.convention = convention
        self.model = np.empty((n, convention.height, convention.width, 3), np.uint8)
        self.large = convention.scaled(detail) if detail > 1 else None
        self.detail = None if self.large is None else \
            np.empty((n, self.large.height, self.large.width, 3), np.uint8)

    def put(self, i: int, image: np.ndarray, strict: bool, name: str) -> None:
        self.model[i] = to_model_window(image, self.convention, strict, name)
        if self.detail is not None:
            self.detail[i] = to_model_window(image, self.large, strict, name)


def read_negative_images(folder: Path) -> tuple[list[np.ndarray], list[str]]:
    """Person-free images of ``folder`` (BGR) and their file names."""
    files = list_images(folder)
    return [read_image(p) for p in files], [p.name for p in files]


def split_groups(groups: np.ndarray, fractions: tuple[float, ...], seed: int) -> np.ndarray:
    """Assign every item to a part by its group, so no group straddles two parts.

    Parameters
    ----------
    groups : (N,) str
    fractions : tuple of float
        Share of the groups in parts 1, 2, ...; part 0 takes the rest.
    seed : int

    Returns
    -------
    part : (N,) int
    """
    unique = np.unique(groups)
    order = np.random.default_rng(seed).permutation(len(unique))
    part_of_group = np.zeros(len(unique), int)
    start = 0
    for k, frac in enumerate(fractions, start=1):
        count = round(frac * len(unique))
        part_of_group[order[start:start + count]] = k
        start += count
    lookup = dict(zip(unique.tolist(), part_of_group.tolist(), strict=True))
    return np.asarray([lookup[g] for g in groups.tolist()], int)

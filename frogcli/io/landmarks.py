"""Facial landmark files: iBUG ``.pts``, menpo ``.ljson`` and dlib imglab XML.

Inside frog, landmarks are ``(N, 2)`` float64 arrays of ``(x, y)`` in 0-based pixels. The
readers convert at the boundary: iBUG ``.pts`` are 1-based (with or without the
``version / n_points / { }`` header), menpo ``.ljson`` stores ``(y, x)`` 0-based, dlib XML
parts are 0-based ``(x, y)``.

68-point iBUG indices (0-based): jaw 0–16, brows 17–26, nose 27–35, eyes 36–41 / 42–47,
mouth 48–67.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frogcli.errors import DataError
from frogcli.io.atomic import atomic_path
from frogcli.io.images import images_in

N_POINTS = 68
LANDMARK_SUFFIXES = (".pts", ".ljson")
#: Indices kept by ``--points 66`` (the inner mouth corners 60 and 64 dropped) and
#: ``--points 49`` (also the jaw 0–16 dropped).
POINT_SUBSETS: dict[int, np.ndarray] = {
    68: np.arange(68),
    66: np.array([i for i in range(68) if i not in (60, 64)]),
    49: np.array([i for i in range(17, 68) if i not in (60, 64)]),
}


@dataclass(frozen=True)
class FaceRecord:
    """One annotated face.

    Attributes
    ----------
    image_path : Path
        The image the face is in.
    points : (68, 2) float64
        Landmarks, ``(x, y)`` 0-based pixels.
    annotation : Path, optional
        The file the landmarks came from (``.pts``, ``.ljson`` or dlib XML).
    index : int
        Index of the face among the faces annotated in that image (0 for one face).
    """

    image_path: Path
    points: np.ndarray
    annotation: Path | None = None
    index: int = 0

    @property
    def name(self) -> str:
        """``STEM`` for the first face of an image, ``STEM_2``, ``STEM_3`` … for others."""
        stem = self.image_path.stem
        return stem if self.index == 0 else f"{stem}_{self.index + 1}"


def select_points(points: np.ndarray, n_points: int) -> np.ndarray:
    """The 68, 66 or 49 scored landmarks of a 68-point shape.

    Parameters
    ----------
    points : (68, 2) or (M, 68, 2) float
    n_points : {68, 66, 49}

    Returns
    -------
    (n_points, 2) or (M, n_points, 2) float
    """
    if n_points not in POINT_SUBSETS:
        raise DataError(f"--points {n_points}: choose 68, 66 or 49")
    return np.asarray(points)[..., POINT_SUBSETS[n_points], :]


def landmark_box(points: np.ndarray) -> tuple[float, float, float, float]:
    """The tight bounding box of landmarks.

    Parameters
    ----------
    points : (N, 2) float
        ``(x, y)`` pixels.

    Returns
    -------
    (x, y, w, h) : tuple of float
        Top-left corner and size in pixels.
    """
    pts = np.asarray(points, dtype=np.float64)
    x0, y0 = pts.min(axis=0)
    x1, y1 = pts.max(axis=0)
    return float(x0), float(y0), float(x1 - x0), float(y1 - y0)


def read_landmarks(path: Path) -> np.ndarray:
    """Read a ``.pts`` (iBUG, with or without header) or menpo ``.ljson`` file.

    Parameters
    ----------
    path : Path

    Returns
    -------
    points : (N, 2) float64
        ``(x, y)`` 0-based pixels.

    Raises
    ------
    DataError
        Missing file, unknown suffix, broken header or point line (file and line named),
        or a point count that disagrees with the header.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"landmark file {path} does not exist: check the path")
    suffix = path.suffix.lower()
    if suffix == ".pts":
        return _read_pts(path)
    if suffix == ".ljson":
        return _read_ljson(path)
    raise DataError(f"{path}: landmark files must be .pts or .ljson")


def _read_pts(path: Path) -> np.ndarray:
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except UnicodeDecodeError:
        raise DataError(f"{path} is not a text .pts file: re-export it as iBUG .pts") from None
    # (line number, text) of the non-blank lines
    rows = [(i + 1, line.strip()) for i, line in enumerate(lines) if line.strip()]
    if not rows:
        raise DataError(f"{path} is empty: expected iBUG .pts points")
    expected = close_line = None
    first = rows[0][1].lower()
    if first.startswith("version") or first.startswith("n_points") or first == "{":
        expected, rows, close_line = _parse_pts_header(path, rows)
    points = np.empty((len(rows), 2), dtype=np.float64)
    for k, (lineno, text) in enumerate(rows):
        fields = text.split()
        try:
            if len(fields) != 2:
                raise ValueError
            points[k] = float(fields[0]), float(fields[1])
        except ValueError:
            raise DataError(f"{path} line {lineno}: expected 'x y', got {text!r}: fix the "
                            "point or the header") from None
    if not np.all(np.isfinite(points)):
        raise DataError(f"{path}: a point is not finite: fix the file")
    if expected is not None and len(points) != expected:
        raise DataError(f"{path} line {close_line}: header says n_points {expected} but the "
                        f"points end after {len(points)}: fix the header or the points")
    return points - 1.0


def _parse_pts_header(path: Path, rows: list[tuple[int, str]]
                      ) -> tuple[int | None, list[tuple[int, str]], int]:
    """Split ``version: 1 / n_points: N / { … }`` from the point rows.

    Returns the header's point count (``None`` without ``n_points``), the point rows, and
    the line number of the closing ``}``.
    """
    expected = None
    i = 0
    while i < len(rows) and rows[i][1] != "{":
        lineno, text = rows[i]
        key, sep, value = text.partition(":")
        key = key.strip().lower()
        if not sep or key not in ("version", "n_points"):
            raise DataError(f"{path} line {lineno}: broken .pts header {text!r} (expected "
                            "'version: 1', 'n_points: N' then '{'): fix the header")
        if key == "n_points":
            try:
                expected = int(value.strip())
            except ValueError:
                raise DataError(f"{path} line {lineno}: n_points {value.strip()!r} is not a "
                                "whole number: fix the header") from None
        i += 1
    if i == len(rows):
        raise DataError(f"{path}: the .pts header has no '{{' line: fix the header")
    body = rows[i + 1:]
    if not body or body[-1][1] != "}":
        last = body[-1][0] if body else rows[i][0]
        raise DataError(f"{path} line {last}: the .pts points do not end with '}}': fix the "
                        "file")
    return expected, body[:-1], body[-1][0]


def _read_ljson(path: Path) -> np.ndarray:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        landmarks = doc["landmarks"] if "landmarks" in doc else _ljson_group(doc)["landmarks"]
        yx = np.asarray(landmarks["points"], dtype=np.float64)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path} is not valid JSON ({exc}): re-export it from menpo") from None
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{path} has no landmarks.points list: expected menpo LJSON") from None
    if yx.ndim != 2 or yx.shape[1] != 2:
        raise DataError(f"{path}: landmarks.points must be [y, x] pairs, got shape "
                        f"{yx.shape}")
    # menpo stores (y, x) with 0-based pixels.
    return yx[:, ::-1].copy()


def _ljson_group(doc: dict) -> dict:
    """The landmark group of a version-3 LJSON: the 68-point one, else the first."""
    groups = doc["groups"]
    for group in groups.values():
        if len(group["landmarks"]["points"]) == N_POINTS:
            return group
    return next(iter(groups.values()))


def write_pts(path: Path, points: np.ndarray, force: bool = False) -> None:
    """Write an iBUG ``.pts`` file with its header (1-based coordinates), atomically.

    Parameters
    ----------
    path : Path
    points : (N, 2) float
        ``(x, y)`` 0-based pixels.
    force : bool
        Overwrite an existing file.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must be (N, 2), got {pts.shape}")
    body = "\n".join(f"{x + 1.0:.6f} {y + 1.0:.6f}" for x, y in pts)
    text = f"version: 1\nn_points: {len(pts)}\n{{\n{body}\n}}\n"
    with atomic_path(Path(path), force) as tmp:
        tmp.write_text(text, encoding="utf-8")


def read_dlib_xml(path: Path) -> list[FaceRecord]:
    """Read the faces with 68 parts from a dlib imglab XML file.

    Boxes without parts and boxes marked ``ignore='1'`` are skipped; image paths are
    relative to the XML's folder.

    Parameters
    ----------
    path : Path

    Returns
    -------
    list of FaceRecord
        In file order; ``index`` counts the faces of each image.

    Raises
    ------
    DataError
        Unparseable XML, or a box with parts but not 68 of them (image and part count named).
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise DataError(f"{path} is not readable imglab XML ({exc}): fix or remove it") from None
    records: list[FaceRecord] = []
    for image in root.iter("image"):
        file = image.get("file")
        if not file:
            raise DataError(f"{path}: an <image> has no file attribute: fix the XML")
        image_path = (path.parent / file).resolve()
        index = 0
        for box in image.iter("box"):
            parts = box.findall("part")
            if not parts or box.get("ignore") == "1":
                continue
            if len(parts) != N_POINTS:
                raise DataError(f"{path}: a face in {file} has {len(parts)} parts, expected "
                                f"{N_POINTS}: fix the XML")
            pts = np.full((N_POINTS, 2), np.nan)
            try:
                for part in parts:
                    pts[int(part.get("name", ""))] = float(part.get("x", "")), \
                        float(part.get("y", ""))
            except (ValueError, IndexError):
                raise DataError(f"{path}: a part of a face in {file} has a bad name or "
                                "coordinates (expected name 00..67, numeric x, y)") from None
            if np.isnan(pts).any():
                raise DataError(f"{path}: a face in {file} repeats a part name: fix the XML")
            records.append(FaceRecord(image_path, pts, annotation=path, index=index))
            index += 1
    return records


def is_landmark_xml(path: Path) -> bool:
    """Whether an XML file is a dlib dataset with parts (cheap: reads the start only)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = fh.read(65536)
    except OSError:
        return False
    return "<dataset" in head and "<part " in head


def find_landmark_file(image_path: Path) -> Path | None:
    """The ``.pts`` or ``.ljson`` beside an image (same stem), if any."""
    for suffix in LANDMARK_SUFFIXES:
        candidate = image_path.with_suffix(suffix)
        if candidate.is_file():
            return candidate
    return None


def load_face_set(dirs: list[Path]) -> list[FaceRecord]:
    """All annotated faces in some folders.

    A face is an image with a ``.pts`` / ``.ljson`` of the same stem beside it, or a face with
    parts in a dlib imglab XML found in the folder. An entry of ``dirs`` may also be a text
    file listing image paths (one a line, relative to the list file), e.g. a validation
    split.

    Parameters
    ----------
    dirs : list of Path

    Returns
    -------
    list of FaceRecord
        Sorted by image path then face index (deterministic).

    Raises
    ------
    DataError
        A folder that does not exist, a landmark file with other than 68 points or a broken
        header (file and line named), an image of a list without its landmarks.
    """
    records: list[FaceRecord] = []
    for entry in dirs:
        entry = Path(entry)
        if entry.is_file() and entry.suffix.lower() in (".txt", ".lst"):
            records.extend(_load_list(entry))
            continue
        if not entry.is_dir():
            raise DataError(f"face folder {entry} does not exist: check the path")
        for image_path in images_in(entry):
            annotation = find_landmark_file(image_path)
            if annotation is not None:
                records.append(_record(image_path.resolve(), annotation))
        for xml in sorted(entry.glob("*.xml")):
            if is_landmark_xml(xml):
                records.extend(read_dlib_xml(xml))
    records.sort(key=lambda r: (str(r.image_path), r.index))
    return records


def _load_list(list_path: Path) -> list[FaceRecord]:
    records = []
    for lineno, line in enumerate(list_path.read_text(encoding="utf-8").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        image_path = Path(line)
        if not image_path.is_absolute():
            image_path = list_path.parent / image_path
        annotation = find_landmark_file(image_path)
        if annotation is None:
            raise DataError(f"{list_path} line {lineno}: {image_path} has no .pts or .ljson "
                            "beside it: fix the list")
        records.append(_record(image_path.resolve(), annotation))
    return records


def _record(image_path: Path, annotation: Path) -> FaceRecord:
    points = read_landmarks(annotation)
    if len(points) != N_POINTS:
        raise DataError(f"{annotation}: expected {N_POINTS} points, got {len(points)}: fix "
                        "the file or remove it")
    return FaceRecord(image_path, points, annotation=annotation)


"""MOTChallenge text files: tolerant readers of ground truth and tracker output, a writer.

A MOT line is ``frame, id, x, y, w, h[, conf[, class[, visibility[, ...]]]]``: 1-based frame
number, track id, box in pixels (top-left corner, width, height). Real files differ by
benchmark: MOT15 has 7 columns (``conf`` -1, or 10 with -1 world coordinates), MOT16/17/20
ground truth has 9 (``conf`` 0/1 = ignore/count, ``class``, ``visibility``), tracker outputs
have 10 (``conf`` a score, then -1s). Missing columns read as ``conf`` 1 (counts), ``class``
-1 (unknown) and ``visibility`` NaN. Boxes are kept as they are, also past the image border;
rows with a non-positive width or height are skipped and counted.
"""

from __future__ import annotations

import configparser
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from frogcli.errors import DataError
from frogcli.io.atomic import atomic_path

MIN_COLUMNS = 6
MAX_COLUMNS = 10
MOT_FIELDS = "frame,id,x,y,w,h[,conf,class,visibility]"
_DEFAULTS = [1.0, -1.0, float("nan")]


@dataclass(frozen=True)
class MotFile:
    """The rows of one MOT file, in file order.

    Attributes
    ----------
    path : Path
    frames, ids : (N,) int64
        Frame numbers as written (1-based in MOTChallenge) and ids.
    boxes : (N, 4) float64
        ``[x, y, w, h]`` px.
    conf : (N,) float64
        Ground truth: 0 = ignore, else counts; tracker output: its score.
    classes : (N,) int64
        MOT16/17 class (1 = pedestrian), -1 when the file has no class column.
    visibility : (N,) float64
        Visible share in [0, 1], NaN when absent.
    skipped : int
        Rows left out (non-positive width or height).
    """

    path: Path
    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    conf: np.ndarray
    classes: np.ndarray
    visibility: np.ndarray
    skipped: int = 0

    def __len__(self) -> int:
        return int(self.frames.size)


def read_mot(path: Path, what: str = "MOT file") -> MotFile:
    """Read a MOTChallenge ground-truth or tracker file.

    Parameters
    ----------
    path : Path
    what : str
        What the file is, for messages (e.g. ``"ground truth"``).

    Returns
    -------
    MotFile

    Raises
    ------
    DataError
        The file is missing, a line has fewer than 6 or more than 10 columns or a value that
        is no number, a frame or id is not an integer, or an id occurs twice in one frame.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{what} {path} does not exist: check the path")
    rows: list[list[float]] = []
    skipped = 0
    with open(path, encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, 1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            fields = [f.strip() for f in text.replace(";", ",").split(",")]
            while fields and fields[-1] == "":
                fields.pop()
            if not MIN_COLUMNS <= len(fields) <= MAX_COLUMNS:
                raise DataError(f"{path} line {number}: {len(fields)} columns, expected "
                                f"{MIN_COLUMNS}-{MAX_COLUMNS} ({MOT_FIELDS}): write it in "
                                "MOTChallenge format")
            try:
                values = [float(f) for f in fields]
            except ValueError:
                raise DataError(f"{path} line {number}: {text[:60]!r} holds a value that is "
                                f"no number: write {MOT_FIELDS} as numbers") from None
            if not all(np.isfinite(values[:6])) or any(v != round(v) for v in values[:2]):
                raise DataError(f"{path} line {number}: frame and id must be integers and the "
                                f"box finite, got {text[:60]!r}")
            if values[4] <= 0 or values[5] <= 0:
                skipped += 1
                continue
            # Columns a file leaves out: conf 1 (counts), class -1 (unknown), visibility NaN.
            rows.append((values + _DEFAULTS[len(values) - 6:])[:9])
    table = np.array(rows, np.float64).reshape(-1, 9)
    mot = MotFile(path, table[:, 0].astype(np.int64), table[:, 1].astype(np.int64),
                  table[:, 2:6].copy(), table[:, 6].copy(), table[:, 7].astype(np.int64),
                  table[:, 8].copy(), skipped)
    _check_unique_ids(mot)
    return mot


def _check_unique_ids(mot: MotFile) -> None:
    if len(mot) == 0:
        return
    pairs = np.stack([mot.frames, mot.ids], axis=1)
    unique, counts = np.unique(pairs, axis=0, return_counts=True)
    if np.any(counts > 1):
        frame, ident = unique[np.argmax(counts > 1)]
        raise DataError(f"{mot.path}: id {ident} occurs twice in frame {frame}: an id may "
                        "appear once per frame")


def write_mot(path: Path, rows: list[tuple], force: bool = False) -> None:
    """Write tracker output ``frame,id,x,y,w,h,conf,-1,-1,-1``, sorted by frame then id.

    Parameters
    ----------
    path : Path
    rows : list of (frame, id, x, y, w, h, conf)
        Box in px, conf a score.
    force : bool
        Replace an existing file.
    """
    ordered = sorted(rows, key=lambda r: (int(r[0]), int(r[1])))
    with atomic_path(Path(path), force) as tmp, open(tmp, "w") as fh:
        for frame, ident, x, y, w, h, conf in ordered:
            fh.write(f"{int(frame)},{int(ident)},{x:.2f},{y:.2f},{w:.2f},{h:.2f},"
                     f"{conf:.4f},-1,-1,-1\n")


def read_seqinfo(path: Path) -> dict[str, str]:
    """The ``[Sequence]`` section of a ``seqinfo.ini`` (empty when there is none).

    Raises
    ------
    DataError
        The file is not an INI file.
    """
    path = Path(path)
    if not path.is_file():
        return {}
    parser = configparser.ConfigParser()
    try:
        parser.read(path, encoding="utf-8")
    except configparser.Error as err:
        raise DataError(f"{path} is no INI file ({str(err).splitlines()[0]}): write "
                        "[Sequence] with name=, imDir=, seqLength=") from None
    return dict(parser["Sequence"]) if parser.has_section("Sequence") else {}

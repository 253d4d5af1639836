"""The output folder of ``frog run``: ``detections.jsonl``, ``tracks.txt``, ``run.json``.

The folder is written as a temporary sibling and renamed when the run ends, so ``OUT``
appears whole or not at all; an existing non-empty ``OUT`` is replaced only with ``force``.
``detections.jsonl`` holds one JSON object per input frame (its schema ships as
``frogcli/resources/schemas/detections.schema.json``); ``tracks.txt`` the confirmed tracks
in MOTChallenge format (``frame, id, x, y, w, h, conf, -1, -1, -1``).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import IO, Any

from frogcli.io.atomic import check_dir_writable

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "resources" / "schemas" / (
    "detections.schema.json")


def detections_schema() -> dict[str, Any]:
    """The JSON Schema of one line of ``detections.jsonl``."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _round(value: Any, digits: int = 4) -> Any:
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, list):
        return [_round(v, digits) for v in value]
    if isinstance(value, dict):
        return {k: (_round(v, 7) if k == "orientation_pdf" else _round(v, digits))
                for k, v in value.items()}
    return value


def record_json(record: dict[str, Any]) -> str:
    """One line of ``detections.jsonl`` (floats rounded: 4 digits, the pdf 7)."""
    return json.dumps(_round(record), separators=(",", ":"), allow_nan=False)


def mot_lines(record: dict[str, Any]) -> list[str]:
    """``tracks.txt`` lines of a record's tracks (MOTChallenge, 10 columns)."""
    lines = []
    for track in sorted(record.get("tracks", []), key=lambda t: t["id"]):
        x, y, w, h = track["box"]
        lines.append(f"{record['frame_number']},{track['id']},{x:.2f},{y:.2f},{w:.2f},{h:.2f},"
                     f"{track['probability']:.4f},-1,-1,-1")
    return lines


class RunOutputs:
    """Writes a run's folder as it goes; :meth:`finish` renames it into place.

    Parameters
    ----------
    out : Path
        The output folder.
    force : bool
        Replace an existing non-empty folder.

    Attributes
    ----------
    tmp : Path
        The folder being written (annotated frames go to ``tmp / "frames"``).
    """

    def __init__(self, out: Path, force: bool = False) -> None:
        self.out = Path(out)
        self.force = force
        check_dir_writable(self.out, force)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".tmp",
                                         dir=self.out.parent))
        self._detections: IO[str] = open(self.tmp / "detections.jsonl", "w",
                                         encoding="utf-8")
        self._tracks: IO[str] = open(self.tmp / "tracks.txt", "w",
                                     encoding="utf-8")
        self.closed = False

    def write(self, record: dict[str, Any]) -> None:
        """Append one frame's record and its confirmed tracks."""
        self._detections.write(record_json(record) + "\n")
        for line in mot_lines(record):
            self._tracks.write(line + "\n")

    def frames_dir(self) -> Path:
        """``frames/`` inside the folder being written (made on first use)."""
        path = self.tmp / "frames"
        path.mkdir(exist_ok=True)
        return path

    def finish(self, summary: dict[str, Any]) -> Path:
        """Write ``run.json``, close the files and move the folder to ``out``."""
        self._close()
        (self.tmp / "run.json").write_text(json.dumps(summary, indent=2, default=str) + "\n",
                                           encoding="utf-8")
        mask = os.umask(0o022)
        os.umask(mask)
        os.chmod(self.tmp, 0o777 & ~mask)
        if self.out.exists():
            # Only reached with force (checked at the start): the old folder goes only now,
            # when the new one is complete.
            old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".old",
                                        dir=self.out.parent))
            os.replace(self.out, old / "out")
            os.replace(self.tmp, self.out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.tmp, self.out)
        return self.out

    def abort(self) -> None:
        """Close the files and remove the folder being written."""
        self._close()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def _close(self) -> None:
        if not self.closed:
            self._detections.close()
            self._tracks.close()
            self.closed = True

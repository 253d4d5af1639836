"""Ground-plane files (``ground.yaml``) and floor-marker files (``markers.yaml``).

``ground.yaml`` says what it is (``frog_format: ground-plane``) and holds the plane
``n · X = d`` in the rectified left camera frame (metres), the camera height, pitch and roll
(degrees), the rectified camera it belongs to, how it was found and the fit's quality.

``markers.yaml`` lists floor markers in the rectified left image::

    markers:
      - {u: 412.5, v: 630.0, x: 0.0, y: 2.0}   # with its floor position (m): a pose fit
      - {u: 700.0, v: 655.0}                   # only "on the floor": triangulated

When every marker has ``x`` and ``y`` the plane comes from the planar pose (at least 4);
otherwise all markers are triangulated from the disparity (at least 3).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from frogcli import __version__
from frogcli.errors import ArtefactError, DataError
from frogcli.geometry.ground import GroundCamera, GroundPlane
from frogcli.io.atomic import atomic_path

GROUND_FORMAT = "ground-plane"
GROUND_FORMAT_VERSION = 1
_FIX = "re-create it with frog ground-plane"


def ground_to_dict(plane: GroundPlane, provenance: dict[str, Any] | None = None
                   ) -> dict[str, Any]:
    """The YAML content of a ground plane (plain Python types)."""
    cam = plane.camera
    return {
        "frog_format": GROUND_FORMAT,
        "frog_format_version": GROUND_FORMAT_VERSION,
        "frog_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "frame": "rectified left camera: x right, y down, z forward, metres",
        "normal": [float(x) for x in plane.normal],
        "d": float(plane.d),
        "camera_height_m": plane.camera_height,
        "pitch_deg": float(np.degrees(plane.pitch)),
        "roll_deg": float(np.degrees(plane.roll)),
        "camera": {"focal_px": cam.focal_px, "cx": cam.cx, "cy": cam.cy,
                   "baseline_m": cam.baseline_m, "width": cam.width, "height": cam.height},
        "source": plane.source,
        "stats": {k: (float(v) if isinstance(v, float | np.floating) else v)
                  for k, v in plane.stats.items()},
        "provenance": provenance or {},
    }


def write_ground(path: Path, plane: GroundPlane, force: bool = False,
                 provenance: dict[str, Any] | None = None) -> None:
    """Write ``plane`` as YAML, atomically (never over an existing file without ``force``)."""
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise DataError(f"ground output {path}: use a .yaml or .yml file name")
    text = yaml.safe_dump(ground_to_dict(plane, provenance), sort_keys=False)
    with atomic_path(path, force) as tmp:
        tmp.write_text(text, encoding="utf-8")


def read_ground(path: Path) -> GroundPlane:
    """Read a ``ground.yaml`` written by :func:`write_ground`.

    Raises
    ------
    DataError, ArtefactError
        Missing file, wrong format or version, missing keys.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"ground file {path} does not exist: run frog ground-plane first")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        raise ArtefactError(f"{path} is not valid YAML: {_FIX}") from None
    if not isinstance(data, dict) or data.get("frog_format") != GROUND_FORMAT:
        raise ArtefactError(f"{path} is not a ground-plane file (frog_format "
                            f"{data.get('frog_format') if isinstance(data, dict) else None!r}): "
                            f"{_FIX}")
    version = data.get("frog_format_version")
    if not isinstance(version, int) or version > GROUND_FORMAT_VERSION:
        raise ArtefactError(f"{path} has ground-plane format version {version}, this frog "
                            f"reads up to {GROUND_FORMAT_VERSION}: upgrade frog or {_FIX}")
    try:
        cam = data["camera"]
        camera = GroundCamera(float(cam["focal_px"]), float(cam["cx"]), float(cam["cy"]),
                              float(cam["baseline_m"]), int(cam["width"]), int(cam["height"]))
        normal = np.asarray(data["normal"], np.float64)
        d = float(data["d"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtefactError(f"{path} lacks or mangles key {exc}: {_FIX}") from None
    if normal.shape != (3,):
        raise ArtefactError(f"{path}: normal must have 3 values, got {normal.size}: {_FIX}")
    return GroundPlane(normal, d, camera, str(data.get("source", "")),
                       dict(data.get("stats") or {}))


@dataclass(frozen=True)
class Markers:
    """Floor markers: ``image`` (N, 2) px in the rectified left image, ``floor`` (N, 2) m or
    ``None`` when only their being on the floor is known."""

    image: np.ndarray
    floor: np.ndarray | None


def read_markers(path: Path) -> Markers:
    """Read ``markers.yaml`` (see the module docstring).

    Raises
    ------
    DataError
        Missing file, no markers, or a marker without ``u``/``v``.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"markers file {path} does not exist: check --markers")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        raise DataError(f"markers file {path} is not valid YAML: see frog ground-plane "
                        "--help for the format") from None
    items = data.get("markers") if isinstance(data, dict) else None
    if not isinstance(items, list) or not items:
        raise DataError(f"markers file {path} has no 'markers:' list: see frog ground-plane "
                        "--help for the format")
    image, floor = [], []
    for i, item in enumerate(items):
        try:
            image.append((float(item["u"]), float(item["v"])))
        except (KeyError, TypeError, ValueError):
            raise DataError(f"marker {i} in {path} needs numbers u and v (rectified left "
                            "image px)") from None
        has = isinstance(item, dict) and "x" in item and "y" in item
        floor.append((float(item["x"]), float(item["y"])) if has else None)
    positioned = all(f is not None for f in floor)
    return Markers(np.asarray(image, np.float64),
                   np.asarray(floor, np.float64) if positioned else None)

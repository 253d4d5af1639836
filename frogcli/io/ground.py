"""Ground-plane files (``ground.yaml``) and floor-marker files (``markers.yaml``).

``ground.yaml`` says what it is (``frog_format: ground-plane``) and holds the plane
``n · X = d`` in the rectified left camera frame (metres), the camera height, pitch and roll
(degrees), the rectified camera it belongs to (``camera``), how it was found and the fit's
quality. The plane of a single camera is expressed in its ideal pinhole camera (``camera``,
``baseline_m: 0``); its ``lens`` section holds the raw camera (``model``, ``distortion``,
``K``, ``D``, ``image_width``, ``image_height``, ``alpha``) whose pinhole camera ``camera``
is, so that the raw input image maps to where the plane lives. Format version 2 added
``lens``; a version 1 file is refused (re-create it).

``markers.yaml`` lists floor markers in the rectified left image of a rig, or in the raw
(distorted) input image of a single camera (``frog ground-plane --camera``)::

    markers:
      - {u: 412.5, v: 630.0, x: 0.0, y: 2.0}   # with its floor position (m): a pose fit
      - {u: 700.0, v: 655.0}                   # only "on the floor": triangulated

When every marker has ``x`` and ``y`` the plane comes from the planar pose (at least 4);
otherwise all markers are triangulated from the disparity (at least 3; a rig only).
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
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.ground import GroundCamera, GroundPlane
from frogcli.geometry.rig import DISTORTIONS
from frogcli.io.atomic import atomic_path

GROUND_FORMAT = "ground-plane"
# 2: the optional ``lens`` section of a single camera.
GROUND_FORMAT_VERSION = 2
_FIX = "re-create it with frog ground-plane"


def ground_to_dict(plane: GroundPlane, provenance: dict[str, Any] | None = None
                   ) -> dict[str, Any]:
    """The YAML content of a ground plane (plain Python types)."""
    cam = plane.camera
    frame = ("rectified left camera" if plane.lens is None
             else "pinhole camera of the undistorted image")
    data = {
        "frog_format": GROUND_FORMAT,
        "frog_format_version": GROUND_FORMAT_VERSION,
        "frog_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "frame": f"{frame}: x right, y down, z forward, metres",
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
    if plane.lens is not None:
        lens = plane.lens
        data["lens"] = {"model": lens.model, "distortion": lens.distortion,
                        "K": np.asarray(lens.K, np.float64).tolist(),
                        "D": [float(x) for x in lens.D], "image_width": lens.width,
                        "image_height": lens.height, "alpha": float(lens.alpha)}
    return data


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
    if version != GROUND_FORMAT_VERSION:
        newer = isinstance(version, int) and version > GROUND_FORMAT_VERSION
        raise ArtefactError(f"{path} has ground-plane format version {version}, this frog "
                            f"reads version {GROUND_FORMAT_VERSION}: "
                            f"{'upgrade frog or ' if newer else ''}{_FIX}")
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
    lens = None if data.get("lens") is None else _read_lens(path, data["lens"], camera)
    return GroundPlane(normal, d, camera, str(data.get("source", "")),
                       dict(data.get("stats") or {}), lens)


def _read_lens(path: Path, lens: Any, camera: GroundCamera) -> MonoCamera:
    """The ``lens`` section: the raw camera whose pinhole camera is the plane's ``camera``."""
    try:
        distortion = str(lens["distortion"])
        K = np.asarray(lens["K"], np.float64)
        D = np.asarray(lens["D"], np.float64).ravel()
        size = (int(lens["image_width"]), int(lens["image_height"]))
        alpha = float(lens.get("alpha", 0.0))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ArtefactError(f"{path}: the lens section lacks or mangles {exc}: {_FIX}"
                            ) from None
    if distortion not in DISTORTIONS:
        raise ArtefactError(f"{path}: unknown lens distortion {distortion!r}: {_FIX}")
    model, n = DISTORTIONS[distortion]
    if K.shape != (3, 3) or D.size != n:
        raise ArtefactError(f"{path}: the lens needs K 3x3 and {n} coefficients D for "
                            f"{distortion}, got {K.size} and {D.size} values: {_FIX}")
    if size != (camera.width, camera.height) or camera.baseline_m != 0:
        raise ArtefactError(f"{path}: the lens ({size[0]}x{size[1]}) does not match its "
                            f"pinhole camera ({camera.width}x{camera.height}, baseline "
                            f"{camera.baseline_m:g} m): {_FIX}")
    return MonoCamera(model=model, distortion=distortion, K=K, D=D, image_size=size,
                      pinhole=camera, alpha=alpha)


@dataclass(frozen=True)
class Markers:
    """Floor markers: ``image`` (N, 2) px in the rectified left image (a rig) or the raw image
    (a single camera), ``floor`` (N, 2) m or ``None`` when only their being on the floor is
    known."""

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
            raise DataError(f"marker {i} in {path} needs numbers u and v (image px)"
                            ) from None
        has = isinstance(item, dict) and "x" in item and "y" in item
        floor.append((float(item["x"]), float(item["y"])) if has else None)
    positioned = all(f is not None for f in floor)
    return Markers(np.asarray(image, np.float64),
                   np.asarray(floor, np.float64) if positioned else None)

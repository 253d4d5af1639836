"""Camera files (``camera.yaml``): one calibrated camera as OpenCV FileStorage YAML/XML.

The keys are the ones OpenCV users expect: ``K`` (3x3), ``D`` (1xn), ``image_width``,
``image_height``, plus ``frog_format: camera``, ``frog_format_version``, ``model``,
``distortion``, the pinhole camera ``P`` (3x3, square pixels) and ``alpha``, and the
calibration's ``rms``, ``views_used``, ``views_rejected``, ``board`` and ``square_size``.

The reader also takes the files others write for one camera: OpenCV's calibration sample
(FileStorage with ``camera_matrix``, ``distortion_coefficients`` and ``fisheye_model``) and
ROS ``camera_info`` YAML (``camera_matrix: {rows, cols, data}``, ``distortion_model``); their
pinhole camera is chosen as frog chooses it (:func:`frogcli.geometry.calibration.
pinhole_camera` at ``alpha`` 0), ROS's ``projection_matrix`` is not used.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from frogcli import __version__
from frogcli.errors import ArtefactError, DataError
from frogcli.geometry.calibration import pinhole_camera
from frogcli.geometry.camera import MonoCamera
from frogcli.geometry.ground import GroundCamera
from frogcli.geometry.rig import DISTORTIONS
from frogcli.io.atomic import atomic_path
from frogcli.io.filestorage import read_file_storage

CAMERA_FORMAT = "camera"
CAMERA_FORMAT_VERSION = 1
_FIX = "re-create it with frog calibrate --mono-dir"
# Distortion names of ROS camera_info and of other tools, to frog's.
_DISTORTION_ALIASES = {"plumb_bob": "plumb_bob", "rational_polynomial": "rational",
                       "rational": "rational", "equidistant": "equidistant",
                       "fisheye": "equidistant"}


def write_camera(path: Path, camera: MonoCamera, force: bool = False) -> None:
    """Write ``camera`` as FileStorage YAML/XML (by the suffix), atomically.

    Raises
    ------
    DataError
        Not a .yaml, .yml or .xml file name.
    OutputExistsError
        ``path`` exists and ``force`` is false.
    """
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml", ".xml"):
        raise DataError(f"camera output {path}: use a .yaml, .yml or .xml file name")
    with atomic_path(path, force) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        fs.write("frog_format", CAMERA_FORMAT)
        fs.write("frog_format_version", CAMERA_FORMAT_VERSION)
        fs.write("frog_version", __version__)
        fs.write("model", camera.model)
        fs.write("distortion", camera.distortion)
        fs.write("image_width", camera.width)
        fs.write("image_height", camera.height)
        fs.write("K", np.asarray(camera.K, np.float64))
        fs.write("D", np.asarray(camera.D, np.float64).reshape(1, -1))
        fs.write("P", camera.pinhole.K)
        fs.write("alpha", float(camera.alpha))
        fs.write("rms", float(camera.rms))
        fs.write("per_view_rms", np.asarray(camera.per_view_rms, np.float64).reshape(-1, 1))
        for key in ("views_used", "views_rejected"):
            fs.startWriteStruct(key, cv2.FILE_NODE_SEQ)
            for name in getattr(camera, key):
                fs.write("", str(name))
            fs.endWriteStruct()
        fs.write("board", f"{camera.board[0]}x{camera.board[1]}")
        fs.write("square_size", float(camera.square_size))
        fs.write("corner_refinement", camera.corner_refinement)
        fs.release()


def read_camera(path: Path) -> MonoCamera:
    """Read a camera file: frog's, OpenCV's calibration sample's, or ROS ``camera_info``.

    Raises
    ------
    DataError, ArtefactError
        Missing or unreadable file, another frog format, missing keys, wrong shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"camera file {path} does not exist: run frog calibrate --mono-dir "
                        "first or fix --camera")
    head = path.read_bytes()[:64].lstrip()
    values = (_file_storage_values(path) if head.startswith((b"%YAML", b"<?xml"))
              else _plain_yaml_values(path))
    fmt = values.get("frog_format")
    if fmt is not None and fmt != CAMERA_FORMAT:
        raise ArtefactError(f"{path} is a frog {fmt!r} file, not a camera: pass a camera.yaml "
                            "from frog calibrate --mono-dir")
    version = values.get("frog_format_version", CAMERA_FORMAT_VERSION if fmt is None else None)
    if version != CAMERA_FORMAT_VERSION:
        raise ArtefactError(f"{path} has camera format version {version}, this frog reads "
                            f"version {CAMERA_FORMAT_VERSION}: {_FIX}")
    return _from_values(path, values)


def _file_storage_values(path: Path) -> dict[str, Any]:
    values = read_file_storage(path)
    if values is None:
        raise DataError(f"camera file {path} is not an OpenCV YAML/XML file: {_FIX}")
    return values


def _plain_yaml_values(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        raise DataError(f"camera file {path} is neither OpenCV FileStorage nor plain YAML: "
                        f"{_FIX}") from None
    if not isinstance(data, dict):
        raise DataError(f"camera file {path} holds no keys: {_FIX}")
    values = dict(data)
    for key, value in data.items():
        # ROS writes matrices as {rows, cols, data}.
        if isinstance(value, dict) and "data" in value:
            values[key] = np.asarray(value["data"], np.float64).reshape(
                int(value.get("rows", 1)), -1)
    return values


def _from_values(path: Path, values: dict[str, Any]) -> MonoCamera:
    def first(*keys: str) -> Any:
        for key in keys:
            if values.get(key) is not None:
                return values[key]
        raise DataError(f"camera file {path} lacks key '{keys[0]}' (or {', '.join(keys[1:])}):"
                        f" {_FIX}")

    try:
        K = np.asarray(first("K", "camera_matrix"), np.float64)
        D = np.asarray(first("D", "distortion_coefficients"), np.float64).ravel()
        size = (int(first("image_width")), int(first("image_height")))
    except (TypeError, ValueError):
        raise DataError(f"camera file {path} has a malformed K, D or image size: {_FIX}"
                        ) from None
    if K.size != 9:
        raise DataError(f"camera file {path}: K should be 3x3, got {K.size} values: {_FIX}")
    K = K.reshape(3, 3)
    distortion = _distortion(path, values, D)
    expected = DISTORTIONS[distortion][1]
    if distortion == "plumb_bob" and D.size == 4:
        D = np.concatenate([D, [0.0]])  # (k1, k2, p1, p2) without k3
    if D.size != expected:
        raise DataError(f"camera file {path}: the {distortion} lens has {expected} distortion "
                        f"coefficients, D has {D.size}: {_FIX}")
    alpha = float(values.get("alpha", 0.0))
    P = values.get("P")
    if P is None:
        pinhole = pinhole_camera(distortion, K, D, size, alpha)
    else:
        P = np.asarray(P, np.float64).reshape(3, 3)
        if not np.isclose(P[0, 0], P[1, 1], rtol=1e-9):
            raise DataError(f"camera file {path}: the pinhole camera P must have square "
                            f"pixels (fx {P[0, 0]:.6g} != fy {P[1, 1]:.6g}): {_FIX}")
        pinhole = GroundCamera(float(P[0, 0]), float(P[0, 2]), float(P[1, 2]), 0.0, *size)
    board = str(values.get("board", "0x0"))
    cols, _, rows = board.partition("x")
    per_view = values.get("per_view_rms")

    def names(key: str) -> tuple[str, ...]:
        raw = values.get(key)
        return () if raw is None else tuple(str(v) for v in raw)

    return MonoCamera(
        model=DISTORTIONS[distortion][0], distortion=distortion, K=K, D=D, image_size=size,
        pinhole=pinhole, alpha=alpha,
        rms=float(values.get("rms", values.get("avg_reprojection_error", float("nan")))),
        per_view_rms=np.zeros(0) if per_view is None else np.asarray(per_view, float).ravel(),
        views_used=names("views_used"), views_rejected=names("views_rejected"),
        board=(int(cols or 0), int(rows or 0)),
        square_size=float(values.get("square_size", 1.0)),
        corner_refinement=str(values.get("corner_refinement", "detector")))


def _distortion(path: Path, values: dict[str, Any], D: np.ndarray) -> str:
    """The lens model a file names (frog, ROS, OpenCV's sample), else the one D's size says."""
    named = values.get("distortion", values.get("distortion_model"))
    if named is not None:
        if str(named) not in _DISTORTION_ALIASES:
            raise DataError(f"camera file {path}: unknown distortion {named!r} (expected "
                            f"{', '.join(sorted(_DISTORTION_ALIASES))}): {_FIX}")
        return _DISTORTION_ALIASES[str(named)]
    if values.get("model") == "fisheye" or int(values.get("fisheye_model", 0) or 0):
        return "equidistant"
    return "rational" if D.size == 8 else "plumb_bob"

"""Rig files: OpenCV FileStorage YAML (``.yaml``/``.yml``/``.xml``) or an HDF5 artefact (``.h5``).

The YAML keys are the ones OpenCV users expect (``K1``, ``D1``, ``R``, ``T``, ``R1``, ``P1``,
``Q``, ...) so that ``cv2.FileStorage`` reads a frog rig directly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from frogcli import __version__
from frogcli.errors import DataError
from frogcli.geometry.rig import CAMERA_MODELS, DISTORTIONS, StereoRig
from frogcli.io.artefacts import Artefact, read_artefact, write_artefact
from frogcli.io.atomic import atomic_path
from frogcli.io.filestorage import read_file_storage

RIG_FORMAT = "stereo-rig"
RIG_FORMAT_VERSION = 1
_MATRICES = {"K1": (3, 3), "K2": (3, 3), "R": (3, 3), "T": (3,), "E": (3, 3), "F": (3, 3),
             "R1": (3, 3), "R2": (3, 3), "P1": (3, 4), "P2": (3, 4), "Q": (4, 4)}
_FIX = "re-create it with frog calibrate"


def write_rig(path: Path, rig: StereoRig, force: bool = False) -> None:
    """Write ``rig`` as FileStorage YAML/XML, or as an HDF5 artefact when ``path`` ends in .h5.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.
    """
    path = Path(path)
    if path.suffix.lower() in (".h5", ".hdf5"):
        write_artefact(path, _to_artefact(rig), force)
        return
    if path.suffix.lower() not in (".yaml", ".yml", ".xml"):
        raise DataError(f"rig output {path}: use a .yaml, .yml, .xml or .h5 file name")
    with atomic_path(path, force) as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        fs.write("frog_format", RIG_FORMAT)
        fs.write("frog_format_version", RIG_FORMAT_VERSION)
        fs.write("frog_version", __version__)
        fs.write("model", rig.model)
        fs.write("distortion", rig.distortion)
        fs.write("image_width", int(rig.width))
        fs.write("image_height", int(rig.height))
        fs.write("K1", rig.K1)
        fs.write("D1", np.asarray(rig.D1, np.float64).reshape(1, -1))
        fs.write("K2", rig.K2)
        fs.write("D2", np.asarray(rig.D2, np.float64).reshape(1, -1))
        for key in ("R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q"):
            value = np.asarray(getattr(rig, key), np.float64)
            fs.write(key, value.reshape(3, 1) if key == "T" else value)
        fs.write("valid_roi1", np.asarray(rig.roi1, np.int32).reshape(1, 4))
        fs.write("valid_roi2", np.asarray(rig.roi2, np.int32).reshape(1, 4))
        fs.write("alpha", float(rig.alpha))
        fs.write("rms_stereo", float(rig.rms_stereo))
        fs.write("rectified_dy_rms", float(rig.rectified_dy_rms))
        fs.write("baseline", rig.baseline)
        fs.write("per_view_rms", np.asarray(rig.per_view_rms, np.float64).reshape(-1, 1))
        for key in ("views_used", "views_rejected"):
            fs.startWriteStruct(key, cv2.FILE_NODE_SEQ)
            for name in getattr(rig, key):
                fs.write("", str(name))
            fs.endWriteStruct()
        fs.write("board", f"{rig.board[0]}x{rig.board[1]}")
        fs.write("square_size", float(rig.square_size))
        fs.write("corner_refinement", rig.corner_refinement)
        fs.release()


def read_rig(path: Path) -> StereoRig:
    """Read a rig written by :func:`write_rig` (YAML/XML FileStorage or HDF5 artefact).

    Raises
    ------
    DataError, ArtefactError
        Missing file, missing key, wrong matrix shape.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"rig file {path} does not exist: run frog calibrate first or fix --rig")
    if path.suffix.lower() in (".h5", ".hdf5"):
        art = read_artefact(path, RIG_FORMAT, RIG_FORMAT_VERSION, hint=_FIX,
                            min_version=RIG_FORMAT_VERSION)
        values = dict(art.arrays)
        values.update(art.attrs)
        return _from_values(path, values)
    values = read_file_storage(path)
    if values is None:
        raise DataError(f"rig file {path} is not an OpenCV YAML/XML file: {_FIX}")
    return _from_values(path, values)


def _from_values(path: Path, values: dict[str, Any]) -> StereoRig:
    def need(key: str) -> Any:
        if key not in values or values[key] is None:
            raise DataError(f"rig file {path} lacks key '{key}': {_FIX}")
        return values[key]

    mats = {}
    for key, shape in _MATRICES.items():
        arr = np.asarray(need(key), dtype=np.float64)
        if arr.size != int(np.prod(shape)):
            raise DataError(f"rig file {path}: '{key}' should be {shape}, got {arr.shape}: {_FIX}")
        mats[key] = arr.reshape(shape)
    model = str(values.get("model", "pinhole"))
    if model not in CAMERA_MODELS:
        raise DataError(f"rig file {path}: unknown model '{model}' (expected "
                        f"{' or '.join(CAMERA_MODELS)}): {_FIX}")
    d1 = np.asarray(need("D1"), np.float64).ravel()
    d2 = np.asarray(need("D2"), np.float64).ravel()
    default_distortion = "equidistant" if model == "fisheye" else (
        "rational" if d1.size >= 8 else "plumb_bob")
    distortion = str(values.get("distortion", default_distortion))
    if distortion not in DISTORTIONS:
        raise DataError(f"rig file {path}: unknown distortion '{distortion}': {_FIX}")
    board = str(values.get("board", "0x0"))
    cols, _, rows = board.partition("x")

    def roi(key: str) -> tuple[int, int, int, int]:
        arr = values.get(key)
        if arr is None:
            return (0, 0, 0, 0)
        flat = np.asarray(arr).astype(int).ravel()
        return (int(flat[0]), int(flat[1]), int(flat[2]), int(flat[3]))

    def names(key: str) -> tuple[str, ...]:
        raw = values.get(key)
        if raw is None:
            return ()
        return tuple(str(v) for v in np.asarray(raw, dtype=object).ravel())

    per_view = values.get("per_view_rms")
    return StereoRig(
        model=model, distortion=distortion,
        image_size=(int(need("image_width")), int(need("image_height"))),
        D1=d1, D2=d2, **mats,
        roi1=roi("valid_roi1"), roi2=roi("valid_roi2"),
        alpha=float(values.get("alpha", 0.0)),
        rms_stereo=float(values.get("rms_stereo", float("nan"))),
        rectified_dy_rms=float(values.get("rectified_dy_rms", float("nan"))),
        per_view_rms=np.zeros(0) if per_view is None else np.asarray(per_view, float).ravel(),
        views_used=names("views_used"), views_rejected=names("views_rejected"),
        board=(int(cols or 0), int(rows or 0)),
        square_size=float(values.get("square_size", 1.0)),
        corner_refinement=str(values.get("corner_refinement", "subpix:0.25")),
    )


def _to_artefact(rig: StereoRig) -> Artefact:
    arrays = {key: np.asarray(getattr(rig, key), np.float64) for key in _MATRICES}
    arrays.update(D1=np.asarray(rig.D1, np.float64), D2=np.asarray(rig.D2, np.float64),
                  per_view_rms=np.asarray(rig.per_view_rms, np.float64),
                  valid_roi1=np.asarray(rig.roi1, np.int32),
                  valid_roi2=np.asarray(rig.roi2, np.int32),
                  views_used=np.asarray(rig.views_used, dtype=object),
                  views_rejected=np.asarray(rig.views_rejected, dtype=object))
    units = {k: "px" for k in ("K1", "K2", "P1", "P2", "F", "per_view_rms")}
    units.update(T="square units", valid_roi1="px", valid_roi2="px")
    attrs = {"model": rig.model, "distortion": rig.distortion, "image_width": rig.width,
             "image_height": rig.height, "alpha": rig.alpha, "rms_stereo": rig.rms_stereo,
             "rectified_dy_rms": rig.rectified_dy_rms, "baseline": rig.baseline,
             "board": f"{rig.board[0]}x{rig.board[1]}", "square_size": rig.square_size,
             "corner_refinement": rig.corner_refinement}
    metrics = {"rms_stereo": rig.rms_stereo, "rectified_dy_rms": rig.rectified_dy_rms,
               "views_used": len(rig.views_used), "views_rejected": len(rig.views_rejected)}
    return Artefact(format=RIG_FORMAT, format_version=RIG_FORMAT_VERSION, arrays=arrays,
                    attrs=attrs, units=units, metrics=metrics)

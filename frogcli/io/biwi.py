"""Biwi Kinect Head Pose formats: depth frames, head poses, depth intrinsics.

A Biwi sequence folder holds, per frame ``NNNNN``:

``frame_NNNNN_depth.bin``
    int32 width, int32 height, then runs until width × height pixels are filled: int32
    ``empty`` (that many pixels without depth), int32 ``full``, ``full`` × int16 depth (mm),
    row-major, little-endian. 0 = no depth.
``frame_NNNNN_pose.txt``
    the head rotation, 3 rows of 3 numbers, a blank line, the head centre ``x y z`` (mm) in
    the depth camera's frame (x right, y down, z forward).
``frame_NNNNN_pose.bin``
    the layout of the frames shipped with Fanelli's code: 6 float32, head centre x, y, z (mm)
    then pitch, yaw, roll (degrees).

and once ``depth.cal``: the 3×3 intrinsics, a blank line, 4 distortion coefficients, the 3×3
rotation and the translation to the RGB camera, and the image size ``width height``.

Depth images may also be 16-bit PNGs (mm, 0 = no depth) beside an intrinsics YAML
(``fx, fy, cx, cy, width, height``), which is what ``frog headpose DEPTH_PNG --intrinsics``
reads.

Angle convention (the one of Fanelli's code and of the Biwi annotations, used as stored, not
transposed): the rotation maps head coordinates to camera coordinates and is
``R = Rz(roll) @ Ry(yaw) @ Rx(pitch)`` — pitch about x first, then yaw about y, then roll
about z. Hence, with ``R`` read row by row::

    pitch = atan2(R21, R22),  yaw = atan2(-R20, hypot(R21, R22)),  roll = atan2(R10, R00)

With all three zero the face looks at the camera (the template's nose points to -z).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from frogcli.errors import DataError
from frogcli.io.atomic import atomic_path

#: Tolerance of ``|R^T R - I|`` (max abs) for a pose matrix: Biwi prints 6-8 digits.
ROTATION_TOLERANCE = 1e-3
_FRAME_RE = re.compile(r"frame_(\d+)_(depth\.bin|depth\.png|pose\.txt|pose\.bin)$")


@dataclass(frozen=True)
class DepthIntrinsics:
    """Pinhole intrinsics of a depth camera.

    Attributes
    ----------
    fx, fy, cx, cy : float
        Focal lengths and principal point (px; pixel centres at integers).
    width, height : int
        Image size (px).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


#: The Kinect of the Biwi database (``depth.cal`` of Fanelli's frames).
KINECT = DepthIntrinsics(575.816, 575.816, 320.0, 240.0, 640, 480)


@dataclass(frozen=True)
class HeadPose:
    """A head's pose in the depth camera's frame.

    Attributes
    ----------
    rotation : (3, 3) float64
        Head to camera, ``Rz(roll) @ Ry(yaw) @ Rx(pitch)``.
    center_mm : (3,) float64
        Head centre (mm; x right, y down, z forward).
    """

    rotation: np.ndarray
    center_mm: np.ndarray

    @property
    def angles_deg(self) -> np.ndarray:
        """``(pitch, yaw, roll)`` in degrees."""
        return np.degrees(rotation_to_angles(self.rotation))

    @classmethod
    def from_angles_deg(cls, center_mm: np.ndarray, pitch: float, yaw: float,
                        roll: float) -> HeadPose:
        """The pose with ``center_mm`` (mm) and pitch, yaw, roll (degrees)."""
        rotation = angles_to_rotation(np.radians(pitch), np.radians(yaw), np.radians(roll))
        return cls(rotation, np.asarray(center_mm, dtype=np.float64).reshape(3))


def angles_to_rotation(pitch: float, yaw: float, roll: float) -> np.ndarray:
    """``Rz(roll) @ Ry(yaw) @ Rx(pitch)`` (angles in radians), a (3, 3) float64."""
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    cr, sr = np.cos(roll), np.sin(roll)
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return rz @ ry @ rx


def rotation_to_angles(rotation: np.ndarray) -> np.ndarray:
    """``(pitch, yaw, roll)`` in radians of a (3, 3) rotation (inverse of angles_to_rotation)."""
    r = np.asarray(rotation, dtype=np.float64)
    pitch = np.arctan2(r[2, 1], r[2, 2])
    yaw = np.arctan2(-r[2, 0], np.hypot(r[2, 1], r[2, 2]))
    roll = np.arctan2(r[1, 0], r[0, 0])
    return np.array([pitch, yaw, roll])


def check_rotation(rotation: np.ndarray, source: str) -> np.ndarray:
    """``rotation`` as a (3, 3) float64 after checking it is a rotation.

    Raises
    ------
    DataError
        Not 3×3, not orthonormal within :data:`ROTATION_TOLERANCE`, or a reflection.
    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise DataError(f"{source}: expected a finite 3x3 rotation matrix, got shape {r.shape}")
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    det = float(np.linalg.det(r))
    if err > ROTATION_TOLERANCE or det < 0:
        raise DataError(f"{source}: the 3x3 matrix is not a rotation (max |R^T R - I| = "
                        f"{err:.3g}, det = {det:.3g}): fix or remove the pose file")
    return r


# --- depth frames -------------------------------------------------------------------------

def read_depth_bin(path: Path) -> np.ndarray:
    """Read a Biwi run-length ``_depth.bin``.

    Returns
    -------
    depth : (H, W) uint16
        Depth in mm, 0 = no depth.

    Raises
    ------
    DataError
        Missing file, a header that is not a plausible size, a file that ends inside a run
        (the message names the byte), runs that overfill the image, or trailing bytes.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read depth frame {path}: {exc.strerror}") from None
    if len(data) < 8:
        raise DataError(f"{path} is truncated at byte {len(data)}: the header needs 8 bytes "
                        "(int32 width, int32 height)")
    width, height = struct.unpack_from("<ii", data, 0)
    if not (0 < width <= 16384 and 0 < height <= 16384):
        raise DataError(f"{path} is no Biwi depth frame: header says {width}x{height} px")
    n = width * height
    out = np.zeros(n, dtype=np.int16)
    pos, p = 8, 0
    while p < n:
        if pos + 8 > len(data):
            raise DataError(f"{path} is truncated at byte {len(data)}: a run header was "
                            f"expected at byte {pos} (pixel {p} of {n})")
        empty, full = struct.unpack_from("<ii", data, pos)
        pos += 8
        if empty < 0 or full < 0 or p + empty + full > n:
            raise DataError(f"{path}: the run at byte {pos - 8} (empty {empty}, full {full}) "
                            f"overfills the {width}x{height} image at pixel {p}")
        end = pos + 2 * full
        if end > len(data):
            raise DataError(f"{path} is truncated at byte {len(data)}: the run at byte "
                            f"{pos - 8} needs {full} depths up to byte {end}")
        p += empty
        out[p:p + full] = np.frombuffer(data, dtype="<i2", count=full, offset=pos)
        p += full
        pos = end
    if pos != len(data):
        raise DataError(f"{path}: {len(data) - pos} bytes after the last run (byte {pos}): "
                        "not a Biwi depth frame")
    if (out < 0).any():
        raise DataError(f"{path}: negative depths: not a Biwi depth frame")
    return out.reshape(height, width).view(np.uint16)


def write_depth_bin(path: Path, depth: np.ndarray, force: bool = False) -> None:
    """Write ``depth`` ((H, W) integer mm, 0 = none, < 32768) as a Biwi ``_depth.bin``.

    Raises
    ------
    DataError
        Not a 2-D integer image, or depths outside 0..32767 mm.
    OutputExistsError
        ``path`` exists and ``force`` is false.
    """
    depth = check_depth_image(depth, f"depth image for {path}")
    if int(depth.max(initial=0)) > 32767:
        raise DataError(f"depth image for {path}: depths above 32767 mm do not fit int16")
    flat = depth.reshape(-1).astype("<i2")
    padded = np.concatenate([[0], (flat != 0).astype(np.int8), [0]])
    step = np.diff(padded)
    full_start = np.flatnonzero(step == 1)
    full_end = np.flatnonzero(step == -1)
    empty = full_start - np.concatenate([[0], full_end[:-1]])
    chunks = [struct.pack("<ii", depth.shape[1], depth.shape[0])]
    for e, f0, f1 in zip(empty, full_start, full_end, strict=True):
        chunks.append(struct.pack("<ii", int(e), int(f1 - f0)))
        chunks.append(flat[f0:f1].tobytes())
    tail = flat.size - (int(full_end[-1]) if full_end.size else 0)
    if tail:
        chunks.append(struct.pack("<ii", tail, 0))
    with atomic_path(Path(path), force) as tmp:
        tmp.write_bytes(b"".join(chunks))


def check_depth_image(depth: np.ndarray, source: str) -> np.ndarray:
    """``depth`` as (H, W) uint16 mm after checking its type.

    Raises
    ------
    DataError
        Not 2-D, or not of an integer type (depth in mm), or negative values.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise DataError(f"{source}: expected a one-channel depth image (H, W), got shape "
                        f"{depth.shape}")
    if depth.dtype.kind not in "ui":
        raise DataError(f"{source}: expected integer depth in mm (uint16), got {depth.dtype}")
    if depth.dtype.kind == "i" and depth.size and int(depth.min()) < 0:
        raise DataError(f"{source}: negative depths")
    return depth.astype(np.uint16, copy=False)


def read_depth_png(path: Path) -> np.ndarray:
    """Read a 16-bit one-channel depth PNG (mm, 0 = none) as (H, W) uint16.

    Raises
    ------
    DataError
        Unreadable, or an 8-bit or colour image (the message says what it is).
    """
    path = Path(path)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DataError(f"cannot read depth image {path}: missing or not an image")
    if image.ndim != 2 or image.dtype != np.uint16:
        channels = 1 if image.ndim == 2 else image.shape[2]
        raise DataError(f"{path} is a {channels}-channel {image.dtype} image: a depth image "
                        "must be a one-channel 16-bit PNG in mm")
    return image


def write_depth_png(path: Path, depth: np.ndarray, force: bool = False) -> None:
    """Write ``depth`` ((H, W) integer mm) as a 16-bit PNG."""
    depth = check_depth_image(depth, f"depth image for {path}")
    with atomic_path(Path(path), force) as tmp:
        if not cv2.imwrite(str(tmp), depth):
            raise DataError(f"cannot write depth image {path}")


def read_depth(path: Path) -> np.ndarray:
    """A depth frame from a ``.bin`` (Biwi) or a 16-bit ``.png``, as (H, W) uint16 mm."""
    path = Path(path)
    if path.suffix.lower() == ".bin":
        return read_depth_bin(path)
    return read_depth_png(path)


# --- poses --------------------------------------------------------------------------------

def _numbers(path: Path, what: str) -> list[float]:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise DataError(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        return [float(t) for t in text.split()]
    except ValueError:
        raise DataError(f"{path}: {what} holds something that is not a number") from None


def read_pose_txt(path: Path) -> HeadPose:
    """Read a Biwi ``_pose.txt`` (3×3 rotation, blank line, centre in mm).

    Raises
    ------
    DataError
        Not 12 numbers, or a matrix that is not a rotation.
    """
    values = _numbers(path, "pose file")
    if len(values) != 12:
        raise DataError(f"{path}: expected 12 numbers (3x3 rotation, head centre in mm), "
                        f"got {len(values)}")
    rotation = check_rotation(np.array(values[:9]).reshape(3, 3), str(path))
    return HeadPose(rotation, np.array(values[9:]))


def write_pose_txt(path: Path, pose: HeadPose, force: bool = False) -> None:
    """Write ``pose`` as a Biwi ``_pose.txt``."""
    rows = [" ".join(f"{v:.8g}" for v in row) + " " for row in pose.rotation]
    text = "\n".join(rows) + "\n\n" + " ".join(f"{v:.8g}" for v in pose.center_mm) + " \n"
    with atomic_path(Path(path), force) as tmp:
        tmp.write_text(text)


def read_pose_bin(path: Path) -> HeadPose:
    """Read a ``_pose.bin`` (6 float32: centre x, y, z mm; pitch, yaw, roll degrees).

    Raises
    ------
    DataError
        Not 24 bytes, or values that are not finite.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read pose file {path}: {exc.strerror}") from None
    if len(data) != 24:
        raise DataError(f"{path}: a pose .bin holds 24 bytes (6 float32), got {len(data)}")
    values = np.frombuffer(data, dtype="<f4").astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise DataError(f"{path}: pose values are not finite")
    return HeadPose.from_angles_deg(values[:3], *values[3:])


def write_pose_bin(path: Path, pose: HeadPose, force: bool = False) -> None:
    """Write ``pose`` as a 24-byte ``_pose.bin``."""
    values = np.concatenate([pose.center_mm, pose.angles_deg]).astype("<f4")
    with atomic_path(Path(path), force) as tmp:
        tmp.write_bytes(values.tobytes())


def read_pose(path: Path) -> HeadPose:
    """A pose from a ``_pose.txt`` or a ``_pose.bin``."""
    path = Path(path)
    return read_pose_bin(path) if path.suffix.lower() == ".bin" else read_pose_txt(path)


# --- intrinsics ---------------------------------------------------------------------------

def read_depth_cal(path: Path) -> DepthIntrinsics:
    """Read a Biwi ``depth.cal`` (27 numbers: K, distortion, R, T, width height).

    Raises
    ------
    DataError
        Not 27 numbers or a K that is not a pinhole matrix.
    """
    values = _numbers(path, "calibration")
    if len(values) != 27:
        raise DataError(f"{path}: a depth.cal holds 27 numbers (K, 4 distortion, R, T, "
                        f"width height), got {len(values)}")
    k = np.array(values[:9]).reshape(3, 3)
    if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], [0, 0, 1]):
        raise DataError(f"{path}: the first 3x3 matrix is not a camera matrix")
    return DepthIntrinsics(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
                           int(values[25]), int(values[26]))


def write_depth_cal(path: Path, intr: DepthIntrinsics, force: bool = False) -> None:
    """Write ``intr`` as a Biwi ``depth.cal`` (no distortion, identity extrinsics)."""
    text = (f"{intr.fx:.8g} 0 {intr.cx:.8g} \n0 {intr.fy:.8g} {intr.cy:.8g} \n0 0 1 \n\n"
            "0 0 0 0 \n\n1 0 0 \n0 1 0 \n0 0 1 \n\n0 0 0 \n\n"
            f"{intr.width} {intr.height}\n")
    with atomic_path(Path(path), force) as tmp:
        tmp.write_text(text)


_INTR_KEYS = ("fx", "fy", "cx", "cy", "width", "height")


def read_intrinsics(path: Path) -> DepthIntrinsics:
    """Depth intrinsics from a YAML (``fx, fy, cx, cy, width, height``) or a ``depth.cal``.

    Raises
    ------
    DataError
        Unreadable, or keys missing or not numbers.
    """
    path = Path(path)
    if path.suffix.lower() == ".cal":
        return read_depth_cal(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise DataError(f"cannot read intrinsics {path}: {exc.strerror}") from None
    except yaml.YAMLError:
        raise DataError(f"{path}: intrinsics are not valid YAML") from None
    if not isinstance(data, dict) or any(k not in data for k in _INTR_KEYS):
        missing = [k for k in _INTR_KEYS if not isinstance(data, dict) or k not in data]
        raise DataError(f"{path}: intrinsics need keys {', '.join(_INTR_KEYS)} (missing "
                        f"{', '.join(missing)})")
    try:
        return DepthIntrinsics(float(data["fx"]), float(data["fy"]), float(data["cx"]),
                               float(data["cy"]), int(data["width"]), int(data["height"]))
    except (TypeError, ValueError):
        raise DataError(f"{path}: intrinsics values must be numbers") from None


def write_intrinsics(path: Path, intr: DepthIntrinsics, force: bool = False) -> None:
    """Write ``intr`` as an intrinsics YAML (px; depth PNGs beside it are in mm)."""
    data = {"fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy,
            "width": intr.width, "height": intr.height, "depth_unit": "mm"}
    with atomic_path(Path(path), force) as tmp:
        tmp.write_text(yaml.safe_dump(data, sort_keys=False))


# --- folders ------------------------------------------------------------------------------

@dataclass(frozen=True)
class BiwiFrame:
    """One frame of a Biwi folder.

    Attributes
    ----------
    name : str
        ``SEQUENCE/frame_NNNNN`` (the sequence is the folder relative to the root).
    depth : Path
        ``_depth.bin`` or ``_depth.png``.
    pose : Path or None
        ``_pose.txt`` or ``_pose.bin`` when the frame has ground truth.
    calibration : Path or None
        The sequence's ``depth.cal`` (or ``intrinsics.yaml``), None when absent.
    """

    name: str
    depth: Path
    pose: Path | None
    calibration: Path | None


def find_biwi_frames(root: Path) -> list[BiwiFrame]:
    """The frames under ``root`` (its own and its sub-folders'), sorted by sequence and number.

    A frame is a ``frame_NNNNN_depth.bin`` (or ``_depth.png``) with, when present, its
    ``_pose.txt`` (preferred) or ``_pose.bin``.
    """
    root = Path(root)
    frames: list[BiwiFrame] = []
    for folder in sorted({p.parent for p in root.rglob("frame_*_depth.*")}):
        calibration = next((folder / n for n in ("depth.cal", "intrinsics.yaml")
                            if (folder / n).is_file()), None)
        for depth in sorted(folder.glob("frame_*_depth.*")):
            match = _FRAME_RE.match(depth.name)
            if not match:
                continue
            stem = f"frame_{match.group(1)}"
            pose = next((folder / f"{stem}_pose.{ext}" for ext in ("txt", "bin")
                         if (folder / f"{stem}_pose.{ext}").is_file()), None)
            rel = folder.relative_to(root).as_posix()
            name = stem if rel == "." else f"{rel}/{stem}"
            frames.append(BiwiFrame(name, depth, pose, calibration))
    return frames

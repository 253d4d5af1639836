"""Settings of a generated stereo sequence and the rig they define.

The configs (``configs/synth.yaml``) and the rectified rig's geometry: its left camera, its
pose over the floor, floor-to-camera coordinates and the projection every other part of the
generator (street, crowd, compositing) uses. Kept apart so those parts depend on it alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from frogcli.geometry.ground import GroundCamera
from frogcli.synth.ground import FloorScene, camera_rotation

#: Focal length (px) of the default rig per px of image width (1000 px at 1400 px).
FOCAL_PER_WIDTH = 1000.0 / 1400.0


@dataclass(frozen=True)
class RigConfig:
    """The rectified rig: pose over the floor and stereo geometry.

    Attributes
    ----------
    height_m, pitch_deg, roll_deg : float
        Camera height (m), optical axis below the horizon and roll (degrees).
    focal_px : float
        Focal length at 1400 px image width (scaled with the width).
    baseline_m : float
    """

    height_m: float = 1.2
    pitch_deg: float = 4.0
    roll_deg: float = 0.0
    focal_px: float = 1000.0
    baseline_m: float = 0.2


@dataclass(frozen=True)
class PeopleConfig:
    """The walking people.

    Attributes
    ----------
    count : (int, int)
        People in view at once (ground depth within ``depth_m``, feet inside the image):
        the target is drawn in this range every ``retarget_s``.
    depth_m : (float, float)
        Depth range (camera ``Z``, m) where people are placed and counted as in view; they
        enter at most 1 m farther.
    height_m : (float, float)
        Person height range (m), uniform.
    speed_mps : (float, float)
        Walking speed range (m/s), uniform.
    mirror_share : float
        Share of tracks whose crop is mirrored (the angle then becomes ``360 - angle``).
    near_m : float
        A person closer than this on the floor has walked past the rig and is dropped.
    retarget_s : float
        Seconds between new draws of the target count.
    """

    count: tuple[int, int] = (6, 10)
    depth_m: tuple[float, float] = (3.0, 20.0)
    height_m: tuple[float, float] = (1.55, 1.95)
    speed_mps: tuple[float, float] = (0.8, 1.6)
    mirror_share: float = 0.5
    near_m: float = 1.2
    retarget_s: float = 4.0


@dataclass(frozen=True)
class SceneConfig:
    """The static street.

    Attributes
    ----------
    building_depth_m : (float, float)
        Depth range of the building fronts (m); kept beyond the people's range.
    crates : int
        Crates (low boxes) on the floor.
    clutter : int
        Person-like clutter: posts, bins, pillars and standing signs, in turn.
    clutter_depth_m : (float, float)
        Depth range of crates and clutter (m).
    """

    building_depth_m: tuple[float, float] = (22.0, 40.0)
    crates: int = 4
    clutter: int = 12
    clutter_depth_m: tuple[float, float] = (3.0, 19.0)


@dataclass(frozen=True)
class SensorConfig:
    """What the cameras add.

    Attributes
    ----------
    noise_sigma : float
        Gaussian noise (grey levels of 255), independent per pixel, channel and view.
    gain_difference : float
        The right camera's gain differs from the left one's by this share (sign random).
    blur_sigma_px : float
        Gaussian blur of both views (px; 0 = none).
    """

    noise_sigma: float = 2.0
    gain_difference: float = 0.03
    blur_sigma_px: float = 0.5


@dataclass(frozen=True)
class StereoSequenceConfig:
    """Configuration of :func:`write_stereo_sequence` (``configs/synth.yaml``)."""

    fps: float = 10.0
    rig: RigConfig = field(default_factory=RigConfig)
    people: PeopleConfig = field(default_factory=PeopleConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)


# ----------------------------------------------------------------------------- the rig


def sequence_camera(size: tuple[int, int], rig: RigConfig) -> GroundCamera:
    """The rectified left camera for an image ``size = (W, H)``: the focal length scaled
    from 1400 px width, the principal point at the image centre."""
    w, h = size
    return GroundCamera(rig.focal_px * w / 1400.0, (w - 1) / 2.0, (h - 1) / 2.0,
                        rig.baseline_m, int(w), int(h))


def rig_pose(rig: RigConfig) -> FloorScene:
    """The rig's pose as an empty :class:`~frogcli.synth.ground.FloorScene`."""
    return FloorScene(height_m=rig.height_m, pitch_deg=rig.pitch_deg, roll_deg=rig.roll_deg,
                      boxes=(), wall_y_m=None)


def floor_to_camera(points: np.ndarray, pose: FloorScene) -> np.ndarray:
    """``(..., 3)`` floor-frame points (x right, y forward, z up, m; origin the rig's foot
    point) -> left camera frame (m)."""
    rot = camera_rotation(pose)
    return (np.asarray(points, np.float64) - np.array([0.0, 0.0, pose.height_m])) @ rot.T


def _project(points_cam: np.ndarray, camera: GroundCamera, shift_m: float = 0.0
             ) -> tuple[np.ndarray, np.ndarray]:
    """Image ``(u, v)`` of camera-frame points in the view ``shift_m`` to the right."""
    x = points_cam[..., 0] - shift_m
    z = points_cam[..., 2]
    return (camera.focal_px * x / z + camera.cx,
            camera.focal_px * points_cam[..., 1] / z + camera.cy)

"""Generated stereo pedestrian sequences with ground truth, for testing ``frog run``.

A static rectified rig looks at a street: a paved floor, building fronts far behind, crates
and person-like clutter (posts, bins, pillars, standing signs). Every surface is ray-cast
exactly in both views and textured as a function of the 3D point it shows, so the two views
agree and the disparity is ``f B / Z`` everywhere. People are real person crops as upright
billboards standing on the floor (fronto-parallel to the rig, so a crop looks as it was
taken), projected into each view by the homography of their 3D quad, blended with a soft
person-shaped mask (a silhouette prior refined by GrabCut, then feathered), depth-tested
against the scene and each other, and painted far to near.

A person walks so that its orientation relative to the viewing ray stays the crop's angle
(0 = facing the camera = walking towards it, 90 = walking to the image's right, 180 = away),
so its path bends as the ray turns. People enter where their path comes into view (the
sides, far away, or from behind the rig) and are dropped once out of it; each crop serves at
most one track. Sensor: a slight blur, a gain difference between the cameras and Gaussian
noise.

The layout written is the ``SEQ`` folder of the project's spec: ``left/``, ``right/``,
``rig.yaml``, ``ground.yaml``, ``seqinfo.ini``, ``gt/gt.txt``, ``gt/people.jsonl``,
``gt/provenance.json``.
"""

from __future__ import annotations

import datetime as _dt
import json
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from frogcli import __version__
from frogcli.config import config_to_dict
from frogcli.errors import ConfigError, DataError
from frogcli.geometry.ground import GroundCamera
from frogcli.io.atomic import atomic_dir, check_dir_writable
from frogcli.io.ground import write_ground
from frogcli.io.images import read_image
from frogcli.io.peds import LABELS_FILE, list_images, read_orientation_labels
from frogcli.io.rig import write_rig
from frogcli.synth.ground import FloorScene, camera_rotation, synthetic_rig, true_plane

#: Focal length (px) of the default rig per px of image width (1000 px at 1400 px).
FOCAL_PER_WIDTH = 1000.0 / 1400.0
_SUBSTEPS = 4                      # motion integration steps per frame
_LIGHT = np.array([-0.45, -0.55, 0.70]) / np.linalg.norm([-0.45, -0.55, 0.70])
_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 1,
        cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]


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


@dataclass(frozen=True)
class SequenceInfo:
    """What :func:`write_stereo_sequence` wrote.

    Attributes
    ----------
    path : Path
    frames : int
    size : (int, int)
        ``(W, H)`` px.
    tracks : int
        People (track ids) in the sequence.
    boxes, counted_boxes : int
        Ground-truth lines, and those with ``conf`` 1.
    crops_available : int
        Usable crops in the people folder (each serves at most one track).
    people_in_view : (int, float, int)
        Min, mean and max of the people in view per frame (depth range, feet in the image).
    occlusion_frame_share : float
        Share of frames with a partially occluded person (see :func:`write_stereo_sequence`).
    ms_per_frame : float
        Rendering and writing time per frame pair (ms), the street's rendering apart.
    street_s : float
        Time to ray-cast the static street in both views, once per sequence (s).
    """

    path: Path
    frames: int
    size: tuple[int, int]
    tracks: int
    boxes: int
    counted_boxes: int
    crops_available: int
    people_in_view: tuple[int, float, int]
    occlusion_frame_share: float
    ms_per_frame: float
    street_s: float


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


# ----------------------------------------------------------------------------- the street


@dataclass(frozen=True)
class Facade:
    """A building front facing the rig: floor ``x`` from ``x0`` to ``x1`` at forward ``y``."""

    x0: float
    x1: float
    y: float
    height: float
    colour: tuple[float, float, float]
    bay_m: float
    storey_m: float


@dataclass(frozen=True)
class Block:
    """An axis-aligned box on the floor (a crate, or a standing sign when ``sign``)."""

    x: float
    y: float
    width: float
    depth: float
    height: float
    colour: tuple[float, float, float]
    sign: bool = False


@dataclass(frozen=True)
class Column:
    """An upright cylinder on the floor (a post, bin or pillar; ``bands``: stripes/m)."""

    x: float
    y: float
    radius: float
    height: float
    colour: tuple[float, float, float]
    bands: float = 0.0


@dataclass(frozen=True)
class Street:
    """The static scene: building fronts, blocks, columns and the floor texture's seed."""

    facades: tuple[Facade, ...]
    blocks: tuple[Block, ...]
    columns: tuple[Column, ...]
    texture_seed: int


def random_street(config: SceneConfig, camera: GroundCamera, rng: np.random.Generator
                  ) -> Street:
    """A street of building fronts, crates and person-like clutter inside the field of view.

    Objects keep 1.2 m from each other (drawn again when too close, a bounded number of
    times) so the clutter reads as separate things.
    """
    half_fov = (camera.width / 2.0) / camera.focal_px
    facades = []
    x = -70.0
    while x < 70.0:
        width = float(rng.uniform(6.0, 16.0))
        colour = tuple(float(c) for c in rng.uniform(70, 200, 3))
        facades.append(Facade(x, x + width, float(rng.uniform(*config.building_depth_m)),
                              float(rng.uniform(8.0, 25.0)), colour,
                              float(rng.uniform(1.8, 2.8)), float(rng.uniform(2.9, 3.6))))
        x += width
    placed: list[tuple[float, float]] = []

    def spot(margin: float) -> tuple[float, float]:
        for _ in range(50):
            y = float(rng.uniform(*config.clutter_depth_m))
            px = float(rng.uniform(-1.0, 1.0) * half_fov * y * margin)
            if all((px - a) ** 2 + (y - b) ** 2 > 1.2 ** 2 for a, b in placed):
                break
        placed.append((px, y))
        return px, y

    blocks = []
    for _ in range(config.crates):
        bx, by = spot(0.95)
        colour = tuple(float(c) for c in rng.uniform(40, 170, 3))
        blocks.append(Block(bx, by, float(rng.uniform(0.6, 1.6)), float(rng.uniform(0.5, 1.2)),
                            float(rng.uniform(0.5, 1.3)), colour))
    columns = []
    for i in range(config.clutter):
        cx, cy = spot(0.9)
        colour = tuple(float(c) for c in rng.uniform(30, 220, 3))
        kind = i % 4
        if kind == 0:      # post
            columns.append(Column(cx, cy, float(rng.uniform(0.05, 0.1)),
                                  float(rng.uniform(2.2, 3.6)), colour))
        elif kind == 1:    # bin
            columns.append(Column(cx, cy, float(rng.uniform(0.2, 0.28)),
                                  float(rng.uniform(0.9, 1.15)), colour, 6.0))
        elif kind == 2:    # pillar, person-sized
            columns.append(Column(cx, cy, float(rng.uniform(0.15, 0.22)),
                                  float(rng.uniform(1.6, 2.0)), colour,
                                  float(rng.choice([0.0, 2.5]))))
        else:              # standing sign, person-sized
            blocks.append(Block(cx, cy, float(rng.uniform(0.45, 0.65)), 0.06,
                                float(rng.uniform(1.4, 1.9)), colour, sign=True))
    return Street(tuple(facades), tuple(blocks), tuple(columns), int(rng.integers(2 ** 31)))


@dataclass(frozen=True)
class StaticView:
    """One rendered view of the street.

    Attributes
    ----------
    image : (H, W, 3) float32
        BGR, 0-255, before sensor effects.
    depth : (H, W) float32
        Camera ``Z`` (m) of what each pixel shows, ``inf`` for the sky.
    """

    image: np.ndarray
    depth: np.ndarray


def render_street(street: Street, camera: GroundCamera, pose: FloorScene, right: bool = False
                  ) -> StaticView:
    """Ray-cast the street in the left view, or in the right one (``baseline_m`` to the
    right). The texture is a function of the 3D point, so both views agree."""
    rot = camera_rotation(pose)
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64),
                       np.arange(camera.height, dtype=np.float64))
    rays = np.stack([(u - camera.cx) / camera.focal_px, (v - camera.cy) / camera.focal_px,
                     np.ones_like(u)], axis=-1)
    dirs = rays @ rot  # each row rot.T @ ray: the ray in floor axes (unit camera z)
    centre = np.array([camera.baseline_m if right else 0.0, 0.0, 0.0])
    origin = rot.T @ centre + np.array([0.0, 0.0, pose.height_m])
    best = np.full(u.shape, np.inf)
    owner = np.zeros(u.shape, np.int16)  # 0 sky, 1 floor, then facades, blocks, columns
    objects: list[Facade | Block | Column] = [*street.facades, *street.blocks, *street.columns]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / dirs[..., 2]
        hit = (t > 0) & (np.abs(origin[1] + t * dirs[..., 1]) < 60.0)
        best = np.where(hit, t, best)
        owner[hit] = 1
        for k, obj in enumerate(objects, start=2):
            y0, y1, x0, x1 = _window(obj, rot, origin, camera)
            t = _intersect(obj, origin, dirs[y0:y1, x0:x1])
            closer = t < best[y0:y1, x0:x1]
            best[y0:y1, x0:x1][closer] = t[closer]
            owner[y0:y1, x0:x1][closer] = k
    points = origin + np.where(np.isfinite(best), best, 0.0)[..., None] * dirs
    dist = best * np.linalg.norm(dirs, axis=-1)
    image = _sky(dirs)
    for k in np.unique(owner):
        sel = owner == k
        if k == 0:
            continue
        obj = None if k == 1 else objects[k - 2]
        image[sel] = _shade(obj, points[sel], dirs[sel], dist[sel] / camera.focal_px,
                            street.texture_seed + int(k))
    return StaticView(image.astype(np.float32), best.astype(np.float32))


def _window(obj: Facade | Block | Column, rot: np.ndarray, origin: np.ndarray,
            camera: GroundCamera) -> tuple[int, int, int, int]:
    """Rows and columns ``(y0, y1, x0, x1)`` of the image an object can cover: the
    projection of its bounding box (the whole image when the box reaches behind the rig)."""
    if isinstance(obj, Facade):
        lo, hi = (obj.x0, obj.y, 0.0), (obj.x1, obj.y, obj.height)
    elif isinstance(obj, Block):
        lo = (obj.x - obj.width / 2, obj.y - obj.depth / 2, 0.0)
        hi = (obj.x + obj.width / 2, obj.y + obj.depth / 2, obj.height)
    else:
        lo = (obj.x - obj.radius, obj.y - obj.radius, 0.0)
        hi = (obj.x + obj.radius, obj.y + obj.radius, obj.height)
    corners = np.array([(a, b, c) for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                        for c in (lo[2], hi[2])])
    cam = (corners - origin) @ rot.T
    if cam[:, 2].min() <= 1e-3:
        return 0, camera.height, 0, camera.width
    u, v = _project(cam, camera)
    return (int(np.clip(np.floor(v.min()) - 1, 0, camera.height)),
            int(np.clip(np.ceil(v.max()) + 2, 0, camera.height)),
            int(np.clip(np.floor(u.min()) - 1, 0, camera.width)),
            int(np.clip(np.ceil(u.max()) + 2, 0, camera.width)))


def _intersect(obj: Facade | Block | Column, origin: np.ndarray, dirs: np.ndarray
               ) -> np.ndarray:
    """Ray parameter of the first hit of ``obj`` (``inf`` where missed)."""
    if isinstance(obj, Facade):
        t = (obj.y - origin[1]) / dirs[..., 1]
        px = origin[0] + t * dirs[..., 0]
        pz = origin[2] + t * dirs[..., 2]
        return np.where((t > 0) & (px >= obj.x0) & (px < obj.x1) & (pz >= 0)
                        & (pz <= obj.height), t, np.inf)
    if isinstance(obj, Block):
        lo = np.array([obj.x - obj.width / 2, obj.y - obj.depth / 2, 0.0])
        hi = np.array([obj.x + obj.width / 2, obj.y + obj.depth / 2, obj.height])
        t1 = (lo - origin) / dirs
        t2 = (hi - origin) / dirs
        t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
        return np.where((t_far >= t_near) & (t_near > 0), t_near, np.inf)
    ox, oy = origin[0] - obj.x, origin[1] - obj.y
    a = dirs[..., 0] ** 2 + dirs[..., 1] ** 2
    b = 2 * (ox * dirs[..., 0] + oy * dirs[..., 1])
    c = ox ** 2 + oy ** 2 - obj.radius ** 2
    disc = b * b - 4 * a * c
    t = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2 * a)
    pz = origin[2] + t * dirs[..., 2]
    side = np.where((disc >= 0) & (t > 0) & (pz >= 0) & (pz <= obj.height), t, np.inf)
    t_cap = (obj.height - origin[2]) / dirs[..., 2]  # the lid, seen from above
    on_cap = (ox + t_cap * dirs[..., 0]) ** 2 + (oy + t_cap * dirs[..., 1]) ** 2 <= obj.radius ** 2
    return np.minimum(side, np.where((t_cap > 0) & on_cap, t_cap, np.inf))


def _sky(dirs: np.ndarray) -> np.ndarray:
    """Sky colours (BGR float64) by elevation of the ray."""
    up = dirs[..., 2] / np.linalg.norm(dirs, axis=-1)
    s = np.clip(up * 3.0, 0.0, 1.0)[..., None]
    return (1 - s) * np.array([225.0, 215.0, 205.0]) + s * np.array([215.0, 160.0, 110.0])


def _grain(points: np.ndarray, footprint: np.ndarray, seed: int, scales: tuple[float, float],
           n: int = 12) -> np.ndarray:
    """Band-limited noise in [-1, 1]-ish fixed to 3D points: sinusoids of wavelengths in
    ``scales`` (m), each faded once a pixel covers half its wavelength (no aliasing)."""
    rng = np.random.default_rng(seed)
    freqs = rng.normal(size=(n, 3))
    freqs /= np.linalg.norm(freqs, axis=1, keepdims=True)
    waves = np.geomspace(scales[0], scales[1], n)
    freqs *= (2 * np.pi / waves)[:, None]
    phases = rng.uniform(0, 2 * np.pi, n)
    pts = points.astype(np.float32)
    foot = footprint.astype(np.float32)
    value = np.zeros(len(points), np.float32)
    for f, ph, wave in zip(freqs.astype(np.float32), phases, waves, strict=True):
        fade = np.exp(-np.square(foot * np.float32(2 / wave)))
        value += np.sin(pts @ f + np.float32(ph)) * fade
    return value / np.float32(np.sqrt(n / 2))


def _hash(i: np.ndarray, j: np.ndarray, seed: int) -> np.ndarray:
    """A repeatable pseudo-random value in [0, 1) per integer cell ``(i, j)``."""
    x = np.sin(i * 12.9898 + j * 78.233 + seed % 997 * 0.618) * 43758.5453
    return x - np.floor(x)


def _shade(obj: Facade | Block | Column | None, points: np.ndarray, dirs: np.ndarray,
           pixel_m: np.ndarray, seed: int) -> np.ndarray:
    """BGR colours (N, 3) of surface ``points`` of ``obj`` (``None``: the floor).

    ``pixel_m`` is the size of a pixel at the point for a surface facing the ray; divided
    by the cosine of incidence it is the footprint the textures fade by.
    """
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    if obj is None:
        normal = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    elif isinstance(obj, Facade):
        normal = np.tile([0.0, -1.0, 0.0], (len(points), 1))
    elif isinstance(obj, Block):
        rel = np.stack([(x - obj.x) / (obj.width / 2), (y - obj.y) / (obj.depth / 2),
                        (z - obj.height / 2) / (obj.height / 2)], axis=-1)
        axis = np.argmax(np.abs(rel), axis=1)
        normal = np.zeros_like(points)
        normal[np.arange(len(points)), axis] = np.sign(rel[np.arange(len(points)), axis])
    else:
        lid = z >= obj.height - 1e-6
        normal = np.stack([np.where(lid, 0.0, (x - obj.x) / obj.radius),
                           np.where(lid, 0.0, (y - obj.y) / obj.radius), lid * 1.0], axis=-1)
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    cos_in = np.clip(np.abs(np.sum(unit * normal, axis=1)), 0.05, 1.0)
    foot = pixel_m / cos_in
    light = 0.62 + 0.38 * np.clip(normal @ _LIGHT, 0.0, 1.0)
    if obj is None:
        base, value = _paving(x, y, foot, seed)
    elif isinstance(obj, Facade):
        base, value = _facade(obj, x, z, points, foot, seed)
    else:
        base = np.tile(np.asarray(obj.colour), (len(points), 1))
        value = 1 + 0.08 * _grain(points, foot, seed, (0.05, 0.8), 8)
        if isinstance(obj, Column) and obj.bands:
            value *= 1 - 0.35 * (np.sin(z * 2 * np.pi * obj.bands) > 0.6) \
                * np.exp(-(foot * obj.bands * 2) ** 2)
        if isinstance(obj, Block) and obj.sign:
            base, value = _sign(obj, x, z, base, value, foot, seed)
    return np.clip(base * (value * light)[:, None], 0, 255)


def _paving(x: np.ndarray, y: np.ndarray, foot: np.ndarray, seed: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """Paving: running-bond slabs (0.5 x 0.35 m) with grout, patches of a few metres, grain."""
    sx, sy = 0.5, 0.35
    row = np.floor(y / sy)
    col_f = x / sx + 0.5 * (row % 2)
    col = np.floor(col_f)
    fx, fy = col_f - col, y / sy - row
    edge = np.minimum(np.minimum(fx, 1 - fx) * sx, np.minimum(fy, 1 - fy) * sy)
    grout, width = 0.015, np.maximum(0.015, foot)
    line = (edge < width / 2) * (grout / width)
    slab = (_hash(row, col, seed) - 0.5) * 0.25 * np.exp(-(foot / 0.3) ** 2)
    pts = np.stack([x, y, np.zeros_like(x)], axis=-1)
    value = (1 + slab + 0.10 * _grain(pts, foot, seed, (0.015, 0.25))
             + 0.10 * _grain(pts, foot, seed + 1, (1.5, 8.0), 6)) * (1 - 0.45 * line)
    warm = np.clip(0.5 + 0.5 * _grain(pts, foot, seed + 2, (4.0, 12.0), 4), 0, 1)[:, None]
    base = (1 - warm) * np.array([140.0, 146.0, 150.0]) + warm * np.array([120.0, 140.0, 165.0])
    return base, value


def _facade(obj: Facade, x: np.ndarray, z: np.ndarray, points: np.ndarray, foot: np.ndarray,
            seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A building front: its colour with a grid of windows (shop windows at street level)."""
    bx = (x - obj.x0) / obj.bay_m
    storey = np.floor(z / obj.storey_m)
    fx = bx - np.floor(bx)
    fz = z / obj.storey_m - storey
    ground = storey == 0
    window = np.where(ground, (fx > 0.08) & (fx < 0.92) & (fz < 0.8) & (fz > 0.05),
                      (fx > 0.25) & (fx < 0.75) & (fz > 0.3) & (fz < 0.8))
    glass = 0.35 + 0.3 * _hash(np.floor(bx), storey, seed)
    value = np.where(window, glass, 1.0) + 0.06 * _grain(points, foot, seed, (0.2, 3.0), 8)
    base = np.where(window[:, None], np.array([[110.0, 90.0, 80.0]]), np.asarray(obj.colour))
    return base, value


def _sign(obj: Block, x: np.ndarray, z: np.ndarray, base: np.ndarray, value: np.ndarray,
          foot: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A standing sign: a light panel with dark text-like bars in its upper part."""
    panel = (z > obj.height * 0.35) & (z < obj.height * 0.95)
    line = np.floor((z - obj.height * 0.35) / 0.08)
    word = np.floor((x - obj.x + obj.width) / 0.09)
    text = panel & (_hash(line, word, seed) > 0.45) & ((z / 0.08) % 1 > 0.35) \
        & (np.abs(x - obj.x) < obj.width * 0.4)
    base = np.where(panel[:, None], np.array([[235.0, 235.0, 230.0]]), base)
    fade = np.exp(-(foot / 0.06) ** 2)
    return base, np.where(text, value * (1 - 0.7 * fade), value)


# ----------------------------------------------------------------------------- people


def _silhouette(width: int, height: int) -> np.ndarray:
    """(H, W) uint8 0/1: a walking person filling the crop's height (head, shoulders and
    arms, hips, legs apart), kept off the crop's corners."""
    mask = np.zeros((height, width), np.uint8)
    w, h = float(width), float(height)

    def pt(fx: float, fy: float) -> tuple[int, int]:
        return round(fx * (w - 1)), round(fy * (h - 1))

    cv2.ellipse(mask, pt(0.5, 0.075), (max(1, int(0.15 * w)), max(1, int(0.07 * h))), 0, 0,
                360, 1, -1)
    cv2.ellipse(mask, pt(0.5, 0.33), (max(1, int(0.38 * w)), max(1, int(0.19 * h))), 0, 0,
                360, 1, -1)
    body = np.array([pt(0.36, 0.12), pt(0.64, 0.12), pt(0.84, 0.22), pt(0.82, 0.52),
                     pt(0.82, 0.97), pt(0.68, 1.0), pt(0.53, 0.62), pt(0.47, 0.62),
                     pt(0.32, 1.0), pt(0.18, 0.97), pt(0.18, 0.52), pt(0.16, 0.22)], np.int32)
    cv2.fillPoly(mask, [body], 1)
    return mask


def person_mask(crop: np.ndarray) -> np.ndarray:
    """A soft person mask of a tight person crop (the person filling its height).

    A person-shaped silhouette is the prior: GrabCut (seeded, so repeatable) refines it to
    the crop's person inside a band around the silhouette (never beyond it, so the crop's
    corners stay out). Rows where GrabCut keeps less than half of the silhouette's width
    (legs the colour of the pavement are often taken for background) keep the silhouette's
    row. The result is feathered.

    Parameters
    ----------
    crop : (H, W, 3) uint8 BGR

    Returns
    -------
    (H, W) float32 in [0, 1]
    """
    h, w = crop.shape[:2]
    prior = _silhouette(w, h)
    mask = prior
    band = max(1, round(w / 12))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1, 2 * band + 1))
    outer = cv2.dilate(prior, kernel)
    core = cv2.erode(prior, kernel, iterations=2)
    if core.any() and (outer == 0).any():
        labels = np.where(prior > 0, cv2.GC_PR_FGD, cv2.GC_PR_BGD).astype(np.uint8)
        labels[outer == 0] = cv2.GC_BGD
        labels[core > 0] = cv2.GC_FGD
        cv2.setRNGSeed(0)
        cv2.grabCut(crop, labels, None, np.zeros((1, 65)), np.zeros((1, 65)), 4,
                    cv2.GC_INIT_WITH_MASK)
        refined = ((labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)).astype(np.uint8)
        refined = cv2.morphologyEx(refined, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
        lost = refined.sum(axis=1) < 0.5 * prior.sum(axis=1)
        mask = np.where(lost[:, None], prior, refined)
    soft = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), max(0.7, 0.012 * h))
    return np.clip(soft * (outer > 0), 0.0, 1.0)


@dataclass(frozen=True)
class Crop:
    """A person crop of the people folder and its orientation (degrees, ``None`` unknown)."""

    path: Path
    orientation_deg: float | None


def read_crops(folder: Path) -> list[Crop]:
    """The crops of a people folder: those ``labels.csv`` lists (with their angles) when it
    exists, else every image (angles unknown).

    Raises
    ------
    DataError
        Missing folder, no image, bad ``labels.csv``.
    """
    folder = Path(folder)
    files = list_images(folder)
    if not (folder / LABELS_FILE).is_file():
        return [Crop(p, None) for p in files]
    return [Crop(folder / row["file"], float(row["orientation_deg"]) % 360.0)
            for row in read_orientation_labels(folder)]


@dataclass
class Walker:
    """One person of the crowd (mutable: the position moves).

    Attributes
    ----------
    id : int
        Track id (1-based, in order of appearance).
    crop, mask : (h, w, 3) float32 and (h, w) float32
        The crop as drawn (mirrored when ``mirrored``) and its soft mask.
    source : str
        File name of the crop.
    orientation_deg : float or None
        Relative to the viewing ray (as the experts), ``None`` when the folder had no labels.
    walk_rad : float
        The angle it walks by (the orientation, or a random one when unknown).
    height_m, speed_mps : float
    position : (2,) float64
        Floor ``(x, y)`` of the feet (m).
    seen : bool
        Has been in view (a walker that was in view and left is no longer counted).
    """

    id: int
    crop: np.ndarray
    mask: np.ndarray
    source: str
    mirrored: bool
    orientation_deg: float | None
    walk_rad: float
    height_m: float
    speed_mps: float
    position: np.ndarray
    seen: bool = False

    @property
    def width_m(self) -> float:
        """Billboard width (m): the crop's aspect at the person's height."""
        return self.height_m * self.crop.shape[1] / self.crop.shape[0]


def walk_direction(position: np.ndarray, walk_rad: float) -> np.ndarray:
    """Unit floor direction of a person at floor ``(x, y)`` keeping the angle ``walk_rad``
    to the viewing ray (0: towards the rig, pi/2: to the right, pi: away)."""
    rel = walk_rad - np.arctan2(position[0], position[1])
    return np.array([np.sin(rel), -np.cos(rel)])


class Crowd:
    """People entering, walking and leaving a rig's view (the simulation, no images).

    Parameters
    ----------
    crops : list of Crop
        Drawn in a random order, each at most once.
    config : StereoSequenceConfig
    camera : GroundCamera
    rng : numpy.random.Generator
    """

    def __init__(self, crops: list[Crop], config: StereoSequenceConfig, camera: GroundCamera,
                 rng: np.random.Generator) -> None:
        self.config = config
        self.camera = camera
        self.pose = rig_pose(config.rig)
        self.rng = rng
        self.pending = [crops[i] for i in rng.permutation(len(crops))]
        self.walkers: list[Walker] = []
        self.used: list[Walker] = []
        self.target = 0
        self.frame = 0

    def _new_walker(self, position: np.ndarray) -> Walker | None:
        if not self.pending:
            return None
        crop = self.pending.pop(0)
        image = read_image(crop.path)
        mask = person_mask(image)
        p = self.config.people
        mirrored = bool(self.rng.random() < p.mirror_share)
        angle = crop.orientation_deg
        if mirrored:
            image, mask = image[:, ::-1], mask[:, ::-1]
            angle = None if angle is None else (360.0 - angle) % 360.0
        walk = np.radians(angle) if angle is not None else float(self.rng.uniform(0, 2 * np.pi))
        walker = Walker(len(self.used) + 1, np.ascontiguousarray(image, np.float32),
                        np.ascontiguousarray(mask), crop.path.name, mirrored, angle,
                        float(walk), float(self.rng.uniform(*p.height_m)),
                        float(self.rng.uniform(*p.speed_mps)), position)
        self.used.append(walker)
        return walker

    def _random_inside(self) -> np.ndarray:
        """A floor point in view: depth in range, feet inside the image."""
        lo, hi = self.config.people.depth_m
        for _ in range(100):
            y = float(self.rng.uniform(lo, hi))
            x = float(self.rng.uniform(-1.0, 1.0) * y * self.camera.width / 2
                      / self.camera.focal_px)
            if self.in_view(np.array([x, y])):
                break
        return np.array([x, y])

    def foot_camera(self, position: np.ndarray) -> np.ndarray:
        """Camera-frame feet (m) of a floor position."""
        return floor_to_camera(np.array([position[0], position[1], 0.0]), self.pose)

    def in_view(self, position: np.ndarray) -> bool:
        """Counted as in view: depth within ``people.depth_m`` and the feet in the image."""
        foot = self.foot_camera(position)
        lo, hi = self.config.people.depth_m
        if not lo <= foot[2] <= hi:
            return False
        u, _ = _project(foot, self.camera)
        return 0 <= u < self.camera.width

    def _alive(self, position: np.ndarray, width_m: float) -> bool:
        """Still in the scene: not past the rig, not beyond the far entry line, and the
        person's box not entirely beside the image."""
        foot = self.foot_camera(position)
        if np.hypot(*position) < self.config.people.near_m:
            return False
        if foot[2] > self.config.people.depth_m[1] + 1.0 or foot[2] <= 0.1:
            return False
        u, _ = _project(foot, self.camera)
        half = self.camera.focal_px * width_m / 2 / foot[2]
        return -half < u < self.camera.width + half

    def _entry(self, walker: Walker) -> np.ndarray:
        """Where the walker's path comes into the scene: walk back from a point in view
        until just before it leaves (60 s at most)."""
        pos = self._random_inside()
        step = 0.1 * walker.speed_mps
        for _ in range(600):
            back = pos - step * walk_direction(pos, walker.walk_rad)
            if not self._alive(back, walker.width_m):
                break
            pos = back
        return pos

    def step(self) -> list[Walker]:
        """Advance one frame (the first call places the first people in view) and return
        the people in the scene."""
        p = self.config.people
        fps = self.config.fps
        if self.frame == 0 or self.frame % max(1, round(p.retarget_s * fps)) == 0:
            self.target = int(self.rng.integers(p.count[0], p.count[1] + 1))
        if self.frame == 0:
            for _ in range(self.target):
                walker = self._new_walker(self._random_inside())
                if walker is not None:
                    self.walkers.append(walker)
        else:
            dt = 1.0 / fps / _SUBSTEPS
            for walker in self.walkers:
                for _ in range(_SUBSTEPS):
                    walker.position = walker.position + dt * walker.speed_mps * walk_direction(
                        walker.position, walker.walk_rad)
            self.walkers = [w for w in self.walkers if self._alive(w.position, w.width_m)]
            entering = sum(1 for w in self.walkers if not w.seen)
            shown = sum(1 for w in self.walkers if self.in_view(w.position))
            # entering takes a second or two: below the minimum, two may enter at once
            if shown + entering < self.target or (shown < p.count[0] and entering < 2):
                walker = self._new_walker(np.zeros(2))
                if walker is not None:
                    walker.position = self._entry(walker)
                    self.walkers.append(walker)
        for walker in self.walkers:
            walker.seen |= self.in_view(walker.position)
        self.frame += 1
        return list(self.walkers)


@dataclass(frozen=True)
class PersonTruth:
    """Ground truth of one person in one frame (left view).

    Attributes
    ----------
    walker : Walker
    ground : (float, float)
        Camera-frame ``X, Z`` of the feet (m).
    box : (float, float, float, float)
        ``[x, y, w, h]`` px, feet to head, also where occluded or outside the image.
    visibility : float
        Share of the person's mask pixels that are inside the image and not occluded.
    inside : float
        Share of the mask pixels inside the image.
    occluded : float
        Share of the in-image mask pixels hidden by nearer people or objects.
    """

    walker: Walker
    ground: tuple[float, float]
    box: tuple[float, float, float, float]
    visibility: float
    inside: float
    occluded: float


def _quad(walker: Walker, pose: FloorScene) -> np.ndarray:
    """(4, 3) camera-frame corners TL, TR, BR, BL of the walker's upright billboard (its
    width along the floor's x axis, fronto-parallel to the rig)."""
    x, y = walker.position
    half, h = walker.width_m / 2, walker.height_m
    corners = np.array([[x - half, y, h], [x + half, y, h], [x + half, y, 0.0],
                        [x - half, y, 0.0]])
    return floor_to_camera(corners, pose)


def _warp(walker: Walker, quad: np.ndarray, camera: GroundCamera, shift_m: float,
          roi: tuple[int, int, int, int], image: bool) -> np.ndarray:
    """The crop (``image``) or its mask warped into the image region ``roi = (x0, y0, x1,
    y1)`` of the view ``shift_m`` to the right."""
    h, w = walker.mask.shape
    src = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]],
                   np.float32)
    u, v = _project(quad, camera, shift_m)
    x0, y0, x1, y1 = roi
    dst = np.stack([u - x0, v - y0], axis=1).astype(np.float32)
    hom = cv2.getPerspectiveTransform(src, dst)
    if image:
        return cv2.warpPerspective(walker.crop, hom, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REPLICATE)
    return cv2.warpPerspective(walker.mask, hom, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def _bounds(quad: np.ndarray, camera: GroundCamera, shift_m: float
            ) -> tuple[int, int, int, int]:
    """Integer pixel bounds ``(x0, y0, x1, y1)`` (exclusive end) of a projected quad."""
    u, v = _project(quad, camera, shift_m)
    return (int(np.floor(u.min())), int(np.floor(v.min())), int(np.ceil(u.max())) + 1,
            int(np.ceil(v.max())) + 1)


def _billboard_depth(quad: np.ndarray, camera: GroundCamera, shift_m: float,
                     roi: tuple[int, int, int, int]) -> np.ndarray:
    """Camera ``Z`` (m) of the billboard plane at each pixel of ``roi`` in a view."""
    pts = quad - np.array([shift_m, 0.0, 0.0])
    normal = np.cross(pts[1] - pts[0], pts[3] - pts[0])
    x0, y0, x1, y1 = roi
    ru = (np.arange(x0, x1) - camera.cx) / camera.focal_px
    rv = (np.arange(y0, y1) - camera.cy) / camera.focal_px
    denom = normal[0] * ru[None, :] + normal[1] * rv[:, None] + normal[2]
    return (normal @ pts[0] / denom).astype(np.float32)


def _clip(roi: tuple[int, int, int, int], camera: GroundCamera
          ) -> tuple[int, int, int, int] | None:
    x0, y0, x1, y1 = roi
    c = (max(x0, 0), max(y0, 0), min(x1, camera.width), min(y1, camera.height))
    return c if c[0] < c[2] and c[1] < c[3] else None


def render_people(left: StaticView, right: StaticView, walkers: list[Walker],
                  camera: GroundCamera, pose: FloorScene
                  ) -> tuple[np.ndarray, np.ndarray, list[PersonTruth]]:
    """Composite the walkers into both views, far to near, depth-tested, and measure them.

    Returns
    -------
    left, right : (H, W, 3) float32
        The views with the people (before sensor effects).
    truth : list of PersonTruth
        The people whose box meets the left image, in the walkers' order.
    """
    views = [(left.image.copy(), left.depth.copy(), 0.0),
             (right.image.copy(), right.depth.copy(), camera.baseline_m)]
    owner = np.full((camera.height, camera.width), -1, np.int32)
    quads = [_quad(w, pose) for w in walkers]
    order = sorted(range(len(walkers)), key=lambda i: -quads[i][2, 2])
    full_area = np.zeros(len(walkers))
    inside_area = np.zeros(len(walkers))
    for i in order:
        walker, quad = walkers[i], quads[i]
        if quad[:, 2].min() <= 0.1:
            continue
        for side, (image, depth, shift) in enumerate(views):
            bounds = _bounds(quad, camera, shift)
            roi = _clip(bounds, camera)
            if side == 0:
                full_area[i] = (_warp(walker, quad, camera, shift, bounds, False) > 0.5).sum()
            if roi is None:
                continue
            x0, y0, x1, y1 = roi
            mask = _warp(walker, quad, camera, shift, roi, False)
            colour = _warp(walker, quad, camera, shift, roi, True)
            z = _billboard_depth(quad, camera, shift, roi)
            alpha = mask * (z < depth[y0:y1, x0:x1])
            patch = image[y0:y1, x0:x1]
            patch += alpha[..., None] * (colour - patch)
            solid = alpha > 0.5
            depth[y0:y1, x0:x1][solid] = z[solid]
            if side == 0:
                inside_area[i] = (mask > 0.5).sum()
                owner[y0:y1, x0:x1][solid] = i
    truth = []
    for i, (walker, quad) in enumerate(zip(walkers, quads, strict=True)):
        box = _box(quad, camera)
        if (box[0] >= camera.width or box[0] + box[2] <= 0 or box[1] >= camera.height
                or box[1] + box[3] <= 0 or full_area[i] == 0):
            continue
        roi = _clip(_bounds(quad, camera, 0.0), camera)
        shown = 0 if roi is None else int((owner[roi[1]:roi[3], roi[0]:roi[2]] == i).sum())
        foot = (quad[2] + quad[3]) / 2
        truth.append(PersonTruth(
            walker, (float(foot[0]), float(foot[2])), box, shown / full_area[i],
            inside_area[i] / full_area[i],
            1.0 - shown / inside_area[i] if inside_area[i] else 0.0))
    return views[0][0], views[1][0], truth


def _box(quad: np.ndarray, camera: GroundCamera) -> tuple[float, float, float, float]:
    """``[x, y, w, h]``: the billboard's horizontal extent, head centre to foot centre."""
    u, _ = _project(quad, camera)
    _, v_head = _project((quad[0] + quad[1]) / 2, camera)
    _, v_foot = _project((quad[2] + quad[3]) / 2, camera)
    return (float(u.min()), float(v_head), float(u.max() - u.min()), float(v_foot - v_head))


def apply_sensor(image: np.ndarray, gain: float, config: SensorConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """Blur, gain and Gaussian noise on a float view -> (H, W, 3) uint8."""
    if config.blur_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), config.blur_sigma_px)
    out = image * np.float32(gain)
    if config.noise_sigma > 0:
        # OpenCV's generator, seeded from ``rng``: 3x faster than numpy's here
        noise = np.empty_like(out)
        cv2.setRNGSeed(int(rng.integers(2 ** 31)))
        cv2.randn(noise, 0.0, config.noise_sigma)
        out += noise
    out += np.float32(0.5)
    np.clip(out, 0, 255, out=out)
    return out.astype(np.uint8)


# ----------------------------------------------------------------------------- the folder


def _check(config: StereoSequenceConfig, frames: int, size: tuple[int, int]) -> None:
    p, s = config.people, config.scene
    problems = []
    if frames < 1:
        problems.append(f"frames {frames} must be at least 1")
    if size[0] < 32 or size[1] < 32:
        problems.append(f"size {size[0]}x{size[1]} is too small (at least 32x32)")
    if config.fps <= 0:
        problems.append(f"fps {config.fps} must be positive")
    if not 0 <= p.count[0] <= p.count[1]:
        problems.append(f"people.count {list(p.count)} must be MIN <= MAX, both >= 0")
    for name, (lo, hi) in (("people.depth_m", p.depth_m), ("people.height_m", p.height_m),
                           ("people.speed_mps", p.speed_mps),
                           ("scene.building_depth_m", s.building_depth_m),
                           ("scene.clutter_depth_m", s.clutter_depth_m)):
        if not 0 < lo <= hi:
            problems.append(f"{name} {[lo, hi]} must be 0 < MIN <= MAX")
    if s.building_depth_m[0] < p.depth_m[1] + 1.5:
        problems.append(f"scene.building_depth_m starts at {s.building_depth_m[0]} m: keep it "
                        f"at least 1.5 m beyond people.depth_m's {p.depth_m[1]} m")
    if config.rig.height_m <= 0 or config.rig.baseline_m <= 0 or config.rig.focal_px <= 0:
        problems.append("rig.height_m, rig.baseline_m and rig.focal_px must be positive")
    if problems:
        raise ConfigError("; ".join(problems))


def write_stereo_sequence(
    people_dir: Path | str,
    out: Path | str,
    frames: int,
    seed: int,
    size: tuple[int, int] = (1400, 1024),
    config: StereoSequenceConfig | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SequenceInfo:
    """Render a rectified stereo pedestrian sequence and its ground truth into ``out``.

    Parameters
    ----------
    people_dir : Path
        Tight person crops (any image files, the person filling the height); with a
        ``labels.csv`` (``file, orientation_deg``) only the listed crops, with their angles.
    out : Path
        The sequence folder (written as a whole; an existing non-empty one only with
        ``force``).
    frames : int
    seed : int
        Everything random follows from it: the same seed, the same images and truth.
    size : (int, int)
        ``(W, H)`` px; the focal length scales with ``W``.
    config : StereoSequenceConfig, optional
    force : bool
    progress : callable, optional
        ``progress(done, total)`` after each frame.

    Returns
    -------
    SequenceInfo
        A frame counts as partially occluded when someone with at least half of its mask
        inside the image has 10-90 % of that part hidden by nearer people or objects.

    Raises
    ------
    DataError
        The people folder is missing, holds no image, or has a bad ``labels.csv``.
    ConfigError
        Bad frame count, size or config values.
    OutputExistsError
        ``out`` exists, is not empty, and ``force`` is false.
    """
    config = config or StereoSequenceConfig()
    size = (int(size[0]), int(size[1]))
    _check(config, frames, size)
    out = Path(out)
    check_dir_writable(out, force)
    crops = read_crops(Path(people_dir))
    scene_seq, crowd_seq, noise_seq = np.random.SeedSequence(seed).spawn(3)
    camera = sequence_camera(size, config.rig)
    pose = rig_pose(config.rig)
    street = random_street(config.scene, camera, np.random.default_rng(scene_seq))
    crowd = Crowd(crops, config, camera, np.random.default_rng(crowd_seq))
    noise_rng = np.random.default_rng(noise_seq)
    gain = 1.0 + float(noise_rng.choice([-1.0, 1.0])) * config.sensor.gain_difference
    start = time.perf_counter()
    left_static = render_street(street, camera, pose)
    right_static = render_street(street, camera, pose, right=True)
    street_s = time.perf_counter() - start
    start = time.perf_counter()
    gt_lines: list[str] = []
    people_lines: list[str] = []
    in_view: list[int] = []
    occluded_frames = 0
    counted = 0
    writes: list[Future] = []
    # PNG encoding releases the GIL: it overlaps the next frame's rendering
    with atomic_dir(out, force) as tmp, ThreadPoolExecutor(2) as pool:
        for sub in ("left", "right", "gt"):
            (tmp / sub).mkdir()
        for frame in range(1, frames + 1):
            walkers = crowd.step()
            left, right, truth = render_people(left_static, right_static, walkers, camera, pose)
            name = f"{frame:06d}.png"
            writes.append(pool.submit(_write_png, tmp / "left" / name,
                                      apply_sensor(left, 1.0, config.sensor, noise_rng)))
            writes.append(pool.submit(_write_png, tmp / "right" / name,
                                      apply_sensor(right, gain, config.sensor, noise_rng)))
            while len(writes) > 4:  # a few frames in flight, no more (memory)
                writes.pop(0).result()
            people = []
            for t in sorted(truth, key=lambda t: t.walker.id):
                conf = int(t.visibility >= 0.25 and 2.0 <= t.ground[1] <= 25.0
                           and t.inside >= 0.5)
                counted += conf
                box = [round(b, 2) for b in t.box]
                gt_lines.append(f"{frame},{t.walker.id},{box[0]:.2f},{box[1]:.2f},"
                                f"{box[2]:.2f},{box[3]:.2f},{conf},1,{t.visibility:.4f}")
                people.append({"id": t.walker.id,
                               "ground": [round(t.ground[0], 4), round(t.ground[1], 4)],
                               "orientation_deg": t.walker.orientation_deg,
                               "height_m": round(t.walker.height_m, 4),
                               "visibility": round(t.visibility, 4), "box": box,
                               "source": t.walker.source, "mirrored": t.walker.mirrored,
                               "conf": conf})
            people_lines.append(json.dumps({"frame": frame, "people": people}))
            in_view.append(sum(int(crowd.in_view(w.position)) for w in walkers))
            occluded_frames += int(any(t.inside >= 0.5 and 0.1 <= t.occluded <= 0.9
                                       for t in truth))
            if progress is not None:
                progress(frame, frames)
        for write in writes:
            write.result()
        seconds = time.perf_counter() - start
        info = SequenceInfo(out, frames, size, len(crowd.used), len(gt_lines), counted,
                            len(crops), (min(in_view), float(np.mean(in_view)), max(in_view)),
                            occluded_frames / frames, 1000.0 * seconds / frames, street_s)
        (tmp / "gt" / "gt.txt").write_text("".join(line + "\n" for line in gt_lines),
                                           encoding="utf-8")
        (tmp / "gt" / "people.jsonl").write_text("".join(line + "\n" for line in people_lines),
                                                 encoding="utf-8")
        provenance = _provenance(info, Path(people_dir), seed, config, crowd, gain)
        (tmp / "gt" / "provenance.json").write_text(json.dumps(provenance, indent=2) + "\n",
                                                    encoding="utf-8")
        (tmp / "seqinfo.ini").write_text(
            f"[Sequence]\nname={out.name}\nimDir=left\nframeRate={config.fps:g}\n"
            f"seqLength={frames}\nimWidth={size[0]}\nimHeight={size[1]}\nimExt=.png\n",
            encoding="utf-8")
        write_rig(tmp / "rig.yaml", synthetic_rig(camera))
        write_ground(tmp / "ground.yaml", true_plane(pose, camera),
                     provenance={"generator": "frog synth stereo-sequence", "seed": seed})
    return info


def _write_png(path: Path, image: np.ndarray) -> None:
    # noisy frames hardly compress: Huffman coding only, twice as fast as the default
    if not cv2.imwrite(str(path), image, _PNG):
        raise DataError(f"could not write image {path}: check the free space and the folder")


def _provenance(info: SequenceInfo, people_dir: Path, seed: int,
                config: StereoSequenceConfig, crowd: Crowd, gain: float) -> dict:
    return {
        "generator": "frog synth stereo-sequence",
        "frog_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "seed": seed,
        "people_dir": str(people_dir),
        "frames": info.frames,
        "size": list(info.size),
        "config": config_to_dict(config),
        "right_gain": gain,
        "counts": {
            "tracks": info.tracks, "gt_boxes": info.boxes, "gt_boxes_counted": info.counted_boxes,
            "crops_available": info.crops_available,
            "crops_exhausted": info.tracks == info.crops_available,
            "people_in_view": {"min": info.people_in_view[0],
                               "mean": round(info.people_in_view[1], 3),
                               "max": info.people_in_view[2]},
            "occlusion_frame_share": round(info.occlusion_frame_share, 4),
        },
        "occlusion_rule": "a frame counts when someone with >= 50 % of its mask in the image "
                          "has 10-90 % of that part hidden by nearer people or objects",
        "mask": "silhouette prior refined by GrabCut (seeded; rows it loses keep the "
                "silhouette), feathered",
        "crops_used": [{"id": w.id, "source": w.source, "mirrored": w.mirrored,
                        "orientation_deg": w.orientation_deg, "height_m": round(w.height_m, 4),
                        "speed_mps": round(w.speed_mps, 4)} for w in crowd.used],
        "ms_per_frame": round(info.ms_per_frame, 1),
        "street_s": round(info.street_s, 2),
    }

"""Synthetic floor scenes: a camera at a known height, pitch and roll over a textured floor
with people-sized boxes standing on it and a wall behind, ray-cast exactly.

Gives the exact disparity of the left view (for ground-plane tests: add noise and holes) and
a textured stereo pair (for disparity tests) whose texture is fixed to the surfaces, so both
views agree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from frogcli.geometry.ground import GroundCamera, GroundPlane, floor_axes, plane_from_normal
from frogcli.geometry.rig import StereoRig


@dataclass(frozen=True)
class Box:
    """An upright box on the floor: centre ``(x, y)`` on the floor (m, ``y`` forward from
    the camera's foot point), ``width`` (x), ``depth`` (y) and ``height`` (m)."""

    x: float
    y: float
    width: float = 0.5
    depth: float = 0.3
    height: float = 1.75


@dataclass(frozen=True)
class FloorScene:
    """Camera pose over the floor and what stands on it.

    Attributes
    ----------
    height_m, pitch_deg, roll_deg : float
        Camera pose (see :mod:`frogcli.geometry.ground` for the conventions).
    boxes : tuple of Box
    wall_y_m : float or None
        A wall facing the camera at this forward floor distance (``None``: open floor).
    floor_extent_m : float
        Half-size of the floor square; beyond it is background (no disparity).
    """

    height_m: float = 1.2
    pitch_deg: float = 10.0
    roll_deg: float = 0.0
    boxes: tuple[Box, ...] = field(default_factory=lambda: (
        Box(-1.0, 3.0), Box(0.6, 4.5), Box(1.8, 6.0, height=1.6), Box(-2.0, 7.5)))
    wall_y_m: float | None = 12.0
    floor_extent_m: float = 30.0


def camera_rotation(scene: FloorScene) -> np.ndarray:
    """(3, 3) rotation from floor axes (x right, y forward, z up) to camera axes."""
    p, r = np.radians(scene.pitch_deg), np.radians(scene.roll_deg)
    level = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ rx @ level


def true_plane(scene: FloorScene, camera: GroundCamera) -> GroundPlane:
    """The scene's floor as a :class:`GroundPlane` of the left camera."""
    down = camera_rotation(scene) @ np.array([0.0, 0.0, -1.0])
    return plane_from_normal(down, scene.height_m, camera, "synthetic")


def _cast(scene: FloorScene, camera: GroundCamera, centre_cam: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Depth ``Z`` (camera frame, inf where nothing is hit) and the floor-frame hit points."""
    rot = camera_rotation(scene)
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64),
                       np.arange(camera.height, dtype=np.float64))
    rays = np.stack([(u - camera.cx) / camera.focal_px, (v - camera.cy) / camera.focal_px,
                     np.ones_like(u)], axis=-1)
    dirs = rays @ rot  # rows: rot.T @ ray, the ray in floor axes
    origin = rot.T @ centre_cam + np.array([0.0, 0.0, scene.height_m])
    best = np.full(u.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = -origin[2] / dirs[..., 2]
        hit = t_floor > 0
        px = origin[0] + t_floor * dirs[..., 0]
        py = origin[1] + t_floor * dirs[..., 1]
        hit &= (np.abs(px) < scene.floor_extent_m) & (np.abs(py) < scene.floor_extent_m)
        best = np.where(hit, t_floor, best)
        if scene.wall_y_m is not None:
            t_wall = (scene.wall_y_m - origin[1]) / dirs[..., 1]
            best = np.where((t_wall > 0) & (t_wall < best)
                            & (origin[2] + t_wall * dirs[..., 2] >= 0), t_wall, best)
        for box in scene.boxes:
            lo = np.array([box.x - box.width / 2, box.y - box.depth / 2, 0.0])
            hi = np.array([box.x + box.width / 2, box.y + box.depth / 2, box.height])
            t1 = (lo - origin) / dirs
            t2 = (hi - origin) / dirs
            t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
            ok = (t_far >= t_near) & (t_near > 0) & (t_near < best)
            best = np.where(ok, t_near, best)
    points = origin + best[..., None] * dirs
    return best, points  # t along rays with unit z in camera axes: t is the depth Z


def render_disparity(scene: FloorScene, camera: GroundCamera) -> np.ndarray:
    """Exact left disparity ``f B / Z`` (px, float32, ``inf`` where nothing is hit)."""
    depth, _ = _cast(scene, camera, np.zeros(3))
    with np.errstate(divide="ignore"):
        return (camera.focal_px * camera.baseline_m / depth).astype(np.float32)


def degrade(disparity: np.ndarray, noise_px: float, hole_share: float,
            rng: np.random.Generator) -> np.ndarray:
    """Disparity with Gaussian noise (px) and random square holes covering ``hole_share``."""
    out = disparity + rng.normal(0.0, noise_px, disparity.shape).astype(np.float32)
    h, w = disparity.shape
    holes = np.zeros((h, w), bool)
    side = max(2, min(h, w) // 25)
    while holes.mean() < hole_share:
        y, x = rng.integers(0, h - side), rng.integers(0, w - side)
        holes[y:y + side, x:x + side] = True
    out[holes] = np.inf
    return out


def _texture(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Grey levels (uint8) of a random multi-scale texture fixed to floor-frame points."""
    freqs = rng.normal(size=(24, 3))
    freqs /= np.linalg.norm(freqs, axis=1, keepdims=True)
    freqs *= (2 * np.pi / np.geomspace(0.8, 0.03, 24))[:, None]
    phases = rng.uniform(0, 2 * np.pi, 24)
    amps = np.geomspace(1.0, 0.5, 24)
    value = np.zeros(points.shape[:2])
    finite = np.all(np.isfinite(points), axis=-1)
    pts = np.where(finite[..., None], points, 0.0)
    for f, ph, a in zip(freqs, phases, amps, strict=True):
        value += a * np.sin(pts @ f + ph)
    value = 128 + 110 * value / np.abs(value).max()
    value[~finite] = 90
    return np.clip(value, 0, 255).astype(np.uint8)


def render_pair(scene: FloorScene, camera: GroundCamera, seed: int = 0
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A rectified stereo pair of the scene and its exact left disparity.

    Returns
    -------
    left, right : (H, W) uint8
        Grey images (the right camera ``baseline_m`` to the right of the left one).
    disparity : (H, W) float32
        px, ``inf`` where nothing is hit.
    """
    depth_l, pts_l = _cast(scene, camera, np.zeros(3))
    _, pts_r = _cast(scene, camera, np.array([camera.baseline_m, 0.0, 0.0]))
    left = _texture(pts_l, np.random.default_rng(seed))
    right = _texture(pts_r, np.random.default_rng(seed))
    with np.errstate(divide="ignore"):
        disparity = (camera.focal_px * camera.baseline_m / depth_l).astype(np.float32)
    return left, right, disparity


def synthetic_rig(camera: GroundCamera) -> StereoRig:
    """An ideal rectified rig (no distortion, identity rectification) of ``camera``."""
    f, cx, cy, b = camera.focal_px, camera.cx, camera.cy, camera.baseline_m
    k = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    eye = np.eye(3)
    p1 = np.hstack([k, np.zeros((3, 1))])
    p2 = np.hstack([k, np.array([[-f * b], [0.0], [0.0]])])
    q = np.array([[1.0, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, 1 / b, 0]])
    t = np.array([-b, 0.0, 0.0])
    skew = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    kinv = np.linalg.inv(k)
    return StereoRig("pinhole", "plumb_bob", (camera.width, camera.height), k, np.zeros(5), k,
                     np.zeros(5), eye, t, skew, kinv.T @ skew @ kinv, eye, eye, p1, p2, q,
                     board=(9, 6), square_size=1.0)


DEMO_CAMERA = GroundCamera(500.0, 320.0, 240.0, 0.12, 640, 480)


def write_floor_scene(folder: Path | str, scene: FloorScene | None = None,
                      camera: GroundCamera = DEMO_CAMERA, seed: int = 0,
                      force: bool = False) -> Path:
    """Write a synthetic floor scene for demos: ``rig.yaml``, ``pairs/left01.png`` +
    ``right01.png``, ``disparity.pfm`` (exact) and ``markers.yaml`` (9 floor markers with
    their floor positions, metres).

    Returns
    -------
    Path
        ``folder``, written as a whole (an existing non-empty one only with ``force``).
    """
    import cv2
    import yaml

    from frogcli.io.atomic import atomic_dir
    from frogcli.io.pfm import write_pfm
    from frogcli.io.rig import write_rig

    scene = scene or FloorScene()
    folder = Path(folder)
    left, right, disparity = render_pair(scene, camera, seed)
    plane = true_plane(scene, camera)
    origin, right_axis, forward = floor_axes(plane)
    floor = np.array([(x, y) for x in (-0.5, 0.0, 0.3) for y in (2.0, 3.5, 5.0)])
    u, v = plane.ground_to_image(*(origin + floor[:, :1] * right_axis
                                   + floor[:, 1:] * forward)[:, [0, 2]].T)
    with atomic_dir(folder, force) as tmp:
        write_rig(tmp / "rig.yaml", synthetic_rig(camera))
        (tmp / "pairs").mkdir()
        cv2.imwrite(str(tmp / "pairs" / "left01.png"), left)
        cv2.imwrite(str(tmp / "pairs" / "right01.png"), right)
        write_pfm(tmp / "disparity.pfm", disparity)
        markers = [{"u": float(a), "v": float(b), "x": float(x), "y": float(y)}
                   for a, b, (x, y) in zip(u, v, floor, strict=True)]
        (tmp / "markers.yaml").write_text(yaml.safe_dump(
            {"markers": markers, "truth": {"height_m": scene.height_m,
                                           "pitch_deg": scene.pitch_deg,
                                           "roll_deg": scene.roll_deg}}, sort_keys=False))
    return folder

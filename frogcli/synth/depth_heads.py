"""Generated Kinect depth frames of a head at known poses, written in the Biwi format.

Real labelled depth frames are scarce, so the forest learns from renders of the Biwi
template head (``headpose/biwi-01-template.obj`` of the shared data, mm, nose towards -z,
crown towards -y: upright and facing the camera at pitch = yaw = roll = 0), scaled and
smoothly deformed per frame, at random poses (Biwi's ranges: yaw ±75°, pitch ±60°, roll
±40°) and distances (0.7–1.6 m), seen by a Kinect (f = 575.8 px, 640×480).

A frame is a numpy z-buffer of the mesh's triangles, with a neck (cylinder) and a torso
(ellipsoid) below the head, box-shaped clutter and a back wall, then the sensor: disparity
quantised to 1/8 px (a 75 mm baseline), depth noise growing with the square of the distance,
holes at depth edges, at grazing angles and in random blobs. The head centre is the
template's origin; ``R`` maps template to camera coordinates (:mod:`frogcli.io.biwi`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.io.atomic import atomic_dir
from frogcli.io.biwi import (
    KINECT,
    DepthIntrinsics,
    HeadPose,
    write_depth_bin,
    write_depth_cal,
    write_pose_txt,
)

KINECT_BASELINE_MM = 75.0
TEMPLATE_NAME = "biwi-01-template.obj"


@dataclass(frozen=True)
class DepthHeadsConfig:
    """What the generated frames look like.

    Attributes
    ----------
    yaw_deg, pitch_deg, roll_deg : float
        Poses are uniform in ``±`` these (degrees).
    distance_m : (float, float)
        Range of the head centre's depth (m).
    head_scale : (float, float)
        Range of the per-axis scale of the template.
    deform : float
        Strength of the smooth random deformation (share of the head size).
    torso : bool
        Render a neck and a torso below the head.
    clutter : (int, int)
        Range of the number of clutter boxes.
    noise_mm_at_1m : float
        Depth noise standard deviation at 1 m (grows with z²).
    quantise : bool
        Quantise to the Kinect's 1/8 px disparity steps.
    blob_holes : float
        Share of pixels lost in random blobs.
    edge_hole_px : int
        Width of the holes along depth edges (px).
    grazing_cos : float
        Pixels whose surface normal makes a cosine below this with the view ray are holes.
    """

    yaw_deg: float = 75.0
    pitch_deg: float = 60.0
    roll_deg: float = 40.0
    distance_m: tuple[float, float] = (0.7, 1.6)
    head_scale: tuple[float, float] = (0.9, 1.1)
    deform: float = 0.06
    torso: bool = True
    clutter: tuple[int, int] = (0, 3)
    noise_mm_at_1m: float = 1.5
    quantise: bool = True
    blob_holes: float = 0.01
    edge_hole_px: int = 1
    grazing_cos: float = 0.12


@dataclass(frozen=True)
class RenderedFrame:
    """One generated frame.

    Attributes
    ----------
    depth : (H, W) uint16
        Depth (mm), 0 = none.
    head_mask : (H, W) bool
        Pixels of the head mesh (before holes).
    pose : HeadPose
    """

    depth: np.ndarray
    head_mask: np.ndarray
    pose: HeadPose


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: ``vertices`` (V, 3) float64 mm, ``faces`` (F, 3) int64."""

    vertices: np.ndarray
    faces: np.ndarray


def default_template_path() -> Path:
    """The Biwi template in the shared data (``FROG_SHARED_DATA`` or ``../shared/data``)."""
    env = os.environ.get("FROG_SHARED_DATA")
    root = Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "data"
    return root / "headpose" / TEMPLATE_NAME


def read_obj(path: Path) -> Mesh:
    """Vertices and triangles of a Wavefront OBJ (``v`` and ``f`` lines; polygons fanned).

    Raises
    ------
    DataError
        Missing file, no triangles, or face indices out of range.
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise DataError(f"cannot read the head template {path}: {exc.strerror} (pass "
                        "--template or set FROG_SHARED_DATA)") from None
    vertices, faces = [], []
    for line in lines:
        if line.startswith("v "):
            vertices.append([float(v) for v in line.split()[1:4]])
        elif line.startswith("f "):
            idx = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
            faces += [[idx[0], idx[i], idx[i + 1]] for i in range(1, len(idx) - 1)]
    v = np.array(vertices, np.float64).reshape(-1, 3)
    f = np.array(faces, np.int64).reshape(-1, 3)
    if f.size == 0 or f.min() < 0 or f.max() >= len(v):
        raise DataError(f"{path}: no triangles, or face indices outside the {len(v)} vertices")
    return Mesh(v, f)


def deform_mesh(mesh: Mesh, rng: np.random.Generator, cfg: DepthHeadsConfig) -> Mesh:
    """The template scaled per axis and smoothly bent (its origin, the centre, stays put)."""
    v = mesh.vertices
    scale = rng.uniform(*cfg.head_scale, size=3)
    # Low-order polynomial displacement over the head's extent (~100 mm): a smooth change of
    # shape (a longer chin, a flatter face, a rounder skull) rather than noise.
    u = v / 100.0
    basis = np.stack([u[:, 0] * u[:, 1], u[:, 1] ** 2, u[:, 0] ** 2, u[:, 1] * u[:, 2],
                      u[:, 2] ** 2, u[:, 0] * u[:, 2]], axis=1)
    coef = rng.normal(0.0, cfg.deform * 100.0, size=(6, 3))
    return Mesh(v * scale + basis @ coef, mesh.faces)


def random_pose(rng: np.random.Generator, cfg: DepthHeadsConfig,
                intr: DepthIntrinsics = KINECT) -> HeadPose:
    """A pose uniform in the config's ranges, the head well inside the image."""
    pitch = rng.uniform(-cfg.pitch_deg, cfg.pitch_deg)
    yaw = rng.uniform(-cfg.yaw_deg, cfg.yaw_deg)
    roll = rng.uniform(-cfg.roll_deg, cfg.roll_deg)
    z = 1000.0 * rng.uniform(*cfg.distance_m)
    u = rng.uniform(0.2 * intr.width, 0.8 * intr.width)
    v = rng.uniform(0.18 * intr.height, 0.6 * intr.height)
    centre = np.array([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z])
    return HeadPose.from_angles_deg(centre, pitch, yaw, roll)


def rasterise(points: np.ndarray, faces: np.ndarray, intr: DepthIntrinsics,
              zbuf: np.ndarray) -> np.ndarray:
    """Z-buffer triangles of camera-frame ``points`` (mm) into ``zbuf`` (in place).

    Returns
    -------
    (H, W) bool: pixels this mesh won.
    """
    h, w = zbuf.shape
    z = points[:, 2]
    uv = np.stack([intr.fx * points[:, 0] / z + intr.cx,
                   intr.fy * points[:, 1] / z + intr.cy], axis=1)
    tri = uv[faces]                                           # (F, 3, 2)
    tz = z[faces]
    # pixel centres at integers: only those inside a triangle's bounding box can be in it
    lo = np.maximum(np.ceil(tri.min(axis=1) - 1e-9).astype(np.int64), 0)
    hi = np.minimum(np.floor(tri.max(axis=1) + 1e-9).astype(np.int64), [w - 1, h - 1])
    size = np.maximum(hi - lo + 1, 0)
    count = size[:, 0] * size[:, 1]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    den = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    keep = (count > 0) & (tz.min(axis=1) > 0) & (np.abs(den) > 1e-12)
    tri, lo, size, count, den = tri[keep], lo[keep], size[keep], count[keep], den[keep]
    inv_z = 1.0 / tz[keep]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # barycentric coordinates are affine in the pixel: their gradients once per triangle
    g1 = np.stack([b[:, 1] - c[:, 1], c[:, 0] - b[:, 0]], axis=1) / den[:, None]
    g2 = np.stack([c[:, 1] - a[:, 1], a[:, 0] - c[:, 0]], axis=1) / den[:, None]
    fid = np.repeat(np.arange(count.size), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    px = lo[fid, 0] + local % size[fid, 0]
    py = lo[fid, 1] + local // size[fid, 0]
    dx = px - c[fid, 0]
    dy = py - c[fid, 1]
    l1 = g1[fid, 0] * dx + g1[fid, 1] * dy
    l2 = g2[fid, 0] * dx + g2[fid, 1] * dy
    l3 = 1.0 - l1 - l2
    inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9)  # shared edges: no cracks
    f = fid[inside]
    # perspective-correct depth: 1/z is affine in the image
    depth = 1.0 / (l1[inside] * inv_z[f, 0] + l2[inside] * inv_z[f, 1]
                   + l3[inside] * inv_z[f, 2])
    flat = py[inside] * w + px[inside]
    # the nearest surface of each pixel: sorted by pixel, then depth, the first of each
    order = np.lexsort((depth, flat))
    flat, depth = flat[order], depth[order]
    first = np.ones(flat.size, bool)
    first[1:] = flat[1:] != flat[:-1]
    flat, depth = flat[first], depth[first]
    zflat = zbuf.reshape(-1)
    won = depth < zflat[flat]
    zflat[flat[won]] = depth[won]
    mask = np.zeros(h * w, bool)
    mask[flat[won]] = True
    return mask.reshape(h, w)


def _rays(intr: DepthIntrinsics, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """(h, w, 3) viewing rays with z = 1 of the pixels ``x0..x1-1``, ``y0..y1-1``."""
    v, u = np.mgrid[y0:y1, x0:x1]
    return np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy,
                     np.ones(u.shape)], axis=-1)


def _window(intr: DepthIntrinsics, corners: np.ndarray) -> tuple[int, int, int, int] | None:
    """Pixel window holding the projections of 3-D ``corners`` (mm), or None if outside."""
    if (corners[:, 2] <= 1).any():
        return 0, 0, intr.width, intr.height
    u = intr.fx * corners[:, 0] / corners[:, 2] + intr.cx
    v = intr.fy * corners[:, 1] / corners[:, 2] + intr.cy
    x0, x1 = max(0, int(np.floor(u.min()))), min(intr.width, int(np.ceil(u.max())) + 1)
    y0, y1 = max(0, int(np.floor(v.min()))), min(intr.height, int(np.ceil(v.max())) + 1)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def _cube(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def _ellipsoid(zbuf: np.ndarray, intr: DepthIntrinsics, centre: np.ndarray,
               axes: np.ndarray, rotation: np.ndarray) -> None:
    """Ray-cast an ellipsoid (mm) into ``zbuf`` (in place), within its image window."""
    r = float(axes.max())
    window = _window(intr, _cube(centre - r, centre + r))
    if window is None:
        return
    x0, y0, x1, y1 = window
    # in the ellipsoid's frame, scaled to a unit sphere: |o + t d| = 1
    d = (_rays(intr, x0, y0, x1, y1) @ rotation) / axes
    o = (-centre @ rotation) / axes
    qa = (d * d).sum(-1)
    qb = 2 * (d @ o)
    qc = float(o @ o) - 1.0
    disc = qb * qb - 4 * qa * qc
    t = np.where(disc > 0, (-qb - np.sqrt(np.maximum(disc, 0))) / (2 * qa), np.inf)
    t[t <= 0] = np.inf
    view = zbuf[y0:y1, x0:x1]
    np.minimum(view, t, out=view)  # t is the depth: the rays have z = 1


def _box(zbuf: np.ndarray, intr: DepthIntrinsics, lo: np.ndarray, hi: np.ndarray) -> None:
    """Ray-cast an axis-aligned box (mm) into ``zbuf`` (in place), within its window."""
    window = _window(intr, _cube(lo, hi))
    if window is None:
        return
    x0, y0, x1, y1 = window
    d = _rays(intr, x0, y0, x1, y1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = lo / d
        t2 = hi / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tmax >= tmin) & (tmin > 0)
    view = zbuf[y0:y1, x0:x1]
    np.minimum(view, np.where(hit, tmin, np.inf), out=view)


def sensor(zbuf: np.ndarray, intr: DepthIntrinsics, rng: np.random.Generator,
           cfg: DepthHeadsConfig) -> np.ndarray:
    """A structured-light sensor's view of an ideal depth (mm, inf = nothing): uint16 mm."""
    z = np.where(np.isfinite(zbuf), zbuf, 0.0)
    valid = z > 0
    noisy = z + rng.normal(0.0, 1.0, z.shape) * cfg.noise_mm_at_1m * (z / 1000.0) ** 2
    if cfg.quantise:
        fb = intr.fx * KINECT_BASELINE_MM
        disparity = np.round(8.0 * fb / np.maximum(noisy, 1.0)) / 8.0
        noisy = fb / np.maximum(disparity, 1e-6)
    # edges and normals in float32 and OpenCV: exact enough for the hole masks, and the
    # most time of a render went here in float64
    z32 = z.astype(np.float32)
    holes = np.zeros(z.shape, bool)
    # depth edges: the projector's shadow and the matcher's failures
    jump = np.float32(40.0)
    edge = np.zeros(z.shape, np.uint8)
    edge[:, 1:] |= np.abs(np.diff(z32, axis=1)) > jump
    edge[1:, :] |= np.abs(np.diff(z32, axis=0)) > jump
    if cfg.edge_hole_px > 0:
        kernel = np.ones((1, 2 * cfg.edge_hole_px + 1), np.uint8)
        edge = cv2.dilate(edge, kernel)
        holes |= edge.astype(bool) & (rng.random(z.shape) < 0.7)
    # grazing angles, from the ideal depth's normals (central differences, as np.gradient):
    # cos < g  <=>  |n_xy|^2 > 1 / g^2 - 1
    gy = cv2.Sobel(z32, cv2.CV_32F, 0, 1, ksize=1, borderType=cv2.BORDER_REPLICATE)
    gx = cv2.Sobel(z32, cv2.CV_32F, 1, 0, ksize=1, borderType=cv2.BORDER_REPLICATE)
    zs = np.maximum(z32, np.float32(1.0))
    nx = gx * np.float32(0.5 * intr.fx) / zs
    ny = gy * np.float32(0.5 * intr.fy) / zs
    grazing = (nx * nx + ny * ny) > np.float32(1.0 / cfg.grazing_cos ** 2 - 1.0)
    holes |= valid & grazing & ~edge.astype(bool)
    if cfg.blob_holes > 0:
        seeds = (rng.random(z.shape) < cfg.blob_holes / 12.0).astype(np.uint8)
        holes |= cv2.dilate(seeds, np.ones((3, 3), np.uint8), iterations=1).astype(bool)
    out = np.where(valid & ~holes, np.clip(np.round(noisy), 1, 65535), 0)
    return out.astype(np.uint16)


def render_frame(template: Mesh, rng: np.random.Generator,
                 cfg: DepthHeadsConfig | None = None,
                 intr: DepthIntrinsics = KINECT) -> RenderedFrame:
    """One frame: a deformed head at a random pose, torso, clutter, sensor effects."""
    cfg = cfg or DepthHeadsConfig()
    mesh = deform_mesh(template, rng, cfg)
    pose = random_pose(rng, cfg, intr)
    zbuf = np.full((intr.height, intr.width), np.inf)
    # background first: wall and clutter, then the body, then the head wins its pixels
    zbuf[:] = pose.center_mm[2] + rng.uniform(600, 2500)  # a wall facing the camera
    for _ in range(int(rng.integers(cfg.clutter[0], cfg.clutter[1] + 1))):
        size = rng.uniform(80, 600, size=3)
        corner = np.array([rng.uniform(-1200, 1200), rng.uniform(-900, 600),
                           rng.uniform(600, 2600)])
        # keep clutter off the head's line of sight
        far_enough = abs(corner[2] - pose.center_mm[2]) > 250
        ray = pose.center_mm / pose.center_mm[2] * (corner[2] + size[2] / 2)
        clear = (np.abs(ray[:2] - (corner[:2] + size[:2] / 2)) > size[:2] / 2 + 200).any()
        if far_enough or clear:
            _box(zbuf, intr, corner, corner + size)
    if cfg.torso:
        turn = np.radians(rng.uniform(-25, 25) + 0.3 * pose.angles_deg[1])
        body = np.array([[np.cos(turn), 0, np.sin(turn)], [0, 1, 0],
                         [-np.sin(turn), 0, np.cos(turn)]])
        neck_top = pose.center_mm + np.array([0.0, 60.0, 20.0])
        _ellipsoid(zbuf, intr, neck_top + np.array([0.0, 80.0, 0.0]),
                   np.array([55.0, 110.0, 55.0]), np.eye(3))
        torso_centre = pose.center_mm + np.array([0.0, 450.0, 60.0])
        _ellipsoid(zbuf, intr, torso_centre, np.array([rng.uniform(190, 240), 300.0,
                                                       rng.uniform(110, 150)]), body)
    points = mesh.vertices @ pose.rotation.T + pose.center_mm
    head = rasterise(points, mesh.faces, intr, zbuf)
    depth = sensor(zbuf, intr, rng, cfg)
    return RenderedFrame(depth, head, pose)


@dataclass(frozen=True)
class DepthHeadsInfo:
    """What ``write_depth_heads`` wrote: ``path``, ``frames``, ``seed``, ``ms_per_frame``."""

    path: Path
    frames: int
    seed: int
    ms_per_frame: float


def generate_frames(template: Mesh, count: int, seed: int,
                    cfg: DepthHeadsConfig | None = None,
                    progress: Callable[[int, int], None] | None = None
                    ) -> list[RenderedFrame]:
    """``count`` frames in memory; frame ``i`` depends only on ``(seed, i)``."""
    frames = []
    for i in range(count):
        frames.append(render_frame(template, np.random.default_rng([seed, i]), cfg))
        if progress is not None:
            progress(i + 1, count)
    return frames


def write_depth_heads(output: Path, count: int, seed: int, template_path: Path | None = None,
                      cfg: DepthHeadsConfig | None = None, force: bool = False,
                      progress: Callable[[int, int], None] | None = None) -> DepthHeadsInfo:
    """Render ``count`` frames into a Biwi sequence folder.

    Writes ``frame_NNNNN_depth.bin`` and ``frame_NNNNN_pose.txt`` (1-based, 5 digits),
    ``depth.cal`` and ``provenance.json`` (seed, template, settings), atomically.

    Raises
    ------
    DataError
        The template cannot be read, or ``count`` < 1.
    OutputExistsError
        ``output`` exists and is not empty, without ``force``.
    """
    if count < 1:
        raise DataError(f"--frames {count}: at least one frame")
    cfg = cfg or DepthHeadsConfig()
    template_path = Path(template_path) if template_path else default_template_path()
    template = read_obj(template_path)
    start = time.perf_counter()
    with atomic_dir(Path(output), force) as tmp:
        write_depth_cal(tmp / "depth.cal", KINECT)
        for i in range(count):
            frame = render_frame(template, np.random.default_rng([seed, i]), cfg)
            write_depth_bin(tmp / f"frame_{i + 1:05d}_depth.bin", frame.depth)
            write_pose_txt(tmp / f"frame_{i + 1:05d}_pose.txt", frame.pose)
            if progress is not None:
                progress(i + 1, count)
        provenance = {"generator": "frog synth headpose", "seed": seed, "frames": count,
                      "template": str(template_path), "intrinsics": asdict(KINECT),
                      "config": asdict(cfg)}
        (tmp / "provenance.json").write_text(json.dumps(provenance, indent=2) + "\n")
    ms = 1000.0 * (time.perf_counter() - start) / count
    return DepthHeadsInfo(Path(output), count, seed, ms)

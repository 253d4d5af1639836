"""The static street of a generated sequence: building fronts, crates and person-like clutter
on a paved floor, ray-cast exactly in either view.

Every surface is textured as a function of the 3D point it shows (band-limited so it does
not alias), so the two views agree and the disparity is ``f B / Z`` everywhere. The street
is rendered once per sequence; the people are composited on it (:mod:`.render`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frogcli.geometry.ground import GroundCamera
from frogcli.synth.ground import FloorScene, camera_rotation
from frogcli.synth.sequence.config import SceneConfig, _project

_LIGHT = np.array([-0.45, -0.55, 0.70]) / np.linalg.norm([-0.45, -0.55, 0.70])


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

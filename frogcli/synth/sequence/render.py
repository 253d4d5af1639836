"""Compositing the people into the street's two views, and the sensor.

Each person is an upright billboard on the floor, fronto-parallel to the rig, projected into
each view by the homography of its 3D quad, blended with its soft mask, depth-tested against
the street and the other people, and painted far to near; its visible share is measured on
the way (the ground truth of a frame). The sensor adds blur, a gain and noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from frogcli.geometry.ground import GroundCamera
from frogcli.synth.ground import FloorScene
from frogcli.synth.sequence.config import SensorConfig, _project, floor_to_camera
from frogcli.synth.sequence.crowd import Walker
from frogcli.synth.sequence.street import StaticView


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

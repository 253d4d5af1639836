"""Generated face images with exact 68-point iBUG landmarks, for tests and demos.

A procedural 3-D face (jaw, brows, nose, eyes, lips in the iBUG order) is posed (yaw, pitch,
roll), deformed (mouth opening, eye opening, face width), projected and drawn as a cartoon:
skin-coloured head, dark brows, eyes with iris, nose lines, lips, on a noisy background. The
points are the projected template, so they are exact. Not a face model of anyone: it only
has to give patch experts and fitters something with the right structure to learn.
"""

from __future__ import annotations

import cv2
import numpy as np

from frogcli.models.pdm import rotation_matrix


def template_face() -> np.ndarray:
    """The neutral 3-D template, (68, 3) model units (face about 1 wide), +z to the camera."""
    t = np.linspace(-0.55 * np.pi, 0.55 * np.pi, 17)
    jaw = np.stack([0.5 * np.sin(t), 0.55 * np.cos(t) - 0.1, 0.2 * np.cos(t) - 0.25], axis=1)
    bx = np.linspace(-0.42, -0.1, 5)
    brow_l = np.stack([bx, -0.33 - 0.06 * np.sin(np.linspace(0.3, 2.8, 5)), np.full(5, 0.0)],
                      axis=1)
    brow_r = brow_l[::-1] * [-1, 1, 1]
    bridge = np.stack([np.zeros(4), np.linspace(-0.2, 0.05, 4), np.linspace(0.05, 0.25, 4)],
                      axis=1)
    nostrils = np.stack([np.linspace(-0.1, 0.1, 5), np.full(5, 0.1),
                         [0.1, 0.13, 0.15, 0.13, 0.1]], axis=1)
    ang = np.radians([180, 120, 60, 0, -60, -120])

    def eye(cx: float) -> np.ndarray:
        return np.stack([cx + 0.1 * np.cos(ang), -0.17 - 0.04 * np.sin(ang),
                         np.full(6, -0.02)], axis=1)

    outer_t = np.linspace(np.pi, 0, 7)
    outer_top = np.stack([0.2 * np.cos(outer_t), 0.27 - 0.05 * np.sin(outer_t) - 0.01,
                          np.full(7, 0.05)], axis=1)
    outer_b = np.linspace(0.2 * np.pi, 0.8 * np.pi, 5)
    outer_bot = np.stack([0.2 * np.cos(outer_b), 0.27 + 0.06 * np.sin(outer_b),
                          np.full(5, 0.05)], axis=1)
    inner_t = np.linspace(np.pi, 0, 5)
    inner_top = np.stack([0.14 * np.cos(inner_t), 0.27 - 0.015 * np.sin(inner_t),
                          np.full(5, 0.05)], axis=1)
    inner_b = np.linspace(0.25 * np.pi, 0.75 * np.pi, 3)
    inner_bot = np.stack([0.14 * np.cos(inner_b), 0.27 + 0.015 * np.sin(inner_b),
                          np.full(3, 0.05)], axis=1)
    return np.vstack([jaw, brow_l, brow_r, bridge, nostrils, eye(-0.2), eye(0.2),
                      outer_top, outer_bot, inner_top, inner_bot])


def face_shape(rng: np.random.Generator, max_yaw_deg: float = 30.0) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """A random deformed and posed 3-D face.

    Returns
    -------
    shape : (68, 3) float
        Rotated shape (model units).
    pose_deg : (3,) float
        Pitch, yaw, roll in degrees.
    """
    shape = template_face()
    shape[:, 0] *= rng.uniform(0.9, 1.1)
    shape[:, 1] *= rng.uniform(0.92, 1.08)
    open_mouth = rng.uniform(0.0, 0.06)
    shape[[55, 56, 57, 58, 59, 65, 66, 67], 1] += open_mouth
    shape[[8, 7, 9], 1] += open_mouth * 0.6
    eye_open = rng.uniform(0.6, 1.3)
    for lo in (36, 42):
        centre = shape[lo:lo + 6, 1].mean()
        shape[lo:lo + 6, 1] = centre + (shape[lo:lo + 6, 1] - centre) * eye_open
    shape += rng.normal(0.0, 0.004, shape.shape)
    pose = np.array([rng.uniform(-10, 10), rng.uniform(-max_yaw_deg, max_yaw_deg),
                     rng.uniform(-10, 10)])
    R = rotation_matrix(*np.radians(pose))
    return shape @ R.T, pose


def render_face(rng: np.random.Generator, size: int = 160, max_yaw_deg: float = 30.0
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random cartoon face image and its landmarks.

    Parameters
    ----------
    rng : numpy Generator
    size : int
        Image side, pixels.
    max_yaw_deg : float
        Yaw is uniform in +- this.

    Returns
    -------
    image : (size, size) uint8
    points : (68, 2) float64
        0-based (x, y) pixels.
    pose_deg : (3,) float64
        Pitch, yaw, roll.
    """
    shape, pose = face_shape(rng, max_yaw_deg)
    scale = size * rng.uniform(0.42, 0.52)
    centre = size / 2.0 + rng.uniform(-0.05, 0.05, 2) * size
    pts = scale * shape[:, :2] + centre
    img = np.full((size, size), 0, np.float32)
    img += rng.uniform(40, 200)
    img += cv2.GaussianBlur(rng.normal(0, 40, (size, size)).astype(np.float32), (0, 0), 3)

    def poly(idx: list[int] | np.ndarray) -> np.ndarray:
        return np.rint(pts[idx] * 16).astype(np.int32)

    skin = float(rng.uniform(120, 220))
    head = np.vstack([pts[:17], pts[[26, 24, 19, 17]] + [0, -0.25 * scale]])
    cv2.fillPoly(img, [np.rint(head * 16).astype(np.int32)], skin, cv2.LINE_AA, 4)
    dark = skin * 0.35
    thick = max(1, round(scale * 0.03))
    cv2.polylines(img, [poly(range(17))], False, skin * 0.7, thick, cv2.LINE_AA, 4)
    for lo in (17, 22):
        cv2.polylines(img, [poly(range(lo, lo + 5))], False, dark, 2 * thick, cv2.LINE_AA, 4)
    for lo in (36, 42):
        cv2.fillPoly(img, [poly(range(lo, lo + 6))], 235.0, cv2.LINE_AA, 4)
        iris = pts[lo:lo + 6].mean(axis=0)
        radius = max(1, round(0.035 * scale * 16))
        cv2.circle(img, tuple(np.rint(iris * 16).astype(int)), radius, dark, -1, cv2.LINE_AA, 4)
        cv2.polylines(img, [poly(range(lo, lo + 6))], True, dark, thick, cv2.LINE_AA, 4)
    cv2.polylines(img, [poly(range(27, 31))], False, skin * 0.6, thick, cv2.LINE_AA, 4)
    cv2.polylines(img, [poly(range(31, 36))], False, skin * 0.5, thick, cv2.LINE_AA, 4)
    cv2.fillPoly(img, [poly(range(48, 60))], skin * 0.55, cv2.LINE_AA, 4)
    cv2.fillPoly(img, [poly(range(60, 68))], skin * 0.2, cv2.LINE_AA, 4)
    img += rng.normal(0, 4, img.shape).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    return np.clip(img, 0, 255).astype(np.uint8), pts, pose

"""The ground plane in the rectified left camera frame, and the maps the pipeline needs.

Frame: the rectified left camera, ``x`` right, ``y`` down, ``z`` forward, metres (for a single
camera its ideal pinhole camera, :attr:`GroundPlane.lens` mapping the raw image there). The floor
is ``n · X = d`` with the unit normal ``n`` pointing from the camera towards the floor, so
``d`` is the camera height. Pitch is the angle of the optical axis below the horizon
(``asin n_z``); roll the angle of the floor's down direction from the image's ``y`` axis
(``atan2(-n_x, n_y)``, positive when the camera is turned clockwise about its optical
axis as seen from behind).

In disparity space a plane is linear: ``disparity = a u + b v + c`` with
``(a, b, (c + a cx + b cy) / f) = (B / d) n``; the robust fit from disparity works there,
where the noise is the same at every depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.geometry.rig import StereoRig

if TYPE_CHECKING:  # frogcli.geometry.camera builds on GroundCamera
    from frogcli.geometry.camera import MonoCamera


@dataclass(frozen=True)
class GroundCamera:
    """The rectified left camera: pinhole, square pixels, and the stereo baseline.

    A single camera's is its pinhole camera (:attr:`frogcli.geometry.camera.MonoCamera.
    pinhole`) with ``baseline_m = 0``: no disparity.

    Attributes
    ----------
    focal_px, cx, cy : float
        Rectified projection (px).
    baseline_m : float
        Distance between the rectified optical centres (m); 0 for a single camera.
    width, height : int
        Image size (px).
    """

    focal_px: float
    cx: float
    cy: float
    baseline_m: float
    width: int
    height: int

    @classmethod
    def from_rig(cls, rig: StereoRig) -> GroundCamera:
        """The rectified left camera of ``rig`` (its square size taken as metres)."""
        f = float(rig.P1[0, 0])
        baseline = abs(float(rig.P2[0, 3]) / float(rig.P2[0, 0])) if rig.P2[0, 0] else 0.0
        return cls(f, float(rig.P1[0, 2]), float(rig.P1[1, 2]), baseline or rig.baseline,
                   rig.width, rig.height)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) camera matrix."""
        return np.array([[self.focal_px, 0, self.cx], [0, self.focal_px, self.cy], [0, 0, 1]])

    def backproject(self, u: np.ndarray, v: np.ndarray, disparity: np.ndarray) -> np.ndarray:
        """(N, 3) points (m) of pixels ``(u, v)`` with disparities (px)."""
        z = self.focal_px * self.baseline_m / np.asarray(disparity, np.float64)
        x = (np.asarray(u, np.float64) - self.cx) * z / self.focal_px
        y = (np.asarray(v, np.float64) - self.cy) * z / self.focal_px
        return np.stack([x, y, z], axis=-1)


@dataclass(frozen=True)
class GroundPlane:
    """A floor plane ``n · X = d`` seen by a :class:`GroundCamera`.

    Attributes
    ----------
    normal : (3,) float64
        Unit normal, from the camera towards the floor.
    d : float
        Camera height above the floor (m).
    camera : GroundCamera
    source : str
        How it was found (``markers``, ``floor-points``, ``disparity``).
    stats : dict
        Fit quality (inliers, rms), JSON-ready.
    lens : MonoCamera or None
        For a single camera with a lens: the raw camera, whose ``pinhole`` is ``camera``;
        its ``undistort_points`` / ``distort_points`` / ``undistortion_maps`` map between the
        raw input image and the image the plane is expressed in. ``None`` for a rig (its
        rectification does that).
    """

    normal: np.ndarray
    d: float
    camera: GroundCamera
    source: str = ""
    stats: dict = field(default_factory=dict)
    lens: MonoCamera | None = None

    @property
    def camera_height(self) -> float:
        """Camera height above the floor (m)."""
        return float(self.d)

    @property
    def pitch(self) -> float:
        """Optical axis below the horizon (rad)."""
        return float(np.arcsin(np.clip(self.normal[2], -1.0, 1.0)))

    @property
    def roll(self) -> float:
        """Roll about the optical axis (rad), see the module docstring."""
        return float(np.arctan2(-self.normal[0], self.normal[1]))

    def foot_to_ground(self, u: np.ndarray | float, v: np.ndarray | float
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Ground point of image points: where their rays meet the floor.

        Parameters
        ----------
        u, v : float or (N,) array
            Rectified left image coordinates (px), e.g. the foot point of a person.

        Returns
        -------
        X, Z : arrays like ``u``
            Lateral and forward position (m) in the camera frame; NaN for rays at or above
            the horizon.
        """
        cam = self.camera
        rx = (np.asarray(u, np.float64) - cam.cx) / cam.focal_px
        ry = (np.asarray(v, np.float64) - cam.cy) / cam.focal_px
        denom = self.normal[0] * rx + self.normal[1] * ry + self.normal[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(denom > 1e-9, self.d / denom, np.nan)
        return rx * t, t

    def ground_to_image(self, x: np.ndarray | float, z: np.ndarray | float
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Image point ``(u, v)`` (px) of the floor point with camera-frame ``X, Z`` (m)."""
        x = np.asarray(x, np.float64)
        z = np.asarray(z, np.float64)
        y = (self.d - self.normal[0] * x - self.normal[2] * z) / self.normal[1]
        return self.project(np.stack([x, y, z], axis=-1))

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image points ``(u, v)`` (px) of ``(..., 3)`` camera-frame points (m)."""
        cam = self.camera
        with np.errstate(divide="ignore", invalid="ignore"):
            u = cam.focal_px * points[..., 0] / points[..., 2] + cam.cx
            v = cam.focal_px * points[..., 1] / points[..., 2] + cam.cy
        return u, v

    def row_of_person(self, height_m: np.ndarray | float, depth_m: np.ndarray | float,
                      x_m: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Image rows of the feet and the head of a person standing on the floor.

        Parameters
        ----------
        height_m : float or array
            Person height (m).
        depth_m : float or array
            Forward distance ``Z`` (m) of the feet in the camera frame.
        x_m : float or array
            Lateral position ``X`` (m) of the feet.

        Returns
        -------
        foot_row, head_row : arrays (px)
        """
        x = np.asarray(x_m, np.float64)
        z = np.asarray(depth_m, np.float64)
        h = np.asarray(height_m, np.float64)
        y = (self.d - self.normal[0] * x - self.normal[2] * z) / self.normal[1]
        foot = np.stack(np.broadcast_arrays(x, y, z), axis=-1)
        head = foot - h[..., None] * self.normal
        return self.project(foot)[1], self.project(head)[1]

    def floor_disparity(self, u: np.ndarray | float, v: np.ndarray | float) -> np.ndarray:
        """Disparity (px) the floor has at image points ``(u, v)`` (<= 0 above the horizon)."""
        cam = self.camera
        k = cam.baseline_m / self.d
        return k * (self.normal[0] * (np.asarray(u, np.float64) - cam.cx)
                    + self.normal[1] * (np.asarray(v, np.float64) - cam.cy)
                    + self.normal[2] * cam.focal_px)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of ``(N, 3)`` points to the floor (positive below it)."""
        return np.asarray(points, np.float64) @ self.normal - self.d


def plane_from_normal(normal: np.ndarray, d: float, camera: GroundCamera, source: str,
                      stats: dict | None = None) -> GroundPlane:
    """A :class:`GroundPlane` with ``normal`` made unit and pointing at the floor."""
    normal = np.asarray(normal, np.float64)
    norm = float(np.linalg.norm(normal))
    if norm == 0 or not np.isfinite(norm):
        raise DataError("the floor fit is degenerate (no plane): use more or better spread "
                        "points")
    normal, d = normal / norm, float(d) / norm
    if d < 0:
        normal, d = -normal, -d
    return GroundPlane(normal, d, camera, source, stats or {})


@dataclass(frozen=True)
class RansacConfig:
    """Robust floor fit from disparity.

    Attributes
    ----------
    iterations : int
        RANSAC hypotheses.
    threshold_px : float
        Inlier tolerance in disparity (px).
    max_tilt_deg : float
        Largest angle between the floor normal and the image's down axis; rejects walls,
        the fronts and sides of people and ceilings.
    min_height_m, max_height_m : float
        Plausible camera heights.
    sample_stride : int
        Pixel step of the points taken from each map.
    max_points : int
        Points kept (randomly) over all frames.
    min_inliers : int
        Fewest floor points for a floor to count as visible.
    min_inlier_share : float
        Fewest floor points as a share of the valid points.
    refine_rounds : int
        Least-squares refits on the inliers.
    gradient_tolerance : float
        A floor point's local disparity gradient (smoothed over ``gradient_window`` px) must
        match the plane's within this share of the plane's vertical gradient; it keeps the
        foot of walls and people out of the fit, which lie within ``threshold_px`` of the
        floor but are vertical.
    gradient_window : int
        Side (px) of the smoothing and the step of the gradient.
    """

    iterations: int = 500
    threshold_px: float = 1.0
    max_tilt_deg: float = 40.0
    min_height_m: float = 0.1
    max_height_m: float = 10.0
    sample_stride: int = 4
    max_points: int = 200000
    min_inliers: int = 1000
    min_inlier_share: float = 0.05
    refine_rounds: int = 3
    gradient_tolerance: float = 0.3
    gradient_window: int = 9


@dataclass(frozen=True)
class GroundConfig:
    """Configuration of ``frog ground-plane`` (``configs/ground.yaml``)."""

    ransac: RansacConfig = field(default_factory=RansacConfig)
    marker_window: int = 5


def _plane_vectors(coef: np.ndarray, camera: GroundCamera) -> np.ndarray:
    """``(..., 3)`` vectors ``(B / d) n`` of disparity planes ``(a, b, c)``."""
    a, b, c = coef[..., 0], coef[..., 1], coef[..., 2]
    return np.stack([a, b, (c + a * camera.cx + b * camera.cy) / camera.focal_px], axis=-1)


def _plausible(coef: np.ndarray, camera: GroundCamera, config: RansacConfig) -> np.ndarray:
    m = _plane_vectors(coef, camera)
    k = np.linalg.norm(m, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_tilt = m[..., 1] / k
        height = camera.baseline_m / k
    return ((cos_tilt >= np.cos(np.radians(config.max_tilt_deg)))
            & (height >= config.min_height_m) & (height <= config.max_height_m))


def fit_disparity_plane(u: np.ndarray, v: np.ndarray, disparity: np.ndarray,
                        camera: GroundCamera, config: RansacConfig | None = None,
                        seed: int = 0, gradients: np.ndarray | None = None
                        ) -> tuple[GroundPlane, np.ndarray]:
    """Robust floor ``disparity = a u + b v + c`` by RANSAC with a floor prior.

    Parameters
    ----------
    u, v, disparity : (N,) float
        Pixel coordinates and disparities (px) of valid pixels.
    camera : GroundCamera
    config : RansacConfig, optional
    seed : int
        Seed of the hypotheses.
    gradients : (N, 2) float, optional
        Local disparity gradients ``(d/du, d/dv)`` (px per px, NaN where unknown); an
        inlier's must agree with the plane's (see ``RansacConfig.gradient_tolerance``).

    Returns
    -------
    plane : GroundPlane
    inliers : (N,) bool

    Raises
    ------
    DataError
        No floor-like plane with enough support ("no floor visible").
    """
    config = config or RansacConfig()
    u, v, disparity = (np.asarray(a, np.float64).ravel() for a in (u, v, disparity))
    n = u.size
    if n < 3:
        raise DataError("no floor visible: the disparity has fewer than 3 valid pixels")
    design = np.stack([u, v, np.ones_like(u)], axis=1)
    rng = np.random.default_rng(seed)
    samples = rng.integers(0, n, size=(config.iterations, 3))
    systems = design[samples]
    with np.errstate(all="ignore"):
        dets = np.linalg.det(systems)
        ok = np.abs(dets) > 1e-6
        coef = np.zeros((config.iterations, 3))
        coef[ok] = np.linalg.solve(systems[ok], disparity[samples[ok]][..., None])[..., 0]
    ok &= _plausible(coef, camera, config)
    if not ok.any():
        raise DataError("no floor visible: no plane within "
                        f"{config.max_tilt_deg:g}° of level was found in the disparity")
    grad = np.full((n, 2), np.nan) if gradients is None else np.asarray(gradients, np.float64)

    def agree(coefs: np.ndarray, idx: np.ndarray | slice) -> np.ndarray:
        # Residual within the threshold, and a local slope like the plane's (unknown: pass).
        coefs = np.atleast_2d(coefs)
        close = np.abs(design[idx] @ coefs.T - disparity[idx, None]) < config.threshold_px
        tol = config.gradient_tolerance * np.abs(coefs[:, 1])[None, :]
        g = grad[idx]
        same = ((np.abs(g[:, 1:2] - coefs[:, 1]) <= tol)
                & (np.abs(g[:, 0:1] - coefs[:, 0]) <= tol))
        return close & (same | np.isnan(g[:, 1:2]))

    scored = rng.choice(n, size=min(n, 20000), replace=False)
    counts = agree(coef[ok], scored).sum(axis=0)
    best = coef[ok][int(np.argmax(counts))]
    inliers = agree(best, slice(None))[:, 0]
    for _ in range(config.refine_rounds):
        if inliers.sum() < 3:
            break
        best = np.linalg.lstsq(design[inliers], disparity[inliers], rcond=None)[0]
        inliers = agree(best, slice(None))[:, 0]
    count = int(inliers.sum())
    share = count / n
    if (count < config.min_inliers or share < config.min_inlier_share
            or not _plausible(best, camera, config)):
        raise DataError(f"no floor visible: the best level plane holds {count} of {n} points "
                        f"({100 * share:.1f} %, need {config.min_inliers} and "
                        f"{100 * config.min_inlier_share:.0f} %): show more floor, or give "
                        "--markers")
    m = _plane_vectors(best, camera)
    k = float(np.linalg.norm(m))
    rms = float(np.sqrt(np.mean((design[inliers] @ best - disparity[inliers]) ** 2)))
    plane = plane_from_normal(m / k, camera.baseline_m / k, camera, "disparity",
                              {"inliers": count, "points": n, "rms_px": rms})
    return plane, inliers


def ground_from_disparity(disparities: list[np.ndarray], camera: GroundCamera,
                          config: RansacConfig | None = None, seed: int = 0) -> GroundPlane:
    """Floor plane from one or many disparity maps of a rig fixed relative to the floor.

    Parameters
    ----------
    disparities : list of (H, W) float
        px, non-finite or <= 0 where invalid.
    camera : GroundCamera
    config : RansacConfig, optional
    seed : int

    Raises
    ------
    DataError
        A map of the wrong size, or no floor visible.
    """
    config = config or RansacConfig()
    us, vs, ds, gs = [], [], [], []
    step = max(1, int(config.sample_stride))
    for i, disp in enumerate(disparities):
        if disp.shape != (camera.height, camera.width):
            raise DataError(f"disparity map {i} is {disp.shape[1]}x{disp.shape[0]} but the rig "
                            f"is {camera.width}x{camera.height}: use pairs from this rig")
        valid = np.isfinite(disp) & (disp > 0)
        grad = local_gradients(disp, config.gradient_window)
        yy, xx = np.nonzero(valid[::step, ::step])
        yy, xx = yy * step, xx * step
        us.append(xx)
        vs.append(yy)
        ds.append(disp[yy, xx])
        gs.append(grad[yy, xx])
    u, v, d = (np.concatenate(a).astype(np.float64) for a in (us, vs, ds))
    g = np.concatenate(gs).astype(np.float64)
    if u.size > config.max_points:
        keep = np.random.default_rng(seed).choice(u.size, config.max_points, replace=False)
        u, v, d, g = u[keep], v[keep], d[keep], g[keep]
    plane, _ = fit_disparity_plane(u, v, d, camera, config, seed, g)
    return GroundPlane(plane.normal, plane.d, camera, "disparity",
                       {**plane.stats, "frames": len(disparities)})


def local_gradients(disparity: np.ndarray, window: int = 9) -> np.ndarray:
    """Smoothed disparity gradients ``(d/du, d/dv)`` per pixel.

    Parameters
    ----------
    disparity : (H, W) float
        px, non-finite where invalid.
    window : int
        Smoothing box side and gradient step (px).

    Returns
    -------
    (H, W, 2) float32
        NaN where the window is not mostly valid.
    """
    valid = np.isfinite(disparity) & (disparity > 0)
    size = (int(window), int(window))
    num = cv2.boxFilter(np.where(valid, disparity, 0).astype(np.float32), -1, size,
                        normalize=True, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(valid.astype(np.float32), -1, size, normalize=True,
                        borderType=cv2.BORDER_CONSTANT)
    with np.errstate(divide="ignore", invalid="ignore"):
        smooth = np.where(den > 0.8, num / den, np.nan).astype(np.float32)
    s = max(1, int(window) // 2)
    out = np.full((*disparity.shape, 2), np.nan, np.float32)
    out[:, s:-s, 0] = (smooth[:, 2 * s:] - smooth[:, :-2 * s]) / (2 * s)
    out[s:-s, :, 1] = (smooth[2 * s:] - smooth[:-2 * s]) / (2 * s)
    return out


def ground_from_floor_points(points: np.ndarray, camera: GroundCamera) -> GroundPlane:
    """Least-squares plane through ``(N, 3)`` floor points (m), N >= 3, not collinear."""
    points = np.asarray(points, np.float64)
    if points.shape[0] < 3:
        raise DataError(f"need at least 3 floor markers, got {points.shape[0]}")
    centre = points.mean(axis=0)
    _, sing, vt = np.linalg.svd(points - centre)
    if sing[1] < 1e-6 * max(sing[0], 1e-12):
        raise DataError("the floor markers are collinear: add markers off their line")
    normal = vt[2]
    plane = plane_from_normal(normal, float(normal @ centre), camera, "floor-points")
    rms = float(np.sqrt(np.mean(plane.distance(points) ** 2)))
    return GroundPlane(plane.normal, plane.d, camera, "floor-points",
                       {"markers": int(points.shape[0]), "rms_m": rms})


def ground_from_markers(image_points: np.ndarray, floor_points: np.ndarray,
                        camera: GroundCamera) -> GroundPlane:
    """Floor plane from markers with known floor positions (a planar pose, least squares).

    Parameters
    ----------
    image_points : (N, 2) float
        ``(u, v)`` in the rectified left image (px), N >= 4.
    floor_points : (N, 2) float
        Their positions on the floor (m), in any 2-D frame of the floor.
    camera : GroundCamera

    Raises
    ------
    DataError
        Fewer than 4 markers or a degenerate layout.
    """
    image_points = np.asarray(image_points, np.float64).reshape(-1, 2)
    floor_points = np.asarray(floor_points, np.float64).reshape(-1, 2)
    if image_points.shape[0] < 4:
        raise DataError(f"need at least 4 markers with floor positions, got "
                        f"{image_points.shape[0]}")
    obj = np.hstack([floor_points, np.zeros((floor_points.shape[0], 1))])
    # The iterative solver starts planar objects from the homography (IPPE can return NaN
    # on exact data).
    ok, rvec, tvec = cv2.solvePnP(obj, image_points, camera.K, None,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
        raise DataError("the floor markers give no camera pose: check their image and floor "
                        "positions")
    rvec, tvec = cv2.solvePnPRefineLM(obj, image_points, camera.K, None, rvec, tvec)
    rot, _ = cv2.Rodrigues(rvec)
    normal = rot[:, 2]
    plane = plane_from_normal(normal, float(normal @ tvec.ravel()), camera, "markers")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, camera.K, None)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - image_points) ** 2, axis=1))))
    return GroundPlane(plane.normal, plane.d, camera, "markers",
                       {"markers": int(image_points.shape[0]), "reprojection_rms_px": rms})


def floor_axes(plane: GroundPlane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(origin, right, forward)``: the floor point below the camera and in-plane unit axes."""
    n = plane.normal
    forward = np.array([0.0, 0.0, 1.0]) - n[2] * n
    forward /= np.linalg.norm(forward)
    right = np.cross(n, forward)
    right = -right if right[0] < 0 else right
    return plane.d * n, right, forward


def draw_grid(image: np.ndarray, plane: GroundPlane, spacing_m: float = 1.0,
              extent_m: float = 10.0, max_depth_m: float = 30.0) -> np.ndarray:
    """``image`` (BGR) with a metric floor grid of ``spacing_m`` drawn on it."""
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    origin, right, forward = floor_axes(plane)
    ticks_x = np.arange(-extent_m, extent_m + 1e-9, spacing_m)
    ticks_z = np.arange(0.0, max_depth_m + 1e-9, spacing_m)
    lines = [(origin + x * right + ticks_z[0] * forward, origin + x * right + ticks_z[-1]
              * forward) for x in ticks_x]
    lines += [(origin + ticks_x[0] * right + z * forward, origin + ticks_x[-1] * right
               + z * forward) for z in ticks_z]
    for a, b in lines:
        samples = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
        samples = samples[samples[:, 2] > 0.2]
        if samples.shape[0] < 2:
            continue
        u, v = plane.project(samples)
        pts = np.round(np.stack([u, v], axis=1) * 16).astype(np.int32)
        cv2.polylines(out, [pts], False, (0, 255, 255), 1, cv2.LINE_AA, shift=4)
    return out

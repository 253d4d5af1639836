"""Synthetic stereo chessboard images seen through known cameras.

The images are meant for tests and demos that check a stereo calibration
recovers the truth: focal lengths, baseline and the camera model (pinhole
with the OpenCV ``(k1, k2, p1, p2, k3)`` distortion, or the OpenCV
equidistant fisheye with ``(k1, k2, k3, k4)``).

Images are rendered by inverse mapping: every (supersampled) output pixel is
undistorted to a viewing ray with OpenCV's own ``undistortPoints`` functions,
the ray is intersected with the board plane and the checker colour is read
analytically at the hit point.  The supersamples of a pixel are averaged
(area anti-aliasing), a smooth textured background fills the rest and
Gaussian noise is added.  The corners a detector finds are therefore where
``cv2.projectPoints`` / ``cv2.fisheye.projectPoints`` put them for the true
camera and pose, up to detector error.

Conventions
-----------
* Pixel coordinates follow OpenCV: the centre of pixel ``(u, v)`` (column,
  row) is at integer coordinates, so the image spans ``[-0.5, W - 0.5]``.
* The board frame has its origin at the first inner corner, x along the
  rows of inner corners (``cols`` of them), y along the columns, z = 0 on the
  board.  A pose ``(rvec, tvec)`` maps board to camera coordinates:
  ``X_cam = Rodrigues(rvec) @ X_board + tvec``.
* Lengths (square size, ``tvec``, ``T``) are in one unit, "board units";
  :func:`default_rig` uses metres, matching the default ``square=0.025``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.geometry.calibration import board_object_points

__all__ = [
    "StereoRigTruth",
    "board_points",
    "default_rig",
    "random_board_poses",
    "render_stereo_set",
    "render_view",
    "write_stereo_set",
]

MODELS = ("pinhole", "fisheye")

#: Grey levels of the rendered scene (before noise).
BLACK_LEVEL = 25.0
WHITE_LEVEL = 225.0
BACKGROUND_LEVEL = 128.0
#: White border around the checker area, in squares.
MARGIN_SQUARES = 1.0

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-9)
#: Largest disagreement (px) between a pixel and the re-projection of its ray
#: for the ray to be trusted.
_ROUND_TRIP_TOL_PX = 1e-3
#: Range of the board size in the image, as a fraction of the image size.
_SPAN_RANGE = (0.3, 0.7)
_MAX_TILT_DEG = 40.0
_MAX_INPLANE_DEG = 15.0


@dataclass(frozen=True)
class StereoRigTruth:
    """Ground truth of a synthetic stereo rig.

    Attributes
    ----------
    model : str
        ``"pinhole"`` or ``"fisheye"`` (OpenCV equidistant fisheye model).
    image_size : tuple of int
        ``(width, height)`` of both images, pixels.
    K1, K2 : numpy.ndarray
        Camera matrices of the left / right camera, shape (3, 3), pixels.
    D1, D2 : numpy.ndarray
        Distortion coefficients in OpenCV order: shape (5,) ``(k1, k2, p1, p2,
        k3)`` for ``"pinhole"``, shape (4,) ``(k1, k2, k3, k4)`` for
        ``"fisheye"``.  Dimensionless.
    R : numpy.ndarray
        Rotation of the right camera w.r.t. the left one, shape (3, 3):
        ``X_right = R @ X_left + T``.
    T : numpy.ndarray
        Translation, shape (3,), board units (metres for :func:`default_rig`).
        The baseline is ``numpy.linalg.norm(T)``.
    """

    model: str
    image_size: tuple[int, int]
    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray

    @property
    def baseline(self) -> float:
        """Distance between the camera centres, board units."""
        return float(np.linalg.norm(self.T))


def _camera_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def default_rig(model: str, image_size: tuple[int, int] = (640, 480)) -> StereoRigTruth:
    """Return a realistic stereo rig with known parameters.

    Both rigs have a baseline of about 0.06 m along +x (the right camera sits
    to the right of the left one, so ``T[0] < 0``), a relative rotation of
    about 0.9 degrees and two slightly different cameras whose principal
    points are near, but not at, the image centre.

    * ``"pinhole"``: ``fx ~ fy ~ 0.9 * width``, barrel distortion
      ``k1 ~ -0.2``, ``k2 ~ 0.05``, tangential ``|p| <= 0.001``, ``k3 = 0``;
      for a 4:3 image about 61 degrees horizontal and 75 degrees diagonal
      field of view.
    * ``"fisheye"``: equidistant, ``fx ~ fy ~ 0.5 * width``,
      ``D ~ (-0.02, 0.005, -0.001, 0.0002)``; for a 4:3 image about 116
      degrees horizontal and 145 degrees diagonal field of view.

    Note that over the pinhole rig's field of view a fisheye model fits the
    pinhole images almost as well (corner RMS only ~10 % higher), while a
    pinhole model fits the fisheye images several times worse.

    Parameters
    ----------
    model : str
        ``"pinhole"`` or ``"fisheye"``.
    image_size : tuple of int, optional
        ``(width, height)`` in pixels.  Intrinsics scale with the width
        (``fx``, ``fy``) and with the size (``cx``, ``cy``).

    Returns
    -------
    StereoRigTruth
        The rig; ``T`` is in metres.
    """
    model = _check_model(model)
    w, h = (int(image_size[0]), int(image_size[1]))
    if w < 16 or h < 16:
        raise ValueError(f"image_size too small: {image_size!r}")
    if model == "pinhole":
        K1 = _camera_matrix(0.9000 * w, 0.9015 * w, 0.5039 * w, 0.4954 * h)
        K2 = _camera_matrix(0.9060 * w, 0.9072 * w, 0.4958 * w, 0.5035 * h)
        D1 = np.array([-0.200, 0.050, 0.0010, -0.0008, 0.0])
        D2 = np.array([-0.190, 0.045, -0.0006, 0.0009, 0.0])
    else:
        K1 = _camera_matrix(0.5000 * w, 0.5012 * w, 0.5036 * w, 0.4965 * h)
        K2 = _camera_matrix(0.5040 * w, 0.5031 * w, 0.4970 * w, 0.5030 * h)
        D1 = np.array([-0.020, 0.0050, -0.0010, 0.00020])
        D2 = np.array([-0.017, 0.0043, -0.0008, 0.00015])
    R, _ = cv2.Rodrigues(np.array([0.006, -0.014, 0.004]))
    T = np.array([-0.060, 0.0004, -0.0007])
    return StereoRigTruth(model, (w, h), K1, D1, K2, D2, R, T)


def board_points(board: tuple[int, int], square: float) -> np.ndarray:
    """Object points of the inner chessboard corners.

    Parameters
    ----------
    board : tuple of int
        ``(cols, rows)``: number of inner corners per row and per column
        (the ``patternSize`` of ``cv2.findChessboardCorners``).
    square : float
        Side of one square, board units.

    Returns
    -------
    numpy.ndarray
        Shape ``(cols * rows, 3)``, float64, board units, z = 0; point
        ``j * cols + i`` is ``(i * square, j * square, 0)``: row-major with x
        fastest: the order ``cv2.findChessboardCorners`` reports for the boards
        :func:`render_view` draws (top-left square black).

    Notes
    -----
    With OpenCV 4.14, ``cv2.findChessboardCornersSB`` reports the same
    corners in exactly the reverse order (a 180 degree turn of the board
    frame) for boards with an even and an odd number of squares per side,
    such as the default ``(9, 6)``; left and right images agree, so stereo
    calibration is unaffected.  Boards with an odd number of squares on both
    sides (even ``cols`` and ``rows``) look the same turned by 180 degrees
    and square boards (``cols == rows``) also by 90 degrees, so detectors may
    report any of those orders for them.
    """
    return board_object_points(_check_board(board), float(square))


# ----------------------------------------------------------------------------
# Projection helpers (numpy, any number of points)
# ----------------------------------------------------------------------------


def _check_model(model: str) -> str:
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    return model


def _check_board(board: tuple[int, int]) -> tuple[int, int]:
    cols, rows = (int(board[0]), int(board[1]))
    if cols < 2 or rows < 2:
        raise ValueError(f"board needs at least 2x2 inner corners, got {board!r}")
    return cols, rows


def _as_camera(K: np.ndarray) -> np.ndarray:
    k = np.asarray(K, dtype=np.float64).reshape(3, 3)
    if k[0, 1] != 0 or k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
        # OpenCV's pinhole functions ignore skew; keep every code path consistent.
        raise ValueError("camera matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
    return k


def _as_dist(D: np.ndarray, model: str) -> np.ndarray:
    d = np.asarray(D, dtype=np.float64).ravel()
    if model == "fisheye":
        if d.size != 4:
            raise ValueError(f"fisheye D must have 4 coefficients, got {d.size}")
        return d
    if d.size not in (4, 5):
        raise ValueError(f"pinhole D must have 4 or 5 coefficients, got {d.size}")
    return np.concatenate([d, np.zeros(5 - d.size)])


def _valid_limit(D: np.ndarray, model: str) -> float:
    """Largest radius (pinhole: ``r`` of ``x/z, y/z``; fisheye: angle ``theta``).

    Up to it the radial distortion is strictly increasing, so one pixel sees
    one ray.  Fisheye angles are also capped just below 90 degrees.
    """
    if model == "fisheye":
        k1, k2, k3, k4 = D
        t = np.linspace(0.0, np.pi / 2, 20001)[1:]
        t2 = t * t
        deriv = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        cap = np.pi / 2 - 1e-6
    else:
        k1, k2, k3 = D[0], D[1], D[4]
        t = np.linspace(0.0, 20.0, 40001)[1:]
        t2 = t * t
        deriv = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * 7 * k3))
        cap = 20.0
    bad = np.flatnonzero(deriv <= 0)
    return float(t[bad[0] - 1]) if bad.size else cap


def _distort_normalised(
    x: np.ndarray, y: np.ndarray, D: np.ndarray, model: str
) -> tuple[np.ndarray, np.ndarray]:
    """Distort normalised pinhole coordinates ``x/z``, ``y/z`` (same shapes)."""
    r2 = x * x + y * y
    if model == "pinhole":
        k1, k2, p1, p2, k3 = D
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xy2 = 2 * x * y
        xd = x * radial + p1 * xy2 + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + p2 * xy2
        return xd, yd
    r = np.sqrt(r2)
    scale = _fisheye_scale(np.arctan(r), r, D)
    return scale * x, scale * y


def _fisheye_scale(theta: np.ndarray, r: np.ndarray, D: np.ndarray) -> np.ndarray:
    k1, k2, k3, k4 = D
    t2 = theta * theta
    theta_d = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r > 1e-12, theta_d / np.maximum(r, 1e-300), 1.0)


def _apply_K(xd: np.ndarray, yd: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]


def _project(X: np.ndarray, K: np.ndarray, D: np.ndarray, model: str) -> np.ndarray:
    """Project camera-frame points, shape (N, 3), to pixels, shape (N, 2).

    Points behind the camera or beyond the monotonic range of the distortion
    give NaN.  Same maths as ``cv2.projectPoints`` / ``cv2.fisheye.projectPoints``.
    """
    X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
    lim = _valid_limit(D, model)
    rho = np.hypot(X[:, 0], X[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        if model == "pinhole":
            ok = (X[:, 2] > 1e-9) & (rho / X[:, 2] < lim)
            xd, yd = _distort_normalised(X[:, 0] / X[:, 2], X[:, 1] / X[:, 2], D, model)
        else:
            theta = np.arctan2(rho, X[:, 2])
            ok = theta < lim
            scale = _fisheye_scale(theta, rho, D)
            xd, yd = X[:, 0] * scale, X[:, 1] * scale  # theta_d times unit direction
    uv = np.stack(_apply_K(xd, yd, K), axis=-1)
    uv[~ok] = np.nan
    return uv


# ----------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------


def _subpixel_grid(image_size: tuple[int, int], supersample: int) -> np.ndarray:
    """Supersample positions, shape (H*s, W*s, 2), pixel coordinates (u, v)."""
    w, h = image_size
    s = supersample
    off = (np.arange(s) + 0.5) / s - 0.5
    u = (np.arange(w)[:, None] + off[None, :]).ravel()
    v = (np.arange(h)[:, None] + off[None, :]).ravel()
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu, vv], axis=-1)


@functools.lru_cache(maxsize=4)
def _ray_map(
    model: str,
    image_size: tuple[int, int],
    supersample: int,
    K_key: tuple[float, ...],
    D_key: tuple[float, ...],
) -> np.ndarray:
    """Unit viewing rays of every supersample, shape (3, H*s * W*s), float32.

    Rays of pixels that no valid ray reaches (outside the monotonic range of
    the distortion, beyond 90 degrees for the fisheye, or where OpenCV's
    iterative undistortion did not converge) are NaN.  Depends only on the
    camera, so it is cached.
    """
    K = np.array(K_key).reshape(3, 3)
    D = np.array(D_key)
    pix = _subpixel_grid(image_size, supersample).reshape(-1, 1, 2)
    if model == "pinhole":
        und = cv2.undistortPointsIter(pix, K, D, None, None, _UNDISTORT_CRITERIA)
    else:
        und = cv2.fisheye.undistortPoints(pix, K, D, criteria=_UNDISTORT_CRITERIA)
    x = np.ascontiguousarray(und[:, 0, 0], dtype=np.float64)
    y = np.ascontiguousarray(und[:, 0, 1], dtype=np.float64)
    del und
    # Validity: trust a ray only if it projects back onto its pixel and lies
    # in the range where the projection is one-to-one (this also rejects the
    # "flipped" solutions of the fisheye undistortion for rays beyond 90 deg).
    with np.errstate(invalid="ignore", over="ignore"):
        bu, bv = _apply_K(*_distort_normalised(x, y, D, model), K)
        err = np.maximum(np.abs(bu - pix[:, 0, 0]), np.abs(bv - pix[:, 0, 1]))
        r = np.hypot(x, y)
        radius = np.arctan(r) if model == "fisheye" else r
        ok = np.isfinite(err) & (err < _ROUND_TRIP_TOL_PX) & (radius < _valid_limit(D, model))
        inv_norm = 1.0 / np.sqrt(r * r + 1.0)
    rays = np.stack([x * inv_norm, y * inv_norm, inv_norm]).astype(np.float32)
    rays[:, ~ok] = np.nan
    rays.flags.writeable = False
    return rays


def _background(image_size: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Smooth mid-grey texture, shape (H, W), float32 grey levels."""
    w, h = image_size
    coarse = rng.uniform(-1.0, 1.0, size=(5, 7)).astype(np.float32)
    fine = rng.uniform(-1.0, 1.0, size=(max(2, h // 24), max(2, w // 24))).astype(np.float32)
    tex = 16.0 * cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    tex += 5.0 * cv2.resize(fine, (w, h), interpolation=cv2.INTER_CUBIC)
    return BACKGROUND_LEVEL + tex


def _filtered_square_wave(x: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Square wave (+1 on ``[2k, 2k+1)``, -1 elsewhere) averaged over a box.

    The box of full ``width`` is centred on ``x``; where ``width`` is tiny or
    not finite the plain square wave is returned.  Averaging every sample over
    its own footprint makes the supersampled pixel an exact area integral for
    a fronto-parallel board, instead of quantising edge positions to
    ``1 / supersample`` pixel.
    """

    def tri(t: np.ndarray) -> np.ndarray:  # integral of the square wave
        return 1.0 - np.abs(t - 2.0 * np.floor(0.5 * t) - 1.0)

    hard = 1.0 - 2.0 * (np.floor(x) - 2.0 * np.floor(0.5 * x))
    ok = np.isfinite(width) & (width > 1e-4)
    wsafe = np.where(ok, width, 1.0)
    soft = (tri(x + wsafe / 2) - tri(x - wsafe / 2)) / wsafe
    return np.where(ok, np.clip(soft, -1.0, 1.0), hard)


def render_view(
    truth_K: np.ndarray,
    truth_D: np.ndarray,
    model: str,
    image_size: tuple[int, int],
    board: tuple[int, int],
    square: float,
    rvec: np.ndarray,
    tvec: np.ndarray,
    *,
    supersample: int = 3,
    noise_sigma: float = 2.0,
    rng: np.random.Generator,
) -> np.ndarray:
    """Render one grayscale image of a chessboard seen by a known camera.

    The board has ``cols + 1`` by ``rows + 1`` squares (the top-left square,
    around board coordinates ``(-square/2, -square/2)``, is black) and a white
    border one square wide; it is drawn on both faces.  Everything else is a
    smooth mid-grey texture.

    Parameters
    ----------
    truth_K : numpy.ndarray
        Camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, shape (3, 3),
        pixels (zero skew).
    truth_D : numpy.ndarray
        Distortion, shape (5,) (pinhole, ``(k1, k2, p1, p2, k3)``; 4 values
        are accepted and mean ``k3 = 0``) or (4,) (fisheye, ``(k1..k4)``).
    model : str
        ``"pinhole"`` or ``"fisheye"``.
    image_size : tuple of int
        ``(width, height)``, pixels.
    board : tuple of int
        ``(cols, rows)`` inner corners.
    square : float
        Square side, board units.
    rvec, tvec : numpy.ndarray
        Board pose in the camera, shape (3,) each (Rodrigues vector, radians;
        translation, board units): ``X_cam = R(rvec) @ X_board + tvec``.
    supersample : int, optional
        Samples per pixel along each axis; the ``supersample**2`` samples of
        a pixel are averaged (box-filter anti-aliasing).
    noise_sigma : float, optional
        Standard deviation of the additive Gaussian noise, grey levels.
    rng : numpy.random.Generator
        Source of the background texture and of the noise.

    Returns
    -------
    numpy.ndarray
        Shape ``(height, width)``, uint8.

    Notes
    -----
    Each sample is undistorted to a ray with ``cv2.undistortPointsIter``
    (pinhole) or ``cv2.fisheye.undistortPoints`` (fisheye); the ray map
    depends only on the camera and is cached for the last few cameras (about
    12 bytes per sample, ~33 MB for 640x480 with ``supersample=3``).  Pixels
    without a trustworthy ray (beyond 90 degrees or outside the one-to-one
    range of the distortion, e.g. outside the image circle of a very wide
    fisheye) show the background.  Besides the pixel box, every sample is
    averaged over its own footprint on the board, so edges are not
    quantised to ``1 / supersample`` px; ``supersample=1`` is already
    anti-aliased, larger values mainly refine the footprint model.
    """
    model = _check_model(model)
    cols, rows = _check_board(board)
    w, h = (int(image_size[0]), int(image_size[1]))
    s = int(supersample)
    if s < 1:
        raise ValueError(f"supersample must be >= 1, got {supersample!r}")
    if not square > 0:
        raise ValueError(f"square must be positive, got {square!r}")
    K = _as_camera(truth_K)
    D = _as_dist(truth_D, model)
    rays = _ray_map(model, (w, h), s, tuple(K.ravel().tolist()), tuple(D.tolist()))

    Rb, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))
    t = np.asarray(tvec, dtype=np.float64).reshape(3)
    # Ray X = lam * d meets the plane z_board = 0 where (R^T d)_z lam = (R^T t)_z;
    # there the board coordinates are lam * (R^T d)_xy - (R^T t)_xy.
    # R^T d, component by component (a BLAS matmul of this shape can be slow
    # when its threads compete for the CPUs).
    Rf = Rb.astype(np.float32)
    dx, dy, dz = (rays[0] * Rf[0, k] + rays[1] * Rf[1, k] + rays[2] * Rf[2, k] for k in range(3))
    t_b = (Rb.T @ t).astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = t_b[2] / dz
        gx = (lam * dx - t_b[0]) / np.float32(square)
        gy = (lam * dy - t_b[1]) / np.float32(square)
        m = MARGIN_SQUARES
        on_board = (lam > 0) & (gx >= -1 - m) & (gx < cols + m) & (gy >= -1 - m) & (gy < rows + m)
        in_check = on_board & (gx >= -1) & (gx < cols) & (gy >= -1) & (gy < rows)
        gx = np.where(on_board, gx, np.float32(np.nan)).reshape(h * s, w * s)
        gy = np.where(on_board, gy, np.float32(np.nan)).reshape(h * s, w * s)
        # Footprint of one sample cell on the board (bounding box of the
        # parallelogram spanned by the grid steps), in squares.
        wx = np.abs(np.gradient(gx, axis=0)) + np.abs(np.gradient(gx, axis=1))
        wy = np.abs(np.gradient(gy, axis=0)) + np.abs(np.gradient(gy, axis=1))
    sel = np.flatnonzero(in_check)
    checker = _filtered_square_wave(gx.ravel()[sel], wx.ravel()[sel])
    checker *= _filtered_square_wave(gy.ravel()[sel], wy.ravel()[sel])
    value = np.where(on_board, np.float32(WHITE_LEVEL), np.float32(0.0))
    mid = (WHITE_LEVEL + BLACK_LEVEL) / 2
    amp = (WHITE_LEVEL - BLACK_LEVEL) / 2
    value[sel] = mid - amp * checker

    shape4 = (h, s, w, s)
    board_sum = value.reshape(shape4).mean(axis=(1, 3), dtype=np.float64)
    board_frac = on_board.reshape(shape4).mean(axis=(1, 3), dtype=np.float64)
    img = board_sum + (1.0 - board_frac) * _background((w, h), rng)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, float(noise_sigma), size=img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------
# Poses
# ----------------------------------------------------------------------------


def _check_points(board: tuple[int, int], square: float) -> np.ndarray:
    """Inner corners plus a dense outline half-way through the white border."""
    cols, rows = board
    lo_x, hi_x = -1.5, cols + 0.5
    lo_y, hi_y = -1.5, rows + 0.5
    nx = 4 * (cols + 2) + 1
    ny = 4 * (rows + 2) + 1
    ex = np.linspace(lo_x, hi_x, nx)
    ey = np.linspace(lo_y, hi_y, ny)
    outline = np.concatenate(
        [
            np.stack([ex, np.full(nx, lo_y)], 1),
            np.stack([ex, np.full(nx, hi_y)], 1),
            np.stack([np.full(ny, lo_x), ey], 1),
            np.stack([np.full(ny, hi_x), ey], 1),
        ]
    )
    outline = np.concatenate([outline * square, np.zeros((outline.shape[0], 1))], axis=1)
    return np.concatenate([board_points(board, square), outline])


def _checker_outline(board: tuple[int, int], square: float) -> np.ndarray:
    """Dense outline of the checker area (outer edges of the squares)."""
    cols, rows = board
    n = 8
    ex = np.linspace(-1.0, cols, n * (cols + 1) + 1)
    ey = np.linspace(-1.0, rows, n * (rows + 1) + 1)
    pts = np.concatenate(
        [
            np.stack([ex, np.full_like(ex, -1.0)], 1),
            np.stack([ex, np.full_like(ex, float(rows))], 1),
            np.stack([np.full_like(ey, -1.0), ey], 1),
            np.stack([np.full_like(ey, float(cols)), ey], 1),
        ]
    )
    return np.concatenate([pts * square, np.zeros((pts.shape[0], 1))], axis=1)


def _facing_rotation(d: np.ndarray) -> np.ndarray:
    """Rotation whose z axis is ``d`` and whose x axis is as close to camera x."""
    z = d / np.linalg.norm(d)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def _ray_through(uv: np.ndarray, K: np.ndarray, D: np.ndarray, model: str) -> np.ndarray:
    pix = np.asarray(uv, dtype=np.float64).reshape(1, 1, 2)
    if model == "pinhole":
        xy = cv2.undistortPointsIter(pix, K, D, None, None, _UNDISTORT_CRITERIA)
    else:
        xy = cv2.fisheye.undistortPoints(pix, K, D, criteria=_UNDISTORT_CRITERIA)
    d = np.array([xy[0, 0, 0], xy[0, 0, 1], 1.0])
    return d / np.linalg.norm(d)


def _span(uv: np.ndarray, image_size: tuple[int, int]) -> float:
    w, h = image_size
    ext = np.nanmax(uv, axis=0) - np.nanmin(uv, axis=0)
    return float(max(ext[0] / w, ext[1] / h))


def _inside(uv: np.ndarray, image_size: tuple[int, int], margin: float) -> bool:
    w, h = image_size
    if not np.all(np.isfinite(uv)):
        return False
    return bool(
        np.all(uv[:, 0] >= margin - 0.5)
        and np.all(uv[:, 0] <= w - 0.5 - margin)
        and np.all(uv[:, 1] >= margin - 0.5)
        and np.all(uv[:, 1] <= h - 0.5 - margin)
    )


def random_board_poses(
    n: int,
    rig: StereoRigTruth,
    board: tuple[int, int],
    square: float,
    rng: np.random.Generator,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Draw board poses seen completely by both cameras of a rig.

    For every pose all inner corners, the outer squares and half of the
    white border project inside both images (at least 2 px from the edges),
    in front of the cameras and inside the one-to-one range of the lens
    model.  The poses cycle (in a random order per cycle of nine) through
    the centre, the four edges and the four corners of the image.  A board
    meant for the left part of the images is placed in the camera that sits
    further right, and vice versa; its centre is aimed along that camera's
    ray and pushed towards the edge or corner as far as it stays visible in
    both images (bisection), so the distorted periphery is covered as far as
    the stereo overlap allows.  The board distance makes the checker area
    span a random 30-70 % of the aimed image (larger of the width / height
    fractions; 30-46 % for corner views, which lets them get closer to the
    corners).  The board faces the aimed camera's line of sight, then is
    tilted by 0-40 degrees about a random in-plane axis and rotated in plane
    by up to +-15 degrees, so it is never seen mirrored.  Angles to the
    optical axis are larger for off-centre boards (up to ~60 degrees for
    the default pinhole rig, ~75 for the fisheye).

    Parameters
    ----------
    n : int
        Number of poses.
    rig : StereoRigTruth
        The cameras.
    board : tuple of int
        ``(cols, rows)`` inner corners.
    square : float
        Square side, board units (same unit as ``rig.T``).
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    list of tuple of numpy.ndarray
        ``n`` pairs ``(rvec, tvec)``, shape (3,) each: the board pose in the
        LEFT camera (``X_left = R(rvec) @ X_board + tvec``).  The pose in the
        right camera is ``R_right = rig.R @ R(rvec)``,
        ``t_right = rig.R @ tvec + rig.T``.

    Raises
    ------
    RuntimeError
        If no valid pose is found (board much too large for the baseline).
    """
    model = _check_model(rig.model)
    cols, rows = _check_board(board)
    size = (int(rig.image_size[0]), int(rig.image_size[1]))
    w, h = size
    cams = [
        (_as_camera(rig.K1), _as_dist(rig.D1, model)),
        (_as_camera(rig.K2), _as_dist(rig.D2, model)),
    ]
    R_lr = np.asarray(rig.R, float).reshape(3, 3)
    T_lr = np.asarray(rig.T, float).reshape(3)
    check = _check_points((cols, rows), square)
    outline = _checker_outline((cols, rows), square)
    centre = np.array([(cols - 1) / 2 * square, (rows - 1) / 2 * square, 0.0])
    width_b = (cols + 1) * square
    margin_px = 2.0
    half = np.array([w, h], float) / 2
    # Boards aimed at the left part of the images are placed with the camera
    # that sits further right (it sees them further left), and vice versa, so
    # the image edges that both cameras can cover are reached.
    right_is_right = float((-R_lr.T @ T_lr)[0]) >= 0

    def place(
        aim: int, offset: np.ndarray, R_rel: np.ndarray, frac: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Board facing camera ``aim`` centred ``offset`` px from the image centre."""
        K, D = cams[aim]
        d = _ray_through(half - 0.5 + offset, K, D, model)
        Rb = _facing_rotation(d) @ R_rel
        dist = width_b * K[0, 0] / (frac * w)
        for _ in range(10):
            tb = dist * d - Rb @ centre
            uv = _project(outline @ Rb.T + tb, K, D, model)
            if not np.all(np.isfinite(uv)):
                dist *= 1.5
                continue
            span = _span(uv, size)
            if abs(span / frac - 1) < 0.02:
                break
            dist *= span / frac
        else:
            return None
        if aim == 0:
            R_left, t_left = Rb, tb
        else:  # X_left = R^T (X_right - T)
            R_left, t_left = R_lr.T @ Rb, R_lr.T @ (tb - T_lr)
        X_left = check @ R_left.T + t_left
        X_right = X_left @ R_lr.T + T_lr
        if _inside(_project(X_left, *cams[0], model), size, margin_px) and _inside(
            _project(X_right, *cams[1], model), size, margin_px
        ):
            return R_left, t_left
        return None

    def push(
        aim: int,
        offset: np.ndarray,
        direction: np.ndarray,
        R_rel: np.ndarray,
        frac: float,
        pose: tuple[np.ndarray, np.ndarray],
        steps: int,
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Move the board along ``direction`` (px) as far as it stays valid."""
        lo, hi = 0.0, 1.0
        for _ in range(steps):
            mid = (lo + hi) / 2
            trial = place(aim, offset + mid * direction, R_rel, frac)
            if trial is None:
                hi = mid
            else:
                lo, pose = mid, trial
        return offset + lo * direction, pose

    regions = np.array([(ax, ay) for ay in (-1, 0, 1) for ax in (-1, 0, 1)], float)
    poses: list[tuple[np.ndarray, np.ndarray]] = []
    for k in range(int(n)):
        if k % len(regions) == 0:
            order = rng.permutation(len(regions))
        region = regions[order[k % len(regions)]]
        for _attempt in range(100):
            if region[0] == 0:
                aim = k % 2
            else:
                aim = int((region[0] < 0) == right_is_right)
            lo, hi = _SPAN_RANGE
            if np.all(region != 0):  # smaller boards get closer to the image corners
                hi = lo + 0.4 * (hi - lo)
            frac = rng.uniform(lo, hi)
            tilt = np.radians(rng.uniform(0.0, _MAX_TILT_DEG))
            phi = rng.uniform(0.0, 2 * np.pi)
            roll = np.radians(rng.uniform(-_MAX_INPLANE_DEG, _MAX_INPLANE_DEG))
            R_tilt, _ = cv2.Rodrigues(tilt * np.array([np.cos(phi), np.sin(phi), 0.0]))
            R_roll, _ = cv2.Rodrigues(np.array([0.0, 0.0, roll]))
            R_rel = R_tilt @ R_roll
            # Off-edge axes get a random offset, edge axes are pushed to the edge.
            offset = np.where(region == 0, rng.uniform(-0.5, 0.5, 2) * (1 - frac) * half, 0.0)
            pose = place(aim, offset, R_rel, frac)
            if pose is None:
                continue
            if np.any(region != 0):
                offset, pose = push(aim, offset, region * half, R_rel, frac, pose, 7)
                if np.all(region != 0):  # corner: then slide along each edge
                    for axis in (0, 1):
                        along = np.zeros(2)
                        along[axis] = region[axis] * half[axis]
                        offset, pose = push(aim, offset, along, R_rel, frac, pose, 6)
            rvec, _ = cv2.Rodrigues(pose[0])
            poses.append((rvec.reshape(3), np.asarray(pose[1], float).reshape(3)))
            break
        else:
            raise RuntimeError(
                f"could not place a {cols}x{rows} board of square {square} in both cameras"
            )
    return poses


# ----------------------------------------------------------------------------
# Stereo sets
# ----------------------------------------------------------------------------


def render_stereo_set(
    rig: StereoRigTruth,
    n_views: int,
    *,
    board: tuple[int, int] = (9, 6),
    square: float = 0.025,
    noise_sigma: float = 2.0,
    seed: int = 0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Render stereo pairs of a chessboard in random poses.

    Parameters
    ----------
    rig : StereoRigTruth
        The cameras.
    n_views : int
        Number of pairs.
    board : tuple of int, optional
        ``(cols, rows)`` inner corners.
    square : float, optional
        Square side, board units (metres for :func:`default_rig`).
    noise_sigma : float, optional
        Image noise standard deviation, grey levels.
    seed : int, optional
        Seed of ``numpy.random.default_rng``; the same seed (and arguments)
        gives identical images.

    Returns
    -------
    list of tuple of numpy.ndarray
        ``n_views`` pairs ``(left, right)``, uint8, shape ``(height, width)``.
        The board poses are those of ``random_board_poses(n_views, rig, board,
        square, numpy.random.default_rng(seed))``.
    """
    rng = np.random.default_rng(seed)
    poses = random_board_poses(n_views, rig, board, square, rng)
    R_lr = np.asarray(rig.R, float).reshape(3, 3)
    T_lr = np.asarray(rig.T, float).reshape(3)
    pairs = []
    for rvec, tvec in poses:
        Rb, _ = cv2.Rodrigues(rvec)
        rvec_r, _ = cv2.Rodrigues(R_lr @ Rb)
        tvec_r = R_lr @ tvec + T_lr
        common = dict(noise_sigma=noise_sigma, rng=rng)
        left = render_view(
            rig.K1, rig.D1, rig.model, rig.image_size, board, square, rvec, tvec, **common
        )
        right = render_view(
            rig.K2, rig.D2, rig.model, rig.image_size, board, square, rvec_r, tvec_r, **common
        )
        pairs.append((left, right))
    return pairs


def write_stereo_set(
    pairs: Sequence[tuple[np.ndarray, np.ndarray]],
    folder: Path,
    ext: str = ".png",
) -> list[tuple[Path, Path]]:
    """Write stereo pairs as ``left01.png``, ``right01.png``, ...

    Parameters
    ----------
    pairs : sequence of tuple of numpy.ndarray
        ``(left, right)`` images, as from :func:`render_stereo_set`.
    folder : pathlib.Path
        Output folder; created if missing.
    ext : str, optional
        File extension understood by ``cv2.imwrite`` (``".png"``, ``"png"``).

    Returns
    -------
    list of tuple of pathlib.Path
        ``(left_path, right_path)`` per pair, numbered from 01.

    Raises
    ------
    FileExistsError
        If any target file already exists; nothing is written then.
    OSError
        If OpenCV fails to write a file.
    """
    folder = Path(folder)
    ext = ext if ext.startswith(".") else "." + ext
    paths = [
        (folder / f"left{i:02d}{ext}", folder / f"right{i:02d}{ext}")
        for i in range(1, len(pairs) + 1)
    ]
    for pair in paths:
        for p in pair:
            if p.exists():
                raise FileExistsError(f"refusing to overwrite {p}")
    folder.mkdir(parents=True, exist_ok=True)
    for (left, right), (lp, rp) in zip(pairs, paths, strict=True):
        for img, p in ((left, lp), (right, rp)):
            if not cv2.imwrite(str(p), img):
                raise OSError(f"cv2.imwrite failed for {p}")
    return paths

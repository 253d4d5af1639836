"""Rendering one chessboard view by inverse mapping.

Every supersample of the image is undistorted to a viewing ray (OpenCV's own functions,
cached per camera), the ray meets the board plane, and the checker is read analytically
there, averaged over the sample's footprint (area anti-aliasing); a smooth texture fills the
rest and Gaussian noise is added.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from frogcli.synth.chessboard.camera import (
    _UNDISTORT_CRITERIA,
    _apply_K,
    _as_camera,
    _as_dist,
    _check_board,
    _check_model,
    _distort_normalised,
    _valid_limit,
)

#: Grey levels of the rendered scene (before noise).
BLACK_LEVEL = 25.0
WHITE_LEVEL = 225.0
BACKGROUND_LEVEL = 128.0
#: White border around the checker area, in squares.
MARGIN_SQUARES = 1.0

#: Largest disagreement (px) between a pixel and the re-projection of its ray
#: for the ray to be trusted.
_ROUND_TRIP_TOL_PX = 1e-3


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

"""The known cameras of the synthetic chessboards: the rig's truth, the default rigs, the
board's corner points, and the projection maths (pinhole with ``(k1, k2, p1, p2, k3)``
distortion, OpenCV equidistant fisheye) that rendering and pose drawing share.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from frogcli.geometry.calibration import board_object_points

MODELS = ("pinhole", "fisheye")

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-9)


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

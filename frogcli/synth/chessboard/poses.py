"""Drawing chessboard poses that both cameras of a rig see completely, spread over the
image centre, edges and corners (pushed outwards as far as the stereo overlap allows).
"""

from __future__ import annotations

import cv2
import numpy as np

from frogcli.synth.chessboard.camera import (
    _UNDISTORT_CRITERIA,
    StereoRigTruth,
    _as_camera,
    _as_dist,
    _check_board,
    _check_model,
    _project,
    board_points,
)

#: Range of the board size in the image, as a fraction of the image size.
_SPAN_RANGE = (0.3, 0.7)
_MAX_TILT_DEG = 40.0
_MAX_INPLANE_DEG = 15.0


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

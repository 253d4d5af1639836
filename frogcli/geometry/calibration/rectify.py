"""From a fit to ideal cameras: the stereo rectification, its valid regions and the rectified
row error, and a single camera's pinhole camera by the same rule.

The rotations come from OpenCV; the shared projection is computed here from where the image
borders land after exact (iterated) undistortion, the same for every lens model.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.geometry.calibration.fit import StereoFit, project
from frogcli.geometry.ground import GroundCamera
from frogcli.geometry.rig import DISTORTIONS, StereoRig, rectify_points


def rectify(fit: StereoFit, size: tuple[int, int], alpha: float
            ) -> tuple[np.ndarray, ...]:
    """Rectification ``R1, R2, P1, P2, Q, roi1, roi2`` of a fit (OpenCV conventions).

    The rotations come from ``cv2.stereoRectify`` (they depend only on ``R`` and ``T``). The
    projections are computed here, for every lens model alike, from where the image borders
    land after exact (iterated) undistortion (:func:`rectified_projections`): OpenCV's own
    (``cv2.stereoRectify`` undistorts the border with five iterations,
    ``cv2.fisheye.stereoRectify`` has its own rule) agree with it on mild lenses but can
    collapse or explode the focal length under strong distortion (seen here: 0.0013 px and
    2527 px for cameras of 530 and 710 px), and the rectified camera should not depend on
    which lens model won. Raises :class:`DataError` if the result is degenerate.
    """
    R1, R2, *_ = cv2.stereoRectify(fit.K1, None, fit.K2, None, size, fit.R,
                                   fit.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY,
                                   alpha=alpha)
    P1, P2, Q = rectified_projections(fit, size, R1, R2, alpha)
    if is_degenerate_projection(P1, fit.K1):
        raise DataError(f"the rectified focal length {P1[0, 0]:.4g} px is implausible for a "
                        f"camera of {fit.K1[0, 0]:.4g} px: add views covering the whole image, "
                        "or try --alpha 0.5")
    roi1 = valid_roi(fit, size, (R1, R2, P1, P2), "left")
    roi2 = valid_roi(fit, size, (R1, R2, P1, P2), "right")
    return R1, R2, P1, P2, Q, roi1, roi2


def is_degenerate_projection(P: np.ndarray, K: np.ndarray) -> bool:
    """Whether a rectified projection's focal length is implausibly far from the camera's.

    A collapsed focal length maps every point to nearly one row, which makes the rectified
    y error look tiny while the rectification is useless.
    """
    ratio = float(P[0, 0]) / float(K[0, 0])
    return not (0.2 <= ratio <= 5.0) or not np.isfinite(P).all()


def _border_points(size: tuple[int, int], n: int = 64) -> dict[str, np.ndarray]:
    w, h = size
    t = np.linspace(0.0, 1.0, n)
    xs, ys = t * (w - 1), t * (h - 1)
    return {"top": np.c_[xs, np.zeros(n)], "bottom": np.c_[xs, np.full(n, h - 1.0)],
            "left": np.c_[np.zeros(n), ys], "right": np.c_[np.full(n, w - 1.0), ys]}


def rectified_projections(fit: StereoFit, size: tuple[int, int], R1: np.ndarray,
                          R2: np.ndarray, alpha: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shared rectified camera ``P1, P2, Q`` from where both images' borders land.

    Border pixels of each raw image are undistorted into the rectified, normalised frame
    (:func:`undistorted_extent`); the box inside both cameras' borders and the box around
    them give the camera (:func:`projection_for_extent`).
    """
    inner = [-np.inf, -np.inf, np.inf, np.inf]   # x0, y0, x1, y1
    outer = [np.inf, np.inf, -np.inf, -np.inf]
    for K, D, Rr in ((fit.K1, fit.D1, R1), (fit.K2, fit.D2, R2)):
        cam_inner, cam_outer = undistorted_extent(fit.distortion, K, D, Rr, size)
        inner = [max(inner[0], cam_inner[0]), max(inner[1], cam_inner[1]),
                 min(inner[2], cam_inner[2]), min(inner[3], cam_inner[3])]
        outer = [min(outer[0], cam_outer[0]), min(outer[1], cam_outer[1]),
                 max(outer[2], cam_outer[2]), max(outer[3], cam_outer[3])]
    f, cx, cy = projection_for_extent(inner, outer, size, alpha)
    P1 = np.array([[f, 0, cx, 0], [0, f, cy, 0], [0, 0, 1, 0]], dtype=np.float64)
    # After rectification the baseline lies along x: T_rect = R2 @ T (for the right camera).
    tx = float((R2 @ fit.T.reshape(3))[0])
    P2 = P1.copy()
    P2[0, 3] = f * tx
    Q = np.array([[1, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, -1 / tx, 0]],
                 dtype=np.float64)
    return P1, P2, Q


def undistorted_extent(distortion: str, K: np.ndarray, D: np.ndarray, Rr: np.ndarray,
                       size: tuple[int, int]) -> tuple[list[float], list[float]]:
    """Where the border of a raw image lands after exact undistortion and rotation ``Rr``.

    Returns
    -------
    inner, outer : [x0, y0, x1, y1]
        In normalised coordinates: the box inside the undistorted border and the box around
        it. Rays beyond ~80° off axis (fisheye) are clipped since a pinhole cannot show them.

    Raises
    ------
    DataError
        The lens model cannot be inverted along a whole border.
    """
    model = DISTORTIONS[distortion][0]
    limit = np.tan(np.deg2rad(80.0))
    edges = {}
    for name, pts in _border_points(size).items():
        norm = rectify_points(model, pts, K, D, Rr, np.eye(3))
        # Beyond the range where the lens polynomial is invertible the undistortion fails
        # (OpenCV marks such points with -1e6) or folds back; keep border points whose
        # ray projects back onto them.
        rays = np.hstack([norm, np.ones((len(norm), 1))]) @ Rr  # rectified -> camera
        with np.errstate(all="ignore"):
            back = project(distortion, rays, np.zeros(3), np.zeros(3), K, D)
            ok = (np.isfinite(norm).all(axis=1) & (np.abs(norm) < 1e4).all(axis=1)
                  & (rays[:, 2] > 0) & (np.linalg.norm(back - pts, axis=1) < 0.5))
        edges[name] = np.clip(norm[ok], -limit, limit)
    if any(len(e) == 0 for e in edges.values()):
        raise DataError("the lens model cannot be inverted along a whole image border: "
                        "add views with the board near the image edges")
    inner = [edges["left"][:, 0].max(), edges["top"][:, 1].max(),
             edges["right"][:, 0].min(), edges["bottom"][:, 1].min()]
    every = np.vstack(list(edges.values()))
    outer = [every[:, 0].min(), every[:, 1].min(), every[:, 0].max(), every[:, 1].max()]
    return [float(x) for x in inner], [float(x) for x in outer]


def projection_for_extent(inner: Sequence[float], outer: Sequence[float],
                          size: tuple[int, int], alpha: float) -> tuple[float, float, float]:
    """Focal length and principal point ``(f, cx, cy)`` (px) of an ideal camera of ``size``.

    ``alpha = 0`` scales so that the ``inner`` box fills the image (every pixel valid);
    ``alpha = 1`` so that the ``outer`` box fits (every source pixel kept); values between
    interpolate the scale, as ``cv2.stereoRectify`` does.
    """
    w, h = size
    if inner[2] <= inner[0] or inner[3] <= inner[1]:
        inner = outer
    s_in = max((w - 1) / (inner[2] - inner[0]), (h - 1) / (inner[3] - inner[1]))
    s_out = min((w - 1) / (outer[2] - outer[0]), (h - 1) / (outer[3] - outer[1]))
    a = float(np.clip(alpha, 0.0, 1.0)) if alpha >= 0 else 0.0
    f = s_in * (1 - a) + s_out * a
    centre = np.array([(inner[0] + inner[2]) / 2, (inner[1] + inner[3]) / 2]) * (1 - a) + \
        np.array([(outer[0] + outer[2]) / 2, (outer[1] + outer[3]) / 2]) * a
    return float(f), float((w - 1) / 2 - f * centre[0]), float((h - 1) / 2 - f * centre[1])


def pinhole_camera(distortion: str, K: np.ndarray, D: np.ndarray, size: tuple[int, int],
                   alpha: float = 0.0) -> GroundCamera:
    """The ideal pinhole camera a single camera's images are undistorted to.

    Chosen by the rule of the stereo rectification (:func:`rectified_projections`) with no
    rotation: square pixels, the raw image's size, and at ``alpha = 0`` every pinhole pixel
    sees the raw image (no black border for a detector to find edges in). OpenCV's
    ``getOptimalNewCameraMatrix`` is not used: it undistorts the border with five iterations
    and has collapsed or exploded the focal length of strong lenses here (see
    :func:`rectify`).

    Raises
    ------
    DataError
        The lens cannot be inverted along a border, or the focal length is implausible.
    """
    f, cx, cy = projection_for_extent(*undistorted_extent(distortion, K, D, np.eye(3), size),
                                      size, alpha)
    P = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1]])
    if is_degenerate_projection(P, K):
        raise DataError(f"the pinhole focal length {f:.4g} px is implausible for a camera of "
                        f"{K[0, 0]:.4g} px: add views covering the whole image, or try "
                        "--alpha 0.5")
    return GroundCamera(f, cx, cy, 0.0, int(size[0]), int(size[1]))


def valid_roi(fit: StereoFit, size: tuple[int, int], rect: tuple[np.ndarray, ...],
              side: str) -> tuple[int, int, int, int]:
    """Largest centred rectangle of a rectified image whose pixels all map inside the source."""
    R1, R2, P1, P2 = rect
    K, D, Rr, P = ((fit.K1, fit.D1, R1, P1) if side == "left" else (fit.K2, fit.D2, R2, P2))
    init = (cv2.fisheye.initUndistortRectifyMap if fit.distortion == "equidistant"
            else cv2.initUndistortRectifyMap)
    mx, my = init(K, D, Rr, P, size, cv2.CV_32FC1)
    w, h = size
    valid = (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)
    x0, y0, x1, y1 = 0, 0, w - 1, h - 1
    while x0 < x1 and y0 < y1:
        edges = {"top": valid[y0, x0:x1 + 1].all(), "bottom": valid[y1, x0:x1 + 1].all(),
                 "left": valid[y0:y1 + 1, x0].all(), "right": valid[y0:y1 + 1, x1].all()}
        if all(edges.values()):
            return (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
        if not edges["top"]:
            y0 += 1
        if not edges["bottom"]:
            y1 -= 1
        if not edges["left"]:
            x0 += 1
        if not edges["right"]:
            x1 -= 1
    return (0, 0, 0, 0)


def rectified_dy(rig: StereoRig, left: Sequence[np.ndarray], right: Sequence[np.ndarray]
                 ) -> np.ndarray:
    """``y_left - y_right`` (px) of every corner after undistortion and rectification."""
    dys = []
    for pl, pr in zip(left, right, strict=True):
        yl = rectify_points(rig.model, pl, rig.K1, rig.D1, rig.R1, rig.P1)[:, 1]
        yr = rectify_points(rig.model, pr, rig.K2, rig.D2, rig.R2, rig.P2)[:, 1]
        dys.append(yl - yr)
    return np.concatenate(dys) if dys else np.zeros(0)

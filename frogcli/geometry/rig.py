"""A calibrated stereo rig and its rectification.

Conventions (OpenCV's): ``X_right = R @ X_left + T``; ``T`` in the units of the board square;
``R1, P1`` rectify the left camera, ``R2, P2`` the right; ``Q`` maps ``(x, y, disparity, 1)``
to homogeneous 3-D points in the rectified left frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

CAMERA_MODELS = ("pinhole", "fisheye")
DISTORTIONS = {"plumb_bob": ("pinhole", 5), "rational": ("pinhole", 8),
               "equidistant": ("fisheye", 4)}
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)


@dataclass(frozen=True)
class StereoRig:
    """Intrinsics, extrinsics, rectification and calibration quality of a stereo pair.

    Attributes
    ----------
    model : {"pinhole", "fisheye"}
        Camera projection; ``distortion`` names the lens model
        (``plumb_bob`` 5 coefficients, ``rational`` 8, ``equidistant`` 4 for fisheye).
    image_size : (int, int)
        ``(width, height)`` in px of the images the rig was calibrated on.
    K1, K2 : (3, 3) float64
        Camera matrices (px).
    D1, D2 : (n,) float64
        Distortion coefficients in OpenCV's order for the model.
    R : (3, 3) float64, T : (3,) float64
        Pose of the right camera in the left frame, ``T`` in square units.
    E, F : (3, 3) float64
        Essential and fundamental matrices.
    R1, R2 : (3, 3), P1, P2 : (3, 4), Q : (4, 4) float64
        Rectification rotations, projections (px) and disparity-to-depth matrix.
    roi1, roi2 : (int, int, int, int)
        Valid rectangles ``(x, y, w, h)`` of the rectified images.
    corner_refinement : str
        The corner refinement calibration chose (see
        :func:`frogcli.geometry.corners.refine_corners`), reused when checking the rig on new
        chessboard views.
    """

    model: str
    distortion: str
    image_size: tuple[int, int]
    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    E: np.ndarray
    F: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    roi1: tuple[int, int, int, int] = (0, 0, 0, 0)
    roi2: tuple[int, int, int, int] = (0, 0, 0, 0)
    alpha: float = 0.0
    rms_stereo: float = float("nan")
    rectified_dy_rms: float = float("nan")
    per_view_rms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    views_used: tuple[str, ...] = ()
    views_rejected: tuple[str, ...] = ()
    board: tuple[int, int] = (0, 0)
    square_size: float = 1.0
    corner_refinement: str = "subpix:0.25"

    @property
    def baseline(self) -> float:
        """Distance between the optical centres, in square units."""
        return float(np.linalg.norm(self.T))

    @property
    def width(self) -> int:
        return int(self.image_size[0])

    @property
    def height(self) -> int:
        return int(self.image_size[1])

    def rectification_maps(self, m1type: int = cv2.CV_32FC1
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Remap tables ``(map1x, map1y, map2x, map2y)`` from rectified to raw pixels."""
        size = (self.width, self.height)
        if self.model == "fisheye":
            init = cv2.fisheye.initUndistortRectifyMap
        else:
            init = cv2.initUndistortRectifyMap
        m1x, m1y = init(self.K1, self.D1, self.R1, self.P1, size, m1type)
        m2x, m2y = init(self.K2, self.D2, self.R2, self.P2, size, m1type)
        return m1x, m1y, m2x, m2y

    def rectify_points(self, points: np.ndarray, side: str) -> np.ndarray:
        """Map raw pixel points of one camera into its rectified image.

        Parameters
        ----------
        points : (N, 2) float
            ``(x, y)`` raw (distorted) pixel coordinates.
        side : {"left", "right"}

        Returns
        -------
        (N, 2) float64 rectified pixel coordinates (what the rectification maps show).
        """
        return rectify_points(self.model, points, *self._side(side))

    def _side(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        if side == "left":
            return self.K1, self.D1, self.R1, self.P1
        if side == "right":
            return self.K2, self.D2, self.R2, self.P2
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")


def rectify_points(model: str, points: np.ndarray, K: np.ndarray, D: np.ndarray,
                   Rr: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Undistort and rectify raw pixel ``points`` ``(N, 2)`` with ``K, D, Rr, P``.

    Uses iterative undistortion with a tight tolerance: strong (wide-angle, rational)
    distortion needs many more iterations than OpenCV's default five to invert exactly.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 1, 2)
    if len(pts) == 0:
        return np.zeros((0, 2))
    if model == "fisheye":
        out = cv2.fisheye.undistortPoints(pts, K, D, R=Rr, P=P, criteria=_UNDISTORT_CRITERIA)
    else:
        out = cv2.undistortPointsIter(pts, K, D, Rr, P, _UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)

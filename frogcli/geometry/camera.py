"""A single calibrated camera and the ideal pinhole camera its images are undistorted to.

The monocular pipeline works in two images of one frame: the raw (distorted) input image and
the undistorted pinhole image, where straight lines are straight and the ground plane is
expressed (:class:`frogcli.geometry.ground.GroundCamera` with no baseline). The maps between
them are exact inverses of each other: raw -> pinhole by iterative undistortion with a tight
tolerance, pinhole -> raw by the lens model itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from frogcli.geometry.ground import GroundCamera
from frogcli.geometry.rig import DISTORTIONS, rectify_points


@dataclass(frozen=True)
class MonoCamera:
    """Intrinsics and lens of one camera, its pinhole camera and its calibration quality.

    Attributes
    ----------
    model : {"pinhole", "fisheye"}
        Camera projection.
    distortion : {"plumb_bob", "rational", "equidistant"}
        Lens model (5, 8 and 4 coefficients, see :data:`frogcli.geometry.rig.DISTORTIONS`).
    K : (3, 3) float64
        Camera matrix of the raw image (px).
    D : (n,) float64
        Distortion coefficients in OpenCV's order for the model.
    image_size : (int, int)
        ``(width, height)`` of the raw images (px).
    pinhole : GroundCamera
        The ideal camera the raw images are undistorted to: square pixels, no distortion,
        the raw image's size, ``baseline_m = 0``.
    alpha : float
        The scaling the pinhole camera was chosen with (0: every pinhole pixel sees the raw
        image, 1: every raw pixel is kept), as the stereo rectification's.
    rms : float
        RMS reprojection error of the calibration (px), NaN when unknown.
    per_view_rms : (V,) float64
        RMS of each used view (px).
    views_used, views_rejected : tuple of str
        Image names the calibration used and dropped.
    board : (int, int)
        Inner corners of the calibration board, ``(0, 0)`` when unknown.
    square_size : float
        Side of a board square (m).
    corner_refinement : str
        The corner refinement calibration chose (see
        :func:`frogcli.geometry.corners.refine_corners`).
    """

    model: str
    distortion: str
    K: np.ndarray
    D: np.ndarray
    image_size: tuple[int, int]
    pinhole: GroundCamera
    alpha: float = 0.0
    rms: float = float("nan")
    per_view_rms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    views_used: tuple[str, ...] = ()
    views_rejected: tuple[str, ...] = ()
    board: tuple[int, int] = (0, 0)
    square_size: float = 1.0
    corner_refinement: str = "detector"

    def __post_init__(self) -> None:
        if self.distortion not in DISTORTIONS:
            raise ValueError(f"unknown distortion {self.distortion!r}")
        if DISTORTIONS[self.distortion][0] != self.model:
            raise ValueError(f"distortion {self.distortion!r} is not a {self.model} lens")

    @property
    def width(self) -> int:
        return int(self.image_size[0])

    @property
    def height(self) -> int:
        return int(self.image_size[1])

    def undistort_points(self, points: np.ndarray) -> np.ndarray:
        """Raw image points to the pinhole image.

        Parameters
        ----------
        points : (N, 2) float
            ``(x, y)`` raw (distorted) pixels.

        Returns
        -------
        (N, 2) float64
            Pixels of the pinhole camera (where :meth:`undistortion_maps` puts them).
        """
        return rectify_points(self.model, points, self.K, self.D, np.eye(3), self.pinhole.K)

    def distort_points(self, points: np.ndarray) -> np.ndarray:
        """Pinhole image points to the raw image, the inverse of :meth:`undistort_points`.

        Parameters
        ----------
        points : (N, 2) float
            ``(x, y)`` pixels of the pinhole camera.

        Returns
        -------
        (N, 2) float64
            Raw (distorted) pixels.
        """
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        if len(pts) == 0:
            return np.zeros((0, 2))
        cam = self.pinhole
        normalised = (pts - [cam.cx, cam.cy]) / cam.focal_px
        if self.model == "fisheye":
            out = cv2.fisheye.distortPoints(normalised.reshape(-1, 1, 2), self.K, self.D)
        else:
            rays = np.hstack([normalised, np.ones((len(pts), 1))])
            out, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), self.K, self.D)
        return out.reshape(-1, 2)

    def undistortion_maps(self, m1type: int = cv2.CV_16SC2) -> tuple[np.ndarray, np.ndarray]:
        """Remap tables ``(map1, map2)`` from the raw to the pinhole image, for ``cv2.remap``.

        Parameters
        ----------
        m1type : int
            ``cv2.CV_16SC2`` (default): fixed-point maps, which remap about twice as fast as
            float maps with the same result to 1/32 px; ``cv2.CV_32FC1``: ``(map_x, map_y)``
            float32, the raw pixel each pinhole pixel samples.

        Returns
        -------
        map1, map2 : ndarray
            Of the pinhole image's size ``(height, width)``.
        """
        size = (self.pinhole.width, self.pinhole.height)
        init = (cv2.fisheye.initUndistortRectifyMap if self.model == "fisheye"
                else cv2.initUndistortRectifyMap)
        return init(self.K, self.D, np.eye(3), self.pinhole.K, size, m1type)

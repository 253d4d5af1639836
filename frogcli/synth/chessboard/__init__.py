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

The package is split by what each part holds: :mod:`.camera` (rig truth, projection),
:mod:`.render` (one view), :mod:`.poses` (board poses seen by both cameras) and
:mod:`.stereo_set` (pairs and their files); the public names are importable from here.
"""

from frogcli.synth.chessboard.camera import MODELS, StereoRigTruth, board_points, default_rig
from frogcli.synth.chessboard.poses import random_board_poses
from frogcli.synth.chessboard.render import (
    BACKGROUND_LEVEL,
    BLACK_LEVEL,
    MARGIN_SQUARES,
    WHITE_LEVEL,
    render_view,
)
from frogcli.synth.chessboard.stereo_set import render_stereo_set, write_stereo_set

__all__ = [
    "BACKGROUND_LEVEL",
    "BLACK_LEVEL",
    "MARGIN_SQUARES",
    "MODELS",
    "WHITE_LEVEL",
    "StereoRigTruth",
    "board_points",
    "default_rig",
    "random_board_poses",
    "render_stereo_set",
    "render_view",
    "write_stereo_set",
]

"""Stereo and single-camera calibration from chessboard corners.

The camera model is chosen by cross-validation: each candidate lens model is fitted on some
views and scored by the reprojection error of the views left out (their board pose re-estimated
with the intrinsics fixed), so a model with more coefficients wins only when it predicts unseen
views better. The chosen model is then fitted jointly on all views (both cameras' intrinsics,
the stereo extrinsics and every board pose, by ``stereoCalibrate`` seeded with the mono
solutions), views whose error is far above the rest are dropped and named, and the fit repeats.
A single camera goes through the same steps (:func:`calibrate_camera`), with its pinhole camera
(:func:`pinhole_camera`, by the rule of the rectification) instead of a rectification.

The package, each module building only on those above it:

- :mod:`.config`: the options (``configs/calibrate.yaml``);
- :mod:`.fit`: one lens model fitted to one or two cameras, projection, board poses;
- :mod:`.lens_model`: the lens model chosen by cross-validation;
- :mod:`.refine`: the corner refinement chosen, fronto-parallel corners;
- :mod:`.rectify`: rectification and a single camera's pinhole camera;
- :mod:`.calibrate`: :func:`calibrate_stereo` and :func:`calibrate_camera`, end to end.
"""

from frogcli.geometry.calibration.calibrate import (
    CalibrationResult,
    CameraCalibrationResult,
    calibrate_camera,
    calibrate_stereo,
    reject_views,
)
from frogcli.geometry.calibration.config import (
    MODEL_NAMES,
    CalibrateConfig,
    CornerConfig,
    Distortion,
    ModelConfig,
    RectifyConfig,
    RejectConfig,
)
from frogcli.geometry.calibration.fit import (
    MonoFit,
    StereoFit,
    board_object_points,
    board_pose,
    calibrate_mono,
    essential_fundamental,
    fit_mono,
    fit_stereo,
    project,
    right_pose,
    stereo_residuals,
)
from frogcli.geometry.calibration.lens_model import (
    choose_lens_model,
    choose_model,
    cross_validate,
    held_out_error,
    rank_models,
)
from frogcli.geometry.calibration.rectify import (
    is_degenerate_projection,
    pinhole_camera,
    projection_for_extent,
    rectified_dy,
    rectified_projections,
    rectify,
    undistorted_extent,
    valid_roi,
)
from frogcli.geometry.calibration.refine import choose_corners, frontal_refine

__all__ = [
    "MODEL_NAMES", "CalibrateConfig", "CalibrationResult", "CameraCalibrationResult",
    "CornerConfig", "Distortion", "ModelConfig", "MonoFit", "RectifyConfig", "RejectConfig",
    "StereoFit", "board_object_points", "board_pose", "calibrate_camera", "calibrate_mono",
    "calibrate_stereo", "choose_corners", "choose_lens_model", "choose_model",
    "cross_validate", "essential_fundamental", "fit_mono", "fit_stereo", "frontal_refine",
    "held_out_error", "is_degenerate_projection", "pinhole_camera", "project",
    "projection_for_extent", "rank_models", "rectified_dy", "rectified_projections",
    "rectify", "reject_views", "right_pose", "stereo_residuals", "undistorted_extent",
    "valid_roi",
]

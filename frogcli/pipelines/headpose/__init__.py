"""Head pose from depth frames (Fanelli's random regression forests): the estimator of one
frame (:mod:`.estimate`), running forests over folders of frames with records, metrics and
stride sweeps (:mod:`.frames`), and training (:mod:`.train`). The public names are
importable from here.
"""

from frogcli.pipelines.headpose.estimate import (
    AVG_FACE_DIAMETER,
    FrameEstimate,
    HeadEstimate,
    HeadPoseConfig,
    cast_votes,
    estimate_head_pose,
    find_heads,
    patch_grid,
)
from frogcli.pipelines.headpose.frames import (
    DepthFrame,
    biwi_dataset,
    draw_head_axes,
    encode_png,
    frame_record,
    head_errors,
    image_frames,
    run_frames,
    run_sweep,
    summarise,
)
from frogcli.pipelines.headpose.train import (
    PatchConfig,
    TrainedForest,
    TrainHeadPoseConfig,
    dataset_patches,
    evaluate_renders,
    holdout_synth,
    mirror_frame,
    synthetic_patches,
    train_headpose,
)

__all__ = [
    "AVG_FACE_DIAMETER", "DepthFrame", "FrameEstimate", "HeadEstimate", "HeadPoseConfig",
    "PatchConfig", "TrainHeadPoseConfig", "TrainedForest", "biwi_dataset", "cast_votes",
    "dataset_patches", "draw_head_axes", "encode_png", "estimate_head_pose", "evaluate_renders",
    "find_heads", "frame_record", "head_errors", "holdout_synth", "image_frames",
    "mirror_frame", "patch_grid", "run_frames", "run_sweep", "summarise", "synthetic_patches",
    "train_headpose",
]

"""Checking a calibrated rig on chessboard pairs it has not seen (``stereo-chessboard``).

For each pair with the board in both images: the rectified row difference of corresponding
corners, each camera's reprojection error with the board pose re-estimated and the
intrinsics fixed, and the transfer error (the left pose moved through ``R, T`` predicts the
right corners), which checks the extrinsics.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.evaluation.datasets import DatasetKind, EvalOptions, EvalReport
from frogcli.geometry.calibration import board_object_points, board_pose, project
from frogcli.geometry.corners import detect_pairs, refine_corners
from frogcli.geometry.rig import StereoRig, rectify_points
from frogcli.io.atomic import atomic_dir
from frogcli.io.rig import read_rig
from frogcli.io.stereo import find_stereo_pairs

KIND = "stereo-chessboard"


def _recognise(path: Path) -> bool:
    if not path.is_dir() or any((path / n).exists() for n in ("im0.png", "disp0.pfm")):
        return False
    try:
        return bool(find_stereo_pairs(path).pairs)
    except DataError:
        return False


def evaluate_rig(rig: StereoRig, stereo_dir: Path, workers: int = 2) -> dict:
    """Per-pair and overall errors (px) of ``rig`` on the chessboard pairs of ``stereo_dir``.

    Raises
    ------
    DataError
        No pairs, images not of the rig's size, or the rig's board found in no pair.
    """
    if rig.board[0] < 2:
        raise DataError("the rig does not record its board size: re-create it with frog "
                        "calibrate")
    pairs = find_stereo_pairs(stereo_dir).pairs
    corners = detect_pairs(pairs, rig.board, workers=workers)
    if corners and corners[0].size != tuple(rig.image_size):
        w, h = corners[0].size
        raise DataError(f"images in {stereo_dir} are {w}x{h} but the rig is {rig.width}x"
                        f"{rig.height}: evaluate with pairs from the same cameras")
    obj = board_object_points(rig.board, rig.square_size)
    distortion = rig.distortion
    per_pair = []
    all_dy, all_l, all_r, all_t = [], [], [], []
    for c in corners:
        if not c.ok:
            continue
        # The same corner refinement the calibration chose, so the errors compare.
        try:
            c = replace(c, left=refine_corners(c.left_image, c.left, rig.board,
                                               rig.corner_refinement),
                        right=refine_corners(c.right_image, c.right, rig.board,
                                             rig.corner_refinement))
        except ValueError as exc:
            raise DataError(f"rig {exc}: re-create the rig with frog calibrate") from None
        dy = (rectify_points(rig.model, c.left, rig.K1, rig.D1, rig.R1, rig.P1)[:, 1]
              - rectify_points(rig.model, c.right, rig.K2, rig.D2, rig.R2, rig.P2)[:, 1])
        pose_l = board_pose(distortion, obj, c.left, rig.K1, rig.D1)
        pose_r = board_pose(distortion, obj, c.right, rig.K2, rig.D2)
        if pose_l is None or pose_r is None:
            continue
        (rv_l, tv_l), (rv_r, tv_r) = pose_l, pose_r
        err_l = np.linalg.norm(project(distortion, obj, rv_l, tv_l, rig.K1, rig.D1) - c.left,
                               axis=1)
        err_r = np.linalg.norm(project(distortion, obj, rv_r, tv_r, rig.K2, rig.D2) - c.right,
                               axis=1)
        rot_l, _ = cv2.Rodrigues(rv_l)
        rv_t, _ = cv2.Rodrigues(rig.R @ rot_l)
        tv_t = rig.R @ tv_l + rig.T.reshape(3)
        err_t = np.linalg.norm(project(distortion, obj, rv_t, tv_t, rig.K2, rig.D2) - c.right,
                               axis=1)
        all_dy.append(dy)
        all_l.append(err_l)
        all_r.append(err_r)
        all_t.append(err_t)
        per_pair.append({"pair": c.name, "rectified_dy_rms": _rms(dy),
                         "reprojection_rms_left": _rms(err_l),
                         "reprojection_rms_right": _rms(err_r),
                         "transfer_rms": _rms(err_t)})
    if not per_pair:
        raise DataError(f"the rig's {rig.board[0]}x{rig.board[1]} board was found in both "
                        f"images of none of the {len(pairs)} pairs in {stereo_dir}")
    return {"pairs_total": len(pairs), "pairs_used": len(per_pair),
            "rectified_dy_rms": _rms(np.concatenate(all_dy)),
            "reprojection_rms_left": _rms(np.concatenate(all_l)),
            "reprojection_rms_right": _rms(np.concatenate(all_r)),
            "transfer_rms": _rms(np.concatenate(all_t)), "per_pair": per_pair}


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _evaluate(path: Path, options: EvalOptions) -> EvalReport:
    if options.rig is None:
        raise DataError(f"{path} holds chessboard stereo pairs: pass --rig RIG to check that "
                        "calibration on them")
    rig = read_rig(options.rig)
    result = evaluate_rig(rig, path)
    summary = {"kind": KIND, "dataset": str(path), "rig": str(options.rig), **result}
    files: list[Path] = []
    if options.output is not None:
        with atomic_dir(options.output, options.force) as tmp:
            with open(tmp / "per_pair.csv", "w", newline="", encoding="utf-8") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(result["per_pair"][0]))
                writer.writeheader()
                writer.writerows(result["per_pair"])
        files.append(options.output / "per_pair.csv")
    rows = [("dataset", str(path)), ("rig", str(options.rig)),
            ("pairs", f"{result['pairs_used']} of {result['pairs_total']} with the board"),
            ("rectified_dy_rms", f"{result['rectified_dy_rms']:.4f} px"),
            ("reprojection (left, right)", f"{result['reprojection_rms_left']:.4f}, "
                                           f"{result['reprojection_rms_right']:.4f} px"),
            ("transfer left->right", f"{result['transfer_rms']:.4f} px")]
    return EvalReport(KIND, str(path), summary, rows, files)


DATASET_KIND = DatasetKind(
    name=KIND,
    description="chessboard stereo pairs (leftNN.*/rightNN.*, left/ + right/) checked "
                "against --rig",
    recognise=_recognise,
    evaluate=_evaluate,
)

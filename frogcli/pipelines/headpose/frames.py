"""Running head-pose forests on depth frames: the frames of a Biwi folder or of single images,
one JSON record per frame and forest, the metrics over frames with truth, stride sweeps and
the annotated picture of a frame.

Kept apart from the estimator (:mod:`.estimate`, one frame) and from training
(:mod:`.train`, which scores its held-out renders with these records).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from frogcli.errors import DataError
from frogcli.io.biwi import (
    DepthIntrinsics,
    HeadPose,
    angles_to_rotation,
    find_biwi_frames,
    read_depth,
    read_intrinsics,
    read_pose,
)
from frogcli.models.headpose import HeadPoseForest
from frogcli.pipelines.headpose.estimate import (
    FrameEstimate,
    HeadEstimate,
    HeadPoseConfig,
    estimate_head_pose,
)


@dataclass(frozen=True)
class DepthFrame:
    """A depth frame to run on: ``name``, ``depth`` path, ``intrinsics``, ``truth`` or None."""

    name: str
    depth: Path
    intrinsics: DepthIntrinsics
    truth: HeadPose | None


def biwi_dataset(root: Path, intrinsics: DepthIntrinsics | None = None) -> list[DepthFrame]:
    """The frames of a Biwi folder (sequences below it), with their truth when present.

    Raises
    ------
    DataError
        No ``frame_*_depth.bin``/``.png`` under ``root``, or a sequence without
        ``depth.cal`` / ``intrinsics.yaml`` when ``intrinsics`` is not given.
    """
    found = find_biwi_frames(Path(root))
    if not found:
        raise DataError(f"{root} holds no frame_NNNNN_depth.bin (or _depth.png): pass a Biwi "
                        "sequence folder, or a folder of them")
    frames = []
    cache: dict[Path, DepthIntrinsics] = {}
    for f in found:
        if f.calibration is not None:
            if f.calibration not in cache:
                cache[f.calibration] = read_intrinsics(f.calibration)
            intr = cache[f.calibration]
        elif intrinsics is not None:
            intr = intrinsics
        else:
            raise DataError(f"{f.depth.parent} has no depth.cal or intrinsics.yaml: pass "
                            "--intrinsics FILE")
        frames.append(DepthFrame(f.name, f.depth, intr,
                                 read_pose(f.pose) if f.pose is not None else None))
    return frames


def image_frames(paths: list[Path], intrinsics: DepthIntrinsics) -> list[DepthFrame]:
    """Depth images given one by one (PNG or .bin), all with ``intrinsics``, no truth."""
    return [DepthFrame(Path(p).stem, Path(p), intrinsics, None) for p in paths]


def frame_record(frame: DepthFrame, estimate: FrameEstimate, model: str) -> dict[str, Any]:
    """The JSON line of one frame: heads (centre mm, angles deg, votes), truth and errors."""
    heads = [{"center_mm": [round(float(v), 2) for v in h.center_mm],
              "pitch_deg": round(float(h.angles_deg[0]), 3),
              "yaw_deg": round(float(h.angles_deg[1]), 3),
              "roll_deg": round(float(h.angles_deg[2]), 3), "votes": h.n_votes}
             for h in estimate.heads]
    record: dict[str, Any] = {"frame": frame.name, "depth": str(frame.depth), "model": model,
                              "heads": heads, "patches": estimate.n_patches,
                              "votes": estimate.n_votes,
                              "ms": round(estimate.timings_ms["total"], 2)}
    if frame.truth is not None:
        pitch, yaw, roll = frame.truth.angles_deg
        record["truth"] = {"center_mm": [round(float(v), 2) for v in frame.truth.center_mm],
                           "pitch_deg": round(float(pitch), 3), "yaw_deg": round(float(yaw), 3),
                           "roll_deg": round(float(roll), 3)}
        if estimate.heads:
            record["errors"] = head_errors(estimate.heads[0], frame.truth)
    return record


def head_errors(head: HeadEstimate, truth: HeadPose) -> dict[str, float]:
    """Absolute pitch, yaw, roll errors and the rotation angle between the two (deg),
    and the centre error (mm)."""
    err = np.abs((head.angles_deg - truth.angles_deg + 180.0) % 360.0 - 180.0)
    rot = angles_to_rotation(*np.radians(head.angles_deg))
    cos = (np.trace(rot.T @ truth.rotation) - 1.0) / 2.0
    return {"pitch_deg": float(err[0]), "yaw_deg": float(err[1]), "roll_deg": float(err[2]),
            "angle_deg": float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))),
            "center_mm": float(np.linalg.norm(head.center_mm - truth.center_mm))}


def summarise(records: list[dict[str, Any]], detect_radius_mm: float = 100.0
              ) -> dict[str, Any]:
    """Metrics of a run over frames with truth.

    A frame is detected when its first head is within ``detect_radius_mm`` of the true
    centre; angle and centre errors are over detected frames (degrees, mm).

    Returns
    -------
    dict with ``n_frames, detection_rate, yaw_mae, pitch_mae, roll_mae, center_mae_mm,
    ms_per_frame`` and the medians (``*_median``), ``angle_mae`` (rotation angle) and
    ``detected``.
    """
    scored = [r for r in records if "truth" in r]
    hits = [r["errors"] for r in scored
            if "errors" in r and r["errors"]["center_mm"] < detect_radius_mm]
    out: dict[str, Any] = {"n_frames": len(scored),
                           "detection_rate": len(hits) / len(scored) if scored else None,
                           "detected": len(hits)}
    for key, name in (("yaw_deg", "yaw"), ("pitch_deg", "pitch"), ("roll_deg", "roll"),
                      ("angle_deg", "angle"), ("center_mm", "center")):
        values = np.array([h[key] for h in hits])
        suffix = "_mm" if key == "center_mm" else ""
        out[f"{name}_mae{suffix}"] = float(values.mean()) if values.size else None
        out[f"{name}_median{suffix}"] = float(np.median(values)) if values.size else None
    out["ms_per_frame"] = float(np.mean([r["ms"] for r in records])) if records else None
    return out


def run_frames(frames: list[DepthFrame], forests: dict[str, HeadPoseForest],
               config: HeadPoseConfig,
               sink: Callable[[DepthFrame, dict[str, Any], FrameEstimate], None] | None = None,
               progress: Callable[[int, int], None] | None = None
               ) -> dict[str, list[dict[str, Any]]]:
    """Every forest on every frame (same frames, same settings): records per forest.

    Raises
    ------
    DataError
        A frame that cannot be read (the message names it).
    """
    records: dict[str, list[dict[str, Any]]] = {name: [] for name in forests}
    for i, frame in enumerate(frames):
        depth = read_depth(frame.depth)
        if depth.shape != (frame.intrinsics.height, frame.intrinsics.width):
            raise DataError(f"{frame.depth} is {depth.shape[1]}x{depth.shape[0]} px, its "
                            f"intrinsics say {frame.intrinsics.width}x"
                            f"{frame.intrinsics.height}")
        for name, forest in forests.items():
            estimate = estimate_head_pose(depth, frame.intrinsics, forest, config)
            record = frame_record(frame, estimate, name)
            records[name].append(record)
            if sink is not None:
                sink(frame, record, estimate)
        if progress is not None:
            progress(i + 1, len(frames))
    return records


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an image (kept in memory until an output folder is written)."""
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise DataError("cannot encode an annotated frame as PNG")
    return data.tobytes()


def draw_head_axes(depth: np.ndarray, intr: DepthIntrinsics, heads: list[HeadEstimate],
                   max_depth_mm: float = 1300.0) -> np.ndarray:
    """A BGR picture of ``depth`` (near = bright) with each head's axes (x red, y green,
    z blue, 100 mm) and centre."""
    z = depth.astype(np.float64)
    valid = (z > 0) & (z < max_depth_mm)
    lo = float(z[valid].min()) if valid.any() else 0.0
    grey = np.where(valid, 255 - np.clip((z - lo) / 700.0 * 200, 0, 200), 0).astype(np.uint8)
    image = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)

    def project(p: np.ndarray) -> tuple[int, int]:
        return (round(intr.fx * p[0] / p[2] + intr.cx), round(intr.fy * p[1] / p[2] + intr.cy))

    for head in heads:
        rot = angles_to_rotation(*np.radians(head.angles_deg))
        centre = project(head.center_mm)
        for axis, colour in ((0, (0, 0, 255)), (1, (0, 200, 0)), (2, (255, 0, 0))):
            tip = project(head.center_mm + 100.0 * rot[:, axis])
            cv2.arrowedLine(image, centre, tip, colour, 2, cv2.LINE_AA, tipLength=0.15)
        cv2.circle(image, centre, 4, (0, 255, 255), -1, cv2.LINE_AA)
    return image


def run_sweep(frames: list[DepthFrame], forests: dict[str, HeadPoseForest],
              config: HeadPoseConfig, strides: list[int],
              sink: Callable[[DepthFrame, dict[str, Any], FrameEstimate], None] | None = None,
              progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Every forest at every stride on the same frames.

    Returns
    -------
    list of ``{"model", "stride", "summary", "records"}`` (records carry their stride), in
    stride order, then forest order.
    """
    results = []
    total = len(frames) * len(strides)
    for k, stride in enumerate(strides):
        cfg = replace(config, stride=int(stride))

        def tagged(frame: DepthFrame, record: dict[str, Any], est: FrameEstimate,
                   stride: int = int(stride)) -> None:
            record["stride"] = stride
            if sink is not None:
                sink(frame, record, est)

        def step(done: int, _total: int, base: int = k * len(frames)) -> None:
            if progress is not None:
                progress(base + done, total)

        runs = run_frames(frames, forests, cfg, tagged, step)
        for name, records in runs.items():
            results.append({"model": name, "stride": int(stride),
                            "summary": summarise(records), "records": records})
    return results

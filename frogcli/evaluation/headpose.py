"""The ``head-pose-depth`` kind of ``frog eval``: a head-pose forest on Biwi depth frames.

A folder (or a folder of sequence folders) of ``frame_NNNNN_depth.bin`` with
``frame_NNNNN_pose.txt`` or ``_pose.bin`` ground truth and a ``depth.cal``. The forest is
``--model`` (``default``: the shipped one); with the ``fanelli_trees`` option Fanelli's
original trees run on the same frames too; ``strides`` sweeps the patch stride (the
paper's speed / accuracy table). Reported: detection rate (the first head within 100 mm of
the true centre), mean and median yaw, pitch, roll and rotation-angle errors (deg) and centre
error (mm) over detected frames, and ms per frame.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from frogcli.config import load_config
from frogcli.evaluation.datasets import DatasetKind, EvalOptions, EvalReport
from frogcli.evaluation.plots import agg_figure
from frogcli.io.atomic import atomic_dir
from frogcli.models.headpose import HeadPoseForest
from frogcli.pipelines.headpose import TrainHeadPoseConfig, biwi_dataset, run_sweep

KIND = "head-pose-depth"
SUMMARY_KEYS = ("n_frames", "detection_rate", "yaw_mae", "pitch_mae", "roll_mae",
                "center_mae_mm", "ms_per_frame")


def _recognise(path: Path) -> bool:
    if not path.is_dir():
        return False
    for pattern in ("", "*/"):
        if next(path.glob(f"{pattern}frame_*_depth.bin"), None) is not None and (
                next(path.glob(f"{pattern}frame_*_pose.txt"), None) is not None
                or next(path.glob(f"{pattern}frame_*_pose.bin"), None) is not None):
            return True
    return False


def load_forests(model: str | None, fanelli_trees: Path | None) -> dict[str, HeadPoseForest]:
    """The forests to compare: ``model`` (a path or ``default``) and Fanelli's trees."""
    forests = {}
    if model is not None or fanelli_trees is None:
        forests[str(model or "default")] = HeadPoseForest.load(model or "default")
    if fanelli_trees is not None:
        forests["fanelli"] = HeadPoseForest.from_fanelli(Path(fanelli_trees))
    return forests


def summary_rows(results: list[dict[str, Any]]) -> list[tuple[str, str]]:
    """Table lines: one per model and stride."""
    rows = []
    for r in results:
        s = r["summary"]
        if not s["detected"]:
            text = f"{s['n_frames']} frames, no head detected, {s['ms_per_frame']:.1f} ms/frame"
        else:
            text = (f"detected {100 * s['detection_rate']:.1f} % of {s['n_frames']}, "
                    f"yaw/pitch/roll MAE {s['yaw_mae']:.2f}/{s['pitch_mae']:.2f}/"
                    f"{s['roll_mae']:.2f} deg (median {s['yaw_median']:.2f}/"
                    f"{s['pitch_median']:.2f}/{s['roll_median']:.2f}), angle "
                    f"{s['angle_mae']:.2f} deg, centre {s['center_mae_mm']:.1f} mm, "
                    f"{s['ms_per_frame']:.1f} ms/frame")
        rows.append((f"{r['model']} stride {r['stride']}", text))
    return rows


def write_reports(folder: Path, results: list[dict[str, Any]], force: bool,
                  extra: dict[str, bytes] | None = None) -> list[Path]:
    """``headpose.jsonl`` (every frame), ``sweep.csv`` and ``stride_sweep.png`` in ``folder``
    (atomically), and ``extra`` files (relative path -> bytes, e.g. annotated PNGs)."""
    names = ["headpose.jsonl", "sweep.csv", "stride_sweep.png"]
    with atomic_dir(folder, force) as tmp:
        for rel, data in (extra or {}).items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_bytes(data)
        names += sorted({rel.split("/")[0] for rel in extra or {}})
        with open(tmp / names[0], "w") as fh:
            for r in results:
                for record in r["records"]:
                    fh.write(json.dumps(record) + "\n")
        keys = list(results[0]["summary"])
        with open(tmp / names[1], "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["model", "stride", *keys])
            for r in results:
                writer.writerow([r["model"], r["stride"], *(r["summary"][k] for k in keys)])
        plot_stride_sweep(results, tmp / names[2])
    return [folder / n for n in names]


def plot_stride_sweep(results: list[dict[str, Any]], path: Path) -> None:
    """Mean angle errors and ms per frame against the stride, one line per model."""
    fig = agg_figure((9, 3.5))
    ax_err, ax_ms = fig.subplots(1, 2)
    for model in dict.fromkeys(r["model"] for r in results):
        rows = [r for r in results if r["model"] == model and r["summary"]["detected"]]
        strides = [r["stride"] for r in rows]
        for key, style in (("yaw_mae", "-o"), ("pitch_mae", "-s"), ("roll_mae", "-^")):
            ax_err.plot(strides, [r["summary"][key] for r in rows], style,
                        label=f"{model} {key.split('_')[0]}")
        ax_ms.plot(strides, [r["summary"]["ms_per_frame"] for r in rows], "-o", label=model)
    ax_err.set_xlabel("stride (px)")
    ax_err.set_ylabel("mean error (deg)")
    ax_err.legend(fontsize=7)
    ax_ms.set_xlabel("stride (px)")
    ax_ms.set_ylabel("ms per frame")
    ax_ms.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def evaluate_headpose(path: Path, options: EvalOptions) -> EvalReport:
    """Run the forest(s) over the folder's frames at the stride(s); see the module."""
    config = load_config(TrainHeadPoseConfig, "headpose").inference
    extra = options.extra
    strides = [int(s) for s in (extra.get("strides") or [extra.get("stride")
                                                          or config.stride])]
    forests = load_forests(extra.get("model"), extra.get("fanelli_trees"))
    frames = biwi_dataset(Path(path))
    results = run_sweep(frames, forests, config, strides)
    first = results[0]
    summary: dict[str, Any] = {k: first["summary"][k] for k in SUMMARY_KEYS}
    summary.update({"model": first["model"], "stride": first["stride"],
                    **{k: v for k, v in first["summary"].items() if k not in SUMMARY_KEYS}})
    if len(results) > 1:
        summary["sweep"] = [{"model": r["model"], "stride": r["stride"], **r["summary"]}
                            for r in results]
    files = write_reports(options.output, results, options.force) if options.output else []
    return EvalReport(KIND, str(path), summary, summary_rows(results), files)


DATASET_KIND = DatasetKind(
    KIND, "Biwi depth frames with head poses (frame_NNNNN_depth.bin with _pose.txt or "
    "_pose.bin, depth.cal), or a folder of such sequences", _recognise, evaluate_headpose)

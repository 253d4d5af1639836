"""Head pose from depth: ms per frame at strides 6 and 8 and accuracy, our forest and
Fanelli's original trees on the same frames in the same run.

Usage: python bench/bench_headpose.py [--model default|PATH] [--fanelli-trees DIR]
       [--renders 50] [--moderate 50] [--seed 12345] [--strides 6,8]

Frames: Fanelli's real frame (``headpose/fanelli-frames`` of the shared data, run 20 times)
and ``--renders`` fresh renders of the Biwi template (seed ``--seed``: none of the training
seeds; head scales 0.85–1.15 and deformations 1.3x those of training, i.e. other head
shapes) at the training's uniform Biwi ranges (yaw ±75°, pitch ±60°, roll ±40°), and
``--moderate`` more at yaw ±40°, pitch ±25°, roll ±15° (where most frames of the Biwi
database lie: people facing a screen). Reported per model and stride, on one core
(``OMP_NUM_THREADS=1`` before numpy loads): detection rate, mean yaw / pitch / roll errors
(deg) and centre error (mm) per set of renders, the real frame's angles and votes, and the
per-frame time as wall clock and as process CPU time (on a machine shared with other work
the CPU time is the one-core figure; the wall clock includes waiting for the CPU). The
stages (prepare, forest, votes, cluster) are the pipeline's own timings.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from frogcli.io.biwi import KINECT, read_depth_bin, read_pose_bin
from frogcli.models.headpose import HeadPoseForest
from frogcli.pipelines.headpose import (
    DepthFrame,
    HeadPoseConfig,
    estimate_head_pose,
    frame_record,
    holdout_synth,
    summarise,
)
from frogcli.synth.depth_heads import (
    DepthHeadsConfig,
    default_template_path,
    read_obj,
    render_frame,
)


def _shared() -> Path:
    env = os.environ.get("FROG_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", default="default")
    parser.add_argument("--fanelli-trees", type=Path,
                        default=_shared() / "headpose" / "fanelli-forest")
    parser.add_argument("--renders", type=int, default=50)
    parser.add_argument("--moderate", type=int, default=50)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--strides", default="6,8")
    args = parser.parse_args()

    forests = {"ours": HeadPoseForest.load(args.model)}
    if args.fanelli_trees.is_dir():
        forests["fanelli"] = HeadPoseForest.from_fanelli(args.fanelli_trees)
    template = read_obj(default_template_path())
    synth = holdout_synth(DepthHeadsConfig())
    sets = {"renders": [render_frame(template, np.random.default_rng([args.seed, i]), synth)
                        for i in range(args.renders)]}
    if args.moderate:
        moderate = replace(synth, yaw_deg=40.0, pitch_deg=25.0, roll_deg=15.0)
        sets["moderate"] = [render_frame(template, np.random.default_rng([args.seed + 1, i]),
                                         moderate) for i in range(args.moderate)]
    real_dir = _shared() / "headpose" / "fanelli-frames"
    real = None
    if real_dir.is_dir():
        real = (read_depth_bin(real_dir / "frame_00100_depth.bin"),
                read_pose_bin(real_dir / "frame_00100_pose.bin"))
    print(f"{args.renders} held-out renders (seed {args.seed}), {args.moderate} at moderate "
          f"poses (seed {args.seed + 1}), "
          f"{'Fanelli frame_00100' if real else 'no real frame'}; one core")
    for stride in (int(s) for s in args.strides.split(",")):
        cfg = HeadPoseConfig(stride=stride)
        for name, forest in forests.items():
            parts = []
            for set_name, renders in sets.items():
                records, stages = [], {}
                wall0, cpu0 = time.perf_counter(), time.process_time()
                for i, frame in enumerate(renders):
                    est = estimate_head_pose(frame.depth, KINECT, forest, cfg)
                    records.append(frame_record(DepthFrame(f"r{i}", Path("-"), KINECT,
                                                           frame.pose), est, name))
                    for k, v in est.timings_ms.items():
                        stages[k] = stages.get(k, 0.0) + v / len(renders)
                wall = 1000 * (time.perf_counter() - wall0) / len(renders)
                cpu = 1000 * (time.process_time() - cpu0) / len(renders)
                s = summarise(records)
                acc = ("no detection" if not s["detected"] else
                       f"detected {100 * s['detection_rate']:.0f} %, yaw/pitch/roll "
                       f"{s['yaw_mae']:.1f}/{s['pitch_mae']:.1f}/{s['roll_mae']:.1f} deg, "
                       f"centre {s['center_mae_mm']:.1f} mm")
                parts.append(f"{set_name}: {acc}; {cpu:.1f} ms CPU, {wall:.1f} ms wall per "
                             "frame (" + ", ".join(f"{k} {v:.1f}" for k, v in stages.items()
                                                   if k != "total") + ")")
            line = f"stride {stride} {name:8s} " + "; ".join(parts)
            if real is not None:
                depth, truth = real
                cpu0 = time.process_time()
                for _ in range(20):
                    est = estimate_head_pose(depth, KINECT, forest, cfg)
                cpu_real = 1000 * (time.process_time() - cpu0) / 20
                if est.heads:
                    h = est.heads[0]
                    line += (f"; real frame: {h.angles_deg[0]:.2f}/{h.angles_deg[1]:.2f}/"
                             f"{h.angles_deg[2]:.2f} deg (truth "
                             f"{'/'.join(f'{a:.2f}' for a in truth.angles_deg)}), "
                             f"{np.linalg.norm(h.center_mm - truth.center_mm):.1f} mm, "
                             f"{h.n_votes} votes, {cpu_real:.1f} ms CPU")
                else:
                    line += f"; real frame: no head, {cpu_real:.1f} ms CPU"
            print(line, flush=True)


if __name__ == "__main__":
    main()

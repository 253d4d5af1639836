"""Benchmark of frog run: speed against OpenCV's SGBM, tracking on generated and real footage.

1. **Speed** on 1400x1024 stereo pairs of a generated sequence: the mean frame time of
   ``frog run`` end to end (read, rectify, disparity, ROIs, support, classification, NMS,
   verification, tracking, orientation) as a ratio of one OpenCV SGBM-3way call on the same
   full-resolution pair (128 disparities, block 5, the usual P1/P2), measured in the same
   run; the target is <= 0.25 (the FROG robot's 10 Hz on 2 cores). Per-stage means too.
2. **Generated sequences** made from VIPeR people the shipped experts never saw (their
   validation split; without the shared data, generated figures and experts trained on them):
   HOTA, MOTA, IDF1, orientation error and ground error per sequence (targets MOTA >= 0.85,
   IDF1 >= 0.85, orientation <= 20°, ground <= 3 % of depth).
3. **Real footage**: TUD-Campus (``peds-seq/tud-campus``) through ``frog run --images``,
   without a ground and with one found from its annotated people (``frog ground-plane
   --camera --people``, f = 700 px assumed), beside OpenCV's default HOG people detector with
   SORT (``bench/peers.py``) on the same frames.

Usage: python bench/bench_run.py [--frames N] [--seeds 11,12,13,14] [--out out/bench-run]
                                [--experts FILE] [--set KEY=VALUE] [--skip-speed]
                                [--skip-accuracy] [--skip-real]

``--experts`` runs another experts file (e.g. a retrained candidate) on the same sequences.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.peers import run_peer  # noqa: E402
from frogcli.config import load_config  # noqa: E402
from frogcli.evaluation import kinds as _kinds  # noqa: F401, E402  (registers them)
from frogcli.evaluation.datasets import EvalOptions, evaluate_dataset  # noqa: E402
from frogcli.io.images import read_image  # noqa: E402
from frogcli.pipelines.run import RunConfig  # noqa: E402
from frogcli.pipelines.run_job import RunRequest, run_sequence  # noqa: E402
from frogcli.pipelines.train_experts import ExpertsConfig, write_validation_people  # noqa: E402
from frogcli.synth.people import write_peds_folders  # noqa: E402
from frogcli.synth.sequence import write_stereo_sequence  # noqa: E402


def shared_root() -> Path:
    env = os.environ.get("FROG_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def people_and_experts(out: Path) -> tuple[Path, str]:
    """Held-out VIPeR people and the shipped experts, or generated figures and experts
    trained on them (as make demo does)."""
    viper = shared_root() / "peds" / "viper-orientation"
    if (viper / "labels.csv").is_file():
        people = out / "people"
        if not people.is_dir():
            config = load_config(ExpertsConfig, "experts", None,
                                 [f"data.root={shared_root() / 'peds'}"])
            write_validation_people(config, people)
        return people, "default"
    folders = write_peds_folders(out / "peds")
    experts = out / "peds" / "experts.h5"
    if not experts.is_file():
        from frogcli.pipelines.train_experts import train_experts

        config = load_config(ExpertsConfig, "experts", None,
                             [f"data.root={out / 'peds'}", "train.random_negatives=3000"])
        trained = train_experts(config)
        trained.model.save(experts, provenance=trained.provenance)
    return folders["viper"], str(experts)


def sequence(people: Path, out: Path, frames: int, seed: int) -> Path:
    seq = out / f"seq-{seed}-{frames}"
    if not (seq / "gt" / "gt.txt").is_file():
        write_stereo_sequence(people, seq, frames, seed, force=True)
    return seq


def sgbm_ms(seq: Path, repeats: int = 3) -> float:
    """Median ms of one OpenCV SGBM-3way call on the sequence's first full-resolution pair."""
    left = read_image(seq / "left" / "000001.png")
    right = read_image(seq / "right" / "000001.png")
    area = 3 * 5 * 5
    matcher = cv2.StereoSGBM_create(0, 128, 5, P1=8 * area, P2=32 * area, disp12MaxDiff=1,
                                    preFilterCap=63, uniquenessRatio=10,
                                    speckleWindowSize=100, speckleRange=2,
                                    mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        matcher.compute(left, right)
        times.append(1000 * (time.perf_counter() - start))
    return statistics.median(times)


RUN_SETS: list[str] = []   # --set overrides of configs/run.yaml for every run


def frog_run(seq: Path, out: Path, experts: str, images: bool = False,
             max_frames: int | None = None, ground: Path | None = None) -> dict:
    request = RunRequest(None if images else seq, seq if images else None, None, ground,
                         not images, experts, out, max_frames=max_frames, force=True)
    return run_sequence(request, load_config(RunConfig, "run", None, RUN_SETS)).summary


def tracking(seq: Path, run: Path) -> dict:
    return evaluate_dataset(seq, EvalOptions(extra={"run": run}), "tracking").summary


def bench_speed(people: Path, experts: str, out: Path, frames: int) -> None:
    seq = sequence(people, out, frames, 21)
    sgbm = sgbm_ms(seq)
    summary = frog_run(seq, out / "run-speed", experts)
    ratio = summary["ms_per_frame"] / sgbm
    print(f"speed, 1400x1024, {summary['frames']} frames: frog run {summary['ms_per_frame']:.0f} "
          f"ms/frame ({summary['fps']:.2f} fps), OpenCV SGBM-3way {sgbm:.0f} ms per call -> "
          f"ratio {ratio:.3f} (target <= 0.25)")
    print("  per stage (mean ms): " + ", ".join(
        f"{k} {v:.1f}" for k, v in summary["stages_ms"].items() if v >= 0.05))
    sgbm_after = sgbm_ms(seq)
    print(f"  SGBM again after the run: {sgbm_after:.0f} ms (the machine's load moved the "
          f"ratio by {abs(summary['ms_per_frame'] / sgbm_after - ratio):.3f})")


def bench_accuracy(people: Path, experts: str, out: Path, frames: int,
                   seeds: list[int]) -> None:
    keys = ("hota", "mota", "idf1", "id_switches", "precision", "recall",
            "orientation_mae_deg", "ground_error_rel", "ground_error_rel_stereo")
    print(f"generated sequences ({people.name} people, experts {experts}), {frames} frames:")
    print("  seed  " + "  ".join(f"{k:>10s}" for k in keys))
    for seed in seeds:
        seq = sequence(people, out, frames, seed)
        run = out / f"run-{seed}-{frames}"
        frog_run(seq, run, experts)
        s = tracking(seq, run)
        print(f"  {seed:4d}  " + "  ".join(
            f"{s[k]:10.3f}" if isinstance(s.get(k), float) else f"{s.get(k)!s:>10s}"
            for k in keys))


TUD_CAMERA = """%YAML:1.0
---
image_width: 640
image_height: 480
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 700., 0., 320., 0., 700., 240., 0., 0., 1. ]
D: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
"""


def tud_ground(tud: Path, out: Path) -> Path:
    """TUD-Campus's floor from its annotated people (``frog ground-plane --camera --people``)
    for an assumed 700 px focal length: the hidden real sequences come with a ground made
    from floor markers; this one has none."""
    camera, ground = out / "tud-camera.yaml", out / "tud-ground.yaml"
    camera.write_text(TUD_CAMERA)
    subprocess.run([sys.executable, "-m", "frogcli", "ground-plane", "--camera", str(camera),
                    "--people", str(tud / "gt" / "gt.txt"), "-o", str(ground), "--force"],
                   check=True, capture_output=True)
    return ground


def bench_real(out: Path, experts: str = "default") -> None:
    tud = shared_root() / "peds-seq" / "tud-campus"
    if not tud.is_dir():
        print(f"real footage: {tud} not found, skipped")
        return
    keys = ("hota", "mota", "idf1", "id_switches", "precision", "recall", "fps")
    frog_run(tud, out / "run-tud", experts, images=True)
    ground = tud_ground(tud, out)
    frog_run(tud, out / "run-tud-ground", experts, images=True, ground=ground)
    run_peer(tud, out / "peer-tud", force=True)
    print("real footage, TUD-Campus (71 frames, monocular; the ground found from its annotated "
          "people with f = 700 px assumed: it ships no calibration):")
    print("  " + " " * 28 + "  ".join(f"{k:>8s}" for k in keys))
    for name, run in (("frog run --images", out / "run-tud"),
                      ("frog run --images --ground", out / "run-tud-ground"),
                      ("OpenCV HOG + SORT", out / "peer-tud")):
        s = tracking(tud, run)
        print(f"  {name:28s}" + "  ".join(f"{float(s[k]):8.3f}" for k in keys))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--speed-frames", type=int, default=30)
    parser.add_argument("--seeds", default="11,12,13,14")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "bench-run")
    parser.add_argument("--experts", default=None,
                        help="experts file to run (default: the shipped ones, or experts "
                             "trained on generated figures without the shared data)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a key of configs/run.yaml (repeatable)")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--skip-real", action="store_true")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    people, experts = people_and_experts(args.out)
    experts = args.experts or experts
    RUN_SETS.extend(args.set)
    if not args.skip_speed:
        bench_speed(people, experts, args.out, args.speed_frames)
    if not args.skip_accuracy:
        bench_accuracy(people, experts, args.out, args.frames,
                       [int(s) for s in args.seeds.split(",")])
    if not args.skip_real:
        bench_real(args.out, experts)
    print(json.dumps({"out": str(args.out)}))


if __name__ == "__main__":
    main()

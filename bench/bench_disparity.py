"""Benchmark: frog's default disparity method against OpenCV SGBM-3way, and the ground plane.

1. Aloe (``../shared/data/stereo/aloe``) and Middlebury 2014 "Motorcycle" (reduced, as
   scikit-image bundles it: a second indoor scene we did not tune on): bad1/2/4-all,
   invalid share and seconds of each method at the same disparity range (the ground
   truth's, rounded up to 16), one OpenCV thread, runs interleaved and repeated; the time
   is the median, reported as a ratio to SGBM's in the same run (target: bad2 <= 8 % at
   <= 2x SGBM).
2. The real-time case, 1400x1024 at 128 disparities (a synthetic floor scene, exact
   disparity): ms per pair on one core for ``frog``, ``frog-fast`` (half resolution) and
   SGBM (goal: <= 150 ms).
3. Ground plane on synthetic floors with people-sized boxes, a wall, 0.3 px noise and 15 %
   holes, several poses: the worst camera-height (%) and pitch (deg) errors (targets: 1 %,
   0.2 deg), and from exact markers.

Usage: python bench/bench_disparity.py [--repeats 5] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from frogcli.evaluation.stereo import disparity_metrics, find_scene, read_ground_truth
from frogcli.geometry.disparity import DisparityConfig, compute_disparity, round_disparity_range
from frogcli.geometry.ground import GroundCamera, floor_axes, ground_from_disparity
from frogcli.geometry.ground import ground_from_markers as markers_fit
from frogcli.io.images import read_image
from frogcli.synth.ground import FloorScene, degrade, render_disparity, render_pair, true_plane


def shared_data() -> Path:
    env = os.environ.get("FROG_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def timed(methods: dict[str, DisparityConfig], left: np.ndarray, right: np.ndarray,
          repeats: int) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Median seconds per method over interleaved repeats, and each method's map."""
    times: dict[str, list[float]] = {m: [] for m in methods}
    maps: dict[str, np.ndarray] = {}
    for _ in range(repeats):
        for name, cfg in methods.items():
            start = time.perf_counter()
            maps[name] = compute_disparity(left, right, cfg)
            times[name].append(time.perf_counter() - start)
    return {m: float(np.median(t)) for m, t in times.items()}, maps


def motorcycle() -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Middlebury 2014 "Motorcycle" (reduced, with ground truth) as bundled by scikit-image."""
    try:
        from skimage import data

        left, right, disp = data.stereo_motorcycle()
    except Exception:  # not bundled in this scikit-image and no network: skip the scene
        return None
    gt = np.where(np.isfinite(disp) & (disp > 0), disp, np.inf).astype(np.float32)
    return (cv2.cvtColor(left, cv2.COLOR_RGB2BGR), cv2.cvtColor(right, cv2.COLOR_RGB2BGR), gt)


def bench_aloe(repeats: int) -> dict | None:
    scene = find_scene(shared_data() / "stereo" / "aloe")
    if scene is None:
        return None
    left, right = read_image(scene.left), read_image(scene.right)
    return bench_scene("aloe", left, right, read_ground_truth(scene, left, right), repeats)


def bench_scene(name: str, left: np.ndarray, right: np.ndarray, gt: np.ndarray,
                repeats: int) -> dict:
    n = round_disparity_range(np.max(gt[np.isfinite(gt)]))
    base = DisparityConfig(max_disparity=n)
    methods = {"frog": base, "sgbm": replace(base, method="sgbm"),
               "frog-fast": replace(base, method="frog-fast")}
    seconds, maps = timed(methods, left, right, repeats)
    rows = []
    for name in methods:
        rows.append({"method": name, **disparity_metrics(maps[name], gt),
                     "seconds": seconds[name], "ratio_to_sgbm": seconds[name] / seconds["sgbm"]})
    return {"scene": name, "size": [left.shape[1], left.shape[0]], "max_disparity": n,
            "methods": rows}


def bench_realtime(repeats: int) -> dict:
    camera = GroundCamera(700.0, 700.0, 512.0, 0.12, 1400, 1024)
    scene = FloorScene(height_m=1.2, pitch_deg=8.0)
    left, right, truth = render_pair(scene, camera, seed=0)
    base = DisparityConfig(max_disparity=128)
    methods = {"frog": base, "frog-fast": replace(base, method="frog-fast"),
               "sgbm": replace(base, method="sgbm")}
    seconds, maps = timed(methods, left, right, repeats)
    rows = []
    for name in methods:
        rows.append({"method": name, **disparity_metrics(maps[name], truth),
                     "ms": 1000 * seconds[name], "ratio_to_sgbm": seconds[name] / seconds["sgbm"]})
    return {"size": [1400, 1024], "max_disparity": 128, "methods": rows}


def bench_ground() -> dict:
    camera = GroundCamera(500.0, 320.0, 240.0, 0.12, 640, 480)
    poses = [(1.2, 10.0, 0.0), (0.8, 3.0, 2.0), (2.0, 25.0, -4.0), (1.5, 15.0, 1.0),
             (1.0, 5.0, -1.5)]
    rng = np.random.default_rng(0)
    height_err, pitch_err, roll_err, marker_err = [], [], [], []
    for h, p, r in poses:
        scene = FloorScene(height_m=h, pitch_deg=p, roll_deg=r)
        disp = degrade(render_disparity(scene, camera), 0.3, 0.15, rng)
        plane = ground_from_disparity([disp], camera)
        height_err.append(abs(plane.camera_height - h) / h * 100)
        pitch_err.append(abs(np.degrees(plane.pitch) - p))
        roll_err.append(abs(np.degrees(plane.roll) - r))
        truth = true_plane(scene, camera)
        origin, right, forward = floor_axes(truth)
        floor = np.array([(x, y) for x in (-0.5, 0.0, 0.3) for y in (2.0, 3.5, 5.0)])
        u, v = truth.project(origin + floor[:, :1] * right + floor[:, 1:] * forward)
        marked = markers_fit(np.stack([u, v], axis=1), floor, camera)
        marker_err.append(abs(marked.camera_height - h) / h * 100)
    return {"poses": len(poses), "noise_px": 0.3, "holes": 0.15,
            "max_height_error_pct": max(height_err), "max_pitch_error_deg": max(pitch_err),
            "max_roll_error_deg": max(roll_err), "markers_max_height_error_pct": max(marker_err)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    console = Console()
    moto = motorcycle()
    results = {"aloe": bench_aloe(args.repeats),
               "motorcycle": None if moto is None else bench_scene("motorcycle", *moto,
                                                                   args.repeats),
               "realtime": bench_realtime(args.repeats), "ground": bench_ground()}
    for key in ("aloe", "motorcycle"):
        aloe = results[key]
        if aloe is None:
            console.print(f"{key} not found (shared data / scikit-image): skipped")
            continue
        table = Table(title=f"{key} {aloe['size'][0]}x{aloe['size'][1]}, disparities "
                            f"[0, {aloe['max_disparity']}), 1 thread, median of "
                            f"{args.repeats}")
        for col in ("method", "bad1", "bad2", "bad4", "invalid", "avgerr px", "s", "x SGBM"):
            table.add_column(col)
        for r in aloe["methods"]:
            table.add_row(r["method"], *(f"{100 * r[k]:.1f} %" for k in
                                         ("bad1", "bad2", "bad4", "invalid")),
                          f"{r['avgerr']:.2f}", f"{r['seconds']:.3f}",
                          f"{r['ratio_to_sgbm']:.2f}")
        console.print(table)
    rt = results["realtime"]
    table = Table(title="1400x1024 at 128 disparities (synthetic floor scene), 1 thread")
    for col in ("method", "bad2", "invalid", "ms per pair", "x SGBM"):
        table.add_column(col)
    for r in rt["methods"]:
        table.add_row(r["method"], f"{100 * r['bad2']:.1f} %", f"{100 * r['invalid']:.1f} %",
                      f"{r['ms']:.0f}", f"{r['ratio_to_sgbm']:.2f}")
    console.print(table)
    g = results["ground"]
    console.print(f"ground plane, {g['poses']} synthetic poses, noise {g['noise_px']} px, "
                  f"{100 * g['holes']:.0f} % holes, people and a wall: worst height error "
                  f"{g['max_height_error_pct']:.3f} %, pitch {g['max_pitch_error_deg']:.3f}°, "
                  f"roll {g['max_roll_error_deg']:.3f}°; exact markers: "
                  f"{g['markers_max_height_error_pct']:.2e} %")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()

"""Benchmark: frog calibrate against three OpenCV recipes, on the shared calibration sets.

For each set, frog runs as a user would (`frog calibrate --board 9x6`, nothing else), and in
the same process three OpenCV recipes run on corners found the OpenCV way (the classic
detector + cornerSubPix 11x11, as in OpenCV's stereo_calib sample) and, as a second variant,
on findChessboardCornersSB corners:

  a  the stereo_calib sample: joint stereoCalibrate with an intrinsic guess
  b  calibrateCamera per camera, then stereoCalibrate with CALIB_FIX_INTRINSIC
  c  cv2.fisheye.calibrate per camera, then cv2.fisheye.stereoCalibrate

Every rms is recomputed with one formula (sqrt of the mean squared Euclidean residual over
both cameras, what cv2.stereoCalibrate reports) from the parameters each method returned;
rectified dy is the RMS of y_left - y_right of the corners after undistortion and
rectification at the same alpha for all (--alpha, default 0 as frog's default), plus dy@f,
dy rescaled to the camera's own focal length, which does not reward shrinking the image.
A recipe whose rectification is degenerate (focal length collapsed, rows squashed, corners
thrown out of the image) is shown but does not count. Times are ratios to recipe b in the
same run.

Usage: python bench/bench_calibrate.py [--sets calib-opencv calib-mynteye] [--dirs DIR ...]
                                       [--alpha 0] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from frogcli.geometry.calibration import (
    StereoFit,
    board_object_points,
    is_degenerate_projection,
    stereo_residuals,
)
from frogcli.geometry.corners import match_corner_order
from frogcli.geometry.rig import rectify_points
from frogcli.io.stereo import find_stereo_pairs

BOARD = (9, 6)
SQUARE = 0.025
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-5)
DY_LIMIT = 0.15


def shared_data() -> Path:
    env = os.environ.get("FROG_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def classic_corners(gray: np.ndarray) -> np.ndarray | None:
    """The stereo_calib sample's detection: classic detector (upscaling if needed), 11x11."""
    for scale in (1, 2):
        img = gray if scale == 1 else cv2.resize(gray, None, fx=scale, fy=scale,
                                                 interpolation=cv2.INTER_LINEAR)
        found, corners = cv2.findChessboardCorners(
            img, BOARD, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if found:
            corners = corners / scale
            cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1),
                             (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
            return corners.reshape(-1, 2).astype(np.float64)
    return None


def sb_corners(gray: np.ndarray) -> np.ndarray | None:
    found, corners = cv2.findChessboardCornersSB(
        gray, BOARD, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE
        | cv2.CALIB_CB_ACCURACY)
    return corners.reshape(-1, 2).astype(np.float64) if found else None


def detect(folder: Path, method: str) -> tuple[list[np.ndarray], list[np.ndarray], tuple]:
    detector = classic_corners if method == "classic" else sb_corners
    left, right, size = [], [], None
    for pair in find_stereo_pairs(folder).pairs:
        gl = cv2.imread(str(pair.left), cv2.IMREAD_GRAYSCALE)
        gr = cv2.imread(str(pair.right), cv2.IMREAD_GRAYSCALE)
        size = (gl.shape[1], gl.shape[0])
        cl, cr = detector(gl), detector(gr)
        if cl is None or cr is None:
            continue
        # The same 180-degree order check as frog (a 9x6 grid maps onto itself).
        cr, _ = match_corner_order(cl, cr)
        left.append(cl)
        right.append(cr)
    return left, right, size


def recipe_a(obj, left, right, size):
    o = [obj.astype(np.float32)] * len(left)
    lp = [p.astype(np.float32).reshape(-1, 1, 2) for p in left]
    rp = [p.astype(np.float32).reshape(-1, 1, 2) for p in right]
    K1 = cv2.initCameraMatrix2D(o, lp, size, 0)
    K2 = cv2.initCameraMatrix2D(o, rp, size, 0)
    flags = (cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST
             | cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_SAME_FOCAL_LENGTH
             | cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_FIX_K3 | cv2.CALIB_FIX_K4
             | cv2.CALIB_FIX_K5)
    out = cv2.stereoCalibrateExtended(o, lp, rp, K1, np.zeros(8), K2, np.zeros(8), size,
                                      None, None, flags=flags, criteria=CRITERIA)
    return "rational", out


def recipe_b(obj, left, right, size):
    o = [obj.astype(np.float32)] * len(left)
    lp = [p.astype(np.float32).reshape(-1, 1, 2) for p in left]
    rp = [p.astype(np.float32).reshape(-1, 1, 2) for p in right]
    _, K1, D1, _, _ = cv2.calibrateCamera(o, lp, size, None, None)
    _, K2, D2, _, _ = cv2.calibrateCamera(o, rp, size, None, None)
    out = cv2.stereoCalibrateExtended(o, lp, rp, K1, D1, K2, D2, size, None, None,
                                      flags=cv2.CALIB_FIX_INTRINSIC, criteria=CRITERIA)
    return "plumb_bob", out


def recipe_c(obj, left, right, size):
    o = [obj.reshape(1, -1, 3)] * len(left)
    lp = [p.reshape(1, -1, 2) for p in left]
    rp = [p.reshape(1, -1, 2) for p in right]
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    _, K1, D1, _, _ = cv2.fisheye.calibrate(o, lp, size, None, None, flags=flags,
                                            criteria=CRITERIA)
    _, K2, D2, _, _ = cv2.fisheye.calibrate(o, rp, size, None, None, flags=flags,
                                            criteria=CRITERIA)
    # Joint refinement (the stronger variant); FIX_INTRINSIC when the joint solver gives up.
    try:
        rms, K1, D1, K2, D2, R, T, rvecs, tvecs = cv2.fisheye.stereoCalibrate(
            o, lp, rp, K1, D1, K2, D2, size, flags=cv2.fisheye.CALIB_USE_INTRINSIC_GUESS
            | cv2.fisheye.CALIB_FIX_SKEW, criteria=CRITERIA)
    except cv2.error:
        rms, K1, D1, K2, D2, R, T, rvecs, tvecs = cv2.fisheye.stereoCalibrate(
            o, lp, rp, K1, D1, K2, D2, size, flags=cv2.fisheye.CALIB_FIX_INTRINSIC,
            criteria=CRITERIA)
    return "equidistant", (rms, K1, D1, K2, D2, R, T, None, None, rvecs, tvecs, None)


def evaluate(distortion, out, obj, left, right, size, alpha):
    """Uniform rms, rectified dy at ``alpha``, dy at the camera focal, degeneracy verdict."""
    _, K1, D1, K2, D2, R, T, _, _, rvecs, tvecs, _ = out
    n = {"rational": 8, "plumb_bob": 5, "equidistant": 4}[distortion]
    fit = StereoFit(distortion, K1, np.ravel(D1)[:n], K2, np.ravel(D2)[:n], R, np.ravel(T),
                    np.array([np.ravel(r) for r in rvecs]),
                    np.array([np.ravel(t) for t in tvecs]), np.zeros(0), 0.0)
    el, er = stereo_residuals(fit, obj, left, right)
    rms = float(np.sqrt((np.sum(el**2) + np.sum(er**2)) / (el.size + er.size)))
    if distortion == "equidistant":
        R1, R2, P1, P2, _ = cv2.fisheye.stereoRectify(
            K1, D1, K2, D2, size, R, T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY,
            newImageSize=size, balance=alpha, fov_scale=1.0)
        model = "fisheye"
    else:
        R1, R2, P1, P2, *_ = cv2.stereoRectify(K1, D1, K2, D2, size, R, T.reshape(3, 1),
                                               flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
        model = "pinhole"
    yl = np.concatenate([rectify_points(model, p, K1, np.ravel(D1)[:n], R1, P1) for p in left])
    yr = np.concatenate([rectify_points(model, p, K2, np.ravel(D2)[:n], R2, P2)
                         for p in right])
    dy = float(np.sqrt(np.mean((yl[:, 1] - yr[:, 1]) ** 2)))
    ratio = float(P1[0, 0] / K1[0, 0])
    raw_y = np.concatenate(left)[:, 1]
    inside = np.mean((yl[:, 0] >= 0) & (yl[:, 0] < size[0]) & (yl[:, 1] >= 0)
                     & (yl[:, 1] < size[1]))
    why = []
    if is_degenerate_projection(P1, K1):
        why.append(f"rectified focal {P1[0, 0]:.3g} px vs camera {K1[0, 0]:.0f} px")
    if np.std(yl[:, 1]) < 0.25 * np.std(raw_y):
        why.append("rows squashed together")
    if inside < 0.9:
        why.append(f"{100 * (1 - inside):.0f}% of corners leave the image")
    return {"rms": rms, "dy": dy, "dy_at_f": dy / ratio if ratio else float("inf"),
            "rectified_focal": float(P1[0, 0]), "degenerate": "; ".join(why)}


def run_frog(folder: Path, alpha: float) -> tuple[dict, float]:
    with tempfile.TemporaryDirectory() as tmp:
        rig = Path(tmp) / "rig.yaml"
        frog = Path(sys.executable).with_name("frog")
        start = time.perf_counter()
        proc = subprocess.run([str(frog), "calibrate", "--stereo-dir", str(folder), "--board",
                               "9x6", "-o", str(rig), "--json", "--alpha", str(alpha)],
                              capture_output=True, text=True,
                              check=False)
        seconds = time.perf_counter() - start
        if proc.returncode != 0:
            raise SystemExit(f"frog calibrate failed on {folder}: {proc.stderr.strip()}")
        result = json.loads(proc.stdout)
        fs = cv2.FileStorage(str(rig), cv2.FILE_STORAGE_READ)
        result["rectified_focal"] = fs.getNode("P1").mat()[0, 0]
        result["camera_focal"] = fs.getNode("K1").mat()[0, 0]
        fs.release()
    return result, seconds


def bench_set(folder: Path, console: Console, alpha: float, absolute: bool) -> dict:
    obj = board_object_points(BOARD, SQUARE)
    rows = []
    times = {}
    for corners in ("classic", "sb"):
        start = time.perf_counter()
        left, right, size = detect(folder, corners)
        detect_seconds = time.perf_counter() - start
        for name, recipe in (("a stereo_calib", recipe_a), ("b mono+FIX_INTRINSIC", recipe_b),
                             ("c fisheye", recipe_c)):
            start = time.perf_counter()
            try:
                distortion, out = recipe(obj, left, right, size)
            except cv2.error as exc:
                rows.append({"method": f"{name} [{corners}]", "pairs": len(left),
                             "failed": str(exc).strip().splitlines()[-1]})
                continue
            times[(name, corners)] = time.perf_counter() - start + detect_seconds
            rows.append({"method": f"{name} [{corners}]", "pairs": len(left),
                         **evaluate(distortion, out, obj, left, right, size, alpha)})
    frog, frog_seconds = run_frog(folder, alpha)
    ratio = frog["rectified_focal"] / frog["camera_focal"]
    frog_row = {"method": f"frog ({frog['model']}/{frog['distortion']})",
                "pairs": frog["n_views_used"], "rms": frog["rms_stereo"],
                "dy": frog["rectified_dy_rms"], "dy_at_f": frog["rectified_dy_rms"] / ratio,
                "rectified_focal": frog["rectified_focal"], "degenerate": ""}
    valid = [r for r in rows if "failed" not in r and not r["degenerate"]]
    best = {k: min(r[k] for r in valid) for k in ("rms", "dy", "dy_at_f")}
    table = Table(title=f"{folder.name}: frog calibrate vs OpenCV recipes (alpha {alpha:g})",
                  title_justify="left")
    for col in ("method", "pairs", "rms px", "dy px", "dy@f px", "P1 fx", "note"):
        table.add_column(col, justify="left" if col in ("method", "note") else "right")
    for r in [*rows, frog_row]:
        if "failed" in r:
            table.add_row(r["method"], str(r["pairs"]), "", "", "", "", f"failed: {r['failed']}")
            continue
        table.add_row(r["method"], str(r["pairs"]), f"{r['rms']:.4f}", f"{r['dy']:.4f}",
                      f"{r['dy_at_f']:.4f}", f"{r['rectified_focal']:.4g}",
                      f"degenerate, not counted: {r['degenerate']}" if r["degenerate"] else "")
    console.print(table)
    b_time = times.get(("b mono+FIX_INTRINSIC", "classic"))
    verdict = {
        "rms_no_worse_than_best_recipe": frog_row["rms"] <= best["rms"],
        "dy_no_worse_than_best_recipe": frog_row["dy"] <= best["dy"],
        "dy_at_f_no_worse_than_best_recipe": frog_row["dy_at_f"] <= best["dy_at_f"],
    }
    if absolute:
        verdict[f"dy_at_most_{DY_LIMIT}px"] = frog_row["dy"] <= DY_LIMIT
    for key, ok in verdict.items():
        console.print(f"  {'PASS' if ok else 'FAIL'}  {key}")
    console.print(f"  best recipe: rms {best['rms']:.4f}, dy {best['dy']:.4f}, "
                  f"dy@f {best['dy_at_f']:.4f}")
    if b_time:
        console.print(f"  time: frog calibrate (whole command) / recipe b [classic] (detection "
                      f"+ calibration, same run) = {frog_seconds / b_time:.1f}")
    return {"set": folder.name, "recipes": rows, "frog": frog_row, "best": best,
            "verdict": verdict, "frog_time_ratio_to_recipe_b": frog_seconds / b_time
            if b_time else None}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", nargs="*", default=["calib-opencv", "calib-mynteye"])
    parser.add_argument("--dirs", nargs="+", type=Path, default=[],
                        help="other folders of 9x6 chessboard pairs to bench the same way")
    parser.add_argument("--alpha", type=float, default=0.0,
                        help="rectification alpha for frog and the recipes alike")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    console = Console(width=150)
    root = shared_data() / "stereo"
    folders = [(d, False) for d in args.dirs]
    if root.is_dir():
        folders = [(root / name, True) for name in args.sets] + folders
    else:
        console.print(f"shared data not found at {root}: set FROG_SHARED_DATA")
    if not folders:
        return 0
    # The 0.15 px target is the issue's, for the shared sets; extra folders are compared only.
    results = [bench_set(folder, console, args.alpha, absolute) for folder, absolute in folders]
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=str))
    ok = all(all(r["verdict"].values()) for r in results)
    console.print("calibration bench: " + ("all targets met" if ok else "TARGETS MISSED"))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

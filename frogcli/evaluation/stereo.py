"""Disparity evaluation on scenes with ground truth (``stereo-disparity``).

A scene folder in Middlebury / ETH3D layout holds ``im0.png``, ``im1.png``, the ground truth
``disp0.pfm`` (or ``disp0GT.pfm``), optionally ``mask0nocc.png`` (255: not occluded) and
``calib.txt`` (``ndisp=``); the older Middlebury naming ``NAMEL.*``, ``NAMER.*``,
``NAMEGT.png`` (disparity in px, 0 = unknown) is recognised too. A folder of such folders
is evaluated scene by scene.

Metrics, over the pixels with ground truth: ``badN`` is the share whose estimate is invalid
or off by more than N px; ``avgerr`` the mean absolute error of the valid estimates;
``invalid`` the share with no estimate. With a mask, the same over non-occluded pixels
(``*_nonocc``). OpenCV SGBM always runs beside the chosen methods, in the same run, with the
same disparity range, one thread each.
"""

from __future__ import annotations

import csv
import re
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli.config import load_config
from frogcli.errors import DataError
from frogcli.evaluation.datasets import DatasetKind, EvalOptions, EvalReport
from frogcli.evaluation.plots import agg_figure
from frogcli.geometry.disparity import (
    DEFAULT_METHOD,
    METHODS,
    DisparityConfig,
    compute_disparity,
    round_disparity_range,
    with_method,
)
from frogcli.io.atomic import atomic_dir
from frogcli.io.images import is_image_path, read_image
from frogcli.io.pfm import read_pfm

KIND = "stereo-disparity"
PEER = "sgbm"
THRESHOLDS = (1, 2, 4)
_GT_PNG_SCALES = (1, 2, 3, 4, 8, 16, 256)


@dataclass(frozen=True)
class StereoScene:
    """One rectified pair with ground truth.

    Attributes
    ----------
    name : str
    left, right, gt : Path
    mask : Path or None
        Non-occlusion mask (255 = visible in both views).
    ndisp : int or None
        Disparity range from ``calib.txt``.
    """

    name: str
    left: Path
    right: Path
    gt: Path
    mask: Path | None = None
    ndisp: int | None = None


def _ndisp(calib: Path) -> int | None:
    if not calib.is_file():
        return None
    match = re.search(r"(?m)^\s*ndisp\s*=\s*(\d+)", calib.read_text(errors="replace"))
    return int(match.group(1)) if match else None


def find_scene(folder: Path) -> StereoScene | None:
    """The scene in ``folder``, or ``None`` when it is not a scene folder."""
    folder = Path(folder)
    if not folder.is_dir():
        return None
    mask = folder / "mask0nocc.png"
    mask_path = mask if mask.is_file() else None
    if (folder / "im0.png").is_file() and (folder / "im1.png").is_file():
        for gt in ("disp0.pfm", "disp0GT.pfm"):
            if (folder / gt).is_file():
                return StereoScene(folder.name, folder / "im0.png", folder / "im1.png",
                                   folder / gt, mask_path, _ndisp(folder / "calib.txt"))
        return None
    for gt in sorted(folder.glob("*GT.png")):
        prefix = gt.name[:-len("GT.png")]
        lefts = [p for p in folder.glob(f"{prefix}L.*") if is_image_path(p)]
        rights = [p for p in folder.glob(f"{prefix}R.*") if is_image_path(p)]
        if lefts and rights:
            return StereoScene(prefix or folder.name, sorted(lefts)[0], sorted(rights)[0], gt,
                               mask_path, _ndisp(folder / "calib.txt"))
    return None


def find_scenes(path: Path) -> list[StereoScene]:
    """The scene at ``path``, or the scenes of its subfolders (sorted by name)."""
    scene = find_scene(path)
    if scene is not None:
        return [scene]
    if not Path(path).is_dir():
        return []
    return [s for s in (find_scene(p) for p in sorted(Path(path).iterdir())) if s is not None]


def _recognise(path: Path) -> bool:
    return bool(find_scenes(path))


def read_ground_truth(scene: StereoScene, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Ground-truth disparity (px, float32, ``inf`` where unknown) of a scene.

    A PNG ground truth may store the disparity times a factor (Middlebury's reduced sizes:
    2 or 3, KITTI: 256); the factor whose disparities best map the left image onto the right
    is used.
    """
    if scene.gt.suffix.lower() == ".pfm":
        gt = read_pfm(scene.gt)
        if gt.ndim == 3:
            gt = gt[..., 0]
        gt = gt.astype(np.float32)
        gt[~np.isfinite(gt) | (gt <= 0)] = np.inf
    else:
        raw = cv2.imread(str(scene.gt), cv2.IMREAD_ANYDEPTH)
        if raw is None:
            raise DataError(f"ground truth {scene.gt} could not be decoded: re-copy it")
        values = raw.astype(np.float32)
        gt = np.where(values > 0, values, np.inf).astype(np.float32)
        gt /= _png_scale(gt, left, right)
    if gt.shape != left.shape[:2]:
        raise DataError(f"ground truth {scene.gt} is {gt.shape[1]}x{gt.shape[0]} but "
                        f"{scene.left} is {left.shape[1]}x{left.shape[0]}: use the ground "
                        "truth of this image size")
    return gt


def _png_scale(gt: np.ndarray, left: np.ndarray, right: np.ndarray) -> float:
    gray_l = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY).astype(np.float32)
    gray_r = cv2.cvtColor(right, cv2.COLOR_BGR2GRAY).astype(np.float32)
    ys, xs = np.nonzero(np.isfinite(gt))
    if ys.size == 0:
        raise DataError("ground truth has no valid pixel: check the file")
    rng = np.random.default_rng(0)
    pick = rng.choice(ys.size, size=min(ys.size, 20000), replace=False)
    ys, xs = ys[pick], xs[pick]
    best, best_err = 1.0, np.inf
    for scale in _GT_PNG_SCALES:
        xr = np.rint(xs - gt[ys, xs] / scale).astype(int)
        ok = xr >= 0
        if ok.sum() < 0.5 * ys.size:
            continue
        err = float(np.mean(np.abs(gray_l[ys[ok], xs[ok]] - gray_r[ys[ok], xr[ok]])))
        if err < best_err:
            best, best_err = float(scale), err
    return best


def disparity_metrics(estimate: np.ndarray, gt: np.ndarray,
                      region: np.ndarray | None = None) -> dict[str, float]:
    """bad1, bad2, bad4, avgerr and invalid of an estimate against the ground truth.

    Parameters
    ----------
    estimate, gt : (H, W) float
        px, non-finite where invalid / unknown.
    region : (H, W) bool, optional
        Only these pixels (e.g. non-occluded).

    Returns
    -------
    dict with shares in [0, 1] and ``avgerr`` in px (NaN when no estimate is valid).
    """
    known = np.isfinite(gt)
    if region is not None:
        known &= region
    n = int(known.sum())
    if n == 0:
        raise DataError("no ground-truth pixel to evaluate: check the ground truth and mask")
    est = estimate[known]
    ref = gt[known]
    valid = np.isfinite(est)
    err = np.where(valid, np.abs(est - ref), np.inf)
    out = {f"bad{t}": float(np.count_nonzero(err > t) / n) for t in THRESHOLDS}
    out["avgerr"] = float(err[valid].mean()) if valid.any() else float("nan")
    out["invalid"] = float(np.count_nonzero(~valid) / n)
    return out


def _methods(options: EvalOptions) -> list[str]:
    chosen = list(options.extra.get("methods") or [DEFAULT_METHOD])
    unknown = [m for m in chosen if m not in METHODS]
    if unknown:
        raise DataError(f"--method {unknown[0]!r} is not a disparity method: use "
                        f"{', '.join(METHODS)}")
    if PEER not in chosen:
        chosen.append(PEER)
    return list(dict.fromkeys(chosen))


def evaluate_scene(scene: StereoScene, methods: list[str], config: DisparityConfig,
                   max_disparity: int | None = None, threads: int = 1
                   ) -> tuple[dict, dict[str, np.ndarray], np.ndarray]:
    """Run ``methods`` on one scene and score them.

    Parameters
    ----------
    scene : StereoScene
    methods : list of str
    config : DisparityConfig
        Parameters of the methods (its ``max_disparity`` is replaced).
    max_disparity : int, optional
        Range; default ``ndisp`` of ``calib.txt``, else the ground truth's maximum, rounded up
        to a multiple of 16.
    threads : int
        OpenCV threads while matching (1: the single-core comparison).

    Returns
    -------
    summary : dict
        ``{"scene", "default_method", "max_disparity", "methods": [...]}``.
    estimates : dict of (H, W) float32
    gt : (H, W) float32
    """
    left, right = read_image(scene.left), read_image(scene.right)
    if left.shape != right.shape:
        raise DataError(f"{scene.left} and {scene.right} differ in size: a scene needs a "
                        "rectified pair of one size")
    gt = read_ground_truth(scene, left, right)
    nonocc = None
    if scene.mask is not None:
        mask = read_image(scene.mask, gray=True)
        if mask.shape != gt.shape:
            raise DataError(f"mask {scene.mask} is not the size of {scene.left}")
        nonocc = mask == 255
    if max_disparity is None:
        max_disparity = scene.ndisp or int(np.ceil(np.max(gt[np.isfinite(gt)])))
    max_disparity = round_disparity_range(max_disparity)
    rows = []
    estimates: dict[str, np.ndarray] = {}
    previous = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        for method in methods:
            cfg = with_method(config, method, max_disparity)
            # A small warm-up so that no method pays the first call's set-up in its time.
            crop = (slice(0, min(64, left.shape[0])), slice(0, min(left.shape[1],
                                                                   max_disparity + 64)))
            compute_disparity(left[crop], right[crop], cfg)
            start = time.perf_counter()
            estimate = compute_disparity(left, right, cfg)
            seconds = time.perf_counter() - start
            estimates[method] = estimate
            row = {"method": method, **disparity_metrics(estimate, gt), "seconds": seconds}
            if nonocc is not None:
                row.update({f"{k}_nonocc": v for k, v in
                            disparity_metrics(estimate, gt, nonocc).items()})
            rows.append(row)
    finally:
        cv2.setNumThreads(previous)
    summary = {"scene": scene.name, "default_method": DEFAULT_METHOD,
               "max_disparity": max_disparity, "methods": rows}
    return summary, estimates, gt


def error_figure(path: Path, scene: str, estimates: dict[str, np.ndarray], gt: np.ndarray,
                 summary: dict) -> None:
    """PNG with, per method, the disparity and its error map (bad2 pixels in red)."""
    known = np.isfinite(gt)
    top = float(np.max(gt[known]))
    gt_or_zero = np.where(known, gt, 0)
    fig = agg_figure((9, 3.6 * len(estimates)))
    axes = fig.subplots(len(estimates), 2, squeeze=False)
    by_method = {r["method"]: r for r in summary["methods"]}
    for (method, est), (ax_d, ax_e) in zip(estimates.items(), axes, strict=True):
        shown = np.where(np.isfinite(est), est, np.nan)
        ax_d.imshow(shown, cmap="turbo", vmin=0, vmax=top)
        ax_d.set_title(f"{method}: disparity (px)")
        finite = np.isfinite(est)
        abs_err = np.abs(np.where(finite, est, 0) - gt_or_zero)
        err = np.where(known & finite, abs_err, np.nan)
        bad = known & ~(finite & (abs_err <= 2))
        ax_e.imshow(np.minimum(err, 8), cmap="gray_r", vmin=0, vmax=8)
        overlay = np.zeros((*gt.shape, 4), np.float32)
        overlay[bad] = (1.0, 0.0, 0.0, 0.6)
        ax_e.imshow(overlay)
        r = by_method[method]
        ax_e.set_title(f"bad2 {100 * r['bad2']:.1f} %, invalid {100 * r['invalid']:.1f} %, "
                       f"{r['seconds']:.2f} s")
        for ax in (ax_d, ax_e):
            ax.set_axis_off()
    fig.suptitle(f"{scene}: red = invalid or off by > 2 px")
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def _rows(summary: dict) -> list[tuple[str, str]]:
    rows = []
    for r in summary["methods"]:
        text = (f"bad1 {100 * r['bad1']:.1f} %  bad2 {100 * r['bad2']:.1f} %  "
                f"bad4 {100 * r['bad4']:.1f} %  avgerr {r['avgerr']:.2f} px  "
                f"invalid {100 * r['invalid']:.1f} %  {r['seconds']:.2f} s")
        if "bad2_nonocc" in r:
            text += f"  (non-occluded bad2 {100 * r['bad2_nonocc']:.1f} %)"
        rows.append((f"{summary['scene']} {r['method']}", text))
    return rows


def evaluate_stereo(path: Path, options: EvalOptions) -> EvalReport:
    """Evaluate the disparity methods on a scene folder or a folder of scenes."""
    scenes = find_scenes(path)
    if not scenes:
        raise DataError(f"{path} holds no stereo scene: expected im0.png, im1.png and "
                        "disp0.pfm (or NAMEL.*, NAMER.*, NAMEGT.png), or folders of them")
    methods = _methods(options)
    config = load_config(DisparityConfig, "disparity")
    max_disparity = options.extra.get("max_disparity")
    summaries, files, rows = [], [], []
    results = []
    for scene in scenes:
        summary, estimates, gt = evaluate_scene(scene, methods, config, max_disparity)
        summaries.append(summary)
        rows += _rows(summary)
        results.append((scene, summary, estimates, gt))
    if options.output is not None:
        with atomic_dir(options.output, options.force) as tmp:
            for scene, summary, estimates, gt in results:
                name = f"{scene.name}-errors.png"
                error_figure(tmp / name, scene.name, estimates, gt, summary)
                files.append(options.output / name)
            with open(tmp / "metrics.csv", "w", newline="") as fh:
                keys = sorted({k for s in summaries for r in s["methods"] for k in r})
                keys = ["method", *[k for k in keys if k != "method"]]
                writer = csv.DictWriter(fh, ["scene", *keys])
                writer.writeheader()
                for s in summaries:
                    for r in s["methods"]:
                        writer.writerow({"scene": s["scene"], **r})
            files.append(options.output / "metrics.csv")
    summary_out: dict | list = summaries[0] if len(scenes) == 1 and find_scene(path) else \
        summaries
    return EvalReport(KIND, str(path), summary_out, rows, files)


DATASET_KIND = DatasetKind(
    KIND, "stereo scenes with ground-truth disparity (im0.png, im1.png, disp0.pfm, optional "
    "calib.txt and mask0nocc.png; or NAMEL.*, NAMER.*, NAMEGT.png), or a folder of them",
    _recognise, evaluate_stereo)

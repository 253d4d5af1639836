"""``frog eval`` kinds of the orientation experts.

- ``person-windows``: a folder of person windows (1:2 windows or INRIA 96×160 crops) with
  ``--negatives`` person-free images (repeatable: each folder alone, then all pooled): miss
  rate vs FPPW (PNG, CSV), AUC, miss rate at FPPW 1e-2 and 1e-3, side by side with OpenCV's
  Daimler detector on the same windows.
- ``orientation-labels``: a folder with an orientation ``labels.csv``: mean absolute angular
  error of the ML orientation, 4- and 8-class accuracy, confusion matrix image.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from frogcli.errors import DataError
from frogcli.evaluation.datasets import DatasetKind, EvalOptions, EvalReport
from frogcli.evaluation.detection import MissRateCurve, daimler_scores, miss_rate_curve
from frogcli.evaluation.orientation import OrientationScores, orientation_scores
from frogcli.evaluation.plots import agg_figure
from frogcli.features.hog import HogFeatures, HogParams, to_model_window
from frogcli.features.windows import sample_windows
from frogcli.io.atomic import atomic_dir
from frogcli.io.images import is_image_path, read_image
from frogcli.io.peds import LABELS_FILE, list_images, read_negative_images, read_orientation_crops
from frogcli.models.experts import OrientationExperts

WINDOWS_KIND = "person-windows"
ORIENTATION_KIND = "orientation-labels"
DEFAULT_NEGATIVE_WINDOWS = 50000
_ASPECTS = (0.5, 0.6)  # 1:2 windows, INRIA 96:160 crops


def _recognise_orientation(path: Path) -> bool:
    labels = path / LABELS_FILE
    if not labels.is_file():
        return False
    with open(labels, encoding="utf-8", errors="replace") as fh:
        header = fh.readline()
    return "orientation_deg" in header and "file" in header


def _recognise_windows(path: Path) -> bool:
    if not path.is_dir() or (path / LABELS_FILE).exists():
        return False
    files = sorted(p for p in path.iterdir() if p.is_file())
    images = [p for p in files if is_image_path(p)]
    if not images or len(images) < len(files) // 2:
        return False
    import cv2

    for p in images[:5]:
        image = cv2.imread(str(p), cv2.IMREAD_REDUCED_GRAYSCALE_2)
        if image is None:
            return False
        h, w = image.shape[:2]
        if min(abs(w / h - a) for a in _ASPECTS) > 0.05:
            return False
    return True


def _load_experts(options: EvalOptions, path: Path) -> OrientationExperts:
    name = options.extra.get("experts")
    if not name:
        raise DataError(f"{path} is a folder of person windows: pass --experts experts.h5 "
                        "(or --experts default)")
    return OrientationExperts.load(name)


def evaluate_windows(model: OrientationExperts, positives: np.ndarray,
                     negatives: np.ndarray) -> tuple[MissRateCurve, MissRateCurve | None]:
    """Miss rate vs FPPW of ``model`` and of OpenCV's Daimler detector on the same windows.

    Parameters
    ----------
    positives, negatives : (N, H, W, 3) uint8
        Model-size windows.

    Returns
    -------
    ours, daimler : MissRateCurve (daimler ``None`` when the window is not 48×96)
    """
    ours = miss_rate_curve(model.person_probability(positives),
                           model.person_probability(negatives))
    if (model.window.width, model.window.height) != (48, 96):
        return ours, None
    daimler = HogFeatures(model.window, HogParams())
    peer = miss_rate_curve(daimler_scores(daimler.compute(positives)),
                           daimler_scores(daimler.compute(negatives)))
    return ours, peer


def _evaluate_windows(path: Path, options: EvalOptions) -> EvalReport:
    negatives = options.extra.get("negatives")
    if not negatives:
        raise DataError(f"{path} is a folder of person windows: pass --negatives DIR of "
                        "person-free images to sample negative windows from")
    folders = [Path(n) for n in (negatives if isinstance(negatives, list | tuple)
                                 else [negatives])]
    model = _load_experts(options, path)
    files = list_images(path)
    pos = np.stack([to_model_window(read_image(p), model.window, name=str(p)) for p in files])
    seed = int(options.extra.get("seed") or 0)
    # every folder its own DEFAULT_NEGATIVE_WINDOWS windows; the pooled curve is all of them
    neg, counts = [], []
    for k, folder in enumerate(folders):
        images, _ = read_negative_images(folder)
        neg.append(sample_windows(images, DEFAULT_NEGATIVE_WINDOWS, model.window,
                                  np.random.default_rng(seed + k)))
        counts.append(len(images))
    ours, peer = evaluate_windows(model, pos, np.concatenate(neg))
    summary: dict = {"kind": WINDOWS_KIND, "dataset": str(path),
                     "negatives": str(folders[0]) if len(folders) == 1
                     else [str(f) for f in folders],
                     "experts": str(options.extra.get("experts")), "n_positives": len(pos),
                     "n_negatives": sum(len(n) for n in neg), "seed": seed,
                     **_curve_summary(ours, peer)}
    rows = [("dataset", str(path)),
            ("windows", f"{len(pos)} people, {summary['n_negatives']} negative windows from "
                        f"{sum(counts)} images")]
    curves = {"all": (ours, peer)}
    if len(folders) > 1:
        summary["sources"] = {}
        for folder, windows, count in zip(folders, neg, counts, strict=True):
            one = evaluate_windows(model, pos, windows)
            curves[folder.name] = one
            summary["sources"][folder.name] = {"negatives": str(folder), "images": count,
                                               "n_negatives": len(windows),
                                               **_curve_summary(*one)}
            rows += _curve_rows(f"{folder.name}: ", *one)
        rows.append(("pooled", f"{len(folders)} folders"))
    rows += _curve_rows("", ours, peer)
    written: list[Path] = []
    if options.output is not None:
        with atomic_dir(options.output, options.force) as tmp:
            _write_curves_csv(tmp / "miss_rate_fppw.csv", curves)
            _plot_curves(tmp / "miss_rate_fppw.png", ours, peer)
        written = [options.output / "miss_rate_fppw.csv", options.output / "miss_rate_fppw.png"]
    return EvalReport(WINDOWS_KIND, str(path), summary, rows, written)


def _curve_summary(ours: MissRateCurve, peer: MissRateCurve | None) -> dict[str, float]:
    out = {"miss_rate_fppw_1e-2": ours.miss_at(1e-2), "miss_rate_fppw_1e-3": ours.miss_at(1e-3),
           "auc": ours.auc()}
    if peer is not None:
        out.update({"daimler_miss_rate_fppw_1e-2": peer.miss_at(1e-2),
                    "daimler_miss_rate_fppw_1e-3": peer.miss_at(1e-3),
                    "daimler_auc": peer.auc()})
    return out


def _curve_rows(prefix: str, ours: MissRateCurve, peer: MissRateCurve | None
                ) -> list[tuple[str, str]]:
    return [(f"{prefix}miss rate @ FPPW 1e-3", _pct(ours.miss_at(1e-3),
                                                     peer and peer.miss_at(1e-3))),
            (f"{prefix}miss rate @ FPPW 1e-2", _pct(ours.miss_at(1e-2),
                                                     peer and peer.miss_at(1e-2))),
            (f"{prefix}AUC (1e-4..1e-1)", f"{ours.auc():.4f}"
                                          + (f" (Daimler {peer.auc():.4f})" if peer else ""))]


def _pct(ours: float, peer: float | None) -> str:
    return f"{100 * ours:.2f} %" + (f" (OpenCV Daimler {100 * peer:.2f} %)" if peer is not None
                                    else "")


def _write_curves_csv(path: Path, curves: dict[str, tuple[MissRateCurve,
                                                         MissRateCurve | None]]) -> None:
    """One row per curve point: the negatives (``all``: pooled, else a folder's name), the
    method, threshold, FPPW and miss rate."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["method", "threshold", "fppw", "miss_rate", "negatives"])
        for source, (ours, peer) in curves.items():
            for name, curve in (("experts", ours), ("opencv-daimler", peer)):
                if curve is None:
                    continue
                for t, f, m in zip(curve.thresholds, curve.fppw, curve.miss_rate,
                                   strict=True):
                    writer.writerow([name, f"{t:.6g}", f"{f:.6g}", f"{m:.6g}", source])


def _plot_curves(path: Path, ours: MissRateCurve, peer: MissRateCurve | None) -> None:
    fig = agg_figure((5.5, 4.5), dpi=110)
    ax = fig.subplots()
    for name, curve in (("orientation experts", ours), ("OpenCV Daimler HOG", peer)):
        if curve is None:
            continue
        keep = curve.fppw > 0
        ax.step(curve.fppw[keep], curve.miss_rate[keep], where="post",
                label=f"{name} ({100 * curve.miss_at(1e-3):.1f} % @ 1e-3)")
    ax.set_xscale("log")
    ax.set_xlim(1e-5, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("false positives per window (FPPW)")
    ax.set_ylabel("miss rate")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path)


def _evaluate_orientation(path: Path, options: EvalOptions) -> EvalReport:
    model = _load_experts(options, path)
    crops = read_orientation_crops(path, model.window, tight=True, detail=model.term_detail_)
    out = model.predict(crops.windows, detail=crops.detail)
    scores = orientation_scores(out.orientation_deg, crops.angles_deg)
    summary = {"kind": ORIENTATION_KIND, "dataset": str(path),
               "experts": str(options.extra.get("experts")), **scores.to_dict(),
               "confusion8": scores.confusion8.tolist()}
    written: list[Path] = []
    if options.output is not None:
        with atomic_dir(options.output, options.force) as tmp:
            with open(tmp / "orientation.csv", "w", newline="", encoding="utf-8") as fh:
                writer = csv.writer(fh)
                writer.writerow(["file", "label_deg", "predicted_deg", "error_deg",
                                 "person_probability", "w_front", "w_right", "w_back", "w_left"])
                err = np.abs((out.orientation_deg - crops.angles_deg + 180) % 360 - 180)
                for i, name in enumerate(crops.names):
                    writer.writerow([name, f"{crops.angles_deg[i]:g}",
                                     f"{out.orientation_deg[i]:g}", f"{err[i]:g}",
                                     f"{out.person_probability[i]:.4f}",
                                     *(f"{w:.4f}" for w in out.weights[i])])
            _plot_confusion(tmp / "confusion.png", scores)
        written = [options.output / "orientation.csv", options.output / "confusion.png"]
    rows = [("dataset", str(path)), ("crops", f"{scores.n} ({scores.n_cardinal} at 0/90/180/270)"),
            ("mean abs. error", f"{scores.mae_deg:.1f}°"),
            ("4-class accuracy", f"{100 * scores.accuracy4:.1f} %"),
            ("8-class accuracy", f"{100 * scores.accuracy8:.1f} %")]
    return EvalReport(ORIENTATION_KIND, str(path), summary, rows, written)


def _plot_confusion(path: Path, scores: OrientationScores) -> None:
    m = scores.confusion8
    fig = agg_figure((5, 4.5), dpi=110)
    ax = fig.subplots()
    ax.imshow(m / np.maximum(m.sum(axis=1, keepdims=True), 1), cmap="Blues", vmin=0, vmax=1)
    ticks = [f"{45 * k}" for k in range(8)]
    ax.set_xticks(range(8), ticks)
    ax.set_yticks(range(8), ticks)
    for i in range(8):
        for j in range(8):
            if m[i, j]:
                ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=8)
    ax.set_xlabel("predicted orientation (deg)")
    ax.set_ylabel("labelled orientation (deg)")
    ax.set_title(f"MAE {scores.mae_deg:.1f}°, 4-class {100 * scores.accuracy4:.1f} %")
    fig.tight_layout()
    fig.savefig(path)


ORIENTATION_DATASET_KIND = DatasetKind(
    name=ORIENTATION_KIND,
    description="person crops with an orientation labels.csv (file, orientation_deg), "
                "checked against --experts",
    recognise=_recognise_orientation,
    evaluate=_evaluate_orientation,
)
WINDOWS_DATASET_KIND = DatasetKind(
    name=WINDOWS_KIND,
    description="person windows (1:2, or INRIA 96x160 crops) with --negatives DIR of "
                "person-free images, checked against --experts",
    recognise=_recognise_windows,
    evaluate=_evaluate_windows,
)

"""Landmark fitting on annotated faces (``face-landmarks``): NME, CED, AUC, failure rate, speed.

The error of one face is the mean distance of the scored landmarks (68, 66 or 49) to the
ground truth divided by a normalising distance of the ground truth:

- ``inter-ocular``: outer eye corners (36, 45), the 300-W convention;
- ``inter-pupil``: the eye centres (means of 36–41 and 42–47);
- ``diagonal``: the diagonal of the tight landmark box.

The cumulative error distribution (CED) is the share of faces with an error at most ``e``;
its area up to ``0.08`` divided by ``0.08`` is the AUC (1 = every face perfect), and the
failure rate is the share above ``0.08``. With ``--init detector``, a face the detector
misses is a failure with an infinite error: it is counted, never dropped.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from frogcli.errors import ConfigError, DataError
from frogcli.evaluation.datasets import DatasetKind, EvalOptions, EvalReport
from frogcli.evaluation.plots import agg_figure
from frogcli.io.atomic import atomic_dir, check_dir_writable
from frogcli.io.images import is_image_path, read_image
from frogcli.io.landmarks import (
    FaceRecord,
    find_landmark_file,
    is_landmark_xml,
    landmark_box,
    load_face_set,
    select_points,
)
from frogcli.models.face_detector import match_detection
from frogcli.pipelines.faces import fit_detected

KIND = "face-landmarks"
NORMS = ("inter-ocular", "inter-pupil", "diagonal")
FITTER_NAMES = ("drmf", "rlms", "mean-shape")
INITS = ("gt-box", "detector")
#: The error up to which the CED's area is taken and above which a face is a failure.
FAILURE_THRESHOLD = 0.08


class FaceFitter(Protocol):
    """What the evaluation needs of a model: ``DRMF`` satisfies it."""

    detector: Any

    def fit(self, image: np.ndarray, box: Sequence[float], fitter: str = "drmf") -> Any:
        """Return an object with ``points`` (68, 2), ``view``, ``score``, ``pose_deg``."""


# ----------------------------------------------------------------------------------- metrics
def normalising_distance(gt: np.ndarray, norm: str) -> np.ndarray:
    """The normalising distance of ground-truth shapes.

    Parameters
    ----------
    gt : (68, 2) or (M, 68, 2) float
        Ground-truth landmarks, pixels.
    norm : {"inter-ocular", "inter-pupil", "diagonal"}

    Returns
    -------
    d : float or (M,) float
        Pixels.
    """
    gt = np.asarray(gt, dtype=np.float64)
    if norm == "inter-ocular":
        return np.linalg.norm(gt[..., 36, :] - gt[..., 45, :], axis=-1)
    if norm == "inter-pupil":
        left = gt[..., 36:42, :].mean(axis=-2)
        right = gt[..., 42:48, :].mean(axis=-2)
        return np.linalg.norm(left - right, axis=-1)
    if norm == "diagonal":
        size = gt.max(axis=-2) - gt.min(axis=-2)
        return np.linalg.norm(size, axis=-1)
    raise ConfigError(f"--norm {norm!r}: choose one of {', '.join(NORMS)}")


def nme(pred: np.ndarray, gt: np.ndarray, norm: str = "inter-ocular",
        n_points: int = 68) -> np.ndarray:
    """Normalised mean error of fitted shapes.

    Parameters
    ----------
    pred, gt : (68, 2) or (M, 68, 2) float
        Fitted and true landmarks, pixels; a fitted shape with NaN (no fit, e.g. a detector
        miss) has an infinite error.
    norm : {"inter-ocular", "inter-pupil", "diagonal"}
    n_points : {68, 66, 49}
        Landmarks scored; the normalising distance always uses all 68 true points.

    Returns
    -------
    error : float or (M,) float
        Fractions of the normalising distance (0.055 = 5.5 %).
    """
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    dist = np.linalg.norm(select_points(pred, n_points) - select_points(gt, n_points), axis=-1)
    error = dist.mean(axis=-1) / normalising_distance(gt, norm)
    return np.where(np.isnan(error), np.inf, error)


def auc(errors: np.ndarray, threshold: float = FAILURE_THRESHOLD) -> float:
    """Area under the CED from 0 to ``threshold``, divided by ``threshold`` (in [0, 1]).

    Exact for the step-function CED: each face adds ``max(0, 1 - e / threshold)``.
    """
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        return float("nan")
    return float(np.mean(np.clip(1.0 - e / threshold, 0.0, 1.0)))


def failure_rate(errors: np.ndarray, threshold: float = FAILURE_THRESHOLD) -> float:
    """The share of faces with an error above ``threshold`` (misses included)."""
    e = np.asarray(errors, dtype=np.float64)
    return float(np.mean(e > threshold)) if e.size else float("nan")


def ced_curve(errors: np.ndarray, threshold: float = FAILURE_THRESHOLD,
              n_steps: int = 161) -> tuple[np.ndarray, np.ndarray]:
    """The cumulative error distribution on a grid.

    Returns
    -------
    grid : (n_steps,) float
        Errors from 0 to ``threshold``.
    share : (n_steps,) float
        Share of faces with an error at most each grid value.
    """
    e = np.sort(np.asarray(errors, dtype=np.float64))
    grid = np.linspace(0.0, threshold, n_steps)
    share = np.searchsorted(e, grid, side="right") / max(len(e), 1)
    return grid, share


# -------------------------------------------------------------------------------- evaluation
@dataclass
class FitterScores:
    """Per-face results of one fitter.

    Attributes
    ----------
    fitter : str
    errors : (N,) float
        NME per face (``inf`` for a detector miss).
    ms : (N,) float
        Fitting time per face (all its fits, re-fits included), milliseconds (NaN for a
        miss).
    views : list of str
    points : (N, 68, 2) float
        Fitted shapes (NaN for a miss).
    """

    fitter: str
    errors: np.ndarray
    ms: np.ndarray
    views: list[str]
    points: np.ndarray

    def summary(self) -> dict[str, Any]:
        """The JSON numbers of this fitter."""
        fitted = np.isfinite(self.errors)
        median = float(np.median(self.errors)) if len(self.errors) else float("inf")
        return {
            "fitter": self.fitter,
            "nme_mean": float(self.errors[fitted].mean()) if fitted.any() else None,
            # None when half the faces or more were missed (JSON has no infinity).
            "nme_median": median if np.isfinite(median) else None,
            "auc": auc(self.errors),
            "failure_rate": failure_rate(self.errors),
            "ms_per_face": float(np.nanmean(self.ms)) if fitted.any() else None,
            "n_failures": int(np.sum(self.errors > FAILURE_THRESHOLD)),
        }


@dataclass
class FaceEvaluation:
    """The outcome of fitting a face set with several fitters.

    Attributes
    ----------
    records : list of FaceRecord
    norm, n_points, init : str, int, str
    detected : (N,) bool
        Whether each face had an initial box (always true with ``gt-box``).
    detect_ms : float
        Mean detector time per image (NaN with ``gt-box``).
    scores : list of FitterScores
    seconds : float
        Wall time of the whole evaluation (reading images included).
    """

    records: list[FaceRecord]
    norm: str
    n_points: int
    init: str
    detected: np.ndarray
    detect_ms: float
    scores: list[FitterScores] = field(default_factory=list)
    seconds: float = 0.0
    refits: int = 0

    def rescored(self, norm: str, n_points: int) -> FaceEvaluation:
        """The same fits scored with another normalisation or point set (no refitting)."""
        check_options([s.fitter for s in self.scores], self.init, norm, n_points)
        gt = np.stack([r.points for r in self.records])
        scores = [FitterScores(s.fitter, nme(s.points, gt, norm, n_points), s.ms, s.views,
                               s.points) for s in self.scores]
        return FaceEvaluation(self.records, norm, n_points, self.init, self.detected,
                              self.detect_ms, scores, self.seconds, self.refits)

    def summary(self) -> dict[str, Any]:
        """``{"norm", "points", "n_faces", "fitters": [...]}`` plus init, misses, time."""
        return {
            "norm": self.norm, "points": self.n_points, "n_faces": len(self.records),
            "fitters": [s.summary() for s in self.scores],
            "init": self.init,
            "n_detector_misses": int(np.sum(~self.detected)),
            "detect_ms_per_image": None if np.isnan(self.detect_ms) else self.detect_ms,
            "detector_refits": self.refits,
            "seconds": self.seconds,
        }


def check_options(fitters: Sequence[str], init: str, norm: str, n_points: int) -> None:
    """Raise :class:`ConfigError` naming the option and the allowed values."""
    for name in fitters:
        if name not in FITTER_NAMES:
            raise ConfigError(f"--fitter {name!r}: choose from {', '.join(FITTER_NAMES)}")
    if not fitters:
        raise ConfigError("--fitter: give at least one of " + ", ".join(FITTER_NAMES))
    if init not in INITS:
        raise ConfigError(f"--init {init!r}: choose {' or '.join(INITS)}")
    if norm not in NORMS:
        raise ConfigError(f"--norm {norm!r}: choose one of {', '.join(NORMS)}")
    if n_points not in (68, 66, 49):
        raise ConfigError(f"--points {n_points}: choose 68, 66 or 49")


def evaluate_faces(model: FaceFitter, records: Sequence[FaceRecord],
                   fitters: Sequence[str] = ("drmf",), init: str = "gt-box",
                   norm: str = "inter-ocular", n_points: int = 68, refits: int = 1,
                   progress: Callable[[int, int], None] | None = None) -> FaceEvaluation:
    """Fit every face with every fitter and score it.

    Parameters
    ----------
    model : FaceFitter
        E.g. a loaded ``DRMF``; ``model.detector`` is used with ``init="detector"``.
    records : sequence of FaceRecord
    fitters : sequence of {"drmf", "rlms", "mean-shape"}
    init : {"gt-box", "detector"}
        Start from the tight box of the true landmarks, or from the detection that overlaps
        it (IoU >= 0.3); a face without one is a failure.
    norm : {"inter-ocular", "inter-pupil", "diagonal"}
    n_points : {68, 66, 49}
    refits : int
        With ``init="detector"``: re-fits from the box of the fitted points, as ``frog fit``
        does (see :func:`frogcli.pipelines.faces.fit_detected`).
    progress : callable(done, total), optional

    Returns
    -------
    FaceEvaluation

    Raises
    ------
    ConfigError
        Unknown fitter, init, norm or point count; ``init="detector"`` with a model that has
        no detector.
    DataError
        No faces, or an unreadable image.
    """
    check_options(fitters, init, norm, n_points)
    records = list(records)
    if not records:
        raise DataError("no annotated faces to evaluate (images with .pts/.ljson beside "
                        "them, or dlib XML with parts)")
    if init == "detector" and getattr(model, "detector", None) is None:
        raise ConfigError("--init detector: the model has no face detector; use --init "
                          "gt-box or train with detector.enabled: true")
    started = time.perf_counter()
    report = progress or (lambda done, total: None)
    n = len(records)
    gt = np.stack([r.points for r in records])
    boxes = np.full((n, 4), np.nan)
    detect_seconds, n_images = 0.0, 0
    points = {f: np.full((n, 68, 2), np.nan) for f in fitters}
    ms = {f: np.full(n, np.nan) for f in fitters}
    views: dict[str, list[str]] = {f: [""] * n for f in fitters}
    image_path: Path | None = None
    image = detections = None
    for i, rec in enumerate(records):
        if rec.image_path != image_path:
            image_path = rec.image_path
            image = read_image(image_path)
            if init == "detector":
                t0 = time.perf_counter()
                detections = model.detector.detect(image)
                detect_seconds += time.perf_counter() - t0
                n_images += 1
        if init == "gt-box":
            boxes[i] = landmark_box(rec.points)
        else:
            j = match_detection(detections, landmark_box(rec.points))
            if j is not None:
                boxes[i] = detections[j]
        if np.isfinite(boxes[i]).all():
            for f in fitters:
                t0 = time.perf_counter()
                result = model.fit(image, tuple(boxes[i]), fitter=f) if init == "gt-box" \
                    else fit_detected(model, image, boxes[i], f, refits)
                ms[f][i] = 1000.0 * (time.perf_counter() - t0)
                points[f][i] = result.points
                views[f][i] = result.view
        report(i + 1, n)
    evaluation = FaceEvaluation(
        records=records, norm=norm, n_points=n_points, init=init,
        detected=np.isfinite(boxes).all(axis=1),
        detect_ms=1000.0 * detect_seconds / n_images if n_images else float("nan"),
        refits=refits if init == "detector" else 0)
    for f in fitters:
        evaluation.scores.append(FitterScores(
            fitter=f, errors=nme(points[f], gt, norm, n_points), ms=ms[f], views=views[f],
            points=points[f]))
    evaluation.seconds = time.perf_counter() - started
    return evaluation


# ----------------------------------------------------------------------------------- reports
def write_reports(evaluation: FaceEvaluation, folder: Path) -> list[Path]:
    """Write ``per_image.csv``, ``ced.csv``, ``ced.png`` and ``summary.json`` into ``folder``.

    Returns the file names (inside ``folder``).
    """
    folder = Path(folder)
    per_image = folder / "per_image.csv"
    with open(per_image, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["image", "face", "fitter", "init", "detected", "nme", "failure",
                         "ms", "view"])
        for s in evaluation.scores:
            for i, rec in enumerate(evaluation.records):
                e = s.errors[i]
                writer.writerow([str(rec.image_path), rec.index, s.fitter, evaluation.init,
                                 int(evaluation.detected[i]),
                                 f"{e:.6f}" if np.isfinite(e) else "inf",
                                 int(e > FAILURE_THRESHOLD),
                                 "" if np.isnan(s.ms[i]) else f"{s.ms[i]:.3f}", s.views[i]])
    ced_csv = folder / "ced.csv"
    curves = [ced_curve(s.errors) for s in evaluation.scores]
    with open(ced_csv, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["nme", *[s.fitter for s in evaluation.scores]])
        for k, threshold in enumerate(curves[0][0]):
            writer.writerow([f"{threshold:.5f}", *[f"{c[1][k]:.6f}" for c in curves]])
    png = folder / "ced.png"
    plot_ced(evaluation, png)
    summary = folder / "summary.json"
    summary.write_text(json.dumps(evaluation.summary(), indent=2) + "\n", encoding="utf-8")
    return [per_image, ced_csv, png, summary]


_STYLES = (("#0b5394", "-"), ("#cc0000", "--"), ("#6aa84f", "-."), ("#7f6000", ":"))


def plot_ced(evaluation: FaceEvaluation, path: Path) -> None:
    """A publication-style CED plot (one curve per fitter) as PNG, with matplotlib's Agg."""
    fig = agg_figure((4.6, 3.5), dpi=200)
    ax = fig.add_subplot(1, 1, 1)
    for k, s in enumerate(evaluation.scores):
        grid, share = ced_curve(s.errors)
        colour, style = _STYLES[k % len(_STYLES)]
        summ = s.summary()
        mean = summ["nme_mean"]
        label = (f"{s.fitter} (AUC {summ['auc']:.3f}, mean "
                 f"{100 * mean:.2f} %)" if mean is not None else f"{s.fitter} (no fits)")
        ax.step(100 * grid, share, where="post", color=colour, linestyle=style, linewidth=1.6,
                label=label)
    ax.set_xlim(0, 100 * FAILURE_THRESHOLD)
    ax.set_ylim(0, 1)
    ax.set_xlabel(f"NME (% of {evaluation.norm} distance), {evaluation.n_points} points")
    ax.set_ylabel("share of faces")
    ax.set_title(f"CED, {len(evaluation.records)} faces, init {evaluation.init}", fontsize=9)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    for spine in ("top", "right"):
        ax.spines[spine].set_visible(False)
    ax.legend(loc="upper left", fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path, format="png")


# ---------------------------------------------------------------------------- dataset kind
def _recognise(path: Path) -> bool:
    path = Path(path)
    if path.is_file():
        if path.suffix.lower() not in (".txt", ".lst"):
            return False
        with open(path, encoding="utf-8", errors="replace") as fh:
            first = next((ln.strip() for ln in fh if ln.strip() and not ln.startswith("#")),
                         "")
        return bool(first) and is_image_path(Path(first))
    if not path.is_dir():
        return False
    for child in path.iterdir():
        if is_image_path(child) and find_landmark_file(child) is not None:
            return True
        if child.suffix.lower() == ".xml" and is_landmark_xml(child):
            return True
    return False


def _evaluate_many(paths: list[Path], options: EvalOptions) -> EvalReport:
    extra = options.extra
    fitters = extra.get("fitters") or ["drmf"]
    init = extra.get("init") or "gt-box"
    norm = extra.get("norm") or "inter-ocular"
    n_points = extra.get("points") or 68
    check_options(fitters, init, norm, n_points)
    records = load_face_set([Path(p) for p in paths])
    if not records:
        raise DataError(f"no annotated faces in {', '.join(map(str, paths))}: expected images "
                        "with .pts/.ljson beside them or dlib XML with parts")
    output = None if options.output is None else Path(options.output)
    if output is not None:
        check_dir_writable(output, options.force)   # fail before the fitting, not after it
    from frogcli.models.drmf import DRMF

    model = DRMF.load(extra.get("model") or "default")
    evaluation = evaluate_faces(model, records, fitters, init, norm, n_points)
    summary = evaluation.summary()
    summary["datasets"] = [str(p) for p in paths]
    summary["model"] = str(extra.get("model") or "default")
    files: list[Path] = []
    if output is not None:
        with atomic_dir(output, options.force) as tmp:
            names = [p.name for p in write_reports(evaluation, tmp)]
        files = [output / name for name in names]
    rows = [("datasets", ", ".join(map(str, paths))), ("faces", str(len(records))),
            ("init", init + (f" ({summary['n_detector_misses']} missed by the detector)"
                             if init == "detector" else "")),
            ("norm", f"{norm}, {n_points} points")]
    for s in summary["fitters"]:
        if s["nme_mean"] is None:
            rows.append((s["fitter"], "no face fitted"))
            continue
        median = "n/a" if s["nme_median"] is None else f"{100 * s['nme_median']:.2f} %"
        rows.append((s["fitter"], f"NME mean {100 * s['nme_mean']:.2f} %, median "
                                  f"{median}, AUC@0.08 {s['auc']:.3f}, "
                                  f"failures {100 * s['failure_rate']:.1f} %, "
                                  f"{s['ms_per_face']:.1f} ms/face"))
    rows.append(("time", f"{evaluation.seconds:.1f} s"))
    return EvalReport(KIND, ", ".join(map(str, paths)), summary, rows, files)


def _evaluate(path: Path, options: EvalOptions) -> EvalReport:
    return _evaluate_many([path], options)


DATASET_KIND = DatasetKind(
    name=KIND,
    description="annotated faces (images with iBUG .pts / menpo .ljson beside them, dlib "
                "imglab XML with parts, or a .txt list of such images) fitted with --model",
    recognise=_recognise,
    evaluate=_evaluate,
    evaluate_many=_evaluate_many,
)

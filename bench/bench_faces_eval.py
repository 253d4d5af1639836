"""Benchmark: `frog eval` on face sets (accuracy and speed) and the face detector's boxes.

Runs the face evaluation the way `frog eval --dataset … --init gt-box` does, on the
validation faces (`--val`, default the seeded 10 % split by source image that
`frog train-drmf --holdout` writes to out/drmf-val.txt) and,
for speed, on `--speed-faces` faces of the shared training folders (speed does not depend on
whether a face was seen in training). In the same process it times OpenCV's Haar frontal
detector (`detectMultiScale`, the detector `frog fit` starts from) on the same images as the
peer: fitter times are reported as ratios to it and as bare milliseconds.

Also measures the model's face detector on the validation faces: the share of faces it
finds (IoU >= 0.3 with the true landmark box), the median IoU of the mapped boxes, and the
NME when DRMF starts from detector boxes (misses count as failures).

Usage: python bench/bench_faces_eval.py [--model default] [--val LIST_OR_DIR]
                                        [--speed-faces 500] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from frogcli.evaluation.faces import evaluate_faces
from frogcli.io.images import read_image
from frogcli.io.landmarks import landmark_box, load_face_set
from frogcli.models.drmf import DRMF, is_validation
from frogcli.models.face_detector import box_iou, match_detection

REPO = Path(__file__).resolve().parents[1]


def shared_data() -> Path:
    env = os.environ.get("FROG_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def haar_ms(paths: list[Path]) -> float:
    """Mean ms per image of OpenCV's frontal Haar cascade at frog's settings."""
    cascade = cv2.CascadeClassifier(f"{cv2.data.haarcascades}haarcascade_frontalface_default.xml")
    grays = [cv2.equalizeHist(read_image(p, gray=True)) for p in paths]
    t0 = time.perf_counter()
    for g in grays:
        cascade.detectMultiScale(g, scaleFactor=1.15, minNeighbors=4, minSize=(24, 24))
    return 1000.0 * (time.perf_counter() - t0) / len(grays)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="default")
    ap.add_argument("--val", type=Path, default=None,
                    help="list or folder of validation faces (default: the seeded 10 %% "
                         "split of the shared training faces, as train-drmf --holdout)")
    ap.add_argument("--speed-faces", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    console = Console()
    model = DRMF.load(args.model)
    results: dict = {"model": args.model}

    # Accuracy on the validation split, from the true landmark boxes.
    pool = load_face_set([shared_data() / "faces" / "train" / d
                          for d in ("lfpw", "helen", "afw")])
    if args.val is not None:
        val = load_face_set([args.val])
    else:
        val = [r for r in pool if is_validation(r.image_path, 0.1, 0)]
    table = Table(title=f"validation faces ({len(val)}), init gt-box")
    for col in ("fitter", "norm", "NME mean", "median", "AUC@0.08", "fail", "ms/face"):
        table.add_column(col)
    results["validation"] = {}
    fitted = evaluate_faces(model, val, ["drmf", "rlms", "mean-shape"], "gt-box",
                            "inter-pupil", 68)
    for norm in ("inter-pupil", "inter-ocular"):
        ev = fitted.rescored(norm, 68)
        results["validation"][norm] = ev.summary()
        for s in ev.summary()["fitters"]:
            table.add_row(s["fitter"], norm, f"{100 * s['nme_mean']:.2f} %",
                          f"{100 * s['nme_median']:.2f} %", f"{s['auc']:.3f}",
                          f"{100 * s['failure_rate']:.1f} %", f"{s['ms_per_face']:.1f}")
    console.print(table)

    # The detector on the validation faces, and DRMF from its boxes.
    if model.detector is not None:
        ious, misses, t_det = [], 0, 0.0
        for rec in val:
            image = read_image(rec.image_path)
            t0 = time.perf_counter()
            boxes = model.detector.detect(image)
            t_det += time.perf_counter() - t0
            gt = landmark_box(rec.points)
            j = match_detection(boxes, gt)
            if j is None:
                misses += 1
            else:
                ious.append(float(box_iou(np.array([gt]), boxes[j:j + 1])[0, 0]))
        ev = evaluate_faces(model, val, ["drmf"], "detector", "inter-ocular", 68)
        s = ev.summary()["fitters"][0]
        results["detector"] = {"found": 1 - misses / len(val), "median_iou": float(
            np.median(ious)), "ms_per_image": 1000 * t_det / len(val),
            "drmf_from_detector": s}
        console.print(f"detector: found {100 * (1 - misses / len(val)):.1f} % of "
                      f"{len(val)} faces, median IoU {np.median(ious):.3f}, "
                      f"{1000 * t_det / len(val):.1f} ms/image; DRMF from its boxes: NME "
                      f"mean {100 * s['nme_mean']:.2f} % (IO, fitted faces), AUC "
                      f"{s['auc']:.3f}, failures {100 * s['failure_rate']:.1f} % "
                      "(misses included)")

    # Speed: a whole evaluation of N faces, against Haar detection on the same images.
    rng = np.random.default_rng(args.seed)
    faces = [pool[i] for i in np.sort(rng.choice(len(pool), min(args.speed_faces, len(pool)),
                                                 replace=False))]
    t0 = time.perf_counter()
    ev = evaluate_faces(model, faces, ["drmf"], "gt-box", "inter-ocular", 68)
    wall = time.perf_counter() - t0
    peer = haar_ms(sorted({r.image_path for r in faces}))
    s = ev.summary()["fitters"][0]
    results["speed"] = {"n_faces": len(faces), "eval_seconds": wall,
                        "drmf_ms_per_face": s["ms_per_face"], "haar_ms_per_image": peer,
                        "ratio_drmf_to_haar": s["ms_per_face"] / peer}
    console.print(f"speed: evaluation of {len(faces)} faces (drmf, gt-box) {wall:.1f} s; "
                  f"DRMF {s['ms_per_face']:.1f} ms/face = {s['ms_per_face'] / peer:.2f} x "
                  f"OpenCV Haar frontal detection ({peer:.1f} ms/image) in the same run")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()

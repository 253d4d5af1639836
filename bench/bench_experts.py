"""Benchmark of the orientation experts against OpenCV's Daimler detector, same run.

1. Speed, one core, batch of 10,000 48×96 windows: HOG + four experts (+ the shared term,
   calibration: P(person), what a detector scans with) vs OpenCV's Daimler HOG + its linear
   SVM; ms/window and the ratio. Also everything (P(person) + the orientation term, weights,
   pdf), what the windows a detector keeps then cost.
2. Accuracy on the validation split of ``configs/experts.yaml`` (by person / source image /
   negative image, the split the model never saw): the per-source table (miss rate at FPPW
   1e-3 / 1e-2 of the experts and of OpenCV's Daimler detector against each negative source's
   validation images, and pooled), orientation on VIPeR, INRIA and pasted people; miss rate
   of the experts, of OpenCV's Daimler detector, and of a plain HOG + one linear SVM trained on the
   same fit data without bootstrapping; orientation MAE and 4-/8-class accuracy of the experts
   and of a plain HOG + 8-class logistic regression, on the VIPeR crops and (``_on_inria``) on
   the INRIA crops of our orientation annotation (``frogcli.io.peds.INRIA_ORIENTATIONS``).

``--export-val DIR`` also writes the validation split as folders ``frog eval`` reads (outside
the repository: the shared data must not be committed): ``DIR/people`` (the 64×128 INRIA
windows and padded VIPeR windows, no flips), ``DIR/orientation`` (VIPeR crops + labels.csv),
``DIR/orientation-inria`` (the INRIA crops of our orientation annotation + labels.csv) and
``DIR/negatives`` (the validation person-free images).

Usage: python bench/bench_experts.py [--experts PATH] [--skip-accuracy] [--export-val DIR]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from sklearn.linear_model import LogisticRegression  # noqa: E402
from sklearn.svm import LinearSVC  # noqa: E402

from frogcli.evaluation.detection import daimler_scores, miss_rate_curve  # noqa: E402
from frogcli.features.hog import HogFeatures, HogParams  # noqa: E402
from frogcli.features.orientation import orientation_classes  # noqa: E402
from frogcli.features.windows import sample_windows  # noqa: E402
from frogcli.io.peds import read_negative_images  # noqa: E402
from frogcli.models.experts import OrientationExperts  # noqa: E402
from frogcli.pipelines.train_experts import (  # noqa: E402
    ExpertsConfig,
    load_experts_data,
    orientation_by_source,
    validate,
    validation_composites,
)


def _best_of(fn, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def bench_speed(model: OrientationExperts, images: list[np.ndarray], n: int = 10000) -> dict:
    """Seconds per window of the experts and of OpenCV Daimler on the same batch."""
    cv2.setNumThreads(1)
    windows = sample_windows(images, n, model.window, np.random.default_rng(0))
    daimler_hog = cv2.HOGDescriptor((48, 96), (16, 16), (8, 8), (8, 8), 9)
    daimler_w = np.asarray(cv2.HOGDescriptor_getDaimlerPeopleDetector(), np.float32).ravel()

    def daimler() -> np.ndarray:
        x = np.stack([daimler_hog.compute(w).ravel() for w in windows])
        return x @ daimler_w[:-1] + daimler_w[-1]

    def experts() -> np.ndarray:
        return model.person_probability(windows)

    def everything() -> np.ndarray:
        return model.predict(windows).pdf

    t_daimler = _best_of(daimler)
    t_experts = _best_of(experts)
    t_all = _best_of(everything, repeats=1)
    return {"windows": n, "experts_ms_per_window": 1e3 * t_experts / n,
            "daimler_ms_per_window": 1e3 * t_daimler / n, "ratio_experts_to_daimler":
            t_experts / t_daimler,
            "with_orientation_ms_per_window": 1e3 * t_all / n,
            "ratio_with_orientation_to_daimler": t_all / t_daimler}


def bench_sources(model: OrientationExperts, config: ExpertsConfig, data) -> dict:
    """Per negative source (validation images of each): miss rates of the experts and of
    OpenCV's Daimler detector; orientation on the VIPeR crops, the annotated INRIA crops and
    the validation people pasted onto other backgrounds (``validation_composites``)."""
    return validate(model, data.val, data.val_negatives, config.split.val_negatives,
                    config.split.seed + 1, data.sources, validation_composites(config, data))


def bench_accuracy(model: OrientationExperts, config: ExpertsConfig, data) -> dict:
    """Validation numbers of the experts and the three peers on the same windows."""
    rng = np.random.default_rng(config.split.seed + 1)
    negs = sample_windows(data.val_negatives, config.split.val_negatives, model.window, rng)
    hog = HogFeatures(model.window, HogParams())
    x_val_pos, x_val_neg = hog.compute(data.val.windows), hog.compute(negs)
    out_pos = model.predict(data.val.windows, detail=data.val.detail)
    result = {}
    ours = miss_rate_curve(out_pos.person_probability, model.person_probability(negs))
    peer = miss_rate_curve(daimler_scores(x_val_pos), daimler_scores(x_val_neg))
    result["experts"] = {"miss_1e-3": ours.miss_at(1e-3), "miss_1e-2": ours.miss_at(1e-2),
                         "auc": ours.auc()}
    result["opencv_daimler"] = {"miss_1e-3": peer.miss_at(1e-3), "miss_1e-2": peer.miss_at(1e-2),
                                "auc": peer.auc()}
    # plain HOG + one linear SVM: the fit people against random fit negatives, no bootstrap
    x_fit = hog.compute(data.fit.windows)
    x_rand = hog.compute(sample_windows(data.fit_negatives, config.train.random_negatives,
                                        model.window, np.random.default_rng(config.seed)))
    svm = LinearSVC(C=config.train.C, random_state=config.seed, max_iter=3000).fit(
        np.vstack([x_fit, x_rand]), np.r_[np.ones(len(x_fit)), np.zeros(len(x_rand))])
    plain = miss_rate_curve(svm.decision_function(x_val_pos), svm.decision_function(x_val_neg))
    result["plain_hog_svm"] = {"miss_1e-3": plain.miss_at(1e-3), "miss_1e-2": plain.miss_at(1e-2),
                               "auc": plain.auc()}
    # plain HOG + 8-class logistic regression on the fit + calibration orientation labels
    train = np.concatenate([data.fit.angles_deg, data.calib.angles_deg])
    x_train = np.vstack([x_fit, hog.compute(data.calib.windows)])
    keep = ~np.isnan(train)
    logreg = LogisticRegression(C=1.0, max_iter=5000).fit(
        x_train[keep], orientation_classes(train[keep], 8))
    pred = 45.0 * logreg.predict(x_val_pos)
    # orientation on the VIPeR crops (the measure) and on the annotated INRIA crops
    on = {"": "", "inria_": "_on_inria"}
    for prefix, scores in orientation_by_source(out_pos.orientation_deg, data.val).items():
        key = f"experts{on[prefix]}"
        result[key] = {**result.get(key, {}), **scores.to_dict()}
    for prefix, scores in orientation_by_source(pred, data.val).items():
        result[f"plain_hog_logreg8{on[prefix]}"] = scores.to_dict()
    return result


def export_val(config: ExpertsConfig, out: Path) -> None:
    """Write the validation split (see the module docstring) under ``out``."""
    from frogcli.features.hog import inria_crop_to_window
    from frogcli.io.peds import (
        INRIA_ORIENTATIONS,
        inria_group,
        list_images,
        read_orientation_labels,
        read_orientation_list,
        split_groups,
        viper_group,
    )

    data = config.data
    fractions = (config.split.val_fraction, config.split.calib_fraction)
    for sub in ("people", "orientation", "orientation-inria", "negatives"):
        (out / sub).mkdir(parents=True, exist_ok=False)
    inria = list_images(data.folder("inria"))
    groups = np.asarray([inria_group(p.name) for p in inria])
    annotated = read_orientation_list(INRIA_ORIENTATIONS)
    lines = ["file,person_id,camera,orientation_deg"]
    for path, group, part in zip(inria, groups, split_groups(groups, fractions,
                                                             config.split.seed), strict=True):
        if part == 1:
            cv2.imwrite(str(out / "people" / path.name),
                        inria_crop_to_window(cv2.imread(str(path))))
            if path.name in annotated:
                shutil.copy(path, out / "orientation-inria" / path.name)
                lines.append(f"{path.name},{group},,{annotated[path.name]:g}")
    (out / "orientation-inria" / "labels.csv").write_text("\n".join(lines) + "\n")
    rows = read_orientation_labels(data.folder("viper"))
    ids = np.asarray([viper_group(r) for r in rows])
    lines = ["file,person_id,camera,orientation_deg"]
    windows = read_orientation_crops_for_export(data.folder("viper"), config)
    for row, part, window in zip(rows, split_groups(ids, fractions, config.split.seed),
                                 windows, strict=True):
        if part == 1:
            shutil.copy(data.folder("viper") / row["file"], out / "orientation" / row["file"])
            cv2.imwrite(str(out / "people" / f"viper-{row['file']}"), window)
            lines.append(f"{row['file']},{row.get('person_id', '')},{row.get('camera', '')},"
                         f"{row['orientation_deg']}")
    (out / "orientation" / "labels.csv").write_text("\n".join(lines) + "\n")
    names = sorted(p.name for p in list_images(data.folder("negatives")))
    parts = split_groups(np.asarray(names), (config.split.neg_val_fraction,
                                             config.split.neg_calib_fraction), config.split.seed)
    for name, part in zip(names, parts, strict=True):
        if part == 1:
            shutil.copy(data.folder("negatives") / name, out / "negatives" / name)


def read_orientation_crops_for_export(folder: Path, config: ExpertsConfig) -> np.ndarray:
    """The VIPeR crops in the model convention (as training reads them)."""
    from frogcli.io.peds import read_orientation_crops

    return read_orientation_crops(folder, config.window, tight=True).windows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experts", default="default")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--export-val", type=Path, default=None)
    args = parser.parse_args()
    if args.export_val is not None:
        export_val(ExpertsConfig(), args.export_val)
    model = OrientationExperts.load(args.experts)
    config = ExpertsConfig()
    images, _ = read_negative_images(config.data.folder("negatives"))
    report = {"speed": bench_speed(model, images)}
    s = report["speed"]
    print(f"speed, 1 core, batch {s['windows']}: experts "
          f"{s['experts_ms_per_window']:.4f} ms/window, OpenCV Daimler "
          f"{s['daimler_ms_per_window']:.4f} ms/window, ratio "
          f"{s['ratio_experts_to_daimler']:.2f}; with the orientation term "
          f"{s['with_orientation_ms_per_window']:.4f} ms/window, ratio "
          f"{s['ratio_with_orientation_to_daimler']:.2f}", flush=True)
    if not args.skip_accuracy:
        data = load_experts_data(config)
        report["accuracy"] = bench_accuracy(model, config, data)
        for name, numbers in report["accuracy"].items():
            print(name + ": " + ", ".join(f"{k} {v:.4g}" for k, v in numbers.items()), flush=True)
        report["validation"] = val = bench_sources(model, config, data)
        print(f"{'negatives (validation images)':32s} {'experts 1e-3':>12s} {'1e-2':>7s} "
              f"{'Daimler 1e-3':>13s} {'1e-2':>7s}")
        for name, row in [*val["sources"].items(), ("pooled", val)]:
            print(f"{name:32s} {100 * row['miss_rate_fppw_1e-3']:11.2f}% "
                  f"{100 * row['miss_rate_fppw_1e-2']:6.2f}% "
                  f"{100 * row['daimler_miss_rate_fppw_1e-3']:12.2f}% "
                  f"{100 * row['daimler_miss_rate_fppw_1e-2']:6.2f}%")
        for prefix, name in (("", "VIPeR crops"), ("inria_", "annotated INRIA crops"),
                             ("composite_", "VIPeR people on other backgrounds")):
            if f"{prefix}orientation_mae_deg" in val:
                print(f"orientation, {name}: MAE {val[f'{prefix}orientation_mae_deg']:.1f} deg, "
                      f"4-class {100 * val[f'{prefix}orientation_accuracy4']:.1f} %")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

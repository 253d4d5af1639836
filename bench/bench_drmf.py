"""Per-stage time of DRMF fitting (features, responses, regression), with peers in the same run.

Usage: python bench/bench_drmf.py [--model default|PATH] [--faces DIR_OR_LIST ...] [--n 100]

Faces come from ``--faces`` (folders with ``.pts`` or list files), else from generated cartoon
faces. The box is the tight landmark box (``--init gt-box``). Reported per face, on one core
(``OMP_NUM_THREADS=1`` is set before numpy loads):

- the stages of one DRMF fit over all three views: warp + dense HOG ("features"), patch-expert
  response maps ("responses"), PCA projection + regression + update ("regression"), and
  the rest (initialisation, view choice);
- the share of the time spent in Python (everything but the numpy/OpenCV calls) from a
  cProfile of the same fits;
- peers measured in the same run: OpenCV's own HOG (``cv2.HOGDescriptor.compute`` over the
  same 176 x 176 canvas, three views x stages times, as the features cost of a fit done
  with OpenCV's HOG), the mean-shape baseline, and the RLMS fitter.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from frogcli.io.images import read_image  # noqa: E402
from frogcli.io.landmarks import landmark_box, load_face_set  # noqa: E402
from frogcli.models import drmf as drmf_mod  # noqa: E402
from frogcli.models.drmf import DRMF, compose  # noqa: E402
from frogcli.synth.faces import render_face  # noqa: E402


def _faces(sources: list[str], n: int) -> list[tuple[np.ndarray, tuple]]:
    if sources:
        records = load_face_set([Path(s) for s in sources])[:n]
        return [(read_image(r.image_path, gray=True), landmark_box(r.points)) for r in records]
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        image, pts, _ = render_face(rng, 200)
        out.append((image, landmark_box(pts)))
    return out


def _staged_fit(model: DRMF, gray: np.ndarray, box: tuple, clock: dict[str, float]) -> None:
    """The DRMF fit of :meth:`DRMF.fit` with a clock around each stage (same calls)."""
    from frogcli.models.patch_experts import gather_regions

    best = -np.inf
    for view in model.views_:
        t0 = time.perf_counter()
        p = model.init_params(box, view.yaw, model.config.cascade.n_nonrigid)
        clock["other"] += time.perf_counter() - t0
        for W, b in zip(view.stage_weights, view.stage_bias, strict=True):
            t0 = time.perf_counter()
            ref_pts = model.pdm_.project(model._ref_params(p))
            fmap = model._hog(model._warp(gray, p))
            t1 = time.perf_counter()
            responses = view.experts.responses(gather_regions(fmap, ref_pts, model.geometry))
            t2 = time.perf_counter()
            prev = p
            p = compose(p, view.project(responses) @ W + b, model.config.reference.face_size)
            t3 = time.perf_counter()
            clock["features"] += t1 - t0
            clock["responses"] += t2 - t1
            clock["regression"] += t3 - t2
        t0 = time.perf_counter()
        best = max(best, model._score_from_maps(responses, ref_pts, prev, p))
        clock["other"] += time.perf_counter() - t0


def _python_share(model: DRMF, faces: list) -> float:
    """Share of fit time not spent inside numpy / OpenCV / BLAS calls (cProfile)."""
    prof = cProfile.Profile()
    prof.enable()
    for gray, box in faces:
        model.fit(gray, box, "drmf")
    prof.disable()
    stats = pstats.Stats(prof)
    total = stats.total_tt  # type: ignore[attr-defined]
    native = 0.0
    for (filename, _, name), (_, _, tottime, _, _) in stats.stats.items():  # type: ignore
        if filename == "~" or "numpy" in filename or "cv2" in filename:
            native += tottime
    return 1.0 - native / total if total else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="default")
    parser.add_argument("--faces", nargs="*", default=[])
    parser.add_argument("--n", type=int, default=100)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    model = DRMF.load(args.model)
    faces = _faces(args.faces, args.n)
    for gray, box in faces[:3]:  # warm-up
        model.fit(gray, box)
    n = len(faces)

    clock = dict.fromkeys(("features", "responses", "regression", "other"), 0.0)
    t0 = time.perf_counter()
    for gray, box in faces:
        _staged_fit(model, gray, box, clock)
    staged = time.perf_counter() - t0

    timings: dict[str, float] = {}
    for fitter in drmf_mod.FITTERS:
        t0 = time.perf_counter()
        for gray, box in faces:
            model.fit(gray, box, fitter)
        timings[fitter] = (time.perf_counter() - t0) / n * 1e3

    size = model.config.reference.canvas
    hog = cv2.HOGDescriptor((size, size), (16, 16), (8, 8), (8, 8), 9)
    evaluations = sum(len(v.stage_weights) for v in model.views_)
    canvas = cv2.resize(faces[0][0], (size, size))
    t0 = time.perf_counter()
    for _ in range(n):
        for _ in range(evaluations):
            hog.compute(canvas)
    cv_hog = (time.perf_counter() - t0) / n * 1e3

    share = _python_share(model, faces[: min(n, 30)])
    drmf_ms = timings["drmf"]
    print(f"DRMF fit, {n} faces, {len(model.views_)} views x "
          f"{len(model.views_[0].stage_weights)} stages, one core:")
    for stage, seconds in clock.items():
        ms = seconds / n * 1e3
        print(f"  {stage:<11} {ms:7.2f} ms/face  ({ms / (staged / n * 1e3):5.1%})")
    print(f"  total       {drmf_ms:7.2f} ms/face  (target <= 20 ms)")
    print(f"  share of fit time spent in Python (not numpy/OpenCV): {share:.0%}")
    print("peers in the same run:")
    print(f"  OpenCV HOGDescriptor, {evaluations} x {size}x{size} canvas: {cv_hog:7.2f} ms/face "
          f"(our features / OpenCV HOG = {clock['features'] / n * 1e3 / cv_hog:.2f})")
    print(f"  mean-shape fitter: {timings['mean-shape']:7.2f} ms/face "
          f"(DRMF / mean-shape = {drmf_ms / timings['mean-shape']:.1f})")
    print(f"  RLMS fitter:       {timings['rlms']:7.2f} ms/face "
          f"(DRMF / RLMS = {drmf_ms / timings['rlms']:.2f})")


if __name__ == "__main__":
    main()

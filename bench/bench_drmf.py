"""Per-stage time of DRMF fitting (features, responses, regression), with peers in the same run.

Usage: python bench/bench_drmf.py [--model default|PATH] [--faces DIR_OR_LIST ...] [--n 100]

Faces come from ``--faces`` (folders with ``.pts`` or list files), else from generated cartoon
faces. The box is the tight landmark box (``--init gt-box``). Reported per face, on one core
(``OMP_NUM_THREADS=1`` is set before numpy loads):

- the stages of one DRMF fit (the ``views.keep`` views nearest the box's estimated yaw, to
  the end; see ``views``): warp + dense HOG once per face ("features"), region gathers +
  patch-expert response maps ("responses"), PCA projection + regression ("regression"),
  the RLMS polish over all modes ("polish", ``rlms.polish_sigmas_px``), the free-landmark
  refinement ("refine", ``refine.n_stages``: descriptors at the points + one linear map per
  stage), the stages in the canvas aligned to the refined points ("aligned",
  ``refine.aligned_stages``: one more warp + dense HOG, then descriptors + a linear map per
  stage), and the rest (yaw estimate, initialisation, updates, scores, combining the views);
- the share of the time spent in Python: cProfile ``tottime`` of frogcli's own frames (the
  interpreter plus inline numpy indexing / arithmetic) over the total, for the same fits;
- peers measured in the same run: OpenCV's own HOG (``cv2.HOGDescriptor.compute``, 8 px cells,
  over the same canvas, once per face like ours), the mean-shape baseline (warp + HOG +
  one response pass: the floor of any fitter here), and the RLMS fitter.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import cProfile
import pstats
import time
from pathlib import Path

import cv2
import numpy as np

from frogcli.io.images import read_image
from frogcli.io.landmarks import landmark_box, load_face_set
from frogcli.models import drmf as drmf_mod
from frogcli.models.drmf import DRMF
from frogcli.synth.faces import render_face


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
    """One :meth:`DRMF.fit` with a clock around each stage: the model's own methods wrapped
    on this instance, so the bench times exactly what ``fit`` runs."""
    inner = {"polish": False}

    def timed(name: str, fn):
        def run(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                if name == "polish" or not inner["polish"]:  # polish counts its own maps
                    clock[name] += time.perf_counter() - t0
        return run

    def responses(*args, **kwargs):
        return timed("responses", maps)(*args, **kwargs)

    def polish(*args, **kwargs):
        inner["polish"] = True
        try:
            return timed("polish", polish_fn)(*args, **kwargs)
        finally:
            inner["polish"] = False

    features, maps, polish_fn = model.features, model._maps, model.polish
    updates = {id(v): v.update for v in model.views_}
    model.features = timed("features", features)
    model._maps = responses
    model.polish = polish
    model.refine = timed("refine", model.refine)
    model.refine_aligned = timed("aligned", model.refine_aligned)
    for view in model.views_:
        view.update = timed("regression", updates[id(view)])
    t0 = time.perf_counter()
    try:
        model.fit(gray, box, "drmf")
    finally:
        clock["total"] += time.perf_counter() - t0
        del model.features, model._maps, model.polish, model.refine, model.refine_aligned
        for view in model.views_:
            del view.update


def _python_share(model: DRMF, faces: list) -> float:
    """Share of fit time spent in frogcli's own Python frames (cProfile ``tottime``).

    That is the interpreter running our code plus the numpy indexing and arithmetic operators
    it executes inline (they have no frame of their own), so it is an upper bound of the pure
    Python overhead; the rest is inside numpy / OpenCV / BLAS functions.
    """
    prof = cProfile.Profile()
    prof.enable()
    for gray, box in faces:
        model.fit(gray, box, "drmf")
    prof.disable()
    stats = pstats.Stats(prof)
    total = stats.total_tt  # type: ignore[attr-defined]
    ours = sum(tottime for (filename, _, _), (_, _, tottime, _, _)
               in stats.stats.items() if "frogcli" in filename)  # type: ignore[attr-defined]
    return ours / total if total else 0.0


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

    stages = ("features", "responses", "regression", "polish", "refine", "aligned", "total")
    clock = dict.fromkeys(stages, 0.0)
    for gray, box in faces:
        _staged_fit(model, gray, box, clock)
    staged = clock.pop("total")
    clock["other"] = staged - sum(clock.values())

    timings: dict[str, float] = {}
    for fitter in drmf_mod.FITTERS:
        t0 = time.perf_counter()
        for gray, box in faces:
            model.fit(gray, box, fitter)
        timings[fitter] = (time.perf_counter() - t0) / n * 1e3

    size = model.config.reference.canvas
    hog = cv2.HOGDescriptor((size, size), (16, 16), (8, 8), (8, 8), 9)
    canvas = cv2.resize(faces[0][0], (size, size))
    t0 = time.perf_counter()
    for _ in range(n):
        hog.compute(canvas)
    cv_hog = (time.perf_counter() - t0) / n * 1e3

    share = _python_share(model, faces[: min(n, 30)])
    drmf_ms = timings["drmf"]
    print(f"DRMF fit, {n} faces, {min(model.config.views.keep or 99, len(model.views_))} of "
          f"{len(model.views_)} views x "
          f"{len(model.views_[0].stage_weights)} stages, one core:")
    for stage, seconds in clock.items():
        ms = seconds / n * 1e3
        print(f"  {stage:<11} {ms:7.2f} ms/face  ({ms / (staged / n * 1e3):5.1%})")
    print(f"  total       {drmf_ms:7.2f} ms/face  (target <= 20 ms)")
    print(f"  share of fit time in frogcli's Python frames (cProfile; includes inline numpy "
          f"indexing): {share:.0%}")
    print("peers in the same run:")
    print(f"  OpenCV HOGDescriptor on the {size}x{size} canvas: {cv_hog:7.2f} ms/face "
          f"(our features / OpenCV HOG = {clock['features'] / n * 1e3 / cv_hog:.2f})")
    print(f"  mean-shape fitter: {timings['mean-shape']:7.2f} ms/face "
          f"(DRMF / mean-shape = {drmf_ms / timings['mean-shape']:.1f})")
    print(f"  RLMS fitter:       {timings['rlms']:7.2f} ms/face "
          f"(DRMF / RLMS = {drmf_ms / timings['rlms']:.2f})")


if __name__ == "__main__":
    main()

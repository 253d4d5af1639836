"""Training a head-pose forest (``frog train-headpose``): its settings, training patches from
renders (and their mirrored frames) or labelled Biwi folders, and the held-out renders it is
scored on. Renders are independent (frame ``i`` from ``(seed, i)``), so they are made in
worker processes when asked, with the same patches as one after the other.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from frogcli.errors import DataError
from frogcli.io.biwi import KINECT, DepthIntrinsics, read_depth
from frogcli.models.headpose import (
    ForestConfig,
    HeadPoseForest,
    PatchSet,
    concat_patches,
    rect_pool,
    sample_patches,
)
from frogcli.pipelines.headpose.estimate import HeadPoseConfig, estimate_head_pose
from frogcli.pipelines.headpose.frames import DepthFrame, biwi_dataset, frame_record, summarise
from frogcli.synth.depth_heads import (
    DepthHeadsConfig,
    Mesh,
    default_template_path,
    read_obj,
    render_frame,
)


@dataclass(frozen=True)
class PatchConfig:
    """Training patches per frame.

    Attributes
    ----------
    n_head, n_other : int
        Patches centred on the head, and elsewhere (torso, clutter).
    head_radius_mm : float
        Frames without a head mask (real ones): a pixel is head within this of the centre.
    mirror : bool
        Also sample the horizontally mirrored frame (pitch, -yaw, -roll): twice the poses
        for one render.
    """

    n_head: int = 20
    n_other: int = 10
    head_radius_mm: float = 100.0
    mirror: bool = True


@dataclass(frozen=True)
class TrainHeadPoseConfig:
    """``frog train-headpose`` settings (``configs/headpose.yaml``); ``forest.seed`` seeds
    everything: renders, patch draws, trees."""

    forest: ForestConfig = field(default_factory=ForestConfig)
    patches: PatchConfig = field(default_factory=PatchConfig)
    synth: DepthHeadsConfig = field(default_factory=DepthHeadsConfig)
    inference: HeadPoseConfig = field(default_factory=HeadPoseConfig)


def mirror_frame(depth: np.ndarray, head_mask: np.ndarray | None, center_mm: np.ndarray,
                 angles_deg: np.ndarray, intr: DepthIntrinsics
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    """The horizontally mirrored frame and its truth, for the same intrinsics.

    Column ``u`` becomes ``W - 1 - u``; the head centre moves with its pixel, and mirroring
    x turns ``Rz(r) Ry(y) Rx(p)`` into ``Rz(-r) Ry(-y) Rx(p)`` (the head is symmetric).
    """
    x, y, z = center_mm
    u = intr.fx * x / z + intr.cx
    centre = np.array([((intr.width - 1 - u) - intr.cx) * z / intr.fx, y, z])
    angles = np.array([angles_deg[0], -angles_deg[1], -angles_deg[2]])
    mask = None if head_mask is None else head_mask[:, ::-1]
    return np.ascontiguousarray(depth[:, ::-1]), mask, centre, angles


def _frame_patches(depth: np.ndarray, mask: np.ndarray | None, centre: np.ndarray,
                   angles: np.ndarray, intr: DepthIntrinsics, config: TrainHeadPoseConfig,
                   rng: np.random.Generator, rects: np.ndarray) -> list[PatchSet]:
    pc = config.patches
    views = [(depth, mask, centre, angles)]
    if pc.mirror:
        views.append(mirror_frame(depth, mask, centre, angles, intr))
    return [sample_patches(d, intr.fx, intr.fy, intr.cx, intr.cy, c, a, m, rng, pc.n_head,
                           pc.n_other, rects, config.forest.patch,
                           config.inference.max_depth_mm, pc.head_radius_mm)
            for d, m, c, a in views]


_RENDER_JOB: dict = {}   # what forked render workers inherit: template, config, seed, pool


def _render_patches(frames: range) -> PatchSet:
    template, config, seed, rects = _RENDER_JOB["args"]
    sets = []
    for i in frames:
        rng = np.random.default_rng([seed, i])
        frame = render_frame(template, rng, config.synth)
        sets += _frame_patches(frame.depth, frame.head_mask, frame.pose.center_mm,
                               frame.pose.angles_deg, KINECT, config, rng, rects)
    return concat_patches(sets)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # Ctrl-C is the parent's to handle


def synthetic_patches(n_frames: int, template: Mesh, config: TrainHeadPoseConfig,
                      seed: int, progress: Callable[[int, int], None] | None = None,
                      n_jobs: int = 1) -> PatchSet:
    """Patches of ``n_frames`` renders (frame ``i`` from ``(seed, i)``), with head masks.

    Parameters
    ----------
    n_jobs : int
        Worker processes rendering at once (the same patches for any number).
    """
    rects = rect_pool(config.forest)
    _RENDER_JOB["args"] = (template, config, seed, rects)
    chunk = 25
    chunks = [range(i, min(i + chunk, n_frames)) for i in range(0, n_frames, chunk)]
    sets: list[PatchSet] = []
    try:
        if n_jobs > 1 and len(chunks) > 1 and "fork" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("fork")
            with ctx.Pool(min(n_jobs, len(chunks)), initializer=_ignore_sigint) as pool:
                for part, frames in zip(pool.imap(_render_patches, chunks), chunks,
                                        strict=True):
                    sets.append(part)
                    if progress is not None:
                        progress(frames.stop, n_frames)
        else:
            for frames in chunks:
                sets.append(_render_patches(frames))
                if progress is not None:
                    progress(frames.stop, n_frames)
    finally:
        _RENDER_JOB.clear()
    return concat_patches(sets)


def dataset_patches(frames: list[DepthFrame], config: TrainHeadPoseConfig, seed: int,
                    progress: Callable[[int, int], None] | None = None) -> PatchSet:
    """Patches of labelled depth frames (Biwi folders): the head is the ball of
    ``patches.head_radius_mm`` around the true centre.

    Raises
    ------
    DataError
        A frame without ground truth.
    """
    sets = []
    rects = rect_pool(config.forest)
    for i, frame in enumerate(frames):
        if frame.truth is None:
            raise DataError(f"{frame.depth} has no _pose.txt / _pose.bin: training needs the "
                            "truth of every frame")
        rng = np.random.default_rng([seed, i])
        sets += _frame_patches(read_depth(frame.depth), None, frame.truth.center_mm,
                               frame.truth.angles_deg, frame.intrinsics, config, rng, rects)
        if progress is not None:
            progress(i + 1, len(frames))
    return concat_patches(sets)


def evaluate_renders(forest: HeadPoseForest, template: Mesh, n_frames: int, seed: int,
                     synth: DepthHeadsConfig, config: HeadPoseConfig) -> dict[str, Any]:
    """:func:`summarise` of ``forest`` on ``n_frames`` fresh renders (seed ``seed``)."""
    records = []
    for i in range(n_frames):
        frame = render_frame(template, np.random.default_rng([seed, i]), synth)
        estimate = estimate_head_pose(frame.depth, KINECT, forest, config)
        records.append(frame_record(DepthFrame(f"render_{i:05d}", Path("-"), KINECT,
                                               frame.pose), estimate, "forest"))
    return summarise(records)


def holdout_synth(synth: DepthHeadsConfig) -> DepthHeadsConfig:
    """Renders unlike the training ones: wider head scales and stronger deformations."""
    lo, hi = synth.head_scale
    return replace(synth, head_scale=(lo - 0.05, hi + 0.05), deform=1.3 * synth.deform)


@dataclass
class TrainedForest:
    """A trained forest with what made it (``provenance``) and what it scored (``metrics``)."""

    forest: HeadPoseForest
    provenance: dict[str, Any]
    metrics: dict[str, Any]


def train_headpose(config: TrainHeadPoseConfig, synthetic: int = 0,
                   biwi_dirs: tuple[Path, ...] = (), template_path: Path | None = None,
                   holdout: int = 0,
                   progress: Callable[[str, int, int], None] | None = None,
                   n_jobs: int = 1) -> TrainedForest:
    """Train a forest on ``synthetic`` renders and/or labelled Biwi folders.

    Parameters
    ----------
    config : TrainHeadPoseConfig
    synthetic : int
        Renders to train on (frame ``i`` from ``(forest.seed, i)``).
    biwi_dirs : tuple of Path
        Labelled Biwi folders to train on too.
    template_path : Path, optional
        Head mesh of the renders (default: the shared data's Biwi template).
    holdout : int
        Fresh renders (seed ``forest.seed + 1``, other heads) scored after training.
    progress : callable, optional
        ``progress(stage, done, total)``.
    n_jobs : int
        Worker processes for rendering and growing (the same forest for any number).

    Raises
    ------
    DataError
        Nothing to train on, unreadable data, or no head patch.
    """
    seed = config.forest.seed
    start = time.perf_counter()
    report = progress or (lambda stage, done, total: None)
    sets, provenance = [], {"seed": seed, "synthetic_frames": synthetic,
                            "biwi_dirs": [str(d) for d in biwi_dirs]}
    template = None
    if synthetic > 0:
        template_path = Path(template_path) if template_path else default_template_path()
        template = read_obj(template_path)
        provenance["template"] = str(template_path)
        sets.append(synthetic_patches(synthetic, template, config, seed,
                                      lambda d, t: report("rendering", d, t), n_jobs))
    for k, folder in enumerate(biwi_dirs):
        frames = biwi_dataset(folder)
        provenance.setdefault("biwi_frames", []).append(len(frames))
        stage = f"patches {Path(folder).name}"
        sets.append(dataset_patches(frames, config, seed + 1000 + k,
                                    lambda d, t, stage=stage: report(stage, d, t)))
    if not sets:
        raise DataError("nothing to train on: pass --synthetic N and/or --biwi-dir DIR")
    patches = sets[0] if len(sets) == 1 else concat_patches(sets)
    patch_seconds = time.perf_counter() - start
    provenance["patches"] = len(patches)
    provenance["head_patches"] = int(patches.is_head.sum())
    forest = HeadPoseForest(config.forest).fit(
        patches, lambda d, t: report(f"growing {config.forest.n_trees} trees", d, t), n_jobs)
    metrics: dict[str, Any] = {"patch_seconds": round(patch_seconds, 1),
                               "train_seconds": round(forest.train_seconds_, 1),
                               "jobs": n_jobs}
    if holdout > 0:
        template = template or read_obj(Path(template_path) if template_path
                                        else default_template_path())
        metrics["holdout"] = evaluate_renders(forest, template, holdout, seed + 1,
                                              holdout_synth(config.synth), config.inference)
        metrics["holdout"]["seed"] = seed + 1
    return TrainedForest(forest, provenance, metrics)

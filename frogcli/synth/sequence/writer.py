"""Writing a generated sequence folder: the frame loop, the ground truth and the provenance.

Chains the street, the crowd and the compositing frame by frame and writes the ``SEQ``
layout (``left/``, ``right/``, ``rig.yaml``, ``ground.yaml``, ``seqinfo.ini``, ``gt/``) as a
whole, PNG encoding overlapping the next frame's rendering.
"""

from __future__ import annotations

import datetime as _dt
import json
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from frogcli import __version__
from frogcli.config import config_to_dict
from frogcli.errors import ConfigError, DataError
from frogcli.io.atomic import atomic_dir, check_dir_writable
from frogcli.io.ground import write_ground
from frogcli.io.rig import write_rig
from frogcli.synth.ground import synthetic_rig, true_plane
from frogcli.synth.sequence.config import StereoSequenceConfig, rig_pose, sequence_camera
from frogcli.synth.sequence.crowd import Crowd, read_crops
from frogcli.synth.sequence.render import apply_sensor, render_people
from frogcli.synth.sequence.street import random_street, render_street

_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 1,
        cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]


@dataclass(frozen=True)
class SequenceInfo:
    """What :func:`write_stereo_sequence` wrote.

    Attributes
    ----------
    path : Path
    frames : int
    size : (int, int)
        ``(W, H)`` px.
    tracks : int
        People (track ids) in the sequence.
    boxes, counted_boxes : int
        Ground-truth lines, and those with ``conf`` 1.
    crops_available : int
        Usable crops in the people folder (each serves at most one track).
    people_in_view : (int, float, int)
        Min, mean and max of the people in view per frame (depth range, feet in the image).
    occlusion_frame_share : float
        Share of frames with a partially occluded person (see :func:`write_stereo_sequence`).
    ms_per_frame : float
        Rendering and writing time per frame pair (ms), the street's rendering apart.
    street_s : float
        Time to ray-cast the static street in both views, once per sequence (s).
    """

    path: Path
    frames: int
    size: tuple[int, int]
    tracks: int
    boxes: int
    counted_boxes: int
    crops_available: int
    people_in_view: tuple[int, float, int]
    occlusion_frame_share: float
    ms_per_frame: float
    street_s: float


def _check(config: StereoSequenceConfig, frames: int, size: tuple[int, int]) -> None:
    p, s = config.people, config.scene
    problems = []
    if frames < 1:
        problems.append(f"frames {frames} must be at least 1")
    if size[0] < 32 or size[1] < 32:
        problems.append(f"size {size[0]}x{size[1]} is too small (at least 32x32)")
    if config.fps <= 0:
        problems.append(f"fps {config.fps} must be positive")
    if not 0 <= p.count[0] <= p.count[1]:
        problems.append(f"people.count {list(p.count)} must be MIN <= MAX, both >= 0")
    for name, (lo, hi) in (("people.depth_m", p.depth_m), ("people.height_m", p.height_m),
                           ("people.speed_mps", p.speed_mps),
                           ("scene.building_depth_m", s.building_depth_m),
                           ("scene.clutter_depth_m", s.clutter_depth_m)):
        if not 0 < lo <= hi:
            problems.append(f"{name} {[lo, hi]} must be 0 < MIN <= MAX")
    if s.building_depth_m[0] < p.depth_m[1] + 1.5:
        problems.append(f"scene.building_depth_m starts at {s.building_depth_m[0]} m: keep it "
                        f"at least 1.5 m beyond people.depth_m's {p.depth_m[1]} m")
    if config.rig.height_m <= 0 or config.rig.baseline_m <= 0 or config.rig.focal_px <= 0:
        problems.append("rig.height_m, rig.baseline_m and rig.focal_px must be positive")
    if problems:
        raise ConfigError("; ".join(problems))


def write_stereo_sequence(
    people_dir: Path | str,
    out: Path | str,
    frames: int,
    seed: int,
    size: tuple[int, int] = (1400, 1024),
    config: StereoSequenceConfig | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SequenceInfo:
    """Render a rectified stereo pedestrian sequence and its ground truth into ``out``.

    Parameters
    ----------
    people_dir : Path
        Tight person crops (any image files, the person filling the height); with a
        ``labels.csv`` (``file, orientation_deg``) only the listed crops, with their angles.
    out : Path
        The sequence folder (written as a whole; an existing non-empty one only with
        ``force``).
    frames : int
    seed : int
        Everything random follows from it: the same seed, the same images and truth.
    size : (int, int)
        ``(W, H)`` px; the focal length scales with ``W``.
    config : StereoSequenceConfig, optional
    force : bool
    progress : callable, optional
        ``progress(done, total)`` after each frame.

    Returns
    -------
    SequenceInfo
        A frame counts as partially occluded when someone with at least half of its mask
        inside the image has 10-90 % of that part hidden by nearer people or objects.

    Raises
    ------
    DataError
        The people folder is missing, holds no image, or has a bad ``labels.csv``.
    ConfigError
        Bad frame count, size or config values.
    OutputExistsError
        ``out`` exists, is not empty, and ``force`` is false.
    """
    config = config or StereoSequenceConfig()
    size = (int(size[0]), int(size[1]))
    _check(config, frames, size)
    out = Path(out)
    check_dir_writable(out, force)
    crops = read_crops(Path(people_dir))
    scene_seq, crowd_seq, noise_seq = np.random.SeedSequence(seed).spawn(3)
    camera = sequence_camera(size, config.rig)
    pose = rig_pose(config.rig)
    street = random_street(config.scene, camera, np.random.default_rng(scene_seq))
    crowd = Crowd(crops, config, camera, np.random.default_rng(crowd_seq))
    noise_rng = np.random.default_rng(noise_seq)
    gain = 1.0 + float(noise_rng.choice([-1.0, 1.0])) * config.sensor.gain_difference
    start = time.perf_counter()
    left_static = render_street(street, camera, pose)
    right_static = render_street(street, camera, pose, right=True)
    street_s = time.perf_counter() - start
    start = time.perf_counter()
    gt_lines: list[str] = []
    people_lines: list[str] = []
    in_view: list[int] = []
    occluded_frames = 0
    counted = 0
    writes: list[Future] = []
    # PNG encoding releases the GIL: it overlaps the next frame's rendering
    with atomic_dir(out, force) as tmp, ThreadPoolExecutor(2) as pool:
        for sub in ("left", "right", "gt"):
            (tmp / sub).mkdir()
        for frame in range(1, frames + 1):
            walkers = crowd.step()
            left, right, truth = render_people(left_static, right_static, walkers, camera, pose)
            name = f"{frame:06d}.png"
            writes.append(pool.submit(_write_png, tmp / "left" / name,
                                      apply_sensor(left, 1.0, config.sensor, noise_rng)))
            writes.append(pool.submit(_write_png, tmp / "right" / name,
                                      apply_sensor(right, gain, config.sensor, noise_rng)))
            while len(writes) > 4:  # a few frames in flight, no more (memory)
                writes.pop(0).result()
            people = []
            for t in sorted(truth, key=lambda t: t.walker.id):
                conf = int(t.visibility >= 0.25 and 2.0 <= t.ground[1] <= 25.0
                           and t.inside >= 0.5)
                counted += conf
                box = [round(b, 2) for b in t.box]
                gt_lines.append(f"{frame},{t.walker.id},{box[0]:.2f},{box[1]:.2f},"
                                f"{box[2]:.2f},{box[3]:.2f},{conf},1,{t.visibility:.4f}")
                people.append({"id": t.walker.id,
                               "ground": [round(t.ground[0], 4), round(t.ground[1], 4)],
                               "orientation_deg": t.walker.orientation_deg,
                               "height_m": round(t.walker.height_m, 4),
                               "visibility": round(t.visibility, 4), "box": box,
                               "source": t.walker.source, "mirrored": t.walker.mirrored,
                               "conf": conf})
            people_lines.append(json.dumps({"frame": frame, "people": people}))
            in_view.append(sum(int(crowd.in_view(w.position)) for w in walkers))
            occluded_frames += int(any(t.inside >= 0.5 and 0.1 <= t.occluded <= 0.9
                                       for t in truth))
            if progress is not None:
                progress(frame, frames)
        for write in writes:
            write.result()
        seconds = time.perf_counter() - start
        info = SequenceInfo(out, frames, size, len(crowd.used), len(gt_lines), counted,
                            len(crops), (min(in_view), float(np.mean(in_view)), max(in_view)),
                            occluded_frames / frames, 1000.0 * seconds / frames, street_s)
        (tmp / "gt" / "gt.txt").write_text("".join(line + "\n" for line in gt_lines),
                                           encoding="utf-8")
        (tmp / "gt" / "people.jsonl").write_text("".join(line + "\n" for line in people_lines),
                                                 encoding="utf-8")
        provenance = _provenance(info, Path(people_dir), seed, config, crowd, gain)
        (tmp / "gt" / "provenance.json").write_text(json.dumps(provenance, indent=2) + "\n",
                                                    encoding="utf-8")
        (tmp / "seqinfo.ini").write_text(
            f"[Sequence]\nname={out.name}\nimDir=left\nframeRate={config.fps:g}\n"
            f"seqLength={frames}\nimWidth={size[0]}\nimHeight={size[1]}\nimExt=.png\n",
            encoding="utf-8")
        write_rig(tmp / "rig.yaml", synthetic_rig(camera))
        write_ground(tmp / "ground.yaml", true_plane(pose, camera),
                     provenance={"generator": "frog synth stereo-sequence", "seed": seed})
    return info


def _write_png(path: Path, image: np.ndarray) -> None:
    # noisy frames hardly compress: Huffman coding only, twice as fast as the default
    if not cv2.imwrite(str(path), image, _PNG):
        raise DataError(f"could not write image {path}: check the free space and the folder")


def _provenance(info: SequenceInfo, people_dir: Path, seed: int,
                config: StereoSequenceConfig, crowd: Crowd, gain: float) -> dict:
    return {
        "generator": "frog synth stereo-sequence",
        "frog_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "seed": seed,
        "people_dir": str(people_dir),
        "frames": info.frames,
        "size": list(info.size),
        "config": config_to_dict(config),
        "right_gain": gain,
        "counts": {
            "tracks": info.tracks, "gt_boxes": info.boxes, "gt_boxes_counted": info.counted_boxes,
            "crops_available": info.crops_available,
            "crops_exhausted": info.tracks == info.crops_available,
            "people_in_view": {"min": info.people_in_view[0],
                               "mean": round(info.people_in_view[1], 3),
                               "max": info.people_in_view[2]},
            "occlusion_frame_share": round(info.occlusion_frame_share, 4),
        },
        "occlusion_rule": "a frame counts when someone with >= 50 % of its mask in the image "
                          "has 10-90 % of that part hidden by nearer people or objects",
        "mask": "silhouette prior refined by GrabCut (seeded; rows it loses keep the "
                "silhouette), feathered",
        "crops_used": [{"id": w.id, "source": w.source, "mirrored": w.mirrored,
                        "orientation_deg": w.orientation_deg, "height_m": round(w.height_m, 4),
                        "speed_mps": round(w.speed_mps, 4)} for w in crowd.used],
        "ms_per_frame": round(info.ms_per_frame, 1),
        "street_s": round(info.street_s, 2),
    }

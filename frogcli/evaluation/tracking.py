"""Multi-object tracking evaluation of a ``frog run`` output (``tracking``).

A sequence folder is either one written by ``frog synth stereo-sequence`` (``left/``,
``right/``, ``gt/gt.txt``, maybe ``gt/people.jsonl``) or a MOTChallenge sequence
(``seqinfo.ini``, ``img1/``, ``gt/gt.txt``). ``--run OUT`` names the output folder of
``frog run`` on it: ``OUT/tracks.txt`` (MOT format), ``OUT/run.json`` (``fps``) and
``OUT/detections.jsonl`` (the tracks' orientation and ground position).

Metrics are those of the MOTChallenge benchmark at IoU 0.5, computed by TrackEval's metric
classes (``HOTA``, ``CLEAR``, ``Identity``) on the data its ``MotChallenge2DBox`` dataset
would build: per frame, the ground-truth and tracker ids (relabelled 0..n-1) and their IoU.
HOTA, DetA, AssA and LocA are the means over TrackEval's 19 localisation thresholds
alpha = 0.05 ... 0.95. MOTP is TrackEval's: the mean IoU of the CLEAR matches (a similarity,
1 is perfect), not the distance (1 - IoU) py-motmetrics reports.

Frames and the ground truth:

* Frame numbers come from the files (``gt.txt``, ``tracks.txt``, the image names), never from
  positions in a folder. The frames evaluated are 1..``seqLength`` of ``seqinfo.ini`` together
  with every frame that ``gt.txt``, ``tracks.txt`` or ``detections.jsonl`` names. A frame the
  ground truth annotates but whose image is missing stays in: its people are misses for any
  tracker (as in the benchmark); their number is reported (``fn_without_image``).
* Ignore regions: a ground-truth row with ``conf`` 0, or of a MOT16/17 distractor class
  (2 person on vehicle, 7 static person, 8 distractor, 12 reflection), is not scored. As in
  the MOT16/17 devkit and TrackEval's preprocessing, each frame's tracker boxes are first
  matched to all ground-truth rows of the frame (Hungarian on IoU, IoU >= 0.5); a box matched
  to such a row is removed, neither a true nor a false positive. Unlike TrackEval, a ``conf``
  0 row of the pedestrian class also absorbs its box (TrackEval drops such rows without it):
  the generated sequences mark people nearly hidden, too near, too far or mostly outside the
  image that way, and a detector is not to blame for finding them. Rows of other classes
  (vehicles, occluders) with ``conf`` 1 are dropped and absorb nothing, as in TrackEval.
  Both counts are reported (``ignored_gt_boxes``, ``ignored_track_boxes``).
* Boxes past the image border are kept as they are (counted in ``gt_boxes_past_border``).

Where the ground truth has ``gt/people.jsonl``, each CLEAR match (the per-frame matching of
the MOTA count) also scores the track's attributes from ``detections.jsonl`` (same
``frame_number`` and id): the orientation error (degrees, circular, people whose orientation
is null skipped) and the ground-position error relative to depth,
``|track [X, Z] - true [X, Z]| / true Z``, from ``ground`` and, apart, from ``ground_stereo``.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from frogcli.errors import ConfigError, DataError
from frogcli.evaluation.datasets import DatasetKind, EvalOptions, EvalReport
from frogcli.evaluation.mot import MotFile, read_mot, read_seqinfo
from frogcli.evaluation.plots import agg_figure
from frogcli.geometry.boxes import box_intersections
from frogcli.io.atomic import atomic_dir, check_dir_writable
from frogcli.io.images import is_image_path

KIND = "tracking"
IOU_THRESHOLD = 0.5
PEDESTRIAN_CLASS = 1
UNKNOWN_CLASS = -1
DISTRACTOR_CLASSES = (2, 7, 8, 12)
TRACKEVAL_PIP = "pip install --no-deps trackeval==1.3.0"
_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class TrackingSequence:
    """A sequence folder with MOT ground truth.

    Attributes
    ----------
    name : str
    root : Path
    gt : Path
        ``gt/gt.txt``.
    images : Path or None
        Image folder (``imDir`` of ``seqinfo.ini``, else ``left/`` or ``img1/``).
    people : Path or None
        ``gt/people.jsonl`` (orientation and ground truth per person), when present.
    seqinfo : dict of str
        The ``[Sequence]`` section of ``seqinfo.ini`` (empty without one).
    """

    name: str
    root: Path
    gt: Path
    images: Path | None
    people: Path | None
    seqinfo: dict[str, str]

    def image_frames(self) -> set[int] | None:
        """Frame numbers of the images (from their names), ``None`` without numbered images."""
        if self.images is None or not self.images.is_dir():
            return None
        numbers = set()
        for p in self.images.iterdir():
            match = re.search(r"(\d+)$", p.stem)
            if match and is_image_path(p):
                numbers.add(int(match.group(1)))
        return numbers or None

    def seq_length(self) -> int | None:
        return _int_or_none(self.seqinfo.get("seqlength"))

    def image_size(self) -> tuple[int, int] | None:
        w, h = _int_or_none(self.seqinfo.get("imwidth")), _int_or_none(self.seqinfo.get("imheight"))
        return (w, h) if w and h else None


def _int_or_none(text: str | None) -> int | None:
    try:
        return int(str(text).strip())
    except ValueError:
        return None


def find_sequence(path: Path) -> TrackingSequence | None:
    """The tracking sequence at ``path``, or ``None`` when it is not one.

    A generated sequence has ``gt/gt.txt`` and ``left/``; a MOTChallenge one
    ``seqinfo.ini``, ``img1/`` (or its ``imDir``) and ``gt/gt.txt``.
    """
    root = Path(path)
    gt = root / "gt" / "gt.txt"
    if not root.is_dir() or not gt.is_file():
        return None
    info_path = root / "seqinfo.ini"
    try:
        seqinfo = read_seqinfo(info_path)
    except DataError:
        seqinfo = {}
    im_dir = root / seqinfo["imdir"] if seqinfo.get("imdir") else None
    if im_dir is not None and im_dir.is_dir() and info_path.is_file():
        images = im_dir
    elif (root / "left").is_dir():
        images = root / "left"
    elif info_path.is_file() and (root / "img1").is_dir():
        images = root / "img1"
    else:
        return None
    people = root / "gt" / "people.jsonl"
    return TrackingSequence(seqinfo.get("name") or root.name, root, gt, images,
                            people if people.is_file() else None, seqinfo)


def _recognise(path: Path) -> bool:
    return find_sequence(path) is not None


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of every box of ``a`` with every box of ``b``.

    Parameters
    ----------
    a : (N, 4) float
    b : (M, 4) float
        ``[x, y, w, h]`` px.

    Returns
    -------
    (N, M) float64 in [0, 1]; 0 where a box has no area (TrackEval's convention).
    """
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    inter = box_intersections(a, b)
    area_a = a[:, 2] * a[:, 3]
    area_b = b[:, 2] * b[:, 3]
    union = area_a[:, None] + area_b[None, :] - inter
    valid = (area_a[:, None] > _EPS) & (area_b[None, :] > _EPS) & (union > _EPS)
    return np.where(valid, inter / np.where(valid, union, 1.0), 0.0)


@dataclass(frozen=True)
class PreparedSequence:
    """Ground truth and tracker output per frame, ready for TrackEval's metrics.

    Attributes
    ----------
    frames : (T,) int
        The frame number of each timestep.
    data : dict
        TrackEval's sequence data: ``gt_ids``, ``tracker_ids`` (per timestep, ids relabelled
        0..n-1), ``similarity_scores`` (per timestep, (gt, tracker) IoU), ``num_timesteps``,
        ``num_gt_ids``, ``num_tracker_ids``, ``num_gt_dets``, ``num_tracker_dets``.
    gt_ids, tracker_ids : list of (n_t,) int
        The ids as written in the files, per timestep.
    ignored_gt, ignored_tracks : (T,) int
        Ground-truth rows not scored, tracker boxes removed by the ignore regions, per frame.
    """

    frames: np.ndarray
    data: dict[str, Any]
    gt_ids: list[np.ndarray]
    tracker_ids: list[np.ndarray]
    ignored_gt: np.ndarray
    ignored_tracks: np.ndarray


def _relabel(per_frame: list[np.ndarray]) -> tuple[list[np.ndarray], int]:
    unique = np.unique(np.concatenate([np.zeros(0, np.int64), *per_frame]))
    return [np.searchsorted(unique, ids).astype(int) for ids in per_frame], int(unique.size)


def prepare_sequence(gt: MotFile, tracks: MotFile, frames: list[int] | np.ndarray
                     ) -> PreparedSequence:
    """Match away the ignore regions and build TrackEval's data for ``frames``.

    Parameters
    ----------
    gt : MotFile
        Ground truth (``conf`` 0 or a distractor class: ignore region).
    tracks : MotFile
        Tracker output.
    frames : sequence of int
        Frame numbers to evaluate, one timestep each (rows of other frames are left out).

    Returns
    -------
    PreparedSequence
    """
    frames = np.asarray(sorted({int(f) for f in frames}), np.int64)
    counted = (gt.conf != 0) & np.isin(gt.classes, (PEDESTRIAN_CLASS, UNKNOWN_CLASS))
    absorbing = (gt.conf == 0) | np.isin(gt.classes, DISTRACTOR_CLASSES)
    gt_rows = _rows_by_frame(gt.frames)
    tr_rows = _rows_by_frame(tracks.frames)
    empty = np.zeros(0, np.int64)
    gt_ids, tr_ids, sims = [], [], []
    ignored_gt = np.zeros(frames.size, np.int64)
    ignored_tracks = np.zeros(frames.size, np.int64)
    for t, frame in enumerate(frames):
        g = gt_rows.get(int(frame), empty)
        k = tr_rows.get(int(frame), empty)
        iou = box_iou(gt.boxes[g], tracks.boxes[k])
        remove = np.zeros(k.size, bool)
        if g.size and k.size and absorbing[g].any():
            scores = np.where(iou >= IOU_THRESHOLD - _EPS, iou, 0.0)
            rows, cols = linear_sum_assignment(-scores)
            hit = scores[rows, cols] > _EPS
            remove[cols[hit & absorbing[g][rows]]] = True
        keep_gt = counted[g]
        ignored_gt[t] = int(np.count_nonzero(~keep_gt))
        ignored_tracks[t] = int(np.count_nonzero(remove))
        gt_ids.append(gt.ids[g][keep_gt])
        tr_ids.append(tracks.ids[k][~remove])
        sims.append(iou[keep_gt][:, ~remove])
    gt_dense, n_gt = _relabel(gt_ids)
    tr_dense, n_tr = _relabel(tr_ids)
    data = {
        "num_timesteps": int(frames.size), "seq": "sequence",
        "gt_ids": gt_dense, "tracker_ids": tr_dense, "similarity_scores": sims,
        "num_gt_ids": n_gt, "num_tracker_ids": n_tr,
        "num_gt_dets": int(sum(ids.size for ids in gt_ids)),
        "num_tracker_dets": int(sum(ids.size for ids in tr_ids)),
    }
    return PreparedSequence(frames, data, gt_ids, tr_ids, ignored_gt, ignored_tracks)


def _rows_by_frame(frames: np.ndarray) -> dict[int, np.ndarray]:
    order = np.argsort(frames, kind="stable")
    values, starts = np.unique(frames[order], return_index=True)
    return {int(v): rows for v, rows in zip(values, np.split(order, starts[1:]), strict=True)}


def _trackeval_metric_classes() -> tuple[type, type, type]:
    try:
        # trackeval/__init__ imports all its dataset readers, and one of them prints a line
        # when pycocotools is missing; the metric classes need none of them. Keep stdout
        # clean (--json prints there).
        with contextlib.redirect_stdout(io.StringIO()):
            from trackeval.metrics import CLEAR, HOTA, Identity
    except ImportError as err:
        raise ConfigError(f"the tracking evaluation needs TrackEval ({err}): "
                          f"{TRACKEVAL_PIP}") from None
    return HOTA, CLEAR, Identity


def trackeval_metrics(prepared: PreparedSequence) -> dict[str, dict[str, Any]]:
    """TrackEval's HOTA, CLEAR and Identity results on a prepared sequence.

    Returns
    -------
    dict
        ``{"HOTA": {...}, "CLEAR": {...}, "Identity": {...}}``, TrackEval's fields (HOTA's
        are (19,) arrays over its ``alpha`` = 0.05 ... 0.95, included).
    """
    hota_class, clear, identity = _trackeval_metric_classes()
    config = {"THRESHOLD": IOU_THRESHOLD, "PRINT_CONFIG": False}
    hota = hota_class()
    return {"HOTA": {**hota.eval_sequence(prepared.data), "alpha": hota.array_labels},
            "CLEAR": clear(config).eval_sequence(prepared.data),
            "Identity": identity(config).eval_sequence(prepared.data)}


@dataclass(frozen=True)
class ClearFrames:
    """The CLEAR matching frame by frame (TrackEval's CLEAR gives only totals).

    Attributes
    ----------
    tp, fp, fn, idsw : (T,) int
        Per timestep.
    matches : list of (int, int, int, float)
        ``(frame, gt id, track id, IoU)`` of every match, ids as in the files.
    """

    tp: np.ndarray
    fp: np.ndarray
    fn: np.ndarray
    idsw: np.ndarray
    matches: list[tuple[int, int, int, float]]


def clear_frames(prepared: PreparedSequence, threshold: float = IOU_THRESHOLD) -> ClearFrames:
    """The per-frame CLEAR matching, step for step as TrackEval's ``CLEAR.eval_sequence``.

    A ground-truth id keeps the track it was matched to in the previous frame when their IoU
    reaches ``threshold`` (a bonus of 1000 in the assignment), the rest is matched by IoU
    (Hungarian); an ID switch is a match to another track than the id's last match, however
    long ago.
    """
    data = prepared.data
    n = data["num_timesteps"]
    tp, fp, fn, idsw = (np.zeros(n, np.int64) for _ in range(4))
    last = np.full(data["num_gt_ids"], np.nan)
    previous = np.full(data["num_gt_ids"], np.nan)
    matches = []
    for t, (g, k) in enumerate(zip(data["gt_ids"], data["tracker_ids"], strict=True)):
        if g.size == 0 or k.size == 0:
            # As TrackEval: such a frame leaves the previous matches in place.
            fp[t], fn[t] = k.size, g.size
            continue
        sim = data["similarity_scores"][t]
        score = 1000.0 * (k[None, :] == previous[g][:, None]) + sim
        score[sim < threshold - _EPS] = 0
        rows, cols = linear_sum_assignment(-score)
        hit = score[rows, cols] > _EPS
        rows, cols = rows[hit], cols[hit]
        mg, mk = g[rows], k[cols]
        idsw[t] = int(np.sum(~np.isnan(last[mg]) & (last[mg] != mk)))
        last[mg] = mk
        previous[:] = np.nan
        previous[mg] = mk
        tp[t], fn[t], fp[t] = rows.size, g.size - rows.size, k.size - rows.size
        frame = int(prepared.frames[t])
        matches += [(frame, int(prepared.gt_ids[t][r]), int(prepared.tracker_ids[t][c]),
                     float(sim[r, c])) for r, c in zip(rows, cols, strict=True)]
    return ClearFrames(tp, fp, fn, idsw, matches)


def read_jsonl(path: Path, what: str) -> list[dict[str, Any]]:
    """The JSON objects of a JSON-lines file, one a line (blank lines skipped).

    Raises
    ------
    DataError
        The file is missing, or a line is not a JSON object (its number is named).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{what} {path} does not exist: check the path")
    records = []
    with open(path, encoding="utf-8") as fh:
        for number, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as err:
                raise DataError(f"{path} line {number}: not JSON ({err.msg}): write one JSON "
                                "object per line") from None
            if not isinstance(record, dict):
                raise DataError(f"{path} line {number}: not a JSON object: write one object "
                                "per line")
            records.append(record)
    return records


@dataclass(frozen=True)
class RunOutput:
    """What ``frog eval`` reads of a ``frog run`` output folder.

    Attributes
    ----------
    root : Path
    tracks : MotFile
        ``tracks.txt``.
    info : dict
        ``run.json``.
    frames : list of int
        ``frame_number`` of every frame in ``detections.jsonl`` (empty without it).
    tracks_by_key : dict
        ``(frame_number, id) -> track record`` of ``detections.jsonl``.
    """

    root: Path
    tracks: MotFile
    info: dict[str, Any]
    frames: list[int]
    tracks_by_key: dict[tuple[int, int], dict[str, Any]]

    @property
    def fps(self) -> float:
        return float(self.info["fps"])


def read_run(out: Path, need_detections: bool = False) -> RunOutput:
    """Read ``OUT/tracks.txt``, ``OUT/run.json`` and (when present) ``OUT/detections.jsonl``.

    Parameters
    ----------
    out : Path
        Output folder of ``frog run``.
    need_detections : bool
        ``detections.jsonl`` must exist (the ground truth has attributes to score).

    Raises
    ------
    DataError
        A file is missing or malformed (named, with the line).
    """
    out = Path(out)
    hint = "pass --run the output folder of frog run"
    if not out.is_dir():
        raise DataError(f"run folder {out} does not exist: {hint}")
    for name in ("tracks.txt", "run.json", *(("detections.jsonl",) if need_detections else ())):
        if not (out / name).is_file():
            raise DataError(f"{out / name} does not exist: {hint} (it writes {name})")
    tracks = read_mot(out / "tracks.txt", "tracker output")
    try:
        info = json.loads((out / "run.json").read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise DataError(f"{out / 'run.json'} line {err.lineno}: not JSON ({err.msg}): re-run "
                        "frog run") from None
    if not isinstance(info, dict) or not isinstance(info.get("fps"), int | float):
        raise DataError(f"{out / 'run.json'} has no number 'fps': re-run frog run")
    frames: list[int] = []
    by_key: dict[tuple[int, int], dict[str, Any]] = {}
    path = out / "detections.jsonl"
    if path.is_file():
        for number, record in enumerate(read_jsonl(path, "detections"), 1):
            try:
                frame = int(record["frame_number"])
                for track in record.get("tracks") or []:
                    by_key[(frame, int(track["id"]))] = track
            except (KeyError, TypeError, ValueError):
                raise DataError(f"{path} record {number}: needs 'frame_number' and tracks with "
                                "'id': re-run frog run") from None
            frames.append(frame)
    return RunOutput(out, tracks, info, frames, by_key)


def read_people(path: Path) -> dict[tuple[int, int], dict[str, Any]]:
    """``gt/people.jsonl`` as ``(frame, id) -> person``.

    Raises
    ------
    DataError
        A line is not ``{"frame": N, "people": [{"id": ..}, ..]}`` (file and line named).
    """
    people: dict[tuple[int, int], dict[str, Any]] = {}
    for number, record in enumerate(read_jsonl(path, "people ground truth"), 1):
        try:
            frame = int(record["frame"])
            for person in record["people"]:
                people[(frame, int(person["id"]))] = person
        except (KeyError, TypeError, ValueError):
            raise DataError(f"{path} record {number}: needs 'frame' and 'people' with 'id': "
                            "regenerate the sequence") from None
    return people


def _angle_error_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def _ground_error(track: Any, truth: Any) -> float | None:
    if track is None or truth is None or len(track) != 2 or len(truth) != 2 or truth[1] <= 0:
        return None
    return float(np.hypot(track[0] - truth[0], track[1] - truth[1]) / truth[1])


def attribute_errors(matches: list[tuple[int, int, int, float]],
                     people: dict[tuple[int, int], dict[str, Any]],
                     tracks: dict[tuple[int, int], dict[str, Any]]) -> list[dict[str, Any]]:
    """Orientation and ground errors of matched tracks.

    Parameters
    ----------
    matches : list of (frame, gt id, track id, IoU)
        The CLEAR matches.
    people : dict
        ``(frame, gt id) -> person`` of ``people.jsonl`` (``orientation_deg``, ``ground``).
    tracks : dict
        ``(frame_number, track id) -> track`` of ``detections.jsonl``.

    Returns
    -------
    list of dict
        Per match: ``frame, gt_id, track_id, iou``, ``orientation_error_deg`` (in [0, 180]),
        ``ground_error_rel``, ``ground_stereo_error_rel`` (each None when unknown) and
        ``in_detections`` (the track was found in ``detections.jsonl``).
    """
    rows = []
    for frame, gt_id, track_id, iou in matches:
        person = people.get((frame, gt_id)) or {}
        track = tracks.get((frame, track_id))
        row = {"frame": frame, "gt_id": gt_id, "track_id": track_id, "iou": iou,
               "orientation_error_deg": None, "ground_error_rel": None,
               "ground_stereo_error_rel": None, "in_detections": track is not None}
        if track is not None:
            truth, guess = person.get("orientation_deg"), track.get("orientation_deg")
            if truth is not None and guess is not None:
                row["orientation_error_deg"] = _angle_error_deg(float(guess), float(truth))
            row["ground_error_rel"] = _ground_error(track.get("ground"), person.get("ground"))
            row["ground_stereo_error_rel"] = _ground_error(track.get("ground_stereo"),
                                                           person.get("ground"))
        rows.append(row)
    return rows


def _mean_of(rows: list[dict[str, Any]], key: str) -> tuple[float | None, int]:
    values = [r[key] for r in rows if r[key] is not None]
    return (float(np.mean(values)) if values else None), len(values)


@dataclass(frozen=True)
class TrackingResult:
    """Everything one evaluation found.

    Attributes
    ----------
    summary : dict
        JSON-ready metrics (the keys of ``--json``).
    prepared : PreparedSequence
    clear : ClearFrames
    hota : dict of (19,) float
        ``alpha``, ``HOTA``, ``DetA``, ``AssA``, ``LocA`` over the localisation thresholds.
    match_rows : list of dict
        :func:`attribute_errors` of the CLEAR matches.
    """

    summary: dict[str, Any]
    prepared: PreparedSequence
    clear: ClearFrames
    hota: dict[str, np.ndarray]
    match_rows: list[dict[str, Any]]


def evaluate_run(sequence: TrackingSequence, run: RunOutput) -> TrackingResult:
    """Score a run against a sequence's ground truth (see the module docstring).

    Returns
    -------
    TrackingResult
        Its summary holds ``frames, hota, mota, motp, idf1, id_switches, precision, recall,
        orientation_mae_deg, ground_error_rel, fps`` and more (``hota_deta``, ``hota_assa``,
        ``hota_loca``, ``tp``, ``fp``, ``fn``, ``mostly_tracked``, ...).
    """
    gt = read_mot(sequence.gt, "ground truth")
    people = read_people(sequence.people) if sequence.people is not None else None
    frames = {int(f) for f in gt.frames} | {int(f) for f in run.tracks.frames} | set(run.frames)
    if sequence.seq_length():
        frames |= set(range(1, sequence.seq_length() + 1))
    prepared = prepare_sequence(gt, run.tracks, sorted(frames))
    res = trackeval_metrics(prepared)
    clear = clear_frames(prepared)
    h, c, i = res["HOTA"], res["CLEAR"], res["Identity"]
    match_rows = attribute_errors(clear.matches, people or {}, run.tracks_by_key)
    orientation, n_orientation = _mean_of(match_rows, "orientation_error_deg")
    ground, n_ground = _mean_of(match_rows, "ground_error_rel")
    stereo, n_stereo = _mean_of(match_rows, "ground_stereo_error_rel")

    with_image = sequence.image_frames()
    gt_counted = {int(f) for f, ids in zip(prepared.frames, prepared.gt_ids, strict=True)
                  if ids.size}
    no_image = sorted(gt_counted - with_image) if with_image is not None else []
    no_image_t = np.isin(prepared.frames, no_image)
    size = sequence.image_size()
    past_border = 0
    if size is not None and len(gt):
        x0, y0 = gt.boxes[:, 0], gt.boxes[:, 1]
        x1, y1 = x0 + gt.boxes[:, 2], y0 + gt.boxes[:, 3]
        past_border = int(np.count_nonzero((x0 < 0) | (y0 < 0) | (x1 > size[0]) |
                                           (y1 > size[1])))
    n_frames = int(prepared.frames.size)
    summary = {
        "dataset": sequence.name,
        "frames": n_frames,
        "hota": float(np.mean(h["HOTA"])),
        "mota": float(c["MOTA"]),
        "motp": float(c["MOTP"]),
        "idf1": float(i["IDF1"]),
        "id_switches": int(c["IDSW"]),
        "precision": float(c["CLR_Pr"]),
        "recall": float(c["CLR_Re"]),
        "orientation_mae_deg": orientation,
        "ground_error_rel": ground,
        "fps": run.fps,
        "hota_deta": float(np.mean(h["DetA"])),
        "hota_assa": float(np.mean(h["AssA"])),
        "hota_loca": float(np.mean(h["LocA"])),
        "idp": float(i["IDP"]),
        "idr": float(i["IDR"]),
        "idsw_per_100_frames": 100.0 * int(c["IDSW"]) / max(1, n_frames),
        "tp": int(c["CLR_TP"]), "fp": int(c["CLR_FP"]), "fn": int(c["CLR_FN"]),
        "mostly_tracked": int(c["MT"]), "partially_tracked": int(c["PT"]),
        "mostly_lost": int(c["ML"]), "fragmentations": int(c["Frag"]),
        "gt_ids": int(prepared.data["num_gt_ids"]),
        "track_ids": int(prepared.data["num_tracker_ids"]),
        "ground_error_rel_stereo": stereo,
        "orientation_pairs": n_orientation, "ground_pairs": n_ground,
        "ground_stereo_pairs": n_stereo,
        "matches_missing_in_detections": sum(not r["in_detections"] for r in match_rows)
        if run.tracks_by_key else None,
        "iou_threshold": IOU_THRESHOLD,
        "ignored_gt_boxes": int(prepared.ignored_gt.sum()),
        "ignored_track_boxes": int(prepared.ignored_tracks.sum()),
        "gt_rows_skipped": gt.skipped,
        "gt_boxes_past_border": past_border,
        "gt_frames_without_image": len(no_image),
        "fn_without_image": int(clear.fn[no_image_t].sum()),
        "tracks_file": str(run.tracks.path),
        "gt_file": str(sequence.gt),
    }
    hota = {k: np.asarray(h[k], float) for k in ("alpha", "HOTA", "DetA", "AssA", "LocA")}
    return TrackingResult(summary, prepared, clear, hota, match_rows)


def _rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    def opt(value: float | None, fmt: str, unit: str = "") -> str:
        return "n/a (no ground truth)" if value is None else f"{value:{fmt}}{unit}"

    rows = [
        ("sequence", f"{s['dataset']}: {s['frames']} frames, {s['gt_ids']} people, "
                     f"{s['track_ids']} tracks"),
        ("HOTA", f"{s['hota']:.3f} (DetA {s['hota_deta']:.3f}, AssA {s['hota_assa']:.3f}, "
                 f"LocA {s['hota_loca']:.3f})"),
        ("MOTA / MOTP", f"{s['mota']:.3f} / {s['motp']:.3f} (MOTP: mean IoU of matches)"),
        ("IDF1", f"{s['idf1']:.3f} (IDP {s['idp']:.3f}, IDR {s['idr']:.3f})"),
        ("ID switches", f"{s['id_switches']} ({s['idsw_per_100_frames']:.2f} per 100 frames), "
                        f"{s['fragmentations']} fragmentations"),
        ("precision / recall", f"{s['precision']:.3f} / {s['recall']:.3f} (TP {s['tp']}, "
                               f"FP {s['fp']}, FN {s['fn']}, IoU >= {s['iou_threshold']})"),
        ("MT / PT / ML", f"{s['mostly_tracked']} / {s['partially_tracked']} / "
                         f"{s['mostly_lost']}"),
        ("orientation MAE", opt(s["orientation_mae_deg"], ".1f", " deg")
         + (f" ({s['orientation_pairs']} matches)" if s["orientation_mae_deg"] is not None
            else "")),
        ("ground error / Z", opt(s["ground_error_rel"], ".3f")
         + (f" (stereo {opt(s['ground_error_rel_stereo'], '.3f')})"
            if s["ground_error_rel"] is not None else "")),
        ("fps", f"{s['fps']:.1f}"),
        ("ignored", f"{s['ignored_gt_boxes']} gt boxes (conf 0 / distractors), "
                    f"{s['ignored_track_boxes']} track boxes on them, {s['gt_rows_skipped']} "
                    "empty gt boxes skipped"),
    ]
    if s["gt_frames_without_image"]:
        rows.append(("frames without image", f"{s['gt_frames_without_image']} annotated "
                     f"frames have no image ({s['fn_without_image']} misses)"))
    return rows


def write_reports(folder: Path, result: TrackingResult) -> list[str]:
    """Write ``per-frame.csv``, ``matches.csv``, ``metrics.json`` and two plots into ``folder``.

    Returns
    -------
    list of str
        The file names written.
    """
    folder = Path(folder)
    p, c = result.prepared, result.clear
    with open(folder / "per-frame.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["frame", "gt", "tracks", "tp", "fp", "fn", "id_switches",
                         "ignored_gt", "ignored_tracks"])
        for t, frame in enumerate(p.frames):
            writer.writerow([int(frame), p.gt_ids[t].size, p.tracker_ids[t].size, c.tp[t],
                             c.fp[t], c.fn[t], c.idsw[t], p.ignored_gt[t], p.ignored_tracks[t]])
    with open(folder / "matches.csv", "w", newline="") as fh:
        fields = ["frame", "gt_id", "track_id", "iou", "orientation_error_deg",
                  "ground_error_rel", "ground_stereo_error_rel", "in_detections"]
        writer = csv.DictWriter(fh, fields)
        writer.writeheader()
        writer.writerows(result.match_rows)
    metrics = {**result.summary,
               "hota_alpha": {k: [float(v) for v in arr] for k, arr in result.hota.items()}}
    (folder / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    _per_frame_figure(folder / "per-frame.png", result)
    _hota_figure(folder / "hota-alpha.png", result)
    return ["metrics.json", "per-frame.csv", "matches.csv", "per-frame.png", "hota-alpha.png"]


def _per_frame_figure(path: Path, result: TrackingResult) -> None:
    p, c, s = result.prepared, result.clear, result.summary
    fig = agg_figure((9, 3.6))
    ax = fig.subplots()
    ax.step(p.frames, c.fp, where="mid", label=f"FP ({s['fp']})")
    ax.step(p.frames, c.fn, where="mid", label=f"FN ({s['fn']})")
    switches = c.idsw > 0
    ax.bar(p.frames[switches], c.idsw[switches], color="red", width=0.8,
           label=f"ID switches ({s['id_switches']})")
    ax.set_xlabel("frame")
    ax.set_ylabel("boxes")
    ax.set_title(f"{s['dataset']}: MOTA {s['mota']:.3f}, IDF1 {s['idf1']:.3f}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def _hota_figure(path: Path, result: TrackingResult) -> None:
    h, s = result.hota, result.summary
    fig = agg_figure((5.5, 4))
    ax = fig.subplots()
    for key in ("HOTA", "DetA", "AssA", "LocA"):
        ax.plot(h["alpha"], h[key], marker=".", label=f"{key} (mean {np.mean(h[key]):.3f})")
    ax.set_xlabel("localisation threshold alpha (IoU)")
    ax.set_ylim(0, 1.02)
    ax.set_title(f"{s['dataset']}: HOTA {s['hota']:.3f}")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def evaluate_tracking(path: Path, options: EvalOptions) -> EvalReport:
    """``frog eval`` of a tracking sequence against ``options.extra["run"]``."""
    run_dir = options.extra.get("run")
    if run_dir is None:
        raise ConfigError("the tracking kind needs --run OUT (the output folder of frog run)")
    sequence = find_sequence(path)
    if sequence is None:
        raise DataError(f"{path} is no tracking sequence: expected gt/gt.txt with left/ "
                        "(frog synth stereo-sequence) or seqinfo.ini and img1/ (MOTChallenge)")
    if options.output is not None:
        check_dir_writable(options.output, options.force)
    run = read_run(Path(run_dir), need_detections=sequence.people is not None)
    result = evaluate_run(sequence, run)
    files: list[Path] = []
    if options.output is not None:
        with atomic_dir(options.output, options.force) as tmp:
            names = write_reports(tmp, result)
        files = [options.output / n for n in names]
    return EvalReport(KIND, str(path), result.summary, _rows(result.summary), files)


DATASET_KIND = DatasetKind(
    KIND, "a tracking sequence (gt/gt.txt with left/, or MOTChallenge seqinfo.ini, img1/, "
    "gt/gt.txt) scored against --run OUT of frog run",
    _recognise, evaluate_tracking)

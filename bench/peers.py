"""The tracking peer frog must beat on real footage: OpenCV's HOG people detector + SORT.

Detector: ``cv2.HOGDescriptor()`` with ``HOGDescriptor_getDefaultPeopleDetector()`` (Dalal &
Triggs' INRIA linear SVM, 64x128 window), ``detectMultiScale`` as OpenCV's own
``peopledetect`` sample runs it: winStride 8, padding 8, scale 1.05, hit threshold 0, the
default grouping of overlapping windows (groupThreshold 2). Images are not upsampled: the
window holds a person of 96 px, and the usual recipes run 640x480 footage as it is (some even
shrink it); on TUD-Campus every annotated person is at least 129 px tall. Measured there
(detections alone, IoU 0.5): x2 gives recall 0.51 instead of 0.50 but precision 0.68 instead
of 0.80, at about 4x the time. ``upscale`` is there for footage of smaller people.

The detector's rectangle is its 64x128 window, in which the person fills the middle 3/4 of
the height (INRIA's 16 px margins). It becomes the person's extent (the MOT box) with the
project's window convention (person height = 0.75 x window height, same centre, feet
window_h / 8 above the window's bottom) and the standard pedestrian aspect ratio of the
Caltech benchmark (width = 0.41 x height, Dollar et al. 2012), not a ratio fitted to any
test sequence.

Tracker: SORT (Bewley et al., ICIP 2016), written from its paper and reference code: a
constant-velocity Kalman filter on (cx, cy, area, aspect) with the reference noise settings,
Hungarian association on IoU (a match needs IoU >= 0.3), a track dies after max_age = 1 frame
without a detection and is reported once it has min_hits = 3 consecutive hits (or during the
first 3 frames). Reported boxes are the filter's updated state, as in the reference code.

Usage: python bench/peers.py --seq SEQ -o OUT [--force]
   then: frog eval --dataset SEQ --run OUT
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from frogcli.evaluation.mot import read_seqinfo
from frogcli.evaluation.mot import write_mot as _write_mot
from frogcli.evaluation.tracking import box_iou
from frogcli.io.atomic import atomic_path, check_dir_writable
from frogcli.io.images import images_in, read_image

WIN_STRIDE = (8, 8)
PADDING = (8, 8)
SCALE = 1.05
HIT_THRESHOLD = 0.0
GROUP_THRESHOLD = 2
PERSON_SHARE = 0.75
ASPECT = 0.41
IOU_MIN = 0.3
MAX_AGE = 1
MIN_HITS = 3

MotRow = tuple[int, int, float, float, float, float, float]


def window_to_box(windows: np.ndarray) -> np.ndarray:
    """The person's extent in detector windows.

    Parameters
    ----------
    windows : (N, 4) float
        ``[x, y, w, h]`` px of 64x128-convention windows.

    Returns
    -------
    (N, 4) float64
        ``[x, y, w, h]`` px: height 0.75 window heights, top window_h / 8 below the
        window's top, width 0.41 x height about the window's centre.
    """
    windows = np.asarray(windows, np.float64).reshape(-1, 4)
    h = PERSON_SHARE * windows[:, 3]
    w = ASPECT * h
    cx = windows[:, 0] + windows[:, 2] / 2
    top = windows[:, 1] + windows[:, 3] / 8
    return np.stack([cx - w / 2, top, w, h], axis=1)


def hog_people(image: np.ndarray, hog: cv2.HOGDescriptor,
               upscale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's default people detector on one image.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR
    hog : cv2.HOGDescriptor
        With the default people SVM set.
    upscale : float
        Resize factor before detecting (1: as is); boxes come back in input pixels.

    Returns
    -------
    boxes : (N, 4) float64
        Person extents ``[x, y, w, h]`` px (see :func:`window_to_box`).
    scores : (N,) float64
        SVM scores.
    """
    scan = image if upscale == 1.0 else cv2.resize(image, None, fx=upscale, fy=upscale,
                                                   interpolation=cv2.INTER_LINEAR)
    rects, weights = hog.detectMultiScale(scan, hitThreshold=HIT_THRESHOLD,
                                          winStride=WIN_STRIDE, padding=PADDING, scale=SCALE,
                                          groupThreshold=GROUP_THRESHOLD)
    rects = np.asarray(rects, np.float64).reshape(-1, 4) / upscale
    return window_to_box(rects), np.asarray(weights, np.float64).reshape(-1)


def default_hog() -> cv2.HOGDescriptor:
    """``cv2.HOGDescriptor()`` with OpenCV's default people SVM."""
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    return hog


def _to_z(box: np.ndarray) -> np.ndarray:
    x, y, w, h = box
    return np.array([x + w / 2, y + h / 2, w * h, w / h])


def _to_box(state: np.ndarray) -> np.ndarray:
    cx, cy, s, r = state[:4]
    w = np.sqrt(max(s * r, 0.0))
    h = s / w if w > 0 else 0.0
    return np.array([cx - w / 2, cy - h / 2, w, h])


_F = np.eye(7)
_F[0, 4] = _F[1, 5] = _F[2, 6] = 1.0
_H = np.eye(4, 7)


@dataclass
class SortTrack:
    """One SORT track: a Kalman filter on ``[cx, cy, s, r, vcx, vcy, vs]``.

    Noise as in the reference code: R = diag(1, 1, 10, 10), P0 = 10 (10000 on the
    unobserved velocities), Q = I with 0.01 on the velocities and 1e-4 on the area rate.
    """

    ident: int
    x: np.ndarray
    score: float
    P: np.ndarray = field(default_factory=lambda: np.diag([10.0] * 4 + [10000.0] * 3))
    time_since_update: int = 0
    hits: int = 0
    hit_streak: int = 0

    _R = np.diag([1.0, 1.0, 10.0, 10.0])
    _Q = np.diag([1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4])

    def predict(self) -> None:
        if self.x[2] + self.x[6] <= 0:
            self.x[6] = 0.0
        self.x = _F @ self.x
        self.P = _F @ self.P @ _F.T + self._Q
        if self.time_since_update > 0:
            self.hit_streak = 0
        self.time_since_update += 1

    def update(self, box: np.ndarray, score: float) -> None:
        y = _to_z(box) - _H @ self.x
        S = _H @ self.P @ _H.T + self._R
        K = self.P @ _H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        self.P = (np.eye(7) - K @ _H) @ self.P
        self.score = score
        self.time_since_update = 0
        self.hits += 1
        self.hit_streak += 1

    def box(self) -> np.ndarray:
        return _to_box(self.x)


class Sort:
    """SORT's online tracker: ``step(boxes, scores)`` once per frame.

    Parameters
    ----------
    max_age, min_hits : int
    iou_min : float
    """

    def __init__(self, max_age: int = MAX_AGE, min_hits: int = MIN_HITS,
                 iou_min: float = IOU_MIN) -> None:
        self.max_age = max_age
        self.min_hits = min_hits
        self.iou_min = iou_min
        self.tracks: list[SortTrack] = []
        self.frame_count = 0
        self._next_id = 1

    def step(self, boxes: np.ndarray, scores: np.ndarray) -> list[tuple[int, np.ndarray, float]]:
        """Advance one frame with its detections ``(N, 4) [x, y, w, h]``.

        Returns
        -------
        list of (id, (4,) box, score)
            The tracks reported in this frame (ids from 1).
        """
        self.frame_count += 1
        for track in self.tracks:
            track.predict()
        self.tracks = [t for t in self.tracks if np.all(np.isfinite(t.x))]
        predicted = np.array([t.box() for t in self.tracks]).reshape(-1, 4)
        boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
        iou = box_iou(boxes, predicted)
        matched_dets: set[int] = set()
        if iou.size:
            rows, cols = linear_sum_assignment(-iou)
            for r, c in zip(rows, cols, strict=True):
                if iou[r, c] >= self.iou_min:
                    self.tracks[c].update(boxes[r], float(scores[r]))
                    matched_dets.add(int(r))
        for r in range(boxes.shape[0]):
            if r not in matched_dets:
                x = np.zeros(7)
                x[:4] = _to_z(boxes[r])
                self.tracks.append(SortTrack(self._next_id, x, float(scores[r])))
                self._next_id += 1
        out = [(t.ident, t.box(), t.score) for t in self.tracks if t.time_since_update < 1 and
               (t.hit_streak >= self.min_hits or self.frame_count <= self.min_hits)]
        self.tracks = [t for t in self.tracks if t.time_since_update <= self.max_age]
        return out


def _track_frames(image_paths: list[Path], frame_numbers: list[int], upscale: float):
    """Per image: its MOT rows, as soon as the image is tracked (a generator)."""
    if len(image_paths) != len(frame_numbers):
        raise ValueError("one frame number per image")
    hog, sort = default_hog(), Sort()
    previous = None
    for path, frame in zip(image_paths, frame_numbers, strict=True):
        for _ in range(int(frame) - previous - 1 if previous is not None else 0):
            sort.step(np.zeros((0, 4)), np.zeros(0))
        boxes, scores = hog_people(read_image(path), hog, upscale)
        yield [(int(frame), ident, *(float(v) for v in box), score)
               for ident, box, score in sort.step(boxes, scores)]
        previous = int(frame)


def hog_sort(image_paths: list[Path], frame_numbers: list[int],
             upscale: float = 1.0) -> list[MotRow]:
    """HOG people detector + SORT on a sequence of images.

    Parameters
    ----------
    image_paths : list of Path
        The images in time order.
    frame_numbers : list of int
        Their frame numbers (e.g. from the file names). A gap (a missing image) is a frame
        without detections for the tracker, so its motion model keeps the real time step.
    upscale : float
        Resize factor before detecting.

    Returns
    -------
    list of (frame, id, x, y, w, h, conf)
        MOT rows, box in px, conf the last matched detection's SVM score.
    """
    return [row for rows in _track_frames(image_paths, frame_numbers, upscale) for row in rows]


def write_mot(path: Path, rows: list[MotRow], force: bool = False) -> None:
    """Write MOT rows as ``frame,id,x,y,w,h,conf,-1,-1,-1`` (sorted by frame then id)."""
    _write_mot(path, rows, force)


def sequence_images(seq: Path) -> tuple[list[Path], list[int]]:
    """The images of a sequence folder (``imDir`` of seqinfo.ini, else left/ or img1/) and
    their frame numbers from the file names."""
    seq = Path(seq)
    im_dir = read_seqinfo(seq / "seqinfo.ini").get("imdir")
    folder = next(p for p in ((seq / im_dir) if im_dir else None, seq / "left", seq / "img1")
                  if p is not None and p.is_dir())
    images = [p for p in images_in(folder) if re.search(r"\d+$", p.stem)]
    numbers = [int(re.search(r"(\d+)$", p.stem).group(1)) for p in images]
    order = np.argsort(numbers, kind="stable")
    return [images[i] for i in order], [numbers[i] for i in order]


def run_peer(seq: Path, out: Path, force: bool = False, upscale: float = 1.0) -> dict:
    """Run HOG + SORT on a sequence, one OpenCV thread, and write ``OUT/tracks.txt`` and
    ``OUT/run.json`` (frames, wall_s, ms_per_frame, fps, mean_ms, median_ms) for frog eval.
    """
    check_dir_writable(out, force)
    images, numbers = sequence_images(seq)
    rows: list[MotRow] = []
    times = []
    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    start = time.perf_counter()
    try:
        t0 = start
        for frame_rows in _track_frames(images, numbers, upscale):
            rows += frame_rows
            now = time.perf_counter()
            times.append(1000 * (now - t0))
            t0 = now
    finally:
        cv2.setNumThreads(previous)
    wall = time.perf_counter() - start
    info = {"frames": len(images), "errors": 0, "wall_s": wall,
            "ms_per_frame": 1000 * wall / max(1, len(images)),
            "fps": len(images) / wall if wall > 0 else 0.0,
            "mean_ms": statistics.fmean(times) if times else 0.0,
            "median_ms": statistics.median(times) if times else 0.0,
            "mode": "peer: opencv-hog + sort", "input": str(seq), "upscale": upscale,
            "opencv_threads": 1}
    Path(out).mkdir(parents=True, exist_ok=True)
    write_mot(Path(out) / "tracks.txt", rows, force)
    with atomic_path(Path(out) / "run.json", force) as tmp:
        tmp.write_text(json.dumps(info, indent=2) + "\n")
    return info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seq", type=Path, required=True, help="sequence folder")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    parser.add_argument("--upscale", type=float, default=1.0)
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args()
    info = run_peer(args.seq, args.output, args.force, args.upscale)
    print(json.dumps(info, indent=2))


if __name__ == "__main__":
    main()

"""``frog run``: the per-frame pedestrian pipeline, stage by stage.

Per frame, in the order the stages run (each a plain function of the frame's data)::

    read pair -> rectify -> disparity -> ROIs -> support filter -> classify -> NMS
              -> ground -> track -> orientation -> emit

- **read / rectify / disparity** (:func:`load_frame`): the pair is read, rectified with the
  rig (skipped with ``--rectified``) and matched (``frog-fast`` by default). A monocular
  frame with a lens is undistorted instead; a monocular frame has no disparity.
- **ROIs** (:func:`frogcli.geometry.rois.ground_rois`, once per run): people of 1.2-2 m
  standing at 2-25 m on the ground plane, one window per scale level and grid column.
- **support** (:func:`support_filter`): a ROI is kept when at least 30 % of its person box
  has the disparity of its depth (integral images of per-depth binary maps); one whose box
  has too little valid disparity to judge (hidden from the right camera by someone nearer,
  textureless) is kept unverified and counts only with the monocular P(person) floor.
- **classify** (:func:`classify`): P(person) of the kept windows, one HOG block grid per scale
  level and run of windows; without a ground plane a dense multi-scale sliding window.
- **NMS** (:func:`frogcli.pipelines.nms.mean_shift_nms`): mean shift over
  ``(x, y, log scale)`` weighted by P(person); a mode keeps its members' largest P.
- **verify** (:func:`verify`, stereo): a detection's depth is the median disparity of its
  box's centre; the box's top moves to where the pixels of its depth begin (the window's
  scale is a coarse level, the head is exact); the head band must be at that depth, the
  band above the head mostly not (poles, columns and walls are taller than people), and
  the head narrower than the shoulders (a column or a sign is as wide at the top).
- **ground** (:func:`locate`): each detection's floor position from the ground plane at its
  foot point, and from its median disparity.
- **track** (:class:`frogcli.models.tracker.Tracker`): Kalman filters, gating, Hungarian
  assignment, existence probability.
- **orientation** (:func:`orient`): the experts' orientation term (most of their cost) on the
  windows of the tracks matched this frame, at most ``detect.orientation_per_frame`` of
  them, the longest-unrefreshed first; each track filters its four mixture weights.
- **emit**: a JSON-ready record (``detections.jsonl``'s line) for the sinks.

:class:`RunPipeline.frames` overlaps the stages: the next frames are read, rectified and
matched in a background thread while the current one is classified and tracked (OpenCV and
numpy release the GIL), and the scale levels are scored on a thread pool. Each record holds
its stage timings (``timings_ms``).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np

from frogcli.errors import ConfigError, DataError, FrogError
from frogcli.features.support import (
    box_shares,
    disparity_bounds,
    extent_shares,
    head_ratios,
    refine_tops,
    support_integrals,
    valid_integral,
)
from frogcli.geometry.disparity import compute_disparity
from frogcli.geometry.ground import GroundPlane
from frogcli.geometry.rig import StereoRig
from frogcli.geometry.rois import RoiGrid, ground_rois, person_box
from frogcli.io.frames import FrameRef
from frogcli.io.images import read_image
from frogcli.models.experts import OrientationExperts
from frogcli.models.ground_filter import GroundFilter
from frogcli.models.tracker import (
    Measurement,
    Tracker,
    TrackState,
)
from frogcli.pipelines.detect import (
    crop_windows,
    dense_windows,
    person_scorer,
    score_roi_windows,
)
from frogcli.pipelines.nms import mean_shift_nms
from frogcli.pipelines.rectify import Rectifier
from frogcli.pipelines.run_config import DetectSection, RunConfig

__all__ = ["STAGES", "DetectSection", "Detections", "FrameData", "RunConfig", "RunPipeline",
           "heading_orientation_deg", "summarise", "with_motion"]

STAGES = ("read", "rectify", "disparity", "rois", "support", "classify", "nms", "verify",
          "ground", "track", "orientation")


@dataclass
class FrameData:
    """One frame after the loading stages.

    Attributes
    ----------
    ref : FrameRef
    left : (H, W, 3) uint8 or None
        The rectified (or undistorted) left image, the pipeline's working frame.
    raw : (H, W, 3) uint8 or None
        The input image (boxes are reported in its pixels).
    disparity : (H, W) float32 or None
        px, ``inf`` where invalid (None for monocular frames).
    timings : dict
        ms per stage.
    error : str or None
        Why the frame could not be loaded.
    """

    ref: FrameRef
    left: np.ndarray | None
    raw: np.ndarray | None
    disparity: np.ndarray | None
    timings: dict[str, float] = field(default_factory=dict)
    error: str | None = None


@dataclass(frozen=True)
class Detections:
    """NMS output of one frame (working-frame px).

    Attributes
    ----------
    windows : (K, 4) float
        Classifier windows ``[x, y, w, h]``.
    boxes : (K, 4) float
        Person boxes (feet to head).
    probability : (K,) float
    disparity : (K,) float or None
        Median disparity of each box's centre (px, NaN where unknown; None: no stereo).
    """

    windows: np.ndarray
    boxes: np.ndarray
    probability: np.ndarray
    disparity: np.ndarray | None = None

    def subset(self, keep: np.ndarray) -> Detections:
        """The detections at the indices or mask ``keep``."""
        return Detections(self.windows[keep], self.boxes[keep], self.probability[keep],
                          None if self.disparity is None else self.disparity[keep])


class _Timer:
    def __init__(self, timings: dict[str, float], name: str) -> None:
        self.timings, self.name = timings, name

    def __enter__(self) -> _Timer:
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.timings[self.name] = self.timings.get(self.name, 0.0) + 1000.0 * (
            time.perf_counter() - self.start)


class RunPipeline:
    """The stages of one run and their state (tracker, ROI grid, thread pool).

    Parameters
    ----------
    config : RunConfig
    experts : OrientationExperts
    rig : StereoRig, optional
        Stereo: rectifies pairs (unless ``rectified``) and gives the disparity scale.
    plane : GroundPlane, optional
        The floor; without it a dense sliding window (monocular only).
    rectified : bool
        The pairs are rectified already.
    stereo : bool
        Frames are stereo pairs (else single images).

    Raises
    ------
    ConfigError
        Stereo without a rig; a ground plane of another size than the images.
    """

    def __init__(self, config: RunConfig, experts: OrientationExperts,
                 rig: StereoRig | None = None, plane: GroundPlane | None = None,
                 rectified: bool = False, stereo: bool = True) -> None:
        if stereo and rig is None:
            raise ConfigError("frog run --stereo-dir needs a rig: pass --rig RIG or put "
                              "rig.yaml in the stereo folder (frog calibrate writes one)")
        self.config = config
        self.experts = experts
        self.rig = rig
        self.plane = plane
        self.stereo = stereo
        self.rectifier = Rectifier(rig) if (stereo and rig is not None and not rectified) \
            else None
        self._input_maps: tuple[np.ndarray, np.ndarray] | None = None
        if self.rectifier is not None and rig is not None:
            m1x, m1y, _, _ = rig.rectification_maps(cv2.CV_32FC1)
            self._input_maps = (m1x, m1y)
        lens = getattr(plane, "lens", None) if plane is not None else None
        self.lens = lens if not stereo else None
        self._undistort = self.lens.undistortion_maps() if self.lens is not None else None
        self.scorer = person_scorer(experts)
        self._nms = config.nms
        tracker_config = config.tracker
        if not stereo:
            floor = config.detect.mono_min_probability
            self._nms = replace(config.nms, min_probability=max(config.nms.min_probability,
                                                                 floor),
                                max_inside=min(config.nms.max_inside,
                                               config.detect.mono_max_inside))
            limit = config.tracker.report_misses
            tracker_config = replace(config.tracker, birth_probability=max(
                config.tracker.birth_probability, floor), report_misses=(
                    config.detect.mono_report_misses if limit is None
                    else min(limit, config.detect.mono_report_misses)))
        self.tracker = Tracker(tracker_config)
        self.ground_filter = GroundFilter(config.ground_filter)
        self.grid: RoiGrid | None = None
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None
        self._last_orientation: dict[int, int] = {}
        self._executor = ThreadPoolExecutor(config.threads) if config.threads > 1 else None
        self._last_time: float | None = None
        if plane is not None:
            size = (plane.camera.width, plane.camera.height)
            rois = config.rois if stereo else replace(config.rois, max_outside_x=min(
                config.rois.max_outside_x, config.detect.mono_max_outside_x))
            self.grid = ground_rois(plane, size, rois, experts.window)
            if stereo and plane.camera.baseline_m > 0:
                self._bounds = disparity_bounds(self.grid.depths_m, plane.camera.focal_px,
                                                plane.camera.baseline_m, config.support)

    @property
    def mode(self) -> str:
        """``stereo``, ``mono-ground`` or ``mono``."""
        if self.stereo:
            return "stereo"
        return "mono-ground" if self.plane is not None else "mono"

    def close(self) -> None:
        """Stop the thread pool."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    # ------------------------------------------------------------------ the stages
    def load_frame(self, ref: FrameRef, image: np.ndarray | None = None) -> FrameData:
        """read -> rectify (or undistort) -> disparity. A frame that cannot be read gets
        its ``error`` (the run goes on)."""
        timings: dict[str, float] = {}
        try:
            with _Timer(timings, "read"):
                left = image if image is not None else read_image(ref.left)
                right = read_image(ref.right) if self.stereo and ref.right is not None else None
            self._check_size(left, ref)
            raw = left
            with _Timer(timings, "rectify"):
                if self.stereo and right is not None:
                    if right.shape != left.shape:
                        raise DataError(f"{ref.right} is {right.shape[1]}x{right.shape[0]} but "
                                        f"{ref.left} is {left.shape[1]}x{left.shape[0]}: give "
                                        "the two images of one pair")
                    if self.rectifier is not None:
                        left, right = self.rectifier(left, right)
                elif self._undistort is not None:
                    left = cv2.remap(left, *self._undistort, cv2.INTER_LINEAR)
            disparity = None
            if self.stereo and right is not None:
                with _Timer(timings, "disparity"):
                    disparity = compute_disparity(left, right, self.config.disparity)
        except FrogError as exc:
            return FrameData(ref, None, None, None, timings, str(exc))
        return FrameData(ref, left, raw, disparity, timings)

    def _check_size(self, image: np.ndarray, ref: FrameRef) -> None:
        h, w = image.shape[:2]
        if self.rig is not None and (w, h) != (self.rig.width, self.rig.height):
            raise DataError(f"{ref.name} is {w}x{h} but the rig is {self.rig.width}x"
                            f"{self.rig.height}: use the rig of this camera")
        if self.plane is not None and (w, h) != (self.plane.camera.width,
                                                 self.plane.camera.height):
            raise DataError(f"{ref.name} is {w}x{h} but the ground plane's camera is "
                            f"{self.plane.camera.width}x{self.plane.camera.height}: use the "
                            "ground of this camera")

    def support_filter(self, disparity: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``(indices, unverified)``: the ROI windows with enough depth support (all without
        disparity), and which of them were kept only because their boxes have too little
        valid disparity to be judged (``support.min_valid``)."""
        grid = self.grid
        if grid is None:
            return np.zeros(0, np.int64), np.zeros(0, bool)
        if disparity is None or self._bounds is None:
            return np.arange(grid.n_windows), np.zeros(grid.n_windows, bool)
        cfg = self.config.support
        integrals = support_integrals(disparity, *self._bounds, cfg.downscale)
        share = box_shares(integrals, grid.roi_depth, grid.roi_box, cfg.downscale,
                           cfg.inner_width)
        supported = np.unique(grid.roi_window[share >= cfg.min_share])
        if cfg.min_valid <= 0:
            return supported, np.zeros(len(supported), bool)
        valid = box_shares(valid_integral(disparity, cfg.downscale),
                           np.zeros(len(grid.roi_depth), np.int64), grid.roi_box,
                           cfg.downscale, cfg.inner_width, empty=1.0)
        unknown = np.setdiff1d(grid.roi_window[valid < cfg.min_valid], supported)
        kept = np.concatenate([supported, unknown])
        order = np.argsort(kept, kind="stable")
        flags = np.concatenate([np.zeros(len(supported), bool), np.ones(len(unknown), bool)])
        return kept[order], flags[order]

    def classify(self, left: np.ndarray, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(window boxes (N, 4), P(person) (N,))`` of the kept ROI windows, or of a dense
        sliding window without a ground plane."""
        if self.grid is None:
            cfg = self.config.detect
            return dense_windows(left, self.scorer, self.experts.window, cfg.dense_scale_step,
                                 cfg.dense_min_height, executor=self._executor)
        p = score_roi_windows(left, self.grid, windows, self.scorer, self._executor)
        return self.grid.window_boxes(windows), p

    def nms(self, boxes: np.ndarray, probability: np.ndarray) -> Detections:
        """Mean-shift NMS of the scored windows."""
        window = self.experts.window
        if len(boxes) == 0:
            empty = np.zeros((0, 4))
            return Detections(empty, empty, np.zeros(0))
        centres = boxes[:, :2] + boxes[:, 2:] / 2
        result = mean_shift_nms(centres, boxes[:, 3] / window.height, probability,
                                self._nms, (window.width, window.height))
        w = result.scales * window.width
        h = result.scales * window.height
        windows = np.column_stack([result.centres[:, 0] - w / 2, result.centres[:, 1] - h / 2,
                                   w, h])
        return Detections(windows, person_box(windows, window, self.config.detect.box_aspect),
                          result.probability)

    def verify(self, detections: Detections, disparity: np.ndarray | None) -> Detections:
        """Median disparity of each detection, and the stereo extent check (see
        :class:`frogcli.features.support.VerifyConfig`); without disparity, unchanged."""
        plane = self.plane
        if disparity is None or plane is None or plane.camera.baseline_m <= 0 or \
                len(detections.probability) == 0:
            return detections
        inner, rows = self.config.detect.stereo_inner, self.config.detect.stereo_rows
        cam = plane.camera
        # The depth the feet have on the plane picks the person among nearer occluders.
        bx = detections.boxes
        _, z_feet = plane.foot_to_ground(bx[:, 0] + bx[:, 2] / 2, bx[:, 1] + bx[:, 3])
        expected = np.where(np.isfinite(z_feet) & (z_feet > 0),
                            cam.focal_px * cam.baseline_m / np.where(z_feet > 0, z_feet, 1.0),
                            np.nan)
        found = [_median_disparity(disparity, tuple(b), inner, rows, e,
                                   self.config.detect.stereo_window,
                                   self.config.verify.min_valid)
                 for b, e in zip(bx, expected, strict=True)]
        med = np.array([np.nan if d is None else d for d, _ in found], np.float64)
        # Plenty of disparity in the box but none at the depth of its feet: not a person
        # standing there (a texture between two people, a pattern on a wall).
        elsewhere = np.array([e for _, e in found], bool)
        detections = Detections(detections.windows, detections.boxes, detections.probability,
                                med)
        cfg = self.config.verify
        known = np.isfinite(med) & (med > 0)
        if not cfg.enabled:
            return detections
        if not known.any():
            return detections.subset(~elsewhere)
        depth = np.where(known, cam.focal_px * cam.baseline_m / np.where(known, med, 1.0),
                         np.nan)
        low, high = disparity_bounds(np.where(known, depth, 1.0), cam.focal_px,
                                     cam.baseline_m, self.config.support)
        boxes = detections.boxes.copy()
        if cfg.refine_top:
            boxes[known] = refine_tops(disparity, boxes[known], low[known], high[known])
        head, above = extent_shares(disparity, boxes, low, high, cfg)
        bad = elsewhere | (known & ((head < cfg.min_head_share) |
                                    (above > cfg.max_above_share)))
        if cfg.max_head_ratio < 1:
            ratio = head_ratios(disparity, boxes, low, high)
            bad |= known & (boxes[:, 3] >= cfg.shape_min_height_px) & (
                ratio > cfg.max_head_ratio)
        window = self.experts.window
        detections = Detections(np.array([_window_of(b, window.person_fraction)
                                          for b in boxes]).reshape(-1, 4), boxes,
                                detections.probability, med)
        return detections.subset(~bad)

    def locate(self, boxes: np.ndarray, disparity: np.ndarray | None = None
               ) -> list[dict[str, Any]]:
        """Ground position of each box: from the plane at the foot point, and (stereo)
        from its median disparity ``disparity`` (px, NaN where unknown)."""
        out = []
        plane = self.plane
        boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
        for k, (x, y, w, h) in enumerate(boxes):
            ground = stereo = None
            depth = None
            if plane is not None:
                gx, gz = plane.foot_to_ground(x + w / 2, y + h)
                if np.isfinite(gx) and np.isfinite(gz):
                    ground = [float(gx), float(gz)]
                    depth = float(gz)
            d = None if disparity is None else float(disparity[k])
            if d is not None and np.isfinite(d) and d > 0 and plane is not None and \
                    plane.camera.baseline_m > 0:
                cam = plane.camera
                z = cam.focal_px * cam.baseline_m / d
                stereo = [float((x + w / 2 - cam.cx) * z / cam.focal_px), float(z)]
                depth = float(z)
            out.append({"ground": ground, "ground_stereo": stereo, "depth_m": depth})
        return out

    def track(self, detections: Detections, timestamp: float) -> list[TrackState]:
        """Predict the tracks to ``timestamp`` and update them with the detections."""
        dt = 1.0 / self.config.fps if self._last_time is None else max(
            timestamp - self._last_time, 1e-6)
        self._last_time = timestamp
        self.tracker.predict(dt)
        return self.tracker.update([Measurement(b, float(p)) for b, p in
                                    zip(detections.boxes, detections.probability,
                                        strict=True)])

    def filter_ground(self, tracks: list[TrackState], places: list[dict[str, Any]],
                      timestamp: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Each live track's filtered floor position and velocity, from the stereo position
        of its detection this frame (else the plane's at its feet; coasting: predicted)."""
        out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if self.plane is None:
            return out
        for t in tracks:
            position, stereo = None, False
            if t.detection is not None:
                place = places[t.detection]
                if place["ground_stereo"] is not None:
                    position, stereo = place["ground_stereo"], True
                elif place["ground"] is not None:
                    position = place["ground"]
            found = self.ground_filter.update(t.id, timestamp, position, stereo)
            if found is not None:
                out[t.id] = found
        self.ground_filter.forget({t.id for t in tracks})
        return out

    def orient(self, left: np.ndarray, detections: Detections, tracks: list[TrackState],
               frame: int) -> tuple[dict[int, dict[str, Any]], list[TrackState]]:
        """The orientation term on the windows of at most ``orientation_per_frame`` matched
        tracks (confirmed first, then the longest since their last orientation); their
        filters take the weights. Returns ``({detection index: its orientation}, tracks)``."""
        budget = self.config.detect.orientation_per_frame
        matched = [t for t in tracks if t.detection is not None]
        if budget <= 0 or not matched:
            return {}, tracks
        matched.sort(key=lambda t: (not t.confirmed, self._last_orientation.get(t.id, -1),
                                    t.id))
        chosen = matched[:budget]
        idx = np.array([t.detection for t in chosen], np.int64)
        windows = detections.windows[idx]
        model = self.experts
        small = crop_windows(left, windows, (model.window.width, model.window.height))
        detail = None
        if model.term_head_ and model.term_detail_ > 1:
            large = model.window.scaled(model.term_detail_)
            detail = crop_windows(left, windows, (large.width, large.height))
        result = model.predict(small, detail=detail)
        found: dict[int, dict[str, Any]] = {}
        for k, t in enumerate(chosen):
            self.tracker.update_orientation(t.id, result.weights[k])
            self._last_orientation[t.id] = frame
            found[int(idx[k])] = {"orientation_deg": float(result.orientation_deg[k]),
                                  "orientation_pdf": result.pdf[k]}
        return found, self.tracker.tracks

    # ------------------------------------------------------------------ one frame
    def process(self, data: FrameData) -> dict[str, Any]:
        """The per-frame stages after loading; returns the frame's record."""
        timings = dict(data.timings)
        record = _record_head(data)
        if data.error is not None or data.left is None:
            record["error"] = data.error or "the frame could not be read"
            record["timings_ms"] = _timings(timings)
            return record
        h, w = data.raw.shape[:2] if data.raw is not None else data.left.shape[:2]
        record["width"], record["height"] = int(w), int(h)
        with _Timer(timings, "support"):
            kept, unverified = self.support_filter(data.disparity)
        with _Timer(timings, "classify"):
            boxes, probability = self.classify(data.left, kept)
            if unverified.any():
                floor = self.config.support.unverified_probability
                probability = np.where(unverified & (probability < floor), 0.0, probability)
        with _Timer(timings, "nms"):
            detections = self.nms(boxes, probability)
        with _Timer(timings, "verify"):
            detections = self.verify(detections, data.disparity)
        with _Timer(timings, "ground"):
            places = self.locate(detections.boxes, detections.disparity)
        with _Timer(timings, "track"):
            tracks = self.track(detections, data.ref.timestamp)
        with _Timer(timings, "orientation"):
            oriented, tracks = self.orient(data.left, detections, tracks, data.ref.index)
        record["detections"] = [
            self._detection_json(detections, k, places[k], oriented.get(k))
            for k in range(len(detections.probability))]
        with _Timer(timings, "ground"):
            floor = self.filter_ground(tracks, places, data.ref.timestamp)
        # A coasting track that walked out of the image is not reported (its filter keeps it
        # until its existence falls, should the person come back).
        # A track that has coasted longer than tracker.report_misses frames lives on (to
        # take its person back) but is not reported: its predicted box has drifted.
        width = data.left.shape[1]
        limit = self.tracker.config.report_misses
        record["tracks"] = [self._track_json(t, places, floor.get(t.id)) for t in tracks
                            if t.confirmed and 0 <= t.box[0] + t.box[2] / 2 < width
                            and (limit is None or t.misses <= limit)]
        record["timings_ms"] = _timings(timings)
        return record

    def frames(self, refs: Iterable[tuple[FrameRef, np.ndarray | None]],
               prefetch: int = 2) -> Iterator[tuple[dict[str, Any], FrameData]]:
        """Records of the frames, in input order, loading the next ``prefetch`` frames in a
        background thread while the current one is processed."""
        with ThreadPoolExecutor(1, thread_name_prefix="frog-load") as loader:
            pending: list[Future[FrameData]] = []
            source = iter(refs)
            exhausted = False

            def fill() -> None:
                nonlocal exhausted
                while not exhausted and len(pending) < prefetch:
                    try:
                        ref, image = next(source)
                    except StopIteration:
                        exhausted = True
                        return
                    pending.append(loader.submit(self.load_frame, ref, image))

            fill()
            try:
                while pending:
                    data = pending.pop(0).result()
                    fill()
                    start = time.perf_counter()
                    record = self.process(data)
                    record["timings_ms"]["total"] = round(
                        sum(v for k, v in data.timings.items()) + 1000.0 * (
                            time.perf_counter() - start), 3)
                    yield record, data
            finally:
                for future in pending:
                    future.cancel()

    # ------------------------------------------------------------------ the record
    def to_input(self, points: np.ndarray) -> np.ndarray:
        """Working-frame points ``(N, 2)`` -> input-image px (through the rectification or
        the lens; the identity when there is none)."""
        points = np.asarray(points, np.float64).reshape(-1, 2)
        if self._input_maps is not None:
            mx, my = self._input_maps
            pts = points.astype(np.float32).reshape(-1, 1, 2)
            xs = cv2.remap(mx, pts[..., 0], pts[..., 1], cv2.INTER_LINEAR)
            ys = cv2.remap(my, pts[..., 0], pts[..., 1], cv2.INTER_LINEAR)
            return np.column_stack([xs.ravel(), ys.ravel()]).astype(np.float64)
        if self.lens is not None:
            return self.lens.distort_points(points)
        return points

    def _input_box(self, box: np.ndarray) -> list[float]:
        """A working-frame box in input px: its foot and head points mapped, the width
        scaled with the height."""
        x, y, w, h = (float(v) for v in box)
        if self._input_maps is None and self.lens is None:
            return [x, y, w, h]
        foot, head = self.to_input(np.array([[x + w / 2, y + h], [x + w / 2, y]]))
        hh = float(np.hypot(*(foot - head)))
        ww = w * hh / h if h > 0 else w
        return [float(foot[0] - ww / 2), float(foot[1] - hh), ww, hh]

    def _detection_json(self, detections: Detections, k: int, place: dict[str, Any],
                        orientation: dict[str, Any] | None) -> dict[str, Any]:
        return {"box": self._input_box(detections.boxes[k]),
                "window": self._input_box(detections.windows[k]),
                **place,
                "probability": float(detections.probability[k]),
                "orientation_deg": None if orientation is None else orientation[
                    "orientation_deg"],
                "orientation_pdf": None if orientation is None else [
                    float(v) for v in orientation["orientation_pdf"]]}

    def _track_json(self, track: TrackState, places: list[dict[str, Any]],
                    floor: tuple[np.ndarray, np.ndarray] | None) -> dict[str, Any]:
        box = np.asarray(track.box, np.float64)
        window = _window_of(box, self.experts.window.person_fraction)
        stereo = None
        if track.detection is not None:
            stereo = places[track.detection]["ground_stereo"]
        ground = velocity = depth = None
        pdf = np.asarray(track.pdf, np.float64)
        if floor is not None:
            ground = [float(v) for v in floor[0]]
            velocity = [float(v) for v in floor[1]]
            depth = ground[1]
            cfg = self.config.detect
            speed = float(np.hypot(*floor[1]))
            if cfg.motion_kappa > 0 and track.age >= cfg.motion_min_age and \
                    speed >= cfg.motion_min_speed:
                cov = self.ground_filter.velocity_covariance(track.id)
                var = float(np.trace(cov)) / 2 if cov is not None else np.inf
                kappa = min(cfg.motion_kappa, speed ** 2 / max(var, 1e-12))
                pdf = with_motion(pdf, heading_orientation_deg(floor[0], floor[1]), kappa,
                                  cfg.appearance_trust)
        return {"id": int(track.id), "box": self._input_box(box),
                "window": self._input_box(window), "ground": ground, "ground_stereo": stereo,
                "depth_m": depth, "probability": float(track.probability),
                "orientation_deg": float(np.argmax(pdf)) * 360.0 / len(pdf),
                "orientation_pdf": [float(v) for v in pdf],
                "velocity": velocity, "age": int(track.age)}


def heading_orientation_deg(ground_xz: np.ndarray, direction: np.ndarray) -> float:
    """The orientation (degrees, the experts' convention: 0 facing the camera, 90 facing the
    image's right edge) of a person at ``ground_xz`` (m) facing the floor ``direction``:
    the angle from the direction to the camera to ``direction``, counter-clockwise seen from
    above (the inverse of :func:`frogcli.pipelines.annotate.facing_vector`)."""
    g = np.asarray(ground_xz, np.float64)
    d = np.asarray(direction, np.float64)
    norm = float(np.hypot(*g))
    c = -g / norm if norm > 1e-9 else np.array([0.0, -1.0])
    return float(np.degrees(np.arctan2(c[0] * d[1] - c[1] * d[0], c @ d)) % 360.0)


def with_motion(pdf: np.ndarray, heading_deg: float, kappa: float,
                trust: float = 1.0) -> np.ndarray:
    """``pdf`` (N one-degree-or-coarser bins), mixed with the uniform pdf as far as the
    appearance is not trusted (``trust * pdf + (1 - trust) / N``), times a von Mises density
    of concentration ``kappa`` around ``heading_deg``, normalised to sum 1."""
    theta = np.radians(np.arange(len(pdf)) * 360.0 / len(pdf))
    mixed = trust * np.asarray(pdf, np.float64) + (1.0 - trust) / len(pdf)
    fused = mixed * np.exp(kappa * (np.cos(theta - np.radians(heading_deg)) - 1.0))
    total = fused.sum()
    return fused / total if total > 0 else np.asarray(pdf, np.float64)


def _window_of(box: np.ndarray, person_fraction: float) -> np.ndarray:
    x, y, w, h = box
    wh = h / person_fraction
    cx = x + w / 2
    return np.array([cx - wh / 4, y - (wh - h) / 2, wh / 2, wh])


def _median_disparity(disparity: np.ndarray, box: tuple[float, float, float, float],
                      inner: float, rows: tuple[float, float],
                      expected: float = float("nan"), window: float = 0.3,
                      min_valid: float = 0.3) -> tuple[float | None, bool]:
    """``(median, elsewhere)``: the median valid disparity of the central ``inner`` share of
    a box's width, in the ``rows`` (shares of its height from the top); with an
    ``expected`` disparity, of the pixels within a factor ``1 + window`` (and 1 px) of it
    (a nearer person or object in front of the box is left out). None when too few pixels
    are there; ``elsewhere`` is then True if at least ``min_valid`` of the patch has valid
    disparity (all of it at other depths), False if the patch is mostly holes."""
    x, y, w, h = box
    hh, ww = disparity.shape
    cx = x + w / 2
    x0, x1 = int(max(cx - inner * w / 2, 0)), int(min(cx + inner * w / 2 + 1, ww))
    y0, y1 = int(max(y + rows[0] * h, 0)), int(min(y + rows[1] * h + 1, hh))
    if x1 <= x0 or y1 <= y0:
        return None, False
    patch = disparity[y0:y1, x0:x1]
    valid = patch[np.isfinite(patch) & (patch > 0)]
    if valid.size < 10:
        return None, False
    if np.isfinite(expected) and expected > 0:
        near = valid[(valid >= expected / (1 + window) - 1) & (valid <= expected * (1 + window)
                                                                 + 1)]
        if near.size >= max(10, 0.15 * valid.size):
            return float(np.median(near)), False
        # What the box shows is at other depths (someone nearer in front, the person hidden
        # from the right camera, or no person at all): no stereo depth.
        return None, bool(valid.size >= min_valid * patch.size)
    return float(np.median(valid)), False


def _record_head(data: FrameData) -> dict[str, Any]:
    ref = data.ref
    return {"frame": int(ref.index), "frame_number": int(ref.number), "image": ref.name,
            "timestamp": float(ref.timestamp), "tracks": [], "detections": []}


def _timings(timings: dict[str, float]) -> dict[str, float]:
    return {k: round(float(timings.get(k, 0.0)), 3) for k in STAGES}


def summarise(records: list[dict[str, Any]], wall_s: float) -> dict[str, Any]:
    """``run.json``'s numbers of a run's records: frames, errors, ms per frame, fps and the
    mean of each stage."""
    totals = [r["timings_ms"].get("total", 0.0) for r in records if "error" not in r]
    n = len(records)
    stages = {k: float(np.mean([r["timings_ms"].get(k, 0.0) for r in records]))
              if records else 0.0 for k in (*STAGES, "total")}
    return {"frames": n, "errors": sum(1 for r in records if "error" in r),
            "wall_s": round(wall_s, 3),
            "ms_per_frame": round(1000.0 * wall_s / n, 3) if n else None,
            "fps": round(n / wall_s, 3) if n and wall_s > 0 else None,
            "mean_ms": round(float(np.mean(totals)), 3) if totals else None,
            "median_ms": round(float(np.median(totals)), 3) if totals else None,
            "stages_ms": {k: round(v, 3) for k, v in stages.items()}}


"""A whole ``frog run``: inputs found, the pipeline driven, the sinks fed, the outputs closed.

The stages live in :mod:`frogcli.pipelines.run`; this module finds the frames (stereo
pairs, images or a video) and the rig and ground that go with them, starts the live servers
before any work (so a port that cannot be bound fails first), and hands every emitted frame
to a sink thread: ``detections.jsonl`` and ``tracks.txt`` (:class:`RunOutputs`), annotated
PNGs and the MP4, the WebSocket page and the TCP image stream. The sinks run beside the
stages, so writing and encoding never hold up the next frame more than the queue allows.

A stop request (Ctrl-C in the CLI) lets the current frame finish; the outputs are then
closed and ``run.json`` says ``"interrupted": true``. An error removes the partial output.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from frogcli import __version__
from frogcli.config import config_to_dict
from frogcli.errors import ConfigError, DataError
from frogcli.geometry.ground import GroundPlane
from frogcli.geometry.rig import StereoRig
from frogcli.io.atomic import check_dir_writable
from frogcli.io.frames import (
    FrameRef,
    image_frames,
    is_video,
    stereo_frames,
    video_frames,
)
from frogcli.io.ground import read_ground
from frogcli.io.live import ImageStreamServer, LiveServer, parse_address
from frogcli.io.rig import read_rig
from frogcli.io.run_outputs import RunOutputs
from frogcli.models.experts import OrientationExperts
from frogcli.pipelines.annotate import VideoSink, draw_frame
from frogcli.pipelines.run import FrameData, RunConfig, RunPipeline, summarise


@dataclass(frozen=True)
class RunRequest:
    """What ``frog run`` was asked to do.

    Attributes
    ----------
    stereo_dir, images : Path or None
        Exactly one: a folder of stereo pairs, or images / a video (monocular).
    rig, ground : Path or None
        Default: ``rig.yaml`` / ``ground.yaml`` in the stereo folder when they exist.
    rectified : bool
    experts : str
        Artefact path or ``default``.
    out : Path
    annotate : bool
    video : Path or None
    serve, stream_images : str or None
        ``HOST:PORT``.
    max_frames : int or None
    force : bool
    """

    stereo_dir: Path | None
    images: Path | None
    rig: Path | None
    ground: Path | None
    rectified: bool
    experts: str
    out: Path
    annotate: bool = False
    video: Path | None = None
    serve: str | None = None
    stream_images: str | None = None
    max_frames: int | None = None
    force: bool = False


@dataclass(frozen=True)
class RunResult:
    """``out``: the folder written; ``summary``: ``run.json``'s content."""

    out: Path
    summary: dict[str, Any]


def _inputs(request: RunRequest) -> tuple[Path | None, Path | None]:
    """The rig and ground files, defaulting to the stereo folder's."""
    if (request.stereo_dir is None) == (request.images is None):
        raise ConfigError("frog run needs exactly one of --stereo-dir DIR and --images "
                          "DIR_OR_VIDEO")
    rig, ground = request.rig, request.ground
    if request.stereo_dir is not None:
        folder = Path(request.stereo_dir)
        if rig is None and (folder / "rig.yaml").is_file():
            rig = folder / "rig.yaml"
        if ground is None and (folder / "ground.yaml").is_file():
            ground = folder / "ground.yaml"
    elif rig is not None:
        raise ConfigError("--rig is for stereo pairs (--stereo-dir); a monocular camera's "
                          "lens goes into ground.yaml via frog ground-plane --camera")
    return rig, ground


def _check_ground(plane: GroundPlane, rig: StereoRig | None, path: Path) -> None:
    """The ground must be of this rig's rectified left camera."""
    if rig is None:
        return
    cam = plane.camera
    if (cam.width, cam.height) != (rig.width, rig.height) or not np.isclose(
            cam.focal_px, float(rig.P1[0, 0]), rtol=1e-3):
        raise DataError(f"ground {path} belongs to another camera ({cam.width}x{cam.height}, "
                        f"f = {cam.focal_px:.1f} px; the rig: {rig.width}x{rig.height}, "
                        f"f = {float(rig.P1[0, 0]):.1f} px): run frog ground-plane with "
                        "this rig")


def _frames(request: RunRequest, config: RunConfig
            ) -> tuple[Iterator[tuple[FrameRef, np.ndarray | None]], int | None]:
    """Frame references (with their images for a video) and their count when known."""
    limit = request.max_frames
    if request.stereo_dir is not None:
        refs = stereo_frames(request.stereo_dir, config.fps)[:limit]
        return ((r, None) for r in refs), len(refs)
    source = Path(request.images)
    if source.is_file() and is_video(source):
        return video_frames(source, None, limit), None
    refs = image_frames(source, config.fps)[:limit]
    return ((r, None) for r in refs), len(refs)


class _Sinks:
    """The consumers of emitted frames, fed through a bounded queue by one thread."""

    def __init__(self, outputs: RunOutputs, pipeline: RunPipeline, request: RunRequest,
                 config: RunConfig, live: LiveServer | None,
                 stream: ImageStreamServer | None) -> None:
        self.outputs = outputs
        self.pipeline = pipeline
        self.request = request
        self.live = live
        self.stream = stream
        self.video = VideoSink(request.video, config.fps, request.force) \
            if request.video is not None else None
        self.frames_dir = outputs.frames_dir() if request.annotate else None
        self._queue: queue.Queue[tuple[dict[str, Any], FrameData] | None] = queue.Queue(4)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="frog-sinks", daemon=True)
        self._thread.start()

    def put(self, record: dict[str, Any], data: FrameData) -> None:
        self._raise()
        self._queue.put((record, data))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join()
        self._raise()

    def abort(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        if self.video is not None:
            self.video.abort()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _loop(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                break
            if self._error is not None:
                continue
            try:
                self._consume(*item)
            except BaseException as exc:  # re-raised in the pipeline's thread
                self._error = exc
        if self._error is None and self.video is not None:
            try:
                self.video.close()
            except BaseException as exc:
                self._error = exc

    def _consume(self, record: dict[str, Any], data: FrameData) -> None:
        self.outputs.write(record)
        image = data.raw if data.raw is not None else data.left
        need_picture = self.frames_dir is not None or self.video is not None or \
            self.live is not None
        picture = None
        if need_picture and image is not None:
            identity = self.pipeline.rectifier is None and self.pipeline.lens is None
            picture = draw_frame(image, record, self.pipeline.plane if identity else None)
        elif need_picture:
            h = record.get("height") or 480
            w = record.get("width") or 640
            picture = draw_frame(np.zeros((h, w, 3), np.uint8), record)
        if self.frames_dir is not None and picture is not None:
            cv2.imwrite(str(self.frames_dir / f"{record['frame_number']:06d}.png"), picture)
        if self.video is not None and picture is not None:
            self.video.write(picture)
        if self.live is not None:
            jpeg = _jpeg(picture) if picture is not None else None
            self.live.publish(record, jpeg)
        if self.stream is not None and data.left is not None:
            self.stream.publish({"frame": record["frame"], "frame_number": record[
                "frame_number"], "timestamp": record["timestamp"]}, _jpeg(data.left),
                data.disparity)


def _address(address: tuple[str, int]) -> str:
    return f"{address[0]}:{address[1]}"


def _jpeg(image: np.ndarray, quality: int = 85) -> bytes:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise DataError("could not encode a JPEG of the frame")
    return buf.tobytes()


def _servers(request: RunRequest) -> tuple[LiveServer | None, ImageStreamServer | None]:
    live = stream = None
    try:
        if request.serve is not None:
            host, port = parse_address(request.serve, "--serve")
            live = LiveServer(host, port)
            live.start()
        if request.stream_images is not None:
            host, port = parse_address(request.stream_images, "--stream-images")
            stream = ImageStreamServer(host, port)
            stream.start()
    except BaseException:
        if live is not None:
            live.close()
        raise
    return live, stream


def run_sequence(request: RunRequest, config: RunConfig,
                 progress: Callable[[dict[str, Any], int | None], None] | None = None,
                 stop: Callable[[], bool] | None = None,
                 on_start: Callable[[dict[str, Any]], None] | None = None) -> RunResult:
    """Run the pipeline over a sequence and write ``request.out``.

    Parameters
    ----------
    request : RunRequest
    config : RunConfig
    progress : callable, optional
        ``progress(record, total_frames_or_None)`` after each frame.
    stop : callable, optional
        Polled between frames; True ends the run after the current frame (the outputs are
        kept, ``run.json`` says ``interrupted``).
    on_start : callable, optional
        Called with the servers' addresses once they listen.

    Raises
    ------
    ConfigError, DataError, ArtefactError, OutputExistsError
        Bad inputs (nothing is written then).
    """
    rig_path, ground_path = _inputs(request)
    check_dir_writable(request.out, request.force)
    if request.video is not None and Path(request.video).exists() and not request.force:
        raise ConfigError(f"{request.video} already exists: pass --force to overwrite it")
    frames, total = _frames(request, config)
    rig = read_rig(rig_path) if rig_path is not None else None
    plane = read_ground(ground_path) if ground_path is not None else None
    if plane is not None and ground_path is not None:
        _check_ground(plane, rig, ground_path)
    experts = OrientationExperts.load(request.experts)
    stereo = request.stereo_dir is not None
    if stereo and plane is None:
        raise ConfigError(f"frog run --stereo-dir needs a ground plane: pass --ground or put "
                          f"ground.yaml in {request.stereo_dir} (frog ground-plane writes one)")
    pipeline = RunPipeline(config, experts, rig, plane, request.rectified, stereo)
    live, stream = _servers(request)
    outputs = sinks = None
    records: list[dict[str, Any]] = []
    interrupted = False
    try:
        if on_start is not None:
            on_start({"serve": None if live is None else _address(live.address),
                      "stream_images": None if stream is None else _address(stream.address)})
        if live is not None:
            live.set_info(_info(pipeline, request))
        outputs = RunOutputs(request.out, request.force)
        sinks = _Sinks(outputs, pipeline, request, config, live, stream)
        start = time.perf_counter()
        for record, data in pipeline.frames(frames):
            slim = {"timings_ms": record["timings_ms"]}
            if "error" in record:
                slim["error"] = record["error"]
            records.append(slim)
            sinks.put(record, data)
            if progress is not None:
                progress(record, total)
            if stop is not None and stop():
                interrupted = True
                break
        sinks.close()
        wall = time.perf_counter() - start
        if not records:
            raise DataError("no frame was read: check the input folder")
        summary = summarise(records, wall)
        summary.update(_info(pipeline, request), interrupted=interrupted,
                       frog_version=__version__, config=config_to_dict(config))
        out = outputs.finish(summary)
        return RunResult(out, summary)
    except BaseException:
        if sinks is not None:
            sinks.abort()
        if outputs is not None:
            outputs.abort()
        raise
    finally:
        pipeline.close()
        if live is not None:
            live.close()
        if stream is not None:
            stream.close()


def _info(pipeline: RunPipeline, request: RunRequest) -> dict[str, Any]:
    """What the run used (for ``run.json`` and the live page's hello)."""
    plane = pipeline.plane
    ground = None
    if plane is not None:
        ground = {"camera_height_m": round(plane.camera_height, 4),
                  "pitch_deg": round(float(np.degrees(plane.pitch)), 3),
                  "roll_deg": round(float(np.degrees(plane.roll)), 3),
                  "focal_px": plane.camera.focal_px, "cx": plane.camera.cx,
                  "cy": plane.camera.cy, "baseline_m": plane.camera.baseline_m,
                  "width": plane.camera.width, "height": plane.camera.height}
    rig_path, ground_path = _inputs(request)
    return {"mode": pipeline.mode,
            "input": str(request.stereo_dir or request.images),
            "rig": None if rig_path is None else str(rig_path),
            "ground": None if ground_path is None else str(ground_path),
            "ground_plane": ground,
            "experts": request.experts,
            "rois": None if pipeline.grid is None else {
                "windows": pipeline.grid.n_windows, "rois": int(pipeline.grid.roi_window.size),
                "scale_levels": int(pipeline.grid.scales.size)}}

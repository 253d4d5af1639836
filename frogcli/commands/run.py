"""``frog run``: pedestrians with orientation, tracked on the ground, per frame."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

import typer
from rich.live import Live

from frogcli import console
from frogcli.commands.common import (
    ConfigOption,
    ForceOption,
    JsonOption,
    QuietOption,
    SetOption,
    handle_errors,
)
from frogcli.config import load_config
from frogcli.pipelines.run import RunConfig
from frogcli.pipelines.run_job import RunRequest, run_sequence


@contextmanager
def _stop_on_sigint() -> Iterator[threading.Event]:
    """The first Ctrl-C asks the run to stop after the current frame; a second one
    interrupts at once."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: Any) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)


def _live_line(record: dict[str, Any], done: int, total: int | None, fps: float) -> str:
    t = record.get("timings_ms", {})
    stages = " ".join(f"{k} {t[k]:.0f}" for k in ("disparity", "classify", "orientation")
                      if k in t)
    of = f"/{total}" if total else ""
    err = "  [red]frame error[/red]" if "error" in record else ""
    return (f"frame {done}{of}  {fps:5.1f} fps  {len(record.get('tracks', []))} tracks  "
            f"ms: {stages}  total {t.get('total', 0):.0f}{err}")


def register(app: typer.Typer) -> None:
    @app.command("run")
    @handle_errors
    def run(
        stereo_dir: Path | None = typer.Option(None, "--stereo-dir", help="Folder of stereo "
                                               "pairs (as frog calibrate finds them); "
                                               "DIR/rig.yaml and DIR/ground.yaml are used "
                                               "when --rig / --ground are not given."),
        images: Path | None = typer.Option(None, "--images", help="Monocular: a folder of "
                                           "images (or MOTChallenge img1/) or a video file."),
        rig: Path | None = typer.Option(None, "--rig", help="Rig file from frog calibrate."),
        ground: Path | None = typer.Option(None, "--ground", help="ground.yaml from frog "
                                           "ground-plane (monocular without it: a plain "
                                           "sliding window, positions image-only)."),
        rectified: bool = typer.Option(False, "--rectified", help="The pairs are already "
                                       "rectified."),
        experts: str = typer.Option("default", "--experts", help="Orientation experts "
                                    "artefact, or 'default' (the shipped model)."),
        output: Path = typer.Option(..., "-o", "--output", help="Output folder: "
                                    "detections.jsonl, tracks.txt, run.json."),
        annotate: bool = typer.Option(False, "--annotate", help="Also write annotated "
                                      "frames OUT/frames/NNNNNN.png."),
        video: Path | None = typer.Option(None, "--video", help="Also write the annotated "
                                          "frames as this MP4."),
        serve: str | None = typer.Option(None, "--serve", help="HOST:PORT: stream the records "
                                         "over WebSocket and serve the live page there "
                                         "(host defaults to 127.0.0.1)."),
        stream_images: str | None = typer.Option(None, "--stream-images", help="HOST:PORT: "
                                                 "stream JPEG left image + disparity + "
                                                 "calibration over TCP."),
        max_frames: int | None = typer.Option(None, "--max-frames", min=1, help="Stop after "
                                              "N frames."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Detect, track and orient pedestrians in a stereo (or monocular) sequence.

        Per frame: rectify, disparity, ROIs on the ground plane, depth support, HOG + SVM
        experts, mean-shift NMS, ground positions, Kalman tracks with orientation pdfs.
        Ctrl-C finishes the frame and closes every file.

        Example: frog run --stereo-dir seq --rectified -o out/run --annotate --video run.mp4
        """
        console.set_quiet(quiet or json_out)
        config = load_config(RunConfig, "run", config_file, overrides)
        request = RunRequest(stereo_dir, images, rig, ground, rectified, experts, output,
                             annotate, video, serve, stream_images, max_frames, force)
        show = not (quiet or json_out) and console.err.is_terminal
        state = {"done": 0, "start": None}

        def on_start(addresses: dict[str, Any]) -> None:
            if addresses.get("serve"):
                console.info(f"live page: http://{addresses['serve']}/  (WebSocket /ws)")
            if addresses.get("stream_images"):
                console.info(f"image stream: tcp://{addresses['stream_images']}")

        display = Live("", console=console.err, transient=True, auto_refresh=False) \
            if show else nullcontext()
        with _stop_on_sigint() as stop, display as live:
            def progress(record: dict[str, Any], total: int | None) -> None:
                state["done"] += 1
                now = time.perf_counter()
                if state["start"] is None:
                    state["start"] = now
                elapsed = now - state["start"]
                fps = (state["done"] - 1) / elapsed if elapsed > 0 else 0.0
                if live is not None:
                    live.update(_live_line(record, state["done"], total, fps), refresh=True)

            result = run_sequence(request, config, progress, stop.is_set, on_start)
        summary = result.summary
        if json_out:
            console.print_json({"output": str(result.out), **{k: v for k, v in summary.items()
                                                               if k != "config"}})
        else:
            stages = summary["stages_ms"]
            console.out.print(console.key_value_table("frog run", [
                ("output", result.out),
                ("mode", summary["mode"]),
                ("frames", f"{summary['frames']} ({summary['errors']} unreadable)"
                 + (", interrupted" if summary["interrupted"] else "")),
                ("speed", f"{summary['ms_per_frame']:.0f} ms per frame, "
                          f"{summary['fps']:.2f} fps"),
                ("stages (mean ms)", ", ".join(f"{k} {v:.0f}" for k, v in stages.items()
                                               if v > 0.5)),
            ]))
        if summary["interrupted"]:
            raise typer.Exit(130)


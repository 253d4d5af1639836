"""``frog synth``: generated data. ``frog synth stereo-sequence`` renders a rectified stereo
pedestrian sequence with its ground truth from a folder of person crops."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import typer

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
from frogcli.errors import ConfigError
from frogcli.synth.sequence import StereoSequenceConfig, write_stereo_sequence


def parse_size(text: str) -> tuple[int, int]:
    """``"1400x1024"`` -> ``(1400, 1024)`` (width, height in px)."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not match:
        raise ConfigError(f"--size {text!r}: expected WIDTHxHEIGHT in px, e.g. 1400x1024")
    return int(match.group(1)), int(match.group(2))


def parse_count(text: str) -> tuple[int, int]:
    """``"6-10"`` -> ``(6, 10)``; ``"8"`` -> ``(8, 8)``."""
    match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if not match:
        raise ConfigError(f"--people-count {text!r}: expected MIN-MAX, e.g. 6-10")
    low = int(match.group(1))
    return low, int(match.group(2) or low)


def register(app: typer.Typer) -> None:
    synth = typer.Typer(name="synth", help="Generated data with ground truth: stereo "
                        "pedestrian sequences, depth frames of heads.", no_args_is_help=True)
    app.add_typer(synth, name="synth")

    @synth.command("stereo-sequence")
    @handle_errors
    def stereo_sequence(
        people: Path = typer.Option(..., "--people", help="Folder of tight person crops "
                                    "(the person filling the height); with labels.csv "
                                    "(file, orientation_deg) only those, with their angles.",
                                    file_okay=False),
        output: Path = typer.Option(..., "-o", "--output", help="Sequence folder to write "
                                    "(left/, right/, rig.yaml, ground.yaml, seqinfo.ini, gt/)."),
        frames: int = typer.Option(..., "--frames", help="Number of frames."),
        seed: int = typer.Option(..., "--seed", help="Seed: the same seed, the same "
                                 "sequence."),
        size: str = typer.Option("1400x1024", "--size", help="Image size WIDTHxHEIGHT (px); "
                                 "the focal length scales with the width (1000 px at 1400)."),
        fps: float | None = typer.Option(None, "--fps", help="Frame rate (default 10)."),
        people_count: str | None = typer.Option(None, "--people-count", help="People in "
                                                "view at once, MIN-MAX (default 6-10)."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Render a rectified stereo sequence of people walking in a street, and its truth.

        People are the crops of --people as upright billboards on the floor, with the right
        disparity in both views; gt/gt.txt is MOTChallenge ground truth (the person's full
        extent, conf 0 for ignore regions), gt/people.jsonl the ground positions,
        orientations and visibilities, gt/provenance.json the settings and counts.

        Example: frog synth stereo-sequence --people peds/viper -o seq01 --frames 100 --seed 1
        """
        console.set_quiet(quiet or json_out)
        config = load_config(StereoSequenceConfig, "synth", config_file, overrides)
        if fps is not None:
            config = dataclasses.replace(config, fps=fps)
        if people_count is not None:
            config = dataclasses.replace(config, people=dataclasses.replace(
                config.people, count=parse_count(people_count)))
        with console.progress("rendering", frames) as bar:
            info = write_stereo_sequence(people, output, frames, seed, parse_size(size), config,
                                         force, bar)
        if json_out:
            console.print_json({**dataclasses.asdict(info), "path": str(info.path)})
            return
        low, mean, high = info.people_in_view
        console.info(f"wrote {info.frames} frames ({info.size[0]}x{info.size[1]}) to "
                     f"{info.path}: {info.tracks} people, {info.boxes} boxes "
                     f"({info.counted_boxes} counted), {low}-{high} in view (mean {mean:.1f}), "
                     f"{100 * info.occlusion_frame_share:.0f} % of frames with a partial "
                     f"occlusion, {info.ms_per_frame:.0f} ms per frame")
    _register_headpose(synth)


def _register_headpose(synth: typer.Typer) -> None:
    """``frog synth headpose``: rendered Kinect depth frames of a head, in the Biwi format."""

    @synth.command("headpose")
    @handle_errors
    def headpose(
        output: Path = typer.Option(..., "-o", "--output", help="Folder to write (Biwi "
                                    "format: frame_NNNNN_depth.bin, frame_NNNNN_pose.txt, "
                                    "depth.cal, provenance.json)."),
        frames: int = typer.Option(..., "--frames", help="Number of frames.", min=1),
        seed: int = typer.Option(..., "--seed", help="Seed: the same seed, the same frames."),
        template: Path | None = typer.Option(None, "--template", help="Head mesh (.obj, mm; "
                                             "default: headpose/biwi-01-template.obj of the "
                                             "shared data).", dir_okay=False),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Render depth frames of a head at random poses with a torso, clutter and Kinect
        noise, holes and quantisation; the truth is written as Biwi _pose.txt files.

        Settings are the synth section of configs/headpose.yaml (--set synth.yaw_deg=50).

        Example: frog synth headpose -o renders --frames 200 --seed 1
        """
        from frogcli.pipelines.headpose import TrainHeadPoseConfig
        from frogcli.synth.depth_heads import write_depth_heads

        console.set_quiet(quiet or json_out)
        config = load_config(TrainHeadPoseConfig, "headpose", config_file, overrides)
        with console.progress("rendering", frames) as bar:
            info = write_depth_heads(output, frames, seed, template, config.synth, force, bar)
        if json_out:
            console.print_json({**dataclasses.asdict(info), "path": str(info.path)})
            return
        console.info(f"wrote {info.frames} depth frames (640x480, Biwi format) to "
                     f"{info.path}, {info.ms_per_frame:.0f} ms per frame")

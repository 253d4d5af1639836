"""``frog headpose``: head centre and pitch / yaw / roll from depth frames."""

from __future__ import annotations

import json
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


def parse_strides(text: str) -> list[int]:
    """``"6"`` -> ``[6]``; ``"4,6,8"`` -> ``[4, 6, 8]`` (px, each at least 1)."""
    try:
        strides = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        strides = []
    if not strides or min(strides) < 1:
        raise ConfigError(f"--stride {text!r}: expected pixels, e.g. 8 or a sweep 4,6,8,10")
    return strides


def register(app: typer.Typer) -> None:
    @app.command("headpose")
    @handle_errors
    def headpose(
        depth_images: list[Path] = typer.Argument(None, help="Depth images (16-bit PNG in "
                                                  "mm, or Biwi .bin), with --intrinsics.",
                                                  show_default=False),
        model: str | None = typer.Option(None, "--model", help="Forest artefact, or "
                                         "'default' (the shipped forest; the default unless "
                                         "only --fanelli-trees is given)."),
        fanelli_trees: Path | None = typer.Option(None, "--fanelli-trees", help="Folder of "
                                                  "Fanelli's original trees (new_000.tree "
                                                  "...), run on the same frames.",
                                                  file_okay=False),
        biwi_dir: Path | None = typer.Option(None, "--biwi-dir", help="Biwi folder "
                                             "(frame_*_depth.bin, depth.cal, optional "
                                             "_pose.txt/.bin truth), or a folder of them.",
                                             file_okay=False),
        intrinsics: Path | None = typer.Option(None, "--intrinsics", help="Intrinsics YAML "
                                               "(fx, fy, cx, cy, width, height) or depth.cal "
                                               "of the depth images.", dir_okay=False),
        output: Path | None = typer.Option(None, "-o", "--output", help="Folder for "
                                           "headpose.jsonl (and sweep.csv, stride_sweep.png, "
                                           "annotated/); without it JSON lines go to "
                                           "stdout."),
        stride: str | None = typer.Option(None, "--stride", help="Patch stride in px "
                                          "(default: inference.stride), or a sweep "
                                          "4,6,8,10."),
        annotate: bool = typer.Option(False, "--annotate", help="Write OUT/annotated/NAME.png: "
                                      "the depth with each head's axes."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Estimate head pose in depth frames with a regression forest.

        One JSON line per frame (and model, and stride): heads with centre_mm (camera frame,
        mm), pitch_deg, yaw_deg, roll_deg and votes; with truth (Biwi folders) also the
        errors, and a summary per model and stride. --fanelli-trees compares the original
        forest on the same frames in the same run.

        Example: frog headpose --model forest.h5 --biwi-dir biwi/01 -o out --annotate
        """
        from frogcli.evaluation.headpose import load_forests, summary_rows, write_reports
        from frogcli.io.atomic import check_dir_writable
        from frogcli.io.biwi import read_depth, read_intrinsics
        from frogcli.pipelines.headpose import (
            TrainHeadPoseConfig,
            biwi_dataset,
            draw_head_axes,
            encode_png,
            image_frames,
            run_sweep,
        )

        console.set_quiet(quiet or json_out)
        inference = load_config(TrainHeadPoseConfig, "headpose", config_file,
                                overrides).inference
        strides = parse_strides(stride) if stride else [inference.stride]
        if (biwi_dir is None) == (not depth_images):
            raise ConfigError("frog headpose needs --biwi-dir DIR or depth images with "
                              "--intrinsics FILE (not both)")
        if annotate and output is None:
            raise ConfigError("--annotate needs -o OUT (the pictures go to OUT/annotated/)")
        if output is not None:
            check_dir_writable(output, force)
        intr = read_intrinsics(intrinsics) if intrinsics is not None else None
        if biwi_dir is not None:
            frames = biwi_dataset(biwi_dir, intr)
        elif intr is None:
            raise ConfigError("depth images need --intrinsics FILE (YAML or depth.cal)")
        else:
            frames = image_frames(list(depth_images), intr)
        forests = load_forests(model, fanelli_trees)
        pictures: dict[str, bytes] = {}

        def sink(frame, record, estimate) -> None:
            if output is None and not json_out:
                print(json.dumps(record), flush=True)
            if annotate:
                name = frame.name.replace("/", "_")
                if len(forests) > 1 or len(strides) > 1:
                    name += f"_{Path(record['model']).stem}_s{record['stride']}"
                image = draw_head_axes(read_depth(frame.depth), frame.intrinsics,
                                       estimate.heads, inference.max_depth_mm)
                pictures[f"annotated/{name}.png"] = encode_png(image)

        with console.progress("frames", len(frames) * len(strides)) as bar:
            results = run_sweep(frames, forests, inference, strides, sink, bar)
        files = write_reports(output, results, force, pictures) if output is not None else []
        has_truth = any(r["summary"]["n_frames"] for r in results)
        if json_out:
            console.print_json([{"model": r["model"], "stride": r["stride"], **r["summary"]}
                                for r in results])
            return
        rows = [("frames", len(frames))]
        if has_truth:
            rows += summary_rows(results)
        else:
            for r in results:
                found = sum(1 for rec in r["records"] if rec["heads"])
                ms = r["summary"]["ms_per_frame"]
                rows.append((f"{r['model']} stride {r['stride']}",
                             f"a head in {found} of {len(r['records'])} frames, "
                             f"{ms:.1f} ms/frame"))
        rows += [("wrote", str(f)) for f in files]
        table = console.key_value_table("frog headpose", rows)
        if output is not None:
            console.out.print(table)
        elif not quiet:
            console.err.print(table)  # stdout carries the JSON lines

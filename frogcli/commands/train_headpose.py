"""``frog train-headpose``: a head-pose forest from rendered and/or Biwi depth frames."""

from __future__ import annotations

import dataclasses
import os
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
from frogcli.config import config_to_dict, load_config
from frogcli.io.atomic import check_writable


def register(app: typer.Typer) -> None:
    @app.command("train-headpose")
    @handle_errors
    def train_headpose(
        output: Path = typer.Option(..., "-o", "--output", help="Forest file to write (.h5)."),
        synthetic: int = typer.Option(0, "--synthetic", help="Train on this many rendered "
                                      "depth frames of the Biwi template head.", min=0),
        biwi_dirs: list[Path] = typer.Option([], "--biwi-dir", help="Labelled Biwi folder "
                                             "(frame_*_depth.bin + _pose.txt/.bin, "
                                             "depth.cal) to train on (repeatable).",
                                             file_okay=False),
        template: Path | None = typer.Option(None, "--template", help="Head mesh (.obj, mm) "
                                             "of the renders (default: "
                                             "headpose/biwi-01-template.obj of the shared "
                                             "data).", dir_okay=False),
        seed: int | None = typer.Option(None, "--seed", help="Seed of renders, patches and "
                                        "trees (default: forest.seed of the config)."),
        trees: int | None = typer.Option(None, "--trees", help="Number of trees (default: "
                                         "forest.n_trees)."),
        weighting: str | None = typer.Option(None, "--weighting", help="Gain weighting: "
                                             "interleaved, linear or exponential."),
        holdout: int = typer.Option(0, "--holdout", help="Score the forest on this many fresh "
                                    "renders (seed + 1, wider head shapes) and store the "
                                    "numbers in the file.", min=0),
        jobs: int | None = typer.Option(None, "--jobs", help="Worker processes that render "
                                        "and grow trees (default: the CPUs this process may "
                                        "use); the same forest for any number.", min=1),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Train a head-pose forest (Fanelli et al.'s regression forest) into an HDF5 artefact.

        Patches of 80x80 px are labelled head / not head with the offset to the head centre
        and the head's angles; each node keeps the best random rectangle-pair test by the
        chosen gain weighting. The same seed gives the same forest.

        Example: frog train-headpose --synthetic 3000 --holdout 100 --jobs 2 -o forest.h5
        """
        from frogcli.pipelines.headpose import TrainHeadPoseConfig
        from frogcli.pipelines.headpose import train_headpose as train

        console.set_quiet(quiet or json_out)
        config = load_config(TrainHeadPoseConfig, "headpose", config_file, overrides)
        changes = {k: v for k, v in (("seed", seed), ("n_trees", trees),
                                     ("weighting", weighting)) if v is not None}
        if changes:
            config = dataclasses.replace(config, forest=dataclasses.replace(config.forest,
                                                                            **changes))
        config.forest.check()
        check_writable(output, force)
        n_jobs = jobs or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                          else os.cpu_count() or 1)
        with console.stage_progress() as progress:
            trained = train(config, synthetic, tuple(biwi_dirs), template, holdout, progress,
                            n_jobs)
        trained.forest.save(output, force, trained.provenance, trained.metrics,
                            config_to_dict(config))
        summary = {"output": str(output), "provenance": trained.provenance,
                   "metrics": trained.metrics}
        if json_out:
            console.print_json(summary)
            return
        forest = trained.forest
        rows = [("output", output), ("trees", forest.n_trees),
                ("patches", f"{trained.provenance['patches']} "
                 f"({trained.provenance['head_patches']} on the head)"),
                ("leaves", int(forest.p_head_.size)),
                ("time", f"{trained.metrics['patch_seconds']} s patches, "
                 f"{trained.metrics['train_seconds']} s trees, {trained.metrics['jobs']} jobs")]
        held = trained.metrics.get("holdout")
        if held:
            rows.append(("held-out renders", _summary_text(held)))
        console.out.print(console.key_value_table("frog train-headpose", rows))


def _summary_text(s: dict) -> str:
    if not s["detected"]:
        return f"{s['n_frames']} frames, no head detected"
    return (f"{s['n_frames']} frames, detected {100 * s['detection_rate']:.1f} %, "
            f"yaw/pitch/roll MAE {s['yaw_mae']:.1f}/{s['pitch_mae']:.1f}/{s['roll_mae']:.1f} "
            f"deg, centre {s['center_mae_mm']:.1f} mm, {s['ms_per_frame']:.0f} ms/frame")

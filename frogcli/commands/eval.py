"""``frog eval``: one command to evaluate any kind of dataset."""

from __future__ import annotations

from pathlib import Path

import typer

from frogcli import console
from frogcli.commands.common import ForceOption, JsonOption, QuietOption, handle_errors
from frogcli.commands.headpose import parse_strides
from frogcli.errors import ConfigError
from frogcli.evaluation.datasets import EvalOptions, evaluate_datasets, kinds


def register(app: typer.Typer) -> None:
    @app.command("eval")
    @handle_errors
    def eval_(
        datasets: list[Path] = typer.Option([], "--dataset", help="Dataset folder (repeatable); "
                                            "its kind is recognised from its content."),
        kind: str | None = typer.Option(None, "--kind", help="Dataset kind, instead of "
                                        "recognising it (see --list-kinds)."),
        rig: Path | None = typer.Option(None, "--rig", help="Rig file, for stereo kinds."),
        output: Path | None = typer.Option(None, "-o", "--output", help="Folder for reports "
                                           "(CSV, plots)."),
        list_kinds: bool = typer.Option(False, "--list-kinds", help="List the dataset kinds "
                                        "and exit."),
        negatives: list[Path] = typer.Option([], "--negatives", help="Folder of person-free "
                                             "images to sample negative windows from (person "
                                             "windows); repeatable: each folder is reported "
                                             "alone and all of them pooled."),
        experts: str | None = typer.Option(None, "--experts", help="Orientation experts "
                                           "artefact, or 'default' (person windows, "
                                           "orientation labels)."),
        model: str | None = typer.Option(None, "--model", help="Model artefact, or 'default' "
                                         "(face sets: DRMF)."),
        methods: list[str] = typer.Option([], "--method", help="Method(s) to compare, "
                                          "repeatable or comma-separated (disparity: "
                                          "sgbm is always added; faces: see --fitter)."),
        max_disparity: int | None = typer.Option(None, "--max-disparity", help="Disparity "
                                                 "range (default: calib.txt ndisp, else "
                                                 "from the ground truth)."),
        fitters: list[str] = typer.Option([], "--fitter", help="Face fitters side by side, "
                                          "e.g. drmf,rlms,mean-shape."),
        init: str | None = typer.Option(None, "--init", help="Face initialisation: gt-box "
                                        "or detector."),
        norm: str | None = typer.Option(None, "--norm", help="Face error normalisation: "
                                        "inter-ocular, inter-pupil or diagonal."),
        points: int | None = typer.Option(None, "--points", help="Landmarks scored: 68, 66 "
                                          "or 49."),
        seed: int = typer.Option(0, "--seed", help="Seed of any sampling (e.g. negative "
                                 "windows)."),
        run: Path | None = typer.Option(None, "--run", help="Output folder of frog run "
                                        "(tracking: tracks.txt, run.json, detections.jsonl)."),
        stride: str | None = typer.Option(None, "--stride", help="Head-pose depth: patch "
                                          "stride in px, or a sweep 4,6,8,10 (default: "
                                          "inference.stride)."),
        fanelli_trees: Path | None = typer.Option(None, "--fanelli-trees", help="Head-pose "
                                                  "depth: folder of Fanelli's original trees, "
                                                  "run on the same frames.", file_okay=False),
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Evaluate on a dataset folder: its kind is recognised, metrics printed, reports written.

        Example: frog eval --dataset data/samples/calib-opencv --rig rig.yaml
        """
        import frogcli.evaluation.kinds  # noqa: F401  (registers the shipped kinds; heavy)

        console.set_quiet(quiet or json_out)
        if list_kinds:
            for k in kinds():
                console.out.print(f"[bold]{k.name}[/bold]: {k.description}")
            return
        if not datasets:
            raise ConfigError("frog eval needs --dataset PATH (see frog eval --help)")
        extra = {
            "negatives": negatives or None, "experts": experts, "model": model,
            "methods": _split(methods), "max_disparity": max_disparity,
            "fitters": _split(fitters), "init": init, "norm": norm, "points": points,
            "seed": seed, "run": run, "fanelli_trees": fanelli_trees,
            "strides": parse_strides(stride) if stride else None,
        }
        options = EvalOptions(rig=rig, output=output, force=force, extra=extra)
        reports = evaluate_datasets(datasets, options, kind)
        if json_out:
            summaries = [r.summary for r in reports]
            console.print_json(summaries[0] if len(summaries) == 1 else summaries)
            return
        for report in reports:
            rows = [("kind", report.kind), *report.rows]
            rows += [("wrote", str(f)) for f in report.files]
            console.out.print(console.key_value_table("frog eval", rows))


def _split(values: list[str]) -> list[str]:
    """``["a,b", "c"]`` -> ``["a", "b", "c"]``: options that are repeatable or comma lists."""
    return [v.strip() for value in values for v in value.split(",") if v.strip()]

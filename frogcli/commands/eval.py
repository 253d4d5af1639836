"""``frog eval``: one command to evaluate any kind of dataset."""

from __future__ import annotations

from pathlib import Path

import typer

from frogcli import console
from frogcli.commands.common import ForceOption, JsonOption, QuietOption
from frogcli.errors import ConfigError
from frogcli.evaluation.datasets import EvalOptions, evaluate_dataset, kinds


def register(app: typer.Typer) -> None:
    from frogcli.cli import handle_errors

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
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Evaluate on a dataset folder: its kind is recognised, metrics printed, reports written.

        Example: frog eval --dataset data/samples/calib-opencv --rig rig.yaml
        """
        console.set_quiet(quiet or json_out)
        if list_kinds:
            for k in kinds():
                console.out.print(f"[bold]{k.name}[/bold]: {k.description}")
            return
        if not datasets:
            raise ConfigError("frog eval needs --dataset PATH (see frog eval --help)")
        reports = []
        for i, path in enumerate(datasets):
            out = output
            if output is not None and len(datasets) > 1:
                out = output / f"{i:02d}-{Path(path).name}"
            reports.append(evaluate_dataset(path, EvalOptions(rig=rig, output=out,
                                                              force=force), kind))
        if json_out:
            summaries = [r.summary for r in reports]
            console.print_json(summaries[0] if len(summaries) == 1 else summaries)
            return
        for report in reports:
            rows = [("kind", report.kind), *report.rows]
            rows += [("wrote", str(f)) for f in report.files]
            console.out.print(console.key_value_table("frog eval", rows))

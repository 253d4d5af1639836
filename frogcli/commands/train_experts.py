"""``frog train-experts``: train the orientation experts into an HDF5 artefact."""

from __future__ import annotations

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
from frogcli.pipelines.train_experts import ExpertsConfig, train_experts


def register(app: typer.Typer) -> None:
    @app.command("train-experts")
    @handle_errors
    def train_experts_cmd(
        output: Path = typer.Option(..., "-o", "--output", help="Experts artefact to write "
                                    "(.h5)."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Train the four orientation experts (front, right, back, left) into an artefact.

        Bootstrapped linear SVMs with Platt calibration; reports validation miss rates and
        orientation errors.

        Data folders come from the config (data.root, default ../shared/data/peds).
        Example: frog train-experts -o experts.h5 --set train.max_rounds=2
        """
        console.set_quiet(quiet or json_out)
        config = load_config(ExpertsConfig, "experts", config_file, overrides)
        check_writable(output, force)
        with console.stage_progress() as progress:
            trained = train_experts(config, progress)
        trained.model.save(output, force, provenance=trained.provenance,
                           metrics={"validation": trained.validation},
                           config=config_to_dict(config))
        metrics = trained.model.metrics_
        val = trained.validation
        if json_out:
            console.print_json({"output": str(output), "training": metrics,
                                "validation": val, "provenance": trained.provenance})
            return
        rows = [("output", output),
                ("people", f"{metrics['people']} for the SVMs ({metrics['labelled_people']} "
                           f"orientation-labelled), {metrics['calibration_people']} for "
                           "calibration (flips included)"),
                ("expert positives", ", ".join(str(n) for n in metrics["expert_positives"])),
                ("negatives", f"{metrics['negatives']} ({metrics['random_negatives']} random, "
                              f"hard per round {metrics['hard_negatives_per_round']})")]
        if val:
            rows += [("val miss rate @ FPPW 1e-3",
                      f"{100 * val['miss_rate_fppw_1e-3']:.2f} % (OpenCV Daimler "
                      f"{100 * val.get('daimler_miss_rate_fppw_1e-3', float('nan')):.2f} %)"),
                     ("val miss rate @ FPPW 1e-2",
                      f"{100 * val['miss_rate_fppw_1e-2']:.2f} % (OpenCV Daimler "
                      f"{100 * val.get('daimler_miss_rate_fppw_1e-2', float('nan')):.2f} %)"),
                     ("val orientation", _orientation_line(val))]
            if "inria_orientation_mae_deg" in val:
                rows.append(("val orientation, INRIA", _orientation_line(val, "inria_")))
        console.out.print(console.key_value_table("frog train-experts", rows))


def _orientation_line(val: dict, prefix: str = "") -> str:
    nan = float("nan")
    key = f"{prefix}orientation"
    return (f"MAE {val.get(f'{key}_mae_deg', nan):.1f}°, 4-class "
            f"{100 * val.get(f'{key}_accuracy4', nan):.1f} %, 8-class "
            f"{100 * val.get(f'{key}_accuracy8', nan):.1f} %")

"""``frog train-drmf``: a multiview DRMF face model from annotated faces."""

from __future__ import annotations

from pathlib import Path

import typer

from frogcli import console
from frogcli.commands.common import ConfigOption, ForceOption, JsonOption, QuietOption, SetOption
from frogcli.config import load_config
from frogcli.io.atomic import check_writable


def register(app: typer.Typer) -> None:
    from frogcli.cli import handle_errors

    @app.command("train-drmf")
    @handle_errors
    def train_drmf(
        data: list[Path] = typer.Option(..., "--data", help="Folder of face images with .pts / "
                                        ".ljson beside them or dlib XMLs, or a text file "
                                        "listing images (repeatable)."),
        output: Path = typer.Option(..., "-o", "--output", help="Model file to write (.h5)."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Train a DRMF face model (3-D PDM, HOG patch experts, response-map PCA and a
        regression cascade per view) and write it as an HDF5 artefact.

        Example: frog train-drmf --data faces/lfpw --data faces/helen -o drmf.h5
        """
        from frogcli.io.landmarks import load_face_set
        from frogcli.models.drmf import DRMFConfig
        from frogcli.models.drmf import train_drmf as train

        console.set_quiet(quiet or json_out)
        config = load_config(DRMFConfig, "drmf", config_file, overrides)
        check_writable(output, force)
        records = load_face_set(list(data))
        console.info(f"{len(records)} annotated faces in {len(data)} source(s)")
        with console.stage_progress() as progress:
            model = train(records, config, progress)
        model.save(output, force)
        metrics = model.metrics_
        if json_out:
            console.print_json({"output": str(output), "provenance": model.provenance_,
                                "metrics": metrics})
            return
        rows = [("output", output), ("faces", model.provenance_["n_faces"]),
                ("PDM modes", metrics["pdm_modes"])]
        for name, view in metrics["views"].items():
            last = view["stages"][-1]
            first = view["stages"][0]
            rows.append((f"view {name}", f"{view['n_samples']} samples, RMSE "
                         f"{first['rmse_before_px']:.2f} -> {last['rmse_after_px']:.2f} px "
                         "(reference face, training)"))
        rows.append(("detector", "stored" if model.detector is not None else "none"))
        rows.append(("time", f"{metrics['train_seconds']} s"))
        console.out.print(console.key_value_table("frog train-drmf", rows))

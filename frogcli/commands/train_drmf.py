"""``frog train-drmf``: a multiview DRMF face model from annotated faces."""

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
from frogcli.config import load_config
from frogcli.io.atomic import atomic_path, check_writable


def write_image_list(path: Path, images: list[str], force: bool) -> None:
    """Write one image path a line (a list file ``frog eval --dataset`` reads), atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, force) as tmp:
        Path(tmp).write_text("".join(f"{image}\n" for image in images), encoding="utf-8")


def register(app: typer.Typer) -> None:
    @app.command("train-drmf")
    @handle_errors
    def train_drmf(
        data: list[Path] = typer.Option(..., "--data", help="Folder of face images with .pts / "
                                        ".ljson beside them or dlib XMLs, or a text file "
                                        "listing images (repeatable)."),
        output: Path = typer.Option(..., "-o", "--output", help="Model file to write (.h5)."),
        holdout: float = typer.Option(0.0, "--holdout", help="Hold out this fraction of the "
                                      "faces for validation (seeded by the config seed, split "
                                      "by source image) and train on the rest.", min=0.0,
                                      max=0.9),
        holdout_list: Path | None = typer.Option(None, "--holdout-list", help="Where to write "
                                                 "the held-out image list (default: next to "
                                                 "the model, NAME-val.txt); use it with frog "
                                                 "eval --dataset."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Train a DRMF face model from annotated faces into an HDF5 artefact.

        A 3-D PDM, HOG patch experts, response-map PCA and a regression cascade per view.

        Example: frog train-drmf --data faces/lfpw --data faces/helen -o drmf.h5
        """
        from frogcli.io.landmarks import load_face_set
        from frogcli.models.drmf import DRMFConfig, is_validation
        from frogcli.models.drmf import train_drmf as train

        console.set_quiet(quiet or json_out)
        config = load_config(DRMFConfig, "drmf", config_file, overrides)
        check_writable(output, force)
        val_list = None
        if holdout > 0:
            val_list = holdout_list or output.with_name(output.stem + "-val.txt")
            check_writable(val_list, force)
        records = load_face_set(list(data))
        console.info(f"{len(records)} annotated faces in {len(data)} source(s)")
        held = []
        if holdout > 0:
            held = [r for r in records if is_validation(r.image_path, holdout, config.seed)]
            records = [r for r in records if not is_validation(r.image_path, holdout,
                                                               config.seed)]
            console.info(f"{len(held)} faces held out for validation, {len(records)} to train")
        with console.stage_progress() as progress:
            model = train(records, config, progress)
        if val_list is not None:
            model.provenance_["holdout"] = {"fraction": holdout, "seed": config.seed,
                                            "n_faces": len(held), "list": str(val_list),
                                            "rule": "sha256(seed:folder/source-image) < "
                                                    "fraction"}
            write_image_list(val_list, sorted({str(r.image_path) for r in held}), force)
        model.save(output, force)
        metrics = model.metrics_
        if json_out:
            console.print_json({"output": str(output), "holdout_list": val_list,
                                "provenance": model.provenance_,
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
        yaw = metrics["yaw_regressor"]
        rows.append(("yaw regressor", f"{yaw['n_samples']} samples, mean error "
                     f"{yaw['train_mae_deg']:.1f} deg (training; chooses "
                     f"{model.config.views.keep or 'all'} views per face)"))
        roll = metrics.get("roll_regressor")
        if roll:
            rows.append(("roll regressor", f"{roll['n_samples']} samples, mean error "
                         f"{roll['train_mae_deg']:.1f} deg (training; rotates the canvas "
                         f"beyond {model.config.views.roll_min_deg:g} deg)"))
        refine = metrics.get("refine") or {}
        if "rmse_px" in refine:
            rmse = refine["rmse_px"]
            rows.append(("refinement", f"{len(rmse) - 1} stage(s) on {refine['n_samples']} "
                         f"DRMF fits (and moved copies), RMSE {rmse[0]:.2f} -> {rmse[-1]:.2f} "
                         "px (canvas, training fits)"))
        aligned = refine.get("aligned")
        if aligned:
            rmse = aligned["rmse_px"]
            read = ", each read mirrored too" if model.config.refine.aligned_mirror else ""
            rows.append(("aligned refinement", f"{len(rmse) - 1} stage(s) on "
                         f"{aligned['n_samples']} rows (fits and moved copies{read}), RMSE "
                         f"{rmse[0]:.2f} -> {rmse[-1]:.2f} px (aligned canvas, training fits)"))
        rows.append(("detector", "stored" if model.detector is not None else "none"))
        if val_list is not None:
            rows.append(("held out", f"{len(held)} faces listed in {val_list}"))
        rows.append(("time", f"{metrics['train_seconds']} s"))
        console.out.print(console.key_value_table("frog train-drmf", rows))

"""``frog calibrate``: a stereo rig from chessboard pairs, or one camera from chessboard
images."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import typer

from frogcli import console
from frogcli.commands.common import (
    ConfigOption,
    ForceOption,
    JsonOption,
    QuietOption,
    SetOption,
    handle_errors,
    parse_board,
)
from frogcli.config import config_to_dict, load_config
from frogcli.errors import ConfigError
from frogcli.geometry.calibration import CalibrateConfig, RectifyConfig
from frogcli.io.atomic import check_writable
from frogcli.io.camera import write_camera
from frogcli.io.rig import write_rig
from frogcli.pipelines.calibrate import calibrate_camera_folder, calibrate_folder

MODEL_CHOICES = ("auto", "pinhole", "rational", "fisheye")


def register(app: typer.Typer) -> None:
    @app.command("calibrate")
    @handle_errors
    def calibrate(
        stereo_dir: Path | None = typer.Option(None, "--stereo-dir", help="Folder of chessboard "
                                               "pairs: leftNN.*/rightNN.*, left-NNNN.*/"
                                               "right-NNNN.*, or left/ and right/ subfolders."),
        mono_dir: Path | None = typer.Option(None, "--mono-dir", help="Folder of chessboard "
                                             "images of one camera (instead of --stereo-dir): "
                                             "writes a camera file (K, D, image size)."),
        board: str = typer.Option(..., "--board", help="Inner corners COLSxROWS, e.g. 9x6."),
        output: Path = typer.Option(..., "-o", "--output", help="Rig file to write: .yaml "
                                    "(OpenCV FileStorage) or .h5 (HDF5 artefact); with "
                                    "--mono-dir a camera .yaml."),
        square: float = typer.Option(0.025, "--square", help="Side of one square; the baseline "
                                     "and T are in this unit (default metres)."),
        list_file: Path | None = typer.Option(None, "--list", help="OpenCV image list "
                                              "(stereo_calib.xml) instead of file-name pairing."),
        model: str = typer.Option("auto", "--model", help="Lens model: auto (chosen by "
                                  "cross-validation), pinhole, rational or fisheye."),
        alpha: float | None = typer.Option(None, "--alpha", help="Rectification scaling (with "
                                           "--mono-dir: of the pinhole camera): 0 keeps only "
                                           "valid pixels, 1 keeps all source pixels."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Calibrate a stereo rig from chessboard pairs and write the rig with rectification,
        or one camera from chessboard images (--mono-dir) and write its K, D and pinhole camera.

        Example: frog calibrate --stereo-dir data/samples/calib-opencv --board 9x6 -o rig.yaml

        Example: frog calibrate --mono-dir shots --board 9x6 -o camera.yaml
        """
        console.set_quiet(quiet or json_out)
        if (stereo_dir is None) == (mono_dir is None):
            raise ConfigError("give --stereo-dir DIR (a stereo rig) or --mono-dir DIR (one "
                              "camera), " + ("not both" if stereo_dir else "one of them"))
        if mono_dir is not None and list_file is not None:
            raise ConfigError("--list pairs stereo images: use it with --stereo-dir, not "
                              "--mono-dir")
        cols_rows = parse_board(board)
        if square <= 0:
            raise ConfigError(f"--square {square}: the square size must be positive")
        if model not in MODEL_CHOICES:
            raise ConfigError(f"--model {model!r}: choose one of {', '.join(MODEL_CHOICES)}")
        config = load_config(CalibrateConfig, "calibrate", config_file, overrides)
        if model != "auto":
            config = replace(config, model=replace(config.model, candidates=(model,)))
        if alpha is not None:
            config = replace(config, rectify=RectifyConfig(alpha=alpha))
        check_writable(output, force)
        if mono_dir is not None:
            _calibrate_camera(mono_dir, cols_rows, square, config, output, force, json_out)
            return

        with console.stage_progress() as progress:
            run = calibrate_folder(stereo_dir, cols_rows, square, config, list_file, progress)
        result = run.result
        rig = result.rig
        for path in run.pairs.unpaired:
            console.warn(f"{path} has no partner image and was skipped")
        for name in result.not_found:
            console.warn(f"board not found in both images of {name}: pair skipped")
        for name, why in result.skipped_models.items():
            console.warn(f"lens model {name} set aside: {why}")
        for name, rms in result.rejected.items():
            console.warn(f"view {name} rejected: RMS {rms:.3f} px, far above the rest")
        write_rig(output, rig, force)

        if json_out:
            console.print_json({
                "model": rig.model,
                "distortion": rig.distortion,
                "rms_stereo": rig.rms_stereo,
                "rectified_dy_rms": rig.rectified_dy_rms,
                "views_used": list(rig.views_used),
                "views_rejected": list(rig.views_rejected),
                "n_views_used": len(rig.views_used),
                "n_views_rejected": len(rig.views_rejected),
                "baseline": rig.baseline,
                "image_size": list(rig.image_size),
                "cv_errors": result.cv_errors,
                "pairs_total": result.pairs_total,
                "pairs_found": result.pairs_found,
                "flipped": list(result.flipped),
                "skipped_models": result.skipped_models,
                "corner_refinement": result.refinement,
                "frontal_refinement": result.frontal,
                "output": str(output),
                "config": config_to_dict(config),
            })
            return
        rows = [
            ("output", output),
            ("model", f"{rig.model} ({rig.distortion})"),
            ("image size", f"{rig.width}x{rig.height}"),
            ("pairs", f"{result.pairs_found} of {result.pairs_total} with the board in both "
                      f"images, {len(rig.views_used)} used"),
            ("rejected", ", ".join(rig.views_rejected) or "none"),
            ("rms_stereo", f"{rig.rms_stereo:.4f} px"),
            ("rectified_dy_rms", f"{rig.rectified_dy_rms:.4f} px"),
            ("baseline", f"{rig.baseline:.5g} (units of --square)"),
        ]
        for i, (K, D) in enumerate(((rig.K1, rig.D1), (rig.K2, rig.D2)), start=1):
            rows.append((f"camera {i}", f"fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} "
                                        f"cy {K[1, 2]:.2f} D {np.array2string(D, precision=4)}"))
        rows.append(("corner refinement", result.refinement
                     + (f", then fronto-parallel {result.frontal}" if result.frontal else "")))
        if result.cv_errors:
            rows.append(("held-out error", ", ".join(
                f"{name} {err:.4f} px" for name, err in result.cv_errors.items())))
        console.out.print(console.key_value_table("frog calibrate", rows))


def _calibrate_camera(mono_dir: Path, board: tuple[int, int], square: float,
                      config: CalibrateConfig, output: Path, force: bool, json_out: bool
                      ) -> None:
    """``frog calibrate --mono-dir``: one camera to ``output``, reported as a table or JSON."""
    if output.suffix.lower() not in (".yaml", ".yml", ".xml"):
        raise ConfigError(f"-o {output}: a camera file is .yaml, .yml or .xml")
    with console.stage_progress() as progress:
        result = calibrate_camera_folder(mono_dir, board, square, config, progress)
    camera = result.camera
    for name in result.not_found:
        console.warn(f"board not found in {name}: image skipped")
    for name, why in result.skipped_models.items():
        console.warn(f"lens model {name} set aside: {why}")
    for name, rms in result.rejected.items():
        console.warn(f"view {name} rejected: RMS {rms:.3f} px, far above the rest")
    write_camera(output, camera, force)
    pinhole = camera.pinhole
    if json_out:
        console.print_json({
            "model": camera.model,
            "distortion": camera.distortion,
            "rms": camera.rms,
            "views_used": list(camera.views_used),
            "views_rejected": list(camera.views_rejected),
            "n_views_used": len(camera.views_used),
            "n_views_rejected": len(camera.views_rejected),
            "K": camera.K.tolist(),
            "D": camera.D.tolist(),
            "image_size": list(camera.image_size),
            "pinhole": {"focal_px": pinhole.focal_px, "cx": pinhole.cx, "cy": pinhole.cy},
            "cv_errors": result.cv_errors,
            "images_total": result.views_total,
            "images_found": result.views_found,
            "skipped_models": result.skipped_models,
            "corner_refinement": result.refinement,
            "frontal_refinement": result.frontal,
            "output": str(output),
            "config": config_to_dict(config),
        })
        return
    K = camera.K
    rows = [
        ("output", output),
        ("model", f"{camera.model} ({camera.distortion})"),
        ("image size", f"{camera.width}x{camera.height}"),
        ("images", f"{result.views_found} of {result.views_total} with the board, "
                   f"{len(camera.views_used)} used"),
        ("rejected", ", ".join(camera.views_rejected) or "none"),
        ("rms", f"{camera.rms:.4f} px"),
        ("camera", f"fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f} "
                   f"D {np.array2string(camera.D, precision=4)}"),
        ("pinhole", f"f {pinhole.focal_px:.2f} cx {pinhole.cx:.2f} cy {pinhole.cy:.2f} "
                    f"(alpha {camera.alpha:g})"),
        ("corner refinement", result.refinement
         + (f", then fronto-parallel {result.frontal}" if result.frontal else "")),
    ]
    if result.cv_errors:
        rows.append(("held-out error", ", ".join(
            f"{name} {err:.4f} px" for name, err in result.cv_errors.items())))
    console.out.print(console.key_value_table("frog calibrate --mono-dir", rows))

"""``frog rectify``: rectified copies of stereo pairs."""

from __future__ import annotations

from pathlib import Path

import typer

from frogcli import console
from frogcli.commands.common import ForceOption, JsonOption, QuietOption, handle_errors
from frogcli.io.rig import read_rig
from frogcli.pipelines.rectify import rectify_folder


def register(app: typer.Typer) -> None:
    @app.command("rectify")
    @handle_errors
    def rectify(
        rig_path: Path = typer.Option(..., "--rig", help="Rig file from frog calibrate (.yaml "
                                      "or .h5)."),
        stereo_dir: Path = typer.Option(..., "--stereo-dir", help="Folder of stereo pairs."),
        output: Path = typer.Option(..., "-o", "--output", help="Output folder for the "
                                    "rectified pairs (PNG)."),
        preview: bool = typer.Option(False, "--preview", help="Also write side-by-side PNGs "
                                     "with horizontal epipolar lines to OUT/preview/."),
        list_file: Path | None = typer.Option(None, "--list", help="OpenCV image list instead "
                                              "of file-name pairing."),
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Rectify stereo pairs with a calibrated rig (rows of both images then correspond).

        Example: frog rectify --rig rig.yaml --stereo-dir data/samples/calib-opencv -o rect
        --preview
        """
        console.set_quiet(quiet or json_out)
        rig = read_rig(rig_path)
        with console.progress("rectifying") as bar:
            written = rectify_folder(rig, stereo_dir, output, preview, force, list_file, bar)
        if json_out:
            console.print_json({"output": str(output), "pairs": [
                {"name": w.pair.name, "left": str(w.left), "right": str(w.right),
                 "preview": None if w.preview is None else str(w.preview)} for w in written]})
            return
        console.info(f"wrote {len(written)} rectified pairs to {output}"
                     + (f" (previews in {output / 'preview'})" if preview else ""))

"""``frog ground-plane``: the floor plane of a rig (markers or disparity), as YAML."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer

from frogcli import console
from frogcli.commands.common import ConfigOption, ForceOption, JsonOption, QuietOption, SetOption
from frogcli.config import load_config
from frogcli.geometry.disparity import DisparityConfig, with_method
from frogcli.geometry.ground import GroundConfig
from frogcli.io.ground import ground_to_dict
from frogcli.io.rig import read_rig
from frogcli.pipelines.disparity import ROW_MISMATCH_PX, rectification_offsets
from frogcli.pipelines.ground import find_ground, write_ground_run


def register(app: typer.Typer) -> None:
    from frogcli.cli import handle_errors

    @app.command("ground-plane")
    @handle_errors
    def ground_plane(
        rig_path: Path = typer.Option(..., "--rig", help="Rig file from frog calibrate (its "
                                      "square size in metres)."),
        markers: Path | None = typer.Option(None, "--markers", help="markers.yaml: floor "
                                            "markers in the rectified left image, "
                                            "'- {u: PX, v: PX, x: M, y: M}' with their floor "
                                            "position, or '- {u: PX, v: PX}' just on the "
                                            "floor (then triangulated; needs --stereo-dir)."),
        stereo_dir: Path | None = typer.Option(None, "--stereo-dir", help="Stereo pairs of "
                                               "the rig: the floor is fitted robustly to "
                                               "their disparity."),
        output: Path = typer.Option(..., "-o", "--output", help="ground.yaml to write."),
        rectified: bool = typer.Option(False, "--rectified", help="The pairs are already "
                                       "rectified with this rig."),
        max_disparity: int | None = typer.Option(None, "--max-disparity", help="Disparity "
                                                 "range (px)."),
        max_frames: int = typer.Option(10, "--max-frames", help="Pairs used from "
                                       "--stereo-dir."),
        preview: bool = typer.Option(False, "--preview", help="Also write NAME.preview.png: "
                                     "a 1 m floor grid on the first left image."),
        seed: int = typer.Option(0, "--seed", help="Seed of the robust fit."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Find the floor plane of a rig, from floor markers or from disparity.

        Writes the plane n·X = d in the rectified left camera frame (m), the camera height,
        pitch and roll.

        Example: frog ground-plane --rig rig.yaml --stereo-dir pairs -o ground.yaml --preview
        """
        console.set_quiet(quiet or json_out)
        config = load_config(GroundConfig, "ground", config_file, overrides)
        disparity_config = with_method(load_config(DisparityConfig, "disparity"), None,
                                       max_disparity)
        rig = read_rig(rig_path)
        if rectified and stereo_dir is not None:
            for name, offset in rectification_offsets(stereo_dir, max_frames).items():
                if offset is not None and offset > ROW_MISMATCH_PX:
                    console.warn(f"{name}: matched features differ by {offset:.1f} px in "
                                 "rows; the pair does not look rectified (drop --rectified)")
        with console.progress("disparity") as bar:
            run = find_ground(rig, config, disparity_config, markers, stereo_dir, rectified,
                              max_frames, seed, bar)
        written = write_ground_run(run, output, preview, force)
        data = ground_to_dict(run.plane, run.provenance)
        if json_out:
            console.print_json({**data, "output": [str(p) for p in written]})
            return
        plane = run.plane
        console.out.print(console.key_value_table("frog ground-plane", [
            ("plane n·X = d", f"n = ({', '.join(f'{x:+.4f}' for x in plane.normal)}), "
                              f"d = {plane.d:.4f} m"),
            ("camera height", f"{plane.camera_height:.3f} m"),
            ("pitch", f"{np.degrees(plane.pitch):.2f}°"),
            ("roll", f"{np.degrees(plane.roll):.2f}°"),
            ("source", plane.source),
            *[(k, str(v)) for k, v in data["stats"].items()],
            *[("wrote", str(p)) for p in written],
        ]))

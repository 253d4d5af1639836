"""``frog ground-plane``: the floor plane of a rig (markers or disparity) or of a single camera
(markers, or the people walking on it), as YAML."""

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
)
from frogcli.config import load_config
from frogcli.errors import ConfigError
from frogcli.geometry.disparity import DisparityConfig, with_method
from frogcli.geometry.ground import GroundConfig
from frogcli.io.camera import read_camera
from frogcli.io.ground import ground_to_dict
from frogcli.io.rig import read_rig
from frogcli.pipelines.disparity import ROW_MISMATCH_PX, rectification_offsets
from frogcli.pipelines.ground import (
    GroundRun,
    find_ground,
    find_ground_mono,
    find_ground_people,
    write_ground_run,
)


def register(app: typer.Typer) -> None:
    @app.command("ground-plane")
    @handle_errors
    def ground_plane(
        rig_path: Path | None = typer.Option(None, "--rig", help="Rig file from frog calibrate "
                                             "(its square size in metres)."),
        camera_path: Path | None = typer.Option(None, "--camera", help="Camera file of a "
                                                "single camera (frog calibrate --mono-dir, "
                                                "OpenCV or ROS), instead of --rig; needs "
                                                "--markers with x and y, or --people."),
        markers: Path | None = typer.Option(None, "--markers", help="markers.yaml: floor "
                                            "markers in the rectified left image (with "
                                            "--camera: in the raw image), "
                                            "'- {u: PX, v: PX, x: M, y: M}' with their floor "
                                            "position, or '- {u: PX, v: PX}' just on the "
                                            "floor (then triangulated; needs --stereo-dir)."),
        people: Path | None = typer.Option(None, "--people", help="With --camera, instead "
                                           "of --markers: boxes of whole upright people in "
                                           "MOTChallenge format (an annotation, or the "
                                           "tracks.txt of frog run --images without a "
                                           "ground); the floor is the one that puts their "
                                           "heads where the boxes' tops are."),
        person_height: float = typer.Option(1.7, "--person-height", help="With --people: "
                                            "their mean height (m); the camera height "
                                            "scales with it."),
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
                                     "a 1 m floor grid on the first left image (with "
                                     "--camera: on --image, undistorted)."),
        image: Path | None = typer.Option(None, "--image", help="With --camera: a raw frame "
                                          "of the camera for --preview."),
        seed: int = typer.Option(0, "--seed", help="Seed of the robust fit."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Find the floor plane of a rig (markers or disparity) or of one camera (markers).

        Writes the plane n·X = d in the rectified left camera frame (m), the camera height,
        pitch and roll. With --camera the plane is in the camera's pinhole (undistorted)
        frame and the file also holds the lens, to map the raw image there.

        Example: frog ground-plane --rig rig.yaml --stereo-dir pairs -o ground.yaml --preview

        Example: frog ground-plane --camera camera.yaml --markers markers.yaml -o ground.yaml

        Example: frog ground-plane --camera camera.yaml --people run/tracks.txt -o ground.yaml
        """
        console.set_quiet(quiet or json_out)
        if (rig_path is None) == (camera_path is None):
            raise ConfigError("give --rig FILE (a stereo rig) or --camera FILE (one camera), "
                              + ("not both" if rig_path else "one of them"))
        config = load_config(GroundConfig, "ground", config_file, overrides)
        if camera_path is not None:
            if stereo_dir is not None:
                raise ConfigError("--stereo-dir needs --rig: with --camera the floor comes "
                                  "from --markers with x and y")
            if (markers is None) == (people is None):
                raise ConfigError("--camera needs --markers FILE with the floor position x, y "
                                  "(m) of every marker, or --people TRACKS"
                                  + (", not both" if markers else ""))
            if not 0.5 <= person_height <= 2.5:
                raise ConfigError(f"--person-height {person_height} m is no mean height of "
                                  "people: give it in metres (e.g. 1.7)")
            camera = read_camera(camera_path)
            run = (find_ground_mono(camera, markers, image) if markers is not None else
                   find_ground_people(camera, people, person_height, image))
            run = replace(run, provenance={"camera": str(camera_path), **run.provenance})
        else:
            if image is not None:
                raise ConfigError("--image is for --camera: with --rig the preview is drawn "
                                  "on the first left image of --stereo-dir")
            if people is not None:
                raise ConfigError("--people is for --camera: a rig finds the floor in its "
                                  "disparity (--stereo-dir)")
            run = _find_ground_rig(rig_path, config, markers, stereo_dir, rectified,
                                   max_disparity, max_frames, seed)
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


def _find_ground_rig(rig_path: Path, config: GroundConfig, markers: Path | None,
                     stereo_dir: Path | None, rectified: bool, max_disparity: int | None,
                     max_frames: int, seed: int) -> GroundRun:
    disparity_config = with_method(load_config(DisparityConfig, "disparity"), None,
                                   max_disparity)
    rig = read_rig(rig_path)
    if rectified and stereo_dir is not None:
        for name, offset in rectification_offsets(stereo_dir, max_frames).items():
            if offset is not None and offset > ROW_MISMATCH_PX:
                console.warn(f"{name}: matched features differ by {offset:.1f} px in "
                             "rows; the pair does not look rectified (drop --rectified)")
    with console.progress("disparity") as bar:
        return find_ground(rig, config, disparity_config, markers, stereo_dir, rectified,
                           max_frames, seed, bar)

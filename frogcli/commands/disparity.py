"""``frog disparity``: dense disparity of stereo pairs (PFM, colour PNG, optional depth)."""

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
from frogcli.errors import ConfigError
from frogcli.geometry.disparity import METHODS, DisparityConfig, with_method
from frogcli.io.rig import read_rig
from frogcli.pipelines.disparity import (
    ROW_MISMATCH_PX,
    DisparityResult,
    disparity_folder,
    disparity_pair,
)


def _warn_rows(results: list[DisparityResult]) -> None:
    for r in results:
        if r.row_offset is not None and r.row_offset > ROW_MISMATCH_PX:
            console.warn(f"{r.name}: matched features differ by {r.row_offset:.1f} px in rows; "
                         "the pair does not look rectified (drop --rectified and pass --rig)")


def register(app: typer.Typer) -> None:
    @app.command("disparity")
    @handle_errors
    def disparity(
        pair: list[Path] = typer.Argument(None, help="LEFT RIGHT: one rectified pair (with "
                                          "--rectified), instead of --stereo-dir."),
        rig_path: Path | None = typer.Option(None, "--rig", help="Rig file from frog "
                                             "calibrate: the pairs are rectified with it "
                                             "(and --depth uses its focal length and "
                                             "baseline)."),
        stereo_dir: Path | None = typer.Option(None, "--stereo-dir", help="Folder of stereo "
                                               "pairs."),
        output: Path = typer.Option(..., "-o", "--output", help="Output folder (pairs), or "
                                    "OUT.pfm for a single pair."),
        rectified: bool = typer.Option(False, "--rectified", help="The pairs are already "
                                       "rectified (a warning when their rows do not match)."),
        method: str | None = typer.Option(None, "--method", help=f"One of "
                                          f"{', '.join(METHODS)} (default: frog; frog-fast: half "
                                          "resolution, for real time)."),
        max_disparity: int | None = typer.Option(None, "--max-disparity", help="Disparity "
                                                 "range in px (rounded up to 16; default "
                                                 "128)."),
        depth: bool = typer.Option(False, "--depth", help="Also write metric depth (mm, "
                                   "16-bit PNG) as NAME.depth.png; needs --rig."),
        config_file: Path | None = ConfigOption,
        overrides: list[str] = SetOption,
        force: bool = ForceOption,
        json_out: bool = JsonOption,
        quiet: bool = QuietOption,
    ) -> None:
        """Dense disparity of stereo pairs, rectified first with --rig or given rectified.

        Writes NAME.pfm (px, inf = invalid), NAME.png (colours with a legend) and, with
        --depth, NAME.depth.png (mm).

        Example: frog disparity --rectified left.png right.png -o disp.pfm --json
        """
        console.set_quiet(quiet or json_out)
        config = load_config(DisparityConfig, "disparity", config_file, overrides)
        config = with_method(config, method, max_disparity)
        if config.method not in METHODS:
            raise ConfigError(f"--method {config.method!r} is unknown: use one of "
                              f"{', '.join(METHODS)}")
        rig = read_rig(rig_path) if rig_path is not None else None
        pair = pair or []
        if pair and stereo_dir is not None:
            raise ConfigError("give either LEFT RIGHT or --stereo-dir, not both")
        if pair:
            if len(pair) != 2:
                raise ConfigError(f"expected two images LEFT RIGHT, got {len(pair)}")
            if not rectified and rig is None:
                raise ConfigError("a single pair needs --rectified (or --rig to rectify it)")
            result = disparity_pair(pair[0], pair[1], output, config, rig, rectified, depth,
                                    force)
            _warn_rows([result])
            if json_out:
                console.print_json({"seconds": result.seconds, "method": result.method,
                                    "shape": list(result.shape), "output": str(result.pfm)})
                return
            console.info(f"{result.name}: {result.seconds:.3f} s ({result.method}); wrote "
                         f"{result.pfm}, {result.png}"
                         + (f", {result.depth}" if result.depth else ""))
            return
        if stereo_dir is None:
            raise ConfigError("frog disparity needs --stereo-dir DIR or two images LEFT RIGHT "
                              "(see frog disparity --help)")
        with console.progress("disparity") as bar:
            results = disparity_folder(stereo_dir, output, config, rig, rectified, depth,
                                       force, bar)
        _warn_rows(results)
        if json_out:
            console.print_json({"output": str(output), "method": config.method, "pairs": [
                {"name": r.name, "seconds": r.seconds, "method": r.method,
                 "shape": list(r.shape), "pfm": str(r.pfm), "png": str(r.png),
                 "depth": None if r.depth is None else str(r.depth)} for r in results]})
            return
        mean = sum(r.seconds for r in results) / len(results)
        console.info(f"wrote {len(results)} disparity maps to {output} ({config.method}, "
                     f"{mean:.3f} s per pair)")

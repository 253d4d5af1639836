"""``frog info``: what an artefact or rig file is."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from frogcli import console
from frogcli.commands.common import JsonOption, handle_errors
from frogcli.errors import DataError
from frogcli.io.artefacts import is_hdf5, read_artefact
from frogcli.io.rig import RIG_FORMAT, read_rig


def describe(path: Path) -> dict:
    """Metadata of an HDF5 artefact or a FileStorage rig, as a JSON-ready dict."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path} does not exist: check the path")
    if is_hdf5(path):
        art = read_artefact(path)
        meta = {"file": str(path), "frog_format": art.format,
                "frog_format_version": art.format_version, "frog_version": art.frog_version,
                "created": art.created, "attrs": art.attrs, "config": art.config,
                "provenance": art.provenance, "metrics": art.metrics,
                "datasets": {name: {"shape": list(a.shape), "dtype": str(a.dtype),
                                    **({"units": art.units[name]} if name in art.units else {})}
                             for name, a in art.arrays.items()}}
        if art.format == RIG_FORMAT:
            meta["rig"] = rig_summary(path)
        return meta
    return {"file": str(path), "frog_format": RIG_FORMAT, "rig": rig_summary(path)}


def rig_summary(path: Path) -> dict:
    rig = read_rig(path)
    return {"model": rig.model, "distortion": rig.distortion, "image_size": list(rig.image_size),
            "baseline": rig.baseline, "rms_stereo": rig.rms_stereo,
            "rectified_dy_rms": rig.rectified_dy_rms, "views_used": len(rig.views_used),
            "views_rejected": list(rig.views_rejected),
            "board": f"{rig.board[0]}x{rig.board[1]}", "square_size": rig.square_size,
            "fx_fy_cx_cy_left": [rig.K1[0, 0], rig.K1[1, 1], rig.K1[0, 2], rig.K1[1, 2]],
            "fx_fy_cx_cy_right": [rig.K2[0, 0], rig.K2[1, 1], rig.K2[0, 2], rig.K2[1, 2]],
            "rectified_focal": float(rig.P1[0, 0]), "alpha": rig.alpha}


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list) and value and all(isinstance(v, float) for v in value):
        return "[" + ", ".join(f"{v:.6g}" for v in value) + "]"
    if isinstance(value, dict | list):
        return json.dumps(value, default=str)
    return str(value)


def register(app: typer.Typer) -> None:
    @app.command("info")
    @handle_errors
    def info(
        file: Path = typer.Argument(..., help="An artefact (.h5) or a rig file (.yaml)."),
        json_out: bool = JsonOption,
    ) -> None:
        """Print what an artefact or rig file is: format, version, provenance, metrics, arrays.

        Example: frog info rig.yaml
        """
        meta = describe(file)
        if json_out:
            console.print_json(meta)
            return
        rows = [(k, _fmt(v)) for k, v in meta.items()
                if k not in ("rig", "datasets", "config", "attrs")]
        for section in ("rig", "attrs"):
            rows += [(f"{section}.{k}" if section == "attrs" else k, _fmt(v))
                     for k, v in meta.get(section, {}).items()]
        if meta.get("config"):
            rows.append(("config", _fmt(meta["config"])))
        console.out.print(console.key_value_table(str(file), rows))
        if meta.get("datasets"):
            table = Table(title="datasets", title_justify="left")
            for column in ("name", "shape", "dtype", "units"):
                table.add_column(column)
            for name, d in meta["datasets"].items():
                table.add_row(name, "x".join(map(str, d["shape"])) or "scalar", d["dtype"],
                              d.get("units", ""))
            console.out.print(table)


__all__ = ["describe", "register"]

"""Options shared by several commands."""

from __future__ import annotations

import re

import typer

from frogcli.errors import ConfigError

ConfigOption = typer.Option(None, "--config", help="YAML file overriding the defaults in "
                            "configs/.", dir_okay=False)
SetOption = typer.Option([], "--set", help="Override one config key, e.g. --set "
                         "rectify.alpha=0.5 (repeatable).", metavar="KEY=VALUE")
ForceOption = typer.Option(False, "--force", "-f", help="Overwrite existing outputs.")
QuietOption = typer.Option(False, "--quiet", "-q", help="No progress bars or messages.")
JsonOption = typer.Option(False, "--json", help="Print one JSON object on stdout.")


def parse_board(text: str) -> tuple[int, int]:
    """``"9x6"`` -> ``(9, 6)``: inner corners per row and per column."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×,]\s*(\d+)\s*", text)
    if not match:
        raise ConfigError(f"--board {text!r}: expected COLSxROWS of inner corners, e.g. 9x6")
    cols, rows = int(match.group(1)), int(match.group(2))
    if cols < 2 or rows < 2 or cols == rows:
        why = "a square board is ambiguous" if cols == rows else "at least 2x2 inner corners"
        raise ConfigError(f"--board {text!r}: {why}; give the inner corners, e.g. 9x6")
    return cols, rows

"""What several commands share: their common options and the error handling they wrap in.

It sits below ``frogcli.cli`` (which mounts the commands) so that the commands never import
the module that imports them: ``--debug`` is recorded here by the CLI callback and read by
:func:`handle_errors`.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from frogcli import console
from frogcli.errors import ConfigError, FrogError

F = TypeVar("F", bound=Callable[..., Any])

ConfigOption = typer.Option(None, "--config", help="YAML file overriding the defaults in "
                            "configs/.", dir_okay=False)
SetOption = typer.Option([], "--set", help="Override one config key as SECTION.KEY=VALUE "
                         "(the keys are those of --config's YAML; repeatable).",
                         metavar="KEY=VALUE")
ForceOption = typer.Option(False, "--force", "-f", help="Overwrite existing outputs.")
QuietOption = typer.Option(False, "--quiet", "-q", help="No progress bars or messages.")
JsonOption = typer.Option(False, "--json", help="Print one JSON object on stdout.")


class _Debug:
    enabled = False


def set_debug(enabled: bool) -> None:
    """Let library errors through as tracebacks (``frog --debug``) instead of one line."""
    _Debug.enabled = enabled


def handle_errors(func: F) -> F:
    """Turn library errors into one line and exit code 2 (keep the traceback with --debug)."""
    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except FrogError as exc:
            if _Debug.enabled:
                raise
            console.error(str(exc))
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            console.error("interrupted: partial outputs were removed")
            raise typer.Exit(130) from None
    return wrapper  # type: ignore[return-value]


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

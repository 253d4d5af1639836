"""Terminal output: one rich console for humans (stderr) and plain stdout for data.

Tables and JSON go to stdout so they can be piped; progress bars and messages go to stderr.
Only the CLI layer uses this module.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

err = Console(stderr=True, highlight=False)
out = Console(highlight=False, soft_wrap=True)

ProgressCallback = Callable[[int, int], None]


class _State:
    quiet = False


def set_quiet(quiet: bool) -> None:
    """Silence progress bars and informational messages (errors are still printed)."""
    _State.quiet = quiet


def info(message: str) -> None:
    """Print an informational line on stderr unless quiet."""
    if not _State.quiet:
        err.print(message)


def warn(message: str) -> None:
    """Print a warning line on stderr (shown even when quiet)."""
    err.print(f"[yellow]warning:[/yellow] {message}", markup=True)


def error(message: str) -> None:
    """Print one red error line on stderr."""
    err.print(f"[bold red]error:[/bold red] {message}", markup=True, soft_wrap=True)


def print_json(obj: Any) -> None:
    """Print ``obj`` as one JSON document on stdout (no colour, no wrapping)."""
    sys.stdout.write(json.dumps(obj, indent=2, default=_json_default) + "\n")
    sys.stdout.flush()


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def key_value_table(title: str, rows: list[tuple[str, Any]]) -> Table:
    """A two-column table of ``(key, value)`` rows."""
    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column("key", style="bold cyan", no_wrap=True)
    table.add_column("value", overflow="fold")
    for key, value in rows:
        table.add_row(key, str(value))
    return table


@contextmanager
def progress(description: str, total: int | None = None) -> Iterator[ProgressCallback]:
    """A progress bar on stderr; yields ``callback(done, total)`` for library code.

    The bar is hidden when quiet or when stderr is not a terminal (logs stay clean).
    """
    if _State.quiet or not err.is_terminal:
        yield lambda done, total: None
        return
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=err, transient=False) as bar:
        task = bar.add_task(description, total=total)

        def update(done: int, total_: int) -> None:
            bar.update(task, completed=done, total=total_)

        yield update


@contextmanager
def stage_progress() -> Iterator[Callable[[str, int, int], None]]:
    """A progress display for multi-stage work; yields ``callback(stage, done, total)``.

    Each new stage gets its own bar, so the user sees which step is running.
    """
    if _State.quiet or not err.is_terminal:
        yield lambda stage, done, total: None
        return
    columns = (
        TextColumn("[bold]{task.description:<24}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=err) as bar:
        tasks: dict[str, int] = {}

        def update(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield update

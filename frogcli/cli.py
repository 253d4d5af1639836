"""The ``frog`` command line: a thin skin over the library.

Each command parses options, calls one library function and prints with rich. A
:class:`~frogcli.errors.FrogError` becomes one red line on stderr and exit code 2 (a
traceback only with ``--debug``); Ctrl-C exits 130 after outputs are cleaned up.
"""

from __future__ import annotations

import sys

import typer

from frogcli import __version__
from frogcli.commands.common import set_debug

app = typer.Typer(
    name="frog",
    help="frog: stereo calibration, ground plane, pedestrians with orientation, face landmarks "
         "and head pose for a guide robot. Run `frog COMMAND --help` for each command.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"frog {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks instead of one-line "
                               "errors."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    set_debug(debug)


def _register() -> None:
    from frogcli.commands import (
        calibrate,
        classify,
        disparity,
        fit,
        ground_plane,
        headpose,
        info,
        rectify,
        run,
        synth,
        train_drmf,
        train_experts,
        train_headpose,
    )
    from frogcli.commands import eval as eval_cmd

    for module in (run, calibrate, rectify, disparity, ground_plane, train_experts, classify,
                   train_drmf, fit, train_headpose, headpose, info, eval_cmd, synth):
        module.register(app)


_register()


def main() -> None:
    """Console-script entry point."""
    sys.exit(app())

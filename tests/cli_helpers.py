"""Helpers the command-line tests share: run ``frog`` in-process, check a one-line error."""

from __future__ import annotations

from typer.testing import CliRunner

from frogcli.cli import app

runner = CliRunner()


def run(*args: object):
    """``frog ARGS...`` in-process; returns click's Result (exit_code, stdout, stderr)."""
    return runner.invoke(app, [str(a) for a in args])


def assert_one_line_error(result, *fragments: str) -> None:
    """Exit code 2, exactly one ``error:`` line on stderr containing every fragment."""
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:")
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]

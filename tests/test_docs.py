"""The docs site builds strictly and agrees with ``--help``.

- The MkDocs site (``mkdocs.yml``, ``docs/``) builds in strict mode, so a broken link or anchor,
  a missing picture or a page left out of the nav fails the suite, as ``make docs`` would.
- Every option of every ``frog`` command (read from the click command objects Typer builds:
  Typer vendors its own click, so they are read by their attributes, not by class) is
  on that command's page, in the section headed with the command's name; every option in an
  options table of a page belongs to one of the page's commands; every command has a page.
- The ``frogcli.…`` names the docs mention import, and the README's relative links exist.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import typer
import typer.main

from frogcli.cli import app

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"

# command path ("" is frog itself) -> its page under docs/
PAGES = {
    "": "index.md",
    "run": "run.md",
    "calibrate": "calibrate.md",
    "rectify": "rectify.md",
    "disparity": "disparity.md",
    "ground-plane": "ground-plane.md",
    "train-experts": "experts.md",
    "classify": "experts.md",
    "train-drmf": "faces.md",
    "fit": "faces.md",
    "train-headpose": "headpose.md",
    "headpose": "headpose.md",
    "info": "info.md",
    "eval": "eval.md",
    "synth": "synth.md",
    "synth stereo-sequence": "synth.md",
    "synth headpose": "synth.md",
}
HELP = {"--help", "-h"}  # every command has it; index.md says so once
_HEADING = re.compile(r"^(#{1,6})\s+(.*)$")
_TABLE_OPTIONS = re.compile(r"(?<![\w-])--?[a-z][\w-]*")


def commands() -> dict[str, Any]:
    """Every command of the ``frog`` app by its path (``"synth headpose"``), ``""`` the root."""
    found: dict[str, Any] = {}

    def walk(command: Any, path: str) -> None:
        found[path] = command
        for name, sub in (getattr(command, "commands", None) or {}).items():
            walk(sub, f"{path} {name}".strip())

    walk(typer.main.get_command(app), "")
    return found


def option_names(command: Any) -> list[str]:
    """The option strings of ``command`` (``--output``, ``-o``, ...), without the help option
    (arguments have no option strings: their names are on the pages as ``LEFT RIGHT``)."""
    names = []
    for param in command.params:
        if param.param_type_name == "option":
            names += [n for n in (*param.opts, *param.secondary_opts) if n not in HELP]
    return names


def section(page: str, path: str) -> str:
    """The part of ``page`` about ``frog PATH``: from the deepest heading that names it in
    backticks to the next heading of the same or a higher level; the whole page if none does
    (or for the root command)."""
    lines = page.splitlines()
    if not path:
        return page
    tag = f"`frog {path}`"
    best = None
    for i, line in enumerate(lines):
        match = _HEADING.match(line)
        if match and tag in match.group(2) and (best is None or len(match.group(1)) > best[1]):
            best = (i, len(match.group(1)))
    if best is None:
        return page
    start, level = best
    end = len(lines)
    for j in range(start + 1, len(lines)):
        match = _HEADING.match(lines[j])
        if match and len(match.group(1)) <= level:
            end = j
            break
    return "\n".join(lines[start:end])


def missing_options(command: Any, text: str) -> list[str]:
    """The options of ``command`` that ``text`` never names (as a whole token)."""
    return [name for name in option_names(command)
            if not re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", text)]


def table_options(page: str) -> set[str]:
    """Options named in the first cell of the page's table rows (its options tables)."""
    found: set[str] = set()
    for line in page.splitlines():
        if line.startswith("| `-"):
            first = line.split("|")[1]
            found.update(_TABLE_OPTIONS.findall(first))
    return found


def unknown_table_options(page: str, page_commands: list[Any]) -> list[str]:
    """Options in the page's options tables that none of its commands has."""
    known = set(HELP)
    for command in page_commands:
        known.update(option_names(command))
    return sorted(table_options(page) - known)


def test_every_command_has_a_page():
    missing = sorted(set(commands()) - set(PAGES))
    assert not missing, f"no docs page for frog {missing}: add one to docs/ and to PAGES"
    stale = sorted(set(PAGES) - set(commands()))
    assert not stale, f"PAGES names commands frog does not have: {stale}"
    for page in set(PAGES.values()):
        assert (DOCS / page).is_file(), page


@pytest.mark.parametrize("path", sorted(PAGES))
def test_help_options_are_on_the_commands_page(path: str):
    command = commands()[path]
    page = (DOCS / PAGES[path]).read_text(encoding="utf-8")
    missing = missing_options(command, section(page, path))
    assert not missing, (f"frog {path} --help has {missing}, which docs/{PAGES[path]} does "
                         f"not mention in its section on `frog {path}`")


@pytest.mark.parametrize("page_name", sorted(set(PAGES.values())))
def test_options_tables_name_only_real_options(page_name: str):
    page = (DOCS / page_name).read_text(encoding="utf-8")
    page_commands = [commands()[p] for p, name in PAGES.items() if name == page_name]
    unknown = unknown_table_options(page, page_commands)
    assert not unknown, f"docs/{page_name} lists options no command of it has: {unknown}"


def test_the_check_fails_on_a_page_missing_an_option():
    fake_app = typer.Typer(add_completion=False)

    @fake_app.command()
    def fake_command(alpha: str = typer.Option("", "--alpha", "-a"), beta: str = typer.Option(""),
             beta_max: str = typer.Option("")) -> None:
        """A stand-in command."""

    fake = typer.main.get_command(fake_app)  # a single command: the command itself
    assert option_names(fake) == ["--alpha", "-a", "--beta", "--beta-max"]

    page = ("# Tools\n\n## `frog fake` — a fake\n\n| option | meaning |\n|---|---|\n"
            "| `--alpha`, `-a` | a |\n| `--beta-max` | only the longer name |\n\n"
            "## `frog other`\n\n`--beta` is another command's.\n")
    # --beta appears only as part of --beta-max and outside frog fake's section
    assert missing_options(fake, section(page, "fake")) == ["--beta"]
    assert missing_options(fake, page) == []
    assert unknown_table_options(page + "| `--gamma` | gone |\n", [fake]) == ["--gamma"]


def test_section_is_the_deepest_heading_naming_the_command():
    page = ("# `frog a`, `frog b`\n\nintro --x\n\n## `frog a`\n\n--y\n\n### detail\n\n--z\n\n"
            "## `frog b`\n\n--w\n")
    assert "--z" in section(page, "a") and "--w" not in section(page, "a")
    assert section(page, "b").strip() == "## `frog b`\n\n--w"
    assert section(page, "c") == page


def test_docs_site_builds_strictly(tmp_path: Path):
    try:
        import material  # noqa: F401
        import mkdocs  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"mkdocs / mkdocs-material not installed ({exc}): pip install -e '.[test]'")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(REPO / "mkdocs.yml"),
         "-d", str(site)], capture_output=True, text=True, env=env, timeout=300, check=False)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log
    assert "WARNING" not in log, log
    for page in set(PAGES.values()):
        assert (site / page.replace(".md", ".html")).is_file(), page
    assert (site / "img" / "run.png").is_file()


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


def test_module_names_in_the_docs_import():
    names = set()
    for path in [*DOCS.glob("*.md"), REPO / "README.md"]:
        names.update(re.findall(r"\bfrogcli(?:\.[A-Za-z_]\w*)+", path.read_text("utf-8")))
    broken = sorted(n for n in names if not _resolves(n))
    assert not broken, f"the docs name frogcli paths that do not import: {broken}"


def test_readme_links_exist():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
    local = [t for t in targets if "://" not in t and not t.startswith("mailto:")]
    assert local, "the README links no docs page"
    missing = [t for t in local if not (REPO / t).exists()]
    assert not missing, f"README.md links files that do not exist: {missing}"
    for picture in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", readme):
        assert (REPO / picture).stat().st_size < 300_000, picture

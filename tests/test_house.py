"""The house rules of frogcli/, checked on its source: no import cycle, the layers import only
downwards, no file of code over 800 lines.

The imports are read with :mod:`ast`, never executed: absolute ``frogcli.`` and relative
imports, at the top of a module and inside functions alike. ``from frogcli.x import y`` is an
edge to the module ``frogcli.x.y`` when there is one, else to ``frogcli.x``; a package's
``__init__.py`` is the package. Imports under ``if TYPE_CHECKING:`` never run, so they make no
import cycle, but they still count for the layers (a model naming a pipeline's type knows the
pipeline). Each checker is also run on tiny made-up trees, so that a check that silently found
nothing would fail there.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "frogcli"
MAX_LINES = 800
CODE_SUFFIXES = (".py", ".html", ".css", ".js")

# Floor of each top-level part of the package: a module may import its own floor and the
# ones below it, never one above (models never know the pipelines that use them, pipelines
# never the commands). io, geometry and features share the ground floor: the file readers
# build geometry's types (io.rig -> geometry.rig) and corner finding reads images
# (geometry.corners -> io.images), with no cycle between modules. Parts not listed (config,
# console, errors, evaluation, synth, resources) stand outside this order.
LAYERS = {"io": 0, "geometry": 0, "features": 0, "models": 1, "pipelines": 2, "commands": 3,
          "cli": 4}


def module_files(root: Path, package: str = PACKAGE) -> dict[str, Path]:
    """The modules of ``root / package``, by dotted name (a package's ``__init__.py`` is the
    package)."""
    modules = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST, typing: bool) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement of ``tree`` at any depth (those under ``if TYPE_CHECKING:``
    only with ``typing``)."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        if isinstance(node, ast.If) and _is_type_checking(node.test) and not typing:
            for child in node.orelse:
                visit(child)
            return
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """``name`` if it is a module, else its longest prefix that is one."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph(root: Path, package: str = PACKAGE,
                 typing: bool = False) -> dict[str, set[str]]:
    """Which modules of ``package`` each of its modules imports.

    Parameters
    ----------
    root : Path
        Folder holding the package folder.
    typing : bool
        Also count imports under ``if TYPE_CHECKING:``.

    Returns
    -------
    dict of str to set of str
        Module -> the package's modules it imports (itself excluded).
    """
    modules = module_files(root, package)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        targets: set[str] = set()
        for node in _imports(ast.parse(path.read_text(), str(path)), typing):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:
                if node.level:
                    base = name.split(".")
                    base = base[:len(base) - node.level + (1 if is_package else 0)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                names = [f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules
                         else source for alias in node.names]
            for target in names:
                if target == package or target.startswith(package + "."):
                    known = _known(target, modules)
                    if known is not None and known != name:
                        targets.add(known)
        graph[name] = targets
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle ``[a, b, ..., a]`` through each strongly connected group of modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def connect(node: str) -> None:  # Tarjan; the package is small enough to recurse
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.add(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(group)

    for node in sorted(graph):
        if node not in index:
            connect(node)
    cycles = []
    for group in groups:
        start = min(group)
        paths = {start: [start]}
        frontier = [start]
        cycle = None
        while frontier and cycle is None:  # shortest way from start back to start
            nxt_frontier = []
            for node in frontier:
                for nxt in sorted(graph[node] & group):
                    if nxt == start:
                        cycle = [*paths[node], start]
                        break
                    if nxt not in paths:
                        paths[nxt] = [*paths[node], nxt]
                        nxt_frontier.append(nxt)
                if cycle:
                    break
            frontier = nxt_frontier
        cycles.append(cycle)
    return sorted(cycles)


def layer_of(module: str, package: str = PACKAGE) -> int | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 and parts[0] == package else None


def layer_violations(graph: dict[str, set[str]], package: str = PACKAGE) -> list[str]:
    """``"a -> b"`` for every import of a module from a layer above its own."""
    found = []
    for module, targets in sorted(graph.items()):
        own = layer_of(module, package)
        for target in sorted(targets):
            other = layer_of(target, package)
            if own is not None and other is not None and other > own:
                found.append(f"{module} -> {target}")
    return found


def long_files(root: Path, package: str = PACKAGE, limit: int = MAX_LINES) -> list[str]:
    """``"path: N lines"`` for every file of code in the package (Python, and the live page's
    HTML, CSS and JavaScript; not data such as models or label tables) over ``limit`` lines,
    as ``wc -l`` counts them."""
    found = []
    for path in sorted((root / package).rglob("*")):
        if path.is_file() and path.suffix in CODE_SUFFIXES:
            lines = path.read_bytes().count(b"\n")
            if lines > limit:
                found.append(f"{path.relative_to(root)}: {lines} lines")
    return found


def check_no_cycle(root: Path) -> None:
    """Fail, printing each cycle, when modules of the package under ``root`` import in a loop."""
    cycles = find_cycles(import_graph(root))
    assert not cycles, f"import cycles among {PACKAGE} modules:\n" + "\n".join(
        " -> ".join(cycle) for cycle in cycles)


def check_layers(root: Path) -> None:
    """Fail, listing them, on imports from a layer into one above it."""
    violations = layer_violations(import_graph(root, typing=True))
    assert not violations, ("imports from a layer into one above it (io, geometry, features "
                            "-> models -> pipelines -> commands -> cli):\n"
                            + "\n".join(violations))


def check_line_counts(root: Path) -> None:
    """Fail, listing them, on files of the package over the line limit."""
    found = long_files(root)
    assert not found, f"files in {PACKAGE}/ over {MAX_LINES} lines:\n" + "\n".join(found)


# --- the house itself ------------------------------------------------------------------------

def test_no_import_cycle() -> None:
    check_no_cycle(REPO)


def test_layers_import_downwards() -> None:
    check_layers(REPO)


def test_no_long_file() -> None:
    check_line_counts(REPO)


def test_graph_sees_the_package() -> None:
    """The walk found the real modules and their imports (a broken walk would pass the rest)."""
    graph = import_graph(REPO)
    assert len(graph) > 50
    assert "frogcli.commands.common" in graph["frogcli.commands.eval"]
    assert "frogcli.commands.eval" in graph["frogcli.cli"]  # a function-local import


def test_dataset_registry_knows_no_kind() -> None:
    """The registry imports none of its kinds; frogcli.evaluation.kinds registers them in the
    recognition order ``frog eval`` has always used."""
    graph = import_graph(REPO, typing=True)
    assert not {m for m in graph["frogcli.evaluation.datasets"]
                if m.startswith("frogcli.evaluation.")}
    from frogcli.evaluation.datasets import kinds
    from frogcli.evaluation.kinds import BUILTIN_KINDS

    assert [k.name for k in kinds()][:len(BUILTIN_KINDS)] == [
        "head-pose-depth", "tracking", "stereo-chessboard", "face-landmarks",
        "stereo-disparity", "orientation-labels", "person-windows"]


# --- the checkers on made-up trees -----------------------------------------------------------

def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_graph_resolves_every_import_form(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "frogcli/__init__.py": "",
        "frogcli/io/__init__.py": "from frogcli.io import images\n",
        "frogcli/io/images.py": "import numpy\nimport frogcli.errors\n",
        "frogcli/errors.py": "",
        "frogcli/models/__init__.py": "from . import pdm\n",
        "frogcli/models/pdm.py": "from ..io.images import read\nfrom .. import errors\n",
        "frogcli/models/tree.py": (
            "from frogcli.io import images, read_image\n"
            "def f():\n    from frogcli.models.pdm import PDM\n"
            "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from frogcli.geometry.camera import Camera\n"
            "else:\n    from frogcli.config import load\n"),
        "frogcli/geometry/__init__.py": "",
        "frogcli/geometry/camera.py": "",
        "frogcli/config.py": "",
    })
    graph = import_graph(root)
    assert graph["frogcli.io"] == {"frogcli.io.images"}
    assert graph["frogcli.io.images"] == {"frogcli.errors"}
    assert graph["frogcli.models"] == {"frogcli.models.pdm"}
    assert graph["frogcli.models.pdm"] == {"frogcli.io.images", "frogcli.errors"}
    assert graph["frogcli.models.tree"] == {"frogcli.io.images", "frogcli.io",
                                            "frogcli.models.pdm", "frogcli.config"}
    assert "frogcli.geometry.camera" in import_graph(root, typing=True)["frogcli.models.tree"]


def test_cycle_check_fails_on_a_cycle(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "frogcli/__init__.py": "",
        "frogcli/cli.py": "from frogcli.commands import fit\n",
        "frogcli/commands/__init__.py": "",
        "frogcli/commands/fit.py": "def register():\n    from frogcli.cli import handle_errors\n",
        "frogcli/evaluation/__init__.py": "",
        "frogcli/evaluation/datasets.py": "from . import faces\n",
        "frogcli/evaluation/faces.py": "from frogcli.evaluation.plots import fig\n",
        "frogcli/evaluation/plots.py": "from frogcli.evaluation.datasets import Kind\n",
        "frogcli/geometry/__init__.py": "",
        "frogcli/geometry/ground.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                       "    from frogcli.geometry.camera import Camera\n"),
        "frogcli/geometry/camera.py": "from frogcli.geometry.ground import GroundCamera\n",
    })
    assert find_cycles(import_graph(root)) == [
        ["frogcli.cli", "frogcli.commands.fit", "frogcli.cli"],
        ["frogcli.evaluation.datasets", "frogcli.evaluation.faces", "frogcli.evaluation.plots",
         "frogcli.evaluation.datasets"],
    ]
    with pytest.raises(AssertionError, match=re.escape(
            "frogcli.cli -> frogcli.commands.fit -> frogcli.cli")):
        check_no_cycle(root)
    (root / "frogcli/commands/fit.py").write_text("from frogcli.common import handle_errors\n")
    (root / "frogcli/evaluation/datasets.py").write_text("")
    check_no_cycle(root)


def test_layer_check_fails_on_an_upward_import(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "frogcli/__init__.py": "",
        "frogcli/cli.py": "from frogcli.commands import fit\n",
        "frogcli/commands/__init__.py": "",
        "frogcli/commands/fit.py": "from frogcli.pipelines.faces import fit_images\n",
        "frogcli/pipelines/__init__.py": "",
        "frogcli/pipelines/faces.py": ("from frogcli.models.drmf import DRMF\n"
                                       "def f():\n    from frogcli.commands.fit import opt\n"),
        "frogcli/models/__init__.py": "",
        "frogcli/models/drmf.py": ("from frogcli.io import images\n"
                                   "from frogcli.pipelines.faces import detect\n"),
        "frogcli/io/__init__.py": "",
        "frogcli/io/images.py": ("from frogcli.errors import DataError\n"
                                 "from frogcli.geometry.rig import StereoRig\n"
                                 "def f():\n    from frogcli.commands import fit\n"),
        "frogcli/geometry/__init__.py": "",
        "frogcli/geometry/rig.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                    "    from frogcli.models.drmf import DRMF\n"),
        "frogcli/errors.py": "from frogcli.cli import app\n",
    })
    assert layer_violations(import_graph(root, typing=True)) == [
        "frogcli.geometry.rig -> frogcli.models.drmf",
        "frogcli.io.images -> frogcli.commands.fit",
        "frogcli.models.drmf -> frogcli.pipelines.faces",
        "frogcli.pipelines.faces -> frogcli.commands.fit",
    ]
    with pytest.raises(AssertionError, match=re.escape(
            "frogcli.models.drmf -> frogcli.pipelines.faces")):
        check_layers(root)
    for name in ("geometry/rig.py", "models/drmf.py", "pipelines/faces.py", "io/images.py"):
        (root / "frogcli" / name).write_text("from frogcli.io import images\n")
    check_layers(root)


def test_length_check_fails_on_a_long_file(tmp_path: Path) -> None:
    root = _tree(tmp_path, {
        "frogcli/__init__.py": "",
        "frogcli/short.py": "x = 1\n" * MAX_LINES,
        "frogcli/models/long.py": "x = 1\n" * (MAX_LINES + 1),
        "frogcli/resources/web/app.js": "x;\n" * (MAX_LINES + 2),
        "frogcli/resources/labels/orientation.csv": "x\n" * (MAX_LINES + 5),
        "frogcli/resources/models/model.h5": "x\n" * (MAX_LINES + 5),
    })
    assert long_files(root) == [f"frogcli/models/long.py: {MAX_LINES + 1} lines",
                                f"frogcli/resources/web/app.js: {MAX_LINES + 2} lines"]
    with pytest.raises(AssertionError, match=re.escape(
            f"frogcli/models/long.py: {MAX_LINES + 1} lines")):
        check_line_counts(root)
    (root / "frogcli/models/long.py").write_text("x = 1\n" * MAX_LINES)
    (root / "frogcli/resources/web/app.js").unlink()
    check_line_counts(root)

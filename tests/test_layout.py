"""The code's layout: no import circle anywhere in the tree, the application's wings import only wings
below them, the library imports no application, and the README shows the wings as the code has them.

Every import counts: at module level, inside functions, and under `if TYPE_CHECKING:` (a circle that
only the type checker sees is still two modules that cannot be understood one without the other). The
checks are functions of a folder, so the tests below also run them on small planted trees: a checker
that stopped seeing circles would fail there.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("tracker", "grasp_viewer", "tests", "benchmarks")
APPLICATION = "grasp_viewer"
WINGS = ("support", "recording", "run", "triage", "viewer", "report", "studies", "flags", "commands")
"""The application's wings, lowest first: each imports only the wings before it (and the library)."""
MAX_MODULE_LINES = 600
"""A module longer than this holds more than one idea (issue 21's bound)."""


def module_files(root: Path, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of the packages under root."""
    return {
        ".".join(path.relative_to(root).with_suffix("").parts).removesuffix(".__init__"): path
        for package in packages
        for path in sorted((root / package).rglob("*.py"))
    }


def imported_modules(path: Path, known: Iterable[str]) -> set[str]:
    """The modules of `known` that the file imports anywhere: `from a.b import c` names a.b.c when that
    is a module, else a.b."""
    known = set(known)
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                found.add(full if full in known else node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return found & known


def import_graph(root: Path, packages: Iterable[str] = PACKAGES) -> dict[str, set[str]]:
    files = module_files(root, packages)
    return {name: imported_modules(path, files) - {name} for name, path in files.items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every circle of imports, as the path that closes it (depth-first, in name order)."""
    state: dict[str, str] = {}
    cycles: list[list[str]] = []

    def visit(name: str, path: list[str]) -> None:
        state[name] = "open"
        for other in sorted(graph[name]):
            if state.get(other) == "open":
                cycles.append([*path[path.index(other) :], name, other] if other in path else [name, other])
            elif other not in state:
                visit(other, [*path, name])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [])
    return cycles


def wing_of(module: str) -> str | None:
    """The wing of an application module (None for cli.py, __main__.py and the package itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 and parts[0] == APPLICATION else None


def layering_errors(graph: dict[str, set[str]]) -> list[str]:
    """Imports that run the wrong way: a wing importing a higher wing, a command importing another
    command, the library or a wing importing the entry points, the library importing the application."""
    errors = []
    for module, targets in sorted(graph.items()):
        wing = wing_of(module)
        for target in sorted(targets):
            target_wing = wing_of(target)
            if module.startswith("tracker") and target.startswith(APPLICATION):
                errors.append(f"{module} (the library) imports {target}")
            elif target_wing is None or not module.startswith(APPLICATION):
                if target in (f"{APPLICATION}.cli", f"{APPLICATION}.__main__") and wing is not None:
                    errors.append(f"{module} ({wing}) imports the entry point {target}")
            elif wing is not None and WINGS.index(target_wing) > WINGS.index(wing):
                errors.append(f"{module} ({wing}) imports {target} ({target_wing}), a higher wing")
            elif wing == target_wing == "commands":
                errors.append(f"{module} imports another command, {target}")
    return errors


def test_no_import_circle_anywhere_in_the_tree() -> None:
    graph = import_graph(REPO)
    assert len(graph) > 150  # the walk saw the tree
    assert import_cycles(graph) == []


def test_each_wing_imports_only_wings_below_it() -> None:
    graph = import_graph(REPO)
    assert layering_errors(graph) == []


def test_the_library_tests_import_no_application() -> None:
    """tests/tracker/ mirrors the library: its tests run (`pytest tests/tracker`) without the application."""
    graph = import_graph(REPO)
    reaching = {
        f"{module} imports {target}"
        for module, targets in graph.items()
        if module.startswith("tests.tracker.")
        for target in targets
        if target.startswith(APPLICATION)
    }
    assert reaching == set()


def test_no_module_is_longer_than_600_lines() -> None:
    long = {
        name: length
        for name, path in module_files(REPO, ["tracker", APPLICATION]).items()
        if (length := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert long == {}


def test_every_application_module_lives_in_a_wing() -> None:
    """Only the entry points sit at the top of grasp_viewer/; every other module is in a wing."""
    top = {p.name for p in (REPO / APPLICATION).glob("*.py")}
    assert top == {"__init__.py", "__main__.py", "cli.py"}
    folders = {p.name for p in (REPO / APPLICATION).iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(WINGS)
    for wing in WINGS:
        init = REPO / APPLICATION / wing / "__init__.py"
        assert ast.get_docstring(ast.parse(init.read_text())), f"{wing}/__init__.py says nothing of the wing"


def test_the_readme_shows_the_wings_from_the_command_line_down() -> None:
    """One line each, from commands/ down to support/: the reverse of the order they may import in."""
    readme = (REPO / "README.md").read_text()
    layout = readme[readme.index("Layout: `tracker/`") :].split("\n\n")[1]
    listed = re.findall(r"^    ([a-z_]+)/", layout, flags=re.MULTILINE)
    assert listed == list(reversed(WINGS))


@pytest.mark.parametrize("guarded", [False, True], ids=["runtime", "type-checking"])
def test_a_planted_circle_is_found(tmp_path: Path, guarded: bool) -> None:
    """Two library modules importing each other, at run time or only for the type checker."""
    package = tmp_path / "tracker"
    package.mkdir()
    (package / "__init__.py").write_text("")
    lazy = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from tracker.b import B\n"
    (package / "a.py").write_text(lazy if guarded else "from tracker.b import B\n")
    (package / "b.py").write_text("class B: ...\ndef f():\n    from tracker import a\n")
    assert import_cycles(import_graph(tmp_path, ["tracker"])) == [["tracker.a", "tracker.b", "tracker.a"]]


def test_an_import_up_the_wings_is_found(tmp_path: Path) -> None:
    app = tmp_path / APPLICATION
    for wing in ("run", "report", "commands"):
        (app / wing).mkdir(parents=True)
        (app / wing / "__init__.py").write_text("")
    (app / "run" / "service.py").write_text("from grasp_viewer.report.console import print_diff\n")
    (app / "report" / "console.py").write_text("def print_diff(): ...\n")
    (app / "commands" / "a.py").write_text("from grasp_viewer.commands import b\n")
    (app / "commands" / "b.py").write_text("")
    (tmp_path / "tracker").mkdir()
    (tmp_path / "tracker" / "x.py").write_text("import grasp_viewer.run.service\n")
    graph = import_graph(tmp_path, ["tracker", APPLICATION])
    assert layering_errors(graph) == [
        "grasp_viewer.commands.a imports another command, grasp_viewer.commands.b",
        "grasp_viewer.run.service (run) imports grasp_viewer.report.console (report), a higher wing",
        "tracker.x (the library) imports grasp_viewer.run.service",
    ]

"""The application's layout: who may import whom, and the README's module list against the tree."""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
APP = REPO / "grasp_viewer"


def imported_modules(path: Path, runtime_only: bool = False) -> set[str]:
    """Modules imported anywhere in the file (inside functions too); with runtime_only, not those under
    `if TYPE_CHECKING:`."""
    tree = ast.parse(path.read_text())
    typing_only = {
        id(inner)
        for node in ast.walk(tree)
        if runtime_only
        and isinstance(node, ast.If)
        and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
        for inner in ast.walk(node)
    }
    modules = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module:
            modules.add(node.module)
            modules.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
    return modules


def test_commands_import_no_command_and_nothing_below_imports_commands() -> None:
    """cli.py loads the commands by name; any other import of a command module is a layering error."""
    for path in sorted(APP.rglob("*.py")):
        for module in imported_modules(path):
            assert not module.startswith("grasp_viewer.commands."), (
                f"{path.relative_to(REPO)} imports {module}"
            )


def test_the_readme_lists_every_application_module() -> None:
    readme = (REPO / "README.md").read_text()
    layout = readme[readme.index("Layout: `tracker/`") :].split("\n\n")[1]
    listed = {name.removesuffix(".py") for name in re.findall(r"\b([a-z_]+\.py|commands/)", layout)}
    present = {p.stem for p in APP.glob("*.py") if p.stem != "__init__"} | {"commands/"}
    assert listed == present


def test_the_tracker_library_has_no_import_cycle() -> None:
    library = REPO / "tracker"
    names = {
        ".".join(p.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__"): p
        for p in library.rglob("*.py")
    }
    graph = {
        name: sorted(m for m in imported_modules(path, runtime_only=True) if m in names and m != name)
        for name, path in names.items()
    }
    state: dict[str, str] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = "open"
        for other in graph[name]:
            assert state.get(other) != "open", f"import cycle: {' -> '.join([*path, name, other])}"
            if other not in state:
                visit(other, [*path, name])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [])
    assert len(graph) > 40  # the walk saw the library

"""The application's layout: who may import whom, and the README's module list against the tree."""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
APP = REPO / "grasp_viewer"


def imported_modules(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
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

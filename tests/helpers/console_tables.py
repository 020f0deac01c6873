"""Rich tables read back from a command's stdout."""

from __future__ import annotations


def table_lines(out: str, title: str) -> list[str]:
    """The body lines of the rich table printed under `title`, a wrapped row's lines included."""
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith(title))
    body = []
    for line in lines[start + 4 :]:
        if not line.startswith("│"):
            break
        body.append(line)
    return body


def table_rows(out: str, title: str) -> list[list[str]]:
    """The body rows of the rich table printed under `title` (cells stripped; rows not wrapped)."""
    return [[cell.strip() for cell in line.strip().strip("│").split("│")] for line in table_lines(out, title)]


def cell_text(out: str, title: str, column: int) -> str:
    """A column of the table under `title`, its cells' lines joined with spaces: a cell wrapped over
    several lines reads as its whole text."""
    return " ".join(line.split("│")[column + 1].strip() for line in table_lines(out, title))

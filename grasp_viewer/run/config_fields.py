"""TrackerConfig's fields as the command line writes them, read off the class and its source: each field's
type, choices, docstring and section, a value parsed from text (`parse_value`, the one parser of a
field's value: the tracker flags, `--set FIELD=VALUE`, tune's `--param`), and a value written back
(`short`, as flags and run names write it). Plain data: no Typer, so sweep workers import none.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import re
import types
import typing
from dataclasses import dataclass
from typing import Any, Literal

from tracker.config import TrackerConfig
from tracker.errors import InputError

_TRUE, _FALSE = ("true", "on", "1"), ("false", "off", "0")


@dataclass(frozen=True)
class ConfigField:
    """One TrackerConfig field, as the command line sees it."""

    name: str
    kind: type
    """bool, int, float or str (a Literal's values are str)."""
    choices: tuple[str, ...]
    """A Literal's values, () for any other type."""
    optional: bool
    """The field may be None (written `none`)."""
    doc: str
    """Its attribute docstring, on one line."""
    section: str
    """The `# --- ... ---` comment above it in config.py ("" for none)."""

    @property
    def has_flag(self) -> bool:
        """Whether the command line can write its values (a number, a switch, a word)."""
        return self.kind in (bool, int, float, str)

    @property
    def flag(self) -> str:
        """--name, or --name/--no-name for a switch."""
        if self.kind is bool:
            name = self.name.removeprefix("use_").replace("_", "-")
            return f"--{name}/--no-{name}"
        return "--" + self.name.replace("_", "-")


@functools.cache
def config_fields() -> tuple[ConfigField, ...]:
    """Every TrackerConfig field in definition order, read off the class and its source."""
    hints = typing.get_type_hints(TrackerConfig)
    docs, sections = _source_notes(TrackerConfig)
    out = []
    for field in dataclasses.fields(TrackerConfig):
        hint = hints[field.name]
        optional = _is_optional(hint)
        if optional:
            (hint,) = (a for a in typing.get_args(hint) if a is not type(None))
        choices = tuple(typing.get_args(hint)) if typing.get_origin(hint) is Literal else ()
        kind = str if choices else hint
        out.append(
            ConfigField(field.name, kind, choices, optional, docs.get(field.name, ""), sections[field.name])
        )
    return tuple(out)


def _is_optional(hint: Any) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in typing.get_args(hint)


def _source_notes(cls: type) -> tuple[dict[str, str], dict[str, str]]:
    """Each field's attribute docstring (the string right after it) and section comment."""
    lines, _ = inspect.getsourcelines(cls)
    body = ast.parse("".join(lines).lstrip()).body[0]
    assert isinstance(body, ast.ClassDef)
    docs: dict[str, str] = {}
    placed: list[tuple[int, str]] = []
    for statement, following in zip(body.body, [*body.body[1:], None], strict=True):
        if not (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)):
            continue
        name = statement.target.id
        placed.append((statement.lineno, name))
        if isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant):
            docs[name] = " ".join(str(following.value.value).split())
    headings = [
        (number, match.group(1).strip())
        for number, line in enumerate(lines, start=1)
        if (match := re.match(r"\s*# -+ (.+?) -*$", line))
    ]
    sections = {name: next((h for n, h in reversed(headings) if n < line), "") for line, name in placed}
    return docs, sections


def short(value: object) -> str:
    """A value as flags and run names write it: on/off, 0.4, none."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if value is None:
        return "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


def config_field(name: str) -> ConfigField | None:
    """The field of that name (dashes allowed), None for no field."""
    key = name.strip().replace("-", "_")
    return next((f for f in config_fields() if f.name == key), None)


def parse_value(target: ConfigField, text: str) -> Any:
    """A field's value from its command-line text; ValueError saying what was expected."""
    text = text.strip()
    if target.optional and text.lower() == "none":
        return None
    if target.kind is bool:
        if text.lower() not in (*_TRUE, *_FALSE):
            raise ValueError(f"{text!r} is not a valid bool (true/false, on/off, 1/0)")
        return text.lower() in _TRUE
    try:
        return target.kind(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a valid {target.kind.__name__}") from None


def parse_settings(settings: list[str]) -> dict[str, Any]:
    """--set FIELD=VALUE strings to typed values (InputError naming the flag for anything else)."""
    parsed: dict[str, Any] = {}
    for item in settings:
        name, sep, text = item.partition("=")
        target = config_field(name)
        if not sep or target is None or not target.has_flag:
            known = ", ".join(sorted(f.name for f in config_fields() if f.has_flag))
            raise InputError(f"--set {item!r}: expected FIELD=VALUE with FIELD one of {known}")
        try:
            parsed[target.name] = parse_value(target, text)
        except ValueError as error:
            raise InputError(f"--set {item!r}: {error}") from None
    return parsed

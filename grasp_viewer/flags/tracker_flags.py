"""The tracker's command-line flags, generated from TrackerConfig itself, and FIELD=VALUE parsing.

Every field of TrackerConfig is a flag of each command that takes a TrackerChoice (run, diff,
replay --rerun-tracker, ablate, tune), so a new field with a docstring is a flag with no other edit:

- name: the field's with dashes (`voxel_size` -> --voxel-size); a switch is a --x/--no-x pair, its `use_`
  prefix dropped (`use_byte` -> --byte/--no-byte);
- type: the annotation's: a number, a Literal's values, `none` as well for an optional field (a field of
  any other type has no flag); values are parsed here (parse_value), not by Typer, so that a bad one is
  one line naming the flag;
- help: "<the field's attribute docstring> (default: <value>)", the unit written in the docstring, the
  value the default preset's with any preset that differs named beside it, a Literal's values listed;
  the flags are grouped into panels by the `# --- section ---` comments of config.py.

--preset picks the preset the flags change, and `--set FIELD=VALUE` (repeatable) reaches every field
too; `parse_value` is the one parser of a field's value, also for tune's --param.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import re
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import typer
from rich.markup import escape

from tracker.config import PRESETS, TrackerConfig, preset
from tracker.errors import InputError

DEFAULT_PRESET = "grasptrack"
PANEL = "Tracker: preset and --set"
"""The panel of --preset and --set, and of the fields config.py puts in no section."""
_PARAMETER_PREFIX = "tracker_"
"""The flags' parameter names in a command's signature, kept apart from the command's own."""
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

    def help(self) -> str:
        """The docstring, the values a Literal takes, and the default: "... (default: voxel, ocsort: iou2d)"
        where the presets differ."""
        accepts = ""
        if self.choices:
            accepts = " One of: " + ", ".join(f"`{c}`" for c in self.choices) + "."
        elif self.optional:
            accepts = " A number, or `none`."
        values = {name: getattr(config, self.name) for name, config in PRESETS.items()}
        default = values.pop(DEFAULT_PRESET)
        others = "".join(f", {name}: {short(v)}" for name, v in values.items() if v != default)
        return f"{escape(self.doc)}{accepts} (default: {short(default)}{others})"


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


@dataclass(frozen=True)
class TrackerChoice:
    """A preset and the config the tracker flags made of it."""

    preset_name: str
    config: TrackerConfig

    @property
    def changes(self) -> dict[str, Any]:
        """The fields where the config differs from the preset, with their values."""
        reference = preset(self.preset_name).to_dict()
        return {k: v for k, v in self.config.to_dict().items() if reference[k] != v}

    @property
    def variant(self) -> str:
        """What differs from the preset, as a name: `association-iou2d_voxel-size-0.5` ("" for none)."""
        return "_".join(f"{k.replace('_', '-')}-{short(v)}" for k, v in sorted(self.changes.items()))

    @property
    def run_name(self) -> str:
        return self.preset_name if not self.variant else f"{self.preset_name}__{self.variant}"

    def with_changes(self, **changes: Any) -> TrackerChoice:
        return TrackerChoice(self.preset_name, self.config.replace(**changes))


def tracker_flags() -> dict[str, tuple[Any, Any]]:
    """Parameter name -> (annotation, default) of every tracker flag, in --help order."""
    presets = " or ".join(f"`{name}`" for name in PRESETS)
    flags: dict[str, tuple[Any, Any]] = {
        f"{_PARAMETER_PREFIX}preset": (
            Annotated[
                str,
                typer.Option(
                    "--preset",
                    help=f"Tracker preset: {presets} (`ocsort` is the reference OC-SORT, exactly; "
                    "`grasptrack` the paper). The flags below change its fields.",
                    rich_help_panel=PANEL,
                ),
            ],
            DEFAULT_PRESET,
        ),
        f"{_PARAMETER_PREFIX}settings": (
            Annotated[
                list[str] | None,
                typer.Option(
                    "--set",
                    help="Any TrackerConfig field, FIELD=VALUE, repeatable (e.g. --set principal_point="
                    "box_center --set voxel_size=0.1); it wins over the field's own flag.",
                    rich_help_panel=PANEL,
                    show_default=False,
                ),
            ],
            None,
        ),
    }
    for target in (f for f in config_fields() if f.has_flag):
        # Numbers arrive as text and parse_value() reads them: a bad value is then one line naming the flag
        # and the value (the parser's own message names neither the value nor, for `none`, the choices).
        kind = bool if target.kind is bool else str
        numeric = target.kind in (int, float)
        option = typer.Option(
            target.flag,
            help=target.help(),
            rich_help_panel=f"Tracker: {target.section}" if target.section else PANEL,
            show_default=False,
            metavar=f"<{target.kind.__name__}{'|none' if target.optional else ''}>" if numeric else None,
        )
        flags[_PARAMETER_PREFIX + target.name] = (Annotated[kind | None, option], None)
    return flags


def resolve_tracker(**values: Any) -> TrackerChoice:
    """The TrackerChoice of the flags' values (tracker_flags() names): the preset, changed by every
    field's flag that was given, then by --set."""
    name = values.pop(f"{_PARAMETER_PREFIX}preset")
    settings = values.pop(f"{_PARAMETER_PREFIX}settings") or []
    try:
        base = preset(name)
    except ValueError as error:
        raise InputError(str(error)) from None
    changes = dict(_given_fields(values))
    changes.update(parse_settings(settings))
    try:
        config = base.replace(**changes)
    except (ValueError, TypeError) as error:
        raise InputError(f"tracker settings: {error}") from None
    return TrackerChoice(name, config)


def _given_fields(values: dict[str, Any]) -> Iterator[tuple[str, Any]]:
    """(field, value) of the field flags given; a number's text (or `none`) is parsed here."""
    for parameter, value in values.items():
        if value is None:
            continue
        target = config_field(parameter.removeprefix(_PARAMETER_PREFIX))
        assert target is not None, parameter  # tracker_flags() names only fields
        if isinstance(value, str) and target.kind is not str:
            try:
                value = parse_value(target, value)
            except ValueError as error:
                raise InputError(f"{target.flag} {value!r}: {error}") from None
        yield target.name, value

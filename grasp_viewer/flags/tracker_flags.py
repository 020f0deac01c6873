"""The tracker's command-line flags, generated from TrackerConfig itself (its fields as the command line
writes them: grasp_viewer.run.config_fields).

Every field of TrackerConfig is a flag of each command that takes a TrackerChoice (run, diff,
replay --rerun-tracker, ablate, tune), so a new field with a docstring is a flag with no other edit:

- name: the field's with dashes (`voxel_size` -> --voxel-size); a switch is a --x/--no-x pair, its `use_`
  prefix dropped (`use_byte` -> --byte/--no-byte);
- type: the annotation's: a number, a Literal's values, `none` as well for an optional field (a field of
  any other type has no flag); values are parsed by parse_value, not by Typer, so that a bad one is
  one line naming the flag;
- help: "<the field's attribute docstring> (default: <value>)", the unit written in the docstring, the
  value the default preset's with any preset that differs named beside it, a Literal's values listed;
  the flags are grouped into panels by the `# --- section ---` comments of config.py.

--preset picks the preset the flags change, and `--set FIELD=VALUE` (repeatable) reaches every field
too; `parse_value` is the one parser of a field's value, also for tune's --param.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated, Any

import typer
from rich.markup import escape

from grasp_viewer.run.choices import DEFAULT_PRESET, TrackerChoice
from grasp_viewer.run.config_fields import (
    ConfigField,
    config_field,
    config_fields,
    parse_settings,
    parse_value,
    short,
)
from tracker.config import PRESETS, preset
from tracker.errors import InputError

PANEL = "Tracker: preset and --set"
"""The panel of --preset and --set, and of the fields config.py puts in no section."""
_PARAMETER_PREFIX = "tracker_"
"""The flags' parameter names in a command's signature, kept apart from the command's own."""


def field_help(target: ConfigField) -> str:
    """The docstring, the values a Literal takes, and the default: "... (default: voxel, ocsort: iou2d)"
    where the presets differ."""
    accepts = ""
    if target.choices:
        accepts = " One of: " + ", ".join(f"`{c}`" for c in target.choices) + "."
    elif target.optional:
        accepts = " A number, or `none`."
    values = {name: getattr(config, target.name) for name, config in PRESETS.items()}
    default = values.pop(DEFAULT_PRESET)
    others = "".join(f", {name}: {short(v)}" for name, v in values.items() if v != default)
    return f"{escape(target.doc)}{accepts} (default: {short(default)}{others})"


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
            help=field_help(target),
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

"""Sequence names as file names: a sequence's name names its results file, its recording and its cache
folder, so it must be one plain file name that stays inside the folder it is joined to.

check_sequence_name() rejects, with one line, a name that is empty, `.` or `..`, holds a path separator
or a control character, starts with a dot (its outputs would be hidden files, which evaluation skips),
or is too long to leave room for the suffixes a run adds. It does not rewrite names: a results file must
carry the sequence's own name for an evaluator to find it.
"""

from __future__ import annotations

import re

from tracker.errors import InputError

MAX_NAME_BYTES = 128
"""UTF-8 bytes of a name: a file name may have 255, and a recording adds `__<run>.rrd.<pid>-<token>.partial`
to it."""
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def check_sequence_name(name: str, where: str) -> str:
    """`name` when it is a plain file name; InputError naming `where` (the file it came from) otherwise."""
    problem = _problem(name)
    if problem is not None:
        raise InputError(f"{where}: sequence name {name!r} cannot name output files: {problem}")
    return name


def _problem(name: str) -> str | None:
    if not name.strip():
        return "it is empty"
    if name in (".", ".."):
        return "it names a folder"
    if "/" in name or "\\" in name:
        return "it holds a path separator"
    if _CONTROL.search(name):
        return "it holds a control character"
    if name.startswith("."):
        return "it starts with a dot (hidden files)"
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        return f"it is longer than {MAX_NAME_BYTES} bytes"
    return None

"""Atomic file writes, and the temporary names behind them.

A temporary is created beside its target under a name that holds the writer's pid and a random token
(`.<name>.<pid>-<token>.tmp`), exclusively (O_CREAT | O_EXCL | O_NOFOLLOW: never an existing file, never
through a planted symlink), and renamed over the target only when complete. Readers never see a
half-written file; two processes writing one target each publish a complete file of their own (the last
rename wins, and neither renames the other's temporary); an interrupted write leaves the previous
version, or nothing. A killed process cannot clean up: the pid in the name lets
remove_stale_temporaries() tell its leftovers from a live writer's (on this machine), and
temporary_target() tells which file a temporary was going to become. scratch_folder() is a hidden
working folder under the same naming, removed when its block ends (or, after a kill, by
remove_stale_temporaries()).

Files get the permissions a plain open() would give (the umask applies), not mkstemp's owner-only ones.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from tracker.errors import InputError

_EXCLUSIVE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
_STALE_NAME = re.compile(r"^\..+\.(?P<pid>\d+)-[0-9a-f]{8}\.(tmp|staging)$")
"""Hidden temporaries of this module: files ending .tmp, folders ending .staging."""
_TEMPORARY_NAME = re.compile(r"^(?P<target>.+)\.\d+-[0-9a-f]{8}(?P<suffix>\.[^.]+)$")
"""A name _temporary_name() makes, less the leading dot of a hidden one: <target>.<pid>-<token><suffix>."""


def _temporary_name(path: Path, suffix: str, hidden: bool) -> Path:
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    return path.with_name(f"{'.' if hidden else ''}{path.name}.{token}{suffix}")


def create_temporary(path: Path, *, suffix: str = ".tmp", hidden: bool = True) -> tuple[Path, int]:
    """Create a new empty file beside `path` with a process-unique name; (its path, an open write fd).

    hidden=False gives `<name>.<pid>-<token><suffix>` (for a partial file meant to be found, such as a
    recording that a killed run leaves behind); the default a hidden `.tmp` file."""
    path = Path(path)
    while True:
        candidate = _temporary_name(path, suffix, hidden)
        try:
            return candidate, os.open(candidate, _EXCLUSIVE, 0o666)
        except FileExistsError:
            continue  # a 32-bit token collided (or something was planted there): draw again


def temporary_target(path: Path, *, suffix: str = ".tmp", hidden: bool = True) -> Path | None:
    """The file that a temporary create_temporary(target, suffix=..., hidden=...) made was to become, or
    None when `path` is not such a name: `X.rrd.<pid>-<token>.partial` -> `X.rrd` (hidden=False)."""
    path = Path(path)
    name = path.name
    if hidden:
        if not name.startswith("."):
            return None
        name = name[1:]
    match = _TEMPORARY_NAME.match(name)
    if match is None or match["suffix"] != suffix:
        return None
    return path.with_name(match["target"])


FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
"""Errors of a write that found no room: a full disk, a quota, a file-size limit."""


@contextlib.contextmanager
def atomic_file(path: Path, *, text: bool = False) -> Iterator[IO]:
    """Yield a file to write; it replaces `path` only if the block completes. A write that finds no room
    (FULL) is an InputError naming the file (the previous version, or none, stays)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary, handle = create_temporary(path)
    except OSError as error:
        if error.errno in FULL:
            raise _unwritable(path, error) from None
        raise  # the caller says what the folder was for (a read-only cache, say)
    try:
        with os.fdopen(handle, "w" if text else "wb", **({"encoding": "utf-8"} if text else {})) as out:
            yield out
        temporary.replace(path)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        if error.errno in FULL:
            raise _unwritable(path, error) from None
        raise
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _unwritable(path: Path, error: OSError) -> InputError:
    return InputError(f"{path}: cannot write ({error.strerror or error})")


@contextlib.contextmanager
def staging_folder(target: Path) -> Iterator[Path]:
    """Yield a new hidden folder beside `target` to fill; it replaces `target` only if the block completes.

    An existing `target` is swapped out before the new folder moves in and removed afterwards, so the
    name always holds a complete folder (briefly none at all, between the two renames)."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = _new_folder(target)
    try:
        yield staging
        if target.exists():
            retired = _new_folder(target)
            target.replace(retired / target.name)
            staging.replace(target)
            shutil.rmtree(retired)
        else:
            staging.replace(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


@contextlib.contextmanager
def scratch_folder(beside: Path) -> Iterator[Path]:
    """Yield a new hidden folder `.<name>.<pid>-<token>.staging` next to `beside` (which need not exist),
    removed with everything in it when the block ends."""
    beside = Path(beside)
    beside.parent.mkdir(parents=True, exist_ok=True)
    folder = _new_folder(beside)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _new_folder(target: Path) -> Path:
    while True:
        candidate = _temporary_name(target, ".staging", hidden=True)
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            continue


def stale_temporaries_of(path: Path, *, suffix: str, hidden: bool) -> list[Path]:
    """The temporaries create_temporary(path, suffix=..., hidden=...) made for `path` whose writer is no
    longer running (what a killed writer of the same target left behind)."""
    path = Path(path)
    prefix = f"{'.' if hidden else ''}{path.name}."
    stale = []
    with contextlib.suppress(FileNotFoundError, NotADirectoryError):
        for entry in path.parent.iterdir():
            if (
                not entry.name.startswith(prefix)
                or temporary_target(entry, suffix=suffix, hidden=hidden) != path
            ):
                continue
            pid = int(entry.name[len(prefix) :].split("-", 1)[0])
            if not _is_running(pid):
                stale.append(entry)
    return stale


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Remove the temporaries (files and staging folders) in `folder` whose writer is no longer running.

    Returns what was removed. Only names this module makes are touched; a live writer's, and one whose
    pid another process has since taken, stay (the pid is that of a process on this machine)."""
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return removed
    for entry in entries:
        match = _STALE_NAME.match(entry.name)
        if match is None or _is_running(int(match["pid"])):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


def _is_running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:
        return True  # another user's process
    return True

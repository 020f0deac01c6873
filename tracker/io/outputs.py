"""An output a run is about to write: check that it can be written, and claim it against other runs.

check_output() fails early, in one line, where a write at the end would fail with a traceback: the
folder is a file, the target is a folder, the folder cannot be written. claim_output() holds an
exclusive lock on `.<name>.lock` beside the target for as long as the run writes it, so that a second
run with the same output stops at once with one line instead of racing the first; the lock is the
kernel's (flock), so a killed run holds nothing and its lock file is reused. reserve_outputs() does
both, for the outputs of one command. check_apart() refuses an output that would replace one of the
command's inputs, or that another of its outputs names too.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

from tracker.errors import InputError
from tracker.io.atomic import create_temporary
from tracker.io.file_kinds import what_it_is

_OPEN_LOCK = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


class OutputBusyError(InputError):
    """Another running process has claimed this output."""


def check_output(path: Path) -> None:
    """InputError in one line unless a file can be written at `path`; nothing is created.

    The test is a real one: a temporary file is created and removed in the folder, or in the nearest
    one that exists (permission bits say nothing for root, and nothing about a read-only mount)."""
    path = Path(path)
    with _too_long(path, "outputs"):
        if path.is_dir():
            raise InputError(f"{path}: is a folder; the output file cannot be written there")
    check_folder(path.parent, probe=path.name, named=path)


def check_apart(outputs: Mapping[str, Path | None], inputs: Mapping[Path, str]) -> None:
    """InputError in one line when an output is one of the command's inputs or two outputs are one file,
    links resolved; nothing is created.

    outputs: what names each (a flag, "the results file") -> its path, None where there is none.
    inputs: each file the command reads -> what it is ("the recording"); a folder stands for everything
    in it (an image folder, --depth-dir), so no output may go inside it."""
    seen: dict[Path, str] = {}
    for name, path in outputs.items():
        if path is None:
            continue
        resolved = _resolved(path)
        for source, what in inputs.items():
            if _same_file(path, source) or (source.is_dir() and resolved.is_relative_to(_resolved(source))):
                raise InputError(
                    f"{path}: {name} would overwrite {what}, an input of this command; choose another file"
                )
        other = next((n for p, n in seen.items() if _same_file(p, path)), None)
        if other is not None:
            raise InputError(f"{path}: named by both {other} and {name}; each output needs a file of its own")
        seen[resolved] = name


def _same_file(first: Path, second: Path) -> bool:
    """Whether two names are one existing file (through links), or resolve to one path."""
    try:
        return Path(first).samefile(second)
    except OSError:
        return _resolved(first) == _resolved(second)


def _resolved(path: Path) -> Path:
    """The path with its links resolved as far as they go (a link loop stays as it is)."""
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError):  # RuntimeError: a symlink loop (Python 3.11)
        return Path(path).absolute()


def check_folder(
    folder: Path, what: str = "outputs", advice: str = "", *, probe: str = "probe", named: Path | None = None
) -> None:
    """InputError in one line unless files can be created in `folder` (which may not exist yet: its
    nearest existing folder must be writable); `what` names them in the message ("outputs", "the
    perception cache"), `advice` ends it. `probe`: the name whose temporary is tried (an output's own
    name: its temporary is longer), `named`: what a path too long is said of (default: the folder).
    Nothing is created."""
    folder = Path(folder)
    end = f"; {advice}" if advice else ""
    with _too_long(named or folder, what, end):
        existing = next(p for p in (folder, *folder.parents) if p.exists() or p.is_symlink())
        if not existing.is_dir():
            kind = what_it_is(existing)
            kind = "is a file" if kind == "is a regular file" else kind  # a link loop had been "a file"
            raise InputError(f"{existing}: {kind}, not a folder for {what}{end}")
        try:
            temporary, handle = create_temporary(existing / probe)
        except OSError as error:
            if error.errno == errno.ENAMETOOLONG:
                raise
            raise InputError(f"{folder}: cannot write {what} here ({error.strerror}){end}") from None
    os.close(handle)
    temporary.unlink()


@contextlib.contextmanager
def _too_long(path: Path, what: str, end: str = "") -> Iterator[None]:
    """ENAMETOOLONG (a path beyond PATH_MAX, a name beyond NAME_MAX once its temporary's suffix is on) as
    one line, the path shortened."""
    try:
        yield
    except OSError as error:
        if error.errno != errno.ENAMETOOLONG:
            raise
        text = str(path)
        shown = text if len(text) <= 160 else f"{text[:80]}…{text[-60:]} ({len(text)} characters)"
        raise InputError(f"{shown}: the path is too long for {what} ({error.strerror}){end}") from None


def lock_path(path: Path) -> Path:
    """The lock file that claims `path`: `.<name>.lock` beside it."""
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


@contextlib.contextmanager
def claim_output(path: Path) -> Iterator[None]:
    """Hold `path` for this process; OutputBusyError (one line, with the other run's pid) if another holds it.

    The lock file is removed on release, and so are the folders made for it if they are still empty (a
    run refused before it wrote anything leaves nothing). The identity check after locking keeps the
    removal safe: a process that locked a file a releasing run had just removed sees that the name now
    means another file (or none), and locks again."""
    path = Path(path)
    target = lock_path(path)
    created = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
    while True:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            handle = os.open(target, _OPEN_LOCK, 0o666)
        except FileNotFoundError:
            continue  # a releasing run removed the folder it had created, and was empty, meanwhile
        except OSError as error:
            raise InputError(f"{target}: cannot create the lock for {path.name} ({error.strerror})") from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            os.close(handle)
            if error.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            raise OutputBusyError(
                f"{path}: another run{_owner(target)} is writing this output; wait for it or choose another "
                "output folder"
            ) from None
        if _holds(handle, target):
            break
        os.close(handle)
    try:
        os.ftruncate(handle, 0)
        os.write(handle, f"{os.getpid()}\n".encode())
        yield
    finally:
        target.unlink(missing_ok=True)
        os.close(handle)
        for folder in created:  # innermost first; a folder the run wrote into is not empty and stays
            with contextlib.suppress(OSError):
                folder.rmdir()


@contextlib.contextmanager
def claim_outputs(*paths: Path | None) -> Iterator[None]:
    """claim_output() for each of `paths` (None entries skipped), all or none; InputError when two of them
    are one file (this process would otherwise find its own claim in the way)."""
    given = [Path(p) for p in paths if p is not None]
    for index, path in enumerate(given):
        if any(_same_file(path, other) for other in given[:index]):
            raise InputError(f"{path}: named for two outputs of this command; each needs a file of its own")
    with contextlib.ExitStack() as stack:
        for path in paths:
            if path is not None:
                stack.enter_context(claim_output(path))
        yield


@contextlib.contextmanager
def reserve_outputs(*paths: Path | None) -> Iterator[None]:
    """check_output() for each of `paths` (None entries skipped), then claim_outputs() them: what a
    command does before it starts the work whose results go there."""
    for path in paths:
        if path is not None:
            check_output(path)
    with claim_outputs(*paths):
        yield


def _holds(handle: int, path: Path) -> bool:
    """Whether the open `handle` is the file `path` names now."""
    try:
        named = path.lstat()
    except FileNotFoundError:
        return False
    held = os.fstat(handle)
    return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)


def _owner(lock: Path) -> str:
    """` (pid N)` from the lock file, or nothing when it cannot be read yet."""
    try:
        pid = lock.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return f" (pid {pid})" if pid.isdigit() else ""

"""What a path is when it is not what an input or output needs, in words for a one-line error: a missing
file, a folder, a device or pipe (/dev/zero would be read forever), a link to nothing, a link loop."""

from __future__ import annotations

import errno
import stat
from pathlib import Path


def what_it_is(path: Path) -> str:
    """The path's kind as a phrase: "does not exist", "is a folder", "is a regular file", "is a device",
    "is a pipe", "is a socket", "is a symbolic link to nothing", "is a symbolic link loop"."""
    try:
        status = Path(path).stat()
    except OSError as error:
        if error.errno == errno.ELOOP:
            return "is a symbolic link loop"
        if error.errno == errno.ENOENT and Path(path).is_symlink():
            return "is a symbolic link to nothing"
        if error.errno in (errno.ENOENT, errno.ENOTDIR):
            return "does not exist"
        return f"cannot be read ({error.strerror})"
    mode = status.st_mode
    if stat.S_ISDIR(mode):
        return "is a folder"
    if stat.S_ISREG(mode):
        return "is a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a file"
    if stat.S_ISFIFO(mode):
        return "is a pipe, not a file"
    return "is a socket, not a file"


def not_a_file(path: Path) -> str | None:
    """Why `path` is not a regular file to read (what_it_is), or None when it is one."""
    kind = what_it_is(path)
    return None if kind == "is a regular file" else kind

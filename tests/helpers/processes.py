"""A command's processes as Linux shows them in /proc: its descendants, the TCP sockets they listen on,
whether a process is still alive; and whether this machine has a Vulkan driver (the headless viewer's)."""

from __future__ import annotations

import contextlib
import socket
import struct
from pathlib import Path

VULKAN_DRIVERS = [Path("/usr/share/vulkan/icd.d"), Path("/etc/vulkan/icd.d")]
HAS_VULKAN = any(folder.is_dir() and any(folder.glob("*.json")) for folder in VULKAN_DRIVERS)
"""Whether a Vulkan driver (lavapipe is enough) is installed, which the headless viewer needs."""


def _parents() -> dict[int, int]:
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                # The command name may hold spaces; the fields after its closing parenthesis do not.
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                parents[int(entry.name)] = int(fields[1])
    return parents


def descendants(pid: int) -> set[int]:
    """The processes below `pid` now (children, their children, ...)."""
    parents = _parents()
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pid: int) -> bool:
    """Whether the process exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def listening_sockets(pids: set[int]) -> set[tuple[str, int]]:
    """(address, port) of the IPv4 and IPv6 TCP sockets the processes listen on."""
    inodes = set()
    for pid in pids:
        with contextlib.suppress(OSError):
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                with contextlib.suppress(OSError):
                    target = str(fd.readlink())
                    if target.startswith("socket:["):
                        inodes.add(target[8:-1])
    found = set()
    for table, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        with contextlib.suppress(OSError):
            for line in Path(table).read_text().splitlines()[1:]:
                fields = line.split()
                if fields[3] != "0A" or fields[9] not in inodes:  # 0A: LISTEN
                    continue
                address, port = fields[1].split(":")
                raw = bytes.fromhex(address)
                # The kernel prints the address as 32-bit words in host byte order.
                words = struct.unpack(f"<{len(raw) // 4}I", raw)
                packed = struct.pack(f">{len(words)}I", *words)
                found.add((socket.inet_ntop(family, packed), int(port, 16)))
    return found

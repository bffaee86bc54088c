"""Leftovers of a run that was killed hard (SIGKILL, the OOM killer): found by their owner, removed.

A run cleans up after itself on any exception and on SIGINT/SIGTERM/SIGHUP, but a SIGKILL
leaves its tile folder (``cchsal-tiles-*``, hundreds of MB) and the temporary file of an
atomic write (``.OUT.npy.*.tmp``) behind. Each is marked with its owner, a *stamp*: the
process id, the process's start time (clock ticks since boot, from ``/proc``), and short
hashes of the host name and of the boot id. A later run that is about to write in the same
place removes what a stamp proves is dead, and says so:

- the same host and boot, and no process with that id, or a zombie, or one that started
  at another time (the id was reused): the owner is gone;
- the same host and another boot id: every process of the old boot is gone;
- another host (a folder shared over the network), or no readable stamp: left alone.

Never by age: a long run's files are as old as a dead run's.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import socket
import warnings

from cchsal.errors import LeftoverWarning

__all__ = ["OWNER_FILE", "remove_stale_temporaries", "remove_stale_tile_folders", "stamp", "write_owner"]

#: The file inside a tile folder that names the run that made it.
OWNER_FILE = "owner"

_STAMP = re.compile(r"(\d+)-(\d+|x)-([0-9a-f]{6})-([0-9a-f]{8}|x)")


def _start_time(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks since boot, or None (no /proc, no such process)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            fields = handle.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[19].decode() if len(fields) > 19 else None


def _state(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            return handle.read().rsplit(b")", 1)[1].split()[0].decode()
    except (OSError, IndexError):
        return None


def _boot() -> str:
    try:
        with open("/proc/sys/kernel/random/boot_id") as handle:
            return handle.read().strip().replace("-", "")[:8]
    except OSError:
        return "x"


def _host() -> str:
    return hashlib.sha1(socket.gethostname().encode()).hexdigest()[:6]


def stamp(pid: int | None = None) -> str:
    """``"<pid>-<start ticks>-<host hash>-<boot hash>"`` of this process (or of ``pid``)."""
    pid = os.getpid() if pid is None else pid
    return f"{pid}-{_start_time(pid) or 'x'}-{_host()}-{_boot()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return _state(pid) not in ("Z", "X")  # a killed child its parent has not reaped yet is gone


def owner_if_dead(text: str) -> int | None:
    """The process id in stamp ``text`` when the stamp proves that process is gone, else None."""
    match = _STAMP.fullmatch(text.strip())
    if match is None:
        return None
    pid, start, host, boot = int(match[1]), match[2], match[3], match[4]
    if host != _host():
        return None  # another machine's: nothing here can tell whether it still runs
    if boot != "x" and _boot() != "x" and boot != _boot():
        return pid  # written before this machine's last reboot
    if not _alive(pid):
        return pid
    now = _start_time(pid)
    if start != "x" and now is not None and now != start:
        return pid  # the id now belongs to a process that started later
    return None


def write_owner(folder: str) -> None:
    """Mark ``folder`` (a tile folder just made) as this process's."""
    with open(os.path.join(folder, OWNER_FILE), "w") as handle:
        handle.write(stamp() + "\n")


def _size(path: str) -> int:
    if os.path.isfile(path):
        return os.path.getsize(path)
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            with contextlib.suppress(OSError):
                total += os.path.getsize(os.path.join(root, name))
    return total


def _megabytes(size: int) -> str:
    return f"{size / 1e6:,.0f} MB" if size >= 1e6 else f"{size / 1e3:,.0f} kB"


def _removed(path: str, pid: int, size: int) -> None:
    warnings.warn(
        f"removed {path} ({_megabytes(size)}) left by an interrupted run (pid {pid})", LeftoverWarning, stacklevel=3
    )


def remove_stale_tile_folders(folder: str, prefix: str = "cchsal-tiles-") -> list:
    """Remove the tile folders in ``folder`` whose owner is gone, with a :class:`LeftoverWarning` each.

    Returns the removed paths. A folder without a readable owner stamp is left alone.
    """
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in sorted(names):
        path = os.path.join(folder, name)
        if not name.startswith(prefix) or os.path.islink(path) or not os.path.isdir(path):
            continue
        try:
            with open(os.path.join(path, OWNER_FILE)) as handle:
                pid = owner_if_dead(handle.read(200))
        except OSError:
            continue
        if pid is None:
            continue
        size = _size(path)
        shutil.rmtree(path, ignore_errors=True)
        if not os.path.exists(path):
            removed.append(path)
            _removed(path, pid, size)
    return removed


def temporary_name(path: str, token: str) -> str:
    """The name of an atomic write's temporary file for ``path``: hidden, stamped, beside it."""
    return os.path.join(os.path.dirname(os.path.abspath(path)), f".{os.path.basename(path)}.{stamp()}.{token}.tmp")


def remove_stale_temporaries(path: str) -> list:
    """Remove the temporary files of earlier writes of ``path`` whose writer is gone (a warning each)."""
    directory = os.path.dirname(os.path.abspath(path))
    pattern = re.compile(re.escape(f".{os.path.basename(path)}.") + r"(\S+)\.[0-9a-f]+\.tmp")
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in sorted(names):
        match = pattern.fullmatch(name)
        candidate = os.path.join(directory, name)
        if match is None or os.path.islink(candidate) or not os.path.isfile(candidate):
            continue
        pid = owner_if_dead(match[1])
        if pid is None:
            continue
        size = _size(candidate)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(candidate)
            removed.append(candidate)
            _removed(candidate, pid, size)
    return removed

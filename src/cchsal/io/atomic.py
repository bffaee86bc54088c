"""The one atomic writer of the package: every file cchsal writes goes through it.

:func:`atomic_open` gives a binary handle; :func:`atomic_path` gives the temporary file's
path, for writers that need a path of their own (``numpy.lib.format.open_memmap``). Both
write beside the target and rename once complete. The temporary file's name holds the
writing process's stamp (``cchsal._leftovers``), so that a later write of the same target
removes what a run killed hard left, with a :class:`cchsal.errors.LeftoverWarning`.
"""

from __future__ import annotations

import contextlib
import os
import secrets

from cchsal._leftovers import remove_stale_temporaries, temporary_name
from cchsal.io._common import file_error

__all__ = ["atomic_open", "atomic_path"]


def _create_temporary(path: str) -> str:
    """A new, empty file beside ``path`` (mode 0o666 filtered by the umask): its name."""
    directory = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise file_error(path, "is a directory; give a file name to write")
    if not os.path.isdir(directory):
        raise file_error(path, f"cannot write: the directory {directory} does not exist")
    if os.path.lexists(path) and not os.path.isfile(path):
        # a FIFO, a device, a symlink to one: the rename would replace the special file
        raise file_error(path, "exists and is not a regular file; give a file name to write")
    if os.path.isfile(path) and not os.access(path, os.W_OK):
        # a plain open() would refuse it; the rename would replace it behind the user's back
        raise file_error(path, "the file exists and is read-only; remove it or choose another name")
    # a write of this target killed hard (SIGKILL) left its temporary file: removed, with a warning
    remove_stale_temporaries(path)
    while True:
        temporary = temporary_name(path, secrets.token_hex(6))  # named with this process's stamp
        try:
            descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise file_error(path, f"cannot write ({exc.strerror or exc})") from exc
        os.close(descriptor)
        return temporary


@contextlib.contextmanager
def atomic_path(path: str):
    """Yield the path of an empty temporary file that replaces ``path`` once the block ends.

    Beside the target, mode 0o666 filtered by the umask, flushed to disk and renamed when
    the block ends, removed on any exception (the target is then left as it was): for a
    writer that opens the file itself, and under :func:`atomic_open`.

    Raises
    ------
    InputError
        ``path`` is a directory, its directory does not exist, or it cannot be created.
    OSError
        Writing or renaming failed (a full disk, an immutable target): ``filename`` is
        ``path``.
    """
    temporary = _create_temporary(path)
    try:
        yield temporary
        with open(temporary, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        if isinstance(exc, OSError) and exc.errno is not None and exc.filename in (None, temporary):
            # a full disk or an immutable target: name the file the user asked for, not
            # the temporary one (or none at all: "No space left on device")
            raise OSError(exc.errno, exc.strerror or str(exc), path) from exc
        raise


@contextlib.contextmanager
def atomic_open(path: str):
    """Yield a binary handle on a temporary file that replaces ``path`` once complete.

    The temporary file lives in the target's directory (``os.replace`` is atomic only
    within one file system) and is created with mode 0o666 filtered by the umask, like a
    plain ``open``. On any exception it is removed and ``path`` is left untouched.

    Raises
    ------
    InputError
        ``path`` is a directory, its directory does not exist, or it cannot be created.
    """
    with atomic_path(path) as temporary, open(temporary, "wb") as handle:
        yield handle

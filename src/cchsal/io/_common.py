"""What the format modules of :mod:`cchsal.io` share: the parsed result, the error, text helpers."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from cchsal.errors import InputError


@dataclass
class Parsed:
    """What a format reader hands back to :func:`read` before the common checks."""

    points: np.ndarray
    faces: np.ndarray | None = None
    attributes: dict = field(default_factory=dict)
    source: object | None = None



def file_error(path: str, problem: str) -> InputError:
    """The one error of a bad file: ``"<path>: <problem>"``."""
    return InputError(f"{path}: {problem}")


def check_input_file(path: str, *, allow_empty: bool = False) -> None:
    """Refuse what is not a readable, non-empty regular file, before anything opens it.

    A FIFO or a terminal would block the first read forever and a device such as
    ``/dev/zero`` or ``/dev/urandom`` never ends; their size is 0, so they are told apart
    from an empty file here.

    Raises
    ------
    InputError
        ``path`` does not exist, is a directory, is not a regular file (a FIFO, a socket,
        a device), cannot be read, or is empty (unless ``allow_empty``).
    """
    import stat

    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise file_error(path, "no such file") from None
    except OSError as exc:
        raise file_error(path, f"cannot read the file ({exc.strerror or exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise file_error(path, "is a directory, not a file")
    if not stat.S_ISREG(info.st_mode):
        kind = "a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else (
            "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else
            "a socket" if stat.S_ISSOCK(info.st_mode) else "not a regular file")  # fmt: skip
        raise file_error(path, f"is {kind}, not a regular file; give a file")
    if not os.access(path, os.R_OK):
        raise file_error(path, "cannot read the file (permission denied)")
    if info.st_size == 0 and not allow_empty:
        raise file_error(path, "the file is empty")


def suffix_of(path: str) -> str:
    """The lower-case suffix of ``path`` (``".ply"``), or ``""``."""
    return os.path.splitext(path)[1].lower()


def fan(flat: np.ndarray, lengths: np.ndarray, path: str) -> np.ndarray:
    """Triangulate polygons given as concatenated indices and per-polygon lengths by fans.

    A polygon ``(v0, v1, ..., vk)`` becomes ``(v0, v1, v2), (v0, v2, v3), ...``, the choice
    of MeshLab's and trimesh's readers, so face counts agree with theirs.
    """
    flat = np.asarray(flat, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    if len(lengths) == 0:
        return np.empty((0, 3), dtype=np.int64)
    short = np.flatnonzero(lengths < 3)
    if len(short):
        raise file_error(
            path,
            f"face {short[0] + 1} has {lengths[short[0]]} vertices; a face needs at least 3"
            + (f" ({len(short)} such faces)" if len(short) > 1 else ""),
        )
    if np.all(lengths == 3):
        return flat.reshape(-1, 3)
    starts = np.cumsum(lengths) - lengths
    n_triangles = lengths - 2
    polygon = np.repeat(np.arange(len(lengths)), n_triangles)
    corner = np.arange(n_triangles.sum()) - np.repeat(np.cumsum(n_triangles) - n_triangles, n_triangles)
    first = starts[polygon]
    return np.stack([flat[first], flat[first + corner + 1], flat[first + corner + 2]], axis=1)


def to_numbers(tokens, path: str, what: str, dtype=np.float64) -> np.ndarray:
    """Convert a list of byte or str tokens to numbers, naming the first bad one on failure.

    For integers, a token that is a number but not an integer (``2.5``, ``1e3``) or that
    does not fit in 64 bits is named as such, not as "non-numeric".
    """
    convert = float if dtype is np.float64 else int
    try:
        return np.array(tokens, dtype=dtype)
    except (ValueError, OverflowError):
        for token in tokens:
            try:
                value = convert(token)
                if convert is int and not -(2**63) <= value < 2**63:
                    raise OverflowError
            except OverflowError:
                raise file_error(path, f"value {_shown(token)!r} out of range in {what}") from None
            except ValueError:
                problem = "non-integer" if convert is int and _is_float(token) else "non-numeric"
                raise file_error(path, f"{problem} value {_shown(token)!r} in {what}") from None
        raise file_error(path, f"non-numeric value in {what}") from None


def _shown(token) -> str:
    shown = token.decode("utf-8", "replace") if isinstance(token, bytes) else str(token)
    return shown if len(shown) <= 40 else shown[:37] + "..."


def _is_float(token) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


# ASCII whitespace as bytes.split() sees it, as a lookup table over byte values.
_WHITESPACE = np.zeros(256, dtype=bool)
_WHITESPACE[[9, 10, 11, 12, 13, 32]] = True


def tokens_per_line(lines: list) -> np.ndarray:
    """Number of whitespace-separated tokens in each of ``lines`` (bytes without newlines).

    Vectorised over the bytes, which is several times faster than splitting every line.
    """
    if not lines:
        return np.zeros(0, dtype=np.int64)
    buffer = np.frombuffer(b"\n".join(lines), dtype=np.uint8)
    blank = _WHITESPACE[buffer]
    starts = ~blank
    starts[1:] &= blank[:-1]
    # Line of each token start = number of newlines before it.
    line = np.searchsorted(np.flatnonzero(buffer == 10), np.flatnonzero(starts))
    return np.bincount(line, minlength=len(lines)).astype(np.int64)


def read_bytes(path: str) -> bytes:
    with open(path, "rb") as handle:
        return handle.read()


UTF8_BOM = b"\xef\xbb\xbf"
_WIDE_BOMS = (b"\xff\xfe", b"\xfe\xff")


def without_bom(path: str, data: bytes) -> bytes:
    """Text formats: drop a UTF-8 byte-order mark (Windows editors write one); refuse UTF-16/32.

    Left in place, the mark glues onto the first token (``\\ufeffv``) and that line is lost.
    """
    if data.startswith(UTF8_BOM):
        return data[len(UTF8_BOM) :]
    if data.startswith(_WIDE_BOMS):
        raise file_error(path, "the file is UTF-16 or UTF-32 text; save it as UTF-8 or ASCII")
    return data


def read_text(path: str) -> bytes:
    return without_bom(path, read_bytes(path))



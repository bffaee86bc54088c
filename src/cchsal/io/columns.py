"""Text columns (XYZ, PTS, TXT, CSV): reading, and writing rows and per-point values."""

from __future__ import annotations

import os
import re

import numpy as np

from cchsal._validate import as_values
from cchsal.io._common import Parsed, file_error, read_text, suffix_of, tokens_per_line
from cchsal.io.atomic import atomic_open

__all__ = ["read_columns", "write_rows", "write_int_rows", "write_scalar"]


_SEPARATORS_TO_SPACE = bytes.maketrans(b",;", b"  ")


def _is_number(token) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def read_columns(path: str) -> Parsed:
    """Rows of numbers, x y z first; ``#`` and ``//`` start comment lines.

    The first line may be a header of names (skipped; names the extra columns) or, as in
    Leica PTS files, a single integer count (checked against the rows that follow).
    Counting and converting run over the whole text with NumPy; only the error messages
    go back line by line to name the line at fault.
    """
    data = read_text(path).translate(_SEPARATORS_TO_SPACE)
    lines = data.splitlines()
    widths = tokens_per_line(lines)
    kept = np.flatnonzero(widths > 0)
    if b"#" in data or b"//" in data:
        comment = np.array([lines[i].lstrip()[:1] == b"#" or lines[i].lstrip()[:2] == b"//" for i in kept], dtype=bool)
        kept = kept[~comment] if len(kept) else kept
    names = None
    declared = None
    if len(kept):
        words = lines[kept[0]].split()
        if not all(_is_number(w) for w in words):
            names = [w.decode("utf-8", "replace").strip("\"'").lower() for w in words]
            kept = kept[1:]
        elif len(words) == 1 and words[0].lstrip(b"+-").isdigit() and len(kept) > 1:
            declared = int(words[0])
            kept = kept[1:]
            if declared < 0:
                raise file_error(path, f"the first line declares {declared} points; a count is >= 0")
    if declared is not None and declared != len(kept):
        raise file_error(path, f"the first line declares {declared} points but {len(kept)} rows follow")
    if not len(kept):
        return Parsed(np.empty((0, 3)))
    widths = widths[kept]
    first = kept[0] + 1  # line numbers count from 1
    if widths[0] < 3:
        raise file_error(path, f"line {first} has {widths[0]} columns; expected at least 3 (x y z)")
    changed = np.flatnonzero(widths != widths[0])
    if len(changed):
        k = changed[0]
        raise file_error(path, f"line {kept[k] + 1} has {widths[k]} columns but line {first} has {widths[0]}")
    rows = [lines[i] for i in kept]
    try:
        values = np.array(b" ".join(rows).split(), dtype=np.float64).reshape(len(rows), widths[0])
    except ValueError:
        for number, row in zip(kept + 1, rows):
            for word in row.split():
                if not _is_number(word):
                    shown = word.decode("utf-8", "replace")
                    raise file_error(path, f"line {number}: non-numeric value {shown!r}") from None
        raise
    attributes = {}
    if widths[0] > 3:
        extra = values[:, 3:]
        if names is not None and len(names) == widths[0] and len(set(names)) == len(names):
            for k, name in enumerate(names[3:]):
                attributes[name] = extra[:, k].copy()
        else:
            attributes["extra_columns"] = extra.copy()
    return Parsed(np.ascontiguousarray(values[:, :3]), None, attributes)


def write_rows(handle, table: np.ndarray, delimiter: str, *, header: str | None = None, chunk: int = 100_000,
               prefix: str = ""):  # fmt: skip
    """Text rows of floats in Python's shortest repr, which reads back to the same float64
    (each row after ``prefix``: ``"v "`` for OBJ vertices)."""
    if header is not None:
        handle.write((header + "\n").encode("utf-8"))
    for start in range(0, len(table), chunk):
        rows = table[start : start + chunk].tolist()
        handle.write(("\n".join(prefix + delimiter.join(map(repr, row)) for row in rows) + "\n").encode("ascii"))


def write_int_rows(handle, table: np.ndarray, prefix: str = "", *, chunk: int = 100_000) -> None:
    """Text rows of integers separated by spaces, each after ``prefix`` (``"f "``, ``"3 "``)."""
    for start in range(0, len(table), chunk):
        rows = np.asarray(table[start : start + chunk], dtype=np.int64).tolist()
        handle.write(("\n".join(prefix + " ".join(map(str, row)) for row in rows) + "\n").encode("ascii"))


def write_scalar(path, values, *, name: str = "saliency") -> None:
    """Write one value per point: ``.npy`` (float64 array) or ``.csv`` (header ``name``).

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.npy`` or ``.csv``.
    values : (n,) float
    name : str
        The CSV header.

    Raises
    ------
    cchsal.InputError
        A suffix other than ``.npy`` / ``.csv``.
    ValueError
        ``values`` not (n,) finite numbers; a CSV ``name`` with commas or newlines.
    OSError
        The folder does not exist or cannot be written; the target is then untouched.
    """
    path = os.fspath(path)
    values = np.asarray(values)
    if values.ndim != 1:
        raise ValueError(f"values must have shape (n,), one value per point; got {values.shape}")
    values = as_values(values, len(values), "values")
    suffix = suffix_of(path)
    if suffix not in (".npy", ".csv"):
        raise file_error(path, f"unsupported extension {suffix or '(none)'!r} for per-point values; use .npy or .csv")
    if suffix == ".csv" and not re.fullmatch(r"[^,\r\n]+", name):
        raise ValueError(f"name must be a CSV header without commas or newlines; got {name!r}")
    with atomic_open(path) as handle:
        if suffix == ".npy":
            np.save(handle, values)
        else:
            write_rows(handle, values[:, None], ",", header=name)

"""OFF, COFF, NOFF, CNOFF (ASCII)."""

from __future__ import annotations

import os
import re

import numpy as np

from cchsal._validate import as_faces, as_points
from cchsal.io._common import Parsed, fan, file_error, read_text, to_numbers
from cchsal.io.atomic import atomic_open
from cchsal.io.columns import write_int_rows, write_rows

__all__ = ["read_off", "write_off"]


_OFF_KEYWORD = re.compile(r"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def read_off(path: str) -> Parsed:
    text = read_text(path).decode("latin-1")
    lines = [line.split("#", 1)[0].split() for line in text.splitlines()]
    lines = [words for words in lines if words]
    if not lines:
        raise file_error(path, "OFF file holds no data")
    first = lines[0]
    colors = normals = False
    match = _OFF_KEYWORD.match(first[0])
    if match:
        if match.group(4) or match.group(5):
            raise file_error(path, f"OFF variant {first[0]!r} (not 3-D) is not supported")
        if "BINARY" in first[1:]:
            raise file_error(path, "binary OFF is not supported; convert it to PLY")
        colors, normals = bool(match.group(2)), bool(match.group(3))
        counts, body = (first[1:], lines[1:]) if len(first) > 1 else (lines[1] if len(lines) > 1 else [], lines[2:])
    else:
        counts, body = first, lines[1:]
    if len(counts) < 2 or not all(c.isdigit() for c in counts[:3]):
        raise file_error(path, "malformed OFF header: expected 'OFF' then 'n_vertices n_faces n_edges'")
    n_vertices, n_faces = int(counts[0]), int(counts[1])
    if len(body) < n_vertices + n_faces:
        raise file_error(
            path,
            f"truncated OFF: the header declares {n_vertices} vertices and {n_faces} faces "
            f"but only {len(body)} lines follow",
        )
    if len(body) > n_vertices + n_faces:  # a count below what follows: rows dropped in silence
        raise file_error(
            path, f"corrupt OFF: the header declares {n_vertices} vertices and {n_faces} faces but "
            f"{len(body) - n_vertices - n_faces} more lines follow them"
        )  # fmt: skip
    vertex_rows = body[:n_vertices]
    widths = {len(row) for row in vertex_rows}
    if widths and min(widths) < 3:
        raise file_error(path, "an OFF vertex line has fewer than 3 coordinates")
    attributes = {}
    if len(widths) == 1:
        width = widths.pop()
        values = to_numbers([t for row in vertex_rows for t in row], path, "vertex coordinates")
        values = values.reshape(n_vertices, width)
        column = 3
        if normals and width >= column + 3:
            attributes["normals"] = values[:, column : column + 3].copy()
            column += 3
        if colors and width >= column + 3:
            attributes["colors"] = values[:, column : min(column + 4, width)].copy()
        points = np.ascontiguousarray(values[:, :3])
    else:
        points = to_numbers([t for row in vertex_rows for t in row[:3]], path, "vertex coordinates").reshape(-1, 3)

    face_rows = body[n_vertices : n_vertices + n_faces]
    sizes = to_numbers([row[0] for row in face_rows], path, "face sizes", dtype=np.int64)
    if np.any(sizes < 0) or any(len(row) < 1 + n for row, n in zip(face_rows, sizes)):
        bad = next(k for k, (row, n) in enumerate(zip(face_rows, sizes)) if n < 0 or len(row) < 1 + n)
        raise file_error(path, f"OFF face {bad + 1} declares {sizes[bad]} vertices but lists {len(face_rows[bad]) - 1}")
    flat = to_numbers([t for row, n in zip(face_rows, sizes) for t in row[1 : 1 + n]], path, "face indices", np.int64)
    faces = fan(flat, sizes, path) if n_faces else None
    return Parsed(points, faces, attributes)


def write_off(path, points, faces=None) -> None:
    """Write an ASCII OFF: ``OFF``, the counts, ``x y z`` rows (shortest repr: the same
    float64 read back) and ``3 a b c`` rows (0-based), every vertex kept in order. Atomic.

    Raises
    ------
    ValueError, TypeError
        Points not (n, 3) finite numbers, faces not (f, 3) integers in ``[0, n)``.
    InputError
        The target cannot be written.
    """
    points = as_points(points)
    faces = np.empty((0, 3), dtype=np.int64) if faces is None else as_faces(faces, len(points))
    with atomic_open(os.fspath(path)) as handle:
        handle.write(f"OFF\n{len(points)} {len(faces)} 0\n".encode("ascii"))
        write_rows(handle, points, " ")
        if len(faces):
            write_int_rows(handle, faces, "3 ")

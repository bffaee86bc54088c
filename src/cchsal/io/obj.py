"""Wavefront OBJ: ``v`` and ``f`` lines, the file"s vertex list kept as it is."""

from __future__ import annotations

import os
import re

import numpy as np

from cchsal._validate import as_faces, as_points
from cchsal.io._common import Parsed, fan, file_error, read_text, to_numbers, tokens_per_line
from cchsal.io.atomic import atomic_open
from cchsal.io.columns import write_int_rows, write_rows

__all__ = ["read_obj", "write_obj"]


_OBJ_VERTEX = re.compile(rb"^[ \t]*v[ \t]+([^\r\n]*)", re.MULTILINE)
_OBJ_FACE = re.compile(rb"^[ \t]*f[ \t]+([^\r\n]*)", re.MULTILINE)
_OBJ_COMMENT = re.compile(rb"#[^\r\n]*")
_OBJ_SLASH_PART = re.compile(rb"/\S*")


def read_obj(path: str) -> Parsed:
    """Wavefront OBJ: ``v`` and ``f`` lines only; everything else (vt, vn, groups) is ignored.

    Parsed with regular expressions and NumPy over the whole text rather than a Python loop
    per line (the bunny's 2.4 MB take about 0.1 s on an idle core).
    """
    data = read_text(path)
    if b"\\\n" in data or b"\\\r\n" in data:  # line continuations
        data = data.replace(b"\\\r\n", b" ").replace(b"\\\n", b" ")
    if b"#" in data:
        data = _OBJ_COMMENT.sub(b"", data)
    vertex_bodies = _OBJ_VERTEX.findall(data)
    face_bodies = _OBJ_FACE.findall(data)

    lengths = tokens_per_line(vertex_bodies)
    attributes = {}
    if len(lengths) and lengths.min() < 3:
        bad = int(np.argmax(lengths < 3))
        raise file_error(path, f"vertex {bad + 1} has {lengths[bad]} coordinates; expected x y z")
    if len(lengths) and np.all(lengths == lengths[0]):
        values = to_numbers(b" ".join(vertex_bodies).split(), path, "vertex coordinates")
        values = values.reshape(len(lengths), lengths[0])
        if lengths[0] == 6:  # v x y z r g b, the common vertex-color extension
            attributes["colors"] = values[:, 3:6].copy()
        points = np.ascontiguousarray(values[:, :3])
    else:
        tokens = [t for body in vertex_bodies for t in body.split()[:3]]
        points = to_numbers(tokens, path, "vertex coordinates").reshape(-1, 3)

    faces = None
    if face_bodies:
        joined = b" ".join(face_bodies)
        face_rows = face_bodies
        if b"/" in joined:  # keep the vertex index of a/b/c, a//c, a/b
            face_rows = [_OBJ_SLASH_PART.sub(b"", body) for body in face_bodies]
            joined = b" ".join(face_rows)
        face_lengths = tokens_per_line(face_rows)
        indices = to_numbers(joined.split(), path, "face indices", dtype=np.int64)
        if np.any(indices < 0):
            # A negative index counts back from the last vertex defined before the face.
            face_starts = [m.start() for m in _OBJ_FACE.finditer(data)]
            vertex_starts = np.array([m.start() for m in _OBJ_VERTEX.finditer(data)], dtype=np.int64)
            defined = np.searchsorted(vertex_starts, np.array(face_starts, dtype=np.int64))
            defined_per_index = np.repeat(defined, face_lengths)
            indices = np.where(indices < 0, indices + defined_per_index, indices - 1)
        else:
            indices = indices - 1  # 1-based; an index 0 becomes -1 and fails the range check
        faces = fan(indices, face_lengths, path)
    return Parsed(points, faces, attributes)


def write_obj(path, points, faces=None) -> None:
    """Write a Wavefront OBJ: ``v x y z`` (shortest repr: reads back to the same float64)
    and ``f a b c`` (1-based), every vertex kept in order (unreferenced ones too). Atomic.

    Raises
    ------
    ValueError, TypeError
        Points not (n, 3) finite numbers, faces not (f, 3) integers in ``[0, n)``.
    InputError
        The target cannot be written (as :func:`cchsal.io.atomic_open`).
    """
    points = as_points(points)
    faces = None if faces is None else as_faces(faces, len(points))
    with atomic_open(os.fspath(path)) as handle:
        handle.write(b"# written by cchsal\n")
        write_rows(handle, points, " ", prefix="v ")
        if faces is not None and len(faces):
            write_int_rows(handle, faces + 1, "f ")

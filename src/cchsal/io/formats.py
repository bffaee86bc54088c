"""Reading and writing by file suffix: :func:`read` and :func:`write` over the format modules."""

from __future__ import annotations

import os
import re
from typing import Callable

import numpy as np

from cchsal._validate import as_points, as_values, check_magnitude, one_of
from cchsal.io._common import Parsed, check_input_file, file_error, suffix_of
from cchsal.io.atomic import atomic_open
from cchsal.io.columns import read_columns, write_rows
from cchsal.io.las import read_las, write_las
from cchsal.io.npy import read_npy
from cchsal.io.obj import read_obj, write_obj
from cchsal.io.off import read_off, write_off
from cchsal.io.ply import read_ply, write_ply
from cchsal.io.stl import read_stl, write_stl
from cchsal.io.surface import Surface

__all__ = ["MESH_SUFFIXES", "READ_SUFFIXES", "WRITE_SUFFIXES", "read", "write"]


_READERS: dict[str, Callable[[str], Parsed]] = {
    ".obj": read_obj,
    ".ply": read_ply,
    ".off": read_off,
    ".stl": read_stl,
    ".xyz": read_columns,
    ".pts": read_columns,
    ".txt": read_columns,
    ".csv": read_columns,
    ".npy": read_npy,
    ".las": read_las,
    ".laz": read_las,
}
#: File suffixes :func:`read` understands.
READ_SUFFIXES = tuple(_READERS)


def read(path, *, kind: str = "auto") -> Surface:
    """Read a mesh or point cloud, keeping the file's vertex list as it is.

    Parameters
    ----------
    path : str or os.PathLike
        A file with one of the suffixes in :data:`READ_SUFFIXES`.
    kind : {"auto", "mesh", "points"}
        ``"auto"`` returns what the file holds; ``"points"`` drops any faces; ``"mesh"``
        requires faces.

    Returns
    -------
    Surface
        ``points`` (n, 3) float64 in the file's vertex order, unreferenced vertices
        included (STL: merged corners); ``faces`` (f, 3) int64 or None; ``attributes``.

    Raises
    ------
    InputError
        For a missing, empty, truncated or malformed file, an unsupported suffix,
        non-finite coordinates, no points, faces indexing vertices that do not exist,
        ``kind="mesh"`` on a file without faces, or LAS/LAZ without laspy installed.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from cchsal.io import read, write_ply
    >>> folder = tempfile.mkdtemp()
    >>> points = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [5, 5, 5]])
    >>> write_ply(os.path.join(folder, "t.ply"), points, [[0, 2, 1], [0, 1, 3]], quality=np.arange(5.0))
    >>> surface = read(os.path.join(folder, "t.ply"))
    >>> surface.points.shape, surface.faces.shape  # vertex 4 is unreferenced and kept
    ((5, 3), (2, 3))
    >>> surface.attributes["quality"]
    array([0., 1., 2., 3., 4.], dtype=float32)
    """
    one_of(kind, "kind", ("auto", "mesh", "points"))
    path = os.fspath(path)
    suffix = suffix_of(path)
    check_input_file(path, allow_empty=True)
    if suffix not in _READERS:
        raise file_error(
            path,
            f"unsupported file extension {suffix or '(none)'!r}; supported: {', '.join(READ_SUFFIXES)}",
        )
    check_input_file(path)
    try:
        parsed = _READERS[suffix](path)
    except OSError as exc:
        raise file_error(path, f"cannot read the file ({exc.strerror or exc})") from exc

    points = parsed.points
    noun = "vertices" if parsed.faces is not None else "points"
    if len(points) == 0:
        raise file_error(path, f"the file holds no {noun}")
    bad = int((~np.isfinite(points)).any(axis=1).sum())
    if bad:
        counted = f"{bad} {noun} have" if bad > 1 else f"1 {'vertex' if noun == 'vertices' else 'point'} has"
        raise file_error(path, f"{counted} NaN or infinite coordinates")
    try:
        check_magnitude(points, noun)
    except ValueError as exc:
        raise file_error(path, str(exc)) from None
    faces = parsed.faces
    if faces is not None:
        outside = (faces < 0) | (faces >= len(points))
        if outside.any():
            n_bad = int(outside.any(axis=1).sum())
            raise file_error(
                path,
                f"{n_bad} face(s) refer to vertices that do not exist (the file has {len(points)} vertices)",
            )
        if len(faces) == 0:
            faces = None
    if kind == "points":
        faces = None
    elif kind == "mesh" and faces is None:
        raise file_error(path, "the file holds no faces, but a mesh is needed")
    return Surface(points, faces, parsed.attributes, path, parsed.source)


#: File suffixes :func:`write` writes with per-point values (``quality``).
WRITE_SUFFIXES = (".ply", ".npy", ".csv", ".xyz", ".txt", ".pts", ".las", ".laz")
#: The mesh formats :func:`read` reads and :func:`write` writes (faces kept): a mesh command
#: writes what it reads. Only PLY holds per-vertex values too.
MESH_SUFFIXES = (".ply", ".obj", ".off", ".stl")
_MESH_WRITERS = {".obj": write_obj, ".off": write_off, ".stl": write_stl}


def write(
    path,
    surface_or_points,
    faces=None,
    *,
    quality=None,
    name: str = "saliency",
    cmap="jet",
    binary: bool = True,
    template=None,
) -> None:
    """Write a surface and optionally one value per point, in the format of the suffix.

    Parameters
    ----------
    path : str or os.PathLike
        ``.ply``: :func:`write_ply` (faces kept, ``quality`` plus colors, the surface's
        attributes kept except colors and any old ``quality`` when a new one is given);
        ``.las``/``.laz``: :func:`write_las` with ``quality`` as the extra dimension ``name``,
        keeping the header and records of a surface read from LAS; ``.npy``: an (n, 3) or
        (n, 4) float64 array, quality as the 4th column; ``.csv``: header ``x,y,z[,name]``
        and comma-separated rows; ``.xyz``/``.txt``: space-separated rows, quality as the
        4th column; ``.pts``: the same after a count line; ``.obj``/``.off``/``.stl``: the
        mesh alone (:func:`cchsal.io.obj.write_obj`, ``write_off``, ``write_stl``: no
        ``quality``; STL rounds to float32 and drops vertices no face uses). PLY keeps
        faces and attributes (LAS keeps what its template holds). For the values alone, use
        :func:`write_scalar`.
    surface_or_points : Surface or (n, 3) float
    faces : (f, 3) int or None
        Faces for plain points; for a Surface, replaces its faces when given.
    quality : (n,) float or None
    name : str
        Name of the quality column (CSV) or LAS extra dimension.
    cmap, binary
        As in :func:`write_ply`.
    template : laspy.LasData, optional
        As in :func:`write_las`; defaults to the LasData a Surface was read from.

    Raises
    ------
    cchsal.InputError
        An unsupported suffix.
    ValueError
        Points not (n, 3) or not finite, faces out of range, ``quality`` not one finite
        value per point, a CSV ``name`` with commas or newlines (and what
        :func:`write_ply` / :func:`write_las` refuse).
    ImportError
        ``.las``/``.laz`` without laspy (``pip install 'cchsal[las]'``).
    OSError
        The folder does not exist or cannot be written; the target is then untouched
        (the write is atomic).
    """
    path = os.fspath(path)
    suffix = suffix_of(path)
    if suffix not in WRITE_SUFFIXES + MESH_SUFFIXES:
        raise file_error(
            path, f"unsupported extension {suffix or '(none)'!r} for writing; supported: "
            f"{', '.join(dict.fromkeys(WRITE_SUFFIXES + MESH_SUFFIXES))}"
        )  # fmt: skip
    attributes = {}
    if isinstance(surface_or_points, Surface):
        points = surface_or_points.points
        faces = surface_or_points.faces if faces is None else faces
        attributes = dict(surface_or_points.attributes)
        if template is None and surface_or_points.source is not None and suffix in (".las", ".laz"):
            template = surface_or_points.source
    else:
        points = surface_or_points
    points = as_points(points)
    quality = None if quality is None else as_values(quality, len(points), "quality")
    if suffix == ".csv" and not re.fullmatch(r"[^,\r\n]+", name):
        raise ValueError(f"name must be a CSV header without commas or newlines; got {name!r}")

    if suffix in _MESH_WRITERS:
        if quality is not None:
            raise ValueError(f"{suffix[1:].upper()} holds no per-vertex values; write the values to .ply, .npy or .csv")
        _MESH_WRITERS[suffix](path, points, faces)
    elif suffix == ".ply":
        if quality is not None:
            replaced = {"quality", "colors"} | ({"red", "green", "blue", "alpha"} if cmap is not None else set())
            attributes = {k: v for k, v in attributes.items() if k not in replaced}
        write_ply(path, points, faces, quality=quality, cmap=cmap, attributes=attributes, binary=binary)
    elif suffix in (".las", ".laz"):
        write_las(path, points, extra=None if quality is None else {name: quality}, template=template)
    else:
        table = points if quality is None else np.column_stack([points, quality])
        with atomic_open(path) as handle:
            if suffix == ".npy":
                np.save(handle, table)
            elif suffix == ".csv":
                write_rows(handle, table, ",", header="x,y,z" + ("" if quality is None else f",{name}"))
            else:
                write_rows(handle, table, " ", header=str(len(table)) if suffix == ".pts" else None)

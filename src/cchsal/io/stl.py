"""STL, ASCII and binary, corners merged into shared vertices."""

from __future__ import annotations

import os
import re
import struct
import warnings

import numpy as np

from cchsal._validate import as_faces, as_points
from cchsal.io._common import Parsed, file_error, read_bytes, to_numbers, without_bom
from cchsal.io.atomic import atomic_open

__all__ = ["read_stl", "write_stl"]


_STL_VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")
_STL_ENDFACET = re.compile(rb"^[ \t]*endfacet\b", re.MULTILINE)
_STL_FACET = re.compile(rb"^[ \t]*facet\b", re.MULTILINE)
# the last line of a complete file: "endsolid" (its name may be cut, the mesh is whole)
_STL_END = re.compile(rb"(^|[\r\n])[ \t]*endsolid\b[^\r\n]*$")


def _check_ascii_structure(path: str, data: bytes, n_facets: int) -> None:
    """Refuse an ASCII STL cut short: every facet closed by ``endfacet``, ``endsolid`` last.

    Without this a file cut between two facets reads as a smaller mesh (and one cut inside
    a facet's vertex lines, when the count happens to be a multiple of 3, as a wrong one).
    """
    opened, closed = len(_STL_FACET.findall(data)), len(_STL_ENDFACET.findall(data))
    if opened != closed or closed != n_facets:
        raise file_error(
            path, f"truncated or malformed ASCII STL: {opened} 'facet' lines, {closed} 'endfacet' lines and "
            f"{3 * n_facets} vertex lines (3 per facet)"
        )  # fmt: skip
    if not _STL_END.search(data.rstrip(b" \t\r\n\0\x1a")):
        raise file_error(path, "truncated ASCII STL: the file does not end with an 'endsolid' line")


def read_stl(path: str) -> Parsed:
    """STL, ASCII or binary; the corners of the facets are merged into shared vertices.

    STL stores three corners per facet and no shared vertices, so there is no vertex list
    in the file to align with: corners with identical coordinates become one vertex, in
    order of first appearance, and per-vertex results refer to those merged vertices.
    """
    data = read_bytes(path)
    binary_size = 84 + 50 * int(np.frombuffer(data, "<u4", 1, 80)[0]) if len(data) >= 84 else -1
    if len(data) == binary_size:
        corners = np.frombuffer(data, _RECORD, offset=84)["corners"].reshape(-1, 3).astype(np.float64)
    elif without_bom(path, data).lstrip()[:5].lower() == b"solid" and b"facet" in data:
        found = _STL_VERTEX.findall(data)
        if len(found) % 3:
            raise file_error(path, f"ASCII STL has {len(found)} vertex lines, not a multiple of 3")
        _check_ascii_structure(path, data, len(found) // 3)
        corners = to_numbers([t for row in found for t in row], path, "vertex coordinates").reshape(-1, 3)
    elif len(data) >= 84:
        declared = int(np.frombuffer(data, "<u4", 1, 80)[0])
        raise file_error(
            path,
            f"truncated or malformed binary STL: the header declares {declared} triangles "
            f"({binary_size} bytes) but the file has {len(data)} bytes",
        )
    else:
        raise file_error(path, f"not an STL file ({len(data)} bytes, neither ASCII 'solid' nor a binary header)")
    if len(corners) == 0:
        return Parsed(corners, None)
    unique, first_seen, inverse = np.unique(corners, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first_seen, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return Parsed(np.ascontiguousarray(unique[order]), rank[inverse.reshape(-1)].reshape(-1, 3))


#: write_stl warns when float32's rounding of the coordinates exceeds this share of the
#: median edge length (far from the origin, where float32 keeps too few digits).
STL_ROUNDING_SHARE = 1e-3
_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])


def write_stl(path, points, faces) -> None:
    """Write a binary STL: one record per face, its unit normal and three corners in float32.

    STL has no shared vertices: reading the file back merges equal corners, so vertices
    no face uses are not in it, and coordinates are rounded to float32 (what every STL
    holds). Atomic.

    Raises
    ------
    ValueError, TypeError
        Points not (n, 3) finite numbers, faces missing or not (f, 3) integers in ``[0, n)``,
        coordinates beyond float32's range.
    InputError
        The target cannot be written.
    """
    points = as_points(points)
    if faces is None or len(faces) == 0:
        raise ValueError("STL holds triangles only: give faces (write a point cloud as .ply, .xyz or .npy)")
    faces = as_faces(faces, len(points))
    if np.abs(points).max() > np.finfo(np.float32).max:
        raise ValueError("points beyond float32's range (3.4e38) cannot be written as STL; write .ply")
    corners = points[faces]
    edges = np.linalg.norm(corners[:, 1] - corners[:, 0], axis=1)
    edges = edges[edges > 0]
    resolution = float(np.spacing(np.float32(np.abs(corners).max()))) if corners.size else 0.0
    if edges.size and resolution > STL_ROUNDING_SHARE * float(np.median(edges)):
        # a georeferenced mesh (coordinates of 1e5-1e7): float32 keeps 7 digits only
        warnings.warn(
            f"{os.fspath(path)}: STL holds float32, whose resolution at coordinates up to "
            f"{np.abs(corners).max():.3g} is {resolution:.3g}, {resolution / np.median(edges):.1%} of the median "
            "edge: the written mesh is distorted; write .ply (float64) or move the mesh near the origin",
            UserWarning,
            stacklevel=2,
        )
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    records = np.zeros(len(faces), dtype=_RECORD)
    records["normal"], records["corners"] = normal, corners
    with atomic_open(os.fspath(path)) as handle:
        handle.write(b"binary STL written by cchsal".ljust(80, b" ") + struct.pack("<I", len(faces)))
        handle.write(records.tobytes())

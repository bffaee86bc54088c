"""STL, ASCII and binary, corners merged into shared vertices."""

from __future__ import annotations

import re

import numpy as np

from cchsal.io._common import Parsed, file_error, read_bytes, to_numbers, without_bom

__all__ = ["read_stl"]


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
        record = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
        corners = np.frombuffer(data, record, offset=84)["corners"].reshape(-1, 3).astype(np.float64)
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

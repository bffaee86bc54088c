"""PLY, ASCII and binary: reading (faces, tristrips, every vertex property), writing, memory mapping."""

from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass

import numpy as np

from cchsal._validate import as_faces, as_points, as_values
from cchsal.colors import value_colors
from cchsal.io._common import UTF8_BOM, Parsed, fan, file_error, read_bytes, to_numbers, tokens_per_line
from cchsal.io.atomic import atomic_open

__all__ = ["read_ply", "write_ply", "map_ply_vertices"]


def _strips_to_triangles(flat: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Triangles of triangle strips, ``-1`` marking a restart.

    Within a run (between restarts) triangle ``i`` is ``(s[i], s[i+1], s[i+2])`` for even
    ``i`` and ``(s[i+1], s[i], s[i+2])`` for odd ``i``, so that all triangles keep the
    winding of the first; the parity restarts with each run, as in VCG's (MeshLab's) and
    the Stanford ``plystrip`` reader. Triangles repeating a vertex are the strip's
    stitching, not surface, and are dropped.
    """
    flat = np.asarray(flat, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    if len(flat) == 0:
        return np.empty((0, 3), dtype=np.int64)
    # One sequence with a restart between consecutive strips.
    sequence = np.insert(flat, np.cumsum(lengths)[:-1], -1) if len(lengths) > 1 else flat
    position = np.arange(len(sequence))
    restart = sequence == -1
    last_restart = np.maximum.accumulate(np.where(restart, position, -1))
    run_start = last_restart + 1
    if len(sequence) < 3:
        return np.empty((0, 3), dtype=np.int64)
    i = position[: len(sequence) - 2]
    a, b, c = sequence[i], sequence[i + 1], sequence[i + 2]
    valid = (a != -1) & (b != -1) & (c != -1)
    odd = ((i - run_start[i]) % 2) == 1
    first = np.where(odd, b, a)
    second = np.where(odd, a, b)
    triangles = np.stack([first, second, c], axis=1)[valid]
    keep = (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2]) & (
        triangles[:, 0] != triangles[:, 2]
    )
    return triangles[keep]


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


@dataclass
class _PlyProperty:
    name: str
    type: str  # numpy code without byte order, e.g. "f4"
    count_type: str | None = None  # set for list properties


@dataclass
class _PlyElement:
    name: str
    count: int
    properties: list


@dataclass
class _PlyHeader:
    format: str  # "ascii", "binary_little_endian" or "binary_big_endian"
    elements: list
    body_offset: int

    @property
    def byte_order(self) -> str:
        return ">" if self.format == "binary_big_endian" else "<"


def _ply_header(path: str, data: bytes) -> _PlyHeader:
    if not data.startswith(b"ply"):
        raise file_error(path, "not a PLY file (the first line is not 'ply')")
    end = re.search(rb"[\r\n]end_header[ \t]*(\r\n|\n|\r|$)", data)
    if end is None:
        raise file_error(path, "malformed PLY header: no 'end_header' line")
    lines = data[: end.start()].decode("ascii", "replace").splitlines()
    file_format = None
    elements: list[_PlyElement] = []
    for number, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue

        def bad(why, number=number, line=line):
            return file_error(path, f"malformed PLY header line {number} {line.strip()!r}: {why}")

        if words[0] == "format":
            if len(words) != 3 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise bad("expected 'format ascii|binary_little_endian|binary_big_endian 1.0'")
            file_format = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise bad("expected 'element <name> <count>'")
            elements.append(_PlyElement(words[1], int(words[2]), []))
        elif words[0] == "property":
            if not elements:
                raise bad("property before any element")
            if len(words) == 3 and words[1] in _PLY_TYPES:
                prop = _PlyProperty(words[2], _PLY_TYPES[words[1]])
            elif len(words) == 5 and words[1] == "list" and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES:
                if _PLY_TYPES[words[2]][0] == "f":
                    raise bad("a list count must have an integer type")
                prop = _PlyProperty(words[4], _PLY_TYPES[words[3]], _PLY_TYPES[words[2]])
            else:
                raise bad("expected 'property <type> <name>' or 'property list <type> <type> <name>'")
            if any(p.name == prop.name for p in elements[-1].properties):
                raise bad(f"property {prop.name!r} appears twice")
            elements[-1].properties.append(prop)
        else:
            raise bad(f"unknown keyword {words[0]!r}")
    if file_format is None:
        raise file_error(path, "malformed PLY header: no 'format' line")
    return _PlyHeader(file_format, elements, end.end())


def _ply_binary_element(path, data, offset, element, order):
    """Read one element of a binary PLY; return ({name: array or (flat, lengths)}, new offset)."""
    props = element.properties
    if element.count == 0:
        return _ply_empty_element(element), offset
    if all(p.count_type is None for p in props):
        dtype = np.dtype([(p.name, order + p.type) for p in props])
        return _ply_fixed_rows(path, data, offset, element, dtype, {})
    # Fast path: assume every row has the list lengths of the first row (all triangles),
    # read the block with one structured dtype, then verify the assumption.
    lengths = {}
    cursor = offset
    for p in props:
        if p.count_type is None:
            cursor += np.dtype(p.type).itemsize
            continue
        size = np.dtype(p.count_type).itemsize
        if cursor + size > len(data):
            raise _truncated(path, element, len(data) - offset)
        lengths[p.name] = int(np.frombuffer(data, order + p.count_type, 1, cursor)[0])
        if lengths[p.name] < 0:
            raise _negative_count(path, element, 1, p, lengths[p.name])
        cursor += size + lengths[p.name] * np.dtype(p.type).itemsize
    if cursor > len(data):  # not even the first row fits (or its count is garbage)
        raise _truncated(path, element, len(data) - offset)
    fields = []
    for p in props:
        if p.count_type is None:
            fields.append((p.name, order + p.type))
        else:
            fields.append((p.name + "\0count", order + p.count_type))
            fields.append((p.name, order + p.type, (lengths[p.name],)))
    dtype = np.dtype(fields)
    if offset + element.count * dtype.itemsize <= len(data):
        block = np.frombuffer(data, dtype, element.count, offset)
        if all(np.all(block[name + "\0count"] == n) for name, n in lengths.items()):
            return _ply_fixed_rows(path, data, offset, element, dtype, lengths)
    return _ply_binary_walk(path, data, offset, element, order)


def _ply_empty_element(element):
    return {
        p.name: np.empty(0, dtype=p.type) if p.count_type is None else (np.empty(0, p.type), np.empty(0, np.int64))
        for p in element.properties
    }


def _native(array: np.ndarray) -> np.ndarray:
    """A contiguous copy in native byte order (big-endian files give '>f4' views)."""
    return np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("="))


def _ply_fixed_rows(path, data, offset, element, dtype, lengths):
    size = element.count * dtype.itemsize
    if offset + size > len(data):
        raise _truncated(path, element, len(data) - offset, size)
    block = np.frombuffer(data, dtype, element.count, offset)
    values = {}
    for p in element.properties:
        if p.count_type is None:
            values[p.name] = _native(block[p.name])
        else:
            n = lengths[p.name]
            values[p.name] = (_native(block[p.name]).reshape(-1), np.full(element.count, n, dtype=np.int64))
    return values, offset + size


def _ply_binary_walk(path, data, offset, element, order):
    """Row-by-row reading for elements whose lists vary in length (mixed polygons, strips)."""
    scalars = {p.name: [] for p in element.properties if p.count_type is None}
    lists = {p.name: ([], []) for p in element.properties if p.count_type is not None}
    codes = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}
    cursor = offset
    end = len(data)
    try:
        for row in range(element.count):
            for p in element.properties:
                if p.count_type is None:
                    (value,) = struct.unpack_from(order + codes[p.type], data, cursor)
                    cursor += np.dtype(p.type).itemsize
                    scalars[p.name].append(value)
                else:
                    (n,) = struct.unpack_from(order + codes[p.count_type], data, cursor)
                    cursor += np.dtype(p.count_type).itemsize
                    item = np.dtype(order + p.type)
                    if n < 0:
                        raise _negative_count(path, element, row + 1, p, n)
                    if cursor + n * item.itemsize > end:
                        raise struct.error("short")
                    lists[p.name][0].append(_native(np.frombuffer(data, item, n, cursor)))
                    lists[p.name][1].append(n)
                    cursor += n * item.itemsize
    except struct.error:
        raise _truncated(path, element, end - offset) from None
    values = {}
    for p in element.properties:
        if p.count_type is None:
            values[p.name] = np.array(scalars[p.name], dtype=p.type)
        else:
            chunks, counts = lists[p.name]
            flat = np.concatenate(chunks) if chunks else np.empty(0, dtype=p.type)
            values[p.name] = (flat, np.array(counts, dtype=np.int64))
    return values, cursor


def _negative_count(path, element, row, prop, n):
    return file_error(path, f"corrupt PLY: {element.name} {row} gives its list {prop.name!r} the count {n}; a count is >= 0")


def _truncated(path, element, available, needed=None):
    declared = f"{element.count} {element.name} elements"
    if needed is not None:
        return file_error(
            path, f"truncated PLY: the header declares {declared} ({needed} bytes) but only {available} bytes remain"
        )
    return file_error(path, f"truncated PLY: the data end inside the {declared} the header declares")


def _ply_ascii_elements(path, data, header, wanted):
    """Read the ASCII body: every token is a number; rows are read from the token stream."""
    body = data[header.body_offset :]
    numbers = to_numbers(body.split(), path, "the PLY body")
    _ply_ascii_check_rows(path, body, numbers, header.elements)
    cursor = 0
    result = {}
    for element in header.elements[: wanted + 1]:
        props = element.properties
        values = {}
        if all(p.count_type is None for p in props) or element.count == 0:
            width = len(props)
            needed = element.count * width
            if cursor + needed > len(numbers):
                raise file_error(
                    path,
                    f"truncated PLY: the header declares {element.count} {element.name} elements "
                    f"({needed} values) but the body ends early",
                )
            block = numbers[cursor : cursor + needed].reshape(element.count, width)
            for k, p in enumerate(props):
                values[p.name] = _ascii_typed(path, element, p, block[:, k])
            cursor += needed
        else:
            values, cursor = _ply_ascii_list_element(path, numbers, cursor, element)
        result[element.name] = values
    if wanted == len(header.elements) - 1 and cursor < len(numbers):
        raise _beyond(path, header.elements[-1], f"{len(numbers) - cursor} more values")
    return result


def _beyond(path, element, what):
    """A count below what the file holds: the rows past it would be dropped in silence."""
    return file_error(path, f"corrupt PLY: the header declares {element.count} {element.name} elements, "
                      f"but {what} follow them")  # fmt: skip


def _ply_ascii_check_rows(path, body, numbers, elements):
    """One row per line, as every writer does it: check each line holds what the header says.

    The values are read as one token stream; a row with a value too many or too few would
    shift every later row and surface far away ("face 1 has 0 vertices"). When the body has
    one line per element row, each line is checked against its element and the first
    wrong line is named.
    """
    lines = [line for line in body.splitlines() if line.strip()]
    if len(lines) != sum(e.count for e in elements):
        return
    widths = tokens_per_line(lines)
    starts = np.concatenate([[0], np.cumsum(widths)[:-1]])
    first_line = 0
    for element in elements:
        rows = slice(first_line, first_line + element.count)
        props = element.properties
        scalars = [p for p in props if p.count_type is None]
        lists = [p for p in props if p.count_type is not None]
        if not lists:
            expected = np.full(element.count, len(props))
            shape = f"{len(props)} values ({' '.join(p.name for p in props)})"
        elif len(lists) == 1 and props[0] is lists[0]:
            # list first (faces): the row's own count says how many values follow it
            counts = numbers[starts[rows]] if element.count else np.zeros(0)
            impossible = np.flatnonzero(~((counts >= 0) & (counts == np.floor(counts))))
            if len(impossible):
                k = int(impossible[0])
                _ascii_count(path, element, k + 1, lists[0], counts[k])
            expected = 1 + counts + len(scalars)
            shape = "1 + its list count" + (f" + {len(scalars)}" if scalars else "") + " values"
        else:
            first_line += element.count
            continue
        wrong = np.flatnonzero(widths[rows] != expected)
        if len(wrong):
            k = int(wrong[0])
            if first_line + k == len(lines) - 1 and not body.rstrip(b" \t").endswith((b"\n", b"\r")):
                raise file_error(path, f"truncated PLY: the data end inside the {element.count} {element.name} elements")
            raise file_error(
                path,
                f"PLY {element.name} {k + 1} has {widths[first_line + k]} values on its line; "
                f"the header declares {shape}",
            )
        first_line += element.count


def _ply_ascii_list_element(path, numbers, cursor, element):
    def short():
        return file_error(path, f"truncated PLY: the body ends inside the {element.count} {element.name} elements")

    # Fast path: every row shaped like the first one.
    layout = []  # (property, column, length)
    column = 0
    probe = cursor
    for p in element.properties:
        if p.count_type is None:
            layout.append((p, column, None))
            column += 1
            probe += 1
        else:
            if probe >= len(numbers):
                raise short()
            n = _ascii_count(path, element, 1, p, numbers[probe])
            layout.append((p, column, n))
            column += 1 + n
            probe += 1 + n
    width = column
    needed = element.count * width
    if cursor + needed <= len(numbers):
        block = numbers[cursor : cursor + needed].reshape(element.count, width)
        if all(n is None or np.all(block[:, col] == n) for _, col, n in layout):
            values = {}
            for p, col, n in layout:
                if n is None:
                    values[p.name] = _ascii_typed(path, element, p, block[:, col])
                else:
                    values[p.name] = (
                        _ascii_typed(path, element, p, block[:, col + 1 : col + 1 + n].reshape(-1)),
                        np.full(element.count, n, dtype=np.int64),
                    )
            return values, cursor + needed
    # Row-by-row.
    scalars = {p.name: [] for p in element.properties if p.count_type is None}
    lists = {p.name: ([], []) for p in element.properties if p.count_type is not None}
    for row in range(element.count):
        for p in element.properties:
            if cursor >= len(numbers):
                raise short()
            if p.count_type is None:
                scalars[p.name].append(numbers[cursor])
                cursor += 1
            else:
                n = _ascii_count(path, element, row + 1, p, numbers[cursor])
                if cursor + 1 + n > len(numbers):
                    raise short()
                lists[p.name][0].append(numbers[cursor + 1 : cursor + 1 + n])
                lists[p.name][1].append(n)
                cursor += 1 + n
    values = {}
    for p in element.properties:
        if p.count_type is None:
            values[p.name] = _ascii_typed(path, element, p, np.array(scalars[p.name], dtype=np.float64))
        else:
            chunks, counts = lists[p.name]
            flat = _ascii_typed(path, element, p, np.concatenate(chunks)) if chunks else np.empty(0, dtype=p.type)
            values[p.name] = (flat, np.array(counts, dtype=np.int64))
    return values, cursor


def _ascii_count(path, element, row, prop, value) -> int:
    """A list count of an ASCII PLY row: a whole number >= 0, else the file is refused."""
    if not (np.isfinite(value) and value == np.floor(value)):
        raise file_error(path, f"corrupt PLY: {element.name} {row} gives its list {prop.name!r} the count {value:g}; "
                         "a count is a whole number")  # fmt: skip
    if value < 0:
        raise _negative_count(path, element, row, prop, int(value))
    return int(value)


def _ascii_typed(path, element, prop, values: np.ndarray) -> np.ndarray:
    """ASCII values in the property's type; an integer property must hold integers that fit it.

    A cast alone would turn ``1.5`` into 1 and ``300`` in a uchar into 44: another file.
    """
    dtype = np.dtype(prop.type)
    if dtype.kind in "iu" and len(values):
        info = np.iinfo(dtype)
        bad = ~(np.isfinite(values) & (values == np.floor(values)) & (values >= info.min) & (values <= info.max))
        if bad.any():
            value = values[np.flatnonzero(bad)[0]]
            raise file_error(path, f"PLY {element.name} property {prop.name!r} is {np.dtype(prop.type).name} but holds "
                             f"{value:g}" + (f" ({int(bad.sum())} such values)" if bad.sum() > 1 else ""))  # fmt: skip
    return values.astype(dtype)


def _ply_list(values: dict, names, path, element) -> tuple | None:
    for name in names:
        if name in values:
            if not isinstance(values[name], tuple):
                raise file_error(path, f"PLY {element} property {name!r} is not a list")
            return values[name]
    return None


def read_ply(path: str) -> Parsed:
    data = read_bytes(path)
    if data.startswith(UTF8_BOM):
        data = data[len(UTF8_BOM) :]
    header = _ply_header(path, data)
    names = [e.name for e in header.elements]
    if "vertex" not in names:
        raise file_error(path, "PLY file has no 'vertex' element")
    wanted = max(names.index(n) for n in ("vertex", "face", "tristrips") if n in names)
    if header.format == "ascii":
        elements = _ply_ascii_elements(path, data, header, wanted)
    else:
        elements = {}
        offset = header.body_offset
        for element in header.elements[: wanted + 1]:
            elements[element.name], offset = _ply_binary_element(path, data, offset, element, header.byte_order)
        if wanted == len(header.elements) - 1 and data[offset:].strip(b" \t\r\n\0"):
            raise _beyond(path, header.elements[-1], f"{len(data) - offset} more bytes")

    vertex = elements["vertex"]
    missing = [c for c in "xyz" if c not in vertex]
    if missing or any(isinstance(vertex[c], tuple) for c in "xyz"):
        raise file_error(path, "PLY vertex element lacks scalar x, y, z properties")
    points = np.column_stack([vertex[c].astype(np.float64) for c in "xyz"])
    attributes = {}
    used = {"x", "y", "z"}
    if all(c in vertex for c in ("nx", "ny", "nz")):
        attributes["normals"] = np.column_stack([vertex[c] for c in ("nx", "ny", "nz")])
        used |= {"nx", "ny", "nz"}
    if all(c in vertex for c in ("red", "green", "blue")):
        channels = ("red", "green", "blue", "alpha") if "alpha" in vertex else ("red", "green", "blue")
        attributes["colors"] = np.column_stack([vertex[c] for c in channels])
        used |= set(channels)
    for name, values in vertex.items():
        if name not in used and not isinstance(values, tuple):
            attributes[name] = np.ascontiguousarray(values)

    triangles = []
    if "face" in elements:
        lists = _ply_list(elements["face"], ("vertex_indices", "vertex_index"), path, "face")
        if lists is None:
            raise file_error(path, "PLY face element has no 'vertex_indices' (or 'vertex_index') list")
        triangles.append(fan(lists[0], lists[1], path))
    if "tristrips" in elements:
        lists = _ply_list(elements["tristrips"], ("vertex_indices", "vertex_index"), path, "tristrips")
        if lists is None:
            raise file_error(path, "PLY tristrips element has no 'vertex_indices' list")
        triangles.append(_strips_to_triangles(lists[0], lists[1]))
    faces = np.concatenate(triangles).astype(np.int64) if triangles else None
    return Parsed(points, faces, attributes)


_NUMPY_TO_PLY = {
    "i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort",
    "i4": "int", "u4": "uint", "f4": "float", "f8": "double",
}  # fmt: skip


def _ply_column(name: str, values: np.ndarray) -> tuple[str, np.ndarray]:
    """A vertex property as (PLY type name, 1-D array of a type PLY has)."""
    values = np.asarray(values)
    if values.dtype.kind == "b":
        values = values.astype(np.uint8)
    elif values.dtype.kind in "iu" and values.dtype.itemsize == 8:
        fits = values.size == 0 or (values.min() >= np.iinfo(np.int32).min and values.max() <= np.iinfo(np.int32).max)
        values = values.astype(np.int32 if fits else np.float64)
    elif values.dtype.kind == "f" and values.dtype.itemsize not in (4, 8):
        values = values.astype(np.float64)
    elif values.dtype.kind not in "iuf":
        raise TypeError(f"attribute {name!r} must be numeric; got dtype {values.dtype}")
    code = values.dtype.str[1:]
    return _NUMPY_TO_PLY[code], values


def _ply_vertex_columns(points, quality, colors, attributes) -> list:
    columns = [("x", "double", points[:, 0]), ("y", "double", points[:, 1]), ("z", "double", points[:, 2])]
    if quality is not None:
        columns.append(("quality", "float", quality.astype(np.float32)))
    if colors is not None:
        columns += [(c, "uchar", colors[:, k]) for k, c in enumerate(("red", "green", "blue"))]
    for name, values in (attributes or {}).items():
        values = np.asarray(values)
        if values.ndim not in (1, 2) or len(values) != len(points):
            n = len(points)
            raise ValueError(f"attribute {name!r} must have shape ({n},) or ({n}, c); got {values.shape}")
        if values.ndim == 1:
            names = [name]
            values = values[:, None]
        elif name == "normals" and values.shape[1] == 3:
            names = ["nx", "ny", "nz"]
        elif name == "colors" and values.shape[1] in (3, 4):
            names = ["red", "green", "blue", "alpha"][: values.shape[1]]
            if values.dtype.kind == "f":  # colors in [0, 1]
                values = np.round(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8)
        else:
            names = [f"{name}_{k}" for k in range(values.shape[1])]
        for k, column_name in enumerate(names):
            type_name, column = _ply_column(name, values[:, k])
            columns.append((column_name, type_name, column))
    taken = [c[0] for c in columns]
    duplicated = sorted({n for n in taken if taken.count(n) > 1})
    if duplicated:
        raise ValueError(
            f"PLY vertex properties would repeat {', '.join(duplicated)}; rename or drop those attributes"
        )
    bad = [n for n in taken if not re.fullmatch(r"\S+", n)]
    if bad:
        raise ValueError(f"PLY property names cannot contain whitespace; got {bad[0]!r}")
    return columns


def _ply_header_bytes(file_format, n_vertices, columns, n_faces) -> bytes:
    lines = ["ply", f"format {file_format} 1.0", "comment written by cchsal", f"element vertex {n_vertices}"]
    lines += [f"property {type_name} {name}" for name, type_name, _ in columns]
    if n_faces is not None:
        lines += [f"element face {n_faces}", "property list uchar int vertex_indices"]
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("ascii")


def _ply_body(handle, columns, faces, binary):
    """Write the vertex and face blocks (split out so a test can make it fail half-way)."""
    if binary:
        vertex = np.empty(len(columns[0][2]), dtype=[(n, "<" + _ply_numpy_code(t)) for n, t, _ in columns])
        for name, _, values in columns:
            vertex[name] = values
        handle.write(vertex.tobytes())
        if faces is not None:
            block = np.empty(len(faces), dtype=[("count", "u1"), ("indices", "<i4", (3,))])
            block["count"] = 3
            block["indices"] = faces
            handle.write(block.tobytes())
    else:
        formats = {"float": "%.9g", "double": "%.17g"}
        table = np.column_stack([values.astype(np.float64) for _, _, values in columns])
        np.savetxt(handle, table, fmt=[formats.get(t, "%d") for _, t, _ in columns], delimiter=" ")
        if faces is not None and len(faces):
            np.savetxt(handle, np.column_stack([np.full(len(faces), 3), faces]), fmt="%d", delimiter=" ")


def _ply_numpy_code(type_name: str) -> str:
    return _PLY_TYPES[type_name]


def write_ply(path, points, faces=None, *, quality=None, cmap="jet", attributes=None, binary=True) -> None:
    """Write a PLY mesh or point cloud with an optional per-vertex scalar field.

    Parameters
    ----------
    path : str or os.PathLike
    points : (n, 3) float
        Written as ``double x y z``.
    faces : (f, 3) int or None
        Written as ``list uchar int vertex_indices``.
    quality : (n,) float or None
        Written as ``float quality`` (float32: the values read back agree to float32
        precision), the per-vertex property MeshLab and CloudCompare show as a scalar field.
    cmap : "jet", a matplotlib colormap name, a callable or None
        With ``quality``, also write ``uchar red green blue`` from this colormap of the
        quality range min..max (a constant quality gets the low end). ``"jet"`` needs no
        matplotlib; ``None`` writes no colors.
    attributes : dict of str to (n,) or (n, c) array, optional
        More vertex properties: ``normals`` (n, 3) as ``nx ny nz``, ``colors`` (n, 3|4) as
        ``red green blue [alpha]`` (floats in [0, 1] scaled to uchar), any other (n,) array
        under its name and (n, c) arrays as ``name_0 ... name_{c-1}``, in their own type
        (int64 narrowed to int32 when it fits, bool as uchar).
    binary : bool
        Binary little-endian (default) or ASCII.

    Raises
    ------
    ValueError, TypeError
        For bad shapes, non-finite values, or property names that collide.
    InputError
        When the target cannot be written (missing directory, a directory, no permission).
    """
    path = os.fspath(path)
    points = as_points(points)
    faces = None if faces is None else as_faces(faces, len(points))
    quality = None if quality is None else as_values(quality, len(points), "quality")
    colors = value_colors(quality, cmap) if quality is not None and cmap is not None else None
    columns = _ply_vertex_columns(points, quality, colors, attributes)
    file_format = "binary_little_endian" if binary else "ascii"
    header = _ply_header_bytes(file_format, len(points), columns, None if faces is None else len(faces))
    with atomic_open(path) as handle:
        handle.write(header)
        _ply_body(handle, columns, faces, binary)


def map_ply_vertices(path: str) -> np.ndarray:
    """x, y, z of a binary PLY's vertex block, memory-mapped (see :func:`cchsal.io.read_points_mmap`).

    Raises
    ------
    InputError
        ASCII PLY, a first element that is not ``vertex`` with scalar properties, x, y, z
        not of one float type and equally spaced, or a file shorter than its header says.
    """
    with open(path, "rb") as handle:
        head = handle.read(65536)
    header = _ply_header(path, head)
    if header.format == "ascii":
        raise file_error(path, "memory mapping needs a binary PLY; this one is ASCII")
    vertex = header.elements[0] if header.elements else None
    if vertex is None or vertex.name != "vertex" or any(p.count_type for p in vertex.properties):
        raise file_error(path, "memory mapping needs 'vertex' as the first PLY element, with scalar properties only")
    dtype = np.dtype([(p.name, header.byte_order + p.type) for p in vertex.properties])
    if any(c not in dtype.names for c in "xyz"):
        raise file_error(path, "PLY vertex element lacks x, y, z properties")
    types = {dtype.fields[c][0] for c in "xyz"}
    offsets = [dtype.fields[c][1] for c in "xyz"]
    coordinate = types.pop() if len(types) == 1 else None
    spacing = offsets[1] - offsets[0]
    if coordinate is None or coordinate.kind != "f" or spacing <= 0 or offsets[2] - offsets[1] != spacing:
        raise file_error(path, "memory mapping needs x, y, z of one float type, in that order and equally spaced")
    needed = header.body_offset + vertex.count * dtype.itemsize
    if vertex.count == 0:
        raise file_error(path, "the file holds no vertices")
    if os.path.getsize(path) < needed:
        raise _truncated(path, vertex, os.path.getsize(path) - header.body_offset, vertex.count * dtype.itemsize)
    size = vertex.count * dtype.itemsize
    mapped = np.memmap(path, dtype=np.uint8, mode="r", offset=header.body_offset, shape=(size,))
    return np.ndarray(
        shape=(vertex.count, 3), dtype=coordinate, buffer=mapped, offset=offsets[0], strides=(dtype.itemsize, spacing)
    )

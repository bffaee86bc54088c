"""LAS and LAZ through laspy (the ``[las]`` extra): reading, and the one LAS writer, whole or chunk by chunk."""

from __future__ import annotations

import contextlib
import copy
import os
import struct

import numpy as np

import cchsal._optional as extras
from cchsal._resources import allocation_problem
from cchsal._validate import as_points, as_values
from cchsal.io._common import Parsed, file_error, suffix_of
from cchsal.io.atomic import atomic_open

__all__ = ["las_header", "read_las", "las_scale", "new_las_header", "open_las_writer", "write_las"]


def _laspy(path: str, feature: str):
    try:
        return extras.require("laspy", feature)
    except ImportError as exc:
        raise file_error(path, str(exc)) from exc


def _check_laz_chunk_table(path, header, count):
    """Refuse a LAZ chunk table whose size is impossible before the decoder sizes a buffer by it.

    The LAZ decoder (lazrs) allocates the table from its stored entry count and aborts the
    whole process, uncatchably, when that allocation fails; a flipped byte is enough.
    The table's offset is the first 8 bytes of the point data; at it, a version and the
    number of chunks (each chunk holds at least one point).
    """
    size = os.path.getsize(path)
    start = int(header.offset_to_point_data)
    with open(path, "rb") as handle:
        handle.seek(start)
        raw = handle.read(8)
        if len(raw) < 8:
            raise file_error(path, "truncated LAZ: the file ends before its point data")
        (table,) = struct.unpack("<q", raw)
        if table == -1:
            return  # written as a stream, no table: the decoder walks the chunks
        if not start + 8 <= table <= size - 8:
            raise file_error(path, f"corrupt LAZ: its chunk table offset {table:,} lies outside the {size:,}-byte file")
        handle.seek(table)
        _, chunks = struct.unpack("<II", handle.read(8))
    if chunks > count + 1 or chunks > size:
        raise file_error(path, f"corrupt LAZ: its chunk table lists {chunks:,} chunks for {count:,} points")


def las_header(path):
    """The header of a LAS/LAZ file, its point count checked against the file before any read.

    An uncompressed LAS file must hold ``offset_to_point_data + count * record_length``
    bytes; a LAZ file cannot be checked that way, so its count is checked against the
    memory its decoded records need (the decoder would allocate them up front).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    laspy.LasHeader

    Raises
    ------
    InputError
        When the file is not LAS/LAZ, laspy is missing, or the header's point count is
        more than the file holds (LAS) or than memory can hold (LAZ).
    """
    path = os.fspath(path)
    laspy = _laspy(path, "Reading LAS/LAZ")
    try:
        with laspy.open(path) as reader:
            header = reader.header
    except laspy.errors.LaspyException as exc:
        raise file_error(path, f"not a readable LAS/LAZ file ({exc})") from exc
    except (ValueError, EOFError, RuntimeError, struct.error) as exc:
        raise file_error(path, f"not a readable LAS/LAZ file, truncated or corrupt ({exc})") from exc
    count = int(header.point_count)
    record = int(header.point_format.size)
    compressed = header.are_points_compressed
    if not compressed:
        needed = int(header.offset_to_point_data) + count * record
        size = os.path.getsize(path)
        if needed > size:
            raise file_error(
                path,
                f"truncated or corrupt LAS: the header declares {count:,} points ({needed:,} bytes) "
                f"but the file has {size:,} bytes",
            )
    if compressed:
        _check_laz_chunk_table(path, header, count)
    problem = allocation_problem(count * (record + 3 * 8), f"the {count:,} points its header declares")
    if problem is not None:
        raise file_error(path, problem + ("; the header may be corrupt" if compressed else ""))
    return header


def read_las(path: str) -> Parsed:
    las_header(path)
    laspy = _laspy(path, "Reading LAS/LAZ")
    try:
        las = laspy.read(path)
    except laspy.errors.LaspyException as exc:
        if "LazBackend" in str(exc):
            raise file_error(
                path, "reading LAZ needs a LAZ backend; install it with: pip install 'cchsal[las]'"
            ) from exc
        raise file_error(path, f"not a readable LAS/LAZ file ({exc})") from exc
    except (ValueError, EOFError, RuntimeError) as exc:
        # laspy raises ValueError on a short LAS point block, lazrs a RuntimeError on short LAZ.
        raise file_error(path, f"not a readable LAS/LAZ file, truncated or corrupt ({exc})") from exc
    except BaseException as exc:
        # A Rust panic inside lazrs reaches Python as pyo3's PanicException, which derives
        # from BaseException so that plain `except Exception` cannot swallow it.
        if type(exc).__name__ != "PanicException":
            raise
        raise file_error(path, f"not a readable LAZ file, corrupt compressed data ({exc})") from None
    points = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)]).astype(np.float64)
    attributes = {
        name: np.array(las[name])
        for name in las.point_format.dimension_names
        if name not in ("X", "Y", "Z")
    }
    return Parsed(points, None, attributes, source=las)


def las_scale(points: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """A power-of-ten scale per axis keeping ``|coordinate - offset| / scale`` below 2**30."""
    extent = np.max(np.abs(points - offsets), axis=0) if len(points) else np.zeros(3)
    # The floor keeps a flat or single-point cloud (extent 0) from asking for log10(0).
    return np.maximum(10.0 ** np.ceil(np.log10(np.maximum(extent, 1e-300) / 2.0**30)), 1e-15)


def new_las_header(low, high):
    """A LAS 1.4 header (point format 6) for coordinates within ``low`` .. ``high``.

    The offsets are ``low`` and the scales :func:`las_scale`, so that every coordinate in
    the box comes back within half a scale step (about 1e-9 of the extent).

    Parameters
    ----------
    low, high : (3,) float
        The corners of a box holding every point to be written.

    Returns
    -------
    laspy.LasHeader

    Raises
    ------
    ImportError
        Without laspy (``pip install 'cchsal[las]'``).
    """
    laspy = extras.require("laspy", "Writing LAS/LAZ")
    low = np.asarray(low, dtype=np.float64).reshape(3)
    high = np.asarray(high, dtype=np.float64).reshape(3)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.offsets = low
    header.scales = las_scale(np.array([low, high]), low)
    return header


@contextlib.contextmanager
def open_las_writer(path, header, *, extra=()):
    """Write LAS or LAZ (by suffix) chunk by chunk, atomically: the one LAS writer.

    Yields a ``laspy.LasWriter``: call its ``write_points`` once per chunk of point
    records built for ``writer.header`` (``laspy.ScaleAwarePointRecord.zeros(m,
    header=writer.header)``). The file appears at ``path`` only once the block ends
    without an error (:func:`cchsal.io.atomic_open`). :func:`write_las` writes a whole
    cloud through it; the tiled engine streams its output through it.

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.las`` or ``.laz`` (LAZ needs the lazrs backend of the ``[las]`` extra).
    header : laspy.LasHeader
        The header to write (a copy is used): a file's own (``laspy.open(f).header``) to
        keep its point format, scales, offsets and VLRs, or :func:`new_las_header`.
    extra : sequence of str
        Float32 extra dimensions added to the copy unless the header has them already.

    Raises
    ------
    InputError
        Another suffix, a target that cannot be written, or LAZ without a LAZ backend.
    """
    path = os.fspath(path)
    suffix = suffix_of(path)
    if suffix not in (".las", ".laz"):
        raise file_error(path, f"unsupported extension {suffix or '(none)'!r} for LAS; use .las or .laz")
    laspy = _laspy(path, "Writing LAS/LAZ")
    header = copy.deepcopy(header)
    existing = set(header.point_format.dimension_names)
    for name in extra:
        if name not in existing:
            header.add_extra_dim(laspy.ExtraBytesParams(name=name, type=np.float32))
    with atomic_open(path) as handle:
        try:
            with laspy.open(handle, mode="w", header=header, do_compress=suffix == ".laz", closefd=False) as writer:
                yield writer
        except laspy.errors.LaspyException as exc:
            if "LazBackend" in str(exc):
                raise file_error(
                    path, "writing LAZ needs a LAZ backend; install it with: pip install 'cchsal[las]'"
                ) from exc
            raise


def write_las(path, points, *, extra=None, template=None) -> None:
    """Write LAS or LAZ (by suffix) with float32 extra dimensions such as ``saliency``.

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.las`` or ``.laz`` (LAZ needs the lazrs backend of the ``[las]`` extra).
    points : (n, 3) float
    extra : dict of str to (n,) float, optional
        Written as float32 extra-bytes dimensions; an existing dimension of that name in
        ``template`` is overwritten.
    template : laspy.LasData, optional
        Keep its header (version, point format, scales, offsets, CRS and other VLRs) and its
        point records (intensity, classification, RGB, GPS time ...); ``points`` replace its
        coordinates. Its point count must equal ``n``.

    Raises
    ------
    cchsal.InputError
        A suffix other than ``.las`` / ``.laz``.
    ValueError, TypeError
        ``points`` not (n, 3) finite numbers, an extra dimension that is not one finite value
        per point, a ``template`` that is not a ``laspy.LasData`` or holds another number of
        points.
    ImportError
        laspy (or lazrs for ``.laz``) not installed: ``pip install 'cchsal[las]'``.
    OSError
        The folder does not exist or cannot be written; the target is then untouched.

    Notes
    -----
    LAS stores integer coordinates times a scale plus an offset. Without a template the
    offset is the minimum corner and the scale the power of ten that keeps the integers
    below 2**30, so a coordinate comes back within half a scale step (about 1e-9 of the
    extent). LAS 1.4, point format 6.
    """
    path = os.fspath(path)
    suffix = suffix_of(path)
    if suffix not in (".las", ".laz"):
        raise file_error(path, f"unsupported extension {suffix or '(none)'!r} for LAS; use .las or .laz")
    points = as_points(points)
    extra = {name: as_values(values, len(points), name) for name, values in (extra or {}).items()}
    laspy = _laspy(path, "Writing LAS/LAZ")
    if template is not None:
        if not isinstance(template, laspy.LasData):
            raise TypeError(f"template must be a laspy.LasData; got {type(template).__name__}")
        if len(template.points) != len(points):
            raise ValueError(f"template holds {len(template.points)} points but points has {len(points)}")
        las = laspy.LasData(template.header.copy(), points=template.points.copy())
        current = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
        if not np.array_equal(current, points):
            las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    else:
        las = laspy.LasData(new_las_header(points.min(axis=0), points.max(axis=0)))
        las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    existing = set(las.point_format.dimension_names)
    for name, values in extra.items():
        if name not in existing:
            las.add_extra_dim(laspy.ExtraBytesParams(name=name, type=np.float32))
        las[name] = values.astype(np.float32)
    with open_las_writer(path, las.header) as writer:
        writer.write_points(las.points)
        if las.header.version.minor >= 4 and las.evlrs is not None:
            writer.write_evlrs(las.evlrs)

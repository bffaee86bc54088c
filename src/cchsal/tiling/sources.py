"""Point sources of the tiled engine: points and curvature read in chunks, in input order.

The driver of :func:`cchsal.tiling.tiled_cch` never holds a whole cloud: it streams a
:class:`PointSource` (LAS/LAZ through laspy's chunk iterator, ``.npy`` and binary vertex
PLY through a memory map, arrays by slicing) and reads given curvature through
:class:`CurvatureValues`.
"""

from __future__ import annotations

import copy
import os

import numpy as np

import cchsal._optional as extras
from cchsal._validate import positive_int
from cchsal.errors import InputError
from cchsal.io import las_header, read, read_points_mmap

#: Points per streaming chunk of the driver (about 100 MB of temporaries at 1M).
CHUNK_POINTS = 1_000_000
_MMAP_SUFFIXES = (".npy", ".ply")
_LAS_SUFFIXES = (".las", ".laz")


class PointSource:
    """Points read in chunks of float64 coordinates, in input order, without loading them all.

    Parameters
    ----------
    source : (n, 3) array or path
        An array (or memory map) of numbers; or a file: ``.las``/``.laz`` (read in chunks
        through laspy), a float ``.npy`` or a binary PLY with the vertices first
        (memory-mapped); other formats of :func:`cchsal.io.read` are read whole.

    Attributes
    ----------
    n : int
        Number of points.
    kind : {"las", "mmap", "array"}
        How the points are read.
    path : str or None
        The file, if the source is one.
    las_header : laspy.LasHeader or None
        The header of a LAS/LAZ source.

    Raises
    ------
    InputError
        A missing, unreadable or empty file; LAS/LAZ without laspy.
    ValueError
        An array not of shape (n, 3) with n >= 1.
    TypeError
        An array that does not hold numbers.
    """

    def __init__(self, source):
        self.path = None
        self.las_header = None
        self._array = None
        if isinstance(source, (str, os.PathLike)):
            self.path = os.fspath(source)
            if not os.path.exists(self.path):
                raise InputError(f"{self.path}: no such file")
            suffix = os.path.splitext(self.path)[1].lower()
            if suffix in _LAS_SUFFIXES:
                # the header's count checked against the file first: a count overstated by a
                # corrupt header would otherwise size every tile and pass silently
                self.las_header = copy.deepcopy(las_header(self.path))
                self.kind = "las"
                self.n = int(self.las_header.point_count)
            elif suffix in _MMAP_SUFFIXES and self._map():
                self.kind = "mmap"
                self.n = int(self._array.shape[0])
            else:
                # No streaming reader for this format (OBJ, ASCII PLY, text columns ...):
                # it is read whole, which is what any reader of it would do.
                self._array = read(self.path, kind="points").points
                self.kind = "array"
                self.n = int(self._array.shape[0])
            if self.n == 0:
                raise InputError(f"{self.path}: the file holds no points")
        else:
            array = source if isinstance(source, np.ndarray) else np.asarray(source)
            if array.dtype.kind not in "fiu":
                raise TypeError(f"source must be an (n, 3) array of numbers or a file path; got dtype {array.dtype}")
            if array.ndim != 2 or array.shape[1] != 3:
                raise ValueError(f"points must have shape (n, 3); got {array.shape}")
            if array.shape[0] == 0:
                raise ValueError("points must hold at least 1 point(s); got 0")
            self._array = array
            self.kind = "array"
            self.n = int(array.shape[0])

    def _laspy(self):
        try:
            return extras.require("laspy", "Reading LAS/LAZ")
        except ImportError as exc:
            raise InputError(f"{self.path}: {exc}") from exc

    def _map(self) -> bool:
        """Memory-map a float .npy or the vertex block of a binary PLY, if the file allows it."""

        try:
            self._array = read_points_mmap(self.path)
        except InputError:
            return False  # ASCII PLY, integer .npy ...: the whole-file reader decides
        return True

    def chunks(self, chunk_size: int):
        """Yield ``(start, points)``: consecutive (m, 3) float64 blocks in input order."""
        if self.kind == "las":
            laspy = self._laspy()
            start = 0
            try:
                with laspy.open(self.path) as reader:
                    for record in reader.chunk_iterator(chunk_size):
                        block = np.column_stack(
                            [np.asarray(record.x), np.asarray(record.y), np.asarray(record.z)]
                        ).astype(np.float64, copy=False)
                        yield start, block
                        start += len(block)
            except laspy.errors.LaspyException as exc:
                if "LazBackend" in str(exc):
                    raise InputError(
                        f"{self.path}: reading LAZ needs a LAZ backend; install it with: pip install 'cchsal[las]'"
                    ) from exc
                raise InputError(f"{self.path}: not a readable LAS/LAZ file ({exc})") from exc
            except (ValueError, EOFError, RuntimeError, OSError) as exc:
                # a short LAS block (ValueError), short or corrupt LAZ data (lazrs RuntimeError)
                raise InputError(f"{self.path}: not a readable LAS/LAZ file, truncated or corrupt ({exc})") from exc
            except BaseException as exc:
                if type(exc).__name__ != "PanicException":  # a Rust panic in lazrs (see cchsal.io)
                    raise
                raise InputError(f"{self.path}: not a readable LAZ file, corrupt compressed data ({exc})") from None
            if start != self.n:
                raise InputError(
                    f"{self.path}: truncated or corrupt LAS/LAZ: the header declares {self.n:,} points "
                    f"but the file holds {start:,}"
                )
            return
        for start in range(0, self.n, chunk_size):
            block = np.asarray(self._array[start : start + chunk_size], dtype=np.float64)
            yield start, np.ascontiguousarray(block)


    def nonfinite_error(self, bad: int) -> Exception:
        """The error to raise for ``bad`` points with NaN or infinite coordinates."""
        if self.path is None:
            return ValueError(f"points has {bad} point(s) with NaN or infinite coordinates")
        return InputError(f"{self.path}: {bad} point(s) have NaN or infinite coordinates")


def open_source(source) -> PointSource:
    """``source`` as a :class:`PointSource` (returned as it is when it already is one).

    Parameters
    ----------
    source : PointSource, (n, 3) array or path

    Returns
    -------
    PointSource

    Raises
    ------
    InputError, ValueError, TypeError
        As :class:`PointSource`.
    """
    return source if isinstance(source, PointSource) else PointSource(source)


def bounding_box(source, *, chunk_size: int = CHUNK_POINTS) -> tuple:
    """Minimum and maximum corner of the points, in one streaming pass.

    Parameters
    ----------
    source : PointSource, (n, 3) array or path
    chunk_size : int
        Points per chunk.

    Returns
    -------
    lo, hi : (3,) float64

    Raises
    ------
    InputError, ValueError, TypeError
        As :class:`PointSource`, and for NaN or infinite coordinates.

    Examples
    --------
    >>> import numpy as np
    >>> lo, hi = bounding_box(np.array([[0.0, 2, 1], [1, -1, 3]]))
    >>> lo.tolist(), hi.tolist()
    ([0.0, -1.0, 1.0], [1.0, 2.0, 3.0])
    """
    source = open_source(source)
    chunk_size = positive_int(chunk_size, "chunk_size")
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    bad = 0
    for _, block in source.chunks(chunk_size):
        bad += int((~np.isfinite(block)).any(axis=1).sum())
        lo, hi = np.minimum(lo, block.min(axis=0)), np.maximum(hi, block.max(axis=0))
    if bad:
        raise source.nonfinite_error(bad)
    return lo, hi


class CurvatureValues:
    """Given per-point curvature (an array, a memmap or a .npy path), read in chunks.

    Raises
    ------
    InputError
        An unreadable .npy file.
    TypeError, ValueError
        Values that are not numbers, or not one per point.
    """

    def __init__(self, curvature, n):
        if isinstance(curvature, (str, os.PathLike)):
            path = os.fspath(curvature)
            try:
                values = np.load(path, mmap_mode="r", allow_pickle=False)
            except (ValueError, OSError, EOFError) as exc:
                raise InputError(f"{path}: not a readable .npy file of curvature values ({exc})") from None
        else:
            values = curvature if isinstance(curvature, np.ndarray) else np.asarray(curvature)
        if values.dtype.kind not in "fiu":
            raise TypeError(f"curvature must be an (n,) array of numbers; got dtype {values.dtype}")
        if values.ndim != 1 or values.shape[0] != n:
            raise ValueError(f"curvature must have shape ({n},), one value per point; got {values.shape}")
        self.values = values

    def block(self, start, stop):
        """Values ``start:stop`` as float64."""
        return np.asarray(self.values[start:stop], dtype=np.float64)

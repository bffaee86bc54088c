"""NumPy ``.npy`` arrays of points: reading, with the header checked first, and memory mapping."""

from __future__ import annotations

import os

import numpy as np

from cchsal.io._common import Parsed, check_input_file, file_error

__all__ = ["read_npy", "map_npy", "read_values", "load_array"]


def _npy_header(path: str):
    """Shape and dtype from a ``.npy`` header, checked against the file's size before any read."""
    from numpy.lib import format as npy_format

    try:
        with open(path, "rb") as handle:
            version = npy_format.read_magic(handle)
            if version == (1, 0):
                shape, fortran_order, dtype = npy_format.read_array_header_1_0(handle)
            else:
                shape, fortran_order, dtype = npy_format.read_array_header_2_0(handle)
            offset = handle.tell()
    except (ValueError, OSError, EOFError, SyntaxError) as exc:
        raise file_error(path, f"not a readable .npy file ({exc})") from None
    if dtype.hasobject:
        raise file_error(path, f"the .npy array must be numeric; got dtype {dtype}")
    if any(int(n) < 0 for n in shape):
        raise file_error(path, f"corrupt .npy: the header declares the impossible shape {tuple(shape)}")
    needed = int(np.prod(shape, dtype=object)) * dtype.itemsize
    available = os.path.getsize(path) - offset
    if needed != available:
        # numpy writes exactly the data the header describes: any other size means a damaged
        # header or body (a shape digit changed would otherwise read silently fewer points)
        problem = "truncated" if needed > available else "corrupt"
        raise file_error(
            path,
            f"{problem} .npy: the header declares shape {tuple(shape)} ({needed:,} bytes) "
            f"but the file holds {available:,} bytes of data",
        )
    return tuple(shape), dtype


def load_array(path) -> np.ndarray:
    """A numeric ``.npy`` array, its header checked against the file before it is read.

    Never unpickles: object arrays are refused from the header.

    Raises
    ------
    cchsal.InputError
        Not a readable regular file, not a ``.npy`` file, a header that disagrees with the
        file's size, or a dtype that is not numbers. The message starts with the path.
    """
    path = os.fspath(path)
    check_input_file(path)
    _npy_header(path)
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise file_error(path, f"not a readable .npy file ({exc})") from None


def read_npy(path: str) -> Parsed:
    _npy_header(path)
    try:
        array = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise file_error(path, f"not a readable .npy file ({exc})") from None
    if not isinstance(array, np.ndarray) or array.dtype.kind not in "fiu":
        raise file_error(path, f"the .npy array must be numeric; got dtype {getattr(array, 'dtype', '?')}")
    if array.ndim != 2 or array.shape[1] < 3:
        raise file_error(path, f"the .npy array must have shape (n, 3) or (n, >=3); got {array.shape}")
    attributes = {"extra_columns": np.array(array[:, 3:])} if array.shape[1] > 3 else {}
    return Parsed(np.ascontiguousarray(array[:, :3], dtype=np.float64), None, attributes)


def map_npy(path: str) -> np.ndarray:
    """The first three columns of an (n, >=3) float ``.npy`` file, memory-mapped (see :func:`cchsal.io.read_points_mmap`).

    Raises
    ------
    InputError
        A file that is not a readable float ``.npy`` array of shape (n, >=3).
    """
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise file_error(path, f"not a readable .npy file ({exc})") from None
    if array.ndim != 2 or array.shape[1] < 3 or array.dtype.kind != "f":
        raise file_error(path, f"the .npy array must be float with shape (n, >=3); got {array.dtype} {array.shape}")
    return array[:, :3]


def read_values(path, n_points: int, *, name: str = "values", non_negative: bool = False) -> np.ndarray:
    """One value per point from a ``.npy`` file (as ``cchsal saliency -o s.npy`` writes).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npy`` array of shape ``(n_points,)`` or ``(n_points, 1)``.
    n_points : int
        The number of points the values belong to.
    name : str
        What the values are, for the messages.
    non_negative : bool
        Refuse negative values (saliency is >= 0).

    Returns
    -------
    (n_points,) float64

    Raises
    ------
    cchsal.InputError
        A missing file or one that is not a readable ``.npy`` array (header checked first),
        the wrong shape or count, values that are not real numbers, NaN or infinite values,
        or negative values with ``non_negative``. The message starts with the path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "s.npy"
    >>> np.save(path, np.arange(3.0))
    >>> read_values(path, 3)
    array([0., 1., 2.])
    """
    path = os.fspath(path)
    check_input_file(path)
    shape, dtype = _npy_header(path)
    if len(shape) == 2 and shape[1] == 1:
        shape = shape[:1]
    if len(shape) != 1:
        raise file_error(path, f"expected one value per vertex, shape ({n_points},); got {tuple(shape)}")
    if shape[0] != n_points:
        raise file_error(path, f"holds {shape[0]} values but the surface has {n_points} vertices")
    if dtype.kind not in "fiu":
        raise file_error(path, f"expected real numbers; got dtype {dtype}")
    try:
        values = np.load(path, allow_pickle=False).reshape(n_points).astype(np.float64)
    except (ValueError, OSError, EOFError) as exc:
        raise file_error(path, f"not a readable .npy file ({exc})") from None
    bad = int((~np.isfinite(values)).sum())
    if bad:
        raise file_error(path, f"{bad} NaN or infinite value(s)")
    negative = int((values < 0).sum())
    if non_negative and negative:
        raise file_error(path, f"{name} must be >= 0; got {negative} negative value(s)")
    return values

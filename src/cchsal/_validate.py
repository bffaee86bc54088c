"""Input checks shared by every public function: one place, one wording.

Each check raises ``ValueError`` for a bad value or shape and ``TypeError`` for a
wrong type, and its message names the argument, what was expected and what came.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def as_points(points, name: str = "points", *, min_count: int = 1) -> np.ndarray:
    """Return ``points`` as a C-contiguous ``(n, 3)`` float64 array with finite values."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an (n, 3) array of numbers; got {type(points).__name__}") from exc
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3); got {arr.shape}")
    if arr.shape[0] < min_count:
        raise ValueError(f"{name} must hold at least {min_count} point(s); got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).any(axis=1).sum())
        raise ValueError(f"{name} has {bad} point(s) with NaN or infinite coordinates")
    check_magnitude(arr, name)
    return np.ascontiguousarray(arr)


#: Largest coordinate magnitude accepted: squared distances and bounding-box diagonals of
#: larger values overflow float64 (1e154 squared is 1e308) and would turn into inf or NaN.
MAX_COORDINATE = 1e150


#: Smallest extent accepted (the largest of the three coordinate ranges) for points that are
#: not all equal: a curvature is 1 / length^2, so a surface smaller than this could have
#: curvatures beyond float64's largest value (1e308).
MIN_EXTENT = 1e-140


def _axis_bounds(points: np.ndarray) -> tuple[list, list]:
    # each column's minimum and maximum, column by column: a reduction over axis 0 of an
    # (n, 3) array is much slower
    columns = range(points.shape[1])
    return [float(points[:, a].min()) for a in columns], [float(points[:, a].max()) for a in columns]


def largest_extent(points: np.ndarray) -> float:
    """The largest of the coordinate ranges ``max - min`` of an ``(n, d)`` array (0 when empty)."""
    if points.size == 0:
        return 0.0
    lows, highs = _axis_bounds(points)
    return max(high - low for low, high in zip(lows, highs))


def check_magnitude(points: np.ndarray, name: str = "points") -> None:
    """Raise ``ValueError`` when coordinates are too large for squared distances in float64,
    or span too little for curvatures in float64 (all points equal is allowed)."""
    if points.size:
        lows, highs = _axis_bounds(points)
        largest = max(max(abs(v) for v in lows), max(abs(v) for v in highs))
        if largest > MAX_COORDINATE:
            raise ValueError(
                f"{name} have coordinates up to {largest:.3g} in magnitude; squared distances "
                f"overflow float64 beyond {MAX_COORDINATE:g}: rescale the data"
            )
        extent = max(high - low for low, high in zip(lows, highs))
        if 0.0 < extent < MIN_EXTENT:
            raise ValueError(
                f"{name} span only {extent:.3g} (the largest coordinate range); curvatures (1 / length^2) "
                f"overflow float64 below {MIN_EXTENT:g}: rescale the data"
            )


def as_mesh(points, faces=None):
    """``(points, faces)`` checked: (n, 3) float64 points, and (f, 3) int64 faces or None (an
    empty face list too: a point cloud)."""
    points = as_points(points)
    if faces is not None:
        faces = as_faces(faces, len(points))
        if len(faces) == 0:
            faces = None
    return points, faces


def as_faces(faces, n_points: int, name: str = "faces") -> np.ndarray:
    """Return ``faces`` as an ``(f, 3)`` int64 array whose indices are in ``[0, n_points)``."""
    arr = np.asarray(faces)
    if arr.size == 0:
        arr = arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (f, 3); got {arr.shape}")
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            arr = arr.astype(np.int64)
        else:
            raise TypeError(f"{name} must hold integer vertex indices; got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if arr.size and (arr.min() < 0 or arr.max() >= n_points):
        raise ValueError(
            f"{name} index vertices in [0, {n_points}); got indices from {arr.min()} to {arr.max()}"
        )
    return arr


def as_values(values, n: int, name: str) -> np.ndarray:
    """Return a per-point ``(n,)`` float64 array with finite values."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an (n,) array of numbers; got {type(values).__name__}") from exc
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},), one value per point; got {arr.shape}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).sum())
        raise ValueError(f"{name} has {bad} NaN or infinite value(s)")
    return np.ascontiguousarray(arr)


def positive(value, name: str, *, allow_none: bool = False) -> float | None:
    """Return ``value`` as a float that is finite and > 0."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a positive number; got {type(value).__name__}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0; got {value}")
    return value


def positive_int(value, name: str, *, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer; got {type(value).__name__}")
    value = int(value)
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value}")
    return value


def normal_turn(value, name: str = "max_normal_turn") -> float:
    """Return ``value`` as a float angle in degrees in (0, 90] (a bound on how far a face may turn)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise TypeError(f"{name} must be a finite number of degrees in (0, 90]; got {value!r}")
    value = float(value)
    if not 0.0 < value <= 90.0:
        raise ValueError(f"{name} must be in (0, 90] degrees (90: only flips are rejected); got {value:g}")
    return value


def one_of(value, name: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def as_rng(rng) -> np.random.Generator:
    """scikit-image's habit: ``rng`` may be an int seed, a Generator or None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool):
        if rng < 0:  # numpy's own word is only "expected non-negative integer"
            raise ValueError(f"rng must be a seed >= 0; got {rng}")
        return np.random.default_rng(int(rng))
    raise TypeError(f"rng must be an int seed, a numpy.random.Generator or None; got {type(rng).__name__}")


def bbox_diagonal(points: np.ndarray) -> float:
    """Length of the axis-aligned bounding-box diagonal (the paper's 'model diameter')."""
    if len(points) == 0:
        return 0.0
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def percentile_pair(value, name: str = "clip_percentiles") -> tuple:
    """Return ``value`` as two floats ``(lo, hi)`` with ``0 <= lo < hi <= 100``."""
    try:
        p_lo, p_hi = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be two numbers (lo, hi); got {value!r}") from exc
    if not (0.0 <= p_lo < p_hi <= 100.0):
        raise ValueError(f"{name} must satisfy 0 <= lo < hi <= 100; got ({p_lo}, {p_hi})")
    return p_lo, p_hi


def local_frame(points: np.ndarray, within=None) -> tuple[np.ndarray, np.ndarray]:
    """``(points - origin, origin)`` with ``origin`` the center of the bounding box, in float64.

    ``within`` (indices) takes the box of those points only (a mesh's referenced vertices,
    so that a stray unreferenced vertex changes nothing).

    Scans are often georeferenced (UTM: coordinates near 1e5-1e7 with millimetre detail).
    Steps that rotate about the origin or square absolute coordinates (ICP, RANSAC, the
    quadric error of edge collapse, k-means sums, float32 rendering) lose the detail there;
    they run on these local coordinates and add ``origin`` back to what they return. For an
    offset that float64 holds exactly (the same scan shifted by whole units), the local
    coordinates are the same numbers, and so is everything computed from them.
    """
    box = points if within is None else points[within]
    if len(box) == 0:
        return points, np.zeros(3)
    origin = 0.5 * (box.min(axis=0) + box.max(axis=0))
    return points - origin, origin


def length_unit(points: np.ndarray) -> float:
    """The power of two ``2^-e`` with the points' largest coordinate range in ``[2^(e-1), 2^e)`` (1 when all are equal).

    Steps whose intermediate values are products of several lengths (a cross product and its
    norm: a length^4; the covariance terms of a 3x3 eigenvalue: a length^6) work on
    ``points * length_unit(points)`` and scale their result back. Multiplying by a power of
    two is exact, so the result is the same bits as in the points' own units wherever those
    neither overflow nor underflow, and stays finite for any extent between
    :data:`MIN_EXTENT` and :data:`MAX_COORDINATE`.
    """
    extent = largest_extent(points)
    return math.ldexp(1.0, -math.frexp(extent)[1]) if extent > 0.0 else 1.0


def to_local_transform(transform, source_origin, target_origin) -> np.ndarray:
    """``transform`` (source to target) between the local frames of
    :func:`local_frame`: ``x - target_origin = T' (y - source_origin)``."""
    local = np.array(transform, dtype=np.float64)
    local[:3, 3] = transform[:3, :3] @ source_origin + transform[:3, 3] - target_origin
    return local


def from_local_transform(local, source_origin, target_origin) -> np.ndarray:
    """The inverse of :func:`to_local_transform`: back to the callers' coordinates."""
    transform = np.array(local, dtype=np.float64)
    transform[:3, 3] = local[:3, 3] + target_origin - local[:3, :3] @ source_origin
    return transform

"""Which points to keep: by saliency (the paper's ``D(V)``, III-B), uniformly, or on a voxel grid.

Every sampler returns indices into the input, sorted ascending, so ``points[indices]``
keeps the input order and any per-point attribute can be sliced the same way. No optional
package is needed; :mod:`cchsal.registration` uses these samplers for the paper's ICP
protocol.

References
----------
.. [1] Y. Wei, Y. Gao, X. Ji, S. Chen, "Surface Saliency Detection Based on Curvature
   Co-Occurrence Histograms", IEEE Access, section III-B and Fig. 9.
.. [2] P. S. Efraimidis, P. G. Spirakis, "Weighted random sampling with a reservoir",
   Information Processing Letters 97(5), 2006.
"""

from __future__ import annotations

import numbers

import numpy as np

from cchsal._validate import as_points, as_rng, as_values, bbox_diagonal, one_of, positive, positive_int

__all__ = ["SAMPLING_MODES", "sample_by_saliency", "sample_count", "sample_uniform", "sample_voxel",
           "voxel_size_for_fraction"]  # fmt: skip

#: Sampling modes of :func:`sample_by_saliency`.
SAMPLING_MODES = ("weighted", "top")
#: Bisection steps of :func:`sample_voxel` on log(voxel size): 2**-60 of the starting
#: bracket is far below any voxel size that changes the count.
_VOXEL_BISECTION_STEPS = 60


def _fraction(fraction, name: str = "fraction") -> float:
    if isinstance(fraction, bool) or not isinstance(fraction, numbers.Real):
        raise TypeError(f"{name} must be a number in (0, 1]; got {type(fraction).__name__}")
    fraction = float(fraction)
    if not (0.0 < fraction <= 1.0):  # also False for NaN
        raise ValueError(f"{name} must be in (0, 1]; got {fraction}")
    return fraction


def sample_count(n: int, fraction: float) -> int:
    """Number of points every sampler keeps: ``round(fraction * n)``, at least 1.

    Halves round up (``floor(fraction * n + 0.5)``), not to even as Python's ``round``.

    Parameters
    ----------
    n : int
        Number of points, >= 1.
    fraction : float
        Kept fraction in (0, 1].

    Returns
    -------
    int
        A count in ``[1, n]``.

    Raises
    ------
    ValueError, TypeError
        ``n`` not an integer >= 1, ``fraction`` not a number in (0, 1].

    Examples
    --------
    >>> sample_count(35947, 0.1)
    3595
    >>> sample_count(10, 0.01)
    1
    """
    n = positive_int(n, "n")
    fraction = _fraction(fraction)
    return int(min(n, max(1, np.floor(fraction * n + 0.5))))


def _smallest(keys: np.ndarray, count: int) -> np.ndarray:
    """Indices of the ``count`` smallest keys, O(n) through argpartition."""
    if count >= keys.size:
        return np.arange(keys.size)
    return np.argpartition(keys, count - 1)[:count]


def sample_by_saliency(saliency, fraction, *, mode: str = "weighted", rng=None) -> np.ndarray:
    """Keep a fraction of the points, chosen by saliency: the paper's ``D(V)`` (eq. 6).

    Parameters
    ----------
    saliency : (n,) float
        Per-point saliency, finite and >= 0 (any scale: only ratios matter).
    fraction : float
        Fraction of the points to keep, in (0, 1]; exactly :func:`sample_count` points
        (``round(fraction * n)``, at least 1) are returned.
    mode : {"weighted", "top"}
        ``"weighted"`` (default, docs/method.rst, section 'Registration protocol'): sampling without replacement with probability
        proportional to saliency; ``"top"``: the most salient points.
    rng : int, numpy.random.Generator or None
        Seed or generator for ``"weighted"`` (unused by ``"top"``). The same seed gives
        the same indices.

    Returns
    -------
    indices : (m,) int64
        Indices into ``saliency``, sorted ascending, without repeats.

    Raises
    ------
    ValueError
        If ``saliency`` is not 1-D, is empty, holds NaN, infinite or negative values, or
        ``fraction`` is not in (0, 1], or ``mode`` is unknown.
    TypeError
        If ``fraction`` is not a number or ``rng`` is not a seed or generator.

    Notes
    -----
    ``"weighted"`` is successive sampling: the first point is drawn with probability
    ``s_i / Σ s``, the next from the rest in the same way, and so on. It is done in one
    O(n) pass with the Efraimidis–Spirakis key trick (Efraimidis and Spirakis 2006, the module's reference [2]): each point with ``s_i > 0``
    gets the key ``log(E_i) - log(s_i)``, ``E_i`` a standard exponential variate (the
    logarithm of the ES key ``u^(1/s)`` with ``u = exp(-E)``, sign flipped), and the
    ``m`` smallest keys win. Working in logarithms keeps tiny positive saliencies exact
    where ``E / s`` would overflow.

    Points of zero saliency cannot be drawn while a point of positive saliency is left
    (their probability is 0). When ``m`` exceeds the number of positive points, all of
    those are kept and the rest are drawn uniformly at random from the zero-saliency
    points, so the call never fails for lack of salient points. An all-zero saliency
    therefore gives a uniform sample.

    ``"top"`` keeps the ``m`` largest saliencies; ties at the cut go to the lower index,
    so the result is deterministic.

    Examples
    --------
    >>> import numpy as np
    >>> sample_by_saliency(np.array([0.1, 5.0, 0.2, 3.0]), 0.5, mode="top")
    array([1, 3])
    >>> sample_by_saliency(np.array([0.0, 1.0, 0.0, 0.0]), 0.25, rng=0)
    array([1])
    """
    mode = one_of(mode, "mode", SAMPLING_MODES)
    arr = np.asarray(saliency)
    if arr.ndim != 1:
        raise ValueError(f"saliency must have shape (n,), one value per point; got {arr.shape}")
    if arr.size == 0:
        raise ValueError("saliency must hold at least 1 value; got 0")
    values = as_values(arr, arr.shape[0], "saliency")
    if values.min() < 0:
        bad = int((values < 0).sum())
        raise ValueError(f"saliency must be >= 0; got {bad} negative value(s), the smallest {values.min()}")
    fraction = _fraction(fraction)
    generator = as_rng(rng) if mode == "weighted" else None
    n = values.size
    count = sample_count(n, fraction)

    if mode == "top":
        if count == n:
            return np.arange(n, dtype=np.int64)
        # argpartition alone leaves ties at the cut to chance; take everything strictly
        # above the cut value, then fill with the lowest indices equal to it.
        cut = values[np.argpartition(-values, count - 1)[count - 1]]
        above = np.flatnonzero(values > cut)
        at_cut = np.flatnonzero(values == cut)[: count - above.size]
        return np.sort(np.concatenate([above, at_cut])).astype(np.int64)

    positive_indices = np.flatnonzero(values > 0)
    if count >= positive_indices.size:
        zero_indices = np.flatnonzero(values == 0)
        fill = generator.choice(zero_indices, size=count - positive_indices.size, replace=False)
        chosen = np.concatenate([positive_indices, fill])
    else:
        weights = values[positive_indices]
        exponential = generator.standard_exponential(positive_indices.size)
        # E == 0 (probability ~0) gives -inf: that point is simply drawn first.
        with np.errstate(divide="ignore"):
            keys = np.log(exponential) - np.log(weights)
        chosen = positive_indices[_smallest(keys, count)]
    return np.sort(chosen).astype(np.int64)


def sample_uniform(n, fraction, rng=None) -> np.ndarray:
    """Keep a uniformly random fraction of ``n`` points: the random baseline of docs/method.rst, section 'Registration protocol'.

    Parameters
    ----------
    n : int
        Number of points, >= 1.
    fraction : float
        Fraction in (0, 1]; exactly :func:`sample_count` indices are returned.
    rng : int, numpy.random.Generator or None
        Seed or generator; the same seed gives the same indices.

    Returns
    -------
    indices : (m,) int64
        Distinct indices in ``[0, n)``, sorted ascending.

    Raises
    ------
    ValueError
        If ``n < 1`` or ``fraction`` is not in (0, 1].
    TypeError
        If ``n`` is not an integer, ``fraction`` not a number, ``rng`` not a seed or generator.

    Examples
    --------
    >>> sample_uniform(10, 0.3, rng=1).size
    3
    """
    n = positive_int(n, "n")
    fraction = _fraction(fraction)
    generator = as_rng(rng)
    count = sample_count(n, fraction)
    return np.sort(generator.choice(n, size=count, replace=False)).astype(np.int64)


def _voxel_keys(points: np.ndarray, origin: np.ndarray, voxel_size: float) -> np.ndarray:
    """One int64 key per point naming its voxel (callers keep the grid below ~1e6 cells per axis)."""
    cells = np.floor((points - origin) / voxel_size).astype(np.int64)
    dims = cells.max(axis=0) + 1
    return (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]


def _voxel_count(points: np.ndarray, origin: np.ndarray, voxel_size: float) -> int:
    keys = _voxel_keys(points, origin, voxel_size)
    keys.sort()
    return int(1 + np.count_nonzero(keys[1:] != keys[:-1]))


def voxel_size_for_fraction(points, fraction) -> float:
    """Voxel size whose grid leaves about ``fraction`` of the points occupied voxels.

    Bisection on the logarithm of the voxel size, between a size where each voxel holds
    at most a few points and the bounding-box diagonal (one voxel), keeping the size whose
    occupied-voxel count is nearest :func:`sample_count` ``(n, fraction)``. The count is
    not exactly monotone in the size (the grid shifts against the points), so an exact
    hit is not guaranteed; the size returned is the best one seen.

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    fraction : float
        Target fraction in (0, 1].

    Returns
    -------
    float
        A voxel size > 0 in scene units.

    Raises
    ------
    ValueError
        If ``points`` is not (n, 3) finite, or all points coincide, or ``fraction`` is
        not in (0, 1].
    """
    points = as_points(points)
    fraction = _fraction(fraction)
    target = sample_count(points.shape[0], fraction)
    diagonal = bbox_diagonal(points)
    if diagonal == 0:
        raise ValueError("points must not all coincide: a voxel grid needs an extent")
    origin = points.min(axis=0)
    # Above the diagonal every point is in voxel (0, 0, 0): count 1. At diagonal * 1e-6
    # there are at most ~1e6 cells per axis, so the int64 keys cannot overflow.
    low, high = np.log(diagonal * 1e-6), np.log(diagonal * 1.01)
    best_size, best_gap = float(np.exp(high)), abs(1 - target)
    for _ in range(_VOXEL_BISECTION_STEPS):
        middle = 0.5 * (low + high)
        size = float(np.exp(middle))
        count = _voxel_count(points, origin, size)
        gap = abs(count - target)
        if gap < best_gap or (gap == best_gap and size > best_size):
            best_size, best_gap = size, gap
        if count == target:
            break
        if count > target:
            low = middle
        else:
            high = middle
    return best_size


def sample_voxel(points, fraction=None, *, voxel_size=None) -> np.ndarray:
    """Voxel-grid downsampling: one point per occupied voxel, the baseline of the experiment.

    The grid starts at the bounding-box minimum. Each occupied voxel keeps the one of its
    points nearest the centroid of its points (ties to the lower index), so the result is
    a subset of the input, like the other samplers, and attributes can follow it.

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    fraction : float, optional
        Keep about this fraction of the points: the voxel size is found by
        :func:`voxel_size_for_fraction`. ``fraction=1`` keeps every point.
    voxel_size : float, optional
        Edge of the cubic voxels in scene units. Give exactly one of ``fraction`` and
        ``voxel_size``.

    Returns
    -------
    indices : (m,) int64
        Indices into ``points``, sorted ascending; ``m`` is the number of occupied
        voxels, near but not always exactly ``round(fraction * n)``.

    Raises
    ------
    ValueError
        If both or neither of ``fraction`` and ``voxel_size`` are given, or either is out
        of range, or ``points`` is not a finite (n, 3) array.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.3, 0, 0], [1.0, 0, 0]])
    >>> sample_voxel(pts, voxel_size=0.5)
    array([1, 3])
    """
    points = as_points(points)
    if (fraction is None) == (voxel_size is None):
        raise ValueError("sample_voxel needs exactly one of fraction and voxel_size")
    if fraction is not None:
        if _fraction(fraction) == 1.0:
            return np.arange(points.shape[0], dtype=np.int64)
        voxel_size = voxel_size_for_fraction(points, fraction)
    voxel_size = positive(voxel_size, "voxel_size")
    origin = points.min(axis=0)
    extent = float((points.max(axis=0) - origin).max())
    if extent / voxel_size > 1e6:
        raise ValueError(
            f"voxel_size must be at least 1e-6 of the cloud's largest extent ({extent}); got {voxel_size}"
        )
    unique_keys, voxel = np.unique(_voxel_keys(points, origin, voxel_size), return_inverse=True)
    voxel = voxel.reshape(-1)
    n_voxels = unique_keys.size
    counts = np.bincount(voxel, minlength=n_voxels).astype(np.float64)
    centroids = np.stack(
        [np.bincount(voxel, weights=points[:, axis], minlength=n_voxels) for axis in range(3)], axis=1
    ) / counts[:, None]
    squared = ((points - centroids[voxel]) ** 2).sum(axis=1)
    # Sort by (voxel, distance, index): the first of each voxel run is its kept point.
    order = np.lexsort((np.arange(points.shape[0]), squared, voxel))
    first = np.concatenate([[0], np.flatnonzero(np.diff(voxel[order])) + 1])
    return np.sort(order[first]).astype(np.int64)

"""Multi-scale surface variation of Pauly, Keiser and Gross (2003).

At a point ``p`` with its ``k`` nearest neighbors, the covariance matrix
``C = (1/k) sum_i (p_i - pbar)(p_i - pbar)^T`` has eigenvalues ``l0 <= l1 <= l2``; the
*surface variation* is

    ``sigma_k(p) = l0 / (l0 + l1 + l2)``,

0 on a plane, at most 1/3 (isotropic scatter), and growing with the curvature of the
patch relative to its size. The paper uses the neighborhood size ``k`` as a discrete scale
and classifies a point as a feature where ``sigma_k(p)`` is large at many scales: its
*feature weight* is the number of scales at which ``sigma_k(p)`` exceeds a threshold
``sigma_max``. :func:`surface_variation_saliency` offers that count (``combine="count"``,
returned as the fraction of scales) and, as its default, the mean of ``sigma_k(p)`` over
the scales (``combine="mean"``): a continuous field, free of the shape-dependent
threshold, that ranks points the same way where the count is not tied.

The scales default to the package's noise-adaptive neighborhood size ``k0 =``
:func:`cchsal.curvature.auto_neighbors` ``(n)`` (about ``0.75 sqrt(n)``) times
(0.5, 1, 1.5, 2), at least 8 points each.

References
----------
M. Pauly, R. Keiser, M. Gross, "Multi-scale feature extraction on point-sampled surfaces",
Computer Graphics Forum 22(3) (Eurographics 2003), 281-289.
"""

from __future__ import annotations

import sys
import types

import numpy as np

from cchsal._deprecation import module_getattr, warn
from cchsal._validate import as_faces, as_points, one_of, positive, positive_int
from cchsal.baselines._geometry import chunks
from cchsal.curvature import auto_neighbors

__all__ = ["SCALE_FACTORS", "default_scales", "surface_variation_by_scale", "surface_variation_saliency"]

#: Neighborhood sizes of the default scales, as multiples of ``auto_neighbors(n)``.
SCALE_FACTORS = (0.5, 1.0, 1.5, 2.0)
#: Smallest neighborhood of a default scale.
MIN_SCALE = 8


def default_scales(n_points: int) -> tuple:
    """The default neighborhood sizes for ``n_points`` points (see the module docstring).

    Examples
    --------
    >>> default_scales(35947)
    (71, 142, 213, 284)
    """

    n_points = positive_int(n_points, "n_points", minimum=3)
    base = auto_neighbors(n_points)
    scales = sorted({min(n_points, max(MIN_SCALE, int(round(f * base)))) for f in SCALE_FACTORS})
    return tuple(scales)


def _as_scales(scales, n):
    if scales is None:
        return default_scales(n)
    try:
        values = [positive_int(k, "scales", minimum=3) for k in scales]
    except TypeError as exc:
        raise TypeError(f"scales must be a sequence of neighborhood sizes (integers >= 3); got {scales!r}") from exc
    if not values:
        raise ValueError("scales must hold at least one neighborhood size")
    if max(values) > n:
        raise ValueError(f"scales must not exceed the number of points ({n}); got {max(values)}")
    return tuple(sorted(set(values)))


def surface_variation_by_scale(points, scales, *, workers: int = -1) -> np.ndarray:
    """``sigma_k(p)`` of every point at every neighborhood size ``k`` in ``scales``.

    Parameters
    ----------
    points : (n, 3) float
    scales : sequence of int
        Neighborhood sizes (each >= 3 and <= n; the point itself counts).
    workers : int
        Threads for the k-d tree queries.

    Returns
    -------
    (len(scales), n) float64
        In [0, 1/3], in the order of ``sorted(set(scales))``.

    Raises
    ------
    ValueError
        Bad shapes, an empty or too large scale.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> plane = np.column_stack([rng.random(200), rng.random(200), np.zeros(200)])
    >>> float(surface_variation_by_scale(plane, [10]).max()) < 1e-12
    True
    """
    from scipy.spatial import cKDTree


    points = as_points(points, min_count=3)
    scales = _as_scales(scales, len(points))
    n, k_max = len(points), max(scales)
    tree = cKDTree(points)
    out = np.empty((len(scales), n))
    for rows in chunks(n, k_max):
        _, index = tree.query(points[rows], k=k_max, workers=workers)
        index = index.reshape(len(index), -1)
        # coordinates relative to the query point keep the sums well conditioned
        local = points[index] - points[rows][:, None, :]
        first = np.cumsum(local, axis=1)
        second = np.cumsum(np.einsum("nki,nkj->nkij", local, local), axis=1)
        for s, k in enumerate(scales):
            mean = first[:, k - 1] / k
            covariance = second[:, k - 1] / k - np.einsum("ni,nj->nij", mean, mean)
            eigenvalues = np.linalg.eigvalsh(covariance)
            total = eigenvalues.sum(axis=1)
            smallest = np.clip(eigenvalues[:, 0], 0.0, None)
            out[s, rows] = np.divide(smallest, total, out=np.zeros(len(total)), where=total > 0)
    return out


def surface_variation_saliency(
    points,
    faces=None,
    *,
    scales=None,
    combine: str = "mean",
    threshold: float | None = None,
    workers: int = -1,
) -> np.ndarray:
    """Multi-scale surface variation (Pauly et al. 2003) as a per-point saliency.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int, optional
        Not used (the method works on the points alone); checked if given.
    scales : sequence of int, optional
        Neighborhood sizes; default :func:`default_scales` ``(n)``.
    combine : {"mean", "count", "max"}
        ``"mean"``: the mean of ``sigma_k`` over the scales. ``"count"``: the paper's
        feature weight, the share of scales with ``sigma_k > threshold``. ``"max"``: the
        largest ``sigma_k``.
    threshold : float, optional
        The paper's ``sigma_max``; required with ``combine="count"`` (values in (0, 1/3)).
    workers : int
        Threads for the k-d tree queries.

    Returns
    -------
    (n,) float64
        Near-uniform on a sphere; 0 on a plane; high on bumps, creases and corners.

    Raises
    ------
    ValueError
        Fewer than 3 points; bad scales; ``combine="count"`` without a threshold, or a
        threshold with another combination.

    Examples
    --------
    >>> from cchsal.synthetic import bumpy_sphere
    >>> points, faces, on_bump = bumpy_sphere(subdivisions=3, rng=0)
    >>> s = surface_variation_saliency(points, faces)
    >>> bool(s[on_bump].mean() > s[~on_bump].mean())
    True
    """
    points = as_points(points, min_count=3)
    if faces is not None:
        as_faces(faces, len(points))
    one_of(combine, "combine", ("mean", "count", "max"))
    if combine == "count":
        if threshold is None:
            raise ValueError("combine='count' (the paper's feature weight) needs threshold, the paper's sigma_max")
        threshold = positive(threshold, "threshold")
    elif threshold is not None:
        raise ValueError(f"threshold is used by combine='count' only; got combine={combine!r}")
    sigma = surface_variation_by_scale(points, _as_scales(scales, len(points)), workers=workers)
    if combine == "mean":
        return sigma.mean(axis=0)
    if combine == "max":
        return sigma.max(axis=0)
    return (sigma > threshold).mean(axis=0)


# The function surface_variation_by_scale was `surface_variation`, the name of this module: the
# package attribute cchsal.baselines.surface_variation was the function or the module depending
# on the import order. It is the module now; calling it, or importing the old function name
# from it, still works and warns (docs/design.md, "Names").
__getattr__ = module_getattr(__name__, {"surface_variation": f"{__name__}.surface_variation_by_scale"})


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        warn("calling the module cchsal.baselines.surface_variation", "surface_variation_by_scale")
        return surface_variation_by_scale(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

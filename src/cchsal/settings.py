"""The CCH settings: one rule from the user's options and the data to the numbers a CCH run uses.

:func:`resolve_cch_settings` turns ``radius`` / ``radius_fraction`` / ``bins`` /
``quantization`` / ``clip_percentiles`` / ``spread`` and the points into a frozen
:class:`CCHSettings`, with every check done and the pair budget of its balls
(:func:`cchsal.neighbors.check_pairs`) already passed. The saliency methods
(:mod:`cchsal.methods`), :func:`cchsal.cch.cch_paper_saliency` and
:func:`cchsal.regional.regional_cch_saliency`, the tiled engine (:func:`cchsal.tiling.tiled_cch`,
and each :class:`cchsal.tiling.tasks.TileTask`) and ``cchsal info`` take a
:class:`CCHSettings` or resolve one here, so the default radius, the all-equal error, the
bins and the budget are worked out in this module only.

>>> import numpy as np
>>> points = np.array([[0.0, 0, 0], [3, 4, 0], [1, 1, 0]] * 700)
>>> settings = resolve_cch_settings(points)
>>> settings.radius, settings.bins, settings.spread, settings.grid_radius
(0.2, 862, 0.5, 0.2)
>>> settings.parameters()
{'radius': 0.2, 'bins': 862, 'quantization': 'uniform', 'spread': 0.5, 'neighbors': 'all'}
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numba
import numpy as np

from cchsal._resources import check_allocation
from cchsal._validate import MAX_COORDINATE, as_points, bbox_diagonal, one_of, percentile_pair, positive, positive_int
from cchsal.ball_sampling import AUTO_NEIGHBORS, check_neighbors, check_seed, resolve_neighbors
from cchsal.defaults import CLIP_PERCENTILES, DEFAULT_QUANTIZATION, RADIUS_FRACTION, SPREAD_FRACTION
from cchsal.neighbors import check_pairs, check_radius
from cchsal.smooth import SMOOTH_CUTOFF

__all__ = ["QUANTIZATIONS", "CCHSettings", "EqualPointsError", "bins_for", "cch_radius", "check_bins", "check_cch_options", "resolve_cch_settings"]

QUANTIZATIONS = ("uniform", "clipped")


class EqualPointsError(ValueError):
    """All points are equal, so a radius relative to the bounding-box diagonal is 0."""


def bins_for(n: int) -> int:
    """Number of CCH bins for ``n`` points, the paper's ``k = (N²/2)^(2/(log10 N + 1))``.

    Parameters
    ----------
    n : int
        Number of points, >= 1.

    Returns
    -------
    k : int
        Rounded to the nearest integer; at least 1. It tends to 10**4 as n grows.

    Raises
    ------
    ValueError, TypeError
        ``n`` not an integer >= 1.

    Examples
    --------
    >>> bins_for(2904), bins_for(35947), bins_for(10**6)
    (931, 1485, 2201)
    """
    n = positive_int(n, "n")
    if n == 1:
        return 1
    k = (n * n / 2.0) ** (2.0 / (math.log10(n) + 1.0))
    return max(1, int(round(k)))


def check_bins(bins) -> int:
    """``bins`` as an int >= 1 whose k x k histograms (one per thread) fit in memory.

    Raises
    ------
    ValueError, TypeError
        For a non-integer, a value < 1, or more bins than memory can hold.
    """
    bins = positive_int(bins, "bins")
    copies = numba.get_num_threads() + 2  # a partial histogram per thread, the total, P
    check_allocation(copies * 8.0 * bins * bins, f"bins={bins:,} ({copies} histograms of {bins:,} x {bins:,})")
    return bins


def check_spread(spread) -> float:
    """``spread`` as a float that is finite and >= 0."""
    if isinstance(spread, bool) or not isinstance(spread, numbers.Real) or not math.isfinite(spread) or spread < 0:
        raise ValueError(f"spread must be a finite number >= 0; got {spread!r}")
    return float(spread)


def check_cch_options(*, radius=None, radius_fraction=None, bins=None, quantization: str = DEFAULT_QUANTIZATION,
                      clip_percentiles=CLIP_PERCENTILES, spread=None, neighbors=None) -> None:  # fmt: skip
    """The CCH options alone, checked before any data is read or any curvature computed.

    Raises
    ------
    ValueError, TypeError
        Both ``radius`` and ``radius_fraction``; a radius or fraction that is not a finite
        number > 0; bins not an integer >= 1 (or too many for memory); an unknown
        quantization; clip percentiles not ``0 <= lo < hi <= 100`` (``"clipped"`` only);
        ``spread`` not a finite number >= 0 (``None``: the method has no spread step);
        ``neighbors`` not ``"auto"``, ``"all"`` or an integer >= 1 (``None``: not given).
    """
    if radius is not None and radius_fraction is not None:
        raise ValueError("give radius or radius_fraction, not both")
    if radius is not None:
        check_radius(radius)
    positive(radius_fraction, "radius_fraction", allow_none=True)
    if bins is not None:
        check_bins(bins)
    one_of(quantization, "quantization", QUANTIZATIONS)
    if quantization == "clipped":
        percentile_pair(clip_percentiles)
    if spread is not None:
        check_spread(spread)
    if neighbors is not None:
        check_neighbors(neighbors)


def cch_radius(points, *, radius=None, radius_fraction=None, diagonal: float | None = None) -> float:
    """The CCH ball radius of ``points``: ``radius``, or ``radius_fraction`` x the bounding-box diagonal.

    Parameters
    ----------
    points : (n, 3) float
    radius : float, optional
        In model units; returned as it is (checked).
    radius_fraction : float, optional
        Fraction of the bounding-box diagonal; default
        :data:`cchsal.defaults.RADIUS_FRACTION` (0.04, the paper's).
    diagonal : float, optional
        The bounding-box diagonal when the caller measured it already (the tiled engine's
        scan); default that of ``points``.

    Returns
    -------
    float
        In model units. Raises ValueError or TypeError for both given, a value that is not
        a finite number > 0, or all points equal without ``radius`` (:class:`EqualPointsError`).
    """
    check_cch_options(radius=radius, radius_fraction=radius_fraction)
    if radius is not None:
        return check_radius(radius)
    fraction = RADIUS_FRACTION if radius_fraction is None else float(radius_fraction)
    diagonal = bbox_diagonal(as_points(points)) if diagonal is None else float(diagonal)
    radius = fraction * diagonal
    if radius == 0.0:
        default = " (4 % of the bounding-box diagonal)" if radius_fraction is None else ""
        raise EqualPointsError(
            f"all points are equal, so the default radius{default} is 0, as is any radius relative to the "
            "bounding-box diagonal; give radius explicitly"
        )
    if not radius <= MAX_COORDINATE:
        raise ValueError(
            f"radius_fraction {fraction:g} x the bounding-box diagonal is {radius:g}, beyond {MAX_COORDINATE:g} "
            "(its square overflows float64); a fraction of 1 already puts every point in every ball"
        )
    return radius


@dataclass(frozen=True)
class CCHSettings:
    """The numbers of one CCH run, resolved from the options and the data (:func:`resolve_cch_settings`).

    Attributes
    ----------
    radius : float
        Ball radius r, in model units.
    bins : int
        Number of bins k.
    quantization : {"uniform", "clipped"}
    clip_percentiles : (float, float)
        Percentiles bounding the ``"clipped"`` quantization.
    spread : float or None
        The regional CCH's Gaussian spread, ``sigma = spread x radius`` (0: no spread step);
        ``None`` for the paper's CCH, which has none.
    radius_fraction : float or None
        The fraction of the bounding-box diagonal the radius came from; ``None`` when the
        radius was given in model units.
    neighbors : int or None
        The regional CCH's sampled balls (:mod:`cchsal.ball_sampling`): the spread reads
        at most this many neighbors per ball, the histogram and the information a quarter as
        many; ``None`` reads every pair (the exact regional CCH, and the paper's CCH).
    seed : int
        The draw of the sampled balls.
    """

    radius: float
    bins: int
    quantization: str = DEFAULT_QUANTIZATION
    clip_percentiles: tuple = CLIP_PERCENTILES
    spread: float | None = None
    radius_fraction: float | None = None
    neighbors: int | None = None
    seed: int = 0

    @property
    def sigma(self) -> float:
        """The spread's Gaussian sigma in model units (0 without a spread step)."""
        return (self.spread or 0.0) * self.radius

    @property
    def spread_radius(self) -> float:
        """The radius of the spread's ball, ``SMOOTH_CUTOFF x sigma`` (0 without a spread step)."""
        return SMOOTH_CUTOFF * self.sigma

    @property
    def grid_radius(self) -> float:
        """The largest ball a run walks: the CCH ball or the spread's."""
        return max(self.radius, self.spread_radius)

    def parameters(self) -> dict:
        """``radius``, ``bins``, ``quantization`` (and ``spread``), as :class:`cchsal.SaliencyResult` reports them."""
        out = {"radius": float(self.radius), "bins": int(self.bins), "quantization": self.quantization}
        if self.spread is not None:
            out["spread"] = float(self.spread)
            out["neighbors"] = "all" if self.neighbors is None else int(self.neighbors)
        return out


def resolve_cch_settings(
    points,
    *,
    radius=None,
    radius_fraction=None,
    bins=None,
    quantization: str = DEFAULT_QUANTIZATION,
    clip_percentiles=CLIP_PERCENTILES,
    spread=SPREAD_FRACTION,
    n_points: int | None = None,
    diagonal: float | None = None,
    neighbors="all",
    seed: int = 0,
) -> CCHSettings:
    """The :class:`CCHSettings` of a CCH run on ``points``, every option checked and the pair budget passed.

    Parameters
    ----------
    points : (m, 3) float
        The cloud, or a sample of it with ``n_points`` and ``diagonal`` given (the tiled
        engine's scan).
    radius, radius_fraction
        As in :func:`cch_radius`: default 4 % of the bounding-box diagonal.
    bins : int, optional
        Default :func:`bins_for` ``(n)``.
    quantization : {"uniform", "clipped"}
    clip_percentiles : (2,) float
    spread : float or None
        The regional CCH's spread (default :data:`cchsal.defaults.SPREAD_FRACTION`);
        ``None`` for the paper's CCH.
    n_points : int, optional
        Points of the whole cloud when ``points`` is a sample; default ``m``.
    diagonal : float, optional
        Bounding-box diagonal of the whole cloud when ``points`` is a sample.
    neighbors : "all", "auto" or int
        The regional CCH's sampled balls: ``"all"`` reads every pair (exact), an integer M
        at most M neighbors per ball (:mod:`cchsal.ball_sampling`), ``"auto"``
        :data:`cchsal.ball_sampling.AUTO_NEIGHBORS`. The paper's CCH (``spread=None``)
        reads every pair.
    seed : int
        The draw of the sampled balls, in ``[0, 2^64)``.

    Returns
    -------
    CCHSettings

    Raises
    ------
    ValueError, TypeError
        What :func:`check_cch_options` and :func:`cch_radius` raise; a CCH ball or a spread
        ball beyond the pair budget (:func:`cchsal.neighbors.check_pairs`, with the pairs
        the sampled balls read); ``neighbors`` not ``"all"``, ``"auto"`` or an integer >= 1,
        or not ``"all"`` for the paper's CCH.
    """

    check_cch_options(radius=radius, radius_fraction=radius_fraction, bins=bins, quantization=quantization,
                      clip_percentiles=clip_percentiles, spread=spread)  # fmt: skip
    points = as_points(points)
    n = len(points) if n_points is None else positive_int(n_points, "n_points")
    m = resolve_neighbors(neighbors)
    seed = check_seed(seed)
    if m is not None and spread is None:
        raise ValueError(f"neighbors applies to the regional CCH (method 'cch') only; got neighbors={neighbors!r}")
    r = cch_radius(points, radius=radius, radius_fraction=radius_fraction, diagonal=diagonal)
    fraction = None
    # the pair budget, before any pass: a radius far beyond the spacing is N^2 pairs; the
    # regional CCH's way out is to sample the balls
    way_out = None
    if spread is not None and m is None:
        way_out = f"or sample the balls with neighbors (e.g. 'auto': at most {AUTO_NEIGHBORS} neighbors read per ball)"
    if radius is not None:
        check_pairs(points, r, "radius", n_total=n_points, neighbors=m, way_out=way_out)
    else:
        fraction = RADIUS_FRACTION if radius_fraction is None else float(radius_fraction)
        check_pairs(points, r, "radius_fraction", n_total=n_points, label=f"radius_fraction {fraction:g} (r = {r:.4g})",
                    neighbors=m, way_out=way_out)  # fmt: skip
    spread = None if spread is None else check_spread(spread)
    if spread is not None and SMOOTH_CUTOFF * spread > 1.0:
        ball = SMOOTH_CUTOFF * spread * r
        check_pairs(points, ball, "spread", n_total=n_points, neighbors=m, way_out=way_out,
                    label=f"spread {spread:g} (its ball: {SMOOTH_CUTOFF:g} x spread x r = {ball:.4g})")  # fmt: skip
    clip = tuple(percentile_pair(clip_percentiles)) if quantization == "clipped" else tuple(CLIP_PERCENTILES)
    return CCHSettings(
        radius=float(r), bins=bins_for(n) if bins is None else int(bins), quantization=quantization,
        clip_percentiles=clip, spread=spread, radius_fraction=fraction, neighbors=m, seed=seed,
    )  # fmt: skip


#: The options' defaults in :func:`resolve_cch_settings`: beside ``settings`` they count as not given.
_DEFAULTS = {"quantization": DEFAULT_QUANTIZATION, "clip_percentiles": CLIP_PERCENTILES, "spread": SPREAD_FRACTION,
             "neighbors": "auto"}  # fmt: skip


def _is_default(name, value) -> bool:
    if name not in _DEFAULTS:
        return False
    try:
        return tuple(value) == tuple(_DEFAULTS[name]) if name == "clip_percentiles" else value == _DEFAULTS[name]
    except TypeError:
        return False


def settings_or_options(settings, points, **options) -> CCHSettings:
    """``settings`` as given (with no option beside it), or those the options resolve to on ``points``.

    For the functions that take either a :class:`CCHSettings` or the loose options; an
    option left at ``None`` or at its default counts as not given.

    Raises
    ------
    TypeError
        ``settings`` is not a :class:`CCHSettings`, or options are given beside it.
    """
    if settings is None:
        return resolve_cch_settings(points, **options)
    if not isinstance(settings, CCHSettings):
        raise TypeError(f"settings must be a CCHSettings (cchsal.settings.resolve_cch_settings); got {type(settings).__name__}")
    given = [name for name, value in options.items() if value is not None and not _is_default(name, value)]
    if given:
        raise TypeError(f"give settings or {', '.join(given)}, not both")
    return settings

"""The saliency methods: one table from name to function, read by the pipeline, the CLI and the docs.

:data:`METHODS` maps each name (``"cch"``, ``"lee"``, ...) to a :class:`Method` row.
:func:`cchsal.saliency` and :func:`cchsal.saliency_details` look the name up there, the
CLI's ``--method`` choices are its keys, and the README's method table is checked against
it (``tests/test_pipeline.py``).

Names
-----
A method is named by its :data:`METHODS` key, hyphenated (``"cch-paper"``), as the CLI's
``--method`` spells it. Its row function here is the key in snake case plus ``_method``
(:func:`cch_paper_method`), a name no module and no array-level function has. The
array-level function a row runs (arrays in, saliency out) is named for what it computes,
``<algorithm>_saliency``; where that spelling is a key in snake case plus ``_saliency``, it
computes that method (:func:`cchsal.cch.cch_paper_saliency` is ``"cch-paper"``,
:func:`cchsal.lee.lee_saliency` is ``"lee"``); the default ``"cch"``, the regional CCH, is
:func:`cchsal.regional.regional_cch_saliency`. :attr:`Method.computes` names it for each row.

Adding a method
---------------
Write one function with the shared signature and add one row::

    def my_method_method(points, faces=None, *, curvature="auto", my_option=1.0) -> SaliencyResult:
        ...

    METHODS["my-method"] = Method("my-method", my_method_method, "one line for the docs", ...)

(or add it to the literal table at the bottom of this module).

The shared signature
~~~~~~~~~~~~~~~~~~~~
``fn(points, faces=None, *, curvature="auto", **options) -> SaliencyResult``

- ``points`` : (n, 3) float64, C-contiguous, finite — the pipeline has already passed it
  through :func:`cchsal._validate.as_points`.
- ``faces`` : (f, 3) int64 with indices in ``[0, n)``, or ``None`` for a point cloud (an
  empty face list arrives as ``None``). A row with ``needs_faces=True`` is never called
  without faces: the pipeline refuses first, with a message naming the method.
- ``curvature`` : an estimator name (one of the row's ``curvature_methods``) or an (n,)
  array of precomputed values; methods that use no curvature take ``curvature=None`` and
  the row says ``curvature=None``. :func:`curvature_values` resolves either form.
- ``options`` : the method's own keyword-only options, each with a default resolved from
  the data (``None`` meaning "derive it"). Unknown options are refused by the pipeline with
  a TypeError naming the method and the options it takes (read from the signature).
- Returns a :class:`SaliencyResult` with ``saliency`` (n,) float64 in input order,
  ``curvature`` the per-point values it used (or ``None``), the estimator name in
  ``curvature_method`` (``"given"`` for an array), the resolved options in
  ``parameters`` (the CLI prints them as they are) and seconds per step in ``timings``.
- Raises ``ValueError`` / ``TypeError`` for bad values with a message naming the argument;
  the CLI turns those into a one-line error and exit code 1.

A row only describes; it holds no state, so the table is safe to read from any thread.
"""

from __future__ import annotations

import inspect
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cchsal._deprecation import module_getattr
from cchsal._validate import as_points, one_of, positive
from cchsal.baselines import cluster_saliency, spectral_saliency, surface_variation_saliency
from cchsal.baselines.cluster import DEFAULT_NEIGHBORS, default_clusters
from cchsal.baselines.spectral import DEFAULT_EIGENVALUES, DEFAULT_TARGET_VERTICES
from cchsal.baselines.surface_variation import default_scales

from cchsal.cch import cch_paper_saliency
from cchsal.curvature import GAUSSIAN_METHODS as GAUSSIAN_ESTIMATORS, MEAN_METHODS as MEAN_ESTIMATORS, curvature_values
from cchsal.defaults import CLIP_PERCENTILES, DEFAULT_QUANTIZATION, LEE_SCALES, SPREAD_FRACTION
from cchsal.lee import lee_default_eps, lee_saliency
from cchsal.neighbors import check_pairs
from cchsal.regional import regional_cch_saliency, sampled_regional_cch_saliency
from cchsal.settings import CCHSettings, EqualPointsError, cch_radius, check_cch_options, settings_or_options  # noqa: F401 - cch_radius is public here too


@dataclass
class SaliencyResult:
    """Saliency and what it was computed from.

    Attributes
    ----------
    saliency : (n,) float64
    curvature : (n,) float64 or None
        The per-point curvature the method used: Gaussian for ``"cch"`` and
        ``"cch-paper"``, signed mean for ``"lee"``; ``None`` for a method that uses none.
    method : str
        The :data:`METHODS` key.
    curvature_method : str or None
        Estimator name, ``"given"`` for precomputed values, ``None`` without curvature.
    parameters : dict
        The method's options as resolved from the data (for ``"cch"``: ``radius``,
        ``bins``, ``quantization``; for ``"lee"``: ``eps``, ``scales``), in the order the
        CLI prints them.
    timings : dict of str to float
        Seconds per step (``"curvature"``, ``"saliency"``).
    sampled_share : float or None
        Sampled balls (``"cch"`` with ``neighbors`` other than ``"all"``): the share of the
        points whose ball was sampled; 0 when every ball was read whole (the exact result).
        None for every other run.
    """

    saliency: np.ndarray
    curvature: np.ndarray | None
    method: str
    curvature_method: str | None
    parameters: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    sampled_share: float | None = None

    @property
    def radius(self) -> float | None:
        """CCH ball radius (``parameters["radius"]``), ``None`` for other methods."""
        return self.parameters.get("radius")

    @property
    def bins(self) -> int | None:
        """CCH bins (``parameters["bins"]``), ``None`` for other methods."""
        return self.parameters.get("bins")

    @property
    def quantization(self) -> str | None:
        """CCH quantization (``parameters["quantization"]``), ``None`` for other methods."""
        return self.parameters.get("quantization")


@dataclass(frozen=True)
class Method:
    """One row of :data:`METHODS`.

    Attributes
    ----------
    name : str
        The key, as the CLI's ``--method`` spells it.
    function : callable
        ``fn(points, faces=None, *, curvature=..., **options) -> SaliencyResult``.
    summary : str
        One line for ``--help`` and the docs.
    curvature : {"gaussian", "mean"} or None
        The kind of curvature the method reads; ``None`` if it reads none.
    curvature_methods : tuple of str
        Estimator names ``curvature=`` accepts (an (n,) array is accepted too when
        ``curvature`` is not ``None``).
    needs_faces : bool
        True if the method needs triangles (a point cloud is refused).
    reference : str
        Where the method comes from.
    computes : str
        The array-level function the row runs, as a dotted name (module docstring, "Names").
    """

    name: str
    function: Callable[..., SaliencyResult]
    summary: str
    curvature: str | None = None
    curvature_methods: tuple = ()
    needs_faces: bool = False
    reference: str = ""
    computes: str = ""

    @property
    def options(self) -> tuple:
        """The keyword options of :attr:`function` besides ``curvature``, in order."""
        parameters = inspect.signature(self.function).parameters.values()
        return tuple(p.name for p in parameters if p.kind is p.KEYWORD_ONLY and p.name != "curvature")

    def check_options(self, options: dict) -> None:
        """Raise TypeError if ``options`` holds a name :attr:`function` does not take."""
        unknown = [name for name in options if name not in self.options]
        if unknown:
            takes = ", ".join(self.options) or "no options"
            raise TypeError(f"method {self.name!r} takes {takes}; got {', '.join(map(repr, unknown))}")


# --------------------------------------------------------------------------- the methods


def _cch_inputs(points, faces, curvature, settings, options: dict):
    """The CCH methods' settings, resolved (options and pair budget checked) before the curvature is
    computed, then the curvature; with the seconds of the curvature."""
    try:
        settings = settings_or_options(settings, as_points(points), **options)
    except EqualPointsError:
        # a cloud too small for its estimator (a single point) is named by the estimator first
        curvature_values(points, faces, curvature, kind="gaussian", method="CCH saliency")
        raise
    t0 = time.perf_counter()
    values, curvature_method = curvature_values(points, faces, curvature, kind="gaussian", method="CCH saliency")
    return settings, values, curvature_method, time.perf_counter() - t0


def cch_method(
    points,
    faces=None,
    *,
    curvature="auto",
    radius: float | None = None,
    radius_fraction: float | None = None,
    bins: int | None = None,
    quantization: str = DEFAULT_QUANTIZATION,
    clip_percentiles=CLIP_PERCENTILES,
    spread: float = SPREAD_FRACTION,
    neighbors="auto",
    settings: CCHSettings | None = None,
) -> SaliencyResult:
    """Regional CCH saliency of Gaussian curvature, cchsal's default: ``"cch"``.

    The paper's histogram (same curvature, radius, bins and quantization as
    :func:`cch_paper_method`), then the mean self-information ``-log P`` of each point's bin pairs
    over its ball, spread by a Gaussian of ``sigma = spread x radius``
    (:func:`cchsal.regional.regional_cch_saliency`; measured in benchmarks/log/saliency-default.md).

    Parameters
    ----------
    points, faces, curvature
        As in the module docstring; ``curvature`` names a Gaussian estimator.
    radius, radius_fraction, bins, quantization, clip_percentiles
        As in :func:`cch_paper_method`.
    spread : float
        Gaussian spread as a fraction of the radius; default 0.5
        (:data:`cchsal.defaults.SPREAD_FRACTION`); 0 turns it off.
    neighbors : "auto", int or "all"
        Sampled balls (:mod:`cchsal.ball_sampling`, docs/neighbors.md): the spread reads at
        most this many neighbors per ball, the histogram and the information a quarter as many,
        drawn reproducibly, so that the cost grows with the points and not with the balls.
        ``"auto"`` (the default): :data:`cchsal.ball_sampling.AUTO_NEIGHBORS`; ``"all"``
        reads every pair: the exact regional CCH (:func:`cchsal.regional.regional_cch_saliency`).
        A value at least four times the largest ball is the exact result too (to 1e-12).
    settings : CCHSettings, optional
        All of the above at once (:func:`cchsal.settings.resolve_cch_settings`).

    Returns
    -------
    SaliencyResult
        ``parameters``: ``radius``, ``bins``, ``quantization``, ``spread``, ``neighbors``.

    Raises
    ------
    ValueError
        Both ``radius`` and ``radius_fraction``; a default radius of 0 (all points equal);
        ``spread < 0``; anything :func:`cchsal.cch.cch_histogram` refuses.
    """
    options = dict(radius=radius, radius_fraction=radius_fraction, bins=bins, quantization=quantization,
                   clip_percentiles=clip_percentiles, spread=spread, neighbors=neighbors)  # fmt: skip
    settings, values, curvature_method, seconds = _cch_inputs(points, faces, curvature, settings, options)
    timings = {"curvature": seconds}
    t0 = time.perf_counter()
    sampled_share = None
    if settings.neighbors is None:
        s = regional_cch_saliency(points, values, settings=settings)
    else:
        s, details = sampled_regional_cch_saliency(points, values, settings=settings, neighbors=settings.neighbors,
                                                   seed=settings.seed, details=True)  # fmt: skip
        sampled_share = details["sampled_share"]
    timings["saliency"] = time.perf_counter() - t0
    parameters = settings.parameters()
    return SaliencyResult(s, values, "cch", curvature_method, parameters, timings, sampled_share)


def cch_paper_method(
    points,
    faces=None,
    *,
    curvature="auto",
    radius: float | None = None,
    radius_fraction: float | None = None,
    bins: int | None = None,
    quantization: str = DEFAULT_QUANTIZATION,
    clip_percentiles=CLIP_PERCENTILES,
    settings: CCHSettings | None = None,
) -> SaliencyResult:
    """CCH saliency exactly as the paper (docs/method.rst, section 'CCH saliency', eqs. 1–5) of Gaussian curvature: ``"cch-paper"``.

    :func:`cchsal.cch.cch_paper_saliency` with the pipeline's defaults (radius 4 % of the bbox
    diagonal, ``bins_for(n)`` bins, uniform quantization), bit for bit the default of
    cchsal before the regional pipeline (:func:`cch_method`) replaced it.

    Parameters
    ----------
    points, faces, curvature
        As in the module docstring; ``curvature`` names a Gaussian estimator.
    radius : float, optional
        Ball radius in model units; default ``radius_fraction`` × bbox diagonal.
    radius_fraction : float, optional
        Ball radius as a fraction of the bounding-box diagonal; default 0.04
        (:data:`cchsal.defaults.RADIUS_FRACTION`).
    bins : int, optional
        Bins k; default :func:`cchsal.cch.bins_for` ``(n)``.
    quantization : {"uniform", "clipped"}
    clip_percentiles : (2,) float
    settings : CCHSettings, optional
        All of the above at once (:func:`cchsal.settings.resolve_cch_settings`, with
        ``spread=None``).

    Returns
    -------
    SaliencyResult
        ``parameters``: ``radius``, ``bins``, ``quantization``.

    Raises
    ------
    ValueError
        Both ``radius`` and ``radius_fraction``; a default radius of 0 (all points equal);
        anything :func:`cchsal.cch.cch_paper_saliency` refuses.
    """
    options = dict(radius=radius, radius_fraction=radius_fraction, bins=bins, quantization=quantization,
                   clip_percentiles=clip_percentiles, spread=None)  # fmt: skip
    settings, values, curvature_method, seconds = _cch_inputs(points, faces, curvature, settings, options)
    timings = {"curvature": seconds}
    t0 = time.perf_counter()
    s = cch_paper_saliency(points, values, settings=settings)
    timings["saliency"] = time.perf_counter() - t0
    parameters = settings.parameters()
    return SaliencyResult(s, values, "cch-paper", curvature_method, parameters, timings)


def _check_lee_balls(points, eps, scales) -> None:
    """Lee's largest ball against the pair budget, before the curvature is computed."""
    points = as_points(points)
    try:
        largest = max(float(s) for s in scales)
    except (TypeError, ValueError):
        return  # lee_saliency names what is wrong with the scales
    base = lee_default_eps(points) if eps is None else eps
    if base > 0 and largest > 0:
        ball = 4.0 * largest * base
        check_pairs(points, ball, "eps", label=f"eps {base:.4g} (the largest scale's ball: 4 x {largest:g} x eps = {ball:.4g})")


def lee_method(points, faces=None, *, curvature="auto", eps: float | None = None, scales=LEE_SCALES) -> SaliencyResult:
    """Mesh saliency of Lee, Varshney and Jacobs 2005 (docs/method.rst, section 'Lee mesh saliency') of mean curvature.

    Parameters
    ----------
    points, faces, curvature
        As in the module docstring; ``curvature`` names a mean-curvature estimator.
    eps : float, optional
        Base scale; default 0.3 % of the bbox diagonal (:data:`cchsal.defaults.LEE_EPS_FRACTION`).
    scales : sequence of float
        Scale multipliers; default (2, 3, 4, 5, 6).

    Returns
    -------
    SaliencyResult
        ``parameters``: ``eps`` (the one used) and ``scales``.

    Raises
    ------
    ValueError
        A Gaussian-only estimator (``"angle_defect"``); anything
        :func:`cchsal.lee.lee_saliency` refuses.
    """
    positive(eps, "eps", allow_none=True)  # before the curvature is computed
    _check_lee_balls(points, eps, scales)
    timings = {}
    t0 = time.perf_counter()
    values, curvature_method = curvature_values(points, faces, curvature, kind="mean", method="Lee saliency")
    timings["curvature"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = lee_saliency(points, values, eps=eps, scales=scales)
    timings["saliency"] = time.perf_counter() - t0
    parameters = {"eps": float(lee_default_eps(points) if eps is None else eps), "scales": tuple(scales)}
    return SaliencyResult(s, values, "lee", curvature_method, parameters, timings)


# --------------------------------------------------------------------------- the baselines (cchsal.baselines)


def _timed(function, *args, **kwargs):
    t0 = time.perf_counter()
    values = function(*args, **kwargs)
    return values, time.perf_counter() - t0


def absh_method(points, faces=None, *, curvature="auto") -> SaliencyResult:
    """``|H|``, the magnitude of the mean curvature (:func:`cchsal.baselines.abs_mean_curvature_saliency`).

    Raises
    ------
    ValueError
        A Gaussian-only estimator; what the curvature estimator refuses.
    """
    (values, curvature_method), seconds = _timed(curvature_values, points, faces, curvature, kind="mean", method="|H|")
    return SaliencyResult(np.abs(values), values, "absh", curvature_method, {}, {"curvature": seconds, "saliency": 0.0})


def absk_method(points, faces=None, *, curvature="auto") -> SaliencyResult:
    """``|K|``, the magnitude of the Gaussian curvature (:func:`cchsal.baselines.abs_gaussian_curvature_saliency`).

    Raises
    ------
    ValueError
        A mean-only estimator; what the curvature estimator refuses.
    """
    (values, curvature_method), seconds = _timed(
        curvature_values, points, faces, curvature, kind="gaussian", method="|K|"
    )
    return SaliencyResult(np.abs(values), values, "absk", curvature_method, {}, {"curvature": seconds, "saliency": 0.0})


def surface_variation_method(points, faces=None, *, scales=None, combine="mean", threshold=None) -> SaliencyResult:
    """Multi-scale surface variation of Pauly et al. 2003 (:func:`cchsal.baselines.surface_variation_saliency`).

    Raises
    ------
    ValueError
        As :func:`cchsal.baselines.surface_variation_saliency`.
    """
    s, seconds = _timed(surface_variation_saliency, points, faces, scales=scales, combine=combine, threshold=threshold)
    resolved = tuple(sorted(set(scales))) if scales is not None else default_scales(len(points))
    parameters = {"scales": resolved, "combine": combine, "threshold": threshold}
    return SaliencyResult(s, None, "surface-variation", None, parameters, {"saliency": seconds})


def spectral_method(points, faces=None, *, target_vertices=None, eigenvalues=None, smoothing=True) -> SaliencyResult:
    """Spectral mesh saliency of Song et al. 2014 (:func:`cchsal.baselines.spectral_saliency`).

    Raises
    ------
    ValueError
        No faces; as :func:`cchsal.baselines.spectral_saliency`.
    """
    target_vertices = DEFAULT_TARGET_VERTICES if target_vertices is None else target_vertices
    eigenvalues = DEFAULT_EIGENVALUES if eigenvalues is None else eigenvalues
    s, seconds = _timed(
        spectral_saliency, points, faces, target_vertices=target_vertices, eigenvalues=eigenvalues, smoothing=smoothing
    )
    parameters = {"target_vertices": target_vertices, "eigenvalues": eigenvalues, "smoothing": smoothing}
    return SaliencyResult(s, None, "spectral", None, parameters, {"saliency": seconds})


def cluster_method(points, faces=None, *, clusters=None, neighbors=None, rng=0) -> SaliencyResult:
    """Cluster-based point set saliency of Tasse et al. 2015 (:func:`cchsal.baselines.cluster_saliency`).

    Raises
    ------
    ValueError
        As :func:`cchsal.baselines.cluster_saliency`.
    """
    clusters = default_clusters(len(points)) if clusters is None else clusters
    neighbors = DEFAULT_NEIGHBORS if neighbors is None else neighbors
    s, seconds = _timed(cluster_saliency, points, faces, clusters=clusters, neighbors=neighbors, rng=rng)
    parameters = {"clusters": clusters, "neighbors": neighbors}
    return SaliencyResult(s, None, "cluster", None, parameters, {"saliency": seconds})


#: name -> :class:`Method`. The pipeline, the CLI's ``--method`` and the docs read this.
METHODS: dict[str, Method] = {
    row.name: row
    for row in (
        Method(
            "cch", cch_method,
            "regional CCH saliency (the default): the paper's histogram, mean -log P of each point's bin pairs, "
            "Gaussian spread over the ball",
            curvature="gaussian", curvature_methods=GAUSSIAN_ESTIMATORS,
            reference="Wei, Gao, Ji, Chen, IEEE Access; Lee et al. 2005 for the spread; benchmarks/log/saliency-default.md",
            computes="cchsal.regional.regional_cch_saliency",
        ),
        Method(
            "cch-paper", cch_paper_method,
            "curvature co-occurrence histogram saliency exactly as the paper (eqs. 1-5)",
            curvature="gaussian", curvature_methods=GAUSSIAN_ESTIMATORS,
            reference="Wei, Gao, Ji, Chen, IEEE Access (the paper)",
            computes="cchsal.cch.cch_paper_saliency",
        ),
        Method(
            "lee", lee_method, "multi-scale center-surround mesh saliency of mean curvature (the paper's baseline)",
            curvature="mean", curvature_methods=MEAN_ESTIMATORS,
            reference="Lee, Varshney, Jacobs, Mesh saliency, SIGGRAPH 2005",
            computes="cchsal.lee.lee_saliency",
        ),
        Method(
            "absh", absh_method, "|H|, the magnitude of the mean curvature",
            curvature="mean", curvature_methods=MEAN_ESTIMATORS,
            reference="curvature magnitude, the baseline of Lee et al. 2005 and the eye-tracking benchmarks",
            computes="cchsal.baselines.abs_mean_curvature_saliency",
        ),
        Method(
            "absk", absk_method, "|K|, the magnitude of the Gaussian curvature",
            curvature="gaussian", curvature_methods=GAUSSIAN_ESTIMATORS,
            reference="curvature magnitude",
            computes="cchsal.baselines.abs_gaussian_curvature_saliency",
        ),
        Method(
            "surface-variation", surface_variation_method,
            "multi-scale surface variation l0/(l0+l1+l2) of PCA neighborhoods (Pauly et al. 2003)",
            reference="Pauly, Keiser, Gross, Multi-scale feature extraction on point-sampled surfaces, Eurographics 2003",
            computes="cchsal.baselines.surface_variation_saliency",
        ),
        Method(
            "spectral", spectral_method,
            "spectral irregularity of the mesh Laplacian's log spectrum (Song et al. 2014; meshes only)",
            needs_faces=True,
            reference="Song, Liu, Martin, Rosin, Mesh saliency via spectral processing, ACM TOG 2014",
            computes="cchsal.baselines.spectral_saliency",
        ),
        Method(
            "cluster", cluster_method,
            "cluster uniqueness and spatial distribution of FPFH clusters (Tasse et al. 2015)",
            reference="Tasse, Kosinka, Dodgson, Cluster-based point set saliency, ICCV 2015",
            computes="cchsal.baselines.cluster_saliency",
        ),
    )
}  # fmt: skip


def get(name: str) -> Method:
    """The :data:`METHODS` row called ``name``.

    Raises
    ------
    ValueError
        ``name`` is not a key of :data:`METHODS`.
    """
    one_of(name, "method", tuple(METHODS))
    return METHODS[name]


def curvature_choices() -> tuple:
    """Every estimator name some method accepts, in table order (for the CLI)."""
    names = []
    for row in METHODS.values():
        names.extend(name for name in row.curvature_methods if name not in names)
    return tuple(names)


def check_method_options(method: str, curvature="auto", **options) -> None:
    """Refuse bad options of ``method`` without any geometry: a caller that reads a file can
    check what it was given before it reads (the CLI does).

    Checks what the method would check before its curvature: the options it takes,
    ``curvature`` among its estimators, and the scalar options of the CCH methods
    (``radius``, ``radius_fraction``, ``bins``, ``quantization``, ``spread``) and of Lee
    (``eps``). What depends on the data (the pair budget, a radius of 0) waits for it.

    Raises
    ------
    ValueError, TypeError
        As :func:`cchsal.saliency_details` would for the same options, naming the argument.
    """
    row = get(method)
    row.check_options(options)
    if isinstance(curvature, str):
        if row.curvature is None and curvature != "auto":
            raise ValueError(f"method {method!r} uses no curvature; got curvature={curvature!r}")
        if row.curvature is not None and curvature not in row.curvature_methods:
            raise ValueError(
                f"curvature must be one of {', '.join(map(repr, row.curvature_methods))} for method {method!r} "
                f"({row.curvature} curvature); got {curvature!r}"
            )
    if row.function in (cch_method, cch_paper_method):
        check_cch_options(**{name: value for name, value in options.items() if name != "settings"})
    elif row.function is lee_method:
        positive(options.get("eps"), "eps", allow_none=True)
# The row functions' former names (cchsal.methods.cch, .lee, ...), which read as the modules
# cchsal.cch and cchsal.lee: they warn (docs/design.md, "Names").
__getattr__ = module_getattr(__name__, {
    old: f"{__name__}.{old}_method"
    for old in ("cch", "cch_paper", "lee", "absh", "absk", "surface_variation", "spectral", "cluster")
})  # fmt: skip

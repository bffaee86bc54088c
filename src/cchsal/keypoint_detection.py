"""Salient keypoints: the most salient point of each neighborhood, repeatable across scans.

:func:`keypoints` turns any saliency field into keypoints: optionally smoothed
(:func:`cchsal.smooth.gaussian_smooth`), then non-maximum suppression over a ball (:func:`local_maxima`:
a point is kept when no point of its closed ball has a higher response), then the
strongest ``count`` maxima, strongest first. The field is one of the package's saliency
methods (``method=``, computed by :func:`cchsal.saliency`) or any (n,) array the caller
passes (``saliency=``).

Scales come from the data: :func:`point_spacing` is the median distance from a point to
its nearest neighbor, and the suppression radius defaults to
:data:`NMS_RADIUS_SPACINGS` spacings. benchmarks/log/keypoints.md measures the choice with Tombari
et al.'s repeatability protocol (``benchmarks/bench_keypoints.py``) and says what it trades
away: a small suppression radius repeats best but packs keypoints closer together.

:func:`coarse_register` uses them: FPFH descriptors at the keypoints, RANSAC on feature
matches (Open3D, the ``keypoints`` extra), from any initial pose.

References
----------
.. [1] F. Tombari, S. Salti, L. Di Stefano, "Performance evaluation of 3D keypoint
   detectors", International Journal of Computer Vision 102, 2013.
.. [2] Y. Zhong, "Intrinsic shape signatures: a shape descriptor for 3D object
   recognition", ICCV Workshops, 2009.
.. [3] R. B. Rusu, N. Blodow, M. Beetz, "Fast point feature histograms (FPFH) for 3D
   registration", ICRA 2009.
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

import cchsal._optional as extras
from cchsal._threads import run_tasks, task_bounds
from cchsal._deprecation import ALIASES, warn
from cchsal._validate import as_faces, as_points, as_values, from_local_transform, local_frame, positive, positive_int
from cchsal.defaults import KEYPOINT_METHOD, NMS_RADIUS_SPACINGS
from cchsal.neighbors import build_grid, check_pairs, check_radius
from cchsal.pipeline import saliency as saliency_of
from cchsal.smooth import gaussian_smooth
from cchsal.walk import ball_ranges, point, range_buffers, squared_distance

__all__ = [
    "keypoints", "check_keypoint_options", "point_spacing", "local_maxima", "coarse_register", "CoarseResult", "NMS_RADIUS_SPACINGS",
]

# The default non-maximum-suppression radius, NMS_RADIUS_SPACINGS point spacings
# (:func:`point_spacing`), is cchsal.defaults.NMS_RADIUS_SPACINGS (measured in benchmarks/log/keypoints.md).
#: Gaussian smoothing is truncated at this many standard deviations.
SMOOTHING_TRUNCATE = 3.0
#: When fewer than ``count`` maxima exist, the radius shrinks by this factor per step.
_RADIUS_SHRINK = np.sqrt(2.0)
#: Clouds of this many points or more estimate the spacing on every (n // this)-th point.
_SPACING_SAMPLE = 50000


@njit(cache=True, nogil=True)
def _strict_maxima_kernel(start, stop, keep, rank, radius, grid, max_ranges):
    # rank[s]: distinct integers (higher = stronger); a point is kept when no other point of
    # its closed ball outranks it.
    r2 = radius * radius
    lo_buf, hi_buf = range_buffers(max_ranges)
    for i in range(start, stop):
        px, py, pz = point(grid, i)
        mine = rank[i]
        n_ranges = ball_ranges(grid, px, py, pz, radius, lo_buf, hi_buf)
        alive = True
        t = 0
        while t < n_ranges and alive:
            j = lo_buf[t]
            end = hi_buf[t]
            while j < end:
                if rank[j] > mine:
                    if squared_distance(grid, j, px, py, pz) <= r2:
                        alive = False
                        break
                j += 1
            t += 1
        keep[i] = alive


def point_spacing(points) -> float:
    """Median distance from a point to its nearest other point: the cloud's point spacing.

    Coincident points (distance 0) are left out, so duplicated scan points do not shrink
    it. Clouds of 100,000 points or more estimate it on every ``(n // 50000)``-th point.

    Parameters
    ----------
    points : (n, 3) float
        At least 2 points.

    Returns
    -------
    float
        > 0, in model units.

    Raises
    ------
    ValueError
        If ``points`` is malformed, holds fewer than 2 points, or all points coincide.

    Examples
    --------
    >>> import numpy as np
    >>> grid = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0), [0.0]), -1).reshape(-1, 3)
    >>> point_spacing(0.5 * grid)
    0.5
    """
    from scipy.spatial import cKDTree

    points = as_points(points, min_count=2)
    sample = points[:: max(1, len(points) // _SPACING_SAMPLE)]
    tree = cKDTree(points)
    # k = 3 so that one exact duplicate still leaves a distinct neighbor
    distance, _ = tree.query(sample, k=min(3, len(points)), workers=-1)
    nearest = np.where(distance[:, 1] > 0, distance[:, 1], distance[:, -1])
    nearest = nearest[nearest > 0]
    if nearest.size == 0:
        raise ValueError("points all coincide (or are duplicated in pairs): the point spacing is 0; give radius")
    return float(np.median(nearest))


def _on_grid(points, radius):
    grid = build_grid(points, radius)
    return grid, grid.order


def _strength_rank(points, response) -> np.ndarray:
    """Distinct integer ranks: by response, ties broken by (x, y, z), never by input order."""
    order = np.lexsort((points[:, 2], points[:, 1], points[:, 0], response))
    rank = np.empty(len(points), dtype=np.int64)
    rank[order] = np.arange(len(points), dtype=np.int64)
    return rank


def local_maxima(points, response, radius) -> np.ndarray:
    """Points whose response is the largest of their closed ball, strongest first.

    Parameters
    ----------
    points : (n, 3) float
    response : (n,) float
    radius : float
        Ball radius in model units, >= 0 (0 keeps every point).

    Returns
    -------
    indices : (m,) int64
        Into ``points``, by decreasing response. Equal responses are ordered by their
        coordinates (x, then y, then z), so the result does not depend on the input order;
        within one ball only the first of equal responses survives.

    Raises
    ------
    ValueError
        On malformed input or a negative or non-finite ``radius``.

    Examples
    --------
    >>> import numpy as np
    >>> points = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    >>> local_maxima(points, np.array([1.0, 2.0, 0.5, 0.7]), 1.0)
    array([1, 3])
    """
    points = as_points(points)
    response = as_values(response, len(points), "response")
    if isinstance(radius, bool) or not isinstance(radius, numbers.Real):
        raise TypeError(f"radius must be a number >= 0; got {type(radius).__name__}")
    radius = float(radius)
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a finite number >= 0; got {radius}")
    rank = _strength_rank(points, response)
    if radius == 0:
        keep = np.ones(len(points), dtype=np.bool_)
    else:
        grid, order = _on_grid(points, radius)
        sorted_keep = np.zeros(len(points), dtype=np.bool_)
        arguments = (sorted_keep, np.ascontiguousarray(rank[order]), radius, grid.kernel, grid.max_ranges())
        run_tasks(_strict_maxima_kernel, *task_bounds(len(points)), arguments)
        keep = np.empty_like(sorted_keep)
        keep[order] = sorted_keep
    indices = np.flatnonzero(keep)
    return indices[np.argsort(-rank[indices], kind="stable")].astype(np.int64)


def _count(n, count, fraction):
    if count is not None and fraction is not None:
        raise ValueError("give count or fraction, not both")
    if count is not None:
        count = positive_int(count, "count")
        if count > n:
            raise ValueError(f"count must be at most the number of points ({n}); got {count}")
        return count
    if fraction is not None:
        if isinstance(fraction, bool) or not isinstance(fraction, numbers.Real):
            raise TypeError(f"fraction must be a number in (0, 1]; got {type(fraction).__name__}")
        fraction = float(fraction)
        if not (0.0 < fraction <= 1.0):
            raise ValueError(f"fraction must be in (0, 1]; got {fraction}")
        return int(min(n, max(1, np.floor(fraction * n + 0.5))))
    return None


def check_keypoint_options(*, count=None, fraction=None, radius=None, threshold=None, smoothing=None) -> None:
    """The options of :func:`keypoints` that need no points, checked (the CLI, before it reads).

    Raises
    ------
    ValueError, TypeError
        As :func:`keypoints`: a ``count`` below 1, a ``fraction`` outside (0, 1], both, a
        ``radius`` or ``smoothing`` that is not a finite number > 0, a non-finite ``threshold``.
    """
    _count(count if count is not None else 1, count, fraction)  # n = count: only "count > n" needs the points
    if radius is not None:
        check_radius(radius)
    if smoothing is not None:
        positive(smoothing, "smoothing")
    if threshold is not None:
        if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real):
            raise TypeError(f"threshold must be a number; got {type(threshold).__name__}")
        if not np.isfinite(float(threshold)):
            raise ValueError(f"threshold must be finite; got {float(threshold)}")


def keypoint_response(points, faces=None, *, saliency=None, method=KEYPOINT_METHOD, smoothing=None, options=None):
    """The field :func:`keypoints` suppresses: the saliency, optionally Gaussian-smoothed.

    Parameters are those of :func:`keypoints`.

    Returns
    -------
    (n,) float64
    """
    points = as_points(points)
    if saliency is None:
        if not isinstance(method, str):
            raise TypeError(f"method must be a saliency method name; got {type(method).__name__}")
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict of saliency options; got {type(options).__name__}")
        values = saliency_of(points, faces, method=method, **(options or {}))
    else:
        if options:
            raise ValueError("options are for the saliency method; they cannot apply to a given saliency")
        values = as_values(saliency, len(points), "saliency")
    if smoothing is not None:
        values = gaussian_smooth(points, values, positive(smoothing, "smoothing"), cutoff=SMOOTHING_TRUNCATE)
    return values


def keypoints(
    points,
    faces=None,
    saliency=None,
    *,
    count=None,
    fraction=None,
    radius=None,
    method: str = KEYPOINT_METHOD,
    threshold=None,
    smoothing=None,
    options=None,
    return_response: bool = False,
):
    """Salient keypoints: maxima of a saliency field over a ball, strongest first.

    Parameters
    ----------
    points : (n, 3) float
        Mesh vertices or point cloud.
    faces : (f, 3) int, optional
        Triangles, passed to the saliency method (some need them); the detector itself
        works on the points.
    saliency : (n,) float, optional
        The field to detect on, one value per point (any scale: only its order matters).
        Default: computed by ``cchsal.saliency(points, faces, method=method, **options)``.
        (The former order ``keypoints(points, saliency)``, a 1-D array second, still works
        and warns.)
    count : int, optional
        Return exactly this many keypoints (at most ``n``). When fewer maxima than that
        exist at ``radius``, the radius shrinks by a factor sqrt(2) until enough do (at
        radius 0 every point is a maximum). With ``threshold``, fewer may pass.
    fraction : float, optional
        Or ``round(fraction * n)`` keypoints (at least 1). Without ``count`` and
        ``fraction``, every maximum at ``radius`` is returned.
    radius : float, optional
        Non-maximum-suppression ball radius in model units, > 0. Default
        :data:`NMS_RADIUS_SPACINGS` × :func:`point_spacing`.
    method : str
        Saliency method name (``"cch-paper"``, ``"cch"``, ``"lee"``, ...), used when
        ``saliency`` is None. Default ``"cch-paper"``, the paper's CCH: its maxima are single
        points and repeat best (``cchsal.defaults.KEYPOINT_METHOD``); the regional ``"cch"``
        spreads them into wide, flat maxima.
    threshold : float, optional
        Keep only maxima whose response is strictly above this (a ``UserWarning`` says so
        when that keeps none).
    smoothing : float, optional
        Gaussian-smooth the field with this standard deviation (model units) first.
        Default none: smoothing measured worse on every model (benchmarks/log/keypoints.md).
    options : dict, optional
        Keyword options of the saliency method.
    return_response : bool
        Also return the response of every point.

    Returns
    -------
    indices : (m,) int64
        Into ``points``, by decreasing response (ties by coordinates, so the result does
        not depend on the input order).
    response : (n,) float64
        Only with ``return_response=True``.

    Raises
    ------
    ValueError
        On malformed points, faces or saliency, a ``count`` above ``n`` or below 1, a
        ``fraction`` outside (0, 1], both ``count`` and ``fraction``, a ``radius`` or
        ``smoothing`` that is not a finite number > 0, a non-finite ``threshold``, or a
        cloud whose spacing is 0 without ``radius``.
    TypeError
        If an argument has the wrong type, or ``options`` names an option the method
        does not take.

    Notes
    -----
    The detector: ``response = saliency`` (smoothed if asked), a point is a candidate when
    no point of its closed ``radius`` ball has a larger response (strict: of equal responses
    in a ball only one survives), candidates are sorted by response and the first
    ``count`` are kept. Nothing is random.

    Examples
    --------
    >>> import numpy as np
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(1.0, subdivisions=3)
    >>> field = points[:, 2] ** 2            # largest at the two poles
    >>> idx = keypoints(points, saliency=field, count=2, radius=0.5)
    >>> np.round(np.abs(points[idx, 2]), 6)
    array([1., 1.])
    """
    if faces is not None and np.ndim(faces) == 1 and np.size(faces):  # keypoints(points, saliency), the former order
        if saliency is not None:
            raise TypeError("keypoints(points, faces, saliency): faces must be an (f, 3) array; got a 1-D array")
        warn("keypoints(points, saliency)", "keypoints(points, faces, saliency) or keypoints(points, saliency=...)")
        faces, saliency = None, faces
    points = as_points(points)
    n = len(points)
    if faces is not None:
        faces = as_faces(faces, n)
    check_keypoint_options(count=count, fraction=fraction, radius=radius, threshold=threshold, smoothing=smoothing)
    wanted = _count(n, count, fraction)
    spacing = None
    if radius is None:
        spacing = point_spacing(points)
        radius = NMS_RADIUS_SPACINGS * spacing
    else:
        radius = check_radius(radius)
        check_pairs(points, radius)  # before the saliency: the suppression visits every pair
    if smoothing is not None:
        ball = SMOOTHING_TRUNCATE * positive(smoothing, "smoothing")
        check_pairs(points, ball, "smoothing", label=f"smoothing {smoothing:g} (its ball: {SMOOTHING_TRUNCATE:g} x smoothing = {ball:.4g})")
    if threshold is not None:
        if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real):
            raise TypeError(f"threshold must be a number; got {type(threshold).__name__}")
        threshold = float(threshold)
        if not np.isfinite(threshold):
            raise ValueError(f"threshold must be finite; got {threshold}")
    response = keypoint_response(
        points, faces, saliency=saliency, method=method, smoothing=smoothing, options=options
    )
    if n > 1 and np.ptp(response) == 0:
        warnings.warn(
            f"the response is the same at every point ({response[0]:.6g}): no point is more salient than "
            "another, so the keypoints are picked by their coordinates only; check the field",
            UserWarning,
            stacklevel=2,
        )
    indices = local_maxima(points, response, radius)
    while wanted is not None and indices.size < wanted:
        if spacing is None:
            spacing = point_spacing(points)
        radius = radius / _RADIUS_SHRINK
        if radius < 1e-3 * spacing:
            radius = 0.0
        indices = local_maxima(points, response, radius)
    if threshold is not None:
        above = response[indices] > threshold
        if indices.size and not above.any():
            warnings.warn(
                f"threshold {threshold:g} is at or above the response of every keypoint (the strongest is "
                f"{response[indices].max():.6g}): none is kept; give a lower threshold",
                UserWarning,
                stacklevel=2,
            )
        indices = indices[above]
    if wanted is not None:
        indices = indices[:wanted]
    indices = np.ascontiguousarray(indices, dtype=np.int64)
    return (indices, response) if return_response else indices



# --------------------------------------------------------------------------- coarse registration

#: Coarse registration scales, in point spacings of the target (benchmarks/log/keypoints.md):
#: normals from a ball of NORMAL_RADIUS_SPACINGS, FPFH over FEATURE_RADIUS_SPACINGS,
#: RANSAC inliers within INLIER_DISTANCE_SPACINGS.
NORMAL_RADIUS_SPACINGS = 6.0
FEATURE_RADIUS_SPACINGS = 25.0
INLIER_DISTANCE_SPACINGS = 6.0
#: Keypoints per cloud for coarse registration.
COARSE_KEYPOINTS = 500
#: RANSAC stops after this many iterations or at this confidence.
RANSAC_MAX_ITERATIONS = 100000
RANSAC_CONFIDENCE = 0.999
#: Neighbors at most in the normal and FPFH balls (Open3D's hybrid search).
_MAX_NORMAL_NEIGHBORS = 60
_MAX_FEATURE_NEIGHBORS = 300


@dataclass
class CoarseResult:
    """What :func:`coarse_register` found.

    Attributes
    ----------
    transform : (4, 4) float64
        Source-to-target rigid transform (``target ≈ R source + t``).
    fitness : float
        Fraction of the source keypoints with a target keypoint within the inlier
        distance after the transform (Open3D's RANSAC fitness).
    inlier_rmse : float
        RMS distance of those inlier pairs, model units.
    source_indices, target_indices : (m,) int64
        The points the descriptors were computed at.
    """

    transform: np.ndarray
    fitness: float
    inlier_rmse: float
    source_indices: np.ndarray
    target_indices: np.ndarray


def _o3d_cloud(o3d, points):
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))


def _sample_indices(points, indices, name, count, method, options):
    if indices is None:
        return keypoints(points, count=min(count, len(points)), method=method, options=options)
    arr = np.asarray(indices)
    if arr.ndim != 1 or arr.size < 3:
        raise ValueError(f"{name} must be an (m,) array of at least 3 point indices; got shape {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must hold integer indices; got dtype {arr.dtype}")
    if arr.min() < 0 or arr.max() >= len(points):
        raise ValueError(f"{name} must index points in [0, {len(points)}); got {arr.min()} to {arr.max()}")
    return arr.astype(np.int64)


def coarse_register(
    source,
    target,
    *,
    count: int = COARSE_KEYPOINTS,
    method: str = "cch",
    options=None,
    source_indices=None,
    target_indices=None,
    spacing=None,
    max_iterations: int = RANSAC_MAX_ITERATIONS,
    rng=0,
) -> CoarseResult:
    """Global registration without an initial guess: FPFH at keypoints, RANSAC on matches.

    Each cloud gets its normals (PCA over a ball of 6 spacings), :func:`keypoints`
    (``count`` of them, ``method`` saliency), FPFH descriptors (Rusu et al. 2009) at the keypoints over
    a ball of 25 spacings of the whole cloud, then Open3D's RANSAC on mutual nearest
    descriptor matches, 3 pairs per hypothesis, with its edge-length (0.9) and distance
    checkers, inliers within 6 spacings. Refine the result with ICP
    (:func:`cchsal.register.register` does both with ``init="keypoints"``).

    Parameters
    ----------
    source, target : (n, 3) float
        The clouds; any relative pose.
    count : int
        Keypoints per cloud (default 500).
    method : str
        Saliency method of the keypoints.
    options : dict, optional
        Options of the saliency method.
    source_indices, target_indices : (m,) int, optional
        Use these points instead of keypoints (e.g. ISS keypoints, a uniform sample, all
        points); either or both.
    spacing : float, optional
        Scale of the radii; default :func:`point_spacing` of the target.
    max_iterations : int
        RANSAC iterations at most (default 100000; it also stops at 0.999 confidence).
    rng : int
        Seed of Open3D's random generator (a global one: set for this call).

    Returns
    -------
    CoarseResult

    Raises
    ------
    ImportError
        If Open3D is missing (``pip install 'cchsal[keypoints]'``).
    ValueError
        On malformed clouds or indices, or a spacing that is not > 0.
    """
    o3d = extras.require("open3d", "Coarse registration")
    source = as_points(source, "source", min_count=3)
    target = as_points(target, "target", min_count=3)
    count = positive_int(count, "count", minimum=3)
    max_iterations = positive_int(max_iterations, "max_iterations")
    if isinstance(rng, bool) or not isinstance(rng, numbers.Integral) or rng < 0:
        raise TypeError(f"rng must be a non-negative int seed (Open3D's generator); got {rng!r}")
    spacing = point_spacing(target) if spacing is None else positive(spacing, "spacing")
    source_indices = _sample_indices(source, source_indices, "source_indices", count, method, options)
    target_indices = _sample_indices(target, target_indices, "target_indices", count, method, options)

    # RANSAC and its rigid fits on local coordinates (see cchsal._validate.local_frame)
    source, source_origin = local_frame(source)
    target, target_origin = local_frame(target)
    registration = o3d.pipelines.registration
    normal_search = o3d.geometry.KDTreeSearchParamHybrid(
        radius=NORMAL_RADIUS_SPACINGS * spacing, max_nn=_MAX_NORMAL_NEIGHBORS
    )
    feature_search = o3d.geometry.KDTreeSearchParamHybrid(
        radius=FEATURE_RADIUS_SPACINGS * spacing, max_nn=_MAX_FEATURE_NEIGHBORS
    )
    features = []
    for points, indices in ((source, source_indices), (target, target_indices)):
        cloud = _o3d_cloud(o3d, points)
        cloud.estimate_normals(normal_search)
        features.append(registration.compute_fpfh_feature(cloud, feature_search, indices.tolist()))
    distance = INLIER_DISTANCE_SPACINGS * spacing
    o3d.utility.random.seed(int(rng))
    # Open3D prints its warnings ("Too few correspondences ...") on stdout, past --quiet and
    # into a piped output; what they say is in the result's fitness
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        result = _ransac(o3d, registration, source[source_indices], target[target_indices], features, distance,
                         max_iterations)
    return CoarseResult(
        transform=from_local_transform(np.array(result.transformation, dtype=np.float64), source_origin, target_origin),
        fitness=float(result.fitness),
        inlier_rmse=float(result.inlier_rmse),
        source_indices=source_indices,
        target_indices=target_indices,
    )


def _ransac(o3d, registration, source, target, features, distance, max_iterations):
    # Open3D's RANSAC on FPFH matches with the two correspondence checkers of its tutorial
    return registration.registration_ransac_based_on_feature_matching(
        _o3d_cloud(o3d, source),
        _o3d_cloud(o3d, target),
        features[0],
        features[1],
        True,
        distance,
        registration.TransformationEstimationPointToPoint(False),
        3,
        [
            registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
            registration.CorrespondenceCheckerBasedOnDistance(distance),
        ],
        registration.RANSACConvergenceCriteria(max_iterations, RANSAC_CONFIDENCE),
    )


#: keypoints(points, saliency), the order before faces came second: still accepted, with a warning.
ALIASES["keypoints(points, saliency)"] = "keypoints(points, faces, saliency)"

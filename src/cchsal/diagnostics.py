"""Warnings a user needs to read a result correctly: degenerate input, empty balls, zero saliency.

None of these stop a computation: a planar patch has a well-defined (zero) saliency, and a
mesh with coincident vertices is still a mesh. But each changes what the output means, so
the CLI prints them (stderr, one line each, also under ``--quiet``) and a library user can
call the same functions. Every function returns a list of complete one-line messages,
empty when there is nothing to say.
"""

from __future__ import annotations

import numpy as np

from cchsal._validate import as_faces, as_points
from cchsal.neighbors import check_radius, kth_nearest_distances

#: Share of exactly-zero saliency values above which the field is reported as (almost) empty.
ZERO_SHARE = 0.99
#: Share of sampled balls holding only their own point above which the radius is called too small.
LONELY_SHARE = 0.5
#: Relative size of a principal extent below which the input counts as flat (or as a line).
FLAT_TOLERANCE = 1e-9
#: Median share of all the points inside one ball above which the radius is called too
#: large: the balls then hold whole parts of the model (the default radius, 4 % of the
#: bounding-box diagonal, swallows each part of an input whose parts lie far apart).
CROWDED_SHARE = 0.25
#: Balls sampled to estimate ball occupancy (a share of 1,000 balls is known to about
#: 1.6 % (one standard deviation), far finer than the thresholds need).
BALL_SAMPLE = 1000
#: Share of the point spacing above which the coordinates' rounding is reported. The cow
#: moved out to where float64 rounds to 22 % of its spacing: saliency r = 0.975 against its
#: exact coordinates (0.2 %: 0.992, the bins' own sensitivity); float32 at UTM coordinates
#: (5e6) rounds to 0.5, 27 times a 2 cm spacing.
ROUNDING_SHARE = 0.1
#: Points of the random subsample that estimates the share of the cloud in a ball.
SHARE_SAMPLE = 20_000


def shape_warnings(points, faces=None) -> list[str]:
    """Planar or collinear input, and (for meshes) vertices at identical coordinates.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int or None

    Returns
    -------
    list of str
    """
    points = as_points(points)
    messages = []
    if len(points) >= 3:
        centered = points - points.mean(axis=0)
        extents = np.linalg.svd(centered[:: max(1, len(points) // 100_000)], compute_uv=False)
        scale = extents[0] if extents[0] > 0 else 1.0
        if extents[0] == 0:
            messages.append("all points are equal: curvature and saliency are undefined (zero)")
        elif extents[1] <= FLAT_TOLERANCE * scale:
            messages.append("the points are collinear (they lie on one line): curvature and saliency are zero")
        elif extents[2] <= FLAT_TOLERANCE * scale:
            messages.append("the points are coplanar (a flat surface): curvature is zero everywhere")
    if faces is not None:
        faces = as_faces(faces, len(points))
        coincident = len(points) - len(np.unique(points, axis=0))
        if coincident:
            share = coincident / len(points)
            soup = " (an unwelded triangle soup?)" if share > 0.4 else ""
            messages.append(
                f"{coincident:,} vertices ({share:.0%}) repeat the coordinates of another vertex{soup}: "
                "faces do not share them, so mesh curvature sees boundaries there; weld the mesh first"
            )
    return messages


def _nearest_sample(points, generator):
    """BALL_SAMPLE random points and the distance of each to its nearest other point (the 2nd
    nearest, itself first: cKDTree's to the bit, on the row grid of the default curvature
    above 20,000 points; no tree over every point, which took 0.6 s of a 9 s default run at
    1M points, 10x that at 10M)."""
    n = len(points)
    sample = points[generator.choice(n, size=min(BALL_SAMPLE, n), replace=False)]
    return sample, kth_nearest_distances(sample, points, 2)


def ball_warnings(points, radius, *, rng=0) -> list[str]:
    """Balls of ``radius`` that hold only their own point (a radius below the spacing), or a
    large share of all the points (a radius as large as the model's parts); sampled.

    Parameters
    ----------
    points : (n, 3) float
    radius : float
    rng : int or numpy.random.Generator

    Returns
    -------
    list of str
    """
    points = as_points(points)
    radius = check_radius(radius)
    if len(points) < 2:
        return ["a single point: every ball holds only itself and saliency is zero"]
    generator = np.random.default_rng(rng)
    return _ball_messages(points, radius, *_nearest_sample(points, generator), generator)


def _ball_messages(points, radius, sample, nearest, generator) -> list[str]:
    from scipy.spatial import cKDTree

    n = len(points)
    # a ball holds only its own point when the nearest other point is farther than r
    lonely = float(np.mean(nearest > radius))
    if lonely >= LONELY_SHARE:
        return [
            f"{lonely:.0%} of the balls of radius {radius:.3g} hold only their own point: the radius is "
            "below the point spacing, so the co-occurrence histogram sees no neighbors; give a larger radius"
        ]
    # The share of the points in a ball, from a random subsample of them: its median over
    # the sampled balls is within a percent of the whole cloud's (binomial, 20,000 points).
    share_points = points if n <= SHARE_SAMPLE else points[generator.choice(n, size=SHARE_SAMPLE, replace=False)]
    counts = cKDTree(share_points).query_ball_point(sample, radius, return_length=True)
    crowded = float(np.median(counts)) / len(share_points)
    if crowded >= CROWDED_SHARE:
        return [
            f"a ball of radius {radius:.3g} holds {crowded:.0%} of all the points (median): the radius is as "
            "large as the parts of the model, so their points cannot stand out from each other (the default "
            "radius, 4 % of the bounding-box diagonal, does this when the input has parts far apart); give a "
            "smaller radius, or each part on its own"
        ]
    return []


def rounding_warnings(points, *, rng=0) -> list[str]:
    """Coordinates rounded to a sizeable share of the point spacing: a scan far from the
    origin (georeferenced) stored in float32, or one too far out for float64 itself.

    The rounding is the spacing of float32 at the largest coordinate when every sampled
    coordinate is a float32 value (the file held float32), else float64's; the point spacing is the
    median distance of sampled points to their nearest other point.

    Parameters
    ----------
    points : (n, 3) float
    rng : int or numpy.random.Generator

    Returns
    -------
    list of str
    """
    points = as_points(points)
    if len(points) < 2:
        return []
    return _rounding_messages(points, *_nearest_sample(points, np.random.default_rng(rng)))


def _rounding_messages(points, sample, nearest) -> list[str]:
    largest = max(abs(float(points.min())), abs(float(points.max())))  # no copy of the points
    nearest = nearest[nearest > 0]
    if largest == 0.0 or nearest.size == 0:
        return []
    # the sampled points tell: a float64 coordinate that is a float32 value by chance is rare
    single = bool(np.array_equal(sample, sample.astype(np.float32).astype(np.float64)))
    resolution = float(np.spacing(np.float32(largest))) if single else float(np.spacing(largest))
    spacing = float(np.median(nearest))
    if resolution <= ROUNDING_SHARE * spacing:
        return []
    kind = "float32, the precision the points came in," if single else "float64"
    return [
        f"the coordinates reach {largest:.3g}, where {kind} rounds them to {resolution:.3g}: "
        f"{resolution / spacing:.0%} of the point spacing ({spacing:.3g}), so the curvature and the saliency "
        "see the rounding more than the surface; store the points relative to a nearby origin (in float64)"
    ]


def saliency_warnings(saliency, *, bins: int | None = None) -> list[str]:
    """All or almost all saliency exactly zero, with the likely reason; or one value everywhere.

    Parameters
    ----------
    saliency : (n,) float
    bins : int or None
        The CCH bin count, when known (``bins=1`` makes every pair common).

    Returns
    -------
    list of str
    """
    values = np.asarray(saliency, dtype=np.float64)
    if values.size == 0:
        return []
    zero = float(np.mean(values == 0))
    if zero < ZERO_SHARE:
        if values.size > 1 and np.ptp(values) == 0:
            return [f"the saliency is the same at every point ({values[0]:.6g}): no point stands out"]
        return []
    amount = "all" if zero == 1 else f"{zero:.1%} of"
    if bins == 1:
        why = "with 1 bin every pair of curvatures is the same pair, which is never rare"
    elif np.ptp(values) == 0:
        why = "the curvature field is uniform (a plane, a sphere, collinear points) or every ball is empty"
    else:
        why = "almost every pair of curvature bins is more common than the threshold T of eq. 3"
    return [f"{amount} the saliency values are 0: {why}"]


def result_warnings(points, faces, result) -> list[str]:
    """Everything above for one computed :class:`cchsal.methods.SaliencyResult`.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int or None
    result : SaliencyResult
        Its ``radius`` and ``bins`` (when the method has them) refine the messages.

    Returns
    -------
    list of str
    """
    messages = shape_warnings(points, faces)
    points = as_points(points)
    if len(points) >= 2:
        generator = np.random.default_rng(0)
        sample, nearest = _nearest_sample(points, generator)  # once, for both
        messages += _rounding_messages(points, sample, nearest)
        radius = getattr(result, "radius", None)
        if radius is not None and radius > 0:
            messages += _ball_messages(points, check_radius(radius), sample, nearest, generator)
    elif getattr(result, "radius", None):
        messages += ball_warnings(points, result.radius)  # a single point: its message
    if not messages or not any("saliency" in m for m in messages):
        messages += saliency_warnings(result.saliency, bins=getattr(result, "bins", None))
    return messages

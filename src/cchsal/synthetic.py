"""Analytic test shapes as plain NumPy arrays.

Every function returns ``points : (n, 3) float64`` and, for meshes, ``faces : (f, 3) int64``
with counter-clockwise faces seen from outside (outward normals), so that the signed mean
curvature of a sphere is ``+1/R``. Shapes with known curvature come with the analytic
values (:func:`torus_gaussian_curvature`, :func:`torus_mean_curvature`); shapes with
planted features (:func:`bumpy_sphere`, :func:`neck_sphere`) come with a mask of the
feature vertices, the ground truth of saliency experiments.

Randomness goes through ``rng : int | numpy.random.Generator | None``; the same seed
gives the same shape.
"""

from __future__ import annotations

import numpy as np

from ._optional import require
from ._validate import as_faces, as_points, as_rng, positive, positive_int
from cchsal._validate import bbox_diagonal

__all__ = [
    "sphere_mesh",
    "torus_mesh",
    "torus_gaussian_curvature",
    "torus_mean_curvature",
    "cylinder_mesh",
    "plane_mesh",
    "sample_surface",
    "sample_surface_barycentric",
    "bumpy_sphere",
    "bumpy_sphere_cloud",
    "bump_centers",
    "bump_displacement",
    "add_noise",
    "neck_sphere",
    "bracket_mesh",
]


# --------------------------------------------------------------------------- basic shapes


def sphere_mesh(radius: float = 1.0, subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Icosphere: an icosahedron subdivided ``subdivisions`` times, projected on the sphere.

    Parameters
    ----------
    radius : float
        Sphere radius, > 0.
    subdivisions : int
        Subdivision level >= 0; the mesh has ``10 * 4**subdivisions + 2`` vertices.

    Returns
    -------
    points : (n, 3) float
    faces : (f, 3) int
        Outward-oriented triangles.

    Examples
    --------
    >>> points, faces = sphere_mesh(2.0, subdivisions=2)
    >>> points.shape, faces.shape
    ((162, 3), (320, 3))
    """
    import trimesh

    radius = positive(radius, "radius")
    subdivisions = positive_int(subdivisions, "subdivisions", minimum=0)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    points = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    # trimesh projects on the unit sphere then scales: re-project in float64 so |p| = R exactly.
    points *= radius / np.linalg.norm(points, axis=1, keepdims=True)
    return points, np.ascontiguousarray(mesh.faces, dtype=np.int64)


def _grid_faces(n_u: int, n_v: int, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Two triangles per cell of a ``n_u x n_v`` vertex grid (index ``i * n_v + j``)."""
    cells_u = n_u if wrap_u else n_u - 1
    cells_v = n_v if wrap_v else n_v - 1
    i, j = np.meshgrid(np.arange(cells_u), np.arange(cells_v), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1, j1 = (i + 1) % n_u, (j + 1) % n_v
    a, b, c, d = i * n_v + j, i1 * n_v + j, i1 * n_v + j1, i * n_v + j1
    return np.ascontiguousarray(np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]), dtype=np.int64)


def torus_mesh(
    major: float = 1.0, minor: float = 0.3, n_major: int = 96, n_minor: int = 48
) -> tuple[np.ndarray, np.ndarray]:
    """Torus of revolution about the z axis.

    A vertex at angles ``(u, v)`` is ``((R + r cos v) cos u, (R + r cos v) sin u, r sin v)``
    with ``u = 2 pi i / n_major`` and ``v = 2 pi j / n_minor``; ``v = 0`` is the outer equator.

    Parameters
    ----------
    major : float
        Distance ``R`` from the axis to the tube center, > ``minor``.
    minor : float
        Tube radius ``r`` > 0.
    n_major, n_minor : int
        Vertices around the axis and around the tube, >= 3.

    Returns
    -------
    points : (n_major * n_minor, 3) float
    faces : (2 * n_major * n_minor, 3) int
        Outward-oriented triangles.
    """
    major = positive(major, "major")
    minor = positive(minor, "minor")
    if minor >= major:
        raise ValueError(f"minor must be smaller than major for a ring torus; got minor={minor}, major={major}")
    n_major = positive_int(n_major, "n_major", minimum=3)
    n_minor = positive_int(n_minor, "n_minor", minimum=3)
    u = 2.0 * np.pi * np.arange(n_major) / n_major
    v = 2.0 * np.pi * np.arange(n_minor) / n_minor
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    points = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)], axis=-1).reshape(-1, 3)
    # (d/du) x (d/dv) points outward on this parametrisation, so (i, i+1, ...) order is CCW.
    return np.ascontiguousarray(points), _grid_faces(n_major, n_minor, True, True)


def _torus_cos_v(points, major: float, minor: float) -> np.ndarray:
    points = as_points(points)
    major = positive(major, "major")
    positive(minor, "minor")
    rho = np.hypot(points[:, 0], points[:, 1])
    # The tube angle from atan2 is exact for points on the torus and the nearest-tube-point
    # angle for points slightly off it (noise, chordal error of a mesh).
    return np.cos(np.arctan2(points[:, 2], rho - major))


def torus_gaussian_curvature(points, major: float, minor: float) -> np.ndarray:
    """Gaussian curvature ``K = cos v / (r (R + r cos v))`` at points on the torus.

    Parameters
    ----------
    points : (n, 3) float
        Points on (or near) the torus of :func:`torus_mesh`.
    major, minor : float
        ``R`` and ``r``.

    Returns
    -------
    (n,) float
    """
    cos_v = _torus_cos_v(points, major, minor)
    return cos_v / (minor * (major + minor * cos_v))


def torus_mean_curvature(points, major: float, minor: float) -> np.ndarray:
    """Signed mean curvature ``H = (R + 2 r cos v) / (2 r (R + r cos v))``, outward normal.

    The principal curvatures are ``1 / r`` around the tube and ``cos v / (R + r cos v)``
    along it; with the outward normal both are positive on the outer equator, as on a sphere.

    Returns
    -------
    (n,) float
    """
    cos_v = _torus_cos_v(points, major, minor)
    return (major + 2.0 * minor * cos_v) / (2.0 * minor * (major + minor * cos_v))


def cylinder_mesh(
    radius: float = 1.0, height: float = 2.0, n_around: int = 64, n_height: int = 32
) -> tuple[np.ndarray, np.ndarray]:
    """Open cylinder (no caps) about the z axis, ``z`` from ``-height/2`` to ``height/2``.

    Parameters
    ----------
    radius, height : float
        > 0.
    n_around : int
        Vertices per ring, >= 3.
    n_height : int
        Number of rings, >= 2; the first and last rings are the boundary.

    Returns
    -------
    points : (n_height * n_around, 3) float
        Ring ``i`` holds vertices ``i * n_around ... (i + 1) * n_around - 1``.
    faces : (2 * (n_height - 1) * n_around, 3) int
        Outward-oriented triangles.
    """
    radius = positive(radius, "radius")
    height = positive(height, "height")
    n_around = positive_int(n_around, "n_around", minimum=3)
    n_height = positive_int(n_height, "n_height", minimum=2)
    z = np.linspace(-height / 2.0, height / 2.0, n_height)
    u = 2.0 * np.pi * np.arange(n_around) / n_around
    zz, uu = np.meshgrid(z, u, indexing="ij")
    points = np.stack([radius * np.cos(uu), radius * np.sin(uu), zz], axis=-1).reshape(-1, 3)
    # grid index is (ring i, angle j): d/dz x d/du points inward, so flip the winding.
    faces = _grid_faces(n_height, n_around, False, True)[:, ::-1]
    return np.ascontiguousarray(points), np.ascontiguousarray(faces)


def plane_mesh(size: float = 1.0, n: int = 33) -> tuple[np.ndarray, np.ndarray]:
    """Square ``[-size/2, size/2]^2`` in the plane z = 0, an ``n x n`` vertex grid, normal +z.

    Returns
    -------
    points : (n * n, 3) float
    faces : (2 * (n - 1)**2, 3) int
    """
    size = positive(size, "size")
    n = positive_int(n, "n", minimum=2)
    t = np.linspace(-size / 2.0, size / 2.0, n)
    xx, yy = np.meshgrid(t, t, indexing="ij")
    points = np.stack([xx, yy, np.zeros_like(xx)], axis=-1).reshape(-1, 3)
    return np.ascontiguousarray(points), _grid_faces(n, n, False, False)


# --------------------------------------------------------------------------- sampling, noise


def sample_surface_barycentric(points, faces, n: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted uniform samples of a triangle mesh, as faces and barycentric weights.

    Parameters
    ----------
    points : (v, 3) float
    faces : (f, 3) int
    n : int
        Number of samples >= 1.
    rng : int | numpy.random.Generator | None

    Returns
    -------
    face_index : (n,) int
        The face each sample lies on.
    barycentric : (n, 3) float
        Weights of the face's three vertices (non-negative, summing to 1); a per-vertex
        quantity ``q`` interpolates as ``(barycentric * q[faces[face_index]]).sum(1)``.

    Raises
    ------
    ValueError
        If the mesh has no face of positive area.
    """
    points = as_points(points)
    faces = as_faces(faces, len(points))
    n = positive_int(n, "n")
    rng = as_rng(rng)
    corners = points[faces]
    areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    total = areas.sum()
    if not total > 0:
        raise ValueError("faces must include at least one triangle of positive area to sample")
    face_index = rng.choice(len(faces), size=n, p=areas / total)
    # Uniform point in a triangle: fold the unit square along its diagonal.
    r1, r2 = rng.random(n), rng.random(n)
    fold = r1 + r2 > 1.0
    r1[fold], r2[fold] = 1.0 - r1[fold], 1.0 - r2[fold]
    barycentric = np.stack([1.0 - r1 - r2, r1, r2], axis=1)
    return face_index.astype(np.int64), barycentric


def sample_surface(points, faces, n: int, rng=None) -> np.ndarray:
    """``n`` points drawn uniformly (area-weighted) from the surface of a triangle mesh.

    Parameters
    ----------
    points : (v, 3) float
    faces : (f, 3) int
    n : int
    rng : int | numpy.random.Generator | None

    Returns
    -------
    (n, 3) float

    Examples
    --------
    >>> points, faces = plane_mesh(2.0, n=3)
    >>> samples = sample_surface(points, faces, 100, rng=0)
    >>> samples.shape, bool(abs(samples).max() <= 1.0)
    ((100, 3), True)
    """
    points = as_points(points)
    faces = as_faces(faces, len(points))
    face_index, barycentric = sample_surface_barycentric(points, faces, n, rng)
    return np.einsum("nk,nkd->nd", barycentric, points[faces[face_index]])


def add_noise(points, sigma_fraction: float, rng=None) -> np.ndarray:
    """Add isotropic Gaussian noise of standard deviation ``sigma_fraction x bbox diagonal``.

    Parameters
    ----------
    points : (n, 3) float
    sigma_fraction : float
        >= 0; e.g. 0.002 for 0.2 % of the diagonal (per coordinate).
    rng : int | numpy.random.Generator | None

    Returns
    -------
    (n, 3) float
        A new array; ``points`` is not modified.
    """

    points = as_points(points)
    if sigma_fraction == 0:
        return points.copy()
    sigma = positive(sigma_fraction, "sigma_fraction") * bbox_diagonal(points)
    return points + as_rng(rng).normal(0.0, sigma, size=points.shape)


# --------------------------------------------------------------------------- planted features


def bump_centers(n_bumps: int, bump_width: float, rng=None) -> np.ndarray:
    """``n_bumps`` random unit vectors at least ``5 x bump_width`` apart (chord distance).

    Used by :func:`bumpy_sphere` and :func:`bumpy_sphere_cloud`, which draw the centers
    first from ``rng``: the same seed gives the same bumps on the mesh and on the cloud.

    Raises
    ------
    ValueError
        If the bumps do not fit on the sphere at that separation.
    """
    n_bumps = positive_int(n_bumps, "n_bumps", minimum=0)
    bump_width = positive(bump_width, "bump_width")
    rng = as_rng(rng)
    separation = 5.0 * bump_width
    centers: list[np.ndarray] = []
    for _ in range(2000 * max(n_bumps, 1)):
        if len(centers) == n_bumps:
            break
        candidate = rng.normal(size=3)
        candidate /= np.linalg.norm(candidate)
        if all(np.linalg.norm(candidate - c) >= separation for c in centers):
            centers.append(candidate)
    if len(centers) < n_bumps:
        raise ValueError(
            f"cannot place {n_bumps} bumps of width {bump_width} at least {separation:g} apart on the unit sphere"
        )
    return np.array(centers, dtype=np.float64).reshape(n_bumps, 3)


def bump_displacement(directions, centers, bump_height: float, bump_width: float) -> np.ndarray:
    """Radial displacement ``sum_c h exp(-|u - c|^2 / (2 w^2))`` at unit directions ``u``.

    Parameters
    ----------
    directions : (n, 3) float
        Unit vectors.
    centers : (b, 3) float
        Unit bump centers.
    bump_height, bump_width : float
        ``h`` (in units of the sphere radius) and ``w`` (chord distance on the unit sphere).

    Returns
    -------
    (n,) float
    """
    directions = np.asarray(directions, dtype=np.float64)
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(directions))
    for c in centers:
        out += bump_height * np.exp(-np.sum((directions - c) ** 2, axis=1) / (2.0 * bump_width**2))
    return out


def _bumpy_parameters(n_bumps, bump_height, bump_width, radius, mask_fraction):
    n_bumps = positive_int(n_bumps, "n_bumps", minimum=0)
    bump_height = positive(bump_height, "bump_height")
    bump_width = positive(bump_width, "bump_width")
    radius = positive(radius, "radius")
    mask_fraction = positive(mask_fraction, "mask_fraction")
    if mask_fraction >= 1:
        raise ValueError(f"mask_fraction must be in (0, 1); got {mask_fraction}")
    return n_bumps, bump_height, bump_width, radius, mask_fraction


def bumpy_sphere(
    n_bumps: int = 4,
    bump_height: float = 0.15,
    bump_width: float = 0.15,
    subdivisions: int = 5,
    rng=None,
    *,
    radius: float = 1.0,
    mask_fraction: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sphere with a few smooth Gaussian bumps along the normal.

    The sphere's curvature is the same everywhere, so only the bumps are rare, hence
    salient in the sense of the CCH paper: the ground truth of the noise-robustness study.
    Vertex ``u`` (unit direction) is moved to ``R (1 + d(u)) u`` with ``d`` from
    :func:`bump_displacement`.

    Parameters
    ----------
    n_bumps : int
        Number of bumps, placed at random, at least ``5 x bump_width`` apart.
    bump_height : float
        Peak height as a fraction of the radius.
    bump_width : float
        Gaussian width (chord distance on the unit sphere; 0.15 is about 8.6 degrees).
    subdivisions : int
        Icosphere level (5 gives 10242 vertices).
    rng : int | numpy.random.Generator | None
        Draws the bump centers.
    radius : float
        Sphere radius.
    mask_fraction : float
        A vertex is "on a bump" when its displacement exceeds ``mask_fraction x bump_height``.
        The default 0.01 reaches about 3 widths from a center: a Gaussian bump's skirt,
        where it bends the other way, changes the curvature by more than half the sphere's
        out to there, so the whole region is geometrically distinct (with 0.1, 2.1 widths,
        the saddle ring that CCH rightly finds salient would count as a miss).

    Returns
    -------
    points : (n, 3) float
    faces : (f, 3) int
    on_bump_mask : (n,) bool
    """
    n_bumps, bump_height, bump_width, radius, mask_fraction = _bumpy_parameters(
        n_bumps, bump_height, bump_width, radius, mask_fraction
    )
    centers = bump_centers(n_bumps, bump_width, rng)
    directions, faces = sphere_mesh(1.0, subdivisions)
    displacement = bump_displacement(directions, centers, bump_height, bump_width)
    points = radius * (1.0 + displacement)[:, None] * directions
    return points, faces, displacement > mask_fraction * bump_height


def bumpy_sphere_cloud(n_points: int, n_bumps: int = 4, bump_height: float = 0.15, bump_width: float = 0.15, rng=None,
                       *, radius: float = 1.0, mask_fraction: float = 0.01) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Point cloud on the same smooth surface as :func:`bumpy_sphere` (no mesh).

    Samples are area-weighted on a fine bumpy icosphere (level 6), then moved onto the smooth
    surface (normalized direction, exact displacement), so they carry no faceting error.
    With the same integer seed the bumps are where :func:`bumpy_sphere` puts them.

    Returns
    -------
    points : (n_points, 3) float
    on_bump_mask : (n_points,) bool
    """
    n_points = positive_int(n_points, "n_points")
    n_bumps, bump_height, bump_width, radius, mask_fraction = _bumpy_parameters(
        n_bumps, bump_height, bump_width, radius, mask_fraction
    )
    rng = as_rng(rng)
    centers = bump_centers(n_bumps, bump_width, rng)
    directions, faces = sphere_mesh(1.0, 6)
    carrier = (1.0 + bump_displacement(directions, centers, bump_height, bump_width))[:, None] * directions
    samples = sample_surface(carrier, faces, n_points, rng)
    samples /= np.linalg.norm(samples, axis=1, keepdims=True)
    displacement = bump_displacement(samples, centers, bump_height, bump_width)
    return radius * (1.0 + displacement)[:, None] * samples, displacement > mask_fraction * bump_height


def _neck_profile(head_radius: float, neck_radius: float, neck_length: float, n: int = 4000):
    """Profile (rho, z) of the neck sphere, from the tip (rho = 0) down to the south pole.

    Head: circle of radius ``a`` on the axis; body: unit circle; between them a C1 cubic
    Hermite curve whose narrowest point is the neck.
    """
    a = head_radius
    body_angle = np.arcsin(min(0.95, 1.6 * neck_radius))  # where the neck leaves the body
    head_angle = np.deg2rad(125.0)  # angle from the head's top where the neck starts
    head_center = np.cos(body_angle) + neck_length + a
    # head arc: angle t from the top, point (a sin t, zc + a cos t), tangent (cos t, -sin t)
    t = np.linspace(0.0, head_angle, n // 4)
    head = np.stack([a * np.sin(t), head_center + a * np.cos(t)], 1)
    p0, d0 = head[-1], np.array([np.cos(head_angle), -np.sin(head_angle)])
    # body arc: polar angle s, point (sin s, cos s), tangent (cos s, -sin s)
    p1, d1 = np.array([np.sin(body_angle), np.cos(body_angle)]), np.array([np.cos(body_angle), -np.sin(body_angle)])
    chord = np.linalg.norm(p1 - p0)
    s = np.linspace(0.0, 1.0, n // 4)[1:-1, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    neck = h00 * p0 + h10 * chord * 1.5 * d0 + h01 * p1 + h11 * chord * 1.5 * d1
    # Move the narrowest point to rho = neck_radius with a sin^2 pinch, whose zero slope at
    # both ends keeps the profile C1 where it meets the head and the body.
    pinch = np.sin(np.pi * s[:, 0]) ** 2
    narrowest = int(np.argmin(neck[:, 0]))
    neck[:, 0] -= pinch * (neck[narrowest, 0] - neck_radius) / pinch[narrowest]
    if neck[:, 0].min() <= 0:
        raise ValueError(f"neck_radius={neck_radius} pinches the neck shut; choose a larger value")
    u = np.linspace(body_angle, np.pi, n // 2)
    body = np.stack([np.sin(u), np.cos(u)], 1)
    profile = np.concatenate([head, neck, body])
    region = np.concatenate([np.full(len(head), 2), np.full(len(neck), 1), np.zeros(len(body), int)])
    return profile, region


def neck_sphere(
    subdivisions: int = 5, *, head_radius: float = 0.3, neck_radius: float = 0.15, neck_length: float = 0.35
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit sphere with one region stretched into a neck and a round head (paper Fig. 1a).

    A surface of revolution about +z: the body is the unit sphere, a pinched neck of radius
    about ``neck_radius`` rises from its north cap, and a sphere of radius ``head_radius``
    crowns it. The icosphere's vertices are mapped onto it keeping their azimuth and their
    share of area above them, so the triangles stay evenly sized — an "elastic stretch".
    The neck has negative Gaussian curvature, lower than the body's ``+1``, and the head
    about ``1 / head_radius**2``: the paper's example of salient parts that plain curvature
    does not single out.

    Parameters
    ----------
    subdivisions : int
        Icosphere level of the source mesh.
    head_radius, neck_radius, neck_length : float
        Shape of the protrusion, in units of the body radius.

    Returns
    -------
    points : (n, 3) float
    faces : (f, 3) int
    feature_mask : (n,) bool
        Vertices on the neck or the head.
    """
    head_radius = positive(head_radius, "head_radius")
    neck_radius = positive(neck_radius, "neck_radius")
    neck_length = positive(neck_length, "neck_length")
    if not neck_radius < head_radius < 1.0:
        raise ValueError(
            f"need neck_radius < head_radius < 1; got neck_radius={neck_radius}, head_radius={head_radius}"
        )
    profile, region = _neck_profile(head_radius, neck_radius, neck_length)
    # Cumulative area of the surface of revolution along the profile (2 pi rho ds).
    step = np.linalg.norm(np.diff(profile, axis=0), axis=1)
    ring_area = np.pi * (profile[1:, 0] + profile[:-1, 0]) * step
    cumulative = np.concatenate([[0.0], np.cumsum(ring_area)])
    cumulative /= cumulative[-1]
    directions, faces = sphere_mesh(1.0, subdivisions)
    # On the unit sphere the share of area above polar angle theta is (1 - cos theta) / 2.
    share = (1.0 - np.clip(directions[:, 2], -1.0, 1.0)) / 2.0
    rho = np.interp(share, cumulative, profile[:, 0])
    z = np.interp(share, cumulative, profile[:, 1])
    azimuth = np.arctan2(directions[:, 1], directions[:, 0])
    points = np.stack([rho * np.cos(azimuth), rho * np.sin(azimuth), z], axis=1)
    region_of_vertex = region[np.clip(np.searchsorted(cumulative, share), 0, len(region) - 1)]
    return np.ascontiguousarray(points), faces, region_of_vertex > 0


# --------------------------------------------------------------------------- a CAD part


def bracket_mesh(
    sections: tuple[int, int, int] = (192, 96, 128), max_edge: float = 0.4
) -> tuple[np.ndarray, np.ndarray]:
    """A closed CAD part made by MeshLab's booleans, its faces split to short edges.

    A 2 x 1.2 x 0.6 block minus a groove, two holes and a chamfer, plus a boss: flat and
    cylindrical faces meeting at sharp creases, with the irregular triangles and slivers of a
    CAD export. The simplification benchmark (``benchmarks/bench_simplify_detail.py``) and the
    tests of the normal-turn limit use it.

    Parameters
    ----------
    sections : tuple of int, optional
        Sides of the groove, the holes and the boss cylinders; default ``(192, 96, 128)``.
    max_edge : float, optional
        trimesh's midpoint splits until every edge is at most this long, > 0; default 0.4.

    Returns
    -------
    points : (N, 3) float64 ndarray
    faces : (F, 3) int64 ndarray
        In one fixed order (MeshLab's booleans return the triangles in a varying order).

    Raises
    ------
    ImportError
        pymeshlab is not installed.
    ValueError
        ``max_edge`` is not > 0, or a section count is below 3.
    TypeError
        A section count is not an integer.
    """
    max_edge = positive(max_edge, "max_edge")
    groove_sides, hole_sides, boss_sides = (positive_int(n, "sections", minimum=3) for n in sections)
    pymeshlab = require("pymeshlab", "bracket_mesh")
    import trimesh

    rotation = trimesh.transformations.rotation_matrix
    block = trimesh.creation.box(extents=[2.0, 1.2, 0.6])
    groove = trimesh.creation.cylinder(radius=0.3, height=3.0, sections=groove_sides)
    groove.apply_transform(rotation(np.pi / 2, [1, 0, 0]))
    groove.apply_translation([-0.35, 0.0, 0.32])
    holes = [trimesh.creation.cylinder(radius=0.12, height=2.0, sections=hole_sides) for _ in range(2)]
    holes[0].apply_translation([0.6, 0.3, 0.0])
    holes[1].apply_translation([0.6, -0.3, 0.0])
    chamfer = trimesh.creation.box(extents=[0.6, 3.0, 0.6])
    chamfer.apply_transform(rotation(np.pi / 4, [0, 1, 0]))
    chamfer.apply_translation([1.0, 0.0, 0.3])
    boss = trimesh.creation.cylinder(radius=0.2, height=0.5, sections=boss_sides)
    boss.apply_translation([0.15, 0.0, 0.45])
    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(block.vertices, block.faces))
    current = mesh_set.current_mesh_id()
    for tool, union in ((groove, False), (holes[0], False), (holes[1], False), (chamfer, False), (boss, True)):
        mesh_set.add_mesh(pymeshlab.Mesh(tool.vertices, tool.faces))
        operation = mesh_set.generate_boolean_union if union else mesh_set.generate_boolean_difference
        operation(first_mesh=current, second_mesh=mesh_set.current_mesh_id())
        current = mesh_set.current_mesh_id()
    mesh = mesh_set.current_mesh()
    # MeshLab's isotropic remeshing of creases is not deterministic; trimesh's midpoint
    # splits are, and keep every facet where it is (slivers included, as in a CAD export)
    points, faces = trimesh.remesh.subdivide_to_size(
        mesh.vertex_matrix().copy(), mesh.face_matrix().astype(np.int64), max_edge=max_edge, max_iter=20
    )
    # one face order: each face rotated to start at its smallest index (orientation kept), sorted
    faces = np.asarray(faces, np.int64)
    faces = faces[np.arange(len(faces))[:, None], (np.argmin(faces, axis=1)[:, None] + np.arange(3)) % 3]
    return np.asarray(points, np.float64), faces[np.lexsort(faces.T[::-1])]

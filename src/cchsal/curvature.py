"""Per-point Gaussian, mean and principal curvature of meshes and point clouds.

Two families of estimators:

``"angle_defect"`` / ``"cotangent"`` (meshes only)
    The discrete operators of Meyer, Desbrun, Schröder and Barr (2003): Gaussian curvature
    as the angle defect ``(2 pi - sum of corner angles) / A_mixed`` and mean curvature from
    the cotangent Laplacian of the positions, ``H n = (1 / 4 A_mixed) sum_j (cot a_ij +
    cot b_ij) (x_i - x_j)``. Exact in the limit on smooth meshes, but very local: one ring,
    so scan noise and irregular triangles go straight into the values.

``"quadric"`` (meshes and point clouds)
    At every point a local frame from PCA of its neighborhood (normal = eigenvector of
    the smallest eigenvalue), then a least-squares fit of the height function
    ``z = a x^2 + b xy + c y^2 + d x + e y + f`` over the neighborhood, and K, H, k1, k2
    of that Monge patch at the point, from its first and second fundamental forms
    (gradient terms included). The neighborhood size is the lever against noise.

``method="auto"`` is ``"quadric"`` over a ball that holds about ``clip(0.75 sqrt(n), 20,
400)`` points (:func:`auto_radius`, :func:`auto_neighbors`), for meshes and point clouds
alike. benchmarks/log/curvature.md gives the measurements behind that choice: the angle defect puts
82 % of the scanned bunny into one CCH bin and loses the bumps of a bumpy sphere at 0.1 %
noise; small quadric neighborhoods lose them at 0.2 %, and the neighborhood has to grow
with the sampling density to keep them.

Sign convention: the normal points outward (mesh faces counter-clockwise seen from
outside), and a sphere has ``H = +1/R`` and ``k1 = k2 = +1/R``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._validate import as_faces, as_points, as_values, length_unit, one_of, positive, positive_int
from ._threads import run_tasks, task_bounds
from .neighbors import TASK_CENTERS, build_grid, kth_nearest_distances, locality_order
from .walk import ball_ranges, range_buffers

__all__ = [
    "gaussian_curvature",
    "mean_curvature",
    "principal_curvatures",
    "auto_neighbors",
    "auto_radius",
    "spacing_sampling",
    "radius_from_spacing",
    "MIN_FIT_POINTS",
]

#: Default neighborhood of the quadric fit: about ``AUTO_NEIGHBOR_FACTOR * sqrt(n)`` points,
#: between ``AUTO_MIN_NEIGHBORS`` and ``AUTO_MAX_NEIGHBORS`` (see :func:`auto_neighbors`).
#: Measured in benchmarks/log/curvature.md (benchmarks/curvature_study.py).
AUTO_NEIGHBOR_FACTOR = 0.75
AUTO_MIN_NEIGHBORS = 20
AUTO_MAX_NEIGHBORS = 400
#: The quadric has 6 coefficients; fewer points than this cannot determine it.
MIN_FIT_POINTS = 6
#: In radius mode a ball holding fewer points than this is replaced by this many nearest
#: points, so that every fit is determined.
MIN_BALL_POINTS = 10
#: A ball holding more points than this enters the normal equations through about this
#: many of them (the PCA frame still uses them all); bounds the fit's cost.
MAX_FIT_POINTS = 128
#: Cycles of the distance hash that thins balls larger than MAX_FIT_POINTS (_quadric_ball):
#: an offset d is kept when the fractional part of ``|d|^2 (1024 / r^2)`` is small enough.
_THIN_CYCLES = 1024.0
#: The fit's row grid is built for this many times the ball radius: rows of side r
#: (build_grid cuts rows of side radius / 2).
_FIT_ROW_FACTOR = 2.0
#: The largest ball of a fit scans at most about this many rows of the grid a side (_ball_fit).
_MAX_ROW_SPAN = 64
#: Relative ridge added to the normal equations (see _solve_spd6).
_RIDGE = 1e-12

#: Estimator names of :func:`gaussian_curvature` and :func:`mean_curvature`.
GAUSSIAN_METHODS = ("auto", "angle_defect", "quadric")
MEAN_METHODS = ("auto", "cotangent", "quadric")
_GAUSSIAN_METHODS, _MEAN_METHODS = GAUSSIAN_METHODS, MEAN_METHODS


# --------------------------------------------------------------------------- input checks


def _inputs(points, faces, method, methods, mesh_only):
    points = as_points(points, min_count=1)
    method = one_of(method, "method", methods)
    if faces is not None:
        faces = as_faces(faces, len(points))
    if method in mesh_only and faces is None:
        raise ValueError(f"method={method!r} needs a triangle mesh (faces); for a point cloud use method='quadric'")
    return points, faces, method


def auto_neighbors(n_points: int) -> int:
    """Neighborhood size of the default quadric fit for ``n_points`` points.

    ``clip(round(0.75 sqrt(n)), 20, 400)``, capped at ``n``: cow (2903) 40, bunny (35947)
    142, horse (48485) 165, 1M points 400. The fit must average more points as the
    sampling gets denser, because the same surface noise is then larger against the point
    spacing; benchmarks/log/curvature.md measures it (part C) and shows what too few points do.

    Examples
    --------
    >>> auto_neighbors(2903), auto_neighbors(35947), auto_neighbors(10**6)
    (40, 142, 400)
    """
    n_points = positive_int(n_points, "n_points")
    k = int(round(AUTO_NEIGHBOR_FACTOR * np.sqrt(n_points)))
    return min(max(k, AUTO_MIN_NEIGHBORS), AUTO_MAX_NEIGHBORS, n_points)


#: Neighbor rank whose distance estimates the area per point in :func:`auto_radius`.
_SPACING_RANK = 8
#: About this many points (every (n // _SPACING_SAMPLE)-th) estimate the spacing.
_SPACING_SAMPLE = 50000


def spacing_sampling(n_points: int) -> tuple:
    """How :func:`auto_radius` samples the point spacing of a cloud of ``n_points``.

    Parameters
    ----------
    n_points : int
        >= 2.

    Returns
    -------
    stride : int
        The spacing is measured at every ``stride``-th point in input order (starting
        with the first): about 50,000 points.
    rank : int
        At each of them, the distance to its ``rank``-th nearest point (8, or ``n - 1``
        for fewer points), the point itself being rank 0.

    Raises
    ------
    ValueError
        ``n_points < 2``.
    TypeError
        ``n_points`` not an integer.

    Examples
    --------
    >>> spacing_sampling(1000), spacing_sampling(10**6)
    ((1, 8), (20, 8))
    """
    n_points = positive_int(n_points, "n_points", minimum=2)
    return max(1, n_points // _SPACING_SAMPLE), min(_SPACING_RANK, n_points - 1)


def radius_from_spacing(rank_distances, n_points: int) -> float | None:
    """The ball radius of :func:`auto_radius` from the sampled spacing.

    The area per point ``a`` comes from the distance ``d`` of each sampled point to its
    ``rank``-th nearest point (a surface sampled at density ``1/a`` has ``median(pi d^2)
    / a`` close to ``rank - 1/3``); the radius is ``sqrt(auto_neighbors(n) a / pi)``.
    This is the whole rule, so a caller that finds the distances another way (the tiled
    engine, streaming) gets the same radius.

    Parameters
    ----------
    rank_distances : (m,) float
        Distance of every point of the :func:`spacing_sampling` sample to its
        ``rank``-th nearest point of the whole cloud.
    n_points : int
        Points in the whole cloud.

    Returns
    -------
    float or None
        None when the spacing is 0 (most points duplicated): the fit then uses the
        :func:`auto_neighbors` nearest points instead.

    Raises
    ------
    ValueError
        ``n_points < 2`` or no distances.
    """
    _, rank = spacing_sampling(n_points)
    distances = np.asarray(rank_distances, dtype=np.float64)
    if distances.ndim != 1 or distances.shape[0] == 0:
        raise ValueError(f"rank_distances must have shape (m,) with m >= 1; got {distances.shape}")
    area_per_point = np.pi * float(np.median(distances**2)) / (rank - 1.0 / 3.0)
    if not area_per_point > 0:
        return None
    return float(np.sqrt(auto_neighbors(n_points) * area_per_point / np.pi))


def auto_radius(points) -> float | None:
    """Ball radius of the default quadric fit: about :func:`auto_neighbors` points per ball.

    The area per point ``a`` comes from the distance ``d8`` of every point to its 8th
    nearest neighbor (a surface sampled at density ``1/a`` has ``median(pi d8^2) / a``
    close to ``8 - 1/3``); the radius is ``sqrt(auto_neighbors(n) a / pi)``. Clouds of
    100,000 points or more estimate it on every ``(n // 50000)``-th point in input order
    (so there, reordering the points can move the radius by a fraction of a percent).
    :func:`spacing_sampling` and :func:`radius_from_spacing` are its two halves.

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    float or None
        None when the spacing is 0 (most points duplicated): the fit then falls back to
        the :func:`auto_neighbors` nearest points.

    Raises
    ------
    ValueError
        Bad shape, non-finite coordinates or fewer than 6 points.
    """
    points = as_points(points, min_count=MIN_FIT_POINTS)
    n = len(points)
    stride, rank = spacing_sampling(n)
    # on the row grid: cKDTree's distances to the bit, in a third of its time (140k points)
    return radius_from_spacing(kth_nearest_distances(points[::stride], points, rank + 1), n)


def _neighborhood(neighbors, radius, points):
    """Resolve the neighborhood options to ``("knn", k)`` or ``("radius", r)``."""
    n_points = len(points)
    if neighbors is not None and radius is not None:
        raise ValueError("give neighbors or radius for the quadric fit, not both")
    if n_points < MIN_FIT_POINTS:
        raise ValueError(f"the quadric fit needs at least {MIN_FIT_POINTS} points; got {n_points}")
    if radius is not None:
        return "radius", positive(radius, "radius")
    if neighbors is None:
        radius = auto_radius(points)
        return ("knn", auto_neighbors(n_points)) if radius is None else ("radius", radius)
    return "knn", min(positive_int(neighbors, "neighbors", minimum=MIN_FIT_POINTS), n_points)


def _as_normals(normals, n_points):
    if normals is None:
        return None
    normals = as_points(normals, "normals")
    if len(normals) != n_points:
        raise ValueError(f"normals must have shape ({n_points}, 3), one per point; got {normals.shape}")
    return normals


# --------------------------------------------------------------------------- mesh operators


def _face_geometry(points, faces):
    """Non-degenerate faces with their corner cotangents, angles and areas.

    A face with a repeated index or zero area has no defined angles or cotangents; it is
    dropped here, so it adds nothing to any sum (documented in the public functions).
    """
    corners = points[faces]
    double_area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    scale = np.max(np.abs(points)) if len(points) else 1.0
    keep = ~repeated & (double_area > 1e-14 * max(scale, 1e-300) ** 2)
    faces, corners, double_area = faces[keep], corners[keep], double_area[keep]
    cot = np.empty((len(faces), 3))
    angle = np.empty((len(faces), 3))
    for c in range(3):
        u = corners[:, (c + 1) % 3] - corners[:, c]
        v = corners[:, (c + 2) % 3] - corners[:, c]
        dot = np.einsum("ij,ij->i", u, v)
        cross = np.linalg.norm(np.cross(u, v), axis=1)
        cot[:, c] = dot / cross
        angle[:, c] = np.arctan2(cross, dot)
    return faces, corners, double_area, cot, angle


def _mixed_area(points, faces, corners, double_area, cot, angle):
    """Meyer et al. 2003 mixed Voronoi area per vertex (their Fig. 4 algorithm)."""
    n = len(points)
    area = 0.5 * double_area
    contribution = np.empty((len(faces), 3))
    for c in range(3):
        nxt, prv = (c + 1) % 3, (c + 2) % 3
        # Voronoi region of corner c: edges to the other two corners, weighted by the
        # cotangent of the opposite angles.
        edge_next = np.sum((corners[:, nxt] - corners[:, c]) ** 2, axis=1)
        edge_prev = np.sum((corners[:, prv] - corners[:, c]) ** 2, axis=1)
        contribution[:, c] = (edge_next * cot[:, prv] + edge_prev * cot[:, nxt]) / 8.0
    obtuse = angle > np.pi / 2
    any_obtuse = obtuse.any(axis=1)
    contribution[any_obtuse] = (area[any_obtuse, None] / 4.0) * np.where(obtuse[any_obtuse], 2.0, 1.0)
    return np.bincount(faces.ravel(), weights=contribution.ravel(), minlength=n)


def _boundary_vertices(faces, n):
    """Vertices on an edge used by exactly one (non-degenerate) face."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = np.zeros(n, dtype=bool)
    boundary[unique[counts == 1].ravel()] = True
    return boundary


def _fill_undefined(points, values, defined):
    """Give vertices without a defined value the value of the nearest vertex that has one.

    Unreferenced vertices (the bunny has 1,113, lying on the scanned surface) and vertices
    whose faces are all degenerate have no angle sum or area; a constant such as 0 would
    pile them into one CCH bin, the nearest defined value keeps the distribution intact.
    """
    if defined.all():
        return values
    if not defined.any():
        values[:] = 0.0
        return values
    from scipy.spatial import cKDTree

    _, nearest = cKDTree(points[defined]).query(points[~defined], workers=-1)
    values[~defined] = values[defined][nearest]
    return values


def _vertex_normals(points, faces):
    """Area-weighted vertex normals (unit; zero for vertices with no face of positive area)."""
    # in the power-of-two unit of cchsal._validate.length_unit: the same bits, and no cross product of a
    # cloud at 1e90 (or 1e-90) overflows (or underflows) on the way
    corners = (points * length_unit(points))[faces]
    face_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros_like(points)
    for c in range(3):
        for d in range(3):
            normals[:, d] += np.bincount(faces[:, c], weights=face_normal[:, d], minlength=len(points))
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def _angle_defect(points, faces):
    n = len(points)
    # angles and areas in the power-of-two unit of cchsal._validate.length_unit, K scaled back (exact)
    unit = length_unit(points)
    points = points * unit
    faces, corners, double_area, cot, angle = _face_geometry(points, faces)
    angle_sum = np.bincount(faces.ravel(), weights=angle.ravel(), minlength=n)
    area = _mixed_area(points, faces, corners, double_area, cot, angle)
    full_angle = np.where(_boundary_vertices(faces, n), np.pi, 2.0 * np.pi)
    defined = area > 0
    curvature = np.zeros(n)
    curvature[defined] = (full_angle[defined] - angle_sum[defined]) / area[defined]
    return _fill_undefined(points, curvature * (unit * unit), defined)


def _cotangent_mean(points, faces):
    n = len(points)
    # in the power-of-two unit of cchsal._validate.length_unit, H scaled back (exact)
    unit = length_unit(points)
    points = points * unit
    normals = _vertex_normals(points, faces)
    faces, corners, double_area, cot, angle = _face_geometry(points, faces)
    area = _mixed_area(points, faces, corners, double_area, cot, angle)
    laplacian = np.zeros((n, 3))
    for c in range(3):
        a, b = faces[:, (c + 1) % 3], faces[:, (c + 2) % 3]
        # corner c is opposite edge (a, b): cot_c (x_a - x_b) goes to a, the negative to b
        edge = cot[:, c, None] * (corners[:, (c + 1) % 3] - corners[:, (c + 2) % 3])
        for d in range(3):
            laplacian[:, d] += np.bincount(a, weights=edge[:, d], minlength=n)
            laplacian[:, d] -= np.bincount(b, weights=edge[:, d], minlength=n)
    defined = area > 0
    mean_normal = np.zeros((n, 3))
    mean_normal[defined] = laplacian[defined] / (4.0 * area[defined, None])
    magnitude = np.linalg.norm(mean_normal, axis=1)
    sign = np.where(np.einsum("ij,ij->i", mean_normal, normals) < 0, -1.0, 1.0)
    return _fill_undefined(points, sign * magnitude * unit, defined)


# --------------------------------------------------------------------------- quadric fit


@njit(cache=True, inline="always")
def _solve_spd6(matrix, rhs, out):
    """Solve a 6x6 symmetric positive (semi)definite system by Cholesky, in place.

    A ridge of ``_RIDGE`` x trace keeps rank-deficient neighborhoods (all points on one
    line) finite, and changes a well-posed fit by about ``_RIDGE`` x its condition number.
    Returns False if the factorisation still fails (the caller then reports 0).
    """
    ridge = 0.0
    for r in range(6):
        ridge += matrix[r, r]
    ridge = _RIDGE * ridge + 1e-300
    for r in range(6):
        matrix[r, r] += ridge
    for r in range(6):
        s = matrix[r, r]
        for q in range(r):
            s -= matrix[r, q] * matrix[r, q]
        if s <= 0.0:
            return False
        diag = np.sqrt(s)
        matrix[r, r] = diag
        for t in range(r + 1, 6):
            s = matrix[t, r]
            for q in range(r):
                s -= matrix[t, q] * matrix[r, q]
            matrix[t, r] = s / diag
    for r in range(6):  # forward: L y = rhs
        s = rhs[r]
        for q in range(r):
            s -= matrix[r, q] * out[q]
        out[r] = s / matrix[r, r]
    for r in range(5, -1, -1):  # backward: L^T x = y
        s = out[r]
        for q in range(r + 1, 6):
            s -= matrix[q, r] * out[q]
        out[r] = s / matrix[r, r]
    return True


# _frame, _finish, _ball_moments, _fit_sums: called by _quadric_ball only, without numba's
# Python and C entry points (a first run compiles less; see cchsal.walk)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _frame(m, s1, s2, orient, frame):
    """PCA frame from first and second moments of the offsets ``d = q - center``.

    ``s1 = sum d``, ``s2 = sum d d^T`` over the ``m`` neighbors. Writes the rows e1, e2,
    normal of a right-handed frame into ``frame`` (3, 3), the normal turned toward
    ``orient``; returns the RMS offset length (the fit's unit), 0 if all points coincide.

    The normal is the eigenvector of the covariance's smallest eigenvalue, in closed form:
    the eigenvalue by the trigonometric formula for symmetric 3x3 matrices (accurate to
    rounding of the largest one where it matters, since the smallest is well apart from
    the other two on a surface), the vector as the longest cross product of two rows of
    ``cov - smallest I``. The fit is invariant under a rotation of the tangent plane
    (its design spans the same space in any tangent basis), so e1 is any tangent
    direction: the coordinate axis least aligned with the normal, made orthogonal to it.
    Against the Jacobi rotations it replaces: 0.92x the kernel's CPU on the 140k bunny;
    K moves by the ridge's dependence on the tangent basis, at most 9e-11 of max |K|
    there (benchmarks/log/benchmarks.md).
    """
    inv = 1.0 / m
    mx, my, mz = s1[0] * inv, s1[1] * inv, s1[2] * inv
    c00 = s2[0, 0] * inv - mx * mx
    c11 = s2[1, 1] * inv - my * my
    c22 = s2[2, 2] * inv - mz * mz
    c01 = s2[0, 1] * inv - mx * my
    c02 = s2[0, 2] * inv - mx * mz
    c12 = s2[1, 2] * inv - my * mz
    q = (c00 + c11 + c22) / 3.0
    p1 = c01 * c01 + c02 * c02 + c12 * c12
    b00, b11, b22 = c00 - q, c11 - q, c22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    nx = 0.0
    ny = 0.0
    nz = 1.0
    if p2 > 0.0:
        p = np.sqrt(p2 / 6.0)
        det = b00 * (b11 * b22 - c12 * c12) - c01 * (c01 * b22 - c12 * c02) + c02 * (c01 * c12 - b11 * c02)
        rr = det / (2.0 * p * p * p)
        if rr < -1.0:
            rr = -1.0
        elif rr > 1.0:
            rr = 1.0
        phi = np.arccos(rr) / 3.0
        smallest = q + 2.0 * p * np.cos(phi + 2.0943951023931957)
        for refinement in range(3):
            if refinement > 0:
                # Rayleigh quotient of the vector found: the formula loses half the digits
                # of the two smaller eigenvalues when they are close to each other next to
                # the largest (an elongated ball); two rounds restore them
                smallest = (
                    nx * (c00 * nx + c01 * ny + c02 * nz)
                    + ny * (c01 * nx + c11 * ny + c12 * nz)
                    + nz * (c02 * nx + c12 * ny + c22 * nz)
                )
            a00, a11, a22 = c00 - smallest, c11 - smallest, c22 - smallest
            # null vector of cov - smallest I: the longest cross product of two of its rows
            u0, u1, u2 = c01 * c12 - c02 * a11, c02 * c01 - a00 * c12, a00 * a11 - c01 * c01
            v0, v1, v2 = c01 * a22 - c02 * c12, c02 * c02 - a00 * a22, a00 * c12 - c01 * c02
            w0, w1, w2 = a11 * a22 - c12 * c12, c12 * c02 - c01 * a22, c01 * c12 - a11 * c02
            nu = u0 * u0 + u1 * u1 + u2 * u2
            nv = v0 * v0 + v1 * v1 + v2 * v2
            nw = w0 * w0 + w1 * w1 + w2 * w2
            best = nu
            nx, ny, nz = u0, u1, u2
            if nv > best:
                best = nv
                nx, ny, nz = v0, v1, v2
            if nw > best:
                best = nw
                nx, ny, nz = w0, w1, w2
            rows = a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * p1
            if not best > 1e-24 * rows * rows:
                break
            length = np.sqrt(best)
            nx, ny, nz = nx / length, ny / length, nz / length
        if not best > 1e-24 * rows * rows:
            # cov - smallest I has rank <= 1 (two equal smallest eigenvalues: collinear
            # points): any vector orthogonal to its longest row
            r0 = a00 * a00 + c01 * c01 + c02 * c02
            r1 = c01 * c01 + a11 * a11 + c12 * c12
            r2 = c02 * c02 + c12 * c12 + a22 * a22
            gx, gy, gz = a00, c01, c02
            if r1 > r0 and r1 >= r2:
                gx, gy, gz = c01, a11, c12
            elif r2 > r0 and r2 > r1:
                gx, gy, gz = c02, c12, a22
            if abs(gx) <= abs(gy) and abs(gx) <= abs(gz):
                nx, ny, nz = 0.0, -gz, gy
            elif abs(gy) <= abs(gz):
                nx, ny, nz = gz, 0.0, -gx
            else:
                nx, ny, nz = -gy, gx, 0.0
            length = np.sqrt(nx * nx + ny * ny + nz * nz)
            if length > 0.0:
                nx, ny, nz = nx / length, ny / length, nz / length
            else:
                nx, ny, nz = 0.0, 0.0, 1.0
    if nx * orient[0] + ny * orient[1] + nz * orient[2] < 0.0:
        nx, ny, nz = -nx, -ny, -nz
    # e1: the coordinate axis least aligned with the normal, made orthogonal to it
    if abs(nx) <= abs(ny) and abs(nx) <= abs(nz):
        ex, ey, ez = 1.0 - nx * nx, -nx * ny, -nx * nz
    elif abs(ny) <= abs(nz):
        ex, ey, ez = -ny * nx, 1.0 - ny * ny, -ny * nz
    else:
        ex, ey, ez = -nz * nx, -nz * ny, 1.0 - nz * nz
    length = np.sqrt(ex * ex + ey * ey + ez * ez)
    ex, ey, ez = ex / length, ey / length, ez / length
    frame[2, 0], frame[2, 1], frame[2, 2] = nx, ny, nz
    frame[0, 0], frame[0, 1], frame[0, 2] = ex, ey, ez
    frame[1, 0] = ny * ez - nz * ey
    frame[1, 1] = nz * ex - nx * ez
    frame[1, 2] = nx * ey - ny * ex
    return np.sqrt((s2[0, 0] + s2[1, 1] + s2[2, 2]) / m)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _finish(ata, atz, scale, out, coef):
    """Solve the fit and write K, H, k1, k2 of its Monge patch at the origin into ``out``
    (``coef``: a buffer of 6, so that no center allocates)."""
    for p in range(6):
        for q in range(p + 1, 6):
            ata[p, q] = ata[q, p]
    if not _solve_spd6(ata, atz, coef):
        for p in range(4):  # a loop, not out[:] = 0.0: a slice assignment compiles numba's shape checks
            out[p] = 0.0
        return
    # Back to model units: z = h z', x = h x'  =>  second-order terms / h, slopes unchanged.
    zxx = 2.0 * coef[0] / scale
    zxy = coef[1] / scale
    zyy = 2.0 * coef[2] / scale
    zx = coef[3]
    zy = coef[4]
    w2 = 1.0 + zx * zx + zy * zy
    # Monge patch (x, y, z(x, y)): E, F, G = 1 + zx^2, zx zy, 1 + zy^2 and
    # L, M, N = (zxx, zxy, zyy) / sqrt(w2) for the normal (-zx, -zy, 1) / sqrt(w2).
    gauss = (zxx * zyy - zxy * zxy) / (w2 * w2)
    mean_up = ((1.0 + zx * zx) * zyy - 2.0 * zx * zy * zxy + (1.0 + zy * zy) * zxx) / (2.0 * w2**1.5)
    # The fit's normal points along +normal (outward); a convex surface bends away from it,
    # so its height is concave and mean_up < 0: flip to make a sphere +1/R.
    mean = -mean_up
    disc = mean * mean - gauss
    root = np.sqrt(disc) if disc > 0.0 else 0.0
    out[0] = gauss
    out[1] = mean
    out[2] = mean + root
    out[3] = mean - root


#: Floating-point freedom of the reduction loops over a ball (_ball_moments, _fit_sums):
#: reassociation lets LLVM keep the sums in SIMD lanes. The sums then round in another
#: order than a sequential loop (1e-16 relative), but always the same order for the same
#: ball, so values stay bit-identical across threads, tiles and runs.
_REDUCTION_MATH = {"reassoc", "contract"}


@njit(cache=True, fastmath=_REDUCTION_MATH, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _ball_moments(bx, by, bz, m, s1, s2):
    """``s1 = sum d`` and ``s2 = sum d d^T`` over the first ``m`` buffered offsets."""
    sx = sy = sz = 0.0
    sxx = sxy = sxz = syy = syz = szz = 0.0
    for k in range(m):
        x, y, z = bx[k], by[k], bz[k]
        sx += x
        sy += y
        sz += z
        sxx += x * x
        sxy += x * y
        sxz += x * z
        syy += y * y
        syz += y * z
        szz += z * z
    s1[0], s1[1], s1[2] = sx, sy, sz
    s2[0, 0], s2[0, 1], s2[0, 2] = sxx, sxy, sxz
    s2[1, 0], s2[1, 1], s2[1, 2] = sxy, syy, syz
    s2[2, 0], s2[2, 1], s2[2, 2] = sxz, syz, szz


@njit(cache=True, fastmath=_REDUCTION_MATH, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _fit_sums(bx, by, bz, bd, m, axes, ata, atz, cycles, keep):
    """Normal equations of the height fit over the first ``m`` buffered offsets.

    In the frame (x, y, z) = axes d (``axes`` = the frame's rows / the length unit), the
    design row is ``(x^2, xy, y^2, x, y, 1)``: ``A^T A`` holds the 15 moments
    ``sum x^a y^b`` (a + b <= 4) and ``A^T z`` six more, 21 sums instead of the 27
    products of the row-by-row form. ``axes`` comes in already divided: under
    reassociation LLVM would otherwise turn ``d * (e / scale)`` into a division per point.
    """
    e10, e11, e12 = axes[0, 0], axes[0, 1], axes[0, 2]
    e20, e21, e22 = axes[1, 0], axes[1, 1], axes[1, 2]
    n0, n1, n2 = axes[2, 0], axes[2, 1], axes[2, 2]
    m10 = m01 = m20 = m11 = m02 = 0.0
    m30 = m21 = m12 = m03 = 0.0
    m40 = m31 = m22 = m13 = m04 = 0.0
    z00 = z10 = z01 = z20 = z11 = z02 = 0.0
    count = 0.0
    for k in range(m):
        u = bd[k] * cycles
        w = 1.0 if u - np.floor(u) < keep else 0.0
        dx, dy, dz = bx[k], by[k], bz[k]
        x = dx * e10 + dy * e11 + dz * e12
        y = dx * e20 + dy * e21 + dz * e22
        z = (dx * n0 + dy * n1 + dz * n2) * w
        xw, yw = x * w, y * w
        x2, xy, y2 = x * xw, x * yw, y * yw
        count += w
        m10 += xw
        m01 += yw
        m20 += x2
        m11 += xy
        m02 += y2
        m30 += x2 * x
        m21 += x2 * y
        m12 += x * y2
        m03 += y2 * y
        m40 += x2 * (x * x)
        m31 += x2 * (x * y)
        m22 += x2 * (y * y)
        m13 += xy * (y * y)
        m04 += y2 * (y * y)
        z00 += z
        z10 += x * z
        z01 += y * z
        z20 += x2 * z
        z11 += xy * z
        z02 += y2 * z
    # rows and columns in the order x^2, xy, y^2, x, y, 1 (lower triangle; _finish mirrors it)
    ata[0, 0] = m40
    ata[1, 0], ata[1, 1] = m31, m22
    ata[2, 0], ata[2, 1], ata[2, 2] = m22, m13, m04
    ata[3, 0], ata[3, 1], ata[3, 2], ata[3, 3] = m30, m21, m12, m20
    ata[4, 0], ata[4, 1], ata[4, 2], ata[4, 3], ata[4, 4] = m21, m12, m03, m11, m02
    ata[5, 0], ata[5, 1], ata[5, 2], ata[5, 3], ata[5, 4], ata[5, 5] = m20, m11, m02, m10, m01, count
    atz[0], atz[1], atz[2], atz[3], atz[4], atz[5] = z20, z11, z02, z10, z01, z00


@njit(cache=True, nogil=True, no_cfunc_wrapper=True)
def _quadric_ball(
    start, stop, cx, cy, cz, orient, radii, index, min_points, max_fit, unit, grid, max_ranges, out, counts,
):
    """Fit centers ``start:stop``, each over its closed ball of radius ``radii[i]``: one walk
    over the grid's candidate ranges copies the ball's offsets into a buffer, and the
    moments (PCA frame) and the thinned normal equations run over that buffer. Center
    ``i`` writes ``out[index[i]]`` and ``counts[index[i]]`` (the caller's order).

    Centers with fewer than ``min_points`` in their ball get ``counts < min_points`` and
    an untouched ``out`` row; the caller refits them over their nearest points.

    The offsets enter the fit times ``unit``, a power of two (about 1 / the cloud's
    extent), and K, H, k1, k2 are scaled back: exact operations, so the result is the same
    bits as in the cloud's own units wherever those neither overflow nor underflow, while
    the frame's products of three or four covariances (up to the 8th power of a length)
    stay in range for a cloud of any size float64 can hold.
    """
    xs, ys, zs = grid.xs, grid.ys, grid.zs
    lo_buf, hi_buf = range_buffers(max_ranges)
    capacity = 1024
    bx = np.empty(capacity)
    by = np.empty(capacity)
    bz = np.empty(capacity)
    bd = np.empty(capacity)
    s1 = np.empty(3)
    s2 = np.empty((3, 3))
    frame = np.empty((3, 3))
    axes = np.empty((3, 3))
    ata = np.empty((6, 6))
    atz = np.empty(6)
    coef = np.empty(6)  # _solve_spd6 writes each entry before it reads it
    for i in range(start, stop):
        px, py, pz = cx[i], cy[i], cz[i]
        radius = radii[i]
        r2 = radius * radius
        n_ranges = ball_ranges(grid, px, py, pz, radius, lo_buf, hi_buf)
        total = 0
        for t in range(n_ranges):
            total += hi_buf[t] - lo_buf[t]
        if total > capacity:
            capacity = max(total, 2 * capacity)
            bx = np.empty(capacity)
            by = np.empty(capacity)
            bz = np.empty(capacity)
            bd = np.empty(capacity)
        # every candidate is written at slot m, which only advances for those inside
        # the ball: a compaction without a branch on the distance test. Unsigned
        # indices: numba then drops the negative-index wraparound of each of the seven
        # accesses (0.71x the loop's CPU on the 140k bunny).
        slot = np.uint64(0)
        for t in range(n_ranges):
            for j in range(np.uint64(lo_buf[t]), np.uint64(hi_buf[t])):
                dx, dy, dz = xs[j] - px, ys[j] - py, zs[j] - pz
                d2 = dx * dx + dy * dy + dz * dz
                bx[slot] = dx * unit
                by[slot] = dy * unit
                bz[slot] = dz * unit
                bd[slot] = d2
                slot += np.uint64(1) if d2 <= r2 else np.uint64(0)
        m = np.int64(slot)
        row = index[i]
        counts[row] = m
        if m < min_points:
            continue
        _ball_moments(bx, by, bz, m, s1, s2)
        scale = _frame(m, s1, s2, orient[i], frame)
        if scale == 0.0:
            for p in range(4):
                out[row, p] = 0.0
            continue
        # A ball of m > max_fit points enters the fit through about max_fit of them,
        # thinned by a hash of each point's distance to the center: kept when the
        # fractional part of |d|^2 (1024 / r^2) is below max_fit / m. That is evenly
        # spread over the ball, and, unlike any choice by index or by grid position,
        # invariant under rigid motion and reordering. The frame still uses them all,
        # and the fit keeps the ball's extent, which is what beats noise (error ~
        # 1 / (extent^2 sqrt(points))), at a bounded cost. The hash is a 0/1 weight
        # in the fit's sums (one vectorized loop, no second compaction); keep = 2
        # keeps every point.
        keep = max_fit / m if m > max_fit else 2.0
        for p in range(3):
            for q in range(3):
                axes[p, q] = frame[p, q] / scale
        _fit_sums(bx, by, bz, bd, m, axes, ata, atz, _THIN_CYCLES / r2, keep)
        _finish(ata, atz, scale, out[row], coef)
        out[row, 0] *= unit * unit  # K is 1 / length^2, H, k1, k2 are 1 / length
        out[row, 1] *= unit
        out[row, 2] *= unit
        out[row, 3] *= unit


def _orientation(points, faces, normals):
    """Direction each fitted normal is turned toward (its sign only matters for H, k1, k2)."""
    if normals is not None:
        return normals
    # Point cloud: away from the centroid, right for star-shaped models; pass normals otherwise.
    orient = points - points.mean(axis=0)
    if faces is not None and len(faces):
        vertex_normals = _vertex_normals(points, faces)
        has_normal = np.linalg.norm(vertex_normals, axis=1) > 0
        orient[has_normal] = vertex_normals[has_normal]
    return np.ascontiguousarray(orient)


def _ball_fit(points, centers, orient, radii, min_points):
    """:func:`_quadric_ball` for ``points[centers]`` over balls of ``radii`` in ``points``.

    ``centers=None`` fits every point (the grid's own order is then the locality order);
    ``orient=None`` leaves every frame's normal as the PCA gives it, which changes the
    sign of H, k1 and k2 only: K comes out bit-identical (each offset's y and z, hence
    every sum they enter, only change sign). Returns ``(fits (c, 4), counts (c,))`` in the
    order of ``centers``.
    """
    # The grid is cut for a typical radius; a center with a larger ball just scans more
    # rows (cchsal.walk.ball_ranges serves any radius), so a few sparse regions with a long k-th
    # neighbor distance do not coarsen the grid for everyone. Rows of side r (not the
    # CCH's r / 2): 405 -> more candidates per ball but 13 -> 6 rows, 0.89x the kernel's
    # CPU on the 140k bunny (benchmarks/log/benchmarks.md).
    # A ball scans about (2 r / cell)^2 rows, so the largest one bounds the cell from below
    # (_MAX_ROW_SPAN rows a side): with most points coincident (a typical radius near 0)
    # or a stray point far from a sparse region, the typical ball alone asked for up to
    # 1e300 rows (MemoryError).
    typical = max(float(np.percentile(radii, 90)), float(radii.max()) / _MAX_ROW_SPAN)
    grid = build_grid(points, _FIT_ROW_FACTOR * typical)
    span = int(np.ceil(2.0 * float(radii.max()) / grid.cell * (1.0 + 1e-9))) + 3
    if centers is None:
        # locality_order(grid, points) is the grid's own (row, x) sort
        sequence = grid.order
        located = (grid.xs, grid.ys, grid.zs)
    else:
        chosen = points[centers]
        sequence = locality_order(grid, chosen)
        located = tuple(np.ascontiguousarray(chosen[sequence, axis]) for axis in range(3))
    count = len(sequence)
    orient = np.zeros((count, 3)) if orient is None else np.ascontiguousarray(orient[sequence])
    counts = np.empty(count, dtype=np.int64)
    out = np.empty((count, 4))
    # the kernel writes each center's row in the order of `centers` (no scatter afterwards)
    arguments = (*located, orient, np.ascontiguousarray(radii[sequence]), sequence, min_points, MAX_FIT_POINTS,
                 length_unit(points), grid.kernel, max(span * span, grid.max_ranges()), out, counts)
    run_tasks(_quadric_ball, *task_bounds(count, TASK_CENTERS), arguments)
    return out, counts


def _kth_distance(points, centers, k):
    """Distance from each of ``points[centers]`` to its k-th nearest point (itself first),
    a hair longer so that the closed ball recomputed from coordinates holds all k."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    # Query in the tree's leaf order: consecutive queries then share cache lines (1M
    # unordered points: half the query time).
    rank = np.empty(len(points), dtype=np.int64)
    rank[tree.indices] = np.arange(len(points))
    sequence = np.argsort(rank[centers], kind="stable")
    distance, _ = tree.query(points[centers[sequence]], k=k, workers=-1)
    kth = np.empty(len(centers))
    kth[sequence] = np.asarray(distance, dtype=np.float64).reshape(len(centers), k)[:, -1]
    return kth * (1.0 + 1e-9) + 1e-300


def _quadric(points, faces, neighbors, radius, normals, *, oriented=True):
    """(n, 4) array of K, H, k1, k2 from the quadric fit.

    ``oriented=False`` skips the orientation (the mesh's vertex normals): K is the same to
    the bit, H, k1 and k2 may come out with the wrong sign.
    """
    mode, size = _neighborhood(neighbors, radius, points)
    normals = _as_normals(normals, len(points))
    orient = _orientation(points, faces, normals) if oriented else None
    n = len(points)
    if mode == "knn":
        # the k nearest = the closed ball out to the k-th nearest distance (ties included)
        everyone = np.arange(n, dtype=np.int64)
        out, _ = _ball_fit(points, None, orient, _kth_distance(points, everyone, size), 0)
        return out
    out, counts = _ball_fit(points, None, orient, np.full(n, size), MIN_BALL_POINTS)
    sparse = np.flatnonzero(counts < MIN_BALL_POINTS)
    if len(sparse):
        k = min(MIN_BALL_POINTS, n)
        sparse_orient = None if orient is None else orient[sparse]
        refit, _ = _ball_fit(points, sparse, sparse_orient, _kth_distance(points, sparse, k), 0)
        out[sparse] = refit
    return out


# --------------------------------------------------------------------------- public API



def gaussian_curvature(
    points, faces=None, *, method: str = "auto", neighbors: int | None = None, radius: float | None = None,
    normals=None,
) -> np.ndarray:
    """Gaussian curvature at every point.

    Parameters
    ----------
    points : (n, 3) float
        Mesh vertices or point cloud.
    faces : (f, 3) int, optional
        Triangles; required by ``method="angle_defect"``.
    method : {"auto", "angle_defect", "quadric"}
        ``"auto"`` is ``"quadric"`` over the ball of :func:`auto_radius` (about
        ``clip(0.75 sqrt(n), 20, 400)`` points), for meshes and point clouds (measured
        choice, benchmarks/log/curvature.md).
    neighbors : int, optional
        Quadric fit over the ``neighbors`` nearest points (>= 6, the point included;
        capped at n; more than 128 are thinned as a large ball is, see Notes).
    radius : float, optional
        Quadric fit over the ball of this radius instead (model units).
    normals : (n, 3) float, optional
        Only orient the fitted frames; K does not depend on it.

    Returns
    -------
    (n,) float
        In input order. Finite everywhere.

    Raises
    ------
    ValueError
        Bad shapes, non-finite coordinates, face indices out of range, an unknown method,
        ``"angle_defect"`` without faces, both ``neighbors`` and ``radius``, ``radius <= 0``,
        ``neighbors < 6`` or fewer than 6 points for the quadric fit.

    Notes
    -----
    Angle defect (Meyer et al. 2003): ``K_i = (2 pi - sum of the corner angles at i) /
    A_mixed(i)``; on a boundary vertex ``pi`` replaces ``2 pi`` (the defect of a flat
    boundary vertex is then 0, but a boundary value mixes in the boundary's geodesic
    curvature and is not a surface curvature). Faces with a repeated vertex or zero area
    are skipped in all sums. Vertices with no face of positive area (unreferenced
    vertices, such as the bunny's 1,113) take the value of the nearest vertex that has
    one, so they neither break nor distort the CCH; with no valid face at all, 0.

    The quadric fit: for each point, its neighborhood (the ``neighbors`` nearest points,
    itself included, as the closed ball out to the k-th distance, so ties there are all
    in; or the closed ball of ``radius``, default :func:`auto_radius`; a ball
    with fewer than 10 points is replaced by the 10 nearest, and one of ``m > 128`` points
    enters the least squares through about 128 of them, those whose ``|d|^2 (1024 / r^2)``
    has a fractional part below ``128 / m``, a choice that is invariant under rigid motion
    and reordering) gives a PCA frame whose normal is the eigenvector of the smallest
    eigenvalue, oriented along ``normals`` if given, else along the mesh's area-weighted
    vertex normal, else away from the cloud's centroid (right for star-shaped models only;
    K does not depend on it). ``z = a x^2 + b xy + c y^2 + d x + e y + f`` is fitted by
    least squares in that frame, centered on the point, and the curvature is that of the
    Monge patch at the point: with ``p = d, q = e, r = 2a, s = b, t = 2c``,
    ``K = (r t - s^2) / (1 + p^2 + q^2)^2`` and
    ``H = -((1 + p^2) t - 2 p q s + (1 + q^2) r) / (2 (1 + p^2 + q^2)^(3/2))``.
    A rank-deficient neighborhood (all points on a line) gets a ridge-regularised fit;
    coincident points give 0.

    References
    ----------
    M. Meyer, M. Desbrun, P. Schröder, A. H. Barr, "Discrete differential-geometry operators
    for triangulated 2-manifolds", VisMath 2003.
    W. Wei et al., "Surface saliency detection based on curvature co-occurrence histograms",
    IEEE Access (the CCH uses Gaussian curvature per point).

    Examples
    --------
    >>> from cchsal.synthetic import sphere_mesh
    >>> points, faces = sphere_mesh(2.0, subdivisions=4)
    >>> k = gaussian_curvature(points, faces, method="angle_defect")
    >>> bool(abs(k / 0.25 - 1).max() < 0.003)
    True
    >>> k = gaussian_curvature(points, faces)  # quadric fit, about 38 points each
    >>> bool(abs(k / 0.25 - 1).max() < 0.05)
    True
    """
    points, faces, method = _inputs(points, faces, method, _GAUSSIAN_METHODS, ("angle_defect",))
    if method == "angle_defect":
        if neighbors is not None or radius is not None:
            raise ValueError("neighbors and radius apply to method='quadric', not 'angle_defect'")
        return _angle_defect(points, faces)
    return _quadric(points, faces, neighbors, radius, normals, oriented=False)[:, 0].copy()


def mean_curvature(
    points, faces=None, *, method: str = "auto", neighbors: int | None = None, radius: float | None = None,
    normals=None,
) -> np.ndarray:
    """Signed mean curvature at every point (sphere with outward normals: ``+1/R``).

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int, optional
        Triangles; required by ``method="cotangent"``.
    method : {"auto", "cotangent", "quadric"}
        ``"auto"`` is ``"quadric"`` over the ball of :func:`auto_radius`; ``"cotangent"``
        is the more accurate on clean, regular meshes, the quadric fit under noise
        (benchmarks/log/curvature.md, part D).
    neighbors, radius, normals
        As in :func:`gaussian_curvature`; for point clouds without ``normals`` the sign
        assumes the normal points away from the centroid.

    Returns
    -------
    (n,) float

    Raises
    ------
    ValueError, TypeError
        Bad shapes or values of ``points`` and ``faces``, an unknown ``method``, a
        mesh-only method (``"cotangent"``) on a point cloud, ``neighbors`` or ``radius`` with
        a method that does not use them, too few points for the quadric fit.

    Notes
    -----
    Cotangent (Meyer et al. 2003): ``H n = (1 / (4 A_mixed)) sum_j (cot a_ij + cot b_ij)
    (x_i - x_j)``, ``H = |H n|`` signed by the area-weighted vertex normal. Skips
    degenerate faces and fills vertices without area as :func:`gaussian_curvature` does.
    On boundary vertices the cotangent Laplacian is not the mean curvature.
    The quadric fit is described under :func:`gaussian_curvature`; its ``H`` is the mean
    of the Monge patch's principal curvatures, signed by the oriented normal.
    """
    points, faces, method = _inputs(points, faces, method, _MEAN_METHODS, ("cotangent",))
    if method == "cotangent":
        if neighbors is not None or radius is not None:
            raise ValueError("neighbors and radius apply to method='quadric', not 'cotangent'")
        return _cotangent_mean(points, faces)
    return _quadric(points, faces, neighbors, radius, normals)[:, 1].copy()


def principal_curvatures(
    points, faces=None, *, neighbors: int | None = None, radius: float | None = None, normals=None
) -> tuple[np.ndarray, np.ndarray]:
    """Principal curvatures ``k1 >= k2`` from the quadric fit.

    ``k1, k2 = H +- sqrt(max(H^2 - K, 0))``, so ``k1 k2 = K`` and ``(k1 + k2) / 2 = H``
    of :func:`gaussian_curvature` and :func:`mean_curvature` with ``method="quadric"``.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int, optional
        Only orient the frames (vertex normals).
    neighbors, radius, normals
        As in :func:`gaussian_curvature`.

    Returns
    -------
    k1, k2 : (n,) float

    Raises
    ------
    ValueError, TypeError
        As :func:`mean_curvature` with ``method="quadric"``.
    """
    points, faces, _ = _inputs(points, faces, "quadric", ("quadric",), ())
    out = _quadric(points, faces, neighbors, radius, normals)
    return out[:, 2].copy(), out[:, 3].copy()


def curvature_values(points, faces, curvature, *, kind: str, method: str = "this method"):
    """Per-point curvature from an estimator name or given values (what every saliency method reads).

    Parameters
    ----------
    points : (n, 3) float64
    faces : (f, 3) int64 or None
    curvature : str or (n,) float
        An estimator name of ``kind`` or the values themselves.
    kind : {"gaussian", "mean"}
    method : str
        Saliency method name, for the error message.

    Returns
    -------
    values : (n,) float64
    curvature_method : str
        The estimator name, or ``"given"``.

    Raises
    ------
    ValueError
        An estimator name not of ``kind``, or values of the wrong shape or not finite.
    TypeError
        Values that are not numbers.
    """
    one_of(kind, "kind", ("gaussian", "mean"))
    if isinstance(curvature, str):
        names = GAUSSIAN_METHODS if kind == "gaussian" else MEAN_METHODS
        if curvature not in names:
            raise ValueError(
                f"{method} uses {kind} curvature: curvature must be one of {', '.join(map(repr, names))} "
                f"or an (n,) array; got {curvature!r}"
            )
        estimate = gaussian_curvature if kind == "gaussian" else mean_curvature
        return estimate(points, faces, method=curvature), curvature
    return as_values(curvature, len(points), "curvature"), "given"

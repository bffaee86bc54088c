"""Curvature estimators against analytic shapes, libigl, and a brute-force NumPy twin.

Tolerances are stated next to each check; they are a little above what was measured
(benchmarks/curvature_study.py part D and the values quoted in the comments).
"""

import numpy as np
import pytest

from cchsal import curvature, synthetic
from cchsal.curvature import gaussian_curvature, mean_curvature, principal_curvatures


def _sphere_cloud(n, radius, seed):
    points = np.random.default_rng(seed).normal(size=(n, 3))
    return points * radius / np.linalg.norm(points, axis=1, keepdims=True)


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _interior(faces, n):
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    inside = np.ones(n, dtype=bool)
    inside[unique[counts == 1].ravel()] = False
    return inside


# --------------------------------------------------------------------------- analytic shapes


def test_sphere_mesh_both_methods():
    radius = 2.0
    points, faces = synthetic.sphere_mesh(radius, 4)
    # angle defect: max relative error 0.14 % measured at level 4
    np.testing.assert_allclose(gaussian_curvature(points, faces, method="angle_defect"), 1 / radius**2, rtol=3e-3)
    # cotangent: 9e-6 measured
    np.testing.assert_allclose(mean_curvature(points, faces, method="cotangent"), 1 / radius, rtol=1e-4)
    # quadric (default neighborhood, ~38 points on 2562 vertices): 4.5 % / 2.2 % measured
    np.testing.assert_allclose(gaussian_curvature(points, faces), 1 / radius**2, rtol=0.07)
    np.testing.assert_allclose(mean_curvature(points, faces), 1 / radius, rtol=0.035)


def test_sphere_point_cloud_quadric_and_orientation():
    radius = 2.0
    points = _sphere_cloud(5000, radius, seed=1)
    # 2.6 % (K) and 1.3 % (H) maximal relative error measured
    np.testing.assert_allclose(gaussian_curvature(points), 1 / radius**2, rtol=0.05)
    np.testing.assert_allclose(mean_curvature(points), 1 / radius, rtol=0.03)
    # inward normals flip H and the principal curvatures, not K
    inward = -points
    np.testing.assert_allclose(mean_curvature(points, normals=inward), -1 / radius, rtol=0.03)
    np.testing.assert_allclose(
        gaussian_curvature(points, normals=inward), gaussian_curvature(points), rtol=1e-12, atol=1e-12
    )
    k1, k2 = principal_curvatures(points)
    assert np.all(k1 >= k2)
    np.testing.assert_allclose(k1, 1 / radius, rtol=0.05)
    np.testing.assert_allclose(k2, 1 / radius, rtol=0.05)


def test_plane_is_flat():
    points, faces = synthetic.plane_mesh(1.0, 21)
    inside = _interior(faces, len(points))
    assert np.abs(gaussian_curvature(points, faces, method="angle_defect")[inside]).max() < 1e-9
    assert np.abs(mean_curvature(points, faces, method="cotangent")[inside]).max() < 1e-9
    for function in (gaussian_curvature, mean_curvature):
        assert np.abs(function(points, faces)).max() < 1e-9
        assert np.abs(function(points)).max() < 1e-9


def test_cylinder():
    radius = 0.5
    points, faces = synthetic.cylinder_mesh(radius, 2.0, n_around=64, n_height=41)
    z = points[:, 2]
    not_boundary_row = np.abs(z) < 0.95
    # one-ring operators are exact away from the boundary rows (3.6e-13 measured)
    assert np.abs(gaussian_curvature(points, faces, method="angle_defect")[not_boundary_row]).max() < 1e-9
    np.testing.assert_allclose(
        mean_curvature(points, faces, method="cotangent")[not_boundary_row], 1 / (2 * radius), rtol=1e-9
    )
    # the quadric fit needs its neighborhood off the boundary: |z| < 0.5
    # (measured 0.0031 for K, 2.3 % for H, 4.4 % for k1, 0.0015 for k2)
    middle = np.abs(z) < 0.5
    assert np.abs(gaussian_curvature(points, faces)[middle]).max() < 0.01
    np.testing.assert_allclose(mean_curvature(points, faces)[middle], 1 / (2 * radius), rtol=0.04)
    k1, k2 = principal_curvatures(points, faces)
    np.testing.assert_allclose(k1[middle], 1 / radius, rtol=0.07)
    assert np.abs(k2[middle]).max() < 0.005


def test_torus_against_analytic():
    major, minor = 1.0, 0.3
    points, faces = synthetic.torus_mesh(major, minor, 128, 64)
    truth_k = synthetic.torus_gaussian_curvature(points, major, minor)
    truth_h = synthetic.torus_mean_curvature(points, major, minor)
    # K spans -4.76 .. 2.56, H 0.95 .. 2.05; one-ring operators: max error 0.0041 and 0.00055
    assert np.abs(gaussian_curvature(points, faces, method="angle_defect") - truth_k).max() < 0.01
    assert np.abs(mean_curvature(points, faces, method="cotangent") - truth_h).max() < 0.002
    # quadric fit, default neighborhood: median 0.14 / max 0.32 for K, median 0.10 for H
    error_k = np.abs(gaussian_curvature(points, faces) - truth_k)
    error_h = np.abs(mean_curvature(points, faces) - truth_h)
    assert np.median(error_k) < 0.2 and error_k.max() < 0.5
    assert np.median(error_h) < 0.15


def test_gauss_bonnet():
    # sum of K_i A_i is the total angle defect, exactly 2 pi chi
    points, faces = synthetic.sphere_mesh(1.0, 3)
    area = _mixed_area(points, faces)
    total = np.sum(gaussian_curvature(points, faces, method="angle_defect") * area)
    assert abs(total - 4 * np.pi) < 1e-9
    assert abs(area.sum() - _surface_area(points, faces)) < 1e-12
    points, faces = synthetic.torus_mesh(1.0, 0.3, 48, 24)
    total = np.sum(gaussian_curvature(points, faces, method="angle_defect") * _mixed_area(points, faces))
    assert abs(total) < 1e-9


def _mixed_area(points, faces):
    geometry = curvature._face_geometry(points, faces)
    return curvature._mixed_area(points, *geometry)


def _surface_area(points, faces):
    a, b, c = (points[faces[:, i]] for i in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()


def test_convergence_with_finer_sampling():
    # median error against the analytic value, strictly decreasing
    radius = 2.0
    errors = []
    for n in (1000, 4000, 16000):  # measured 0.042, 0.023, 0.012 (relative)
        points = _sphere_cloud(n, radius, seed=n)
        errors.append(np.median(np.abs(gaussian_curvature(points) * radius**2 - 1)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.5 * errors[0]
    for method, function, truth in (
        ("angle_defect", gaussian_curvature, synthetic.torus_gaussian_curvature),
        ("cotangent", mean_curvature, synthetic.torus_mean_curvature),
        ("auto", gaussian_curvature, synthetic.torus_gaussian_curvature),
    ):
        errors = []
        for n_major in (32, 64, 128):
            points, faces = synthetic.torus_mesh(1.0, 0.3, n_major, n_major // 2)
            errors.append(np.median(np.abs(function(points, faces, method=method) - truth(points, 1.0, 0.3))))
        assert errors[0] > errors[1] > errors[2], (method, errors)


# --------------------------------------------------------------------------- properties


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"method": "quadric", "neighbors": 24},
        {"method": "quadric", "radius": 1.0},  # balls of > 128 points: thinned fits
        {"method": "angle_defect"},
    ],
)
def test_rigid_motion_and_reordering(options):
    rng = np.random.default_rng(5)
    points, faces, _ = synthetic.bumpy_sphere(subdivisions=3, rng=2)
    points = synthetic.add_noise(points, 0.001, rng)
    reference = gaussian_curvature(points, faces, **options)
    moved = points @ _random_rotation(rng).T + rng.normal(size=3) * 10
    scale = np.abs(reference).max()
    np.testing.assert_allclose(gaussian_curvature(moved, faces, **options), reference, rtol=0, atol=1e-8 * scale)
    order = rng.permutation(len(points))
    inverse = np.argsort(order)
    shuffled = gaussian_curvature(points[order], inverse[faces], **options)
    np.testing.assert_allclose(shuffled, reference[order], rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("options", [{}, {"method": "quadric", "neighbors": 24}, {"method": "angle_defect"}])
def test_scaling(options):
    # noise breaks the icosphere's distance ties, which rounding would break either way
    points, faces, _ = synthetic.bumpy_sphere(subdivisions=3, rng=4)
    points = synthetic.add_noise(points, 0.001, 4)
    reference = gaussian_curvature(points, faces, **options)
    scale = 3.7
    scaled = gaussian_curvature(points * scale, faces, **options)
    np.testing.assert_allclose(scaled * scale**2, reference, rtol=0, atol=1e-9 * np.abs(reference).max())
    h = mean_curvature(points, faces)
    np.testing.assert_allclose(mean_curvature(points * scale, faces) * scale, h, rtol=0, atol=1e-9 * np.abs(h).max())


def test_principal_curvatures_are_consistent():
    points, faces, _ = synthetic.bumpy_sphere(subdivisions=3, rng=0)
    k1, k2 = principal_curvatures(points, faces, neighbors=20)
    k = gaussian_curvature(points, faces, method="quadric", neighbors=20)
    h = mean_curvature(points, faces, method="quadric", neighbors=20)
    assert np.all(k1 >= k2)
    np.testing.assert_allclose((k1 + k2) / 2, h, atol=1e-12)
    # k1 k2 = K wherever H^2 >= K (real roots); the fit always gives that up to rounding
    np.testing.assert_allclose(k1 * k2, k, atol=1e-9 * np.abs(k).max())


# --------------------------------------------------------------------------- libigl


def test_angle_defect_and_mixed_area_match_libigl():
    igl = pytest.importorskip("igl")
    points, faces, _ = synthetic.bumpy_sphere(subdivisions=3, rng=1)
    area = _mixed_area(points, faces)
    voronoi = igl.massmatrix(points, faces, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    np.testing.assert_allclose(area, voronoi, rtol=1e-10)
    numerator = gaussian_curvature(points, faces, method="angle_defect") * area
    np.testing.assert_allclose(numerator, igl.gaussian_curvature(points, faces), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("shape", ["sphere", "torus"])
def test_quadric_matches_libigl_principal_curvature(shape):
    igl = pytest.importorskip("igl")
    if shape == "sphere":
        points, faces = synthetic.sphere_mesh(2.0, 4)
        scale = 0.5  # curvature scale 1/R
    else:
        points, faces = synthetic.torus_mesh(1.0, 0.3, 128, 64)
        scale = 1 / 0.3
    _, _, ref_k1, ref_k2, _ = igl.principal_curvature(points, faces)  # 5-ring quadric fit
    k1, k2 = principal_curvatures(points, faces)
    # torus: max |k1 - igl k1| 0.136, |k2 - igl k2| 0.049 measured (k1 ~ 3.3)
    assert np.abs(k1 - ref_k1).max() < 0.06 * scale
    assert np.abs(k2 - ref_k2).max() < 0.06 * scale
    assert np.median(np.abs(k1 - ref_k1)) < 0.03 * scale


# --------------------------------------------------------------------------- brute-force twin


def _twin_fit(points, frame_sets, orient, fit_sets=None):
    """The fit of the numba kernels, written plainly: (n, 4) K, H, k1, k2.

    The PCA frame and the length unit come from ``frame_sets[i]``, the least squares from
    ``fit_sets[i]`` (default: the same points).
    """
    fit_sets = frame_sets if fit_sets is None else fit_sets
    out = np.zeros((len(frame_sets), 4))
    for i, (frame_members, fit_members) in enumerate(zip(frame_sets, fit_sets)):
        offsets = points[frame_members] - points[i]
        centered = offsets - offsets.mean(axis=0)
        _, vectors = np.linalg.eigh(centered.T @ centered / len(frame_members))
        normal = vectors[:, 0] * (1.0 if vectors[:, 0] @ orient[i] >= 0 else -1.0)
        e1 = vectors[:, 2]
        e2 = np.cross(normal, e1)
        scale = np.sqrt(np.mean(np.sum(offsets**2, axis=1)))
        fit = points[fit_members] - points[i]
        x, y, z = fit @ e1 / scale, fit @ e2 / scale, fit @ normal / scale
        design = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=1)
        normal_matrix = design.T @ design
        normal_matrix += curvature._RIDGE * np.trace(normal_matrix) * np.eye(6)
        coef = np.linalg.solve(normal_matrix, design.T @ z)
        # the plain least squares agrees: the ridge is far below the test's tolerance
        plain = np.linalg.lstsq(design, z, rcond=None)[0]
        assert np.allclose(coef, plain, rtol=1e-6, atol=1e-6 * np.abs(plain).max())
        r, s, t = 2 * coef[0] / scale, coef[1] / scale, 2 * coef[2] / scale
        p, q = coef[3], coef[4]
        w2 = 1 + p * p + q * q
        k = (r * t - s * s) / w2**2
        h = -((1 + p * p) * t - 2 * p * q * s + (1 + q * q) * r) / (2 * w2**1.5)
        root = np.sqrt(max(h * h - k, 0.0))
        out[i] = k, h, h + root, h - root
    return out


def _noisy_cloud(n, seed):
    points, _ = synthetic.bumpy_sphere_cloud(n, rng=seed)
    return synthetic.add_noise(points, 0.002, seed)


def _assert_twin(result, twin):
    for column in range(4):
        scale = np.abs(twin[:, column]).max()
        np.testing.assert_allclose(result[:, column], twin[:, column], rtol=1e-9, atol=1e-9 * scale)


def test_knn_kernel_matches_twin():
    points = _noisy_cloud(300, seed=3)
    k = 15
    distances = np.linalg.norm(points[:, None] - points[None], axis=-1)
    neighborhoods = np.argsort(distances, axis=1, kind="stable")[:, :k]
    twin = _twin_fit(points, neighborhoods, points - points.mean(axis=0))
    _assert_twin(curvature._quadric(points, None, k, None, None), twin)


@pytest.mark.parametrize("n, radius", [(300, 0.55), (900, 1.0)])
def test_ball_kernel_matches_twin(n, radius):
    # (300, 0.55): balls of 11..35 points, all used; (900, 1.0): 166..252 points, of which
    # about 128 enter the least squares, thinned by the hash of their distance
    points = _noisy_cloud(n, seed=n)
    balls, fitted = [], []
    for i in range(n):
        offset = points - points[i]
        d2 = offset[:, 0] * offset[:, 0] + offset[:, 1] * offset[:, 1] + offset[:, 2] * offset[:, 2]
        ball = np.flatnonzero(d2 <= radius * radius)
        assert len(ball) >= curvature.MIN_BALL_POINTS
        balls.append(ball)
        if len(ball) > curvature.MAX_FIT_POINTS:
            u = d2[ball] * (curvature._THIN_CYCLES / (radius * radius))
            ball = ball[u - np.floor(u) < curvature.MAX_FIT_POINTS / len(ball)]
        fitted.append(ball)
    if n == 900:
        assert min(len(b) for b in balls) > curvature.MAX_FIT_POINTS
        kept = np.array([len(f) for f in fitted])
        assert abs(kept.mean() / curvature.MAX_FIT_POINTS - 1) < 0.05
    twin = _twin_fit(points, balls, points - points.mean(axis=0), fitted)
    _assert_twin(curvature._quadric(points, None, None, radius, None), twin)


@pytest.mark.parametrize("options", [{}, {"neighbors": 24}, {"radius": 0.5}])
def test_same_values_for_any_thread_count(options):
    """Each center depends on its own ball only: one thread and all of them agree to the bit.

    9,000 points make two tasks of the kernel (neighbors.TASK_CENTERS = 4096 centers each);
    radius 0.5 holds about 550 points per ball, so those fits are thinned.
    """
    import numba

    points = _noisy_cloud(9000, seed=21)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = (gaussian_curvature(points, **options), mean_curvature(points, **options))
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        every = (gaussian_curvature(points, **options), mean_curvature(points, **options))
    finally:
        numba.set_num_threads(before)
    for a, b in zip(one, every):
        assert np.array_equal(a, b)


def test_sparse_balls_fall_back_to_nearest_points():
    points = _noisy_cloud(300, seed=8)
    radius = 0.2  # most balls hold fewer than 10 points
    distances = np.linalg.norm(points[:, None] - points[None], axis=-1)
    counts = (distances <= radius).sum(axis=1)
    assert (counts < curvature.MIN_BALL_POINTS).mean() > 0.5
    nearest = np.argsort(distances, axis=1, kind="stable")[:, : curvature.MIN_BALL_POINTS]
    balls = [np.flatnonzero(distances[i] <= radius) if counts[i] >= curvature.MIN_BALL_POINTS else nearest[i]
             for i in range(len(points))]
    twin = _twin_fit(points, balls, points - points.mean(axis=0))
    _assert_twin(curvature._quadric(points, None, None, radius, None), twin)


# --------------------------------------------------------------------------- awkward input


def test_degenerate_faces_are_skipped():
    points, faces = synthetic.sphere_mesh(1.0, 2)
    reference_k = gaussian_curvature(points, faces, method="angle_defect")
    reference_h = mean_curvature(points, faces, method="cotangent")
    # a face with a repeated vertex, and a zero-area face on three collinear new points
    line = np.array([[2.0, 0, 0], [2.5, 0, 0], [3.0, 0, 0]])
    more_points = np.vstack([points, line])
    n = len(points)
    more_faces = np.vstack([faces, [[0, 0, 1]], [[n, n + 1, n + 2]]])
    k = gaussian_curvature(more_points, more_faces, method="angle_defect")
    h = mean_curvature(more_points, more_faces, method="cotangent")
    assert np.isfinite(k).all() and np.isfinite(h).all()
    np.testing.assert_allclose(k[:n], reference_k, rtol=1e-12)
    np.testing.assert_allclose(h[:n], reference_h, rtol=1e-12)


def test_unreferenced_vertices_take_the_nearest_value():
    points, faces = synthetic.sphere_mesh(1.0, 3)
    stray = points[:5] * 1.001  # unreferenced, just off the surface, like the bunny's
    extended = np.vstack([points, stray])
    for method, function in (("angle_defect", gaussian_curvature), ("cotangent", mean_curvature)):
        values = function(extended, faces, method=method)
        np.testing.assert_allclose(values[len(points):], values[:5], rtol=1e-12)
    # the quadric fit treats them as points of the cloud: finite, close to the sphere's
    k = gaussian_curvature(extended, faces)
    assert np.isfinite(k).all() and np.abs(k[len(points):] - 1).max() < 0.1
    # no face at all: 0, not NaN
    np.testing.assert_array_equal(
        gaussian_curvature(points, np.zeros((0, 3), int), method="angle_defect"), np.zeros(len(points))
    )


def test_coincident_and_collinear_points_stay_finite():
    line = np.stack([np.linspace(0, 1, 30), np.zeros(30), np.zeros(30)], axis=1)
    for points in (line, np.zeros((30, 3)), np.vstack([line, np.zeros((30, 3))])):
        for function in (gaussian_curvature, mean_curvature):
            assert np.isfinite(function(points)).all()
            assert np.isfinite(function(points, neighbors=8)).all()


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda p, f: gaussian_curvature(p[:, :2], f), ValueError, r"points must have shape \(n, 3\)"),
        (lambda p, f: gaussian_curvature(np.where(p > 0.9, np.nan, p), f), ValueError, "NaN or infinite"),
        (lambda p, f: gaussian_curvature(p, f + len(p)), ValueError, "faces index vertices in"),
        (lambda p, f: gaussian_curvature(p, f[:, :2]), ValueError, r"faces must have shape \(f, 3\)"),
        (lambda p, f: gaussian_curvature(p, f, method="voronoi"), ValueError, "method must be one of"),
        (lambda p, f: mean_curvature(p, f, method="angle_defect"), ValueError, "method must be one of"),
        (lambda p, f: gaussian_curvature(p, method="angle_defect"), ValueError, "needs a triangle mesh"),
        (lambda p, f: mean_curvature(p, method="cotangent"), ValueError, "needs a triangle mesh"),
        (lambda p, f: gaussian_curvature(p, neighbors=10, radius=0.1), ValueError, "not both"),
        (lambda p, f: gaussian_curvature(p, radius=0.0), ValueError, "radius must be a finite number > 0"),
        (lambda p, f: gaussian_curvature(p, radius="big"), TypeError, "radius must be a positive number"),
        (lambda p, f: gaussian_curvature(p, neighbors=5), ValueError, "neighbors must be an integer >= 6"),
        (lambda p, f: gaussian_curvature(p, neighbors=2.5), TypeError, "neighbors must be an integer"),
        (lambda p, f: gaussian_curvature(p[:5]), ValueError, "needs at least 6 points; got 5"),
        (lambda p, f: principal_curvatures(p[:5]), ValueError, "needs at least 6 points; got 5"),
        (lambda p, f: gaussian_curvature(p, normals=p[:10]), ValueError, r"normals must have shape \(162, 3\)"),
        (lambda p, f: gaussian_curvature(p, f, method="angle_defect", neighbors=10), ValueError, "apply to method='quadric'"),
        (lambda p, f: mean_curvature(p, f, method="cotangent", radius=0.1), ValueError, "apply to method='quadric'"),
        (lambda p, f: curvature.auto_neighbors(0), ValueError, "n_points must be an integer >= 1"),
    ],
)
def test_errors(call, error, match):
    points, faces = synthetic.sphere_mesh(1.0, 2)
    with pytest.raises(error, match=match):
        call(points, faces)


# --------------------------------------------------------------------------- the default pipeline


def test_auto_neighborhood_size():
    assert [curvature.auto_neighbors(n) for n in (10, 2903, 35947, 10**6)] == [10, 40, 142, 400]
    points = _sphere_cloud(20000, 1.0, seed=0)
    from cchsal.neighbors import neighbor_counts

    counts = neighbor_counts(points, curvature.auto_radius(points))
    assert abs(np.mean(counts) / curvature.auto_neighbors(20000) - 1) < 0.1
    assert curvature.auto_radius(np.zeros((50, 3))) is None


def test_auto_radius_from_its_two_halves():
    # the rule the tiled engine applies to distances it finds by streaming
    from scipy.spatial import cKDTree

    points = _sphere_cloud(120_000, 1.0, seed=1)
    stride, rank = curvature.spacing_sampling(len(points))
    assert (stride, rank) == (2, 8)
    distance, _ = cKDTree(points).query(points[::stride], k=rank + 1)
    rho = curvature.radius_from_spacing(distance[:, rank], len(points))
    assert rho == curvature.auto_radius(points)
    area = 4 * np.pi / len(points)  # the sphere's area per point
    assert abs(rho / np.sqrt(curvature.auto_neighbors(len(points)) * area / np.pi) - 1) < 0.1
    assert curvature.spacing_sampling(5) == (1, 4)
    assert curvature.radius_from_spacing(np.zeros(10), 50) is None
    with pytest.raises(ValueError, match="n_points must be an integer >= 2"):
        curvature.spacing_sampling(1)
    with pytest.raises(ValueError, match=r"rank_distances must have shape \(m,\)"):
        curvature.radius_from_spacing(np.zeros((3, 2)), 50)


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
def test_default_pipeline_finds_the_bumps(kind):
    """At 0.2 % noise, most of the 10 % most salient points lie on the bumps.

    benchmarks/curvature_study.py part B measured 96 % (mesh) and 95 % (cloud) over five
    seeds, against 21-23 % by chance; the angle defect gets 13 %.
    """
    from cchsal.cch import cch_paper_saliency

    rng = np.random.default_rng(11)
    if kind == "mesh":
        points, faces, on_bump = synthetic.bumpy_sphere(subdivisions=5, rng=6)
    else:
        points, on_bump = synthetic.bumpy_sphere_cloud(10000, rng=6)
        faces = None
    points = synthetic.add_noise(points, 0.002, rng)
    saliency = cch_paper_saliency(points, gaussian_curvature(points, faces))
    top = np.argsort(-saliency)[: len(points) // 10]
    assert on_bump[top].mean() > 0.75
    assert on_bump.mean() < 0.3


@pytest.mark.parametrize("case", ["duplicated", "sparse_and_far"])
def test_a_stray_point_or_coincident_points_keep_the_fit_bounded(case):
    # the fit's grid is cut for the typical ball; the largest ball bounds its cell from
    # below, so one far point (or a typical radius near 0) no longer asks for 1e300 rows
    # (MemoryError), and the other points' curvature stays what it is without it
    rng = np.random.default_rng(0)
    u = rng.random((3000, 2))
    surface = np.column_stack([u, 0.1 * np.sin(4 * u[:, 0])])
    if case == "duplicated":
        points = np.vstack([np.repeat(surface[:300], 10, axis=0), [[1e6, 0.0, 0.0]]])
        kept = np.arange(3000)
    else:
        points = np.vstack([surface, rng.random((300, 3)) * 50, [[1e7, 1e7, 1e7]]])
        kept = np.arange(3300)
    assert np.isfinite(gaussian_curvature(points)).all()  # the default (its radius sees the stray point)
    # with the neighborhood fixed, the stray point is in no one else's ball
    options = {"neighbors": 20} if case == "duplicated" else {"radius": 0.05}
    with_stray = gaussian_curvature(points, **options)
    without = gaussian_curvature(points[kept], **options)
    # the same balls; the sums of each fit may run in another order (rounding only)
    np.testing.assert_allclose(with_stray[kept], without, rtol=1e-9, atol=1e-9 * np.abs(without).max())

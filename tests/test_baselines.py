"""cchsal.baselines: analytic shapes, brute-force twins, invariances and error messages."""

import numpy as np
import pytest

from cchsal.baselines import (
    abs_gaussian_curvature_saliency,
    abs_mean_curvature_saliency,
    cluster_saliency,
    fpfh,
    spectral_saliency,
    surface_variation_by_scale,
    surface_variation_saliency,
)
from cchsal.baselines import spectral as spectral_module
from cchsal.synthetic import add_noise, bumpy_sphere, bumpy_sphere_cloud, plane_mesh, sphere_mesh


def _top_share(values, mask, fraction=0.1):
    top = np.argsort(values)[::-1][: int(fraction * len(values))]
    return mask[top].mean()


def _rotation(seed=0):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.fixture(scope="module")
def bumps():
    return bumpy_sphere(subdivisions=4, rng=0)


# --------------------------------------------------------------------------- |H|, |K|


def test_curvature_magnitude_on_a_sphere_is_one_over_r():
    points, faces = sphere_mesh(2.0, subdivisions=4)
    h = abs_mean_curvature_saliency(points, faces)
    k = abs_gaussian_curvature_saliency(points, faces)
    # within the fit's error on a faceted level-4 icosphere, and the same everywhere
    assert np.allclose(h, 0.5, rtol=0.05) and np.allclose(k, 0.25, rtol=0.1)
    assert h.std() < 0.01 * h.mean() and k.std() < 0.02 * k.mean()
    cloud = abs_mean_curvature_saliency(points)  # the quadric fit on the bare points
    assert np.allclose(cloud, 0.5, rtol=0.05)


def test_curvature_magnitude_of_given_values_and_estimators():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    signed = np.linspace(-1.0, 1.0, len(points))
    assert np.array_equal(abs_mean_curvature_saliency(points, faces, curvature=signed), np.abs(signed))
    assert np.array_equal(abs_gaussian_curvature_saliency(points, faces, curvature=-signed), np.abs(signed))
    assert np.allclose(abs_mean_curvature_saliency(points, faces, curvature="cotangent"), 1.0, rtol=0.05)


def test_curvature_magnitude_errors():
    points, _ = sphere_mesh(1.0, subdivisions=1)
    with pytest.raises(ValueError, match="needs a triangle mesh"):
        abs_gaussian_curvature_saliency(points, curvature="angle_defect")
    with pytest.raises(ValueError, match="curvature must have shape"):
        abs_mean_curvature_saliency(points, curvature=np.ones(3))


# --------------------------------------------------------------------------- surface variation


def test_surface_variation_brute_force_twin():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(120, 3)) * [1.0, 0.5, 0.1]
    scales = (5, 12, 30)
    sigma = surface_variation_by_scale(points, scales)
    for i in range(0, 120, 7):
        order = np.argsort(np.sum((points - points[i]) ** 2, axis=1), kind="stable")
        for s, k in enumerate(scales):
            local = points[order[:k]]
            eigenvalues = np.linalg.eigvalsh(np.cov(local.T, bias=True))
            assert sigma[s, i] == pytest.approx(eigenvalues[0] / eigenvalues.sum(), rel=1e-8, abs=1e-12)


def test_surface_variation_plane_sphere_and_scale():
    plane, _ = plane_mesh(1.0, n=20)
    assert np.abs(surface_variation_saliency(plane)).max() < 1e-12
    points, faces = sphere_mesh(1.0, subdivisions=4)
    s = surface_variation_saliency(points, faces)
    assert s.std() / s.mean() < 0.1
    # the icosphere's equidistant neighbors make the k-th neighbor a tie: scale a random cloud
    cloud, _ = bumpy_sphere_cloud(2000, rng=4)
    assert np.allclose(surface_variation_saliency(3.0 * cloud), surface_variation_saliency(cloud), rtol=1e-9)


def test_surface_variation_finds_the_bumps_and_is_invariant(bumps):
    points, faces, on_bump = bumps
    s = surface_variation_saliency(points, faces)
    assert _top_share(s, on_bump) >= 0.9  # chance: on_bump.mean(), about 0.2
    # invariances on a random cloud (an icosphere's equidistant neighbors are ties)
    points, _ = bumpy_sphere_cloud(3000, rng=1)
    s = surface_variation_saliency(points)
    moved = points @ _rotation().T + [3.0, -1.0, 2.0]
    # the k-NN sets are the same (no ties in a random cloud); the covariances differ by the
    # rounding of the moved coordinates, |dC| <~ 8 eps |x| r, and by Weyl's theorem each
    # eigenvalue by at most that: |d sigma| <~ 8 eps |x| r / r^2 with r the smallest
    # neighborhood's RMS radius (~1e-2 here, |x| < 6: about 1e-12)
    from cchsal.baselines.surface_variation import default_scales
    from scipy.spatial import cKDTree

    k = min(default_scales(len(points)))
    index = cKDTree(points).query(points, k=k)[1]
    radius = np.sqrt(np.min(np.sum(np.var(points[index], axis=1), axis=1)))
    bound = 8 * np.finfo(float).eps * np.abs(moved).max() / radius
    assert np.abs(surface_variation_saliency(moved) - s).max() <= bound
    order = np.random.default_rng(1).permutation(len(points))
    assert np.allclose(surface_variation_saliency(points[order])[np.argsort(order)], s, rtol=1e-9, atol=1e-12)


def test_surface_variation_combinations():
    points, _, _ = bumpy_sphere(subdivisions=3, rng=0)
    sigma = surface_variation_by_scale(points, (10, 20, 40))
    count = surface_variation_saliency(points, scales=(40, 10, 20), combine="count", threshold=0.01)
    assert np.array_equal(count, (sigma > 0.01).mean(axis=0))
    assert np.array_equal(surface_variation_saliency(points, scales=(10, 20, 40), combine="max"), sigma.max(axis=0))


def test_surface_variation_errors():
    points, _ = sphere_mesh(1.0, subdivisions=1)
    with pytest.raises(ValueError, match="needs threshold"):
        surface_variation_saliency(points, combine="count")
    with pytest.raises(ValueError, match="used by combine='count' only"):
        surface_variation_saliency(points, threshold=0.1)
    with pytest.raises(ValueError, match="must not exceed the number of points"):
        surface_variation_saliency(points, scales=(10, 100))
    with pytest.raises(ValueError, match="at least one neighborhood size"):
        surface_variation_saliency(points, scales=())
    with pytest.raises(ValueError, match="combine must be one of"):
        surface_variation_saliency(points, combine="median")
    with pytest.raises(ValueError, match="scales must be an integer >= 3"):
        surface_variation_saliency(points, scales=(2,))
    with pytest.raises(ValueError, match="points must have shape"):
        surface_variation_saliency(points[:, :2])


# --------------------------------------------------------------------------- spectral


def test_laplacian_matches_dense_construction():
    points, faces = sphere_mesh(1.0, subdivisions=1)
    lap, edges, weights = spectral_module.laplacian(points, faces)
    dense = np.zeros((len(points), len(points)))
    for a, b, c in faces:
        for i, j in ((a, b), (b, c), (c, a)):
            dense[i, j] = dense[j, i] = 1.0 / np.sum((points[i] - points[j]) ** 2)
    dense = np.diag(dense.sum(axis=1)) - dense
    assert np.allclose(lap.toarray(), dense)
    assert len(edges) == 120 and np.all(edges[:, 0] < edges[:, 1])


def test_spectral_irregularity_hand_case():
    # log spectrum (0, 0, 0, 0, 9, 0, 0, 0, 0) with n = 3: the spike deviates by 9 - 3 = 6,
    # its neighbors by |0 - 3| = 3, the rest by 0
    eigenvalues = np.exp([0.0, 0.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 0.0])
    r = spectral_module.spectral_irregularity(eigenvalues, filter_size=3)
    assert np.allclose(r, [0, 0, 0, 3, 6, 3, 0, 0, 0])
    with pytest.raises(ValueError, match="odd"):
        spectral_module.spectral_irregularity(eigenvalues, filter_size=4)
    with pytest.raises(ValueError, match="non-zero"):
        spectral_module.spectral_irregularity([0.0, 1.0, 2.0], filter_size=1)


def test_spectral_is_invariant_to_rigid_motion_and_vertex_order():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    points = add_noise(points, 0.01, rng=3)  # distinct eigenvalues
    s = spectral_saliency(points, faces)
    assert s.shape == (162,) and np.all(s >= 0) and s.max() > 0
    moved = points @ _rotation(1).T + [1.0, 2.0, 3.0]
    assert np.allclose(spectral_saliency(moved, faces), s, rtol=1e-6)
    order = np.random.default_rng(2).permutation(len(points))
    inverse = np.argsort(order)
    s2 = spectral_saliency(points[order], inverse[faces])
    assert np.allclose(s2[inverse], s, rtol=1e-6)


def test_spectral_sparse_solver_matches_dense(monkeypatch):
    points, faces = sphere_mesh(1.0, subdivisions=3)
    points = add_noise(points, 0.01, rng=4)
    dense = spectral_saliency(points, faces, eigenvalues=60, smoothing=False)
    monkeypatch.setattr(spectral_module, "DENSE_LIMIT", 10)
    sparse = spectral_saliency(points, faces, eigenvalues=60, smoothing=False)
    assert np.allclose(sparse, dense, rtol=1e-6, atol=1e-9 * dense.max())


def test_spectral_simplifies_large_meshes_and_maps_back():
    points, faces, _ = bumpy_sphere(subdivisions=3, rng=0)
    extra = np.vstack([points, [[5.0, 5.0, 5.0]]])  # an unreferenced vertex
    s = spectral_saliency(extra, faces, target_vertices=200, eigenvalues=50)
    assert s.shape == (643,) and np.all(np.isfinite(s)) and np.all(s >= 0)
    # smoothing averages: it never leaves the range of the unsmoothed field
    raw = spectral_saliency(points, faces, eigenvalues=50, smoothing=False)
    smooth = spectral_saliency(points, faces, eigenvalues=50)
    assert raw.min() - 1e-12 <= smooth.min() and smooth.max() <= raw.max() + 1e-12


def test_spectral_errors():
    points, faces = sphere_mesh(1.0, subdivisions=1)
    with pytest.raises(ValueError, match="needs a triangle mesh .* for a point cloud use absh"):
        spectral_saliency(points, None)
    with pytest.raises(ValueError, match="faces is empty"):
        spectral_saliency(points, np.zeros((0, 3), dtype=int))
    with pytest.raises(ValueError, match="non-zero Laplacian frequencies"):
        spectral_saliency(points[:4], [[0, 1, 2], [0, 2, 3]])


# --------------------------------------------------------------------------- cluster


def test_fpfh_of_a_plane_is_the_middle_bins():
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.random(200), rng.random(200), np.zeros(200)])
    h = fpfh(plane, np.tile([0.0, 0.0, 1.0], (200, 1)), neighbors=10).reshape(200, 3, 11)
    # alpha = v.n_t = 0, phi = u.d = 0, theta = atan2(0, 1) = 0: the middle of 11 bins
    assert np.allclose(h[:, :, 5], 1.0)


def test_fpfh_errors():
    with pytest.raises(ValueError, match="normals must have shape"):
        fpfh(np.zeros((5, 3)) + np.arange(5)[:, None], np.ones((4, 3)))


def test_cluster_saliency_sphere_bumps_and_seed():
    points, faces = sphere_mesh(1.0, subdivisions=4)
    s = cluster_saliency(points, faces)
    assert s.std() <= 1e-6 + 0.05 * s.mean()
    cloud, on_bump = bumpy_sphere_cloud(4000, rng=0)
    s = cluster_saliency(cloud)
    assert np.all((0 <= s) & (s <= 1))
    assert _top_share(s, on_bump) >= 0.8
    assert np.array_equal(cluster_saliency(cloud, rng=5), cluster_saliency(cloud, rng=5))


def test_point_areas_are_the_surface_area():
    from cchsal.baselines._geometry import point_areas

    points, faces = sphere_mesh(2.0, subdivisions=3)
    corners = points[faces]
    total = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1).sum()
    assert np.isclose(point_areas(points, faces, None, 16).sum(), total, rtol=1e-12)
    # a cloud: denser half, smaller areas (4 times the points, a quarter of the area each)
    rng = np.random.default_rng(0)
    sparse = np.column_stack([rng.random(500), rng.random(500), np.zeros(500)])
    dense = np.column_stack([1 + rng.random(2000), rng.random(2000), np.zeros(2000)])
    from scipy.spatial import cKDTree

    cloud = np.vstack([sparse, dense])
    area = point_areas(cloud, None, cKDTree(cloud), 16)
    ratio = np.median(area[:500]) / np.median(area[500:])
    assert 3.0 < ratio < 5.5


def test_cluster_saliency_does_not_favor_sparse_sampling():
    # the cow has big triangles on its smooth flank: counted by points, the flank's
    # clusters were "rare" and took 52 % of the top 10 % (it holds 13 % of the vertices)
    from cchsal import data
    from cchsal.io import read

    cow = read(data.path("cow"))
    points = cow.points
    lo, hi = points.min(axis=0), points.max(axis=0)
    t = (points[:, 0] - lo[0]) / (hi[0] - lo[0])
    u = (points[:, 1] - lo[1]) / (hi[1] - lo[1])
    torso = (t > 0.3) & (t < 0.75) & (u > 0.45)
    s = cluster_saliency(points, cow.faces)
    assert _top_share(s, torso) < torso.mean()


def test_cluster_saliency_is_invariant_to_rigid_motion():
    # a random cloud: the icosphere's symmetric distances would make the seeding a tie
    points, on_bump = bumpy_sphere_cloud(3000, rng=2)
    s = cluster_saliency(points, rng=1)
    for seed in range(3):
        moved = points @ _rotation(seed).T + [0.5, 1e3 * seed, -2.0]
        # every discrete choice (k-NN sets, FPFH bins, the source of each pair, seeds,
        # assignments) is the same: exact ties are broken by index, not by rounding, and a
        # value within rounding of a bin edge has probability ~1e-14; what is left is the
        # rounding of continuous sums, ~1e-13 here
        assert np.abs(cluster_saliency(moved, rng=1) - s).max() <= 1e-9
    # another point order changes the seeds, and with them part of the field, but every
    # seed finds the bumps: the top 10 % lie on them (chance: on_bump.mean(), about 0.23)
    order = np.random.default_rng(3).permutation(len(points))
    s2 = cluster_saliency(points[order], rng=1)[np.argsort(order)]
    assert _top_share(s, on_bump) >= 0.8 and _top_share(s2, on_bump) >= 0.8


def test_fpfh_breaks_ties_of_identical_normals_by_index():
    # points with the same neighborhood get the same PCA normal up to rounding: PCL's source
    # choice |n_s . d| < |n_t . d| is then a tie, which rounding broke either way (phi's
    # sign, and its bin, flipped under a rotation)
    rng = np.random.default_rng(0)
    points = rng.normal(size=(12, 3))
    normals = np.tile([0.0, 0.6, 0.8], (12, 1)) + 1e-15 * rng.normal(size=(12, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    base = fpfh(points, normals, neighbors=6)
    for seed in range(10):
        rotation = _rotation(seed)
        assert np.allclose(fpfh(points @ rotation.T + 3.0, normals @ rotation.T, neighbors=6), base, atol=1e-12)


def test_cluster_errors():
    points, _ = sphere_mesh(1.0, subdivisions=1)
    with pytest.raises(ValueError, match="must not exceed the number of points"):
        cluster_saliency(points, clusters=100)
    with pytest.raises(ValueError, match="clusters must be an integer >= 2"):
        cluster_saliency(points, clusters=1)
    with pytest.raises(ValueError, match="at least 4"):
        cluster_saliency(points[:3])
    with pytest.raises(TypeError, match="rng must be"):
        cluster_saliency(points, rng="seed")


# --------------------------------------------------------------------------- through the method table, the API and the CLI

BASELINES = ("absh", "absk", "surface-variation", "spectral", "cluster")


@pytest.mark.parametrize("method", BASELINES)
def test_every_baseline_runs_through_the_pipeline(method):
    from cchsal.pipeline import saliency, saliency_details

    points, faces, on_bump = bumpy_sphere(subdivisions=3, rng=0)
    s = saliency(points, faces, method=method)
    assert s.shape == (642,) and s.dtype == np.float64 and np.all(np.isfinite(s))
    result = saliency_details(points, faces, method=method)
    assert result.method == method and np.array_equal(result.saliency, s)
    if method != "spectral":
        cloud = saliency(points, method=method)
        assert cloud.shape == (642,) and np.all(np.isfinite(cloud))


def test_spectral_on_a_cloud_says_which_methods_work_on_clouds():
    from cchsal.pipeline import saliency

    points, _ = sphere_mesh(1.0, subdivisions=2)
    with pytest.raises(ValueError, match="method 'spectral' needs a triangle mesh.*point clouds: cch, cch-paper, lee, absh, absk, "
                                         "surface-variation, cluster"):
        saliency(points, method="spectral")


def test_baseline_options_and_curvature_are_checked():
    from cchsal.pipeline import saliency

    points, faces = sphere_mesh(1.0, subdivisions=2)
    with pytest.raises(ValueError, match="uses no curvature"):
        saliency(points, faces, method="cluster", curvature="quadric")
    with pytest.raises(TypeError, match="method 'spectral' takes target_vertices, eigenvalues, smoothing"):
        saliency(points, faces, method="spectral", radius=0.1)
    assert np.allclose(saliency(points, faces, method="absh", curvature="cotangent"), 1.0, rtol=0.05)


def test_cli_saliency_method_baselines(tmp_path, capsys):
    from cchsal.cli import main
    from cchsal.io import write_ply

    points, faces, _ = bumpy_sphere(subdivisions=2, rng=0)
    mesh, cloud = tmp_path / "bumps.ply", tmp_path / "bumps.xyz"
    write_ply(mesh, points, faces)
    np.savetxt(cloud, points)
    for method in BASELINES:
        out = tmp_path / f"{method}.npy"
        assert main(["saliency", str(mesh), "-o", str(out), "--method", method, "--quiet"]) == 0
        assert np.load(out).shape == (len(points),)
    assert main(["saliency", str(cloud), "-o", str(tmp_path / "c.npy"), "--method", "cluster", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["saliency", str(cloud), "-o", str(tmp_path / "s.npy"), "--method", "spectral"]) == 1
    err = capsys.readouterr().err
    assert "needs a triangle mesh" in err and "surface-variation, cluster" in err and "Traceback" not in err


# --------------------------------------------------------------------------- cchsal experiment methods


def test_methods_experiment_writes_the_page(tmp_path):
    from cchsal.experiments.methods import NOISE_LEVELS, Row, run_methods_experiment

    rows = [Row("absh", "absh"), Row("spectral-small", "spectral", {"target_vertices": 200, "eigenvalues": 30})]
    result = run_methods_experiment(tmp_path, quick=True, rows=rows, models=())
    page = (tmp_path / "methods.md").read_text()
    assert (tmp_path / "methods.png").stat().st_size > 0
    assert "| `absh` |" in page and "| `spectral-small` |" in page and "mesh only" in page
    for noise in NOISE_LEVELS:
        share = result["precision"][("absh", "mesh", noise)]
        assert 0.0 <= share <= 1.0 and ("spectral-small", "cloud", noise) not in result["precision"]
    # the noise-free bumps are found well above chance
    assert result["precision"][("absh", "cloud", 0.0)] > 2 * result["chance"]["cloud"]


def test_methods_experiment_refuses_an_unknown_method(tmp_path):
    from cchsal.experiments.methods import Row, run_methods_experiment

    with pytest.raises(ValueError, match="method must be one of"):
        run_methods_experiment(tmp_path, rows=[Row("x", "no-such-method")], models=())


def test_cli_experiment_methods_help(capsys):
    from cchsal.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["experiment", "methods", "--help"])
    assert stop.value.code == 0
    assert "cchsal experiment methods --out benchmarks/log" in capsys.readouterr().out

"""The analytic shapes are what they claim: sizes, radii, orientation, sampling, seeds."""

import numpy as np
import pytest

from cchsal import synthetic


def _signed_volume(points, faces):
    a, b, c = (points[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_sphere_vertices_on_sphere_and_outward():
    points, faces = synthetic.sphere_mesh(2.0, subdivisions=3)
    assert points.shape == (642, 3) and faces.shape == (1280, 3)
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 2.0, rtol=1e-14)
    # inscribed polyhedron: volume a little under 4/3 pi R^3, positive when outward
    assert 0.97 * 4 / 3 * np.pi * 8 < _signed_volume(points, faces) < 4 / 3 * np.pi * 8


def test_torus_shape_orientation_and_analytic_curvature():
    major, minor = 1.0, 0.3
    points, faces = synthetic.torus_mesh(major, minor, n_major=64, n_minor=32)
    rho = np.hypot(points[:, 0], points[:, 1])
    np.testing.assert_allclose(np.hypot(rho - major, points[:, 2]), minor, rtol=1e-12)
    volume = _signed_volume(points, faces)
    assert 0.98 * 2 * np.pi**2 * major * minor**2 < volume < 2 * np.pi**2 * major * minor**2
    outer = np.array([[major + minor, 0.0, 0.0]])
    inner = np.array([[major - minor, 0.0, 0.0]])
    np.testing.assert_allclose(synthetic.torus_gaussian_curvature(outer, major, minor), 1 / (minor * (major + minor)))
    np.testing.assert_allclose(synthetic.torus_gaussian_curvature(inner, major, minor), -1 / (minor * (major - minor)))
    np.testing.assert_allclose(
        synthetic.torus_mean_curvature(outer, major, minor), 0.5 * (1 / minor + 1 / (major + minor))
    )


def test_torus_rejects_spindle():
    with pytest.raises(ValueError, match="minor must be smaller than major"):
        synthetic.torus_mesh(1.0, 1.5)


def test_cylinder_and_plane():
    points, faces = synthetic.cylinder_mesh(0.5, 3.0, n_around=16, n_height=5)
    assert points.shape == (80, 3) and faces.shape == (2 * 4 * 16, 3)
    np.testing.assert_allclose(np.hypot(points[:, 0], points[:, 1]), 0.5)
    a, b, c = (points[faces[:, i]] for i in range(3))
    normals = np.cross(b - a, c - a)
    centers = (a + b + c) / 3
    assert np.all(np.einsum("ij,ij->i", normals[:, :2], centers[:, :2]) > 0)  # outward
    points, faces = synthetic.plane_mesh(2.0, n=4)
    assert points.shape == (16, 3) and faces.shape == (18, 3)
    a, b, c = (points[faces[:, i]] for i in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] > 0)


def test_sample_surface_uniform_and_seeded():
    points, faces = synthetic.plane_mesh(2.0, n=3)
    samples = synthetic.sample_surface(points, faces, 20000, rng=1)
    assert samples.shape == (20000, 3)
    assert np.all(np.abs(samples[:, :2]) <= 1.0) and np.all(samples[:, 2] == 0)
    # each quadrant holds a quarter of the area: 5000 +- 4 sigma (sigma ~ 61)
    counts = np.histogram2d(samples[:, 0], samples[:, 1], bins=2, range=[[-1, 1], [-1, 1]])[0]
    assert np.all(np.abs(counts - 5000) < 250)
    np.testing.assert_array_equal(samples, synthetic.sample_surface(points, faces, 20000, rng=1))


def test_sample_surface_rejects_degenerate_mesh():
    with pytest.raises(ValueError, match="positive area"):
        synthetic.sample_surface(np.zeros((3, 3)), [[0, 1, 2]], 10)


def test_add_noise_scale():
    points, _ = synthetic.sphere_mesh(1.0, 5)
    noisy = synthetic.add_noise(points, 0.01, rng=0)
    diagonal = np.linalg.norm(points.max(0) - points.min(0))
    assert abs(np.std(noisy - points) / (0.01 * diagonal) - 1) < 0.02
    np.testing.assert_array_equal(synthetic.add_noise(points, 0.0), points)
    with pytest.raises(ValueError, match="sigma_fraction must be a finite number > 0"):
        synthetic.add_noise(points, -0.1)


def test_bumpy_sphere_mesh_and_cloud_share_bumps():
    points, faces, mask = synthetic.bumpy_sphere(n_bumps=4, subdivisions=4, rng=3)
    radius = np.linalg.norm(points, axis=1)
    assert radius.min() >= 1.0 - 1e-12 and 1.14 < radius.max() <= 1.15 + 1e-12
    assert 0.1 < mask.mean() < 0.35
    # the mask is where the displacement exceeds 1 % of the height
    assert radius[mask].min() > 1.0 + 0.0015 - 1e-12 and radius[~mask].max() <= 1.0 + 0.0015 + 1e-12
    cloud, cloud_mask = synthetic.bumpy_sphere_cloud(4000, n_bumps=4, rng=3)
    assert cloud.shape == (4000, 3) and cloud_mask.shape == (4000,)
    # same seed, same bumps: every cloud point on a bump is near a mesh vertex on a bump
    nearest = np.argmin(((cloud[cloud_mask][:200, None] - points[None]) ** 2).sum(-1), axis=1)
    assert mask[nearest].mean() > 0.95
    assert abs(cloud_mask.mean() - mask.mean()) < 0.04


def test_bumps_that_do_not_fit():
    with pytest.raises(ValueError, match="cannot place 50 bumps"):
        synthetic.bump_centers(50, 0.3, rng=0)


def test_neck_sphere_is_closed_and_has_a_feature():
    points, faces, mask = synthetic.neck_sphere(3)
    assert points.shape == (642, 3)
    assert _signed_volume(points, faces) > 4.0  # body ~ 4.19, plus the protrusion
    assert points[:, 2].max() > 1.6 and 0.05 < mask.mean() < 0.3
    assert np.all(points[mask, 2] > 0.9)
    with pytest.raises(ValueError, match="neck_radius < head_radius < 1"):
        synthetic.neck_sphere(2, head_radius=0.1, neck_radius=0.2)


def test_bracket_mesh_is_a_closed_part_with_sharp_creases_and_refuses_bad_sizes():
    pytest.importorskip("pymeshlab")
    import trimesh

    from cchsal.synthetic import bracket_mesh

    points, faces = bracket_mesh(sections=(16, 8, 12))
    mesh = trimesh.Trimesh(points, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert points.max(axis=0)[0] - points.min(axis=0)[0] == pytest.approx(2.0)
    # the same part twice: one face order
    again = bracket_mesh(sections=(16, 8, 12))
    np.testing.assert_array_equal(faces, again[1])
    # creases: some adjacent faces meet at (about) a right angle
    assert np.degrees(mesh.face_adjacency_angles).max() > 80
    with pytest.raises(ValueError, match="max_edge"):
        bracket_mesh(max_edge=0)
    with pytest.raises(ValueError, match="sections"):
        bracket_mesh(sections=(2, 8, 12))

"""Red-team class 1: a scan far from the origin gives the answers of the same scan at the origin.

Georeferenced scans (UTM) carry coordinates near 1e5-1e7 with millimetre detail. Two
families of tests:

- **Exact offsets.** A shape on a grid of 2**-20 moved by whole units up to 1e7 is moved
  exactly in float64: then every command must give the *same numbers* (coordinates it
  returns moved by the offset, to their own rounding). The kernels work on differences of
  coordinates, which are then the same; the steps that used absolute coordinates (ICP and
  RANSAC, the quadric error of edge collapse, the k-means of the cluster baseline, float32
  rendering, Metro's samples) run on local coordinates (``cchsal._validate.local_frame``).
- **Rounded offsets.** The issue's own example: a cloud moved by (1e7, 1e7, 0), which rounds
  every coordinate to ~2e-9. ICP ended 2.75 degrees off there; now it agrees with the run
  at the origin to what that rounding allows.
"""

from __future__ import annotations

import numpy as np
import pytest

import cchsal
from cchsal._validate import from_local_transform, local_frame, to_local_transform
from cchsal.methods import METHODS
from cchsal.registration import rotation_about_axis, rotation_angle_deg
from cchsal.synthetic import bumpy_sphere, sample_surface

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: Whole-unit offsets up to UTM's northings (1e7), each axis on its own.
OFFSETS = st.tuples(*[st.integers(-10**7, 10**7)] * 3).map(lambda o: np.array(o, dtype=np.float64))
SLOW = settings(max_examples=3, deadline=None, derandomize=True)


def on_grid(points):
    return np.round(np.asarray(points) * 2.0**20) / 2.0**20


@pytest.fixture(scope="module")
def mesh():
    points, faces, _ = bumpy_sphere(subdivisions=3, rng=0)
    return on_grid(points), faces


def moved(points, offset):
    out = points + offset
    assert np.array_equal(out - offset, points)  # the offset is exact
    return out


def close_after_moving_back(shifted, reference, offset):
    """Coordinates computed far away, moved back: within their own rounding there."""
    tolerance = 4 * np.spacing(np.abs(offset).max() + np.abs(reference).max())
    return np.abs((shifted - offset) - reference).max() <= tolerance


# --------------------------------------------------------------------------- exact offsets


@pytest.fixture(scope="module")
def near_saliency(mesh):
    points, faces = mesh
    return {(name, with_faces): cchsal.saliency(points, faces if with_faces else None, method=name)
            for name, method in METHODS.items() for with_faces in (True, False)
            if with_faces or not method.needs_faces}  # fmt: skip


@given(offset=OFFSETS)
@SLOW
def test_every_saliency_method_is_exactly_translation_invariant(mesh, near_saliency, offset):
    points, faces = mesh
    far = moved(points, offset)
    for (name, with_faces), near in near_saliency.items():
        np.testing.assert_array_equal(cchsal.saliency(far, faces if with_faces else None, method=name), near,
                                      err_msg=f"{name}, {'mesh' if with_faces else 'cloud'}")  # fmt: skip


@given(offset=OFFSETS)
@SLOW
def test_keypoints_and_samples_are_the_same(mesh, offset):
    points, faces = mesh
    far = moved(points, offset)
    np.testing.assert_array_equal(cchsal.keypoints(far, faces=faces, count=20), cchsal.keypoints(points, faces=faces, count=20))
    np.testing.assert_array_equal(cchsal.sampling.sample_voxel(far, 0.3), cchsal.sampling.sample_voxel(points, 0.3))
    assert cchsal.point_spacing(far) == cchsal.point_spacing(points)


@given(offset=OFFSETS)
@SLOW
def test_simplify_and_metro_are_the_same(mesh, offset):
    points, faces = mesh
    far = moved(points, offset)
    weights = cchsal.saliency_weights(cchsal.saliency(points, faces), mode="paper")
    near_points, near_faces = cchsal.simplify(points, faces, target_faces=300, weights=weights)
    far_points, far_faces = cchsal.simplify(far, faces, target_faces=300, weights=weights)
    np.testing.assert_array_equal(far_faces, near_faces)
    assert close_after_moving_back(far_points, near_points, offset)
    near = cchsal.metro(points, faces, near_points, near_faces, rng=0)
    far_result = cchsal.metro(far, faces, far_points, far_faces, rng=0)
    # B's vertices were rounded far away: each distance moves by at most that rounding
    tolerance = 4 * np.spacing(np.abs(offset).max() + 2.0)
    for key in ("max_ab", "mean_ab", "max_ba", "mean_ba", "hausdorff"):
        assert abs(far_result[key] - near[key]) <= tolerance, key
    assert far_result.diagonal == near.diagonal


@given(offset=OFFSETS)
@SLOW
def test_icp_gives_the_same_transform(mesh, offset):
    pytest.importorskip("small_gicp")
    points, _ = mesh
    truth = rotation_about_axis((1.0, 1.0, 1.0), 10.0, points.mean(axis=0))
    source = on_grid(points[::2] @ truth[:3, :3].T + truth[:3, 3])
    near = cchsal.register(source, points).transform
    far_source = moved(source, offset)
    far = cchsal.register(far_source, moved(points, offset)).transform
    np.testing.assert_array_equal(far[:3, :3], near[:3, :3])
    assert close_after_moving_back(far_source @ far[:3, :3].T + far[:3, 3], source @ near[:3, :3].T + near[:3, 3], offset)


def test_tiled_saliency_is_the_same():
    points = on_grid(sample_surface(*bumpy_sphere(subdivisions=3, rng=1)[:2], 3000, rng=2))
    offset = np.array([4_999_999.0, -3_000_001.0, 250.0])
    near = cchsal.tiled_cch(points, "auto", tiles=3, scheduler="sync", method="cch-paper")
    far = cchsal.tiled_cch(moved(points, offset), "auto", tiles=3, scheduler="sync", method="cch-paper")
    np.testing.assert_array_equal(far.saliency, near.saliency)
    np.testing.assert_array_equal(far.histogram, near.histogram)


def test_render_draws_the_same_picture(mesh):
    pytest.importorskip("pyvista")
    points, faces = mesh
    values = points[:, 2]
    offset = np.array([512_345.0, 4_123_456.0, 100.0])
    near = cchsal.render(points, faces, values, size=(160, 120))
    far = cchsal.render(moved(points, offset), faces, values, size=(160, 120))
    np.testing.assert_array_equal(far, near)


def test_local_transforms_round_trip():
    rng = np.random.default_rng(0)
    transform = rotation_about_axis(rng.normal(size=3), 37.0, rng.normal(size=3))
    source_origin, target_origin = rng.normal(size=3) * 1e6, rng.normal(size=3) * 1e6
    local = to_local_transform(transform, source_origin, target_origin)
    x = rng.normal(size=(10, 3))
    # x -> T x in the callers' frame is (x - s) -> T' (x - s) + t in the local ones
    np.testing.assert_allclose((x - source_origin) @ local[:3, :3].T + local[:3, 3] + target_origin,
                               x @ transform[:3, :3].T + transform[:3, 3], rtol=0, atol=1e-8)  # fmt: skip
    np.testing.assert_allclose(from_local_transform(local, source_origin, target_origin), transform, rtol=0, atol=1e-9)
    points, origin = local_frame(np.array([[1.0, 2.0, 3.0], [3.0, 6.0, 3.0]]))
    np.testing.assert_array_equal(origin, [2.0, 4.0, 3.0])
    np.testing.assert_array_equal(points, [[-1.0, -2.0, 0.0], [1.0, 2.0, 0.0]])


# --------------------------------------------------------------------------- rounded offsets


@pytest.fixture(scope="module")
def two_scans():
    surface = cchsal.read(cchsal.data.path("bunny"))
    target = sample_surface(surface.points, surface.faces, 4000, rng=1)
    truth = rotation_about_axis((1.0, 1.0, 1.0), 10.0, target.mean(axis=0))
    source = target[::2] @ np.linalg.inv(truth)[:3, :3].T + np.linalg.inv(truth)[:3, 3]
    return source, target, truth


@pytest.mark.parametrize("offset", [(1e7, 1e7, 0.0), (5e5, 4e6, 100.0)])
def test_register_of_a_georeferenced_pair(two_scans, tmp_path, offset):
    """The issue's example: two clouds at (1e7, 1e7, 0), ICP 2.75 degrees off before."""
    pytest.importorskip("small_gicp")
    from cchsal.cli import main

    source, target, truth = two_scans
    offset = np.array(offset)
    cchsal.write_ply(tmp_path / "source.ply", source + offset)
    cchsal.write_ply(tmp_path / "target.ply", target + offset)
    assert main(["register", str(tmp_path / "source.ply"), str(tmp_path / "target.ply"), "--init", "identity",
                 "-o", str(tmp_path / "T.txt"), "--quiet"]) == 0  # fmt: skip
    transform = np.loadtxt(tmp_path / "T.txt")
    # the true correspondences, rounded to ~2e-9 out there (the bunny is 0.25 across):
    # the rotation is right to ~1e-5 degrees, the points land within 1e-7 of the diagonal
    assert rotation_angle_deg(np.linalg.inv(truth) @ transform) < 1e-4
    landed = (source + offset) @ transform[:3, :3].T + transform[:3, 3] - offset
    expected = source @ truth[:3, :3].T + truth[:3, 3]
    assert np.abs(landed - expected).max() < 1e-7 * 0.25


def test_simplify_of_a_georeferenced_mesh_stays_on_it():
    """At (1e7, 1e7, 0) the plane quadrics' 4x4 sums cancelled: the cow simplified to 1000
    faces was 2.5x as far from the input (Hausdorff) as at the origin."""
    cow = cchsal.read(cchsal.data.path("cow"))
    offset = np.array([1e7, 1e7, 0.0])
    weights = cchsal.saliency_weights(cchsal.saliency(cow.points, cow.faces), mode="rank")
    near = cchsal.simplify(cow.points, cow.faces, target_faces=1000, weights=weights)
    far_points, far_faces = cchsal.simplify(cow.points + offset, cow.faces, target_faces=1000, weights=weights)
    near_error = cchsal.metro(cow.points, cow.faces, *near, rng=0).hausdorff
    far_error = cchsal.metro(cow.points, cow.faces, far_points - offset, far_faces, rng=0).hausdorff
    # the same collapses up to near-ties that rounding decides: the error within a few %
    assert far_error <= 1.2 * near_error


def test_stl_far_from_the_origin_says_it_loses_the_detail(mesh, tmp_path):
    """STL holds float32 (7 digits): 1 unit at 1e7, where a PLY (double) keeps everything."""
    import warnings

    from cchsal.io.stl import write_stl

    points, faces = mesh
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_stl(tmp_path / "near.stl", points + 1000.0, faces)  # float32 still holds 1e-4 there
    with pytest.warns(UserWarning, match=r"far.stl: STL holds float32, whose resolution at coordinates up to 1e\+07 is 1"):
        write_stl(tmp_path / "far.stl", points + 1e7, faces)
    cchsal.write_ply(tmp_path / "far.ply", points + 1e7, faces)
    np.testing.assert_array_equal(cchsal.read(tmp_path / "far.ply").points, points + 1e7)

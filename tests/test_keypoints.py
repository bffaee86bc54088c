"""cchsal.keypoint_detection: brute-force twins, analytic maxima, invariances, counts, bad values, CLI."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cchsal.cli import main
from cchsal.keypoint_detection import NMS_RADIUS_SPACINGS, keypoints, local_maxima, point_spacing
from cchsal.smooth import gaussian_smooth
from cchsal.synthetic import bump_centers, bumpy_sphere, sample_surface, sphere_mesh


def brute_maxima(points, response, radius):
    """O(n^2) twin: strict maxima with the (response, x, y, z) order, strongest first."""
    keys = [(response[i], *points[i]) for i in range(len(points))]
    kept = []
    for i in range(len(points)):
        near = np.flatnonzero(np.linalg.norm(points - points[i], axis=1) <= radius)
        if all(keys[j] <= keys[i] for j in near):
            kept.append(i)
    return np.array(sorted(kept, key=lambda i: keys[i], reverse=True), dtype=np.int64)


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(3)
    points = rng.random((400, 3))
    field = np.sin(6 * points[:, 0]) * np.cos(5 * points[:, 1]) + points[:, 2]
    return points, field


@pytest.mark.parametrize("radius", [0.05, 0.1, 0.3])
def test_local_maxima_matches_brute_force(cloud, radius):
    points, field = cloud
    np.testing.assert_array_equal(local_maxima(points, field, radius), brute_maxima(points, field, radius))


def test_local_maxima_ties_broken_by_coordinates_not_order():
    points = np.array([[0.0, 0, 0], [0.5, 0, 0], [3, 0, 0]])
    flat = np.ones(3)
    assert local_maxima(points, flat, 1.0).tolist() == [2, 1]  # larger x wins a tie
    assert local_maxima(points[::-1], flat, 1.0).tolist() == [0, 1]
    assert local_maxima(points, flat, 0.0).tolist() == [2, 1, 0]


def test_point_spacing_of_a_grid_and_duplicates():
    grid = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0), [0.0]), -1).reshape(-1, 3)
    assert point_spacing(0.25 * grid) == pytest.approx(0.25)
    doubled = np.concatenate([grid, grid])  # every point duplicated once: spacing still 1
    assert point_spacing(doubled) == pytest.approx(1.0)


def test_bump_peaks_are_the_keypoints():
    """Field = distance from the center: the maxima are the bump tops, found in order of height."""
    centers = bump_centers(6, 0.15, rng=4)
    points, faces, _ = bumpy_sphere(6, bump_height=0.15, bump_width=0.15, subdivisions=5, rng=4)
    field = np.linalg.norm(points, axis=1)
    idx = keypoints(points, saliency=field, count=6, radius=0.5)
    tops = points[idx] / np.linalg.norm(points[idx], axis=1, keepdims=True)
    # each keypoint is within one mesh edge (~0.03) of a distinct bump center
    cosines = tops @ centers.T
    assert sorted(cosines.argmax(1).tolist()) == list(range(6))
    assert np.degrees(np.arccos(np.clip(cosines.max(1), -1, 1))).max() < 2.0
    assert np.all(np.diff(field[idx]) <= 0)


def test_cch_keypoints_land_on_bumps():
    points, faces, on_bump = bumpy_sphere(6, bump_height=0.2, bump_width=0.15, subdivisions=4, rng=2)
    idx = keypoints(points, faces=faces, count=12, method="cch-paper")
    assert idx.size == 12 and np.unique(idx).size == 12
    assert on_bump[idx].mean() >= 0.9
    # the default (regional) CCH is one smooth region per bump: one peak each
    idx = keypoints(points, faces=faces, count=6, method="cch")
    assert idx.size == 6 and on_bump[idx].all()


def test_sphere_poles_are_found():
    points, _ = sphere_mesh(1.0, subdivisions=3)
    idx = keypoints(points, saliency=points[:, 2] ** 2, count=2, radius=0.5)
    np.testing.assert_allclose(np.abs(points[idx, 2]), 1.0)


def test_rigid_motion_and_point_order_invariance():
    """The same field on moved or reordered points gives the same keypoints."""
    points, faces, _ = bumpy_sphere(5, bump_height=0.2, subdivisions=4, rng=7)
    cloud_points = sample_surface(points, faces, 3000, rng=1)
    field = np.linalg.norm(cloud_points, axis=1) + 0.1 * np.sin(7 * cloud_points[:, 0])
    base = keypoints(cloud_points, saliency=field, count=40)
    rotation = Rotation.from_euler("xyz", [30, -50, 110], degrees=True).as_matrix()
    moved = cloud_points @ rotation.T + np.array([5.0, -2.0, 0.5])
    # The suppression compares distances with the radius: after a motion a distance moves by
    # rounding, ~eps |x|, so only a point with a stronger one within that of its ball's edge
    # can change; all others keep their verdict, and the strongest 40 follow from the verdicts
    radius = NMS_RADIUS_SPACINGS * point_spacing(cloud_points)
    assert abs(NMS_RADIUS_SPACINGS * point_spacing(moved) - radius) <= 1e-12 * radius
    maxima, moved_maxima = set(keypoints(cloud_points, saliency=field).tolist()), set(keypoints(moved, saliency=field).tolist())
    edge = 1e-9 * radius  # rounding of |x| <= 7 coordinates: ~1e-15; far above it
    for i in maxima ^ moved_maxima:
        distance = np.linalg.norm(cloud_points - cloud_points[i], axis=1)
        assert np.any((np.abs(distance - radius) <= edge) & (field > field[i])), f"point {i} changed its verdict"
    for points in (cloud_points, moved):
        every = keypoints(points, saliency=field)
        assert every.size >= 40 and np.array_equal(keypoints(points, saliency=field, count=40), every[:40])
    if maxima == moved_maxima:  # what rounding leaves in practice: then the order is the field's
        np.testing.assert_array_equal(keypoints(moved, saliency=field, count=40), base)
    # a reordering changes no distance and no value: exactly the same keypoints
    permutation = np.random.default_rng(0).permutation(len(cloud_points))
    np.testing.assert_array_equal(permutation[keypoints(cloud_points[permutation], saliency=field[permutation], count=40)], base)


def test_saliency_methods_follow_a_translation():
    """With the field computed inside. Only translations: the methods' default scales are
    fractions of the axis-aligned bounding-box diagonal, which a rotation changes. The
    coordinates are on a grid of 2**-30 so that the translation is exact: every kernel
    works on differences of coordinates, which are then the same numbers, and so is every
    result (a translation that rounds could move a curvature across a bin edge)."""
    points, faces, _ = bumpy_sphere(5, bump_height=0.2, subdivisions=4, rng=7)
    cloud_points = np.round(sample_surface(points, faces, 3000, rng=1) * 2.0**30) / 2.0**30
    moved = cloud_points + np.array([5.0, -2.0, 0.5])
    assert np.array_equal(moved - np.array([5.0, -2.0, 0.5]), cloud_points)
    for method in ("cch", "lee"):
        np.testing.assert_array_equal(
            keypoints(moved, count=40, method=method), keypoints(cloud_points, count=40, method=method)
        )


def test_count_fraction_threshold(cloud):
    points, field = cloud
    all_maxima = keypoints(points, saliency=field, radius=0.3)
    assert 1 < all_maxima.size < 50
    # more than the maxima at this radius: the radius shrinks and the count is honoured
    idx = keypoints(points, saliency=field, count=120, radius=0.3)
    assert idx.size == 120 and np.unique(idx).size == 120 and idx.dtype == np.int64
    assert set(all_maxima.tolist()) <= set(idx.tolist())  # a maximum at 0.3 stays one at any smaller radius
    assert keypoints(points, saliency=field, count=400).size == 400
    assert keypoints(points, saliency=field, fraction=0.05, radius=0.05).size == 20
    cut = np.median(field)
    above = keypoints(points, saliency=field, radius=0.05, threshold=cut)
    assert above.size > 0 and np.all(field[above] > cut)
    assert np.all(np.diff(field[keypoints(points, saliency=field, count=30)]) <= 0)


def test_smoothing_option(cloud):
    points, field = cloud
    idx, response = keypoints(points, saliency=field, count=5, smoothing=0.05, return_response=True)
    np.testing.assert_allclose(response, gaussian_smooth(points, field, 0.05, cutoff=3.0))
    np.testing.assert_array_equal(idx, local_maxima(points, response, 3 * point_spacing(points))[:5])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"count": 0}, ValueError, "count must be an integer >= 1"),
        ({"count": 401}, ValueError, "count must be at most the number of points"),
        ({"count": 2.5}, TypeError, "count must be an integer"),
        ({"count": 3, "fraction": 0.1}, ValueError, "count or fraction, not both"),
        ({"fraction": 1.5}, ValueError, r"fraction must be in \(0, 1\]"),
        ({"fraction": "1%"}, TypeError, "fraction must be a number"),
        ({"radius": -1.0}, ValueError, "radius must be a finite number > 0"),
        ({"radius": np.nan}, ValueError, "radius must be a finite number > 0"),
        ({"threshold": np.inf}, ValueError, "threshold must be finite"),
        ({"threshold": "high"}, TypeError, "threshold must be a number"),
        ({"smoothing": 0.0}, ValueError, "smoothing must be a finite number > 0"),
        ({"options": {"bins": 8}}, ValueError, "options are for the saliency method"),
    ],
)
def test_bad_values_rejected(cloud, kwargs, error, match):
    points, field = cloud
    with pytest.raises(error, match=match):
        keypoints(points, saliency=field, **kwargs)


def test_bad_inputs_rejected(cloud):
    points, field = cloud
    with pytest.raises(ValueError, match=r"saliency must have shape \(400,\)"):
        keypoints(points, saliency=field[:-1])
    with pytest.raises(ValueError, match="saliency has 1 NaN"):
        keypoints(points, saliency=np.where(np.arange(400) == 3, np.nan, field))
    with pytest.raises(ValueError, match=r"points must have shape \(n, 3\)"):
        keypoints(points[:, :2], saliency=field)
    with pytest.raises(ValueError, match="method must be one of"):
        keypoints(points, method="nope")
    with pytest.raises(ValueError, match="point spacing is 0"):
        keypoints(np.zeros((10, 3)), saliency=np.arange(10.0))
    with pytest.raises(ValueError, match="radius must be a finite number >= 0"):
        local_maxima(points, field, -0.1)


# --------------------------------------------------------------------------- CLI


@pytest.fixture(scope="module")
def bumpy_file(tmp_path_factory):
    from cchsal.io import write_ply

    points, faces, _ = bumpy_sphere(6, bump_height=0.2, subdivisions=4, rng=2)
    path = tmp_path_factory.mktemp("kp") / "bumpy.ply"
    write_ply(path, points, faces)
    return path, points, faces


def test_cli_writes_indices_and_points(bumpy_file, tmp_path, capsys):
    path, points, faces = bumpy_file
    out_npy, out_ply = tmp_path / "kp.npy", tmp_path / "kp.ply"
    assert main(["keypoints", str(path), "-o", str(out_npy), "--count", "12"]) == 0
    indices = np.load(out_npy)
    assert indices.dtype == np.int64
    np.testing.assert_array_equal(indices, keypoints(points, faces=faces, count=12))
    assert main(["keypoints", str(path), "-o", str(out_ply), "--fraction", "1%", "--quiet"]) == 0
    from cchsal.io import read

    written = read(out_ply)
    expected = keypoints(points, faces=faces, fraction=0.01)
    np.testing.assert_allclose(written.points, points[expected])
    assert "quality" in written.attributes and np.all(np.diff(written.attributes["quality"]) <= 0)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--count", "0"], "--count must be an integer >= 1"),
        (["--radius", "-2"], "--radius must be a finite number > 0"),
        (["--fraction", "150%"], r"--fraction must be in \(0, 1\]"),
    ],
)
def test_cli_bad_values_exit_1(bumpy_file, tmp_path, capsys, extra, match):
    path, _, _ = bumpy_file
    out = tmp_path / "kp.npy"
    assert main(["keypoints", str(path), "-o", str(out), *extra]) == 1
    assert not out.exists()
    assert re.search(match, capsys.readouterr().err)


def test_cli_count_and_fraction_exclusive(bumpy_file, tmp_path, capsys):
    path, _, _ = bumpy_file
    with pytest.raises(SystemExit) as exit_info:
        main(["keypoints", str(path), "-o", str(tmp_path / "kp.npy"), "--count", "5", "--fraction", "0.1"])
    assert exit_info.value.code == 1
    assert "cannot be given with --count" in capsys.readouterr().err


def test_cli_bad_output_and_input(bumpy_file, tmp_path, capsys):
    path, _, _ = bumpy_file
    assert main(["keypoints", str(path), "-o", str(tmp_path / "kp.txt")]) == 1
    assert "written as .npy (indices) or .ply" in capsys.readouterr().err
    assert main(["keypoints", str(tmp_path / "missing.ply"), "-o", str(tmp_path / "kp.npy")]) == 1
    assert "missing.ply" in capsys.readouterr().err


def test_cli_help_has_example(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["keypoints", "--help"])
    assert exit_info.value.code == 0
    assert "cchsal keypoints bunny.obj -o bunny-keypoints.ply --count 300" in capsys.readouterr().out

"""The fixed-radius traversal against brute force, including its sparse-table path."""

import numpy as np
import pytest

from cchsal import neighbors, walk
from cchsal.neighbors import build_grid, neighbor_counts


def brute_counts(centers, pts, radius):
    d = centers[:, None, :] - pts[None, :, :]
    d2 = d[..., 0] ** 2 + d[..., 1] ** 2 + d[..., 2] ** 2
    return (d2 <= radius * radius).sum(axis=1)


@pytest.mark.parametrize("radius", [1e-6, 0.01, 0.2, 0.5, 3.0])
def test_counts_match_brute_force(radius):
    rng = np.random.default_rng(0)
    pts = rng.random((1500, 3))
    assert np.array_equal(neighbor_counts(pts, radius), brute_counts(pts, pts, radius))


def test_separate_centers_and_neighbors():
    rng = np.random.default_rng(1)
    pts = rng.random((1200, 3))
    centers = rng.random((300, 3)) * 1.4 - 0.2  # some outside the neighbors' box
    got = neighbor_counts(centers, 0.15, pts)
    assert np.array_equal(got, brute_counts(centers, pts, 0.15))


def test_sparse_row_table_path(monkeypatch):
    # a few points spread over a huge extent: the dense key table would be enormous
    rng = np.random.default_rng(2)
    pts = np.concatenate([rng.random((400, 3)), rng.random((400, 3)) + 1e4])
    grid = build_grid(pts, 0.05)
    assert grid.dense_rows.size == 0
    assert np.array_equal(neighbor_counts(pts, 0.05, grid=grid), brute_counts(pts, pts, 0.05))


def test_tiny_radius_on_a_large_cloud_clamps_rows():
    rng = np.random.default_rng(3)
    pts = rng.random((500, 3)) * 1e6
    grid = build_grid(pts, 1e-9)
    assert grid.ny <= neighbors._MAX_ROWS_PER_AXIS and grid.nz <= neighbors._MAX_ROWS_PER_AXIS
    assert (neighbor_counts(pts, 1e-9, grid=grid) == 1).all()


def test_points_exactly_on_the_sphere_and_duplicates():
    pts = np.array([[0.0, 0, 0], [0.3, 0, 0], [0, 0.3, 0], [0, 0, 0.3], [0, 0, 0], [0.3, 0.3, 0.3]])
    assert np.array_equal(neighbor_counts(pts, 0.3), brute_counts(pts, pts, 0.3))


def test_grid_reuse_needs_large_enough_radius():
    pts = np.random.default_rng(4).random((50, 3))
    grid = build_grid(pts, 0.1)
    assert np.array_equal(neighbor_counts(pts, 0.05, grid=grid), brute_counts(pts, pts, 0.05))
    with pytest.raises(ValueError, match="cannot serve radius"):
        neighbor_counts(pts, 0.2, grid=grid)


def test_bad_radius():
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        build_grid(np.zeros((3, 3)), 0.0)
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        build_grid(np.zeros((3, 3)), float("nan"))


@pytest.mark.parametrize("radius", [0.03, 0.2, 0.7])
def test_ball_ranges_and_forward_ranges_hold_exactly_the_neighbors(radius):
    # the two entry points of the one row walk: all neighbors, and those after the point
    rng = np.random.default_rng(5)
    pts = np.concatenate([rng.random((300, 3)), rng.random((20, 3)) * 0.01])  # a dense clump
    grid = build_grid(pts, radius)
    sorted_pts = np.column_stack([grid.xs, grid.ys, grid.zs])
    d = sorted_pts[:, None, :] - sorted_pts[None, :, :]
    inside = (d**2).sum(axis=2) <= radius * radius
    lo = np.empty(grid.max_ranges(), dtype=np.int64)
    hi = np.empty(grid.max_ranges(), dtype=np.int64)
    for s in range(grid.n_points):
        p = sorted_pts[s]
        count = walk.ball_ranges(grid.kernel, *p, radius, lo, hi)
        found = np.concatenate([np.arange(a, b) for a, b in zip(lo[:count], hi[:count])])
        assert len(np.unique(found)) == len(found)  # disjoint ranges
        assert np.array_equal(np.sort(found[inside[s, found]]), np.flatnonzero(inside[s]))
        count = walk.forward_ranges(grid.kernel, s, radius, lo, hi)
        found = np.concatenate([np.arange(a, b) for a, b in zip(lo[:count], hi[:count])] + [np.zeros(0, int)])
        assert (found > s).all()
        expected = np.flatnonzero(inside[s])
        assert np.array_equal(np.sort(found[inside[s, found]]), expected[expected > s])



@pytest.mark.parametrize("radius", [0.01, 0.3, 2.0])
def test_chunks_cut_the_ranges_in_order(radius):
    # rows along x hold thousands of points, so one range spans several chunks of walk.CHUNK
    rng = np.random.default_rng(8)
    pts = np.column_stack([rng.random(5000), rng.random(5000) * 0.02, rng.random(5000) * 0.02])
    grid = build_grid(pts, radius)
    lo, hi = np.empty(grid.max_chunks(), dtype=np.int64), np.empty(grid.max_chunks(), dtype=np.int64)
    ranges_lo, ranges_hi = np.empty(grid.max_ranges(), dtype=np.int64), np.empty(grid.max_ranges(), dtype=np.int64)
    longest = 0
    for s in range(0, grid.n_points, 97):
        p = (grid.xs[s], grid.ys[s], grid.zs[s])
        for forward in (False, True):
            if forward:
                count = walk.forward_ranges(grid.kernel, s, radius, ranges_lo, ranges_hi)
                chunks = walk.forward_chunks(grid.kernel, s, radius, lo, hi)
            else:
                count = walk.ball_ranges(grid.kernel, *p, radius, ranges_lo, ranges_hi)
                chunks = walk.ball_chunks(grid.kernel, *p, radius, lo, hi)
            assert ((hi[:chunks] - lo[:chunks] <= walk.CHUNK) & (hi[:chunks] > lo[:chunks])).all()
            cut = [np.arange(a, b) for a, b in zip(lo[:chunks], hi[:chunks])]
            whole = [np.arange(a, b) for a, b in zip(ranges_lo[:count], ranges_hi[:count])]
            assert np.array_equal(np.concatenate(cut + [np.zeros(0, int)]), np.concatenate(whole + [np.zeros(0, int)]))
            longest = max(longest, int((ranges_hi[:count] - ranges_lo[:count]).max(initial=0)))
    assert (longest > 2 * walk.CHUNK) == (radius > 0.1)


def _clouds():
    rng = np.random.default_rng(6)
    yield rng.random((3000, 3))
    yield np.round(rng.random((3000, 3)), 2)  # many equal coordinates and duplicates
    yield np.repeat(rng.random((400, 3)), 3, axis=0)  # every point three times
    yield np.column_stack([rng.random(1500), np.zeros(1500), np.zeros(1500)])  # a line
    yield np.column_stack([rng.random((1500, 2)) * 1e4, np.zeros(1500)])  # a plane, large
    yield np.concatenate([rng.random((2000, 3)) * 1e-3, rng.random((50, 3)) * 100])  # clump + outliers


@pytest.mark.parametrize("radius", [0.002, 0.05, 0.4])
def test_grid_order_is_the_lexsort_of_row_key_then_x(radius):
    # build_grid's own sort (quicksort, ties back in input order, radix on the keys)
    for pts in _clouds():
        grid = build_grid(pts, radius)
        iy = np.clip(np.floor((pts[:, 1] - grid.origin_y) / grid.cell), 0, grid.ny - 1).astype(np.int64)
        iz = np.clip(np.floor((pts[:, 2] - grid.origin_z) / grid.cell), 0, grid.nz - 1).astype(np.int64)
        expected = np.lexsort((np.arange(len(pts)), pts[:, 0], iz * grid.ny + iy))
        assert np.array_equal(grid.order, expected)
        assert np.array_equal(grid.xs, pts[expected, 0]) and np.array_equal(grid.zs, pts[expected, 2])
        shuffled = pts[np.random.default_rng(7).permutation(len(pts))]
        keys = (np.clip(np.floor((shuffled[:, 2] - grid.origin_z) / grid.cell), 0, grid.nz - 1).astype(np.int64)
                * grid.ny + np.clip(np.floor((shuffled[:, 1] - grid.origin_y) / grid.cell), 0, grid.ny - 1))
        assert np.array_equal(neighbors.locality_order(grid, shuffled), np.lexsort((shuffled[:, 0], keys)))


@pytest.mark.parametrize("tree_points", [0, 20_000])  # the grid kernel; the tree (these clouds are small)
@pytest.mark.parametrize("k", [1, 2, 9, 40])
def test_kth_nearest_distances_are_ckdtree_s_to_the_bit(k, tree_points, monkeypatch):
    from scipy.spatial import cKDTree

    monkeypatch.setattr(neighbors, "_TREE_POINTS", tree_points)

    rng = np.random.default_rng(8)
    for pts in _clouds():
        for centers in (pts[::3], rng.random((200, 3)) * np.ptp(pts, axis=0) * 1.5 + pts.min(axis=0)):
            expected, _ = cKDTree(pts).query(centers, k=[k])
            assert np.array_equal(neighbors.kth_nearest_distances(centers, pts, k), expected[:, 0])


@pytest.mark.parametrize("tree_points", [0, 20_000])
def test_kth_nearest_distances_edge_cases(tree_points, monkeypatch):
    monkeypatch.setattr(neighbors, "_TREE_POINTS", tree_points)
    pts = np.zeros((5, 3))
    assert np.array_equal(neighbors.kth_nearest_distances(pts, pts, 5), np.zeros(5))
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 3, 0]])
    assert np.array_equal(neighbors.kth_nearest_distances(pts, pts, 3), [3.0, np.sqrt(10.0), np.sqrt(10.0)])
    with pytest.raises(ValueError, match=r"k must be at most the number of neighbors \(3\); got 4"):
        neighbors.kth_nearest_distances(pts, pts, 4)
    with pytest.raises(ValueError, match="k must be an integer >= 1"):
        neighbors.kth_nearest_distances(pts, pts, 0)
    with pytest.raises(TypeError, match="k must be an integer"):
        neighbors.kth_nearest_distances(pts, pts, 2.0)
    with pytest.raises(ValueError, match="centers must have shape"):
        neighbors.kth_nearest_distances(pts[:, :2], pts, 1)

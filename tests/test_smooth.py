"""gaussian_smooth against a brute-force O(N²) twin, analytic properties, invariance, errors."""

import numpy as np
import pytest
from clouds import random_cloud

from cchsal.neighbors import build_grid
from cchsal.smooth import SMOOTH_CUTOFF, gaussian_smooth


def brute_force(points, values, sigma, cutoff=SMOOTH_CUTOFF):
    """Written independently of the kernel: all N² distances, closed ball of cutoff x sigma."""
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    w = np.where(d2 <= (cutoff * sigma) ** 2, np.exp(-d2 / (2 * sigma**2)), 0.0)
    return (w * values[None, :]).sum(1) / w.sum(1)


def cloud(rng, n, kind):
    # uneven clusters far from the origin, with duplicated points
    return random_cloud(rng, n, kind, clusters=4, extent=10.0, offset=500.0, scale=0.4, duplicates=10)


@pytest.mark.parametrize("kind", ["cube", "sphere", "clusters"])
@pytest.mark.parametrize("sigma_frac", [1e-4, 0.02, 0.1, 1.5])
@pytest.mark.parametrize("cutoff", [1.0, SMOOTH_CUTOFF, 3.0])
def test_matches_brute_force(kind, sigma_frac, cutoff):
    rng = np.random.default_rng(11)
    pts = cloud(rng, 800, kind)
    values = rng.normal(size=800) ** 3
    sigma = sigma_frac * np.linalg.norm(pts.max(0) - pts.min(0))
    got = gaussian_smooth(pts, values, sigma, cutoff=cutoff)
    np.testing.assert_allclose(got, brute_force(pts, values, sigma, cutoff), rtol=1e-10, atol=1e-12)


def test_hand_computed_three_points():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    w = np.exp(-0.5)  # weight of a neighbor at distance 1 with sigma 1
    got = gaussian_smooth(pts, [0.0, 1.0, 2.0], 1.0)
    np.testing.assert_allclose(got, [w / (1 + w), 1 / (1 + w), 2.0], rtol=1e-14)


def test_constant_field_and_bounds():
    rng = np.random.default_rng(2)
    pts = rng.random((2000, 3))
    np.testing.assert_allclose(gaussian_smooth(pts, np.full(2000, 3.25), 0.05), 3.25, rtol=1e-14)
    values = rng.random(2000)
    got = gaussian_smooth(pts, values, 0.05)
    assert got.min() >= values.min() and got.max() <= values.max()
    assert got.std() < values.std()


def test_linear_field_is_kept_inside_a_plane_grid():
    # a Gaussian average of a linear field over a symmetric neighborhood is the field itself
    g = np.linspace(0.0, 1.0, 41)
    x, y = np.meshgrid(g, g)
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    values = 2.0 * pts[:, 0] - pts[:, 1]
    # a ball radius (2 sigma) between grid distances, so rounding decides no membership
    got = gaussian_smooth(pts, values, 0.0437)
    inner = (np.abs(pts[:, :2] - 0.5) < 0.35).all(1)
    np.testing.assert_allclose(got[inner], values[inner], atol=1e-12)


def test_rigid_motion_and_order_invariance():
    rng = np.random.default_rng(5)
    pts = rng.random((3000, 3))
    values = rng.random(3000)
    ref = gaussian_smooth(pts, values, 0.04)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = pts @ q.T + [10.0, -3.0, 7.0]
    np.testing.assert_allclose(gaussian_smooth(moved, values, 0.04), ref, rtol=1e-10)
    perm = rng.permutation(3000)
    np.testing.assert_allclose(gaussian_smooth(pts[perm], values[perm], 0.04), ref[perm], rtol=1e-12)


def test_tiny_sigma_keeps_each_value():
    # sigma**2 underflows to 0: every ball holds its own point only, with weight 1
    rng = np.random.default_rng(9)
    pts = rng.random((300, 3))
    values = rng.random(300)
    np.testing.assert_array_equal(gaussian_smooth(pts, values, 1e-300), values)


def test_grid_reuse_and_errors():
    rng = np.random.default_rng(1)
    pts = rng.random((500, 3))
    values = rng.random(500)
    grid = build_grid(pts, 0.2)
    np.testing.assert_array_equal(gaussian_smooth(pts, values, 0.1, grid=grid), gaussian_smooth(pts, values, 0.1))
    with pytest.raises(ValueError, match="grid was built for radius"):
        gaussian_smooth(pts, values, 0.2, grid=grid)
    with pytest.raises(ValueError, match="grid holds 500 points"):
        gaussian_smooth(pts[:100], values[:100], 0.05, grid=grid)
    with pytest.raises(ValueError, match="sigma"):
        gaussian_smooth(pts, values, 0.0)
    with pytest.raises(ValueError, match="cutoff"):
        gaussian_smooth(pts, values, 0.1, cutoff=-1.0)
    with pytest.raises(ValueError, match="values"):
        gaussian_smooth(pts, values[:10], 0.1)
    bad = values.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="values"):
        gaussian_smooth(pts, bad, 0.1)


def test_bit_identical_across_threads_centers_and_tiles():
    import numba

    rng = np.random.default_rng(13)
    pts = rng.random((3000, 3))
    values = rng.normal(size=3000) ** 3
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = gaussian_smooth(pts, values, 0.04)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        full = gaussian_smooth(pts, values, 0.04)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one, full)
    centers = np.arange(0, 3000, 7)[::-1]
    np.testing.assert_array_equal(gaussian_smooth(pts, values, 0.04, centers=centers), full[centers])
    # a tile: its core first, then every other point within the ball (2 sigma) of it
    core = np.flatnonzero(pts[:, 1] > 0.6)
    halo = np.setdiff1d(np.flatnonzero(pts[:, 1] > 0.6 - 0.08 - 1e-9), core)
    tile = np.concatenate([core, halo])
    bound = np.abs(values).max()
    on_tile = gaussian_smooth(
        pts[tile], values[tile], 0.04, centers=np.arange(len(core)), value_bound=bound, count_bound=3000
    )
    np.testing.assert_array_equal(on_tile, full[core])


def test_fixed_point_bounds():
    from fractions import Fraction

    from cchsal.smooth import fixed_point_bits

    for value, count in [(1.0, 1), (22.0, 10**6), (1e-300, 5), (3.0e5, 2**40)]:
        s = fixed_point_bits(value, count)
        # in exact arithmetic: no overflow, and within 2 bits of the finest scale that has none
        assert count * (Fraction(value) * Fraction(2) ** s + 1) <= 2**62
        assert s == 1000 or count * (Fraction(value) * Fraction(2) ** (s + 2) + 1) > 2**62
    assert fixed_point_bits(0.0, 10) == 1000
    with pytest.raises(ValueError, match="value_bound"):
        fixed_point_bits(-1.0, 3)
    with pytest.raises(ValueError, match="count_bound"):
        fixed_point_bits(1.0, 0)
    rng = np.random.default_rng(3)
    pts = rng.random((200, 3))
    values = rng.random(200)
    with pytest.raises(ValueError, match="value_bound"):
        gaussian_smooth(pts, values, 0.1, value_bound=0.5)
    with pytest.raises(ValueError, match="count_bound"):
        gaussian_smooth(pts, values, 0.1, count_bound=100)
    with pytest.raises(TypeError, match="count_bound"):
        gaussian_smooth(pts, values, 0.1, count_bound=300.0)

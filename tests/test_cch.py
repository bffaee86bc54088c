"""CCH kernels against a brute-force O(N²) twin of docs/method.rst, section 'CCH saliency', hand-counted cases, bins checks."""

import numba
import numpy as np
import pytest
from clouds import random_cloud

from cchsal.cch import (
    bins_for,
    cch_histogram,
    cch_paper_saliency,
    inverted_pmf,
    partial_histogram,
    partial_saliency,
    quantize,
)
from cchsal.neighbors import build_grid, neighbor_counts


def brute_force(points, curvature, radius, bins, quantization="uniform", clip=(1.0, 99.0)):
    """Equations 1-5 over all N² pairs, written independently of the kernels."""
    g = np.asarray(curvature, float)
    if quantization == "uniform":
        lo, hi = g.min(), g.max()
    else:
        lo, hi = np.percentile(g, clip)
    if hi > lo:
        b = np.minimum(np.floor((g - lo) / (hi - lo) * bins), bins - 1)
        b = np.maximum(b, 0).astype(int)
    else:
        b = np.zeros(len(g), int)
    diff = points[:, None, :] - points[None, :, :]
    d2 = diff[..., 0] ** 2 + diff[..., 1] ** 2 + diff[..., 2] ** 2
    adjacent = d2 <= radius * radius
    i, j = np.nonzero(adjacent)
    h = np.zeros((bins, bins), np.int64)
    np.add.at(h, (b[i], b[j]), 1)
    p = h / h.sum()
    t = 1.0 / np.count_nonzero(p)
    pbar = np.where((p > 0) & (p <= t), t - p, 0.0)
    s = np.zeros(len(points))
    np.add.at(s, i, pbar[b[i], b[j]])
    return h, b, s




@pytest.mark.parametrize("kind", ["cube", "sphere", "clusters"])
@pytest.mark.parametrize("quantization", ["uniform", "clipped"])
@pytest.mark.parametrize("radius_frac", [1e-4, 0.03, 0.15, 2.5])
def test_matches_brute_force(kind, quantization, radius_frac):
    rng = np.random.default_rng(7)
    n = 1500
    pts = random_cloud(rng, n, kind)
    curv = rng.normal(size=n) ** 3
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    radius = radius_frac * diag
    bins = 37
    h_ref, b_ref, s_ref = brute_force(pts, curv, radius, bins, quantization)
    h, b = cch_histogram(pts, curv, radius=radius, bins=bins, quantization=quantization)
    assert np.array_equal(b, b_ref)
    assert np.array_equal(h, h_ref)
    assert np.array_equal(h, h.T)
    s = cch_paper_saliency(pts, curv, radius=radius, bins=bins, quantization=quantization)
    np.testing.assert_allclose(s, s_ref, rtol=1e-9, atol=1e-15 * max(1.0, s_ref.max()))


def test_default_bins_and_radius_match_brute_force():
    rng = np.random.default_rng(3)
    pts = rng.random((900, 3)) * [2.0, 1.0, 0.5]
    curv = rng.random(900)
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    h_ref, _, s_ref = brute_force(pts, curv, 0.04 * diag, bins_for(900))
    h, _ = cch_histogram(pts, curv)
    assert h.shape == (bins_for(900), bins_for(900))
    assert np.array_equal(h, h_ref)
    np.testing.assert_allclose(cch_paper_saliency(pts, curv), s_ref, rtol=1e-9)


def test_hand_counted_tiny_case():
    # points 0 and 1 are neighbors at r = 1.5; point 2 is alone.
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    h, b = cch_histogram(pts, [0.0, 1.0, 1.0], radius=1.5, bins=2)
    assert b.tolist() == [0, 1, 1]
    # ordered pairs: (0,0) (1,1) (2,2) self; (0,1) (1,0)
    assert h.tolist() == [[1, 1], [1, 2]]
    # P = [[.2,.2],[.2,.4]], T = 1/4, Pbar = [[.05,.05],[.05,0]]
    s = cch_paper_saliency(pts, [0.0, 1.0, 1.0], radius=1.5, bins=2)
    np.testing.assert_allclose(s, [0.10, 0.05, 0.0], rtol=1e-12)


def test_closed_ball_includes_points_at_exactly_r():
    pts = np.array([[0.0, 0, 0], [0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5]])
    counts = neighbor_counts(pts, 0.5)
    assert counts.tolist() == [4, 2, 2, 2]


@pytest.mark.parametrize(
    "n, k", [(2904, 931), (35947, 1485), (2396, 890), (100_000, 1710), (1_000_000, 2201)]
)
def test_bins_formula_matches_paper(n, k):
    assert bins_for(n) == k


def test_bins_formula_tends_to_ten_thousand():
    assert bins_for(10**15) < 10**4
    assert bins_for(10**15) > bins_for(10**9) > bins_for(10**6)


def test_quantization_uniform_and_clipped():
    g = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    assert quantize(g, 4).tolist() == [0, 1, 2, 3, 3]
    assert quantize(np.full(5, 3.0), 4).tolist() == [0] * 5
    g = np.concatenate([np.linspace(0, 1, 998), [-1e9, 1e9]])
    clipped = quantize(g, 10, quantization="clipped")
    assert clipped[-2] == 0 and clipped[-1] == 9
    assert len(np.unique(clipped)) == 10
    assert len(np.unique(quantize(g, 10))) == 3  # uniform: the outliers squash the rest


def test_results_independent_of_threads_and_order():
    rng = np.random.default_rng(11)
    pts = rng.random((3000, 3))
    curv = rng.normal(size=3000)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        h1, _ = cch_histogram(pts, curv, radius=0.1)
        s1 = cch_paper_saliency(pts, curv, radius=0.1)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        h2, _ = cch_histogram(pts, curv, radius=0.1)
        s2 = cch_paper_saliency(pts, curv, radius=0.1)
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(h1, h2)
    np.testing.assert_allclose(s1, s2, rtol=1e-12, atol=0)
    perm = rng.permutation(3000)
    s3 = cch_paper_saliency(pts[perm], curv[perm], radius=0.1)
    np.testing.assert_allclose(s3, s1[perm], rtol=1e-12)


def test_rigid_motion_invariance():
    rng = np.random.default_rng(5)
    pts = rng.random((1200, 3))
    curv = rng.normal(size=1200)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = pts @ q.T + [3.0, -2.0, 7.0]
    s = cch_paper_saliency(pts, curv, radius=0.12)
    s_moved = cch_paper_saliency(moved, curv, radius=0.12)
    # a rotation may move a pair across |d| = r by rounding only; compare robustly
    assert np.mean(np.isclose(s, s_moved, rtol=1e-9)) > 0.99


def test_tiles_with_halo_sum_to_full_histogram():
    rng = np.random.default_rng(2)
    pts = rng.random((2500, 3))
    curv = rng.normal(size=2500)
    radius, bins = 0.08, 50
    h_full, b = cch_histogram(pts, curv, radius=radius, bins=bins)
    s_full = cch_paper_saliency(pts, curv, radius=radius, bins=bins)
    h_sum = np.zeros_like(h_full)
    s_tiled = np.zeros(len(pts))
    edges = [0.0, 0.3, 0.55, 1.01]
    for lo, hi in zip(edges[:-1], edges[1:]):
        center = (pts[:, 0] >= lo) & (pts[:, 0] < hi)
        halo = (pts[:, 0] >= lo - radius) & (pts[:, 0] < hi + radius)
        grid = build_grid(pts[halo], radius)
        h_sum += partial_histogram(pts[center], b[center], grid, b[halo], bins)
        s_tiled[center] = partial_saliency(pts[center], b[center], grid, b[halo], h_full)
    assert np.array_equal(h_sum, h_full)
    np.testing.assert_allclose(s_tiled, s_full, rtol=1e-12)


def test_inverted_pmf_matches_equations_2_to_4():
    h = np.array([[4, 1, 0], [1, 2, 0], [0, 0, 0]])
    p = h / 8.0
    t = 1.0 / 4
    expected = np.where((p > 0) & (p <= t), t - p, 0.0)
    np.testing.assert_allclose(inverted_pmf(h), expected, rtol=1e-15)
    assert inverted_pmf(h)[0, 0] == 0.0  # P = 0.5 > T


def test_single_point_and_all_equal_points():
    s = cch_paper_saliency(np.zeros((1, 3)), [0.5], radius=1.0)
    assert s.shape == (1,)
    pts = np.ones((10, 3))
    h, b = cch_histogram(pts, np.zeros(10), radius=0.1)
    assert h.sum() == 100 and (b == 0).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(points=np.zeros((4, 2)), curvature=np.zeros(4)), r"points must have shape \(n, 3\); got \(4, 2\)"),
        (dict(points=np.zeros((4, 3)), curvature=np.zeros(3)), r"curvature must have shape \(4,\)"),
        (dict(points=np.full((4, 3), np.nan), curvature=np.zeros(4)), "NaN or infinite coordinates"),
        (dict(points=np.eye(3), curvature=[0, np.inf, 1]), "curvature has 1 NaN or infinite"),
        (dict(points=np.eye(3), curvature=np.zeros(3), radius=0.0), "radius must be a finite number > 0"),
        (dict(points=np.eye(3), curvature=np.zeros(3), radius=-1.0), "radius must be a finite number > 0"),
        (dict(points=np.eye(3), curvature=np.zeros(3), bins=0), "bins must be an integer >= 1"),
        (dict(points=np.eye(3), curvature=np.zeros(3), quantization="log"), "quantization must be one of"),
        (dict(points=np.ones((3, 3)), curvature=np.zeros(3)), "all points are equal"),
        (
            dict(points=np.eye(3), curvature=np.zeros(3), quantization="clipped", clip_percentiles=(50, 10)),
            "clip_percentiles must satisfy",
        ),
    ],
)
def test_bad_input_messages(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cch_paper_saliency(**kwargs)


def test_bad_types():
    with pytest.raises(TypeError, match="bins must be an integer"):
        cch_paper_saliency(np.eye(3), np.zeros(3), bins=2.5)
    with pytest.raises(TypeError, match="radius must be a positive number"):
        cch_paper_saliency(np.eye(3), np.zeros(3), radius="big")


def test_int64_partial_histograms_agree(monkeypatch):
    from cchsal import cch

    rng = np.random.default_rng(8)
    pts = rng.random((800, 3))
    curv = rng.normal(size=800)
    h32, _ = cch_histogram(pts, curv, radius=0.2)
    monkeypatch.setattr(cch, "_INT32_PAIR_LIMIT", 0)
    h64, _ = cch_histogram(pts, curv, radius=0.2)
    assert h64.dtype == np.int64 and np.array_equal(h32, h64)


def test_unpacked_saliency_fallback_matches_brute_force(monkeypatch):
    from cchsal import cch

    rng = np.random.default_rng(9)
    pts = rng.random((900, 3))
    curv = rng.normal(size=900)
    _, _, s_ref = brute_force(pts, curv, 0.15, 31)
    monkeypatch.setattr(cch, "_PACK_LIMIT", 0.0)
    np.testing.assert_allclose(cch_paper_saliency(pts, curv, radius=0.15, bins=31), s_ref, rtol=1e-9)


# ------------------------------------------------------------------------------ kernel layer


def brute_sums(points, b, radius, histogram):
    """kept_i and hsum_i of eq. 5 in integers, over all N² pairs."""
    d = points[:, None, :] - points[None, :, :]
    adjacent = (d**2).sum(axis=2) <= radius * radius
    h = histogram[b[:, None], b[None, :]]
    keep = adjacent & (h > 0) & (h <= histogram.sum() // np.count_nonzero(histogram))
    return keep.sum(axis=1), np.where(keep, h, 0).sum(axis=1)


@pytest.mark.parametrize("packed", [True, False])
def test_kernel_layer_against_brute_force(packed, monkeypatch):
    from cchsal import cch

    if not packed:
        monkeypatch.setattr(cch, "_PACK_LIMIT", 0.0)
    rng = np.random.default_rng(11)
    pts = random_cloud(rng, 1200, "clusters")
    curv = rng.normal(size=1200) ** 3
    radius, bins = 0.4, 23
    h_ref, b, s_ref = brute_force(pts, curv, radius, bins)
    grid = build_grid(pts, radius)
    h = cch.self_histogram(grid, b, bins)
    assert np.array_equal(h, h_ref)
    totals = cch.histogram_totals(h)
    assert totals == (int(h_ref.sum()), int(np.count_nonzero(h_ref)))
    kept, hsum = cch.self_saliency_sums(grid, b, h)
    kept_ref, hsum_ref = brute_sums(pts, b, radius, h_ref)
    assert np.array_equal(kept, kept_ref) and np.array_equal(hsum, hsum_ref)
    s = cch.saliency_from_sums(kept, hsum, *totals)
    np.testing.assert_allclose(s, s_ref, rtol=1e-9, atol=1e-15)
    assert np.array_equal(s, cch_paper_saliency(pts, curv, radius=radius, bins=bins))
    # the same integers from the centers' side, for a split into two halves
    half = pts[:, 0] < np.median(pts[:, 0])
    for part in (half, ~half):
        k_part, h_part = cch.partial_saliency_sums(pts[part], b[part], grid, b, h)
        assert np.array_equal(k_part, kept_ref[part]) and np.array_equal(h_part, hsum_ref[part])


def test_halo_allowance_picks_the_general_kernel_with_the_same_sums():
    from cchsal import cch

    rng = np.random.default_rng(12)
    pts = rng.random((700, 3))
    b = rng.integers(0, 2, 700)
    grid = build_grid(pts, 0.3)
    h = cch.self_histogram(grid, b, 2)  # two bins, very full: a small packing margin
    plain = cch.self_saliency_sums(grid, b, h)
    with_halo = cch.self_saliency_sums(grid, b, h, halo=10**15)  # past the packing bound
    assert all(np.array_equal(x, y) for x, y in zip(plain, with_halo))


def test_kernel_layer_errors():
    from cchsal import cch

    grid = build_grid(np.random.default_rng(0).random((10, 3)), 0.5)
    with pytest.raises(ValueError, match="histogram is empty"):
        cch.histogram_totals(np.zeros((3, 3), dtype=np.int64))
    with pytest.raises(ValueError, match=r"histogram must be a square \(k, k\) array; got \(2, 3\)"):
        cch.histogram_totals(np.ones((2, 3), dtype=np.int64))
    with pytest.raises(TypeError, match="histogram must hold integer counts"):
        cch.self_saliency_sums(grid, np.zeros(10, dtype=np.int64), np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"point_bins must have shape \(10,\)"):
        cch.self_histogram(grid, np.zeros(9, dtype=np.int64), 2)
    with pytest.raises(ValueError, match=r"point_bins must lie in \[0, 2\)"):
        cch.self_histogram(grid, np.full(10, 2), 2)
    with pytest.raises(TypeError, match="point_bins must hold integer bin indices"):
        cch.self_saliency_sums(grid, np.zeros(10), np.ones((2, 2), dtype=np.int64))
    with pytest.raises(ValueError, match="bins must be an integer >= 1"):
        cch.self_histogram(grid, np.zeros(10, dtype=np.int64), 0)

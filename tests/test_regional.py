"""Regional CCH saliency: brute-force twins, eq. 5 as a special case, invariance, noise, errors."""

import numpy as np
import pytest
from clouds import bump_precision

from cchsal import synthetic
from cchsal.cch import bins_for, cch_histogram, cch_paper_saliency, inverted_pmf
from cchsal.curvature import gaussian_curvature
from cchsal.neighbors import build_grid
from cchsal.regional import cooccurrence_sum, pair_information, regional_cch_saliency


def pair_distances(points):
    return ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)


def brute_force_sum(points, bins, table, radius, mean):
    inside = pair_distances(points) <= radius * radius
    s = np.where(inside, np.asarray(table)[bins[:, None], bins[None, :]], 0.0).sum(1)
    return s / inside.sum(1) if mean else s


def brute_force_regional(points, curvature, radius, k, spread):
    """Eqs. 1-2 then -log P, ball mean, Gaussian spread: all N² pairs, independent of the kernels."""
    g = np.asarray(curvature, float)
    b = np.minimum(np.floor((g - g.min()) / (g.max() - g.min()) * k), k - 1).astype(int)
    d2 = pair_distances(points)
    inside = d2 <= radius * radius
    i, j = np.nonzero(inside)
    h = np.zeros((k, k))
    np.add.at(h, (b[i], b[j]), 1)
    p = h / h.sum()
    w = np.zeros_like(p)
    w[p > 0] = -np.log(p[p > 0])
    s0 = np.where(inside, w[b[:, None], b[None, :]], 0.0).sum(1) / inside.sum(1)
    if spread == 0:
        return s0
    sigma = spread * radius
    gauss = np.where(d2 <= (2 * sigma) ** 2, np.exp(-d2 / (2 * sigma**2)), 0.0)
    return (gauss * s0[None, :]).sum(1) / gauss.sum(1)


@pytest.mark.parametrize("mean", [False, True])
@pytest.mark.parametrize("radius", [1e-3, 0.08, 0.3, 3.0])
def test_cooccurrence_sum_matches_brute_force(mean, radius):
    rng = np.random.default_rng(4)
    pts = rng.random((900, 3))
    pts[:50] = pts[50:100]  # duplicates
    bins = rng.integers(0, 13, 900)
    table = rng.normal(size=(13, 13))
    got = cooccurrence_sum(pts, bins, table, radius, mean=mean)
    np.testing.assert_allclose(got, brute_force_sum(pts, bins, table, radius, mean), rtol=1e-10, atol=1e-12)


def test_cooccurrence_sum_with_inverted_pmf_is_eq_5():
    rng = np.random.default_rng(8)
    pts = rng.random((3000, 3))
    curvature = rng.normal(size=3000) ** 3
    h, b = cch_histogram(pts, curvature, radius=0.07, bins=60)
    got = cooccurrence_sum(pts, b, inverted_pmf(h), 0.07)
    np.testing.assert_allclose(got, cch_paper_saliency(pts, curvature, radius=0.07, bins=60), rtol=1e-9, atol=1e-18)


def test_cooccurrence_sum_hand_case_and_errors():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    table = [[1.0, 2.0], [2.0, 4.0]]
    assert cooccurrence_sum(pts, [0, 1, 1], table, 1.5).tolist() == [3.0, 6.0, 4.0]
    assert cooccurrence_sum(pts, [0, 1, 1], table, 1.5, mean=True).tolist() == [1.5, 3.0, 4.0]
    with pytest.raises(ValueError, match="square"):
        cooccurrence_sum(pts, [0, 1, 1], [[1.0, 2.0]], 1.5)
    with pytest.raises(ValueError, match="NaN"):
        cooccurrence_sum(pts, [0, 1, 1], [[1.0, np.nan], [0, 0]], 1.5)
    with pytest.raises(ValueError, match=r"point_bins must lie in \[0, 2\)"):
        cooccurrence_sum(pts, [0, 2, 1], table, 1.5)
    with pytest.raises(ValueError, match="shape"):
        cooccurrence_sum(pts, [0, 1], table, 1.5)
    with pytest.raises(TypeError, match="integer"):
        cooccurrence_sum(pts, [0.0, 1.0, 1.0], table, 1.5)
    with pytest.raises(ValueError, match="radius"):
        cooccurrence_sum(pts, [0, 1, 1], table, 0.0)
    grid = build_grid(pts, 1.0)
    with pytest.raises(ValueError, match="grid was built for radius"):
        cooccurrence_sum(pts, [0, 1, 1], table, 1.5, grid=grid)


def test_pair_information_hand_case_and_errors():
    h = np.array([[6, 1], [1, 0]])
    w = pair_information(h)
    np.testing.assert_allclose(w, [[np.log(8 / 6), np.log(8)], [np.log(8), 0.0]], rtol=1e-14)
    assert pair_information([[5]]).tolist() == [[0.0]]
    with pytest.raises(ValueError, match="square"):
        pair_information([1, 2])
    with pytest.raises(ValueError, match="negative"):
        pair_information([[1, -1], [-1, 1]])
    with pytest.raises(ValueError, match="empty"):
        pair_information([[0, 0], [0, 0]])


@pytest.mark.parametrize("spread", [0.0, 0.25, 0.5, 1.0])
def test_regional_matches_brute_force(spread):
    rng = np.random.default_rng(12)
    pts = rng.random((1000, 3)) * [2.0, 1.0, 0.5]
    curvature = rng.normal(size=1000) ** 3
    got = regional_cch_saliency(pts, curvature, radius=0.2, bins=31, spread=spread)
    np.testing.assert_allclose(got, brute_force_regional(pts, curvature, 0.2, 31, spread), rtol=1e-10)


def test_regional_defaults_are_the_papers_radius_and_bins():
    rng = np.random.default_rng(3)
    pts = rng.random((700, 3))
    curvature = rng.normal(size=700)
    radius = 0.04 * np.linalg.norm(pts.max(0) - pts.min(0))
    np.testing.assert_allclose(
        regional_cch_saliency(pts, curvature),
        brute_force_regional(pts, curvature, radius, bins_for(700), 0.5),
        rtol=1e-10,
    )


def test_regional_uses_the_quantization():
    rng = np.random.default_rng(6)
    pts = rng.random((600, 3))
    curvature = rng.normal(size=600) ** 5
    lo, hi = np.percentile(curvature, (1.0, 99.0))
    # clipped bins = uniform bins of the values clipped to the 1st-99th percentiles
    reference = brute_force_regional(pts, np.clip(curvature, lo, hi), 0.2, 20, 0.5)
    got = regional_cch_saliency(pts, curvature, radius=0.2, bins=20, quantization="clipped")
    np.testing.assert_allclose(got, reference, rtol=1e-10)
    assert not np.allclose(got, regional_cch_saliency(pts, curvature, radius=0.2, bins=20))


def test_regional_invariance_and_no_zero_floor():
    points, faces, _ = synthetic.bumpy_sphere(subdivisions=4, rng=1)
    k = gaussian_curvature(points, faces)
    assert regional_cch_saliency(points, k).min() > 0.0
    # an explicit radius: the default one follows the axis-aligned bounding box
    ref = regional_cch_saliency(points, k, radius=0.15)
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    np.testing.assert_allclose(regional_cch_saliency(points @ q.T + 5.0, k, radius=0.15), ref, rtol=1e-9)
    perm = rng.permutation(len(points))
    np.testing.assert_allclose(regional_cch_saliency(points[perm], k[perm], radius=0.15), ref[perm], rtol=1e-9)


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
def test_regional_finds_the_bumps_at_one_percent_noise(kind):
    # the paper's pipeline puts 53-71 % of its top 10 % on the bumps here
    # (benchmarks/log/saliency-default.md); the regional one >= 90 %
    field = lambda points, faces: regional_cch_saliency(points, gaussian_curvature(points, faces))  # noqa: E731
    assert bump_precision(kind, field) >= 0.9


def test_regional_errors():
    pts = np.random.default_rng(0).random((50, 3))
    with pytest.raises(ValueError, match="spread"):
        regional_cch_saliency(pts, pts[:, 0], spread=-0.1)
    with pytest.raises(ValueError, match="curvature"):
        regional_cch_saliency(pts, pts[:10, 0])
    with pytest.raises(ValueError, match="radius"):
        regional_cch_saliency(pts, pts[:, 0], radius=-1.0)
    with pytest.raises(ValueError, match="radius"):
        regional_cch_saliency(np.ones((10, 3)), np.arange(10.0))


def test_regional_is_bit_identical_across_thread_counts():
    import numba

    rng = np.random.default_rng(21)
    pts = rng.random((4000, 3))
    curvature = rng.normal(size=4000) ** 3
    bins = rng.integers(0, 40, 4000)
    table = rng.normal(size=(40, 40))  # not symmetric: the far end of a pair reads W[b_j, b_i]
    results = []
    before = numba.get_num_threads()
    try:
        for threads in (1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(threads)
            results.append(
                (regional_cch_saliency(pts, curvature, radius=0.1, bins=40), cooccurrence_sum(pts, bins, table, 0.1))
            )
    finally:
        numba.set_num_threads(before)
    for one, many in zip(*results):
        np.testing.assert_array_equal(one, many)


@pytest.mark.parametrize("symmetric", [True, False])
def test_cooccurrence_sum_at_centers_and_on_a_tile_is_the_full_value(symmetric):
    # the whole-cloud walk credits each pair to both ends; a subset of centers walks every
    # ball from its center; a tile (its points and every point within r of them) gets the
    # same integers given the whole cloud's count_bound
    rng = np.random.default_rng(5)
    pts = rng.random((3000, 3))
    bins = rng.integers(0, 17, 3000)
    table = rng.random((17, 17)) * 9.0
    if symmetric:
        table = table + table.T
    full = cooccurrence_sum(pts, bins, table, 0.12, mean=True)
    centers = rng.permutation(3000)[:500]
    got = cooccurrence_sum(pts, bins, table, 0.12, mean=True, centers=centers)
    np.testing.assert_array_equal(got, full[centers])
    core = np.flatnonzero(pts[:, 0] < 0.3)
    tile = np.flatnonzero(pts[:, 0] < 0.3 + 0.12 + 1e-9)  # core first: rows 0..len(core)-1
    tile = np.concatenate([core, np.setdiff1d(tile, core)])
    on_tile = cooccurrence_sum(
        pts[tile], bins[tile], table, 0.12, mean=True, centers=np.arange(len(core)), count_bound=3000
    )
    np.testing.assert_array_equal(on_tile, full[core])
    np.testing.assert_allclose(full, brute_force_sum(pts, bins, table, 0.12, True), rtol=1e-12)
    with pytest.raises(ValueError, match="count_bound"):
        cooccurrence_sum(pts, bins, table, 0.12, count_bound=10)
    with pytest.raises(ValueError, match="centers must lie"):
        cooccurrence_sum(pts, bins, table, 0.12, centers=[3000])
    assert cooccurrence_sum(pts, bins, table, 0.12, centers=np.zeros(0, np.int64)).shape == (0,)

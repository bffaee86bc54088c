"""Sampled balls (cchsal.ball_sampling): the levels against their definition, the definition's claims.

The twin (tests/sampled_twin.py) writes the estimator out from its definition; here the
library's levels are checked against the twin's, and the twin against the claims of the
definition: the exact regional CCH when every ball fits in M, at most M neighbors per
ball, the level the smallest that fits.
"""

import numpy as np
import pytest
from clouds import bump_precision
from sampled_twin import ball_pairs, center_levels, levels_twin, sample, sampled_regional, splitmix64

from cchsal import synthetic
from cchsal.ball_sampling import (
    MAX_LEVEL,
    build_levels,
    check_neighbors,
    check_seed,
    count_bound,
    spread_count_bound,
    level_sizes,
    point_hashes,
    point_levels,
    top_level,
)
from cchsal.cch import bins_for, default_radius
from cchsal.curvature import gaussian_curvature
from cchsal.regional import regional_cch_saliency


@pytest.mark.parametrize("seed", [0, 1, 977, 2**63 + 5, 2**64 - 1])
def test_levels_are_the_definitions(seed):
    got = point_levels(np.arange(5000), seed)
    assert got.dtype == np.uint8
    np.testing.assert_array_equal(got, levels_twin(5000, seed))
    key = splitmix64(seed)
    assert [int(h) for h in point_hashes([0, 4999], seed)] == [splitmix64(0 ^ key), splitmix64(4999 ^ key)]


def test_levels_depend_on_the_index_alone_and_halve():
    index = np.arange(1 << 18)
    levels = point_levels(index, 3)
    # any subset, in any order, gets the same levels from its indices
    rng = np.random.default_rng(0)
    subset = rng.permutation(index)[:1000]
    np.testing.assert_array_equal(point_levels(subset, 3), levels[subset])
    assert levels.max() <= MAX_LEVEL
    # P(l >= L) = 2^-L: the counts within 5 binomial standard deviations
    n = len(index)
    for level in range(8):
        p = 2.0**-level
        assert abs(int((levels >= level).sum()) - n * p) <= 5 * np.sqrt(n * p * (1 - p)) + 1e-9
    # another seed draws other levels
    assert (point_levels(index, 4) != levels).mean() > 0.4


def test_check_neighbors_and_seed():
    assert check_neighbors("auto") == "auto" and check_neighbors("all") == "all"
    assert check_neighbors(np.int64(7)) == 7
    for bad, kind, match in [
        (0, ValueError, "neighbors must be 'auto', 'all' or an integer >= 1; got 0"),
        (-3, ValueError, "got -3"),
        ("some", ValueError, "got 'some'"),
        (2.5, TypeError, "got 2.5"),
        (True, TypeError, "got True"),
    ]:
        with pytest.raises(kind, match=match):
            check_neighbors(bad)
    with pytest.raises(ValueError, match="seed must lie in"):
        check_seed(-1)
    with pytest.raises(TypeError, match="seed must be an integer"):
        check_seed(1.0)
    with pytest.raises(ValueError, match="index must be >= 0"):
        point_levels([-1])
    with pytest.raises(TypeError, match="index must hold integer"):
        point_levels([0.5])


def cloud(n=1500, seed=2):
    rng = np.random.default_rng(seed)
    points = rng.random((n, 3)) * [1.0, 1.0, 0.05]
    return points, np.sin(7 * points[:, 0]) * np.cos(5 * points[:, 1]) + 0.1 * rng.normal(size=n)


def test_the_definition_with_every_ball_in_m_is_the_exact_regional_cch():
    # the claim "M >= the largest ball reads every pair and is the exact regional CCH"
    points, faces, _ = synthetic.bumpy_sphere(subdivisions=3, rng=0)
    curvature = gaussian_curvature(points, faces)
    r, k = default_radius(points), bins_for(len(points))
    exact = regional_cch_saliency(points, curvature, radius=r, bins=k)
    twin, details = sampled_regional(points, curvature, r, k, 4 * len(points), details=True)
    assert (details["center_levels"] == 0).all()
    # the fixed-point rounding of the kernels: each term within 2^-37 of max |W| ~ 2^-33
    np.testing.assert_allclose(twin, exact, rtol=0, atol=1e-12 * exact.max())


@pytest.mark.parametrize("m", [1, 5, 40])
def test_the_sample_holds_at_most_m_and_its_level_is_the_smallest(m):
    points, _ = cloud()
    n, r = len(points), 0.12
    levels = levels_twin(n, 0)
    i, j, d = (np.concatenate(a) for a in zip(*ball_pairs(points, r)))
    level = center_levels(i, j, n, levels, m)
    other = i != j
    for c in range(0, n, 37):
        neighbors = j[other & (i == c)]
        at = (levels[neighbors] >= level[c]).sum()
        assert at <= m
        if level[c] > 0:
            assert (levels[neighbors] >= level[c] - 1).sum() > m
    s, details = sampled_regional(points, np.arange(n) % 11, r, 11, 4 * m, details=True)
    assert details["sample_sizes"].max() <= m and details["spread_sample_sizes"].max() <= 4 * m
    assert np.isfinite(s).all() and (s >= 0).all()


def test_the_sampled_estimate_converges_to_the_exact_one():
    # a sanity check of the definition (the study's table is docs/neighbors.md): the error
    # falls as M grows and vanishes once every ball fits
    points, curvature = cloud(2500)
    r, k = 0.15, 40
    exact = regional_cch_saliency(points, curvature, radius=r, bins=k)
    errors = [np.abs(sampled_regional(points, curvature, r, k, m) - exact).max() for m in (8, 64, 10000)]
    assert errors[0] > errors[1] > errors[2] and errors[2] <= 1e-12 * exact.max()


def test_level_sizes_top_level_and_count_bound():
    sizes = level_sizes(5000, 7, block=1000)  # blocks: the same as one pass
    np.testing.assert_array_equal(sizes, np.bincount(levels_twin(5000, 7), minlength=33)[::-1].cumsum()[::-1])
    top = top_level(sizes, 40)
    assert sizes[top] <= 40 < sizes[top - 1]
    assert count_bound(sizes, 40) == 1 + 40 * 2**top
    assert top_level(sizes, 5000) == 0


@pytest.mark.parametrize("n", [3000, 20])
def test_build_levels_stacks_each_level_in_row_order(n):
    rng = np.random.default_rng(5)
    points = rng.random((n, 3))
    levels = point_levels(np.arange(n) * 3 + 11, 2)  # the indices of a subset of a cloud
    top = 6
    stack = build_levels(points, levels, 0.1, top)
    assert stack.top == top and len(stack.point_start) == top + 2
    for level in range(top + 1):
        lo, hi = stack.point_start[level], stack.point_start[level + 1]
        members = np.flatnonzero(levels >= level)
        assert sorted(stack.rows[lo:hi]) == list(members)
        np.testing.assert_array_equal(stack.levels[lo:hi], levels[stack.rows[lo:hi]])
        np.testing.assert_array_equal(stack.xs[lo:hi], points[stack.rows[lo:hi], 0])
        rows = stack.row_start[stack.row_start_start[level] : stack.row_start_start[level + 1]]
        keys = stack.row_keys[stack.key_start[level] : stack.key_start[level + 1]]
        assert rows[0] == lo and rows[-1] == hi and len(rows) == len(keys) + 1
        assert (np.diff(keys) > 0).all()
        for t in range(len(keys)):  # within a row, sorted by x
            assert (np.diff(stack.xs[rows[t] : rows[t + 1]]) >= 0).all()
        if len(stack.dense_rows):
            table = stack.dense_rows[stack.dense_start[level] : stack.dense_start[level + 1]]
            np.testing.assert_array_equal(table[keys], np.arange(len(keys)))


# --------------------------------------------------------------------------- the kernels against the definition


def settings_for(points, radius, bins, spread):
    from cchsal.settings import resolve_cch_settings

    return resolve_cch_settings(points, radius=radius, bins=bins, spread=spread)


@pytest.mark.parametrize("m", [2, 9, 64])
@pytest.mark.parametrize("spread", [0.5, 0.0, 1.0])
def test_sampled_regional_is_its_definition(m, spread):
    from cchsal.ball_sampling import SampledBalls
    from cchsal.regional import sampled_regional_cch_saliency
    from cchsal.cch import quantize

    points, curvature = cloud(2000, seed=m)
    points[:30] = points[30:60]  # duplicates: other points at the center's place are neighbors
    r, k = 0.11, 23
    settings = settings_for(points, r, k, spread)
    got = sampled_regional_cch_saliency(points, curvature, settings=settings, neighbors=m, seed=5)
    want, details = sampled_regional(points, curvature, r, k, m, spread=spread, seed=5, details=True)
    # the levels and the histogram are integers: equal
    n = len(points)
    balls = SampledBalls(points, np.arange(n), r, settings.spread_radius, m, level_sizes(n, 5), seed=5)
    np.testing.assert_array_equal(balls.levels_in_center_order(), details["center_levels"])
    u = balls.histogram(quantize(curvature, k), k)
    np.testing.assert_array_equal(u + u.T, details["histogram"])
    if spread:
        np.testing.assert_array_equal(balls.spread_starts_in_center_order(), details["spread_starts"])
        with pytest.raises(RuntimeError, match="spread"):
            balls.spread_levels_in_center_order()
        balls.spread(details["information"], settings.sigma)
        np.testing.assert_array_equal(balls.spread_levels_in_center_order(), details["spread_levels"])
        # the bound holds for every ball, and the search reached coarser levels somewhere
        assert details["spread_sample_sizes"].max() <= m
        # the fixed point's bound covers every spread sample's total weight
        assert (1 + details["spread_sample_sizes"] * 2 ** details["spread_levels"]).max() <= spread_count_bound(
            level_sizes(n, 5), m
        )
        if m == 9:
            assert (details["spread_levels"] > details["spread_starts"]).any()
    # the sums: each term rounded once to 2^-s (s >= 30 here), a few ulps of float64 besides
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * want.max())


@pytest.mark.parametrize("m", [8, 40])
def test_spread_on_a_ball_wider_than_two_sigma_is_its_definition(m):
    # a spread ball of 3 sigma: the weights come from numpy's exp (no polynomial), and the
    # walk counts the ball with the ball test; the spread's level starts two below the level
    # for ceil(m / 4) on the spread's own ball, which is not the CCH ball here
    from cchsal.ball_sampling import SampledBalls

    points, _ = cloud(1200, seed=m)
    n, r, sigma = len(points), 0.08, 0.04
    spread_radius = 3 * sigma
    values = np.random.default_rng(m).random(n)
    balls = SampledBalls(points, np.arange(n), r, spread_radius, m, level_sizes(n, 0))
    got = balls.spread(values, sigma)
    levels = levels_twin(n)
    pairs = list(ball_pairs(points, spread_radius))
    start = np.maximum(sample(pairs, n, levels, (m + 3) // 4)[3] - 2, 0)
    i, j, d, level = sample(pairs, n, levels, m, start)
    np.testing.assert_array_equal(balls.spread_starts_in_center_order(), start)
    np.testing.assert_array_equal(balls.spread_levels_in_center_order(), level)
    g = np.exp(-d / (2 * sigma * sigma))
    weight = np.exp2(level)
    want = (values + weight * np.bincount(i, weights=g * values[j], minlength=n)) / (
        1 + weight * np.bincount(i, weights=g, minlength=n)
    )
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert np.bincount(i, minlength=n).max() <= m


def test_sampled_regional_with_every_ball_in_m_is_the_exact_one():
    from cchsal.regional import sampled_regional_cch_saliency

    points, curvature = cloud(1500)
    settings = settings_for(points, 0.1, 17, 0.5)
    exact = regional_cch_saliency(points, curvature, settings=settings)
    got = sampled_regional_cch_saliency(points, curvature, settings=settings, neighbors=4 * len(points))
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-12 * exact.max())


def test_sampled_regional_is_the_same_bits_on_any_threads_and_on_a_tile():
    import numba

    from cchsal.ball_sampling import SampledBalls
    from cchsal.regional import sampled_regional_cch_saliency
    from cchsal.cch import quantize
    from cchsal.regional import pair_information

    points, curvature = cloud(6000, seed=9)
    r, k, m = 0.08, 31, 40
    settings = settings_for(points, r, k, 0.5)
    before = numba.get_num_threads()
    results = []
    try:
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS), numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(threads)
            results.append(sampled_regional_cch_saliency(points, curvature, settings=settings, neighbors=m))
    finally:
        numba.set_num_threads(before)
    for other in results[1:]:
        np.testing.assert_array_equal(results[0], other)
    # a tile: the points within r of a box, in another order, with their input indices
    n = len(points)
    sizes = level_sizes(n, 0)
    bins = quantize(curvature, k)
    whole = SampledBalls(points, np.arange(n), r, r, m, sizes)
    u = whole.histogram(bins, k)
    table = pair_information(u + u.T)
    information = whole.information(bins, table)
    core = np.flatnonzero((points[:, 0] < 0.4) & (points[:, 1] > 0.3))
    near = np.flatnonzero((points[:, 0] < 0.4 + 2 * r) & (points[:, 1] > 0.3 - 2 * r))
    rows = np.random.default_rng(1).permutation(near)
    tile = SampledBalls(points[rows], rows, r, r, m, sizes, centers=np.flatnonzero(np.isin(rows, core)))
    centers = rows[tile.centers]
    np.testing.assert_array_equal(
        tile.histogram(bins[rows], k), SampledBalls(points, np.arange(n), r, r, m, sizes, centers=centers).histogram(bins, k)
    )
    np.testing.assert_array_equal(tile.information(bins[rows], table), information[centers])
    bound = float(np.abs(information).max())
    np.testing.assert_array_equal(
        tile.spread(information[rows], settings.sigma, bound), whole.spread(information, settings.sigma, bound)[centers]
    )


@pytest.mark.parametrize(("spread", "scheduler"), [(0.5, "sync"), (1.0, None), (0.0, "sync"), (0.5, "processes")])
def test_tiled_sampled_regional_is_the_same_bits(spread, scheduler):
    from cchsal.regional import sampled_regional_cch_saliency
    from cchsal.tiling import tiled_cch

    if scheduler == "processes":
        pytest.importorskip("distributed")
    points, curvature = cloud(5000, seed=4)
    settings = settings_for(points, 0.09, 29, spread)
    untiled = sampled_regional_cch_saliency(points, curvature, settings=settings, neighbors=48)
    workers = None if scheduler == "sync" else 2
    result = tiled_cch(points, curvature, radius=0.09, bins=29, spread=spread, neighbors=48, tiles=4, n_workers=workers,
                       scheduler=scheduler)  # fmt: skip
    np.testing.assert_array_equal(result.saliency, untiled)


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
@pytest.mark.parametrize("neighbors", ["auto", 64])
def test_the_sampled_default_finds_the_bumps_at_one_percent_noise(kind, neighbors):
    # the exact regional CCH puts >= 90 % of its top 10 % on the bumps (tests/test_regional.py);
    # the bar for the sampled default is 80 %. The balls here hold about 40 points:
    # "auto" reads them whole, 64 (16 for the information) samples them
    from cchsal import saliency

    assert bump_precision(kind, lambda points, faces: saliency(points, faces, neighbors=neighbors)) >= 0.8


@pytest.mark.parametrize("value", ["0", "-3", "2.5", "many"])
@pytest.mark.parametrize("command", ["saliency", "info"])
def test_cli_refuses_bad_neighbors_in_one_line(command, value, capsys, tmp_path):
    import cchsal.data
    from cchsal.cli import main

    argv = [command, str(cchsal.data.path("cow.obj")), "--neighbors", value]
    if command == "saliency":
        argv += ["-o", str(tmp_path / "o.npy")]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--neighbors: expected 'auto', 'all' or an integer >= 1; got '{value}'" in err[0]


def test_cli_neighbors_all_is_the_exact_default_and_info_reports_the_reads(capsys, tmp_path):
    import cchsal.data
    from cchsal.cli import main

    cow = str(cchsal.data.path("cow.obj"))
    assert main(["saliency", cow, "-o", str(tmp_path / "all.npy"), "--neighbors", "all", "--quiet"]) == 0
    assert main(["saliency", cow, "-o", str(tmp_path / "n8.npy"), "--neighbors", "8", "--quiet"]) == 0
    exact = cchsal.saliency(cow, neighbors="all")
    np.testing.assert_array_equal(np.load(tmp_path / "all.npy"), exact)
    np.testing.assert_array_equal(np.load(tmp_path / "n8.npy"), cchsal.saliency(cow, neighbors=8))
    assert main(["info", cow, "--neighbors", "8"]) == 0
    out = capsys.readouterr().out
    assert "reads       at most" in out and "(--neighbors 8: 2 and 8 per ball)" in out
    assert main(["info", cow, "--neighbors", "100000"]) == 0
    assert "every ball fits: the exact result" in capsys.readouterr().out


def test_a_run_says_which_share_of_its_balls_it_sampled(capsys, tmp_path):
    # "larger than every ball may simply mean exact: say so" (issue 21)
    import cchsal.data
    from cchsal.cli import main
    from cchsal.methods import cch_method

    cow = str(cchsal.data.path("cow.obj"))
    points, faces = cchsal.read(cow).points, cchsal.read(cow).faces
    whole = cch_method(points, faces, neighbors=100000)
    assert whole.sampled_share == 0.0
    np.testing.assert_allclose(whole.saliency, cch_method(points, faces, neighbors="all").saliency, rtol=0,
                               atol=1e-12 * whole.saliency.max())  # fmt: skip
    few = cch_method(points, faces, neighbors=8)
    # the cow's balls hold 1-149 points (cchsal info): with m = 2 nearly every ball is sampled
    assert 0.9 < few.sampled_share <= 1.0
    assert cch_method(points, faces, neighbors="all").sampled_share is None
    assert main(["saliency", cow, "-o", str(tmp_path / "s.npy"), "--neighbors", "100000"]) == 0
    assert "every ball was read whole" in capsys.readouterr().out
    assert main(["saliency", cow, "-o", str(tmp_path / "s.npy"), "--neighbors", "8"]) == 0
    assert f"sampled    {few.sampled_share:.1%} of the balls" in capsys.readouterr().out

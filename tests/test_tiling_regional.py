"""The tiled regional CCH (the default method) against the untiled one; the cross-tile pairs."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cchsal.cch import cch_histogram, cch_paper_saliency, histogram_totals, kept_counts, self_saliency_sums
from cchsal.neighbors import build_grid
from cchsal.regional import regional_cch_saliency
from cchsal.settings import CCHSettings
from cchsal.tiling import PointSource, engine, tasks, tiled_cch
from cchsal.tiling.cross import cross_saliency_sums
from cchsal.tiling.layout import plan_layout

RADIUS = 0.06


def sheet_with_blob(seed=11, n_sheet=7000, n_blob=3000):
    """A wavy 3 x 1 sheet with a dense blob on a tile boundary and exact duplicates."""
    rng = np.random.default_rng(seed)
    sheet = np.column_stack([rng.random(n_sheet) * 3, rng.random(n_sheet), np.zeros(n_sheet)])
    sheet[:, 2] = 0.02 * np.sin(4 * sheet[:, 0]) + 0.003 * rng.normal(size=n_sheet)
    blob = rng.normal(loc=(1.5, 0.5, 0.0), scale=(0.06, 0.06, 0.01), size=(n_blob, 3))
    points = np.concatenate([sheet, blob])
    points[:300] = points[300:600]
    curvature = np.sin(7 * points[:, 0]) * np.cos(5 * points[:, 1]) + 0.01 * rng.standard_cauchy(len(points))
    order = rng.permutation(len(points))
    return points[order], curvature[order]


@pytest.fixture(scope="module")
def sheet():
    points, curvature = sheet_with_blob()
    histogram, _ = cch_histogram(points, curvature, radius=RADIUS)
    return points, curvature, histogram


@pytest.mark.parametrize(
    "tiles, split, spread",
    [(1, "balanced", 0.5), (2, "grid", 0.5), (6, "balanced", 0.5), (7, "grid", 0.5), (6, "balanced", 0.0), (5, "grid", 1.0)],
)
def test_tiled_regional_equals_untiled(sheet, tiles, split, spread):
    points, curvature, histogram = sheet
    expected = regional_cch_saliency(points, curvature, radius=RADIUS, spread=spread)
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=tiles, split=split, spread=spread, scheduler="sync",
                       neighbors="all")
    assert result.method == "cch" and np.array_equal(result.histogram, histogram)
    # fixed-point integer sums with the whole cloud's bounds: bit for bit
    assert np.array_equal(result.saliency, expected)


def test_tiled_regional_clipped_and_radius_fraction(sheet):
    points, curvature, _ = sheet
    expected = regional_cch_saliency(points, curvature, quantization="clipped")  # default radius: 4 %
    result = tiled_cch(points, curvature, radius_fraction=0.04, quantization="clipped", tiles=4, scheduler="sync",
                       neighbors="all")
    assert np.array_equal(result.saliency, expected)
    with pytest.raises(ValueError, match="radius or radius_fraction, not both"):
        tiled_cch(points, curvature, radius=0.1, radius_fraction=0.04, scheduler="sync")
    with pytest.raises(ValueError, match="spread must be a finite number >= 0"):
        tiled_cch(points, curvature, spread=-1.0, scheduler="sync")
    with pytest.raises(ValueError, match="method must be one of"):
        tiled_cch(points, curvature, method="lee", scheduler="sync")


def test_paper_method_still_bit_identical(sheet):
    points, curvature, histogram = sheet
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=6, scheduler="sync", method="cch-paper")
    assert np.array_equal(result.histogram, histogram)
    assert np.array_equal(result.saliency, cch_paper_saliency(points, curvature, radius=RADIUS))


def test_each_cross_tile_pair_is_visited_once(sheet, tmp_path):
    """Brute force: the pairs the tiles visit across their boundaries are every such pair, once."""
    points, curvature, _ = sheet
    source = PointSource(points)
    scan = engine._scan(source, None, 4_000, None)
    layout = plan_layout(6, len(points), 1, scan.lo, scan.hi, scan.sample, RADIUS * (1 + 1e-6), "balanced")
    counts = tasks.write_tiles(source, layout, str(tmp_path), 4_000)
    owner = layout.core_tiles(points)
    visited = []
    for tile in range(layout.n_tiles):
        task = tasks.TileTask(
            tile=tile, work=str(tmp_path), rectangle=layout.rectangle(tile), axes=layout.axes,
            n_core=int(counts[tile, 0]), n_halo=int(counts[tile, 1]), settings=CCHSettings(radius=RADIUS, bins=1),
            curvature_path="", threads=None,
        )
        core, core_index = task.load(with_halo=False)
        halo, halo_index = task.load_halo()
        upper = task.upper_halo()
        assert (owner[halo_index[upper]] > tile).all() and (owner[core_index] == tile).all()
        # what the tile visits: its core points against its upper halo (cKDTree as the truth)
        for i, near in enumerate(cKDTree(halo[upper]).query_ball_point(core, RADIUS)):
            visited.extend((core_index[i], halo_index[upper][j]) for j in near)
    visited = np.array(visited)
    pairs = cKDTree(points).query_pairs(RADIUS, output_type="ndarray")
    pairs = pairs[owner[pairs[:, 0]] != owner[pairs[:, 1]]]
    lower = np.where((owner[pairs[:, 0]] < owner[pairs[:, 1]])[:, None], pairs, pairs[:, ::-1])
    assert len(visited) == len(lower) > 1000  # each cross pair once, by the lower tile
    key = lambda p: np.sort(p[:, 0] * len(points) + p[:, 1])  # noqa: E731
    assert np.array_equal(key(visited), key(lower))


def test_cross_saliency_sums_against_brute_force():
    rng = np.random.default_rng(5)
    a, b = rng.random((400, 3)), rng.random((500, 3)) + [0.8, 0, 0]
    bins_a, bins_b = rng.integers(0, 6, 400), rng.integers(0, 6, 500)
    histogram = rng.integers(0, 40, (6, 6))
    histogram = histogram + histogram.T
    kept = kept_counts(histogram)
    total, nnz = histogram_totals(histogram)
    assert np.array_equal(kept, np.where((histogram > 0) & (histogram <= total // nnz), histogram, 0))
    ck, ch, nk, nh = cross_saliency_sums(a, bins_a, build_grid(b, 0.3), bins_b, kept)
    inside = ((a[:, None] - b[None]) ** 2).sum(-1) <= 0.09
    terms = np.where(inside, kept[bins_a[:, None], bins_b[None, :]], 0)
    assert np.array_equal(ch, terms.sum(1)) and np.array_equal(nh, terms.sum(0))
    assert np.array_equal(ck, (terms > 0).sum(1)) and np.array_equal(nk, (terms > 0).sum(0))
    # with the self-join sums of each side, the sums of the union
    union = np.concatenate([a, b])
    union_bins = np.concatenate([bins_a, bins_b])
    k_all, h_all = self_saliency_sums(build_grid(union, 0.3), union_bins, histogram)
    k_a, h_a = self_saliency_sums(build_grid(a, 0.3), bins_a, histogram)
    assert np.array_equal(k_all[:400], k_a + ck) and np.array_equal(h_all[:400], h_a + ch)


def test_tiled_default_is_the_in_memory_default(sheet):
    # tiled_cch's default neighbors is the cch method's ("auto": sampled balls), as
    # cchsal.saliency and `cchsal saliency --tiles`: the same bits for the same curvature
    import cchsal

    points, curvature, _ = sheet
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=5, scheduler="sync")
    np.testing.assert_array_equal(result.saliency, cchsal.saliency(points, curvature=curvature, radius=RADIUS))
    exact = regional_cch_saliency(points, curvature, radius=RADIUS)
    assert not np.array_equal(result.saliency, exact)  # these balls are sampled: not the exact walk
    with pytest.raises(ValueError, match="neighbors"):
        tiled_cch(points, curvature, radius=RADIUS, method="cch-paper", neighbors="auto", scheduler="sync")

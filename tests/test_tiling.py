"""Tiled, out-of-core CCH against the single-machine kernels on the same input.

The truth here is :func:`cchsal.cch.cch_paper_saliency` / :func:`cch_histogram` (themselves tested
against a brute-force O(N^2) twin in test_cch.py), ``np.percentile`` and
:func:`cchsal.curvature.gaussian_curvature` run untiled; the halo invariant is checked
by brute force.
"""

import os

import numba
import numpy as np
import pytest

from cchsal import _optional, tiling
from cchsal.tiling import engine, executors, selection, tasks
from cchsal.tiling.layout import plan_layout
from cchsal.cch import cch_histogram, cch_paper_saliency
from cchsal.regional import regional_cch_saliency
from cchsal.settings import CCHSettings
from cchsal.curvature import gaussian_curvature
from cchsal.errors import InputError
from cchsal.tiling import (
    exact_percentiles,
    quantize_with_bounds,
    saliency_file,
    tiled_cch,
    tiled_cch_saliency,
)

RADIUS = 0.03


def uneven_cloud(rng, n_background=30_000, n_cluster=20_000):
    """A 4 x 1 sheet with a hole at 1.6 < x < 2.4, a dense blob and exact duplicates."""
    sheet = np.column_stack([rng.random(n_background * 2) * 4, rng.random(n_background * 2), np.zeros(n_background * 2)])
    sheet = sheet[(sheet[:, 0] < 1.6) | (sheet[:, 0] > 2.4)][:n_background]
    sheet[:, 2] = 0.01 * np.sin(5 * sheet[:, 0]) + 0.002 * rng.normal(size=len(sheet))
    blob = rng.normal(loc=(0.5, 0.5, 0.0), scale=(0.05, 0.05, 0.01), size=(n_cluster, 3))
    points = np.concatenate([sheet, blob])
    points[:500] = points[500:1000]  # duplicates, which tie in every distance
    curvature = np.sin(9 * points[:, 0]) * np.cos(7 * points[:, 1]) + 0.3 * rng.standard_cauchy(len(points)) * 0.01
    order = rng.permutation(len(points))
    return points[order], curvature[order]


@pytest.fixture(scope="module")
def cloud():
    points, curvature = uneven_cloud(np.random.default_rng(7))
    histogram, _ = cch_histogram(points, curvature, radius=RADIUS)
    saliency = cch_paper_saliency(points, curvature, radius=RADIUS)
    return points, curvature, histogram, saliency


def assert_same(result, histogram, saliency):
    assert result.histogram.dtype == np.int64
    assert np.array_equal(result.histogram, histogram)
    assert np.array_equal(result.saliency, saliency)  # eq. 5 from integer sums, rounded once


@pytest.mark.parametrize("tiles", [1, 2, 7, "auto"])
@pytest.mark.parametrize("split", ["balanced", "grid"])
def test_tiled_equals_untiled(cloud, tiles, split):
    points, curvature, histogram, saliency = cloud
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=tiles, split=split, scheduler="sync", method="cch-paper")
    assert_same(result, histogram, saliency)
    assert result.tile_points[:, 0].sum() == len(points)
    assert result.n_tiles == (1 if tiles == "auto" else tiles)
    np.testing.assert_array_equal(result.curvature, curvature)


def test_grid_split_has_empty_tiles(cloud):
    points, curvature, histogram, saliency = cloud
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=7, split="grid", scheduler="sync", method="cch-paper", chunk_size=9_999)
    assert (result.tile_points[:, 0] == 0).any()  # the tile inside the hole
    assert_same(result, histogram, saliency)


def test_balanced_split_evens_the_pair_counts(cloud, tmp_path):
    from scipy.spatial import cKDTree

    from cchsal.tiling.layout import pair_weights

    points = cloud[0]
    # the truth: every point's neighbor count in the whole cloud (what its pairs cost)
    pairs = cKDTree(points).query_ball_point(points, RADIUS, return_length=True)
    source = tiling.PointSource(points)
    scan = engine._scan(source, None, 20_000, None)
    sample, weights = pair_weights(scan.sample, RADIUS)
    assert len(sample) == len(points) and np.array_equal(weights, pairs)  # 50k points: the sample is the cloud
    load = {}
    for split, w in (("balanced", weights), ("points", None), ("grid", None)):
        layout = plan_layout(4, len(points), 1, scan.lo, scan.hi, sample, RADIUS, "grid" if split == "grid" else "balanced", w)
        owner = layout.core_tiles(points)
        load[split] = np.bincount(owner, weights=pairs, minlength=4)
        if split == "points":
            assert np.bincount(owner, minlength=4).max() < 1.05 * len(points) / 4  # equal point counts
    mean = pairs.sum() / 4
    assert load["balanced"].max() < 1.1 * mean < load["points"].max() < load["grid"].max()
    # a larger sample is strided down to at most 50k points: here one copy of each point
    sub, sub_weights = pair_weights(np.repeat(points, 3, axis=0), RADIUS)
    assert np.array_equal(sub, points) and np.array_equal(sub_weights, pairs)


def test_clipped_quantization_exact_percentiles(cloud):
    points, curvature, _, _ = cloud
    histogram, _ = cch_histogram(points, curvature, radius=RADIUS, quantization="clipped")
    saliency = cch_paper_saliency(points, curvature, radius=RADIUS, quantization="clipped")
    result = tiled_cch(points, curvature, radius=RADIUS, quantization="clipped", tiles=3, scheduler="sync", method="cch-paper")
    assert_same(result, histogram, saliency)
    assert result.bounds == tuple(float(v) for v in np.percentile(curvature, [1.0, 99.0]))


def test_clipped_through_the_streaming_selection(cloud, monkeypatch):
    # force the out-of-core rounds: tiny buckets, tiny in-memory limit
    monkeypatch.setattr(selection, "_SELECT_COLLECT", 50)
    monkeypatch.setattr(selection, "_SELECT_BUCKETS", 8)
    points, curvature, _, _ = cloud
    clip = (2.5, 97.0)
    histogram, _ = cch_histogram(points, curvature, radius=RADIUS, quantization="clipped", clip_percentiles=clip)
    result = tiled_cch(
        points, curvature, radius=RADIUS, quantization="clipped", clip_percentiles=clip, tiles=2,
        scheduler="sync", method="cch-paper", chunk_size=7_000,
    )
    assert np.array_equal(result.histogram, histogram)
    assert result.bounds == tuple(float(v) for v in np.percentile(curvature, clip))


@pytest.mark.parametrize("kind", ["normal", "cauchy", "ties", "constant_block", "tiny"])
def test_exact_percentiles_bit_identical_to_numpy(kind, monkeypatch):
    rng = np.random.default_rng(3)
    n = 20_011
    values = {
        "normal": rng.normal(size=n),
        "cauchy": rng.standard_cauchy(n) * 1e6,
        "ties": rng.integers(0, 7, n).astype(float),
        "constant_block": np.concatenate([np.zeros(n - 40), rng.normal(size=40)]),
        "tiny": 1.0 + np.arange(n) * np.spacing(1.0),  # neighboring floats only
    }[kind]
    percentiles = [0, 0.1, 1, 2.5, 33.3, 50, 97, 99, 99.99, 100]
    expected = [float(v) for v in np.percentile(values, percentiles)]
    assert exact_percentiles(values, percentiles) == expected  # in-core path
    monkeypatch.setattr(selection, "_SELECT_COLLECT", 37)
    monkeypatch.setattr(selection, "_SELECT_BUCKETS", 16)
    assert exact_percentiles(values, percentiles, chunk_size=1_234) == expected  # streaming rounds


def test_selection_passes_are_few(monkeypatch):
    monkeypatch.setattr(selection, "_SELECT_COLLECT", 0)  # never collect: refine to single keys
    values = np.random.default_rng(4).standard_cauchy(5_000) * 1e-300  # subnormals to huge
    passes = []

    def run(fn, items, **kwargs):
        passes.append(fn.__name__)
        return [fn(item, **kwargs) for item in items]

    got = selection.percentiles_by_selection(
        selection.ValueReader(array=values), len(values), np.array([1.0, 50.0, 99.0]), values.min(), values.max(),
        selection.chunk_ranges(len(values), 999), run,
    )
    assert got == [float(v) for v in np.percentile(values, [1.0, 50.0, 99.0])]
    assert passes.count("_select_count") <= 4  # 16 bits of the 64-bit keys per pass


def test_linear_interpolation_matches_numpy_for_many_sizes():
    rng = np.random.default_rng(5)
    for n in [1, 2, 3, 10, 101, 1000, 4097]:
        values = np.sort(rng.normal(size=n))
        p = rng.random(50) * 100
        got = selection._numpy_linear_percentile(n, p, values.__getitem__)
        assert got == [float(v) for v in np.percentile(values, p)]


def test_quantize_with_bounds_matches_quantize():
    from cchsal.cch import quantize

    g = np.random.default_rng(1).normal(size=10_000)
    for bins in (1, 7, 1024):
        expected = quantize(g, bins)
        parts = [quantize_with_bounds(part, bins, g.min(), g.max()) for part in np.array_split(g, 9)]
        assert np.array_equal(np.concatenate(parts), expected)
    assert (quantize_with_bounds(g, 5, 1.0, 1.0) == 0).all()


def brute_force_tile(core, core_bins, halo, halo_bins, radius, bins, histogram=None):
    """Ordered pairs (core i, any j) within radius, and eq. 5 at the core points, over all pairs."""
    from cchsal.cch import inverted_pmf

    everything = np.concatenate([core, halo])
    every_bin = np.concatenate([core_bins, halo_bins])
    d2 = ((core[:, None, :] - everything[None, :, :]) ** 2).sum(-1)
    i, j = np.nonzero(d2 <= radius * radius)
    h = np.zeros((bins, bins), np.int64)
    np.add.at(h, (core_bins[i], every_bin[j]), 1)
    if histogram is None:
        return h
    pbar = inverted_pmf(histogram)
    s = np.zeros(len(core))
    np.add.at(s, i, pbar[core_bins[i], every_bin[j]])
    return h, s


@pytest.mark.parametrize("packed", [True, False])
def test_tile_kernels_against_brute_force(packed, monkeypatch):
    from cchsal import cch

    if not packed:
        monkeypatch.setattr(cch, "_PACK_LIMIT", 1.0)  # force the unpacked branch
    rng = np.random.default_rng(13)
    points = rng.random((900, 3)) * (2, 1, 0.3)
    points[:20] = points[20:40]  # duplicates
    bins = 9
    point_bins = rng.integers(0, bins, len(points))
    radius = 0.15
    core_mask = points[:, 0] < 0.8
    halo_mask = ~core_mask & (points[:, 0] < 0.8 + radius)
    core, halo = points[core_mask], points[halo_mask]
    core_bins, halo_bins = point_bins[core_mask], point_bins[halo_mask]
    expected = brute_force_tile(core, core_bins, halo, halo_bins, radius, bins)
    border = np.flatnonzero(core[:, 0] >= 0.8 - radius * 1.001)
    for rows in (None, border):
        h = tiling.tile_histogram(core, core_bins, halo, halo_bins, radius, bins, border=rows)
        assert h.dtype == np.int64 and np.array_equal(h, expected)
    # a global H of the whole cloud, then eq. 5 at the tile's core points
    global_h = brute_force_tile(points, point_bins, np.zeros((0, 3)), np.zeros(0, int), radius, bins)
    _, s_expected = brute_force_tile(core, core_bins, halo, halo_bins, radius, bins, global_h)
    for rows in (None, border):
        s = tiling.tile_saliency(core, core_bins, halo, halo_bins, radius, global_h, border=rows)
        np.testing.assert_allclose(s, s_expected, rtol=1e-12, atol=1e-15)
    assert np.array_equal(tiling.tile_histogram(core, core_bins, core[:0], halo_bins[:0], radius, bins),
                          brute_force_tile(core, core_bins, core[:0], halo_bins[:0], radius, bins))


def test_every_neighbor_of_a_core_point_is_in_its_tile():
    rng = np.random.default_rng(11)
    points = rng.random((3000, 3)) * (3, 2, 0.2)
    radius = 0.17
    source = tiling.PointSource(points)
    scan = engine._scan(source, None, 1000, None)
    layout = plan_layout(7, len(points), 1, scan.lo, scan.hi, scan.sample, radius * (1 + 1e-6), "balanced")
    import tempfile

    with tempfile.TemporaryDirectory() as work:
        counts = tasks.write_tiles(source, layout, work, 700)
        core_owner = np.full(len(points), -1)
        d2 = ((points[:, None] - points[None]) ** 2).sum(-1)
        for tile in range(layout.n_tiles):
            task = tasks.TileTask(tile, work, layout.rectangle(tile), layout.axes, 0, 0, CCHSettings(radius=radius, bins=1), "", None)
            core, core_index = task.load(with_halo=False)
            _, index = task.load()
            assert counts[tile, 0] == len(core_index) and counts[tile].sum() == len(index)
            np.testing.assert_array_equal(core, points[core_index])
            assert (core_owner[core_index] == -1).all()
            core_owner[core_index] = tile
            needed = np.flatnonzero((d2[core_index] <= radius * radius).any(axis=0))
            assert np.isin(needed, index).all()
        assert (core_owner >= 0).all()


# ------------------------------------------------------------------------------ curvature


@pytest.fixture(scope="module")
def bunny_cloud():
    import cchsal.data
    from cchsal.io import read
    from cchsal.synthetic import sample_surface

    mesh = read(cchsal.data.path("stanford-bunny.obj"))
    return sample_surface(mesh.points, mesh.faces, 20_000, rng=4)


def test_auto_curvature_matches_untiled(bunny_cloud):
    points = bunny_cloud
    curvature = gaussian_curvature(points)
    histogram, _ = cch_histogram(points, curvature)
    result = tiled_cch(points, "auto", tiles=3, scheduler="sync", method="cch-paper")
    np.testing.assert_allclose(result.curvature, curvature, rtol=1e-9, atol=1e-9 * np.abs(curvature).max())
    # the fits see the same neighbors in the same order, so the values agree exactly here
    assert np.array_equal(result.histogram, histogram)
    np.testing.assert_allclose(result.saliency, cch_paper_saliency(points, curvature), rtol=1e-12)


def test_curvature_of_outliers_found_beyond_the_halo():
    rng = np.random.default_rng(2)
    sheet = np.column_stack([rng.random(3000), rng.random(3000), 0.02 * np.sin(6 * rng.random(3000))])
    outliers = np.array([0.5, 0.5, 20.0]) + 0.01 * rng.normal(size=(5, 3))
    points = np.concatenate([sheet, outliers])
    expected = gaussian_curvature(points)
    result = tiled_cch(points, "auto", radius=0.05, tiles=2, split="grid", scheduler="sync", method="cch-paper", chunk_size=1_000)
    assert result.curvature_global_refits >= 5
    assert result.curvature_refits >= result.curvature_global_refits
    np.testing.assert_allclose(result.curvature, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_curvature_k_nearest_mode_when_most_points_are_duplicated():
    from cchsal.curvature import auto_radius

    rng = np.random.default_rng(2)
    u = rng.random((500, 2))
    surface = np.column_stack([u, 0.1 * np.sin(4 * u[:, 0]) * np.cos(3 * u[:, 1])])
    points = np.repeat(surface, 10, axis=0)[rng.permutation(5000)]
    assert auto_radius(points) is None  # spacing 0: the default is the k-nearest fit
    expected = gaussian_curvature(points)
    result = tiled_cch(points, "auto", radius=0.1, tiles=3, scheduler="sync", method="cch-paper", chunk_size=1_000)
    # the sums run in another grid order here, so the values agree to rounding only
    np.testing.assert_allclose(result.curvature, expected, rtol=1e-6, atol=1e-8 * np.abs(expected).max())


# ------------------------------------------------------------------------------ Dask


def test_two_worker_local_cluster(cloud, capsys):
    distributed = pytest.importorskip("distributed")
    points, curvature, histogram, saliency = cloud
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
    ) as cluster, distributed.Client(cluster) as client:
        result = tiled_cch(points, curvature, radius=RADIUS, tiles="auto", scheduler=client, progress=True, method="cch-paper")
        assert result.n_workers == 2
        assert result.n_tiles % 2 == 0  # auto: a multiple of the workers
        assert_same(result, histogram, saliency)
        threads = executors.DaskExecutor(client, None, False).threads
        # the two task threads share the host: the same numba threads each, together no
        # more than the machine's cores (and at least one each)
        assert len(threads) == 2 and len(set(threads.values())) == 1
        assert min(threads.values()) >= 1 and sum(threads.values()) <= max(2, __import__("os").cpu_count() or 1)
    assert "100% Completed" in capsys.readouterr().out


def test_own_local_cluster_of_processes():
    import socket

    pytest.importorskip("distributed")
    rng = np.random.default_rng(8)
    points, curvature = rng.random((4000, 3)), rng.normal(size=4000)
    # with Dask's default port taken (another cluster on this machine), the cluster must
    # neither warn (an error here) nor fail
    with socket.socket() as held:
        try:
            held.bind(("", 8787))
            held.listen()
        except OSError:
            pass  # someone holds it already, which is the case under test too
        result = tiled_cch(points, curvature, radius=0.1, tiles=2, n_workers=2, method="cch-paper", scheduler="processes")
    assert result.n_workers == 2 and "cluster_start" in result.timings
    assert np.array_equal(result.histogram, cch_histogram(points, curvature, radius=0.1)[0])
    np.testing.assert_allclose(result.saliency, cch_paper_saliency(points, curvature, radius=0.1), rtol=1e-12)


def test_missing_dask_is_a_clear_import_error(monkeypatch):
    def missing(module, feature):
        raise ImportError(f"{feature} needs the optional package {module!r}; install it with: pip install 'cchsal[dask]'")

    monkeypatch.setattr(_optional, "require", missing)
    with pytest.raises(ImportError, match=r"cchsal\[dask\]"):
        tiled_cch(np.random.default_rng(0).random((10, 3)), np.zeros(10), radius=0.5, scheduler="processes")
    # the local default runs the tiles in threads here: no Dask needed
    points, curvature = np.random.default_rng(0).random((2000, 3)), np.random.default_rng(1).normal(size=2000)
    result = tiled_cch(points, curvature, radius=0.2, tiles=2, n_workers=2, neighbors="all")
    assert np.array_equal(result.saliency, regional_cch_saliency(points, curvature, radius=0.2))


def test_thread_executor_runs_tasks_at_once_on_their_share_of_the_cores():
    import threading

    import numba

    executor = executors.ThreadExecutor(2)
    barrier = threading.Barrier(2, timeout=30)  # broken unless both tasks run at the same time

    def task(item):
        executors.set_threads(executor.threads)
        barrier.wait()
        return threading.get_ident(), numba.get_num_threads(), item

    try:
        results = executor.map(task, [10, 11])
        assert [r[2] for r in results] == [10, 11] and results[0][0] != results[1][0]
        assert {r[1] for r in results} == {max(1, min(numba.config.NUMBA_NUM_THREADS, len(os.sched_getaffinity(0)) // 2))}
        assert executor.sum(lambda i: np.full((2, 2), i, dtype=np.int64), [1, 2, 3]).tolist() == [[6, 6], [6, 6]]
        with pytest.raises(ZeroDivisionError):
            executor.map(lambda i: 1 // i, [1, 0])
    finally:
        executor.close()


def test_thread_executor_sum_drops_each_part_once_added():
    """The partial histograms (k x k int64, 76 MB each at 10^8 points) were all held until the
    last tile ended: 56 tiles, 4 GB of the run's peak RSS. Task 2 waits for part 0 to be gone."""
    import threading
    import weakref

    executor = executors.ThreadExecutor(1)
    parts = {}
    freed = {}

    def task(i):
        if i >= 2:
            gone = threading.Event()
            for _ in range(2000):  # up to 20 s: the driver adds a part within its 0.1 s poll
                if parts[i - 2]() is None:
                    gone.set()
                    break
                threading.Event().wait(0.01)
            freed[i] = gone.is_set()
        part = np.full((3, 3), i, dtype=np.int64)
        parts[i] = weakref.ref(part)
        return part

    try:
        total = executor.sum(task, range(4))
    finally:
        executor.close()
    assert total.tolist() == [[6] * 3] * 3
    assert freed == {2: True, 3: True}


def test_the_scan_keeps_no_chunk_alive():
    """The scan's samples were strided views of the chunks: every chunk stayed in memory until
    the end of the scan (2.4 GB of a 10^8-point LAZ's chunks)."""
    import weakref

    points = np.random.default_rng(2).random((10_000, 3))
    alive = []

    class Source:
        n = len(points)

        def chunks(self, size):
            refs = []
            for start in range(0, self.n, size):
                block = points[start : start + size].copy()
                refs.append(weakref.ref(block))
                yield start, block
                del block  # the scan's loop still holds this chunk: the earlier ones must be gone
                alive.append(sum(ref() is not None for ref in refs[:-1]))

    scan = engine._scan(Source(), None, 1_000, None, 7)
    assert max(alive) == 0  # each chunk freed once the next is read
    assert np.array_equal(scan.sample, points) and np.array_equal(scan.spacing_sample, points[::7])


def test_read_at_is_fancy_indexing_chunk_by_chunk(tmp_path):
    rng = np.random.default_rng(4)
    values = rng.normal(size=1000)
    path = tmp_path / "values.npy"
    np.save(path, values)
    for chunk in (1, 7, 1000, 1 << 20):
        for index in (rng.integers(0, 1000, 300), np.array([999, 0, 0, 999]), np.zeros(0, dtype=np.int64), np.arange(1000)):
            assert np.array_equal(tasks.read_at(path, index, chunk=chunk), values[index])
    np.save(path, values.astype(np.float32))
    with pytest.raises(ValueError, match="not a float64 array"):
        tasks.read_at(path, np.array([1]))


def test_a_cancelled_curvature_task_stops_at_its_next_fit_task(tmp_path, monkeypatch):
    """An interrupted tiled run stops a tile's default curvature (the quadric fits of its
    core, in run_tasks) at the next task: nothing is written for the tile. Without the
    cancel event the same tile runs every one of its tasks."""
    import threading

    from cchsal import curvature as curvature_module
    from cchsal._threads import run_cancellable
    from cchsal.tiling.tile_curvature import curvature_task

    rng = np.random.default_rng(8)
    points = rng.normal(size=(40_000, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    source = tiling.PointSource(points)
    scan = engine._scan(source, None, 10_000, None)
    layout = plan_layout(1, len(points), 1, scan.lo, scan.hi, scan.sample, 0.1, "balanced")
    counts = tasks.write_tiles(source, layout, str(tmp_path), 10_000)
    fit = tasks.TileCurvature(mode="radius", size=0.05, refit_neighbors=10, centroid=(0.0, 0.0, 0.0), anchor=(20.0, -1.0, -1.0))
    task = tasks.TileTask(
        tile=0, work=str(tmp_path), rectangle=layout.rectangle(0), axes=layout.axes, n_core=int(counts[0, 0]),
        n_halo=int(counts[0, 1]), settings=CCHSettings(radius=0.1, bins=4), curvature_path="", threads=None,
        halo_width=0.1, curvature=fit,
    )  # fmt: skip
    kernel = curvature_module._quadric_ball
    calls = []
    cancel = threading.Event()

    def counted(*arguments):
        calls.append(arguments[0])
        cancel.set()
        kernel(*arguments)

    monkeypatch.setattr(curvature_module, "_quadric_ball", counted)
    with pytest.raises(KeyboardInterrupt, match="cancelled"):
        run_cancellable(cancel, curvature_task, task)
    assert not os.path.exists(tasks.tile_paths(str(tmp_path), 0)["curvature"])
    stopped = len(calls)
    calls.clear()
    run_cancellable(threading.Event(), curvature_task, task)
    assert os.path.exists(tasks.tile_paths(str(tmp_path), 0)["curvature"])
    assert stopped <= numba.get_num_threads() < len(calls)  # the tasks under way, of all of them


def test_default_local_run_is_threads_and_bit_identical(cloud):
    points, curvature, histogram, saliency = cloud
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=4, n_workers=2, method="cch-paper")
    assert result.n_workers == 2 and "cluster_start" not in result.timings
    assert_same(result, histogram, saliency)


# ------------------------------------------------------------------------------ files


def write_las(path, points, rng, *, point_format=3, extra=None):
    laspy = pytest.importorskip("laspy")
    header = laspy.LasHeader(point_format=point_format, version="1.4" if point_format >= 6 else "1.2")
    header.scales = [1e-5] * 3
    header.offsets = [100.0, 200.0, 0.0]
    if extra:
        header.add_extra_dim(laspy.ExtraBytesParams(name=extra, type=np.float32))
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0] + 100, points[:, 1] + 200, points[:, 2]
    n = len(points)
    las.intensity = rng.integers(0, 65535, n)
    las.classification = rng.integers(0, 20, n)
    las.return_number = rng.integers(1, 4, n)
    las.number_of_returns = np.maximum(las.return_number, rng.integers(1, 5, n))
    las.gps_time = rng.random(n) * 1e5
    if "red" in las.point_format.dimension_names:
        las.red, las.green, las.blue = rng.integers(0, 65535, (3, n))
    if extra:
        las[extra] = rng.random(n).astype(np.float32)
    las.write(path)
    return laspy.read(path)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_chunked_las_round_trip_keeps_every_point_and_dimension(tmp_path, suffix):
    laspy = pytest.importorskip("laspy")
    from cchsal.io import read

    rng = np.random.default_rng(9)
    points, curvature = uneven_cloud(rng, 12_000, 8_000)
    original = write_las(tmp_path / f"in{suffix}", points, rng)
    file_points = read(tmp_path / f"in{suffix}").points
    expected = cch_paper_saliency(file_points, curvature, radius=RADIUS)
    out = tmp_path / f"out{suffix}"
    result = saliency_file(
        tmp_path / f"in{suffix}", out, curvature=curvature, radius=RADIUS, tiles=3, scheduler="sync", method="cch-paper", chunk_size=3_001
    )
    assert result.saliency is None and result.n_points == len(points)
    back = laspy.read(out)
    assert len(back.points) == len(points) == back.header.point_count
    for name in original.point_format.dimension_names:
        assert np.array_equal(np.asarray(back[name]), np.asarray(original[name])), name
    assert back["saliency"].dtype == np.float32
    assert np.array_equal(np.asarray(back["saliency"]), expected.astype(np.float32))
    assert back.header.version == original.header.version and back.header.point_format.id == 3
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".") or p.name.startswith("cchsal-tiles")]
    # written through cchsal.io's LAS writer: compressed by the target's suffix, a plain open's mode
    assert back.header.are_points_compressed == (suffix == ".laz")
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_las_with_a_saliency_dimension_is_overwritten_and_auto_curvature(tmp_path):
    laspy = pytest.importorskip("laspy")
    from cchsal.io import read

    rng = np.random.default_rng(10)
    points = rng.random((3000, 3)) * (1, 1, 0.05)
    write_las(tmp_path / "in.las", points, rng, point_format=6, extra="saliency")
    file_points = read(tmp_path / "in.las").points
    expected = cch_paper_saliency(file_points, gaussian_curvature(file_points))
    saliency_file(tmp_path / "in.las", tmp_path / "out.las", tiles=2, scheduler="sync", method="cch-paper", chunk_size=1_000)
    back = laspy.read(tmp_path / "out.las")
    assert list(back.point_format.extra_dimension_names) == ["saliency"]
    np.testing.assert_allclose(np.asarray(back["saliency"]), expected.astype(np.float32), rtol=1e-6)


def test_memory_mapped_npy_and_ply_sources(tmp_path):
    laspy = pytest.importorskip("laspy")
    from cchsal.io import write_ply

    rng = np.random.default_rng(12)
    points, curvature = uneven_cloud(rng, 6_000, 4_000)
    expected = cch_paper_saliency(points, curvature, radius=RADIUS)
    np.save(tmp_path / "points.npy", points)
    write_ply(tmp_path / "points.ply", points)
    for name in ("points.npy", "points.ply"):
        source = tiling.PointSource(tmp_path / name)
        assert source.kind == "mmap"
        saliency_file(tmp_path / name, tmp_path / "s.npy", curvature=curvature, radius=RADIUS, tiles=2, scheduler="sync", method="cch-paper")
        np.testing.assert_allclose(np.load(tmp_path / "s.npy"), expected, rtol=1e-12)
    np.save(tmp_path / "curvature.npy", curvature)
    saliency_file(
        tmp_path / "points.npy", tmp_path / "out.laz", curvature=tmp_path / "curvature.npy", radius=RADIUS,
        tiles=2, scheduler="sync", method="cch-paper",
    )
    back = laspy.read(tmp_path / "out.laz")
    np.testing.assert_allclose(np.column_stack([back.x, back.y, back.z]), points, atol=1e-6)
    assert np.array_equal(np.asarray(back["saliency"]), expected.astype(np.float32))


def test_out_array_and_convenience_wrapper(cloud):
    points, curvature, _, saliency = cloud
    out = np.empty(len(points))
    result = tiled_cch(points, curvature, radius=RADIUS, tiles=2, scheduler="sync", method="cch-paper", out=out)
    assert result.saliency is out and result.curvature is None
    np.testing.assert_allclose(out, saliency, rtol=1e-12)
    s = tiled_cch_saliency(points, curvature, radius=RADIUS, tiles=2, scheduler="sync", method="cch-paper")
    np.testing.assert_allclose(s, saliency, rtol=1e-12)


def test_task_threads():
    before = numba.get_num_threads()
    executors.set_threads(None)
    assert numba.get_num_threads() == before
    executors.set_threads(1)
    assert numba.get_num_threads() == 1
    numba.set_num_threads(before)


# ------------------------------------------------------------------------------ errors

POINTS = np.random.default_rng(0).random((50, 3))
CURVATURE = np.random.default_rng(1).normal(size=50)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(tiles=0), ValueError, r"tiles must be an integer >= 1; got 0"),
        (dict(tiles="many"), TypeError, r"tiles must be 'auto' or a positive integer; got 'many'"),
        (dict(tiles=2.5), TypeError, r"tiles must be 'auto' or a positive integer; got 2.5"),
        (dict(split="kd"), ValueError, r"split must be one of 'balanced', 'grid'; got 'kd'"),
        (dict(quantization="log"), ValueError, r"quantization must be one of 'uniform', 'clipped'; got 'log'"),
        (dict(quantization="clipped", clip_percentiles=(50, 10)), ValueError, r"clip_percentiles must satisfy"),
        (dict(radius=-1.0), ValueError, r"radius must be a finite number > 0; got -1.0"),
        (dict(bins=0), ValueError, r"bins must be an integer >= 1; got 0"),
        (dict(chunk_size=0), ValueError, r"chunk_size must be an integer >= 1; got 0"),
        (dict(scheduler="sync", method="cch-paper", n_workers=2), ValueError, r"scheduler='sync' runs one task at a time; got n_workers=2"),
        (dict(scheduler=3.0), TypeError, r"scheduler must be None, 'threads', 'processes', 'sync', a scheduler address"),
        (dict(scheduler="tcp://127.0.0.1:1", n_workers=2), ValueError, r"n_workers sizes the local cluster"),
        (dict(scheduler="sync", method="cch-paper", out=np.empty(3)), ValueError, r"out must be a float64 array of shape \(50,\); got \(3,\)"),
    ],
)
def test_bad_options(kwargs, error, match):
    with pytest.raises(error, match=match):
        tiled_cch(POINTS, CURVATURE, **kwargs)


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match=r"points must have shape \(n, 3\); got \(50, 2\)"):
        tiled_cch(POINTS[:, :2], CURVATURE, scheduler="sync", method="cch-paper")
    with pytest.raises(ValueError, match=r"points must hold at least 1 point"):
        tiled_cch(np.zeros((0, 3)), np.zeros(0), scheduler="sync", method="cch-paper")
    with pytest.raises(TypeError, match=r"source must be an \(n, 3\) array of numbers or a file path"):
        tiled_cch(np.array([["a", "b", "c"]]), np.zeros(1), scheduler="sync", method="cch-paper")
    bad = POINTS.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"points has 1 point\(s\) with NaN or infinite coordinates"):
        tiled_cch(bad, CURVATURE, scheduler="sync", method="cch-paper")
    with pytest.raises(ValueError, match=r"curvature must have shape \(50,\), one value per point; got \(49,\)"):
        tiled_cch(POINTS, CURVATURE[:49], scheduler="sync", method="cch-paper")
    with pytest.raises(TypeError, match=r"curvature must be an \(n,\) array of numbers; got dtype <U1"):
        tiled_cch(POINTS, np.array(["x"] * 50), scheduler="sync", method="cch-paper")
    curvature = CURVATURE.copy()
    curvature[[1, 2]] = np.inf
    with pytest.raises(ValueError, match=r"curvature has 2 NaN or infinite value\(s\)"):
        tiled_cch(POINTS, curvature, scheduler="sync", method="cch-paper")
    with pytest.raises(ValueError, match=r"curvature must be 'auto', an \(n,\) array or a path"):
        tiled_cch(POINTS, "quadric", scheduler="sync", method="cch-paper")
    with pytest.raises(ValueError, match=r"the quadric fit needs at least 6 points; got 5"):
        tiled_cch(POINTS[:5], "auto", scheduler="sync", method="cch-paper")
    with pytest.raises(ValueError, match=r"all points are equal, so the default radius"):
        tiled_cch(np.ones((8, 3)), np.zeros(8), scheduler="sync", method="cch-paper")
    with pytest.raises(InputError, match=r"no such file"):
        tiled_cch(tmp_path / "missing.las", CURVATURE, scheduler="sync", method="cch-paper")
    (tmp_path / "broken.las").write_bytes(b"not a las file at all")
    with pytest.raises(InputError, match=r"broken.las: not a readable LAS/LAZ file"):
        tiled_cch(tmp_path / "broken.las", CURVATURE, scheduler="sync", method="cch-paper")
    (tmp_path / "c.npy").write_bytes(b"junk")
    with pytest.raises(InputError, match=r"c.npy: not a readable .npy file of curvature values"):
        tiled_cch(POINTS, tmp_path / "c.npy", scheduler="sync", method="cch-paper")
    with pytest.raises(ValueError, match=r"values must have shape \(n,\) with n >= 1; got \(0,\)"):
        exact_percentiles(np.zeros(0), [50])
    with pytest.raises(ValueError, match=r"percentiles must be a sequence of numbers in \[0, 100\]; got \[101.0\]"):
        exact_percentiles(np.zeros(3), [101])


def test_bad_output_paths(tmp_path):
    np.save(tmp_path / "p.npy", POINTS)
    with pytest.raises(InputError, match=r"unsupported output extension '.ply' for tiled saliency; use one of .las, .laz, .npy"):
        saliency_file(tmp_path / "p.npy", tmp_path / "out.ply", curvature=CURVATURE, scheduler="sync", method="cch-paper")
    with pytest.raises(InputError, match=r"the output directory does not exist"):
        saliency_file(tmp_path / "p.npy", tmp_path / "no" / "out.npy", curvature=CURVATURE, scheduler="sync", method="cch-paper")
    with pytest.raises(TypeError, match=r"saliency_file writes to out_path; it takes no 'out' array"):
        saliency_file(tmp_path / "p.npy", tmp_path / "out.npy", curvature=CURVATURE, out=np.empty(50))
    with pytest.raises(ValueError, match=r"tiles must be an integer >= 1"):
        saliency_file(tmp_path / "p.npy", tmp_path / "out.npy", curvature=CURVATURE, tiles=0, scheduler="sync", method="cch-paper")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.npy"]  # nothing left behind


def test_bounding_box_and_open_source(tmp_path):
    from cchsal.tiling import PointSource, bounding_box, open_source

    points = np.random.default_rng(4).normal(size=(1001, 3))
    np.save(tmp_path / "points.npy", points)
    lo, hi = bounding_box(tmp_path / "points.npy", chunk_size=97)
    assert np.array_equal(lo, points.min(axis=0)) and np.array_equal(hi, points.max(axis=0))
    source = open_source(points)
    assert isinstance(source, PointSource) and open_source(source) is source and source.n == 1001
    assert np.array_equal(np.concatenate([b for _, b in source.chunks(100)]), points)
    points[5, 1] = np.nan
    with pytest.raises(ValueError, match="points has 1 point"):
        bounding_box(points)
    np.save(tmp_path / "bad.npy", points)
    with pytest.raises(InputError, match=r"bad\.npy: 1 point\(s\) have NaN"):
        bounding_box(tmp_path / "bad.npy")
    with pytest.raises(InputError, match="no such file"):
        open_source(tmp_path / "missing.las")
    with pytest.raises(ValueError, match="chunk_size must be an integer >= 1"):
        bounding_box(points, chunk_size=0)


def test_radius_fraction_is_found_in_the_streaming_pass():
    points = np.random.default_rng(7).random((1200, 3)) * [2.0, 1.0, 0.5]
    curvature = np.random.default_rng(8).random(1200)
    diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    by_fraction = tiled_cch(points, curvature, radius_fraction=0.1, tiles=2, scheduler="sync")
    by_radius = tiled_cch(points, curvature, radius=0.1 * diagonal, tiles=2, scheduler="sync")
    assert by_fraction.radius == pytest.approx(0.1 * diagonal, rel=1e-15)
    np.testing.assert_array_equal(by_fraction.saliency, by_radius.saliency)
    with pytest.raises(ValueError, match="give radius or radius_fraction, not both"):
        tiled_cch(points, curvature, radius=0.1, radius_fraction=0.1, scheduler="sync")
    with pytest.raises(ValueError, match="radius_fraction must be a finite number > 0"):
        tiled_cch(points, curvature, radius_fraction=-1.0, scheduler="sync")

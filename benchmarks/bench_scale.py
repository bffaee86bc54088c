"""Tiled, out-of-core CCH against the single-process kernel, same run, same clouds.

Clouds of N points are sampled on the surface of the shipped Stanford bunny (cchsal.data) (area
weighted, seed 0) and written to a work directory as ``points.npy`` (plus ``curvature.npy``
with ``--curvature given``: a smooth function of position, as in bench_cch.py). Every
measurement runs in its own subprocess, so that its peak RSS is its own:

* ``single``: ``cch_saliency(points, curvature, radius=...)`` on the points read into memory
  (numba on every core), for the sizes in ``--single-sizes``;
* ``tiled``: :func:`cchsal.tiling.saliency_file` from ``points.npy`` (memory-mapped) to
  ``saliency.npy`` on a ``LocalCluster`` of ``--workers`` single-threaded worker processes
  (numba ``cores // workers`` threads each), started before the clock and reported apart.
  The driver's peak RSS is the subprocess's; each worker's is its own ``ru_maxrss``, asked
  from the worker at the end (the high-water mark over its life, so nothing is missed
  between samples).

``--method`` picks the saliency on both sides: ``cch`` (the regional CCH, the default;
single: :func:`cchsal.regional.regional_cch_saliency`) or ``cch-paper`` (single:
``cch_saliency``). ``--cli`` instead times the whole command line, one process against
the tiled engine, alternating (``cchsal saliency points.npy -o single.npy`` against
``cchsal saliency points.npy -o tiled.npy --tiles auto --workers W``; the CLI's defaults:
curvature computed, the tiles in W threads of the driver, process start-up included).

With ``--curvature auto`` both sides compute the default curvature too
(``gaussian_curvature(points)`` untiled, the tiled per-tile equivalent), timed apart.
Reported per N: ordered neighbor pairs (``H.sum()``), wall seconds per phase, peak RSS,
and the cost per pair-visit (two passes over the pairs, times the cores used).

    nice .venv/bin/python benchmarks/bench_scale.py --sizes 1000000 3000000 --single-sizes 1000000 3000000
    nice .venv/bin/python benchmarks/bench_scale.py --sizes 10000000 --single-sizes --radius-fraction 0.01
    nice .venv/bin/python benchmarks/bench_scale.py --cli --sizes 1000000 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import cchsal.data

ROOT = Path(__file__).resolve().parents[1]
BUNNY = cchsal.data.path("stanford-bunny.obj")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker_peak_rss_mb() -> float:
    import resource as worker_resource

    return worker_resource.getrusage(worker_resource.RUSAGE_SELF).ru_maxrss / 1024.0


def cpu_seconds() -> float:
    """User + system CPU seconds of this process so far (all its threads)."""
    import resource as worker_resource

    usage = worker_resource.getrusage(worker_resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def make_cloud(n: int, folder: Path, seed: int = 0) -> None:
    """Write points.npy and curvature.npy for n bunny-surface points, in blocks."""
    from cchsal.io import read
    from cchsal.synthetic import sample_surface

    mesh = read(BUNNY)
    rng = np.random.default_rng(seed)
    points = np.lib.format.open_memmap(folder / "points.npy", mode="w+", dtype=np.float64, shape=(n, 3))
    curvature = np.lib.format.open_memmap(folder / "curvature.npy", mode="w+", dtype=np.float64, shape=(n,))
    block = 2_000_000
    for start in range(0, n, block):
        stop = min(n, start + block)
        p = sample_surface(mesh.points, mesh.faces, stop - start, rng=rng)
        points[start:stop] = p
        curvature[start:stop] = np.sin(40 * p[:, 0]) * np.cos(30 * p[:, 1]) + p[:, 2] * 5
    points.flush()
    curvature.flush()


def radius_for(folder: Path, fraction: float) -> float:
    points = np.load(folder / "points.npy", mmap_mode="r")
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for start in range(0, len(points), 2_000_000):
        block = np.asarray(points[start : start + 2_000_000])
        lo, hi = np.minimum(lo, block.min(0)), np.maximum(hi, block.max(0))
    return fraction * float(np.linalg.norm(hi - lo))


def run_single(folder: Path, radius: float, curvature_mode: str, method: str) -> dict:
    import numba

    from cchsal.cch import cch_saliency, partial_histogram
    from cchsal.neighbors import build_grid

    tiny = np.random.default_rng(0).random((64, 3))
    grid = build_grid(tiny, 0.5)
    partial_histogram(tiny, np.zeros(64, np.int64), grid, np.zeros(64, np.int64), 1)  # cache load
    points = np.load(folder / "points.npy")
    out = dict(threads=numba.get_num_threads())
    if curvature_mode == "auto":
        from cchsal.curvature import gaussian_curvature

        gaussian_curvature(tiny)
        t0, c0 = time.perf_counter(), cpu_seconds()
        curvature = gaussian_curvature(points)
        out["curvature_s"] = time.perf_counter() - t0
        out["curvature_cpu_s"] = cpu_seconds() - c0
    else:
        curvature = np.load(folder / "curvature.npy")
    t0, c0 = time.perf_counter(), cpu_seconds()
    if method == "cch":
        from cchsal.regional import regional_cch_saliency

        saliency = regional_cch_saliency(points, curvature, radius=radius)
    else:
        saliency = cch_saliency(points, curvature, radius=radius)
    out["cch_s"] = time.perf_counter() - t0
    out["cch_cpu_s"] = cpu_seconds() - c0
    np.save(folder / "single_saliency.npy", saliency)
    if curvature_mode == "auto":
        np.save(folder / "single_curvature.npy", curvature)
    del saliency
    out["rss_mb"] = peak_rss_mb()
    return out


def run_tiled(folder: Path, radius: float, curvature_mode: str, workers: int, tiles, method: str) -> dict:
    from cchsal.tiling import local_cluster, saliency_file

    t0 = time.perf_counter()
    cluster, client = local_cluster(workers)  # what saliency_file starts without a scheduler
    startup = time.perf_counter() - t0
    curvature = "auto" if curvature_mode == "auto" else str(folder / "curvature.npy")
    workers_cpu = sum(client.run(cpu_seconds).values())
    t0, c0 = time.perf_counter(), cpu_seconds()
    result = saliency_file(
        folder / "points.npy", folder / "tiled_saliency.npy", curvature=curvature, radius=radius,
        tiles=tiles, scheduler=client, work_dir=folder, method=method,
    )
    wall = time.perf_counter() - t0
    driver_cpu = cpu_seconds() - c0
    workers_cpu = sum(client.run(cpu_seconds).values()) - workers_cpu
    worker_rss = sorted(client.run(worker_peak_rss_mb).values())
    client.close()
    cluster.close()
    return dict(
        startup_s=startup, wall_s=wall, driver_cpu_s=driver_cpu, workers_cpu_s=workers_cpu, timings=result.timings, pairs=int(result.histogram.sum()),
        bins=result.bins, n_tiles=result.n_tiles, busy_tiles=int((result.tile_points[:, 0] > 0).sum()),
        halo_points=int(result.tile_points[:, 1].sum()), refits=result.curvature_refits,
        global_refits=result.curvature_global_refits, driver_rss_mb=peak_rss_mb(), worker_rss_mb=worker_rss,
    )


def child(argv) -> None:
    kind, folder = argv[0], Path(argv[1])
    if kind == "make":
        make_cloud(int(argv[2]), folder)
        print(json.dumps({}))
        return
    radius, curvature_mode, method = float(argv[2]), argv[3], argv[-1]
    if kind == "single":
        print(json.dumps(run_single(folder, radius, curvature_mode, method)))
    else:
        tiles = argv[5] if argv[5] == "auto" else int(argv[5])
        print(json.dumps(run_tiled(folder, radius, curvature_mode, int(argv[4]), tiles, method)))


def median_run(runs, key):
    return sorted(runs, key=key)[len(runs) // 2]


def spawn(*args) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", *map(str, args)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_cli(folder: Path, *extra) -> float:
    """Wall seconds of one ``cchsal saliency points.npy`` run (its own process, start-up included)."""
    command = [sys.executable, "-m", "cchsal", "saliency", "points.npy", "--quiet", *map(str, extra)]
    t0 = time.perf_counter()
    subprocess.run(command, cwd=folder, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0


def cli_main(args, base: Path) -> None:
    """Whole CLI, single process against ``--tiles``, alternating; medians and their ratio."""
    load = os.getloadavg()
    print(
        f"whole CLI, cores {len(os.sched_getaffinity(0))}, load average at start {load[0]:.1f} / {load[1]:.1f} / "
        f"{load[2]:.1f}, --method {args.method}, --tiles {args.tiles} --workers {args.workers}",
        flush=True,
    )
    rows = []
    for n in args.sizes:
        folder = base / f"n{n}"
        folder.mkdir()
        spawn("make", folder, n)
        (folder / "curvature.npy").unlink()
        method = ["--method", args.method]
        run_cli(folder, "-o", "warm.npy", *method)  # numba's cache loaded once, outside the clock
        singles, tileds = [], []
        for _ in range(args.repeats):
            singles.append(run_cli(folder, "-o", "single.npy", *method))
            tileds.append(run_cli(folder, "-o", "tiled.npy", *method, "--tiles", args.tiles, "--workers", args.workers))
            print(f"N = {n:,}: single {singles[-1]:.1f} s, tiled {tileds[-1]:.1f} s, load {os.getloadavg()[0]:.1f}", flush=True)
        a, b = np.load(folder / "single.npy"), np.load(folder / "tiled.npy")
        worst = float(np.max(np.abs(a - b) / np.maximum(np.abs(a), np.finfo(float).tiny)))
        rows.append((n, float(np.median(singles)), float(np.median(tileds)), worst, singles, tileds))
        for name in folder.iterdir():
            name.unlink()
    print(f"\nmedian of {args.repeats} alternating run(s) each")
    print("\n| N | single CLI s | tiled CLI s | tiled / single | max relative S difference | all runs (single / tiled) |")
    print("|" + "---|" * 6)
    for n, single, tiled, worst, singles, tileds in rows:
        runs = ", ".join(f"{s:.1f} / {t:.1f}" for s, t in zip(singles, tileds))
        print(f"| {n:,} | {single:.1f} | {tiled:.1f} | {tiled / single:.2f} | {worst:.2g} | {runs} |")
    print(f"\nload average at end {os.getloadavg()[0]:.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000_000, 3_000_000])
    parser.add_argument("--single-sizes", type=int, nargs="*", default=[1_000_000, 3_000_000])
    parser.add_argument("--radius-fraction", type=float, default=0.04)
    parser.add_argument("--curvature", choices=["given", "auto"], default="given")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tiles", default="auto")
    parser.add_argument("--repeats", type=int, default=1, help="alternating single/tiled runs per size (median kept)")
    parser.add_argument("--method", choices=["cch", "cch-paper"], default="cch")
    parser.add_argument("--cli", action="store_true", help="time the whole command line instead (see above)")
    parser.add_argument("--work", type=Path, default=None, help="folder for the clouds and tiles (default: a temp dir)")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child)
        return
    base = Path(tempfile.mkdtemp(prefix="cchsal-bench-", dir=args.work))
    if args.cli:
        cli_main(args, base)
        return
    cores = len(os.sched_getaffinity(0))
    load = os.getloadavg()
    print(
        f"cores {cores}, load average at start {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}, "
        f"r = {args.radius_fraction:g} x bbox diagonal, curvature {args.curvature}, "
        f"{args.workers} workers, tiles {args.tiles}",
        flush=True,
    )
    rows = []
    for n in args.sizes:
        folder = base / f"n{n}"
        folder.mkdir()
        t0 = time.perf_counter()
        spawn("make", folder, n)
        radius = radius_for(folder, args.radius_fraction)
        print(f"\nN = {n:,}: cloud written in {time.perf_counter() - t0:.1f} s, r = {radius:.6g}", flush=True)
        singles, tileds = [], []
        for _ in range(args.repeats):  # alternated, so that both see the same load on average
            if n in args.single_sizes:
                singles.append(spawn("single", folder, radius, args.curvature, args.method))
                print("single:", json.dumps(singles[-1]), flush=True)
            tileds.append(spawn("tiled", folder, radius, args.curvature, args.workers, args.tiles, args.method))
            print("tiled:", json.dumps(tileds[-1]), flush=True)
        if singles:
            a = np.load(folder / "single_saliency.npy", mmap_mode="r")
            b = np.load(folder / "tiled_saliency.npy", mmap_mode="r")
            worst = max(
                float(np.max(np.abs(a[s : s + 2_000_000] - b[s : s + 2_000_000]))) for s in range(0, n, 2_000_000)
            )
            print(f"max |S_tiled - S_single| = {worst:.3g} (max S {float(np.max(a)):.3g})", flush=True)
        single = median_run(singles, lambda r: r["cch_s"]) if singles else None
        tiled = median_run(tileds, lambda r: r["timings"]["histogram"] + r["timings"]["saliency"])
        rows.append((n, single, tiled))
        for name in ("points.npy", "curvature.npy", "single_saliency.npy", "tiled_saliency.npy", "single_curvature.npy"):
            (folder / name).unlink(missing_ok=True)
    print(f"\nmedian of {args.repeats} run(s) each (by CCH wall time)")
    print(
        "\n| N | pairs | single CCH s (CPU s) | tiled CCH s | tiled / single | tiled total s (workers + driver CPU s) "
        "| cluster start s | single peak RSS MB | driver peak RSS MB | worker peak RSS MB | ns CPU per pair-visit |"
    )
    print("|" + "---|" * 11)
    for n, single, tiled in rows:
        t = tiled["timings"]
        cch_tiled = t["histogram"] + t["saliency"]
        workers = " / ".join(f"{v:.0f}" for v in tiled["worker_rss_mb"])
        cpu = f"{tiled['workers_cpu_s']:.0f} + {tiled['driver_cpu_s']:.0f}"
        if single:
            left = f"{single['cch_s']:.1f} ({single['cch_cpu_s']:.0f}) | {cch_tiled:.1f} | {cch_tiled / single['cch_s']:.2f}"
            rss = f"{single['rss_mb']:.0f}"
            per_pair = f"{single['cch_cpu_s'] / (2 * tiled['pairs']) * 1e9:.2f} single"
        else:
            left, rss = f"- | {cch_tiled:.1f} | -", "-"
            per_pair = "-"
        if args.curvature == "given":
            per_pair += f", {tiled['workers_cpu_s'] / (2 * tiled['pairs']) * 1e9:.2f} tiled"
        print(
            f"| {n:,} | {tiled['pairs']:.3g} | {left} | {tiled['wall_s']:.1f} ({cpu}) | {tiled['startup_s']:.1f} "
            f"| {rss} | {tiled['driver_rss_mb']:.0f} | {workers} | {per_pair} |"
        )
    if args.curvature == "auto":
        print("\n| N | single curvature s (CPU s) | tiled curvature s | tiled / single | refits (global) |")
        print("|" + "---|" * 5)
        for n, single, tiled in rows:
            c = tiled["timings"]["curvature"]
            left = f"{single['curvature_s']:.1f} ({single['curvature_cpu_s']:.0f}) | {c:.1f} | {c / single['curvature_s']:.2f}" if single else f"- | {c:.1f} | -"
            print(f"| {n:,} | {left} | {tiled['refits']} ({tiled['global_refits']}) |")
    print(f"\nload average at end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

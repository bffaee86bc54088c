"""Tiled, out-of-core CCH against the single-process kernel, same run, same clouds.

Clouds of N points are sampled on the surface of the shipped Stanford bunny (cchsal.data) (area
weighted, seed 0) and written to a work directory as ``points.npy`` (plus ``curvature.npy``
with ``--curvature given``: a smooth function of position, as in bench_cch.py). Every
measurement runs in its own subprocess, so that its peak RSS is its own:

* ``single``: ``cch_paper_saliency(points, curvature, radius=...)`` on the points read into memory
  (numba on every core), for the sizes in ``--single-sizes``;
* ``tiled``: :func:`cchsal.tiling.saliency_file` from ``points.npy`` (memory-mapped) to
  ``saliency.npy`` on a ``LocalCluster`` of ``--workers`` single-threaded worker processes
  (numba ``cores // workers`` threads each), started before the clock and reported apart.
  The driver's peak RSS is the subprocess's; each worker's is its own ``ru_maxrss``, asked
  from the worker at the end (the high-water mark over its life, so nothing is missed
  between samples).

``--method`` picks the saliency on both sides: ``cch`` (the regional CCH, the default;
single: :func:`cchsal.regional.regional_cch_saliency`) or ``cch-paper`` (single:
``cch_paper_saliency``). ``--cli`` instead times the whole command line, one process against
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

``--neighbors-cli`` times the whole ``cchsal saliency`` of the sampled default
(``--neighbors auto``) against the exact regional CCH (``--neighbors all``) where the exact
run is affordable (``--exact-sizes``), alternating, each run in its own process (wall
seconds, CPU seconds and peak RSS of that process from ``os.wait4``), and the agreement of
the two (Pearson r, the share of the exact top 10 % in the default's top 10 %); with
``--tiled-sizes`` also the default tiled (``--tiles auto``). ``--make-laz N PATH`` writes an
N-point LAZ scan of the bunny (area-weighted samples plus Gaussian noise, in chunks with
laspy, bounded memory) for the 100M-point tiled run:

    nice -n 10 .venv/bin/python benchmarks/bench_scale.py --neighbors-cli --sizes 1000000 4000000 10000000 --exact-sizes 1000000
    nice -n 10 .venv/bin/python benchmarks/bench_scale.py --make-laz 100000000 /work/scratch/bunny-100M.laz
    nice -n 10 .venv/bin/python benchmarks/bench_scale.py --neighbors-cli --input /work/scratch/bunny-100M.laz --tiled-sizes 0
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


def make_laz(n: int, path: Path, *, noise: float = 2e-4, seed: int = 0, block: int = 2_000_000) -> None:
    """An n-point LAZ (or LAS) scan: the bunny's surface sampled area-weighted plus Gaussian noise.

    Written chunk by chunk (``block`` points in memory at a time) through cchsal's LAS writer;
    the noise's standard deviation is ``noise`` x the bounding-box diagonal per coordinate.
    """
    import laspy

    from cchsal.io import read
    from cchsal.io.las import new_las_header, open_las_writer
    from cchsal.synthetic import sample_surface

    mesh = read(BUNNY)
    lo, hi = mesh.points.min(0), mesh.points.max(0)
    sigma = noise * float(np.linalg.norm(hi - lo))
    header = new_las_header(lo - 10 * sigma, hi + 10 * sigma)
    rng = np.random.default_rng(seed)
    with open_las_writer(path, header) as writer:
        for start in range(0, n, block):
            m = min(block, n - start)
            p = sample_surface(mesh.points, mesh.faces, m, rng=rng)
            p += rng.normal(scale=sigma, size=p.shape)
            np.clip(p, lo - 10 * sigma, hi + 10 * sigma, out=p)
            record = laspy.ScaleAwarePointRecord.zeros(m, header=writer.header)
            record.x, record.y, record.z = p[:, 0], p[:, 1], p[:, 2]
            writer.write_points(record)


def radius_for(folder: Path, fraction: float) -> float:
    points = np.load(folder / "points.npy", mmap_mode="r")
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for start in range(0, len(points), 2_000_000):
        block = np.asarray(points[start : start + 2_000_000])
        lo, hi = np.minimum(lo, block.min(0)), np.maximum(hi, block.max(0))
    return fraction * float(np.linalg.norm(hi - lo))


def run_single(folder: Path, radius: float, curvature_mode: str, method: str) -> dict:
    import numba

    from cchsal.cch import cch_paper_saliency, partial_histogram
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
        saliency = cch_paper_saliency(points, curvature, radius=radius)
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
        **({"neighbors": "all"} if method == "cch" else {}),  # the single run is the exact regional CCH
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


def timed_cli(folder: Path, *arguments) -> dict:
    """One ``cchsal saliency`` in its own process: wall s, CPU s (user + system) and peak RSS MB."""
    command = [sys.executable, "-m", "cchsal", "saliency", *map(str, arguments), "--quiet"]
    t0 = time.perf_counter()
    process = subprocess.Popen(command, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - t0
    stdout, stderr = process.stdout.read(), process.stderr.read()
    process.stdout.close(), process.stderr.close()
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({process.returncode}): {stderr.strip()[-2000:]}")
    return dict(wall_s=wall, cpu_s=usage.ru_utime + usage.ru_stime, rss_mb=usage.ru_maxrss / 1024.0, stdout=stdout)


def agreement(exact, other, share: float = 0.1) -> tuple:
    """Pearson r and the share of ``exact``'s top ``share`` in ``other``'s top ``share``."""
    exact, other = np.asarray(exact, np.float64), np.asarray(other, np.float64)
    t = max(1, int(round(share * len(exact))))
    a = np.argpartition(exact, len(exact) - t)[-t:]
    b = np.argpartition(other, len(other) - t)[-t:]
    return float(np.corrcoef(exact, other)[0, 1]), len(np.intersect1d(a, b)) / t


def neighbors_main(args, base: Path) -> None:
    """Whole CLI: the sampled default against --neighbors all (where affordable) and tiled."""
    load = os.getloadavg()
    print(
        f"whole CLI, cores {len(os.sched_getaffinity(0))}, load average at start {load[0]:.1f} / {load[1]:.1f} / "
        f"{load[2]:.1f}, neighbors {args.neighbors}",
        flush=True,
    )
    rows = []
    sizes = [0] if args.input else args.sizes
    for n in sizes:
        folder = base / f"n{n}"
        folder.mkdir()
        if args.input:
            source = Path(args.input).resolve()
        else:
            spawn("make", folder, n)
            (folder / "curvature.npy").unlink()
            source = folder / "points.npy"
        exact = n in args.exact_sizes
        tiled = n in args.tiled_sizes
        in_memory = not args.input or n in args.sizes
        if in_memory:  # numba's cache loaded once, outside the clock
            timed_cli(folder, source, "-o", "warm.npy", "--neighbors", args.neighbors)
        runs = {"default": [], "all": [], "tiled": []}
        for _ in range(args.repeats):  # alternating, so that each sees the same load on average
            if in_memory:
                runs["default"].append(timed_cli(folder, source, "-o", "default.npy", "--neighbors", args.neighbors))
            if exact:
                runs["all"].append(timed_cli(folder, source, "-o", "all.npy", "--neighbors", "all"))
            if tiled:
                runs["tiled"].append(timed_cli(
                    folder, source, "-o", "tiled.npy", "--neighbors", args.neighbors, "--tiles", "auto",
                    "--workers", args.workers, "--work-dir", folder,
                ))  # fmt: skip
            print(
                f"N = {n:,}: " + ", ".join(f"{k} {v[-1]['wall_s']:.1f} s" for k, v in runs.items() if v)
                + f", load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
        row = {"n": n if n else None, "runs": runs}
        for kind, done in runs.items():
            if done:
                row[kind] = sorted(done, key=lambda r: r["wall_s"])[len(done) // 2]
        if exact and in_memory:
            row["agreement"] = agreement(np.load(folder / "all.npy"), np.load(folder / "default.npy"))
        if tiled and in_memory:
            a, b = np.load(folder / "default.npy", mmap_mode="r"), np.load(folder / "tiled.npy", mmap_mode="r")
            row["tiled_equal"] = bool(np.array_equal(a, b))
        if row["n"] is None:
            row["n"] = len(np.load(folder / "tiled.npy", mmap_mode="r"))
        rows.append(row)
        for name in folder.iterdir():
            if name.is_file():
                name.unlink()
    first = rows[0].get("default")
    print(f"\nmedian of {args.repeats} alternating run(s) each (wall s, CPU s, peak RSS MB of the process)")
    print(
        "\n| N | default s (CPU s) | default RSS MB | / first N | --neighbors all s (CPU s) | default / all "
        "| Pearson r | top-10 % overlap | tiled s (CPU s) | tiled RSS MB | tiled == default |"
    )
    print("|" + "---|" * 11)
    for row in rows:
        d, a, t = row.get("default"), row.get("all"), row.get("tiled")
        cells = [f"{row['n']:,}"]
        cells += [f"{d['wall_s']:.1f} ({d['cpu_s']:.0f})", f"{d['rss_mb']:.0f}", f"{d['wall_s'] / first['wall_s']:.2f}"] if d and first else ["-"] * 3
        cells += [f"{a['wall_s']:.1f} ({a['cpu_s']:.0f})", f"{d['wall_s'] / a['wall_s']:.3f}"] if a and d else ["-"] * 2
        r, overlap = row.get("agreement", (None, None))
        cells += [f"{r:.4f}", f"{100 * overlap:.1f} %"] if r is not None else ["-"] * 2
        cells += [f"{t['wall_s']:.1f} ({t['cpu_s']:.0f})", f"{t['rss_mb']:.0f}"] if t else ["-"] * 2
        cells.append(str(row["tiled_equal"]) if "tiled_equal" in row else "-")
        print("| " + " | ".join(cells) + " |")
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
    parser.add_argument("--neighbors-cli", action="store_true", help="time the sampled default against --neighbors all (see above)")
    parser.add_argument("--neighbors", default="auto", help="--neighbors of the default runs (default auto)")
    parser.add_argument("--exact-sizes", type=int, nargs="*", default=[1_000_000], help="sizes also run with --neighbors all")
    parser.add_argument("--tiled-sizes", type=int, nargs="*", default=[], help="sizes also run with --tiles auto (0: --input)")
    parser.add_argument("--input", default=None, help="--neighbors-cli on this file (tiled only unless its size is in --sizes)")
    parser.add_argument("--make-laz", nargs=2, metavar=("N", "PATH"), help="write an N-point noisy bunny scan and exit")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child)
        return
    if args.make_laz:
        t0 = time.perf_counter()
        make_laz(int(args.make_laz[0]), Path(args.make_laz[1]))
        print(f"{args.make_laz[1]}: {int(args.make_laz[0]):,} points in {time.perf_counter() - t0:.0f} s, peak RSS {peak_rss_mb():.0f} MB")
        return
    base = Path(tempfile.mkdtemp(prefix="cchsal-bench-", dir=args.work))
    if args.neighbors_cli:
        if args.input:
            args.sizes = [n for n in args.sizes if n in args.tiled_sizes and n]
        neighbors_main(args, base)
        return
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

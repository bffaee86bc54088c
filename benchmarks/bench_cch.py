"""CCH kernel against a straightforward scipy baseline, same run.

Clouds are sampled on the Stanford bunny's surface with a fixed seed, r = 4 % of the
bounding-box diagonal, curvature given (a smooth function of position, not timed).
Per N: ordered neighbor pairs, median of 3 runs, pairs per second, peak RSS of a fresh
process; the baseline is ``cKDTree.query_pairs`` + ``numpy.bincount`` wherever its pair
array fits in memory. Each measurement runs in its own subprocess so that peak RSS is
the measurement's own.

    .venv/bin/python benchmarks/bench_cch.py [--sizes 10000 30000 100000 300000 1000000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import cchsal.data

ROOT = Path(__file__).resolve().parents[1]
BUNNY = cchsal.data.path("stanford-bunny.obj")
#: the baseline's pair array (int64 pairs) must stay well inside this machine's memory
BASELINE_MAX_PAIRS = 6e8


def make_cloud(n: int, seed: int = 0):
    import trimesh

    mesh = trimesh.load(BUNNY, process=False)
    pts, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    rng = np.random.default_rng(seed)
    tri = pts[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    f = rng.choice(len(faces), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    points = tri[f, 0] + u[:, None] * (tri[f, 1] - tri[f, 0]) + v[:, None] * (tri[f, 2] - tri[f, 0])
    curvature = np.sin(40 * points[:, 0]) * np.cos(30 * points[:, 1]) + points[:, 2] * 5
    return points, curvature


def peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_ours(n: int, repeats: int) -> dict:
    from cchsal.cch import cch_paper_saliency, default_radius
    from cchsal.neighbors import neighbor_counts

    points, curvature = make_cloud(n)
    radius = default_radius(points)
    t0 = time.perf_counter()
    cch_paper_saliency(points[:200], curvature[:200], radius=radius)  # JIT / cache load
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cch_paper_saliency(points, curvature, radius=radius)
        times.append(time.perf_counter() - t0)
    pairs = int(neighbor_counts(points, radius).sum())
    return dict(pairs=pairs, median=float(np.median(times)), compile=compile_s, rss=peak_rss_mb())


def run_baseline(n: int, repeats: int) -> dict:
    from scipy.spatial import cKDTree

    from cchsal.cch import bins_for, default_radius, inverted_pmf, quantize

    points, curvature = make_cloud(n)
    radius = default_radius(points)
    k = bins_for(n)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        b = quantize(curvature, k)
        pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        h = np.bincount(b[i] * k + b[j], minlength=k * k)
        h = h + np.bincount(b[j] * k + b[i], minlength=k * k)
        h = (h + np.bincount(b * k + b, minlength=k * k)).reshape(k, k)
        pbar = inverted_pmf(h)
        s = pbar[b, b].copy()
        s += np.bincount(i, weights=pbar[b[i], b[j]], minlength=n)
        s += np.bincount(j, weights=pbar[b[j], b[i]], minlength=n)
        times.append(time.perf_counter() - t0)
        del pairs, i, j
    return dict(median=float(np.median(times)), rss=peak_rss_mb())


def child(kind: str, n: int, repeats: int) -> None:
    result = run_ours(n, repeats) if kind == "ours" else run_baseline(n, repeats)
    print(json.dumps(result))


def measure(kind: str, n: int, repeats: int) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--child", kind, str(n), str(repeats)],
        check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 30_000, 100_000, 300_000, 1_000_000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), int(args.child[2]))
        return
    import os

    import numba

    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    print(
        f"commit {commit.stdout.strip() or '?'}, numba threads: {numba.get_num_threads()}, "
        f"r = 4 % of bbox diagonal, median of {args.repeats}, "
        f"load average at start {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    header = (
        f"| N | pairs | cchsal s | pairs/s | peak RSS MB | JIT/cache load s "
        f"| scipy baseline s | baseline RSS MB | cchsal / baseline |"
    )
    print(header)
    print("|" + "---|" * 9)
    for n in args.sizes:
        ours = measure("ours", n, args.repeats)
        if ours["pairs"] / 2 <= BASELINE_MAX_PAIRS:
            base = measure("baseline", n, args.repeats)
            base_s, base_rss = f"{base['median']:.2f}", f"{base['rss']:.0f}"
            ratio = f"{ours['median'] / base['median']:.3f}"
        else:
            base_s, base_rss, ratio = "does not fit", "-", "-"
        print(
            f"| {n:,} | {ours['pairs']:.3g} | {ours['median']:.3f} | {ours['pairs'] / ours['median']:.3g} "
            f"| {ours['rss']:.0f} | {ours['compile']:.2f} | {base_s} | {base_rss} | {ratio} |",
            flush=True,
        )
    print(f"load average at end {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()

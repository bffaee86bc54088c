"""The three pair walks of the default saliency (regional CCH) through their public functions,
this tree against another one, alternating, CPU and wall seconds.

On bunny-surface samples (as bench_cch.py), r = 4 % of the bounding-box diagonal, one row
grid: the histogram (``cch.self_histogram``), the score (``regional.cooccurrence_sum``,
the mean of ``-log P`` over each ball) and the spread (``smooth.gaussian_smooth``,
sigma = r / 2). Each side runs in its own process (``--baseline-src``: that tree's ``src``
on ``PYTHONPATH``, its own numba cache), the sides alternating ``--rounds`` times; every
process times each walk ``--repeats`` times. Prints the medians per side, the ratios and
the largest change of the score and of S against the baseline.

    .venv/bin/python benchmarks/bench_walks.py --n 300000 --baseline-src /tmp/base
    # /tmp/base: git archive <commit> src | tar -x -C /tmp/base
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

WALKS = ("histogram", "score", "spread")


def child(n: int, repeats: int, output: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_cch import make_cloud
    from cchsal import regional, smooth
    from cchsal.cch import bins_for, default_radius, quantize, self_histogram
    from cchsal.neighbors import build_grid

    points, curvature = make_cloud(n)
    radius, bins = default_radius(points), bins_for(n)
    point_bins = quantize(curvature, bins)
    grid = build_grid(points, radius)
    table = regional.pair_information(self_histogram(grid, point_bins, bins))
    score = regional.cooccurrence_sum(points, point_bins, table, radius, mean=True, grid=grid)
    spread = smooth.gaussian_smooth(points, score, 0.5 * radius, grid=grid)
    np.save(output, np.stack([score, spread]))
    calls = {
        "histogram": lambda: self_histogram(grid, point_bins, bins),
        "score": lambda: regional.cooccurrence_sum(points, point_bins, table, radius, mean=True, grid=grid),
        "spread": lambda: smooth.gaussian_smooth(points, score, 0.5 * radius, grid=grid),
    }
    times = {name: {"wall": [], "cpu": []} for name in WALKS}
    for _ in range(repeats):
        for name in WALKS:
            c0, t0 = time.process_time(), time.perf_counter()
            calls[name]()
            times[name]["wall"].append(time.perf_counter() - t0)
            times[name]["cpu"].append(time.process_time() - c0)
    print(json.dumps(times))


def load() -> str:
    return " / ".join(f"{value:.2f}" for value in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=300_000)
    parser.add_argument("--repeats", type=int, default=3, help="timings of each walk per process")
    parser.add_argument("--rounds", type=int, default=2, help="processes per side, alternating")
    parser.add_argument("--baseline-src", help="another tree (its src/ is put on PYTHONPATH)")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(int(args.child[0]), int(args.child[1]), args.child[2])
        return
    root = Path(__file__).resolve().parents[1]
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    print(f"commit {commit.stdout.strip() or '?'}, N = {args.n:,}, {args.rounds} rounds x {args.repeats} repeats, "
          f"load at start {load()}", flush=True)
    sides = {"now": None}
    if args.baseline_src:
        sides["baseline"] = os.path.join(args.baseline_src, "src")
    results = {side: {name: {"wall": [], "cpu": []} for name in WALKS} for side in sides}
    with tempfile.TemporaryDirectory() as work:
        for _ in range(args.rounds):
            for side, source in sides.items():
                environment = dict(os.environ)
                if source:
                    environment["PYTHONPATH"] = source
                    environment["NUMBA_CACHE_DIR"] = os.path.join(work, "cache")
                output = os.path.join(work, f"{side}.npy")
                out = subprocess.run([sys.executable, __file__, "--child", str(args.n), str(args.repeats), output],
                                     check=True, capture_output=True, text=True, env=environment)
                for name, values in json.loads(out.stdout.strip().splitlines()[-1]).items():
                    for kind in ("wall", "cpu"):
                        results[side][name][kind] += values[kind]
        fields = {side: np.load(os.path.join(work, f"{side}.npy")) for side in sides}
    print("\n| walk | " + " | ".join(f"{side} CPU s | {side} wall s" for side in sides)
          + (" | now / baseline, CPU |" if len(sides) > 1 else " |"))
    print("|---|" + "---|---|" * len(sides) + ("---|" if len(sides) > 1 else ""))
    for name in WALKS:
        cells = []
        for side in sides:
            cells += [f"{np.median(results[side][name]['cpu']):.3f}", f"{np.median(results[side][name]['wall']):.3f}"]
        if len(sides) > 1:
            cells.append(f"{np.median(results['now'][name]['cpu']) / np.median(results['baseline'][name]['cpu']):.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    for side in sides:
        histogram = np.median(results[side]["histogram"]["cpu"])
        print(f"{side}: CPU per walk / histogram walk: score "
              f"{np.median(results[side]['score']['cpu']) / histogram:.2f}, spread "
              f"{np.median(results[side]['spread']['cpu']) / histogram:.2f}")
    if len(sides) > 1:
        now, base = fields["now"], fields["baseline"]
        for row, name in enumerate(("score", "S (the spread)")):
            change = float(np.max(np.abs(now[row] - base[row])) / np.max(np.abs(base[row])))
            print(f"{name}: largest change {change:.1e} of its max, identical: {bool(np.array_equal(now[row], base[row]))}")
    print(f"load at end {load()}")


if __name__ == "__main__":
    main()

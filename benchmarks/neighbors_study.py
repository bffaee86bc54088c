"""How many neighbors per ball: the sampled regional CCH's agreement with the exact one.

The sampled estimator of cchsal.ball_sampling, from its definition (tests/sampled_twin.py,
float64, no kernel), against the exact regional CCH (cchsal.regional, the kernels), on the
shipped models (their mesh curvature, as ``cchsal saliency`` computes it) and on clouds
sampled from the bunny's surface (cloud curvature), for several ``neighbors = M``.
Reported: Pearson r, the share of the exact top 10 % in the sampled top 10 %, the mean
samples per ball (information / spread) and the mean ball (estimated ordered pairs per point).

    nice -n 10 .venv/bin/python benchmarks/neighbors_study.py --clouds 100000 --specs 32:64 64:64 64:128 128:128 128:256 256:256 256:512
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from sampled_twin import sampled_regional  # noqa: E402

import cchsal.data  # noqa: E402
from cchsal.cch import bins_for, cch_histogram, default_radius  # noqa: E402
from cchsal.curvature import gaussian_curvature  # noqa: E402
from cchsal.io import read  # noqa: E402
from cchsal.regional import regional_cch_saliency  # noqa: E402
from cchsal.synthetic import add_noise, sample_surface  # noqa: E402


def top_overlap(exact, other, share=0.1):
    t = max(1, int(round(share * len(exact))))
    a = np.argsort(exact, kind="stable")[-t:]
    b = np.argsort(other, kind="stable")[-t:]
    return len(np.intersect1d(a, b)) / t


def inputs(args):
    for name in args.models:
        mesh = read(cchsal.data.path(name))
        yield name, mesh.points, gaussian_curvature(mesh.points, mesh.faces)
    bunny = read(cchsal.data.path("stanford-bunny.obj"))
    for n in args.clouds:
        p = sample_surface(bunny.points, bunny.faces, n, rng=0)
        yield f"bunny cloud {n:,}", p, gaussian_curvature(p)
        if args.noisy:
            q = add_noise(p, 0.002, rng=1)
            yield f"noisy bunny cloud {n:,}", q, gaussian_curvature(q)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="*", default=["stanford-bunny.obj", "cow.obj", "horse.ply"])
    parser.add_argument("--clouds", type=int, nargs="*", default=[100_000])
    parser.add_argument("--noisy", action="store_true")
    parser.add_argument(
        "--specs", nargs="+", default=["128:128", "128:256", "256:256"],
        help="HIST:SPREAD pairs: the histogram's and information's bound M/2, and the spread's M",
    )  # fmt: skip
    parser.add_argument("--exact-histogram", action="store_true", help="also run each spec with the exact H")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    print("| input | N | mean ball | M/2 | M | mean samples | Pearson r | top-10 % overlap | with the exact H: r, overlap |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, points, curvature in inputs(args):
        r, k = default_radius(points), bins_for(len(points))
        exact = regional_cch_saliency(points, curvature, radius=r, bins=k)
        histogram = ball = None
        if args.exact_histogram:
            histogram, _ = cch_histogram(points, curvature, radius=r, bins=k)
        from cchsal.neighbors import estimate_pairs

        ball = estimate_pairs(points, r) / len(points)
        for spec in args.specs:
            half, m = map(int, spec.split(":"))
            t0 = time.perf_counter()
            tree = len(points) > 20000
            s, d = sampled_regional(points, curvature, r, k, m, information_neighbors=half, tree=tree, details=True)
            extra = "-"
            if histogram is not None:
                h = sampled_regional(points, curvature, r, k, m, information_neighbors=half, tree=tree,
                                     exact_histogram=histogram)  # fmt: skip
                extra = f"{np.corrcoef(exact, h)[0, 1]:.4f}, {100 * top_overlap(exact, h):.1f} %"
            print(
                f"| {name} | {len(points):,} | {ball:.0f} | {half} | {m} | {d['sample_sizes'].mean():.0f} / "
                f"{d['spread_sample_sizes'].mean():.0f} | {np.corrcoef(exact, s)[0, 1]:.4f} | "
                f"{100 * top_overlap(exact, s):.1f} % | {extra} |  ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main()

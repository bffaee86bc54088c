"""Which CCH pipeline should be the default? Candidates measured on the proxies we can make here.

There is no human ground truth in this repository, so this script measures what can be
measured (benchmarks/log/saliency-default.md reads the tables):

A. Noise robustness: share of the 10 % most salient points that lie on the bumps of the
   four-bump sphere (cchsal.synthetic), mesh (icosphere level 5, 10,242 vertices) and bare
   cloud (10,000 points), Gaussian noise 0 / 0.2 / 0.5 / 1 % of the bbox diagonal.
B. On the shipped models (cow, bunny, horse): share of exact zeros, spatial
   autocorrelation (Pearson r of each value with the mean of its 10 nearest vertices),
   stability under 0.2 % noise (r between the clean and the noisy mesh, vertex by vertex)
   and under resampling (two independent area-weighted samplings of the surface, as
   bare clouds of as many points as the mesh has referenced vertices; r after
   nearest-point transfer), and the seconds per model (curvature included).
C. Fig. 1's neck sphere: share of the 10 % most salient points on the neck and head.
D. Time at a larger size: bunny surface samples, the paper's pipeline as the baseline
   measured in the same run.

Run:  .venv/bin/python benchmarks/bench_saliency_default.py [--quick] [--part A B C D] [--render PNG]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import time

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import rankdata

import cchsal
from cchsal import data, synthetic
from cchsal.cch import cch_paper_saliency
from cchsal.curvature import auto_radius, gaussian_curvature, mean_curvature, principal_curvatures
from cchsal.lee import TIE_TOLERANCE, lee_saliency, local_maxima, suppress
from cchsal.regional import cooccurrence_sum, pair_information, regional_cch_saliency
from cchsal.smooth import gaussian_smooth

NOISE = (0.0, 0.002, 0.005, 0.01)
MODELS = ("cow.obj", "stanford-bunny.obj", "horse.ply")


def diagonal(points):
    return float(np.linalg.norm(points.max(0) - points.min(0)))


def normalized(values):
    lo, hi = values.min(), values.max()
    return (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)


def multiscale(points, k, fractions=(0.02, 0.04, 0.08), spread=0.5):
    """CCH at several radii, each spread, combined as Lee et al. combine scales."""
    d = diagonal(points)
    radii = [f * d for f in fractions]
    maps = [gaussian_smooth(points, cch_paper_saliency(points, k, radius=r), spread * r) for r in radii]
    maps = np.array([normalized(m) for m in maps])
    is_max = local_maxima(points, maps, np.array(radii), tolerance=TIE_TOLERANCE)
    return sum(suppress(maps[i], is_max[i]) for i in range(len(radii)))


def information_sum(points, k, spread=0.5):
    """Information of the pairs summed (not averaged) over the ball, then spread."""
    r = 0.04 * diagonal(points)
    h, b = cchsal.cch_histogram(points, k, radius=r)
    return gaussian_smooth(points, cooccurrence_sum(points, b, pair_information(h), r), spread * r)


def candidates(points, faces):
    """name -> function(points, faces, K) giving a per-point field (K: the default curvature)."""
    r = lambda p: 0.04 * diagonal(p)  # noqa: E731
    return {
        "paper (cch-paper)": lambda p, f, k: cch_paper_saliency(p, k),
        "paper, clipped": lambda p, f, k: cch_paper_saliency(p, k, quantization="clipped"),
        "paper, rank bins": lambda p, f, k: cch_paper_saliency(p, rankdata(k)),
        "paper + spread r/4": lambda p, f, k: gaussian_smooth(p, cch_paper_saliency(p, k), 0.25 * r(p)),
        "paper + spread r/2": lambda p, f, k: gaussian_smooth(p, cch_paper_saliency(p, k), 0.5 * r(p)),
        "paper + spread r": lambda p, f, k: gaussian_smooth(p, cch_paper_saliency(p, k), r(p)),
        "paper, curvature ball 2x": lambda p, f, k: cch_paper_saliency(
            p, gaussian_curvature(p, f, radius=2 * auto_radius(p))
        ),
        "multi-scale 2/4/8 % + spread": lambda p, f, k: multiscale(p, k),
        "information": lambda p, f, k: regional_cch_saliency(p, k, spread=0.0),
        "information + spread r/4": lambda p, f, k: regional_cch_saliency(p, k, spread=0.25),
        "information + spread r/2 (default)": lambda p, f, k: regional_cch_saliency(p, k),
        "information, clipped + spread r/2": lambda p, f, k: regional_cch_saliency(p, k, quantization="clipped"),
        "information summed + spread r/2": lambda p, f, k: information_sum(p, k),
        "CCH of mean curvature + spread r/2": lambda p, f, k: regional_cch_saliency(p, mean_curvature(p, f)),
        "\\|H\\| (quadric)": lambda p, f, k: np.abs(mean_curvature(p, f)),
        "curvedness (quadric)": lambda p, f, k: np.sqrt(
            sum(c**2 for c in principal_curvatures(p, f)) / 2
        ),
        "Lee 2005": lambda p, f, k: lee_saliency(p, mean_curvature(p, f)),
    }


def precision_top(values, mask, fraction=0.10):
    top = np.argsort(-values, kind="stable")[: max(1, int(round(fraction * len(values))))]
    return float(mask[top].mean())


def bumpy(kind, seed, noise):
    if kind == "mesh":
        points, faces, mask = synthetic.bumpy_sphere(subdivisions=5, rng=seed)
    else:
        (points, mask), faces = synthetic.bumpy_sphere_cloud(10000, rng=seed), None
    if noise > 0:
        points = synthetic.add_noise(points, noise, 1000 + seed)
    return points, faces, mask


def part_a(seeds):
    print("## A. Share of the 10 % most salient points on the bumps (%)\n")
    print(f"Four-bump sphere, mean over seeds {seeds}; chance is the bumps' share of points.\n")
    results = {}
    chance = {}
    for kind in ("mesh", "cloud"):
        chance[kind] = np.mean([bumpy(kind, s, 0.0)[2].mean() for s in seeds])
        for noise in NOISE:
            for seed in seeds:
                points, faces, mask = bumpy(kind, seed, noise)
                k = gaussian_curvature(points, faces)
                for name, fn in candidates(points, faces).items():
                    value = precision_top(fn(points, faces, k), mask)
                    results.setdefault(name, {}).setdefault((kind, noise), []).append(value)
    cols = [(kind, n) for kind in ("mesh", "cloud") for n in NOISE]
    print("| candidate | " + " | ".join(f"{kind} {100 * n:g} %" for kind, n in cols) + " |")
    print("|---" * (1 + len(cols)) + "|")
    for name, by in results.items():
        print(f"| {name} | " + " | ".join(f"{100 * np.mean(by[c]):.0f}" for c in cols) + " |")
    print(f"\nchance: mesh {100 * chance['mesh']:.0f} %, cloud {100 * chance['cloud']:.0f} %\n")


def autocorrelation(points, values, k=10):
    _, index = cKDTree(points).query(points, k=k + 1)
    return float(np.corrcoef(values, values[index[:, 1:]].mean(1))[0, 1])


def part_b(models):
    print("## B. Shipped models: zeros, smoothness, stability, time\n")
    print(
        "Per model: share of exact zeros / spatial autocorrelation (10 nearest) / r under 0.2 % noise / "
        "r between two samplings (nearest-point transfer) / seconds (curvature + saliency, clean mesh).\n"
    )
    rows = {}
    for name in models:
        surface = cchsal.read(data.path(name))
        p, f = surface.points, surface.faces
        used = np.unique(f)
        noisy = synthetic.add_noise(p, 0.002, 5)
        a = synthetic.sample_surface(p, f, len(used), 1)
        b = synthetic.sample_surface(p, f, len(used), 2)
        _, nearest = cKDTree(b).query(a)
        inputs = {"clean": (p, f), "noisy": (noisy, f), "a": (a, None), "b": (b, None)}
        curvature = {}
        t_curvature = {}
        for key, (pp, ff) in inputs.items():
            t0 = time.perf_counter()
            curvature[key] = gaussian_curvature(pp, ff)
            t_curvature[key] = time.perf_counter() - t0
        for cname, fn in candidates(p, f).items():
            out = {}
            for key, (pp, ff) in inputs.items():
                t0 = time.perf_counter()
                out[key] = fn(pp, ff, curvature[key])
                if key == "clean":
                    seconds = time.perf_counter() - t0 + t_curvature[key]
            clean = out["clean"]
            rows.setdefault(cname, []).append(
                (
                    float((clean == 0).mean()),
                    autocorrelation(p[used], clean[used]),
                    float(np.corrcoef(clean[used], out["noisy"][used])[0, 1]),
                    float(np.corrcoef(out["a"], out["b"][nearest])[0, 1]),
                    seconds,
                )
            )
    print("| candidate | " + " | ".join(f"{m}: zeros / autocorr / noise r / resample r / s" for m in models) + " |")
    print("|---" * (1 + len(models)) + "|")
    for cname, per_model in rows.items():
        cells = [f"{z:.2f} / {ac:.2f} / {nr:.2f} / {rr:.2f} / {s:.2f}" for z, ac, nr, rr, s in per_model]
        print(f"| {cname} | " + " | ".join(cells) + " |")
    print()


def part_c():
    print("## C. Neck sphere (paper Fig. 1): share of the 10 % most salient points on the neck and head (%)\n")
    points, faces, mask = synthetic.neck_sphere(5)
    k = gaussian_curvature(points, faces)
    print(f"{len(points)} vertices; chance {100 * mask.mean():.0f} %.\n")
    print("| candidate | on neck or head |")
    print("|---|---|")
    for name, fn in candidates(points, faces).items():
        print(f"| {name} | {100 * precision_top(fn(points, faces, k), mask):.0f} |")
    print()


def part_d(n, repeats):
    print(f"## D. Time at N = {n:,} bunny surface samples (cloud), median of {repeats}\n")
    surface = cchsal.read(data.path("stanford-bunny.obj"))
    points = synthetic.sample_surface(surface.points, surface.faces, n, 0)
    k = gaussian_curvature(points)
    # warm the numba caches outside the timings
    small = points[:2000]
    cch_paper_saliency(small, k[:2000])
    regional_cch_saliency(small, k[:2000])
    timings = {}
    for _ in range(repeats):
        for name, fn in (
            ("paper (cch-paper)", lambda: cch_paper_saliency(points, k)),
            ("information + spread r/2 (default)", lambda: regional_cch_saliency(points, k)),
        ):
            t0 = time.perf_counter()
            fn()
            timings.setdefault(name, []).append(time.perf_counter() - t0)
    base = np.median(timings["paper (cch-paper)"])
    print("| pipeline (curvature excluded) | seconds | × paper |")
    print("|---|---|---|")
    for name, ts in timings.items():
        print(f"| {name} | {np.median(ts):.2f} | {np.median(ts) / base:.2f} |")
    print()


def render(path):
    """Cow, bunny and horse: the paper's pipeline (top row) and the default (bottom row)."""
    from cchsal.rendering import render as render_view
    from cchsal.rendering import save_png

    rows = []
    for method in ("cch-paper", "cch"):
        row = []
        for name in MODELS:
            surface = cchsal.read(data.path(name))
            values = cchsal.saliency(surface, method=method)
            row.append(render_view(surface.points, surface.faces, values, size=(480, 480)))
        rows.append(np.concatenate(row, axis=1))
    save_png(path, np.concatenate(rows, axis=0))
    print(f"wrote {path}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one seed, cow only, small D")
    parser.add_argument("--part", nargs="+", choices=("A", "B", "C", "D"), default=["A", "B", "C", "D"])
    parser.add_argument("--render", metavar="PNG", help="also render cow, bunny, horse: cch-paper above, cch below")
    args = parser.parse_args(argv)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    print(f"# bench_saliency_default (commit {commit}, load average {os.getloadavg()[0]:.1f}, 2 cores)\n")
    if "A" in args.part:
        part_a((0,) if args.quick else (0, 1, 2))
    if "B" in args.part:
        part_b(MODELS[:1] if args.quick else MODELS)
    if "C" in args.part:
        part_c()
    if "D" in args.part:
        part_d(50_000 if args.quick else 300_000, 1 if args.quick else 3)
    if args.render:
        render(args.render)


if __name__ == "__main__":
    main()

"""The whole saliency pipeline, stage by stage, and the speed targets of benchmarks/log/benchmarks.md.

Four parts, all in one run (each measurement in its own subprocess, medians of
``--repeats``, the load average printed at the start and the end):

* ``profile``: per stage of ``cchsal saliency`` in one process, warm JIT cache, on
  bunny-surface clouds of ``--sizes`` points (``.npy``) and on the bunny mesh subdivided
  to ``--mesh-levels`` (binary ``.ply``): read, curvature (spacing k-NN of
  ``auto_radius``, row grid, the fit kernel), the default regional CCH (quantization,
  row grid, histogram pass, score pass, smoothing pass), write; and the process start
  (interpreter + imports, then the first tiny call, which loads the numba cache).
* ``cold``: ``cchsal saliency cow.obj`` as a new user (fresh empty ``NUMBA_CACHE_DIR``,
  ``HOME`` and ``XDG_CACHE_HOME`` per repeat) against the same command warm, wall and CPU
  seconds (with ``--baseline-src`` also on that tree, alternating); ``cchsal compile`` and
  the first run after it; and the compile seconds per kernel (numba's compile events, each
  kernel's own share without its callees).
* ``cli``: the whole CLI, ``cchsal saliency cloud.npy -o out.npy --quiet``, one process
  against ``--tiles auto --workers 2`` (unless ``--no-tiled``), on ``--cli-points``
  bunny-surface points; with ``--baseline-src DIR`` also the same command on the code of
  another tree (``python -m cchsal`` with ``PYTHONPATH=DIR/src``), alternating.
* ``curvature``: default ``gaussian_curvature(V, F)`` against libigl's
  ``principal_curvature(V, F, radius=5)`` on the bunny subdivided once (140,235
  vertices), alternating in one process.
* ``cch``: the CCH kernel against the scipy baseline of benchmarks/bench_cch.py at
  ``--cch-points``.

    .venv/bin/python benchmarks/bench_pipeline.py                # everything (~10 min)
    .venv/bin/python benchmarks/bench_pipeline.py --parts curvature cli --repeats 5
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

ROOT = Path(__file__).resolve().parents[1]
import cchsal.data  # noqa: E402

BUNNY = cchsal.data.path("stanford-bunny.obj")
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_cch import make_cloud  # noqa: E402  (same clouds as the CCH benchmark)

PARTS = ("profile", "cold", "cli", "curvature", "cch")
TARGETS = {
    "cold_ratio": 4.0,
    "cli_seconds": 8.0,
    "curvature_ratio": 0.15,
    "cch_ratio": 0.03,
    "tiled_ratio": 1.2,
}


def subdivided_bunny(levels: int):
    """The bunny mesh after ``levels`` midpoint subdivisions (35,947 -> 140,235 -> ...)."""
    import trimesh

    from cchsal.io import read

    surface = read(BUNNY)
    points, faces = surface.points, surface.faces
    for _ in range(levels):
        points, faces = trimesh.remesh.subdivide(points, faces)
    return np.ascontiguousarray(points), np.ascontiguousarray(faces)


def median_time(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        function()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def warm_up() -> None:
    """Load every kernel of the default path from the numba cache (not timed)."""
    from cchsal.pipeline import saliency

    rng = np.random.default_rng(0)
    saliency(rng.normal(size=(400, 3)))


# --------------------------------------------------------------------------- profile


def profile_child(kind: str, size: int, repeats: int) -> dict:
    """Stage times of the default pipeline (``cch``: regional CCH) in one warm process."""
    import cchsal
    from cchsal import curvature, regional, smooth
    from cchsal.cch import bins_for, default_radius, quantize, self_histogram
    from cchsal.neighbors import build_grid

    warm_up()
    if kind == "cloud":
        points, _ = make_cloud(size)
        faces = None
    else:
        points, faces = subdivided_bunny(size)
    with tempfile.TemporaryDirectory() as work:
        source = os.path.join(work, "in.npy" if faces is None else "in.ply")
        target = os.path.join(work, "out.npy" if faces is None else "out.ply")
        cchsal.write(source, points, faces)
        stages = {}
        stages["read"] = median_time(lambda: cchsal.read(source), repeats)
        stages["curvature: spacing k-NN (auto_radius)"] = median_time(lambda: curvature.auto_radius(points), repeats)
        rho = curvature.auto_radius(points)
        stages["curvature: row grid"] = median_time(lambda: build_grid(points, rho), repeats)
        total = median_time(lambda: curvature.gaussian_curvature(points, faces), repeats)
        stages["curvature: fit kernel"] = total - stages["curvature: spacing k-NN (auto_radius)"] - stages[
            "curvature: row grid"
        ]
        stages["curvature total"] = total
        k = curvature.gaussian_curvature(points, faces)
        radius, bins = default_radius(points), bins_for(len(points))
        stages["cch: quantization"] = median_time(lambda: quantize(k, bins), repeats)
        point_bins = quantize(k, bins)
        stages["cch: row grid"] = median_time(lambda: build_grid(points, radius), repeats)
        grid = build_grid(points, radius)
        stages["cch: histogram pass"] = median_time(lambda: self_histogram(grid, point_bins, bins), repeats)
        histogram = self_histogram(grid, point_bins, bins)
        table = regional.pair_information(histogram)
        stages["regional: score pass"] = median_time(
            lambda: regional.cooccurrence_sum(points, point_bins, table, radius, mean=True, grid=grid), repeats
        )
        information = regional.cooccurrence_sum(points, point_bins, table, radius, mean=True, grid=grid)
        stages["regional: smoothing pass"] = median_time(
            lambda: smooth.gaussian_smooth(points, information, 0.5 * radius, grid=grid), repeats
        )
        whole = median_time(lambda: regional.regional_cch_saliency(points, k, radius=radius, bins=bins), repeats)
        stages["regional_cch_saliency total"] = whole
        s = regional.regional_cch_saliency(points, k, radius=radius, bins=bins)
        stages["write"] = median_time(lambda: cchsal.write(target, points, faces, quality=s), repeats)
        stages["library total (read + curvature + regional + write)"] = (
            stages["read"] + total + whole + stages["write"]
        )
    return dict(n=len(points), stages=stages)


def process_start_child() -> dict:
    t0 = time.perf_counter()
    import cchsal.cli  # noqa: F401
    from cchsal.pipeline import saliency

    imported = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    saliency(rng.normal(size=(400, 3)))
    return dict(imports=imported, first_call=time.perf_counter() - t0)


# --------------------------------------------------------------------------- the other parts


def curvature_child(repeats: int) -> dict:
    import igl

    from cchsal.curvature import gaussian_curvature

    points, faces = subdivided_bunny(1)
    faces64 = faces.astype(np.int64)
    warm_up()
    gaussian_curvature(points, faces)
    igl.principal_curvature(points, faces64, radius=5)
    ours, theirs, ours_cpu, theirs_cpu = [], [], [], []
    for _ in range(repeats):  # alternating, so that both see the same load
        c0, t0 = time.process_time(), time.perf_counter()
        gaussian_curvature(points, faces)
        ours.append(time.perf_counter() - t0)
        ours_cpu.append(time.process_time() - c0)
        c0, t0 = time.process_time(), time.perf_counter()
        igl.principal_curvature(points, faces64, radius=5)
        theirs.append(time.perf_counter() - t0)
        theirs_cpu.append(time.process_time() - c0)
    return dict(n=len(points), ours=float(np.median(ours)), igl=float(np.median(theirs)),
                ratios=[a / b for a, b in zip(ours, theirs)],
                ours_cpu=float(np.median(ours_cpu)), igl_cpu=float(np.median(theirs_cpu)))


def run_cli(arguments: list, source=None, **environment) -> float:
    """Wall seconds of one ``cchsal`` command; ``source``: run that tree's ``src`` instead."""
    return run_timed(arguments, source, **environment)[0]


def run_timed(arguments: list, source=None, **environment) -> tuple:
    """(wall seconds, CPU seconds of the process and its children) of one ``cchsal`` command."""
    import resource

    if source is None:
        command = [os.path.join(os.path.dirname(sys.executable), "cchsal"), *arguments]
    else:
        command = [sys.executable, "-m", "cchsal", *arguments]
        environment["PYTHONPATH"] = os.path.join(source, "src")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, text=True, env={**os.environ, **environment})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def cold_child() -> dict:
    """In a process with an empty cache: stage times and compile seconds per kernel."""
    from numba.core import event

    recorder = event.RecordingListener()
    event.register("numba:compile", recorder)
    t0 = time.perf_counter()
    import cchsal.cli  # noqa: F401
    from cchsal.io import read
    from cchsal.pipeline import saliency_details

    imports = time.perf_counter() - t0
    surface = read(cchsal.data.path("cow.obj"))
    result = saliency_details(surface)
    stack, own = [], {}
    for stamp, happening in recorder.buffer:
        function = happening.data["dispatcher"].py_func
        name = f"{function.__module__.rsplit('.', 1)[-1]}.{function.__name__}"
        if happening.is_start:
            stack.append([name, stamp, 0.0])
            continue
        name, started, nested = stack.pop()
        own[name] = own.get(name, 0.0) + (stamp - started) - nested
        if stack:
            stack[-1][2] += stamp - started
    return dict(imports=imports, timings=result.timings, compile=own)


def new_user(work: str, name: str) -> dict:
    """The environment of a new user: empty numba cache, home and XDG cache folders."""
    folders = {key: os.path.join(work, name, key.lower()) for key in ("NUMBA_CACHE_DIR", "HOME", "XDG_CACHE_HOME")}
    for folder in folders.values():
        os.makedirs(folder)
    return folders


def cold_part(repeats: int, baseline=None) -> dict:
    """``cchsal saliency cow.obj`` as a new user (empty numba cache, HOME, XDG_CACHE_HOME),
    then warm (the same command again); ``baseline``: the same on another tree, alternating.
    Also ``cchsal compile`` (this tree) and the first saliency run after it."""
    command = ["saliency", str(cchsal.data.path("cow.obj")), "-o", "", "--quiet"]
    sides = {"now": None, **({"baseline": baseline} if baseline else {})}
    runs = {side: {"cold": [], "warm": [], "cold_cpu": [], "warm_cpu": []} for side in sides}
    compiled, after = [], []
    with tempfile.TemporaryDirectory() as work:
        command[3] = os.path.join(work, "cow.npy")
        profiles = []
        for repeat in range(repeats):
            for side, source in sides.items():
                user = new_user(work, f"{side}{repeat}")
                for kind in ("cold", "warm"):
                    wall, cpu = run_timed(command, source, **user)
                    runs[side][kind].append(wall)
                    runs[side][f"{kind}_cpu"].append(cpu)
            user = new_user(work, f"compile{repeat}")
            compiled.append(run_timed(["compile", "--quiet"], **user)[0])
            after.append(run_timed(command, **user)[0])
            profiles.append(measure("cold", NUMBA_CACHE_DIR=os.path.join(work, f"profile{repeat}")))
    stages = {key: float(np.median([p["timings"][key] for p in profiles])) for key in profiles[0]["timings"]}
    names = set().union(*(p["compile"] for p in profiles))
    kernels = {name: float(np.median([p["compile"].get(name, 0.0) for p in profiles])) for name in names}
    medians = {side: {key: float(np.median(values)) for key, values in result.items()} for side, result in runs.items()}
    return dict(**medians["now"], sides=medians, runs=runs, stages=stages, kernels=kernels,
                imports=float(np.median([p["imports"] for p in profiles])), compile=float(np.median(compiled)),
                after_compile=float(np.median(after)))


def cli_part(n_points: int, repeats: int, baseline=None, tiled: bool = True) -> dict:
    """The whole CLI on one cloud: one process, tiled, and (``baseline``: another source tree,
    e.g. a worktree of an older commit) the same command on that code, alternating."""
    with tempfile.TemporaryDirectory() as work:
        points, _ = make_cloud(n_points)
        source = os.path.join(work, "cloud.npy")
        np.save(source, points)
        single = ["saliency", source, "-o", os.path.join(work, "single.npy"), "--quiet"]
        tiled_command = ["saliency", source, "-o", os.path.join(work, "tiled.npy"), "--quiet", "--tiles", "auto",
                         "--workers", "2"]
        old = ["saliency", source, "-o", os.path.join(work, "baseline.npy"), "--quiet"]
        run_cli(single)  # caches
        if tiled:
            run_cli(tiled_command)
        if baseline:
            run_cli(old, baseline)
        one, two, three = [], [], []
        for _ in range(repeats):
            one.append(run_cli(single))
            if tiled:
                two.append(run_cli(tiled_command))
            if baseline:
                three.append(run_cli(old, baseline))
        result = np.load(os.path.join(work, "single.npy"))
        same = bool(np.array_equal(result, np.load(os.path.join(work, "tiled.npy")))) if tiled else None
        if baseline:
            reference = np.load(os.path.join(work, "baseline.npy"))
            change = float(np.max(np.abs(result - reference)) / np.max(np.abs(reference)))
        else:
            change = None
    return dict(n=n_points, single=float(np.median(one)), singles=one, tiled=float(np.median(two)) if tiled else None,
                ratios=[b / a for a, b in zip(one, two)], identical=same,
                baseline=float(np.median(three)) if baseline else None, baselines=three, change=change)


def cch_part(n_points: int, repeats: int) -> dict:
    import bench_cch

    ours = bench_cch.measure("ours", n_points, repeats)
    base = bench_cch.measure("baseline", n_points, repeats)
    return dict(n=n_points, ours=ours["median"], baseline=base["median"], ratio=ours["median"] / base["median"])


def child(arguments: list) -> None:
    kind = arguments[0]
    if kind == "profile":
        result = profile_child(arguments[1], int(arguments[2]), int(arguments[3]))
    elif kind == "start":
        result = process_start_child()
    elif kind == "curvature":
        result = curvature_child(int(arguments[1]))
    elif kind == "cold":
        result = cold_child()
    else:
        raise SystemExit(f"unknown child {kind}")
    print(json.dumps(result))


def measure(*arguments, **environment) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", *map(str, arguments)],
                         check=True, capture_output=True, text=True, env={**os.environ, **environment})
    return json.loads(out.stdout.strip().splitlines()[-1])


def load() -> str:
    return " / ".join(f"{value:.2f}" for value in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS))
    parser.add_argument("--sizes", type=int, nargs="*", default=[100_000, 1_000_000, 3_000_000],
                        help="cloud sizes of the profile")
    parser.add_argument("--mesh-levels", type=int, nargs="*", default=[1, 2, 3],
                        help="subdivisions of the bunny mesh in the profile (1: 140k, 2: 556k, 3: 2.2M vertices)")
    parser.add_argument("--cli-points", type=int, default=1_000_000)
    parser.add_argument("--baseline-src", help="cli and cold parts: also time this source tree's CLI (e.g. a "
                        "worktree of an older commit), alternating with the current one; profile part: see "
                        "--baseline-sizes")
    parser.add_argument("--baseline-sizes", type=int, nargs="*", default=[],
                        help="profile part: cloud sizes also profiled on the --baseline-src tree, right after")
    parser.add_argument("--no-tiled", action="store_true", help="cli part: skip the tiled run")
    parser.add_argument("--cch-points", type=int, default=300_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child)
        return
    import numba

    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    print(f"commit {commit.stdout.strip() or '?'}, numba threads {numba.get_num_threads()}, median of "
          f"{args.repeats}, load average at start {load()} (1, 5, 15 min)", flush=True)
    summary = []
    if "profile" in args.parts:
        start, bare = [], []
        for _ in range(args.repeats):
            start.append(measure("start"))
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "pass"], check=True)
            bare.append(time.perf_counter() - t0)
        imports = np.median([s["imports"] for s in start])
        first = np.median([s["first_call"] for s in start])
        print(f"\nprocess start: interpreter {np.median(bare):.2f} s, imports of cchsal.cli + pipeline "
              f"{imports:.2f} s, first tiny call (numba cache load) {first:.2f} s", flush=True)
        runs = [("cloud", n) for n in args.sizes] + [("mesh", level) for level in args.mesh_levels]
        columns = []
        for kind, size in runs:
            repeats = args.repeats if (kind == "cloud" and size <= 1_000_000) or (kind == "mesh" and size <= 2) else 1
            result = measure("profile", kind, size, repeats)
            columns.append((f"{kind} {result['n']:,}", result["stages"]))
            print(f"  measured {kind} {result['n']:,} ({repeats} repeats)", flush=True)
            if args.baseline_src and (kind, size) in [("cloud", n) for n in args.baseline_sizes]:
                base = measure("profile", kind, size, repeats, PYTHONPATH=os.path.join(args.baseline_src, "src"))
                columns.append((f"{kind} {base['n']:,}, baseline", base["stages"]))
                print(f"  measured {kind} {base['n']:,} on the baseline tree", flush=True)
        names = list(columns[0][1])
        print("\n| stage, seconds | " + " | ".join(title for title, _ in columns) + " |")
        print("|---|" + "---|" * len(columns))
        for name in names:
            print(f"| {name} | " + " | ".join(f"{stages[name]:.3f}" for _, stages in columns) + " |")
        print(flush=True)
    if "cold" in args.parts:
        result = cold_part(args.repeats, args.baseline_src)
        ratio = result["cold"] / result["warm"]
        for side, m in result["sides"].items():
            print(f"first run ({side}), cchsal saliency cow.obj as a new user: {m['cold']:.2f} s "
                  f"({m['cold_cpu']:.2f} s CPU), warm {m['warm']:.2f} s ({m['warm_cpu']:.2f} s CPU): ratio "
                  f"{m['cold'] / m['warm']:.1f} wall, {m['cold_cpu'] / m['warm_cpu']:.1f} CPU; per repeat "
                  + ", ".join(f"{c:.2f}/{w:.2f}" for c, w in zip(result["runs"][side]["cold"],
                                                                result["runs"][side]["warm"])), flush=True)
        print(f"cchsal compile as a new user {result['compile']:.2f} s, then cchsal saliency cow.obj "
              f"{result['after_compile']:.2f} s ({result['after_compile'] / result['warm']:.1f}x warm)", flush=True)
        print(f"in the profiled cold process: imports {result['imports']:.2f} s, "
              + ", ".join(f"{key} {value:.2f} s" for key, value in result["stages"].items()), flush=True)
        print("\n| kernel (own compile seconds, median) | s |\n|---|---|")
        for name, seconds in sorted(result["kernels"].items(), key=lambda item: -item[1]):
            print(f"| {name} | {seconds:.2f} |")
        print(f"| all | {sum(result['kernels'].values()):.2f} |\n", flush=True)
        summary.append(("cchsal saliency cow.obj, empty numba cache / warm", f"{ratio:.1f}x",
                        f"<= {TARGETS['cold_ratio']}x"))
    if "curvature" in args.parts:
        result = measure("curvature", args.repeats)
        ratio = result["ours"] / result["igl"]
        print(f"curvature, bunny subdivided once ({result['n']:,} vertices): gaussian_curvature "
              f"{result['ours']:.3f} s, libigl principal_curvature {result['igl']:.3f} s, ratio {ratio:.3f} "
              f"(per repeat {', '.join(f'{r:.3f}' for r in result['ratios'])}); CPU seconds (all threads) "
              f"{result['ours_cpu']:.3f} against {result['igl_cpu']:.3f}", flush=True)
        summary.append(("default gaussian_curvature vs libigl principal_curvature, "
                        f"{result['n']:,}-vertex mesh", f"{ratio:.3f}x", f"<= {TARGETS['curvature_ratio']}x"))
    if "cli" in args.parts:
        result = cli_part(args.cli_points, args.repeats, args.baseline_src, not args.no_tiled)
        print(f"whole CLI, {result['n']:,} bunny-surface points (.npy): one process {result['single']:.2f} s "
              f"(per repeat {', '.join(f'{t:.2f}' for t in result['singles'])})", flush=True)
        if result["baseline"] is not None:
            print(f"  baseline {args.baseline_src}, alternating: {result['baseline']:.2f} s (per repeat "
                  f"{', '.join(f'{t:.2f}' for t in result['baselines'])}); ratio "
                  f"{result['single'] / result['baseline']:.2f}; largest change of S "
                  f"{result['change']:.1e} of max |S|", flush=True)
        summary.append((f"cchsal saliency, {result['n']:,} points, whole CLI", f"{result['single']:.2f} s",
                        f"<= {TARGETS['cli_seconds']} s"))
        if result["tiled"] is not None:
            ratio = result["tiled"] / result["single"]
            print(f"  --tiles auto --workers 2 {result['tiled']:.2f} s, ratio {ratio:.2f} (per repeat "
                  f"{', '.join(f'{r:.2f}' for r in result['ratios'])}); identical output: {result['identical']}",
                  flush=True)
            summary.append(("tiled --tiles auto --workers 2 / one process", f"{ratio:.2f}x",
                            f"<= {TARGETS['tiled_ratio']}x"))
    if "cch" in args.parts:
        result = cch_part(args.cch_points, args.repeats)
        print(f"CCH kernel at {result['n']:,} points: {result['ours']:.3f} s, scipy baseline "
              f"{result['baseline']:.2f} s, ratio {result['ratio']:.3f}", flush=True)
        summary.append((f"CCH kernel vs scipy baseline, {result['n']:,} points", f"{result['ratio']:.3f}x",
                        f"<= {TARGETS['cch_ratio']}x"))
    if summary:
        print("\n| measured here, same run | now | target |\n|---|---|---|")
        for row in summary:
            print("| " + " | ".join(row) + " |")
    print(f"\nload average at end {load()}")


if __name__ == "__main__":
    main()

"""Our unweighted QEM against MeshLab's quadric edge collapse, in the same run.

For each model and target face count: the Metro error of both results against the
original (our ``cchsal.metro``, both directions, as fractions of the original's bounding-box
diagonal) and the run time (median of several runs; numba's compile time is measured
apart, in a fresh process with an empty cache). At 1000 faces it also runs our QEM with
the other two plane weightings, to document the choice of ``PLANE_WEIGHTING``.

    .venv/bin/python benchmarks/bench_simplify.py --write benchmarks/log/bench-simplify.md
"""

from __future__ import annotations

import os

# pymeshlab ships an old libtbb; keep numba on OpenMP if anything parallel compiles
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from datetime import date  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import cchsal.data  # noqa: E402

from cchsal.io import read  # noqa: E402
from cchsal.distance import metro  # noqa: E402
from cchsal.simplification import PLANE_WEIGHTING, _simplify, simplify  # noqa: E402

MODELS = cchsal.data.MODELS

_COMPILE_PROBE = """
import time, numpy as np, trimesh
from cchsal.simplification import simplify
s = trimesh.creation.icosphere(subdivisions=1)
t = time.perf_counter(); simplify(s.vertices, s.faces, target_faces=40); print(time.perf_counter() - t)
"""


def compile_seconds():
    """First call of simplify in a fresh process with an empty numba cache, and with the cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold = float(subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, check=True,
                                    capture_output=True, text=True).stdout)
        cached = float(subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, check=True,
                                      capture_output=True, text=True).stdout)
    return cold, cached


def median_time(function, repeats):
    times = []
    result = None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def meshlab_simplify(pymeshlab, points, faces, target):
    def run():
        mesh_set = pymeshlab.MeshSet()
        mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=points, face_matrix=faces.astype(np.int32)))
        start = time.perf_counter()
        mesh_set.meshing_decimation_quadric_edge_collapse(
            targetfacenum=target, preserveboundary=True, preservenormal=True, optimalplacement=True
        )
        elapsed = time.perf_counter() - start
        mesh = mesh_set.current_mesh()
        return elapsed, (mesh.vertex_matrix().copy(), mesh.face_matrix().astype(np.int64))

    return run


def errors(points, faces, result, samples, seed):
    r = metro(points, faces, result[0], result[1], samples=samples, rng=seed)
    d = r.diagonal
    edges = np.sort(result[1][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return {
        "faces": len(result[1]),
        "vertices": len(np.unique(result[1])),
        "boundary_edges": int((counts == 1).sum()),
        "mean_ab": r.mean_ab / d,
        "mean_ba": r.mean_ba / d,
        "max_ab": r.max_ab / d,
        "max_ba": r.max_ba / d,
        "mean": 0.5 * (r.mean_ab + r.mean_ba) / d,
        "max": r.hausdorff / d,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--targets", nargs="+", type=int, default=[500, 1000, 2000, 5000])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per method (median)")
    parser.add_argument("--samples", type=int, default=200_000, help="Metro face samples per direction")
    parser.add_argument("--seed", type=int, default=0, help="Metro sampling seed (the same for both methods)")
    parser.add_argument("--write", type=Path, help="also write the tables as Markdown to this file")
    args = parser.parse_args(argv)

    import pymeshlab

    cold, cached = compile_seconds()
    rows = []
    variants = []
    for name in args.models:
        surface = read(cchsal.data.path(name))
        points, faces = surface.points, surface.faces
        simplify(points, faces, target_faces=len(faces) - 2)  # load the compiled kernels
        for target in args.targets:
            if target >= len(faces):
                continue
            ours_time, ours = median_time(lambda: simplify(points, faces, target_faces=target), args.repeats)
            run_meshlab = meshlab_simplify(pymeshlab, points, faces, target)
            runs = [run_meshlab() for _ in range(args.repeats)]
            meshlab_time = statistics.median(elapsed for elapsed, _ in runs)
            meshlab = runs[-1][1]
            ours_err = errors(points, faces, ours, args.samples, args.seed)
            meshlab_err = errors(points, faces, meshlab, args.samples, args.seed)
            rows.append((name, len(faces), target, ours_err, ours_time, meshlab_err, meshlab_time))
            print(f"{name} {target}: ours mean {ours_err['mean']:.3e} max {ours_err['max']:.3e} {ours_time:.3f} s | "
                  f"meshlab mean {meshlab_err['mean']:.3e} max {meshlab_err['max']:.3e} {meshlab_time:.3f} s",
                  flush=True)
            if target == 1000:
                for weighting in ("area", "unit", "area_squared"):
                    result = _simplify(points, faces, target, None, plane_weighting=weighting)
                    variants.append((name, weighting, errors(points, faces, result, args.samples, args.seed),
                                     meshlab_err))

    lines = markdown(rows, variants, cold, cached, args)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(text)
    return 0


def markdown(rows, variants, cold, cached, args):
    command = "benchmarks/bench_simplify.py " + " ".join(sys.argv[1:])
    lines = [
        "# QEM simplification: cchsal against MeshLab",
        "",
        f"Measured {date.today().isoformat()} on {platform.machine()} with {os.cpu_count()} cores "
        f"(shared with other jobs, so times carry some noise), Python {platform.python_version()}. Command:",
        "",
        "```",
        f".venv/bin/python {command}",
        "```",
        "",
        "Ours: `cchsal.simplification.simplify(points, faces, target_faces=t)`, unweighted, "
        f"plane weighting `{PLANE_WEIGHTING}`. MeshLab: pymeshlab's "
        "`meshing_decimation_quadric_edge_collapse(targetfacenum=t, preserveboundary=True, "
        "preservenormal=True, optimalplacement=True)`, other options at their defaults "
        "(`qualitythr=0.3`).",
        "",
        f"Errors: `cchsal.distance.metro(original, simplified, samples={args.samples}, rng={args.seed})`, "
        "as fractions of the original's bounding-box diagonal; *ab* samples the original and measures the "
        "distance to the simplified mesh, *ba* the reverse; mean = the average of the two area-weighted "
        "means, max = the Hausdorff distance (larger of the two maxima). Time: median of "
        f"{args.repeats} runs of the simplification call alone (MeshLab: the filter call, without building "
        "its mesh), numba compilation excluded.",
        "",
        f"numba compile, first call in a fresh process with an empty cache: {cold:.1f} s; "
        f"first call with the on-disk cache: {cached:.2f} s.",
        "",
        "| model | faces | target | ours faces | ours mean | MeshLab mean | ratio | ours max | MeshLab max | ratio "
        "| ours mean ab / ba | MeshLab mean ab / ba | ours max ab / ba | MeshLab max ab / ba "
        "| ours s | MeshLab s | time ratio |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|---|---:|---:|---:|",
    ]
    for name, n_faces, target, ours, ours_time, meshlab, meshlab_time in rows:
        lines.append(
            f"| {name} | {n_faces} | {target} | {ours['faces']} (ML {meshlab['faces']}) "
            f"| {ours['mean']:.2e} | {meshlab['mean']:.2e} | {ours['mean'] / meshlab['mean']:.2f} "
            f"| {ours['max']:.2e} | {meshlab['max']:.2e} | {ours['max'] / meshlab['max']:.2f} "
            f"| {ours['mean_ab']:.2e} / {ours['mean_ba']:.2e} | {meshlab['mean_ab']:.2e} / {meshlab['mean_ba']:.2e} "
            f"| {ours['max_ab']:.2e} / {ours['max_ba']:.2e} | {meshlab['max_ab']:.2e} / {meshlab['max_ba']:.2e} "
            f"| {ours_time:.3f} | {meshlab_time:.3f} | {ours_time / meshlab_time:.2f} |"
        )
    at_1000 = [row for row in rows if row[2] == 1000]
    if at_1000:

        def ratios(key):
            return {name: ours[key] / meshlab[key] for name, _, _, ours, _, meshlab, _ in at_1000}

        lines += ["", "## Against the targets (1000 faces)", ""]
        for key, label in (("mean", "Metro mean"), ("max", "Metro max")):
            per_model = ratios(key)
            listed = ", ".join(f"{name} {ratio:.2f}" for name, ratio in per_model.items())
            lines.append(f"- {label} within 1.25x of MeshLab's: worst ratio {max(per_model.values()):.2f} ({listed}).")
        for name, _, _, _, ours_time, _, meshlab_time in at_1000:
            if name == "bunny":
                lines.append(f"- Bunny 69k -> 1k within 3x of MeshLab's time: ours {ours_time:.2f} s, "
                             f"MeshLab {meshlab_time:.2f} s, ratio {ours_time / meshlab_time:.2f}.")
        lines += [
            "",
            "Two differences to keep in mind when reading the table. MeshLab's `preserveboundary` freezes "
            "every boundary vertex (they are never collapsed), while ours lets boundary edges collapse along "
            "the boundary under stiff boundary planes and keeps the number of boundary loops.",
        ]
        for name, n_faces, _, ours, _, meshlab, _ in at_1000:
            if meshlab["boundary_edges"] or ours["boundary_edges"]:
                lines.append(
                    f"At 1000 faces on the {name}, MeshLab's result has {meshlab['boundary_edges']} boundary edges "
                    f"and {meshlab['vertices']} vertices, ours {ours['boundary_edges']} and {ours['vertices']}."
                )
        lines += [
            "And the maximum is set by one place on the surface (an ear tip, a horn): it moves far more "
            "between the plane weightings below than the mean does.",
        ]
    if variants:
        lines += [
            "",
            "## Plane weighting at 1000 faces",
            "",
            "The same QEM with each face plane weighted by its area (the default), by 1, or by its squared area "
            "(what MeshLab's unnormalized face normals amount to); ratios are to MeshLab's result above.",
            "",
            "| model | planes | mean | ratio to MeshLab | max | ratio to MeshLab |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for name, weighting, ours, meshlab in variants:
            lines.append(
                f"| {name} | {weighting} | {ours['mean']:.2e} | {ours['mean'] / meshlab['mean']:.2f} "
                f"| {ours['max']:.2e} | {ours['max'] / meshlab['max']:.2f} |"
            )
    return lines


if __name__ == "__main__":
    sys.exit(main())

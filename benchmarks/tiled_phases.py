"""Where a tiled run's time goes: wall and CPU seconds per phase, and per tile step.

Runs :func:`cchsal.tiling.saliency_file` as ``cchsal saliency IN -o OUT --tiles auto``
does (the sampled default, local threads, one worker per core), with the driver's
steps and the tile tasks wrapped to record their wall seconds and CPU seconds (the
driver's steps: the process's user + system CPU, workers' threads included; the tile
steps: each thread's own CPU, ``time.thread_time``). A step's wall time beyond its CPU
time is time the thread waited: for the CPU of a machine shared with other jobs, for
I/O, or for the GIL.

    nice -n 5 /usr/bin/time -v .venv/bin/python benchmarks/tiled_phases.py /work/scratch/bunny-100M.laz OUT.npy
    .venv/bin/python benchmarks/tiled_phases.py points.npy OUT.npy '{"tiles": 56}'

The third argument, JSON, holds more keyword options of ``saliency_file``. The wrappers
reach into the engine's steps by name (``cchsal.tiling.engine._scan`` ...): a
measurement tool, which breaks loudly if those steps are renamed.
"""

from __future__ import annotations

import collections
import json
import os
import resource
import sys
import threading
import time

import cchsal.ball_sampling as ball_sampling
import cchsal.tiling.engine as engine
import cchsal.tiling.tasks as tasks
import cchsal.tiling.tile_curvature as tile_curvature
from cchsal.tiling import saliency_file

PHASES = ["_scan", "_plan_curvature", "_tile", "_curvature_pass", "_quantization_bounds", "_regional_saliency_pass"]


def process_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


phases = []
steps = collections.defaultdict(lambda: [0.0, 0.0, 0])
lock = threading.Lock()


def wrap_phase(module, name):
    function = getattr(module, name)

    def wrapped(*args, **kwargs):
        wall, cpu = time.perf_counter(), process_cpu()
        try:
            return function(*args, **kwargs)
        finally:
            phases.append((name, time.perf_counter() - wall, process_cpu() - cpu))

    setattr(module, name, wrapped)


def wrap_step(owner, name, label=None):
    function = getattr(owner, name)

    def wrapped(*args, **kwargs):
        wall, cpu = time.perf_counter(), time.thread_time()
        try:
            return function(*args, **kwargs)
        finally:
            with lock:
                step = steps[label or name]
                step[0] += time.perf_counter() - wall
                step[1] += time.thread_time() - cpu
                step[2] += 1

    setattr(owner, name, wrapped)


def main() -> None:
    source, out = sys.argv[1], sys.argv[2]
    options = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
    for name in PHASES:
        wrap_phase(engine, name)
    for name in ["histogram_task", "information_task", "spread_task", "curvature_task"]:
        wrap_step(engine, name)
    wrap_step(tasks.TileTask, "load")
    wrap_step(tasks.TileTask, "point_values")
    wrap_step(tasks, "SampledBalls", "SampledBalls() (level grids; level walks in the histogram pass)")
    wrap_step(tile_curvature, "gaussian_curvature", "curvature fits")
    wrap_step(tile_curvature, "neighbor_counts", "curvature ball counts")
    for name in ["histogram", "information", "spread"]:
        wrap_step(ball_sampling.SampledBalls, name, "sampled walk: " + name)
    print(f"start, load average {os.getloadavg()}", flush=True)
    wall, cpu = time.perf_counter(), process_cpu()
    result = saliency_file(source, out, neighbors="auto", **options)
    wall, cpu = time.perf_counter() - wall, process_cpu() - cpu
    print(f"end, load average {os.getloadavg()}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"total: wall {wall:.1f} s, CPU {cpu:.1f} s, peak RSS {rss:.0f} MB, {result.n_tiles} tiles")
    print("core and halo points:", result.tile_points.sum(0).tolist(), "largest tile:", result.tile_points.max(0).tolist())
    print("timings (wall s):", {k: round(v, 1) for k, v in result.timings.items()})
    for name, w, c in phases:
        print(f"phase {name:26s} wall {w:8.1f} s   CPU {c:8.1f} s")
    for name, (w, c, k) in sorted(steps.items()):
        print(f"step  {name:66s} wall {w:8.1f} s   thread CPU {c:8.1f} s   calls {k}")
    print("curvature refits:", result.curvature_refits, "beyond the halo:", result.curvature_global_refits)


if __name__ == "__main__":
    main()

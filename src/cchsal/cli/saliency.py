"""The commands that compute the saliency of one input: ``saliency``, ``info``, ``demo``, ``sample``."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from cchsal.cli.common import (
    EXIT_OK, OPTION_OF, about, add_saliency_options, auto_or_int, check_folder_option, check_output, command, compute,
    method_options, neighbors_value, percent_or_fraction, read_surface, summary, write_result,
)
from cchsal._validate import as_rng, bbox_diagonal
from cchsal.ball_sampling import information_neighbors, resolve_neighbors
from cchsal.errors import InputError
from cchsal.io import mesh_problems, write
from cchsal.neighbors import neighbor_counts
from cchsal.settings import resolve_cch_settings
from cchsal.defaults import DEFAULT_METHOD, DEFAULT_QUANTIZATION, RADIUS_FRACTION, SEED_CLI, SPREAD_FRACTION
from cchsal.sampling import sample_by_saliency, sample_count
from cchsal.tiling import TILED_METHODS, saliency_file
import cchsal.data
from cchsal.methods import check_method_options
from cchsal.tiling.executors import check_local_workers, check_scheduler
from cchsal.tiling.files import OUTPUT_SUFFIXES

# --------------------------------------------------------------------------- saliency


def add_saliency(sub) -> None:
    p = command(
        sub, "saliency", run=run_saliency,
        help="compute the saliency of a mesh or point cloud",
        description=(
            "Compute saliency per vertex and write it out. The default, --method cch, is the regional CCH "
            "(benchmarks/log/saliency-default.md); --method cch-paper is the paper's CCH exactly (docs/method.rst, section 'CCH saliency')."
        ),
        examples=(
            "examples:\n"
            "  cchsal saliency bunny.obj -o bunny-saliency.ply\n"
            "  cchsal saliency bunny.obj -o bunny-paper.ply --method cch-paper\n"
            "  cchsal saliency scan.laz -o scan-saliency.laz --radius-frac 0.02\n"
            "  cchsal saliency cow.obj -o cow.npy --method lee\n\n"
            "The output format follows the suffix: .ply (faces, 'quality' scalar, colors),\n"
            ".npy/.csv (the values alone), .las/.laz (extra dimension 'saliency'), .xyz/.txt.\n"
            "Without -o, writes <input stem>.saliency.ply in the current folder."
        ),
    )  # fmt: skip
    p.add_argument("input", help="mesh (.obj .ply .off .stl) or point cloud (.ply .xyz .pts .txt .csv .npy .las .laz)")
    p.add_argument("-o", "--output", default=None, help="output file; format from the suffix")
    add_saliency_options(p)
    big = p.add_argument_group(
        "large clouds (tiled, out of core, in threads or on Dask; --method cch or cch-paper)",
        "Any of these switches to the tiled engine: the cloud is split into tiles with a halo of r (and the "
        "spread's ball), streamed from disk, and the result is identical to the in-memory one for "
        "--method cch (the default) and cch-paper. Output .las/.laz/.npy.",
    )
    big.add_argument("--tiles", type=auto_or_int("auto"), default=None, metavar="auto|N",
                     help="number of tiles (auto: by size)")  # fmt: skip
    where = big.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="a Dask scheduler such as tcp://host:8786 (its workers must see --work-dir); 'processes' for a local "
        "Dask cluster; 'threads' (the default) or 'sync' to run the tiles in this process",
    )  # fmt: skip
    where.add_argument("--workers", type=int, default=None, metavar="N", help="tiles computed at once locally (default: one per core)")
    big.add_argument("--work-dir", default=None, help="folder for the temporary tile files (default: the output's folder)")
    p.add_argument("--quiet", action="store_true", help="no progress or summary")


def _check_tiled(args, out: str) -> None:
    """The tiled engine's options, before anything is read."""

    check_output(out, [args.input], OUTPUT_SUFFIXES, f"tiled saliency writes {', '.join(OUTPUT_SUFFIXES[:-1])} or "
                 f"{OUTPUT_SUFFIXES[-1]}")  # fmt: skip
    if args.method not in TILED_METHODS:
        raise InputError(
            f"--tiles, --scheduler and --workers run --method {' or '.join(TILED_METHODS)}; got --method {args.method}"
        )
    if args.spread is not None and args.method != "cch":
        raise InputError(f"--spread applies to --method cch only; got --method {args.method}")
    if args.curvature not in ("auto", "quadric"):
        raise InputError("the tiled engine fits curvature by quadrics on the point cloud: use --curvature auto")
    if args.workers is not None:
        with about("--workers", {"n_workers": "--workers"}):
            check_local_workers(args.workers)
    if args.work_dir is not None:
        check_folder_option("--work-dir", args.work_dir)
    if args.scheduler not in (None, "threads", "processes", "sync"):
        try:  # an address: its form, and that a Dask scheduler answers there, before any reading
            check_scheduler(args.scheduler)
        except InputError as exc:
            raise InputError(f"--{exc}") from None


def _run_tiled(args, ui, out: str) -> int:

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if args.workers is not None and args.workers > cores:
        ui.warn(f"--workers {args.workers} is more than the {cores} core(s) of this machine: the workers compete for them")
    t0 = time.perf_counter()
    with about(args.input, {**OPTION_OF, "n_workers": "--workers", "tiles": "--tiles", "work_dir": "--work-dir"}):
        result = saliency_file(
            args.input, out, method=args.method, radius=args.radius, radius_fraction=args.radius_frac,
            spread=SPREAD_FRACTION if args.spread is None else args.spread, bins=args.bins,
            quantization=args.quantization, tiles=args.tiles or "auto", scheduler=args.scheduler,
            n_workers=args.workers, work_dir=args.work_dir, progress=ui.interactive,
            neighbors=("auto" if args.neighbors is None else args.neighbors) if args.method == "cch" else "all",
        )  # fmt: skip
    ui.say(f"input      {args.input}: {result.n_points:,} points, {result.n_tiles} tiles")
    ui.say(f"method     {result.method} (tiled)")
    neighbors = "" if result.method != "cch" else f"   neighbors {'auto' if args.neighbors is None else args.neighbors}"
    ui.say(f"radius     {result.radius:.6g}   bins {result.bins}   quantization {args.quantization}{neighbors}")
    ui.say(f"written    {out}")
    ui.say(f"time       {time.perf_counter() - t0:.2f} s")
    return EXIT_OK


def run_saliency(args, ui) -> int:
    out = args.output if args.output is not None else f"{Path(args.input).stem}.saliency.ply"
    tiled = args.tiles is not None or args.scheduler is not None or args.workers is not None
    if tiled:
        _check_tiled(args, out)
    else:
        check_output(out, [args.input])
    method_options(args)  # every option checked before any reading
    if tiled:
        return _run_tiled(args, ui, out)
    t0 = time.perf_counter()
    surface = read_surface(args.input, ui)
    result = compute(surface, args, ui)
    write_result(out, surface, result.saliency, ui)
    summary(ui, surface, result, out, time.perf_counter() - t0)
    return EXIT_OK


# --------------------------------------------------------------------------- info


def add_info(sub) -> None:

    p = command(
        sub, "info", run=run_info,
        help="describe a mesh or point cloud and its CCH parameters",
        description=(
            "Points, faces, bounding box, diameter, the CCH bins, the neighbor counts at the radius, and the "
            "pairs a pass of 'cchsal saliency' reads with --neighbors."
        ),
        examples="example:\n  cchsal info bunny.obj --radius-frac 0.04 --neighbors 512",
    )  # fmt: skip
    p.add_argument("input")
    radius = p.add_mutually_exclusive_group()
    radius.add_argument("--radius-frac", type=float, default=None, metavar="F", help=f"default {RADIUS_FRACTION:g}")
    radius.add_argument("--radius", type=float, default=None, metavar="R")
    p.add_argument("--neighbors", type=neighbors_value, default="auto", metavar="auto|N|all",
                   help="as in 'cchsal saliency': the pairs its passes read are reported (default auto)")  # fmt: skip
    p.add_argument("--quiet", action="store_true")


def run_info(args, ui) -> int:

    with about(None, OPTION_OF):  # before the input is read
        check_method_options("cch", radius=args.radius, radius_fraction=args.radius_frac)
    surface = read_surface(args.input, ui)
    points = surface.points
    with about(args.input, OPTION_OF):
        settings = resolve_cch_settings(points, radius=args.radius, radius_fraction=args.radius_frac, spread=None)
    lo, hi = points.min(axis=0), points.max(axis=0)
    print(f"file        {surface.path}")
    print(f"points      {len(points):,}")
    if surface.is_mesh:
        print(f"faces       {len(surface.faces):,}")
        problems = mesh_problems(points, surface.faces)
        print("mesh        " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in problems.items()))
    else:
        print("faces       none (point cloud)")
    if surface.attributes:
        print(f"attributes  {', '.join(sorted(surface.attributes))}")
    print(f"bbox min    {lo[0]:.6g} {lo[1]:.6g} {lo[2]:.6g}")
    print(f"bbox max    {hi[0]:.6g} {hi[1]:.6g} {hi[2]:.6g}")
    print(f"diameter    {bbox_diagonal(points):.6g} (bounding-box diagonal)")
    print(f"bins k      {settings.bins}")
    with ui.step("counting neighbors"):
        counts = neighbor_counts(points, settings.radius)
    q = np.percentile(counts, [0, 50, 100])
    print(f"radius      {settings.radius:.6g}")
    print(
        f"neighbors  min {q[0]:.0f}  median {q[1]:.0f}  mean {counts.mean():.1f}  max {q[2]:.0f}  "
        f"(ordered pairs {counts.sum():,}, self included)"
    )
    m = resolve_neighbors(args.neighbors)
    if m is None:
        print(f"reads       every pair per pass (--neighbors all): {counts.sum():,} (histogram, information, spread)")
    else:
        few = information_neighbors(m)
        spread, walks = np.minimum(counts, m + 1).sum(), np.minimum(counts, few + 1).sum()
        exact = "; every ball fits: the exact result" if few + 1 >= q[2] else ""
        print(
            f"reads       at most {walks:,} pairs in the histogram and the information passes, {spread:,} in the "
            f"spread's (--neighbors {args.neighbors}: {few} and {m} per ball{exact}); --neighbors all: {counts.sum():,} each"
        )
    return EXIT_OK


# --------------------------------------------------------------------------- demo


def sample_model_path() -> Path:
    """The Stanford bunny shipped inside the package (:mod:`cchsal.data`)."""

    return cchsal.data.path("stanford-bunny.obj")


def add_demo(sub) -> None:
    p = command(
        sub, "demo", run=run_demo,
        help="run CCH saliency on the shipped Stanford bunny",
        description="Compute CCH saliency of the Stanford bunny shipped with cchsal and write a colored PLY.",
        examples="example:\n  cchsal demo -o bunny-saliency.ply   # then open it in MeshLab or CloudCompare",
    )  # fmt: skip
    p.add_argument("-o", "--output", default="bunny-saliency.ply", help="default: bunny-saliency.ply")
    p.add_argument("--quiet", action="store_true")


def run_demo(args, ui) -> int:

    model = str(sample_model_path())
    args.input, args.method, args.curvature, args.quantization = model, DEFAULT_METHOD, "auto", DEFAULT_QUANTIZATION
    check_output(args.output, [model])
    t0 = time.perf_counter()
    surface = read_surface(model, ui)
    result = compute(surface, args, ui)
    write_result(args.output, surface, result.saliency, ui)
    summary(ui, surface, result, args.output, time.perf_counter() - t0)
    ui.say(f"open {args.output} in MeshLab or CloudCompare: the 'quality' scalar field is the saliency")
    return EXIT_OK


# --------------------------------------------------------------------------- sample


def add_sample(sub) -> None:
    p = command(
        sub, "sample", run=run_sample,
        help="keep a fraction of the points, chosen by saliency",
        description=(
            "Compute the saliency, keep a fraction of the points chosen by it (the paper's D(V), "
            "III-B) and write them as a point cloud with their attributes, their saliency and "
            "their index in the input."
        ),
        examples=(
            "examples:\n"
            "  cchsal sample bunny.obj -o bunny-10pc.ply --keep 10%\n"
            "  cchsal sample scan.laz -o scan-top.laz --keep 0.05 --mode top --method lee\n\n"
            "--mode weighted (default) draws without replacement with probability proportional to\n"
            "saliency (seeded by --seed); --mode top keeps the most salient points. The output keeps\n"
            "the input's order and per-point attributes; in PLY it adds 'quality' (the saliency)\n"
            "and 'source_index' (the point's index in the input)."
        ),
    )  # fmt: skip
    p.add_argument("input", help="mesh or point cloud, as for 'cchsal saliency'")
    p.add_argument("-o", "--output", required=True, help="output point cloud; format from the suffix")
    p.add_argument(
        "--keep", type=percent_or_fraction, required=True, metavar="P",
        help="fraction of the points to keep: 10%% or 0.1",
    )  # fmt: skip
    p.add_argument("--mode", choices=("weighted", "top"), default="weighted", help="default: weighted")
    p.add_argument("--seed", type=int, default=SEED_CLI, help=f"seed of --mode weighted (default {SEED_CLI})")
    add_saliency_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress or summary")


def run_sample(args, ui) -> int:

    check_output(args.output, [args.input])
    method_options(args)
    with about("--keep", {"fraction": "--keep"}):
        sample_count(1, args.keep)  # the fraction checked before the input is read
    with about("--seed", {"rng": "--seed"}):
        as_rng(args.seed)
    t0 = time.perf_counter()
    surface = read_surface(args.input, ui)
    result = compute(surface, args, ui)
    indices = sample_by_saliency(result.saliency, args.keep, mode=args.mode, rng=args.seed)
    kept = surface.subset(indices)
    kept.attributes.setdefault("source_index", indices)
    with ui.step(f"writing {args.output}"):
        write(args.output, kept, quality=result.saliency[indices], name="saliency")
    summary(ui, surface, result, None, time.perf_counter() - t0)
    ui.say(f"kept       {len(indices):,} of {surface.n_points:,} points ({args.mode}, {100 * args.keep:g}%)")
    ui.say(f"written    {args.output}")
    return EXIT_OK

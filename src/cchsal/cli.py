"""The ``cchsal`` command line: a thin layer over the library.

Each subcommand has an ``_add_<name>(subparsers)`` that declares its options and a
``_run_<name>(args, ui)`` that calls the library. Exit codes: 0 ok, 1 bad input (a file,
a value, a missing optional package), 2 internal error. Errors are one line on stderr,
without a traceback unless ``CCHSAL_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path

import numpy as np

from cchsal.errors import InputError

EXIT_OK, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 1 (bad input) on a usage error, not 2."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


class UI:
    """Progress and messages: rich on a terminal, quiet when piped or under --quiet."""

    def __init__(self, quiet: bool = False):
        self.quiet = quiet
        self.interactive = (not quiet) and sys.stderr.isatty()
        self._console = None
        if self.interactive:
            from rich.console import Console

            self._console = Console(stderr=True)

    @contextlib.contextmanager
    def step(self, text: str):
        """Show a spinner with ``text`` while the block runs (terminal only)."""
        if self._console is None:
            yield
            return
        with self._console.status(text):
            t0 = time.perf_counter()
            yield
        self._console.log(f"{text} [dim]({time.perf_counter() - t0:.2f} s)[/dim]")

    def say(self, text: str = ""):
        """Results for the user, on stdout; suppressed by --quiet."""
        if not self.quiet:
            print(text)

    def warn(self, text: str):
        """A warning on stderr, also when piped (it is not progress)."""
        print(f"cchsal: warning: {text}", file=sys.stderr)


def _percent_or_fraction(text: str) -> float:
    """'10%' -> 0.1, '0.1' -> 0.1."""
    try:
        value = float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a fraction like 0.1 or a percentage like 10%; got {text!r}") from exc
    return value


def _bins_arg(text: str):
    if text == "auto":
        return None
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected 'auto' or an integer >= 1; got {text!r}") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected 'auto' or an integer >= 1; got {text!r}")
    return value


def _read(path: str, ui: UI, *, kind: str = "auto"):
    from cchsal.io import mesh_problems, read

    with ui.step(f"reading {path}"):
        surface = read(path, kind=kind)
    if surface.is_mesh:
        problems = mesh_problems(surface.points, surface.faces)
        found = {k: v for k, v in problems.items() if v and k != "unreferenced_vertices"}
        if found:
            listed = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in found.items())
            ui.warn(f"{path}: {listed} (kept; they are skipped in the curvature sums)")
    return surface


def _check_output(out: str, inputs) -> None:
    target = Path(out)
    for path in inputs:
        if Path(path).exists() and target.exists() and target.resolve() == Path(path).resolve():
            raise InputError(f"{out}: the output would overwrite the input; choose another -o")
    if target.parent and not target.parent.exists():
        raise InputError(f"{out}: the folder {target.parent} does not exist")
    from cchsal.io import WRITE_SUFFIXES

    if target.suffix.lower() not in WRITE_SUFFIXES:
        raise InputError(
            f"{out}: unsupported output extension {target.suffix or '(none)'!r}; supported: {', '.join(WRITE_SUFFIXES)}"
        )


# --------------------------------------------------------------------------- saliency


def _add_saliency_options(p: argparse.ArgumentParser) -> None:
    from cchsal.defaults import DEFAULT_QUANTIZATION

    p.add_argument("--method", choices=("cch", "lee"), default="cch", help="saliency method (default: cch)")
    radius = p.add_mutually_exclusive_group()
    radius.add_argument(
        "--radius-frac", type=float, default=None, metavar="F",
        help="CCH ball radius as a fraction of the bounding-box diagonal (default 0.04)",
    )
    radius.add_argument("--radius", type=float, default=None, metavar="R", help="CCH ball radius in model units")
    p.add_argument("--bins", type=_bins_arg, default=None, metavar="auto|K", help="CCH bins (default auto: the paper's formula)")
    p.add_argument(
        "--curvature", default="auto",
        choices=("auto", "quadric", "angle_defect", "cotangent"),
        help="curvature estimator (default auto: quadric fit; angle_defect for CCH on meshes, cotangent for Lee)",
    )
    p.add_argument(
        "--quantization", choices=("uniform", "clipped"), default=DEFAULT_QUANTIZATION,
        help=f"CCH quantization (default {DEFAULT_QUANTIZATION}; 'uniform' is the paper's)",
    )


def _compute(surface, args, ui: UI):
    from cchsal.pipeline import saliency_details

    if args.radius_frac is not None and not args.radius_frac > 0:
        raise InputError(f"--radius-frac must be > 0; got {args.radius_frac}")
    if args.radius is not None and not args.radius > 0:
        raise InputError(f"--radius must be > 0; got {args.radius}")
    with ui.step(f"{args.method.upper()} saliency of {surface.n_points:,} points"):
        try:
            return saliency_details(
                surface,
                method=args.method,
                curvature=args.curvature,
                radius=args.radius,
                radius_fraction=args.radius_frac,
                bins=args.bins,
                quantization=args.quantization,
            )
        except (ValueError, TypeError) as exc:
            raise InputError(f"{surface.path}: {exc}") from exc


def _summary(ui: UI, surface, result, out: str | None, seconds: float) -> None:
    s = result.saliency
    ui.say(f"input      {surface.path}: {surface.n_points:,} points" + (f", {len(surface.faces):,} faces" if surface.is_mesh else ""))
    ui.say(f"method     {result.method} (curvature: {result.curvature_method})")
    if result.method == "cch":
        ui.say(f"radius     {result.radius:.6g}   bins {result.bins}   quantization {result.quantization}")
    q = np.percentile(s, [0, 50, 90, 100])
    ui.say(f"saliency   min {q[0]:.4g}  median {q[1]:.4g}  p90 {q[2]:.4g}  max {q[3]:.4g}  zero {np.mean(s == 0):.1%}")
    if out:
        ui.say(f"written    {out}")
    ui.say(f"time       {seconds:.2f} s")


def _default_output(path: str) -> str:
    return f"{Path(path).stem}.saliency.ply"


def _add_saliency(sub) -> None:
    p = sub.add_parser(
        "saliency",
        help="compute the saliency of a mesh or point cloud",
        description="Compute CCH (or Lee) saliency per vertex and write it out.",
        epilog=(
            "examples:\n"
            "  cchsal saliency bunny.obj -o bunny-saliency.ply\n"
            "  cchsal saliency scan.laz -o scan-saliency.laz --radius-frac 0.02\n"
            "  cchsal saliency cow.obj -o cow.npy --method lee\n\n"
            "The output format follows the suffix: .ply (faces, 'quality' scalar, colours),\n"
            ".npy/.csv (the values alone), .las/.laz (extra dimension 'saliency'), .xyz/.txt.\n"
            "Without -o, writes <input stem>.saliency.ply in the current folder."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", help="mesh (.obj .ply .off .stl) or point cloud (.ply .xyz .pts .txt .csv .npy .las .laz)")
    p.add_argument("-o", "--output", default=None, help="output file; format from the suffix")
    _add_saliency_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress or summary")
    p.set_defaults(run=_run_saliency)


def _write_result(out: str, surface, values, ui: UI, name: str = "saliency") -> None:
    from cchsal.io import write, write_scalar

    with ui.step(f"writing {out}"):
        if Path(out).suffix.lower() in (".npy", ".csv"):
            write_scalar(out, values, name=name)
        else:
            write(out, surface, quality=values, name=name)


def _run_saliency(args, ui: UI) -> int:
    out = args.output or _default_output(args.input)
    _check_output(out, [args.input])
    t0 = time.perf_counter()
    surface = _read(args.input, ui)
    result = _compute(surface, args, ui)
    _write_result(out, surface, result.saliency, ui)
    _summary(ui, surface, result, out, time.perf_counter() - t0)
    return EXIT_OK


# --------------------------------------------------------------------------- info


def _add_info(sub) -> None:
    p = sub.add_parser(
        "info",
        help="describe a mesh or point cloud and its CCH parameters",
        description="Points, faces, bounding box, diameter, the CCH bins and the neighbour counts at the radius.",
        epilog="example:\n  cchsal info bunny.obj --radius-frac 0.04",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input")
    radius = p.add_mutually_exclusive_group()
    radius.add_argument("--radius-frac", type=float, default=None, metavar="F", help="default 0.04")
    radius.add_argument("--radius", type=float, default=None, metavar="R")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=_run_info)


def _run_info(args, ui: UI) -> int:
    from cchsal._validate import bbox_diagonal
    from cchsal.cch import bins_for
    from cchsal.defaults import RADIUS_FRACTION
    from cchsal.io import mesh_problems
    from cchsal.neighbors import neighbor_counts

    surface = _read(args.input, ui)
    points = surface.points
    diagonal = bbox_diagonal(points)
    if args.radius is not None:
        radius = args.radius
    else:
        radius = (args.radius_frac if args.radius_frac is not None else RADIUS_FRACTION) * diagonal
    if not radius > 0:
        raise InputError(f"{args.input}: the radius must be > 0; got {radius} (are all points equal?)")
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
    print(f"diameter    {diagonal:.6g} (bounding-box diagonal)")
    print(f"bins k      {bins_for(len(points))}")
    with ui.step("counting neighbours"):
        counts = neighbor_counts(points, radius)
    q = np.percentile(counts, [0, 50, 100])
    print(f"radius      {radius:.6g}")
    print(
        f"neighbours  min {q[0]:.0f}  median {q[1]:.0f}  mean {counts.mean():.1f}  max {q[2]:.0f}  "
        f"(ordered pairs {counts.sum():,}, self included)"
    )
    return EXIT_OK


# --------------------------------------------------------------------------- demo


def sample_model_path() -> Path:
    """The Stanford bunny shipped with the repository (tests/data)."""
    here = Path(__file__).resolve()
    for base in (here.parent / "data", here.parents[2] / "tests" / "data"):
        candidate = base / "stanford-bunny.obj"
        if candidate.exists():
            return candidate
    raise InputError(
        "the sample model stanford-bunny.obj was not found (it ships in the repository's tests/data; "
        "run the demo from a source checkout)"
    )


def _add_demo(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run CCH saliency on the shipped Stanford bunny",
        description="Compute CCH saliency of the Stanford bunny shipped in the repository and write a coloured PLY.",
        epilog="example:\n  cchsal demo -o bunny-saliency.ply   # then open it in MeshLab or CloudCompare",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("-o", "--output", default="bunny-saliency.ply", help="default: bunny-saliency.ply")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=_run_demo)


def _run_demo(args, ui: UI) -> int:
    model = str(sample_model_path())
    args.input = model
    args.method, args.curvature, args.radius, args.radius_frac, args.bins = "cch", "auto", None, None, None
    from cchsal.defaults import DEFAULT_QUANTIZATION

    args.quantization = DEFAULT_QUANTIZATION
    _check_output(args.output, [model])
    t0 = time.perf_counter()
    surface = _read(model, ui)
    result = _compute(surface, args, ui)
    _write_result(args.output, surface, result.saliency, ui)
    _summary(ui, surface, result, args.output, time.perf_counter() - t0)
    ui.say(f"open {args.output} in MeshLab or CloudCompare: the 'quality' scalar field is the saliency")
    return EXIT_OK


# --------------------------------------------------------------------------- sample


def _add_sample(sub) -> None:
    p = sub.add_parser(
        "sample",
        help="keep a fraction of the points, chosen by saliency",
        description=(
            "Compute the saliency, keep a fraction of the points chosen by it (the paper's D(V), "
            "III-B) and write them as a point cloud with their attributes, their saliency and "
            "their index in the input."
        ),
        epilog=(
            "examples:\n"
            "  cchsal sample bunny.obj -o bunny-10pc.ply --keep 10%\n"
            "  cchsal sample scan.laz -o scan-top.laz --keep 0.05 --mode top --method lee\n\n"
            "--mode weighted (default) draws without replacement with probability proportional to\n"
            "saliency (seeded by --seed); --mode top keeps the most salient points. The output keeps\n"
            "the input's order and per-point attributes; in PLY it adds 'quality' (the saliency)\n"
            "and 'source_index' (the point's index in the input)."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", help="mesh or point cloud, as for 'cchsal saliency'")
    p.add_argument("-o", "--output", required=True, help="output point cloud; format from the suffix")
    p.add_argument(
        "--keep", type=_percent_or_fraction, required=True, metavar="P",
        help="fraction of the points to keep: 10%% or 0.1",
    )  # fmt: skip
    p.add_argument("--mode", choices=("weighted", "top"), default="weighted", help="default: weighted")
    p.add_argument("--seed", type=int, default=0, help="seed of --mode weighted (default 0)")
    _add_saliency_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress or summary")
    p.set_defaults(run=_run_sample)


def _subset_las(source, indices):
    """The laspy.LasData of the kept points, so that a LAS output keeps their records."""
    if source is None or not hasattr(source, "points") or not hasattr(source, "header"):
        return None
    import laspy

    return laspy.LasData(source.header.copy(), points=source.points[indices].copy())


def _run_sample(args, ui: UI) -> int:
    from cchsal.io import Surface, write
    from cchsal.register import sample_by_saliency

    if not 0 < args.keep <= 1:
        raise InputError(f"--keep must be in (0, 100%]; got {args.keep:g} ({100 * args.keep:g}%)")
    _check_output(args.output, [args.input])
    t0 = time.perf_counter()
    surface = _read(args.input, ui)
    result = _compute(surface, args, ui)
    indices = sample_by_saliency(result.saliency, args.keep, mode=args.mode, rng=args.seed)
    attributes = {name: np.asarray(values)[indices] for name, values in surface.attributes.items()}
    if "source_index" not in attributes:
        attributes["source_index"] = indices
    kept = Surface(surface.points[indices], None, attributes, surface.path, _subset_las(surface.source, indices))
    with ui.step(f"writing {args.output}"):
        write(args.output, kept, quality=result.saliency[indices], name="saliency")
    _summary(ui, surface, result, None, time.perf_counter() - t0)
    ui.say(f"kept       {len(indices):,} of {surface.n_points:,} points ({args.mode}, {100 * args.keep:g}%)")
    ui.say(f"written    {args.output}")
    return EXIT_OK


# --------------------------------------------------------------------------- experiment


def _add_experiment_registration(experiments) -> None:
    p = experiments.add_parser(
        "registration",
        help="ICP registration of saliency-sampled points (paper III-B, Fig. 9)",
        description=(
            "Sample each model by CCH, Lee, uniform random and voxel grid, rotate the sample and "
            "register it back with ICP; write CSV tables, Markdown tables and Fig. 9-style plots."
        ),
        epilog=(
            "examples:\n"
            "  cchsal experiment registration --out report/registration           # ~10-15 min\n"
            "  cchsal experiment registration --quick --out /tmp/registration      # < 1 min"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="report/registration", help="output folder (default report/registration)")
    p.add_argument("--quick", action="store_true", help="cow only, 4 fractions, 3 axes, 45-degree hard case")
    p.add_argument("--models", nargs="+", default=None, metavar="MODEL", help="cow, bunny, horse or mesh paths")
    p.add_argument("--fractions", nargs="+", type=_percent_or_fraction, default=None, metavar="P", help="e.g. 1%% 10%% 50%%")
    p.add_argument("--trials", type=int, default=None, help="axes per setting (default: per model, see the docs)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=_run_experiment_registration)


def _run_experiment_registration(args, ui: UI) -> int:
    from cchsal.experiments.registration import MODEL_FILES, run_registration_experiment

    for model in args.models or ():
        if model not in MODEL_FILES and not Path(model).exists():
            raise InputError(f"{model}: not one of {', '.join(MODEL_FILES)} and no such file")
    for fraction in args.fractions or ():
        if not 0 < fraction <= 1:
            raise InputError(f"--fractions must be in (0, 100%]; got {fraction:g}")
    if args.trials is not None and args.trials < 1:
        raise InputError(f"--trials must be >= 1; got {args.trials}")
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    result = run_registration_experiment(
        models=args.models, out_dir=args.out, fractions=args.fractions, quick=args.quick,
        trials=args.trials, seed=args.seed, plots=not args.no_plots, progress=progress,
    )  # fmt: skip
    for note in result.notes:
        ui.say(f"note       {note}")
    for name, path in result.files.items():
        ui.say(f"written    {path} ({name})")
    ui.say(f"time       {result.seconds:.0f} s")
    return EXIT_OK


#: `cchsal experiment <name>` builders; other experiments add theirs here.
_EXPERIMENTS = [_add_experiment_registration]


def _add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment",
        help="run one of the paper's experiments",
        description="Reproduce an experiment of the paper; each writes its tables and plots to --out.",
    )
    experiments = p.add_subparsers(dest="experiment", metavar="EXPERIMENT", parser_class=_Parser, required=True)
    for add in _EXPERIMENTS:
        add(experiments)


# --------------------------------------------------------------------------- reproduce


def _add_reproduce(sub) -> None:
    from cchsal.experiments.reproduce import STEPS

    p = sub.add_parser(
        "reproduce",
        help="remake every figure and table of the paper into an HTML/Markdown report",
        description=(
            "Run the figure functions and experiments and write OUT/index.html and OUT/index.md, each "
            "result beside the paper's caption and numbers, with its parameters, run time and command."
        ),
        epilog=(
            "examples:\n"
            "  cchsal reproduce --out report --quick        # a few minutes\n"
            "  cchsal reproduce --out report                # everything, full size\n"
            "  cchsal reproduce --out report --only fig3 fig5\n\n"
            f"steps: {', '.join(STEPS)}"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--quick", action="store_true", help="smaller inputs and fewer trials")
    p.add_argument("--only", nargs="+", default=None, metavar="STEP", choices=list(STEPS), help="run only these steps")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=_run_reproduce)


def _run_reproduce(args, ui: UI) -> int:
    from cchsal.experiments.reproduce import reproduce

    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    results = reproduce(args.out, quick=args.quick, only=args.only, progress=progress)
    failed = [r for r in results if r.status != "ok"]
    for r in results:
        ui.say(f"{r.name:9s} {r.status}  ({r.seconds:.1f} s)")
    ui.say(f"written    {Path(args.out) / 'index.html'} and index.md")
    return EXIT_INTERNAL if failed else EXIT_OK


# --------------------------------------------------------------------------- main

#: Subcommand builders, in the order --help lists them. Other modules' commands are
#: added by the functions below as they land.
_COMMANDS = [_add_saliency, _add_info, _add_demo, _add_sample, _add_experiment, _add_reproduce]


def build_parser() -> argparse.ArgumentParser:
    from cchsal import __version__

    parser = _Parser(
        prog="cchsal",
        description="Surface saliency of meshes and point clouds with curvature co-occurrence histograms.",
        epilog="example:\n  cchsal saliency bunny.obj -o bunny-saliency.ply\n\nRun 'cchsal COMMAND --help' for each command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"cchsal {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for add in _COMMANDS:
        add(sub)
    return parser


def main(argv=None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 bad input, 2 internal error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_INPUT
    ui = UI(quiet=getattr(args, "quiet", False))
    try:
        return args.run(args, ui)
    except InputError as exc:
        print(f"cchsal: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except ImportError as exc:
        print(f"cchsal: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("cchsal: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence: no traceback
        if os.environ.get("CCHSAL_DEBUG"):
            raise
        print(
            f"cchsal: internal error: {type(exc).__name__}: {exc} (set CCHSAL_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL

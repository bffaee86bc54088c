"""The paper's experiments and report: ``experiment registration|simplification|methods``, ``reproduce``."""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
from pathlib import Path

from cchsal.cli.common import EXIT_INTERNAL, EXIT_OK, Parser, about, command, percent_or_fraction, stderr_progress
from cchsal.errors import InputError
from cchsal.defaults import SEED_CLI
from cchsal.experiments import methods, registration, reproduce, simplification  # called through the module
from cchsal._validate import as_rng


@contextlib.contextmanager
def _output_folder(path):
    """A folder this run creates is removed again when the run fails or is interrupted.

    The experiments create ``--out`` before they check their inputs and write into it as
    they go: a refused flag left an empty folder, Ctrl-C a half-filled one. A folder that
    existed before is left as it is (its files are the user's).
    """
    if os.path.lexists(path) and not os.path.isdir(path):
        raise InputError(f"--out {path}: exists and is not a folder; give a folder (a missing one is created)")
    existed = os.path.lexists(path)
    try:
        yield
    except BaseException:
        if not existed and os.path.isdir(path):
            shutil.rmtree(path, ignore_errors=True)
        raise


def _check_seed(args) -> None:
    """--seed before any model is loaded (numpy would refuse a negative one mid-run)."""

    with about("--seed", {"rng": "--seed"}):
        as_rng(args.seed)


def _say_result(ui, result) -> int:
    """An :class:`cchsal.experiments.ExperimentResult`: its notes, files and time."""
    for note in result.notes:
        ui.say(f"note       {note}")
    for name, path in result.files.items():
        ui.say(f"written    {path} ({name})")
    ui.say(f"time       {result.seconds:.0f} s")
    return EXIT_OK


def _experiment_command(experiments, name, run, *, out, quick, models=False, seed=None, **text):
    """An experiment's parser with the options they share: --out, --quick, --quiet (and --models, --seed)."""
    p = command(experiments, name, run=run, **text)
    p.add_argument("--out", default=out, help=f"output folder (default {out})")
    p.add_argument("--quick", action="store_true", help=quick)
    if models:
        p.add_argument("--models", nargs="+", default=None, metavar="MODEL", help="cow, bunny, horse or mesh paths")
    if seed is not None:
        p.add_argument("--seed", type=int, default=SEED_CLI, help=seed)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def add_experiment_registration(experiments) -> None:
    p = _experiment_command(
        experiments, "registration", run_experiment_registration, out="report/registration",
        quick="cow only, 4 fractions, 3 axes, 45-degree hard case", models=True, seed="seed of the trials",
        help="ICP registration of saliency-sampled points (paper III-B, Fig. 9)",
        description=(
            "Sample each model by CCH, Lee, uniform random and voxel grid, rotate the sample and "
            "register it back with ICP; write CSV tables, Markdown tables and Fig. 9-style plots."
        ),
        examples=(
            "examples:\n"
            "  cchsal experiment registration --out report/registration           # ~10-15 min\n"
            "  cchsal experiment registration --quick --out /tmp/registration      # < 1 min"
        ),
    )  # fmt: skip
    p.add_argument("--fractions", nargs="+", type=percent_or_fraction, default=None, metavar="P", help="e.g. 1%% 10%% 50%%")
    p.add_argument("--trials", type=int, default=None, help="axes per setting (default: per model, see the docs)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def run_experiment_registration(args, ui) -> int:

    _check_seed(args)
    with about(None, ("fractions", "trials")), _output_folder(args.out):
        result = registration.run_registration_experiment(
            models=args.models, out_dir=args.out, fractions=args.fractions, quick=args.quick,
            trials=args.trials, seed=args.seed, plots=not args.no_plots, progress=stderr_progress(args),
        )  # fmt: skip
    return _say_result(ui, result)


def add_experiment_simplification(experiments) -> None:
    p = _experiment_command(
        experiments, "simplification", run_experiment_simplification, out="report/simplification",
        quick="cow only, 1000 faces, the default CCH plus one combination", models=True, seed="seed of the Metro samples",
        help="QEM, Lee-QEM and CCH-QEM with Metro errors (paper III-C, Figs. 10 and 11)",
        description=(
            "Simplify each model with QEM, Lee-QEM and CCH-QEM (eq. 7 as written and the normalized "
            "variant; CCH with each curvature estimator and quantization) to a sweep of targets; write "
            "a CSV of Metro errors, Markdown tables, Fig. 11-style plots, Fig. 10-style renders and the "
            "simplified meshes (PLY)."
        ),
        examples=(
            "examples:\n"
            "  cchsal experiment simplification --out report/simplification            # ~10 min\n"
            "  cchsal experiment simplification --quick --out /tmp/simplification       # < 1 min\n"
            "  cchsal experiment simplification --models bunny --targets 1000 2000"
        ),
    )  # fmt: skip
    p.add_argument("--targets", nargs="+", type=int, default=None, metavar="N", help="target faces (default 500 1000 2000 5000)")
    p.add_argument("--no-renders", action="store_true", help="skip the renders (plots and tables only)")


def run_experiment_simplification(args, ui) -> int:

    _check_seed(args)
    with about(None, ("targets",)), _output_folder(args.out):
        result = simplification.run_simplification_experiment(
            models=args.models, out_dir=args.out, targets=args.targets, quick=args.quick, seed=args.seed,
            renders=not args.no_renders, progress=stderr_progress(args),
        )  # fmt: skip
    return _say_result(ui, result)


def add_experiment_methods(experiments) -> None:
    _experiment_command(
        experiments, "methods", run_experiment_methods, out="report/methods",
        quick="smaller bump shapes and the cow only",
        help="every saliency method side by side: renders, bump precision under noise, stability, cost",
        description=(
            "Run every method of the method table (cchsal.experiments.methods.ROWS) on the shipped models and on "
            "the bumpy sphere with 0, 0.2, 0.5 and 1 %% noise (mesh and bare cloud); write methods.md with the "
            "bump precision, stability and cost tables and methods.png with the renders."
        ),
        examples=(
            "examples:\n"
            "  cchsal experiment methods --out benchmarks/log        # benchmarks/log/methods.md, tens of minutes\n"
            "  cchsal experiment methods --quick --out /tmp/methods  # smaller shapes, the cow only"
        ),
    )  # fmt: skip


def run_experiment_methods(args, ui) -> int:

    with _output_folder(args.out):
        result = methods.run_methods_experiment(args.out, quick=args.quick, progress=stderr_progress(args))
    return _say_result(ui, result)


#: `cchsal experiment <name>` builders; other experiments add theirs here.
EXPERIMENTS = [add_experiment_registration, add_experiment_simplification, add_experiment_methods]


def add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment",
        help="run one of the paper's experiments",
        description="Reproduce an experiment of the paper; each writes its tables and plots to --out.",
        epilog=(
            "examples:\n"
            "  cchsal experiment registration --quick --out /tmp/registration\n"
            "  cchsal experiment simplification --out report/simplification"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    experiments = p.add_subparsers(dest="experiment", metavar="EXPERIMENT", parser_class=Parser, required=True)
    for add in EXPERIMENTS:
        add(experiments)


# --------------------------------------------------------------------------- reproduce


def add_reproduce(sub) -> None:

    p = command(
        sub, "reproduce", run=run_reproduce,
        help="remake every figure and table of the paper into an HTML/Markdown report",
        description=(
            "Run the figure functions and experiments and write OUT/index.html and OUT/index.md, each "
            "result beside the paper's caption and numbers, with its parameters, run time and command."
        ),
        examples=(
            "examples:\n"
            "  cchsal reproduce --out report --quick        # a few minutes\n"
            "  cchsal reproduce --out report                # everything, full size\n"
            "  cchsal reproduce --out report --only fig3 fig5\n\n"
            f"steps: {', '.join(reproduce.STEPS)}"
        ),
    )  # fmt: skip
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--quick", action="store_true", help="smaller inputs and fewer trials")
    p.add_argument("--only", nargs="+", default=None, metavar="STEP", choices=list(reproduce.STEPS), help="run only these steps")
    p.add_argument("--quiet", action="store_true")


def run_reproduce(args, ui) -> int:
    with _output_folder(args.out):
        results = reproduce.reproduce(args.out, quick=args.quick, only=args.only, progress=stderr_progress(args))
    failed = [r for r in results if r.status != "ok"]
    for r in results:
        ui.say(f"{r.name:9s} {r.status}  ({r.seconds:.1f} s)")
    ui.say(f"written    {Path(args.out) / 'index.html'} and index.md")
    return EXIT_INTERNAL if failed else EXIT_OK

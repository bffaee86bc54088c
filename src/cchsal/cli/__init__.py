"""The ``cchsal`` command line: a thin layer over the library.

One module per command or command group; each has an ``add_<command>(subparsers)`` that
declares the options (with examples in ``--help``) and a ``run_<command>(args, ui)`` that
calls the library and prints:

==========================  ======================================================
module                      commands
==========================  ======================================================
``cli.saliency``            ``saliency`` (in memory or tiled), ``info``, ``demo``,
                            ``sample``
``cli.simplify``            ``simplify``, ``metro``
``cli.keypoints``           ``keypoints``, ``register``
``cli.render``              ``render``
``cli.evaluate``            ``evaluate``
``cli.experiment``          ``experiment registration|simplification|methods``,
                            ``reproduce``
``cli.compile``             ``compile`` (numba's cache filled ahead)
``cli.common``              what they share: progress (:class:`UI`), reading,
                            output checks, the saliency options, :func:`about`
==========================  ======================================================

Exit codes (docs/reliability.md): 0 ok; 1 bad input: a file, a value or option the
library refuses, a missing optional package, a usage error; 2 an internal error; 128 + n
for signal n. Errors are one line on stderr, without a traceback unless
``CCHSAL_DEBUG=1``. Validation lives in the library: :func:`main` is the one place
where what it raises for bad input becomes exit code 1.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings

from cchsal._signals import exit_code as signal_exit_code, terminate_like_interrupt
from cchsal.cli import compile, evaluate, experiment, keypoints, render, saliency, simplify
from cchsal.cli.common import EXIT_INPUT, EXIT_INTERNAL, EXIT_OK, UI, Blame, Parser, warnings_as_lines
from cchsal.errors import InputError, LeftoverWarning
from cchsal import __version__

__all__ = ["COMMANDS", "EXIT_INPUT", "EXIT_INTERNAL", "EXIT_OK", "UI", "build_parser", "main"]

#: Subcommand builders, in the order --help lists them.
COMMANDS = [
    saliency.add_saliency, saliency.add_info, saliency.add_demo, saliency.add_sample, simplify.add_simplify,
    simplify.add_metro, keypoints.add_keypoints, keypoints.add_register, render.add_render, evaluate.add_evaluate,
    experiment.add_experiment, experiment.add_reproduce, compile.add_compile,
]  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The ``cchsal`` parser with every command of :data:`COMMANDS`."""

    parser = Parser(
        prog="cchsal",
        description="Surface saliency of meshes and point clouds with curvature co-occurrence histograms.",
        epilog="example:\n  cchsal saliency bunny.obj -o bunny-saliency.ply\n\nRun 'cchsal COMMAND --help' for each command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"cchsal {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for add in COMMANDS:
        add(sub)
    return parser


def _prefer_openmp() -> None:
    """numba's OpenMP threads first, unless the user chose: pymeshlab and Open3D bundle an old
    libtbb that numba's TBB layer rejects with a warning on every run that loads them."""
    if "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
        import numba

        numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]


@contextlib.contextmanager
def _leftover_warnings(ui):
    """What a killed run left and this one removed: one ``cchsal: warning:`` line each."""
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, LeftoverWarning):
            ui.warn(str(message))
        else:
            shown(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.simplefilter("always", LeftoverWarning)
        warnings.showwarning = show
        yield


def _interrupt_behind(exc: BaseException):
    """The KeyboardInterrupt (Ctrl-C, or a signal as cchsal._signals.Terminated) that caused
    ``exc``, following its ``__cause__`` and ``__context__``; None if there is none."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ if exc.__cause__ is not None else exc.__context__
    return None


def main(argv=None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 bad input, 2 internal error, 128 + n on signal n)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_INPUT
    ui = UI(quiet=getattr(args, "quiet", False))
    _prefer_openmp()
    try:
        with terminate_like_interrupt(), warnings_as_lines(), _leftover_warnings(ui):
            return args.run(args, ui)
    except (InputError, Blame, ImportError) as exc:  # bad input: the one place it becomes exit code 1
        print(f"cchsal: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: cleanups have run
        print(f"cchsal: {exc or 'interrupted'}", file=sys.stderr)
        return signal_exit_code(exc)
    except MemoryError as exc:
        # the guards refuse sizes that cannot fit; what still runs out is too big an input
        print(f"cchsal: error: out of memory{f' ({exc})' if str(exc) else ''}; try a smaller input or "
              "the tiled engine (--tiles auto)", file=sys.stderr)  # fmt: skip
        return EXIT_INPUT
    except OSError as exc:
        # the user's file system: a missing folder, no permission, an immutable or full disk
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cchsal: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence: no traceback
        interrupt = _interrupt_behind(exc)
        if interrupt is not None:
            # a signal that landed in an import: Python wraps what __set_name__ raises (a
            # dataclass being defined) in RuntimeError, which said "internal error" (exit 2)
            print(f"cchsal: {interrupt or 'interrupted'}", file=sys.stderr)
            return signal_exit_code(interrupt)
        if os.environ.get("CCHSAL_DEBUG"):
            raise
        print(
            f"cchsal: internal error: {type(exc).__name__}: {exc} (set CCHSAL_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL

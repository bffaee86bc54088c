"""``cchsal compile``: fill numba's cache ahead, so that the first real run does not compile."""

from __future__ import annotations

import time

from cchsal.cli.common import EXIT_OK, command
from cchsal.precompile import compile_kernels


def add_compile(sub) -> None:
    p = command(
        sub, "compile", run=run_compile,
        help="compile the numba kernels ahead (for container and CI images)",
        description=(
            "Compile cchsal's numba kernels into numba's cache now, so that the first 'cchsal saliency' "
            "after an install starts as fast as any later one. Without it the first run compiles what it "
            "needs by itself (a few seconds to tens of seconds, once). The cache is numba's: NUMBA_CACHE_DIR, "
            "else __pycache__ beside the package, else a per-user folder; it serves this CPU and this version "
            "of cchsal."
        ),
        examples=(
            "examples:\n"
            "  cchsal compile            # what 'cchsal saliency' runs (cch, cch-paper; meshes, clouds)\n"
            "  cchsal compile --all      # also lee, the tiled engine, keypoints, simplify, the experiments\n"
            "  NUMBA_CACHE_DIR=/opt/cchsal-cache cchsal compile --all   # in a Dockerfile"
        ),
    )  # fmt: skip
    p.add_argument("--all", action="store_true", dest="everything", help="every kernel of the package")
    p.add_argument("--quiet", action="store_true", help="no progress")


def run_compile(args, ui) -> int:
    # imported here: it loads every part of the package, which no other command's start needs

    started = time.perf_counter()
    steps = compile_kernels(everything=args.everything, progress=lambda name: ui.say(f"compiling  {name}"))
    ui.say(f"compiled   the kernels of {len(steps)} steps in {time.perf_counter() - started:.1f} s")
    return EXIT_OK

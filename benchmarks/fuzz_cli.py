"""CLI-level fuzz campaign: mutated files of every format through `cchsal info` and
`cchsal saliency`, each in its own process under a memory cap and a time limit.

A case passes when the process exits 0, or exits 1 with a one-line message on stderr that
names the file; anything else (exit 2, a signal, a traceback, the time limit, the memory
cap, a file left behind) is a failure and is printed with the mutation that caused it.

    .venv/bin/python benchmarks/fuzz_cli.py --cases 300 --seed 0

``--flags N`` runs every command instead with one or two numeric flags set to hostile values
(0, -1, nan, inf, 1e308, 1e-308, 1e20, 1e6, text, empty, ...) on a small sphere; a case
passes on exit 0, or exit 1 with one line (or argparse's usage and its one error line).

    .venv/bin/python benchmarks/fuzz_cli.py --flags 200 --seed 0
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from test_fuzz import FORMATS, _mutate, _scaled_header, seed  # noqa: E402

MUTATIONS = ["truncate", "flip", "garbage", "duplicate_line", "drop_line", "header_x1000", "header_x1e9"]
MEMORY_CAP = 4 << 30
TIME_LIMIT = 120


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def run_case(data: bytes, suffix: str, command: str):
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, f"case{suffix}")
        with open(path, "wb") as handle:
            handle.write(data)
        argv = [sys.executable, "-m", "cchsal", command, path, "--quiet"]
        if command == "saliency":
            argv += ["-o", os.path.join(folder, "out.npy")]
        started = time.perf_counter()
        try:
            done = subprocess.run(argv, capture_output=True, text=True, timeout=TIME_LIMIT, preexec_fn=_limit)
        except subprocess.TimeoutExpired:
            return "timeout", "", time.perf_counter() - started
        seconds = time.perf_counter() - started
        left = sorted(set(os.listdir(folder)) - {f"case{suffix}", "out.npy"})
        errors = [line for line in done.stderr.splitlines() if not line.startswith("cchsal: warning:")]
        if left:
            return "left files", " ".join(left), seconds
        if done.returncode == 0:
            return "ok", "", seconds
        if done.returncode == 1 and len(errors) == 1 and path in errors[0] and "Traceback" not in done.stderr:
            return "input error", "", seconds
        return f"exit {done.returncode}", done.stderr.strip().splitlines()[-1:] and done.stderr.strip()[-300:], seconds


# --------------------------------------------------------------------------- hostile flags

#: Values tried for a numeric flag: bounds, non-finite, overflowing, absurd and not numbers.
HOSTILE_VALUES = ["0", "-1", "nan", "inf", "-inf", "1e308", "1e-308", "99999999999999999999", "1e6", "abc", "",
                  "0.5", "3"]  # fmt: skip
#: Each command with its arguments (IN: a 162-vertex sphere PLY, V: its values .npy, OUT: the
#: case's folder) and the flags that take a number.
FLAG_COMMANDS = [
    (["saliency", "IN", "-o", "OUT/s.npy"], ["--radius", "--radius-frac", "--bins", "--spread"]),
    (["saliency", "IN", "-o", "OUT/s.npy", "--method", "cch-paper", "--scheduler", "sync"], ["--tiles", "--radius"]),
    (["saliency", "IN", "-o", "OUT/s.npy", "--method", "lee"], ["--bins", "--radius", "--spread"]),
    (["info", "IN"], ["--radius", "--radius-frac"]),
    (["sample", "IN", "-o", "OUT/k.ply"], ["--keep", "--seed", "--radius"]),
    (["simplify", "IN", "-o", "OUT/m.ply", "--faces", "100"], ["--faces", "--cap", "--rank-start"]),
    (["simplify", "IN", "-o", "OUT/m.ply", "--faces", "100", "--weight-mode", "paper"], ["--lam", "--alpha-percentile"]),
    (["metro", "IN", "IN"], ["--samples", "--seed"]),
    (["keypoints", "IN", "-o", "OUT/k.npy"], ["--count", "--fraction", "--radius", "--threshold", "--smoothing"]),
    (["register", "IN", "IN"], ["--max-distance"]),
    (["render", "IN", "-o", "OUT/r.png", "--scalar", "V"], ["--size"]),
    (["evaluate", "V", "V"], ["--top"]),
]


def run_argv(arguments, folder, inputs):
    """One CLI run in ``folder``: its outcome, as :func:`run_case` judges it, for flags."""
    argv = [sys.executable, "-m", "cchsal", *arguments, "--quiet"]
    started = time.perf_counter()
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=TIME_LIMIT, preexec_fn=_limit, cwd=folder)
    except subprocess.TimeoutExpired:
        return "timeout", " ".join(arguments), time.perf_counter() - started
    seconds = time.perf_counter() - started
    left = sorted(set(os.listdir(folder)) - set(inputs))
    for name in left:  # outputs of a successful run are fine; anything hidden is a temporary file
        if name.startswith(".") or done.returncode != 0:
            return "left files", f"{' '.join(arguments)}: {name}", seconds
        os.unlink(os.path.join(folder, name))
    errors = [line for line in done.stderr.splitlines() if not line.startswith("cchsal: warning:")]
    if done.returncode == 0:
        return "ok", "", seconds
    usage = errors and errors[0].startswith("usage:") and errors[-1].startswith("cchsal")
    if done.returncode == 1 and "Traceback" not in done.stderr and (usage or len(errors) == 1):
        return "refused", "", seconds
    return f"exit {done.returncode}", f"{' '.join(arguments)}: {done.stderr.strip()[-300:]}", seconds


def flag_campaign(cases: int, rng) -> tuple:
    from cchsal.io import write_ply
    from cchsal.synthetic import sphere_mesh

    outcomes, failures, seconds = collections.Counter(), [], []
    with tempfile.TemporaryDirectory() as folder:
        points, faces = sphere_mesh(1.0, subdivisions=2)
        write_ply(os.path.join(folder, "in.ply"), points, faces)
        np.save(os.path.join(folder, "v.npy"), np.abs(points[:, 0]) + 0.1)
        inputs = ["in.ply", "v.npy"]
        for case in range(cases):
            template, flags = FLAG_COMMANDS[case % len(FLAG_COMMANDS)]
            arguments = [{"IN": "in.ply", "V": "v.npy"}.get(a, a).replace("OUT", ".") for a in template]
            for flag in rng.choice(flags, size=min(len(flags), 1 + int(rng.integers(2))), replace=False):
                value = str(rng.choice(HOSTILE_VALUES))
                arguments += [flag, f"{value}x{value}" if flag == "--size" else value]
            outcome, detail, took = run_argv(arguments, folder, inputs)
            seconds.append(took)
            outcomes[outcome] += 1
            if outcome not in ("ok", "refused"):
                failures.append((case, outcome, detail))
    return outcomes, failures, seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--flags", type=int, default=0, metavar="N",
                        help="instead of mutated files: N runs of every command with hostile flag values")  # fmt: skip
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    if args.flags:
        outcomes, failures, seconds = flag_campaign(args.flags, rng)
        print(f"{args.flags} flag cases (seed {args.seed}), median {np.median(seconds):.2f} s per case")
        print(f"{'outcome':<14}{'cases':>7}")
        for outcome, count in sorted(outcomes.items()):
            print(f"{outcome:<14}{count:>7}")
        for failure in failures:
            print("FAIL", *failure)
        return 1 if failures else 0
    outcomes = collections.Counter()
    failures = []
    seconds = []
    for case in range(args.cases):
        name = FORMATS[case % len(FORMATS)]
        kind = MUTATIONS[int(rng.integers(len(MUTATIONS)))]
        data = seed(name)
        if kind.startswith("header"):
            factor = 1000 if kind == "header_x1000" else 10**9
            scaled = _scaled_header(name, data, factor) if name not in (".obj", ".xyz", ".csv", "ascii.stl") else None
            mutated = scaled if scaled is not None else _mutate(data, "duplicate_line", float(rng.random()), 0)
        else:
            mutated = _mutate(data, kind, float(rng.random()), int(rng.integers(256)))
        command = "info" if case % 2 == 0 else "saliency"
        outcome, detail, took = run_case(mutated, name.replace("ascii", ""), command)
        seconds.append(took)
        outcomes[outcome] += 1
        if outcome not in ("ok", "input error"):
            failures.append((case, name, kind, command, outcome, detail))
    print(f"{args.cases} cases (seed {args.seed}), median {np.median(seconds):.2f} s per case")
    print(f"{'outcome':<14}{'cases':>7}")
    for outcome, count in sorted(outcomes.items()):
        print(f"{outcome:<14}{count:>7}")
    for failure in failures:
        print("FAIL", *failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

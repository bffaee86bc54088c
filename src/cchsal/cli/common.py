"""What the ``cchsal`` commands share: the parser class, progress, errors, reading, options.

A command only parses, calls the library and prints. The library refuses bad values with a
ValueError/TypeError naming its argument; a command marks the calls that work on a file or
an option with :func:`about`, and :func:`cchsal.cli.main` turns what they raise into one
line and exit code 1 (:class:`Blame`). Checks that stay here are about the command line
itself: which options go together, which output suffix a command writes.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from cchsal.errors import InputError
from cchsal import ball_sampling, cch, curvature, lee, regional, smooth
from cchsal.ball_sampling import AUTO_NEIGHBORS
from cchsal.defaults import DEFAULT_METHOD, DEFAULT_QUANTIZATION, RADIUS_FRACTION, SPREAD_FRACTION
from cchsal.io import MESH_SUFFIXES, WRITE_SUFFIXES, mesh_problems, read, write, write_scalar
from cchsal.methods import METHODS, check_method_options, curvature_choices, get
from cchsal.pipeline import saliency_details
import cchsal._jit as jit
from cchsal.diagnostics import result_warnings

EXIT_OK, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2

__all__ = [
    "EXIT_INPUT", "EXIT_INTERNAL", "EXIT_OK", "Blame", "Parser", "UI", "about", "add_saliency_options",
    "auto_or_int", "check_output", "compute", "method_help", "percent_or_fraction", "read_mesh", "read_surface",
    "stderr_progress", "summary", "write_result",
]  # fmt: skip


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's error convention: one line ``cchsal: error: ...`` in the
    command line's words with a pointer to ``--help``, exit code 1 (bad input), not 2 with
    the whole usage block; and option values that look negative (``--keep -5%``,
    ``--radius -1e3``) taken as values, not as unknown options."""

    def error(self, message):
        hint = f"see '{self.prog} --help'"
        self.exit(EXIT_INPUT, f"cchsal: error: {usage_words(message)} ({hint})\n")

    def parse_args(self, args=None, namespace=None):
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:  # named by the command they were given to, not by the top-level parser
            command = " ".join(getattr(parsed, dest) for dest in ("command", "experiment") if getattr(parsed, dest, None))
            prog = f"{self.prog} {command}".strip()
            listed = " ".join(extras)
            self.exit(EXIT_INPUT, f"cchsal: error: unknown option or extra value: {listed} (see '{prog} --help')\n")
        return parsed

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(self._values_that_look_negative(args), namespace)

    def _values_that_look_negative(self, args: list) -> list:
        """``--opt -5%`` as ``--opt=-5%`` when ``--opt`` takes one value and ``-5%`` is no option."""
        takes_one = {o for a in self._actions if a.nargs is None and a.option_strings for o in a.option_strings}
        known = {o for a in self._actions for o in a.option_strings}
        joined, k = [], 0
        while k < len(args):
            word = args[k]
            if word == "--":
                joined += args[k:]
                break
            following = args[k + 1] if k + 1 < len(args) else None
            if (word in takes_one and following is not None and following.startswith("-") and len(following) > 1
                    and following.split("=", 1)[0] not in known):  # fmt: skip
                joined.append(f"{word}={following}")
                k += 2
                continue
            joined.append(word)
            k += 1
        return joined


_ARGPARSE_WORDS = [
    (re.compile(r"^argument ([^:]+): "), r"\1: "),
    (re.compile(r"invalid int value: (.*)$"), r"expected an integer; got \1"),
    (re.compile(r"invalid float value: (.*)$"), r"expected a number; got \1"),
    (re.compile(r"^(?:COMMAND|EXPERIMENT): invalid choice: (.*) \(choose from (.*)\)$"), r"unknown command \1; choose from \2"),
    (re.compile(r"invalid choice: (.*) \(choose from (.*)\)$"), r"unknown value \1; choose from \2"),
    (re.compile(r"expected one argument$"), "expected a value after it"),
    (re.compile(r"expected at least one argument$"), "expected one or more values after it"),
    (re.compile(r"not allowed with argument (.*)$"), r"cannot be given with \1"),
    (re.compile(r"^the following arguments are required: (.*)$"), r"required but not given: \1"),
]


def usage_words(message: str) -> str:
    """An argparse message in the CLI's words (``argument --faces: invalid int value: 'x'``
    becomes ``--faces: expected an integer; got 'x'``)."""
    for pattern, replacement in _ARGPARSE_WORDS:
        message = pattern.sub(replacement, message)
    return message


def command(sub, name: str, *, help: str, description: str, examples: str, run):
    """A subcommand's parser, with its examples as the epilog and ``run(args, ui)`` to call."""
    parser = sub.add_parser(name, help=help, description=description, epilog=examples,
                            formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.set_defaults(run=run)
    return parser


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

    def note(self, text: str):
        """A passing remark on stderr, on a terminal only (never under --quiet or a pipe)."""
        if self._console is not None:
            self._console.print(text, style="dim", soft_wrap=True, markup=False)

    def warn(self, text: str):
        """A warning on stderr, also when piped (it is not progress)."""
        print(f"cchsal: warning: {text}", file=sys.stderr)


@contextlib.contextmanager
def warnings_as_lines():
    """Every warning raised while a command runs becomes one ``cchsal: warning:`` line on
    stderr, as it happens (the library says what a result means through warnings: a
    constant field, an empty selection; a third-party warning gets the same one line
    instead of Python's file-and-line block). Python's default ignores stay."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"cchsal: warning: {' '.join(str(message).split())}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category)
        warnings.filterwarnings("ignore", module=r"numba(\.|$)")  # its performance hints
        warnings.showwarning = show
        yield


def stderr_progress(args):
    """The experiments' line-by-line progress on stderr: on a terminal only, like every
    command's progress (None when piped or under --quiet)."""
    if args.quiet or not sys.stderr.isatty():
        return None
    return lambda line: print(line, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- errors


class Blame(Exception):
    """A library ValueError/TypeError on its way to :func:`cchsal.cli.main`, with the file
    or option it is about: main prints ``subject: message`` and exits 1 (see :func:`about`).

    With ``cli_words``, the library's name for the option (``target_faces must be an
    integer >= 1``) becomes the option (``--faces must be an integer >= 1``): the user
    typed the option, not the keyword (see :func:`in_cli_words`).
    """

    def __init__(self, subject: str, error: Exception, *, cli_words: bool = False, keyword: str | None = None,
                 options: dict | None = None):  # fmt: skip
        text = in_cli_words(subject, str(error), keyword) if cli_words else f"{subject}: {error}"
        text = keywords_in_cli_words(text, options or {})
        super().__init__(text)
        self.error = error


# "radius must be", "size width must be", "max_normal_turn must be": the library's name first
_LIBRARY_NAME = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)(?= (?:[a-z]+ )?must )")


def in_cli_words(option: str, message: str, keyword: str | None = None) -> str:
    """``message`` about ``option`` with the library's name for it (``keyword``, or the
    name a "NAME must ..." message starts with) replaced by the option.

    >>> in_cli_words("--faces", "target_faces must be an integer >= 1; got 0")
    '--faces must be an integer >= 1; got 0'
    >>> in_cli_words("--radius-frac", "radius_fraction 10 puts 1e12 pairs; give a smaller radius_fraction", "radius_fraction")
    '--radius-frac 10 puts 1e12 pairs; give a smaller --radius-frac'
    >>> in_cli_words("--tiles", "tiles=9 for 500 points: at most 1 tiles", "tiles")
    '--tiles=9 for 500 points: at most 1 tiles'
    >>> in_cli_words("--faces", "the mesh has 10 faces")
    '--faces: the mesh has 10 faces'
    """
    match = _LIBRARY_NAME.match(message)
    keyword = keyword or (match.group(1) if match else None)
    if keyword and "_" in keyword:  # an identifier: every mention of it
        message = re.sub(rf"(?<![\w-]){re.escape(keyword)}(?![\w-])", option, message)
    elif keyword and message.startswith((keyword + " ", keyword + "=")):
        message = option + message[len(keyword) :]
    if keyword:  # the advice: "give a smaller radius"
        message = re.sub(rf"\b(a (?:smaller|larger|positive)) {re.escape(keyword)}\b", rf"\1 {option}", message)
    return message if message.startswith(option) else f"{option}: {message}"


@contextlib.contextmanager
def about(subject, options=None):
    """Mark the library calls in the block as working on ``subject`` (a file or an option).

    The library raises ValueError/TypeError for bad values, with a message naming the
    argument; :func:`cchsal.cli.main` turns them into one line naming ``subject`` too, exit
    code 1. ``options`` maps the library's keyword names to the CLI options they come
    from (``{"target_faces": "--faces"}``; a sequence means the same names,
    ``count`` from ``--count``): a message about one of them names the option instead.
    An InputError that already starts with its subject passes through unchanged; with
    ``subject=None`` every InputError does (it names its file: an experiment's model),
    and other errors not about one of ``options`` name no subject.
    """
    if options is not None and not isinstance(options, dict):
        options = {name: f"--{name.replace('_', '-')}" for name in options}
    try:
        yield
    except (ValueError, TypeError) as exc:
        named = re.match(r"[A-Za-z_]\w*", str(exc))  # "tiles=5 for ...", "radius must ..."
        first = named.group(0) if named else ""
        option = (options or {}).get(first)
        blamed = option or (None if subject is None else str(subject))
        if blamed is None and isinstance(exc, InputError):
            raise
        if isinstance(exc, InputError) and str(exc).startswith(str(blamed)):
            raise
        if blamed is None:
            raise InputError(str(exc)) from exc
        # an option's own check speaks of the option: "--faces must be ...", not "--faces: target_faces must"
        about_option = option is not None or (blamed.startswith("--") and not isinstance(exc, InputError))
        raise Blame(blamed, exc, cli_words=about_option, keyword=first if option else None, options=options) from exc


# --------------------------------------------------------------------------- argument types


def percent_or_fraction(text: str) -> float:
    """'10%' -> 0.1, '0.1' -> 0.1 (the range is checked by the function it is passed to)."""
    try:
        return float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a fraction like 0.1 or a percentage like 10%; got {text!r}") from exc


def auto_or_int(auto):
    """An argparse type: ``"auto"`` -> ``auto``, else an integer >= 1."""
    return words_or_int({"auto": auto})


def words_or_int(words: dict):
    """An argparse type: a key of ``words`` -> its value, else an integer >= 1."""
    expected = ", ".join(repr(word) for word in words)

    def parse(text: str):
        if text in words:
            return words[text]
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise argparse.ArgumentTypeError(f"expected {expected} or an integer >= 1; got {text!r}")
        return value

    return parse


# --------------------------------------------------------------------------- files


def read_surface(path: str, ui: UI, *, kind: str = "auto"):
    """:func:`cchsal.io.read` with a spinner and a warning for the mesh defects it keeps."""

    with ui.step(f"reading {path}"):
        surface = read(path, kind=kind)
    if surface.is_mesh:
        problems = mesh_problems(surface.points, surface.faces)
        # unreferenced vertices are ordinary points; coincident ones get their own warning
        found = {k: v for k, v in problems.items() if v and k not in ("unreferenced_vertices", "coincident_vertices")}
        if found:
            listed = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in found.items())
            ui.warn(f"{path}: {listed} (kept; they are skipped in the curvature sums)")
    return surface


def read_mesh(path: str, ui: UI):
    """:func:`read_surface` of a file that must hold faces."""
    surface = read_surface(path, ui)
    if not surface.is_mesh:
        raise InputError(f"{path}: is a point cloud (no faces); this command needs a triangle mesh")
    return surface


def check_output(out: str, inputs, suffixes=None, expected: str | None = None) -> None:
    """Refuse an output that would overwrite an input, sits in a missing folder, or has a
    suffix the command does not write (``suffixes``; default :data:`cchsal.io.WRITE_SUFFIXES`)."""

    if not str(out).strip():
        raise InputError("-o: the output file name is empty")
    target = Path(out)
    suffix = target.suffix.lower()
    if suffixes is not None and suffix not in suffixes:
        raise InputError(f"{out}: {expected}; got {suffix or '(none)'!r}")
    for path in inputs:
        if Path(path).exists() and target.exists() and target.resolve() == Path(path).resolve():
            raise InputError(f"{out}: the output would overwrite the input; choose another -o")
    if target.parent and not target.parent.exists():
        raise InputError(f"{out}: the folder {target.parent} does not exist")
    # what the atomic write would find out only after the work: say it before
    if target.parent.is_dir() and not os.access(target.parent, os.W_OK | os.X_OK):
        raise InputError(f"{out}: cannot write in the folder {target.parent} (permission denied)")
    if target.is_file() and not os.access(target, os.W_OK):
        raise InputError(f"{out}: the file exists and is read-only; remove it or choose another name")
    if suffixes is None and suffix in MESH_SUFFIXES and suffix not in WRITE_SUFFIXES:
        raise InputError(f"{out}: {suffix[1:].upper()} holds no per-point values; write them to .ply (on the mesh), "
                         ".npy or .csv")  # fmt: skip
    if suffixes is None and suffix not in WRITE_SUFFIXES:
        raise InputError(f"{out}: unsupported output extension {suffix or '(none)'!r}; supported: {', '.join(WRITE_SUFFIXES)}")


def keywords_in_cli_words(message: str, options: dict) -> str:
    """A library warning with ``keyword=value`` (``target_faces=800``) saying the options
    instead (``--faces 800``): for the warnings a command prints."""
    for keyword, option in options.items():
        message = re.sub(rf"(?<![\w-]){re.escape(keyword)}=", f"{option} ", message)
    return message


def check_folder_option(option: str, path: str) -> None:
    """An option naming an existing folder (``--work-dir``): refused before any work if it is not one."""
    if not os.path.lexists(path):
        raise InputError(f"{option} {path}: the folder does not exist")
    if not os.path.isdir(path):
        raise InputError(f"{option} {path}: is not a folder")


def check_existing_file(option: str, path: str, expected: str = "") -> None:
    """An option naming an input file (``--mask m.npy``): refused before any work if it is missing."""
    if not os.path.lexists(path):
        raise InputError(f"{option} {path}: no such file{f' ({expected})' if expected else ''}")


def write_result(out: str, surface, values, ui: UI, name: str = "saliency") -> None:
    """Per-point values alone (``.npy``/``.csv``) or on the surface (every other suffix)."""

    with ui.step(f"writing {out}"):
        if Path(out).suffix.lower() in (".npy", ".csv"):
            write_scalar(out, values, name=name)
        else:
            write(out, surface, quality=values, name=name)


# --------------------------------------------------------------------------- saliency options


def method_help(default: str = DEFAULT_METHOD) -> str:

    listed = "; ".join(f"{row.name}: {row.summary}" for row in METHODS.values())
    return f"saliency method (default: {default}): {listed}"


def add_saliency_options(p: argparse.ArgumentParser) -> None:
    """--method and the CCH options of the commands that compute a saliency."""

    p.add_argument("--method", choices=tuple(METHODS), default=DEFAULT_METHOD, help=method_help())
    radius = p.add_mutually_exclusive_group()
    radius.add_argument(
        "--radius-frac", type=float, default=None, metavar="F",
        help=f"CCH ball radius as a fraction of the bounding-box diagonal (default {RADIUS_FRACTION:g})",
    )  # fmt: skip
    radius.add_argument("--radius", type=float, default=None, metavar="R", help="CCH ball radius in model units")
    p.add_argument("--bins", type=auto_or_int(None), default=None, metavar="auto|K",
                   help="CCH bins (default auto: the paper's formula)")  # fmt: skip
    p.add_argument(
        "--curvature", default="auto", choices=curvature_choices(),
        help="curvature estimator (default auto: the quadric fit, on meshes and point clouds alike); on meshes also "
        "angle_defect (Gaussian: the CCH methods, absk) or cotangent (mean: lee, absh)",
    )  # fmt: skip
    p.add_argument(
        "--quantization", choices=("uniform", "clipped"), default=DEFAULT_QUANTIZATION,
        help=f"CCH quantization (default {DEFAULT_QUANTIZATION}; 'uniform' is the paper's)",
    )  # fmt: skip
    p.add_argument(
        "--spread", type=float, default=None, metavar="F",
        help=f"regional CCH (--method cch): Gaussian spread sigma as a fraction of the radius (default "
        f"{SPREAD_FRACTION:g}; 0: none)",
    )  # fmt: skip
    p.add_argument(
        "--neighbors", type=neighbors_value, default=None, metavar="auto|N|all",
        help=f"regional CCH (--method cch): neighbors read per ball. auto (default: {AUTO_NEIGHBORS}) or N samples "
        "each ball reproducibly (at most N for the spread, N/4 for the histogram and the information): the time "
        "grows with the points, not with the balls, for an estimate of the exact result (Pearson r >= 0.99 "
        "measured, docs/neighbors.md); all reads every pair, the exact regional CCH, whose time grows as N^2",
    )  # fmt: skip


#: An argparse type for --neighbors: ``auto``, ``all`` or an integer >= 1.
neighbors_value = words_or_int({"auto": "auto", "all": "all"})


#: CLI option (argparse dest) -> keyword of the saliency methods; each method gets the
#: ones its function takes (cchsal.methods.Method.options), the others do not apply to it.
METHOD_OPTIONS = {
    "radius": "radius", "radius_frac": "radius_fraction", "bins": "bins", "quantization": "quantization",
    "spread": "spread", "neighbors": "neighbors",
}  # fmt: skip
#: ...and back, for the messages: a library keyword -> the option it came from.
OPTION_OF = {keyword: f"--{dest.replace('_', '-')}" for dest, keyword in METHOD_OPTIONS.items()}


def method_options(args) -> dict:
    """The options of ``args`` that the chosen saliency method takes, their values checked
    (no geometry needed: the commands call this before they read the input)."""

    takes = get(args.method).options
    if getattr(args, "spread", None) is not None and "spread" not in takes:
        raise InputError(f"--spread applies to --method cch only; got --method {args.method}")
    if getattr(args, "neighbors", None) is not None and args.method != "cch":  # cluster's neighbors= is its k-NN
        raise InputError(f"--neighbors applies to --method cch only; got --method {args.method}")
    options = {}
    for dest, keyword in METHOD_OPTIONS.items():
        value = getattr(args, dest, None)
        if value is None or (dest == "quantization" and value == DEFAULT_QUANTIZATION):
            continue
        if keyword not in takes:  # silently dropped, the user would get an answer to another question
            users = " or ".join(name for name, row in METHODS.items() if keyword in row.options)
            raise InputError(f"--{dest.replace('_', '-')} applies to --method {users} only; got --method {args.method}")
        options[keyword] = value
    with about(None, {**OPTION_OF, "curvature": "--curvature"}):
        check_method_options(args.method, getattr(args, "curvature", "auto") or "auto", **options)
    return options


#: The estimators that need faces (the others fit quadrics to points).
MESH_CURVATURES = ("angle_defect", "cotangent")


def compute(surface, args, ui: UI):
    """:func:`cchsal.saliency_details` of ``surface`` with the options of ``args``."""

    # the numba-heavy methods; the others compile little or nothing and say nothing
    regional_stages = (cch, regional, smooth) if getattr(args, "neighbors", None) == "all" else (ball_sampling,)
    stages = {"cch": regional_stages, "cch-paper": (cch,), "lee": (lee,)}.get(args.method)
    if stages is not None and ui.interactive and jit.first_run(curvature, *stages):
        ui.note("compiling kernels (first run only)… `cchsal compile` does it ahead, e.g. in a container image")

    options = method_options(args)
    if not surface.is_mesh and args.curvature in MESH_CURVATURES:
        raise InputError(f"{surface.path}: --curvature {args.curvature} needs a triangle mesh and this is a point cloud; "
                         "use --curvature quadric (or auto)")  # fmt: skip
    with ui.step(f"{args.method.upper()} saliency of {surface.n_points:,} points"), about(surface.path, OPTION_OF):
        result = saliency_details(surface, method=args.method, curvature=args.curvature, **options)
    # what the field means, for every command that computes one (saliency, sample, simplify, demo)
    for message in result_warnings(surface.points, surface.faces, result):
        ui.warn(f"{surface.path}: {message}")
    return result


def _format_value(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, tuple):
        return ",".join(_format_value(v) for v in value)
    return str(value)


def summary(ui: UI, surface, result, out: str | None, seconds: float) -> None:
    """The input, the method and its parameters, the saliency's quantiles, the output."""
    s = result.saliency
    faces = f", {len(surface.faces):,} faces" if surface.is_mesh else ""
    ui.say(f"input      {surface.path}: {surface.n_points:,} points{faces}")
    ui.say(f"method     {result.method} (curvature: {result.curvature_method})")
    if result.parameters:
        (first, value), *rest = result.parameters.items()
        ui.say(f"{first:10s} {_format_value(value)}" + "".join(f"   {k} {_format_value(v)}" for k, v in rest))
    share = getattr(result, "sampled_share", None)
    if share is not None:
        ui.say("sampled    none: every ball was read whole (--neighbors is at least 4 times the largest ball), "
               "so this is the exact regional CCH" if share == 0
               else f"sampled    {share:.1%} of the balls (--neighbors all reads every pair)")  # fmt: skip
    q = np.percentile(s, [0, 50, 90, 100])
    ui.say(f"saliency   min {q[0]:.4g}  median {q[1]:.4g}  p90 {q[2]:.4g}  max {q[3]:.4g}  zero {np.mean(s == 0):.1%}")
    if out:
        ui.say(f"written    {out}")
    ui.say(f"time       {seconds:.2f} s")

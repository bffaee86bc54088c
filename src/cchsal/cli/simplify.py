"""The mesh commands: ``simplify`` (saliency-weighted QEM) and ``metro`` (its error)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from cchsal.cli.common import (
    EXIT_OK, about, check_output, command, compute, keywords_in_cli_words, method_options, read_mesh,
)
from cchsal.errors import InputError
from cchsal._validate import as_rng, normal_turn, positive_int
from cchsal.defaults import (
    MAX_NORMAL_TURN_CLI, MAX_NORMAL_TURN_EQ7, QEM_ALPHA_PERCENTILE, QEM_LAMBDA, QEM_PLACEMENT, QEM_PLACEMENT_EQ7,
    QEM_WEIGHT_MODE as DEFAULT_WEIGHT_MODE, RANK_FULL_REDUCTION, RANK_WEIGHT_CAP, RANK_WEIGHT_START,
    SEED_CLI, SIMPLIFY_CCH_CURVATURE, SIMPLIFY_CCH_QUANTIZATION, SIMPLIFY_WEIGHTS_CLI,
)
from cchsal.distance import metro
from cchsal.io import MESH_SUFFIXES, read_values, write
from cchsal.methods import METHODS, curvature_choices
from cchsal.simplification import PLACEMENTS, WEIGHT_MODES, rank_reduction, saliency_weights, simplify

#: The library keywords that `cchsal simplify` passes straight from an option.
_SIMPLIFY_OPTIONS = {
    "target_faces": "--faces", "lam": "--lam", "alpha_percentile": "--alpha-percentile", "cap": "--cap",
    "start_percentile": "--rank-start", "placement": "--placement", "max_normal_turn": "--max-normal-turn",
    "mode": "--weight-mode",
}  # fmt: skip


def add_simplify(sub) -> None:
    p = command(
        sub, "simplify", run=run_simplify,
        help="simplify a mesh by saliency-weighted quadric edge collapse (CCH-QEM)",
        description=(
            "Collapse edges by Garland-Heckbert quadric error (QEM) down to --faces triangles, each "
            "vertex quadric weighted by its saliency as in the paper (III-C, eq. 7), and write the "
            "simplified mesh (PLY, OBJ, OFF or STL, by the output's suffix)."
        ),
        examples=(
            "examples:\n"
            "  cchsal simplify bunny.obj -o bunny-1k.ply --faces 1000                  # CCH-QEM\n"
            "  cchsal simplify bunny.obj -o bunny-qem.ply --faces 1000 --weights none   # plain QEM\n"
            "  cchsal simplify cow.obj -o cow-lee.ply --faces 1000 --weights lee        # Lee-QEM\n"
            "  cchsal saliency cow.obj -o cow.npy && cchsal simplify cow.obj -o cow-1k.ply --faces 1000 --weights cow.npy\n"
            "  cchsal metro bunny.obj bunny-1k.ply                                      # its error\n\n"
            "--weights: cch or lee (computed here), none (plain QEM), or FILE.npy holding one saliency\n"
            "value >= 0 per vertex of the input.\n"
            f"--weight-mode rank (default {DEFAULT_WEIGHT_MODE}): W = 1 for the least salient --rank-start %\n"
            "of the vertices, rising linearly with the saliency's rank to --cap at the most salient one\n"
            "(the cap scaled down when fewer than half of the faces are removed);\n"
            "overall Metro error within 1.15x of plain QEM and the salient regions' error below 0.85x in 27\n"
            "of 28 benchmark runs (benchmarks/log/results-simplification.md). --weight-mode normalized: eq. 7 on S / mean(S), every weight\n"
            "at least 1. --weight-mode paper: eq. 7 as the paper writes it (W = lam*S if S >= alpha, else\n"
            "S), which gives a zero quadric to every vertex with S = 0; CCH saliency is exactly 0 on about\n"
            "half of the bunny, and that half collapses into a few large triangles (Hausdorff error about\n"
            "15 % of the diagonal at 1000 faces; see benchmarks/log/results-simplification.md). A closed mesh loses\n"
            "two faces per collapse, so an odd --faces gives one face less.\n"
            f"--max-normal-turn (default {MAX_NORMAL_TURN_CLI:g} degrees, also with --weights none; {MAX_NORMAL_TURN_EQ7:g}, the\n"
            "paper's flip test, with --weight-mode paper): a collapse that turns a remaining face's normal\n"
            "further is rejected, so that a vertex cannot slide along a crease and drag faces across it."
        ),
    )  # fmt: skip
    p.add_argument("input", help="triangle mesh (.obj .ply .off .stl)")
    p.add_argument("-o", "--output", required=True, help="output mesh: .ply, .obj, .off or .stl (binary)")
    p.add_argument("--faces", type=int, required=True, metavar="N", help="target number of faces")
    p.add_argument("--weights", default=SIMPLIFY_WEIGHTS_CLI, metavar="METHOD|none|FILE.npy",
                   help=f"vertex weights: a saliency method ({', '.join(METHODS)}), none, or a .npy file "
                   f"(default: {SIMPLIFY_WEIGHTS_CLI}, the saliency default)")  # fmt: skip
    p.add_argument(
        "--weight-mode", choices=WEIGHT_MODES, default=DEFAULT_WEIGHT_MODE,
        help=f"saliency -> weight (default {DEFAULT_WEIGHT_MODE}; 'paper' is eq. 7 as written)",
    )  # fmt: skip
    p.add_argument("--cap", type=float, default=None,
                   help=f"largest weight of --weight-mode rank (default {RANK_WEIGHT_CAP:g}; scaled down when "
                   "fewer than half the faces are removed)")  # fmt: skip
    p.add_argument("--rank-start", type=float, default=None, metavar="P",
                   help=f"percentile where the rank ramp starts (default {RANK_WEIGHT_START:g})")
    p.add_argument(
        "--placement", choices=PLACEMENTS, default=None,
        help=f"merged vertex at the weighted quadric's minimum, or at the plain one's (weights then only "
        f"reorder collapses); default {QEM_PLACEMENT} with --weight-mode rank, {QEM_PLACEMENT_EQ7} (the paper's) "
        "with eq. 7",
    )  # fmt: skip
    p.add_argument(
        "--max-normal-turn", type=float, default=None, metavar="DEG",
        help=f"largest turn of a face's normal a collapse may cause, in (0, 90] degrees; default "
        f"{MAX_NORMAL_TURN_CLI:g}, {MAX_NORMAL_TURN_EQ7:g} (the paper's flip test) with --weight-mode paper",
    )  # fmt: skip
    p.add_argument("--lam", type=float, default=None, help=f"eq. 7's lambda (default {QEM_LAMBDA:g})")
    p.add_argument(
        "--alpha-percentile", type=float, default=None, metavar="P",
        help=f"eq. 7's alpha as a percentile of the saliency (default {QEM_ALPHA_PERCENTILE:g})",
    )  # fmt: skip
    p.add_argument(
        "--curvature", default=None, choices=curvature_choices(),
        help=f"curvature estimator of --weights cch (default {SIMPLIFY_CCH_CURVATURE}, as 'cchsal saliency') "
        "or lee (default auto)",
    )  # fmt: skip
    p.add_argument(
        "--quantization", default=None, choices=("uniform", "clipped"),
        help=f"CCH quantization of --weights cch (default {SIMPLIFY_CCH_QUANTIZATION}, as 'cchsal saliency')",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress or summary")


def _weights_kind(args) -> str:
    """``--weights`` as a method name, ``"none"`` or ``"file"``; the options that go with it checked."""

    kind = args.weights.lower() if args.weights.lower() in (*METHODS, "none") else "file"
    if args.curvature is not None and (kind not in METHODS or METHODS[kind].curvature is None):
        with_curvature = " or ".join(n for n, m in METHODS.items() if m.curvature)
        raise InputError(f"--curvature applies to --weights {with_curvature} only")
    if args.quantization is not None and (kind not in METHODS or "quantization" not in METHODS[kind].options):
        quantized = " or ".join(n for n, m in METHODS.items() if "quantization" in m.options)
        raise InputError(f"--quantization applies to --weights {quantized} only")
    expected = f"expected {', '.join(METHODS)}, none or a .npy file"
    if kind == "file" and not os.path.lexists(args.weights):
        raise InputError(f"--weights {args.weights}: no such file ({expected})")
    if kind == "file" and Path(args.weights).suffix.lower() != ".npy":
        raise InputError(f"--weights {args.weights}: {expected}")
    return kind


def _saliency_options(kind, args) -> None:
    """``args`` as the saliency options of ``--weights METHOD``, checked (before any reading)."""

    args.method, args.radius, args.radius_frac, args.bins, args.spread = kind, None, None, None, None
    args.curvature = args.curvature or (SIMPLIFY_CCH_CURVATURE if kind == "cch" else "auto")
    args.quantization = args.quantization or SIMPLIFY_CCH_QUANTIZATION
    method_options(args)


def _saliency_values(kind, surface, args, ui):
    """The saliency that weights the quadrics, and how it was found (for the summary)."""

    if kind == "file":
        with about("--weights"):
            return read_values(args.weights, surface.n_points, name="saliency", non_negative=True), f"from {args.weights}"
    result = compute(surface, args, ui)
    quantization = f", quantization {result.quantization}" if result.quantization is not None else ""
    return result.saliency, f"{kind} (curvature {result.curvature_method}{quantization})"


def run_simplify(args, ui) -> int:
    import warnings



    check_output(args.output, [args.input], MESH_SUFFIXES,
                 f"the simplified mesh is written as {', '.join(MESH_SUFFIXES[:-1])} or {MESH_SUFFIXES[-1]}")  # fmt: skip
    kind = _weights_kind(args)
    if args.placement is None:  # the rank weights' placement; eq. 7 keeps the paper's
        args.placement = QEM_PLACEMENT if args.weight_mode == "rank" else QEM_PLACEMENT_EQ7
    if args.max_normal_turn is None:  # the measured bound; --weight-mode paper keeps the paper's flip test
        args.max_normal_turn = MAX_NORMAL_TURN_EQ7 if args.weight_mode == "paper" else MAX_NORMAL_TURN_CLI
    with about("--weight-mode", _SIMPLIFY_OPTIONS):  # the weight options, before any work
        positive_int(args.faces, "target_faces")
        saliency_weights(np.ones(1), **_weight_options(args))
        normal_turn(args.max_normal_turn)
    if kind not in ("none", "file"):
        _saliency_options(kind, args)
    t0 = time.perf_counter()
    surface = read_mesh(args.input, ui)
    with about(args.input, _SIMPLIFY_OPTIONS):
        reduction = rank_reduction(len(surface.faces), args.faces)
    saliency_text, weights = "none (plain QEM)", None
    if kind != "none":
        values, saliency_text = _saliency_values(kind, surface, args, ui)
        options = _weight_options(args, reduction)
        with about(f"--weights {args.weights}", _SIMPLIFY_OPTIONS):
            weights = saliency_weights(values, **options)
    steps = f"simplifying {len(surface.faces):,} -> {args.faces:,} faces"
    with ui.step(steps), warnings.catch_warnings(record=True) as caught, about(args.input, _SIMPLIFY_OPTIONS):
        warnings.simplefilter("always")
        points, faces = simplify(surface.points, surface.faces, target_faces=args.faces, weights=weights,
                                 placement=args.placement, max_normal_turn=args.max_normal_turn)  # fmt: skip
    for warning in caught:
        ui.warn(keywords_in_cli_words(str(warning.message), _SIMPLIFY_OPTIONS))
    with ui.step(f"writing {args.output}"):
        write(args.output, points, faces)

    ui.say(f"input      {surface.path}: {surface.n_points:,} points, {len(surface.faces):,} faces")
    ui.say(f"saliency   {saliency_text}")
    if weights is not None:
        used = np.unique(surface.faces)
        ui.say(
            f"weights    {args.weight_mode} ({_weights_text(args, reduction)}), placement {args.placement}; "
            f"min {weights[used].min():.3g}  max {weights[used].max():.3g}  zero {np.mean(weights[used] == 0):.1%}"
        )
    else:
        ui.say("weights    none")
    ui.say(f"collapses  rejected if a face turns by more than {args.max_normal_turn:g} degrees")
    ui.say(f"output     {len(points):,} vertices, {len(faces):,} faces")
    ui.say(f"written    {args.output}")
    ui.say(f"time       {time.perf_counter() - t0:.2f} s")
    return EXIT_OK


def _weight_options(args, reduction=None) -> dict:
    """The keywords of :func:`cchsal.simplification.saliency_weights` that the options give."""
    options = dict(cap=args.cap, start_percentile=args.rank_start, lam=args.lam, alpha_percentile=args.alpha_percentile,
                   reduction=reduction if args.weight_mode == "rank" else None)  # the library refuses what the mode does not use
    return {"mode": args.weight_mode, **{name: value for name, value in options.items() if value is not None}}


def _weights_text(args, reduction) -> str:

    if args.weight_mode == "rank":
        cap = RANK_WEIGHT_CAP if args.cap is None else args.cap
        start = RANK_WEIGHT_START if args.rank_start is None else args.rank_start
        return (f"cap {cap:g} x min(1, {reduction:.2f} of the faces removed / {RANK_FULL_REDUCTION:g}), "
                f"ramp from the {start:g}th percentile")  # fmt: skip
    lam = QEM_LAMBDA if args.lam is None else args.lam
    alpha = QEM_ALPHA_PERCENTILE if args.alpha_percentile is None else args.alpha_percentile
    return f"lam {lam:g}, alpha = {alpha:g}th percentile"


# --------------------------------------------------------------------------- metro


def add_metro(sub) -> None:
    p = command(
        sub, "metro", run=run_metro,
        help="Metro geometric error between two meshes (e.g. original and simplified)",
        description=(
            "Sample each mesh on its vertices, edges and faces and measure the exact distance of every "
            "sample to the other mesh (Metro, Cignoni et al. 1998): max, mean and RMS both ways, absolute "
            "and as a fraction of A's bounding-box diagonal, and the Hausdorff distance."
        ),
        examples=(
            "examples:\n"
            "  cchsal metro bunny.obj bunny-1k.ply\n"
            "  cchsal metro cow.obj cow-1k.ply --samples 500000 --seed 1\n\n"
            "A -> B samples A and measures the distances to B; B -> A the reverse. The mean and RMS\n"
            "are area-weighted (face samples); the max also covers vertex and edge samples. Needs libigl."
        ),
    )  # fmt: skip
    p.add_argument("a", metavar="A", help="first mesh (the original)")
    p.add_argument("b", metavar="B", help="second mesh (e.g. the simplified one)")
    p.add_argument("--samples", type=int, default=None, metavar="N", help="face samples per direction (default 10 per face)")
    p.add_argument("--seed", type=int, default=SEED_CLI, help=f"seed of the sample positions (default {SEED_CLI})")
    p.add_argument("--quiet", action="store_true", help="no progress (the results are still printed)")


def run_metro(args, ui) -> int:

    with about("--samples"):  # before the meshes are read
        if args.samples is not None:
            positive_int(args.samples, "samples")
    with about("--seed", {"rng": "--seed"}):
        as_rng(args.seed)
    a = read_mesh(args.a, ui)
    b = read_mesh(args.b, ui)
    with ui.step("measuring"), about(f"{args.a} / {args.b}", {"samples": "--samples", "rng": "--seed"}):
        result = metro(a.points, a.faces, b.points, b.faces, samples=args.samples, rng=args.seed)
    diagonal = result.diagonal

    def relative(value):
        return f"{value / diagonal:.4e}" if diagonal > 0 else "nan"

    print(f"A          {a.path}: {a.n_points:,} points, {len(a.faces):,} faces, bbox diagonal {diagonal:.6g}")
    print(f"B          {b.path}: {b.n_points:,} points, {len(b.faces):,} faces")
    print(f"{'':10s} {'max':>11s} {'mean':>11s} {'rms':>11s}   {'max/diag':>10s} {'mean/diag':>10s} {'rms/diag':>10s}")
    for label, key in (("A -> B", "ab"), ("B -> A", "ba")):
        mx, mean, rms = (getattr(result, f"{kind}_{key}") for kind in ("max", "mean", "rms"))
        print(
            f"{label:10s} {mx:11.4e} {mean:11.4e} {rms:11.4e}   {relative(mx):>10s} {relative(mean):>10s} {relative(rms):>10s}"
        )
    print(f"{'Hausdorff':10s} {result.hausdorff:11.4e} {'':11s} {'':11s}   {relative(result.hausdorff):>10s}")
    return EXIT_OK

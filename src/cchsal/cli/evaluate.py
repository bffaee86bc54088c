"""The scoring command: ``evaluate`` (CC, SIM, KLD, AUC, NSS against a ground truth)."""

from __future__ import annotations

import json
import math

from pathlib import Path

from cchsal.cli.common import EXIT_OK, about, check_existing_file, command, percent_or_fraction, read_surface
from cchsal.errors import InputError
from cchsal.evaluate import DEFAULT_TOP, evaluate, load_mask, load_values, top_fraction


#: What `evaluate` reads as values alone (every other suffix is a surface with its values).
VALUE_SUFFIXES = (".npy", ".csv", ".txt")


def add_evaluate(sub) -> None:

    p = command(
        sub, "evaluate", run=run_evaluate,
        help="score a saliency field against ground truth (CC, SIM, KLD, AUC, NSS)",
        description=(
            "Compare a saliency field with a ground truth such as a per-face eye-fixation density. "
            "Per-vertex values become per-face values as the mean of each face's corners; per-face "
            "values become per-vertex values as the area-weighted mean of the incident faces."
        ),
        examples=(
            "examples:\n"
            "  cchsal saliency bunny.obj -o bunny.npy\n"
            "  cchsal evaluate bunny.npy fixations.npy --mesh bunny.obj            # scored per face\n"
            "  cchsal evaluate bunny.saliency.ply truth.csv --on vertices --top 0.1\n"
            "  cchsal evaluate scan.npy truth.npy --mesh scan.ply --mask front.npy\n\n"
            "Value files: .npy (1-D array), .csv/.txt (one number per line, optional header), or a\n"
            "surface file with a per-vertex 'quality' property (as 'cchsal saliency -o X.ply' writes).\n"
            "Where each field lives (vertices or faces) follows from its length. Lower KLD is better;\n"
            "the other metrics are higher-is-better (AUC chance 0.5, NSS chance 0)."
        ),
    )  # fmt: skip
    p.add_argument("saliency", help="saliency values (.npy .csv .txt, or a .ply with 'quality')")
    p.add_argument("ground_truth", help="ground-truth values, per vertex or per face")
    p.add_argument("--on", choices=("faces", "vertices"), default=None,
                   help="elements to score on a mesh (default: where the ground truth lives)")  # fmt: skip
    p.add_argument("--mesh", default=None, help="the mesh both fields belong to (default: the saliency .ply's own)")
    p.add_argument("--top", type=percent_or_fraction, default=DEFAULT_TOP, metavar="F",
                   help=f"share of the ground truth counted as positives by AUC and NSS (default {DEFAULT_TOP})")
    p.add_argument("--mask", default=None, metavar="FILE",
                   help=".npy of booleans (one per scored element) or of indices: the elements to score")
    p.add_argument("--json", action="store_true", help="print the scores as one JSON object")
    p.add_argument("--quiet", action="store_true")


def run_evaluate(args, ui) -> int:

    with about("--top", {"top": "--top"}):  # the options, before any file is read
        top_fraction(args.top)
    if args.mask is not None:
        check_existing_file("--mask", args.mask)
    if args.mesh is not None:
        check_existing_file("--mesh", args.mesh)
    if args.on is not None and args.mesh is None and Path(args.saliency).suffix.lower() in VALUE_SUFFIXES:
        raise InputError(f"--on needs a mesh: give --mesh MESH ({args.saliency} holds values only)")
    saliency, saliency_surface = load_values(args.saliency)
    truth, _ = load_values(args.ground_truth)
    points = faces = None
    if args.mesh is not None:
        mesh = read_surface(args.mesh, ui)
        points, faces = mesh.points, mesh.faces
    elif saliency_surface is not None:
        points, faces = saliency_surface.points, saliency_surface.faces
    mask = None
    if args.mask is not None:
        with about("--mask"):
            mask = load_mask(args.mask)
    if args.on is not None and faces is None:
        raise InputError("--on needs a mesh: give --mesh MESH (or a saliency .ply with faces)")
    if faces is None and len(saliency) != len(truth):  # the library's advice (ground_truth_points) is no option here
        raise InputError(
            f"{args.saliency} holds {len(saliency):,} values and {args.ground_truth} {len(truth):,}; without a mesh "
            "they must match element for element: give --mesh MESH to score per-vertex against per-face values"
        )
    with about(f"{args.saliency} vs {args.ground_truth}", ("top", "mask")):
        result = evaluate(saliency, truth, points=points, faces=faces, on=args.on, top=args.top, mask=mask)
    if args.json:  # strict JSON: an undefined metric is null, never a bare NaN
        scores = {key: None if isinstance(value, float) and math.isnan(value) else value
                  for key, value in result.as_dict().items()}  # fmt: skip
        print(json.dumps(scores, allow_nan=False))
        return EXIT_OK
    ui.say(f"scored     {result.elements:,} {result.on} ({result.positives:,} positives: top {result.top:g})")
    for name, value, better in (("CC", result.cc, "higher"), ("SIM", result.sim, "higher"),
                                ("KLD", result.kld, "lower"), ("AUC", result.auc, "higher"),
                                ("NSS", result.nss, "higher")):  # fmt: skip
        ui.say(f"{name:10s} {'undefined' if math.isnan(value) else f'{value:.4f}'}   ({better} is better)")
    return EXIT_OK

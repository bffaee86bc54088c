"""The keypoint commands: ``keypoints`` (salient keypoints) and ``register`` (RANSAC on them, then ICP)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from cchsal.cli.common import EXIT_OK, about, check_output, command, method_help, percent_or_fraction, read_surface
from cchsal._validate import positive
from cchsal.defaults import KEYPOINT_METHOD, REGISTRATION_INIT_CLI
from cchsal.io import atomic_open, write_ply
from cchsal.keypoint_detection import NMS_RADIUS_SPACINGS, check_keypoint_options, keypoints
from cchsal.methods import METHODS, check_method_options
from cchsal.registration import register


def add_keypoints(sub) -> None:

    p = command(
        sub, "keypoints", run=run_keypoints,
        help="salient keypoints: the most salient point of each neighborhood",
        description=(
            "Compute the saliency, keep the points that are the most salient of their ball "
            "(non-maximum suppression), strongest first. Writes their indices (.npy) or their "
            "coordinates with the saliency as 'quality' (.ply, for viewing)."
        ),
        examples=(
            "examples:\n"
            "  cchsal keypoints bunny.obj -o bunny-keypoints.ply --count 300\n"
            "  cchsal keypoints scan.ply -o keypoints.npy --fraction 1% --method lee --radius 0.002\n\n"
            f"The suppression radius defaults to {NMS_RADIUS_SPACINGS:g} point spacings (median nearest-neighbor\n"
            "distance). Without --count or --fraction every local maximum is written."
        ),
    )  # fmt: skip
    p.add_argument("input", help="mesh or point cloud, as for 'cchsal saliency'")
    p.add_argument("-o", "--output", required=True, help="OUT.npy (indices, int64) or OUT.ply (keypoints)")
    how_many = p.add_mutually_exclusive_group()
    how_many.add_argument("--count", type=int, default=None, metavar="M", help="number of keypoints")
    how_many.add_argument(
        "--fraction", type=percent_or_fraction, default=None, metavar="F", help="fraction of the points (0.01 or 1%%)"
    )
    p.add_argument("--method", choices=tuple(METHODS), default=KEYPOINT_METHOD, help=method_help(KEYPOINT_METHOD))
    p.add_argument("--radius", type=float, default=None, metavar="R", help="suppression radius in model units")
    p.add_argument("--threshold", type=float, default=None, metavar="T", help="keep responses above T only")
    p.add_argument(
        "--smoothing", type=float, default=None, metavar="SIGMA", help="Gaussian-smooth the saliency first (model units)"
    )
    p.add_argument("--quiet", action="store_true")


def run_keypoints(args, ui) -> int:

    check_output(args.output, [args.input], (".npy", ".ply"), "keypoints are written as .npy (indices) or .ply (points)")
    options = ("count", "fraction", "radius", "threshold", "smoothing")
    with about(None, options):  # before the input is read
        check_keypoint_options(count=args.count, fraction=args.fraction, radius=args.radius, threshold=args.threshold,
                               smoothing=args.smoothing)  # fmt: skip
        check_method_options(args.method)
    t0 = time.perf_counter()
    surface = read_surface(args.input, ui)
    with ui.step(f"{args.method} keypoints of {surface.n_points:,} points"), about(args.input, options):
        indices, response = keypoints(
            surface.points, faces=surface.faces, count=args.count, fraction=args.fraction, radius=args.radius,
            method=args.method, threshold=args.threshold, smoothing=args.smoothing, return_response=True,
        )  # fmt: skip
    with ui.step(f"writing {args.output}"):
        if Path(args.output).suffix.lower() == ".npy":
            with atomic_open(args.output) as handle:
                np.save(handle, indices)
        else:
            write_ply(args.output, surface.points[indices], quality=response[indices])
    ui.say(f"input      {surface.path}: {surface.n_points:,} points")
    ui.say(f"keypoints  {indices.size:,} ({args.method} saliency)")
    ui.say(f"written    {args.output}")
    ui.say(f"time       {time.perf_counter() - t0:.2f} s")
    return EXIT_OK


# --------------------------------------------------------------------------- register


def add_register(sub) -> None:
    p = command(
        sub, "register", run=run_register,
        help="rigidly register one scan onto another (keypoint RANSAC, then ICP)",
        description=(
            "Find the rigid transform that maps SOURCE onto TARGET. With --init keypoints (default) "
            "from any pose: FPFH descriptors at CCH saliency keypoints matched by RANSAC (Open3D), "
            "then point-to-point ICP; with --init identity, ICP alone from where the clouds are."
        ),
        examples=(
            "examples:\n"
            "  cchsal register scan2.ply scan1.ply -o scan2-to-scan1.txt\n"
            "  cchsal register moved.xyz model.obj --init identity --max-distance 0.01\n\n"
            "The 4x4 matrix (target = R source + t) is written as text, or printed without -o.\n"
            "--init keypoints needs the keypoints extra: pip install 'cchsal[keypoints]'."
        ),
    )  # fmt: skip
    p.add_argument("source", help="the cloud or mesh to move")
    p.add_argument("target", help="the fixed cloud or mesh")
    p.add_argument("-o", "--output", default=None, help="T.txt: the 4x4 transform as text (default: print it)")

    p.add_argument("--init", choices=("keypoints", "identity"), default=REGISTRATION_INIT_CLI,
                   help=f"initial guess (default: {REGISTRATION_INIT_CLI}; the library's register() starts at identity)")
    p.add_argument(
        "--max-distance", type=float, default=None, metavar="D",
        help="ICP ignores pairs farther apart than D (model units; default: no limit)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true")


def run_register(args, ui) -> int:

    if args.output is not None:
        check_output(args.output, [args.source, args.target], (".txt", ".csv"),
                     "the transform is written as text: use a .txt (or .csv) name")  # fmt: skip
    with about("--max-distance"):  # before the clouds are read
        positive(args.max_distance, "max_distance", allow_none=True)
    t0 = time.perf_counter()
    source = read_surface(args.source, ui)
    target = read_surface(args.target, ui)
    with ui.step(f"registering {source.n_points:,} onto {target.n_points:,} points ({args.init})"), about(
        f"{args.source} onto {args.target}", {"max_correspondence_distance": "--max-distance"}
    ):
        transform, rmse = register(
            source.points, target.points, init=args.init, max_correspondence_distance=args.max_distance
        )
    text = "\n".join(" ".join(f"{value:.17g}" for value in row) for row in transform) + "\n"
    summary = [f"rmse       {rmse:.6g} (ICP, matched pairs, model units)", f"time       {time.perf_counter() - t0:.2f} s"]
    if args.output is None:
        print(text, end="")  # the result on stdout; the summary on stderr, so that it pipes cleanly
        if not args.quiet:
            print("\n".join(summary), file=sys.stderr)
        return EXIT_OK
    with atomic_open(args.output) as handle:
        handle.write(text.encode())
    ui.say(f"written    {args.output}")
    for line in summary:
        ui.say(line)
    return EXIT_OK

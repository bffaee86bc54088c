"""The picture command: ``render`` (PNG off screen, or an offline HTML viewer)."""

from __future__ import annotations

import argparse
from pathlib import Path

from cchsal.cli.common import EXIT_OK, about, check_existing_file, check_output, command, read_surface
from cchsal.curvature import gaussian_curvature
from cchsal.pipeline import saliency
from cchsal.defaults import DEFAULT_METHOD, RENDER_CLIM_CLI, RENDER_SCALAR_CLI
from cchsal.io import read_values
from cchsal.methods import METHODS, check_method_options
from cchsal.rendering import colormap, image_size, render, save_png, write_html


def _size_arg(text: str):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 800x800; got {text!r}") from exc
    return width, height


def add_render(sub) -> None:

    p = command(
        sub, "render", run=run_render,
        help="draw a mesh or point cloud colored by saliency or curvature (PNG, or an offline HTML viewer)",
        description=(
            "Render off screen (VTK/EGL, no display needed): meshes smoothly shaded, point clouds as splats, "
            "with a color bar. --html also writes a self-contained WebGL viewer that opens offline."
        ),
        examples=(
            "examples:\n"
            "  cchsal render bunny.obj -o bunny.png                       # CCH saliency, one view\n"
            "  cchsal render bunny.obj -o bunny.png --views 4 --html      # 2x2 views + bunny.html\n"
            "  cchsal render cow.obj -o cow-k.png --scalar curvature\n"
            "  cchsal saliency scan.ply -o s.npy && cchsal render scan.ply --scalar s.npy -o scan.png\n"
            "  cchsal render bunny.obj -o bunny.html                      # the viewer alone"
        ),
    )  # fmt: skip
    p.add_argument("input")
    p.add_argument("-o", "--output", required=True, help="FIG.png, or FIG.html for the viewer alone")
    p.add_argument(
        "--scalar", default=RENDER_SCALAR_CLI, metavar="saliency|curvature|none|FILE.npy",
        help=f"what colors the surface (default {RENDER_SCALAR_CLI}: the default method with the package defaults)",
    )  # fmt: skip
    p.add_argument("--method", choices=tuple(METHODS), default=DEFAULT_METHOD, help="saliency method for --scalar saliency")
    p.add_argument("--views", type=int, choices=(1, 4), default=1, help="1 view, or 4 in a 2x2 mosaic")
    p.add_argument("--size", type=_size_arg, default=(800, 800), metavar="WxH", help="image size (default 800x800)")
    p.add_argument("--clim", choices=("minmax", "robust"), default=RENDER_CLIM_CLI,
                   help="color range: min..max, or the 1st..99th percentile (default robust)")  # fmt: skip
    p.add_argument("--cmap", default="jet", help="colormap name (default jet)")
    p.add_argument("--up", choices=("x", "y", "z"), default="y", help="the model's up axis (default y)")
    p.add_argument("--html", action="store_true", help="also write the offline HTML viewer beside the PNG")
    p.add_argument("--quiet", action="store_true")


def _scalar(args, surface, ui):
    """The values that color the surface, and the color bar's title."""
    if args.scalar == "saliency":
        with ui.step(f"{args.method.upper()} saliency"), about(args.input):
            return saliency(surface, method=args.method), "saliency"
    if args.scalar == "curvature":
        with ui.step("Gaussian curvature"), about(args.input):
            return gaussian_curvature(surface.points, surface.faces), "Gaussian curvature"
    if args.scalar == "none":
        return None, ""

    with about("--scalar"):
        return read_values(args.scalar, surface.n_points), Path(args.scalar).stem


def _check_options(args) -> None:
    """What the drawing needs, checked before the input is read and its saliency computed."""
    import numpy as np


    with about("--size", {"size": "--size"}):
        image_size(args.size)
    with about("--cmap"):
        colormap(args.cmap, np.zeros(1))
    with about("--method", {"method": "--method"}):
        check_method_options(args.method)
    if args.scalar not in ("saliency", "curvature", "none"):
        check_existing_file("--scalar", args.scalar, "expected saliency, curvature, none or a .npy file")


def run_render(args, ui) -> int:

    out = Path(args.output)
    check_output(args.output, [args.input], (".png", ".html"), "render writes .png (or .html for the viewer)")
    _check_options(args)
    surface = read_surface(args.input, ui)
    scalar, title = _scalar(args, surface, ui)
    clim = None if args.clim == "minmax" else "robust"
    written = []
    if out.suffix.lower() == ".png":
        with ui.step(f"rendering {args.views} view(s)"), about(args.input, {"size": "--size", "cmap": "--cmap"}):
            image = render(surface.points, surface.faces, scalar, views=args.views, cmap=args.cmap,
                           clim=clim, size=args.size, up=args.up, bar_title=title or "value")  # fmt: skip
            save_png(out, image)
        written.append(str(out))
    if out.suffix.lower() == ".html" or args.html:
        html_path = out if out.suffix.lower() == ".html" else out.with_suffix(".html")
        with about(args.input, {"cmap": "--cmap"}):
            write_html(html_path, surface.points, surface.faces, scalar, cmap=args.cmap, clim=clim,
                       title=f"cchsal: {Path(args.input).name}", bar_title=title or "value", up=args.up)  # fmt: skip
        written.append(str(html_path))
    for path in written:
        ui.say(f"written    {path}")
    return EXIT_OK

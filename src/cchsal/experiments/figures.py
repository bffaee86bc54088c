"""The paper's Figs. 1–8 (docs/method.rst, section "The paper's figures"), each drawn by one function into a PNG.

Every ``figure_<n>(out_dir, *, quick=False, ...)`` computes what the figure shows with
the library (:mod:`cchsal.pipeline`, :mod:`cchsal.cch`, :mod:`cchsal.simplification`,
:mod:`cchsal.registration`), renders the models with :func:`cchsal.rendering.render`, lays the
panels out with matplotlib, writes ``fig<n>.png`` into ``out_dir`` and returns a dict::

    {"figure": "fig4", "title": ..., "paths": [".../fig4.png"], "size": (width, height),
     "parameters": {...}, "timings": {step: seconds}, "notes": [...]}

``quick=True`` draws smaller panels, Fig. 1 on a coarser neck sphere and Fig. 6 with
k = 2500 and 5000 instead of 5000 and 10000, for a fast run; the computed quantities are
otherwise the same. The shipped models are read from
``data_dir`` (default: the package's own copies, :mod:`cchsal.data`), always through
:func:`cchsal.io.read`, which keeps every vertex of the file (the bunny's N = 35,947, as
the paper counts it, unreferenced vertices included).

Saliency panels use ``clim="robust"`` (1st..99th percentiles, see :mod:`cchsal.rendering`):
CCH saliency has a long tail, and min..max leaves most of a model in the lowest color.
Each panel has its own color bar. :data:`FIGURES` maps ``"fig1"`` … ``"fig8"`` to the
functions, for ``cchsal reproduce``.

References
----------
N. Wei, K. Gao, R. Ji, P. Chen, "Surface Saliency Detection Based on Curvature
Co-Occurrence Histograms", IEEE Access, Figs. 1–8.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import cchsal.data
import cchsal._optional as extras
from cchsal._validate import bbox_diagonal
from cchsal.defaults import DEFAULT_QUANTIZATION, QEM_WEIGHT_MODE, RADIUS_FRACTION
from cchsal.errors import InputError
from cchsal.rendering import color_limits, render, save_png
from cchsal.cch import bins_for, cch_histogram
from cchsal.curvature import gaussian_curvature
from cchsal.io import read
from cchsal.pipeline import saliency_details
from cchsal.sampling import sample_by_saliency
from cchsal.simplification import saliency_weights, simplify
from cchsal.synthetic import neck_sphere

__all__ = [
    "figure_1",
    "figure_2",
    "figure_3",
    "figure_4",
    "figure_5",
    "figure_6",
    "figure_7",
    "figure_8",
    "FIGURES",
    "MODELS",
]


@dataclass(frozen=True)
class ModelView:
    """A shipped model and how to look at it."""

    file: str
    up: str
    view: tuple[float, float]  # (azimuth, elevation) in degrees, see cchsal.rendering


#: The shipped models (:mod:`cchsal.data`) with their up axis and a view that shows them well:
#: the bunny's face, the cow's and the horse's side with the head.
MODELS = {
    "cow": ModelView("cow.obj", "y", (35.0, 20.0)),
    "bunny": ModelView("stanford-bunny.obj", "y", (-35.0, 20.0)),
    "horse": ModelView("horse.ply", "z", (110.0, 15.0)),
}
#: Saliency color scaling of the figures (see the module notes).
SALIENCY_CLIM = "robust"
#: Fig. 3: the paper's histogram size and row.
FIG3_BINS = 3700
FIG3_ROW = 1850
#: Figs. 3 and 4: ball radii as fractions of the bounding-box diagonal.
RADIUS_FRACTIONS = (0.02, 0.04, 0.06, 0.08)
#: Fig. 6: bin counts besides the default (the paper: 1485 for the bunny, 5000, 10000).
FIG6_EXTRA_BINS = (5000, 10000)
#: ``quick=True``: k = 10000 is most of the time of a quick run (800 MB histogram per thread).
FIG6_EXTRA_BINS_QUICK = (2500, 5000)
#: Fig. 8: share of the points kept, and share of the faces removed by simplification.
FIG8_POINT_FRACTION = 0.10
FIG8_REMOVED_FRACTION = 0.95
#: Panel size (width, height) in pixels, full and quick.
PANEL = (560, 520)
PANEL_QUICK = (240, 220)
_DPI = 100.0


# --------------------------------------------------------------------------- helpers


def _model_path(name: str, data_dir) -> Path:
    if name not in MODELS:
        raise InputError(f"unknown model {name!r}; known: {', '.join(MODELS)}")
    if data_dir is None:
        return cchsal.data.path(MODELS[name].file)
    path = Path(data_dir) / MODELS[name].file
    if not path.is_file():
        raise InputError(f"model {name!r} not found at {path}; pass data_dir= the folder that holds {MODELS[name].file}")
    return path


def _read(name: str, data_dir):

    return read(_model_path(name, data_dir))


def _out(out_dir) -> Path:
    folder = Path(out_dir)
    if not folder.is_dir():
        raise InputError(f"out_dir {folder} is not an existing directory")
    return folder


class _Clock:
    """Seconds per named step."""

    def __init__(self):
        self.timings = {}
        self._start = time.perf_counter()

    def step(self, name):
        clock = self

        class _Step:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                clock.timings[name] = clock.timings.get(name, 0.0) + time.perf_counter() - self.t0

        return _Step()

    def total(self):
        self.timings["total"] = time.perf_counter() - self._start
        return self.timings


def _panel(quick: bool) -> tuple[int, int]:
    return PANEL_QUICK if quick else PANEL


def compose_panels(path: Path, panels, captions, *, columns: int, title: str, panel_size) -> tuple[int, int]:
    """Lay panels out in a grid with a caption under each and a title on top; write a PNG.

    ``panels`` holds images ((h, w, 3) uint8, shown pixel for pixel), callables
    ``draw(axes, font_size)`` that plot into a matplotlib axes, or ``(draw, inner)`` with
    the axes box ``inner`` as fractions of the panel. Returns the image size (w, h).
    """
    extras.require("matplotlib", "The paper figures")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panel_w, panel_h = panel_size
    rows = -(-len(panels) // columns)
    scale = panel_h / PANEL[1]
    title_h, caption_h = int(round(max(26, 44 * scale))), int(round(max(20, 34 * scale)))
    width, height = columns * panel_w, title_h + rows * (panel_h + caption_h)
    figure = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI, facecolor="white")
    FigureCanvasAgg(figure)
    font = max(7.0, 15.0 * scale)
    figure.text(0.5, 1.0 - title_h / height / 2, title, ha="center", va="center", fontsize=font * 1.1)
    for index, (content, caption) in enumerate(zip(panels, captions)):
        row, col = divmod(index, columns)
        left, top = col * panel_w, title_h + row * (panel_h + caption_h)
        box = (left / width, 1.0 - (top + panel_h) / height, panel_w / width, panel_h / height)
        if isinstance(content, tuple) or callable(content):
            # room for tick labels and axis titles inside the panel: (left, bottom, width,
            # height) as fractions of the panel
            draw, inner = content if isinstance(content, tuple) else (content, (0.16, 0.14, 0.78, 0.8))
            axes = figure.add_axes((box[0] + box[2] * inner[0], box[1] + box[3] * inner[1],
                                    box[2] * inner[2], box[3] * inner[3]))  # fmt: skip
            draw(axes, font * 0.85)
        else:
            axes = figure.add_axes(box)
            axes.imshow(content, interpolation="none", aspect="auto")
            axes.set_axis_off()
        figure.text(
            (left + panel_w / 2) / width, 1.0 - (top + panel_h + caption_h / 2) / height, caption,
            ha="center", va="center", fontsize=font,
        )  # fmt: skip
    figure.canvas.draw()
    drawn = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    image = np.full((height, width, 3), 255, dtype=np.uint8)
    h, w = min(height, drawn.shape[0]), min(width, drawn.shape[1])
    image[:h, :w] = drawn[:h, :w]
    save_png(path, image)
    return width, height


def _show(name, points, faces, scalar, quick, **options):
    """Render one model panel in its standard view."""
    model = MODELS[name]
    options.setdefault("clim", SALIENCY_CLIM if scalar is not None else None)
    return render(points, faces, scalar, views=[model.view], up=model.up, size=_panel(quick), **options)


def _cch(points, faces, *, curvature=None, radius_fraction=None, bins=None):

    return saliency_details(
        points, faces, method="cch-paper", curvature="auto" if curvature is None else curvature,
        radius_fraction=radius_fraction, bins=bins,
    )  # fmt: skip


def _result(name, title, path, size, parameters, clock, notes=()):
    return {
        "figure": name,
        "title": title,
        "paths": [os.fspath(path)],
        "size": size,
        "parameters": parameters,
        "timings": clock.total(),
        "notes": list(notes),
    }


# --------------------------------------------------------------------------- Fig. 1


def figure_1(out_dir, *, quick: bool = False, subdivisions: int | None = None) -> dict:
    """Fig. 1: the neck-and-bump sphere; its Gaussian curvature, Lee and CCH saliency.

    Panels: (a) the mesh, (b) Gaussian curvature, (c) Lee et al. 2005 saliency, (d) CCH
    saliency, on :func:`cchsal.synthetic.neck_sphere` (Z-up). The paper's point: the neck
    has lower curvature than the body, yet it and the head are what one notices; CCH
    saliency marks them, plain curvature does not.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Existing folder; ``fig1.png`` is written there.
    quick : bool
        Smaller panels and a coarser mesh (icosphere level 4 instead of 5).
    subdivisions : int, optional
        Icosphere level of the neck sphere; overrides ``quick``'s choice.

    Returns
    -------
    dict
        ``figure, title, paths, size, parameters, timings, notes`` (module notes).
    """

    out = _out(out_dir)
    clock = _Clock()
    level = subdivisions if subdivisions is not None else (4 if quick else 5)
    with clock.step("mesh"):
        points, faces, _ = neck_sphere(level)
    with clock.step("cch"):
        cch = saliency_details(points, faces, method="cch-paper")
    with clock.step("lee"):
        lee = saliency_details(points, faces, method="lee")
    size = _panel(quick)
    panels = []
    with clock.step("render"):
        for scalar, bar in [(None, ""), (cch.curvature, "Gaussian\ncurvature"), (lee.saliency, "saliency"),
                            (cch.saliency, "saliency")]:  # fmt: skip
            panels.append(render(points, faces, scalar, views="front", up="z", size=size, bar_title=bar,
                                 clim=SALIENCY_CLIM if scalar is not None else None))  # fmt: skip
    title = "Fig. 1: neck-and-bump sphere"
    captions = ["(a) original mesh", "(b) Gauss curvature", "(c) Lee et al. saliency", "(d) CCH saliency"]
    with clock.step("compose"):
        image_size = compose_panels(out / "fig1.png", panels, captions, columns=4, title=title, panel_size=size)
    parameters = {
        "model": f"neck_sphere(subdivisions={level})", "n_points": len(points), "n_faces": len(faces),
        "curvature": cch.curvature_method, "radius": cch.radius, "bins": cch.bins,
        "quantization": cch.quantization, "clim": SALIENCY_CLIM,
    }  # fmt: skip
    return _result("fig1", title, out / "fig1.png", image_size, parameters, clock)


# --------------------------------------------------------------------------- Fig. 2


def figure_2(out_dir, *, quick: bool = False, model: str = "bunny", data_dir=None) -> dict:
    """Fig. 2: the bunny and its curvature co-occurrence histogram shown as log(1 + H).

    Panels: (a) the model, (b) ``log(1 + H)`` of the whole k×k CCH (eq. 1, default r and
    k), (c) the same, zoomed onto the bins between the 1st and 99th percentile of the
    points' bins, where the mass is.

    Parameters
    ----------
    out_dir : str or os.PathLike
    quick : bool
        Smaller panels.
    model : str
        A key of :data:`MODELS`.
    data_dir : str or os.PathLike, optional
        Folder of the model files; default :mod:`cchsal.data`.
    """

    out = _out(out_dir)
    clock = _Clock()
    surface = _read(model, data_dir)
    points, faces = surface.points, surface.faces
    radius = RADIUS_FRACTION * bbox_diagonal(points)
    bins = bins_for(len(points))
    with clock.step("curvature"):
        curvature = gaussian_curvature(points, faces)
    with clock.step("histogram"):
        histogram, point_bins = cch_histogram(points, curvature, radius=radius, bins=bins,
                                              quantization=DEFAULT_QUANTIZATION)  # fmt: skip
    logged = np.log1p(histogram.astype(np.float64))
    lo, hi = (int(v) for v in np.percentile(point_bins, [1, 99]))
    lo, hi = max(0, lo - 2), min(bins - 1, hi + 2)

    def matrix(window):
        def draw(axes, font):
            extent = (window[0] - 0.5, window[1] + 0.5, window[1] + 0.5, window[0] - 0.5)
            shown = logged[window[0] : window[1] + 1, window[0] : window[1] + 1]
            picture = axes.imshow(shown, cmap="jet", interpolation="nearest", extent=extent)
            axes.set_xlabel("bin n", fontsize=font)
            axes.set_ylabel("bin m", fontsize=font)
            axes.tick_params(labelsize=font * 0.85)
            bar = axes.figure.colorbar(picture, ax=axes, fraction=0.046, pad=0.03)
            bar.ax.tick_params(labelsize=font * 0.85)
            bar.set_label("log(1 + H)", fontsize=font)

        return draw

    size = _panel(quick)
    with clock.step("render"):
        shaded = _show(model, points, faces, None, quick)
    title = f"Fig. 2: {model} and its CCH, log(1 + H)"
    captions = [f"(a) {model}, N = {len(points)}", f"(b) CCH, k = {bins}", f"(c) bins {lo}..{hi}"]
    with clock.step("compose"):
        # narrower axes: the color bar and its label sit inside the panel too
        inner = (0.15, 0.14, 0.62, 0.8)
        plots = [shaded, (matrix((0, bins - 1)), inner), (matrix((lo, hi)), inner)]
        image_size = compose_panels(out / "fig2.png", plots, captions,
                              columns=3, title=title, panel_size=size)  # fmt: skip
    parameters = {
        "model": model, "n_points": len(points), "radius": radius, "radius_fraction": RADIUS_FRACTION,
        "bins": bins, "quantization": DEFAULT_QUANTIZATION, "pairs": int(histogram.sum()),
        "bins_used": int(np.unique(point_bins).size), "zoom": (lo, hi),
    }  # fmt: skip
    return _result("fig2", title, out / "fig2.png", image_size, parameters, clock)


# --------------------------------------------------------------------------- Fig. 3


def figure_3(
    out_dir, *, quick: bool = False, model: str = "bunny", data_dir=None, bins: int = FIG3_BINS, row: int = FIG3_ROW
) -> dict:
    """Fig. 3: one row of the CCH (k = 3700, row 1850) for r = 2, 4, 6, 8 % of the diagonal.

    Panel (a) is the paper's row. Which curvature values a row holds depends on the
    curvature estimator and the quantization, so the paper's row index need not hit the
    bulk of the points here; panel (b) shows the row of the fullest bin (the mode of the
    quantized curvature) for the same radii, and the notes say when row 1850 is empty.

    Parameters
    ----------
    out_dir, quick, model, data_dir
        As in :func:`figure_2`.
    bins, row : int
        Histogram size k and the row shown in panel (a).
    """

    if not 0 <= row < bins:
        raise ValueError(f"row must be in [0, bins); got row={row}, bins={bins}")
    out = _out(out_dir)
    clock = _Clock()
    surface = _read(model, data_dir)
    points, faces = surface.points, surface.faces
    diagonal = bbox_diagonal(points)
    with clock.step("curvature"):
        curvature = gaussian_curvature(points, faces)
    rows, mode = {}, None
    for fraction in RADIUS_FRACTIONS:
        with clock.step(f"histogram_r{fraction:g}"):
            histogram, point_bins = cch_histogram(points, curvature, radius=fraction * diagonal, bins=bins,
                                                  quantization=DEFAULT_QUANTIZATION)  # fmt: skip
        mode = int(np.bincount(point_bins, minlength=bins).argmax())
        rows[fraction] = (histogram[row].copy(), histogram[mode].copy())
    # the bulk of the points' bins (the same for every radius): panel (b)'s x range
    bulk = tuple(int(v) for v in np.percentile(point_bins, [1, 99]))

    def lines(which, label, window):
        def draw(axes, font):
            for fraction, pair in rows.items():
                axes.plot(np.arange(bins), pair[which], linewidth=0.9, label=f"r = {fraction * 100:g} %")
            if any(pair[which].any() for pair in rows.values()):
                # counts span five decades: a linear axis shows only the peak
                axes.set_yscale("symlog", linthresh=1.0)
            else:
                axes.set_ylim(-0.05, 1.0)
                axes.text(0.5, 0.5, f"no point falls into bin {label}", transform=axes.transAxes, ha="center",
                          fontsize=font)  # fmt: skip
            axes.set_xlabel("bin n", fontsize=font)
            axes.set_ylabel(f"H[{label}, n]", fontsize=font)
            axes.tick_params(labelsize=font * 0.85)
            axes.legend(fontsize=font * 0.85, frameon=False)
            axes.set_xlim(*window)

        return draw

    notes = []
    if not any(pair[0].any() for pair in rows.values()):
        notes.append(
            f"row {row} is empty for every radius: with {DEFAULT_QUANTIZATION!r} quantization of this curvature "
            f"no point falls into bin {row}; the fullest bin is {mode}"
        )
    title = f"Fig. 3: one CCH row of the {model}, k = {bins}, for four radii"
    captions = [f"(a) row {row}" + (" (empty)" if notes else ""), f"(b) row {mode} (the fullest bin), bins {bulk[0]}..{bulk[1]}"]
    with clock.step("compose"):
        plots = [lines(0, row, (0, bins - 1)), lines(1, mode, bulk)]
        image_size = compose_panels(out / "fig3.png", plots, captions, columns=2, title=title,
                              panel_size=_panel(quick))  # fmt: skip
    parameters = {
        "model": model, "n_points": len(points), "bins": bins, "row": row, "mode_row": mode,
        "radius_fractions": list(RADIUS_FRACTIONS), "quantization": DEFAULT_QUANTIZATION, "bulk_bins": bulk,
        "row_sums": {f"{f:g}": int(pair[0].sum()) for f, pair in rows.items()},
        "mode_row_sums": {f"{f:g}": int(pair[1].sum()) for f, pair in rows.items()},
    }  # fmt: skip
    return _result("fig3", title, out / "fig3.png", image_size, parameters, clock, notes)


# --------------------------------------------------------------------------- Figs. 4 and 6


def _saliency_panels(name, title, captions, variants, out, quick, model, data_dir, columns):
    clock = _Clock()
    surface = _read(model, data_dir)
    points, faces = surface.points, surface.faces
    if callable(variants):
        variants, captions = variants(len(points))
    first = _cch(points, faces, **variants[0])
    clock.timings["curvature"] = first.timings["curvature"]
    clock.timings["saliency_0"] = first.timings["saliency"]
    results = [first]
    for index, variant in enumerate(variants[1:], start=1):
        with clock.step(f"saliency_{index}"):
            results.append(_cch(points, faces, curvature=first.curvature, **variant))
    with clock.step("render"):
        panels = [_show(model, points, faces, result.saliency, quick) for result in results]
    with clock.step("compose"):
        image_size = compose_panels(out / f"{name}.png", panels, captions, columns=columns, title=title,
                              panel_size=_panel(quick))  # fmt: skip
    parameters = {
        "model": model, "n_points": len(points), "curvature": first.curvature_method,
        "quantization": first.quantization, "clim": SALIENCY_CLIM,
        "runs": [{"radius": r.radius, "bins": r.bins} for r in results],
    }  # fmt: skip
    return _result(name, title, out / f"{name}.png", image_size, parameters, clock)


def figure_4(out_dir, *, quick: bool = False, model: str = "bunny", data_dir=None) -> dict:
    """Fig. 4: CCH saliency of the bunny for r = 2, 4, 6, 8 % of the model diameter.

    The curvature is computed once; k is the default :func:`cchsal.cch.bins_for` (N).

    ``out_dir``, ``quick``, ``model`` and ``data_dir`` as in :func:`figure_2`.
    """
    variants = [{"radius_fraction": fraction} for fraction in RADIUS_FRACTIONS]
    captions = [f"({letter}) r = {fraction * 100:g} %" for letter, fraction in zip("abcd", RADIUS_FRACTIONS)]
    title = f"Fig. 4: CCH saliency of the {model} for four radii"
    return _saliency_panels("fig4", title, captions, variants, _out(out_dir), quick, model, data_dir, 4)


def figure_6(
    out_dir, *, quick: bool = False, model: str = "bunny", data_dir=None, extra_bins=None
) -> dict:
    """Fig. 6: CCH saliency of the bunny for k = 1485 (the default for N = 35947), 5000, 10000.

    r = 4 % of the diameter; the curvature is computed once.

    Parameters
    ----------
    out_dir : str or os.PathLike
    quick : bool
        Smaller panels, and ``extra_bins`` defaults to :data:`FIG6_EXTRA_BINS_QUICK`.
    model : str
        A key of :data:`MODELS`; the first panel uses its default k.
    data_dir : str or os.PathLike, optional
    extra_bins : sequence of int, optional
        The bin counts of the panels after the first; default :data:`FIG6_EXTRA_BINS`
        (5000, 10000). The CCH keeps one k×k int64 histogram per thread: k = 10000 takes
        800 MB per thread and most of this figure's time.
    """
    if extra_bins is None:
        extra_bins = FIG6_EXTRA_BINS_QUICK if quick else FIG6_EXTRA_BINS

    def variants(n):
        counts = (bins_for(n),) + tuple(int(k) for k in extra_bins)
        captions = [f"({letter}) k = {k}" + (" (default)" if i == 0 else "")
                    for i, (letter, k) in enumerate(zip("abcdefgh", counts))]  # fmt: skip
        return [{"bins": k} for k in counts], captions

    title = f"Fig. 6: CCH saliency of the {model} for {1 + len(extra_bins)} bin counts, r = {RADIUS_FRACTION * 100:g} %"
    return _saliency_panels("fig6", title, None, variants, _out(out_dir), quick, model, data_dir, 1 + len(extra_bins))


# --------------------------------------------------------------------------- Fig. 5


def figure_5(out_dir, *, quick: bool = False) -> dict:
    """Fig. 5: the number of bins k against the number of points N (log N axis).

    ``k = round((N²/2)^(2/(log10 N + 1)))`` (:func:`cchsal.cch.bins_for`), with the
    paper's check values marked and its limit 10⁴ dashed.

    Parameters
    ----------
    out_dir : str or os.PathLike
    quick : bool
        A smaller image.
    """

    out = _out(out_dir)
    clock = _Clock()
    with clock.step("bins"):
        n = np.unique(np.round(np.logspace(1, 9, 400)).astype(np.int64))
        k = np.array([bins_for(int(v)) for v in n])
        marked = {2904: None, 35947: None, 2396: None, 10**5: None, 10**6: None}
        for value in marked:
            marked[value] = bins_for(value)

    def draw(axes, font):
        axes.semilogx(n, k, color="tab:blue", linewidth=1.4, label="k(N)")
        axes.axhline(1e4, color="gray", linestyle="--", linewidth=1.0, label="limit 10$^4$")
        xs, ys = zip(*sorted(marked.items()))
        axes.plot(xs, ys, "o", color="tab:red", markersize=4, label="paper's values")
        for x, y in sorted(marked.items())[::2]:
            axes.annotate(f"{x}: {y}", (x, y), textcoords="offset points", xytext=(4, 6), fontsize=font * 0.75)
        axes.set_xlabel("number of points N", fontsize=font)
        axes.set_ylabel("number of bins k", fontsize=font)
        axes.set_ylim(0, 1.08e4)
        axes.tick_params(labelsize=font * 0.85)
        axes.legend(fontsize=font * 0.85, frameon=False, loc="center right")

    title = "Fig. 5: number of bins k against N"
    size = _panel(quick)
    wide = (int(size[0] * 1.6), size[1])
    with clock.step("compose"):
        image_size = compose_panels(out / "fig5.png", [draw], ["k = round((N²/2)^(2/(log10 N + 1)))"], columns=1,
                              title=title, panel_size=wide)  # fmt: skip
    parameters = {"n_range": (int(n[0]), int(n[-1])), "marked": {str(a): b for a, b in marked.items()},
                  "k_at_1e9": int(k[-1])}  # fmt: skip
    return _result("fig5", title, out / "fig5.png", image_size, parameters, clock)


# --------------------------------------------------------------------------- Fig. 7


def figure_7(out_dir, *, quick: bool = False, models=("cow", "bunny", "horse"), data_dir=None) -> dict:
    """Fig. 7: CCH saliency of the cow, the bunny and the horse (default r and k).

    The paper's dragon and two other models are not shipped; the horse takes their place.

    Parameters
    ----------
    out_dir : str or os.PathLike
    quick : bool
        Smaller panels.
    models : sequence of str
        Keys of :data:`MODELS`, one panel each.
    data_dir : str or os.PathLike, optional
    """
    out = _out(out_dir)
    clock = _Clock()
    panels, captions, runs = [], [], []
    for letter, name in zip("abcdefgh", models):
        surface = _read(name, data_dir)
        with clock.step(f"saliency_{name}"):
            result = _cch(surface.points, surface.faces)
        with clock.step("render"):
            panels.append(_show(name, surface.points, surface.faces, result.saliency, quick))
        captions.append(f"({letter}) {name}: N = {len(surface.points)}, k = {result.bins}")
        runs.append({"model": name, "n_points": len(surface.points), "bins": result.bins, "radius": result.radius,
                     "timings": result.timings})  # fmt: skip
    title = "Fig. 7: CCH saliency"
    with clock.step("compose"):
        image_size = compose_panels(out / "fig7.png", panels, captions, columns=len(panels), title=title,
                              panel_size=_panel(quick))  # fmt: skip
    parameters = {"runs": runs, "clim": SALIENCY_CLIM}
    return _result("fig7", title, out / "fig7.png", image_size, parameters, clock)


# --------------------------------------------------------------------------- Fig. 8


def figure_8(out_dir, *, quick: bool = False, models=("bunny", "horse"), data_dir=None) -> dict:
    """Fig. 8: input, CCH saliency, the 10 % most salient points and the 95 % simplified mesh.

    One row per model: (a) the input mesh, (b) its CCH saliency, (c) the
    ``FIG8_POINT_FRACTION`` most salient points
    (:func:`cchsal.sampling.sample_by_saliency` with ``mode="top"``), (d) the mesh
    simplified by CCH-weighted QEM (:func:`cchsal.simplification.simplify` with
    :func:`cchsal.simplification.saliency_weights` in the package's ``QEM_WEIGHT_MODE``,
    the bounded rank weights: eq. 7 as written collapses the zero-saliency half of the
    bunny, benchmarks/log/results-simplification.md) to 5 % of its faces — "95 %
    simplified" read as 95 % of the faces removed — drawn with its edges.

    ``out_dir``, ``quick``, ``models`` (one row each) and ``data_dir`` as in :func:`figure_7`.
    """

    out = _out(out_dir)
    clock = _Clock()
    panels, captions, runs, notes = [], [], [], []
    for name in models:
        surface = _read(name, data_dir)
        points, faces = surface.points, surface.faces
        with clock.step(f"saliency_{name}"):
            result = _cch(points, faces)
        kept = sample_by_saliency(result.saliency, FIG8_POINT_FRACTION, mode="top")
        target = max(4, int(round(len(faces) * (1.0 - FIG8_REMOVED_FRACTION))))
        with clock.step(f"simplify_{name}"), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            simple_points, simple_faces = simplify(points, faces, target_faces=target,
                                                   weights=saliency_weights(result.saliency, mode=QEM_WEIGHT_MODE))  # fmt: skip
        notes.extend(f"{name}: simplify warned: {w.message}" for w in caught)
        limits = color_limits(result.saliency, SALIENCY_CLIM)
        with clock.step("render"):
            panels.append(_show(name, points, faces, None, quick))
            panels.append(_show(name, points, faces, result.saliency, quick, clim=limits))
            # the kept points in panel (b)'s colors and scale, framed like the whole model
            panels.append(_show(name, points[kept], None, result.saliency[kept], quick, clim=limits,
                                frame=points, point_size=3.0 if quick else 4.5))  # fmt: skip
            panels.append(_show(name, simple_points, simple_faces, None, quick, edges=True, frame=points))
        captions += [
            f"(a) {name}, {len(faces)} faces", "(b) CCH saliency",
            f"(c) {len(kept)} most salient points ({FIG8_POINT_FRACTION * 100:g} %)",
            f"(d) CCH-QEM, {len(simple_faces)} faces",
        ]  # fmt: skip
        runs.append({"model": name, "n_points": len(points), "n_faces": len(faces), "kept_points": len(kept),
                     "target_faces": target, "simplified_faces": len(simple_faces)})  # fmt: skip
    title = "Fig. 8: saliency, salient points and saliency-weighted simplification"
    with clock.step("compose"):
        image_size = compose_panels(out / "fig8.png", panels, captions, columns=4, title=title, panel_size=_panel(quick))
    parameters = {"runs": runs, "point_fraction": FIG8_POINT_FRACTION, "removed_fraction": FIG8_REMOVED_FRACTION,
                  "weight_mode": QEM_WEIGHT_MODE,
                  "sampling": "top", "clim": SALIENCY_CLIM}  # fmt: skip
    return _result("fig8", title, out / "fig8.png", image_size, parameters, clock, notes)


#: Figure name -> function, for ``cchsal reproduce``.
FIGURES = {
    "fig1": figure_1,
    "fig2": figure_2,
    "fig3": figure_3,
    "fig4": figure_4,
    "fig5": figure_5,
    "fig6": figure_6,
    "fig7": figure_7,
    "fig8": figure_8,
}

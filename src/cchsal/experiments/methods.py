"""``cchsal experiment methods``: every saliency method side by side (benchmarks/log/methods.md).

One table, :data:`ROWS`, lists what is compared: a label, a key of
:data:`cchsal.methods.METHODS` and the options passed to it. Adding a variant (a new
method, or an existing one with other options) is one :class:`Row`. For each row:

- **renders** of the saliency on the shipped models (cow, bunny, horse) and on the bumpy
  sphere with 0.5 % noise, one column per row;
- **bump precision**: the share of the 10 % most salient points that lie on the bumps of
  :func:`cchsal.synthetic.bumpy_sphere` (mesh) and :func:`cchsal.synthetic.bumpy_sphere_cloud`
  (bare cloud), with Gaussian noise of 0, 0.2, 0.5 and 1 % of the bounding-box diagonal
  (chance: the bumps' share of the points);
- **stability**: Pearson correlation of the saliency of two independent samplings of
  the same surface (point clouds drawn from each shipped model, one field moved onto the
  other's points by nearest point, :func:`cchsal.transfer.nearest_transfer`), and of the
  model against the model with 0.2 % noise (same vertices, so no transfer);
- **cost**: wall time and peak memory of each method on each shipped model, each in a
  fresh process after a warm-up on a small shape (so numba's compile time is left out);
  memory is the peak of the allocations :mod:`tracemalloc` sees during the run (NumPy
  arrays and Python objects: what the method holds; numba-internal buffers and the k-d
  trees' C++ nodes are not counted).

Methods that need faces (``needs_faces`` in the table) get no cloud rows: "mesh only".
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cchsal.experiments import ExperimentResult
from cchsal.experiments.figures import MODELS as VIEWS
from cchsal.io import atomic_open, read
from cchsal.methods import get
from cchsal.pipeline import saliency_details
from cchsal.rendering import render, save_png
from cchsal.synthetic import add_noise, bumpy_sphere, bumpy_sphere_cloud, sample_surface
from cchsal.transfer import nearest_transfer
import cchsal.data

__all__ = ["NOISE_LEVELS", "ROWS", "MethodsExperiment", "Row", "run_methods_experiment"]


@dataclass(frozen=True)
class Row:
    """One compared method: ``label`` in the tables, ``method`` a METHODS key, its ``options``."""

    label: str
    method: str
    options: dict = field(default_factory=dict)


#: What is compared, in table order. One row per method or variant.
ROWS = [
    Row("cch", "cch"),
    Row("cch-paper", "cch-paper"),
    Row("lee", "lee"),
    Row("absh", "absh"),
    Row("absk", "absk"),
    Row("surface-variation", "surface-variation"),
    Row("spectral", "spectral"),
    Row("cluster", "cluster"),
]

#: Gaussian noise as a fraction of the bounding-box diagonal.
NOISE_LEVELS = (0.0, 0.002, 0.005, 0.01)
#: Noise of the stability test.
STABILITY_NOISE = 0.002
#: Share of the most salient points whose place is scored.
TOP_FRACTION = 0.10
#: Sizes: full run and quick run.
SIZES = {
    False: {"subdivisions": 5, "cloud": 10000, "models": ("cow", "bunny", "horse"), "panel": (300, 280)},
    True: {"subdivisions": 3, "cloud": 2000, "models": ("cow",), "panel": (160, 150)},
}


def _needs_faces(row: Row) -> bool:

    return get(row.method).needs_faces


def _saliency(row: Row, points, faces):

    return saliency_details(points, faces, method=row.method, **row.options).saliency


def _top_share(values, mask) -> float:
    top = np.argsort(values, kind="stable")[::-1][: max(1, int(round(TOP_FRACTION * len(values))))]
    return float(mask[top].mean())


def _bump_shapes(sizes, noise, seed=0):

    points, faces, mask = bumpy_sphere(subdivisions=sizes["subdivisions"], rng=seed)
    cloud, cloud_mask = bumpy_sphere_cloud(sizes["cloud"], rng=seed)
    if noise > 0:
        points = add_noise(points, noise, rng=seed + 1)
        cloud = add_noise(cloud, noise, rng=seed + 2)
    return (points, faces, mask), (cloud, cloud_mask)


def _precision(rows, sizes, note):
    table = {}
    chance = {}
    for noise in NOISE_LEVELS:
        (points, faces, mask), (cloud, cloud_mask) = _bump_shapes(sizes, noise)
        chance["mesh"], chance["cloud"] = float(mask.mean()), float(cloud_mask.mean())
        for row in rows:
            note(f"bumps {row.label} noise {noise:.1%}")
            table[(row.label, "mesh", noise)] = _top_share(_saliency(row, points, faces), mask)
            if not _needs_faces(row):
                table[(row.label, "cloud", noise)] = _top_share(_saliency(row, cloud, None), cloud_mask)
    return table, chance


def _stability(rows, models, sizes, note):


    table = {}
    for model in models:
        surface = read(cchsal.data.path(model))
        points, faces = surface.points, surface.faces
        n = len(points)
        first, second = sample_surface(points, faces, n, rng=11), sample_surface(points, faces, n, rng=12)
        noisy = add_noise(points, STABILITY_NOISE, rng=13)
        for row in rows:
            note(f"stability {row.label} {model}")
            base = _saliency(row, points, faces)
            table[(row.label, model, "noise")] = float(np.corrcoef(base, _saliency(row, noisy, faces))[0, 1])
            if not _needs_faces(row):
                a, b = _saliency(row, first, None), _saliency(row, second, None)
                table[(row.label, model, "resample")] = float(np.corrcoef(a, nearest_transfer(b, second, first))[0, 1])
    return table


_COST_SCRIPT = r"""
import json, sys, time, tracemalloc
import cchsal.data
from cchsal.io import read
from cchsal.pipeline import saliency_details
from cchsal.synthetic import bumpy_sphere
row = json.loads(sys.argv[1])
surface = read(cchsal.data.path(row["model"]))
small, small_faces, _ = bumpy_sphere(subdivisions=2, rng=0)
saliency_details(small, small_faces, method=row["method"], **row["options"])  # compile / warm up
tracemalloc.start()
t0 = time.perf_counter()
saliency_details(surface.points, surface.faces, method=row["method"], **row["options"])
seconds = time.perf_counter() - t0
print(json.dumps({"seconds": seconds, "peak": tracemalloc.get_traced_memory()[1]}))
"""


def _run_cost(payload):
    done = subprocess.run([sys.executable, "-c", _COST_SCRIPT, json.dumps(payload)], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"cost run {payload} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _cost(rows, models, note):
    table = {}
    for model in models:
        for row in rows:
            note(f"cost {row.label} {model}")
            got = _run_cost({"model": model, "method": row.method, "options": row.options})
            table[(row.label, model)] = (got["seconds"], got["peak"] / 2**20)
    return table


def _renders(rows, models, sizes, out: Path, note):


    panel = sizes["panel"]
    shapes = []
    for model in models:
        surface = read(cchsal.data.path(model))
        shapes.append((model, surface.points, surface.faces, VIEWS[model].up, VIEWS[model].view))
    (points, faces, _), _ = _bump_shapes(sizes, 0.005)
    shapes.append(("bumps 0.5 %", points, faces, "z", (30.0, 20.0)))
    grid = []
    for name, points, faces, up, view in shapes:
        line = []
        for row in rows:
            note(f"render {row.label} {name}")
            values = _saliency(row, points, faces)
            line.append(render(points, faces, values, views=[view], up=up, size=panel, clim="robust", show_bar=False))
        grid.append(np.concatenate(line, axis=1))
    image = np.concatenate(grid, axis=0)
    path = out / "methods.png"
    save_png(path, _label(image, [r.label for r in rows], [s[0] for s in shapes], panel))
    return path


def _label(image, columns, lines, panel):
    """Column titles above and row titles at the left of the render grid (matplotlib)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    top, left = 28, 90
    height, width = image.shape[0] + top, image.shape[1] + left
    figure = Figure(figsize=(width / 100.0, height / 100.0), dpi=100, facecolor="white")
    FigureCanvasAgg(figure)
    axes = figure.add_axes((left / width, 0.0, image.shape[1] / width, image.shape[0] / height))
    axes.imshow(image, interpolation="none", aspect="auto")
    axes.set_axis_off()
    for i, text in enumerate(columns):
        figure.text((left + (i + 0.5) * panel[0]) / width, 1.0 - top / 2 / height, text, ha="center", va="center",
                    fontsize=9)  # fmt: skip
    for j, text in enumerate(lines):
        figure.text(4 / width, 1.0 - (top + (j + 0.5) * panel[1]) / height, text, ha="left", va="center", fontsize=9)
    figure.canvas.draw()
    drawn = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    return np.ascontiguousarray(drawn[:height, :width])


def _per_model_rows(rows, models, cells_of) -> list:
    """One Markdown table row per method: its label, then ``cells_of(row, model)`` for every model."""
    return [f"| `{row.label}` | " + " | ".join(c for model in models for c in cells_of(row, model)) + " |" for row in rows]


def _fmt(value, digits=2) -> str:
    return "—" if value is None or (isinstance(value, float) and np.isnan(value)) else f"{value:.{digits}f}"


def _markdown(rows, models, precision, chance, stability, cost, image, command, quick, seconds) -> str:

    lines = ["# Saliency methods compared", ""]
    commit = _commit()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines += [
        f"Made by `{command}` at commit `{commit}` in {seconds:.0f} s on {platform.machine()} with "
        f"{os.cpu_count()} cores, load average {load:.1f} at the end (the machine is shared: times are noisy)."
        + (" Quick run: smaller shapes, the cow only." if quick else ""),
        "",
        "| method | from | needs faces |",
        "|---|---|---|",
    ]
    for row in rows:
        method = get(row.method)
        lines.append(f"| `{row.label}` | {method.reference or method.summary} | {'yes' if method.needs_faces else 'no'} |")
    lines += ["", f"![every method on the shipped models and the noisy bumpy sphere]({image.name})", ""]
    lines += [
        "## Bump precision",
        "",
        f"Share of the {TOP_FRACTION:.0%} most salient points that lie on the bumps (higher is better); "
        f"chance: mesh {chance['mesh']:.2f}, cloud {chance['cloud']:.2f}. Noise: Gaussian, "
        "standard deviation as a share of the bounding-box diagonal.",
        "",
        "| method | " + " | ".join(f"mesh {n:.1%}" for n in NOISE_LEVELS) + " | "
        + " | ".join(f"cloud {n:.1%}" for n in NOISE_LEVELS) + " |",
        "|---|" + "---|" * (2 * len(NOISE_LEVELS)),
    ]
    for row in rows:
        cells = [_fmt(precision.get((row.label, "mesh", n))) for n in NOISE_LEVELS]
        cells += [_fmt(precision.get((row.label, "cloud", n))) if not _needs_faces(row) else "mesh only"
                  for n in NOISE_LEVELS]  # fmt: skip
        lines.append(f"| `{row.label}` | " + " | ".join(cells) + " |")
    if not models:
        lines += ["", "No shipped model in this run: no stability or cost tables."]
    else:
        lines += [
            "",
            "## Stability",
            "",
            "Pearson correlation (higher is steadier): *resample*, two independent samplings of the model's surface "
            "as bare clouds of as many points as the model has vertices, one field moved onto the other by nearest "
            f"point; *noise*, the mesh against itself with {STABILITY_NOISE:.1%} noise.",
            "",
            "| method | " + " | ".join(f"{m} resample | {m} noise" for m in models) + " |",
            "|---|" + "---|---|" * len(models),
        ]
        lines += _per_model_rows(rows, models, lambda row, model: [
            "mesh only" if _needs_faces(row) else _fmt(stability.get((row.label, model, "resample"))),
            _fmt(stability.get((row.label, model, "noise"))),
        ])  # fmt: skip
        lines += [
            "",
            "## Cost",
            "",
            "Wall time of the whole method (curvature included) and the peak of its NumPy/Python allocations "
            "(tracemalloc; numba-internal buffers and k-d tree nodes not counted), each in a fresh process after a "
            "warm-up on a small shape (compile time left out).",
            "",
            "| method | " + " | ".join(f"{m} s | {m} MB" for m in models) + " |",
            "|---|" + "---|---|" * len(models),
        ]
        lines += _per_model_rows(rows, models, lambda row, model: [
            _fmt(cost.get((row.label, model), (None, None))[0]), _fmt(cost.get((row.label, model), (None, None))[1], 0),
        ])  # fmt: skip
    return "\n".join(lines) + "\n"


def _commit() -> str:
    try:
        done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent)  # fmt: skip
        return done.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


@dataclass
class MethodsExperiment(ExperimentResult):
    """What :func:`run_methods_experiment` measured and wrote (``result["images"]`` still works).

    Attributes
    ----------
    markdown : str
        The page written to ``methods.md``.
    images : list of path
        The renders (``methods.png``).
    precision, stability, cost : dict
        The tables, keyed by tuples (row, kind, noise), (row, model) and (row, model).
    chance : dict
        The precision of a random field, per kind.
    """

    markdown: str = ""
    images: list = field(default_factory=list)
    precision: dict = field(default_factory=dict)
    stability: dict = field(default_factory=dict)
    cost: dict = field(default_factory=dict)
    chance: dict = field(default_factory=dict)


def run_methods_experiment(out_dir="methods", *, quick: bool = False, rows=None, models=None,
                           progress=None) -> MethodsExperiment:  # fmt: skip
    """Run the comparison and write ``out_dir/methods.md`` and ``out_dir/methods.png``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Created if missing.
    quick : bool
        Smaller bump shapes (642-vertex mesh, 2,000-point cloud) and the cow only.
    rows : sequence of Row, optional
        What to compare; default :data:`ROWS`.
    models : sequence of str, optional
        Shipped models for the renders, the stability and the cost; default all three
        (the cow alone with ``quick``); ``()`` leaves them out (the bump shapes remain).
    progress : callable, optional
        Called with a line of text before each step.

    Returns
    -------
    MethodsExperiment
        ``markdown`` (the page), ``images``, ``precision``, ``stability``, ``cost`` (keyed
        by tuples), ``chance``, ``seconds`` and ``files`` (the page and the renders).

    Raises
    ------
    ValueError
        A row naming an unknown method.
    """

    rows = list(ROWS if rows is None else rows)
    for row in rows:
        get(row.method)
    note = progress or (lambda line: None)
    sizes = dict(SIZES[bool(quick)])
    if models is not None:
        sizes["models"] = tuple(models)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    precision, chance = _precision(rows, sizes, note)
    stability = _stability(rows, sizes["models"], sizes, note)
    cost = _cost(rows, sizes["models"], note)
    image = _renders(rows, sizes["models"], sizes, out, note)
    seconds = time.perf_counter() - t0
    command = f"cchsal experiment methods --out {out}" + (" --quick" if quick else "")
    markdown = _markdown(rows, sizes["models"], precision, chance, stability, cost, image, command, quick, seconds)
    with atomic_open(os.fspath(out / "methods.md")) as handle:
        handle.write(markdown.encode("utf-8"))
    return MethodsExperiment(
        files={"page": out / "methods.md", "renders": image}, seconds=seconds, parameters={"quick": bool(quick)},
        markdown=markdown, images=[image], precision=precision, stability=stability, cost=cost, chance=chance,
    )  # fmt: skip

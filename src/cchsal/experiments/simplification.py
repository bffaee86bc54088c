"""The paper's simplification experiment (III-C, Figs. 10 and 11), extended.

Each model is simplified by Garland-Heckbert QEM (:func:`cchsal.simplification.simplify`)
without weights ("QEM"), with eq. 7 weights from Lee et al. 2005 saliency ("Lee-QEM")
and with eq. 7 weights from CCH saliency ("CCH-QEM"), to each target face count, and
the result is measured against the original with Metro (:func:`cchsal.distance.metro`,
both ways, as fractions of the original's bounding-box diagonal; docs/method.rst, section 'Metro error').

What is run, per model and target:

- ``QEM``;
- ``Lee-QEM`` and ``CCH-QEM`` (the pipeline's default curvature and quantization), each
  with the weights of eq. 7 as the paper writes it (``weights="paper"``) and with the
  floored variant ``weights="normalized"`` (:func:`cchsal.simplification.saliency_weights`);
- at :data:`VARIANT_TARGETS`, ``CCH-QEM[<curvature>,<quantization>]`` for each curvature
  estimator (``angle_defect``, ``quadric``) and quantization (``uniform``, ``clipped``), both
  weight modes; a combination whose saliency is identical to the default's is not run
  twice (recorded in the notes);
- at :data:`FIG10_TARGET` faces only (full runs), the other weight schemes that were
  measured before choosing ``"normalized"``: :data:`CANDIDATE_SCHEMES`.

Why the two weight modes: eq. 7 gives ``W = S``, i.e. a zero quadric, to every vertex
whose saliency is 0, and CCH saliency is exactly 0 on large parts of a model (about half
of the bunny's vertices with the default curvature and uniform quantization). Those
vertices cost nothing to move, so they are collapsed first and that part of the model
turns into a few large triangles (the paper's Fig. 8 shows it on the bunny's body).
``"normalized"`` applies eq. 7 to ``S / mean(S)`` and floors every weight at 1, the
plain QEM weight. :data:`DEFAULT_WEIGHT_MODE` is what the experiment's Fig. 10 and 11
outputs show as "the" Lee-QEM and CCH-QEM and what ``cchsal simplify`` uses.

Besides Metro, each row has a *detail error*: the mean distance from the original's
:data:`DETAIL_FRACTION` most salient vertices (by the default CCH saliency, and by Lee's)
to the simplified surface, a measure of "keeps the noses, mouths and ears" that does not
depend on the weights being tested; and the share of the simplified mesh's area held by
its ten largest faces, which is what "collapsed into a few huge triangles" looks like in
numbers.

Outputs in ``out_dir``: ``simplification.csv`` (one row per run, columns
:data:`COLUMNS`), ``simplification_tables.md``, ``fig10_simplified.png`` (the
``FIG10_TARGET``-face meshes side by side, flat shaded with their edges, the models'
standard views of :data:`cchsal.experiments.figures.MODELS`), ``fig10_closeups.png``
(the same, framed on the heads: :data:`CLOSEUPS`),
``fig11_metro.png`` (Hausdorff and mean Metro error per method against the target),
``simplification_cch_variants.png`` (renders of every CCH combination and weight mode),
``simplification_variants_metro.png`` (their Metro errors as bars),
``simplification_zero_saliency.png`` (where the default CCH saliency is exactly 0) and
``meshes/<model>_<target>_<method>.ply`` (every simplified mesh).

References
----------
N. Wei, K. Gao, R. Ji, P. Chen, "Surface Saliency Detection Based on Curvature
Co-Occurrence Histograms", IEEE Access, section III-C, Figs. 10 and 11.
M. Garland, P. Heckbert, "Surface Simplification Using Quadric Error Metrics", SIGGRAPH 1997.
C. H. Lee, A. Varshney, D. Jacobs, "Mesh Saliency", SIGGRAPH 2005.
P. Cignoni, C. Rocchini, R. Scopigno, "Metro: measuring error on simplified surfaces",
Computer Graphics Forum 17(2), 1998.
"""

from __future__ import annotations

import csv
import io
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

import cchsal.data
import cchsal._optional as extras
from cchsal._validate import positive_int
from cchsal.defaults import (
    DEFAULT_QUANTIZATION, QEM_ALPHA_PERCENTILE, QEM_LAMBDA, QEM_PLACEMENT, QEM_PLACEMENT_EQ7, QEM_WEIGHT_MODE,
)
from cchsal.errors import InputError
from cchsal.experiments import ExperimentResult
from cchsal.distance import metro
from cchsal.experiments.figures import MODELS, ModelView, compose_panels
from cchsal.io import atomic_open, read, write
from cchsal.pipeline import saliency
from cchsal.rendering import render
from cchsal.simplification import saliency_weights, simplify

__all__ = [
    "SimplificationExperiment",
    "run_simplification_experiment",
    "tables_markdown",
    "TARGETS",
    "FIG10_TARGET",
    "CCH_VARIANTS",
    "WEIGHT_MODES",
    "DEFAULT_WEIGHT_MODE",
    "COLUMNS",
]

#: The sweep of target face counts; the paper's Figs. 10 and 11 use 1000.
TARGETS = (500, 1000, 2000, 5000)
#: Target of the Fig. 10 renders and of the weight-scheme comparison.
FIG10_TARGET = 1000
#: Targets at which the CCH curvature x quantization combinations are run (5000 as well
#: would add a fifth to the run time).
VARIANT_TARGETS = (500, 1000, 2000)
#: CCH curvature estimator x quantization, besides the pipeline's default ("auto").
CCH_VARIANTS = (
    ("angle_defect", "uniform"),
    ("angle_defect", "clipped"),
    ("quadric", "uniform"),
    ("quadric", "clipped"),
)
#: Weight modes of :func:`cchsal.simplification.saliency_weights` that every saliency is run with.
WEIGHT_MODES = ("paper", "normalized", "rank")
#: The mode the Fig. 10/11 outputs call "Lee-QEM" and "CCH-QEM", and the CLI's default:
#: eq. 7 as written collapses the zero-saliency half of the bunny and the horse (see the
#: module notes and benchmarks/log/results-simplification.md).
DEFAULT_WEIGHT_MODE = QEM_WEIGHT_MODE
#: Other weight schemes measured at FIG10_TARGET in a full run, name -> description; the
#: evidence for choosing "normalized" (floor 1) among them.
CANDIDATE_SCHEMES = {
    "binary": "W = lam where S >= alpha and S > 0, else 1",
    "normalized-floor0.3": "max(eq7(S / mean S), 0.3)",
    "normalized-floor0.1": "max(eq7(S / mean S), 0.1)",
}
#: Metro face samples per direction (plus half as many edge samples and every vertex).
#: Against 2 * 10**5, the bunny's and the cow's errors at 1000 faces change in the fourth
#: digit, and Metro is most of the run time.
METRO_SAMPLES = 100_000
#: Share of the original's vertices, the most salient ones, whose distance to the
#: simplified surface is the detail error.
DETAIL_FRACTION = 0.10
#: Faces whose share of the total area is reported (the largest ones).
LARGEST_FACES = 10
#: quick=True: the cow, one target, the default CCH plus one other combination.
QUICK = {"models": ("cow",), "targets": (1000,), "variants": (("angle_defect", "uniform"),)}
#: Close-ups of the Fig. 10 meshes: the heads of the shipped models, as the original's
#: vertices beyond coordinate percentiles, (axis, ">" or "<", percentile); the camera frames
#: them. Other models get no close-up.
CLOSEUPS = {
    "cow": ((0, ">", 85.0),),
    "bunny": ((1, ">", 55.0), (0, "<", 45.0)),
    "horse": ((1, ">", 80.0), (2, ">", 60.0)),
}
#: Panel size of the renders (width, height), full and quick.
PANEL = (420, 400)
PANEL_QUICK = (260, 240)
#: Column order of simplification.csv.
COLUMNS = (
    "model", "target", "method", "label", "saliency", "curvature", "quantization", "weights",
    "n_faces_in", "n_vertices_in", "faces", "vertices", "saliency_zero_fraction", "alpha",
    "zero_weight_fraction", "max_ab", "max_ba", "mean_ab", "mean_ba", "rms_ab", "rms_ba", "hausdorff",
    "max_ab_abs", "max_ba_abs", "mean_ab_abs", "mean_ba_abs", "hausdorff_abs", "diagonal",
    "detail_cch", "detail_lee", "largest_faces_area_share", "simplify_seconds", "metro_seconds", "file",
)  # fmt: skip


# --------------------------------------------------------------------------- helpers


def _model(model, data_dir):
    """(name, path, ModelView) of a shipped model name or a mesh path."""

    if model in MODELS:
        if data_dir is None:
            return model, cchsal.data.path(MODELS[model].file), MODELS[model]
        path = Path(data_dir) / MODELS[model].file
        if not path.is_file():
            raise InputError(f"model {model!r} not found at {path}; pass data_dir= the folder that holds it")
        return model, path, MODELS[model]
    path = Path(model)
    if not path.is_file():
        raise InputError(f"{model}: not one of {', '.join(MODELS)} and no such file")
    return path.stem, path, ModelView(path.name, "y", (35.0, 20.0))


def _binary_weights(saliency, lam=QEM_LAMBDA, alpha_percentile=QEM_ALPHA_PERCENTILE):
    """Candidate scheme "binary": ``lam`` on the salient vertices (S >= alpha, S > 0), 1 elsewhere."""
    alpha = np.percentile(saliency, alpha_percentile)
    return np.where((saliency >= alpha) & (saliency > 0), lam, 1.0)


def _weights(saliency, scheme: str, reduction=None):

    if scheme == "rank":
        return saliency_weights(saliency, mode="rank", reduction=reduction)
    if scheme in WEIGHT_MODES:
        return saliency_weights(saliency, mode=scheme)
    if scheme == "binary":
        return _binary_weights(saliency)
    if scheme.startswith("normalized-floor"):
        return saliency_weights(saliency, mode="normalized", floor=float(scheme[len("normalized-floor"):]))
    raise ValueError(f"unknown weight scheme {scheme!r}")


def _label(method: str, scheme: str | None, variant=None) -> str:
    name = method if variant is None else f"{method}[{variant[0]},{variant[1]}]"
    return name if scheme is None else f"{name} {scheme}"


def _file_label(label: str) -> str:
    return label.replace("[", "_").replace("]", "").replace(",", "_").replace(" ", "_")


def _top(saliency, used, fraction):
    count = max(1, int(round(fraction * len(used))))
    return used[np.argsort(saliency[used], kind="stable")[-count:]]


def _largest_faces_share(points, faces, count=LARGEST_FACES):
    p0, p1, p2 = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    total = area.sum()
    return float(np.sort(area)[-count:].sum() / total) if total > 0 else float("nan")


def _flat(points, faces):
    """The mesh with unshared vertices, so that smooth shading draws every face flat."""
    corners = points[faces].reshape(-1, 3)
    return corners, np.arange(len(corners)).reshape(-1, 3)


def _write_csv(path: Path, rows: list, columns) -> None:

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
    with atomic_open(os.fspath(path)) as handle:
        handle.write(buffer.getvalue().encode())


def _mean_error(row) -> float:
    """The symmetric mean Metro error: the average of the two one-way means."""
    return 0.5 * (row["mean_ab"] + row["mean_ba"])


# --------------------------------------------------------------------------- one model


class _Runner:
    """Simplify one model with one set of weights and measure the result."""

    def __init__(self, name, points, faces, reference, out_dir: Path, seed: int, note, igl):
        self.name, self.points, self.faces = name, points, faces
        self.used = np.unique(faces)
        self.reference = reference  # "cch"/"lee" -> indices of the most salient vertices
        self.out_dir, self.seed, self.note, self.igl = out_dir, seed, note, igl
        self.meshes = {}  # (target, label) -> (points, faces)

    def run(self, target, method, scheme, saliency=None, variant=None, weights=None, curvature="", quantization=""):

        label = _label(method, scheme, variant)
        if weights is None and scheme is not None:
            weights = _weights(saliency, scheme, 1.0 - target / len(self.faces))
        clock = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # the applications' rank weights with their placement and hold (cchsal simplify's
            # defaults); eq. 7 and the other schemes place by the weighted quadric, as the paper
            placement = QEM_PLACEMENT if scheme == "rank" else QEM_PLACEMENT_EQ7
            simple_points, simple_faces = simplify(self.points, self.faces, target_faces=target, weights=weights,
                                                   placement=placement)
        simplify_seconds = time.perf_counter() - clock
        for warning in caught:
            self.note(f"{self.name} {label} at {target}: simplify warned: {warning.message}")
        clock = time.perf_counter()
        errors = metro(self.points, self.faces, simple_points, simple_faces, samples=METRO_SAMPLES, rng=self.seed)
        metro_seconds = time.perf_counter() - clock
        diagonal = errors.diagonal
        detail = {}
        for key, indices in self.reference.items():
            squared, _, _ = self.igl.point_mesh_squared_distance(self.points[indices], simple_points, simple_faces)
            detail[key] = float(np.sqrt(np.maximum(squared, 0.0)).mean() / diagonal)
        path = self.out_dir / "meshes" / f"{self.name}_{target}_{_file_label(label)}.ply"
        write(path, simple_points, simple_faces)
        self.meshes[(target, label)] = (simple_points, simple_faces)
        used_saliency = None if saliency is None else saliency[self.used]
        row = {
            "model": self.name, "target": target, "method": method, "label": label,
            "saliency": {"QEM": "none", "Lee-QEM": "lee"}.get(method, "cch"),
            "curvature": curvature, "quantization": quantization, "weights": scheme or "none",
            "n_faces_in": len(self.faces), "n_vertices_in": len(self.used),
            "faces": len(simple_faces), "vertices": len(simple_points),
            "saliency_zero_fraction": None if saliency is None else float(np.mean(used_saliency == 0)),
            "alpha": None if saliency is None else float(np.percentile(saliency, QEM_ALPHA_PERCENTILE)),
            "zero_weight_fraction": 0.0 if weights is None else float(np.mean(weights[self.used] == 0)),
            "hausdorff": errors.hausdorff / diagonal, "hausdorff_abs": errors.hausdorff, "diagonal": diagonal,
            "detail_cch": detail.get("cch"), "detail_lee": detail.get("lee"),
            "largest_faces_area_share": _largest_faces_share(simple_points, simple_faces),
            "simplify_seconds": simplify_seconds, "metro_seconds": metro_seconds,
            "file": path.relative_to(self.out_dir).as_posix(),
        }  # fmt: skip
        for key in ("max_ab", "max_ba", "mean_ab", "mean_ba", "rms_ab", "rms_ba"):
            row[key] = getattr(errors, key) / diagonal
            row[f"{key}_abs"] = getattr(errors, key)
        return row


def _saliencies(points, faces, variants, note, timings, name):
    """("cch", None) -> default CCH, ("cch", variant) -> CCH of a combination, ("lee", None) -> Lee."""

    found = {}
    clock = time.perf_counter()
    found[("cch", None)] = saliency(points, faces, method="cch-paper")
    timings[f"{name}/cch"] = time.perf_counter() - clock
    for variant in variants:
        clock = time.perf_counter()
        values = saliency(points, faces, method="cch-paper", curvature=variant[0], quantization=variant[1])
        timings[f"{name}/cch[{variant[0]},{variant[1]}]"] = time.perf_counter() - clock
        if np.array_equal(values, found[("cch", None)]):
            note(f"{name}: CCH[{variant[0]},{variant[1]}] gives the same saliency as the default CCH; not run twice")
            continue
        found[("cch", variant)] = values
    clock = time.perf_counter()
    found[("lee", None)] = saliency(points, faces, method="lee")
    timings[f"{name}/lee"] = time.perf_counter() - clock
    return found


# --------------------------------------------------------------------------- tables


def _fmt(value) -> str:
    return "" if value is None or value == "" else f"{value:.2e}"


def _rows(rows, **where):
    return [r for r in rows if all(r[k] == v for k, v in where.items())]


def _main_labels(rows, model):
    """Labels of the Fig. 10/11 methods present for ``model``, in display order."""
    wanted = ["QEM"] + [_label(m, s) for m in ("Lee-QEM", "CCH-QEM") for s in WEIGHT_MODES]
    present = {r["label"] for r in rows if r["model"] == model}
    return [label for label in wanted if label in present]


def _geometric_mean(values):
    values = np.asarray([v for v in values if v is not None and np.isfinite(v) and v > 0], dtype=np.float64)
    return float(np.exp(np.log(values).mean())) if values.size else float("nan")


def variant_ranking(rows, target=FIG10_TARGET) -> list:
    """CCH combinations and weight modes ranked by Metro error relative to QEM.

    For each CCH-QEM label at ``target`` faces: the geometric mean over the models of its
    symmetric mean Metro error and of its Hausdorff distance, each divided by plain QEM's
    on the same model, and of its detail errors divided by QEM's (``detail_ratio`` on the
    default CCH saliency's top vertices, which favors the default combination;
    ``detail_lee_ratio`` on Lee's, which is independent of every CCH combination).

    Returns
    -------
    list of dict
        ``label, curvature, quantization, weights, models, mean_ratio, hausdorff_ratio,
        detail_ratio, detail_lee_ratio``, sorted by ``mean_ratio`` then ``hausdorff_ratio``.
    """
    qem = {r["model"]: r for r in rows if r["target"] == target and r["method"] == "QEM"}
    groups: dict = {}
    for row in rows:
        if row["target"] != target or row["method"] != "CCH-QEM" or row["model"] not in qem:
            continue
        if row["weights"] not in WEIGHT_MODES:
            continue
        groups.setdefault(row["label"], []).append(row)
    ranking = []
    for label, group in groups.items():
        base = [qem[r["model"]] for r in group]
        ranking.append({
            "label": label, "curvature": group[0]["curvature"], "quantization": group[0]["quantization"],
            "weights": group[0]["weights"], "models": len(group),
            "mean_ratio": _geometric_mean([_mean_error(r) / _mean_error(b) for r, b in zip(group, base)]),
            "hausdorff_ratio": _geometric_mean([r["hausdorff"] / b["hausdorff"] for r, b in zip(group, base)]),
            "detail_ratio": _geometric_mean([r["detail_cch"] / b["detail_cch"] for r, b in zip(group, base)]),
            "detail_lee_ratio": _geometric_mean([r["detail_lee"] / b["detail_lee"] for r, b in zip(group, base)]),
        })  # fmt: skip
    ranking.sort(key=lambda e: (e["mean_ratio"], e["hausdorff_ratio"]))
    return ranking


def tables_markdown(rows, notes=(), *, target=FIG10_TARGET) -> str:
    """Markdown tables of a run.

    Parameters
    ----------
    rows : list of dict
        The rows of ``simplification.csv`` (as :func:`run_simplification_experiment`
        returns them under ``"rows"``).
    notes : sequence of str
    target : int
        The target of the Fig. 11 table and of the variant comparison.

    Returns
    -------
    str
    """
    lines = []
    models = list(dict.fromkeys(r["model"] for r in rows))
    targets = sorted({r["target"] for r in rows})

    if not rows:
        return "\n".join(["Notes:", ""] + [f"- {note}" for note in notes] + [""]) if notes else ""
    lines += [f"#### Metro error at {target} faces (fractions of the bbox diagonal; Fig. 11)", ""]
    lines += [
        "| model | method | faces | Hausdorff | max ab | max ba | mean ab | mean ba | detail (CCH top 10 %) "
        "| detail (Lee top 10 %) | area in 10 largest faces |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for model in models:
        for label in _main_labels(rows, model):
            for row in _rows(rows, model=model, target=target, label=label):
                lines.append(
                    f"| {model} | {label} | {row['faces']} | {_fmt(row['hausdorff'])} | {_fmt(row['max_ab'])} | "
                    f"{_fmt(row['max_ba'])} | {_fmt(row['mean_ab'])} | {_fmt(row['mean_ba'])} | "
                    f"{_fmt(row['detail_cch'])} | {_fmt(row['detail_lee'])} | {100 * row['largest_faces_area_share']:.1f} % |"
                )
    lines.append("")

    if len(targets) > 1:
        lines += ["#### Sweep of targets: Hausdorff / symmetric mean (average of the two one-way means)", ""]
        lines += ["| model | method | " + " | ".join(f"{t} faces" for t in targets) + " |"]
        lines += ["|---|---|" + "---:|" * len(targets)]
        for model in models:
            for label in _main_labels(rows, model):
                cells = []
                for t in targets:
                    found = _rows(rows, model=model, target=t, label=label)
                    cells.append(f"{_fmt(found[0]['hausdorff'])} / {_fmt(_mean_error(found[0]))}" if found else "")
                lines.append(f"| {model} | {label} | " + " | ".join(cells) + " |")
        lines.append("")

    variant_rows = [r for r in rows if r["target"] == target and r["method"] == "CCH-QEM" and r["weights"] in WEIGHT_MODES]
    if variant_rows:
        lines += [f"#### CCH curvature x quantization x weight mode at {target} faces", ""]
        lines += [
            "| model | curvature | quantization | weights | S = 0 | zero weights | Hausdorff | mean | "
            "detail (CCH top 10 %) | area in 10 largest faces |",
            "|---|---|---|---|---:|---:|---:|---:|---:|---:|",
        ]
        for row in variant_rows:
            lines.append(
                f"| {row['model']} | {row['curvature']} | {row['quantization']} | {row['weights']} | "
                f"{100 * row['saliency_zero_fraction']:.1f} % | {100 * row['zero_weight_fraction']:.1f} % | "
                f"{_fmt(row['hausdorff'])} | {_fmt(_mean_error(row))} | {_fmt(row['detail_cch'])} | "
                f"{100 * row['largest_faces_area_share']:.1f} % |"
            )
        lines.append("")
    variant_targets = sorted({r["target"] for r in rows if r["method"] == "CCH-QEM" and r["curvature"] != "auto"})
    for ranked_target in variant_targets or ([target] if variant_rows else []):
        ranking = variant_ranking(rows, ranked_target)
        if not ranking:
            continue
        lines += [
            f"Ranking at {ranked_target} faces: geometric mean over {', '.join(models)} of each error divided by "
            "plain QEM's on the same model (lower is better; 1 = as good as QEM).",
            "",
            "| rank | CCH-QEM | weights | mean / QEM | Hausdorff / QEM | detail (CCH top 10 %) / QEM "
            "| detail (Lee top 10 %) / QEM |",
            "|---:|---|---|---:|---:|---:|---:|",
        ]
        for rank, entry in enumerate(ranking, 1):
            lines.append(
                f"| {rank} | {entry['label'].rsplit(' ', 1)[0]} | {entry['weights']} | {entry['mean_ratio']:.2f} | "
                f"{entry['hausdorff_ratio']:.2f} | {entry['detail_ratio']:.2f} | {entry['detail_lee_ratio']:.2f} |"
            )
        lines.append("")

    candidates = [r for r in rows if r["target"] == target and r["method"] in ("Lee-QEM", "CCH-QEM")
                  and r["curvature"] == "auto" and r["weights"] != "none"]  # fmt: skip
    if any(r["weights"] in CANDIDATE_SCHEMES for r in candidates):
        lines += [f"#### Weight schemes at {target} faces (default CCH and Lee saliency)", ""]
        lines += [
            "| model | saliency | weights | Hausdorff | mean | detail (CCH top 10 %) | detail (Lee top 10 %) |",
            "|---|---|---|---:|---:|---:|---:|",
        ]
        for row in candidates:
            lines.append(
                f"| {row['model']} | {row['saliency']} | {row['weights']} | {_fmt(row['hausdorff'])} | "
                f"{_fmt(_mean_error(row))} | {_fmt(row['detail_cch'])} | {_fmt(row['detail_lee'])} |"
            )
        lines += ["", "Schemes: " + "; ".join(f"`{k}`: {v}" for k, v in {
            "paper": "eq. 7 as written", "normalized": "max(eq7(S / mean S), 1)", **CANDIDATE_SCHEMES}.items()) + ".", ""]  # fmt: skip

    if notes:
        lines += ["Notes:", ""] + [f"- {note}" for note in notes] + [""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- figures


def _plot_metro(rows, out_dir: Path) -> dict:
    """Fig. 11 style: Hausdorff and mean Metro error per method, against the target."""
    extras.require("matplotlib", "The simplification plots")
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator

    files = {}
    models = list(dict.fromkeys(r["model"] for r in rows))
    targets = sorted({r["target"] for r in rows})
    styles = {"QEM": ("black", "o", "-"), "Lee-QEM paper": ("tab:blue", "s", "--"),
              "Lee-QEM normalized": ("tab:blue", "s", "-"), "CCH-QEM paper": ("tab:red", "^", "--"),
              "CCH-QEM normalized": ("tab:red", "^", "-"), "Lee-QEM rank": ("tab:cyan", "s", "-."),
              "CCH-QEM rank": ("tab:green", "^", "-.")}  # fmt: skip
    figure = Figure(figsize=(10, 3.3 * len(models)), layout="constrained")
    axes = figure.subplots(len(models), 2, squeeze=False)
    for row_index, model in enumerate(models):
        labels = _main_labels(rows, model)
        for column, (title, value) in enumerate((("Hausdorff", lambda r: r["hausdorff"]),
                                                 ("mean (of both ways)", _mean_error))):  # fmt: skip
            axis = axes[row_index, column]
            if len(targets) > 1:
                for label in labels:
                    found = sorted(_rows(rows, model=model, label=label), key=lambda r: r["target"])
                    color, marker, line = styles.get(label, ("grey", "x", ":"))
                    axis.plot([r["target"] for r in found], [value(r) for r in found], color=color, marker=marker,
                              linestyle=line, label=label)  # fmt: skip
                axis.set_xscale("log")
                axis.xaxis.set_minor_locator(NullLocator())  # only the targets as ticks
                axis.set_xticks(targets, [str(t) for t in targets])
                axis.set_xlabel("target faces")
            else:
                found = [_rows(rows, model=model, label=label, target=targets[0])[0] for label in labels]
                axis.bar(range(len(found)), [value(r) for r in found],
                         color=[styles.get(label, ("grey",))[0] for label in labels],
                         hatch=None, alpha=0.85)  # fmt: skip
                for index, label in enumerate(labels):
                    if label.endswith("paper"):
                        axis.patches[index].set_hatch("//")
                axis.set_xticks(range(len(found)), [label.replace(" ", "\n") for label in labels], fontsize=7)
            axis.set_yscale("log")
            axis.set_ylabel("Metro error / bbox diagonal")
            axis.set_title(f"{model}: {title}" + (f", {targets[0]} faces" if len(targets) == 1 else ""), fontsize=10)
            axis.grid(True, which="both", alpha=0.3)
            if len(targets) > 1 and column == 0:
                axis.legend(fontsize=7)
    files["fig11"] = out_dir / "fig11_metro.png"
    figure.savefig(files["fig11"], dpi=110)

    variant_rows = [r for r in rows if r["target"] == FIG10_TARGET and r["method"] == "CCH-QEM"
                    and r["weights"] in WEIGHT_MODES]  # fmt: skip
    if variant_rows:
        figure = Figure(figsize=(11, 3.3 * len(models)), layout="constrained")
        axes = figure.subplots(len(models), 2, squeeze=False)
        for row_index, model in enumerate(models):
            found = [r for r in variant_rows if r["model"] == model]
            qem = _rows(rows, model=model, target=FIG10_TARGET, method="QEM")
            for column, (title, value) in enumerate((("Hausdorff", lambda r: r["hausdorff"]), ("mean", _mean_error))):
                axis = axes[row_index, column]
                colors = ["tab:red" if r["weights"] == "paper" else "tab:green" for r in found]
                axis.bar(range(len(found)), [value(r) for r in found], color=colors)
                if qem:
                    axis.axhline(value(qem[0]), color="black", linewidth=1.0, linestyle="--", label="QEM")
                    axis.legend(fontsize=7)
                names = [f"{r['curvature']}\n{r['quantization']}\n{r['weights']}" for r in found]
                axis.set_xticks(range(len(found)), names, fontsize=6)
                axis.set_yscale("log")
                axis.set_ylabel("Metro error / bbox diagonal")
                axis.set_title(f"{model}: CCH-QEM {title} at {FIG10_TARGET} faces")
                axis.grid(True, axis="y", which="both", alpha=0.3)
        files["variants_metro"] = out_dir / "simplification_variants_metro.png"
        figure.savefig(files["variants_metro"], dpi=110)
    return files


def _render_panels(models, rows, runners, saliency_zero, out_dir: Path, quick: bool) -> dict:
    """Fig. 10 and the variant and zero-saliency renders."""

    size = PANEL_QUICK if quick else PANEL
    files = {}

    def show(view, points, faces, frame, **options):
        flat_points, flat_faces = _flat(points, faces)
        return render(flat_points, flat_faces, views=[view.view], up=view.up, size=size, frame=frame,
                      edges=True, **options)  # fmt: skip

    panels, captions = [], []
    columns = 0
    for name, view in models:
        runner = runners[name]
        labels = [label for label in _main_labels(rows, name)]
        row_panels = [render(runner.points, runner.faces, views=[view.view], up=view.up, size=size)]
        row_captions = [f"{name}, {len(runner.faces)} faces"]
        for label in labels:
            points, faces = runner.meshes[(FIG10_TARGET, label)]
            row_panels.append(show(view, points, faces, runner.points))
            row_captions.append(f"{label}, {len(faces)} faces")
        columns = max(columns, len(row_panels))
        panels += row_panels
        captions += row_captions
    files["fig10"] = out_dir / "fig10_simplified.png"
    compose_panels(files["fig10"], panels, captions, columns=columns,
             title=f"Fig. 10: QEM, Lee-QEM and CCH-QEM at {FIG10_TARGET} faces (eq. 7 'paper' and 'normalized' weights)",
             panel_size=size)  # fmt: skip

    panels, captions = [], []
    columns = 0
    for name, view in models:
        if name not in CLOSEUPS:
            continue
        runner = runners[name]
        keep = np.ones(len(runner.points), bool)
        keep[np.setdiff1d(np.arange(len(runner.points)), runner.used)] = False
        for axis, side, percentile in CLOSEUPS[name]:
            bound = np.percentile(runner.points[runner.used, axis], percentile)
            keep &= runner.points[:, axis] > bound if side == ">" else runner.points[:, axis] < bound
        frame = runner.points[keep]
        row_panels = [render(runner.points, runner.faces, views=[view.view], up=view.up, size=size, frame=frame)]
        row_captions = [f"{name} (head)"]
        for label in _main_labels(rows, name):
            points, faces = runner.meshes[(FIG10_TARGET, label)]
            row_panels.append(show(view, points, faces, frame))
            row_captions.append(label)
        columns = max(columns, len(row_panels))
        panels += row_panels
        captions += row_captions
    if panels:
        files["fig10_closeups"] = out_dir / "fig10_closeups.png"
        compose_panels(files["fig10_closeups"], panels, captions, columns=columns,
                 title=f"Close-ups of the {FIG10_TARGET}-face meshes", panel_size=size)  # fmt: skip

    panels, captions = [], []
    columns = 0
    for name, view in models:
        runner = runners[name]
        found = [r for r in rows if r["model"] == name and r["target"] == FIG10_TARGET and r["method"] == "CCH-QEM"
                 and r["weights"] in WEIGHT_MODES]  # fmt: skip
        for row in found:
            points, faces = runner.meshes[(FIG10_TARGET, row["label"])]
            panels.append(show(view, points, faces, runner.points))
            captions.append(f"{name}: {row['curvature']}, {row['quantization']}, {row['weights']}")
        columns = max(columns, len(found))
    if panels:
        files["cch_variants"] = out_dir / "simplification_cch_variants.png"
        compose_panels(files["cch_variants"], panels, captions, columns=columns,
                 title=f"CCH-QEM at {FIG10_TARGET} faces: curvature x quantization x weight mode", panel_size=size)  # fmt: skip

    panels, captions = [], []
    for name, view in models:
        runner = runners[name]
        zero = saliency_zero[name].astype(np.float64)
        panels.append(render(runner.points, runner.faces, zero, views=[view.view], up=view.up, size=size,
                             clim=(0.0, 1.0), cmap="coolwarm", show_bar=False))  # fmt: skip
        captions.append(f"{name}: S = 0 on {100 * zero[np.unique(runner.faces)].mean():.0f} % (red)")
    files["zero_saliency"] = out_dir / "simplification_zero_saliency.png"
    compose_panels(files["zero_saliency"], panels, captions, columns=len(panels),
             title="Default CCH saliency exactly 0",
             panel_size=size)  # fmt: skip
    return files


# --------------------------------------------------------------------------- experiment


@dataclass
class SimplificationExperiment(ExperimentResult):
    """What :func:`run_simplification_experiment` measured and wrote.

    Attributes
    ----------
    notes, files, seconds, parameters
        As in :class:`cchsal.experiments.ExperimentResult`.
    timings : dict
        Saliency seconds per model and method.
    rows : list of dict
        The rows of ``simplification.csv``.
    images : list of path
        The PNGs written.
    markdown : str
        The tables.
    ranking : list
        :func:`variant_ranking` at :data:`FIG10_TARGET`; empty if not run.
    """

    rows: list = field(default_factory=list)
    images: list = field(default_factory=list)
    markdown: str = ""
    ranking: list = field(default_factory=list)


def run_simplification_experiment(
    models=None,
    out_dir="report/simplification",
    targets=None,
    quick: bool = False,
    *,
    data_dir=None,
    variants=None,
    variant_targets=None,
    candidates: bool | None = None,
    renders: bool = True,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run the simplification experiment and write its CSV, tables, plots, renders and meshes.

    Parameters
    ----------
    models : sequence of str, optional
        Names in :data:`cchsal.experiments.figures.MODELS` (``cow``, ``bunny``, ``horse``)
        or paths to mesh files; default all three (``quick``: cow).
    out_dir : str or Path
        Where the outputs go (created if missing).
    targets : sequence of int, optional
        Target face counts; default :data:`TARGETS` (``quick``: 1000). A target at or above
        a model's face count is skipped for that model (noted).
    quick : bool
        The :data:`QUICK` settings for whatever ``models``, ``targets`` and ``variants``
        leave unset, no weight-scheme candidates, small renders: well under a minute.
    data_dir : str or Path, optional
        Where the shipped models are; default :mod:`cchsal.data`.
    variants : sequence of (curvature, quantization), optional
        CCH combinations run besides the default; default :data:`CCH_VARIANTS`
        (``quick``: one of them).
    variant_targets : sequence of int, optional
        Targets at which those combinations run; default :data:`VARIANT_TARGETS`.
    candidates : bool, optional
        Also run :data:`CANDIDATE_SCHEMES` at :data:`FIG10_TARGET`; default ``not quick``.
    renders : bool
        Draw the PNG renders (pyvista, or matplotlib's fallback for small meshes).
    seed : int
        Seed of the Metro samples (the same samples on the original for every method).
    progress : callable, optional
        Called with one line of text per finished step (the CLI prints it).

    Returns
    -------
    SimplificationExperiment

    Raises
    ------
    InputError
        An unknown model or a missing file.
    ValueError
        A target < 1.
    """
    start = time.perf_counter()
    report = progress or (lambda message: None)
    out_dir = Path(out_dir)
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    if models is None:
        models = QUICK["models"] if quick else ("cow", "bunny", "horse")
    if targets is None:
        targets = QUICK["targets"] if quick else TARGETS
    targets = tuple(sorted({positive_int(int(t) if isinstance(t, np.integer) else t, "targets") for t in targets}))
    if variants is None:
        variants = QUICK["variants"] if quick else CCH_VARIANTS
    variants = tuple(tuple(v) for v in variants)
    variant_targets = tuple(VARIANT_TARGETS if variant_targets is None else variant_targets)
    if candidates is None:
        candidates = not quick
    igl = extras.require("igl", "The simplification experiment's detail error")

    notes: list = []
    note = notes.append
    rows: list = []
    timings: dict = {}
    runners: dict = {}
    saliency_zero: dict = {}
    resolved = [_model(model, data_dir) for model in models]
    for name, path, _ in resolved:
        surface = read(str(path))
        points, faces = surface.points, surface.faces
        if faces is None or len(faces) == 0:
            raise InputError(f"{path}: has no faces; the simplification experiment needs a mesh")
        found = _saliencies(points, faces, variants, note, timings, name)
        report(f"{name}: saliency ready ({time.perf_counter() - start:.0f} s)")
        used = np.unique(faces)
        reference = {"cch": _top(found[("cch", None)], used, DETAIL_FRACTION),
                     "lee": _top(found[("lee", None)], used, DETAIL_FRACTION)}  # fmt: skip
        saliency_zero[name] = found[("cch", None)] == 0
        runner = _Runner(name, points, faces, reference, out_dir, seed, note, igl)
        runners[name] = runner
        for target in targets:
            if target >= len(faces):
                note(f"{name}: target {target} skipped, the model has only {len(faces)} faces")
                continue
            rows.append(runner.run(target, "QEM", None))
            for (kind, variant), values in found.items():
                if variant is not None and target not in variant_targets:
                    continue
                method = "Lee-QEM" if kind == "lee" else "CCH-QEM"
                curvature = "auto" if variant is None else variant[0]
                quantization = (DEFAULT_QUANTIZATION if variant is None else variant[1]) if kind == "cch" else ""
                schemes = list(WEIGHT_MODES)
                if candidates and target == FIG10_TARGET and variant is None:
                    schemes += list(CANDIDATE_SCHEMES)
                for scheme in schemes:
                    if scheme == "paper" and not np.any(values[used]):
                        note(f"{name} {method} {scheme} at {target}: skipped, the saliency is 0 at every vertex "
                             "(eq. 7 would weigh every quadric by 0)")  # fmt: skip
                        continue
                    rows.append(runner.run(target, method, scheme, values, variant,
                                           curvature=curvature, quantization=quantization))  # fmt: skip
            report(f"{name}: {target} faces done ({time.perf_counter() - start:.0f} s)")

    files = {}
    files["csv"] = out_dir / "simplification.csv"
    _write_csv(files["csv"], rows, COLUMNS)
    if rows:
        files.update(_plot_metro(rows, out_dir))
    if renders and rows and FIG10_TARGET in targets:
        files.update(_render_panels([(name, view) for name, _, view in resolved], rows, runners, saliency_zero,
                                    out_dir, quick))  # fmt: skip
        report(f"renders done ({time.perf_counter() - start:.0f} s)")
    files["meshes"] = out_dir / "meshes"
    rankings = {t: variant_ranking(rows, t) for t in targets if t in variant_targets}
    for ranked_target, ranking in rankings.items():
        for mode in WEIGHT_MODES:
            best = next((e for e in ranking if e["weights"] == mode), None)
            if best is None:
                continue
            note(
                f"lowest Metro mean among CCH-QEM combinations at {ranked_target} faces with {mode} weights: "
                f"{best['label']} (mean {best['mean_ratio']:.2f}x QEM, Hausdorff {best['hausdorff_ratio']:.2f}x QEM, "
                f"geometric mean over {best['models']} model(s))"
            )
    ranking = rankings.get(FIG10_TARGET, [])
    seconds = time.perf_counter() - start
    note(f"wall time {seconds:.0f} s")
    markdown = tables_markdown(rows, notes)
    files["tables"] = out_dir / "simplification_tables.md"

    with atomic_open(os.fspath(files["tables"])) as handle:
        handle.write(markdown.encode())
    order = ("fig10", "fig10_closeups", "fig11", "zero_saliency", "cch_variants", "variants_metro")
    images = [os.fspath(files[key]) for key in order if key in files]
    parameters = {
        "models": [name for name, _, _ in resolved], "targets": list(targets), "lam": QEM_LAMBDA,
        "alpha_percentile": QEM_ALPHA_PERCENTILE, "weight_modes": list(WEIGHT_MODES),
        "default_weight_mode": DEFAULT_WEIGHT_MODE, "cch_default": {"curvature": "auto", "quantization": DEFAULT_QUANTIZATION},
        "cch_variants": [list(v) for v in variants], "variant_targets": list(variant_targets), "candidates": list(CANDIDATE_SCHEMES) if candidates else [],
        "metro_samples": METRO_SAMPLES, "detail_fraction": DETAIL_FRACTION, "seed": seed, "quick": quick,
    }  # fmt: skip
    return SimplificationExperiment(
        notes=notes, files=files, seconds=seconds, parameters=parameters, timings=timings,
        rows=rows, images=images, markdown=markdown, ranking=ranking,
    )  # fmt: skip

"""Saliency-weighted QEM against plain QEM: overall Metro error and error at the salient vertices.

For each model, target face count and weighting, two ratios to plain QEM (``weights=None``
with ``cchsal simplify``'s ``max_normal_turn``, :data:`cchsal.defaults.MAX_NORMAL_TURN_CLI`:
``cchsal simplify --weights none``) measured in the same run:

* *overall*: the Metro mean (``cchsal.distance.metro``, both directions, area-weighted face
  samples; the average of the two one-way means) of the weighted result over plain QEM's;
* *salient*: the mean distance from the original's 10 % most salient vertices, by the
  DEFAULT saliency (``cchsal.pipeline.saliency(points, faces)``), to the simplified
  surface, over plain QEM's.

The goal (issue 12): overall <= 1.15 and salient <= 0.85 on every model with the defaults.
Weightings (all from the default saliency S unless named):

* ``paper``: eq. 7 as written (``saliency_weights(S, mode="paper")``), with the paper's
  90-degree flip test (``--weight-mode paper``); every other weighting of ours uses the CLI's
  ``max_normal_turn``;
* ``normalized``: eq. 7 on S / mean(S), floored at 1 (the default before this benchmark);
* ``previous-cli``: what ``cchsal simplify`` did before: ``normalized`` weights from an
  angle-defect, clipped CCH saliency;
* ``rank``: the default now: the bounded rank ramp
  ``saliency_weights(S, mode="rank", reduction=1 - t / f)`` with ``placement="plain"`` and
  the default ``hold`` (``cchsal.defaults.QEM_PLACEMENT``, ``QEM_HOLD``);
* ``rank-weighted``: the same weights placing the vertices (``placement="weighted"``, the
  default before the regional saliency);
* ``rank-order``: the same weights with ``placement="plain", hold=0`` (collapse order only,
  no tie-break);
* ``plain-flip``: plain QEM with the 90-degree flip test only (``max_normal_turn=90``, the
  library's default and the paper's QEM);
* ``meshlab`` and ``meshlab-weighted``: MeshLab's quadric edge collapse without and with
  ``qualityweight=True``, the quality being the ``rank`` weights (MeshLab maps quality q
  to ``1 + 99 ((q - min) / (max - min))**2`` itself); ratios to OUR plain QEM.

Models: the shipped cow, bunny and horse; ``plate``, a generated CAD-like part (an open
height field, 81 x 81 = 6,561 vertices, with a filleted pocket, three spherical bosses, a
half-pipe, a V-groove and a chamfered step: sharp creases on and off the grid lines);
``bracket``, a closed CAD part of genus 2 built by MeshLab's booleans (a block with a
cylindrical groove, two through holes, a 45-degree chamfer and a cylindrical boss, the
cylinders faceted with 96-192 sides) and split by trimesh until no edge is longer than
BRACKET_EDGE (irregular triangles and slivers, as in a CAD export); ``toy``, a cartoon-like figure (the union of nine ellipsoids:
body, head, ears, arms, feet, nose, Taubin-smoothed and remeshed, about 7,100 vertices);
``bunny-fine``, the bunny Loop-subdivided once with noise of 2e-4 of the diagonal
(139,122 vertices, a stand-in for a dense scan). ``--sweep`` adds rank caps and starts at
1000 faces and hold values at 1000 and 2000 faces; ``--turn-sweep`` runs plain QEM and the
rank default at each ``max_normal_turn`` of TURN_SWEEP; ``--renders DIR`` writes close-ups of
each model's most salient region at 1000 faces (original, plain QEM, rank, MeshLab
weighted), cropped to the faces near it and seen along its mean normal.

    .venv/bin/python benchmarks/bench_simplify_detail.py --write benchmarks/log/bench-simplify-detail.md \\
        --renders benchmarks/log/results-simplification --sweep
"""

from __future__ import annotations

import os

# pymeshlab ships an old libtbb; keep numba on OpenMP if anything parallel compiles
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import argparse  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from datetime import date  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from cchsal import data  # noqa: E402
from cchsal.defaults import MAX_NORMAL_TURN_CLI, MAX_NORMAL_TURN_EQ7, QEM_HOLD, QEM_PLACEMENT  # noqa: E402
from cchsal.defaults import RANK_FULL_REDUCTION, RANK_WEIGHT_CAP, RANK_WEIGHT_START  # noqa: E402
from cchsal.io import read  # noqa: E402
from cchsal.distance import metro  # noqa: E402
from cchsal.pipeline import saliency  # noqa: E402
from cchsal.simplification import rank_reduction, saliency_weights, simplify  # noqa: E402
from cchsal.synthetic import bracket_mesh  # noqa: E402

SHIPPED = data.MODELS
MODELS = ("cow", "bunny", "horse", "plate", "bracket", "toy", "bunny-fine")
#: (view, up) of each model's render; the shipped ones as in cchsal.experiments.figures.
VIEWS = {"cow": ((35.0, 20.0), "y"), "bunny": ((-35.0, 20.0), "y"), "horse": ((110.0, 15.0), "z"),
         "plate": ((20.0, 50.0), "z"), "bracket": ((30.0, 35.0), "z"), "toy": ((20.0, 10.0), "z"),
         "bunny-fine": ((-35.0, 20.0), "y")}  # fmt: skip
WEIGHTINGS = ("paper", "normalized", "previous-cli", "rank", "rank-weighted", "rank-order", "plain-flip", "meshlab",
              "meshlab-weighted")  # fmt: skip
GOAL_OVERALL = 1.15
GOAL_SALIENT = 0.85
SALIENT_FRACTION = 0.10
#: Below this fraction of the diagonal an error is "exact" (a polyhedral part kept exactly).
EXACT = 1e-9
#: --sweep: (cap, start percentile) pairs tried at 1000 faces (default placement and hold) ...
SWEEP = [(c, s) for c in (3.0, 5.0, 10.0, 20.0) for s in (70.0, 80.0, 90.0)]
#: ... and hold values (default cap and start, placement "plain") at these targets.
HOLD_SWEEP = (0.0, 1e-7, 1e-6, 1e-5, 1e-4)
HOLD_SWEEP_TARGETS = (1000, 2000)
#: --turn-sweep: max_normal_turn values (degrees) tried for plain QEM and the rank default.
TURN_SWEEP = (20.0, 30.0, 37.0, 45.0, 60.0, 90.0)


# --------------------------------------------------------------------------- models


def plate(n=81):
    """A CAD-like open part as a height field on an n x n grid over the unit square."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = np.zeros_like(x)
    inside = np.minimum.reduce([x - 0.08, 0.42 - x, y - 0.08, 0.55 - y])
    t = np.clip(inside / 0.06, 0, 1)
    z -= 0.06 * (1 - np.sqrt(1 - t**2))  # filleted pocket
    for cx, cy, big, rim in [(0.7, 0.25, 0.2, 0.14), (0.85, 0.55, 0.1, 0.08), (0.25, 0.8, 0.15, 0.1)]:
        r = np.hypot(x - cx, y - cy)  # spherical bosses with a sharp rim
        z += np.where(r < rim, np.sqrt(np.maximum(big**2 - r**2, 0)) - np.sqrt(big**2 - rim**2), 0)
    dy = np.abs(y - 0.68)  # half-pipe with sharp edges
    z -= np.where((dy < 0.05) & (x > 0.5), np.sqrt(np.maximum(0.05**2 - dy**2, 0)), 0)
    z -= 0.03 * np.clip(1 - np.abs(x - 0.5) / 0.03, 0, 1) * (y > 0.05) * (y < 0.95)  # V-groove
    z += 0.04 * np.clip((x - 0.9) / 0.04, 0, 1)  # chamfered step
    points = np.c_[x.ravel(), y.ravel(), z.ravel()]
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    b, c = a + n, a + 1
    faces = np.concatenate([np.c_[a, b, b + 1], np.c_[a, b + 1, c]])
    return points, faces.astype(np.int64)


def bunny_fine(seed=0):
    """The bunny, referenced vertices only, Loop-subdivided once, with Gaussian noise."""
    import trimesh

    bunny = read(data.path("bunny"))
    used = np.unique(bunny.faces)
    remap = np.full(len(bunny.points), -1)
    remap[used] = np.arange(len(used))
    points, faces = trimesh.remesh.subdivide_loop(bunny.points[used], remap[bunny.faces], iterations=1)
    diagonal = np.linalg.norm(points.max(0) - points.min(0))
    points = points + np.random.default_rng(seed).normal(0.0, 2e-4 * diagonal, points.shape)
    return np.asarray(points, np.float64), np.asarray(faces, np.int64)


def _meshlab_arrays(mesh_set):
    mesh = mesh_set.current_mesh()
    return mesh.vertex_matrix().copy(), mesh.face_matrix().astype(np.int64)


def bracket():
    """A closed CAD part by MeshLab's booleans (:func:`cchsal.synthetic.bracket_mesh`)."""
    return bracket_mesh(max_edge=BRACKET_EDGE)


def toy():
    """A cartoon-like figure: nine ellipsoids united, Taubin-smoothed and remeshed."""
    import pymeshlab
    import trimesh

    parts = [((0, 0, 0), (0.55, 0.45, 0.65)), ((0, 0, 0.95), (0.45, 0.42, 0.42)),
             ((0.28, 0, 1.38), (0.12, 0.08, 0.22)), ((-0.28, 0, 1.38), (0.12, 0.08, 0.22)),
             ((0.55, 0.05, 0.2), (0.32, 0.13, 0.13)), ((-0.55, 0.05, 0.2), (0.32, 0.13, 0.13)),
             ((0.25, 0.1, -0.62), (0.16, 0.26, 0.1)), ((-0.25, 0.1, -0.62), (0.16, 0.26, 0.1)),
             ((0, 0.42, 0.92), (0.09, 0.1, 0.08))]  # fmt: skip
    mesh_set = pymeshlab.MeshSet()
    current = None
    for center, radii in parts:
        ellipsoid = trimesh.creation.icosphere(subdivisions=4)
        ellipsoid.apply_scale(radii)
        ellipsoid.apply_translation(center)
        mesh_set.add_mesh(pymeshlab.Mesh(ellipsoid.vertices, ellipsoid.faces))
        if current is not None:
            mesh_set.generate_boolean_union(first_mesh=current, second_mesh=mesh_set.current_mesh_id())
        current = mesh_set.current_mesh_id()
    mesh_set.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PercentageValue(1.0), iterations=6)
    mesh_set.apply_coord_taubin_smoothing(stepsmoothnum=30)
    mesh_set.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PercentageValue(1.12), iterations=4)
    return _meshlab_arrays(mesh_set)


#: Longest edge of the bracket's triangles (its block is 2 x 1.2 x 0.6).
BRACKET_EDGE = 0.4

GENERATED = {"plate": plate, "bracket": bracket, "toy": toy, "bunny-fine": bunny_fine}


def load(name):
    if name in SHIPPED:
        surface = read(data.path(name))
        return surface.points, surface.faces
    return GENERATED[name]()


# --------------------------------------------------------------------------- measures


def meshlab_simplify(points, faces, target, quality=None):
    import pymeshlab

    mesh_set = pymeshlab.MeshSet()
    extra = {} if quality is None else {"v_scalar_array": np.asarray(quality, np.float64)}
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=points, face_matrix=faces.astype(np.int32), **extra))
    mesh_set.meshing_decimation_quadric_edge_collapse(
        targetfacenum=target, preserveboundary=True, preservenormal=True, optimalplacement=True,
        qualityweight=quality is not None,
    )  # fmt: skip
    mesh = mesh_set.current_mesh()
    return mesh.vertex_matrix().copy(), mesh.face_matrix().astype(np.int64)


class Model:
    def __init__(self, name, samples, seed):
        import igl

        self.igl = igl
        self.name = name
        self.points, self.faces = load(name)
        self.used = np.unique(self.faces)
        start = time.perf_counter()
        self.saliency = saliency(self.points, self.faces)
        self.saliency_seconds = time.perf_counter() - start
        s = self.saliency[self.used]
        count = max(1, int(round(SALIENT_FRACTION * len(self.used))))
        self.top = self.used[np.argsort(s, kind="stable")[::-1][:count]]
        self.zero_share = float(np.mean(s == 0))
        self.diagonal = float(np.linalg.norm(self.points[self.used].max(0) - self.points[self.used].min(0)))
        self.samples, self.seed = samples, seed
        self._previous = None

    def previous_saliency(self):
        if self._previous is None:
            self._previous = saliency(self.points, self.faces, curvature="angle_defect", quantization="clipped")
        return self._previous

    def errors(self, result):
        m = metro(self.points, self.faces, result[0], result[1], samples=self.samples, rng=self.seed)
        squared, _, _ = self.igl.point_mesh_squared_distance(self.points[self.top], result[0], result[1])
        return {
            "faces": len(result[1]),
            "overall": 0.5 * (m["mean_ab"] + m["mean_ba"]) / self.diagonal,
            "hausdorff": m["hausdorff"] / self.diagonal,
            "salient": float(np.sqrt(np.maximum(squared, 0.0)).mean()) / self.diagonal,
        }

    def run(self, target, weighting, cap=None, start=None, hold=None, turn=MAX_NORMAL_TURN_CLI):
        """One simplification and its errors; ``turn`` is ``max_normal_turn`` (the CLI's by default)."""
        s = self.saliency
        began = time.perf_counter()
        if weighting == "plain":
            result = simplify(self.points, self.faces, target_faces=target, max_normal_turn=turn)
        elif weighting == "plain-flip":  # the paper's QEM: the 90-degree flip test only
            result = simplify(self.points, self.faces, target_faces=target, max_normal_turn=MAX_NORMAL_TURN_EQ7)
        elif weighting == "paper":  # cchsal simplify --weight-mode paper: the paper's CCH-QEM, 90 degrees
            result = simplify(self.points, self.faces, target_faces=target, weights=saliency_weights(s, mode="paper"),
                              max_normal_turn=MAX_NORMAL_TURN_EQ7)
        elif weighting == "normalized":
            result = simplify(self.points, self.faces, target_faces=target, weights=saliency_weights(s, mode=weighting),
                              max_normal_turn=turn)
        elif weighting == "previous-cli":
            weights = saliency_weights(self.previous_saliency(), mode="normalized")
            result = simplify(self.points, self.faces, target_faces=target, weights=weights, max_normal_turn=turn)
        elif weighting in ("rank", "rank-weighted", "rank-order", "sweep", "hold-sweep"):
            weights = saliency_weights(s, mode="rank", cap=cap, start_percentile=start,
                                       reduction=rank_reduction(len(self.faces), target))
            placement = {"rank-weighted": "weighted", "rank-order": "plain", "hold-sweep": "plain"}.get(
                weighting, QEM_PLACEMENT)
            if weighting == "rank-order":
                hold = 0.0
            options = {"hold": hold} if placement == "plain" else {}
            result = simplify(self.points, self.faces, target_faces=target, weights=weights, placement=placement,
                              max_normal_turn=turn, **options)
        elif weighting == "meshlab":
            result = meshlab_simplify(self.points, self.faces, target)
        elif weighting == "meshlab-weighted":
            weights = saliency_weights(s, mode="rank", reduction=rank_reduction(len(self.faces), target))
            result = meshlab_simplify(self.points, self.faces, target, weights)
        else:
            raise ValueError(weighting)
        seconds = time.perf_counter() - began
        return result, self.errors(result), seconds


def boundary_edges(faces):
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    return unique[counts == 1]


def boundary_drift(model, result):
    """Largest distance from a boundary vertex of the result to the original's boundary edges."""
    original = boundary_edges(model.faces)
    kept = np.unique(boundary_edges(result[1]))
    if len(original) == 0 or len(kept) == 0:
        return None
    a, b = model.points[original[:, 0]], model.points[original[:, 1]]
    worst = 0.0
    for p in result[0][kept]:
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        worst = max(worst, float(np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1))))
    return worst / model.diagonal


def weight_statistics(model):
    """Per mode: largest weight, 99th percentile, share of weights >= 10, share exactly 0."""
    out = {}
    for mode in ("paper", "normalized", "rank"):
        w = saliency_weights(model.saliency, mode=mode)[model.used]
        out[mode] = (float(w.max()), float(np.percentile(w, 99)), float(np.mean(w >= 10)), float(np.mean(w == 0)))
    w = saliency_weights(model.previous_saliency(), mode="normalized")[model.used]
    out["previous-cli"] = (float(w.max()), float(np.percentile(w, 99)), float(np.mean(w >= 10)), float(np.mean(w == 0)))
    overlap = np.intersect1d(np.argsort(model.previous_saliency()[model.used])[::-1][: len(model.top)],
                             np.searchsorted(model.used, model.top)).size / len(model.top)  # fmt: skip
    return out, overlap


def ratio(value, base):
    """value / base, or None when both are exact (below EXACT); inf when only base is."""
    if base < EXACT:
        return None if value < EXACT else float("inf")
    return value / base


def fmt_ratio(r):
    return "exact" if r is None else f"{r:.3f}"


def meets(row):
    overall, salient = row["overall_ratio"], row["salient_ratio"]
    ok_overall = overall is None or overall <= GOAL_OVERALL
    ok_salient = salient is None or salient <= GOAL_SALIENT
    return ok_overall and ok_salient


def turn_sweep(model, target):
    """Plain QEM and the rank default at each TURN_SWEEP bound; ratios to plain QEM at 90 degrees
    and (rank) to plain QEM at the same bound."""
    plain = {turn: model.run(target, "plain", turn=turn)[1] for turn in TURN_SWEEP}
    meshlab = model.run(target, "meshlab")[1]
    out = []
    for turn in TURN_SWEEP:
        _, err, seconds = model.run(target, "rank", turn=turn)
        row = {"model": model.name, "target": target, "turn": turn, "plain_faces": plain[turn]["faces"],
               "plain_overall": plain[turn]["overall"], "meshlab_overall": meshlab["overall"],
               "plain_vs_flip": ratio(plain[turn]["overall"], plain[90.0]["overall"]),
               "overall_ratio": ratio(err["overall"], plain[turn]["overall"]),
               "salient_ratio": ratio(err["salient"], plain[turn]["salient"]), "faces": err["faces"]}  # fmt: skip
        out.append(row)
        print(f"{model.name:10s} {target:5d} turn {turn:4g}: plain {row['plain_overall']:.2e} "
              f"({fmt_ratio(row['plain_vs_flip'])} of 90 deg, meshlab {meshlab['overall']:.2e}) rank overall "
              f"{fmt_ratio(row['overall_ratio'])} salient {fmt_ratio(row['salient_ratio'])} faces "
              f"{row['plain_faces']}/{row['faces']} {'ok' if meets(row) else 'MISSES'}", flush=True)  # fmt: skip
    return out


def turn_markdown(turn_rows):
    lines = ["", "## max_normal_turn: plain QEM and the rank default (overall / salient)", "",
             "Per bound (degrees): plain QEM's overall Metro mean (fraction of the diagonal) and, in brackets, its "
             "ratio to plain QEM at 90 degrees; then the rank default's overall / salient ratios to plain QEM at the "
             "same bound. MeshLab's plain QEM overall in the last column.", ""]  # fmt: skip
    lines.append("| model | target | " + " | ".join(f"{t:g} deg" for t in TURN_SWEEP) + " | MeshLab plain |")
    lines.append("|---|---:|" + "---|" * len(TURN_SWEEP) + "---:|")
    keys = list(dict.fromkeys((r["model"], r["target"]) for r in turn_rows))
    for name, target in keys:
        cells = []
        for turn in TURN_SWEEP:
            (r,) = [r for r in turn_rows if r["model"] == name and r["target"] == target and r["turn"] == turn]
            mark = "" if meets(r) else " (misses)"
            faces = "" if r["plain_faces"] <= target else f", plain stops at {r['plain_faces']}"
            cells.append(f"{r['plain_overall']:.2e} ({fmt_ratio(r['plain_vs_flip'])}{faces}): "
                         f"{fmt_ratio(r['overall_ratio'])} / {fmt_ratio(r['salient_ratio'])}{mark}")
        lines.append(f"| {name} | {target} | " + " | ".join(cells) + f" | {r['meshlab_overall']:.2e} |")
    lines.append("")
    for turn in TURN_SWEEP:
        mine = [r for r in turn_rows if r["turn"] == turn]
        lines.append(f"- {turn:g} degrees: the rank default meets both goals in {sum(meets(r) for r in mine)} of "
                     f"{len(mine)} runs.")
    return lines


# --------------------------------------------------------------------------- renders


def salient_region(model, fraction=0.08):
    """Center and radius of the densest cluster of the most salient vertices, and the
    original vertices within that radius (the frame every panel of the row shares)."""
    from scipy.spatial import cKDTree

    top_points = model.points[model.top]
    radius = fraction * model.diagonal
    tree = cKDTree(top_points)
    counts = np.array([len(n) for n in tree.query_ball_point(top_points, radius)])
    center = top_points[np.argmax(counts)]
    around = np.linalg.norm(model.points[model.used] - center, axis=1) < radius
    return center, radius, model.points[model.used][around]


def near(points, faces, center, radius):
    """Faces with a vertex, an edge midpoint or the centroid within ``radius`` of ``center``."""
    corners = points[faces]
    samples = np.concatenate([corners, 0.5 * (corners + np.roll(corners, 1, axis=1)), corners.mean(1, keepdims=True)],
                             axis=1)  # fmt: skip
    return (np.linalg.norm(samples - center, axis=2) < radius).any(axis=1)


def salient_view(model, center, radius, up, fallback):
    """(azimuth, elevation) looking at the salient cluster along its mean outward normal.

    The area-weighted normals of the original faces around the center that touch a salient
    vertex; when they cancel (the inside of a hole), the model's fixed view.
    """
    from cchsal.rendering import view_directions

    faces = model.faces[near(model.points, model.faces, center, radius)]
    salient = np.zeros(len(model.points), bool)
    salient[model.top] = True
    faces = faces[salient[faces].any(axis=1)]
    corners = model.points[faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]).sum(axis=0)
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1).sum()
    if area == 0 or np.linalg.norm(normal) < 0.25 * 2 * area:
        return fallback
    direction = normal / np.linalg.norm(normal)
    front, right, up_axis = (view_directions([view], up=up)[0][0] for view in ((0, 0), (90, 0), (0, 90)))
    elevation = float(np.degrees(np.arcsin(np.clip(direction @ up_axis, -1, 1))))
    azimuth = float(np.degrees(np.arctan2(direction @ right, direction @ front)))
    # a little off the normal, so that the region's relief shows
    return azimuth + 20.0, float(np.clip(elevation + 15.0, -75.0, 75.0))


def render_closeups(models, meshes, out_dir: Path, target):
    """One row per model: the region around its densest salient cluster, cropped to the faces
    near it (so nothing of the rest of the model hides it) and seen along its mean normal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cchsal.rendering import render

    columns = ("original", "plain", "rank", "meshlab-weighted")
    titles = {"original": "original", "plain": "plain QEM", "rank": "rank (default)",
              "meshlab-weighted": "MeshLab weighted"}  # fmt: skip
    size = (420, 420)
    figure, axes = plt.subplots(len(models), len(columns), figsize=(3.2 * len(columns), 3.3 * len(models)),
                                squeeze=False)  # fmt: skip
    for row, model in enumerate(models):
        center, radius, frame = salient_region(model)
        fallback, up = VIEWS[model.name]
        view = salient_view(model, center, radius, up, fallback)
        crop = 1.5 * radius
        salient = np.zeros(len(model.points))
        salient[model.top] = 1.0
        for col, label in enumerate(columns):
            if label == "original":
                points, faces, scalar = model.points, model.faces, salient
                caption = f"{model.name}: top 10 % salient (red)"
            else:
                points, faces = meshes[(model.name, label)]
                scalar = None
                caption = f"{titles[label]}, {len(faces)} faces"
            faces = faces[near(points, faces, center, crop)]
            corners = points[faces].reshape(-1, 3)
            # a constant scalar on the simplified meshes keeps the panel layout (and camera) of the original
            values = scalar[faces].reshape(-1) if scalar is not None else np.zeros(len(corners))
            image = render(corners, np.arange(len(corners)).reshape(-1, 3), values, views=[view], up=up, size=size,
                           frame=frame, edges=label != "original", cmap="coolwarm", clim=(0.0, 1.0),
                           show_bar=False)  # fmt: skip
            axes[row, col].imshow(image)
            axes[row, col].set_title(caption, fontsize=9)
            axes[row, col].axis("off")
    figure.suptitle(f"Most salient region at {target} faces (default saliency), faces within "
                    "0.12 of the diagonal of its center", fontsize=11)  # fmt: skip
    figure.tight_layout(rect=(0, 0, 1, 0.985))
    path = out_dir / "detail_closeups.png"
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


# --------------------------------------------------------------------------- main


def commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=Path(__file__).parent).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--targets", nargs="+", type=int, default=[500, 1000, 2000, 5000])
    parser.add_argument("--weightings", nargs="*", default=list(WEIGHTINGS), choices=list(WEIGHTINGS))
    parser.add_argument("--samples", type=int, default=100_000, help="Metro face samples per direction")
    parser.add_argument("--seed", type=int, default=0, help="Metro sampling seed")
    parser.add_argument("--sweep", action="store_true", help="also sweep rank caps and starts at 1000 faces")
    parser.add_argument("--turn-sweep", action="store_true",
                        help=f"also run plain QEM and the rank default at max_normal_turn {TURN_SWEEP} at every target")
    parser.add_argument("--renders", type=Path, help="write detail_closeups.png (1000 faces) into this folder")
    parser.add_argument("--write", type=Path, help="also write the tables as Markdown to this file")
    args = parser.parse_args(argv)

    started = time.perf_counter()
    load_before = os.getloadavg()
    rows, sweep_rows, hold_rows, turn_rows, models, meshes, notes, stats = [], [], [], [], [], {}, [], []
    for name in args.models:
        model = Model(name, args.samples, args.seed)
        models.append(model)
        print(f"# {name}: {len(model.used)} vertices, {len(model.faces)} faces, S = 0 on {model.zero_share:.1%}, "
              f"saliency {model.saliency_seconds:.1f} s", flush=True)  # fmt: skip
        notes.append((name, len(model.used), len(model.faces), model.zero_share))
        stats.append((name, *weight_statistics(model)))
        for target in args.targets:
            if target >= len(model.faces):
                continue
            plain_result, plain, plain_seconds = model.run(target, "plain")
            if target == 1000:
                meshes[(name, "plain")] = plain_result
            for weighting in args.weightings:
                result, err, seconds = model.run(target, weighting)
                if target == 1000:
                    meshes[(name, weighting)] = result
                row = {"model": name, "target": target, "weighting": weighting, **err, "plain": plain,
                       "drift": boundary_drift(model, result), "plain_drift": boundary_drift(model, plain_result),
                       "overall_ratio": ratio(err["overall"], plain["overall"]),
                       "salient_ratio": ratio(err["salient"], plain["salient"]),
                       "hausdorff_ratio": ratio(err["hausdorff"], plain["hausdorff"]), "seconds": seconds,
                       "plain_seconds": plain_seconds}  # fmt: skip
                rows.append(row)
                print(f"{name:10s} {target:5d} {weighting:16s} overall {fmt_ratio(row['overall_ratio']):>7s} "
                      f"salient {fmt_ratio(row['salient_ratio']):>7s} hausdorff {fmt_ratio(row['hausdorff_ratio']):>7s} "
                      f"faces {err['faces']} {'ok' if meets(row) else 'MISSES'}", flush=True)  # fmt: skip
            if args.turn_sweep:
                turn_rows += turn_sweep(model, target)
            if args.sweep and target in HOLD_SWEEP_TARGETS:
                for hold in HOLD_SWEEP:
                    _, err, _ = model.run(target, "hold-sweep", hold=hold)
                    hold_rows.append({"model": name, "target": target, "hold": hold,
                                      "overall_ratio": ratio(err["overall"], plain["overall"]),
                                      "salient_ratio": ratio(err["salient"], plain["salient"])})  # fmt: skip
                    print(f"{name:10s} {target:5d} hold {hold:g}: overall {fmt_ratio(hold_rows[-1]['overall_ratio'])} "
                          f"salient {fmt_ratio(hold_rows[-1]['salient_ratio'])}", flush=True)  # fmt: skip
            if args.sweep and target == 1000:
                for cap, start in SWEEP:
                    _, err, _ = model.run(target, "sweep", cap=cap, start=start)
                    sweep_rows.append({"model": name, "cap": cap, "start": start,
                                       "overall_ratio": ratio(err["overall"], plain["overall"]),
                                       "salient_ratio": ratio(err["salient"], plain["salient"])})  # fmt: skip
                    print(f"{name:10s} sweep cap {cap:g} start {start:g}: overall "
                          f"{fmt_ratio(sweep_rows[-1]['overall_ratio'])} salient "
                          f"{fmt_ratio(sweep_rows[-1]['salient_ratio'])}", flush=True)  # fmt: skip
    renders = None
    if args.renders and 1000 in args.targets and {"rank", "meshlab-weighted"} <= set(args.weightings):
        args.renders.mkdir(parents=True, exist_ok=True)
        renders = render_closeups([m for m in models if (m.name, "rank") in meshes], meshes, args.renders, 1000)
    elapsed = time.perf_counter() - started
    text = markdown(rows, sweep_rows, hold_rows, turn_rows, notes, stats, args, elapsed, load_before, os.getloadavg(), renders)
    print(text)
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(text)
    return 0


def markdown(rows, sweep_rows, hold_rows, turn_rows, notes, stats, args, elapsed, load_before, load_after, renders):
    command = "benchmarks/bench_simplify_detail.py " + " ".join(sys.argv[1:])
    lines = [
        "# Saliency-weighted QEM: overall error against the error at the salient vertices",
        "",
        f"Measured {date.today().isoformat()} at commit {commit()} (plus the work tree) on {platform.machine()} "
        f"with {os.cpu_count()} cores shared with other jobs (load average {load_before[0]:.1f} at the start, "
        f"{load_after[0]:.1f} at the end), Python {platform.python_version()}; {elapsed:.0f} s wall time. Command:",
        "",
        "```",
        f".venv/bin/python {command}",
        "```",
        "",
        "Ratios to plain QEM (`simplify(points, faces, target_faces=t)`) of the same run. *overall*: "
        f"Metro mean (`cchsal.distance.metro(..., samples={args.samples}, rng={args.seed})`, average of the two "
        "one-way area-weighted means). *salient*: mean distance from the original's 10 % most salient vertices "
        "(default saliency, `cchsal.pipeline.saliency(points, faces)`) to the simplified surface. *Hausdorff*: "
        f"the larger one-way maximum. Goal: overall <= {GOAL_OVERALL}, salient <= {GOAL_SALIENT}. `exact`: both "
        f"errors below {EXACT:g} of the diagonal (the part is kept exactly). Default rank weights: cap "
        f"{RANK_WEIGHT_CAP:g} (times min(1, reduction / {RANK_FULL_REDUCTION:g})), ramp from the "
        f"{RANK_WEIGHT_START:g}th percentile; placement {QEM_PLACEMENT!r}, hold {QEM_HOLD:g}. Plain QEM and every "
        f"weighting of ours but `paper` and `plain-flip` reject collapses that turn a face by more than "
        f"{MAX_NORMAL_TURN_CLI:g} degrees (`cchsal simplify`'s `max_normal_turn`); `paper` and `plain-flip` use the "
        f"paper's flip test ({MAX_NORMAL_TURN_EQ7:g} degrees).",
        "",
        "| model | vertices | faces | S = 0 |",
        "|---|---:|---:|---:|",
    ]
    lines += [f"| {name} | {n:,} | {f:,} | {100 * zero:.1f} % |" for name, n, f, zero in notes]
    lines += [
        "",
        "Weights per vertex: largest, 99th percentile, share >= 10, share exactly 0; *overlap*: share of the "
        "default saliency's top 10 % that the previous CLI's saliency (angle defect, clipped) also ranks top 10 %.",
        "",
        "| model | paper | normalized | previous-cli | rank | overlap |",
        "|---|---|---|---|---|---:|",
    ]
    for name, by_mode, overlap in stats:
        cells = " | ".join(
            f"{m[0]:.3g} / {m[1]:.3g} / {100 * m[2]:.1f} % / {100 * m[3]:.1f} %"
            for m in (by_mode["paper"], by_mode["normalized"], by_mode["previous-cli"], by_mode["rank"])
        )
        lines.append(f"| {name} | {cells} | {100 * overlap:.0f} % |")
    lines += [
        "",
        "| model | target | weighting | overall / plain | salient / plain | Hausdorff / plain | faces "
        "| plain overall | plain salient | boundary drift (plain) | both goals |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for row in rows:
        drift = "" if row["drift"] is None else f"{row['drift']:.1e} ({row['plain_drift']:.1e})"
        lines.append(
            f"| {row['model']} | {row['target']} | {row['weighting']} | {fmt_ratio(row['overall_ratio'])} "
            f"| {fmt_ratio(row['salient_ratio'])} | {fmt_ratio(row['hausdorff_ratio'])} | {row['faces']} "
            f"| {row['plain']['overall']:.2e} | {row['plain']['salient']:.2e} | {drift} "
            f"| {'yes' if meets(row) else 'no'} |"
        )
    lines += ["", "## Goals met, per weighting (all models and targets above)", ""]
    for weighting in args.weightings:
        mine = [r for r in rows if r["weighting"] == weighting]
        if not mine:
            continue
        finite = [r for r in mine if r["overall_ratio"] is not None and r["salient_ratio"] is not None]
        worst_overall = max((r["overall_ratio"] for r in finite), default=float("nan"))
        worst_salient = max((r["salient_ratio"] for r in finite), default=float("nan"))
        lines.append(f"- `{weighting}`: {sum(meets(r) for r in mine)} of {len(mine)} runs meet both goals; "
                     f"worst overall {worst_overall:.3f}, worst salient {worst_salient:.3f}.")  # fmt: skip
    if sweep_rows:
        lines += ["", "## Rank weights: cap x start at 1000 faces (overall / salient)", ""]
        names = list(dict.fromkeys(r["model"] for r in sweep_rows))
        lines.append("| cap | start | " + " | ".join(names) + " | worst overall | worst salient |")
        lines.append("|---:|---:|" + "---:|" * len(names) + "---:|---:|")
        for cap, start in SWEEP:
            cells = [r for r in sweep_rows if r["cap"] == cap and r["start"] == start]
            finite = [r for r in cells if r["overall_ratio"] is not None and r["salient_ratio"] is not None]
            text = " | ".join(f"{fmt_ratio(r['overall_ratio'])} / {fmt_ratio(r['salient_ratio'])}" for r in cells)
            lines.append(f"| {cap:g} | {start:g} | {text} | {max(r['overall_ratio'] for r in finite):.3f} "
                         f"| {max(r['salient_ratio'] for r in finite):.3f} |")  # fmt: skip
    if hold_rows:
        lines += ["", "## Hold (rank weights, placement 'plain'): overall / salient", ""]
        names = list(dict.fromkeys(r["model"] for r in hold_rows))
        lines.append("| hold | target | " + " | ".join(names) + " | worst overall | worst salient |")
        lines.append("|---:|---:|" + "---:|" * len(names) + "---:|---:|")
        for hold in HOLD_SWEEP:
            for target in HOLD_SWEEP_TARGETS:
                cells = [r for r in hold_rows if r["hold"] == hold and r["target"] == target]
                if not cells:
                    continue
                finite = [r for r in cells if r["overall_ratio"] is not None and r["salient_ratio"] is not None]
                text = " | ".join(f"{fmt_ratio(r['overall_ratio'])} / {fmt_ratio(r['salient_ratio'])}" for r in cells)
                lines.append(f"| {hold:g} | {target} | {text} | {max(r['overall_ratio'] for r in finite):.3f} "
                             f"| {max(r['salient_ratio'] for r in finite):.3f} |")  # fmt: skip
    if turn_rows:
        lines += turn_markdown(turn_rows)
    if renders:
        lines += ["", f"Close-ups: `{renders}`."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())

"""Quadric error metric edge-collapse simplification, optionally saliency-weighted.

Garland and Heckbert's QEM (1997) as docs/method.rst, section 'Weighted simplification' pins it, with the per-vertex weights
of the paper's eq. 7 (Wei et al., section III-C; Lee et al. 2005 use the same scheme):

* every vertex starts with the sum of the plane quadrics of its incident faces, plus a
  stiff plane through each boundary edge perpendicular to its face, so that the boundary
  stays where it is (Garland and Heckbert's boundary constraint);
* the quadric of vertex ``v`` is multiplied by its weight: ``Q_v <- W(v) Q_v``;
* edges are collapsed cheapest first from a binary heap with lazy deletion (each vertex
  carries a version stamp; an entry whose stamps are stale is skipped);
* the merged vertex gets ``Q = Q_i + Q_j`` and the position that minimises it (the 3x3
  system), or, when that system is ill-conditioned, the best of the two endpoints and
  the midpoint;
* a collapse is rejected when it would flip or degenerate a face (or, with
  ``max_normal_turn`` below 90 degrees, turn a face's normal by more than that), or when it
  fails the
  link condition (the mesh would stop being a manifold, a boundary loop would pinch or
  vanish, a tetrahedron would fold flat).

The whole collapse loop is one numba kernel; the vertex-to-face incidence is a linked list
of face corners in flat arrays, so a collapse costs time proportional to the valences of
the two vertices.
"""

from __future__ import annotations

import numbers
import warnings

import numpy as np
from numba import njit

from cchsal._validate import as_faces, as_points, local_frame, normal_turn, positive, positive_int
from cchsal.defaults import (
    MAX_NORMAL_TURN_LIBRARY, QEM_ALPHA_PERCENTILE, QEM_HOLD, QEM_LAMBDA, QEM_PLACEMENT_LIBRARY, QEM_WEIGHT_MODE,
    RANK_FULL_REDUCTION, RANK_WEIGHT_CAP, RANK_WEIGHT_START,
)

__all__ = ["PLACEMENTS", "WEIGHT_MODES", "rank_reduction", "saliency_weights", "simplify"]

#: Plane quadrics are weighted by the face area (Garland and Heckbert's area weighting),
#: so that a vertex quadric measures squared distance integrated over its faces rather
#: than counted per triangle. "unit" gives every face weight 1 (the 1997 paper's first
#: form); "area_squared" weights by the squared area, which is what MeshLab's
#: unnormalized face normals amount to. benchmarks/log/bench-simplify.md compares the three.
PLANE_WEIGHTING = "area"
_PLANE_WEIGHTINGS = ("area", "unit", "area_squared")
#: Weight of the boundary-constraint planes relative to a face plane: a boundary edge of
#: length e adds a plane of weight BOUNDARY_WEIGHT * e**2 (area-like units) through the
#: edge, perpendicular to its face. Large, so that boundaries stay put.
BOUNDARY_WEIGHT = 100.0
#: The optimal position is used only when the 3x3 system's Frobenius condition number
#: ||A|| ||A^-1|| is below this; beyond it the minimiser runs off along a nearly flat
#: direction of the quadric and the endpoint/midpoint fallback is safer.
PLACEMENT_CONDITION_MAX = 1e4
#: A collapse is rejected when a surviving face's normal turns by more than 90 degrees
#: (cosine below this), i.e. the face flips: the test of docs/method.rst, section 'Weighted simplification', ``max_normal_turn=90``.
FLIP_COSINE_MIN = 0.0
#: ...or when a surviving face becomes a sliver: twice its area below this fraction of
#: the sum of its squared edge lengths (an equilateral triangle has about 0.29).
SLIVER_RATIO_MIN = 1e-8

_NO_VERTEX = -1
#: Modes of :func:`saliency_weights`: eq. 7 as written, eq. 7 on the saliency over its mean
#: floored at 1, or a bounded ramp on the saliency's rank.
WEIGHT_MODES = ("paper", "normalized", "rank")
#: Placements of :func:`simplify`: by the weighted quadrics (the paper's), or by the
#: unweighted ones, the weights then changing the collapse order only.
PLACEMENTS = ("weighted", "plain")
#: Smallest weight of ``saliency_weights(..., mode="normalized")``: the plain QEM weight.
NORMALIZED_FLOOR = 1.0


# --------------------------------------------------------------------------- weights


def saliency_weights(saliency, *, lam=None, alpha_percentile=None, mode=QEM_WEIGHT_MODE, floor=None,
                     cap=None, start_percentile=None, reduction=None):
    """Per-vertex simplification weights from saliency (the paper's eq. 7, or a bounded variant).

    ``mode="paper"`` (eq. 7 exactly; ``cchsal simplify --weight-mode paper``):
    ``W(v) = lam * S(v)`` where ``S(v) >= alpha`` and
    ``W(v) = S(v)`` elsewhere, with ``alpha`` the ``alpha_percentile``-th percentile of the
    saliency values, exactly as eq. 7 is written.

    ``mode="normalized"``: the same formula applied to ``S / mean(S)``, then raised to at
    least ``floor`` (default :data:`NORMALIZED_FLOOR` = 1, the weight of every vertex in
    plain QEM): ``W(v) = max(eq7(S / mean(S))(v), floor)``.

    ``mode="rank"``: a bounded ramp on the saliency's rank. With ``r(v)`` the share of
    the other vertices whose saliency is strictly below ``S(v)`` (0 for the least salient,
    1 for the most salient) and ``r0 = start_percentile / 100``:
    ``W(v) = 1 + (cap - 1) * clip((r(v) - r0) / (1 - r0), 0, 1)``. Every weight lies in
    ``[1, cap]``; the least salient ``start_percentile`` % weigh as in plain QEM. Given
    the share of faces the simplification removes (``reduction``), the cap is scaled
    down below :data:`cchsal.defaults.RANK_FULL_REDUCTION`:
    ``cap_used = 1 + (cap - 1) * min(1, reduction / RANK_FULL_REDUCTION)``.

    Parameters
    ----------
    saliency : (n,) float
        Per-vertex saliency, finite and >= 0.
    lam : float, optional
        Eq. 7's amplification of the salient vertices (the paper's lambda = 100, the
        default). ``"paper"`` and ``"normalized"`` only.
    alpha_percentile : float, optional
        Percentile of ``saliency`` that sets eq. 7's threshold alpha, in [0, 100] (the
        paper's 30 %, the default). Computed with :func:`numpy.percentile`'s default
        linear interpolation. ``"paper"`` and ``"normalized"`` only.
    mode : {"rank", "paper", "normalized"}, optional
        Default ``"rank"`` (:data:`cchsal.defaults.QEM_WEIGHT_MODE`, the CLI's too): the
        bounded rank ramp. ``"paper"``: eq. 7 as written (it gives every vertex with S = 0 a
        zero quadric: half the bunny collapses for free). ``"normalized"``: eq. 7 on the
        saliency divided by its mean, floored.
    floor : float, optional
        Smallest weight of ``mode="normalized"``, > 0; default :data:`NORMALIZED_FLOOR`.
    cap : float, optional
        Largest weight of ``mode="rank"``, >= 1; default
        :data:`cchsal.defaults.RANK_WEIGHT_CAP`.
    start_percentile : float, optional
        Rank, in percent, where the ramp of ``mode="rank"`` starts, in [0, 100); default
        :data:`cchsal.defaults.RANK_WEIGHT_START`.
    reduction : float, optional
        ``mode="rank"``: the share of the faces the simplification will remove, in
        [0, 1] (``1 - target_faces / faces``); see :func:`rank_reduction`. Default: no
        scaling (the full cap).

    Returns
    -------
    weights : (n,) float64
        Ready for ``simplify(..., weights=weights)``.

    Raises
    ------
    ValueError
        If ``saliency`` is not one-dimensional, empty, not finite or negative, if
        ``lam`` is not positive or ``alpha_percentile`` is outside [0, 100], if ``mode``
        is unknown, ``floor`` is not positive, ``cap`` is below 1, ``start_percentile``
        is outside [0, 100), ``reduction`` outside [0, 1], or if an option is given with a
        mode that does not use it.
    TypeError
        If ``saliency`` is not numeric, or an option is not a number.

    Notes
    -----
    *Paper.* The formula is implemented as the paper writes it: below the threshold the
    weight is the saliency itself, not 1. A vertex with ``S(v) = 0`` therefore gets a
    zero quadric, every collapse involving only such vertices costs nothing, and they
    are collapsed first (their merged position is the midpoint or an endpoint, whichever
    the neighbor's quadric prefers). A vertex below the threshold also weighs less
    than an unweighted one whenever ``S(v) < 1``. CCH saliency is exactly 0 wherever
    the inverted PMF (eq. 3) is 0 for the whole ball, which is about half of the bunny's
    vertices with the default curvature and uniform quantization; then ``alpha = 0`` too,
    every vertex is "salient", and the zero-weight half of the model collapses into a
    few large triangles (benchmarks/log/results-simplification.md measures it).

    *Normalized.* Dividing by the mean makes the weights independent of the units of
    the saliency (CCH values are around 1e-5, Lee's around 0.1), so that a weight of 1
    means "as much as plain QEM"; the floor then keeps every quadric at least the plain
    QEM one, so no part of the surface is free to move. Vertices above alpha still weigh
    ``lam`` times their relative saliency, which is unbounded: on the bunny the largest
    weight is in the thousands, and a merged vertex carries the sum, so the salient
    regions hold far more faces than they need and the rest of the surface pays (twice
    plain QEM's Metro error; benchmarks/log/results-simplification.md).

    *Rank.* Only the order of the saliency values matters, so the weights do not depend
    on their units, on outliers or on how many are exactly 0 (ties share the lowest
    rank of their group; when every value is equal all weights are 1, plain QEM). The
    cap bounds how much a salient vertex can hold back its collapses. The default cap
    and start were chosen by benchmarks/bench_simplify_detail.py
    (benchmarks/log/results-simplification.md).

    References
    ----------
    Wei, Gao, Ji, Chen, "Surface Saliency Detection Based on Curvature Co-Occurrence
    Histograms", IEEE Access, section III-C, eq. 7.
    Lee, Varshney, Jacobs, "Mesh Saliency", SIGGRAPH 2005, section 5.

    Examples
    --------
    >>> saliency_weights([0.0, 1.0, 2.0, 3.0], lam=10, alpha_percentile=50, mode="paper")
    array([ 0.,  1., 20., 30.])
    >>> saliency_weights([0.0, 1.0, 2.0, 3.0], lam=10, alpha_percentile=50, mode="normalized")
    array([ 1.        ,  1.        , 13.33333333, 20.        ])
    >>> saliency_weights([0.0, 0.0, 5.0, 1.0, 2.0], mode="rank", cap=5, start_percentile=50)
    array([1., 1., 5., 1., 3.])
    """
    try:
        values = np.asarray(saliency, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"saliency must be an (n,) array of numbers; got {type(saliency).__name__}") from exc
    if values.ndim != 1 or values.shape[0] == 0:
        raise ValueError(f"saliency must have shape (n,) with n >= 1; got {values.shape}")
    if not np.isfinite(values).all():
        raise ValueError(f"saliency has {int((~np.isfinite(values)).sum())} NaN or infinite value(s)")
    if (values < 0).any():
        raise ValueError(f"saliency must be >= 0; got {int((values < 0).sum())} negative value(s)")
    if mode not in WEIGHT_MODES:
        raise ValueError(f"mode must be one of {', '.join(map(repr, WEIGHT_MODES))}; got {mode!r}")
    if mode == "rank":
        for name, value in (("lam", lam), ("alpha_percentile", alpha_percentile), ("floor", floor)):
            if value is not None:
                raise ValueError(f"{name} applies to eq. 7 (mode='paper' or 'normalized'), not to mode='rank' (the default)")
        return _rank_weights(values, cap, start_percentile, reduction)
    for name, value in (("cap", cap), ("start_percentile", start_percentile), ("reduction", reduction)):
        if value is not None:
            raise ValueError(f"{name} applies to mode='rank' only; got mode={mode!r}")
    lam = QEM_LAMBDA if lam is None else positive(lam, "lam")
    alpha_percentile = QEM_ALPHA_PERCENTILE if alpha_percentile is None else alpha_percentile
    if isinstance(alpha_percentile, bool) or not isinstance(alpha_percentile, numbers.Real):
        raise TypeError(f"alpha_percentile must be a number in [0, 100]; got {type(alpha_percentile).__name__}")
    if not 0.0 <= float(alpha_percentile) <= 100.0:
        raise ValueError(f"alpha_percentile must be in [0, 100]; got {alpha_percentile}")
    if mode == "paper":
        if floor is not None:
            raise ValueError("floor applies to mode='normalized' only; eq. 7 (mode='paper') has no floor")
        if not values.any():
            raise ValueError(
                "saliency is 0 at every vertex: eq. 7 (mode='paper') then weighs every quadric by 0, so no "
                "collapse costs anything and the result is arbitrary (far off the surface); use mode='rank' or "
                "'normalized' (plain QEM for a uniform saliency), or no weights"
            )
        return _eq7(values, lam, float(alpha_percentile))
    floor = NORMALIZED_FLOOR if floor is None else positive(floor, "floor")
    mean = values.mean()
    if mean == 0.0:
        return np.full(values.shape, floor)
    return np.maximum(_eq7(values / mean, lam, float(alpha_percentile)), floor)


def rank_reduction(n_faces, target_faces):
    """The share of faces a simplification from ``n_faces`` to ``target_faces`` removes.

    For ``saliency_weights(..., mode="rank", reduction=...)``.

    Raises
    ------
    ValueError
        If ``n_faces`` < 1 or ``target_faces`` is not in [1, n_faces].
    TypeError
        If either is not an integer.

    Examples
    --------
    >>> round(rank_reduction(5804, 5000), 4)
    0.1385
    """
    n_faces = positive_int(n_faces, "n_faces")
    target_faces = positive_int(target_faces, "target_faces")
    if target_faces > n_faces:
        raise ValueError(f"target_faces must be <= the number of faces ({n_faces}); got {target_faces}")
    return 1.0 - target_faces / n_faces


def _rank_weights(values, cap, start_percentile, reduction):
    cap = RANK_WEIGHT_CAP if cap is None else positive(cap, "cap")
    if cap < 1.0:
        raise ValueError(f"cap must be >= 1 (the plain QEM weight); got {cap:g}")
    if reduction is not None:
        if isinstance(reduction, bool) or not isinstance(reduction, numbers.Real):
            raise TypeError(f"reduction must be a number in [0, 1]; got {type(reduction).__name__}")
        if not 0.0 <= float(reduction) <= 1.0:
            raise ValueError(f"reduction must be in [0, 1]; got {reduction}")
        cap = 1.0 + (cap - 1.0) * min(1.0, float(reduction) / RANK_FULL_REDUCTION)
    start = RANK_WEIGHT_START if start_percentile is None else start_percentile
    if isinstance(start, bool) or not isinstance(start, numbers.Real):
        raise TypeError(f"start_percentile must be a number in [0, 100); got {type(start).__name__}")
    if not 0.0 <= float(start) < 100.0:
        raise ValueError(f"start_percentile must be in [0, 100); got {start}")
    n = len(values)
    below = np.searchsorted(np.sort(values), values, side="left")
    rank = below / (n - 1) if n > 1 else np.zeros(n)
    r0 = float(start) / 100.0
    return 1.0 + (cap - 1.0) * np.clip((rank - r0) / (1.0 - r0), 0.0, 1.0)


def _eq7(values, lam, alpha_percentile):
    alpha = np.percentile(values, alpha_percentile)
    with np.errstate(over="ignore"):
        weights = np.where(values >= alpha, lam * values, values)
    if not np.isfinite(weights).all():  # a RuntimeWarning, then "weights has NaN" far away
        raise ValueError(f"lam {lam:g} x the largest saliency {float(np.max(values)):g} overflows float64; give a smaller lam")
    return weights


# --------------------------------------------------------------------------- quadrics

# A symmetric 4x4 quadric [[a b c d] [b e f g] [c f h i] [d g i j]] is stored as the ten
# numbers (a, b, c, d, e, f, g, h, i, j); _UPPER lists their (row, column) positions.
_UPPER = ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))


def _plane_quadrics(planes, weights):
    """Ten-number quadrics ``w * p p^T`` of planes ``p = (n, d)`` with ``n . x + d = 0``."""
    quadrics = np.empty((len(planes), 10))
    for slot, (row, col) in enumerate(_UPPER):
        quadrics[:, slot] = weights * planes[:, row] * planes[:, col]
    return quadrics


def _face_planes(points, faces):
    """Unit plane of every face and its area; degenerate (zero-area) faces get a zero plane."""
    p0, p1, p2 = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    twice_area = np.linalg.norm(normal, axis=1)
    ok = twice_area > 0
    unit = np.zeros_like(normal)
    unit[ok] = normal[ok] / twice_area[ok, None]
    planes = np.concatenate([unit, -np.einsum("ij,ij->i", unit, p0)[:, None]], axis=1)
    return planes, 0.5 * twice_area


def _boundary_half_edges(faces):
    """Directed edges (a, b, face) of the edges that belong to exactly one face."""
    starts = faces.reshape(-1)
    ends = faces[:, [1, 2, 0]].reshape(-1)
    owner = np.repeat(np.arange(len(faces)), 3)
    key = np.minimum(starts, ends) * (int(faces.max()) + 1) + np.maximum(starts, ends)
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    once = counts[inverse] == 1
    return starts[once], ends[once], owner[once]


def _vertex_quadrics(points, faces, *, plane_weighting=PLANE_WEIGHTING, boundary_weight=BOUNDARY_WEIGHT):
    """Per-vertex quadric: the plane quadrics of the incident faces plus boundary planes.

    Returns an ``(n, 10)`` array in the layout of ``_UPPER``. A boundary plane weighs
    ``boundary_weight`` times what a face of area ``length**2`` would weigh.
    """
    planes, area = _face_planes(points, faces)
    if plane_weighting == "area":
        face_weight = area
    elif plane_weighting == "area_squared":
        face_weight = area**2
    else:
        face_weight = (area > 0).astype(np.float64)
    face_q = _plane_quadrics(planes, face_weight)
    quadrics = np.zeros((len(points), 10))
    for corner in range(3):
        np.add.at(quadrics, faces[:, corner], face_q)

    start, end, owner = _boundary_half_edges(faces)
    if len(start):
        edge = points[end] - points[start]
        length_sq = np.einsum("ij,ij->i", edge, edge)
        # the plane through the edge that contains the face normal, i.e. perpendicular to the face
        direction = np.cross(edge, planes[owner, :3])
        norm = np.linalg.norm(direction, axis=1)
        ok = norm > 0
        unit = np.zeros_like(direction)
        unit[ok] = direction[ok] / norm[ok, None]
        boundary_planes = np.concatenate([unit, -np.einsum("ij,ij->i", unit, points[start])[:, None]], axis=1)
        if plane_weighting == "area":
            weight = boundary_weight * length_sq
        elif plane_weighting == "area_squared":
            weight = boundary_weight * length_sq**2
        else:
            weight = np.full(len(length_sq), boundary_weight)
        weight = weight * ok
        boundary_q = _plane_quadrics(boundary_planes, weight)
        np.add.at(quadrics, start, boundary_q)
        np.add.at(quadrics, end, boundary_q)
    return quadrics


@njit(cache=True)
def _quadric_cost(q, x, y, z):
    """``[x y z 1] Q [x y z 1]^T`` for a ten-number quadric."""
    return (
        q[0] * x * x + 2.0 * q[1] * x * y + 2.0 * q[2] * x * z + 2.0 * q[3] * x
        + q[4] * y * y + 2.0 * q[5] * y * z + 2.0 * q[6] * y
        + q[7] * z * z + 2.0 * q[8] * z
        + q[9]
    )


@njit(cache=True)
def _optimal_placement(q, pu, pv, condition_max):
    """Position minimising quadric ``q`` for the collapse of the edge ``(pu, pv)``.

    Solves the 3x3 system ``A x = -b`` (``A`` the upper-left block of Q, ``b`` its last
    column) by cofactors when its Frobenius condition number is below
    ``condition_max``; otherwise returns the best of ``pu``, ``pv`` and the midpoint
    (midpoint first, so that ties, e.g. a zero quadric, keep the midpoint).

    Returns ``(position (3,), cost, used_optimum)``.
    """
    a, b, c, d, e, f, g, h, i = q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8]
    cof00 = e * h - f * f
    cof01 = c * f - b * h
    cof02 = b * f - c * e
    cof11 = a * h - c * c
    cof12 = b * c - a * f
    cof22 = a * e - b * b
    det = a * cof00 + b * cof01 + c * cof02
    norm_a_sq = a * a + e * e + h * h + 2.0 * (b * b + c * c + f * f)
    norm_adj_sq = cof00 * cof00 + cof11 * cof11 + cof22 * cof22 + 2.0 * (cof01 * cof01 + cof02 * cof02 + cof12 * cof12)
    out = np.empty(3)
    # A is positive semi-definite, so a usable system has det > 0; ||A|| ||adj A|| / det
    # is the Frobenius condition number, compared squared to avoid the square roots.
    if det > 0.0 and norm_a_sq * norm_adj_sq < (condition_max * det) ** 2:
        out[0] = -(cof00 * d + cof01 * g + cof02 * i) / det
        out[1] = -(cof01 * d + cof11 * g + cof12 * i) / det
        out[2] = -(cof02 * d + cof12 * g + cof22 * i) / det
        cost = _quadric_cost(q, out[0], out[1], out[2])
        return out, max(cost, 0.0), True
    mx = 0.5 * (pu[0] + pv[0])
    my = 0.5 * (pu[1] + pv[1])
    mz = 0.5 * (pu[2] + pv[2])
    best = _quadric_cost(q, mx, my, mz)
    out[0], out[1], out[2] = mx, my, mz
    cost_u = _quadric_cost(q, pu[0], pu[1], pu[2])
    if cost_u < best:
        best = cost_u
        out[0], out[1], out[2] = pu[0], pu[1], pu[2]
    cost_v = _quadric_cost(q, pv[0], pv[1], pv[2])
    if cost_v < best:
        best = cost_v
        out[0], out[1], out[2] = pv[0], pv[1], pv[2]
    return out, max(best, 0.0), False


# --------------------------------------------------------------------------- topology


@njit(cache=True)
def _corner_lists(faces, n_vertices):
    """Vertex -> incident face corners as singly linked lists (corner ``c = 3 * face + slot``)."""
    head = np.full(n_vertices, -1, np.int64)
    following = np.full(3 * faces.shape[0], -1, np.int64)
    for face in range(faces.shape[0]):
        for slot in range(3):
            corner = 3 * face + slot
            vertex = faces[face, slot]
            following[corner] = head[vertex]
            head[vertex] = corner
    return head, following


@njit(cache=True)
def _grown(buffer, count):
    """A buffer twice as long holding the first ``count`` entries of ``buffer``."""
    grown = np.empty(2 * buffer.shape[0], buffer.dtype)
    for k in range(count):
        grown[k] = buffer[k]
    return grown


@njit(cache=True)
def _gather_corners(vertex, head, following, face_alive, buffer):
    """Live corners of ``vertex`` into ``buffer`` (grown if needed); unlinks dead ones.

    Returns ``(count, buffer, tail)`` with ``tail`` the last live corner (-1 if none).
    """
    count = 0
    previous = -1
    corner = head[vertex]
    while corner != -1:
        after = following[corner]
        if face_alive[corner // 3]:
            if count == buffer.shape[0]:
                buffer = _grown(buffer, count)
            buffer[count] = corner
            count += 1
            previous = corner
        elif previous == -1:
            head[vertex] = after
        else:
            following[previous] = after
        corner = after
    return count, buffer, previous


@njit(cache=True)
def _non_manifold_vertices(faces, n_vertices):
    """Vertices whose incident faces do not form one fan (disc or half-disc).

    Assumes nothing about edges: a vertex on an edge with more than two faces also fails,
    because two link edges then share an endpoint with a third.
    """
    head, following = _corner_lists(faces, n_vertices)
    alive = np.ones(faces.shape[0], np.bool_)
    bad = np.zeros(n_vertices, np.bool_)
    buffer = np.empty(16, np.int64)
    for vertex in range(n_vertices):
        count, buffer, _ = _gather_corners(vertex, head, following, alive, buffer)
        if count == 0:
            continue
        # The link of the vertex: one edge (a, b) per incident face. It must be a single
        # path or cycle: every link vertex in at most two link edges, all connected.
        link_a = np.empty(count, np.int64)
        link_b = np.empty(count, np.int64)
        for k in range(count):
            face = buffer[k] // 3
            slot = buffer[k] % 3
            link_a[k] = faces[face, (slot + 1) % 3]
            link_b[k] = faces[face, (slot + 2) % 3]
        for k in range(count):
            uses_a = 0
            uses_b = 0
            for other in range(count):
                if link_a[other] == link_a[k] or link_b[other] == link_a[k]:
                    uses_a += 1
                if link_a[other] == link_b[k] or link_b[other] == link_b[k]:
                    uses_b += 1
            if uses_a > 2 or uses_b > 2:
                bad[vertex] = True
        if bad[vertex]:
            continue
        seen = np.zeros(count, np.bool_)
        stack = np.empty(count, np.int64)
        stack[0] = 0
        seen[0] = True
        top = 1
        reached = 1
        while top > 0:
            top -= 1
            k = stack[top]
            for other in range(count):
                if not seen[other] and (
                    link_a[other] == link_a[k] or link_a[other] == link_b[k]
                    or link_b[other] == link_a[k] or link_b[other] == link_b[k]
                ):
                    seen[other] = True
                    stack[top] = other
                    top += 1
                    reached += 1
        if reached != count:
            bad[vertex] = True
    return bad


@njit(cache=True)
def _link_condition(u, v, corners_u, count_u, corners_v, count_v, faces, boundary, mark, stamp):
    """True when collapsing edge ``(u, v)`` keeps the mesh a manifold with the same topology.

    The link condition of Dey, Edelsbrunner, Guha and Nekhayev (1999) on the mesh closed
    by a virtual vertex ``w`` coned over the boundary: the vertices adjacent to both
    ``u`` and ``v`` must be exactly the opposite vertices of the faces on the edge (w
    counts when both are on the boundary), and no triangle ``(x, y)`` of those may exist
    on both sides (a tetrahedron, or an isolated triangle, would fold flat).
    ``mark`` is a scratch array and ``stamp[0]`` its running stamp.
    """
    # two fresh stamps; the counter is left at the last one used
    stamp[0] += 1
    neighbor_of_u = stamp[0]
    stamp[0] += 1
    common = stamp[0]
    shared = 0
    opposite0 = -1
    opposite1 = -1
    for k in range(count_u):
        face = corners_u[k] // 3
        slot = corners_u[k] % 3
        a = faces[face, (slot + 1) % 3]
        b = faces[face, (slot + 2) % 3]
        if a == v or b == v:
            if shared == 0:
                opposite0 = b if a == v else a
            else:
                opposite1 = b if a == v else a
            shared += 1
        mark[a] = neighbor_of_u
        mark[b] = neighbor_of_u
    if shared == 0 or shared > 2:
        return False
    interior = shared == 2
    # an interior edge between two boundary vertices would pinch the boundary (or join two loops)
    if interior and boundary[u] and boundary[v]:
        return False
    n_common = 0
    for k in range(count_v):
        face = corners_v[k] // 3
        slot = corners_v[k] % 3
        for step in (1, 2):
            w = faces[face, (slot + step) % 3]
            if w != u and mark[w] == neighbor_of_u:
                mark[w] = common
                n_common += 1
    if n_common != shared:
        return False
    if interior:
        # both triangles (u, x, y) and (v, x, y) present: the collapse would glue them
        on_u = False
        for k in range(count_u):
            face = corners_u[k] // 3
            if _face_has(faces, face, opposite0) and _face_has(faces, face, opposite1):
                on_u = True
        on_v = False
        for k in range(count_v):
            face = corners_v[k] // 3
            if _face_has(faces, face, opposite0) and _face_has(faces, face, opposite1):
                on_v = True
        return not (on_u and on_v)
    # boundary edge: (u, x) and (v, x) both on the boundary means the triangle (u, v, x)
    # is a boundary loop by itself, which the collapse would erase
    faces_ux = 0
    for k in range(count_u):
        if _face_has(faces, corners_u[k] // 3, opposite0):
            faces_ux += 1
    faces_vx = 0
    for k in range(count_v):
        if _face_has(faces, corners_v[k] // 3, opposite0):
            faces_vx += 1
    return not (faces_ux == 1 and faces_vx == 1)


@njit(cache=True)
def _face_has(faces, face, vertex):
    return faces[face, 0] == vertex or faces[face, 1] == vertex or faces[face, 2] == vertex


@njit(cache=True)
def _keeps_orientation(moved, other, corners, count, faces, positions, target, flip_cosine_min, sliver_ratio_min):
    """True when moving ``moved`` to ``target`` flips or slivers none of its faces that survive."""
    for k in range(count):
        face = corners[k] // 3
        slot = corners[k] % 3
        a = faces[face, (slot + 1) % 3]
        b = faces[face, (slot + 2) % 3]
        if a == other or b == other:
            continue  # this face disappears with the edge
        ax = positions[a, 0]
        ay = positions[a, 1]
        az = positions[a, 2]
        bx = positions[b, 0]
        by = positions[b, 1]
        bz = positions[b, 2]
        # old normal (a - m) x (b - m) and new normal (a - t) x (b - t)
        ox, oy, oz = ax - positions[moved, 0], ay - positions[moved, 1], az - positions[moved, 2]
        px, py, pz = bx - positions[moved, 0], by - positions[moved, 1], bz - positions[moved, 2]
        n0x, n0y, n0z = oy * pz - oz * py, oz * px - ox * pz, ox * py - oy * px
        ox, oy, oz = ax - target[0], ay - target[1], az - target[2]
        px, py, pz = bx - target[0], by - target[1], bz - target[2]
        n1x, n1y, n1z = oy * pz - oz * py, oz * px - ox * pz, ox * py - oy * px
        len1 = np.sqrt(n1x * n1x + n1y * n1y + n1z * n1z)
        edges_sq = (
            ox * ox + oy * oy + oz * oz + px * px + py * py + pz * pz
            + (ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2
        )
        if len1 <= sliver_ratio_min * edges_sq:
            return False
        len0 = np.sqrt(n0x * n0x + n0y * n0y + n0z * n0z)
        if len0 > 0.0 and n0x * n1x + n0y * n1y + n0z * n1z <= flip_cosine_min * len0 * len1:
            return False
    return True


# --------------------------------------------------------------------------- heap

# A binary min-heap on flat arrays: keys (cost) and for each entry (u, v, stamp_u, stamp_v).


@njit(cache=True, inline="always")
def _move_entry(keys, entries, to, source):
    # one step of a sift: the entry at `source` moves to `to` (both sifts share it)
    keys[to] = keys[source]
    entries[to, 0] = entries[source, 0]
    entries[to, 1] = entries[source, 1]
    entries[to, 2] = entries[source, 2]
    entries[to, 3] = entries[source, 3]


@njit(cache=True, inline="always")
def _place_entry(keys, entries, position, cost, u, v, stamp_u, stamp_v):
    # the sifted entry lands at its final position
    keys[position] = cost
    entries[position, 0] = u
    entries[position, 1] = v
    entries[position, 2] = stamp_u
    entries[position, 3] = stamp_v


@njit(cache=True)
def _heap_push(keys, entries, size, cost, u, v, stamp_u, stamp_v):
    if size == keys.shape[0]:
        grown_keys = np.empty(2 * size, np.float64)
        grown_entries = np.empty((2 * size, 4), np.int64)
        for k in range(size):
            grown_keys[k] = keys[k]
            for slot in range(4):
                grown_entries[k, slot] = entries[k, slot]
        keys = grown_keys
        entries = grown_entries
    position = size
    while position > 0:
        parent = (position - 1) // 2
        if keys[parent] <= cost:
            break
        _move_entry(keys, entries, position, parent)
        position = parent
    _place_entry(keys, entries, position, cost, u, v, stamp_u, stamp_v)
    return keys, entries, size + 1


@njit(cache=True)
def _heap_pop(keys, entries, size):
    """Remove the root (read it before calling); returns the new size."""
    size -= 1
    if size == 0:
        return 0
    cost = keys[size]
    u, v, su, sv = entries[size, 0], entries[size, 1], entries[size, 2], entries[size, 3]
    position = 0
    while True:
        child = 2 * position + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= cost:
            break
        _move_entry(keys, entries, position, child)
        position = child
    _place_entry(keys, entries, position, cost, u, v, su, sv)
    return size


@njit(cache=True)
def _merged_quadric(quadrics, u, v):
    q = np.empty(10)
    for slot in range(10):
        q[slot] = quadrics[u, slot] + quadrics[v, slot]
    return q


@njit(cache=True)
def _collapse_cost(quadrics, cost_quadrics, separate, u, v, positions, condition_max):
    """Placement of the collapse of ``(u, v)`` by ``quadrics`` and its cost.

    The cost is that of the same quadrics, or, when ``separate``, of ``cost_quadrics``
    evaluated at the placement (weights that change the collapse order only).
    """
    q = _merged_quadric(quadrics, u, v)
    position, cost, _ = _optimal_placement(q, positions[u], positions[v], condition_max)
    if separate:
        qc = _merged_quadric(cost_quadrics, u, v)
        cost = max(_quadric_cost(qc, position[0], position[1], position[2]), 0.0)
    return position, cost


@njit(cache=True)
def _push_edge(keys, entries, size, u, v, positions, quadrics, cost_quadrics, separate, version, condition_max):
    _, cost = _collapse_cost(quadrics, cost_quadrics, separate, u, v, positions, condition_max)
    return _heap_push(keys, entries, size, cost, u, v, version[u], version[v])


# --------------------------------------------------------------------------- collapse loop


@njit(cache=True)
def _collapse_loop(positions, quadrics, cost_quadrics, separate, faces, edges, boundary, locked, target,
                   condition_max, flip_cosine_min, sliver_ratio_min):
    """Collapse edges cheapest first until at most ``target`` faces remain.

    Vertices are placed by ``quadrics``; collapses are ordered by the same quadrics or,
    when ``separate``, by ``cost_quadrics`` (same shape) at that placement.
    ``positions``, ``quadrics``, ``cost_quadrics``, ``faces`` and ``boundary`` are
    updated in place.
    Returns ``(face_alive, vertex_alive, faces_left)``.
    """
    n_vertices = positions.shape[0]
    n_faces = faces.shape[0]
    head, following = _corner_lists(faces, n_vertices)
    face_alive = np.ones(n_faces, np.bool_)
    vertex_alive = np.ones(n_vertices, np.bool_)
    version = np.zeros(n_vertices, np.int64)
    failed = np.zeros(n_vertices, np.bool_)
    mark = np.zeros(n_vertices, np.int64)
    stamp = np.zeros(1, np.int64)
    corners_u = np.empty(32, np.int64)
    corners_v = np.empty(32, np.int64)
    corners_w = np.empty(32, np.int64)
    ring = np.empty(64, np.int64)

    capacity = max(16, 2 * edges.shape[0])
    keys = np.empty(capacity, np.float64)
    entries = np.empty((capacity, 4), np.int64)
    size = 0
    for k in range(edges.shape[0]):
        u = edges[k, 0]
        v = edges[k, 1]
        if not locked[u] and not locked[v]:
            keys, entries, size = _push_edge(keys, entries, size, u, v, positions, quadrics, cost_quadrics, separate,
                                             version, condition_max)

    faces_left = n_faces
    # With one face to go, a collapse of an interior edge would overshoot to target - 1;
    # the cheapest feasible interior collapse is then held back while the heap is
    # searched for a boundary edge, which removes exactly one face.
    held_u = -1
    held_v = -1
    use_held = False
    while faces_left > target:
        if size == 0:
            if held_u < 0 or use_held:
                break
            u = held_u
            v = held_v
            use_held = True
        else:
            u = entries[0, 0]
            v = entries[0, 1]
            stamp_u = entries[0, 2]
            stamp_v = entries[0, 3]
            size = _heap_pop(keys, entries, size)
            if not (vertex_alive[u] and vertex_alive[v] and version[u] == stamp_u and version[v] == stamp_v):
                continue
        count_u, corners_u, _ = _gather_corners(u, head, following, face_alive, corners_u)
        count_v, corners_v, tail_v = _gather_corners(v, head, following, face_alive, corners_v)
        q = _merged_quadric(quadrics, u, v)
        target_position, _, _ = _optimal_placement(q, positions[u], positions[v], condition_max)
        feasible = (
            _link_condition(u, v, corners_u, count_u, corners_v, count_v, faces, boundary, mark, stamp)
            and _keeps_orientation(u, v, corners_u, count_u, faces, positions, target_position,
                                   flip_cosine_min, sliver_ratio_min)
            and _keeps_orientation(v, u, corners_v, count_v, faces, positions, target_position,
                                   flip_cosine_min, sliver_ratio_min)
        )
        if not feasible:
            failed[u] = True
            failed[v] = True
            continue
        if not use_held and faces_left == target + 1:
            shared = 0
            for k in range(count_v):
                if _face_has(faces, corners_v[k] // 3, u):
                    shared += 1
            if shared == 2:
                if held_u == -1:
                    held_u = u
                    held_v = v
                continue

        # collapse v into u
        for k in range(count_v):
            face = corners_v[k] // 3
            if _face_has(faces, face, u):
                face_alive[face] = False
                faces_left -= 1
            else:
                faces[face, corners_v[k] % 3] = u
        if tail_v != -1:
            following[tail_v] = head[u]
            head[u] = head[v]
        head[v] = -1
        positions[u, 0] = target_position[0]
        positions[u, 1] = target_position[1]
        positions[u, 2] = target_position[2]
        for slot in range(10):
            quadrics[u, slot] += quadrics[v, slot]
        if separate:
            for slot in range(10):
                cost_quadrics[u, slot] += cost_quadrics[v, slot]
        vertex_alive[v] = False
        boundary[u] = boundary[u] or boundary[v]
        version[u] += 1
        failed[u] = False
        if use_held:
            break

        # new heap entries: every edge at u, and every edge of a neighbor whose earlier
        # rejection may no longer hold now that its neighborhood changed
        count_u, corners_u, _ = _gather_corners(u, head, following, face_alive, corners_u)
        stamp[0] += 1
        n_ring = 0
        for k in range(count_u):
            face = corners_u[k] // 3
            slot = corners_u[k] % 3
            for step in (1, 2):
                w = faces[face, (slot + step) % 3]
                if mark[w] != stamp[0]:
                    mark[w] = stamp[0]
                    if n_ring == ring.shape[0]:
                        ring = _grown(ring, n_ring)
                    ring[n_ring] = w
                    n_ring += 1
        for r in range(n_ring):
            w = ring[r]
            if locked[w] or not failed[w]:
                continue
            failed[w] = False
            version[w] += 1
            count_w, corners_w, _ = _gather_corners(w, head, following, face_alive, corners_w)
            stamp[0] += 1
            mark[u] = stamp[0]  # u's edge is pushed below
            for k in range(count_w):
                face = corners_w[k] // 3
                slot = corners_w[k] % 3
                for step in (1, 2):
                    z = faces[face, (slot + step) % 3]
                    if mark[z] != stamp[0]:
                        mark[z] = stamp[0]
                        if not locked[z]:
                            keys, entries, size = _push_edge(keys, entries, size, w, z, positions, quadrics,
                                                             cost_quadrics, separate, version, condition_max)
        for r in range(n_ring):
            w = ring[r]
            if not locked[w]:
                keys, entries, size = _push_edge(keys, entries, size, u, w, positions, quadrics,
                                                 cost_quadrics, separate, version, condition_max)
    return face_alive, vertex_alive, faces_left


# --------------------------------------------------------------------------- public API


def simplify(points, faces, *, target_faces, weights=None, placement=QEM_PLACEMENT_LIBRARY, hold=None, max_normal_turn=None):
    """Simplify a triangle mesh to ``target_faces`` faces by quadric edge collapse.

    Garland and Heckbert's QEM (1997) with optional per-vertex weights (the paper's
    section III-C): ``weights=None`` is plain QEM ("QEM" in the paper), weights from
    :func:`saliency_weights` give "Lee-QEM" or "CCH-QEM".

    Parameters
    ----------
    points : (n, 3) float
        Vertex positions. Vertices that no face uses are ignored and not output.
    faces : (f, 3) int
        Triangles as vertex indices. Faces that repeat a vertex are dropped (with a
        warning). Non-manifold parts are allowed: vertices on an edge with more than
        two faces, or whose faces form more than one fan, are kept fixed.
    target_faces : int
        Number of faces wanted, 1 <= target_faces <= f.
    weights : (n,) float, optional
        Per-vertex weights W >= 0; each vertex quadric starts as ``W(v) Q_v``. A zero
        weight gives a zero quadric: that vertex costs nothing to move.
    placement : {"weighted", "plain"}, optional
        ``"weighted"`` (default, the paper's): the merged vertex minimises the weighted
        quadric, so the weights move vertices as well as reorder collapses.
        ``"plain"``: it minimises the unweighted quadric, as in plain QEM, and the
        weighted quadric only prices the collapse: the weights change the order of the
        collapses, not where the vertices go. Without weights both are plain QEM.
    hold : float, optional
        ``placement="plain"`` only: how strongly a vertex of weight ``W > 1`` also resists
        sliding along the surface, >= 0; default :data:`cchsal.defaults.QEM_HOLD`
        (``cchsal simplify``'s). Its collapse-pricing quadric gets the point term
        ``hold * (W - 1) * A * |x - p|**2``, with ``p`` its position and ``A`` a third
        of the area of its faces (see Notes). 0 prices collapses by the weighted plane
        quadrics alone.
    max_normal_turn : float, optional
        Largest angle, in degrees, by which a collapse may turn the normal of a face that
        survives it, in (0, 90]; a collapse that turns any face further is rejected.
        Default :data:`cchsal.defaults.MAX_NORMAL_TURN_LIBRARY` = 90, the flip test of docs/method.rst, section 'Weighted simplification'
        (the paper's QEM, bit for bit); ``cchsal simplify`` uses
        :data:`cchsal.defaults.MAX_NORMAL_TURN_CLI` (see Notes). Values above 90 would let
        faces fold over and are refused.

    Returns
    -------
    points : (m, 3) float64
        Surviving vertices, in the order of their input indices, at their new positions.
    faces : (t, 3) int64
        Triangles indexing the returned points, with t = target_faces, or
        target_faces - 1 when the mesh has no collapsible boundary edge left at the
        last step (see Notes), or more if the mesh cannot be simplified that far (a
        warning says so).

    Raises
    ------
    ValueError
        Bad shapes, indices out of range, ``target_faces`` < 1 or larger than the
        number of faces, ``weights`` of the wrong length, not finite or negative, an
        unknown ``placement``, a negative ``hold`` or one given with
        ``placement="weighted"``, or a ``max_normal_turn`` outside (0, 90].
    TypeError
        Non-numeric input, non-integer ``target_faces``, a ``max_normal_turn`` that is not
        a finite number.

    Warns
    -----
    UserWarning
        When degenerate faces are dropped, and when the result has more faces than
        ``target_faces`` because no remaining collapse is allowed.

    Notes
    -----
    *Planes.* Each face contributes its plane quadric weighted by its area
    (Garland and Heckbert's area weighting; MeshLab's default weights by the squared
    area, unweighted planes are the 1997 paper's first form). Each boundary edge adds a
    plane through it, perpendicular to its face, of weight
    ``BOUNDARY_WEIGHT * length**2``; boundary edges may still collapse along the
    boundary, but the number of boundary loops never changes.

    *Placement.* The merged vertex goes to the minimiser of ``Q_i + Q_j`` when the 3x3
    system's Frobenius condition number is below ``PLACEMENT_CONDITION_MAX``, else to
    the cheapest of the two endpoints and the midpoint.

    *Rejected collapses.* A collapse is not performed if a surviving face would turn
    by more than ``max_normal_turn`` (90 degrees: flip) or become a sliver, or if it
    breaks the link condition
    (Dey et al. 1999, with the boundary closed by a virtual cone vertex): the output
    of a manifold input is a manifold with the same number of boundary loops, and the
    same genus.

    *Target count.* A collapse removes two faces (interior edge) or one (boundary
    edge). The loop stops as soon as at most ``target_faces`` faces remain; when one
    face too many is left it looks for a boundary edge to collapse, so an open mesh
    reaches the target exactly. A closed manifold has an even number of faces and
    loses two per collapse, so an odd target gives ``target_faces - 1`` faces.

    *Hold.* Plane quadrics cost nothing for sliding a vertex within a plane (or along
    a cylinder's straight lines), so on the flat and developable parts of a CAD model
    many collapses cost exactly 0 whatever their weight, and which of them go first is
    left to the heap's tie order. The hold's point term breaks those ties toward the
    salient vertices: it is in the units of the plane costs (area x squared distance),
    so scale-free, and at the default 1e-6 sliding a vertex of weight ``W`` by a whole
    edge ``e`` costs what moving it off its (W-weighted) planes by
    ``1e-3 e sqrt((W - 1) / W)`` would, less than a thousandth of an edge: it reorders
    only collapses whose plane cost is nearly zero. It never places vertices (the plain
    quadric does), and a vertex with ``W <= 1`` gets none.
    (benchmarks/log/results-simplification.md measures it.)

    *Normal turn.* Plane quadrics only hold the planes of the input faces a vertex has
    gathered, so a collapse can slide a vertex along a crease at zero cost while it
    drags a face that earlier collapses made (whose plane no quadric holds) across the
    crease; the flip test lets any turn below 90 degrees through. On a CAD part made by
    booleans such collapses made our plain QEM 12-60x MeshLab's error;
    a bound well below 90 degrees (``cchsal simplify``'s
    :data:`cchsal.defaults.MAX_NORMAL_TURN_CLI`) rejects them
    (benchmarks/log/results-simplification.md measures it). A stricter bound rejects more
    collapses, so a very low one may stop the simplification above ``target_faces``
    (with the warning below).

    *Weights.* The paper also carries ``W = W_i + W_j`` to the merged vertex. Its
    quadric ``Q = Q_i + Q_j`` already holds both weights, and no later step reads W,
    so that bookkeeping has no effect on the result and is not stored.

    References
    ----------
    Garland, Heckbert, "Surface Simplification Using Quadric Error Metrics",
    SIGGRAPH 1997.
    Dey, Edelsbrunner, Guha, Nekhayev, "Topology preserving edge contraction",
    Publ. Inst. Math. (Beograd) 66, 1999.
    Wei, Gao, Ji, Chen, "Surface Saliency Detection Based on Curvature Co-Occurrence
    Histograms", IEEE Access, section III-C.

    Examples
    --------
    >>> import trimesh
    >>> sphere = trimesh.creation.icosphere(subdivisions=3)
    >>> points, faces = simplify(sphere.vertices, sphere.faces, target_faces=200)
    >>> faces.shape
    (200, 3)
    """
    points = as_points(points)
    faces = as_faces(faces, len(points))
    if len(faces) == 0:
        raise ValueError("faces must hold at least one triangle; got 0")
    target_faces = positive_int(target_faces, "target_faces")
    if placement not in PLACEMENTS:
        raise ValueError(f"placement must be one of {', '.join(map(repr, PLACEMENTS))}; got {placement!r}")
    if target_faces > len(faces):
        raise ValueError(f"target_faces must be <= the number of faces ({len(faces)}); got {target_faces}")
    if hold is not None:
        if placement != "plain":
            raise ValueError(f"hold applies to placement='plain' only; got placement={placement!r}")
        if isinstance(hold, bool) or not isinstance(hold, numbers.Real) or not np.isfinite(hold):
            raise TypeError(f"hold must be a finite number >= 0; got {hold!r}")
        if hold < 0:
            raise ValueError(f"hold must be >= 0; got {hold:g}")
    hold = (QEM_HOLD if hold is None else float(hold)) if placement == "plain" else 0.0
    max_normal_turn = normal_turn(MAX_NORMAL_TURN_LIBRARY if max_normal_turn is None else max_normal_turn)
    if weights is not None:
        try:
            weights = np.asarray(weights, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"weights must be an (n,) array of numbers; got {type(weights).__name__}") from exc
        if weights.shape != (len(points),):
            raise ValueError(f"weights must have shape ({len(points)},), one value per point; got {weights.shape}")
        if not np.isfinite(weights).all():
            raise ValueError(f"weights has {int((~np.isfinite(weights)).sum())} NaN or infinite value(s)")
        if (weights < 0).any():
            raise ValueError(f"weights must be >= 0; got {int((weights < 0).sum())} negative value(s)")
        if not weights[np.unique(faces)].any():
            raise ValueError(
                "weights are 0 at every vertex: every quadric vanishes, so no collapse costs anything and the "
                "result is arbitrary (far off the surface); give weights > 0, or none for plain QEM"
            )

    degenerate = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    if degenerate.all():
        raise ValueError("faces has no triangle with three distinct vertices")
    if degenerate.any():
        warnings.warn(
            f"simplify dropped {int(degenerate.sum())} degenerate face(s) that repeat a vertex",
            UserWarning,
            stacklevel=2,
        )
        faces = faces[~degenerate]
    return _simplify(points, faces, target_faces, weights, placement=placement, hold=hold,
                     max_normal_turn=max_normal_turn)


def _turn_cosine(max_normal_turn):
    """The cosine below which a face's normal has turned by more than ``max_normal_turn`` degrees.

    Exactly :data:`FLIP_COSINE_MIN` (0) at 90 degrees, where ``cos(pi / 2)`` would be 6e-17.
    """
    if max_normal_turn == 90.0:
        return FLIP_COSINE_MIN
    return float(np.cos(np.radians(max_normal_turn)))


def _hold_quadrics(positions, faces, weights, hold):
    """Point quadrics ``hold * max(W - 1, 0) * A * |x - p|**2`` per vertex (ten-number layout).

    ``A`` is a third of the area of the vertex's faces, ``p`` its position.
    """
    _, area = _face_planes(positions, faces)
    vertex_area = np.zeros(len(positions))
    for corner in range(3):
        np.add.at(vertex_area, faces[:, corner], area / 3.0)
    k = hold * np.maximum(weights - 1.0, 0.0) * vertex_area
    out = np.zeros((len(positions), 10))
    out[:, 0] = out[:, 4] = out[:, 7] = k
    out[:, 3] = -k * positions[:, 0]
    out[:, 6] = -k * positions[:, 1]
    out[:, 8] = -k * positions[:, 2]
    out[:, 9] = k * np.einsum("ij,ij->i", positions, positions)
    return out


def _simplify(points, faces, target_faces, weights, *, placement="weighted", hold=0.0, plane_weighting=PLANE_WEIGHTING,
              condition_max=PLACEMENT_CONDITION_MAX, max_normal_turn=90.0):
    """The work of :func:`simplify` on validated input (faces without repeated vertices).

    ``plane_weighting`` and ``condition_max`` are exposed here for the benchmark only.
    With weights and ``placement="plain"`` the kernel carries two quadrics per vertex:
    the unweighted one places the merged vertex, the weighted one (plus the ``hold``
    point terms) prices the collapse.
    """
    if plane_weighting not in _PLANE_WEIGHTINGS:
        raise ValueError(f"plane_weighting must be one of {_PLANE_WEIGHTINGS}; got {plane_weighting!r}")
    # the plane quadrics hold d = -n.p: about a far origin (1e7) their 4x4 sums cancel and
    # the optimal positions came out 2.5x the Hausdorff error of the same mesh at the origin
    given = points
    used = np.unique(faces)
    points, origin = local_frame(points, used)
    local = np.full(len(points), -1, np.int64)
    local[used] = np.arange(len(used))
    mesh_faces = np.ascontiguousarray(local[faces])
    positions = np.ascontiguousarray(points[used])

    quadrics = _vertex_quadrics(positions, mesh_faces, plane_weighting=plane_weighting)
    separate = weights is not None and placement == "plain"
    if separate:
        cost_quadrics = quadrics * weights[used, None]
        if hold > 0.0:
            cost_quadrics += _hold_quadrics(positions, mesh_faces, weights[used], hold)
    else:
        if weights is not None:
            quadrics *= weights[used, None]
        cost_quadrics = quadrics[:1]

    starts = mesh_faces.reshape(-1)
    ends = mesh_faces[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(starts, ends) * len(used) + np.maximum(starts, ends)
    unique_key, counts = np.unique(key, return_counts=True)
    edges = np.stack([unique_key // len(used), unique_key % len(used)], axis=1)
    boundary = np.zeros(len(used), np.bool_)
    boundary[edges[counts == 1].reshape(-1)] = True
    locked = _non_manifold_vertices(mesh_faces, len(used))
    locked[edges[counts > 2].reshape(-1)] = True

    face_alive, _, faces_left = _collapse_loop(
        positions, quadrics, cost_quadrics, separate, mesh_faces, edges, boundary, locked, target_faces,
        condition_max, _turn_cosine(max_normal_turn), SLIVER_RATIO_MIN,
    )
    kept_faces = mesh_faces[face_alive]
    kept_vertices = np.unique(kept_faces)
    renumber = np.full(len(used), -1, np.int64)
    renumber[kept_vertices] = np.arange(len(kept_vertices))
    if faces_left > target_faces:
        warnings.warn(
            f"simplify stopped at {faces_left} faces, above target_faces={target_faces}: "
            "no remaining edge collapse keeps the mesh manifold without "
            + ("flipping a face" if max_normal_turn == 90.0 else
               f"turning a face's normal by more than max_normal_turn={max_normal_turn:g} degrees"),
            UserWarning,
            stacklevel=3,
        )
    # a vertex that kept its place (locked, or never collapsed) gets the input's coordinates
    # back exactly: (p - origin) + origin may differ from p in the last bit
    out = positions[kept_vertices] + origin
    unmoved = np.all(positions[kept_vertices] == points[used[kept_vertices]], axis=1)
    out[unmoved] = given[used[kept_vertices[unmoved]]]
    return out, renumber[kept_faces]

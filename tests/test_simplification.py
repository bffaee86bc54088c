"""QEM simplification: hand-computed quadrics, brute-force twins, topology and weights."""


import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import cchsal.data
from cchsal.simplification import (
    BOUNDARY_WEIGHT,
    FLIP_COSINE_MIN,
    PLACEMENT_CONDITION_MAX,
    SLIVER_RATIO_MIN,
    _UPPER,
    _non_manifold_vertices,
    _optimal_placement,
    _simplify,
    _vertex_quadrics,
    saliency_weights,
    simplify,
)
from cchsal.synthetic import bracket_mesh



# ----------------------------------------------------------------- shapes and checks


def noisy_sphere(subdivisions=3, noise=0.02, seed=0):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    points = sphere.vertices * (1.0 + noise * rng.standard_normal((len(sphere.vertices), 1)))
    return points, np.asarray(sphere.faces)


def grid(n=16, holes=(), seed=0):
    """Triangulated unit square, z slightly perturbed; ``holes`` are (i0, i1, j0, j1) cell ranges."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    points = np.stack([u.ravel(), v.ravel(), 0.01 * rng.standard_normal(u.size)], axis=1)
    faces = []
    for i in range(n):
        for j in range(n):
            if any(i0 <= i < i1 and j0 <= j < j1 for i0, i1, j0, j1 in holes):
                continue
            a, b, c, d = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            faces += [(a, b, c), (a, c, d)]
    faces = np.array(faces)
    used = np.unique(faces)
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    return points[used], remap[faces]


def hemisphere(subdivisions=3, seed=0):
    points, faces = noisy_sphere(subdivisions, 0.01, seed)
    keep = points[faces].mean(axis=1)[:, 2] > 0.0
    faces = faces[keep]
    used = np.unique(faces)
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    return points[used], remap[faces]


def load_obj(name):
    igl = pytest.importorskip("igl")
    points, faces = igl.read_triangle_mesh(str(cchsal.data.path(name)))
    return points, faces


def undirected_edges(faces):
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def non_fan_vertices(faces):
    """Vertices whose faces do not form one fan: the link is not one path or one cycle."""
    around = {}
    for a, b, c in faces.tolist():
        for v, x, y in ((a, b, c), (b, c, a), (c, a, b)):
            around.setdefault(v, []).append((x, y))
    bad = set()
    for vertex, link in around.items():
        degree = {}
        for x, y in link:
            degree[x] = degree.get(x, 0) + 1
            degree[y] = degree.get(y, 0) + 1
        if max(degree.values()) > 2:
            bad.add(vertex)
            continue
        # connectivity of the link graph
        adjacency = {}
        for x, y in link:
            adjacency.setdefault(x, set()).add(y)
            adjacency.setdefault(y, set()).add(x)
        start = next(iter(adjacency))
        seen, todo = {start}, [start]
        while todo:
            for w in adjacency[todo.pop()]:
                if w not in seen:
                    seen.add(w)
                    todo.append(w)
        if len(seen) != len(adjacency):
            bad.add(vertex)
    return bad


def link_is_single_fan(faces):
    return not non_fan_vertices(faces)


def assert_manifold(faces):
    _, counts = undirected_edges(faces)
    assert counts.max() <= 2
    assert link_is_single_fan(faces)
    assert len(np.unique(np.sort(faces, axis=1), axis=0)) == len(faces), "duplicate faces"


def boundary_loops(faces):
    edges, counts = undirected_edges(faces)
    boundary = edges[counts == 1]
    parent = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in boundary.tolist():
        parent[find(a)] = find(b)
    return len({find(x) for x in parent})


def euler_characteristic(faces):
    edges, _ = undirected_edges(faces)
    return len(np.unique(faces)) - len(edges) + len(faces)


def face_normals(points, faces):
    n = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


# ----------------------------------------------------------------- quadrics by hand


def full_matrix(q10):
    m = np.zeros((4, 4))
    for slot, (r, c) in enumerate(_UPPER):
        m[r, c] = m[c, r] = q10[slot]
    return m


def ten(m):
    return np.array([m[r, c] for r, c in _UPPER])


TETRA = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def test_tetrahedron_quadrics_by_hand():
    q = _vertex_quadrics(TETRA, TETRA_FACES, plane_weighting="area")
    # the origin lies on the three coordinate planes, each through a face of area 1/2
    np.testing.assert_allclose(full_matrix(q[0]), np.diag([0.5, 0.5, 0.5, 0.0]), atol=1e-15)
    # (1, 0, 0): planes y = 0 and z = 0 (area 1/2) and x + y + z = 1 (area sqrt(3)/2)
    k = 1.0 / (2.0 * np.sqrt(3.0))  # (sqrt(3)/2) * (1/sqrt(3))**2
    expected = np.diag([0.0, 0.5, 0.5, 0.0]) + k * np.array(
        [[1, 1, 1, -1], [1, 1, 1, -1], [1, 1, 1, -1], [-1, -1, -1, 1]]
    )
    np.testing.assert_allclose(full_matrix(q[1]), expected, atol=1e-15)


def test_tetrahedron_edge_collapse_by_hand():
    q = _vertex_quadrics(TETRA, TETRA_FACES, plane_weighting="area")
    position, cost, used_optimum = _optimal_placement(q[0] + q[1], TETRA[0], TETRA[1], PLACEMENT_CONDITION_MAX)
    # A = diag(1/2, 1, 1) + k J, b = -k (1, 1, 1), c = k with k = 1/(2 sqrt 3):
    # y = z = x / 2 and x (1/2 + 2k) = k give x = 2 - sqrt(3); the cost is k (1 - 2x).
    x = 2.0 - np.sqrt(3.0)
    assert used_optimum
    np.testing.assert_allclose(position, [x, x / 2, x / 2], atol=1e-14)
    assert cost == pytest.approx(1.0 - np.sqrt(3.0) / 2.0, abs=1e-14)


def test_placement_corner_and_singular_fallback():
    # three perpendicular planes x = 1, y = 2, z = 3: minimum at their corner
    corner = ten(np.diag([1.0, 1.0, 1.0, 14.0]) + np.array(
        [[0, 0, 0, -1], [0, 0, 0, -2], [0, 0, 0, -3], [-1, -2, -3, 0]]
    ))
    position, cost, used = _optimal_placement(corner, np.zeros(3), np.ones(3), PLACEMENT_CONDITION_MAX)
    assert used and cost == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(position, [1, 2, 3])
    # the same quadric scaled by 1e-20 is just as well conditioned: still solved
    position, cost, used = _optimal_placement(corner * 1e-20, np.zeros(3), np.ones(3), PLACEMENT_CONDITION_MAX)
    assert used
    np.testing.assert_allclose(position, [1, 2, 3])
    # one plane x = 0 (rank 1): best of endpoints (1,0,0) cost 1, (3,5,0) cost 9, midpoint cost 4
    plane = ten(np.diag([1.0, 0, 0, 0]))
    position, cost, used = _optimal_placement(plane, np.array([1.0, 0, 0]), np.array([3.0, 5, 0]), 1e4)
    assert not used
    np.testing.assert_allclose(position, [1, 0, 0])
    assert cost == pytest.approx(1.0)
    # two planes 1e-4 rad apart and a third: det > 0 but the condition number ~1e8
    n = np.array([0.0, np.sin(1e-4), np.cos(1e-4)])
    nearly = np.zeros((4, 4))
    for p in (np.array([0, 0, 1.0, 0]), np.append(n, -1e-3), np.array([1.0, 0, 0, 0])):
        nearly += np.outer(p, p)
    assert np.linalg.det(nearly[:3, :3]) > 0
    position, _, used = _optimal_placement(ten(nearly), np.zeros(3), np.array([0, 1.0, 0]), 1e4)
    assert not used
    assert np.linalg.norm(position) <= 1.0  # not the far-off intersection at y ~ 10


def test_zero_quadric_keeps_the_midpoint():
    position, cost, used = _optimal_placement(np.zeros(10), np.zeros(3), np.array([2.0, 0, 0]), 1e4)
    assert not used and cost == 0.0
    np.testing.assert_allclose(position, [1, 0, 0])


def brute_force_quadrics(points, faces, plane_weighting="area"):
    """Sum over faces of w p p^T for each of its vertices, plus boundary planes, by loops."""
    q = np.zeros((len(points), 4, 4))
    edge_faces = {}
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            edge_faces.setdefault(frozenset((tri[k], tri[(k + 1) % 3])), []).append(f)
    for f, (a, b, c) in enumerate(faces.tolist()):
        normal = np.cross(points[b] - points[a], points[c] - points[a])
        area = np.linalg.norm(normal) / 2
        unit = normal / np.linalg.norm(normal)
        plane = np.append(unit, -unit @ points[a])
        w = {"area": area, "unit": 1.0, "area_squared": area**2}[plane_weighting]
        for v in (a, b, c):
            q[v] += w * np.outer(plane, plane)
        for s, t in ((a, b), (b, c), (c, a)):
            if len(edge_faces[frozenset((s, t))]) == 1:
                edge = points[t] - points[s]
                m = np.cross(edge, unit)
                m /= np.linalg.norm(m)
                side = np.append(m, -m @ points[s])
                scale = {"area": edge @ edge, "unit": 1.0, "area_squared": (edge @ edge) ** 2}[plane_weighting]
                for v in (s, t):
                    q[v] += BOUNDARY_WEIGHT * scale * np.outer(side, side)
    return q


@pytest.mark.parametrize("plane_weighting", ["area", "unit", "area_squared"])
def test_quadric_accumulation_matches_brute_force(plane_weighting):
    points, faces = grid(6, holes=[(2, 4, 2, 3)])
    points = points + np.random.default_rng(3).normal(scale=0.05, size=points.shape)
    q = _vertex_quadrics(points, faces, plane_weighting=plane_weighting)
    expected = brute_force_quadrics(points, faces, plane_weighting)
    got = np.array([full_matrix(row) for row in q])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-14)


def test_boundary_plane_is_perpendicular_to_its_face():
    # one triangle in z = 0: its boundary planes contain the normal (0, 0, 1)
    points = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    q = full_matrix(_vertex_quadrics(points, np.array([[0, 1, 2]]), plane_weighting="unit")[0])
    # moving vertex 0 along z stays on both boundary planes through it: cost is z^2 only
    for z in (0.5, 2.0):
        x = np.array([0.0, 0, z, 1])
        assert x @ q @ x == pytest.approx(z**2)
    # moving it to (-1, 0, 0) leaves the boundary plane x = 0 (edge 2-0) by distance 1
    x = np.array([-1.0, 0, 0, 1])
    assert x @ q @ x == pytest.approx(BOUNDARY_WEIGHT * 1.0)


# ----------------------------------------------------------------- non-manifold detection


def test_non_manifold_vertices_match_a_python_link_check():
    points, faces = noisy_sphere(1)
    # glue a second sphere at vertex 0 (a bowtie vertex) and add a fin on edge (1, x)
    second = faces + len(points)
    second[second == len(points)] = 0
    fin_edge = faces[5, :2]
    extra = np.array([[fin_edge[0], fin_edge[1], 2 * len(points)]])
    all_faces = np.concatenate([faces, second, extra])
    n = 2 * len(points) + 1
    bad = _non_manifold_vertices(all_faces, n)
    expected = np.zeros(n, bool)
    around = {}
    for tri in all_faces.tolist():
        for k in range(3):
            around.setdefault(tri[k], []).append(tri)
    for v, tris in around.items():
        expected[v] = not link_is_single_fan(np.array(tris))
    np.testing.assert_array_equal(bad, expected)
    assert bad[0] and bad[fin_edge[0]] and bad[fin_edge[1]]
    assert bad.sum() == 3


# ----------------------------------------------------------------- brute-force twin of the loop


def twin_simplify(points, faces, target, weights=None, placement="weighted", hold=0.0, max_normal_turn=90.0):
    """Greedy QEM written from docs/method.rst, section 'Weighted simplification' with Python sets: at each step, evaluate every
    edge, and collapse the cheapest one that passes the link condition and the flip test
    (a face turning by more than ``max_normal_turn`` degrees, measured with arccos).

    With ``weights``, the weighted quadrics price the collapses and, unless
    ``placement="plain"``, also place the merged vertex; with ``placement="plain"`` a
    vertex's price also holds ``hold * (W - 1) * (a third of its faces' area) * |x - p|**2``."""
    positions = points.copy()
    quadric = brute_force_quadrics(points, faces)
    cost_quadric = quadric if weights is None else quadric * np.asarray(weights)[:, None, None]
    if weights is not None and placement == "plain" and hold > 0:
        for v in range(len(points)):
            area = sum(np.linalg.norm(np.cross(points[b] - points[a], points[c] - points[a])) / 6
                       for a, b, c in faces.tolist() if v in (a, b, c))
            point = np.eye(4)
            point[:3, 3] = point[3, :3] = -points[v]
            point[3, 3] = points[v] @ points[v]
            cost_quadric[v] = cost_quadric[v] + hold * max(weights[v] - 1.0, 0.0) * area * point
    if placement == "weighted":
        quadric = cost_quadric
    tris = [list(t) for t in faces.tolist()]
    alive = [True] * len(tris)

    def place(q, pu, pv):
        a, b = q[:3, :3], q[:3, 3]
        if np.linalg.det(a) > 0 and np.linalg.cond(a, "fro") < PLACEMENT_CONDITION_MAX:
            x = np.linalg.solve(a, -b)
            return x, max(float(np.append(x, 1) @ q @ np.append(x, 1)), 0.0)
        best = None
        for x in ((pu + pv) / 2, pu, pv):
            c = float(np.append(x, 1) @ q @ np.append(x, 1))
            if best is None or c < best[1]:
                best = (x, c)
        return best[0], max(best[1], 0.0)

    def faces_of(v):
        return [f for f in range(len(tris)) if alive[f] and v in tris[f]]

    def neighbors(v):
        return {w for f in faces_of(v) for w in tris[f] if w != v}

    def edge_count(a, b):
        return sum(1 for f in faces_of(a) if b in tris[f])

    def on_boundary(v):
        return any(edge_count(v, w) == 1 for w in neighbors(v))

    def feasible(u, v, x):
        shared = [f for f in faces_of(u) if v in tris[f]]
        opposite = {w for f in shared for w in tris[f] if w not in (u, v)}
        common = neighbors(u) & neighbors(v)
        bu, bv = on_boundary(u), on_boundary(v)
        if len(shared) == 2 and bu and bv:
            return False
        if common != opposite:
            return False
        if len(shared) == 2:
            o0, o1 = sorted(opposite)
            tri_u = any({u, o0, o1} == set(tris[f]) for f in faces_of(u))
            tri_v = any({v, o0, o1} == set(tris[f]) for f in faces_of(v))
            if tri_u and tri_v:
                return False
        else:
            (o,) = opposite
            if edge_count(u, o) == 1 and edge_count(v, o) == 1:
                return False
        for moved, other in ((u, v), (v, u)):
            for f in faces_of(moved):
                if other in tris[f]:
                    continue
                before = positions[tris[f]]
                after = before.copy()
                after[tris[f].index(moved)] = x
                n0 = np.cross(before[1] - before[0], before[2] - before[0])
                n1 = np.cross(after[1] - after[0], after[2] - after[0])
                sq = sum(np.sum((after[i] - after[(i + 1) % 3]) ** 2) for i in range(3))
                if np.linalg.norm(n1) <= SLIVER_RATIO_MIN * sq:
                    return False
                if max_normal_turn == 90.0:
                    if n0 @ n1 <= FLIP_COSINE_MIN * np.linalg.norm(n0) * np.linalg.norm(n1):
                        return False
                elif np.degrees(np.arccos(np.clip(n0 @ n1 / np.linalg.norm(n0) / np.linalg.norm(n1), -1, 1))) \
                        >= max_normal_turn:
                    return False
        return True

    count = len(tris)
    while count > target:
        edges = {tuple(sorted((t[k], t[(k + 1) % 3]))) for f, t in enumerate(tris) if alive[f] for k in range(3)}
        candidates = []
        for u, v in edges:
            x, c = place(quadric[u] + quadric[v], positions[u], positions[v])
            if cost_quadric is not quadric:
                q = cost_quadric[u] + cost_quadric[v]
                c = max(float(np.append(x, 1) @ q @ np.append(x, 1)), 0.0)
            candidates.append((c, u, v, x))
        candidates.sort(key=lambda item: item[0])
        chosen = None
        for c, u, v, x in candidates:
            if feasible(u, v, x):
                if count == target + 1 and edge_count(u, v) == 2:
                    chosen = chosen or (u, v, x)
                    continue
                chosen = (u, v, x)
                break
        if chosen is None:
            break
        u, v, x = chosen
        for f in faces_of(v):
            if u in tris[f]:
                alive[f] = False
                count -= 1
            else:
                tris[f][tris[f].index(v)] = u
        positions[u] = x
        if cost_quadric is not quadric:
            cost_quadric[u] = cost_quadric[u] + cost_quadric[v]
        quadric[u] = quadric[u] + quadric[v]
    kept = [t for f, t in enumerate(tris) if alive[f]]
    return positions, np.array(kept)


def canonical(points, faces):
    """Triangles as sorted tuples of rounded coordinates, for comparing two meshes."""
    return sorted(tuple(sorted(tuple(np.round(points[v], 9)) for v in t)) for t in faces.tolist())


@pytest.mark.parametrize("shape, target", [("sphere", 120), ("hemisphere", 61)])
def test_collapse_loop_matches_brute_force_twin(shape, target):
    if shape == "sphere":
        points, faces = noisy_sphere(2, 0.05, seed=1)
    else:
        points, faces = hemisphere(2, seed=2)
    twin_points, twin_faces = twin_simplify(points, faces, target)
    got_points, got_faces = simplify(points, faces, target_faces=target)
    assert len(got_faces) == len(twin_faces)
    assert canonical(got_points, got_faces) == canonical(twin_points, twin_faces)


def _smooth_weights(points):
    """Weights that vary smoothly over the surface, from 1 to about 30."""
    return 1.0 + 29.0 * (0.5 + 0.5 * points[:, 2] / np.abs(points[:, 2]).max()) ** 3


@pytest.mark.parametrize("placement, hold", [("weighted", None), ("plain", 0.0), ("plain", 1e-3)])
def test_weighted_collapse_loop_matches_brute_force_twin(placement, hold):
    points, faces = noisy_sphere(2, 0.05, seed=3)
    weights = _smooth_weights(points)
    twin_points, twin_faces = twin_simplify(points, faces, 120, weights=weights, placement=placement,
                                            hold=hold or 0.0)
    options = {} if hold is None else {"hold": hold}
    got_points, got_faces = simplify(points, faces, target_faces=120, weights=weights, placement=placement,
                                     **options)
    assert canonical(got_points, got_faces) == canonical(twin_points, twin_faces)


@pytest.mark.parametrize("weighted, bound", [(False, 37.0), (True, 37.0), (False, 60.0)])
def test_turn_bound_matches_brute_force_twin(weighted, bound):
    points, faces = noisy_sphere(2, 0.08, seed=3)
    weights = _smooth_weights(points) if weighted else None
    twin_points, twin_faces = twin_simplify(points, faces, 100, weights=weights, max_normal_turn=bound)
    got_points, got_faces = simplify(points, faces, target_faces=100, weights=weights, max_normal_turn=bound)
    assert canonical(got_points, got_faces) == canonical(twin_points, twin_faces)
    # the bound changed the result (else this test would not test it)
    flip_points, flip_faces = simplify(points, faces, target_faces=100, weights=weights)
    assert canonical(got_points, got_faces) != canonical(flip_points, flip_faces)


def _turned_face():
    """One face (0, 1, 2) whose vertex 0 moves from the origin to ``target``: its normal
    (0, 0, 1) becomes (h, h, 1), a turn of exactly arccos(1 / sqrt(2 h**2 + 1)) = 50 degrees."""
    h = np.tan(np.radians(50.0)) / np.sqrt(2.0)
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]])
    return positions, np.array([[0, 1, 2]]), np.array([0.0, 0.0, h])


@pytest.mark.parametrize("bound, kept", [(90.0, True), (60.0, True), (50.5, True), (49.5, False), (37.0, False)])
def test_turn_bound_by_hand(bound, kept):
    from cchsal.simplification import _keeps_orientation, _turn_cosine

    positions, faces, target = _turned_face()
    corners = np.array([0], np.int64)  # corner 0: face 0, slot 0, the moved vertex 0
    assert _keeps_orientation(0, 3, corners, 1, faces, positions, target, _turn_cosine(bound), SLIVER_RATIO_MIN) is kept


def test_turn_bound_of_90_degrees_is_the_flip_test_exactly():
    from cchsal.defaults import MAX_NORMAL_TURN_LIBRARY
    from cchsal.simplification import _turn_cosine

    assert MAX_NORMAL_TURN_LIBRARY == 90.0
    assert _turn_cosine(90.0) == FLIP_COSINE_MIN == 0.0  # not cos(pi / 2) = 6e-17
    points, faces = noisy_sphere(3, 0.05, seed=7)
    weights = _smooth_weights(points)
    for options in ({}, {"weights": weights}, {"weights": weights, "placement": "plain"}):
        a = simplify(points, faces, target_faces=150, **options)
        b = simplify(points, faces, target_faces=150, max_normal_turn=90, **options)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])


def small_bracket():
    """The benchmark's CAD part (:func:`cchsal.synthetic.bracket_mesh`) with 8-16-sided
    cylinders (about 860 vertices and 1730 faces)."""
    pytest.importorskip("pymeshlab")
    return bracket_mesh(sections=(16, 8, 12), max_edge=0.4)


def off_surface(points, faces, out_points, out_faces):
    """Largest distance from the vertices, edge midpoints and centroids of the output to the input."""
    igl = pytest.importorskip("igl")
    samples = np.concatenate([out_points, out_points[out_faces].mean(axis=1),
                              0.5 * (out_points[out_faces[:, 0]] + out_points[out_faces[:, 1]])])  # fmt: skip
    squared, _, _ = igl.point_mesh_squared_distance(samples, points, faces)
    return float(np.sqrt(squared.max()))


def test_turn_bound_keeps_a_faceted_cad_part_where_the_flip_test_slides_along_creases():
    # plain QEM: at 90 degrees zero-cost collapses along the creases drag faces across them
    # and the part loses its shape; the default bound rejects those and keeps the part exact
    from cchsal.defaults import MAX_NORMAL_TURN_CLI

    points, faces = small_bracket()
    diagonal = np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    target = len(faces) // 5  # from the part as MeshLab's booleans made it, not a count pinned here
    bounded = simplify(points, faces, target_faces=target, max_normal_turn=MAX_NORMAL_TURN_CLI)
    flip_only = simplify(points, faces, target_faces=target)
    assert len(bounded[1]) == len(flip_only[1]) == target
    assert_manifold(bounded[1])
    assert off_surface(points, faces, *bounded) < 1e-9 * diagonal
    assert off_surface(points, faces, *flip_only) > 1e-3 * diagonal


def test_turn_bound_that_stops_early_warns_with_the_bound():
    points, faces = noisy_sphere(2, 0.05, seed=8)
    with pytest.warns(UserWarning, match=r"stopped at \d+ faces, above target_faces=20: .* by more than "
                                         r"max_normal_turn=1 degrees"):
        _, out_faces = simplify(points, faces, target_faces=20, max_normal_turn=1)
    assert len(out_faces) > 20
    assert len(simplify(points, faces, target_faces=20)[1]) == 20


def test_hold_changes_the_order_of_the_plain_placement():
    # a hold large enough to matter on a curved surface gives a different result from
    # hold=0, and the twin above agrees with each: the point term is really in the price
    points, faces = noisy_sphere(2, 0.05, seed=3)
    weights = _smooth_weights(points)
    free = simplify(points, faces, target_faces=120, weights=weights, placement="plain", hold=0.0)
    held = simplify(points, faces, target_faces=120, weights=weights, placement="plain", hold=1e-3)
    assert canonical(*free) != canonical(*held)


def flat_grid(n=24):
    """An exactly flat triangulated square (every plane-quadric cost is 0 on it)."""
    u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    points = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, d = a + n + 1, a + 1
    return points, np.concatenate([np.c_[a, b, b + 1], np.c_[a, b + 1, d]])


def test_hold_breaks_the_ties_of_a_flat_region_toward_the_salient_vertices():
    # on a plane every collapse costs exactly 0 by the plane quadrics, whatever the weights,
    # so hold=0 leaves the order to the heap; the hold makes the salient disc the last to go
    points, faces = flat_grid()
    disc = np.linalg.norm(points[:, :2] - 0.5, axis=1) < 0.2
    weights = np.where(disc, 10.0, 1.0)
    target = 300

    def kept_in_disc(result):
        out_points, out_faces = result
        assert len(out_faces) == target
        np.testing.assert_array_equal(out_points[:, 2], 0.0)  # the plain quadric places: still flat
        return int((np.linalg.norm(out_points[:, :2] - 0.5, axis=1) < 0.2).sum())

    free = kept_in_disc(simplify(points, faces, target_faces=target, weights=weights, placement="plain", hold=0.0))
    held = kept_in_disc(simplify(points, faces, target_faces=target, weights=weights, placement="plain"))
    plain = kept_in_disc(simplify(points, faces, target_faces=target))
    assert free == plain  # without the hold the weights cannot reorder cost-0 collapses
    assert held > 3 * max(plain, 1)


def test_hold_without_salient_vertices_is_plain_qem():
    # weights of 1 (and below) hold nothing: bit for bit plain QEM
    points, faces = noisy_sphere(2, 0.05, seed=6)
    a = simplify(points, faces, target_faces=100)
    b = simplify(points, faces, target_faces=100, weights=np.ones(len(points)), placement="plain", hold=1.0)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_default_hold_is_the_named_default():
    from cchsal.defaults import QEM_HOLD

    points, faces = noisy_sphere(2, 0.05, seed=3)
    weights = _smooth_weights(points)
    a = simplify(points, faces, target_faces=120, weights=weights, placement="plain")
    b = simplify(points, faces, target_faces=120, weights=weights, placement="plain", hold=QEM_HOLD)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_paper_weights_simplify_bit_identically_to_eq7_by_hand():
    # eq. 7 written out here, independently of saliency_weights, then QEM with the
    # weighted quadrics placing the vertices: the paper's CCH-QEM, bit for bit
    points, faces = noisy_sphere(3, 0.03, seed=4)
    rng = np.random.default_rng(4)
    s = rng.random(len(points)) ** 2
    s[rng.random(len(points)) < 0.2] = 0.0
    alpha = np.percentile(s, 30.0)
    by_hand = np.array([100.0 * v if v >= alpha else v for v in s])
    weights = saliency_weights(s, mode="paper")
    np.testing.assert_array_equal(weights, by_hand)
    a = simplify(points, faces, target_faces=300, weights=by_hand)
    b = simplify(points, faces, target_faces=300, weights=weights, placement="weighted")
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_order_only_weights_place_vertices_by_the_plain_quadric():
    from cchsal.simplification import _collapse_cost

    points, faces = noisy_sphere(2, 0.05, seed=5)
    plain = _vertex_quadrics(points, faces)
    weights = np.ones(len(points))
    u, v = faces[0, 0], faces[0, 1]
    weights[u] = 1000.0
    weighted = plain * weights[:, None]
    positions = np.ascontiguousarray(points)
    heavy, heavy_cost = _collapse_cost(weighted, weighted[:1], False, u, v, positions, PLACEMENT_CONDITION_MAX)
    light, light_cost = _collapse_cost(plain, weighted, True, u, v, positions, PLACEMENT_CONDITION_MAX)
    free, free_cost = _collapse_cost(plain, plain[:1], False, u, v, positions, PLACEMENT_CONDITION_MAX)
    # order-only: the plain QEM position, priced by the weighted quadric
    np.testing.assert_array_equal(light, free)
    q = plain[u] * 1000.0 + plain[v]
    full = np.zeros((4, 4))
    for slot, (row, col) in enumerate(_UPPER):
        full[row, col] = full[col, row] = q[slot]
    x = np.append(free, 1.0)
    np.testing.assert_allclose(light_cost, x @ full @ x, rtol=1e-9)
    assert light_cost > free_cost
    # weighted placement moves the merged vertex toward the heavy vertex ...
    assert np.linalg.norm(heavy - points[u]) < 0.5 * np.linalg.norm(free - points[u])
    # ... which is what makes it cheaper under the weighted quadric
    assert heavy_cost < light_cost


def test_plain_placement_without_weights_is_plain_qem():
    points, faces = noisy_sphere(2)
    a = simplify(points, faces, target_faces=80)
    b = simplify(points, faces, target_faces=80, placement="plain")
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


# ----------------------------------------------------------------- the public function


def test_hits_target_and_stays_manifold_on_closed_mesh():
    points, faces = noisy_sphere(3)
    for target in (1000, 300, 100, 20):
        out_points, out_faces = simplify(points, faces, target_faces=target)
        assert len(out_faces) == target
        assert out_points.shape == (len(np.unique(out_faces)), 3)
        assert out_faces.min() == 0 and out_faces.max() == len(out_points) - 1
        assert_manifold(out_faces)
        assert euler_characteristic(out_faces) == 2
        assert boundary_loops(out_faces) == 0


def test_odd_target_on_closed_mesh_gives_one_less():
    points, faces = noisy_sphere(2)
    _, out_faces = simplify(points, faces, target_faces=101)
    assert len(out_faces) == 100


@pytest.mark.parametrize("holes", [(), ((3, 6, 3, 6),), ((2, 4, 2, 4), (8, 11, 9, 12), (12, 14, 2, 5))])
def test_open_mesh_keeps_boundary_loops_and_hits_odd_targets(holes):
    points, faces = grid(16, holes=holes)
    loops = boundary_loops(faces)
    assert loops == 1 + len(holes)
    chi = euler_characteristic(faces)
    for target in (201, 100, 37):
        _, out_faces = simplify(points, faces, target_faces=target)
        assert len(out_faces) == target
        assert_manifold(out_faces)
        assert boundary_loops(out_faces) == loops
        assert euler_characteristic(out_faces) == chi


def test_hemisphere_boundary_stays_on_the_equator():
    points, faces = hemisphere(3)
    _, boundary_before = undirected_edges(faces)
    rim = np.unique(undirected_edges(faces)[0][boundary_before == 1])
    rim_height = np.abs(points[rim, 2]).max()
    out_points, out_faces = simplify(points, faces, target_faces=150)
    edges, counts = undirected_edges(out_faces)
    out_rim = np.unique(edges[counts == 1])
    assert boundary_loops(out_faces) == 1
    assert_manifold(out_faces)
    # boundary planes keep the rim in its band around z = 0
    assert np.abs(out_points[out_rim, 2]).max() <= 2 * rim_height


@pytest.mark.parametrize("shape", ["torus", "sphere"])
def test_no_face_opposes_the_original_surface(shape):
    igl = pytest.importorskip("igl")
    if shape == "torus":
        mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=64, minor_sections=32)
        points, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    else:
        points, faces = noisy_sphere(4, 0.03)
    original_normals = face_normals(points, faces)
    out_points, out_faces = simplify(points, faces, target_faces=200)
    centroids = out_points[out_faces].mean(axis=1)
    _, nearest, _ = igl.point_mesh_squared_distance(centroids, points, faces)
    dots = np.einsum("ij,ij->i", face_normals(out_points, out_faces), original_normals[nearest])
    assert dots.min() > 0.0


def test_cow_to_1000_faces():
    points, faces = load_obj("cow.obj")
    # the cow has one pinch vertex (two fans touching); it is kept fixed, and nothing else
    # may become non-manifold
    pinch = non_fan_vertices(faces)
    assert len(pinch) == 1
    out_points, out_faces = simplify(points, faces, target_faces=1000)
    assert len(out_faces) == 1000
    _, counts = undirected_edges(out_faces)
    assert counts.max() <= 2
    out_pinch = non_fan_vertices(out_faces)
    np.testing.assert_array_equal(out_points[sorted(out_pinch)], points[sorted(pinch)])
    assert euler_characteristic(out_faces) == euler_characteristic(faces)


def test_bunny_ignores_unreferenced_vertices_and_keeps_its_holes():
    points, faces = load_obj("stanford-bunny.obj")
    assert len(points) - len(np.unique(faces)) == 1113
    loops = boundary_loops(faces)
    out_points, out_faces = simplify(points, faces, target_faces=1000)
    assert len(out_faces) == 1000
    assert len(out_points) == len(np.unique(out_faces))
    assert_manifold(out_faces)
    assert boundary_loops(out_faces) == loops
    assert euler_characteristic(out_faces) == euler_characteristic(faces)


def test_unreferenced_vertices_do_not_change_the_result():
    points, faces = noisy_sphere(2)
    extra = np.concatenate([np.full((3, 3), 50.0), points, np.full((2, 3), -7.0)])
    base = simplify(points, faces, target_faces=100)
    padded = simplify(extra, faces + 3, target_faces=100, weights=np.ones(len(extra)))
    np.testing.assert_array_equal(base[0], padded[0])
    np.testing.assert_array_equal(base[1], padded[1])


def test_output_vertices_are_in_input_order():
    points, faces = noisy_sphere(2)
    out_points, _ = simplify(points, faces, target_faces=300)
    # surviving vertices that did not move are found in the input, in increasing index order
    matches = [np.flatnonzero(np.all(points == p, axis=1)) for p in out_points]
    indices = [m[0] for m in matches if len(m)]
    assert indices == sorted(indices)


def test_weighted_region_keeps_more_vertices():
    points, faces = noisy_sphere(3)
    cap = points[:, 2] > 0.5
    weights = np.where(cap, 100.0, 1.0)
    plain_points, _ = simplify(points, faces, target_faces=200)
    weighted_points, weighted_faces = simplify(points, faces, target_faces=200, weights=weights)
    assert len(weighted_faces) == 200
    in_cap_plain = int((plain_points[:, 2] > 0.5).sum())
    in_cap_weighted = int((weighted_points[:, 2] > 0.5).sum())
    assert in_cap_weighted > 1.5 * in_cap_plain


def test_zero_weight_vertices_collapse_first():
    points, faces = noisy_sphere(3)
    zero = points[:, 0] > 0.3
    weights = np.where(zero, 0.0, 1.0)
    # remove fewer vertices than the zero-weight region holds: only those may go
    removed_allowed = int(zero.sum()) // 2
    out_points, _ = simplify(points, faces, target_faces=len(faces) - 2 * removed_allowed, weights=weights)
    # every weighted vertex is still there, up to the rounding of the 3x3 solve that
    # places a (zero, weighted) collapse at the weighted vertex, the minimum of its quadric
    distance, _ = cKDTree(out_points).query(points[~zero])
    assert distance.max() < 1e-9


def test_weights_of_ones_equal_no_weights():
    points, faces = noisy_sphere(2)
    a = simplify(points, faces, target_faces=80)
    b = simplify(points, faces, target_faces=80, weights=np.ones(len(points)))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_non_manifold_vertices_stay_fixed():
    points, faces = noisy_sphere(2)
    second_points = points + np.array([2.0, 0, 0])
    # the two spheres share vertex 0 of the first: a bowtie vertex
    second = faces + len(points)
    second_points[0] = points[0]
    all_points = np.concatenate([points, second_points])
    second[second == len(points)] = 0
    out_points, out_faces = simplify(all_points, np.concatenate([faces, second]), target_faces=200)
    assert len(out_faces) == 200
    assert np.any(np.all(out_points == points[0], axis=1))


def test_degenerate_faces_are_dropped_with_a_warning():
    points, faces = noisy_sphere(2)
    with pytest.warns(UserWarning, match="dropped 2 degenerate face"):
        _, out_faces = simplify(points, np.concatenate([faces, [[0, 0, 1], [3, 4, 3]]]), target_faces=100)
    assert len(out_faces) == 100


def test_unreachable_target_warns_with_the_reached_count():
    with pytest.warns(UserWarning, match="stopped at 4 faces, above target_faces=2"):
        _, out_faces = simplify(TETRA, TETRA_FACES, target_faces=2)
    assert len(out_faces) == 4


def test_target_equal_to_face_count_returns_the_mesh():
    points, faces = noisy_sphere(1)
    out_points, out_faces = simplify(points, faces, target_faces=len(faces))
    np.testing.assert_array_equal(out_points, points)
    np.testing.assert_array_equal(out_faces, faces)


# ----------------------------------------------------------------- saliency_weights (eq. 7)


def test_saliency_weights_eq7_by_hand():
    s = np.arange(10.0)  # 30th percentile with linear interpolation: 0.3 * 9 = 2.7
    np.testing.assert_array_equal(saliency_weights(s, mode="paper"), [0, 1, 2, 300, 400, 500, 600, 700, 800, 900])
    np.testing.assert_array_equal(
        saliency_weights([0.5, 0.1, 0.2, 0.4], lam=2.0, alpha_percentile=50, mode="paper"), [1.0, 0.1, 0.2, 0.8]
    )
    # alpha equal to a value: >= alpha is amplified
    np.testing.assert_array_equal(saliency_weights([1.0, 1.0, 3.0], lam=10, alpha_percentile=0, mode="paper"), [10, 10, 30])
    # a saliency of 0 everywhere weighs every quadric by 0: refused (test_meaningless_answers.py)
    with pytest.raises(ValueError, match="saliency is 0 at every vertex"):
        saliency_weights(np.zeros(4), mode="paper")


# ----------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"points": np.zeros((4, 2))}, ValueError, r"points must have shape \(n, 3\); got \(4, 2\)"),
        ({"faces": np.array([[0, 1, 7]])}, ValueError, r"faces index vertices in \[0, 4\)"),
        ({"faces": np.zeros((0, 3), int)}, ValueError, "at least one triangle"),
        ({"faces": np.array([[0, 1, 1]]), "target_faces": 1}, ValueError, "no triangle with three distinct"),
        ({"target_faces": 0}, ValueError, "target_faces must be an integer >= 1; got 0"),
        ({"target_faces": 2.5}, TypeError, "target_faces must be an integer"),
        ({"target_faces": 5}, ValueError, r"target_faces must be <= the number of faces \(4\); got 5"),
        ({"weights": np.ones(3)}, ValueError, r"weights must have shape \(4,\)"),
        ({"weights": np.array([1, np.nan, 1, 1])}, ValueError, "weights has 1 NaN"),
        ({"weights": np.array([1, -1.0, 1, 1])}, ValueError, "weights must be >= 0; got 1 negative"),
        ({"weights": ["a", "b", "c", "d"]}, TypeError, "weights must be an"),
        ({"placement": "moved"}, ValueError, "placement must be one of 'weighted', 'plain'; got 'moved'"),
        ({"hold": 1e-6}, ValueError, "hold applies to placement='plain' only; got placement='weighted'"),
        ({"hold": -1.0, "placement": "plain"}, ValueError, "hold must be >= 0; got -1"),
        ({"hold": "big", "placement": "plain"}, TypeError, "hold must be a finite number >= 0"),
        ({"hold": float("inf"), "placement": "plain"}, TypeError, "hold must be a finite number >= 0"),
        ({"max_normal_turn": 0}, ValueError, r"max_normal_turn must be in \(0, 90\] degrees .*; got 0"),
        ({"max_normal_turn": 90.5}, ValueError, r"max_normal_turn must be in \(0, 90\] degrees .*; got 90.5"),
        ({"max_normal_turn": -10.0}, ValueError, r"max_normal_turn must be in \(0, 90\]"),
        ({"max_normal_turn": float("nan")}, TypeError, "max_normal_turn must be a finite number of degrees"),
        ({"max_normal_turn": "37"}, TypeError, "max_normal_turn must be a finite number of degrees"),
        ({"max_normal_turn": True}, TypeError, "max_normal_turn must be a finite number of degrees"),
    ],
)
def test_simplify_errors(kwargs, error, match):
    arguments = {"points": TETRA, "faces": TETRA_FACES, "target_faces": 4}
    arguments.update(kwargs)
    points = arguments.pop("points")
    faces = arguments.pop("faces")
    with pytest.raises(error, match=match):
        simplify(points, faces, **arguments)


def test_simplify_needs_keywords():
    with pytest.raises(TypeError):
        simplify(TETRA, TETRA_FACES, 4)


def test_private_plane_weighting_is_checked():
    with pytest.raises(ValueError, match="plane_weighting must be one of"):
        _simplify(TETRA, TETRA_FACES, 4, None, plane_weighting="volume")


@pytest.mark.parametrize(
    "saliency, kwargs, error, match",
    [
        (np.ones((2, 2)), {}, ValueError, r"saliency must have shape \(n,\)"),
        (np.array([]), {}, ValueError, r"saliency must have shape \(n,\) with n >= 1"),
        (np.array([1.0, np.inf]), {}, ValueError, "saliency has 1 NaN or infinite"),
        (np.array([1.0, -2.0]), {}, ValueError, "saliency must be >= 0; got 1 negative"),
        (np.ones(3), {"lam": 0, "mode": "paper"}, ValueError, "lam must be a finite number > 0"),
        (np.ones(3), {"alpha_percentile": 101, "mode": "paper"}, ValueError, r"alpha_percentile must be in \[0, 100\]"),
        (np.ones(3), {"alpha_percentile": "30", "mode": "paper"}, TypeError, "alpha_percentile must be a number"),
        (["x"], {}, TypeError, "saliency must be an"),
    ],
)
def test_saliency_weights_errors(saliency, kwargs, error, match):
    with pytest.raises(error, match=match):
        saliency_weights(saliency, **kwargs)


# ----------------------------------------------------------------- saliency_weights(mode="normalized")


def test_saliency_weights_paper_mode_is_one_flag_away_and_bit_exact():
    rng = np.random.default_rng(3)
    s = np.where(rng.random(200) < 0.5, 0.0, rng.exponential(1e-5, 200))
    alpha = np.percentile(s, 30.0)
    expected = np.where(s >= alpha, 100.0 * s, s)
    np.testing.assert_array_equal(saliency_weights(s, mode="paper"), expected)
    np.testing.assert_array_equal(saliency_weights(s), saliency_weights(s, mode="rank"))  # the default


def test_saliency_weights_normalized_by_hand():
    # mean 1.5: S / mean = [0, 2/3, 4/3, 2]; its median 1.0 is alpha; >= alpha times 10; floor 1
    np.testing.assert_allclose(
        saliency_weights([0.0, 1.0, 2.0, 3.0], lam=10, alpha_percentile=50, mode="normalized"),
        [1.0, 1.0, 40.0 / 3.0, 20.0], rtol=1e-15,
    )  # fmt: skip
    np.testing.assert_allclose(
        saliency_weights([0.0, 1.0, 2.0, 3.0], lam=10, alpha_percentile=50, mode="normalized", floor=0.5),
        [0.5, 2.0 / 3.0, 40.0 / 3.0, 20.0], rtol=1e-15,
    )  # fmt: skip
    # all zero: every weight is the floor, i.e. plain QEM
    np.testing.assert_array_equal(saliency_weights(np.zeros(5), mode="normalized"), np.ones(5))


def test_saliency_weights_normalized_is_scale_free_and_never_zero():
    rng = np.random.default_rng(4)
    s = np.where(rng.random(500) < 0.55, 0.0, rng.exponential(1.0, 500))
    w = saliency_weights(s, mode="normalized")
    np.testing.assert_allclose(saliency_weights(1e-6 * s, mode="normalized"), w, rtol=1e-12)
    assert w.min() == 1.0
    assert (w[s == 0] == 1.0).all()
    # above alpha the weight is lam times the saliency in units of its mean
    salient = (s >= np.percentile(s, 30)) & (100.0 * s / s.mean() > 1.0)
    np.testing.assert_allclose(w[salient], 100.0 * s[salient] / s.mean(), rtol=1e-12)


def test_normalized_weights_keep_zero_saliency_regions_from_collapsing():
    points, faces = noisy_sphere(3)
    saliency = np.where(points[:, 0] > 0.0, 0.0, 1.0 + points[:, 1] ** 2)
    target = 200
    paper_points, _ = simplify(points, faces, target_faces=target, weights=saliency_weights(saliency, mode="paper"))
    normal_points, normal_faces = simplify(points, faces, target_faces=target,
                                           weights=saliency_weights(saliency, mode="normalized"))  # fmt: skip
    assert len(normal_faces) == target
    # eq. 7 leaves the zero half with almost no vertices; the floor keeps some there
    assert int((paper_points[:, 0] > 0.05).sum()) < int((normal_points[:, 0] > 0.05).sum())


# ----------------------------------------------------------------- saliency_weights(mode="rank")


def test_rank_weights_by_hand():
    s = [0.0, 0.0, 5.0, 1.0, 2.0]
    # ranks (share of the others strictly below): 0, 0, 1, 0.5, 0.75
    np.testing.assert_array_equal(saliency_weights(s, mode="rank", cap=5, start_percentile=50), [1, 1, 5, 1, 3])
    np.testing.assert_array_equal(saliency_weights(s, mode="rank", cap=3, start_percentile=0), [1, 1, 3, 2, 2.5])
    np.testing.assert_array_equal(saliency_weights([7.0], mode="rank"), [1.0])
    np.testing.assert_array_equal(saliency_weights(np.full(6, 0.3), mode="rank"), np.ones(6))


def test_rank_weights_are_bounded_and_depend_on_the_order_only():
    from cchsal.defaults import RANK_WEIGHT_CAP, RANK_WEIGHT_START

    rng = np.random.default_rng(0)
    s = rng.random(5000) ** 4
    s[:2000] = 0.0  # ties at zero, as CCH saliency has on flat parts
    w = saliency_weights(s, mode="rank")
    assert w.min() == 1.0 and w.max() == RANK_WEIGHT_CAP
    assert np.mean(w == 1.0) >= RANK_WEIGHT_START / 100 - 1e-3
    assert np.all(w[s == 0] == 1.0)
    # a monotone change of the saliency (units, a power, an outlier) changes nothing
    outlier = s.copy()
    outlier[np.argmax(s)] = 1e12
    for other in (1e-6 * s, np.sqrt(s), outlier):
        np.testing.assert_array_equal(saliency_weights(other, mode="rank"), w)
    # more salient never weighs less
    order = np.argsort(s, kind="stable")
    assert np.all(np.diff(w[order]) >= 0)


def test_rank_weights_cap_scales_with_the_reduction():
    from cchsal.defaults import RANK_FULL_REDUCTION
    from cchsal.simplification import rank_reduction

    s = np.arange(100.0)
    full = saliency_weights(s, mode="rank", cap=9, start_percentile=0)
    np.testing.assert_array_equal(saliency_weights(s, mode="rank", cap=9, start_percentile=0, reduction=1.0), full)
    np.testing.assert_array_equal(
        saliency_weights(s, mode="rank", cap=9, start_percentile=0, reduction=RANK_FULL_REDUCTION), full
    )
    half = saliency_weights(s, mode="rank", cap=9, start_percentile=0, reduction=RANK_FULL_REDUCTION / 2)
    np.testing.assert_allclose(half, 1 + (full - 1) / 2, rtol=1e-12)
    np.testing.assert_array_equal(saliency_weights(s, mode="rank", reduction=0.0), np.ones(100))
    assert rank_reduction(1000, 250) == 0.75
    with pytest.raises(ValueError, match=r"target_faces must be <= the number of faces \(10\); got 11"):
        rank_reduction(10, 11)


def test_rank_weights_of_constant_saliency_give_plain_qem():
    points, faces = noisy_sphere(2)
    a = simplify(points, faces, target_faces=80)
    b = simplify(points, faces, target_faces=80, weights=saliency_weights(np.zeros(len(points)), mode="rank"))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_rank_weights_keep_salient_detail_without_losing_the_rest():
    # the two goals on the shipped cow at 1000 faces, with the CLI's defaults
    # (rank weights, plain placement, the default hold): overall Metro mean within 1.15x
    # of plain QEM, error at the 10 % most salient vertices below 0.85x
    # (benchmarks/log/bench-simplify-detail.md)
    igl = pytest.importorskip("igl")
    from cchsal.distance import metro
    from cchsal.pipeline import saliency

    points, faces = load_obj("cow.obj")
    s = saliency(points, faces)
    top = np.argsort(s)[::-1][: len(s) // 10]

    def errors(result):
        m = metro(points, faces, *result, samples=50000, rng=0)
        d2, _, _ = igl.point_mesh_squared_distance(points[top], *result)
        return 0.5 * (m["mean_ab"] + m["mean_ba"]), np.sqrt(np.maximum(d2, 0)).mean()

    plain = errors(simplify(points, faces, target_faces=1000))
    from cchsal.simplification import rank_reduction

    from cchsal.defaults import QEM_PLACEMENT

    weights = saliency_weights(s, mode="rank", reduction=rank_reduction(len(faces), 1000))
    ranked = errors(simplify(points, faces, target_faces=1000, weights=weights, placement=QEM_PLACEMENT))
    assert ranked[0] < 1.15 * plain[0]
    assert ranked[1] < 0.85 * plain[1]


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"mode": "binary"}, ValueError, "mode must be one of 'paper', 'normalized', 'rank'; got 'binary'"),
        ({"mode": "rank", "cap": 0.5}, ValueError, "cap must be >= 1"),
        ({"mode": "rank", "cap": "2"}, TypeError, "cap must be a positive number"),
        ({"mode": "rank", "start_percentile": 100}, ValueError, r"start_percentile must be in \[0, 100\)"),
        ({"mode": "rank", "start_percentile": "80"}, TypeError, "start_percentile must be a number"),
        ({"mode": "rank", "lam": 10}, ValueError, "lam applies to eq. 7"),
        ({"mode": "rank", "floor": 1}, ValueError, "floor applies to eq. 7"),
        ({"mode": "normalized", "cap": 2}, ValueError, "cap applies to mode='rank' only"),
        ({"mode": "paper", "start_percentile": 50}, ValueError, "start_percentile applies to mode='rank' only"),
        ({"mode": "paper", "reduction": 0.5}, ValueError, "reduction applies to mode='rank' only"),
        ({"mode": "rank", "reduction": 1.5}, ValueError, r"reduction must be in \[0, 1\]"),
        ({"mode": "rank", "reduction": "all"}, TypeError, "reduction must be a number"),
        ({"mode": "normalized", "floor": 0}, ValueError, "floor must be a finite number > 0"),
        ({"mode": "normalized", "floor": "1"}, TypeError, "floor must be a positive number"),
        ({"mode": "paper", "floor": 1.0}, ValueError, "floor applies to mode='normalized' only"),
        ({"lam": 10}, ValueError, "lam applies to eq. 7"),  # the default mode is "rank"
    ],
)
def test_saliency_weights_mode_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        saliency_weights(np.ones(3), **kwargs)

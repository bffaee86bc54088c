"""Readers and writers against independent truth: libigl, pymeshlab, trimesh, laspy,
PLY bytes packed by hand with ``struct``, and hand-written OBJ/OFF/XYZ texts."""

import os
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

import cchsal.data
import cchsal.io as cio
from cchsal.errors import InputError
from cchsal.io import (
    Surface,
    jet,
    mesh_problems,
    read,
    read_points_mmap,
    write,
    write_las,
    write_ply,
    write_scalar,
)


# A tetrahedron with outward-facing triangles, plus one vertex no face uses. Coordinates
# are exact in float32 so that STL (float32) round trips compare exactly.
TETRA_POINTS = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2.5, 2.5, 2.5]])
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


# ----------------------------------------------------------------------------------------
# helpers written independently of cchsal.io

_STRUCT = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I", "float": "f", "double": "d"}


def make_ply(fmt, vertex, faces=None, *, face_element="face", list_name="vertex_indices",
             count_type="uchar", index_type="int", header_extra=""):
    """PLY bytes packed row by row with struct (or printed for ASCII).

    ``vertex`` maps property name -> (ply type, (n,) values); ``faces`` is a list of index lists.
    """
    names = list(vertex)
    n = len(vertex[names[0]][1])
    lines = ["ply", f"format {fmt} 1.0", "comment made by test_io", f"element vertex {n}"]
    lines += [f"property {vertex[name][0]} {name}" for name in names]
    if faces is not None:
        lines += [f"element {face_element} {len(faces)}", f"property list {count_type} {index_type} {list_name}"]
    lines.append(header_extra + "end_header") if header_extra else lines.append("end_header")
    header = ("\n".join(lines) + "\n").encode("ascii")
    if fmt == "ascii":
        rows = [" ".join(repr(vertex[name][1][i].item()) for name in names) for i in range(n)]
        rows += [" ".join(map(str, [len(f), *f])) for f in faces or []]
        return header + ("\n".join(rows) + "\n").encode("ascii")
    order = "<" if fmt == "binary_little_endian" else ">"
    body = b""
    for i in range(n):
        for name in names:
            body += struct.pack(order + _STRUCT[vertex[name][0]], vertex[name][1][i])
    for f in faces or []:
        body += struct.pack(order + _STRUCT[count_type], len(f))
        body += struct.pack(order + _STRUCT[index_type] * len(f), *f)
    return header + body


def xyz_vertex(points, **extra):
    vertex = {c: ("float", points[:, k]) for k, c in enumerate("xyz")}
    vertex.update(extra)
    return vertex


def write_bytes(path, data):
    Path(path).write_bytes(data)
    return str(path)


def write_text(path, text):
    Path(path).write_text(text)
    return str(path)


def fan(polygons):
    """Fan triangulation, written out as a loop."""
    triangles = []
    for polygon in polygons:
        for k in range(1, len(polygon) - 1):
            triangles.append([polygon[0], polygon[k], polygon[k + 1]])
    return np.array(triangles)


# ----------------------------------------------------------------------------------------
# the shipped models


@pytest.mark.parametrize(
    "name, n_vertices, n_faces",
    [("stanford-bunny.obj", 35947, 69451), ("cow.obj", 2903, 5804), ("horse.ply", 48485, 96966)],
)
def test_shipped_models_match_libigl(name, n_vertices, n_faces):
    igl = pytest.importorskip("igl")
    surface = read(cchsal.data.path(name))
    assert surface.points.shape == (n_vertices, 3) and surface.faces.shape == (n_faces, 3)
    assert surface.points.dtype == np.float64 and surface.faces.dtype == np.int64
    vertices, faces = igl.read_triangle_mesh(str(cchsal.data.path(name)))
    np.testing.assert_array_equal(surface.points, vertices)
    np.testing.assert_array_equal(surface.faces, faces)
    assert surface.is_mesh and surface.path == str(cchsal.data.path(name))


def test_bunny_keeps_the_vertices_trimesh_drops():
    trimesh = pytest.importorskip("trimesh")
    surface = read(cchsal.data.path("stanford-bunny.obj"))
    dropped = trimesh.load(cchsal.data.path("stanford-bunny.obj"), process=False)
    assert len(dropped.vertices) == 34834
    assert mesh_problems(surface.points, surface.faces)["unreferenced_vertices"] == 35947 - 34834


def test_horse_normals_match_the_raw_bytes():
    surface = read(cchsal.data.path("horse.ply"))
    data = cchsal.data.path("horse.ply").read_bytes()
    start = data.index(b"end_header\n") + len(b"end_header\n")
    raw = np.frombuffer(data, dtype="<f4", count=48485 * 6, offset=start).reshape(-1, 6)
    np.testing.assert_array_equal(surface.points, raw[:, :3])
    np.testing.assert_array_equal(surface.attributes["normals"], raw[:, 3:])


# ----------------------------------------------------------------------------------------
# OBJ


def test_obj_index_forms_negative_indices_and_polygons(tmp_path):
    text = """# a comment
mtllib none.mtl
v 0 0 0
v 1 0 0
  v 1 1 0   # indented, with a trailing comment
v 0 1 0
vt 0 0
vt 1 0
vn 0 0 1
g part
f 1/1/1 2/2/1 3/1/1
f 1//1 3//1 4//1
f -4/1 -3/2 -1/1
f 1 2 3 4
v 5 5 5
v 6 5 5
v 5 6 5
f -3 -2 -1
"""
    surface = read(write_text(tmp_path / "forms.obj", text))
    np.testing.assert_array_equal(
        surface.points, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 5]]
    )
    expected = [[0, 1, 2], [0, 2, 3], [0, 1, 3], [0, 1, 2], [0, 2, 3], [4, 5, 6]]
    np.testing.assert_array_equal(surface.faces, expected)


def test_obj_is_not_split_at_texture_seams(tmp_path):
    # Vertex 2 and 3 carry two texture coordinates each: trimesh splits them, we do not.
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nvt 0.5 0.5\n"
    text += "f 1/1 2/2 3/3\nf 2/5 4/4 3/5\n"
    surface = read(write_text(tmp_path / "seams.obj", text))
    assert surface.points.shape == (4, 3)
    np.testing.assert_array_equal(surface.faces, [[0, 1, 2], [1, 3, 2]])


def test_obj_vertex_colors_and_point_cloud(tmp_path):
    text = "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\n"
    surface = read(write_text(tmp_path / "colored.obj", text))
    assert surface.faces is None and not surface.is_mesh
    np.testing.assert_array_equal(surface.attributes["colors"], np.eye(3))


def test_obj_mixed_vertex_widths(tmp_path):
    surface = read(write_text(tmp_path / "mixed.obj", "v 0 0 0\nv 1 0 0 1.0\nv 0 1 0 0.2 0.3 0.4\nf 1 2 3\n"))
    np.testing.assert_array_equal(surface.points, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


# ----------------------------------------------------------------------------------------
# PLY


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_encodings_give_the_same_surface(tmp_path, fmt):
    polygons = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3, 4]]  # a quad, fanned
    confidence = np.array([0.5, 1.0, 0.25, 2.0, 0.0], dtype=np.float32)
    vertex = xyz_vertex(TETRA_POINTS, confidence=("float", confidence), flags=("short", np.array([1, -2, 3, 4, 5])))
    path = write_bytes(tmp_path / f"{fmt}.ply", make_ply(fmt, vertex, polygons))
    surface = read(path)
    np.testing.assert_array_equal(surface.points, TETRA_POINTS)
    np.testing.assert_array_equal(surface.faces, fan(polygons))
    np.testing.assert_array_equal(surface.attributes["confidence"], confidence)
    np.testing.assert_array_equal(surface.attributes["flags"], [1, -2, 3, 4, 5])
    assert surface.attributes["confidence"].dtype == np.float32
    assert surface.attributes["confidence"].dtype.isnative and surface.attributes["flags"].dtype == np.int16


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
def test_ply_agrees_with_pymeshlab_and_trimesh(tmp_path, fmt):
    pymeshlab = pytest.importorskip("pymeshlab")
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(3)
    points = rng.normal(size=(30, 3))
    faces = [list(rng.choice(30, 3, replace=False)) for _ in range(20)]
    path = write_bytes(tmp_path / "m.ply", make_ply(fmt, xyz_vertex(points), faces))
    surface = read(path)
    mesh_set = pymeshlab.MeshSet()
    mesh_set.load_new_mesh(path)
    np.testing.assert_array_equal(surface.points, mesh_set.current_mesh().vertex_matrix())
    np.testing.assert_array_equal(surface.faces, mesh_set.current_mesh().face_matrix())
    # Doubles checked against trimesh: pymeshlab 2025.7 misreads big-endian doubles
    # (it returns values like 1e-202 for 2.04), so it cannot be the reference there.
    doubles = {c: ("double", points[:, k]) for k, c in enumerate("xyz")}
    path = write_bytes(tmp_path / "d.ply", make_ply(fmt, doubles, faces))
    np.testing.assert_array_equal(read(path).points, points)
    np.testing.assert_array_equal(read(path).points, trimesh.load(path, process=False).vertices)


@pytest.mark.parametrize("fmt", ["ascii", "binary_big_endian"])
def test_ply_mixed_polygon_lengths_and_vertex_index_name(tmp_path, fmt):
    points = np.arange(21, dtype=float).reshape(7, 3)
    polygons = [[0, 1, 2], [0, 2, 3, 4], [1, 2, 3, 4, 5, 6], [6, 5, 4]]
    data = make_ply(fmt, xyz_vertex(points), polygons, list_name="vertex_index", count_type="int", index_type="uint")
    surface = read(write_bytes(tmp_path / "mixed.ply", data))
    np.testing.assert_array_equal(surface.faces, fan(polygons))


def strip_ply(fmt, points, strips):
    return make_ply(fmt, xyz_vertex(points), strips, face_element="tristrips", count_type="int", index_type="int")


# A 2 x 4 grid in the plane z = 0, strip zig-zagging along it:
#   0 - 1 - 2 - 3        top row,    y = 1
#   4 - 5 - 6 - 7        bottom row, y = 0
GRID = np.array([[x, y, 0.0] for y in (1.0, 0.0) for x in range(4)])
STRIP = [4, 0, 5, 1, 6, 2, 7, 3]
# Triangle i is (s[i], s[i+1], s[i+2]), first two swapped when i is odd; written out by hand.
STRIP_TRIANGLES = [[4, 0, 5], [5, 0, 1], [5, 1, 6], [6, 1, 2], [6, 2, 7], [7, 2, 3]]


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
def test_tristrips_equal_the_triangle_list(tmp_path, fmt):
    strips = read(write_bytes(tmp_path / "strip.ply", strip_ply(fmt, GRID, [STRIP])))
    listed = read(write_bytes(tmp_path / "list.ply", make_ply(fmt, xyz_vertex(GRID), STRIP_TRIANGLES)))
    np.testing.assert_array_equal(strips.faces, listed.faces)
    # Alternating winding done right: every triangle of the planar strip faces +z.
    a, b, c = (GRID[strips.faces[:, k]] for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] < 0) or np.all(np.cross(b - a, c - a)[:, 2] > 0)


def test_tristrip_restarts_and_stitching(tmp_path):
    # Two runs split by -1 (the parity restarts), and two strips in separate rows.
    runs = [[4, 0, 5, 1, -1, 5, 1, 6, 2], [6, 2, 7, 3]]
    surface = read(write_bytes(tmp_path / "runs.ply", strip_ply("binary_little_endian", GRID, runs)))
    np.testing.assert_array_equal(surface.faces, STRIP_TRIANGLES)
    # A repeated index joins strips by zero-area triangles; they are stitching and dropped.
    stitched = [[4, 0, 5, 1, 1, 5, 5, 1, 6, 2]]
    surface = read(write_bytes(tmp_path / "stitched.ply", strip_ply("ascii", GRID, stitched)))
    # The parity runs on through the dropped triangles, so the winding stays that of the first.
    np.testing.assert_array_equal(surface.faces, [[4, 0, 5], [5, 0, 1], [5, 1, 6], [6, 1, 2]])


def test_tristrips_agree_with_pymeshlab(tmp_path):
    pymeshlab = pytest.importorskip("pymeshlab")
    strips = [[4, 0, 5, 1, -1, 1, 5, 2, 6, 3, 7]]
    path = write_bytes(tmp_path / "strip.ply", strip_ply("binary_little_endian", GRID, strips))
    mesh_set = pymeshlab.MeshSet()
    mesh_set.load_new_mesh(path)
    np.testing.assert_array_equal(read(path).faces, mesh_set.current_mesh().face_matrix())


def test_vertex_only_ply_is_a_point_cloud_with_colors(tmp_path):
    points = np.random.default_rng(0).normal(size=(12, 3)).astype(np.float32)
    red, green, blue = (np.arange(12, dtype=np.uint8) * k for k in (1, 2, 3))
    vertex = xyz_vertex(points, red=("uchar", red), green=("uchar", green), blue=("uchar", blue))
    surface = read(write_bytes(tmp_path / "cloud.ply", make_ply("binary_little_endian", vertex)))
    assert surface.faces is None and not surface.is_mesh
    np.testing.assert_array_equal(surface.points, points)
    np.testing.assert_array_equal(surface.attributes["colors"], np.column_stack([red, green, blue]))


def test_ply_with_trailing_elements_and_crlf_header(tmp_path):
    data = make_ply("binary_little_endian", xyz_vertex(TETRA_POINTS), TETRA_FACES.tolist())
    header, body = data.split(b"end_header\n")
    edges = b"element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n"
    data = header.replace(b"\n", b"\r\n") + edges
    data += body + struct.pack("<ii", 0, 1)
    surface = read(write_bytes(tmp_path / "edges.ply", data))
    np.testing.assert_array_equal(surface.faces, TETRA_FACES)


# ----------------------------------------------------------------------------------------
# OFF, STL


def test_off_agrees_with_libigl(tmp_path):
    igl = pytest.importorskip("igl")
    text = "OFF\n# comment\n5 4 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in TETRA_POINTS)
    text += "".join(f"3 {a} {b} {c}\n" for a, b, c in TETRA_FACES)
    path = write_text(tmp_path / "tetra.off", text)
    surface = read(path)
    vertices, faces = igl.read_triangle_mesh(path)
    np.testing.assert_array_equal(surface.points, vertices)
    np.testing.assert_array_equal(surface.faces, faces)
    np.testing.assert_array_equal(surface.faces, TETRA_FACES)


def test_off_counts_on_the_keyword_line_colors_and_polygons(tmp_path):
    text = "COFF 4 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n0 1 0 9 9 9 255\n4 0 1 2 3 7 7 7\n"
    surface = read(write_text(tmp_path / "quad.off", text))
    np.testing.assert_array_equal(surface.faces, fan([[0, 1, 2, 3]]))
    expected = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]]
    np.testing.assert_array_equal(surface.attributes["colors"][:, :3], expected)


@pytest.mark.parametrize("file_type", ["stl", "stl_ascii"])
def test_stl_corners_are_merged_in_order_of_appearance(tmp_path, file_type):
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.Trimesh(TETRA_POINTS[:4], TETRA_FACES, process=False)
    path = tmp_path / "tetra.stl"
    exported = mesh.export(file_type=file_type)
    path.write_bytes(exported if isinstance(exported, bytes) else exported.encode())
    surface = read(path)
    assert surface.points.shape == (4, 3)  # 12 corners merged into 4 vertices
    np.testing.assert_array_equal(surface.points[surface.faces], TETRA_POINTS[TETRA_FACES])
    # First appearance: the first facet (0, 2, 1) brings vertices 0, 2, 1, the second 3.
    np.testing.assert_array_equal(surface.points, TETRA_POINTS[[0, 2, 1, 3]])
    np.testing.assert_array_equal(surface.faces[0], [0, 1, 2])


# ----------------------------------------------------------------------------------------
# text columns, NPY


def test_xyz_whitespace_and_tabs(tmp_path):
    path = write_text(tmp_path / "c.xyz", "# scanner output\n0 0 0\n1\t2\t3\n\n  4 5 6  \n")
    surface = read(path)
    np.testing.assert_array_equal(surface.points, [[0, 0, 0], [1, 2, 3], [4, 5, 6]])
    assert surface.faces is None and surface.attributes == {}


def test_csv_header_names_extra_columns(tmp_path):
    path = write_text(tmp_path / "c.csv", "X,Y,Z,Intensity\n0,0,0,10\n1.5,2,3,20\n")
    surface = read(path)
    np.testing.assert_array_equal(surface.points, [[0, 0, 0], [1.5, 2, 3]])
    np.testing.assert_array_equal(surface.attributes["intensity"], [10, 20])


def test_pts_count_line_and_extra_columns(tmp_path):
    rows = np.random.default_rng(1).integers(-100, 100, size=(6, 7))
    text = "6\n" + "".join(" ".join(map(str, row)) + "\n" for row in rows)
    surface = read(write_text(tmp_path / "scan.pts", text))
    np.testing.assert_array_equal(surface.points, rows[:, :3])
    np.testing.assert_array_equal(surface.attributes["extra_columns"], rows[:, 3:])


def test_txt_semicolons(tmp_path):
    surface = read(write_text(tmp_path / "c.txt", "1;2;3\n4;5;6\n"))
    np.testing.assert_array_equal(surface.points, [[1, 2, 3], [4, 5, 6]])


@pytest.mark.parametrize("columns, dtype", [(3, np.float32), (5, np.float64), (4, np.int32)])
def test_npy(tmp_path, columns, dtype):
    array = np.random.default_rng(2).normal(size=(9, columns)).astype(dtype)
    np.save(tmp_path / "p.npy", array)
    surface = read(tmp_path / "p.npy")
    np.testing.assert_array_equal(surface.points, array[:, :3].astype(np.float64))
    if columns > 3:
        np.testing.assert_array_equal(surface.attributes["extra_columns"], array[:, 3:])


def test_kind_points_and_mesh(tmp_path):
    assert read(cchsal.data.path("cow.obj"), kind="points").faces is None
    assert read(cchsal.data.path("cow.obj"), kind="mesh").is_mesh
    with pytest.raises(InputError, match=r"c\.xyz: the file holds no faces, but a mesh is needed"):
        read(write_text(tmp_path / "c.xyz", "0 0 0\n1 1 1\n"), kind="mesh")
    with pytest.raises(ValueError, match="kind must be one of"):
        read(cchsal.data.path("cow.obj"), kind="cloud")


# ----------------------------------------------------------------------------------------
# LAS / LAZ


def make_las(n=200, seed=0):
    laspy = pytest.importorskip("laspy")
    rng = np.random.default_rng(seed)
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = [0.001, 0.001, 0.001]
    header.offsets = [500000.0, 4000000.0, 100.0]
    las = laspy.LasData(header)
    las.x = 500000 + rng.uniform(0, 50, n)
    las.y = 4000000 + rng.uniform(0, 50, n)
    las.z = 100 + rng.uniform(0, 5, n)
    las.intensity = rng.integers(0, 65535, n).astype(np.uint16)
    las.classification = rng.integers(0, 10, n).astype(np.uint8)
    las.return_number = rng.integers(1, 4, n).astype(np.uint8)
    las.gps_time = rng.uniform(0, 1e5, n)
    las.red, las.green, las.blue = (rng.integers(0, 65535, n).astype(np.uint16) for _ in range(3))
    las.header.vlrs.append(laspy.VLR(user_id="cchsal-test", record_id=42, description="kept", record_data=b"abc"))
    return las


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_round_trip_keeps_every_point_and_attribute(tmp_path, suffix):
    laspy = pytest.importorskip("laspy")
    if suffix == ".laz":
        pytest.importorskip("lazrs")
    original = make_las()
    source = tmp_path / f"in{suffix}"
    original.write(str(source))
    expected = laspy.read(str(source))

    surface = read(source)
    np.testing.assert_array_equal(surface.points, np.column_stack([expected.x, expected.y, expected.z]))
    for name in expected.point_format.dimension_names:
        if name not in ("X", "Y", "Z"):
            np.testing.assert_array_equal(surface.attributes[name], np.asarray(expected[name]), err_msg=name)

    saliency = np.random.default_rng(5).uniform(size=len(surface.points))
    out = tmp_path / f"out{suffix}"
    write(out, surface, quality=saliency)
    written = laspy.read(str(out))
    assert written.header.point_format.id == expected.header.point_format.id
    assert written.header.version == expected.header.version
    np.testing.assert_array_equal(written.header.scales, expected.header.scales)
    np.testing.assert_array_equal(written.header.offsets, expected.header.offsets)
    assert written.header.are_points_compressed == (suffix == ".laz")
    kept = [vlr for vlr in written.header.vlrs if vlr.user_id == "cchsal-test"]
    assert len(kept) == 1 and kept[0].record_id == 42 and kept[0].record_data == b"abc"
    for name in expected.point_format.dimension_names:
        np.testing.assert_array_equal(np.asarray(written[name]), np.asarray(expected[name]), err_msg=name)
    np.testing.assert_array_equal(written["saliency"], saliency.astype(np.float32))

    # Writing again over a file that already has the dimension overwrites it.
    again = read(out)
    write(tmp_path / f"again{suffix}", again, quality=1 - saliency)
    rewritten = laspy.read(str(tmp_path / f"again{suffix}"))
    np.testing.assert_array_equal(rewritten["saliency"], (1 - saliency).astype(np.float32))


def test_write_las_without_template_is_within_half_a_scale_step(tmp_path):
    laspy = pytest.importorskip("laspy")
    points = np.random.default_rng(4).uniform(-3, 7, size=(100, 3)) + [1e5, 0, 0]
    values = np.linspace(0, 1, 100)
    write_las(tmp_path / "p.las", points, extra={"saliency": values, "curvature": values**2})
    las = laspy.read(str(tmp_path / "p.las"))
    scale = np.asarray(las.header.scales)
    assert np.all(np.abs(np.column_stack([las.x, las.y, las.z]) - points) <= scale / 2 * (1 + 1e-6))
    np.testing.assert_array_equal(las["saliency"], values.astype(np.float32))
    np.testing.assert_array_equal(las["curvature"], (values**2).astype(np.float32))
    assert las.header.version == "1.4"


def test_write_las_rejects_a_template_of_another_size(tmp_path):
    pytest.importorskip("laspy")
    with pytest.raises(ValueError, match="template holds 200 points but points has 3"):
        write_las(tmp_path / "p.las", np.zeros((3, 3)), template=make_las())


# ----------------------------------------------------------------------------------------
# writing PLY, read back by three readers


@pytest.mark.parametrize("binary", [True, False])
def test_write_ply_round_trip_ours_trimesh_pymeshlab(tmp_path, binary):
    trimesh = pytest.importorskip("trimesh")
    pymeshlab = pytest.importorskip("pymeshlab")
    rng = np.random.default_rng(7)
    points = rng.normal(size=(40, 3))
    faces = np.array([rng.choice(39, 3, replace=False) for _ in range(30)])  # vertex 39 unreferenced
    quality = rng.normal(size=40)
    normals = points / np.linalg.norm(points, axis=1)[:, None]
    path = str(tmp_path / "q.ply")
    write_ply(path, points, faces, quality=quality, attributes={"normals": normals}, binary=binary)
    quality32 = quality.astype(np.float32)
    colors = np.round(jet((quality - quality.min()) / np.ptp(quality)) * 255).astype(np.uint8)

    ours = read(path)
    np.testing.assert_array_equal(ours.points, points)
    np.testing.assert_array_equal(ours.faces, faces)
    np.testing.assert_array_equal(ours.attributes["quality"], quality32)
    np.testing.assert_array_equal(ours.attributes["colors"], colors)
    np.testing.assert_array_equal(ours.attributes["normals"], normals)

    mesh = trimesh.load(path, process=False)
    vertex_data = mesh.metadata["_ply_raw"]["vertex"]["data"]
    # trimesh keeps the raw PLY columns here; its ASCII reader gives them shape (n, 1).
    np.testing.assert_array_equal(np.column_stack([np.ravel(vertex_data[c]) for c in "xyz"]), points)
    np.testing.assert_array_equal(np.ravel(vertex_data["quality"]), quality32)
    np.testing.assert_array_equal(mesh.faces, faces)

    mesh_set = pymeshlab.MeshSet()
    mesh_set.load_new_mesh(path)
    loaded = mesh_set.current_mesh()
    np.testing.assert_array_equal(loaded.vertex_matrix(), points)
    np.testing.assert_array_equal(loaded.face_matrix(), faces)
    np.testing.assert_array_equal(loaded.vertex_scalar_array().astype(np.float32), quality32)
    np.testing.assert_allclose(loaded.vertex_color_matrix()[:, :3], colors / 255.0, atol=1e-6)


def test_jet_matches_matplotlib():
    matplotlib = pytest.importorskip("matplotlib")
    t = np.linspace(0, 1, 1001)
    reference = matplotlib.colormaps["jet"](t)[:, :3]
    # matplotlib samples its segments into a 256-entry table; the steepest channel
    # slope is 1 / 0.23, so the table differs from the exact segments by up to ~0.017.
    np.testing.assert_allclose(jet(t), reference, atol=0.02)
    np.testing.assert_allclose(jet([0.0, 1.0]), [[0, 0, 0.5], [0.5, 0, 0]])


def test_write_ply_colormap_options(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    points = np.random.default_rng(0).normal(size=(5, 3))
    quality = np.array([0.0, 1, 2, 3, 4])
    write_ply(tmp_path / "v.ply", points, quality=quality, cmap="viridis")
    expected = np.round(matplotlib.colormaps["viridis"](quality / 4)[:, :3] * 255).astype(np.uint8)
    np.testing.assert_array_equal(read(tmp_path / "v.ply").attributes["colors"], expected)
    write_ply(tmp_path / "n.ply", points, quality=quality, cmap=None)
    assert "colors" not in read(tmp_path / "n.ply").attributes
    write_ply(tmp_path / "c.ply", points, quality=np.full(5, 2.0))  # constant: the low end of jet
    np.testing.assert_array_equal(read(tmp_path / "c.ply").attributes["colors"], [[0, 0, 128]] * 5)
    with pytest.raises(ValueError, match="cmap must be 'jet', a matplotlib colormap name or a callable"):
        write_ply(tmp_path / "x.ply", points, quality=quality, cmap="no-such-map")


def test_write_ply_attribute_problems(tmp_path):
    points = np.zeros((3, 3))
    with pytest.raises(ValueError, match="PLY vertex properties would repeat quality"):
        write_ply(tmp_path / "a.ply", points, quality=np.zeros(3), attributes={"quality": np.zeros(3)})
    with pytest.raises(ValueError, match=r"attribute 'w' must have shape \(3,\) or \(3, c\); got \(2,\)"):
        write_ply(tmp_path / "a.ply", points, attributes={"w": np.zeros(2)})
    with pytest.raises(ValueError, match="faces index vertices in"):
        write_ply(tmp_path / "a.ply", points, [[0, 1, 3]])
    assert not (tmp_path / "a.ply").exists()


def test_write_dispatch_round_trips(tmp_path):
    rng = np.random.default_rng(8)
    points = rng.normal(size=(25, 3))
    quality = rng.uniform(size=25)
    surface = Surface(TETRA_POINTS, TETRA_FACES, {"normals": np.ones((5, 3))})
    for suffix in (".npy", ".csv", ".xyz", ".txt", ".pts"):
        write(tmp_path / f"p{suffix}", points, quality=quality)
        back = read(tmp_path / f"p{suffix}")
        np.testing.assert_array_equal(back.points, points)
        values = back.attributes["saliency"] if suffix == ".csv" else back.attributes["extra_columns"][:, 0]
        np.testing.assert_array_equal(values, quality)
    write(tmp_path / "plain.xyz", points)
    assert read(tmp_path / "plain.xyz").attributes == {}
    write(tmp_path / "s.ply", surface, quality=np.arange(5.0))
    back = read(tmp_path / "s.ply")
    np.testing.assert_array_equal(back.faces, TETRA_FACES)
    np.testing.assert_array_equal(back.attributes["normals"], np.ones((5, 3)))
    np.testing.assert_array_equal(back.attributes["quality"], np.arange(5.0))
    # Writing the result again replaces the old quality and colors instead of colliding.
    write(tmp_path / "s2.ply", back, quality=np.arange(5.0)[::-1].copy())
    np.testing.assert_array_equal(read(tmp_path / "s2.ply").attributes["quality"], np.arange(5.0)[::-1])
    with pytest.raises(InputError, match=r"p\.vtk: unsupported extension '\.vtk' for writing"):
        write(tmp_path / "p.vtk", points)
    with pytest.raises(ValueError, match="name must be a CSV header without commas"):
        write(tmp_path / "p.csv", points, quality=quality, name="a,b")
    assert not (tmp_path / "p.vtk").exists()


def test_write_scalar(tmp_path):
    values = np.random.default_rng(9).normal(size=17)
    write_scalar(tmp_path / "s.npy", values)
    np.testing.assert_array_equal(np.load(tmp_path / "s.npy"), values)
    write_scalar(tmp_path / "s.csv", values, name="cch")
    lines = (tmp_path / "s.csv").read_text().splitlines()
    assert lines[0] == "cch" and len(lines) == 18
    np.testing.assert_array_equal(np.array(lines[1:], dtype=float), values)
    with pytest.raises(InputError, match=r"s\.txt: unsupported extension '\.txt' for per-point values"):
        write_scalar(tmp_path / "s.txt", values)
    with pytest.raises(ValueError, match=r"values must have shape \(n,\)"):
        write_scalar(tmp_path / "s.npy", np.zeros((3, 2)))
    with pytest.raises(ValueError, match="values has 1 NaN or infinite value"):
        write_scalar(tmp_path / "s.npy", [1.0, np.nan])


# ----------------------------------------------------------------------------------------
# atomic writes


def failing_body(handle, *args, **kwargs):
    handle.write(b"half a body")
    raise RuntimeError("disk on fire")


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    monkeypatch.setattr(cio.ply, "_ply_body", failing_body)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_ply(tmp_path / "out.ply", TETRA_POINTS, TETRA_FACES, quality=np.arange(5.0))
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_existing_target(tmp_path, monkeypatch):
    target = tmp_path / "out.ply"
    write_ply(target, TETRA_POINTS, TETRA_FACES)
    before = target.read_bytes()
    monkeypatch.setattr(cio.ply, "_ply_body", failing_body)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write(target, TETRA_POINTS, TETRA_FACES, quality=np.arange(5.0))
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.ply"]


def test_failed_numpy_write_keeps_the_existing_target(tmp_path, monkeypatch):
    target = tmp_path / "s.npy"
    write_scalar(target, np.arange(3.0))

    def broken_save(handle, values):
        handle.write(b"\x93NUMPY partial")
        raise OSError("no space left on device")

    monkeypatch.setattr(np, "save", broken_save)
    with pytest.raises(OSError, match="no space left"):
        write_scalar(target, np.arange(5.0))
    monkeypatch.undo()
    np.testing.assert_array_equal(np.load(target), np.arange(3.0))
    assert [p.name for p in tmp_path.iterdir()] == ["s.npy"]


def test_written_files_get_the_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    write_ply(tmp_path / "p.ply", TETRA_POINTS)
    assert (tmp_path / "p.ply").stat().st_mode & 0o777 == 0o666 & ~umask


def test_write_into_a_missing_directory(tmp_path):
    with pytest.raises(InputError, match="cannot write: the directory .* does not exist"):
        write_ply(tmp_path / "nope" / "p.ply", TETRA_POINTS)
    with pytest.raises(InputError, match="is a directory; give a file name"):
        write_ply(tmp_path, TETRA_POINTS)


# ----------------------------------------------------------------------------------------
# mesh_problems against a loop over faces


def problems_by_loop(points, faces):
    degenerate = duplicate = 0
    seen = set()
    edge_faces = {}
    for face in faces:
        a, b, c = (points[i] for i in face)
        cross = np.cross(b - a, c - a)
        longest = max(np.dot(b - a, b - a), np.dot(c - b, c - b), np.dot(a - c, a - c))
        repeated = len(set(face)) < 3
        degenerate += repeated or np.linalg.norm(cross) <= 1e-12 * longest
        key = tuple(sorted(face))
        duplicate += key in seen
        seen.add(key)
        if not repeated:
            for u, v in ((face[0], face[1]), (face[1], face[2]), (face[2], face[0])):
                edge = (min(u, v), max(u, v))
                edge_faces[edge] = edge_faces.get(edge, 0) + 1
    used = {i for face in faces for i in face}
    return {
        "degenerate_faces": int(degenerate),
        "duplicate_faces": duplicate,
        "non_manifold_edges": sum(count > 2 for count in edge_faces.values()),
        "unreferenced_vertices": len(points) - len(used),
        "coincident_vertices": len(points) - len({tuple(p) for p in points}),
    }


def test_mesh_problems_hand_built():
    points = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0], [0, -1, 0], [9, 9, 9]])
    faces = np.array([
        [0, 1, 2], [0, 3, 1], [1, 0, 5],  # edge (0, 1) in three faces: non-manifold
        [2, 1, 0],  # duplicate of the first (same vertices, other order)
        [0, 0, 3],  # repeated index
        [0, 1, 4],  # collinear: zero area (also a fourth face on edge (0, 1))
    ])  # fmt: skip
    result = mesh_problems(points, faces)
    assert result == {
        "degenerate_faces": 2, "duplicate_faces": 1, "non_manifold_edges": 1, "unreferenced_vertices": 1,
        "coincident_vertices": 0,
    }  # fmt: skip
    assert result == problems_by_loop(points, faces)
    assert mesh_problems(TETRA_POINTS, TETRA_FACES) == {
        "degenerate_faces": 0, "duplicate_faces": 0, "non_manifold_edges": 0, "unreferenced_vertices": 1,
        "coincident_vertices": 0,
    }  # fmt: skip


def test_mesh_problems_counts_an_unwelded_soup():
    # every vertex repeated once per face, as an STL-to-OBJ converter writes them
    soup_points = TETRA_POINTS[TETRA_FACES.reshape(-1)]
    soup_faces = np.arange(len(soup_points)).reshape(-1, 3)
    result = mesh_problems(soup_points, soup_faces)
    assert result["coincident_vertices"] == len(soup_points) - len(np.unique(TETRA_FACES))
    assert result == problems_by_loop(soup_points, soup_faces)


def test_mesh_problems_random_against_loop():
    rng = np.random.default_rng(11)
    points = rng.integers(0, 3, size=(15, 3)).astype(float)  # on a lattice: many collinear triples
    faces = rng.integers(0, 14, size=(60, 3))
    assert mesh_problems(points, faces) == problems_by_loop(points, faces)


def test_mesh_problems_rejects_bad_faces():
    with pytest.raises(ValueError, match="faces index vertices in"):
        mesh_problems(TETRA_POINTS, [[0, 1, 7]])


# ----------------------------------------------------------------------------------------
# memory-mapped reading


def test_read_points_mmap_npy(tmp_path):
    array = np.random.default_rng(12).normal(size=(50, 5)).astype(np.float32)
    np.save(tmp_path / "p.npy", array)
    mapped = read_points_mmap(tmp_path / "p.npy")
    assert mapped.shape == (50, 3) and not mapped.flags.owndata and not mapped.flags.writeable
    np.testing.assert_array_equal(mapped, array[:, :3])


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_read_points_mmap_ply(tmp_path, fmt):
    points = np.random.default_rng(13).normal(size=(40, 3))
    vertex = {"intensity": ("ushort", np.arange(40)), **{c: ("double", points[:, k]) for k, c in enumerate("xyz")},
              "confidence": ("float", np.ones(40))}
    path = write_bytes(tmp_path / "p.ply", make_ply(fmt, vertex, [[0, 1, 2]]))
    mapped = read_points_mmap(path)
    assert mapped.shape == (40, 3) and not mapped.flags.owndata
    np.testing.assert_array_equal(mapped, points)
    np.testing.assert_array_equal(mapped, read(path).points)
    # Our own writer's output maps too.
    write_ply(tmp_path / "w.ply", points, quality=np.arange(40.0))
    np.testing.assert_array_equal(read_points_mmap(tmp_path / "w.ply"), points)


def test_read_points_mmap_errors(tmp_path):
    path = write_bytes(tmp_path / "a.ply", make_ply("ascii", xyz_vertex(TETRA_POINTS)))
    with pytest.raises(InputError, match=r"a\.ply: memory mapping needs a binary PLY"):
        read_points_mmap(path)
    with pytest.raises(InputError, match=r"memory mapping supports \.npy and binary \.ply; got '\.obj'"):
        read_points_mmap(cchsal.data.path("cow.obj"))
    data = make_ply("binary_little_endian", xyz_vertex(TETRA_POINTS))
    with pytest.raises(InputError, match="truncated PLY"):
        read_points_mmap(write_bytes(tmp_path / "t.ply", data[:-5]))
    mixed = xyz_vertex(TETRA_POINTS)
    mixed["y"] = ("double", TETRA_POINTS[:, 1])
    with pytest.raises(InputError, match="x, y, z of one float type"):
        read_points_mmap(write_bytes(tmp_path / "m.ply", make_ply("binary_little_endian", mixed)))
    np.save(tmp_path / "n.npy", np.zeros((4, 2)))
    with pytest.raises(InputError, match=r"must be float with shape \(n, >=3\)"):
        read_points_mmap(tmp_path / "n.npy")
    with pytest.raises(InputError, match="no such file"):
        read_points_mmap(tmp_path / "missing.npy")


# ----------------------------------------------------------------------------------------
# every error path of read


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"missing\.ply: no such file"):
        read(tmp_path / "missing.ply")


def test_directory(tmp_path):
    (tmp_path / "folder.ply").mkdir()
    with pytest.raises(InputError, match=r"folder\.ply: is a directory, not a file"):
        read(tmp_path / "folder.ply")


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".xyz", ".las", ".npy"])
def test_empty_file(tmp_path, suffix):
    with pytest.raises(InputError, match=rf"empty{suffix}: the file is empty"):
        read(write_bytes(tmp_path / f"empty{suffix}", b""))


def test_unsupported_extension(tmp_path):
    with pytest.raises(InputError, match=r"model\.fbx: unsupported file extension '\.fbx'; supported: \.obj, \.ply"):
        read(write_bytes(tmp_path / "model.fbx", b"x"))
    with pytest.raises(InputError, match=r"unsupported file extension '\(none\)'"):
        read(write_bytes(tmp_path / "model", b"x"))


def test_truncated_binary_ply_vertices(tmp_path):
    data = make_ply("binary_little_endian", xyz_vertex(TETRA_POINTS), TETRA_FACES.tolist())
    cut = data[: data.index(b"end_header\n") + 11 + 40]  # 40 of the 60 vertex bytes
    message = r"cut\.ply: truncated PLY: the header declares 5 vertex elements \(60 bytes\) but only 40 bytes remain"
    with pytest.raises(InputError, match=message):
        read(write_bytes(tmp_path / "cut.ply", cut))


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_truncated_ply_faces(tmp_path, fmt):
    data = make_ply(fmt, xyz_vertex(TETRA_POINTS), TETRA_FACES.tolist())
    with pytest.raises(InputError, match="truncated PLY: the (data|body) end"):
        read(write_bytes(tmp_path / "cut.ply", data[:-6]))


@pytest.mark.parametrize(
    "header, message",
    [
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "no 'end_header' line"),
        ("ply\nformat binary 1.0\nelement vertex 1\nproperty float x\nend_header\n", "line 2 'format binary 1.0'"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty flot x\nend_header\n", "line 4 'property flot x'"),
        ("ply\nformat ascii 1.0\nproperty float x\nelement vertex 1\nend_header\n", "property before any element"),
        ("ply\nformat ascii 1.0\nelement vertex many\nend_header\n", r"expected 'element <name> <count>'"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\nend_header\n", "appears twice"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty list float int x\nend_header\n", "integer type"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nbogus\nend_header\n", "unknown keyword 'bogus'"),
        ("ply\nelement vertex 1\nproperty float x\nend_header\n", "no 'format' line"),
        ("PLY?\nformat ascii 1.0\nend_header\n", r"not a PLY file"),
        ("ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
         "no 'vertex' element"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
         "lacks scalar x, y, z"),
        ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 1\nproperty list uchar int corners\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
         "no 'vertex_indices'"),
    ],
)
def test_malformed_ply_header(tmp_path, header, message):
    with pytest.raises(InputError, match=r"bad\.ply: .*" + message):
        read(write_bytes(tmp_path / "bad.ply", header.encode()))


def test_non_numeric_ascii_ply(tmp_path):
    text = "ply\nformat ascii 1.0\nelement vertex 1\n"
    text += "property float x\nproperty float y\nproperty float z\nend_header\n0 zero 0\n"
    with pytest.raises(InputError, match=r"non-numeric value 'zero' in the PLY body"):
        read(write_bytes(tmp_path / "t.ply", text.encode()))


def test_nan_coordinates_in_horse(tmp_path):
    data = bytearray(cchsal.data.path("horse.ply").read_bytes())
    start = data.index(b"end_header\n") + len(b"end_header\n")
    vertices = np.frombuffer(data, dtype="<f4", count=48485 * 6, offset=start).reshape(-1, 6)
    vertices[[5, 500, 5000], [0, 1, 2]] = [np.nan, np.inf, -np.inf]
    with pytest.raises(InputError, match=r"horse\.ply: 3 vertices have NaN or infinite coordinates$"):
        read(write_bytes(tmp_path / "horse.ply", bytes(data)))


def test_one_infinite_point(tmp_path):
    with pytest.raises(InputError, match=r"c\.xyz: 1 point has NaN or infinite coordinates"):
        read(write_text(tmp_path / "c.xyz", "0 0 0\n1 inf 0\n"))


def test_zero_points(tmp_path):
    with pytest.raises(InputError, match=r"none\.ply: the file holds no points"):
        read(write_bytes(tmp_path / "none.ply", make_ply("binary_little_endian", xyz_vertex(np.zeros((0, 3))))))
    with pytest.raises(InputError, match=r"header\.csv: the file holds no points"):
        read(write_text(tmp_path / "header.csv", "x,y,z\n"))
    with pytest.raises(InputError, match=r"faces\.obj: the file holds no vertices"):
        read(write_text(tmp_path / "faces.obj", "# nothing\nf 1 2 3\n"))


@pytest.mark.parametrize(
    "name, content",
    [
        ("far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n"),
        ("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        ("back.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\n"),
        ("far.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"),
    ],
)
def test_faces_out_of_range(tmp_path, name, content):
    message = r"1 face\(s\) refer to vertices that do not exist \(the file has 3 vertices\)"
    with pytest.raises(InputError, match=message):
        read(write_text(tmp_path / name, content))


def test_ply_faces_out_of_range(tmp_path):
    data = make_ply("binary_little_endian", xyz_vertex(TETRA_POINTS), [[0, 1, 2], [0, 1, 5], [-1, 0, 1]])
    with pytest.raises(InputError, match=r"o\.ply: 2 face\(s\) refer to vertices that do not exist \(the file has 5"):
        read(write_bytes(tmp_path / "o.ply", data))


@pytest.mark.parametrize(
    "text, message",
    [
        ("0 0 0\n1 abc 0\n", r"line 2: non-numeric value 'abc'"),
        ("x y z\n0 0 0\n1 2 3\nfoo 4 5\n", r"line 4: non-numeric value 'foo'"),
        ("0 0 0\n\n1 2\n", r"line 3 has 2 columns but line 1 has 3"),
        ("0 0 0\n1 2 3 4\n", r"line 2 has 4 columns but line 1 has 3"),
        ("0 0\n1 2\n", r"line 1 has 2 columns; expected at least 3 \(x y z\)"),
    ],
)
def test_bad_xyz(tmp_path, text, message):
    with pytest.raises(InputError, match=r"bad\.xyz: " + message):
        read(write_text(tmp_path / "bad.xyz", text))


def test_pts_count_mismatch(tmp_path):
    with pytest.raises(InputError, match=r"s\.pts: the first line declares 3 points but 2 rows follow"):
        read(write_text(tmp_path / "s.pts", "3\n0 0 0\n1 1 1\n"))


@pytest.mark.parametrize(
    "text, message",
    [
        ("v 0 0 0\nv 1 x 0\n", "non-numeric value 'x' in vertex coordinates"),
        ("v 0 0\n", r"vertex 1 has 2 coordinates; expected x y z"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "face 1 has 2 vertices; a face needs at least 3"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 three\n", "non-numeric value 'three' in face indices"),
    ],
)
def test_bad_obj(tmp_path, text, message):
    with pytest.raises(InputError, match=r"bad\.obj: " + message):
        read(write_text(tmp_path / "bad.obj", text))


@pytest.mark.parametrize(
    "text, message",
    [
        ("OFF\n4 1 0\n0 0 0\n1 0 0\n", r"truncated OFF: the header declares 4 vertices and 1 faces but only 2 lines"),
        ("OFF\nfour 1 0\n", "malformed OFF header"),
        ("OFF BINARY\n", "binary OFF is not supported"),
        ("4OFF\n1 0 0\n0 0 0 0\n", r"OFF variant '4OFF' \(not 3-D\) is not supported"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "OFF face 1 declares 4 vertices but lists 3"),
        ("OFF\n1 0 0\n0 0\n", "an OFF vertex line has fewer than 3 coordinates"),
        ("# only a comment\n", "OFF file holds no data"),
    ],
)
def test_bad_off(tmp_path, text, message):
    with pytest.raises(InputError, match=r"bad\.off: " + message):
        read(write_text(tmp_path / "bad.off", text))


def test_bad_stl(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    data = trimesh.Trimesh(TETRA_POINTS[:4], TETRA_FACES, process=False).export(file_type="stl")
    message = r"cut\.stl: truncated or malformed binary STL: the header declares 4 triangles \(284 bytes\)"
    with pytest.raises(InputError, match=message):
        read(write_bytes(tmp_path / "cut.stl", data[:-20]))
    with pytest.raises(InputError, match=r"tiny\.stl: not an STL file"):
        read(write_bytes(tmp_path / "tiny.stl", b"solid x\n"))
    text = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid t\n"
    with pytest.raises(InputError, match=r"odd\.stl: ASCII STL has 2 vertex lines, not a multiple of 3"):
        read(write_text(tmp_path / "odd.stl", text))


def test_bad_npy(tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros(6))
    message = r"flat\.npy: the \.npy array must have shape \(n, 3\) or \(n, >=3\); got \(6,\)"
    with pytest.raises(InputError, match=message):
        read(tmp_path / "flat.npy")
    np.save(tmp_path / "words.npy", np.array([["a", "b", "c"]]))
    with pytest.raises(InputError, match=r"words\.npy: the \.npy array must be numeric"):
        read(tmp_path / "words.npy")
    with pytest.raises(InputError, match=r"junk\.npy: not a readable \.npy file"):
        read(write_bytes(tmp_path / "junk.npy", b"not numpy at all"))


def test_las_without_laspy(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "laspy", None)  # makes `import laspy` raise ImportError
    path = write_bytes(tmp_path / "cloud.las", b"LASF" + bytes(400))
    message = r"cloud\.las: Reading LAS/LAZ needs the optional package 'laspy'.*pip install 'cchsal\[las\]'"
    with pytest.raises(InputError, match=message):
        read(path)
    with pytest.raises(InputError, match=r"out\.laz: Writing LAS/LAZ needs the optional package 'laspy'"):
        write_las(tmp_path / "out.laz", TETRA_POINTS)


def test_laz_without_backend(tmp_path, monkeypatch):
    laspy = pytest.importorskip("laspy")

    def no_backend(*args, **kwargs):
        raise laspy.errors.LaspyException("No LazBackend selected, cannot decompress data")

    write_las(tmp_path / "c.laz", TETRA_POINTS)
    monkeypatch.setattr(laspy, "read", no_backend)
    message = r"c\.laz: reading LAZ needs a LAZ backend; install it with: pip install 'cchsal\[las\]'"
    with pytest.raises(InputError, match=message):
        read(tmp_path / "c.laz")


def test_bad_las(tmp_path):
    pytest.importorskip("laspy")
    with pytest.raises(InputError, match=r"junk\.las: not a readable LAS/LAZ file \(Invalid file signature"):
        read(write_bytes(tmp_path / "junk.las", b"garbage" * 100))
    make_las().write(str(tmp_path / "full.las"))
    data = (tmp_path / "full.las").read_bytes()
    with pytest.raises(InputError, match=r"cut\.las: truncated or corrupt LAS: the header declares 200 points"):
        read(write_bytes(tmp_path / "cut.las", data[:-7]))


def test_surface_validation():
    assert Surface(TETRA_POINTS).n_points == 5 and not Surface(TETRA_POINTS).is_mesh
    assert not Surface(TETRA_POINTS, np.zeros((0, 3), int)).is_mesh
    with pytest.raises(ValueError, match=r"attribute 'w' must hold one row per point \(5\); got 2"):
        Surface(TETRA_POINTS, attributes={"w": np.zeros(2)})
    with pytest.raises(ValueError, match=r"points must have shape \(n, 3\)"):
        Surface(np.zeros((4, 2)))


# ------------------------------------------------------------------ the package's one writer of each kind


def test_atomic_path_renames_when_done_and_cleans_up_on_failure(tmp_path):
    from cchsal.io import atomic_path

    target = tmp_path / "out.npy"
    with atomic_path(os.fspath(target)) as temporary:
        assert os.path.dirname(temporary) == str(tmp_path) and not target.exists()
        mapped = np.lib.format.open_memmap(temporary, mode="w+", dtype=np.float64, shape=(4,))
        mapped[:] = [1, 2, 3, 4]
        mapped.flush()
        del mapped
    assert np.array_equal(np.load(target), [1, 2, 3, 4])
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask  # like a plain open, not mkstemp's 0o600
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(os.fspath(target)) as temporary:
            Path(temporary).write_bytes(b"half")
            raise RuntimeError("boom")
    assert np.array_equal(np.load(target), [1, 2, 3, 4])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npy"]
    with pytest.raises(InputError, match="the directory .* does not exist"):
        with atomic_path(os.fspath(tmp_path / "missing" / "x.npy")):
            pass


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_written_in_chunks_equals_las_written_whole(tmp_path, suffix):
    laspy = pytest.importorskip("laspy")
    from cchsal.io import new_las_header, open_las_writer

    rng = np.random.default_rng(5)
    points = rng.normal(size=(1000, 3)) * [10.0, 2.0, 0.5] + [1e5, 2e5, 30.0]
    saliency = rng.random(1000)
    whole, chunked = tmp_path / f"whole{suffix}", tmp_path / f"chunked{suffix}"
    write_las(whole, points, extra={"saliency": saliency})
    with open_las_writer(chunked, new_las_header(points.min(0), points.max(0)), extra=("saliency",)) as writer:
        assert not chunked.exists()  # atomic: nothing at the target until the block ends
        for start in range(0, 1000, 300):
            block = laspy.ScaleAwarePointRecord.zeros(len(points[start : start + 300]), header=writer.header)
            block.x, block.y, block.z = points[start : start + 300].T
            block["saliency"] = saliency[start : start + 300].astype(np.float32)
            writer.write_points(block)
    a, b = laspy.read(whole), laspy.read(chunked)
    assert a.header.are_points_compressed == b.header.are_points_compressed == (suffix == ".laz")
    assert np.array_equal(a.header.scales, b.header.scales) and np.array_equal(a.header.offsets, b.header.offsets)
    for name in ("X", "Y", "Z", "saliency"):
        assert np.array_equal(np.asarray(a[name]), np.asarray(b[name]))
    assert np.abs(np.asarray(b.x) - points[:, 0]).max() <= b.header.scales[0] / 2


def test_las_writer_refuses_other_suffixes(tmp_path):
    pytest.importorskip("laspy")
    from cchsal.io import new_las_header, open_las_writer

    with pytest.raises(InputError, match=r"unsupported extension '.ply' for LAS"):
        with open_las_writer(tmp_path / "x.ply", new_las_header([0, 0, 0], [1, 1, 1])):
            pass


def test_one_colormap_for_files_and_renders(tmp_path):
    from cchsal import colors
    from cchsal import rendering as render

    assert render.colormap is colors.colormap and cio.jet is colors.jet
    quality = np.array([0.5, -1.0, 2.0, 0.5])
    write_ply(tmp_path / "q.ply", np.eye(4, 3), quality=quality)
    written = read(tmp_path / "q.ply").attributes
    expected = np.round(colors.colormap("jet", (quality + 1.0) / 3.0) * 255).astype(np.uint8)
    assert np.array_equal(written["colors"], expected)
    assert np.array_equal(colors.value_colors(np.full(3, 7.0)), np.tile(colors.value_colors([0.0, 1.0])[0], (3, 1)))

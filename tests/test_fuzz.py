"""Property-based fuzzing of every reader: mutated valid files either read correctly or
raise the package's InputError, and never allocate far more than the file's size.

Seeded and bounded (``derandomize``, a few dozen examples per format) so that the suite
stays short; ``benchmarks/fuzz_cli.py`` runs longer campaigns through the CLI.
"""

import functools
import re
import struct
import tracemalloc

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cchsal.errors import InputError  # noqa: E402
from cchsal.io import read, write_las, write_ply  # noqa: E402
from cchsal.synthetic import sphere_mesh  # noqa: E402

POINTS, FACES = (a.tolist() for a in sphere_mesh(1.0, subdivisions=1))  # 42 vertices, 80 faces
POINTS, FACES = np.array(POINTS), np.array(FACES)
N = len(POINTS)

# Memory a read may take beyond a fixed allowance, per byte of file: parsing text into
# tokens, numbers and arrays costs a few dozen bytes per input byte, never gigabytes.
BYTES_PER_FILE_BYTE = 200
ALLOWANCE = 8 << 20


def _obj() -> bytes:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in POINTS.tolist()] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in FACES]
    return ("\n".join(lines) + "\n").encode()


def _off() -> bytes:
    lines = ["OFF", f"{N} {len(FACES)} 0"] + [f"{x!r} {y!r} {z!r}" for x, y, z in POINTS.tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in FACES]
    return ("\n".join(lines) + "\n").encode()


def _xyz() -> bytes:
    return ("\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in POINTS.tolist()) + "\n").encode()


def _csv() -> bytes:
    return ("x,y,z\n" + "\n".join(f"{x!r},{y!r},{z!r}" for x, y, z in POINTS.tolist()) + "\n").encode()


def _stl_binary() -> bytes:
    corners = POINTS[FACES].astype("<f4")
    record = np.zeros(len(FACES), dtype=[("n", "<f4", 3), ("c", "<f4", (3, 3)), ("a", "<u2")])
    record["c"] = corners
    return b"\0" * 80 + struct.pack("<I", len(FACES)) + record.tobytes()


def _stl_ascii() -> bytes:
    rows = ["solid fuzz"]
    for face in POINTS[FACES].tolist():
        rows += ["facet normal 0 0 0", "outer loop"] + [f"vertex {x!r} {y!r} {z!r}" for x, y, z in face]
        rows += ["endloop", "endfacet"]
    return ("\n".join(rows + ["endsolid fuzz"]) + "\n").encode()


def _npy() -> bytes:
    import io as _io

    buffer = _io.BytesIO()
    np.save(buffer, POINTS)
    return buffer.getvalue()


def _written(suffix, **options) -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = f"{folder}/seed{suffix}"
        if suffix in (".las", ".laz"):
            write_las(path, POINTS * 100)
        else:
            write_ply(path, POINTS, FACES, quality=np.arange(N, dtype=float), **options)
        with open(path, "rb") as handle:
            return handle.read()


@functools.cache
def seed(name):
    """The valid file each mutation starts from (module-level, so hypothesis never prints it)."""
    if name in (".las", ".laz"):
        pytest.importorskip("laspy")
        return _written(name)
    makers = {
        ".obj": _obj, ".off": _off, ".xyz": _xyz, ".csv": _csv, ".stl": _stl_binary, "ascii.stl": _stl_ascii,
        ".npy": _npy, ".ply": lambda: _written(".ply"), "ascii.ply": lambda: _written(".ply", binary=False),
    }  # fmt: skip
    return makers[name]()


def _read_bounded(path, size):
    """Read ``path``; return the vertex count or None for an InputError; check the memory bound."""
    tracemalloc.start()
    try:
        try:
            surface = read(path)
        except InputError as exc:
            assert str(exc).startswith(str(path)), f"message does not name the file: {exc}"
            return None
        return surface.n_points
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert peak <= ALLOWANCE + BYTES_PER_FILE_BYTE * size, f"read took {peak:,} bytes for a {size:,}-byte file"


def _mutate(data: bytes, kind: str, where: float, value: int) -> bytes:
    position = int(where * len(data))
    if kind == "truncate":
        return data[:position]
    if kind == "flip":
        out = bytearray(data)
        out[min(position, len(out) - 1)] ^= 1 << (value % 8)
        return bytes(out)
    if kind == "garbage":
        return data[:position] + bytes([value % 256]) * 16 + data[position:]
    lines = data.split(b"\n")
    k = min(int(where * len(lines)), len(lines) - 1)
    if kind == "duplicate_line":
        return b"\n".join(lines[: k + 1] + lines[k:])
    return b"\n".join(lines[:k] + lines[k + 1 :])  # drop_line


FORMATS = [".obj", ".off", ".xyz", ".csv", ".stl", "ascii.stl", ".npy", ".ply", "ascii.ply", ".las", ".laz"]
MUTATIONS = ["truncate", "flip", "garbage", "duplicate_line", "drop_line"]


@pytest.mark.parametrize("name", FORMATS)
def test_the_seed_reads(name, tmp_path):
    data, count = seed(name), N
    path = tmp_path / f"seed{name.replace('ascii', '')}"
    path.write_bytes(data)
    assert _read_bounded(path, len(data)) == count


@pytest.mark.parametrize("name", FORMATS)
@settings(max_examples=30, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(MUTATIONS), where=st.floats(0, 1), value=st.integers(0, 255))
def test_mutated_files_read_or_fail_cleanly(name, tmp_path, kind, where, value):
    data, count = seed(name), N
    mutated = _mutate(data, kind, where, value)
    path = tmp_path / f"mutated{name.replace('ascii', '')}"
    path.write_bytes(mutated)
    got = _read_bounded(path, len(mutated))
    if kind == "truncate" and len(mutated) < len(data) and name in (".stl", ".npy", ".ply", ".las"):
        # binary formats sized by their header: a shorter file cannot hold every record
        assert got is None, f"a truncated {name} read as {got} points"
    if got is not None and kind in ("flip", "garbage") and name == ".npy":
        assert got == count  # a changed shape no longer matches the data's size


def _scaled_header(name, data, factor):
    """The seed with its header's element count multiplied by ``factor``."""
    if name == ".off":
        return data.replace(f"\n{N} ".encode(), f"\n{N * factor} ".encode(), 1)
    if name in (".ply", "ascii.ply"):
        return data.replace(f"element vertex {N}\n".encode(), f"element vertex {N * factor}\n".encode(), 1)
    if name == ".stl":
        return data[:80] + struct.pack("<I", min(len(FACES) * factor, 2**32 - 1)) + data[84:]
    if name == ".npy":
        return data.replace(f"({N}, 3)".encode(), f"({N * factor}, 3)".encode(), 1)
    if name in (".las", ".laz"):
        out = bytearray(data)
        struct.pack_into("<I", out, 107, min(N * factor, 2**32 - 1))  # legacy count
        if struct.unpack_from("<B", out, 25)[0] >= 4:  # LAS 1.4: the 64-bit count too
            struct.pack_into("<Q", out, 247, N * factor)
        return bytes(out)
    raise AssertionError(name)


COUNTED = [".off", ".stl", ".npy", ".ply", "ascii.ply", ".las", ".laz"]  # formats that state a count


@pytest.mark.parametrize("name", COUNTED)
@pytest.mark.parametrize("factor", [2, 1000, 10**9])
def test_overstated_header_counts_are_refused(name, factor, tmp_path):
    data = seed(name)
    scaled = _scaled_header(name, data, factor)
    assert scaled != data
    path = tmp_path / f"overstated{name.replace('ascii', '')}"
    path.write_bytes(scaled)
    assert _read_bounded(path, len(scaled)) is None


# --------------------------------------------------------------------------- truncation (class 2)
# A file cut at any byte either fails with one line naming the file, or reads as what its
# remaining bytes say: the rows before the cut exactly as in the whole file, and the row
# the cut runs through as its remaining characters read (a text file cut inside its last
# number is a valid file that ends there). Formats that state their size (binary PLY, STL,
# .npy, LAS/LAZ) hold every record or are refused; text formats that state a count (ASCII
# PLY, OFF, PTS) keep the count and may only differ in that last row; ASCII STL must end
# with 'endsolid'.


def _ply_mixed(order="<") -> bytes:
    """Binary PLY whose faces are quads and triangles (the row-by-row path), in either byte order."""
    header = (f"ply\nformat binary_{'little' if order == '<' else 'big'}_endian 1.0\nelement vertex {N}\n"
              "property double x\nproperty double y\nproperty double z\n"
              f"element face {len(FACES) // 2}\nproperty list uchar int vertex_indices\nend_header\n").encode()  # fmt: skip
    body = POINTS.astype(order + "f8").tobytes()
    for k, (a, b, c) in enumerate(FACES[: len(FACES) // 2]):
        row = (a, b, c) if k % 2 else (a, b, c, (c + 1) % N)
        body += struct.pack(f"{order}B{len(row)}i", len(row), *map(int, row))
    return header + body


def _pts() -> bytes:
    return (f"{N}\n" + "\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in POINTS.tolist()) + "\n").encode()


EXTRA_SEEDS = {"mixed.ply": _ply_mixed, "big.ply": lambda: _ply_mixed(">"), ".pts": _pts}
#: binary formats sized by their header: any cut is refused
SIZED = {".stl", ".npy", ".ply", "mixed.ply", "big.ply", ".las", ".laz"}
#: text formats with a count: the counts survive a cut; only the last row may differ
COUNTED_TEXT = {"ascii.ply", ".off", ".pts", "ascii.stl"}


def _seed_of(name):
    return EXTRA_SEEDS[name]() if name in EXTRA_SEEDS else seed(name)


def _suffix(name):
    return "." + name.rsplit(".", 1)[1]


def _agrees_but_last(part, whole):
    """``part`` is ``whole``'s first rows, the last of them possibly different."""
    if part is None or whole is None:
        return part is None and whole is None
    return len(part) <= len(whole) and np.array_equal(part[: len(part) - 1], whole[: len(part) - 1])


TRUNCATED = [*FORMATS, *EXTRA_SEEDS]


@pytest.mark.parametrize("name", TRUNCATED)
@settings(max_examples=40, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.floats(0, 1, exclude_max=True), tail=st.integers(0, 40))
def test_a_file_cut_anywhere_is_refused_or_reads_as_its_prefix(name, tmp_path, where, tail):
    data = _seed_of(name)
    path = tmp_path / f"whole{_suffix(name)}"
    path.write_bytes(data)
    whole = read(path)
    # anywhere, and often within the last 40 bytes (the last row and the closing lines)
    cut = int(where * len(data)) if where < 0.5 else max(0, len(data) - 1 - tail)
    path = tmp_path / f"cut{_suffix(name)}"
    path.write_bytes(data[:cut])
    try:
        part = read(path)
    except InputError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc), exc
        return
    assert name not in SIZED, f"{name} cut at {cut} of {len(data)} bytes read as {part.n_points} points"
    if whole.faces is not None and part.faces is not None:
        if name == "ascii.stl":  # merged corners: compare the facets' coordinates
            assert np.array_equal(part.points[part.faces][:-1], whole.points[whole.faces][: len(part.faces) - 1])
        else:
            assert _agrees_but_last(part.faces, whole.faces)
            assert np.array_equal(part.points, whole.points[: len(part.points)])
    else:
        assert _agrees_but_last(part.points, whole.points)
    if name in COUNTED_TEXT:
        assert part.n_points == whole.n_points
        assert (part.faces is None) == (whole.faces is None)
        assert part.faces is None or len(part.faces) == len(whole.faces)


def test_ascii_stl_cut_between_facets_is_refused(tmp_path):
    data = seed("ascii.stl")
    cut = data.index(b"endfacet", len(data) // 2) + len(b"endfacet\n")  # a whole number of facets
    path = tmp_path / "cut.stl"
    path.write_bytes(data[:cut])
    with pytest.raises(InputError, match=r"cut\.stl: truncated ASCII STL: the file does not end with an 'endsolid'"):
        read(path)


def _ply_with_list(counts, count_type="char", *, binary=True, indices=((0, 1, 2), (0, 2, 3)), element="face"):
    """A 4-vertex PLY whose list rows start with ``counts`` (written as given, however wrong)."""
    fmt = "binary_little_endian" if binary else "ascii"
    header = (f"ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
              f"element {element} {len(counts)}\nproperty list {count_type} int vertex_indices\nend_header\n")  # fmt: skip
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype="<f4")
    if not binary:
        rows = [" ".join(map(str, v)) for v in vertices.tolist()]
        rows += [" ".join(map(str, (c, *i))) for c, i in zip(counts, indices)]
        return (header + "\n".join(rows) + "\n").encode()
    code = {"char": "b", "int": "i", "uint": "I"}[count_type]
    body = vertices.tobytes() + b"".join(struct.pack(f"<{code}3i", c, *i) for c, i in zip(counts, indices))
    return header.encode() + body


IMPOSSIBLE = [
    ("negative char count, first row", _ply_with_list((-1, 3)), r"face 1 gives its list 'vertex_indices' the count -1"),
    ("negative int count, second row", _ply_with_list((3, -5), "int"), r"face 2 gives .* the count -5"),
    ("negative tristrip count", _ply_with_list((-1, 3), element="tristrips"), r"tristrips 1 gives .* count -1"),
    ("count beyond the file", _ply_with_list((3, 2**32 - 1), "uint"), r"truncated PLY"),
    ("count 2^31 - 1", _ply_with_list((2**31 - 1, 3), "int"), r"truncated PLY"),
    ("ASCII negative count", _ply_with_list((3, -1), binary=False), r"face 2 gives .* the count -1"),
    ("ASCII fractional count", _ply_with_list((3.5, 3), binary=False), r"the count 3.5; a count is a whole number"),
    ("ASCII NaN count", _ply_with_list(("nan", 3), binary=False), r"the count nan"),
    ("ASCII fractional index", _ply_with_list((3, 3), binary=False, indices=((0, 1.5, 2), (0, 2, 3))),
     r"'vertex_indices' is int32 but holds 1.5"),
    ("ASCII huge index", _ply_with_list((3, 3), binary=False, indices=((0, 1e30, 2), (0, 2, 3))), r"int32 but holds 1e\+30"),
    ("PLY vertex count 10^30", _ply_with_list((3, 3)).replace(b"vertex 4", b"vertex " + b"9" * 30), r"truncated PLY"),
    ("PLY vertex count negative", _ply_with_list((3, 3)).replace(b"vertex 4", b"vertex -4"), r"element <name> <count>"),
]  # fmt: skip


@pytest.mark.parametrize("label, data, message", IMPOSSIBLE, ids=[c[0] for c in IMPOSSIBLE])
def test_impossible_ply_counts_are_one_line_errors(label, data, message, tmp_path):
    path = tmp_path / "bad.ply"
    path.write_bytes(data)
    with pytest.raises(InputError, match=r"^" + str(path).replace(".", r"\.") + ": .*" + message):
        read(path)


OTHER_COUNTS = [
    (".off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n", r"OFF face 1 declares -1 vertices"),
    (".off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2.5 0 1 2\n", r"non-integer value '2.5' in face sizes"),
    (".off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n" + b"9" * 30 + b" 0 1 2\n", r"value '9+' out of range in face sizes"),
    (".off", b"OFF\n3 -1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"malformed OFF header"),
    (".off", b"OFF\n3 " + b"9" * 30 + b" 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"truncated OFF"),
    (".obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 " + b"9" * 30 + b"\n", r"value '9+' out of range in face indices"),
    (".obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2.5\n", r"non-integer value '2.5' in face indices"),
    (".pts", b"99999999999999999999\n0 0 0\n1 1 1\n", r"declares 99999999999999999999 points but 2 rows follow"),
    (".pts", b"-2\n0 0 0\n1 1 1\n", r"the first line declares -2 points"),
    (".stl", b"\0" * 80 + struct.pack("<I", 2**32 - 1) + b"\0" * 50, r"declares 4294967295 triangles"),
    (".npy", _npy().replace(f"({N}, 3)".encode(), f"({-N}, 3)".encode()), r"impossible shape"),
    (".npy", _npy().replace(f"({N}, 3)".encode(), f"({2**70}, 3)".encode()), r"truncated \.npy"),
]  # fmt: skip


@pytest.mark.parametrize("suffix, data, message", OTHER_COUNTS, ids=[f"{s}-{k}" for k, (s, _, _) in enumerate(OTHER_COUNTS)])
def test_impossible_counts_of_other_formats_are_one_line_errors(suffix, data, message, tmp_path):
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(data)
    with pytest.raises(InputError, match=r"^" + str(path).replace(".", r"\.") + ": .*" + message):
        read(path)


def test_negative_list_count_through_the_cli(tmp_path, capsys):
    from cchsal.cli import main

    path = tmp_path / "neg.ply"
    path.write_bytes(_ply_with_list((-1, 3)))
    assert main(["info", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"cchsal: error: {path}: corrupt PLY") and err.count("\n") == 1, err


def _with_count(name, data, which, value):
    """The seed with one count replaced by ``value``: a header count or face 1's list count."""
    if name in (".ply", "mixed.ply"):
        header, body = data.split(b"end_header\n", 1)
        if which == "list":
            header = header.replace(b"property list uchar int", b"property list int int")  # a count that can be < 0
            vertex_bytes = N * (24 if name == "mixed.ply" else 3 * 8 + 4 + 3)
            rows, position = bytearray(), vertex_bytes
            while position < len(body):  # widen every uchar count to int, face 1's set to value
                n = body[position]
                count = value if position == vertex_bytes else n
                rows += struct.pack("<i", max(min(count, 2**31 - 1), -(2**31))) + body[position + 1 : position + 1 + 4 * n]
                position += 1 + 4 * n
            return header + b"end_header\n" + body[:vertex_bytes] + bytes(rows)
        element = b"vertex" if which == "vertices" else b"face"
        return re.sub(rb"element " + element + rb" \d+", b"element " + element + b" " + str(value).encode(), header) + (
            b"end_header\n" + body
        )
    if name == "ascii.ply":
        if which == "list":
            lines = data.split(b"\n")
            first_face = lines.index(b"end_header") + 1 + N
            lines[first_face] = str(value).encode() + lines[first_face][1:]
            return b"\n".join(lines)
        element = b"vertex" if which == "vertices" else b"face"
        return re.sub(rb"element " + element + rb" \d+", b"element " + element + b" " + str(value).encode(), data)
    assert name == ".off"
    lines = data.split(b"\n")
    if which == "list":
        lines[2 + N] = str(value).encode() + lines[2 + N][1:]
    else:
        counts = lines[1].split()
        counts[0 if which == "vertices" else 1] = str(value).encode()
        lines[1] = b" ".join(counts)
    return b"\n".join(lines)


@pytest.mark.parametrize("name", [".ply", "mixed.ply", "ascii.ply", ".off"])
@settings(max_examples=40, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.sampled_from(["vertices", "faces", "list"]),
       value=st.one_of(st.integers(-(2**31), 2**31), st.sampled_from([-1, 0, 1, 2, 4, 2**32, 2**63, 10**30])))  # fmt: skip
def test_corrupted_counts_are_refused_or_read_consistently(name, which, value, tmp_path):
    """Any count, true or not (negative, zero, off by one, beyond the file or 64 bits): one
    line naming the file, or a read whose faces index its own vertices; nothing else."""
    data = _with_count(name, _seed_of(name), which, value)
    path = tmp_path / f"counts{_suffix(name)}"
    path.write_bytes(data)
    try:
        surface = _read_bounded(path, len(data))
    except InputError:
        raise AssertionError("_read_bounded returns None for an InputError") from None
    if surface is not None:
        back = read(path)
        assert back.faces is None or (back.faces.min() >= 0 and back.faces.max() < back.n_points)
        if which == "faces":  # a face count other than the file's drops or invents rows: refused
            declared = re.search(rb"element face (\d+)", _seed_of(name)) if name != ".off" else None
            assert value == (int(declared.group(1)) if declared else len(FACES)), f"{value} faces read"


UNDERSTATED = [
    (".ply", lambda d: d.replace(b"element face 80\n", b"element face 3\n")),
    ("ascii.ply", lambda d: d.replace(b"element face 80\n", b"element face 3\n")),
    (".off", lambda d: d.replace(f"\n{N} 80 0\n".encode(), f"\n{N} 3 0\n".encode())),
]


@pytest.mark.parametrize("name, understate", UNDERSTATED, ids=[u[0] for u in UNDERSTATED])
def test_a_count_below_what_the_file_holds_is_refused(name, understate, tmp_path):
    """3 faces declared, 80 in the file: the other 77 were dropped in silence."""
    data = understate(seed(name))
    assert data != seed(name)
    path = tmp_path / f"under{_suffix(name)}"
    path.write_bytes(data)
    with pytest.raises(InputError, match=r"corrupt (PLY|OFF): the header declares .*3 (face|faces).* follow"):
        read(path)
    path.write_bytes(seed(name) + b"\n\n")  # trailing blank lines (or a newline after binary data) are no rows
    assert read(path).faces.shape == (80, 3)

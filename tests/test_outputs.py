"""Outputs (red-team class 6): a mesh command writes every mesh format it reads, atomically,
and the experiments' progress is shown on a terminal only."""

import os

import numpy as np
import pytest

import cchsal.data
from cchsal.cli import main
from cchsal.errors import InputError
from cchsal.io import MESH_SUFFIXES, READ_SUFFIXES, read, write, write_obj, write_off, write_stl
from cchsal.synthetic import sphere_mesh

COW = str(cchsal.data.path("cow.obj"))


@pytest.fixture
def mesh():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    # an unreferenced vertex and coordinates that need all 17 digits
    points = np.vstack([points * (1.0 + 1e-13), [[5.0, 5.0, 5.0]]])
    return points, faces


def test_every_mesh_format_read_is_written():
    assert set(MESH_SUFFIXES) <= set(READ_SUFFIXES)
    assert set(MESH_SUFFIXES) == {".ply", ".obj", ".off", ".stl"}


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply"])
def test_text_and_ply_meshes_round_trip_exactly(mesh, suffix, tmp_path):
    points, faces = mesh
    path = tmp_path / f"m{suffix}"
    write(path, points, faces)
    back = read(path)
    np.testing.assert_array_equal(back.points, points)  # every vertex, in order, to the last bit
    np.testing.assert_array_equal(back.faces, faces)


def test_stl_round_trips_to_float32_corners(mesh, tmp_path):
    points, faces = mesh
    path = tmp_path / "m.stl"
    write_stl(path, points, faces)
    back = read(path)
    # STL keeps corners, not vertices: the same triangles, in float32, the unused vertex gone
    np.testing.assert_array_equal(back.points[back.faces], points[faces].astype(np.float32).astype(np.float64))
    assert back.n_points == len(np.unique(faces))
    assert os.path.getsize(path) == 84 + 50 * len(faces)


def test_mesh_writers_refuse_what_the_format_cannot_hold(mesh, tmp_path):
    points, faces = mesh
    with pytest.raises(ValueError, match="OBJ holds no per-vertex values"):
        write(tmp_path / "m.obj", points, faces, quality=np.ones(len(points)))
    with pytest.raises(ValueError, match="STL holds triangles only"):
        write_stl(tmp_path / "p.stl", points, None)
    with pytest.raises(ValueError, match="float32's range"):
        write_stl(tmp_path / "big.stl", points * 1e100, faces)
    assert not any(tmp_path.iterdir())
    write_off(tmp_path / "cloud.off", points)  # OFF and OBJ hold a cloud: no faces
    write_obj(tmp_path / "cloud.obj", points)
    for name in ("cloud.off", "cloud.obj"):
        back = read(tmp_path / name)
        assert back.faces is None and np.array_equal(back.points, points)


@pytest.mark.parametrize("writer", [write_obj, write_off, write_stl])
def test_mesh_writers_are_atomic(writer, mesh, tmp_path, monkeypatch):
    import cchsal.io.obj
    import cchsal.io.off
    import cchsal.io.stl

    points, faces = mesh
    target = tmp_path / "m.out"
    target.write_bytes(b"before")

    class Broken(Exception):
        pass

    def fail(*_, **__):
        raise Broken

    monkeypatch.setattr(cchsal.io.obj, "write_int_rows", fail)
    monkeypatch.setattr(cchsal.io.off, "write_int_rows", fail)
    monkeypatch.setattr(cchsal.io.stl.np, "cross", fail)
    with pytest.raises(Broken):
        writer(target, points, faces)
    assert target.read_bytes() == b"before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.out"]  # no temporary file left


@pytest.mark.parametrize("suffix", MESH_SUFFIXES)
def test_simplify_writes_every_mesh_format(suffix, tmp_path):
    out = tmp_path / f"cow-500{suffix}"
    assert main(["simplify", COW, "-o", str(out), "--faces", "500", "--weights", "none", "--quiet"]) == 0
    back = read(out)
    assert len(back.faces) == 500


def test_simplify_refuses_a_format_it_does_not_write_before_the_work(tmp_path, capsys, monkeypatch):
    import cchsal.io.formats as formats

    monkeypatch.setitem(formats._READERS, ".obj", lambda *_: pytest.fail("read before the output was checked"))
    assert main(["simplify", COW, "-o", str(tmp_path / "x.npy"), "--faces", "500"]) == 1
    err = capsys.readouterr().err
    assert "the simplified mesh is written as .ply, .obj, .off or .stl; got '.npy'" in err and err.count("\n") == 1


def test_experiment_progress_is_silent_when_piped(tmp_path, monkeypatch, capsys):
    """`reproduce` printed its progress into a pipe; like every command it shows it on a terminal only."""
    import sys

    import cchsal.experiments.reproduce as reproduce
    from cchsal.cli.common import stderr_progress

    seen = {}

    def fake(out, *, quick, only, progress):
        seen["progress"] = progress
        return []

    monkeypatch.setattr(reproduce, "reproduce", fake)
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--only", "fig3"]) == 0
    assert seen["progress"] is None  # pytest's captured stderr is not a terminal

    class Terminal:
        def isatty(self):
            return True

        def write(self, text):
            seen.setdefault("written", []).append(text)

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stderr", Terminal())
    args = type("Args", (), {"quiet": False})()
    progress = stderr_progress(args)
    progress("step 1")
    assert "step 1" in "".join(seen["written"])
    args.quiet = True
    assert stderr_progress(args) is None


def test_reproduce_prints_no_progress_into_a_pipe(tmp_path):
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "CCHSAL_DEBUG"}
    proc = subprocess.run([sys.executable, "-m", "cchsal", "reproduce", "--out", str(tmp_path / "r"), "--quick",
                           "--only", "fig3"], capture_output=True, text=True, env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "", proc.stderr


@pytest.mark.parametrize("command", ["saliency", "sample"])
def test_a_values_command_refuses_a_mesh_format_by_name_before_the_work(command, tmp_path, capsys, monkeypatch):
    import cchsal.io.formats as formats

    monkeypatch.setitem(formats._READERS, ".obj", lambda *_: pytest.fail("read before the output was checked"))
    extra = ["--keep", "10%"] if command == "sample" else []
    assert main([command, COW, "-o", str(tmp_path / "s.stl"), *extra]) == 1
    err = capsys.readouterr().err
    assert "STL holds no per-point values; write them to .ply (on the mesh), .npy or .csv" in err, err

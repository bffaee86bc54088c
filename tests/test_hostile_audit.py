"""A second adversarial audit of every command, run from an installed wheel in an empty
folder (docs/reliability.md): each case below failed before its fix."""

import errno
import os
import subprocess
import sys

import numpy as np
import pytest

from cchsal.cli import main
from cchsal.errors import InputError
from cchsal.io import read, read_values, write_ply
from cchsal.synthetic import sphere_mesh

POINTS, FACES = sphere_mesh(1.0, subdivisions=2)


@pytest.fixture
def mesh_file(tmp_path):
    path = tmp_path / "in.ply"
    write_ply(path, POINTS, FACES)
    return path


def _error(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("cchsal: warning:")]
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


# ---------------------------------------------------------------------------- radii that overflow


@pytest.mark.parametrize("command", [["saliency", "-o", "OUT/s.npy"], ["info"], ["keypoints", "-o", "OUT/k.npy"]])
def test_a_radius_whose_square_overflows_is_refused(mesh_file, tmp_path, capsys, command):
    """--radius 1e308: 2 r overflowed to inf in the grid, an internal error (exit 2)."""
    argv = [command[0], str(mesh_file), *[a.replace("OUT", str(tmp_path)) for a in command[1:]], "--radius", "1e308"]
    assert main([*argv, "--quiet"] if command[0] != "info" else argv) == 1
    assert _error(capsys).startswith("cchsal: error: --radius: radius must be at most 1e+150")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


def test_radius_fraction_that_overflows_names_the_option(mesh_file, tmp_path, capsys):
    assert main(["saliency", str(mesh_file), "-o", str(tmp_path / "s.npy"), "--radius-frac", "1e300", "--quiet"]) == 1
    assert _error(capsys).startswith("cchsal: error: --radius-frac: radius_fraction 1e+300")


def test_library_kernels_refuse_an_overflowing_radius():
    from cchsal.cch import cch_saliency
    from cchsal.neighbors import build_grid, neighbor_counts

    curvature = POINTS[:, 0].copy()
    for call in (lambda: build_grid(POINTS, 1e300), lambda: neighbor_counts(POINTS, 1e300),
                 lambda: cch_saliency(POINTS, curvature, radius=1e300)):  # fmt: skip
        with pytest.raises(ValueError, match="radius must be at most"):
            call()


# ---------------------------------------------------------------------------- options dropped in silence


@pytest.mark.parametrize(
    "options, option",
    [(["--method", "lee", "--bins", "5"], "--bins"), (["--method", "lee", "--radius", "0.5"], "--radius"),
     (["--method", "absh", "--radius-frac", "0.1"], "--radius-frac"),
     (["--method", "surface-variation", "--quantization", "clipped"], "--quantization")],
)  # fmt: skip
def test_options_the_method_does_not_take_are_refused(mesh_file, tmp_path, capsys, options, option):
    """They were dropped without a word: the user got another method's answer to another question."""
    out = tmp_path / "s.npy"
    assert main(["saliency", str(mesh_file), "-o", str(out), *options, "--quiet"]) == 1
    assert _error(capsys).startswith(f"cchsal: error: {option} applies to --method cch")
    assert not out.exists()
    assert main(["sample", str(mesh_file), "-o", str(tmp_path / "k.ply"), "--keep", "10%", *options, "--quiet"]) == 1
    assert option in _error(capsys)


# ---------------------------------------------------------------------------- special files


def _special_files(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.npy"
    zero.symlink_to("/dev/zero")
    return fifo, zero


@pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"), reason="POSIX special files")
def test_fifos_and_devices_are_refused_before_any_read(tmp_path):
    """A FIFO as `evaluate` values hung for ever; /dev/zero as a .csv read until memory ran out;
    read() called both 'empty'."""
    from cchsal.evaluate import load_mask, load_values

    fifo, zero = _special_files(tmp_path)
    for path, kind in ((fifo, "a FIFO"), (zero, "a device")):
        for call in (read, load_values, load_mask, lambda p: read_values(p, 3)):
            with pytest.raises(InputError, match=f"{path.name}: is {kind}"):
                call(path)
    # through the CLI, in a process of its own: the old code blocked in open()
    values = tmp_path / "s.npy"
    np.save(values, np.arange(3.0))
    done = subprocess.run([sys.executable, "-m", "cchsal", "evaluate", str(fifo), str(values)],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 1 and "is a FIFO" in done.stderr, done.stderr


def test_an_empty_npy_values_file_is_input_error(tmp_path, capsys):
    """`cchsal evaluate empty.npy ...` ended in 'internal error: EOFError' (exit 2)."""
    empty = tmp_path / "empty.npy"
    empty.write_bytes(b"")
    truth = tmp_path / "truth.npy"
    np.save(truth, np.arange(5.0))
    assert main(["evaluate", str(empty), str(truth)]) == 1
    assert _error(capsys) == f"cchsal: error: {empty}: the file is empty"
    broken = tmp_path / "broken.npy"
    broken.write_bytes(truth.read_bytes()[:-8])
    assert main(["evaluate", str(broken), str(truth)]) == 1
    assert "truncated .npy" in _error(capsys)


# ---------------------------------------------------------------------------- outputs


def test_a_full_disk_names_the_output(mesh_file, tmp_path, monkeypatch, capsys):
    """ENOSPC carries no file name: the message was only 'No space left on device'."""
    out = tmp_path / "s.npy"

    def full(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    assert main(["saliency", str(mesh_file), "-o", str(out), "--quiet"]) == 1
    assert _error(capsys) == f"cchsal: error: {out}: No space left on device"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


def test_an_immutable_target_is_named_not_the_temporary_file(mesh_file, tmp_path, monkeypatch, capsys):
    """os.replace reports the temporary file first: the message named '.s.npy.<hex>.tmp'."""
    out = tmp_path / "s.npy"

    def refuse(src, dst):
        raise PermissionError(errno.EPERM, "Operation not permitted", str(src), str(dst))

    monkeypatch.setattr(os, "replace", refuse)
    assert main(["saliency", str(mesh_file), "-o", str(out), "--quiet"]) == 1
    assert _error(capsys) == f"cchsal: error: {out}: Operation not permitted"


def test_an_empty_output_name_is_refused(mesh_file, tmp_path, capsys, monkeypatch):
    """`-o ''` wrote <input>.saliency.ply in the current folder instead."""
    monkeypatch.chdir(tmp_path)
    assert main(["saliency", str(mesh_file), "-o", "", "--quiet"]) == 1
    assert _error(capsys) == "cchsal: error: -o: the output file name is empty"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


# ---------------------------------------------------------------------------- seeds


def test_a_negative_seed_names_the_option(mesh_file, tmp_path, capsys):
    """metro blamed the meshes ('expected non-negative integer'); sample ended in an internal error."""
    assert main(["metro", str(mesh_file), str(mesh_file), "--seed", "-1"]) == 1
    assert _error(capsys) == "cchsal: error: --seed: rng must be a seed >= 0; got -1"
    assert main(["sample", str(mesh_file), "-o", str(tmp_path / "k.ply"), "--keep", "10%", "--seed", "-1", "--quiet"]) == 1
    assert _error(capsys) == "cchsal: error: --seed: rng must be a seed >= 0; got -1"

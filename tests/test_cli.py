"""The CLI end to end, through a subprocess as a user runs it, and its error paths."""

import os
import re
import subprocess
import sys

import numpy as np
import pytest

import cchsal.data
from cchsal.cli import main
from cchsal.io import read

COW = cchsal.data.path("cow.obj")


def run(*args, cwd=None):
    env = dict(os.environ)
    env.pop("CCHSAL_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "cchsal", *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env
    )


def test_saliency_end_to_end_writes_ply_with_quality(tmp_path):
    out = tmp_path / "cow-saliency.ply"
    proc = run("saliency", COW, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "bins 931" in proc.stdout
    surface = read(out)
    assert surface.points.shape == (2903, 3) and surface.faces.shape == (5804, 3)
    quality = surface.attributes["quality"]
    assert quality.shape == (2903,) and np.isfinite(quality).all() and quality.max() > 0


def test_saliency_npy_matches_library(tmp_path):
    from cchsal.pipeline import saliency

    out = tmp_path / "s.npy"
    assert main(["saliency", str(COW), "-o", str(out), "--quiet", "--radius-frac", "0.05"]) == 0
    np.testing.assert_allclose(np.load(out), saliency(COW, radius_fraction=0.05), rtol=1e-12)


def test_lee_method_through_cli(tmp_path):
    pytest.importorskip("cchsal.lee")
    out = tmp_path / "lee.npy"
    assert main(["saliency", str(COW), "-o", str(out), "--method", "lee", "--quiet"]) == 0
    assert np.load(out).shape == (2903,)


def test_quiet_prints_nothing(tmp_path):
    proc = run("saliency", COW, "-o", tmp_path / "q.ply", "--quiet")
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""


def test_info_reports_bins_and_neighbors():
    proc = run("info", COW)
    assert proc.returncode == 0, proc.stderr
    assert "points      2,903" in proc.stdout and "bins k      931" in proc.stdout
    assert "neighbors" in proc.stdout


def test_default_output_in_current_folder(tmp_path):
    proc = run("saliency", COW, "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "cow.saliency.ply").exists()


@pytest.mark.parametrize(
    "command", ["saliency", "info", "demo", "render", "simplify", "metro", "sample", "reproduce", "experiment", "compile"]
)
def test_every_command_has_help_with_example(command):
    proc = run(command, "--help")
    assert proc.returncode == 0
    assert "example" in proc.stdout


def _bad(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    return path


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("missing.obj", None, "no such file"),
        ("empty.ply", b"", "empty"),
        ("nan.xyz", b"0 0 0\n1 nan 0\n0 1 0\n", "NaN or infinite"),
        ("garbage.off", b"OFF\n3 1 0\n0 0 0\n1 x 0\n", ""),
        ("trunc.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
         b"property float y\nproperty float z\nend_header\n" + b"\0" * 40, "truncat"),
        ("model.abc", b"1 2 3\n", "unsupported file extension"),
    ],
)
def test_bad_files_give_one_line_and_exit_1(tmp_path, name, content, message):
    path = tmp_path / name if content is None else _bad(tmp_path, name, content)
    out = tmp_path / "out.ply"
    proc = run("saliency", path, "-o", out)
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and name in lines[0] and message.lower() in lines[0].lower()
    assert not out.exists()
    assert not list(tmp_path.glob("*.tmp*"))


@pytest.mark.parametrize(
    "content, message",
    [
        (b"0 0 0\n", "needs at least 6 points; got 1"),  # a single point
        (b"1 1 1\n" * 10, "all points are equal"),
    ],
)
def test_degenerate_clouds(tmp_path, content, message):
    path = _bad(tmp_path, "c.xyz", content)
    proc = run("saliency", path, "-o", tmp_path / "o.npy")
    assert proc.returncode == 1
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o.npy").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--radius", "0"], "--radius must be a finite number > 0; got 0.0"),
        (["--radius", "-2"], "--radius must be a finite number > 0; got -2.0"),
        (["--radius-frac", "0"], "--radius-frac must be a finite number > 0; got 0.0"),
        (["--spread", "-1"], "--spread must be a finite number >= 0; got -1.0"),
        (["--bins", "zero"], "expected 'auto' or an integer"),
        (["--quantization", "log"], "--quantization: unknown value 'log'"),
    ],
)
def test_bad_options_exit_1(tmp_path, args, message):
    proc = run("saliency", COW, "-o", tmp_path / "o.ply", *args)
    assert proc.returncode == 1
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o.ply").exists()


def test_output_never_overwrites_input(tmp_path):
    copy = tmp_path / "m.ply"
    assert main(["saliency", str(COW), "-o", str(copy), "--quiet"]) == 0
    before = copy.read_bytes()
    proc = run("saliency", copy, "-o", copy)
    assert proc.returncode == 1 and "overwrite the input" in proc.stderr
    assert copy.read_bytes() == before


def test_failed_run_keeps_existing_output(tmp_path):
    out = tmp_path / "o.ply"
    out.write_bytes(b"precious")
    proc = run("saliency", tmp_path / "nope.obj", "-o", out)
    assert proc.returncode == 1
    assert out.read_bytes() == b"precious"


def test_unsupported_output_suffix(tmp_path):
    proc = run("saliency", COW, "-o", tmp_path / "o.docx")
    assert proc.returncode == 1 and "unsupported output extension" in proc.stderr


def _small_las(path, n=6000):
    laspy = pytest.importorskip("laspy")
    rng = np.random.default_rng(0)
    p = rng.random((n, 3))
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = [1e-4] * 3
    header.offsets = [0, 0, 0]
    las = laspy.LasData(header)
    las.x, las.y = p[:, 0], p[:, 1]
    las.z = np.sin(4 * p[:, 0]) * 0.2 + p[:, 1] * 0.1
    las.intensity = np.arange(n) % 65535
    las.write(path)


def test_tiled_cli_equals_in_memory(tmp_path):
    laspy = pytest.importorskip("laspy")
    src = tmp_path / "cloud.laz"
    _small_las(src)
    tiled, whole = tmp_path / "tiled.laz", tmp_path / "whole.npy"
    common = ["--radius-frac", "0.05", "--quiet"]
    assert main(["saliency", str(src), "-o", str(tiled), "--tiles", "3", "--scheduler", "sync", *common]) == 0
    assert main(["saliency", str(src), "-o", str(whole), "--method", "cch-paper", *common]) == 0
    out = laspy.read(tiled)
    assert len(out.points) == 6000
    np.testing.assert_array_equal(out.intensity, np.arange(6000) % 65535)
    # without --method both run the regional default, bit for bit (LAS keeps float32)
    regional = tmp_path / "regional.npy"
    assert main(["saliency", str(src), "-o", str(regional), *common]) == 0
    np.testing.assert_array_equal(out.saliency, np.load(regional).astype(np.float32))
    assert not np.allclose(np.load(regional), np.load(whole))
    explicit = tmp_path / "explicit.laz"
    args = ["--tiles", "3", "--scheduler", "sync", "--method", "cch-paper", *common]
    assert main(["saliency", str(src), "-o", str(explicit), *args]) == 0
    np.testing.assert_array_equal(laspy.read(explicit).saliency, np.load(whole).astype(np.float32))


def test_tiled_cli_says_which_method_it_runs(tmp_path):
    src = tmp_path / "cloud.laz"
    _small_las(src, 1200)
    proc = run("saliency", src, "-o", tmp_path / "o.laz", "--tiles", "2", "--scheduler", "sync")
    assert proc.returncode == 0, proc.stderr
    assert "method     cch (tiled)" in proc.stdout


@pytest.mark.parametrize(("extra", "message"), [
    (["--method", "lee"], "run --method cch or cch-paper; got --method lee"),
    (["--method", "cch-paper", "--spread", "0.3"], "--spread applies to --method cch only; got --method cch-paper"),
])  # fmt: skip
def test_tiled_cli_rejects_other_methods(tmp_path, extra, message):
    src = tmp_path / "cloud.laz"
    _small_las(src, 200)
    proc = run("saliency", src, "-o", tmp_path / "o.laz", "--tiles", "2", *extra)
    assert proc.returncode == 1 and message in proc.stderr and "Traceback" not in proc.stderr


def test_spread_option(tmp_path):
    from cchsal.pipeline import saliency

    out = tmp_path / "s.npy"
    assert main(["saliency", str(COW), "-o", str(out), "--quiet", "--spread", "0.25"]) == 0
    np.testing.assert_allclose(np.load(out), saliency(COW, spread=0.25), rtol=1e-12)
    proc = run("saliency", COW, "-o", tmp_path / "p.npy", "--method", "cch-paper", "--spread", "0.25")
    assert proc.returncode == 1 and "--spread applies to --method cch only" in proc.stderr
    proc = run("saliency", COW, "-o", tmp_path / "n.npy", "--spread", "-1")
    assert proc.returncode == 1 and "spread must be" in proc.stderr and "Traceback" not in proc.stderr


def _png_size_and_spread(path):
    from PIL import Image

    image = np.asarray(Image.open(path).convert("RGB"))
    return image.shape[1], image.shape[0], float(image.std())


def test_render_png_and_html(tmp_path):
    out = tmp_path / "cow.png"
    assert main(["render", str(COW), "-o", str(out), "--size", "240x200", "--html", "--quiet"]) == 0
    width, height, spread = _png_size_and_spread(out)
    assert (width, height) == (240, 200) and spread > 10
    page = (tmp_path / "cow.html").read_text()
    assert "<canvas" in page and "http" not in page.split("<script")[1][:200]


def test_render_scalar_file_and_errors(tmp_path):
    values = tmp_path / "v.npy"
    np.save(values, np.linspace(-1, 1, 2903))
    out = tmp_path / "v.png"
    assert main(["render", str(COW), "-o", str(out), "--scalar", str(values), "--size", "160x160", "--quiet"]) == 0
    assert out.exists()
    np.save(values, np.zeros(10))
    proc = run("render", COW, "-o", tmp_path / "w.png", "--scalar", values)
    assert proc.returncode == 1 and "holds 10 values but" in proc.stderr
    proc = run("render", COW, "-o", tmp_path / "w.jpg")
    assert proc.returncode == 1 and "render writes .png" in proc.stderr
    assert not (tmp_path / "w.png").exists()


def test_bad_option_values_are_refused_before_the_saliency_runs(monkeypatch, capsys, tmp_path):
    from cchsal import methods

    def no_curvature(*_, **__):
        raise AssertionError("the curvature ran before the options were checked")

    monkeypatch.setattr(methods, "curvature_values", no_curvature)
    out = str(tmp_path / "o.ply")
    cases = [
        (["saliency", str(COW), "-o", out, "--radius", "-1"], "--radius must be a finite number > 0"),
        (["saliency", str(COW), "-o", out, "--spread", "-1"], "--spread must be a finite number >= 0"),
        (["saliency", str(COW), "-o", out, "--method", "lee", "--spread", "1"], "--spread applies to --method cch"),
        (["sample", str(COW), "-o", out, "--keep", "150%"], r"--keep must be in \(0, 1\]; got 1.5"),
        (["simplify", str(COW), "-o", out, "--faces", "10", "--cap", "0.5"], "--cap must be >= 1"),
        (["simplify", str(COW), "-o", out, "--faces", "99999"], "--faces must be <= the number of faces"),
    ]
    for argv, message in cases:
        assert main(argv) == 1, argv
        err = capsys.readouterr().err
        assert re.search(message, err) and err.count("\n") == 1, (argv, err)
    assert not (tmp_path / "o.ply").exists()


def test_about_names_the_subject_or_the_option():
    from cchsal.cli.common import Blame, about

    with pytest.raises(Blame, match=r"^scan\.ply: bins must be"):
        with about("scan.ply"):
            raise ValueError("bins must be an integer >= 1; got 0")
    with pytest.raises(Blame, match=r"^--faces must be"):
        with about("scan.ply", {"target_faces": "--faces"}):
            raise ValueError("target_faces must be an integer >= 1; got 0")
    with pytest.raises(Blame, match=r"^--rank-start must be a number"):
        with about("scan.ply", ("rank_start",)):
            raise TypeError("rank_start must be a number")
    from cchsal.errors import InputError

    with pytest.raises(InputError, match=r"^scan\.ply: no such file$"):  # already names it: unchanged
        with about("scan.ply"):
            raise InputError("scan.ply: no such file")
    with pytest.raises(KeyError):  # a bug is not bad input: it passes through to exit code 2
        with about("scan.ply"):
            raise KeyError("x")


def test_experiment_inputs_are_checked_before_it_runs(tmp_path, capsys):
    out = str(tmp_path / "registration")
    assert main(["experiment", "registration", "--fractions", "0", "--out", out]) == 1
    assert "--fractions must be in (0, 1]; got 0" in capsys.readouterr().err
    assert main(["experiment", "registration", "--trials", "0", "--out", out]) == 1
    assert "--trials must be an integer >= 1; got 0" in capsys.readouterr().err
    assert main(["experiment", "registration", "--models", "cow", "dragon.obj", "--out", out]) == 1
    assert "dragon.obj: not one of cow, bunny, horse and no such file" in capsys.readouterr().err
    assert not (tmp_path / "registration").exists()  # nothing ran, and the folder it made is gone

"""The package as a user gets it: the release built, installed into a fresh venv, run from an empty folder.

``python -m build`` makes the sdist from a copy of the checkout's files (those git tracks,
or every file when there is no git: a test run from an unpacked sdist), then the wheel
from that sdist alone, as an installer building from the sdist would. Both pass ``twine
check``; the sdist carries the tests, the documentation sources and the gallery, the wheel
the package and its models. The wheel is installed with ``pip install --no-deps`` into a new venv,
and the dependencies are made visible by a ``.pth`` line naming the site-packages of the
venv running the tests. A ``.pth`` line adds a folder to ``sys.path`` without reading the
``.pth`` files inside it, so the editable install of the checkout stays invisible: the
first test checks that ``cchsal`` and its data come from the installed wheel.

The venv is made anew at one place, ``<test venv>/wheel-test/venv``, and the installed
files get the modification times recorded in the wheel, so that numba's cache
(``<test venv>/wheel-test/numba-cache``, keyed by source path and time) is reused from one
run to the next while the sources stay the same: the first run after a change compiles
every kernel the commands use (1-3 minutes on two busy cores), later runs do not.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import time
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
WORK = Path(sys.prefix) / "wheel-test"


def _run(command, cwd, env, timeout=900):
    return subprocess.run([str(c) for c in command], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python, cchsal script, environment, wheel, sdist) of a fresh venv holding only the wheel built from the sdist."""
    base = tmp_path_factory.mktemp("wheel")
    source = base / "source"
    for name in _checkout_files():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    # the sdist, then the wheel from the unpacked sdist (build's default with neither flag)
    built = _run([sys.executable, "-m", "build", "--outdir", base / "dist", source], base, None)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    (sdist,) = (base / "dist").glob("cchsal-*.tar.gz")
    (wheel,) = (base / "dist").glob("cchsal-*.whl")
    checked = _run([sys.executable, "-m", "twine", "check", "--strict", sdist, wheel], base, None)
    assert checked.returncode == 0, checked.stdout + checked.stderr

    venv = WORK / "venv"
    shutil.rmtree(venv, ignore_errors=True)
    made = _run([sys.executable, "-m", "venv", "--without-pip", venv], base, None)
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    done = _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "-q", wheel], base, None)
    assert done.returncode == 0, done.stderr
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], base, None).stdout.strip())
    # the test venv's dependencies, and not the .pth files (the editable checkout) inside that folder
    (site / "_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    for entry in zipfile.ZipFile(wheel).infolist():
        if entry.filename.startswith("cchsal/") and (site / entry.filename).is_file():
            stamp = time.mktime(entry.date_time + (0, 0, -1))
            os.utime(site / entry.filename, (stamp, stamp))

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CCHSAL_DEBUG", "PYTHONHOME")}
    env["NUMBA_CACHE_DIR"] = str(WORK / "numba-cache")
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return python, venv / "bin" / "cchsal", env, wheel, sdist


def _checkout_files() -> list[str]:
    """The files of the checkout that a release is made of: git's tracked and unignored
    files, or, without git (a test run from an unpacked sdist), every file but build output."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True
    ) if (ROOT / ".git").exists() and shutil.which("git") else None  # fmt: skip
    if listed is not None and listed.returncode == 0:
        names = listed.stdout.splitlines()
    else:
        skip = {".venv", "build", "dist", "__pycache__", ".numba-cache", ".pytest_cache", "_build"}
        names = [str(path.relative_to(ROOT)) for path in ROOT.rglob("*")
                 if path.is_file() and not skip & set(path.relative_to(ROOT).parts)
                 and not any(part.endswith(".egg-info") for part in path.parts)]  # fmt: skip
    return [name for name in names if (ROOT / name).is_file()]


@pytest.fixture
def empty(tmp_path):
    folder = tmp_path / "empty"
    folder.mkdir()
    return folder


def test_sdist_holds_the_tests_the_docs_sources_and_the_gallery(installed):
    *_, sdist = installed
    with tarfile.open(sdist) as archive:
        names = {name.split("/", 1)[1] for name in archive.getnames() if "/" in name}
    for name in ("pyproject.toml", "README.md", "CHANGELOG.md", "CONTRIBUTING.md", "MANIFEST.in", "Makefile",
                 "constraints.txt", "tests/test_wheel.py", "tests/test_docs.py", "docs/conf.py", "docs/index.rst",
                 "docs/method.rst", "examples/plot_saliency_models.py", "src/cchsal/data/cow.obj",
                 "benchmarks/log/benchmarks.md"):  # fmt: skip
        assert name in names, name
    assert not any(name.startswith(("docs/_build/", "docs/api/", "docs/auto_examples/")) for name in names)
    assert not any("__pycache__" in name or name.endswith(".pyc") for name in names)


def test_wheel_holds_the_models_and_the_venv_imports_it(installed, empty):
    python, _, env, wheel, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    for model in ("cow.obj", "stanford-bunny.obj", "horse.ply", "README.md"):
        assert f"cchsal/data/{model}" in names
    assert "cchsal/experiments/table1.py" in names
    assert not any(name.startswith(("tests/", "benchmarks/", "docs/")) for name in names)
    probe = _run(
        [python, "-c", "import cchsal, cchsal.data; print(cchsal.__file__); print(cchsal.data.path('bunny'))"], empty, env
    )
    assert probe.returncode == 0, probe.stderr
    module, bunny = probe.stdout.split()
    venv = python.parent.parent
    assert Path(module).is_relative_to(venv) and Path(bunny).is_relative_to(venv)
    assert not Path(module).is_relative_to(ROOT / "src")


def test_demo_from_an_empty_folder(installed, empty):
    python, cchsal, env, *_ = installed
    done = _run([cchsal, "demo", "--quiet"], empty, env)
    assert done.returncode == 0, done.stderr
    out = empty / "bunny-saliency.ply"
    read = _run(
        [python, "-c", f"from cchsal.io import read; s = read({str(out)!r}); print(s.n_points, s.faces.shape[0], "
         "s.attributes['quality'].std() > 0)"], empty, env,
    )  # fmt: skip
    assert read.returncode == 0, read.stderr
    assert read.stdout.split() == ["35947", "69451", "True"]


def test_reproduce_figure_and_table_from_an_empty_folder(installed, empty):
    _, cchsal, env, *_ = installed
    done = _run([cchsal, "reproduce", "--quick", "--only", "fig7", "table1", "--out", "report", "--quiet"], empty, env)
    assert done.returncode == 0, done.stderr
    report = (empty / "report" / "index.md").read_text()
    assert report.count("Status: **ok**") == 2, report
    assert "failed" not in report
    assert (empty / "report" / "fig7.png").stat().st_size > 10_000
    table = (empty / "report" / "table1" / "table1.md").read_text()
    for size in ("bunny-10k", "bunny-30k", "bunny-60k"):
        assert f"| {size} |" in table
    assert "installed at" in table  # the code version of a wheel, not a git commit


def test_registration_experiment_from_an_empty_folder(installed, empty):
    _, cchsal, env, *_ = installed
    done = _run([cchsal, "experiment", "registration", "--quick", "--out", "registration", "--quiet"], empty, env)
    assert done.returncode == 0, done.stderr
    written = sorted(p.name for p in (empty / "registration").iterdir())
    assert "registration_trials.csv" in written and any(name.endswith(".png") for name in written)
    with open(empty / "registration" / "registration_trials.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) > 0 and {row["model"] for row in rows} == {"cow"}

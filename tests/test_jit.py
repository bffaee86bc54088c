"""cchsal._jit: telling a first run (kernels not yet in numba's cache) from a warm one."""

import importlib
import re
import subprocess
import sys

import numpy as np

from cchsal import _jit, cli


def _kernel_module(tmp_path, monkeypatch, name):
    # a fresh source file has no cache entry wherever numba keeps its cache
    (tmp_path / f"{name}.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef double(x):\n    return 2 * x\n\n\n"
        "@njit(cache=True)\ndef triple(x):\n    return 3 * x\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return importlib.import_module(name)


def test_first_run_until_one_kernel_is_cached(tmp_path, monkeypatch):
    module = _kernel_module(tmp_path, monkeypatch, "cchsal_test_tiny_kernels")
    assert _jit.first_run(module)
    assert module.double(2) == 4  # compiles and caches double only
    assert not _jit.first_run(module)  # triple not compiled yet: still not a first run


def test_modules_without_kernels_are_never_a_first_run():
    assert not _jit.first_run(np, _jit)


def test_cli_says_it_compiles_on_a_terminal_only(tmp_path, monkeypatch, capsys):
    out = tmp_path / "s.npy"
    points = np.random.default_rng(0).normal(size=(200, 3))
    np.save(tmp_path / "cloud.npy", points)
    monkeypatch.setattr(_jit, "first_run", lambda *modules: True)
    assert cli.main(["saliency", str(tmp_path / "cloud.npy"), "-o", str(out)]) == 0
    assert "compiling kernels" not in capsys.readouterr().err  # stderr is not a terminal here
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert cli.main(["saliency", str(tmp_path / "cloud.npy"), "-o", str(out)]) == 0
    assert "compiling kernels (first run only)" in re.sub(r"\x1b\[[0-9;?]*[a-zA-Z]", "", capsys.readouterr().err)
    assert cli.main(["saliency", str(tmp_path / "cloud.npy"), "-o", str(out), "--quiet"]) == 0
    assert "compiling kernels" not in capsys.readouterr().err


def test_compile_fills_the_cache_for_every_kernel_called_from_python(tmp_path):
    # in a process of its own (this one may have compiled or loaded any kernel already):
    # after `cchsal compile --all` every kernel that Python calls (the nogil ones, which
    # cchsal._threads runs) has a compiled signature there, and a first-run check of the
    # default pipeline's modules says the cache is filled
    script = (
        "import importlib, pkgutil, sys\n"
        "import cchsal\n"
        "from numba.core.dispatcher import Dispatcher\n"
        "from cchsal import _jit, cch, curvature, regional, smooth\n"
        "from cchsal.cli import main\n"
        "assert main(['compile', '--all']) == 0\n"
        "missing = []\n"
        "for info in pkgutil.walk_packages(cchsal.__path__, prefix='cchsal.'):\n"
        "    module = importlib.import_module(info.name)\n"
        "    for name, value in vars(module).items():\n"
        "        if (isinstance(value, Dispatcher) and value.py_func.__module__ == info.name\n"
        "                and value.targetoptions.get('nogil') and not value.signatures):\n"
        "            missing.append(info.name + '.' + name)\n"
        "assert not missing, missing\n"
        "assert not _jit.first_run(curvature, cch, regional, smooth)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "compiling  saliency, mesh (cch, cch-paper)" in done.stdout
    assert "compiling  tiled engine (cch sampled and exact, cch-paper)" in done.stdout


def test_compile_is_a_command(capsys):
    assert cli.main(["compile", "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_functions_without_a_python_entry_point_are_private():
    # a dispatcher compiled with no_cpython_wrapper crashes the interpreter when Python
    # calls it: only private names, which only jitted code calls, may drop the entry point
    import importlib
    import pkgutil

    import cchsal
    from numba.core.dispatcher import Dispatcher

    without = []
    for info in pkgutil.walk_packages(cchsal.__path__, prefix="cchsal."):
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if (isinstance(value, Dispatcher) and value.py_func.__module__ == info.name
                    and value.targetoptions.get("no_cpython_wrapper")):
                without.append(f"{info.name}.{name}")
    assert "cchsal.walk._ranges_in_rows" in without and "cchsal.curvature._frame" in without
    assert [name for name in without if not name.rsplit(".", 1)[1].startswith("_")] == []

"""The documentation site: it builds without a warning, every public name has a page, the
gallery scripts run and draw, the built site opens in headless Chromium without a console
error and shows a gallery picture, the README's Python block runs, and the user pages carry
no measurement bookkeeping (commit hashes, load averages: those live in benchmarks/log/).

The build is ``make docs`` into a temporary folder: Sphinx's HTML builder with ``-W``
(every warning an error: a broken reference, a docstring that does not parse, a page
outside the table of contents) and the gallery scripts executed, each under warnings as
errors (docs/gallery_setup.py). It runs once per session (about a minute of CPU, most of
it the gallery; the kernels come from numba's cache).
"""

from __future__ import annotations

import importlib
import inspect
import os
import pickle
import pkgutil
import re
import shutil
import tempfile
import subprocess
import sys
import types
from pathlib import Path

import pytest

import cchsal

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES = sorted((ROOT / "examples").glob("plot_*.py"))

pytest.importorskip("sphinx")

#: A commit hash: 7 to 40 hex digits with at least one letter and one digit, not part of a
#: longer word or a number (``2.220446049250313e-16`` is no hash).
HASH = re.compile(r"(?<![\w.])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![\w.+-])")
#: A load average: "load 6.7", "load average 9", "load averages ~14", "load of 3".
LOAD = re.compile(r"\bload(?:\s+averages?)?\s*(?:of\s+|at\s+)?[~≈]?\s*\d", re.IGNORECASE)


def public_modules() -> list[str]:
    names = ["cchsal"]
    for info in pkgutil.walk_packages(cchsal.__path__, prefix="cchsal."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """(html folder, documented Python objects, documented modules, pages) of one build."""
    out = tmp_path_factory.mktemp("docs")
    done = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
        capture_output=True, text=True, timeout=1200, cwd=ROOT, env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )  # fmt: skip
    problems = "\n".join(line for line in (done.stdout + done.stderr).splitlines() if not line.startswith("myst v"))
    assert done.returncode == 0, problems
    with open(out / "doctrees" / "environment.pickle", "rb") as handle:
        env = pickle.load(handle)
    py = env.domaindata["py"]
    return out / "html", set(py["objects"]), set(py["modules"]), set(env.found_docs)


@pytest.fixture(scope="module")
def built(site):
    return site[1:]


def test_the_site_builds_without_a_warning(built):
    _, _, docs = built
    for page in ["index", "getting-started", "method", "design", "reliability", "changelog", "contributing",
                 "api/index", "auto_examples/index", "benchmarks/index", "howto/index"]:  # fmt: skip
        assert page in docs
    howtos = {"mesh-saliency", "point-clouds", "choosing-a-method", "simplification", "keypoints-registration",
              "evaluation", "reproducing-the-paper"}  # fmt: skip
    assert howtos <= {doc.removeprefix("howto/") for doc in docs if doc.startswith("howto/")}
    for script in EXAMPLES:
        assert f"auto_examples/{script.stem}" in docs


def test_every_public_name_and_module_has_a_page(built):
    objects, modules, _ = built
    missing = [f"cchsal.{name}" for name in cchsal.__all__
               if not isinstance(getattr(cchsal, name), types.ModuleType) and f"cchsal.{name}" not in objects]  # fmt: skip
    assert missing == []
    assert sorted(set(public_modules()) - modules) == []
    for name in cchsal.__all__:  # the modules of __all__ (cchsal.data) have a module page
        if isinstance(getattr(cchsal, name), types.ModuleType):
            assert getattr(cchsal, name).__name__ in modules


@pytest.mark.parametrize("script", EXAMPLES, ids=[path.stem for path in EXAMPLES])
def test_gallery_script_ran_and_drew(site, script):
    html = site[0]
    assert re.match(r'"""\n[^\n]+\n=+\n', script.read_text()), "a gallery script starts with a docstring with a title"
    page = (html / "auto_examples" / f"{script.stem}.html").read_text(encoding="utf-8")
    pictures = sorted((html / "_images").glob(f"sphx_glr_{script.stem}_*.png"))
    assert pictures and all(picture.stat().st_size > 5_000 for picture in pictures)
    assert f"sphx_glr_{script.stem}_" in page and "Traceback" not in page


def test_gallery_has_the_scripts_the_site_promises():
    stems = {path.stem for path in EXAMPLES}
    assert {"plot_saliency_models", "plot_method_comparison", "plot_simplification", "plot_keypoints_registration",
            "plot_tiled"} <= stems  # fmt: skip


def _python_blocks(markdown: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", markdown, flags=re.S | re.M)


@pytest.mark.slow
def test_readme_python_block_runs(tmp_path, monkeypatch):
    blocks = _python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert blocks, "the README has a Python block"
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {"__name__": "__readme__"})
    assert (tmp_path / "bunny-saliency.ply").stat().st_size > 0


def _user_pages() -> list[Path]:
    pages = [ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "CONTRIBUTING.md", *EXAMPLES]
    for path in sorted(DOCS.rglob("*")):
        relative = path.relative_to(DOCS)
        if path.suffix in (".rst", ".md") and relative.parts[0] not in ("_build", "api", "auto_examples"):
            pages.append(path)
    return pages


#: Every user page is checked (the reliability campaigns' bookkeeping is in benchmarks/log/).
NOT_YET_CHECKED: set = set()


def test_the_helper_finds_hashes_and_loads():
    assert HASH.search("measured at commit 39d91ab") and HASH.search("(97e8fbe alternating)")
    assert not HASH.search("eps = 2.220446049250313e-16, 1.25e-03, deadbeef, 1234567, cafe")
    assert LOAD.search("at load 6.7") and LOAD.search("load average ~14") and LOAD.search("load averages 3.4")
    assert not LOAD.search("load → curvature → saliency; later runs load them from the cache")


@pytest.mark.parametrize("page", [p for p in _user_pages() if p not in NOT_YET_CHECKED],
                         ids=lambda p: str(p.relative_to(ROOT)))  # fmt: skip
def test_user_pages_show_no_commit_hash_or_load_average(page):
    text = page.read_text(encoding="utf-8")
    found = [match.group(0) for pattern in (HASH, LOAD) for match in pattern.finditer(text)]
    assert found == [], f"{page.relative_to(ROOT)}: measurement bookkeeping belongs in benchmarks/log/"


def _documented_text(module) -> list[tuple[str, str]]:
    """(name, text) of what the API reference shows of a module: its docstring, its public
    members' docstrings and its ``#:`` comments."""
    from sphinx.pycode import ModuleAnalyzer

    texts = [(module.__name__, module.__doc__ or "")]
    names = getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            texts.append((f"{module.__name__}.{name}", obj.__doc__ or ""))
    try:
        comments = ModuleAnalyzer.for_module(module.__name__).find_attr_docs()
    except Exception:  # noqa: BLE001 - a module without source has no comments to show
        comments = {}
    texts += [(f"{module.__name__}.{'.'.join(key)}", "\n".join(lines)) for key, lines in comments.items()
              if not any(part.startswith("_") for part in key if part)]  # private names get no page
    return texts


def test_api_reference_shows_no_commit_hash_or_load_average():
    found = []
    for name in public_modules():
        for where, text in _documented_text(importlib.import_module(name)):
            found += [f"{where}: {m.group(0)}" for pattern in (HASH, LOAD) for m in pattern.finditer(text)]
    assert found == []


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install -y chromium)")


def _chromium(page: Path, *mode: str) -> tuple[str, str]:
    """Open ``page`` in headless Chromium, as tests/test_rendering.py does for the viewer;
    return what it printed (the DOM with ``--dump-dom``) and its log."""
    with tempfile.TemporaryDirectory() as profile:
        result = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", "--window-size=1280,1000",
             *mode, page.resolve().as_uri()],
            capture_output=True, text=True, timeout=120, check=False,
        )  # fmt: skip
    return result.stdout, result.stderr


def _console_errors(log: str) -> list[str]:
    console = [line for line in log.splitlines() if "CONSOLE" in line]
    return [line for line in console if re.search(r"uncaught|error|failed", line, re.IGNORECASE)]


def _warm_pixels(png: Path) -> int:
    """Pixels of the jet colormap's red-to-yellow half, which the theme itself never draws."""
    image = pytest.importorskip("PIL.Image").open(png).convert("RGB")
    import numpy as np

    rgb = np.asarray(image).astype(int)
    return int(((rgb[..., 0] > 180) & (rgb[..., 2] < 90) & (rgb[..., 0] - rgb[..., 2] > 120)).sum())


@needs_chromium
def test_the_built_index_opens_in_chromium_without_a_console_error(site):
    html = site[0]
    dom, log = _chromium(html / "index.html", "--dump-dom")
    assert "<title>" in dom and "cchsal" in dom, log[-2000:]
    assert 'href="auto_examples/index.html"' in dom and 'href="api/index.html"' in dom
    assert _console_errors(log) == []


@needs_chromium
def test_a_gallery_picture_is_visible_in_chromium(site, tmp_path):
    html = site[0]
    _, log = _chromium(html / "auto_examples" / "index.html", f"--screenshot={tmp_path / 'gallery.png'}")
    assert _console_errors(log) == []
    _, _ = _chromium(html / "api" / "index.html", f"--screenshot={tmp_path / 'api.png'}")
    # the gallery's thumbnails are jet-colored models; a page of text has none of those pixels
    assert _warm_pixels(tmp_path / "api.png") < 50
    assert _warm_pixels(tmp_path / "gallery.png") > 400  # about 1,400 at this window size


@needs_chromium
def test_the_equations_are_typeset_offline(site):
    # MathJax comes with the site (_static/tex-svg.js): no network, still rendered
    dom, log = _chromium(site[0] / "method.html", "--virtual-time-budget=10000", "--dump-dom")
    assert dom.count("<mjx-container") > 20, log[-2000:]
    assert _console_errors(log) == []


def test_no_page_loads_anything_from_the_network(site):
    remote = re.compile(r"<(?:script|img|iframe)[^>]*\ssrc=[\"']?(?:https?:)?//|<link[^>]*\shref=[\"']?(?:https?:)?//[^>]*>")
    loading = []
    for page in site[0].rglob("*.html"):
        for match in remote.finditer(page.read_text(encoding="utf-8")):
            if "stylesheet" in match.group(0) or not match.group(0).startswith("<link"):
                loading.append(f"{page.relative_to(site[0])}: {match.group(0)[:120]}")
    assert loading == []

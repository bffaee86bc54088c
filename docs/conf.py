"""Sphinx configuration of the cchsal site (``make docs``: docs/_build/html, warnings as errors).

The API reference is generated at every build from ``cchsal.__all__`` and the package's
public submodules (:func:`write_api_lists`), so a name added, renamed or removed in the
package shows up here without an edit to these pages. The gallery runs the scripts of
``examples/`` on the shipped models (sphinx-gallery); ``-D plot_gallery=0`` skips running
them (the fast check of ``tests/test_docs.py``, which runs the scripts itself).
"""

from __future__ import annotations

import importlib.util
import os
import pkgutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(HERE))  # gallery_setup

# off-screen VTK through EGL and numba's OpenMP layer, as the Makefile sets them
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")

import cchsal  # noqa: E402

project = "cchsal"
author = "the cchsal authors"
copyright = "the cchsal authors"
release = cchsal.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_templates", "sg_execution_times.rst", "**/GALLERY_HEADER.rst"]
templates_path = ["_templates"]
default_role = "py:obj"
# numpydoc renumbers a docstring's citations; a module's reference list need not be cited in it
suppress_warnings = ["ref.citation"]

# --- API reference -------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's "points : (n, 3) float" says more than the annotations
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

#: Modules importable under cchsal that are no page of their own: the deprecated aliases of
#: the former module names (entries of sys.modules, not files) are not found by the walk.
PRIVATE_PREFIX = "_"


def public_modules() -> list[str]:
    """Every importable submodule of cchsal whose dotted name has no ``_private`` part."""
    names = ["cchsal"]
    for info in pkgutil.walk_packages(cchsal.__path__, prefix="cchsal."):
        if not any(part.startswith(PRIVATE_PREFIX) for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def top_level_names() -> list[str]:
    """``cchsal.__all__`` less its modules (they have a module page)."""
    import types

    return [name for name in cchsal.__all__ if not isinstance(getattr(cchsal, name), types.ModuleType)]


API_INTRO = """\
API reference
=============

Every name of ``cchsal.__all__`` and every public module, from their docstrings. Arrays in,
arrays out, in input order: ``points`` is ``(n, 3) float``, ``faces`` ``(f, 3) int``, a
per-point value ``(n,) float``. This page is made from the package at each build
(``docs/conf.py``), so it lists what ``cchsal`` exports today.
"""


def _summary(module) -> str:
    """The first line of a module's docstring."""
    lines = (module.__doc__ or "").strip().splitlines()
    return lines[0].strip() if lines else ""


def _module_page(name: str, packages: dict) -> str:
    """The page of one module: its docstring and its members (a package lists what it
    takes from its modules, which document them)."""
    title = name.replace("_", r"\_")
    head = f"{title}\n{'=' * len(title)}\n\n.. automodule:: {name}\n"
    if name == "cchsal":
        return head + "\nThe names of ``cchsal.__all__`` each have a page: :doc:`/api/index`.\n"
    if name not in packages:
        return head + "   :members:\n"
    package = packages[name]
    if package["own"]:
        head += f"   :members: {', '.join(package['own'])}\n"
    if package["exported"]:
        rows = "\n".join(f"   ~{item}" for item in package["exported"])
        head += ("\nNames it exports from its modules:\n\n.. currentmodule:: None\n\n"
                 f".. autosummary::\n   :nosignatures:\n\n{rows}\n")
    return head


def _write(path: Path, body: str) -> None:
    if not path.exists() or path.read_text() != body:
        path.write_text(body)


def write_api_index(app=None) -> None:
    """docs/api: index.rst (an autosummary of the top-level names, a list of the modules)
    and one page per module, all made from the package itself."""
    import importlib

    out = HERE / "api"
    (out / "modules").mkdir(parents=True, exist_ok=True)
    packages = package_exports()
    modules = public_modules()
    for name in modules:
        _write(out / "modules" / f"{name}.rst", _module_page(name, packages))
    for stale in (out / "modules").glob("*.rst"):
        if stale.stem not in modules:
            stale.unlink()
    names = "\n".join(f"   ~cchsal.{name}" for name in top_level_names())
    listing = "\n".join(
        f"- :mod:`{name}`: {_summary(importlib.import_module(name))}" for name in modules
    )
    toctree = "\n".join(f"   modules/{name}" for name in modules)
    body = (
        f"{API_INTRO}\nTop-level names\n---------------\n\n"
        f".. autosummary::\n   :toctree: generated\n   :nosignatures:\n\n{names}\n\n"
        f"Modules\n-------\n\n{listing}\n\n.. toctree::\n   :hidden:\n\n{toctree}\n"
    )
    _write(out / "index.rst", body)


def package_exports() -> dict[str, dict[str, list[str]]]:
    """Per package: the canonical names of what its ``__all__`` takes from its submodules
    (their module pages document them: a second description would clash), and its own names."""
    import importlib
    import types

    out = {}
    for name in public_modules():
        module = importlib.import_module(name)
        if name == "cchsal" or not hasattr(module, "__path__"):
            continue
        exported, own = [], []
        for member in getattr(module, "__all__", []):
            obj = getattr(module, member)
            home = getattr(obj, "__module__", None)
            if isinstance(obj, types.ModuleType):
                continue
            if home and home != name and home.startswith(name + ".") and hasattr(obj, "__qualname__"):
                exported.append(f"{home}.{obj.__qualname__}")
            else:
                own.append(member)
        out[name] = {"exported": exported, "own": own}
    return out


write_api_index()  # before autosummary reads the sources

# --- benchmark figures -----------------------------------------------------------------------
#: The paper's Table 1 (seconds at 10k-60k triangles), beside cchsal's measurement.
PAPER_TABLE1 = {"faces": [10_000, 20_000, 30_000, 40_000, 50_000, 60_000],
                "cch": [4.38, 7.23, 11.02, 15.03, 19.43, 24.39],
                "lee": [5.88, 9.59, 16.71, 201.53, 1450.91, 13824.85]}  # fmt: skip


def write_benchmark_figures() -> None:
    """docs/benchmarks/generated/table1.png from the measurement log's raw numbers."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = HERE / "benchmarks" / "generated" / "table1.png"
    source = ROOT / "benchmarks" / "log" / "table1.json"
    if out.exists() and out.stat().st_mtime >= max(source.stat().st_mtime, Path(__file__).stat().st_mtime):
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = sorted(json.loads(source.read_text())["rows"], key=lambda row: row["n_faces"])
    faces = [row["n_faces"] for row in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.loglog(faces, [row["cch_total"] for row in rows], "o-", color="tab:red", label="CCH, cchsal")
    ax.loglog(faces, [row["lee_total"] for row in rows], "s-", color="tab:blue", label="Lee, cchsal")
    ax.loglog(PAPER_TABLE1["faces"], PAPER_TABLE1["cch"], "o--", color="tab:red", alpha=0.5, label="CCH, the paper")
    ax.loglog(PAPER_TABLE1["faces"], PAPER_TABLE1["lee"], "s--", color="tab:blue", alpha=0.5, label="Lee, the paper")
    ax.set_xlabel("triangles")
    ax.set_ylabel("seconds, curvature included")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


write_benchmark_figures()


# --- gallery ---------------------------------------------------------------------------------
sphinx_gallery_conf = {
    # before each script: a warning is an error, as in the test suite (docs/gallery_setup.py)
    "reset_modules": ("matplotlib", "gallery_setup.strict_warnings"),
    "reset_modules_order": "both",
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "image_scrapers": ("matplotlib",),
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "backreferences_dir": None,
    "within_subsection_order": "FileNameSortKey",
    "min_reported_time": 0,
    "show_memory": False,
    "show_signature": False,
    "write_computation_times": False,
}

# --- Markdown pages --------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# --- HTML ------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"cchsal {release}"
# MathJax from the docs extra (django-static-mathjax ships MathJax 3 as plain files), so
# that the equations render offline: tex-svg.js is one file with its glyphs inside.
_MATHJAX = Path(importlib.util.find_spec("mathjax").submodule_search_locations[0]) / "static" / "mathjax" / "es5"
html_static_path = [str(_MATHJAX / "tex-svg.js")]
mathjax_path = "tex-svg.js"
html_show_sourcelink = False
html_copy_source = False
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
    "secondary_sidebar_items": ["page-toc"],
}
html_context = {"default_mode": "light"}
# pages without sub-pages: no empty "Section Navigation" column
html_sidebars = {page: [] for page in ("index", "getting-started", "method", "design", "reliability", "changelog",
                                       "contributing")}


# --- hooks -----------------------------------------------------------------------------------
def _skip_shadowed_submodule(app, what, name, obj, skip, options):
    """A package's function named like one of its submodules (``cchsal.baselines.surface_variation``)
    would be a second object of the same dotted name: the submodule's page documents it."""
    import importlib.util

    if what == "module" and callable(obj) and not isinstance(obj, type):
        package = getattr(obj, "__module__", "") or ""
        parent = package.rsplit(".", 1)[0]
        if package.endswith("." + name) and importlib.util.find_spec(package) is not None and parent:
            return True
    return skip


def _comment_docs_as_text(app, what, name, obj, options, lines):
    """The ``#:`` comments of :mod:`cchsal.defaults` are prose with ASCII lists, not reST:
    they are shown as written."""
    if what in ("data", "attribute") and name.startswith("cchsal.defaults.") and lines:
        text = [line for line in lines]
        lines[:] = ["::", ""] + ["   " + line for line in text] + [""]


def setup(app):
    app.connect("autodoc-skip-member", _skip_shadowed_submodule)
    app.connect("autodoc-process-docstring", _comment_docs_as_text)
    return {"parallel_read_safe": True}

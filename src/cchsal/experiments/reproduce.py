"""``cchsal reproduce``: every figure and table of the paper, in one report.

Each step runs one figure function (:mod:`cchsal.experiments.figures`) or experiment and
returns what it wrote; :func:`reproduce` times the steps and writes ``index.md`` and
``index.html`` with each result beside the paper's caption and numbers, the parameters,
the run time and the command that remakes that step alone. A step that fails is reported
as failed, with its error, and the others still run.
"""

from __future__ import annotations

import html
import json
import os
import platform
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable
from cchsal.experiments import simplification
from cchsal.experiments.figures import FIGURES
from cchsal.experiments.methods import run_methods_experiment
from cchsal.experiments.registration import run_registration_experiment, tables_markdown
from cchsal.experiments.table1 import run_table1
from cchsal.io import atomic_open

#: The paper's captions (Wei et al., IEEE Access), quoted.
PAPER = {
    "fig1": "FIGURE 1. (a) Original mesh. (b) Shaded by Gauss curvature. (c) Lee [1] saliency. (d) Our saliency.",
    "fig2": "FIGURE 2. (a) Original bunny model. (b) The curvature co-occurrence histogram of the bunny model. "
    "Since the Gauss curvature varies in a wide range, and some bins have large occurrence, we scale H as "
    "log(1 + H) for better visualization.",
    "fig3": "FIGURE 3. Comparison of the CCHs, which are calculated under different radius r. Each curve is got "
    "by sampling from a fixed row (1850th) of CCH. (k = 3700; r = 2, 4, 6, 8 % of the model diameter.)",
    "fig4": "FIGURE 4. Salient feature detection results with different r. (a) r = 2%; (b) r = 4%; (c) r = 6%; "
    "(d) r = 8%.",
    "fig5": "FIGURE 5. The number of bins k vary with different number of clouds scale N.",
    "fig6": "FIGURE 6. Salient feature detection results. The radius r is set to 4% of the model diameter and "
    "the number of vertices N = 35947. (a) k = 1485; (b) k = 5000; (c) k = 10000.",
    "fig7": "FIGURE 7. Salient feature detection results. The number of vertices N and bins k: (a) N = 2904, "
    "k = 931; (b) N = 35947, k = 1485; (c) N = 2396, k = 890; (d) N = 72259, k = 1641; (e) N = 35406, k = 1484.",
    "fig8": "FIGURE 8. (a) Input model bunny and horse. (b) Our saliency. (c) Selected salient points, 10% were "
    "selected. (d) 95% simplified model.",
    "fig9": "FIGURE 9. The ICP registration results based on our method and Lee-QEM [1]. Applied on cow and bunny "
    "with 20° rotation angle, respectively. First column: the RMSE error of registration. Second column: the "
    "error of estimated rotation angle Δθ. P is the percentage that sampled from the original point cloud.",
    "fig10_11": "FIGURE 10. Simplify by using QEM [20], Lee-QEM [1] and our method to 1k triangles. "
    "FIGURE 11. Metro [21] to evaluate the geometric errors. First column: Max geometric errors. Second "
    "column: Mean geometric errors. (a) Cow. (b) Bunny.",
    "methods": "Not in the paper, which compares with Lee [1] only: every saliency method of cchsal on the same "
    "inputs (benchmarks/log/methods.md).",
    "table1": "TABLE 1. Computation efficiency comparison (sec). Triangles 10k / 20k / 30k / 40k / 50k / 60k; "
    "model in [1]: 5.88 / 9.59 / 16.71 / 201.53 / 1450.91 / 13824.85; ours: 4.38 / 7.23 / 11.02 / 15.03 / "
    "19.43 / 24.39.",
}


@dataclass
class StepResult:
    """One step of the report."""

    name: str
    title: str
    status: str  # "ok" or "failed: ..."
    seconds: float
    images: list = field(default_factory=list)
    markdown: str = ""
    parameters: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def _figure_step(name: str) -> Callable:
    def run(out_dir: Path, quick: bool) -> dict:

        result = FIGURES[name](out_dir, quick=quick)
        return {
            "title": result.get("title", name),
            "images": result.get("paths", []),
            "parameters": result.get("parameters", {}),
            "notes": result.get("notes", []),
        }

    return run


def _registration_step(out_dir: Path, quick: bool) -> dict:

    result = run_registration_experiment(out_dir=out_dir / "registration", quick=quick)
    images = [p for p in result.files.values() if str(p).endswith(".png")]
    return {
        "title": "Fig. 9: registration error against the kept fraction P",
        "images": images,
        "markdown": tables_markdown(result),
        "notes": list(result.notes),
    }


def _simplification_step(out_dir: Path, quick: bool) -> dict:

    result = simplification.run_simplification_experiment(out_dir=out_dir / "simplification", quick=quick)
    return {
        "title": "Figs. 10 and 11: QEM, Lee-QEM and CCH-QEM at 1k triangles, Metro errors",
        "images": list(result.images),
        "markdown": result.markdown,
        "parameters": result.parameters,
        "notes": list(result.notes),
    }


def _methods_step(out_dir: Path, quick: bool) -> dict:

    result = run_methods_experiment(out_dir / "methods", quick=quick)
    body = result["markdown"].split("\n", 2)[2]  # without the page title
    return {
        "title": "Saliency methods compared: bump precision under noise, stability, cost",
        "images": list(result["images"]),
        "markdown": body.replace("](methods.png)", "](methods/methods.png)"),
        "parameters": {"quick": quick},
        "notes": [f"page written to {out_dir / 'methods' / 'methods.md'}"],
    }


#: Inputs of the quick Table 1: three of the paper's sizes.
TABLE1_QUICK = ("bunny-10k", "bunny-30k", "bunny-60k")


def _table1_step(out_dir: Path, quick: bool) -> dict:
    """Table 1 through :func:`cchsal.experiments.table1.run_table1` (each size timed in its own process)."""

    out = out_dir / "table1" / "table1.md"
    if quick:
        # the cold compile (a subprocess compiling every kernel) is left to the full run
        result = run_table1(out, repeats=1, only=TABLE1_QUICK, cold=False)
    else:
        result = run_table1(out)
    block = result["block"]
    body = block.split("-->", 1)[1] if "-->" in block else block
    body = body.split("<!--", 1)[0]
    return {
        "title": "Table 1: run time against triangle count, Lee vs CCH",
        "markdown": body,
        "parameters": {
            "inputs": list(TABLE1_QUICK) if quick else "all",
            "repeats": 1 if quick else 3,
            "cold compile": not quick,
        },
        "notes": [f"table written to {out}"],
    }


#: Step name -> runner, in report order.
STEPS: dict[str, Callable] = {
    **{f"fig{i}": _figure_step(f"fig{i}") for i in range(1, 9)},
    "fig9": _registration_step,
    "fig10_11": _simplification_step,
    "table1": _table1_step,
    "methods": _methods_step,
}


def _run_step(name: str, out_dir: Path, quick: bool) -> StepResult:
    t0 = time.perf_counter()
    try:
        got = STEPS[name](out_dir, quick)
    except Exception as exc:  # noqa: BLE001 - a failed step is reported, the others still run
        last = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{Path(last.filename).name}:{last.lineno}"
        return StepResult(name, name, f"failed: {type(exc).__name__}: {exc} ({where})", time.perf_counter() - t0)
    images = [os.path.relpath(os.fspath(p), out_dir) for p in got.get("images", [])]
    return StepResult(
        name,
        got.get("title", name),
        "ok",
        time.perf_counter() - t0,
        images,
        got.get("markdown", ""),
        got.get("parameters", {}),
        [str(n) for n in got.get("notes", [])],
    )


def reproduce(out_dir="report", *, quick: bool = False, only=None, progress: Callable[[str], None] | None = None):
    """Run the steps and write ``out_dir/index.md`` and ``out_dir/index.html``.

    Parameters
    ----------
    out_dir : str or Path
    quick : bool
        Smaller inputs and fewer trials (a few minutes in all).
    only : sequence of str, optional
        Step names (keys of :data:`STEPS`); default all.
    progress : callable, optional
        Called with a line of text before each step.

    Returns
    -------
    list of StepResult
    """
    out_dir = Path(out_dir)
    names = list(STEPS) if not only else list(only)
    unknown = [n for n in names if n not in STEPS]
    if unknown:
        raise ValueError(f"unknown step(s) {', '.join(unknown)}; choose from {', '.join(STEPS)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    t0 = time.perf_counter()
    for name in names:
        if progress:
            progress(f"{name}: running")
        results.append(_run_step(name, out_dir, quick))
        if progress:
            progress(f"{name}: {results[-1].status} ({results[-1].seconds:.1f} s)")
    total = time.perf_counter() - t0
    _write_reports(out_dir, results, quick, total)
    return results


def _command(name: str, quick: bool, out_dir: Path) -> str:
    return f"cchsal reproduce --only {name} --out {out_dir}" + (" --quick" if quick else "")


def _machine() -> str:
    import numba

    return (
        f"{platform.node()} · {os.cpu_count()} cores · Python {platform.python_version()} · "
        f"numba {numba.__version__} ({numba.get_num_threads()} threads)"
    )


def _write_reports(out_dir: Path, results, quick: bool, total: float) -> None:

    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    mode = "quick" if quick else "full"
    md = [
        "# cchsal: reproduction of Wei et al., *Surface Saliency Detection Based on Curvature "
        "Co-Occurrence Histograms*",
        "",
        f"Run {stamp}, {mode} mode, {total:.0f} s in all, on {_machine()}.",
        f"Remake everything: `cchsal reproduce --out {out_dir}" + (" --quick`" if quick else "`") + ".",
        "",
    ]
    for r in results:
        md += [f"## {r.name}: {r.title}", "", f"*Paper:* {PAPER.get(r.name, '')}", ""]
        md += [f"Status: **{r.status}**, {r.seconds:.1f} s. Remake: `{_command(r.name, quick, out_dir)}`", ""]
        md += [f"![{r.name}]({img})" for img in r.images]
        if r.images:
            md.append("")
        if r.markdown:
            md += [r.markdown.strip(), ""]
        if r.parameters:
            md += ["Parameters: `" + json.dumps(r.parameters, default=str) + "`", ""]
        md += [f"- {n}" for n in r.notes]
        if r.notes:
            md.append("")
    with atomic_open(os.fspath(out_dir / "index.md")) as handle:
        handle.write("\n".join(md).encode())

    body = [
        "<!doctype html><html><head><meta charset='utf-8'><title>cchsal reproduction</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "img{max-width:100%;border:1px solid #ddd;margin:.5em 0}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%}.paper{color:#555;font-style:italic}"
        ".failed{color:#b00}code{background:#f4f4f4}</style></head><body>",
        "<h1>cchsal: reproduction of Wei et al., <i>Surface Saliency Detection Based on Curvature "
        "Co-Occurrence Histograms</i></h1>",
        f"<p>Run {stamp}, {mode} mode, {total:.0f} s in all, on {html.escape(_machine())}.</p>",
    ]
    for r in results:
        cls = "" if r.status == "ok" else " class='failed'"
        body.append(f"<h2>{html.escape(r.name)}: {html.escape(r.title)}</h2>")
        body.append(f"<p class='paper'>Paper: {html.escape(PAPER.get(r.name, ''))}</p>")
        body.append(
            f"<p{cls}>Status: <b>{html.escape(r.status)}</b>, {r.seconds:.1f} s. Remake: "
            f"<code>{html.escape(_command(r.name, quick, out_dir))}</code></p>"
        )
        body += [f"<img src='{html.escape(img)}' alt='{html.escape(r.name)}'>" for img in r.images]
        if r.markdown:
            body.append(_markdown_to_html(r.markdown))
        if r.parameters:
            body.append(f"<p>Parameters: <code>{html.escape(json.dumps(r.parameters, default=str))}</code></p>")
        if r.notes:
            body.append("<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in r.notes) + "</ul>")
    body.append("</body></html>")
    with atomic_open(os.fspath(out_dir / "index.html")) as handle:
        handle.write("\n".join(body).encode())


def _markdown_to_html(text: str) -> str:
    """Pipe tables and headings to HTML; other lines as paragraphs (enough for our tables)."""
    out, table = [], []

    def flush():
        if not table:
            return
        rows = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
        cells = [[html.escape(c.strip()) for c in r.strip().strip("|").split("|")] for r in rows]
        out.append("<table>")
        for i, row in enumerate(cells):
            tag = "th" if i == 0 else "td"
            out.append("<tr>" + "".join(f"<{tag}>{c}</{tag}>" for c in row) + "</tr>")
        out.append("</table>")
        table.clear()

    for line in text.splitlines():
        if line.strip().startswith("|"):
            table.append(line)
            continue
        flush()
        stripped = line.strip()
        if not stripped:
            continue
        level = len(stripped) - len(stripped.lstrip("#"))
        if 0 < level <= 6:
            out.append(f"<h{level + 2}>{html.escape(stripped[level:].strip())}</h{level + 2}>")
        else:
            out.append(f"<p>{html.escape(stripped)}</p>")
    flush()
    return "\n".join(out)

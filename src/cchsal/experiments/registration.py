"""The paper's registration experiment (III-B, Fig. 9), extended.

For each model ``V`` and kept fraction ``P``: choose ``D(V)`` by a sampler, rotate it by
θ about an axis through the centroid (eq. 6), register it back onto all of ``V`` with
point-to-point ICP from the identity, and score the estimate (docs/method.rst, section 'Registration protocol'). Samplers:

- ``cch``: CCH saliency (the pipeline's default curvature and quantization), weighted
  sampling without replacement (the default of docs/method.rst, section 'Registration protocol');
- ``cch[<curvature>,<quantization>]``: CCH with each curvature estimator
  (``angle_defect``, ``quadric``) and quantization (``uniform``, ``clipped``); a variant
  whose saliency is identical to the default's is not run twice (recorded in the notes);
- ``lee``: Lee et al. 2005 mesh saliency, weighted sampling;
- ``uniform``: uniform random subset; ``voxel``: voxel-grid downsampling, the point
  nearest each voxel's centroid, voxel size bisected to about ``P``.

Two variants. *Clean*: θ = 20° (the paper's), no noise, over the paper's default axis
(1, 1, 1)/√3 and random axes (fixed seed). *Hard*: Gaussian noise of σ = 0.2 % of the
bbox diagonal on the source and θ = 20°, 30°, 45°, for the four main samplers; a trial
*fails* when the residual rotation angle of ``R̂ R_θ`` exceeds 1°.

Trial ``t`` uses axis ``t`` (axis 0 is the paper's) and sampling seed ``t``, so the
spread over trials includes both the axis and the random draw of the sample.

Outputs in ``out_dir``: ``registration_trials.csv`` (one row per ICP run),
``registration_summary.csv`` (mean and standard deviation per setting),
``registration_failures.csv`` (where each sampler starts to fail), ``registration_tables.md``
(the tables of benchmarks/log/results-registration.md), ``fig9_registration.png`` (RMSE and Δθ
against P from 50 % to 90 %, the layout of the paper's Fig. 9) and
``registration_sweep.png`` (residual angle and RMSE over the whole range of P, clean and
hard).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

import cchsal.data
import cchsal._optional as extras
from cchsal._validate import positive_int
from cchsal.errors import InputError
from cchsal.experiments import ExperimentResult
from cchsal.registration import ICPTarget, registration_trial
from cchsal.sampling import sample_by_saliency, sample_uniform, sample_voxel
from cchsal.io import read
from cchsal.pipeline import saliency as pipeline_saliency

#: The shipped models (:mod:`cchsal.data`, whose README gives their provenance).
MODEL_FILES = cchsal.data.MODELS
#: The paper's sweep (50 % to 90 %) plus the sparse end, where samplings differ.
FRACTIONS = (0.01, 0.02, 0.05, 0.10, 0.50, 0.60, 0.70, 0.80, 0.90)
#: Hard variant: rotation angles and source noise (fraction of the bbox diagonal).
HARD_ANGLES = (20.0, 30.0, 45.0)
HARD_NOISE_SIGMA = 0.002
#: A trial whose residual rotation exceeds this (degrees) has failed.
FAIL_RESIDUAL_DEG = 1.0
#: Trials (axes) per model and variant in the full run. Axis 0 is the paper's. The bigger
#: models get fewer, to keep the whole run near 15 minutes on two cores.
CLEAN_TRIALS = {"cow": 11, "bunny": 6, "horse": 6}
HARD_TRIALS = {"cow": 11, "bunny": 5, "horse": 5}
#: Hard-variant fractions for the bigger models: ICP time grows with P, failures live at small P.
HARD_FRACTIONS_BIG = (0.01, 0.02, 0.05, 0.10, 0.50, 0.90)
#: quick=True: one small model, a few fractions and trials, the 45-degree hard case.
QUICK = {"models": ("cow",), "fractions": (0.01, 0.05, 0.50, 0.90), "trials": 3, "hard_angles": (45.0,)}
#: CCH variants besides the pipeline default: curvature estimator x quantization.
CCH_VARIANTS = (
    ("angle_defect", "uniform"),
    ("angle_defect", "clipped"),
    ("quadric", "uniform"),
    ("quadric", "clipped"),
)
#: Samplers of the hard variant.
MAIN_SAMPLERS = ("cch", "lee", "uniform", "voxel")
#: Column order of registration_trials.csv.
TRIAL_COLUMNS = (
    "model", "variant", "sampler", "fraction", "n_points", "n_sampled", "trial", "axis_x", "axis_y",
    "axis_z", "angle_deg", "noise_sigma", "rmse", "rmse_transform", "delta_theta_deg",
    "residual_angle_deg", "translation_error", "icp_rmse", "icp_iterations", "icp_converged",
    "failed", "icp_seconds",
)  # fmt: skip
SUMMARY_METRICS = ("rmse", "rmse_transform", "delta_theta_deg", "residual_angle_deg")


@dataclass
class RegistrationExperiment(ExperimentResult):
    """What :func:`run_registration_experiment` measured and wrote.

    Attributes
    ----------
    notes, files, seconds, parameters, timings
        As in :class:`cchsal.experiments.ExperimentResult`.
    trials : list of dict
        One row per ICP run (columns :data:`TRIAL_COLUMNS`).
    summary : list of dict
        Mean, standard deviation and failure count per (model, variant, angle, sampler,
        fraction).
    failures : list of dict
        Per (model, variant, angle, sampler): the largest fraction with a failed trial
        and the smallest fraction from which every trial up to 90 % succeeds.
    saliency_seconds : dict
        ``(model, sampler) -> seconds`` spent computing the saliency.
    """

    trials: list = field(default_factory=list)
    summary: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    saliency_seconds: dict = field(default_factory=dict)


def random_axes(count: int, seed: int = 0) -> np.ndarray:
    """``count`` unit axes: the paper's (1, 1, 1)/√3 first, then uniform random directions.

    Parameters
    ----------
    count : int
        Number of axes, >= 1.
    seed : int
        Seed of the random directions.

    Returns
    -------
    (count, 3) float64
    """
    axes = np.empty((count, 3))
    axes[0] = 1.0 / np.sqrt(3.0)
    directions = np.random.default_rng(seed).normal(size=(max(count - 1, 0), 3))
    axes[1:] = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    return axes


def _saliency_samplers(points, faces, note: Callable[[str], None], timings: dict, model: str):
    """name -> saliency for every saliency-based sampler that can run here."""
    samplers = {}

    def attempt(name, **options):
        start = time.perf_counter()
        try:
            values = pipeline_saliency(points, faces, **options)
        except (ImportError, NotImplementedError, ValueError, TypeError) as exc:
            note(f"{model}: sampler {name} skipped: {type(exc).__name__}: {exc}")
            return None
        timings[(model, name)] = time.perf_counter() - start
        return np.asarray(values, dtype=np.float64)

    default = attempt("cch", method="cch-paper")
    if default is not None:
        samplers["cch"] = default
    for curvature_method, quantization in CCH_VARIANTS:
        name = f"cch[{curvature_method},{quantization}]"
        values = attempt(name, method="cch-paper", curvature=curvature_method, quantization=quantization)
        if values is None:
            continue
        if default is not None and np.array_equal(values, default):
            note(f"{model}: {name} gives the same saliency as the default cch; not run twice")
            continue
        samplers[name] = values
    lee = attempt("lee", method="lee")
    if lee is not None:
        samplers["lee"] = lee
    return samplers


def _sample(sampler: str, saliency: dict, points: np.ndarray, fraction: float, rng, voxel_cache: dict):
    if sampler == "uniform":
        return sample_uniform(points.shape[0], fraction, rng=rng)
    if sampler == "voxel":  # deterministic: computed once per fraction
        if fraction not in voxel_cache:
            voxel_cache[fraction] = sample_voxel(points, fraction)
        return voxel_cache[fraction]
    return sample_by_saliency(saliency[sampler], fraction, mode="weighted", rng=rng)


def _trial_row(model, variant, sampler, fraction, trial, axis, outcome, seconds):
    row = {
        "model": model, "variant": variant, "sampler": sampler, "fraction": fraction,
        "n_points": outcome["n_points"], "n_sampled": outcome["n_sampled"], "trial": trial,
        "axis_x": axis[0], "axis_y": axis[1], "axis_z": axis[2], "angle_deg": outcome["angle_deg"],
        "noise_sigma": outcome["noise_sigma"], "icp_rmse": outcome["icp_rmse"],
        "icp_iterations": outcome["icp_iterations"], "icp_converged": outcome["icp_converged"],
        "failed": bool(outcome["residual_angle_deg"] > FAIL_RESIDUAL_DEG), "icp_seconds": seconds,
    }  # fmt: skip
    for key in ("rmse", "rmse_transform", "delta_theta_deg", "residual_angle_deg", "translation_error"):
        row[key] = outcome[key]
    return row


def _summarize(trials: list) -> list:
    groups: dict = {}
    for row in trials:
        key = (row["model"], row["variant"], row["angle_deg"], row["sampler"], row["fraction"])
        groups.setdefault(key, []).append(row)
    summary = []
    for (model, variant, angle, sampler, fraction), rows in groups.items():
        entry = {
            "model": model, "variant": variant, "angle_deg": angle, "sampler": sampler,
            "fraction": fraction, "n_trials": len(rows),
            "n_sampled_mean": float(np.mean([r["n_sampled"] for r in rows])),
            "n_failed": int(sum(r["failed"] for r in rows)),
            "icp_seconds_mean": float(np.mean([r["icp_seconds"] for r in rows])),
        }  # fmt: skip
        for metric in SUMMARY_METRICS:
            values = np.array([r[metric] for r in rows], dtype=np.float64)
            entry[f"{metric}_mean"] = float(values.mean())
            entry[f"{metric}_std"] = float(values.std(ddof=1)) if values.size > 1 else 0.0
            entry[f"{metric}_max"] = float(values.max())
        summary.append(entry)
    return summary


def _failure_onsets(summary: list) -> list:
    groups: dict = {}
    for entry in summary:
        key = (entry["model"], entry["variant"], entry["angle_deg"], entry["sampler"])
        groups.setdefault(key, []).append(entry)
    onsets = []
    for (model, variant, angle, sampler), entries in groups.items():
        entries.sort(key=lambda e: e["fraction"])
        failed = [e["fraction"] for e in entries if e["n_failed"] > 0]
        largest_failing = max(failed) if failed else None
        # Smallest P from which every tested P (up to the largest) has no failed trial.
        reliable = None
        for entry in reversed(entries):
            if entry["n_failed"] > 0:
                break
            reliable = entry["fraction"]
        onsets.append({
            "model": model, "variant": variant, "angle_deg": angle, "sampler": sampler,
            "largest_failing_fraction": largest_failing, "reliable_from_fraction": reliable,
            "failed_trials": int(sum(e["n_failed"] for e in entries)),
            "trials": int(sum(e["n_trials"] for e in entries)),
        })  # fmt: skip
    return onsets


def _write_csv(path: Path, rows: list, columns=None) -> None:
    columns = list(columns or (rows[0].keys() if rows else []))
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})


def _percent(fraction) -> str:
    return "—" if fraction is None else f"{100 * fraction:g} %"


def _samplers_in(summary, model, variant):
    seen = []
    for entry in summary:
        if entry["model"] == model and entry["variant"] == variant and entry["sampler"] not in seen:
            seen.append(entry["sampler"])
    return seen


def tables_markdown(result: RegistrationExperiment) -> str:
    """Markdown tables of a run: the clean sweep per model, the hard variant's failures.

    Parameters
    ----------
    result : RegistrationExperiment

    Returns
    -------
    str
    """
    lines = []
    lookup = {(e["model"], e["variant"], e["angle_deg"], e["sampler"], e["fraction"]): e for e in result.summary}
    models = list(dict.fromkeys(e["model"] for e in result.summary))
    for model in models:
        for variant, angles in (("clean", (20.0,)), ("hard", sorted({e["angle_deg"] for e in result.summary
                                                                         if e["model"] == model and e["variant"] == "hard"}))):  # fmt: skip
            samplers = _samplers_in(result.summary, model, variant)
            for angle in angles:
                fractions = sorted({e["fraction"] for e in result.summary
                                    if e["model"] == model and e["variant"] == variant and e["angle_deg"] == angle})  # fmt: skip
                if not fractions:
                    continue
                trials = lookup[(model, variant, angle, samplers[0], fractions[0])]["n_trials"]
                noise = "no noise" if variant == "clean" else f"noise σ = {100 * HARD_NOISE_SIGMA:g} % of the diagonal"
                lines.append(f"#### {model}, θ = {angle:g}°, {noise}, {trials} axes")
                lines.append("")
                # With noise the paper's RMSE sits on the noise floor (about sqrt(3) sigma
                # for every sampler), so the hard tables show the transform's own error.
                rmse_row = (
                    ("rmse", "RMSE / bbox diagonal (mean ± std)")
                    if variant == "clean"
                    else ("rmse_transform", "transform RMSE / bbox diagonal, |T̂·T·v − v| without the noise (mean ± std)")
                )
                for metric, label in (
                    rmse_row,
                    ("delta_theta_deg", "Δθ in degrees (mean ± std)"),
                    ("residual_angle_deg", "residual angle of R̂·R_θ in degrees (mean ± std; failed trials)"),
                ):
                    lines.append(f"{label}:")
                    lines.append("")
                    lines.append("| P | " + " | ".join(samplers) + " |")
                    lines.append("|---" * (len(samplers) + 1) + "|")
                    for fraction in fractions:
                        cells = []
                        for sampler in samplers:
                            entry = lookup.get((model, variant, angle, sampler, fraction))
                            if entry is None:
                                cells.append("")
                                continue
                            cell = f"{entry[metric + '_mean']:.2e} ± {entry[metric + '_std']:.1e}"
                            if metric == "residual_angle_deg" and entry["n_failed"]:
                                cell += f" ({entry['n_failed']}/{entry['n_trials']} failed)"
                            cells.append(cell)
                        lines.append(f"| {100 * fraction:g} % | " + " | ".join(cells) + " |")
                    lines.append("")
    lines.append("#### Where each sampling starts to fail (residual angle > 1°)")
    lines.append("")
    lines.append("| model | variant | θ | sampler | failed trials | largest P with a failure | reliable from P |")
    lines.append("|---|---|---|---|---|---|---|")
    for entry in result.failures:
        lines.append(
            f"| {entry['model']} | {entry['variant']} | {entry['angle_deg']:g}° | {entry['sampler']} | "
            f"{entry['failed_trials']}/{entry['trials']} | {_percent(entry['largest_failing_fraction'])} | "
            f"{_percent(entry['reliable_from_fraction'])} |"
        )
    lines.append("")
    if result.saliency_seconds:
        lines.append("Saliency time per model and sampler (s): " + ", ".join(
            f"{model}/{sampler} {seconds:.1f}" for (model, sampler), seconds in result.saliency_seconds.items()
        ) + ".")  # fmt: skip
        lines.append("")
    if result.notes:
        lines.append("Notes:")
        lines.append("")
        lines.extend(f"- {note}" for note in result.notes)
        lines.append("")
    return "\n".join(lines)


def _legend(axis) -> None:
    """A legend, unless the panel has no data (a setting that was not run)."""
    if axis.get_legend_handles_labels()[0]:
        axis.legend(fontsize=7)


def _plot(result: RegistrationExperiment, out_dir: Path) -> dict:
    """Fig. 9-style plots; matplotlib's object API, so no global backend is touched."""
    extras.require("matplotlib", "The registration plots")
    from matplotlib.figure import Figure

    files = {}
    models = list(dict.fromkeys(e["model"] for e in result.summary))
    floor = 1e-17  # exact recoveries (0 or ~1e-16) drawn at the bottom of a log axis

    def series(model, variant, angle, sampler, metric, fractions=None):
        entries = sorted(
            (e for e in result.summary if e["model"] == model and e["variant"] == variant
             and e["angle_deg"] == angle and e["sampler"] == sampler
             and (fractions is None or e["fraction"] in fractions)),
            key=lambda e: e["fraction"],
        )  # fmt: skip
        x = np.array([100 * e["fraction"] for e in entries])
        y = np.maximum(np.array([e[metric + "_mean"] for e in entries]), floor)
        spread = np.array([e[metric + "_std"] for e in entries])
        return x, y, spread

    paper_range = tuple(f for f in FRACTIONS if f >= 0.5)
    # Left pair: the paper's protocol. Right pair: the same at 20 degrees with noise, where
    # the samplings differ at all (without noise every one of them is exact at these P).
    panels = (
        ("clean", "rmse", "RMSE / bbox diagonal", "no noise"),
        ("clean", "delta_theta_deg", "Δθ (degrees)", "no noise"),
        ("hard", "rmse_transform", "transform RMSE / bbox diagonal", f"σ = {100 * HARD_NOISE_SIGMA:g} %"),
        ("hard", "delta_theta_deg", "Δθ (degrees)", f"σ = {100 * HARD_NOISE_SIGMA:g} %"),
    )
    figure = Figure(figsize=(18, 3.4 * len(models)), layout="constrained")
    axes = figure.subplots(len(models), len(panels), squeeze=False)
    for row, model in enumerate(models):
        for column, (variant, metric, label, noise) in enumerate(panels):
            axis = axes[row, column]
            for sampler in _samplers_in(result.summary, model, variant):
                x, y, spread = series(model, variant, 20.0, sampler, metric, paper_range)
                if x.size:
                    axis.errorbar(x, y, yerr=spread, marker="o", capsize=3, label=sampler)
            axis.set_yscale("log")
            axis.set_xlabel("P (% of points kept)")
            axis.set_ylabel(label)
            axis.set_title(f"{model}: θ = 20°, {noise}")
            axis.grid(True, which="both", alpha=0.3)
            if column in (1, 3):
                _legend(axis)
    files["fig9"] = out_dir / "fig9_registration.png"
    figure.savefig(files["fig9"], dpi=120)

    settings = [("clean", 20.0)] + sorted({("hard", e["angle_deg"]) for e in result.summary if e["variant"] == "hard"})
    figure = Figure(figsize=(4 * len(settings), 3.2 * 2 * len(models)), layout="constrained")
    axes = figure.subplots(2 * len(models), len(settings), squeeze=False)
    for row, model in enumerate(models):
        for column, (variant, angle) in enumerate(settings):
            for offset, (metric, label) in enumerate(
                (("residual_angle_deg", "residual angle (degrees)"), ("rmse_transform", "transform RMSE / diagonal"))
            ):
                axis = axes[2 * row + offset, column]
                for sampler in _samplers_in(result.summary, model, variant):
                    if variant == "clean" and sampler not in MAIN_SAMPLERS:
                        continue
                    x, y, spread = series(model, variant, angle, sampler, metric)
                    if x.size:
                        axis.errorbar(x, y, yerr=spread, marker="o", capsize=3, label=sampler)
                if offset == 0:
                    axis.axhline(FAIL_RESIDUAL_DEG, color="grey", linestyle="--", linewidth=0.8)
                axis.set_xscale("log")
                axis.set_yscale("log")
                axis.set_xlabel("P (% of points kept)")
                axis.set_ylabel(label)
                noise = "no noise" if variant == "clean" else f"σ = {100 * HARD_NOISE_SIGMA:g} %"
                axis.set_title(f"{model}: θ = {angle:g}°, {noise}", fontsize=9)
                axis.grid(True, which="both", alpha=0.3)
        _legend(axes[2 * row, 0])
    files["sweep"] = out_dir / "registration_sweep.png"
    figure.savefig(files["sweep"], dpi=100)
    return files


def run_registration_experiment(
    models=None,
    out_dir="report/registration",
    fractions=None,
    quick: bool = False,
    *,
    trials: int | None = None,
    hard_angles=None,
    data_dir=None,
    seed: int = 0,
    plots: bool = True,
    progress: Callable[[str], None] | None = None,
) -> RegistrationExperiment:
    """Run the registration experiment and write its CSV files, tables and plots.

    Parameters
    ----------
    models : sequence of str, optional
        Names in :data:`MODEL_FILES` or paths to mesh files; default cow, bunny, horse
        (``quick``: cow).
    out_dir : str or Path
        Where the outputs go (created if missing).
    fractions : sequence of float, optional
        Kept fractions P of the clean sweep; default :data:`FRACTIONS` (``quick``: 1 %, 5 %,
        50 %, 90 %). The hard variant uses them too, or those of them in
        :data:`HARD_FRACTIONS_BIG` for the bunny and the horse.
    quick : bool
        A run of a few seconds to a minute with the :data:`QUICK` settings for whatever
        ``models``, ``fractions``, ``trials`` and ``hard_angles`` leave unset.
    trials : int, optional
        Axes per setting, overriding :data:`CLEAN_TRIALS` and :data:`HARD_TRIALS`.
    hard_angles : sequence of float, optional
        Angles of the hard variant; default :data:`HARD_ANGLES` (``quick``: 45°). An empty
        sequence skips the hard variant.
    data_dir : str or Path, optional
        Where the model files are; default :mod:`cchsal.data`.
    seed : int
        Seed of the random axes and of every sample and noise draw.
    plots : bool
        Write the PNG plots (needs matplotlib).
    progress : callable, optional
        Called with one line of text per finished setting (the CLI prints it).

    Returns
    -------
    RegistrationExperiment

    Raises
    ------
    cchsal.InputError
        A model that is neither a name of :data:`MODEL_FILES` nor a file, or a file that
        cannot be read; checked for every model before the first one runs.
    ValueError, TypeError
        A fraction outside (0, 1], ``trials`` not an integer >= 1.
    ImportError
        small_gicp (registration) or matplotlib (``plots``) missing.
    """
    start = time.perf_counter()
    report = progress or (lambda message: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if models is None:
        models = QUICK["models"] if quick else tuple(MODEL_FILES)
    for model in models:  # every input checked before the first model runs
        if model not in MODEL_FILES and not Path(model).is_file():
            raise InputError(f"{model}: not one of {', '.join(MODEL_FILES)} and no such file")
    if fractions is None:
        fractions = QUICK["fractions"] if quick else FRACTIONS
    fractions = tuple(float(f) for f in fractions)
    for fraction in fractions:
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fractions must be in (0, 1]; got {fraction:g}")
    if hard_angles is None:
        hard_angles = QUICK["hard_angles"] if quick else HARD_ANGLES
    if trials is None and quick:
        trials = QUICK["trials"]
    if trials is not None:
        trials = positive_int(trials, "trials")


    result = RegistrationExperiment()
    note = result.notes.append
    for model_index, model in enumerate(models):
        if model not in MODEL_FILES:
            path = Path(model)
        elif data_dir is None:
            path = cchsal.data.path(model)
        else:
            path = Path(data_dir) / MODEL_FILES[model]
        name = model if model in MODEL_FILES else path.stem
        surface = read(str(path))
        points, faces = surface.points, surface.faces
        clean_trials = trials or CLEAN_TRIALS.get(name, 5)
        hard_trials = trials or HARD_TRIALS.get(name, 3)
        hard_fractions = fractions
        if not quick and name in ("bunny", "horse"):
            hard_fractions = tuple(f for f in fractions if f in HARD_FRACTIONS_BIG) or fractions
        hard_text = (
            f"hard variant over {hard_trials} axes at P = {', '.join(f'{100 * f:g} %' for f in hard_fractions)}"
            if hard_angles
            else "no hard variant"
        )
        note(f"{name}: {points.shape[0]} points; clean variant over {clean_trials} axes, {hard_text}")
        saliency = _saliency_samplers(points, faces, note, result.saliency_seconds, name)
        report(f"{name}: saliency samplers ready: {', '.join(saliency) or 'none'}")
        samplers = list(saliency) + ["uniform", "voxel"]
        target = ICPTarget(points)
        voxel_cache: dict = {}
        axes = random_axes(max(clean_trials, hard_trials), seed)
        settings = [("clean", 20.0, 0.0, samplers, fractions, clean_trials)]
        hard_samplers = [s for s in MAIN_SAMPLERS if s in samplers]
        settings += [("hard", angle, HARD_NOISE_SIGMA, hard_samplers, hard_fractions, hard_trials) for angle in hard_angles]
        for variant, angle, noise, chosen, setting_fractions, n_trials in settings:
            for sampler in chosen:
                for fraction in setting_fractions:
                    for trial in range(n_trials):
                        sample_rng = np.random.default_rng([seed, model_index, trial])
                        indices = _sample(sampler, saliency, points, fraction, sample_rng, voxel_cache)
                        clock = time.perf_counter()
                        outcome = registration_trial(
                            points, indices, angle_deg=angle, axis=axes[trial], noise_sigma=noise,
                            rng=np.random.default_rng([seed, model_index, trial, int(angle)]), icp_target=target,
                        )  # fmt: skip
                        seconds = time.perf_counter() - clock
                        result.trials.append(
                            _trial_row(name, variant, sampler, fraction, trial, axes[trial], outcome, seconds)
                        )
                report(f"{name}: {variant} θ={angle:g}° {sampler} done ({time.perf_counter() - start:.0f} s)")

    result.summary = _summarize(result.trials)
    result.failures = _failure_onsets(result.summary)
    result.files["trials"] = out_dir / "registration_trials.csv"
    _write_csv(result.files["trials"], result.trials, TRIAL_COLUMNS)
    result.files["summary"] = out_dir / "registration_summary.csv"
    _write_csv(result.files["summary"], result.summary)
    result.files["failures"] = out_dir / "registration_failures.csv"
    _write_csv(result.files["failures"], result.failures)
    if plots:
        result.files.update(_plot(result, out_dir))
    result.seconds = time.perf_counter() - start
    result.notes.append(f"wall time {result.seconds:.0f} s")
    result.files["tables"] = out_dir / "registration_tables.md"
    result.files["tables"].write_text(tables_markdown(result))
    return result

"""ICP and the registration protocol of cchsal.registration (paper III-B, docs/method.rst, section 'Registration protocol')."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import cchsal.data
from cchsal.registration import (
    ICPTarget,
    apply_transform,
    register,
    registration_errors,
    registration_trial,
    rotation_about_axis,
    rotation_angle_deg,
)
from cchsal.sampling import sample_by_saliency, sample_count, sample_uniform

#: Only ICP needs small_gicp; the transforms and the error measures do not.
needs_small_gicp = pytest.mark.skipif(
    importlib.util.find_spec("small_gicp") is None, reason="ICP needs small_gicp: pip install 'cchsal[register]'"
)

@pytest.fixture(scope="module")
def bunny_points():
    igl = pytest.importorskip("igl")
    vertices, _ = igl.read_triangle_mesh(str(cchsal.data.path("stanford-bunny.obj")))
    return np.ascontiguousarray(vertices, dtype=np.float64)


def _diagonal(points):
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def _random_rigid(rng, max_angle_deg, max_shift):
    """A random rotation of at most ``max_angle_deg`` about a random axis through a random
    point, followed by a random translation of length at most ``max_shift``."""
    axis = rng.normal(size=3)
    angle = rng.uniform(0.3, 1.0) * max_angle_deg
    transform = rotation_about_axis(axis, angle, rng.normal(size=3) * 0.01)
    direction = rng.normal(size=3)
    transform[:3, 3] += direction / np.linalg.norm(direction) * rng.uniform(0, max_shift)
    return transform, angle


# ----------------------------------------------------------------- transforms


def test_rotation_about_axis_matches_rodrigues_from_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    for _ in range(10):
        axis, angle, center = rng.normal(size=3), rng.uniform(-180, 180), rng.normal(size=3)
        transform = rotation_about_axis(axis, angle, center)
        expected = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(angle)).as_matrix()
        np.testing.assert_allclose(transform[:3, :3], expected, atol=1e-12)
        np.testing.assert_allclose(transform @ np.append(center, 1.0), np.append(center, 1.0), atol=1e-12)
        points = rng.normal(size=(5, 3))
        np.testing.assert_allclose(apply_transform(transform, points), (points - center) @ expected.T + center)


def test_rotation_angle_matches_scipy_and_is_accurate_near_zero():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    for rotation in Rotation.random(20, random_state=6):
        assert rotation_angle_deg(rotation.as_matrix()) == pytest.approx(np.degrees(rotation.magnitude()), abs=1e-10)
    for angle in (1e-9, 1e-5, 0.1, 90.0, 179.9, 180.0):
        transform = rotation_about_axis(rng.normal(size=3), angle, rng.normal(size=3))
        assert rotation_angle_deg(transform) == pytest.approx(angle, rel=1e-7, abs=1e-12)
    assert rotation_angle_deg(np.eye(3)) == 0.0


def test_transform_errors():
    with pytest.raises(ValueError, match="axis must be a non-zero vector"):
        rotation_about_axis((0, 0, 0), 10.0)
    with pytest.raises(ValueError, match=r"axis must have shape \(3,\); got \(2,\)"):
        rotation_about_axis((1, 0), 10.0)
    with pytest.raises(ValueError, match="center must be finite"):
        rotation_about_axis((1, 0, 0), 10.0, (0, np.nan, 0))
    with pytest.raises(ValueError, match="angle_deg must be a finite number"):
        rotation_about_axis((1, 0, 0), np.inf)
    with pytest.raises(ValueError, match=r"rotation must have shape \(3, 3\) or \(4, 4\); got \(2, 2\)"):
        rotation_angle_deg(np.eye(2))
    with pytest.raises(ValueError, match=r"rotation must be a rotation \(R\^T R = I\)"):
        rotation_angle_deg(2 * np.eye(3))
    with pytest.raises(ValueError, match=r"rotation must be a proper rotation \(det R = \+1\)"):
        rotation_angle_deg(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="rotation has NaN or infinite entries"):
        rotation_angle_deg(np.full((3, 3), np.nan))
    bad_row = np.eye(4)
    bad_row[3, 0] = 1.0
    with pytest.raises(ValueError, match=r"transform must have last row \(0, 0, 0, 1\)"):
        apply_transform(bad_row, np.zeros((1, 3)))


# ----------------------------------------------------------------- ICP


@needs_small_gicp
def test_icp_recovers_a_known_random_rigid_transform_of_a_sampled_bunny(bunny_points):
    rng = np.random.default_rng(20)
    diagonal = _diagonal(bunny_points)
    target = ICPTarget(bunny_points)
    for trial in range(3):
        transform_true, _ = _random_rigid(rng, max_angle_deg=20.0, max_shift=0.02 * diagonal)
        saliency = rng.random(bunny_points.shape[0])
        kept = sample_by_saliency(saliency, 0.1, rng=trial)
        source = apply_transform(transform_true, bunny_points[kept])
        transform_est, rmse = register(source, bunny_points)
        errors = registration_errors(bunny_points[kept], transform_true, transform_est, diagonal=diagonal)
        assert errors["residual_angle_deg"] < 0.1
        assert errors["delta_theta_deg"] < 0.1
        assert errors["rmse"] < 1e-4
        assert rmse / diagonal < 1e-4
        # The prepared target gives the same answer.
        again = target.align(source)
        np.testing.assert_allclose(again.transform, transform_est, atol=1e-12)
        assert again.n_inliers == kept.size


@needs_small_gicp
def test_icp_maps_source_onto_target_and_honors_init():
    grid = np.stack(np.meshgrid(*[np.linspace(0.0, 1.0, 8)] * 3), axis=-1).reshape(-1, 3)
    grid = grid * [1.0, 0.6, 0.3]  # anisotropic, so the rotation is well defined
    transform_true = rotation_about_axis((0.2, 1.0, 0.4), 50.0, grid.mean(axis=0))
    source = apply_transform(transform_true, grid)
    inverse = np.linalg.inv(transform_true)
    # A start 2 degrees off the answer, about another axis, converges to the answer.
    init = rotation_about_axis((1.0, 0.0, 0.0), 2.0, grid.mean(axis=0)) @ inverse
    transform_est, rmse = register(source, grid, init=init)
    np.testing.assert_allclose(transform_est, inverse, atol=1e-8)
    assert rmse < 1e-9
    np.testing.assert_allclose(apply_transform(transform_est, source), grid, atol=1e-8)


@needs_small_gicp
def test_register_returns_the_icp_result_that_unpacks_as_transform_and_rmse():
    from cchsal.registration import ICPResult

    grid = np.stack(np.meshgrid(*[np.linspace(0.0, 1.0, 5)] * 3), axis=-1).reshape(-1, 3)
    result = register(grid + [0.01, 0.0, 0.0], grid)
    assert isinstance(result, ICPResult) and result.converged and result.n_inliers == len(grid)
    transform, rmse = result
    assert transform is result.transform and rmse == result.rmse
    np.testing.assert_allclose(transform[:3, 3], [-0.01, 0.0, 0.0], atol=1e-9)


@needs_small_gicp
def test_icp_with_no_pair_within_the_correspondence_distance_reports_inf():
    grid = np.stack(np.meshgrid(*[np.linspace(0.0, 1.0, 5)] * 3), axis=-1).reshape(-1, 3)
    result = ICPTarget(grid).align(grid + [5.0, 0.0, 0.0], max_correspondence_distance=0.01)
    assert result.rmse == np.inf and result.n_inliers == 0


@needs_small_gicp
def test_icp_tightened_epsilon_beats_small_gicp_default(bunny_points):
    """small_gicp's default epsilons (0.1 degree, 1e-3 scene units) stop early on the
    bunny, whose diagonal is 0.27 units; ours go on to the exact answer."""
    kept = sample_uniform(bunny_points.shape[0], 0.01, rng=1)
    transform_true = rotation_about_axis((1, 1, 1), 20.0, bunny_points.mean(axis=0))
    source = apply_transform(transform_true, bunny_points[kept])
    target = ICPTarget(bunny_points)
    tight = target.align(source)
    loose = target.align(source, rotation_epsilon_deg=0.1, translation_epsilon=1e-3)
    tight_error = registration_errors(bunny_points[kept], transform_true, tight.transform)["residual_angle_deg"]
    loose_error = registration_errors(bunny_points[kept], transform_true, loose.transform)["residual_angle_deg"]
    assert tight_error < 1e-6 and loose_error > 0.1
    assert tight.iterations > loose.iterations


@needs_small_gicp
def test_register_errors():
    points = np.random.default_rng(0).random((50, 3))
    with pytest.raises(ValueError, match=r"source must hold at least 3 point\(s\); got 2"):
        register(points[:2], points)
    with pytest.raises(ValueError, match=r"target must have shape \(n, 3\); got \(50, 2\)"):
        register(points, points[:, :2])
    with pytest.raises(ValueError, match=r"init must have shape \(4, 4\); got \(3, 3\)"):
        register(points, points, init=np.eye(3))
    with pytest.raises(ValueError, match=r"init must be a rotation"):
        register(points, points, init=np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="max_correspondence_distance must be a finite number > 0; got 0.0"):
        register(points, points, max_correspondence_distance=0.0)
    with pytest.raises(ValueError, match="max_iterations must be an integer >= 1; got 0"):
        register(points, points, max_iterations=0)
    with pytest.raises(ValueError, match="rotation_epsilon_deg must be a finite number > 0"):
        register(points, points, rotation_epsilon_deg=-1.0)
    with pytest.raises(ValueError, match="source has 1 point"):
        register(np.vstack([points, [np.nan, 0, 0]]), points)


# ----------------------------------------------------------------- protocol


def test_registration_errors_on_a_hand_made_case():
    """Four points on the unit circle in z = 0; T = 90 degrees about z."""
    square = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    transform_true = rotation_about_axis((0, 0, 1), 90.0)
    # Undoing only 80 degrees leaves 10 degrees: each point is off by the chord 2 sin 5°.
    estimate = rotation_about_axis((0, 0, 1), -80.0)
    errors = registration_errors(square, transform_true, estimate)
    chord = 2 * np.sin(np.radians(5.0))
    diagonal = np.sqrt(8.0)  # bbox of the four points is 2 x 2 x 0
    assert errors["rmse"] == pytest.approx(chord / diagonal, rel=1e-12)
    assert errors["rmse_transform"] == pytest.approx(chord / diagonal, rel=1e-12)
    assert errors["theta_true_deg"] == pytest.approx(90.0)
    assert errors["theta_est_deg"] == pytest.approx(80.0)
    assert errors["delta_theta_deg"] == pytest.approx(10.0)
    assert errors["residual_angle_deg"] == pytest.approx(10.0)
    assert errors["translation_error"] == pytest.approx(0.0, abs=1e-15)

    # The right angle about a wrong axis: Δθ = 0, but two perpendicular quarter turns
    # compose to a 120-degree rotation, which the residual reports.
    wrong_axis = rotation_about_axis((1, 0, 0), -90.0)
    errors = registration_errors(square, transform_true, wrong_axis)
    assert errors["delta_theta_deg"] == pytest.approx(0.0, abs=1e-12)
    assert errors["residual_angle_deg"] == pytest.approx(120.0)
    # Brute force: the composed map sends each point somewhere; average the squares by hand.
    moved = [wrong_axis[:3, :3] @ (transform_true[:3, :3] @ p) for p in square]
    by_hand = np.sqrt(sum(float(np.sum((m - p) ** 2)) for m, p in zip(moved, square)) / 4) / diagonal
    assert errors["rmse"] == pytest.approx(by_hand, rel=1e-12)

    # A pure translation error of 0.1 with the exact rotation; a noisy source and a
    # user-given diagonal.
    shifted = rotation_about_axis((0, 0, 1), -90.0)
    shifted[:3, 3] = [0.1, 0.0, 0.0]
    noisy = apply_transform(transform_true, square) + [0.0, 0.0, 0.3]
    errors = registration_errors(square, transform_true, shifted, source=noisy, diagonal=2.0)
    assert errors["rmse_transform"] == pytest.approx(0.05)
    assert errors["rmse"] == pytest.approx(np.hypot(0.1, 0.3) / 2.0)
    assert errors["translation_error"] == pytest.approx(0.05)
    assert errors["residual_angle_deg"] == pytest.approx(0.0, abs=1e-12)


def test_registration_errors_errors():
    square = np.eye(3)
    with pytest.raises(ValueError, match=r"source must have the shape of source_original \(3, 3\); got \(2, 3\)"):
        registration_errors(square, np.eye(4), np.eye(4), source=square[:2])
    with pytest.raises(ValueError, match="source_original has a zero bbox diagonal; pass diagonal="):
        registration_errors(np.zeros((2, 3)), np.eye(4), np.eye(4))
    with pytest.raises(ValueError, match="diagonal must be a finite number > 0"):
        registration_errors(square, np.eye(4), np.eye(4), diagonal=0.0)
    with pytest.raises(ValueError, match=r"transform_est must have shape \(4, 4\)"):
        registration_errors(square, np.eye(4), np.eye(3))


@needs_small_gicp
def test_registration_trial_follows_the_protocol(bunny_points):
    kept = sample_uniform(bunny_points.shape[0], 0.05, rng=0)
    target = ICPTarget(bunny_points)
    trial = registration_trial(bunny_points, kept, icp_target=target)
    assert trial["n_points"] == bunny_points.shape[0] and trial["n_sampled"] == kept.size
    # The paper's default: 20 degrees about (1, 1, 1) through the centroid of V.
    expected = rotation_about_axis((1, 1, 1), 20.0, bunny_points.mean(axis=0))
    np.testing.assert_allclose(trial["transform_true"], expected)
    assert trial["theta_true_deg"] == pytest.approx(20.0)
    assert trial["delta_theta_deg"] < 1e-6 and trial["residual_angle_deg"] < 1e-6
    assert trial["rmse"] < 1e-8 and trial["icp_rmse"] < 1e-8
    assert trial["icp_converged"]

    # Noise of 0.2 % of the diagonal: the RMSE against the true positions includes the
    # noise (about sqrt(3) sigma), the transform error is far smaller.
    sigma = 0.002
    noisy = registration_trial(bunny_points, kept, noise_sigma=sigma, rng=3, icp_target=target)
    assert noisy["rmse"] == pytest.approx(np.sqrt(3) * sigma, rel=0.1)
    assert noisy["rmse_transform"] < 0.2 * noisy["rmse"]
    assert noisy["residual_angle_deg"] < 0.5
    again = registration_trial(bunny_points, kept, noise_sigma=sigma, rng=3, icp_target=target)
    assert again["rmse"] == noisy["rmse"]


@needs_small_gicp
def test_registration_trial_errors(bunny_points):
    points = bunny_points[:200]
    with pytest.raises(ValueError, match=r"sample_indices must index points in \[0, 200\)"):
        registration_trial(points, [0, 1, 200])
    with pytest.raises(ValueError, match=r"sample_indices must not repeat a point; got 1 repeat\(s\)"):
        registration_trial(points, [0, 1, 2, 2])
    with pytest.raises(ValueError, match="sample_indices must be a non-empty"):
        registration_trial(points, [])
    with pytest.raises(TypeError, match="sample_indices must hold integer indices"):
        registration_trial(points, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="noise_sigma must be a finite number >= 0; got -0.1"):
        registration_trial(points, [0, 1, 2], noise_sigma=-0.1)
    with pytest.raises(TypeError, match="noise_sigma must be a number"):
        registration_trial(points, [0, 1, 2], noise_sigma="0.1")
    with pytest.raises(ValueError, match="icp_target must be built on the same points"):
        registration_trial(points, [0, 1, 2], icp_target=ICPTarget(bunny_points[:100]))
    with pytest.raises(TypeError, match="icp_target must be an ICPTarget"):
        registration_trial(points, [0, 1, 2], icp_target=points)


# ----------------------------------------------------------------- the experiment


def test_random_axes_start_with_the_paper_axis_and_are_reproducible():
    from cchsal.experiments.registration import random_axes

    axes = random_axes(6, seed=3)
    np.testing.assert_allclose(axes[0], np.ones(3) / np.sqrt(3))
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
    np.testing.assert_array_equal(axes, random_axes(6, seed=3))
    assert len({tuple(a) for a in axes}) == 6


def test_failure_onsets_on_a_hand_made_summary():
    from cchsal.experiments.registration import _failure_onsets

    def entry(fraction, failed):
        return {"model": "m", "variant": "hard", "angle_deg": 45.0, "sampler": "s", "fraction": fraction,
                "n_failed": failed, "n_trials": 4}  # fmt: skip

    # Failures at 1 % and 5 % (not at 2 %): the largest failing P is 5 %, reliable from 10 %.
    summary = [entry(0.5, 0), entry(0.01, 2), entry(0.02, 0), entry(0.05, 1), entry(0.1, 0)]
    (onset,) = _failure_onsets(summary)
    assert onset["largest_failing_fraction"] == 0.05
    assert onset["reliable_from_fraction"] == 0.1
    assert (onset["failed_trials"], onset["trials"]) == (3, 20)
    (never,) = _failure_onsets([entry(0.01, 0), entry(0.5, 0)])
    assert never["largest_failing_fraction"] is None and never["reliable_from_fraction"] == 0.01
    (always,) = _failure_onsets([entry(0.01, 1), entry(0.5, 1)])
    assert always["largest_failing_fraction"] == 0.5 and always["reliable_from_fraction"] is None


@needs_small_gicp
def test_registration_experiment_runs_end_to_end_on_a_small_mesh(tmp_path):
    import csv

    pytest.importorskip("matplotlib")
    from cchsal.experiments.registration import MAIN_SAMPLERS, run_registration_experiment
    igl = pytest.importorskip("igl")
    mesh = cchsal.data.path("cow.obj")
    points, _ = igl.read_triangle_mesh(str(mesh))
    fractions, trials = (0.1, 0.5), 2
    result = run_registration_experiment(
        models=[str(mesh)], out_dir=tmp_path / "out", fractions=fractions, trials=trials, hard_angles=(30.0,)
    )
    for key in ("trials", "summary", "failures", "tables", "fig9", "sweep"):
        assert result.files[key].exists() and result.files[key].stat().st_size > 0

    with open(result.files["trials"]) as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(result.trials)
    clean = {r["sampler"] for r in rows if r["variant"] == "clean"}
    hard = {r["sampler"] for r in rows if r["variant"] == "hard"}
    assert {"uniform", "voxel"} <= clean and hard == clean & set(MAIN_SAMPLERS)
    assert len(rows) == (len(clean) + len(hard)) * len(fractions) * trials
    for row in rows:
        if row["sampler"] != "voxel":
            assert int(row["n_sampled"]) == sample_count(len(points), float(row["fraction"]))
        assert row["failed"] == str(float(row["residual_angle_deg"]) > 1.0)
    # The summary is the mean over the trial rows.
    for entry in result.summary:
        values = [float(r["residual_angle_deg"]) for r in rows
                  if (r["variant"], r["sampler"], float(r["fraction"]), float(r["angle_deg"]))
                  == (entry["variant"], entry["sampler"], entry["fraction"], entry["angle_deg"])]  # fmt: skip
        assert len(values) == entry["n_trials"] == trials
        assert entry["residual_angle_deg_mean"] == pytest.approx(np.mean(values))
    # Clean 20-degree trials at 50 % recover the transform exactly, whatever the sampler.
    exact = [float(r["residual_angle_deg"]) for r in rows if r["variant"] == "clean" and r["fraction"] == "0.5"]
    assert max(exact) < 1e-6
    assert "| P |" in result.files["tables"].read_text()


# ----------------------------------------------------------------- the CLI


def test_cli_sample_keeps_the_chosen_points_with_their_attributes(tmp_path):
    from cchsal.cli import main
    from cchsal.io import read
    from cchsal.pipeline import saliency

    source = cchsal.data.path("horse.ply")  # has normals, which must follow the points
    out = tmp_path / "horse-5pc.ply"
    assert main(["sample", str(source), "-o", str(out), "--keep", "5%", "--mode", "top", "--quiet"]) == 0
    original, kept = read(str(source)), read(str(out))
    expected = sample_by_saliency(saliency(original), 0.05, mode="top")
    np.testing.assert_array_equal(kept.attributes["source_index"], expected)
    np.testing.assert_array_equal(kept.points, original.points[expected])
    np.testing.assert_allclose(kept.attributes["normals"], original.attributes["normals"][expected], atol=1e-6)
    assert kept.faces is None


def test_cli_sample_rejects_a_bad_keep(tmp_path, capsys):
    from cchsal.cli import main

    out = str(tmp_path / "x.ply")
    assert main(["sample", str(cchsal.data.path("cow.obj")), "-o", out, "--keep", "0%"]) == 1
    assert "--keep must be in (0, 1]; got 0.0" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:  # argparse's usage error, exit code 1
        main(["sample", str(cchsal.data.path("cow.obj")), "-o", out, "--keep", "ten"])
    assert exit_info.value.code == 1
    assert "expected a fraction like 0.1 or a percentage like 10%" in capsys.readouterr().err


def test_cli_experiment_registration_rejects_an_unknown_model(tmp_path, capsys):
    from cchsal.cli import main

    assert main(["experiment", "registration", "--models", "dragon", "--out", str(tmp_path)]) == 1
    assert "dragon: not one of cow, bunny, horse and no such file" in capsys.readouterr().err

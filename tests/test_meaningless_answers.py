"""Red-team class 3: an answer that means nothing is refused or comes with a warning.

Each case found by the red team, and the family it stands for: a constant field where a
comparison needs contrast (evaluate, keypoints, render), weights that leave nothing to
minimize (simplify), too few points to fix a rigid motion (register), and a default radius
that swallows whole parts of the input (saliency). A refusal is one ``cchsal: error:``
line and exit 1; a warning is one ``cchsal: warning:`` line that says what is wrong and
what to do, and the command still succeeds.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import cchsal
from cchsal.cli import main
from cchsal.diagnostics import ball_warnings, saliency_warnings
from cchsal.evaluate import evaluate
from cchsal.synthetic import sphere_mesh

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: A constant: 0, a tiny or a huge magnitude, either sign.
CONSTANTS = st.one_of(st.just(0.0), st.floats(-1e12, 1e12, allow_nan=False, allow_infinity=False))
FEW = settings(max_examples=20, deadline=None, derandomize=True)


def strict_json(text):
    """json.loads that refuses NaN and Infinity (Python's json accepts them; JSON does not)."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def one_line(err, kind="error"):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"cchsal: {kind}: "), err
    return lines[0]


# --------------------------------------------------------------------------- evaluate


@given(value=CONSTANTS, n=st.integers(2, 200), seed=st.integers(0, 1000))
@FEW
def test_a_constant_ground_truth_is_refused(value, n, seed):
    saliency = np.random.default_rng(seed).random(n)
    with pytest.raises(ValueError, match=r"ground_truth is constant .* CC, AUC and NSS are undefined"):
        evaluate(saliency, np.full(n, value))


def test_a_ground_truth_constant_within_the_mask_is_refused():
    truth = np.r_[np.zeros(10), np.ones(10)]
    with pytest.raises(ValueError, match=r"ground_truth is constant \(0 on the 10 scored points \(after the mask\)\)"):
        evaluate(np.random.default_rng(0).random(20), truth, mask=np.arange(10))


@given(value=CONSTANTS, n=st.integers(3, 200), seed=st.integers(0, 1000))
@FEW
def test_a_constant_saliency_warns_and_gives_chance(value, n, seed):
    truth = np.random.default_rng(seed).random(n)
    with pytest.warns(UserWarning, match=r"the saliency is constant .* CC and NSS are undefined"):
        result = evaluate(np.full(n, value), truth)
    assert math.isnan(result.cc) and math.isnan(result.nss) and result.auc == 0.5


def test_cli_evaluate_constant_fields(tmp_path, capsys):
    rng = np.random.default_rng(0)
    np.save(tmp_path / "flat.npy", np.zeros(50))
    np.save(tmp_path / "field.npy", rng.random(50))
    assert main(["evaluate", str(tmp_path / "field.npy"), str(tmp_path / "flat.npy")]) == 1
    assert "ground_truth is constant" in one_line(capsys.readouterr().err)
    # a constant saliency: exit 0, valid JSON with null for the undefined metrics, one warning
    assert main(["evaluate", str(tmp_path / "flat.npy"), str(tmp_path / "field.npy"), "--json"]) == 0
    captured = capsys.readouterr()
    scores = strict_json(captured.out)
    assert scores["cc"] is None and scores["nss"] is None and scores["auc"] == 0.5
    assert "the saliency is constant" in one_line(captured.err, "warning")
    assert main(["evaluate", str(tmp_path / "flat.npy"), str(tmp_path / "field.npy")]) == 0
    out = capsys.readouterr().out
    assert "CC         undefined" in out and "nan" not in out.lower()


# --------------------------------------------------------------------------- simplify


def test_weights_zero_everywhere_are_refused(tmp_path, capsys):
    points, faces = sphere_mesh(1.0, subdivisions=2)
    with pytest.raises(ValueError, match="saliency is 0 at every vertex: eq. 7"):
        cchsal.saliency_weights(np.zeros(len(points)), mode="paper")
    with pytest.raises(ValueError, match="weights are 0 at every vertex"):
        cchsal.simplify(points, faces, target_faces=100, weights=np.zeros(len(points)))
    # zero only where no face is: as if every used vertex had weight 0
    with pytest.raises(ValueError, match="weights are 0 at every vertex"):
        cchsal.simplify(np.vstack([points, [[9.0, 9.0, 9.0]]]), faces, target_faces=100,
                        weights=np.r_[np.zeros(len(points)), 1.0])  # fmt: skip
    cchsal.write_ply(tmp_path / "sphere.ply", points, faces)
    np.save(tmp_path / "zeros.npy", np.zeros(len(points)))
    assert main(["simplify", str(tmp_path / "sphere.ply"), "-o", str(tmp_path / "out.ply"), "--faces", "100",
                 "--weights", str(tmp_path / "zeros.npy"), "--weight-mode", "paper", "--quiet"]) == 1  # fmt: skip
    assert "saliency is 0 at every vertex" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "out.ply").exists()


# --------------------------------------------------------------------------- keypoints


def test_a_threshold_above_every_response_warns(tmp_path, capsys):
    points, _ = sphere_mesh(1.0, subdivisions=3)
    field = points[:, 2] ** 2
    with pytest.warns(UserWarning, match=r"threshold 2 is at or above the response of every keypoint \(the strongest is 1\)"):
        assert cchsal.keypoints(points, saliency=field, threshold=2.0).size == 0
    with pytest.warns(UserWarning, match="the response is the same at every point"):
        cchsal.keypoints(points, saliency=np.ones(len(points)), count=3)
    cchsal.write_ply(tmp_path / "sphere.ply", points)
    assert main(["keypoints", str(tmp_path / "sphere.ply"), "-o", str(tmp_path / "k.npy"), "--method", "absh",
                 "--threshold", "1e9", "--quiet"]) == 0  # fmt: skip
    assert "give a lower threshold" in one_line(capsys.readouterr().err, "warning")
    assert np.load(tmp_path / "k.npy").size == 0


# --------------------------------------------------------------------------- register


@pytest.mark.parametrize("init", ["keypoints", "identity"])
def test_register_with_a_handful_of_points_is_refused(tmp_path, capsys, init):
    rng = np.random.default_rng(0)
    few, many = rng.random((7, 3)), rng.random((500, 3))
    with pytest.raises(ValueError, match="source holds 7 points; ICP needs at least 11"):
        cchsal.register(few, many, init=init)
    with pytest.raises(ValueError, match=r"target must hold at least 11 point\(s\); got 7"):
        cchsal.register(many, few, init=init)
    cchsal.write_ply(tmp_path / "few.ply", few)
    cchsal.write_ply(tmp_path / "many.ply", many)
    assert main(["register", str(tmp_path / "few.ply"), str(tmp_path / "many.ply"), "--init", init]) == 1
    line = one_line(capsys.readouterr().err)
    assert "few.ply" in line and "ICP needs at least 11" in line


# --------------------------------------------------------------------------- saliency


def two_parts(separation):
    points, faces = sphere_mesh(1.0, subdivisions=3)
    shift = np.array([separation, 0.0, 0.0])
    return np.vstack([points, points + shift]), np.vstack([faces, faces + len(points)])


@given(separation=st.floats(60.0, 1e4))
@settings(max_examples=10, deadline=None, derandomize=True)
def test_parts_far_apart_are_named(separation):
    # the default radius is 4 % of the diagonal: beyond ~50 radii apart it holds a part whole
    points, _ = two_parts(separation)
    radius = 0.04 * np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    (message,) = ball_warnings(points, radius)
    assert "holds 50% of all the points" in message and "parts far apart" in message


def test_parts_close_together_are_not_named():
    points, _ = two_parts(3.0)
    radius = 0.04 * np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    assert ball_warnings(points, radius) == []


def test_cli_saliency_of_parts_far_apart(tmp_path, capsys):
    points, faces = two_parts(500.0)
    cchsal.write_ply(tmp_path / "parts.ply", points, faces)
    assert main(["saliency", str(tmp_path / "parts.ply"), "-o", str(tmp_path / "s.npy"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "cchsal: warning:" in err and "parts far apart" in err and "Traceback" not in err


@given(value=st.floats(1e-12, 1e12))
@settings(max_examples=10, deadline=None, derandomize=True)
def test_a_saliency_equal_everywhere_is_named(value):
    (message,) = saliency_warnings(np.full(100, value))
    assert "the saliency is the same at every point" in message
    assert saliency_warnings(np.r_[np.full(99, value), 2 * value]) == []


# --------------------------------------------------------------------------- render


def test_render_of_a_constant_field_warns(tmp_path, capsys):
    pytest.importorskip("pyvista")
    points, faces = sphere_mesh(1.0, subdivisions=2)
    with pytest.warns(UserWarning, match=r"the scalar is constant \(0 at every point\).* -0.5..0.5"):
        cchsal.render(points, faces, np.zeros(len(points)), size=(80, 60))
    cchsal.write_ply(tmp_path / "sphere.ply", points, faces)
    np.save(tmp_path / "zeros.npy", np.zeros(len(points)))
    assert main(["render", str(tmp_path / "sphere.ply"), "-o", str(tmp_path / "s.png"), "--scalar",
                 str(tmp_path / "zeros.npy"), "--size", "80x60", "--quiet"]) == 0  # fmt: skip
    assert "the scalar is constant" in one_line(capsys.readouterr().err, "warning")


def test_equal_values_whose_mean_rounds_are_still_constant():
    # the mean of five equal 4.4e11 values is not that value: s - mean(s) was ~1e-4, and CC
    # and NSS came out as -3e-17 and 0.89 instead of undefined
    from cchsal.evaluate import correlation, nss

    flat = np.full(5, 439804651110.678)
    truth = np.random.default_rng(0).random(5)
    assert math.isnan(correlation(flat, truth)) and math.isnan(nss(flat, truth))


def test_coordinates_rounded_to_the_point_spacing_are_reported(tmp_path, capsys):
    # a georeferenced scan stored in float32: at 5e6 float32 rounds to 0.5, far above a
    # 2 cm spacing; the same points in float64, or near the origin, say nothing
    from cchsal.cli import main
    from cchsal.diagnostics import rounding_warnings

    rng = np.random.default_rng(0)
    u = rng.random((4000, 2))
    local = np.column_stack([u, 0.05 * np.sin(6 * u[:, 0])])
    utm = local + [5e6, 4e6, 100.0]
    in_float32 = utm.astype(np.float32).astype(np.float64)
    (message,) = rounding_warnings(in_float32)
    assert "float32" in message and "nearby origin" in message
    assert rounding_warnings(utm) == [] and rounding_warnings(local) == []
    far = local * 1e-14 + 1.0  # float64 itself: its rounding at 1 is 2.2e-16
    assert "float64" in rounding_warnings(far)[0]
    source = tmp_path / "scan.npy"
    np.save(source, in_float32)
    assert main(["saliency", str(source), "-o", str(tmp_path / "s.npy"), "--quiet"]) == 0
    assert "rounds them to 0.5" in capsys.readouterr().err

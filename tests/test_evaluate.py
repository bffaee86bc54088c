"""cchsal.evaluate and cchsal.transfer: hand-computed cases and independent implementations."""

import math

import numpy as np
import pytest

from cchsal.evaluate import (
    KLD_EPS,
    auc,
    correlation,
    evaluate,
    kl_divergence,
    nss,
    positives,
    similarity,
)
from cchsal.synthetic import sphere_mesh
from cchsal.transfer import face_areas, face_to_vertex, nearest_transfer, vertex_to_face

scipy_stats = pytest.importorskip("scipy.stats")


# --------------------------------------------------------------------------- hand-computed


def test_correlation_hand_case():
    # s = (1, 2, 3), g = (1, 3, 2): centered (-1, 0, 1) and (-1, 1, 0); cov 1, norms sqrt 2
    assert correlation([1.0, 2.0, 3.0], [1.0, 3.0, 2.0]) == pytest.approx(0.5)
    assert correlation([1.0, 2.0, 3.0], [3.0, 2.0, 1.0]) == pytest.approx(-1.0)


def test_similarity_hand_case():
    # min-max: s -> (0, 0.5, 1) -> (0, 1/3, 2/3); g -> (0, 1, 0.5) -> (0, 2/3, 1/3)
    # SIM = 0 + 1/3 + 1/3
    assert similarity([1.0, 2.0, 3.0], [1.0, 3.0, 2.0]) == pytest.approx(2.0 / 3.0)
    assert similarity([0.0, 1.0], [1.0, 0.0]) == pytest.approx(0.0)


def test_kl_divergence_hand_case():
    # P = (1/4, 3/4), Q = (1/2, 1/2): KLD = 1/2 log 2 + 1/2 log(2/3)
    expected = 0.5 * math.log(2.0) + 0.5 * math.log(2.0 / 3.0)
    assert kl_divergence([1.0, 3.0], [1.0, 1.0]) == pytest.approx(expected, rel=1e-12)


def test_kl_divergence_shifts_negative_saliency():
    # (-1, 1) shifts to (0, 2): P = (0, 1); Q = (1/2, 1/2)
    expected = 0.5 * math.log(KLD_EPS + 0.5 / KLD_EPS) + 0.5 * math.log(KLD_EPS + 0.5)
    assert kl_divergence([-1.0, 1.0], [1.0, 1.0]) == pytest.approx(expected, rel=1e-12)


def test_auc_hand_case():
    # positives: the top 40 % of 5 -> the two largest ground-truth values (elements 1, 2)
    s = np.array([0.3, 0.9, 0.1, 0.5, 0.2])
    g = np.array([0.1, 0.9, 0.5, 0.3, 0.2])
    # positive saliencies 0.9, 0.1; negatives 0.3, 0.5, 0.2: pairs won 3 + 0 of 6
    assert auc(s, g, top=0.4) == pytest.approx(0.5)
    # ties count one half
    assert auc([1.0, 1.0, 0.0], [1.0, 0.0, 0.0], top=0.3) == pytest.approx(0.75)


def test_nss_hand_case():
    # s = (0, 0, 0, 4): mean 1, sample std 2; the positive (element 3) has z = 1.5
    assert nss([0.0, 0.0, 0.0, 4.0], [0.0, 0.0, 0.0, 1.0], top=0.25) == pytest.approx(1.5)


def test_positives_ties_and_rounding():
    assert positives([1.0, 1.0, 0.0, 0.0], top=0.25).tolist() == [True, True, False, False]
    # ceil(0.2 * 10) = 2 positives
    assert positives(np.arange(10.0), top=0.2).sum() == 2
    # ceil(0.2 * 11) = 3
    assert positives(np.arange(11.0), top=0.2).sum() == 3


def test_undefined_cases_are_nan():
    assert math.isnan(correlation([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]))
    assert math.isnan(nss([2.0, 2.0, 2.0], [1.0, 2.0, 3.0]))
    assert math.isnan(auc([1.0, 2.0, 3.0], [1.0, 1.0, 1.0]))  # every element positive


# --------------------------------------------------------------------------- independent implementations


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_correlation_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    s, g = rng.normal(size=500), rng.normal(size=500) + 0.3 * np.arange(500) / 500
    assert correlation(s, g) == pytest.approx(scipy_stats.pearsonr(s, g)[0], abs=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("top", [0.2, 0.05, 0.5])
def test_auc_matches_sklearn(seed, top):
    metrics = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(seed)
    g = rng.gamma(2.0, size=400)
    s = g + rng.normal(scale=2.0, size=400)
    s[:50] = np.round(s[:50])  # some ties in the saliency
    labels = g >= np.sort(g)[::-1][math.ceil(top * len(g)) - 1]
    assert auc(s, g, top=top) == pytest.approx(metrics.roc_auc_score(labels, s), abs=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_kl_divergence_matches_scipy_entropy(seed):
    rng = np.random.default_rng(seed)
    s, g = rng.random(300) + 0.01, rng.random(300) + 0.01
    # with eps -> 0 the formula is scipy's relative entropy of Q from P
    assert kl_divergence(s, g, eps=0.0) == pytest.approx(scipy_stats.entropy(g, s), rel=1e-12)
    assert kl_divergence(s, g) == pytest.approx(scipy_stats.entropy(g, s), rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_similarity_matches_direct_formula(seed):
    rng = np.random.default_rng(seed)
    s, g = rng.normal(size=200), rng.gamma(1.0, size=200)
    p = (s - s.min()) / np.ptp(s)
    q = (g - g.min()) / np.ptp(g)
    expected = sum(min(a, b) for a, b in zip(p / p.sum(), q / q.sum()))
    assert similarity(s, g) == pytest.approx(expected, rel=1e-12)
    assert 0.0 <= similarity(s, g) <= 1.0


@pytest.mark.parametrize("seed", [0, 1])
def test_nss_matches_scipy_zscore(seed):
    rng = np.random.default_rng(seed)
    s, g = rng.normal(size=300), rng.random(300)
    z = scipy_stats.zscore(s, ddof=1)
    top = np.argsort(g)[::-1][: math.ceil(0.2 * 300)]
    assert nss(s, g) == pytest.approx(z[top].mean(), rel=1e-12)


def test_metrics_on_perfect_and_reversed_maps():
    rng = np.random.default_rng(3)
    g = rng.random(100)
    assert evaluate(g, g).auc == pytest.approx(1.0)
    assert evaluate(-g, g).auc == pytest.approx(0.0)
    assert evaluate(g, g).sim == pytest.approx(1.0)
    assert evaluate(g, g).kld == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------- transfer


def test_vertex_to_face_is_corner_mean():
    points, faces = sphere_mesh(1.0, subdivisions=1)
    values = np.arange(len(points), dtype=float)
    expected = [np.mean(values[f]) for f in faces]
    assert np.allclose(vertex_to_face(values, faces), expected)


def test_face_to_vertex_is_area_weighted():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [9, 9, 9]], dtype=float)
    faces = np.array([[0, 1, 2], [1, 3, 2]])  # areas 0.5 and 1.0
    values = np.array([1.0, 4.0])
    out = face_to_vertex(values, points, faces)
    assert face_areas(points, faces) == pytest.approx([0.5, 1.0])
    assert out[0] == pytest.approx(1.0)
    assert out[1] == pytest.approx((0.5 * 1 + 1.0 * 4) / 1.5)
    assert out[3] == pytest.approx(4.0)
    # the unreferenced vertex takes the face with the nearest centroid
    assert out[4] == pytest.approx(4.0)


def test_face_to_vertex_of_a_constant_is_constant():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    assert np.allclose(face_to_vertex(np.full(len(faces), 2.5), points, faces), 2.5)


def test_nearest_transfer_brute_force():
    rng = np.random.default_rng(0)
    source, target = rng.random((200, 3)), rng.random((50, 3))
    values = rng.random(200)
    brute = values[np.argmin(((target[:, None] - source[None]) ** 2).sum(-1), axis=1)]
    assert np.array_equal(nearest_transfer(values, source, target), brute)


# --------------------------------------------------------------------------- evaluate()


def test_evaluate_on_faces_transfers_vertex_saliency():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    saliency = points[:, 0] ** 2
    truth = vertex_to_face(points[:, 0], faces)
    result = evaluate(saliency, truth, points=points, faces=faces)
    assert result.on == "faces" and result.elements == len(faces)
    face_saliency = vertex_to_face(saliency, faces)
    assert result.cc == pytest.approx(correlation(face_saliency, truth))
    assert result.auc == pytest.approx(auc(face_saliency, truth))
    assert result.positives == positives(truth).sum()


def test_evaluate_on_vertices_transfers_face_truth():
    points, faces = sphere_mesh(1.0, subdivisions=2)
    truth = vertex_to_face(points[:, 2], faces)
    result = evaluate(points[:, 2], truth, points=points, faces=faces, on="vertices")
    assert result.on == "vertices" and result.elements == len(points)
    assert result.cc == pytest.approx(correlation(points[:, 2], face_to_vertex(truth, points, faces)))
    assert result.cc > 0.99


def test_evaluate_mask_and_indices_agree():
    rng = np.random.default_rng(1)
    s, g = rng.random(60), rng.random(60)
    flags = np.zeros(60, dtype=bool)
    flags[10:40] = True
    by_flags = evaluate(s, g, mask=flags)
    by_indices = evaluate(s, g, mask=np.arange(10, 40))
    assert by_flags == by_indices
    assert by_flags.elements == 30
    assert by_flags.cc == pytest.approx(correlation(s[10:40], g[10:40]))


def test_evaluate_with_ground_truth_points_uses_nearest_point():
    rng = np.random.default_rng(2)
    cloud = rng.normal(size=(300, 3))
    other = cloud[::3] + 1e-6
    result = evaluate(cloud[:, 0], other[:, 0], points=cloud, ground_truth_points=other)
    assert result.on == "points" and result.elements == len(other)
    assert result.cc == pytest.approx(1.0)


def test_evaluate_result_as_dict():
    result = evaluate([1.0, 2.0, 3.0, 4.0, 5.0], [1.0, 2.0, 3.0, 4.0, 6.0])
    assert set(result.as_dict()) == {"cc", "sim", "kld", "auc", "nss", "on", "elements", "positives", "top"}


# --------------------------------------------------------------------------- errors


def test_errors():
    points, faces = sphere_mesh(1.0, subdivisions=1)
    with pytest.raises(ValueError, match="top must be in"):
        evaluate([1.0, 2.0], [1.0, 2.0], top=1.5)
    with pytest.raises(TypeError, match="top must be a number"):
        auc([1.0, 2.0], [1.0, 2.0], top="20%")
    with pytest.raises(ValueError, match="must match element for element"):
        evaluate([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="needs faces"):
        evaluate([1.0, 2.0], [1.0, 2.0], on="faces")
    with pytest.raises(ValueError, match="the mesh has 42 vertices and 80 faces"):
        evaluate(np.ones(42), np.ones(7), points=points, faces=faces)
    with pytest.raises(ValueError, match="one of 'faces', 'vertices'"):
        evaluate(np.ones(42), np.ones(80), points=points, faces=faces, on="edges")
    with pytest.raises(ValueError, match="faces need points"):
        evaluate(np.ones(42), np.ones(80), faces=faces)
    with pytest.raises(ValueError, match="mask must have shape"):
        evaluate([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], mask=np.array([True, False]))
    with pytest.raises(ValueError, match="mask indices"):
        evaluate([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], mask=[0, 5])
    with pytest.raises(TypeError, match="mask must be"):
        evaluate([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], mask=[0.5])
    with pytest.raises(ValueError, match="the mask leaves 1"):
        evaluate([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], mask=[0])
    with pytest.raises(ValueError, match="NaN or infinite"):
        evaluate([1.0, np.nan], [1.0, 2.0])
    # a constant map is the uniform distribution for KLD (0 too); evaluate refuses a constant truth
    assert kl_divergence([1.0, 2.0], [0.0, 0.0]) == kl_divergence([1.0, 2.0], [5.0, 5.0])
    with pytest.raises(ValueError, match="ground_truth is constant"):
        evaluate([1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="ground_truth_points needs points"):
        evaluate([1.0, 2.0], [1.0, 2.0], ground_truth_points=[[0, 0, 0], [1, 1, 1]])
    with pytest.raises(ValueError, match="one value per point"):
        evaluate([1.0, 2.0], [1.0, 2.0], points=np.zeros((3, 3)), ground_truth_points=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="ground_truth_points has 3 rows"):
        evaluate([1.0, 2.0], [1.0, 2.0], points=np.zeros((2, 3)), ground_truth_points=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape \\(n,\\)"):
        evaluate(np.ones((2, 2)), [1.0, 2.0])
    with pytest.raises(ValueError, match="at least 2 elements"):
        correlation([1.0], [1.0])
    with pytest.raises(ValueError, match="per face but holds 42"):
        evaluate(np.ones(42), np.ones(42), points=points, faces=faces, ground_truth_at="faces")
    with pytest.raises(ValueError, match="at least one triangle"):
        face_to_vertex([], points, np.zeros((0, 3), dtype=int))
    with pytest.raises(ValueError, match="values must have shape"):
        vertex_to_face(np.ones((3, 2)), [[0, 1, 2]])


def test_ambiguous_element_kind_needs_a_name():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 2]])  # as many faces as vertices
    with pytest.raises(ValueError, match="ground_truth_at='vertices' or 'faces'"):
        evaluate(np.ones(3), np.arange(3.0), points=points, faces=faces, saliency_at="vertices")
    result = evaluate(
        np.arange(3.0), np.arange(3.0), points=points, faces=faces, saliency_at="vertices", ground_truth_at="vertices"
    )
    assert result.on == "vertices"

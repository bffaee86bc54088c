"""Lee et al. 2005 saliency against a brute-force O(N²) twin of docs/method.rst, section 'Lee mesh saliency', ties, properties, errors."""

import numpy as np
import pytest
import clouds

from cchsal.defaults import LEE_EPS_FRACTION, LEE_SCALES
from cchsal.lee import TIE_TOLERANCE, gaussian_difference, lee_default_eps, lee_saliency, local_maxima, suppress
from cchsal.neighbors import build_grid


def brute_force(points, curvature, eps, scales):
    """docs/method.rst, section 'Lee mesh saliency' over all N² pairs with numpy.exp, written independently of the kernels.

    ``S = |G(v, s) - G(v, 2s)|`` is evaluated as ``|(G(v, s) - C(v)) - (G(v, 2s) - C(v))|``
    with ``G - C(v) = sum (C(x) - C(v)) w / sum w`` (the same number in exact arithmetic):
    exact-arithmetic ties, such as the two points of an isolated pair, then stay exact
    ties after rounding, so the local maxima are decided by the values, not by rounding.

    Returns the saliency and, per scale, the raw difference map and the local-maximum mask.
    """
    c = np.asarray(curvature, float)
    offsets = c[None, :] - c[:, None]
    diff = points[:, None, :] - points[None, :, :]
    d2 = diff[..., 0] ** 2 + diff[..., 1] ** 2 + diff[..., 2] ** 2

    def gaussian(sigma):
        reach = 2.0 * sigma
        w = np.where(d2 < reach * reach, np.exp(-d2 / (2.0 * sigma * sigma)), 0.0)
        return (w * offsets).sum(axis=1) / w.sum(axis=1)

    total = np.zeros(len(points))
    raw, masks = [], []
    for s in scales:
        sigma = s * eps
        diff_map = np.abs(gaussian(sigma) - gaussian(2.0 * sigma))
        raw.append(diff_map)
        lo, hi = diff_map.min(), diff_map.max()
        normalized = (diff_map - lo) / (hi - lo) if hi > lo else np.zeros(len(points))
        within = d2 <= sigma * sigma
        # ties within TIE_TOLERANCE, as lee_saliency documents
        is_max = np.array([np.all(normalized[within[i]] <= normalized[i] + TIE_TOLERANCE) for i in range(len(points))])
        masks.append(is_max)
        others = is_max.copy()
        others[np.argmax(normalized)] = False
        mean_others = normalized[others].mean() if others.any() else 0.0
        total += normalized * (1.0 - mean_others) ** 2
    return total, np.array(raw), np.array(masks)


def assert_close(actual, expected):
    # 1e-9 relative; near-zero entries of a difference map are cancellations whose
    # relative error is unbounded, so they get an absolute floor far below any signal
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(expected).max()))


def random_cloud(rng, n, kind):
    # uneven clusters far from the origin, with duplicated points
    return clouds.random_cloud(rng, n, kind, clusters=4, extent=5.0, offset=300.0, scale=0.4)


@pytest.mark.parametrize("kind", ["cube", "sphere", "clusters"])
@pytest.mark.parametrize("eps_fraction", [LEE_EPS_FRACTION, 0.004, 0.02, 1.0])
def test_matches_brute_force(kind, eps_fraction):
    # eps_fraction = 1 makes every ball hold every point (then only the global maxima
    # are local maxima); 0.003 is Lee's default, where most balls of a random cloud are
    # nearly empty; 0.004 and 0.02 sit in between
    rng = np.random.default_rng(11)
    n = 1500 if kind == "sphere" else 600
    pts = random_cloud(rng, n, kind)
    curv = rng.normal(size=n) + pts[:, 0]
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    eps = eps_fraction * diag
    ref, ref_raw, ref_masks = brute_force(pts, curv, eps, LEE_SCALES)
    sigmas = np.asarray(LEE_SCALES, float) * eps
    raw = gaussian_difference(pts, curv, sigmas)
    assert_close(raw, ref_raw)
    assert np.array_equal(local_maxima(pts, _normalized(ref_raw), sigmas, tolerance=TIE_TOLERANCE), ref_masks)
    assert_close(lee_saliency(pts, curv, eps=eps), ref)


def _normalized(raw):
    out = np.zeros_like(raw)
    for k, row in enumerate(raw):
        if row.max() > row.min():
            out[k] = (row - row.min()) / (row.max() - row.min())
    return out


def test_default_eps_and_scales_match_brute_force():
    rng = np.random.default_rng(5)
    pts = random_cloud(rng, 1200, "sphere") * [2.0, 1.0, 0.5]
    curv = np.sin(4 * pts[:, 0]) + 0.1 * rng.normal(size=len(pts))
    eps = LEE_EPS_FRACTION * np.linalg.norm(pts.max(0) - pts.min(0))
    assert lee_default_eps(pts) == pytest.approx(eps, rel=1e-15)
    ref, _, _ = brute_force(pts, curv, eps, LEE_SCALES)
    assert_close(lee_saliency(pts, curv), ref)


@pytest.mark.parametrize("scales", [(1.0,), (6, 2, 4), (2.5, 2.5, 7.0)])
def test_other_scales_match_brute_force(scales):
    # unsorted and repeated scales: the kernel sorts them internally and must undo it
    rng = np.random.default_rng(8)
    pts = rng.random((400, 3))
    curv = rng.normal(size=400)
    ref, _, _ = brute_force(pts, curv, 0.02, scales)
    assert_close(lee_saliency(pts, curv, eps=0.02, scales=scales), ref)


def dimer_cloud(copies=3):
    """Isolated pairs of points on dyadic coordinates: every ball holds at most two points,
    sums of two terms are order-free, so equal dimers give bit-equal S_s: exact ties,
    at the global maximum and elsewhere. Single points give S_s = 0."""
    pts, curv = [], []
    separations = (0.5, 0.25, 0.375)
    values = ((0.0, 1.0), (0.5, 2.0), (1.0, 1.0))
    cell = 0
    for _ in range(copies):
        for sep in separations:
            for a, b in values:
                x, y = 8.0 * (cell % 5), 8.0 * (cell // 5)
                pts += [(x, y, 0.0), (x + sep, y, 0.0)]
                curv += [a, b]
                cell += 1
    pts += [(-16.0, 0.0, 0.0), (-16.0, 16.0, 0.0)]
    curv += [3.0, -1.0]
    return np.array(pts), np.array(curv)


def test_ties_match_brute_force():
    pts, curv = dimer_cloud()
    eps = 0.1  # sigma 0.2..0.6: 4 sigma < 8 keeps the dimers apart; 0.5 <= sigma_6 links one kind
    ref, ref_raw, ref_masks = brute_force(pts, curv, eps, LEE_SCALES)
    top = ref_raw.max(axis=1, keepdims=True)
    assert ((ref_raw == top).sum(axis=1) > 1).all()  # the global maximum is shared at every scale
    raw = gaussian_difference(pts, curv, np.asarray(LEE_SCALES, float) * eps)
    for k in range(len(LEE_SCALES)):
        assert np.array_equal(raw[k] == raw[k].max(), ref_raw[k] == top[k])
    assert_close(lee_saliency(pts, curv, eps=eps), ref)
    # two equal global peaks: the second one counts as a local maximum with value 1
    assert (lee_saliency(pts, curv, eps=eps) < len(LEE_SCALES)).all()


def test_plateaus_give_exact_zero_ties():
    # curvature 0 or 1 in two halves of a grid: S_s is exactly 0 away from the seam in
    # both implementations, a plateau of ties that are all local maxima
    g = np.arange(24) / 8.0
    x, y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    curv = (pts[:, 0] > 1.4).astype(float)
    ref, ref_raw, _ = brute_force(pts, curv, 0.05, LEE_SCALES)
    raw = gaussian_difference(pts, curv, np.asarray(LEE_SCALES, float) * 0.05)
    assert np.array_equal(raw == 0.0, ref_raw == 0.0)
    assert (raw == 0.0).sum() > pts.shape[0]
    assert_close(lee_saliency(pts, curv, eps=0.05), ref)


def test_constant_curvature_gives_zero():
    rng = np.random.default_rng(2)
    pts = rng.random((500, 3))
    # exactly 0, not min-max-normalized rounding noise, also for values whose weighted
    # mean is not exact in floating point
    for value in (1.0, 0.7, -123.456):
        ref, _, _ = brute_force(pts, np.full(500, value), 0.05, LEE_SCALES)
        assert np.array_equal(ref, np.zeros(500))
        assert np.array_equal(lee_saliency(pts, np.full(500, value), eps=0.05), np.zeros(500))


def test_suppress_hand_cases():
    # two points share the global maximum: only the first is left out of the mean
    values = np.array([4.0, 3.0, 4.0, 2.0])
    assert np.array_equal(suppress(values, [True, False, True, False]), np.zeros(4))
    # one global maximum and one other local maximum at 0.5 after normalization
    out = suppress(np.array([2.0, 6.0, 4.0, 2.0]), [False, True, True, False])
    np.testing.assert_allclose(out, np.array([0.0, 1.0, 0.5, 0.0]) * 0.25, rtol=1e-15)
    # no other local maximum: m = 0, the normalized map itself
    np.testing.assert_allclose(suppress(np.array([1.0, 3.0, 2.0]), [False, True, False]), [0.0, 1.0, 0.5])
    # a constant map is all zeros
    assert np.array_equal(suppress(np.full(3, 2.5), [True, True, True]), np.zeros(3))
    assert suppress(np.zeros(0), np.zeros(0, bool)).shape == (0,)


def test_local_maxima_closed_ball_hand_case():
    # points at 0, 1, 2 on a line with values 1, 2, 1.5: with sigma = 1 (closed ball) the
    # middle is the only maximum; with sigma = 0.999 every point is alone in its ball
    pts = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    vals = np.array([[1.0, 2.0, 1.5], [1.0, 2.0, 1.5]])
    mask = local_maxima(pts, vals, [1.0, 0.999])
    assert mask.tolist() == [[False, True, False], [True, True, True]]
    # a rounding-sized difference is a tie only with a tolerance
    near = np.array([[1.0, 1.0 + 1e-15, 0.5]])
    assert local_maxima(pts, near, [1.0]).tolist() == [[False, True, False]]
    assert local_maxima(pts, near, [1.0], tolerance=TIE_TOLERANCE).tolist() == [[True, True, False]]


def test_gaussian_difference_open_ball_hand_case():
    # two points at distance exactly 2 sigma: outside the inner ball (strict <), inside
    # the outer one, so G(v, sigma) = C(v) and G(v, 2 sigma) = (C(v) + w C(x)) / (1 + w)
    pts = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    curv = np.array([0.0, 1.0])
    w = np.exp(-1.0 / 2.0)  # sigma' = 2 sigma = 1
    out = gaussian_difference(pts, curv, [0.5])
    np.testing.assert_allclose(out[0], [w / (1 + w), 1 - 1 / (1 + w)], rtol=1e-14)


def test_invariant_under_reordering_and_rigid_motion():
    rng = np.random.default_rng(4)
    pts = random_cloud(rng, 800, "sphere")
    curv = rng.normal(size=800)
    base = lee_saliency(pts, curv, eps=0.03)
    perm = rng.permutation(800)
    assert_close(lee_saliency(pts[perm], curv[perm], eps=0.03), base[perm])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = pts @ q.T + [5.0, -2.0, 7.0]
    assert_close(lee_saliency(moved, curv, eps=0.03), base)
    # scaling the model and eps together changes nothing; the default eps follows the model
    assert_close(lee_saliency(pts * 3.0, curv, eps=0.09), base)
    assert_close(lee_saliency(pts * 3.0, curv), lee_saliency(pts, curv))


def test_reused_larger_grid_gives_same_result():
    rng = np.random.default_rng(9)
    pts = rng.random((700, 3))
    curv = rng.normal(size=700)
    sigmas = np.array([0.02, 0.05])
    big = build_grid(pts, 1.0)
    # another grid visits the neighbors in another order: equal up to rounding
    assert_close(gaussian_difference(pts, curv, sigmas, grid=big), gaussian_difference(pts, curv, sigmas))
    vals = rng.random((2, 700))
    np.testing.assert_array_equal(local_maxima(pts, vals, sigmas, grid=big), local_maxima(pts, vals, sigmas))


def test_saliency_highlights_a_bump_on_a_plane():
    # a smooth bump in the curvature of a flat grid: the most salient points surround it
    g = np.linspace(0.0, 1.0, 60)
    x, y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    r2 = (pts[:, 0] - 0.3) ** 2 + (pts[:, 1] - 0.6) ** 2
    curv = np.exp(-r2 / (2 * 0.03**2))
    s = lee_saliency(pts, curv, eps=0.01)
    top = np.argsort(s)[-20:]
    assert np.sqrt(r2[top]).max() < 0.15
    assert s.min() >= 0.0 and s.max() <= len(LEE_SCALES)


def test_single_point_with_eps():
    assert np.array_equal(lee_saliency([[1.0, 2.0, 3.0]], [0.5], eps=0.1), np.zeros(1))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"points": np.zeros((5, 2))}, ValueError, r"points must have shape \(n, 3\); got \(5, 2\)"),
        ({"points": "abc"}, TypeError, "points must be an"),
        ({"mean_curvature": np.zeros(4)}, ValueError, r"mean_curvature must have shape \(5,\)"),
        ({"mean_curvature": [0, 0, np.nan, 0, 0]}, ValueError, "mean_curvature has 1 NaN"),
        ({"eps": 0.0}, ValueError, "eps must be a finite number > 0; got 0.0"),
        ({"eps": -1.0}, ValueError, "eps must be a finite number > 0"),
        ({"eps": "big"}, TypeError, "eps must be a positive number; got str"),
        ({"scales": ()}, ValueError, "scales must be a non-empty"),
        ({"scales": (2, -3)}, ValueError, r"scales must be finite and > 0; got \[2.0, -3.0\]"),
        ({"scales": (2, np.inf)}, ValueError, "scales must be finite and > 0"),
        ({"scales": ((1, 2), (3, 4))}, ValueError, "scales must be a non-empty 1-D"),
        ({"scales": ("a", "b")}, TypeError, "scales must be a sequence of positive numbers"),
    ],
)
def test_lee_saliency_errors(kwargs, error, match):
    rng = np.random.default_rng(0)
    args = {"points": rng.random((5, 3)), "mean_curvature": rng.random(5)}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        lee_saliency(args.pop("points"), args.pop("mean_curvature"), **args)


def test_single_scale_number_is_accepted():
    rng = np.random.default_rng(1)
    pts, curv = rng.random((300, 3)), rng.normal(size=300)
    np.testing.assert_array_equal(lee_saliency(pts, curv, eps=0.05, scales=3), lee_saliency(pts, curv, eps=0.05, scales=(3,)))


def test_all_points_equal_needs_eps():
    with pytest.raises(ValueError, match="all points are equal, so the default eps"):
        lee_saliency(np.ones((4, 3)), np.zeros(4))
    assert np.array_equal(lee_saliency(np.ones((4, 3)), np.arange(4.0), eps=1.0), np.zeros(4))


def test_helper_errors():
    rng = np.random.default_rng(0)
    pts = rng.random((10, 3))
    curv = rng.random(10)
    with pytest.raises(ValueError, match="sigmas must be a non-empty 1-D sequence"):
        gaussian_difference(pts, curv, [])
    with pytest.raises(ValueError, match="sigmas must be a non-empty 1-D sequence"):
        gaussian_difference(pts, curv, [0.1, 0.0])
    with pytest.raises(ValueError, match=r"grid was built for radius 0.1; this needs radius >= 0.4"):
        gaussian_difference(pts, curv, [0.1], grid=build_grid(pts, 0.1))
    with pytest.raises(ValueError, match="grid holds 9 points; expected the 10 points given"):
        gaussian_difference(pts, curv, [0.1], grid=build_grid(pts[:9], 1.0))
    with pytest.raises(TypeError, match="grid must be a cchsal.neighbors.RadiusGrid; got dict"):
        local_maxima(pts, rng.random((1, 10)), [0.1], grid={})
    with pytest.raises(ValueError, match=r"values must have shape \(2, 10\); got \(1, 10\)"):
        local_maxima(pts, rng.random((1, 10)), [0.1, 0.2])
    with pytest.raises(ValueError, match="tolerance must be a finite number >= 0; got -1.0"):
        local_maxima(pts, rng.random((1, 10)), [0.1], tolerance=-1.0)
    with pytest.raises(TypeError, match="tolerance must be a number >= 0; got str"):
        local_maxima(pts, rng.random((1, 10)), [0.1], tolerance="0")
    with pytest.raises(ValueError, match="values has 1 NaN or infinite"):
        local_maxima(pts, np.r_[np.nan, np.zeros(9)][None], [0.1])
    with pytest.raises(ValueError, match=r"values and is_max must both have shape \(n,\); got \(3,\) and \(2,\)"):
        suppress(np.zeros(3), [True, False])

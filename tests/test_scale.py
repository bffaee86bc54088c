"""The same surface at any scale float64 holds: every method's answer is exact under a
power-of-two rescaling, and a surface too small for curvatures in float64 is refused.

A power of two multiplies every coordinate exactly, so a method that works on lengths
(and scales its curvatures back as 1 / length or 1 / length^2) must give the same bits at
2^-440 and at 2^480 as at 1 (the cluster baseline is the exception: FPFH's weights are
1 / distance, so it depends on the unit, and it is only kept finite). Before the fix, the quadric fit's frame (a product of three
covariances, a length^6) overflowed or underflowed beyond about 2^+-200: K had a Pearson r
of -0.02 with the true one and 2^-200 raised ZeroDivisionError; the mesh normals and the
cluster baseline overflowed at 2^480.
"""

from __future__ import annotations

import numpy as np
import pytest

import cchsal
from cchsal._validate import MIN_EXTENT, as_points, length_unit
from cchsal.curvature import gaussian_curvature, mean_curvature

SCALES = (-440, -200, 200, 480)  # 2^-440 ~ 3.5e-133 (a cow of extent ~1e-132) .. 2^480 ~ 3e144


@pytest.fixture(scope="module")
def cow():
    surface = cchsal.read(cchsal.data.path("cow"))
    return surface.points, surface.faces


@pytest.mark.parametrize("exponent", SCALES)
def test_curvatures_scale_exactly(cow, exponent):
    points, faces = cow
    s = 2.0**exponent
    scaled = points * s
    for kind, power, run in [
        ("K quadric (cloud)", 2, lambda p: gaussian_curvature(p)),
        ("K quadric, k nearest", 2, lambda p: gaussian_curvature(p, neighbors=20)),
        ("K angle defect", 2, lambda p: gaussian_curvature(p, faces, method="angle_defect")),
        ("H quadric (oriented by the mesh)", 1, lambda p: mean_curvature(p, faces, method="quadric")),
        ("H cotangent", 1, lambda p: mean_curvature(p, faces, method="cotangent")),
    ]:
        np.testing.assert_array_equal(run(scaled) * s**power, run(points), err_msg=kind)


@pytest.mark.parametrize("method", ["cch", "cch-paper", "lee"])
@pytest.mark.parametrize("with_faces", [True, False])
def test_saliency_is_the_same_at_any_scale(cow, method, with_faces):
    points, faces = cow
    faces = faces if with_faces else None
    expected = cchsal.saliency(points, faces, method=method)
    for exponent in SCALES:
        np.testing.assert_array_equal(cchsal.saliency(points * 2.0**exponent, faces, method=method), expected,
                                      err_msg=f"2^{exponent}")  # fmt: skip


@pytest.mark.parametrize("with_faces", [True, False])
def test_cluster_saliency_is_finite_at_the_extremes(cow, with_faces):
    # FPFH weighs neighbors by 1 / distance, so the cluster baseline depends on the unit of
    # length (as in PCL); beyond extents of 2^+-100 it runs on the cloud brought to an
    # extent of about 1 by a power of two, where it overflowed before (area x position)
    import warnings

    points, faces = cow
    faces = faces if with_faces else None
    for exponent in (-440, 480):
        scaled = points * 2.0**exponent
        inside = scaled * length_unit(scaled)  # extent in [0.5, 1): taken in its own units
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            s = cchsal.saliency(scaled, faces, method="cluster")
        np.testing.assert_array_equal(s, cchsal.saliency(inside, faces, method="cluster"))
        assert np.isfinite(s).all() and s.min() >= 0 and s.max() <= 1


def test_length_unit_is_the_power_of_two_of_the_extent():
    points = np.array([[0.0, 0, 0], [3.0, 1, -1]])
    assert length_unit(points) == 0.25  # extent 3 in [2, 4)
    assert length_unit(points * 2.0**-300) == 2.0**298
    assert length_unit(np.ones((4, 3))) == 1.0


def test_a_surface_below_the_smallest_extent_is_refused(cow, tmp_path, capsys):
    points, _ = cow
    tiny = points / np.ptp(points, axis=0).max() * MIN_EXTENT * 0.5
    with pytest.raises(ValueError, match="rescale the data"):
        as_points(tiny)
    with pytest.raises(ValueError, match="span only"):
        cchsal.saliency(tiny)
    assert as_points(np.full((5, 3), 1e-200)).shape == (5, 3)  # all equal is not "too small"

    from cchsal.cli import main

    source = tmp_path / "tiny.npy"
    np.save(source, tiny)
    assert main(["saliency", str(source), "-o", str(tmp_path / "out.npy"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(source.name) in err and "rescale the data" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.npy"]


def test_curvature_values_across_float64_s_whole_range_are_binned():
    # a range wider than float64's largest value, and values far outside clipped bounds,
    # give the bins of the same values halved, with no overflow warning (filterwarnings=error)
    from cchsal.cch import quantize, quantize_with_bounds

    values = np.array([-1.7e308, -1e308, -1.0, 0.0, 2.0, 1e308, 1.7e308])
    np.testing.assert_array_equal(quantize(values, 10), quantize(values * 0.5, 10))
    # (v + 1.7e308) / 3.4e308 x 10: 0, 2.06, 5 (1.7e308 - 1 rounds to 1.7e308), 5, 5, 7.9, 10 -> the last bin
    np.testing.assert_array_equal(quantize(values, 10), [0, 2, 5, 5, 5, 7, 9])
    clipped = quantize(values, 4, quantization="clipped", clip_percentiles=(20, 80))
    assert clipped[[0, 1]].tolist() == [0, 0] and clipped[[5, 6]].tolist() == [3, 3] and (np.diff(clipped) >= 0).all()
    assert quantize_with_bounds(np.array([-1.7e308, 1.7e308, 0.5]), 4, 0.0, 1.0).tolist() == [0, 3, 2]


def test_saliency_of_curvatures_near_float64_s_limits(cow):
    from cchsal.regional import regional_cch_saliency

    points, _ = cow
    signs = np.where(np.arange(len(points)) % 3 == 0, -1.0, 1.0)
    k = signs * np.linspace(1e307, 1.7e308, len(points))
    s = regional_cch_saliency(points, k)
    np.testing.assert_array_equal(s, regional_cch_saliency(points, k * 0.5))
    assert np.isfinite(s).all()


def test_gaussian_smooth_of_values_near_float64_s_largest(cow):
    # the weighted mean of values near 1.7e308 is finite; halving every value halves it
    # exactly (the fixed point follows the power of two)
    import warnings

    from cchsal.smooth import gaussian_smooth

    points, _ = cow
    values = np.linspace(1e307, 1.7e308, len(points))[np.random.default_rng(0).permutation(len(points))]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        smoothed = gaussian_smooth(points, values, 0.02)
    np.testing.assert_array_equal(smoothed, 2.0 * gaussian_smooth(points, values * 0.5, 0.02))
    assert np.isfinite(smoothed).all() and smoothed.max() <= values.max() and smoothed.min() >= values.min()


def test_tiled_saliency_is_the_same_at_any_scale(cow):
    # the tile's fits run with an anchor point far off in x; it was placed an absolute 1
    # beyond the cloud, so below ~1e-60 the fit's unit saw an extent of 1 and its frame
    # underflowed (ZeroDivisionError at 2^-200, K unrelated at 2^-300)
    from cchsal.tiling import tiled_cch

    points, _ = cow
    expected = tiled_cch(points, "auto", tiles=3, scheduler="sync")
    for exponent in (-300, 480):
        s = 2.0**exponent
        result = tiled_cch(points * s, "auto", tiles=3, scheduler="sync")
        np.testing.assert_array_equal(result.saliency, expected.saliency, err_msg=f"2^{exponent}")
        np.testing.assert_array_equal(result.curvature * s * s, expected.curvature, err_msg=f"2^{exponent}")

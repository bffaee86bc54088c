"""cchsal.settings: one rule from the CCH options and the data to the numbers of a run."""

import dataclasses

import numpy as np
import pytest

from cchsal import saliency_details
from cchsal.cch import bins_for, cch_paper_saliency
from cchsal.curvature import gaussian_curvature
from cchsal.defaults import RADIUS_FRACTION, SPREAD_FRACTION
from cchsal.regional import regional_cch_saliency
from cchsal.settings import CCHSettings, EqualPointsError, cch_radius, resolve_cch_settings
from cchsal.synthetic import bumpy_sphere
from cchsal.tiling import tiled_cch


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(3)
    return rng.random((1500, 3)), rng.normal(size=1500)


def test_defaults_are_the_papers(cloud):
    points, _ = cloud
    settings = resolve_cch_settings(points)
    diagonal = float(np.linalg.norm(points.max(0) - points.min(0)))
    assert settings.radius == RADIUS_FRACTION * diagonal  # the same float as before the settings object
    assert settings.bins == bins_for(len(points)) and settings.quantization == "uniform"
    assert settings.spread == SPREAD_FRACTION and settings.radius_fraction == RADIUS_FRACTION
    assert settings.sigma == SPREAD_FRACTION * settings.radius and settings.grid_radius == settings.radius
    paper = resolve_cch_settings(points, radius=0.1, bins=7, spread=None)
    assert (paper.radius, paper.bins, paper.spread, paper.radius_fraction, paper.sigma) == (0.1, 7, None, None, 0.0)
    assert "spread" not in paper.parameters() and resolve_cch_settings(points, spread=2.0).grid_radius > settings.radius


def test_settings_are_frozen(cloud):
    with pytest.raises(dataclasses.FrozenInstanceError):
        resolve_cch_settings(cloud[0]).radius = 1.0


def test_a_sample_with_the_whole_clouds_size_and_box(cloud):
    points, _ = cloud
    sample = points[::10]
    diagonal = float(np.linalg.norm(points.max(0) - points.min(0)))
    assert resolve_cch_settings(sample, n_points=len(points), diagonal=diagonal) == resolve_cch_settings(points)


def test_the_functions_take_settings_bit_for_bit(cloud):
    points, curvature = cloud
    settings = resolve_cch_settings(points, radius=0.12, bins=40, quantization="clipped")
    assert np.array_equal(regional_cch_saliency(points, curvature, settings=settings),
                          regional_cch_saliency(points, curvature, radius=0.12, bins=40, quantization="clipped"))  # fmt: skip
    paper = dataclasses.replace(settings, spread=None)
    assert np.array_equal(cch_paper_saliency(points, curvature, settings=paper),
                          cch_paper_saliency(points, curvature, radius=0.12, bins=40, quantization="clipped"))  # fmt: skip
    tiled = tiled_cch(points, curvature, settings=settings, tiles=3, scheduler="sync")
    assert np.array_equal(tiled.saliency, regional_cch_saliency(points, curvature, settings=settings))
    tiled_paper = tiled_cch(points, curvature, method="cch-paper", settings=settings, tiles=3, scheduler="sync")
    assert np.array_equal(tiled_paper.saliency, cch_paper_saliency(points, curvature, settings=paper))


def test_the_methods_take_settings():
    points, faces, _ = bumpy_sphere(subdivisions=3, rng=0)
    settings = resolve_cch_settings(points, radius_fraction=0.05, spread=0.25, neighbors="auto")  # the method's default
    result = saliency_details(points, faces, settings=settings)
    assert np.array_equal(result.saliency, saliency_details(points, faces, radius_fraction=0.05, spread=0.25).saliency)
    assert result.parameters == settings.parameters()
    paper = saliency_details(points, faces, method="cch-paper", settings=dataclasses.replace(settings, spread=None))
    expected = cch_paper_saliency(points, gaussian_curvature(points, faces), radius=settings.radius)
    assert np.array_equal(paper.saliency, expected)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda p, c, s: cch_paper_saliency(p, c, radius=0.1, settings=s), TypeError, "give settings or radius"),
        (lambda p, c, s: regional_cch_saliency(p, c, bins=9, settings=s), TypeError, "give settings or bins"),
        (lambda p, c, s: regional_cch_saliency(p, c, settings={"radius": 0.1}), TypeError, "settings must be a CCHSettings"),
        (lambda p, c, s: regional_cch_saliency(p, c, settings=dataclasses.replace(s, spread=None)), ValueError,
         "needs a spread"),
        (lambda p, c, s: tiled_cch(p, c, settings=dataclasses.replace(s, spread=None), scheduler="sync"), ValueError,
         "needs a spread"),
    ],
)  # fmt: skip
def test_settings_or_options_not_both(cloud, call, error, match):
    points, curvature = cloud
    with pytest.raises(error, match=match):
        call(points, curvature, resolve_cch_settings(points))


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        (dict(radius=0.1, radius_fraction=0.1), ValueError, "not both"),
        (dict(radius=-1.0), ValueError, "radius must be a finite number > 0"),
        (dict(radius_fraction=0.0), ValueError, "radius_fraction must be a finite number > 0"),
        (dict(bins=0), ValueError, "bins must be an integer >= 1"),
        (dict(quantization="log"), ValueError, "quantization"),
        (dict(quantization="clipped", clip_percentiles=(50, 10)), ValueError, "clip_percentiles"),
        (dict(spread=-0.5), ValueError, "spread must be a finite number >= 0"),
        (dict(spread=True), ValueError, "spread must be a finite number >= 0"),
    ],
)  # fmt: skip
def test_bad_options(cloud, options, error, match):
    with pytest.raises(error, match=match):
        resolve_cch_settings(cloud[0], **options)


def test_all_points_equal():
    with pytest.raises(EqualPointsError, match="all points are equal, so the default radius"):
        resolve_cch_settings(np.ones((5, 3)))
    with pytest.raises(ValueError, match="all points are equal"):
        cch_radius(np.ones((5, 3)), radius_fraction=0.1)
    assert resolve_cch_settings(np.ones((5, 3)), radius=1.0).radius == 1.0


def test_the_pair_budget_is_checked_once_here(cloud, monkeypatch):
    points, _ = cloud
    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "1e5")
    with pytest.raises(ValueError, match=r"^radius_fraction 0.5 \(r = .*more than the limit"):
        resolve_cch_settings(points, radius_fraction=0.5)
    with pytest.raises(ValueError, match=r"^radius 1 .*more than the limit"):
        resolve_cch_settings(points, radius=1.0, spread=None)
    with pytest.raises(ValueError, match=r"^spread 8 \(its ball"):
        resolve_cch_settings(points, radius=0.05, spread=8.0)
    # a settings value is not checked again: the caller resolved it
    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "inf")
    settings = resolve_cch_settings(points, radius=0.5)
    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "1e5")
    assert isinstance(settings, CCHSettings)
    assert np.isfinite(regional_cch_saliency(points[:200], np.zeros(200), settings=settings)).all()


def test_neighbors_resolve_and_are_checked(cloud):
    from cchsal.ball_sampling import AUTO_NEIGHBORS

    points, _ = cloud
    assert resolve_cch_settings(points).neighbors is None  # the function's default reads every pair
    assert resolve_cch_settings(points, neighbors="auto").neighbors == AUTO_NEIGHBORS
    assert resolve_cch_settings(points, neighbors=12, seed=4).parameters()["neighbors"] == 12
    assert resolve_cch_settings(points).parameters()["neighbors"] == "all"
    for bad, error, match in [(0, ValueError, "got 0"), (-2, ValueError, "got -2"), (1.5, TypeError, "got 1.5"),
                              ("most", ValueError, "got 'most'")]:  # fmt: skip
        with pytest.raises(error, match=f"neighbors must be 'auto', 'all' or an integer >= 1; {match}"):
            resolve_cch_settings(points, neighbors=bad)
    with pytest.raises(ValueError, match="neighbors applies to the regional CCH"):
        resolve_cch_settings(points, neighbors=10, spread=None)
    with pytest.raises(ValueError, match="seed must lie in"):
        resolve_cch_settings(points, neighbors=10, seed=-1)


def test_the_pair_budget_counts_the_sampled_reads_and_names_the_way_out(cloud, monkeypatch):
    points, _ = cloud  # 1500 points: a radius of 1 puts every point in every ball
    monkeypatch.setenv("CCHSAL_MAX_PAIRS", "1e5")
    with pytest.raises(ValueError, match=r"^radius 1 .*or sample the balls with neighbors"):
        resolve_cch_settings(points, radius=1.0)
    with pytest.raises(ValueError, match=r"^radius 1 .*give a smaller radius, or set"):
        resolve_cch_settings(points, radius=1.0, spread=None)  # the paper's CCH has no way out but the radius
    # at most 60 neighbors per ball: 1500 x 61 < 1e5 pairs
    assert resolve_cch_settings(points, radius=1.0, neighbors=60).neighbors == 60
    with pytest.raises(ValueError, match=r"at most 200 neighbors read per ball.*more than the limit"):
        resolve_cch_settings(points, radius=1.0, neighbors=200)

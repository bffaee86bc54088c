"""The paper-figure functions of cchsal.experiments.figures, on small inputs."""

from __future__ import annotations

import numpy as np
import pytest

import cchsal.data
from cchsal.errors import InputError
from cchsal.experiments import figures
from cchsal.experiments.figures import (
    FIGURES,
    figure_1,
    figure_2,
    figure_3,
    figure_4,
    figure_5,
    figure_6,
    figure_7,
    figure_8,
)

Image = pytest.importorskip("PIL.Image")
pytest.importorskip("matplotlib")

#: Floor of the pixel standard deviation (summed over RGB) of a drawn figure.
VARIANCE_FLOOR = 60.0


def _hues(image: np.ndarray) -> int:
    """Distinct hues (1/64 steps) among the saturated, bright pixels."""
    rgb = image.reshape(-1, 3).astype(np.float64) / 255.0
    high, low = rgb.max(axis=1), rgb.min(axis=1)
    keep = (high > 0.3) & ((high - low) / np.maximum(high, 1e-9) > 0.5)
    rgb, high, low = rgb[keep], high[keep], low[keep]
    r, g, b = rgb.T
    span = high - low
    hue = np.where(high == r, ((g - b) / span) % 6, np.where(high == g, (b - r) / span + 2, (r - g) / span + 4))
    return len(np.unique(np.floor(hue / 6.0 * 64)))


def _check(result, name, *, colorful=True):
    assert result["figure"] == name
    assert set(result) >= {"title", "paths", "size", "parameters", "timings", "notes"}
    assert result["timings"]["total"] > 0
    (path,) = result["paths"]
    with Image.open(path) as png:
        image = np.asarray(png.convert("RGB"))
    width, height = result["size"]
    assert image.shape == (height, width, 3)
    assert image.reshape(-1, 3).std(axis=0).sum() > VARIANCE_FLOOR
    if colorful:  # color bars and jet-colored panels
        assert _hues(image) >= 20
    return image


def test_figure_1(tmp_path):
    result = figure_1(tmp_path, quick=True, subdivisions=3)
    image = _check(result, "fig1")
    assert result["parameters"]["n_points"] == 642
    # four panels side by side, each with a model drawn in it
    width = result["size"][0]
    for panel in range(4):
        strip = image[:, panel * width // 4 : (panel + 1) * width // 4]
        assert (strip < 200).any(axis=2).mean() > 0.05


def test_figure_2_counts_every_neighbor_pair(tmp_path):
    from scipy.spatial import cKDTree

    from cchsal.io import read

    result = figure_2(tmp_path, quick=True, model="cow")
    _check(result, "fig2")
    points = read(cchsal.data.path("cow.obj")).points
    counts = cKDTree(points).query_ball_point(points, result["parameters"]["radius"], return_length=True)
    assert result["parameters"]["pairs"] == counts.sum()  # ordered pairs in closed balls, self pairs included
    assert result["parameters"]["bins"] == 931  # the paper's k for the cow (N = 2903 -> 931 as for 2904)


def test_figure_3_rows_grow_with_the_radius(tmp_path):
    result = figure_3(tmp_path, quick=True, model="cow", bins=400, row=200)
    _check(result, "fig3")
    sums = [result["parameters"]["mode_row_sums"][f"{f:g}"] for f in figures.RADIUS_FRACTIONS]
    assert all(a < b for a, b in zip(sums, sums[1:]))  # larger balls hold every smaller ball's pairs
    with pytest.raises(ValueError, match="row must be in"):
        figure_3(tmp_path, quick=True, model="cow", bins=400, row=400)


def test_figure_4(tmp_path):
    result = figure_4(tmp_path, quick=True, model="cow")
    _check(result, "fig4")
    radii = [run["radius"] for run in result["parameters"]["runs"]]
    assert np.allclose(np.array(radii) / radii[0], [1, 2, 3, 4])


def test_figure_5_marks_the_papers_bin_counts(tmp_path):
    result = figure_5(tmp_path, quick=True)
    _check(result, "fig5", colorful=False)
    # the checks of docs/method.rst, section 'CCH saliency', as the paper prints them
    assert result["parameters"]["marked"] == {"2904": 931, "35947": 1485, "2396": 890, "100000": 1710, "1000000": 2201}


def test_figure_6(tmp_path):
    result = figure_6(tmp_path, quick=True, model="cow", extra_bins=(1500, 2000))
    _check(result, "fig6")
    assert [run["bins"] for run in result["parameters"]["runs"]] == [931, 1500, 2000]


def test_figure_7(tmp_path):
    result = figure_7(tmp_path, quick=True, models=("cow",))
    _check(result, "fig7")
    assert result["parameters"]["runs"][0]["n_points"] == 2903


def test_figure_8(tmp_path):
    result = figure_8(tmp_path, quick=True, models=("cow",))
    _check(result, "fig8")
    (run,) = result["parameters"]["runs"]
    assert run["kept_points"] == round(0.1 * 2903)
    assert run["target_faces"] == round(0.05 * 5804)
    assert run["target_faces"] - 1 <= run["simplified_faces"] <= run["target_faces"]


def test_every_figure_is_listed():
    assert list(FIGURES) == [f"fig{i}" for i in range(1, 9)]
    assert FIGURES["fig8"] is figure_8


def test_figures_reject_bad_input(tmp_path):
    with pytest.raises(InputError, match="unknown model 'dragon'"):
        figure_4(tmp_path, quick=True, model="dragon")
    with pytest.raises(InputError, match="not found"):
        figure_7(tmp_path, quick=True, models=("cow",), data_dir=tmp_path)
    with pytest.raises(InputError, match="not an existing directory"):
        figure_5(tmp_path / "missing", quick=True)

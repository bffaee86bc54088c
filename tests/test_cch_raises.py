"""The raise paths of cchsal.cch's public functions that tests/test_cch.py does not reach."""

import numpy as np
import pytest

from cchsal.cch import cch_histogram, cch_paper_saliency, inverted_pmf, quantize


@pytest.mark.parametrize(
    ("histogram", "match"),
    [(np.ones((2, 3)), r"histogram must be a square \(k, k\) array; got \(2, 3\)"),
     (np.ones(4), r"histogram must be a square \(k, k\) array; got \(4,\)"),
     (np.zeros((3, 3)), r"histogram is empty \(its sum is 0\)")],
)  # fmt: skip
def test_inverted_pmf_refuses(histogram, match):
    with pytest.raises(ValueError, match=match):
        inverted_pmf(histogram)


@pytest.mark.parametrize(
    ("arguments", "error", "match"),
    [
        ((np.zeros((3, 2)), 4), ValueError, r"curvature must have shape \(n,\); got \(3, 2\)"),
        ((np.array([0.0, np.nan, np.inf]), 4), ValueError, r"curvature has 2 NaN or infinite value\(s\)"),
        ((np.zeros(3), 0), ValueError, "bins must be an integer >= 1; got 0"),
        ((np.zeros(3), 2.5), TypeError, "bins must be an integer; got float"),
    ],
)  # fmt: skip
def test_quantize_refuses(arguments, error, match):
    with pytest.raises(error, match=match):
        quantize(*arguments)


def test_quantize_refuses_unknown_mode_and_bad_percentiles():
    with pytest.raises(ValueError, match="quantization must be one of 'uniform', 'clipped'; got 'log'"):
        quantize(np.arange(5.0), 3, quantization="log")
    with pytest.raises(ValueError, match="clip_percentiles"):
        quantize(np.arange(5.0), 3, quantization="clipped", clip_percentiles=(90.0, 10.0))
    assert quantize(np.zeros(0), 3).shape == (0,)


@pytest.mark.parametrize("function", [cch_histogram, cch_paper_saliency])
def test_histogram_and_saliency_refuse_bad_options(function):
    points = np.random.default_rng(0).random((6, 3))
    with pytest.raises(ValueError, match="radius must be a finite number > 0; got -1.0"):
        function(points, np.zeros(6), radius=-1.0)
    with pytest.raises(ValueError, match=r"curvature must have shape \(6,\)"):
        function(points, np.zeros(5))
    with pytest.raises(ValueError, match="quantization must be one of"):
        function(points, np.zeros(6), quantization="log")

"""cchsal.walk.fixed_point_round against numpy's rint, on the range the fixed point uses."""

import numpy as np
from numba import njit

from cchsal.smooth import fixed_point_bits
from cchsal.walk import fixed_point_round


@njit(cache=False)
def _round_all(values):
    out = np.empty(values.shape[0], dtype=np.int64)
    for q in range(values.shape[0]):  # the loop the kernels vectorize
        out[q] = fixed_point_round(values[q])
    return out


def _hard_values(rng):
    limit = 2.0**62
    halves = np.arange(-2000, 2000) + 0.5  # ties: to even, as np.rint
    parts = [
        rng.standard_normal(500_000) * 10.0 ** rng.uniform(-12, 18.6, 500_000),  # every scale below 2^62
        rng.uniform(-limit, limit, 500_000),
        halves,
        halves * 2.0**11,  # ties of the multiple of 2^11 the first step rounds to
        (np.arange(-2000, 2000) + 0.5) * 2.0**10,
        np.nextafter(halves, np.inf),
        np.nextafter(halves, -np.inf),
        rng.integers(-(2**52), 2**52, 200_000).astype(np.float64) + rng.choice([0.0, 0.25, 0.5, 0.75], 200_000),
        np.array([0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, 2.0**51, 2.0**52, 2.0**53 + 2, -(2.0**53) - 2]),
        np.nextafter(np.array([limit, -limit]), 0.0),
    ]
    values = np.concatenate(parts)
    return values[np.abs(values) < limit]


def test_fixed_point_round_is_numpy_s_rint_below_2_to_the_62():
    values = _hard_values(np.random.default_rng(7))
    assert len(values) > 1_000_000
    np.testing.assert_array_equal(_round_all(values), np.rint(values).astype(np.int64))


def test_every_fixed_point_term_is_in_the_exact_range():
    # the kernels round terms |w x| <= value_bound 2^s with w <= 1: below 2^62 for any bound
    for value_bound, count_bound in [(1.0, 1), (22.0, 1), (1e-300, 1), (5.0, 10**6), (1e300, 3)]:
        s = fixed_point_bits(value_bound, count_bound)
        assert np.ldexp(value_bound, s) < 2.0**62

"""The report's rank statistics (IQM's trimmed mean, Spearman's ρ, the average ranks behind the probability of
improvement) are salrl's own numpy code, kept out of ``scipy.stats`` for start-up time: they must give
``scipy.stats``' bits exactly, ties and NaNs included."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from salrl.reporting.stats import average_ranks, spearman, trimmed_mean

# Few distinct values, so that ties are the rule rather than the exception.
_values = st.one_of(st.integers(-3, 3).map(float), st.floats(-1e6, 1e6, allow_nan=False, width=32))
_samples = arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(1, 30)), elements=_values)


@settings(max_examples=200, deadline=None)
@given(_samples, st.sampled_from([0.0, 0.1, 0.25, 0.49]))
def test_the_same_bits_as_scipy(x, proportion):
    for axis in (0, -1):
        np.testing.assert_array_equal(average_ranks(x, axis), scipy.stats.rankdata(x, axis=axis))
        assert np.array_equal(trimmed_mean(x, proportion, axis), scipy.stats.trim_mean(x, proportion, axis=axis))
    if x.shape[1] >= 3 and np.ptp(x[0]) > 0 and np.ptp(x[-1]) > 0:
        assert spearman(x[0], x[-1]) == scipy.stats.spearmanr(x[0], x[-1]).statistic


def test_nan_and_edge_cases():
    x = np.array([[1.0, np.nan, 2.0], [3.0, 1.0, 1.0]])
    np.testing.assert_array_equal(average_ranks(x), [[np.nan] * 3, [3.0, 1.5, 1.5]])
    assert np.isnan(trimmed_mean(np.array([]), 0.25))
    with pytest.raises(ValueError, match="cut"):
        trimmed_mean(np.arange(4.0), 0.8)
    with pytest.raises(ValueError, match="1-d samples"):
        spearman(np.arange(3.0), np.arange(4.0))
    assert spearman(np.array([1.0, 2.0, 3.0]), np.array([30.0, 20.0, 10.0])) == -1.0

"""Percentile bootstrap over seeds and the pivots of the results table."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from salrl.reporting.stats import bootstrap_ci, bootstrap_diff_ci, final_values, pivot, values_at_samples
from tests.reporting._synthetic import synthetic_results


def test_bootstrap_ci_returns_the_mean_and_brackets_it():
    values = np.array([1.0, 2.0, 4.0, 7.0, 11.0])
    mean, lo, hi = bootstrap_ci(values, np.random.default_rng(0))
    assert mean == pytest.approx(5.0)
    assert lo < mean < hi
    assert values.min() <= lo and hi <= values.max()


@pytest.mark.slow
def test_bootstrap_ci_covers_the_true_mean_at_about_the_nominal_rate():
    rng = np.random.default_rng(1)
    hits = 0
    reps = 300
    for _ in range(reps):
        sample = rng.normal(3.0, 2.0, size=25)
        _, lo, hi = bootstrap_ci(sample, rng, n_resamples=600)
        hits += lo <= 3.0 <= hi
    assert 0.88 <= hits / reps <= 0.99


def test_bootstrap_ci_shrinks_with_more_seeds():
    rng = np.random.default_rng(2)

    def mean_width(n: int) -> float:
        widths = []
        for _ in range(40):
            _, lo, hi = bootstrap_ci(rng.normal(0.0, 1.0, n), rng, n_resamples=500)
            widths.append(hi - lo)
        return float(np.mean(widths))

    w5, w20, w80 = mean_width(5), mean_width(20), mean_width(80)
    assert w80 < w20 < w5
    assert w20 / w80 == pytest.approx(2.0, rel=0.25)  # ~ 1/sqrt(n)


def test_two_dimensional_input_is_the_one_dimensional_ci_of_every_column():
    values = np.random.default_rng(3).normal(size=(6, 4))
    mean, lo, hi = bootstrap_ci(values, np.random.default_rng(7), n_resamples=300)
    assert mean.shape == lo.shape == hi.shape == (4,)
    for j in range(4):
        m1, l1, h1 = bootstrap_ci(values[:, j], np.random.default_rng(7), n_resamples=300)
        assert (mean[j], lo[j], hi[j]) == pytest.approx((m1, l1, h1))


def test_nans_are_skipped_and_an_empty_point_is_nan():
    values = np.array([[1.0, np.nan], [3.0, np.nan], [np.nan, np.nan], [5.0, np.nan]])
    mean, lo, hi = bootstrap_ci(values, np.random.default_rng(0))
    assert mean[0] == pytest.approx(3.0)
    assert 1.0 <= lo[0] <= hi[0] <= 5.0
    assert np.isnan(mean[1]) and np.isnan(lo[1]) and np.isnan(hi[1])


def test_one_seed_gives_a_zero_width_interval():
    assert bootstrap_ci([4.2], np.random.default_rng(0)) == pytest.approx((4.2, 4.2, 4.2))


@pytest.mark.parametrize("kwargs", [{"level": 1.0}, {"level": 0.0}, {"n_resamples": 0}])
def test_bad_arguments_raise(kwargs):
    with pytest.raises(ValueError):
        bootstrap_ci([1.0, 2.0], np.random.default_rng(0), **kwargs)
    with pytest.raises(ValueError):
        bootstrap_ci(np.zeros((0,)), np.random.default_rng(0))


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.integers(1, 12), elements=st.floats(-1e6, 1e6)), st.integers(0, 2**32 - 1))
def test_interval_lies_within_the_data(values, seed):
    mean, lo, hi = bootstrap_ci(values, np.random.default_rng(seed), n_resamples=200)
    tol = 1e-9 * (1 + np.abs(values).max())
    assert values.min() - tol <= lo <= hi <= values.max() + tol
    assert values.min() - tol <= mean <= values.max() + tol


def test_difference_of_two_groups():
    rng = np.random.default_rng(4)
    a, b = rng.normal(10.0, 1.0, 8), rng.normal(0.0, 1.0, 5)
    d, lo, hi = bootstrap_diff_ci(a, b, rng)
    assert d == pytest.approx(a.mean() - b.mean())
    assert 0.0 < lo < d < hi
    d, lo, hi = bootstrap_diff_ci(a, a, rng, paired=True)
    assert (d, lo, hi) == (0.0, 0.0, 0.0)
    d, lo, hi = bootstrap_diff_ci(a, a, rng)  # unpaired: same data, interval straddles 0
    assert lo < 0.0 < hi
    with pytest.raises(ValueError):
        bootstrap_diff_ci(a, b, rng, paired=True)


# ---- pivots -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def table() -> pa.Table:
    return synthetic_results(3, 4, np.random.default_rng(0))[0]


def test_pivot_shapes_and_values(table):
    p = pivot(table, "sal", "bad", "performance")
    assert p.values.shape == (3, 5)
    assert list(p.seeds) == [0, 1, 2] and list(p.iterations) == [0, 1, 2, 3, 4]
    rows = table.filter(
        pa.compute.and_(
            pa.compute.and_(pa.compute.equal(table["method"], "sal"), pa.compute.equal(table["demo"], "bad")),
            pa.compute.and_(pa.compute.equal(table["seed"], 2), pa.compute.equal(table["iteration"], 3)),
        )
    )
    assert p.values[2, 3] == rows["performance"][0].as_py()
    rl = pivot(table, "rl", None, "trajectories")
    assert rl.values[0, 2] == 2 * 1231
    assert pivot(table, "nope", "bad", "performance").empty


def test_pivot_accepts_the_runners_seed_index_column_and_marks_missing_rows(table):
    renamed = table.rename_columns(["seed_index" if c == "seed" else c for c in table.column_names])
    keep = pa.compute.invert(
        pa.compute.and_(pa.compute.equal(renamed["seed_index"], 1), pa.compute.equal(renamed["iteration"], 2))
    )
    p = pivot(renamed.filter(keep), "al-pfp", "good", "performance")
    assert np.isnan(p.values[1, 2]) and not np.isnan(p.values[0, 2])


def test_pivot_rejects_duplicate_rows_and_unknown_columns(table):
    with pytest.raises(ValueError, match="more than one row"):
        pivot(pa.concat_tables([table, table]), "sal", "bad", "performance")
    with pytest.raises(ValueError, match="no column"):
        pivot(table, "sal", "bad", "nonexistent")


def test_final_values_and_values_at_samples(table):
    it, vals = final_values(table, "rl", "none", "performance")
    assert it == 4 and vals.shape == (3,)
    sal_budget = 231 + 4 * 1231
    at, used = values_at_samples(table, "rl", "none", "performance", sal_budget)
    np.testing.assert_array_equal(at, vals)
    assert np.all(used == 4 * 1231)
    at2, used2 = values_at_samples(table, "rl", "none", "performance", 2 * 1231 + 5)
    np.testing.assert_array_equal(at2, pivot(table, "rl", "none", "performance").values[:, 2])
    at3, _ = values_at_samples(table, "sal", "bad", "performance", 100)  # before SAL's first evaluation
    assert np.all(np.isnan(at3))
    with pytest.raises(LookupError):
        final_values(table, "nope", "bad", "performance")


def test_bootstrap_means_sum_the_seeds_in_their_order_not_the_blas_order():
    # A resample's mean is Σ_j c_j·x_j / Σ_j c_j, summed seed by seed: with x = (1e16, 1, −1e16) a resample that
    # draws each seed once gives (1e16 + 1) − 1e16 = 0 in that order, where another order (a BLAS's, which follows
    # the CPU) could give 1. The same order on every machine is what makes an interval's bits machine-independent.
    from salrl.reporting.stats import _resample_means  # noqa: PLC0415

    values = np.array([[1e16], [1.0], [-1e16]])
    rng = np.random.default_rng(3)
    counts = np.random.default_rng(3).multinomial(3, np.full(3, 1 / 3), size=400).astype(float)
    means = _resample_means(values, rng, 400)[:, 0]
    expected = []
    for c in counts:
        total = 0.0
        for j in range(3):
            total += c[j] * values[j, 0]
        expected.append(total / c.sum())
    assert np.array_equal(means, np.array(expected))
    once_each = np.all(counts == 1.0, axis=1)
    assert once_each.any() and np.all(means[once_each] == 0.0)

"""Property tests of the projection mathematics (salrl.al.projection): λ/κ of eq. 3 (eq. 4.1),
the recursion μ̄_i = λ_i μ_i + (1 − λ_i) μ̄_{i−1} of Algorithm 1, the mixture ρ of eq. 2 and the
Policy Fusion Projection of eq. 4 (SEED-NOTES items 14-15)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from salrl.al.projection import (
    fuse_policies,
    fused_probabilities,
    mixture_weights,
    projection_coefficient,
    projection_sequence,
)

FLOATS = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def projection_problems(draw, max_policies: int = 8, max_dim: int = 6):
    """μ_0..μ_i (rows) and a target μ_D, as random vectors."""
    d = draw(st.integers(1, max_dim))
    n = draw(st.integers(1, max_policies))
    mus = draw(arrays(np.float64, (n, d), elements=FLOATS))
    target = draw(arrays(np.float64, (d,), elements=FLOATS))
    return mus, target


coefficient_lists = st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=0, max_size=8).map(np.array)


def _scale(*xs: np.ndarray) -> float:
    return 1.0 + max(float(np.abs(x).max()) for x in xs) ** 2


# ----------------------------------------------------------------------------- λ / κ (eq. 3)
@given(projection_problems(max_policies=2))
def test_coefficient_is_the_foot_of_the_perpendicular(problem):
    # λ minimises ‖μ̄_{i−1} + λ(μ_i − μ̄_{i−1}) − μ_D‖ over the whole line (Figure 4.1).
    mus, target = problem
    if mus.shape[0] < 2:
        mus = np.vstack([mus, mus + 1.0])
    prev, mu = mus[0], mus[1]
    lam = projection_coefficient(mu, prev, target)
    step = mu - prev
    if float(step @ step) == 0.0:
        assert lam == 0.0
        return
    residual = prev + lam * step - target
    # The residual is orthogonal to the step.
    assert abs(float(residual @ step)) <= 1e-7 * _scale(mus, target) * (1.0 + float(np.linalg.norm(step)))


@given(arrays(np.float64, st.integers(1, 6), elements=FLOATS), arrays(np.float64, 6, elements=FLOATS))
def test_zero_denominator_gives_zero(mu, target):
    # μ_i = μ̄_{i−1}: the denominator of eq. 3 is 0, and SEED-NOTES item 14 makes λ = 0.
    assert projection_coefficient(mu, mu.copy(), target[: mu.shape[0]]) == 0.0


def test_zero_denominator_inside_a_sequence_leaves_mu_bar_unchanged():
    mus = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, 2.0]])
    seq = projection_sequence(mus, np.array([2.0, 5.0]))
    assert seq.raw[0] == 0.0 and seq.clipped[0] == 0.0
    np.testing.assert_array_equal(seq.mu_bar[1], mus[0])
    assert seq.raw[1] == pytest.approx(0.5)


@pytest.mark.slow
# ----------------------------------------------------------------------------- the recursion
@settings(max_examples=200)
@given(projection_problems())
def test_clipped_distance_to_demonstration_never_increases(problem):
    # With λ clipped to [0, 1], every step moves μ̄ along a segment towards the foot of the
    # perpendicular, so ‖μ̄_i − μ_D‖ is non-increasing (the projection method's guarantee).
    mus, target = problem
    seq = projection_sequence(mus, target, mode="clip")
    dist = np.linalg.norm(seq.mu_bar - target, axis=1)
    tol = 1e-9 * np.sqrt(_scale(mus, target))
    assert np.all(np.diff(dist) <= tol), dist


@pytest.mark.slow
@settings(max_examples=200)
@given(projection_problems())
def test_raw_and_clipped_are_recorded_as_computed(problem):
    mus, target = problem
    for mode in ("clip", "raw"):
        seq = projection_sequence(mus, target, mode=mode)
        assert seq.raw.shape == seq.clipped.shape == (mus.shape[0] - 1,)
        np.testing.assert_array_equal(seq.clipped, np.clip(seq.raw, 0.0, 1.0))
        assert seq.out_of_range == int(np.sum((seq.raw < 0) | (seq.raw > 1)))
        np.testing.assert_array_equal(seq.mu_bar[0], mus[0])  # μ̄_0 = μ_0
        for j in range(1, mus.shape[0]):
            # raw_j is eq. 3 against the μ̄ chain actually followed; μ̄ moves by the mode's step.
            assert seq.raw[j - 1] == projection_coefficient(mus[j], seq.mu_bar[j - 1], target)
            step = seq.clipped[j - 1] if mode == "clip" else seq.raw[j - 1]
            np.testing.assert_allclose(
                seq.mu_bar[j],
                step * mus[j] + (1 - step) * seq.mu_bar[j - 1],
                rtol=1e-12,
                atol=1e-12 * _scale(mus, target),
            )


@pytest.mark.slow
@settings(max_examples=200)
@given(projection_problems())
def test_clipped_mu_bar_is_the_mixture_of_past_mus(problem):
    # Eq. 4.12: μ̄_i = Σ_j p_j μ_j with the p_j of eq. 2, i.e. μ̄_i stays in the convex hull.
    mus, target = problem
    seq = projection_sequence(mus, target)
    p = mixture_weights(seq.clipped)
    np.testing.assert_allclose(p @ mus, seq.mu_bar[-1], rtol=1e-9, atol=1e-9 * _scale(mus, target))


def test_raw_mode_is_the_literal_algorithm_and_can_leave_the_hull():
    # μ_0 = (0, 0), μ_1 = (1, 0), μ_D = (2, 0): λ_1 = 2 > 1. Literal Algorithm 1 moves μ̄_1 to
    # (2, 0), outside the segment [μ_0, μ_1]; the clipped default stops at μ_1.
    mus = np.array([[0.0, 0.0], [1.0, 0.0]])
    target = np.array([2.0, 0.0])
    raw = projection_sequence(mus, target, mode="raw")
    clip = projection_sequence(mus, target, mode="clip")
    assert raw.raw[0] == pytest.approx(2.0) and clip.raw[0] == pytest.approx(2.0)
    assert raw.clipped[0] == clip.clipped[0] == 1.0
    np.testing.assert_allclose(raw.mu_bar[1], [2.0, 0.0])
    np.testing.assert_allclose(clip.mu_bar[1], [1.0, 0.0])
    assert raw.out_of_range == 1


def test_raw_mode_with_negative_lambda_moves_away_from_the_new_policy():
    mus = np.array([[0.0, 0.0], [1.0, 0.0]])
    seq = projection_sequence(mus, np.array([-1.0, 3.0]), mode="raw")
    assert seq.raw[0] == pytest.approx(-1.0)
    np.testing.assert_allclose(seq.mu_bar[1], [-1.0, 0.0])  # not a convex combination of μ_0, μ_1


def test_sequence_refuses_mismatched_shapes_and_modes():
    with pytest.raises(ValueError, match="target"):
        projection_sequence(np.zeros((2, 3)), np.zeros(4))
    with pytest.raises(ValueError, match="non-empty"):
        projection_sequence(np.zeros((0, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="'clip' or 'raw'"):
        projection_sequence(np.zeros((2, 3)), np.zeros(3), mode="clipped")


# ----------------------------------------------------------------------------- eq. 2 / eq. 4
@given(coefficient_lists)
def test_mixture_weights_are_the_unrolled_products_of_eq_2(kappa):
    p = mixture_weights(kappa)
    i = kappa.shape[0]
    assert p.shape == (i + 1,)
    assert np.all(p >= 0.0)
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    # p_j = κ_j Π_{m > j}(1 − κ_m), with κ_0 = 1 (π̂_0 = π_0).
    for j in range(i + 1):
        k_j = 1.0 if j == 0 else kappa[j - 1]
        expected = k_j * np.prod(1.0 - kappa[j:])
        assert p[j] == pytest.approx(expected, abs=1e-12)


@settings(max_examples=150)
@given(coefficient_lists, st.integers(1, 5), st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_eq_4_recursion_equals_fused_probabilities(kappa, n_states, n_actions, seed):
    rng = np.random.default_rng(seed)
    policies = rng.dirichlet(np.ones(n_actions), size=(kappa.shape[0] + 1, n_states))
    # π̂_0 = π_0; π̂_i = κ_i π_i + (1 − κ_i) π̂_{i−1}, step by step.
    fused = policies[0]
    for j, k in enumerate(kappa, start=1):
        fused = k * policies[j] + (1.0 - k) * fused
    np.testing.assert_allclose(fused_probabilities(policies, kappa), fused, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fused.sum(axis=1), 1.0)


def test_mixture_weights_refuse_unclipped_coefficients():
    with pytest.raises(ValueError, match="clip"):
        mixture_weights(np.array([0.5, 1.2]))
    with pytest.raises(ValueError, match="clip"):
        mixture_weights(np.array([-0.1]))


@settings(max_examples=150)
@given(coefficient_lists, st.integers(1, 6), st.integers(2, 4), st.integers(0, 2**32 - 1))
def test_fuse_policies_picks_a_most_voted_action(kappa, n_states, n_actions, seed):
    rng = np.random.default_rng(seed)
    tables = rng.integers(0, n_actions, size=(kappa.shape[0] + 1, n_states))
    onehot = np.eye(n_actions)[tables]
    votes = fused_probabilities(onehot, kappa)
    fused = fuse_policies(tables, kappa, n_actions)
    assert fused.shape == (n_states,)
    np.testing.assert_allclose(votes[np.arange(n_states), fused], votes.max(axis=1), atol=1e-12)


def test_fuse_policies_tie_goes_to_the_newest_policy():
    # κ_1 = 1/2: p = (1/2, 1/2). π_0 votes action 0, π_1 action 1 in state 0 (a tie), and the
    # reverse in state 1: the newest policy, π_1, wins both.
    tables = np.array([[0, 1, 2], [1, 0, 2]])
    np.testing.assert_array_equal(fuse_policies(tables, np.array([0.5]), 3), [1, 0, 2])
    # Three policies with p = (1/3, 1/3, 1/3) (κ = 1/2, 1/3), three different actions.
    tables = np.array([[0], [1], [2]])
    p = mixture_weights(np.array([0.5, 1.0 / 3.0]))
    np.testing.assert_allclose(p, 1.0 / 3.0)
    assert fuse_policies(tables, np.array([0.5, 1.0 / 3.0]), 3)[0] == 2


def test_fuse_policies_tie_with_sums_differing_in_the_last_bit():
    # p = (1/4, 1/4, 1/4, 1/4) from κ = (1/2, 1/3, 1/4). Actions 0 and 1 get two votes each;
    # their float sums need not be bit-equal. The newest policy (π_3) decides.
    kappa = np.array([0.5, 1.0 / 3.0, 0.25])
    assert fuse_policies(np.array([[1], [0], [0], [1]]), kappa, 2)[0] == 1
    assert fuse_policies(np.array([[0], [1], [1], [0]]), kappa, 2)[0] == 0
    # Not a tie: p = (0.252, 0.168, 0.28, 0.3); the newest policy's action loses 0.3 to 0.7.
    assert fuse_policies(np.array([[0], [0], [0], [1]]), np.array([0.4, 0.4, 0.3]), 2)[0] == 0


def test_zero_weight_policy_does_not_change_the_fused_policy():
    tables = np.array([[0], [1], [0]])
    before = fuse_policies(tables[:2], np.array([0.5]), 2)  # p = (1/2, 1/2): tie → π_1 → 1
    after = fuse_policies(tables, np.array([0.5, 0.0]), 2)  # p = (1/2, 1/2, 0): same π̂ table
    np.testing.assert_allclose(
        fused_probabilities(np.eye(2)[tables], np.array([0.5, 0.0])),
        fused_probabilities(np.eye(2)[tables[:2]], np.array([0.5])),
    )
    np.testing.assert_array_equal(after, before)


def test_fuse_policies_refuses_a_weight_count_mismatch():
    with pytest.raises(ValueError, match="one action table per weight"):
        fuse_policies(np.zeros((3, 4), dtype=int), np.array([0.5]), 2)


# ---------------------------------------------------------------------------------------------- machine-independent λ
def test_dot_is_correctly_rounded():
    from salrl.utils import dot, norm  # noqa: PLC0415

    # A plain or BLAS sum loses the 1 (1e16 + 1 rounds back to 1e16); the correctly rounded sum keeps it.
    a = np.array([1e16, 1.0, -1e16])
    assert dot(a, np.ones(3)) == 1.0
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=462), rng.normal(size=462)
    assert dot(x, y) == pytest.approx(float(x @ y), rel=1e-12)
    assert norm(np.array([3.0, 4.0])) == 5.0


def test_projection_coefficient_reads_the_correctly_rounded_products():
    # μ_i − μ̄ = (1e16, 1, −1e16) and μ_D − μ̄ = (0, 1, 0): the numerator is exactly 1.
    step = np.array([1e16, 1.0, -1e16])
    kappa = projection_coefficient(step, np.zeros(3), np.array([0.0, 1.0, 0.0]))
    assert kappa == 1.0 / 2e32

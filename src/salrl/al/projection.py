"""The projection mathematics of Algorithms 1-2: λ/κ, μ̄, the mixture ρ of eq. 2 and PFP (eqs. 3-4).

Pure functions on arrays; no environment, no randomness.

* :func:`projection_coefficient` is λ_i of Algorithm 1 and κ_i of eq. 3 (one expression; in SAL the
  target μ_D(i) moves).
* :func:`projection_sequence` runs the recursion μ̄_j = κ_j μ_j + (1 − κ_j) μ̄_{j−1}, j = 1..i, from
  μ̄_0 = μ_0 against one target: Algorithm 1's λ's when the target is the fixed μ_D, and Algorithm
  2's inner loop ("for j = 1, 2, …, i") when it is the current buffer's μ_D(i).
* :func:`mixture_weights` unrolls eq. 2 (equivalently eq. 4) into weights p_j over π_0..π_i.
* :func:`fuse_policies` is the Policy Fusion Projection, eq. 4, made deterministic by argmax with
  ties going to the newest policy (SEED-NOTES item 15).

SEED-NOTES item 14: with approximate RL the coefficients leave [0, 1]; they are clipped for mixing
and voting, the raw values are recorded, and a zero denominator (μ_i = μ̄_{i−1}) gives 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from salrl.rl.continuous import LinearPolicy
from salrl.rl.policies import ExecutablePolicy, Policy
from salrl.utils import dot

__all__ = [
    "ProjectionSequence",
    "projection_coefficient",
    "projection_sequence",
    "mixture_weights",
    "fuse_policies",
    "fused_probabilities",
    "pfp_vote",
    "vote",
]


def projection_coefficient(mu_i: np.ndarray, mu_bar_prev: np.ndarray, mu_target: np.ndarray) -> float:
    """Eq. 3 (λ_i of Algorithm 1, eq. 4.1):

        κ_i = (μ_i − μ̄_{i−1})ᵀ(μ_D − μ̄_{i−1}) / (μ_i − μ̄_{i−1})ᵀ(μ_i − μ̄_{i−1}),

    the position along the line from μ̄_{i−1} to μ_i of the foot of the perpendicular from μ_D.
    Returns 0 when μ_i = μ̄_{i−1} (SEED-NOTES item 14).
    """
    step = np.asarray(mu_i, dtype=np.float64) - mu_bar_prev
    denominator = dot(step, step)  # correctly rounded, so that κ_i is the same on every machine
    if denominator == 0.0:
        return 0.0
    return dot(step, np.asarray(mu_target, dtype=np.float64) - mu_bar_prev) / denominator


@dataclass(frozen=True, eq=False)
class ProjectionSequence:
    """κ_1..κ_i and μ̄_0..μ̄_i against one target μ_D."""

    raw: np.ndarray
    """(i,) κ_j (or λ_j) as computed by eq. 3, j = 1..i."""
    clipped: np.ndarray
    """(i,) the same clipped to [0, 1]: the weights used for mixing (eq. 2) and voting (eq. 4)."""
    mu_bar: np.ndarray
    """(i + 1, d) μ̄_0..μ̄_i."""
    mus: np.ndarray
    """(i + 1, d) the μ_0..μ_i the recursion ran over."""

    @property
    def out_of_range(self) -> int:
        """How many raw coefficients fell outside [0, 1]."""
        return count_out_of_range(self.raw)


def count_out_of_range(coefficients: np.ndarray) -> int:
    """How many λ/κ lie outside [0, 1] (SEED-NOTES item 14)."""
    raw = np.asarray(coefficients)
    return int(np.count_nonzero((raw < 0.0) | (raw > 1.0)))


def projection_sequence(
    mus: np.ndarray, mu_target: np.ndarray, mode: Literal["clip", "raw"] = "clip"
) -> ProjectionSequence:
    """Run the projection recursion over μ_0..μ_i (rows of ``mus``) against ``mu_target``.

    ``mode="clip"`` (default) moves μ̄ with the clipped coefficient, so μ̄_i stays in the convex
    hull of μ_0..μ_i and is the feature expectation of the mixture ρ_i (eq. 4.12); ``mode="raw"``
    moves it with the raw coefficient, the literal Algorithm 1 (μ̄ may leave the hull). Either
    way the clipped values are reported for mixing and voting.
    """
    mus = np.asarray(mus, dtype=np.float64)
    if mus.ndim != 2 or mus.shape[0] < 1:
        raise ValueError(f"mus must be a non-empty (i + 1, d) array, got shape {mus.shape}")
    mu_target = np.asarray(mu_target, dtype=np.float64)
    if mu_target.shape != mus.shape[1:]:
        raise ValueError(f"target μ has shape {mu_target.shape}, feature expectations {mus.shape[1:]}")
    if mode not in ("clip", "raw"):
        raise ValueError(f"lambda mode must be 'clip' or 'raw', got {mode!r}")
    n = mus.shape[0] - 1
    raw = np.empty(n)
    mu_bar = np.empty_like(mus)
    mu_bar[0] = mus[0]
    for j in range(1, n + 1):
        raw[j - 1] = projection_coefficient(mus[j], mu_bar[j - 1], mu_target)
        step = raw[j - 1] if mode == "raw" else min(max(raw[j - 1], 0.0), 1.0)
        mu_bar[j] = step * mus[j] + (1.0 - step) * mu_bar[j - 1]
    return ProjectionSequence(raw=raw, clipped=np.clip(raw, 0.0, 1.0), mu_bar=mu_bar, mus=mus)


def mixture_weights(coefficients: np.ndarray) -> np.ndarray:
    """Eq. 2 unrolled: p_j over π_0..π_i from κ_1..κ_i (each in [0, 1]).

    p_i = κ_i, p_{i−1} = (1 − κ_i) κ_{i−1}, …, p_0 = (1 − κ_i)…(1 − κ_1). The same products are the
    weights of eq. 4's recursion π̂_i = κ_i π_i + (1 − κ_i) π̂_{i−1} with π̂_0 = π_0 (SEED-NOTES 15);
    they sum to 1.
    """
    k = np.asarray(coefficients, dtype=np.float64)
    if k.ndim != 1:
        raise ValueError("coefficients must be a 1-d array κ_1..κ_i")
    if np.any((k < 0.0) | (k > 1.0)) or not np.all(np.isfinite(k)):
        raise ValueError("mixture coefficients must lie in [0, 1]; clip them first (SEED-NOTES item 14)")
    extended = np.concatenate(([1.0], k))  # π̂_0 = π_0: "κ_0 = 1"
    # survival[j] = Π_{m > j} (1 − κ_m): the chance that no newer policy took over.
    survival = np.concatenate((np.cumprod((1.0 - extended[:0:-1]))[::-1], [1.0]))
    return extended * survival


def fused_probabilities(policies: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """π̂_i of eq. 4 as a stochastic table: Σ_j p_j π_j, with p_j from :func:`mixture_weights`.

    ``policies`` is (i + 1, n_states, n_actions): π_0..π_i as probability tables.
    """
    policies = np.asarray(policies, dtype=np.float64)
    p = mixture_weights(coefficients)
    if policies.ndim != 3 or policies.shape[0] != p.shape[0]:
        raise ValueError(f"need one policy per weight: {p.shape[0]} weights, policies {policies.shape}")
    return np.tensordot(p, policies, axes=1)


def fuse_policies(action_tables: np.ndarray, coefficients: np.ndarray, n_actions: int) -> np.ndarray:
    """PFP (eq. 4) made deterministic: the most-voted action per state, ties to the newest policy.

    ``action_tables`` is (i + 1, n_states): the deterministic π_0..π_i. Each policy votes for its
    action with weight p_j (the κ-weighted vote of Section III.B); among tied actions the one chosen
    by the newest policy with a non-zero weight that chose any of them wins (SEED-NOTES item 15).
    """
    return vote(action_tables, mixture_weights(coefficients), n_actions)


def vote(action_tables: np.ndarray, weights: np.ndarray, n_actions: int) -> np.ndarray:
    """The weighted vote behind :func:`fuse_policies`, for any weights p_j over the policies."""
    tables = np.asarray(action_tables)
    if tables.ndim != 2:
        raise ValueError("action tables must be a 2-d array (policies, states)")
    p = np.asarray(weights, dtype=np.float64)
    if tables.shape[0] != p.shape[0]:
        raise ValueError(f"need one action table per weight: {p.shape[0]} weights, {tables.shape[0]} tables")
    n_policies, n_states = tables.shape
    votes = np.zeros((n_states, n_actions))
    np.add.at(votes, (np.broadcast_to(np.arange(n_states), tables.shape), tables), p[:, None])
    best = votes.max(axis=1, keepdims=True)
    # Equal float sums computed in different orders can differ in the last bit: compare with a tolerance.
    tied = votes >= best - 1e-12 * max(1.0, float(best.max()))
    fused = votes.argmax(axis=1)
    contested = np.flatnonzero(tied.sum(axis=1) > 1)
    voters = np.flatnonzero(p > 0.0)[::-1]  # newest first; a policy with no weight casts no vote
    for s in contested:
        for j in voters:
            if tied[s, tables[j, s]]:
                fused[s] = tables[j, s]
                break
    return fused


def pfp_vote(policies: Sequence[ExecutablePolicy], weights: np.ndarray) -> ExecutablePolicy:
    """π̂ of eq. 4 as a deterministic policy: the κ-weighted vote of the deterministic π_0..π_i (:func:`vote`).

    Policies that are functions of a continuous state (not tables) vote at every state they are executed in:
    their own ``vote`` builds that policy (:meth:`salrl.rl.continuous.LinearPolicy.vote`).
    """
    tables = [policy for policy in policies if isinstance(policy, Policy)]
    if len(tables) == len(policies):
        n_actions = tables[0].n_actions
        return Policy.from_actions(vote(np.stack([table.actions for table in tables]), weights, n_actions), n_actions)
    voter = policies[-1]
    members = [policy for policy in policies if isinstance(policy, (Policy, LinearPolicy))]
    if not isinstance(voter, LinearPolicy) or len(members) != len(policies):
        raise TypeError("a vote of policies of the continuous state is over tables and linear policies")
    return voter.vote(members, weights)

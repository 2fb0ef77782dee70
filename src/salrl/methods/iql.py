"""Tabular Implicit Q-Learning: Kostrikov, Nair & Levine 2021, "Offline Reinforcement Learning with Implicit
Q-Learning" (eqs. 5-7).

IQL learns from a fixed dataset of transitions (s, a, r, s') and never queries an action the data does not
contain. Its three losses, with L₂^τ(u) = |τ − 1(u < 0)| u² the expectile loss:

    L_V(ψ) = E_(s,a)~D [ L₂^τ(Q(s, a) − V(s)) ]                                           (eq. 5)
    L_Q(θ) = E_(s,a,s')~D [ (r(s, a) + γ V(s') − Q(s, a))² ]                               (eq. 6)
    L_π(φ) = E_(s,a)~D [ exp(β (Q(s, a) − V(s))) log π(a | s) ]   (maximised)               (eq. 7)

V is the τ-expectile of Q(s, ·) over the actions the data took in s: the mean at τ = 0.5 (SARSA on the
behaviour policy), the maximum over the data's actions as τ → 1 (Q-learning restricted to the data's support).

**Tabular and exact.** With one parameter per state and per state-action pair, each loss has a closed-form
minimiser given the other table, and :func:`iql_values` alternates them to their joint fixed point instead of
taking stochastic gradient steps:

* eq. 5: V(s) is the weighted τ-expectile of {Q(s, a)} with weights n(s, a), the data's counts, found by
  iteratively reweighted means (Newton's method on a piecewise quadratic: exact after finitely many steps);
* eq. 6: Q(s, a) = r̄(s, a) + γ Σ_s' P̂_c(s' | s, a) V(s'), the empirical mean of the targets;
* eq. 7: π(a | s) ∝ n(s, a) exp(β (Q(s, a) − V(s))), the weighted maximum-likelihood policy.

The expectile is monotone and shifts with its argument, so each sweep is a γ-contraction in the sup norm and
the iteration converges geometrically to the unique fixed point that full-batch training of eqs. 5-6 with
exact tables would reach; it stops once no Q changes by more than ``tolerance`` (relative). The method's policy
is the argmax of eq. 7's π (ties at random from the learning stream), which for β > 0 prefers high advantages
among the data's actions, weighted by how often each was taken.

**Terminals and truncation.** Eq. 6 does not bootstrap across a terminal transition. The flag comes from the
records alone, as in an offline dataset's ``terminals`` (the task's model is not read: IQL gets no ``model``
information): a trajectory shorter than the horizon ended in a terminal step, and a trajectory of full length
was only cut by the horizon (a time limit: its last step bootstraps from ``final_states``), so a terminal step
that coincides with the horizon cut is treated as a truncation.

**Out of the data.** A state that never appears as a source state has no Q; its V, needed where the data's
transitions lead to it, is the lowest V of the data's states (pessimism about what the data does not show,
which keeps the sweep a contraction). Such states get the uniformly random policy.

**Budget.** IQL is offline: it runs no environment trajectory (``information = {"demo", "reward"}``; it needs
the demonstration's ``rewards`` and ``final_states``). Its curve has a single evaluation, at 0 trajectories,
repeated at every budget checkpoint k·(train + |𝒮_0|) so that its curve aligns with the online methods'
(``extras["environment_trajectories"]`` is 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from salrl.al.loop import check_demonstration
from salrl.data.trajectories import TrajectoryDataset
from salrl.mdp.estimate import Transitions, transitions
from salrl.methods.base import Budget, MethodResult, Recorder, Task
from salrl.methods.mce_irl import hold
from salrl.rl.policies import Policy, greedy_actions
from salrl.seeding import SeedLike, streams
from salrl.settings import Config

if TYPE_CHECKING:
    import scipy.sparse

__all__ = ["INFORMATION", "IQLConfig", "IQLValues", "expectile", "iql_values", "run_iql"]

INFORMATION = frozenset({"demo", "reward"})
"""The demonstration's transitions and the environment's rewards recorded with them."""


@dataclass(frozen=True)
class IQLConfig(Config):
    """Settings of tabular IQL (module docstring); defaults are the paper's for the MuJoCo locomotion tasks."""

    expectile: float = 0.7
    """τ of eq. 5, in (0, 1): 0.7 for the paper's MuJoCo tasks, 0.9 for AntMaze; 0.5 is SARSA, → 1 Q-learning
    on the data's support."""
    temperature: float = 3.0
    """β of eq. 7 (inverse temperature): 3 for the paper's MuJoCo tasks, 10 for AntMaze; 0 clones the data's
    most frequent action."""
    tolerance: float = 1e-10
    """Stop the fixed-point sweeps once max |ΔQ| ≤ tolerance · max(1, max |Q|)."""
    max_iterations: int = 100_000
    """Sweeps at most (γ = 0.9 needs about 220 to reach 1e-10)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.expectile < 1.0:
            raise ValueError(f"IQL: expectile τ must lie in (0, 1), got {self.expectile!r}")
        if not (math.isfinite(self.temperature) and self.temperature >= 0):
            raise ValueError(f"IQL: temperature β must be >= 0, got {self.temperature!r}")
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise ValueError(f"IQL: tolerance must be >= 0, got {self.tolerance!r}")
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ValueError(f"IQL: max_iterations must be an integer >= 1, got {self.max_iterations!r}")


def expectile(values: np.ndarray, weights: np.ndarray, tau: float, start: np.ndarray | None = None) -> np.ndarray:
    """Eq. 5's minimiser per row: the weighted τ-expectile of ``values[s, :]`` with ``weights[s, :]`` ≥ 0.

    Rows without weight give NaN. Each step is the weighted mean under the current asymmetric weights
    |τ − 1(q < v)| (Newton's method on eq. 5's piecewise quadratic); it stops when no row moves by more than
    round-off, which happens after finitely many steps (a few, warm-started from ``start``).
    """
    values, weights = np.asarray(values, dtype=np.float64), np.asarray(weights, dtype=np.float64)
    has = weights.sum(axis=1) > 0
    safe = np.where(weights > 0, values, 0.0)
    total = np.where(has, weights.sum(axis=1), 1.0)
    v = np.where(has, (weights * safe).sum(axis=1) / total, 0.0)
    if start is not None:
        v = np.where(has & np.isfinite(start), start, v)
    for _ in range(10 * values.shape[1] + 100):  # finitely many patterns of sides
        c = weights * np.where(safe >= v[:, None], tau, 1.0 - tau)
        new = np.where(has, (c * safe).sum(axis=1) / np.where(has, c.sum(axis=1), 1.0), 0.0)
        # A value within round-off of v may flip sides forever without moving v: stop on v, not on the pattern.
        done = bool(np.all(np.abs(new - v) <= 1e-13 * np.maximum(1.0, np.abs(v))))
        v = new
        if done:
            break
    return np.where(has, v, np.nan)


@dataclass(frozen=True, eq=False)
class IQLValues:
    """The fixed point of eqs. 5-6 and the policy of eq. 7."""

    q: np.ndarray
    """(S, A) Q; NaN for pairs the data never took."""
    v: np.ndarray
    """(S,) V; for states outside the data, the value used for them (the lowest V of the data's states)."""
    counts: np.ndarray
    """(S, A) n(s, a)."""
    log_policy: np.ndarray
    """(S, A) log π of eq. 7 up to a per-state constant: log n(s, a) + β (Q − V); −inf off the data."""
    sweeps: int
    converged: bool


def _empirical(
    steps: Transitions, done: np.ndarray, n_states: int, n_actions: int
) -> tuple[np.ndarray, np.ndarray, scipy.sparse.csr_matrix]:
    """n(s, a), r̄(s, a) and P̂_c (sparse (S·A, S)): the data's counts, mean rewards and non-terminal successors."""
    pair = steps.states * n_actions + steps.actions
    counts = np.bincount(pair, minlength=n_states * n_actions).astype(np.float64)
    assert steps.rewards is not None
    reward_sum = np.bincount(pair, weights=steps.rewards, minlength=n_states * n_actions)
    mean_reward = np.divide(reward_sum, counts, out=np.zeros_like(counts), where=counts > 0)
    live = ~done
    per_step = 1.0 / counts[pair[live]]  # each target counts 1/n(s, a) in eq. 6's mean
    import scipy.sparse  # noqa: PLC0415  (only when solving: CLI start-up)

    successor = scipy.sparse.csr_matrix(
        (per_step, (pair[live], steps.next_states[live])), shape=(n_states * n_actions, n_states)
    )  # duplicate entries are summed
    return counts.reshape(n_states, n_actions), mean_reward.reshape(n_states, n_actions), successor


def iql_values(
    steps: Transitions,
    done: np.ndarray,
    n_states: int,
    n_actions: int,
    gamma: float,
    config: IQLConfig | None = None,
) -> IQLValues:
    """Eqs. 5-6 to their joint fixed point and eq. 7's policy (module docstring) from recorded transitions
    with their rewards; ``done`` flags the terminal ones (no bootstrap)."""
    config = config or IQLConfig()
    if steps.rewards is None:
        raise ValueError("IQL needs the transitions' rewards")
    counts, mean_reward, successor = _empirical(steps, np.asarray(done, dtype=bool), n_states, n_actions)
    taken = counts > 0
    seen = taken.any(axis=1)
    q = np.where(taken, 0.0, np.nan)
    v = np.zeros(n_states)
    converged, sweeps = False, 0
    while sweeps < config.max_iterations:
        sweeps += 1
        v_seen = expectile(q, counts, config.expectile, v)  # eq. 5
        v = np.where(seen, v_seen, np.nanmin(v_seen[seen]))  # states off the data: the lowest V (pessimism)
        target = mean_reward + gamma * (successor @ v).reshape(n_states, n_actions)  # eq. 6
        new_q = np.where(taken, target, np.nan)
        change = float(np.nanmax(np.abs(new_q - q)))
        q = new_q
        if change <= config.tolerance * max(1.0, float(np.nanmax(np.abs(q)))):
            converged = True
            break
    v_seen = expectile(q, counts, config.expectile, v)
    v = np.where(seen, v_seen, np.nanmin(v_seen[seen]))
    with np.errstate(divide="ignore"):
        log_policy = np.where(taken, np.log(counts) + config.temperature * (q - v[:, None]), -np.inf)  # eq. 7
    return IQLValues(q=q, v=v, counts=counts, log_policy=log_policy, sweeps=sweeps, converged=converged)


def run_iql(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: IQLConfig | None = None,
) -> MethodResult:
    """Tabular IQL (module docstring) from the demonstration's transitions and rewards; 0 environment
    trajectories, its one evaluation repeated at the budget's checkpoints."""
    config = config or IQLConfig()
    engine = task.engine
    check_demonstration(demonstration, engine)
    if demonstration.rewards is None:
        raise ValueError("IQL needs the demonstration's rewards, and this demonstration records none")
    if demonstration.final_states is None:
        raise ValueError("IQL needs the demonstration's final_states (the successor of each last step)")
    learning, reporting = streams(rng)
    steps = transitions(demonstration)
    values = iql_values(steps, steps.ended, engine.n_states, engine.n_actions, engine.gamma, config)
    seen = np.isfinite(values.log_policy).any(axis=1)
    # The argmax of eq. 7's π (ties at random); a state the data never shows: the uniformly random policy.
    logits = np.where(np.isfinite(values.log_policy), values.log_policy, -1e300)
    probs = np.full((engine.n_states, engine.n_actions), 1.0 / engine.n_actions)
    probs[seen] = 0.0
    probs[np.flatnonzero(seen), greedy_actions(logits, learning)[seen]] = 1.0
    policy = Policy(probs)
    recorder = Recorder(task, reporting)
    hold(recorder, policy, 0, budget.iterations, budget.train_trajectories + engine.initial_states.shape[0])
    return MethodResult(
        method="iql",
        information=INFORMATION,
        policy=policy,
        curve=recorder.curve,
        extras={
            "q": values.q,
            "v": values.v,
            "sweeps": values.sweeps,
            "converged": values.converged,
            "states_without_data": int((~seen).sum()),
            "environment_trajectories": 0,
        },
    )

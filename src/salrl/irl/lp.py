"""Inverse reinforcement learning by linear programming (Ng & Russell 2000; thesis Section 2.8.1).

Given the transition matrices of a finite MDP and the demonstrator's action a1(s) in every state,
find a state reward R(s) under which that policy is optimal. With V^π = (I − γ P_a1)^{-1} R the
value of the demonstrator (the "π ≡ a1" of Section 3.4), a1 is optimal iff (eq. 2.8)

    (P_a1 − P_a) (I − γ P_a1)^{-1} R  ≥  0      for every other action a,

and the LP of eqs. 2.9-2.10 (= eqs. 3.2-3.3) picks, among such R, the one that maximises the
summed margin of the best non-demonstrated action over the demonstrator's, minus an L1 penalty:

    maximise    Σ_i  min_{a ≠ a1(i)}  (P_a1(i) − P_a(i)) (I − γ P_a1)^{-1} R   −  λ ‖R‖_1
    subject to  (P_a1 − P_a) (I − γ P_a1)^{-1} R ≥ 0   for all a ≠ a1,     |R_i| ≤ R_max.

(The printed eqs. 2.9 and 3.2 drop the trailing R inside the braces; Ng & Russell's eq. has it.)
Row i of "P_a" is the transition of action a in state i; "a ≠ a1" is per state, a1 varying with
the state as the demonstrator's policy does. With the auxiliary variables t_i (the inner minimum)
and u_i ≥ |R_i| this is the linear program

    min  −Σ t + λ Σ u   s.t.  t_i ≤ D_{i,a} R,  D_{i,a} R ≥ 0,  −u ≤ R ≤ u,  −R_max ≤ R ≤ R_max,

with D_{i,a} = (P_a1(i) − P_a(i)) (I − γ P_a1)^{-1}, solved by ``scipy.optimize.linprog`` (HiGHS).

The transition matrices come either from the exact model or, as the thesis does (eq. 3.4), from
Monte Carlo: one-step rollouts of every state-action pair from a ``reset(options={"state": s})``,
averaged (:func:`monte_carlo_transitions`). P_a1 collects the rows of the demonstrator's actions.

Terminal steps. Eqs. 2.8-2.10 describe a continuing MDP. ``terminal="as-observed"`` (default)
keeps the observation an environment returns with a terminal step as its successor; for the
corridor that is the drop's own state, so a drop becomes an absorbing self-loop and the goal's
reward is collected forever (V = R/(1 − γ)). ``terminal="sink"`` sends terminal steps to a
zero-reward sink outside the state set (a zero row of P): then the demonstrator's drop at the goal
must be worth no more than staying, which forces R(goal) ≤ 0 — the goal cannot be identified
by a state reward at all. The choice is recorded in the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np

from salrl.settings import Config

__all__ = [
    "LPIRLConfig",
    "LPIRLResult",
    "monte_carlo_transitions",
    "margin_matrix",
    "solve_lp_irl",
    "lp_irl",
]


@dataclass(frozen=True)
class LPIRLConfig(Config):
    """Settings of LP IRL (eqs. 2.9-2.10 / 3.2-3.4). λ and R_max are not given by the thesis (SEED-NOTES 24)."""

    l1_penalty: float = 1.05
    """λ of eq. 2.9, the L1 penalty on R. Default 1.05, Ng & Russell's gridworld value (with
    R_max = 1). On the corridor the margins are ≈ 1 per state: λ < 1 gives R = −R_max everywhere
    but the goal, 1 < λ < ~40 the goal alone (+R_max), and larger λ gives R = 0."""
    r_max: float = 1.0
    """R_max of eq. 2.10: |R_i| ≤ R_max. Default 1 (rewards are then in units of R_max)."""
    model: Literal["monte-carlo", "exact"] = "monte-carlo"
    """Where P_a1 and P_a come from: Monte Carlo rollouts (eq. 3.4, the thesis's way; default) or
    the environment's exact model."""
    mc_samples: int = 10
    """One-step rollouts per state-action pair for the Monte Carlo estimate."""
    terminal: Literal["as-observed", "sink"] = "as-observed"
    """How a terminal step enters P (module docstring): its returned observation, or a zero row."""

    def __post_init__(self) -> None:
        # Bounded as well as signed: the LP solver needs finite costs and bounds (an infinite R_max leaves it
        # unbounded).
        if not 0.0 <= self.l1_penalty <= 1e12:
            raise ValueError(f"LP IRL: l1_penalty λ must lie in [0, 1e12], got {self.l1_penalty!r}")
        if not 0.0 < self.r_max <= 1e12:
            raise ValueError(f"LP IRL: r_max must lie in (0, 1e12], got {self.r_max!r}")
        if self.model not in ("monte-carlo", "exact"):
            raise ValueError(f"LP IRL: model must be 'monte-carlo' or 'exact', got {self.model!r}")
        if self.terminal not in ("as-observed", "sink"):
            raise ValueError(f"LP IRL: terminal must be 'as-observed' or 'sink', got {self.terminal!r}")
        if not (isinstance(self.mc_samples, (int, np.integer)) and self.mc_samples >= 1):
            raise ValueError(f"LP IRL: mc_samples must be a positive integer, got {self.mc_samples!r}")


@dataclass(frozen=True, eq=False)
class LPIRLResult:
    """The reward recovered by LP IRL and the quantities of eqs. 2.8-2.10 at the solution."""

    reward: np.ndarray
    """R(s), shape (n_states,)."""
    transitions: np.ndarray
    """P[s, a, s'] used (estimated or exact, after the terminal treatment)."""
    demonstrator_actions: np.ndarray
    """a1(s), shape (n_states,)."""
    margins: np.ndarray
    """(n_states, n_actions): D_{s,a} R = (P_a1(s) − P_a(s)) V^π (0 at a = a1); eq. 2.8 says ≥ 0."""
    value: np.ndarray
    """V^π = (I − γ P_a1)^{-1} R."""
    objective: float
    """Eq. 2.9 at the solution: Σ_s min_{a≠a1} margins − λ ‖R‖_1."""
    status: str
    """The solver's message."""
    gamma: float
    config: LPIRLConfig


def monte_carlo_transitions(
    env: gym.Env,
    n_samples: int,
    rng: np.random.Generator,
    terminal: str = "as-observed",
) -> np.ndarray:
    """Monte Carlo estimate of P[s, a, s'] (eq. 3.4): ``n_samples`` one-step rollouts per pair.

    Each rollout resets ``env`` to s with ``reset(seed=…, options={"state": s})`` (seeds from
    ``rng``), takes a and counts the observation returned; under ``terminal="sink"`` a terminal
    step is counted nowhere (its row mass goes to the sink).
    """
    obs_space, action_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Discrete) or not isinstance(action_space, gym.spaces.Discrete):
        raise ValueError(f"eq. 3.4 needs discrete spaces, got {obs_space} and {action_space}")
    n_states = int(obs_space.n)
    n_actions = int(action_space.n)
    counts = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            for _ in range(n_samples):
                env.reset(seed=int(rng.integers(0, 2**31 - 1)), options={"state": s})
                s1, _, terminated, _, _ = env.step(a)
                if terminated and terminal == "sink":
                    continue
                counts[s, a, int(s1)] += 1.0
    return counts / n_samples


def margin_matrix(P: np.ndarray, actions: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """D[s, a] = (P_a1(s) − P_a(s)) (I − γ P_a1)^{-1}, shape (S, A, S), and (I − γ P_a1)^{-1}.

    D[s, a1(s)] is zero. D[s, a] · R is the advantage of a1 over a at s under reward R (eq. 2.8).
    """
    P = np.asarray(P, dtype=np.float64)
    n_states = P.shape[0]
    actions = np.asarray(actions, dtype=np.int64)
    p_a1 = P[np.arange(n_states), actions]  # (S, S'): row s is P_{a1(s)}(s)
    inverse = np.linalg.inv(np.eye(n_states) - gamma * p_a1)
    D = (p_a1[:, None, :] - P) @ inverse
    return D, inverse


def _other_actions(actions: np.ndarray, n_actions: int) -> np.ndarray:
    """(S, A) mask of the pairs with a ≠ a1(s), the "a ∈ A \\ a1" of eqs. 2.9-2.10."""
    mask = np.ones((actions.shape[0], n_actions), dtype=bool)
    mask[np.arange(actions.shape[0]), actions] = False
    return mask


def solve_lp_irl(
    P: np.ndarray,
    actions: np.ndarray,
    gamma: float,
    l1_penalty: float,
    r_max: float,
) -> tuple[np.ndarray, str]:
    """The LP of eqs. 2.9-2.10 for transition array ``P[s, a, s']`` and demonstrator ``actions``.

    Returns (R, solver message). Raises if HiGHS finds no optimum (the feasible set always
    contains R = 0, so that signals a numerical failure).
    """
    D, _ = margin_matrix(P, actions, gamma)
    n = D.shape[0]
    s, a = np.nonzero(_other_actions(np.asarray(actions, dtype=np.int64), D.shape[1]))
    eye, square = np.eye(n), np.zeros((n, n))
    pairs = np.zeros((s.size, n))
    # Variables x = (R, t, u); one row per (s, a ≠ a1(s)) in the first two blocks.
    A_ub = np.block(
        [
            [-D[s, a], eye[s], pairs],  # t_s − D_{s,a} R ≤ 0: t_s is the inner minimum of eq. 2.9
            [-D[s, a], pairs, pairs],  # −D_{s,a} R ≤ 0: eq. 2.10
            [eye, square, -eye],  # R − u ≤ 0
            [-eye, square, -eye],  # −R − u ≤ 0 (with the row above: u ≥ |R|)
        ]
    )
    b_ub = np.zeros(A_ub.shape[0])
    c = np.concatenate([np.zeros(n), -np.ones(n), l1_penalty * np.ones(n)])
    bounds = [(-r_max, r_max)] * n + [(None, None)] * n + [(0.0, None)] * n
    from scipy.optimize import linprog  # noqa: PLC0415  (only when solving: CLI start-up)

    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0:
        raise RuntimeError(f"LP IRL: linprog failed: {res.message}")
    return res.x[:n].copy(), str(res.message)


def lp_irl(
    actions: np.ndarray,
    gamma: float,
    config: LPIRLConfig | None = None,
    *,
    env: gym.Env | None = None,
    P: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
) -> LPIRLResult:
    """Recover R(s) that makes the demonstrator's ``actions`` optimal under discount ``gamma`` (eqs. 2.8-2.10,
    3.2-3.4; V^π = (I − γ P_a1)^{-1} R).

    Under ``config.model="monte-carlo"`` the transitions are estimated from ``env`` with ``rng``
    (:func:`monte_carlo_transitions`); under ``"exact"`` pass the exact ``P[s, a, s']`` (and, for
    ``terminal="sink"``, a ``P`` whose terminal rows are already zero, e.g. via
    :meth:`salrl.mdp.TabularMDP.continuation`).
    """
    config = config or LPIRLConfig()
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"LP IRL: gamma must lie in [0, 1), got {gamma!r}")
    actions = np.asarray(actions, dtype=np.int64)
    if config.model == "monte-carlo":
        if env is None or rng is None:
            raise ValueError("LP IRL: the Monte Carlo model needs an env and an rng")
        P = monte_carlo_transitions(env, config.mc_samples, rng, config.terminal)
    elif P is None:
        raise ValueError("LP IRL: the exact model needs P[s, a, s']")
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] != actions.shape[0]:
        raise ValueError(f"LP IRL: P has shape {P.shape}; expected (S, A, S) with S = {actions.shape[0]}")
    reward, status = solve_lp_irl(P, actions, gamma, config.l1_penalty, config.r_max)
    D, inverse = margin_matrix(P, actions, gamma)
    margins = D @ reward
    others = np.where(_other_actions(actions, margins.shape[1]), margins, np.inf)
    objective = float(others.min(axis=1).sum() - config.l1_penalty * np.abs(reward).sum())
    return LPIRLResult(
        reward=reward,
        transitions=P,
        demonstrator_actions=actions,
        margins=margins,
        value=inverse @ reward,
        objective=objective,
        status=status,
        gamma=gamma,
        config=config,
    )

"""Tabular Q-learning (Section V.C, eq. 8; SEED-NOTES item 9).

The learner's state is just its Q-table and its step count (which drives the learning-rate
schedule of eq. 8). The rollout loop that updates it lives in a rollout engine
(:mod:`salrl.rl.engine`): compiled for the quadrotor, plain Python for any Gymnasium environment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from salrl.kernels.core import Schedule, eq8_step_size, eq8_table
from salrl.settings import Config

__all__ = ["QLearningConfig", "QLearner", "alpha_schedule"]


@dataclass(frozen=True)
class QLearningConfig(Config):
    """Hyper-parameters of tabular Q-learning; defaults are the thesis's quadrotor values (Section V.C).

    The discount γ is not here: it belongs to the problem (the engine's ``gamma``), which discounts Q-learning's
    returns and the feature expectations alike (SEED-NOTES 9, 12).
    """

    alpha0: float = 0.2
    """Initial learning rate of eq. 8."""
    alpha_decay: float = 0.99999
    """Per-step decay of eq. 8."""
    alpha_min: float = 1e-4
    """Floor of eq. 8."""
    epsilon: float = 0.1
    """ε of ε-greedy exploration (not given by the paper; SEED-NOTES item 9)."""
    q_init: float = 0.0
    """Initial value of every Q(s, a)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"Q-learning: epsilon must lie in [0, 1], got {self.epsilon!r}")
        if not 0.0 < self.alpha0 <= 1.0:
            raise ValueError(f"Q-learning: alpha0 must lie in (0, 1], got {self.alpha0!r}")
        if not 0.0 < self.alpha_decay <= 1.0:
            raise ValueError(f"Q-learning: alpha_decay must lie in (0, 1], got {self.alpha_decay!r}")
        if not 0.0 <= self.alpha_min <= self.alpha0:
            raise ValueError(f"Q-learning: alpha_min must lie in [0, alpha0], got {self.alpha_min!r}")
        if not (math.isfinite(self.q_init) and abs(self.q_init) <= 1e12):
            raise ValueError(f"Q-learning: q_init must be finite and within ±1e12, got {self.q_init!r}")

    def schedule(self) -> Schedule:
        """Eq. 8 as the compiled learners read it: the tabulated α_t (:func:`alpha_schedule`) and the formula."""
        return Schedule(
            alpha_schedule(self.alpha0, self.alpha_decay, self.alpha_min), self.alpha0, self.alpha_decay, self.alpha_min
        )

    def step_size(self, t: int) -> float:
        """α_t of eq. 8 for the learner's step t ≥ 1, exactly as every learner computes it."""
        if t < 1:
            raise ValueError("the step size of eq. 8 is defined for steps t >= 1")
        return float(eq8_step_size.py_func(int(t), self.schedule()))


#: Longest learning-rate table built; past its end the learners evaluate eq. 8 directly.
_MAX_ALPHA_TABLE = 5_000_000


@lru_cache(maxsize=8)
def alpha_schedule(alpha0: float, decay: float, alpha_min: float) -> np.ndarray:
    """α_t of eq. 8 for t = 1..n, n the first step at which it reaches α_min (capped at 5 million).

    Tabulating once makes the compiled loop exact (the same ``pow`` as eq. 8, :func:`~salrl.kernels.core.eq8_table`)
    without a ``pow`` per step. Past the table (the floor reached, or 5 million steps) the learners evaluate eq. 8
    directly, which gives α_min once the floor is reached and α0 for a constant rate (decay = 1).
    """
    if decay >= 1.0 or alpha0 <= alpha_min:
        n = 1
    elif alpha_min <= 0.0:
        n = _MAX_ALPHA_TABLE
    else:
        n = min(_MAX_ALPHA_TABLE, int(math.ceil(math.log(alpha_min / alpha0) / math.log(decay))) + 2)
    table = eq8_table(float(alpha0), float(decay), float(alpha_min), n)
    table.setflags(write=False)
    return table


@dataclass
class QLearner:
    """A Q-table and its step count: everything a Q-learning run carries from one call to the next."""

    config: QLearningConfig
    q: np.ndarray
    steps: int = 0
    """Updates made so far; the next update uses α_{steps+1} (eq. 8)."""

    @classmethod
    def fresh(cls, n_states: int, n_actions: int, config: QLearningConfig | None = None) -> QLearner:
        """A new learner: Q = q_init everywhere and a restarted learning rate (SEED-NOTES item 10)."""
        config = config or QLearningConfig()
        return cls(config=config, q=np.full((n_states, n_actions), float(config.q_init)))

    def copy(self) -> QLearner:
        return QLearner(config=self.config, q=self.q.copy(), steps=self.steps)

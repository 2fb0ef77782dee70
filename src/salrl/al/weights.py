"""How Algorithms 1 and 2 choose the reward weights w of iteration i: a strategy passed to the loops.

* :class:`ProjectionWeights`: the projection method, w = μ_D − μ̄_{i−1} (Algorithm 1, line 7, with the
  off-by-one of SEED-NOTES 13; in Algorithm 2, μ_D is the buffer's μ_D(i−1)). Its stopping test is
  ‖μ_D − μ̄_i‖ ≤ e.
* :class:`MaxMarginWeights`: Abbeel & Ng's max-margin program (thesis Algorithm 5): w maximises the margin t
  by which μ_D beats every μ_j, j < i, subject to ‖w‖₂ ≤ 1. Its stopping test is t^(i) ≤ ε. In Algorithm 2
  this is an extension the thesis does not run (its SAL uses the projection method).

Both see the same inputs — the target μ_D, the feature expectations μ_0..μ_{i−1} and μ̄_{i−1} — and return
:class:`WeightStep` (w and, for max-margin, the margin).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Literal

import numpy as np

from salrl.utils import norm

__all__ = ["MaxMarginWeights", "ProjectionWeights", "WeightRule", "WeightStep", "weight_rule"]


@dataclass(frozen=True, eq=False)
class WeightStep:
    w: np.ndarray
    """The reward weights of R = wᵀφ."""
    margin: float = float("nan")
    """t^(i) of Algorithm 5; NaN for the projection method."""


class WeightRule(abc.ABC):
    """w for iteration i from the target μ_D, the past μ_0..μ_{i−1} and μ̄_{i−1}."""

    name: str

    @abc.abstractmethod
    def step(self, target_mu: np.ndarray, mus: np.ndarray, mu_bar: np.ndarray) -> WeightStep: ...

    @abc.abstractmethod
    def gap(self, target_mu: np.ndarray, mu_bar: np.ndarray, step: WeightStep) -> float:
        """The quantity the stopping test compares with the tolerance."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class ProjectionWeights(WeightRule):
    """w = μ_D − μ̄_{i−1} (Algorithm 1, line 7; SEED-NOTES 13)."""

    name = "projection"

    def step(self, target_mu: np.ndarray, mus: np.ndarray, mu_bar: np.ndarray) -> WeightStep:
        return WeightStep(target_mu - mu_bar)

    def gap(self, target_mu: np.ndarray, mu_bar: np.ndarray, step: WeightStep) -> float:
        return norm(target_mu - mu_bar)


class MaxMarginWeights(WeightRule):
    """Algorithm 5 (Abbeel & Ng 2004, the max-margin step): solved by :func:`salrl.al.maxmargin.max_margin_weights`."""

    name = "max-margin"

    def step(self, target_mu: np.ndarray, mus: np.ndarray, mu_bar: np.ndarray) -> WeightStep:
        from salrl.al.maxmargin import max_margin_weights  # noqa: PLC0415  (cvxpy is slow to import)

        solution = max_margin_weights(target_mu, mus)
        return WeightStep(solution.w, float(solution.margin))

    def gap(self, target_mu: np.ndarray, mu_bar: np.ndarray, step: WeightStep) -> float:
        return step.margin


def weight_rule(name: Literal["projection", "max-margin"]) -> WeightRule:
    """The weight rule of an ``ALConfig.weight_method`` name."""
    rules: dict[str, type[WeightRule]] = {"projection": ProjectionWeights, "max-margin": MaxMarginWeights}
    if name not in rules:
        raise ValueError(f"weight_method must be one of {', '.join(rules)}, got {name!r}")
    return rules[name]()

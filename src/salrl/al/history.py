"""Per-iteration histories of AL runs (Algorithm 1); SAL (Algorithm 2) extends them in :mod:`salrl.sal.history`.

Each iteration reports three policies, as in Figures 5-6 of the seed:

* ``rl``: π_i, the RL policy of the iteration (AL-RL / SAL-RL);
* ``proj``: the distributed policy ρ_i of eq. 2 (AL-Proj / SAL-Proj);
* ``pfp``: π̂_i of eq. 4 by argmax (AL-PFP / SAL).

A result is saved as one ``.npz`` (arrays) with a JSON header: no pickle anywhere.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyarrow as pa

from salrl.al.projection import count_out_of_range
from salrl.data.formats import read_npz_header, write_npz
from salrl.data.results import results_table
from salrl.rl.evaluation import Evaluation
from salrl.rl.policies import Policy
from salrl.utils import norm

__all__ = ["POLICY_KINDS", "ApprenticeshipResult", "IterationRecord", "PolicyReport"]

POLICY_KINDS = ("rl", "proj", "pfp")
HISTORY_FORMAT = "salrl-apprenticeship-history"
HISTORY_VERSION = 2


@dataclass(frozen=True, eq=False)
class PolicyReport:
    """One policy's diagnostic evaluation (SEED-NOTES item 20): one trajectory per initial state."""

    performance: float
    """M of eq. 9."""
    crossings: float
    """Mean boundary crossings per evaluation trajectory."""
    crossing_fraction: float
    """Share of the evaluation trajectories with at least one crossing."""
    mu: np.ndarray
    """The evaluation's feature expectation μ."""

    @classmethod
    def of(cls, evaluation: Evaluation) -> PolicyReport:
        return cls(evaluation.performance, evaluation.crossings, evaluation.crossing_fraction, evaluation.mu)

    @classmethod
    def missing(cls, dim: int) -> PolicyReport:
        """A policy that was not evaluated (a reporting option left it out)."""
        return cls(np.nan, np.nan, np.nan, np.full(dim, np.nan))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PolicyReport):
            return NotImplemented
        scalars = ("performance", "crossings", "crossing_fraction")
        same = all(np.array_equal(getattr(self, k), getattr(other, k), equal_nan=True) for k in scalars)
        return same and np.array_equal(self.mu, other.mu, equal_nan=True)

    def __repr__(self) -> str:
        return f"PolicyReport(performance={self.performance:.4g}, crossings={self.crossings:.3g})"


@dataclass(frozen=True, eq=False)
class IterationRecord:
    """Everything one iteration i of Algorithm 1 produced (iteration 0: the random π_0)."""

    iteration: int
    trajectories: int
    """Environment trajectories consumed so far (the sample budget, SEED-NOTES item 11)."""
    w: np.ndarray
    """Reward weights of the iteration (w = μ_D − μ̄_{i−1}, SEED-NOTES 13); NaN at iteration 0."""
    mu: np.ndarray
    """μ_i, the feature expectation of π_i used by the projection."""
    mu_bar: np.ndarray
    """μ̄_i."""
    lambda_raw: float
    """λ_i (AL) or κ_i (SAL, after recomputation against μ_D(i)) as computed; NaN at iteration 0."""
    lambda_clipped: float
    coefficients_raw: np.ndarray
    """All λ_1..λ_i (κ_1..κ_i) as computed."""
    mixture: np.ndarray
    """p_0..p_i, the weights of ρ_i (eq. 2) and of the PFP vote (eq. 4)."""
    policy: np.ndarray
    """π_i as an action table."""
    fused: np.ndarray
    """π̂_i as an action table (argmax of eq. 4)."""
    reports: dict[str, PolicyReport]
    """``rl``, ``proj``, ``pfp`` diagnostic evaluations."""
    margin: float = float("nan")
    """t^(i) of Algorithm 5 when w comes from the max-margin program; NaN otherwise."""

    @property
    def coefficients_out_of_range(self) -> int:
        return count_out_of_range(self.coefficients_raw)

    def __repr__(self) -> str:
        perf = ", ".join(f"{k}={r.performance:.4g}" for k, r in self.reports.items())
        return f"{type(self).__name__}(iteration={self.iteration}, trajectories={self.trajectories}, M: {perf})"


_ARRAY_FIELDS = ("w", "mu", "mu_bar")
_TABLE_FIELDS = ("policy", "fused")
_SCALAR_FIELDS = {
    "iteration": np.int64,
    "trajectories": np.int64,
    "lambda_raw": np.float64,
    "lambda_clipped": np.float64,
    "margin": np.float64,
}


@dataclass(eq=False)
class ApprenticeshipResult:
    """The history of one AL run (Algorithm 1): the record of every iteration, μ_D and the configuration."""

    demo_mu: np.ndarray
    """μ_D of the original demonstration."""
    history: list[IterationRecord]
    config: dict[str, Any]
    n_actions: int
    algorithm: ClassVar[str] = "al"
    method_names: ClassVar[dict[str, str]] = {"rl": "al-rl", "proj": "al-proj", "pfp": "al-pfp"}
    """The results.parquet method name of each reported policy."""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(iterations={self.final.iteration}, trajectories={self.final.trajectories}, "
            f"final M={self.final.reports['pfp'].performance:.4g})"
        )

    @property
    def final(self) -> IterationRecord:
        return self.history[-1]

    @property
    def w(self) -> np.ndarray:
        """The reward weights of the last iteration: Algorithm 1's output R = wᵀφ."""
        return self.final.w

    @property
    def policy(self) -> Policy:
        """The output policy π̂_i (Algorithm 2's output; AL-PFP for Algorithm 1)."""
        return Policy.from_actions(self.final.fused, self.n_actions)

    def policy_at(self, iteration: int, kind: str = "pfp") -> Policy:
        record = self.history[iteration]
        table = {"rl": record.policy, "pfp": record.fused}.get(kind)
        if table is None:
            raise ValueError("only the deterministic 'rl' and 'pfp' policies have action tables")
        return Policy.from_actions(table, self.n_actions)

    # ------------------------------------------------------------------ long-format rows
    def _row(self, record: IterationRecord, report: PolicyReport) -> dict[str, Any]:
        """The columns of one (iteration, policy) row; SAL adds its buffer columns."""
        return {
            "iteration": record.iteration,
            "trajectories": record.trajectories,
            "performance": report.performance,
            "fe_distance": norm(report.mu - self.demo_mu),
            "fe_distance_bar": norm(record.mu_bar - self.demo_mu),
            "crossings": report.crossings,
            "crossing_fraction": report.crossing_fraction,
            "lambda_raw": record.lambda_raw,
            "lambda_clipped": record.lambda_clipped,
            "kappa_out_of_range": record.coefficients_out_of_range,
            "margin": record.margin,
        }

    def to_table(self, demo: str, seed: int) -> pa.Table:
        """Rows ``(method, demo, seed, iteration, …)`` in the results.parquet schema (docs/results.md)."""
        rows = [
            {"method": self.method_names[kind], "demo": demo, "seed": seed}
            | self._row(record, record.reports[kind])
            | {"fe_distance_step": _step_distance(record.reports[kind].mu, previous)}
            for previous, record in zip([None, *self.history[:-1]], self.history, strict=True)
            for kind in POLICY_KINDS
        ]
        return results_table({key: [row[key] for row in rows] for key in rows[0]})

    # ------------------------------------------------------------------ save / load (no pickle)
    def _arrays(self) -> dict[str, np.ndarray]:
        n, d = len(self.history), self.demo_mu.shape[0]
        arrays: dict[str, np.ndarray] = {"demo_mu": self.demo_mu}
        for name in _ARRAY_FIELDS:
            arrays[name] = np.stack([getattr(r, name) for r in self.history]).reshape(n, d)
        for name in _TABLE_FIELDS:
            arrays[name] = np.stack([getattr(r, name) for r in self.history]).astype(np.int64)
        for name, dtype in _SCALAR_FIELDS.items():
            arrays[name] = np.array([getattr(r, name) for r in self.history], dtype=dtype)
        coefficients, mixture = np.full((n, n), np.nan), np.zeros((n, n))
        for i, r in enumerate(self.history):
            coefficients[i, : r.coefficients_raw.shape[0]] = r.coefficients_raw
            mixture[i, : r.mixture.shape[0]] = r.mixture
        arrays["coefficients_raw"], arrays["mixture"] = coefficients, mixture
        for kind in POLICY_KINDS:
            for f in fields(PolicyReport):
                arrays[f"{kind}__{f.name}"] = np.array([getattr(r.reports[kind], f.name) for r in self.history])
        return arrays

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the whole history to one ``.npz`` atomically."""
        header = {"algorithm": self.algorithm, "n_actions": self.n_actions, "config": self.config}
        return write_npz(path, HISTORY_FORMAT, HISTORY_VERSION, header, self._arrays())

    @classmethod
    def _record_fields(cls, a: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        n_coef = int(np.count_nonzero(~np.isnan(a["coefficients_raw"][i])))
        reports = {
            kind: PolicyReport(**{f.name: a[f"{kind}__{f.name}"][i] for f in fields(PolicyReport)})
            for kind in POLICY_KINDS
        }
        out: dict[str, Any] = {name: a[name][i] for name in _ARRAY_FIELDS + _TABLE_FIELDS}
        out |= {name: (int if dtype is np.int64 else float)(a[name][i]) for name, dtype in _SCALAR_FIELDS.items()}
        return out | {
            "coefficients_raw": a["coefficients_raw"][i, :n_coef],
            "mixture": a["mixture"][i, : i + 1],
            "reports": {k: _scalar_report(r) for k, r in reports.items()},
        }

    @classmethod
    def _from_arrays(cls, header: dict[str, Any], a: dict[str, np.ndarray]) -> ApprenticeshipResult:
        history = [IterationRecord(**cls._record_fields(a, i)) for i in range(a["iteration"].shape[0])]
        return cls(demo_mu=a["demo_mu"], history=history, config=header["config"], n_actions=int(header["n_actions"]))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ApprenticeshipResult:
        """Read a history written by :meth:`save` (of this class: an AL or a SAL history)."""
        header, arrays = read_npz_header(path, HISTORY_FORMAT, HISTORY_VERSION, arrays=True)
        if header.get("algorithm") != cls.algorithm:
            raise ValueError(f"{path}: holds a {header.get('algorithm')!r} history, not {cls.algorithm!r}")
        return cls._from_arrays(header, arrays)


def _scalar_report(report: PolicyReport) -> PolicyReport:
    return PolicyReport(float(report.performance), float(report.crossings), float(report.crossing_fraction), report.mu)


def _step_distance(mu: np.ndarray, previous: IterationRecord | None) -> float:
    """‖μ_i − μ̄_(i−1)‖: how far the new policy lands from the previous projection (Chapter 4, Fig. 4.2)."""
    return float("nan") if previous is None else norm(mu - previous.mu_bar)

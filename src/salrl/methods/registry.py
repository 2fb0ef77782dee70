"""One registry of the benchmark's methods: id → run function, the information it consumes, a description.

Every entry runs as ``run(task, demonstration, rng, budget, config=None) -> MethodResult``
(:mod:`salrl.methods.base`). ``information`` is the set of tags of :data:`~salrl.methods.base.INFORMATION` the
method reads, so that a comparison can be restricted to methods given the same information. An entry whose
``computed_by`` names another method is a by-product of that method's run (``sal-no-pfp`` is SAL's π_i): the
benchmark runs the other method once and reads this one from ``extras["also"]``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from salrl.methods import bc, dqfd, drex, iql, mce_irl, mwal, sil, trex
from salrl.methods.base import INFORMATION, MethodFn, Task
from salrl.methods.thesis import (
    run_al_max_margin,
    run_al_proj,
    run_optimum,
    run_q_learning,
    run_q_learning_measure,
    run_sal_method,
    run_sal_no_buffer,
    run_sal_no_pfp,
)

__all__ = ["METHODS", "MethodSpec", "get_method", "information_label", "method_ids", "resolve_methods"]


@dataclass(frozen=True)
class MethodSpec:
    """One method of the benchmark."""

    id: str
    run: MethodFn
    information: frozenset[str]
    description: str
    needs_model: bool = False
    """The method cannot run without the task's exact model (it is skipped on tasks without one)."""
    needs_measure_reward: bool = False
    """The method learns the step reward matching the task's measure (skipped where the engine has none: a
    user's own measure, :meth:`~salrl.rl.engine.RolloutEngine.measure_reward`)."""
    computed_by: str | None = None
    """The method whose run yields this one in ``extras["also"][id]`` (no recomputation)."""

    def __post_init__(self) -> None:
        unknown = set(self.information) - set(INFORMATION)
        if unknown:
            raise ValueError(f"method {self.id!r}: unknown information tags {sorted(unknown)}")

    def applies_to(self, task: Task) -> bool:
        """Whether the method can run on ``task`` at all: its model where it needs one, a step reward matching
        the task's measure where it learns one. A method that does not apply is not run (no failed rows)."""
        if self.needs_model and task.mdp is None:
            return False
        if self.needs_measure_reward:
            try:
                task.engine.measure_reward(task.measure.name)
            except ValueError:
                return False
        return True

    @property
    def source(self) -> str:
        """The method id whose run computes this one."""
        return self.computed_by or self.id

    @property
    def label(self) -> str:
        return information_label(self.information)


def information_label(information: Iterable[str]) -> str:
    """The tags in :data:`INFORMATION` order joined by ``+`` (``demo+measure``): one name per information set."""
    tags = set(information)
    return "+".join(t for t in INFORMATION if t in tags) or "none"


_SPECS = (
    MethodSpec("sal", run_sal_method, frozenset({"demo", "measure"}),
               "Self-corrective AL (Algorithm 2): the buffer keeps the best trajectory per initial state by M_τ; "
               "output π̂_i (eq. 4)"),
    MethodSpec("sal-no-pfp", run_sal_no_pfp, frozenset({"demo", "measure"}),
               "SAL's π_i (SAL-RL): Algorithm 2 without the PFP vote", computed_by="sal"),
    MethodSpec("sal-no-buffer", run_sal_no_buffer, frozenset({"demo", "measure"}),
               "Algorithm 2 with the buffer frozen at the demonstration's best trajectory per initial state (by M_τ), "
               "output π̂_i"),
    MethodSpec("al-proj", run_al_proj, frozenset({"demo"}),
               "Apprenticeship learning, projection method (Abbeel & Ng 2004; Algorithm 1), output π̂_i (eq. 4)"),
    MethodSpec("al-max-margin", run_al_max_margin, frozenset({"demo"}),
               "Apprenticeship learning, max-margin method (Abbeel & Ng 2004), output π̂_i (eq. 4)"),
    MethodSpec("q-learning", run_q_learning, frozenset({"reward"}),
               "Q-learning (eq. 8) on the environment's reward in sample-matched phases (Section V.C)"),
    MethodSpec("q-learning-measure", run_q_learning_measure, frozenset({"measure"}),
               "Q-learning (eq. 8) on the step reward whose return is −M_τ, its step size restarted every phase: "
               "the fair baseline rl-tracking (CLARIFICATIONS 8)", needs_measure_reward=True),
    MethodSpec("mwal", mwal.run_mwal, mwal.INFORMATION,
               "Multiplicative Weights AL (Syed & Schapire 2007, Algorithm 1): beats the expert given feature signs"),
    MethodSpec("mce-irl", mce_irl.run_mce_irl, mce_irl.INFORMATION,
               "Maximum causal entropy IRL (Ziebart 2008/2010): the exact model where known, else a Monte Carlo "
               "model charged to the budget"),
    MethodSpec("bc", bc.run_bc, bc.INFORMATION, "Behaviour cloning: the majority demonstrated action (count table)"),
    MethodSpec("trex", trex.run_trex, trex.INFORMATION,
               "T-REX (Brown et al. 2019): Bradley-Terry reward from trajectories ranked by M_τ, then Q-learning"),
    MethodSpec("drex", drex.run_drex, drex.INFORMATION,
               "D-REX (Brown et al. 2019): rankings by noise injection into the cloned policy, then T-REX"),
    MethodSpec("sil", sil.run_sil, sil.INFORMATION,
               "Self-imitation learning (Oh et al. 2018), tabular, its replay seeded with the demonstration"),
    MethodSpec("dqfd", dqfd.run_dqfd, dqfd.INFORMATION,
               "DQfD (Hester et al. 2018), tabular: TD and large-margin pre-training, then Q-learning"),
    MethodSpec("iql", iql.run_iql, iql.INFORMATION,
               "Implicit Q-learning (Kostrikov et al. 2021), tabular, offline on the demonstration's rewards"),
    MethodSpec("optimum", run_optimum, frozenset({"model"}),
               "The optimal stationary policy of the known model over the horizon (exact planning)", needs_model=True),
)  # fmt: skip

METHODS: dict[str, MethodSpec] = {spec.id: spec for spec in _SPECS}
"""Every method, by id, in report order."""


def method_ids() -> tuple[str, ...]:
    return tuple(METHODS)


def get_method(method_id: str) -> MethodSpec:
    """The method of that id, or ValueError naming the known ids."""
    try:
        return METHODS[method_id]
    except KeyError:
        raise ValueError(f"unknown method {method_id!r}; known: {', '.join(METHODS)}") from None


def resolve_methods(ids: Iterable[str] | None) -> tuple[str, ...]:
    """The ids asked for (all by default), checked, duplicates dropped, in registry order."""
    if ids is None:
        return method_ids()
    asked = list(ids)
    if not asked:
        raise ValueError("no method selected")
    for method_id in asked:
        get_method(method_id)
    return tuple(m for m in METHODS if m in set(asked))

"""The thesis's own methods behind the benchmark's common signature ``run(task, demonstration, rng, budget)``.

* **SAL** (Algorithm 2) reports its output π̂_i (eq. 4); the same run's π_i is the ablation ``sal-no-pfp``
  (CLARIFICATIONS 5: SAL-RL, reported under both names, never recomputed), returned in
  ``extras["also"]``.
* ``sal-no-buffer``: Algorithm 2 with the buffer frozen at 𝒯_D (CLARIFICATIONS 5), a run of its own.
* **AL** (Algorithm 1) with the projection weights (``al-proj``) or the max-margin program (``al-max-margin``,
  Abbeel & Ng 2004, Algorithm 5 of the seed's appendix); its output policy is π̂_i of eq. 4 (AL-PFP), the
  deterministic policy the quadrotor study compares SAL with.
* **Q-learning** on the environment's reward (Section V.C), in sample-matched phases (SEED-NOTES 11).
* **Q-learning on the measure** (``q-learning-measure``): the same phases on the step reward whose return is
  −M_τ of the task's measure, eq. 8's step size restarted every phase as AL/SAL's inner Q-learning restarts it
  every iteration. It is the quadrotor study's fair baseline ``rl-tracking`` (CLARIFICATIONS 8): it reads the
  measure SAL's buffer ranks by, and nothing else, so SAL is compared with what the measure alone buys.
* **The optimum** where a model is known: the best stationary policy of exact planning over the episode's
  horizon (:func:`salrl.mdp.stationary_optimum`), 0 environment trajectories.

The budget is the thesis's: ``budget.iterations`` iterations (or phases) of ``budget.train_trajectories``
training trajectories plus one trajectory per initial state; every trajectory the loops run is counted.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

from salrl.al.apprenticeship import ALConfig, run_apprenticeship
from salrl.al.history import ApprenticeshipResult
from salrl.data.trajectories import TrajectoryDataset
from salrl.mdp import stationary_optimum
from salrl.methods.base import Budget, CurvePoint, MethodResult, Recorder, Task
from salrl.rl.algorithms import QLearningRL
from salrl.rl.baseline import BaselineConfig, run_q_learning_baseline
from salrl.rl.policies import Policy
from salrl.rl.qlearning import QLearningConfig
from salrl.sal.algorithm import SALConfig, run_sal
from salrl.seeding import SeedLike, streams

__all__ = [
    "run_al_max_margin",
    "run_al_proj",
    "run_optimum",
    "run_q_learning",
    "run_q_learning_measure",
    "run_sal_method",
    "run_sal_no_buffer",
    "run_sal_no_pfp",
]

SAL_INFORMATION = frozenset({"demo", "measure"})
AL_INFORMATION = frozenset({"demo"})
Q_INFORMATION = frozenset({"reward"})
Q_MEASURE_INFORMATION = frozenset({"measure"})
OPTIMUM_INFORMATION = frozenset({"model"})


def _check_budget(budget: Budget) -> None:
    if not isinstance(budget, Budget):
        raise TypeError(f"budget must be a Budget, got {type(budget).__name__}")


def _loop(config: ALConfig | None, budget: Budget) -> ALConfig:
    """Algorithm 1's loop settings with the budget's iterations and training trajectories."""
    base = config or ALConfig()
    return dataclasses.replace(base, iterations=budget.iterations, train_trajectories=budget.train_trajectories)


def _curve(result: ApprenticeshipResult, kind: str) -> list[CurvePoint]:
    """The learning curve of one reported policy (``rl``: π_i, ``pfp``: π̂_i) against the trajectories used."""
    return [
        CurvePoint(r.trajectories, r.reports[kind].performance, r.reports[kind].crossings,
                   r.reports[kind].crossing_fraction)
        for r in result.history
    ]  # fmt: skip


def _extras(result: ApprenticeshipResult) -> dict:
    return {"w": result.w, "iterations": int(result.final.iteration), "lambda": result.final.lambda_raw}


def run_sal_method(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: SALConfig | None = None,
) -> MethodResult:
    """SAL (Algorithm 2) on ``task`` with ``task.measure`` ranking the buffer; π̂_i is the result, π_i
    (``sal-no-pfp``) rides along in ``extras["also"]``."""
    _check_budget(budget)
    config = config or SALConfig()
    al = _loop(config.al, budget)
    config = dataclasses.replace(config, al=al)
    rl = QLearningRL(train_trajectories=al.train_trajectories, warm_start=al.warm_start)
    result = run_sal(task.engine, task.features, demonstration, rng, config, measure=task.measure, rl=rl)
    final = result.final
    no_pfp = MethodResult(
        "sal-no-pfp", SAL_INFORMATION, Policy.from_actions(final.policy, task.engine.n_actions),
        _curve(result, "rl"), _extras(result),
    )  # fmt: skip
    extras = _extras(result) | {"also": {"sal-no-pfp": no_pfp}}
    return MethodResult("sal", SAL_INFORMATION, result.policy, _curve(result, "pfp"), extras)


def run_sal_no_buffer(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: SALConfig | None = None,
) -> MethodResult:
    """Algorithm 2 with 𝓑 frozen at 𝒯_D (``SALConfig.freeze_buffer``; CLARIFICATIONS 5): the ablation of the
    buffer. It differs from AL-PFP by SAL's stochastic execution (ε = ``exec_epsilon``) of every π_i."""
    config = dataclasses.replace(config or SALConfig(), freeze_buffer=True)
    result = run_sal_method(task, demonstration, rng, budget, config)
    extras = {k: v for k, v in result.extras.items() if k != "also"}
    return MethodResult("sal-no-buffer", SAL_INFORMATION, result.policy, result.curve, extras)


def run_sal_no_pfp(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: SALConfig | None = None,
) -> MethodResult:
    """SAL's π_i (SAL-RL): the ablation without the PFP vote of eq. 4, from the same run as :func:`run_sal_method`."""
    return run_sal_method(task, demonstration, rng, budget, config).extras["also"]["sal-no-pfp"]


def _run_al(
    task: Task, demonstration: TrajectoryDataset, rng: SeedLike, budget: Budget, config: ALConfig | None,
    weight_method: Literal["projection", "max-margin"], name: str,
) -> MethodResult:  # fmt: skip
    _check_budget(budget)
    al = dataclasses.replace(_loop(config, budget), weight_method=weight_method)
    rl = QLearningRL(train_trajectories=al.train_trajectories, warm_start=al.warm_start)
    result = run_apprenticeship(task.engine, task.features, demonstration, rng, al, rl=rl)
    return MethodResult(name, AL_INFORMATION, result.policy, _curve(result, "pfp"), _extras(result))


def run_al_proj(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: ALConfig | None = None,
) -> MethodResult:
    """AL (Algorithm 1, projection method, Abbeel & Ng 2004) whose output is π̂_i of eq. 4 (AL-PFP)."""
    return _run_al(task, demonstration, rng, budget, config, "projection", "al-proj")


def run_al_max_margin(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: ALConfig | None = None,
) -> MethodResult:
    """AL with the max-margin weights (Abbeel & Ng 2004, Sec. 3), output π̂_i of eq. 4."""
    return _run_al(task, demonstration, rng, budget, config, "max-margin", "al-max-margin")


def run_q_learning(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: QLearningConfig | None = None,
) -> MethodResult:
    """Q-learning (eq. 8) on the environment's own reward, ignoring the demonstration: ``budget.iterations``
    phases of ``train_trajectories + |𝒮_0|`` trajectories, as many as one AL/SAL iteration (Section V.C)."""
    return _q_learning(task, rng, budget, config, "q-learning", Q_INFORMATION)


def run_q_learning_measure(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: QLearningConfig | None = None,
) -> MethodResult:
    """Q-learning (eq. 8) on the step reward matching the task's measure (:meth:`RolloutEngine.measure_reward
    <salrl.rl.engine.RolloutEngine.measure_reward>`: the tracking error of eq. 10 on the quadrotor, the
    environment's reward where the measure is the return), ignoring the demonstration, in the phases of
    :func:`run_q_learning`, with eq. 8's step size restarted every phase (the ``rl-tracking`` baseline)."""
    return _q_learning(task, rng, budget, config, "q-learning-measure", Q_MEASURE_INFORMATION,
                       restart_step_size=True, reward=task.measure.name)  # fmt: skip


def _q_learning(
    task: Task,
    rng: SeedLike,
    budget: Budget,
    config: QLearningConfig | None,
    method: str,
    information: frozenset[str],
    **baseline: Any,
) -> MethodResult:
    """The sample-matched Q-learning baseline (:func:`~salrl.rl.baseline.run_q_learning_baseline`) as a method:
    ``budget.iterations`` phases of one AL/SAL iteration's trajectories, ``baseline`` the rest of its settings."""
    _check_budget(budget)
    phases = BaselineConfig(budget.iterations, budget.train_trajectories + len(task.engine.initial_states), **baseline)
    result = run_q_learning_baseline(task.engine, task.features, rng, phases, qlearning=config)
    curve = [CurvePoint(h.trajectories, h.performance, h.crossings, h.crossing_fraction) for h in result.history]
    return MethodResult(method, information, result.policy, curve, {"q": result.q})


def run_optimum(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: None = None,
) -> MethodResult:
    """The optimal stationary policy of the known model over the engine's horizon
    (:func:`salrl.mdp.stationary_optimum`; ``extras["bound"]`` is V_H*, the best any policy can do); 0
    trajectories."""
    _check_budget(budget)
    if task.mdp is None:
        raise ValueError(f"task {task.name!r} has no model: the optimum needs one")
    engine = task.engine
    actions, value, bound = stationary_optimum(task.mdp, engine.horizon, engine.initial_states)
    policy = Policy.from_actions(actions, engine.n_actions)
    _, reporting = streams(rng)
    recorder = Recorder(task, reporting)
    recorder.point(0, policy)
    return MethodResult("optimum", OPTIMUM_INFORMATION, policy, recorder.curve, {"value": value, "bound": bound})

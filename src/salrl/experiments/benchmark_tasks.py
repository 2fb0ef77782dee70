"""The benchmark's tasks, each with demonstrators of graded quality, and how a run is scored on them.

A :class:`BenchmarkTask` is a :class:`~salrl.methods.base.Task` (engine, one-hot features, measure, model where
known) with its :class:`Demonstrator` s and its sample :class:`~salrl.methods.base.Budget`. Built-in tasks
(:data:`TASKS`; short id or Gymnasium id alike):

============  ====================  ========  ==========================================================
id            environment           measure   demonstrators
============  ====================  ========  ==========================================================
quadrotor     salrl/Quadrotor1D-v0  tracking  ``good`` and ``bad`` PD controllers (Table 3; 2000 traj.)
corridor      salrl/Corridor-v0     return    optimal with ε = 0.1, 0.3; ``scripted``: drops one block short
frozenlake    FrozenLake8x8-v1      return    optimal with ε = 0.1, 0.3; ``scripted``: top row, right edge
cliffwalking  CliffWalking-v1       return    optimal with ε = 0.1, 0.3; ``scripted``: the top-edge detour
taxi          Taxi-v4               return    optimal with ε = 0.1, 0.3; ``scripted``: every crossing via row 2
============  ====================  ========  ==========================================================

"Optimal with ε" is π_ε(a | s) = (1 − ε)[a = π*(s)] + ε/|A| around the model's optimum π* (finite-horizon
the best stationary policy of :func:`salrl.mdp.stationary_optimum`). The tabular tasks run on the compiled
:class:`~salrl.rl.model_engine.TabularModelEngine` from Gymnasium's own model (``env.P``), γ = 0.99 (the
corridor keeps Chapter 3's 0.999, the quadrotor Section V.C's 0.9).

**Scores** (CLARIFICATIONS 6). A policy's *raw score* is its expected measure from each initial state once:
exact by backward induction where a model is known and the measure is the return
(:func:`salrl.mdp.finite_horizon_values`), else the evaluation protocol (one greedy trajectory per initial
state, SEED-NOTES 20) on the benchmark's own scoring stream. The *normalised score* of a run is

    (score − own) / (reference − own),

``own`` the raw score of the run's own demonstrator and ``reference`` the optimum where a model gives it, else
the task's best demonstrator: 0 = its demonstrator, 1 = the optimum, > 0 beyond its demonstrator, whatever the
measure's direction. When the run's demonstrator *is* the reference (the quadrotor's good PD), the scale is the
gap between the task's best and worst demonstrators instead, so 1 means "better by that gap".
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

from salrl.data.trajectories import TrajectoryDataset
from salrl.demos.pd import pd_controller
from salrl.envs.corridor import DROP, CorridorConfig
from salrl.envs.quadrotor import QuadrotorConfig, QuadrotorEngine
from salrl.envs.registration import resolve_env_id
from salrl.mdp import finite_horizon_values, stationary_optimum
from salrl.methods.base import Budget, Task
from salrl.rl.features import OneHotFeatures
from salrl.rl.measures import Return
from salrl.rl.model_engine import TabularModelEngine
from salrl.rl.policies import Policy

__all__ = [
    "TASKS",
    "BenchmarkTask",
    "Demonstrator",
    "References",
    "builtin_task",
    "demonstration_of",
    "normalised_score",
    "policy_score",
    "references",
    "resolve_task_id",
    "task_fingerprint",
]

_NAME_RE = re.compile(r"[A-Za-z0-9]+(?:[._-][A-Za-z0-9]+)*")
_TASK_RE = re.compile(r"[A-Za-z0-9]+(?:[_-][A-Za-z0-9]+)*")
"""Task names carry no '.': a run's unit is named ``<task>.<demonstrator>``."""

EPSILONS = (0.1, 0.3)
"""The noise levels of the ε-optimal demonstrators."""


@dataclass(frozen=True, eq=False)
class Demonstrator:
    """Who demonstrates: a policy the demonstration is drawn from, or a fixed demonstration of a user's own."""

    name: str
    policy: Policy | None = None
    """The demonstrator's (possibly stochastic) policy; None when only ``dataset`` is known."""
    description: str = ""
    dataset: TrajectoryDataset | None = None
    """A fixed demonstration; None: ``trajectories`` rollouts of ``policy`` cycling through 𝒮_0."""

    def __post_init__(self) -> None:
        if self.policy is None and self.dataset is None:
            raise ValueError(f"demonstrator {self.name!r} needs a policy or a dataset")
        if not _NAME_RE.fullmatch(self.name):
            raise ValueError(
                f"demonstrator name {self.name!r} must be letters and digits, optionally joined by single '.', '_' "
                "or '-'"
            )


@dataclass(frozen=True, eq=False)
class BenchmarkTask:
    """A task of the benchmark: a :class:`Task`, its demonstrators, its budgets."""

    task: Task
    demonstrators: tuple[Demonstrator, ...]
    budget: Budget = field(default_factory=Budget)
    """The default budget (every method the same)."""
    quick_budget: Budget = field(default_factory=lambda: Budget(3, 100))
    """The ``--quick`` budget."""
    demo_trajectories: int = 100
    """Trajectories of a generated demonstration (at least one per initial state)."""
    description: str = ""

    def __post_init__(self) -> None:
        names = [d.name for d in self.demonstrators]
        if not names:
            raise ValueError(f"task {self.task.name!r} has no demonstrator")
        if len(set(names)) != len(names):
            raise ValueError(f"task {self.task.name!r} has duplicate demonstrator names {names}")
        if not _TASK_RE.fullmatch(self.task.name):
            raise ValueError(
                f"task name {self.task.name!r} must be letters and digits, optionally joined by single '_' or '-'"
            )

    @property
    def name(self) -> str:
        return self.task.name

    def demonstrator(self, name: str) -> Demonstrator:
        for d in self.demonstrators:
            if d.name == name:
                return d
        raise ValueError(
            f"task {self.name!r} has no demonstrator {name!r}; it has {[d.name for d in self.demonstrators]}"
        )


# ---------------------------------------------------------------------------- scoring
def policy_score(task: Task, policy: Policy, rng: np.random.Generator) -> float:
    """The raw score of ``policy`` (module docstring): exact with a model and the return, else the protocol."""
    engine = task.engine
    if task.mdp is not None and isinstance(task.measure, Return) and isinstance(engine, TabularModelEngine):
        values = finite_horizon_values(task.mdp, policy.probs, engine.horizon)
        return float(values[engine.initial_states].mean())
    batch = engine.execute(policy, engine.initial_states, rng, record=True)
    assert batch.trajectories is not None
    return float(np.mean(task.measure(batch.trajectories)))


@dataclass(frozen=True)
class References:
    """The raw scores a task's normalised scores are taken against."""

    demonstrators: dict[str, float]
    """Each demonstrator's raw score."""
    optimum: float | None
    """The optimal policy's raw score where a model gives it."""
    lower_is_better: bool

    def better(self, a: float, b: float) -> bool:
        return a < b if self.lower_is_better else a > b

    @property
    def best_demonstrator(self) -> float:
        values = list(self.demonstrators.values())
        return min(values) if self.lower_is_better else max(values)

    @property
    def worst_demonstrator(self) -> float:
        values = list(self.demonstrators.values())
        return max(values) if self.lower_is_better else min(values)

    @property
    def reference(self) -> float:
        """1 of the normalised score: the optimum where known, else the best demonstrator."""
        return self.optimum if self.optimum is not None else self.best_demonstrator

    def scale(self, demonstrator: str) -> float:
        """reference − own; where that is 0 (the run's demonstrator is the reference), best − worst."""
        own = self.demonstrators[demonstrator]
        gap = self.reference - own
        if abs(gap) > 1e-12 * max(1.0, abs(own)):
            return gap
        return self.best_demonstrator - self.worst_demonstrator

    def normalised(self, score: float | np.ndarray, demonstrator: str) -> float | np.ndarray:
        return normalised_score(score, self.demonstrators[demonstrator], self.scale(demonstrator))


def normalised_score(score: float | np.ndarray, own: float, scale: float) -> float | np.ndarray:
    """(score − own) / scale; NaN where the scale is 0 (a task whose demonstrators all score the same and no
    optimum above them: nothing to normalise by)."""
    if scale == 0 or not np.isfinite(scale):
        return np.full_like(np.asarray(score, dtype=np.float64), np.nan) if np.ndim(score) else float("nan")
    out = (np.asarray(score, dtype=np.float64) - own) / scale
    return float(out) if np.ndim(out) == 0 else out


def demonstration_of(spec: BenchmarkTask, demonstrator: Demonstrator, rng: np.random.Generator) -> TrajectoryDataset:
    """The demonstration of a run: the demonstrator's fixed dataset, or ``spec.demo_trajectories`` rollouts of its
    policy (at least one per initial state) cycling through 𝒮_0 in order (as SEED-NOTES 7 for the quadrotor)."""
    if demonstrator.dataset is not None:
        return demonstrator.dataset
    assert demonstrator.policy is not None, "Demonstrator.__post_init__ requires a policy or a dataset"
    engine = spec.task.engine
    starts = engine.initial_states
    n = max(spec.demo_trajectories, starts.shape[0])
    batch = engine.execute(demonstrator.policy, starts[np.arange(n) % starts.shape[0]], rng, record=True)
    assert batch.trajectories is not None
    return batch.trajectories


def references(
    spec: BenchmarkTask, demonstrations: Mapping[str, TrajectoryDataset], rng: np.random.Generator
) -> References:
    """Each demonstrator's raw score (its policy's, else the mean M_τ of its fixed demonstration) and the
    optimum's where the task has a model and the measure is the return."""
    task = spec.task
    scores = {}
    for d in spec.demonstrators:
        if d.policy is not None:
            scores[d.name] = policy_score(task, d.policy, rng)
        else:
            scores[d.name] = float(np.mean(task.measure(demonstrations[d.name])))
    optimum = None
    if task.mdp is not None and isinstance(task.measure, Return):
        _, optimum, _ = stationary_optimum(task.mdp, task.engine.horizon, task.engine.initial_states)
    return References(scores, optimum, bool(task.measure.lower_is_better))


def task_fingerprint(spec: BenchmarkTask) -> str:
    """A short digest of what a user's task is made of (engine, model, demonstrators' tables or data, budgets),
    recorded in the run configuration so that a changed task is not resumed as if it were the same."""
    h = hashlib.sha256()
    engine = spec.task.engine
    h.update(repr(engine).encode())
    h.update(repr((spec.budget, spec.quick_budget, spec.demo_trajectories, type(spec.task.measure).__name__)).encode())
    if spec.task.mdp is not None:
        for array in (spec.task.mdp.transition, spec.task.mdp.reward, spec.task.mdp.initial):
            h.update(np.ascontiguousarray(array).tobytes())
    for d in spec.demonstrators:
        h.update(d.name.encode())
        if d.policy is not None:
            h.update(np.ascontiguousarray(d.policy.probs).tobytes())
        if d.dataset is not None:
            h.update(
                np.ascontiguousarray(d.dataset.states).tobytes() + np.ascontiguousarray(d.dataset.actions).tobytes()
            )
    return h.hexdigest()[:16]


# ---------------------------------------------------------------------------- built-in tasks
def _noisy(actions: np.ndarray, n_actions: int, epsilon: float) -> Policy:
    probs = np.full((actions.shape[0], n_actions), epsilon / n_actions)
    probs[np.arange(actions.shape[0]), actions] += 1.0 - epsilon
    return Policy(probs)


def _graded(engine: TabularModelEngine, scripted: np.ndarray, scripted_doc: str) -> tuple[Demonstrator, ...]:
    optimal, _, _ = stationary_optimum(engine.mdp, engine.horizon, engine.initial_states)
    noisy = tuple(
        Demonstrator(f"optimal-eps{eps:g}", _noisy(optimal, engine.n_actions, eps),
                     f"the optimal policy with ε = {eps:g} uniformly random actions")
        for eps in EPSILONS
    )  # fmt: skip
    return (*noisy, Demonstrator("scripted", Policy.from_actions(scripted, engine.n_actions), scripted_doc))


def _tabular_task(name: str, engine: TabularModelEngine) -> Task:
    features = OneHotFeatures(engine.n_states, engine.n_actions)
    return Task(name, engine, features, engine.measure_fn, mdp=engine.mdp)


def _gym_engine(env_id: str, horizon: int | None, gamma: float, **kwargs: Any) -> TabularModelEngine:
    return TabularModelEngine.from_gym(gym.make(env_id, **kwargs), horizon=horizon, gamma=gamma)


def _frozenlake() -> BenchmarkTask:
    engine = _gym_engine("FrozenLake8x8-v1", None, 0.99, is_slippery=True)
    col = np.arange(engine.n_states) % 8
    scripted = np.where(col == 7, 1, 2)  # right along the top row, down the right edge (1 down, 2 right)
    demos = _graded(engine, scripted, "right along the top row, then down the right edge (the slippery ice "
                                      "pushes it sideways)")  # fmt: skip
    return BenchmarkTask(_tabular_task("frozenlake", engine), demos, Budget(10, 300), Budget(3, 100), 100,
                         "FrozenLake 8×8, slippery (Gymnasium FrozenLake8x8-v1), 200 steps")  # fmt: skip


def _cliffwalking() -> BenchmarkTask:
    engine = _gym_engine("CliffWalking-v1", 100, 0.99)
    row, col = np.divmod(np.arange(engine.n_states), 12)
    up, right, down = 0, 1, 2
    scripted = np.where(col == 11, down, np.where(row == 0, right, up))  # the top-edge detour, 17 steps
    demos = _graded(engine, scripted, "up to the top edge, along it, down to the goal (17 steps, 13 optimal)")
    return BenchmarkTask(_tabular_task("cliffwalking", engine), demos, Budget(10, 100), Budget(3, 50), 100,
                         "CliffWalking (Gymnasium CliffWalking-v1), 100 steps")  # fmt: skip


TAXI_LOCATIONS = ((0, 0), (0, 4), (4, 0), (4, 3))
"""Taxi's R, G, Y, B stands (row, column)."""


def taxi_scripted_actions() -> np.ndarray:
    """A Taxi driver who crosses between columns only on row 2 (the one row without walls): always delivers,
    never by the shortest route. State ((row · 5 + col) · 5 + passenger) · 4 + destination; actions 0 south,
    1 north, 2 east, 3 west, 4 pick up, 5 drop off."""
    actions = np.zeros(500, dtype=np.int64)
    for s in range(500):
        rest, dest = divmod(s, 4)
        rest, passenger = divmod(rest, 5)
        row, col = divmod(rest, 5)
        target = TAXI_LOCATIONS[dest] if passenger == 4 else TAXI_LOCATIONS[passenger]
        if (row, col) == target:
            actions[s] = 5 if passenger == 4 else 4
        elif col != target[1]:
            actions[s] = (1 if row > 2 else 0) if row != 2 else (2 if target[1] > col else 3)
        else:
            actions[s] = 0 if target[0] > row else 1
    return actions


def _taxi() -> BenchmarkTask:
    engine = _gym_engine("Taxi-v4", None, 0.99)
    demos = _graded(engine, taxi_scripted_actions(), "crosses between columns only on the wall-free row 2")
    return BenchmarkTask(_tabular_task("taxi", engine), demos, Budget(10, 300), Budget(3, 100), 300,
                         "Taxi (Gymnasium Taxi-v4), 200 steps, from all 300 initial states")  # fmt: skip


def _corridor() -> BenchmarkTask:
    from salrl.experiments.corridor import corridor_engine  # noqa: PLC0415  (its study module is heavier)

    config = CorridorConfig()
    engine = corridor_engine(config, 0.999)
    scripted = config.optimal_actions().copy()
    short = int(config.state_index(config.n_blocks - 1, True))
    scripted[short] = DROP  # drops the cargo one block short of the goal
    demos = _graded(engine, scripted, "Figure 3.3's demonstrator, but it drops the cargo one block short")
    return BenchmarkTask(_tabular_task("corridor", engine), demos, Budget(10, 50), Budget(3, 20), 100,
                         "The corridor of Chapter 3 (salrl/Corridor-v0), reward setting 1, 100 steps")  # fmt: skip


def _quadrotor() -> BenchmarkTask:
    config = QuadrotorConfig()
    engine = QuadrotorEngine(config, gamma=0.9)
    features = OneHotFeatures(engine.n_states, engine.n_actions)
    task = Task("quadrotor", engine, features, engine.measure_fn)
    demos = tuple(
        Demonstrator(
            name, pd_controller(name).policy(config), f"the {pd_controller(name).name} PD controller (Table 3)"
        )
        for name in ("good", "bad")
    )
    return BenchmarkTask(task, demos, Budget(10, 500), Budget(2, 100), 2000,
                         "The 1-D quadrotor of Section V (salrl/Quadrotor1D-v0), tracking error eq. 10")  # fmt: skip


@dataclass(frozen=True)
class _Entry:
    build: Callable[[], BenchmarkTask]
    env_id: str


TASKS: dict[str, _Entry] = {
    "quadrotor": _Entry(_quadrotor, resolve_env_id("quadrotor")),  # salrl's own ids: from the registration table
    "corridor": _Entry(_corridor, resolve_env_id("corridor")),
    "frozenlake": _Entry(_frozenlake, "FrozenLake8x8-v1"),
    "cliffwalking": _Entry(_cliffwalking, "CliffWalking-v1"),
    "taxi": _Entry(_taxi, "Taxi-v4"),
}
"""The built-in tasks by short id, in report order."""


def resolve_task_id(name: str) -> str:
    """The short id of a built-in task given its short id or its Gymnasium id (CLARIFICATIONS 3)."""
    if name in TASKS:
        return name
    for short, entry in TASKS.items():
        if entry.env_id == name:
            return short
    known = ", ".join(f"{k} ({e.env_id})" for k, e in TASKS.items())
    raise ValueError(f"unknown task {name!r}; known: {known}")


def resolve_task_ids(names: Sequence[str] | None) -> tuple[str, ...]:
    """Short ids of the tasks asked for (all by default), duplicates dropped, in :data:`TASKS` order."""
    if names is None:
        return tuple(TASKS)
    if not list(names):
        raise ValueError("no task selected")
    chosen = {resolve_task_id(n) for n in names}
    return tuple(t for t in TASKS if t in chosen)


@cache
def builtin_task(name: str) -> BenchmarkTask:
    """A built-in task by short or Gymnasium id (built once per process)."""
    return TASKS[resolve_task_id(name)].build()

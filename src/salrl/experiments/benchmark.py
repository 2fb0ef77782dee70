"""The benchmark study: every method of :mod:`salrl.methods.registry` on every task of
:mod:`salrl.experiments.benchmark_tasks`, from each of the task's demonstrators, over seeds, on the resumable
runner.

A unit is (method, ``<task>.<demonstrator>``, seed). Its demonstration is drawn once per base seed and shared by
every method and seed of that demonstrator (as the quadrotor study's, Figures 5-7); the method learns from it
within the task's budget on the unit's own seed; its final policy is then scored by
:func:`~salrl.experiments.benchmark_tasks.policy_score` on a scoring stream shared by every method of that
(task, demonstrator, seed), so that no method is scored with luckier evaluation draws than another. A method
that another's run yields (``sal-no-pfp`` from ``sal``) is read from that run, never recomputed.

``results.parquet`` holds one row per learning-curve point (``kind = "curve"``: the method's own evaluation
protocol, against the trajectories consumed) and one per run (``kind = "final"``: the raw and normalised score
of the final policy, with the demonstrator's and the reference's raw scores it is normalised by).
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from salrl.data.trajectories import TrajectoryDataset
from salrl.experiments.benchmark_tasks import (
    TASKS,
    BenchmarkTask,
    References,
    builtin_task,
    demonstration_of,
    policy_score,
    references,
    resolve_task_ids,
    task_fingerprint,
)
from salrl.experiments.provenance import provenance, versions
from salrl.experiments.runner import RunSummary, Unit, UnitResult, run_units
from salrl.methods.base import Budget, MethodResult
from salrl.methods.registry import METHODS, get_method, information_label, resolve_methods
from salrl.seeding import derive_seed
from salrl.settings import Config
from salrl.utils import atomic_write_bytes

__all__ = [
    "BENCHMARK_COLUMNS",
    "BenchmarkConfig",
    "BenchmarkRun",
    "benchmark_units",
    "run_benchmark",
    "run_benchmark_study",
    "run_benchmark_unit",
]

SORT_COLUMNS = ("task", "demonstrator", "method", "seed", "kind", "point")

BENCHMARK_COLUMNS: dict[str, tuple[pa.DataType, str]] = {
    "task": (pa.string(), "task id"),
    "demonstrator": (pa.string(), "the run's demonstrator"),
    "method": (pa.string(), "method id (salrl.methods.registry)"),
    "information": (pa.string(), "what the method consumes: tags of salrl.methods.base.INFORMATION joined by '+'"),
    "seed": (pa.int64(), "seed index 0..N-1"),
    "kind": (pa.string(), "curve: a learning-curve point; final: the run's score; failed: the method refused"),
    "point": (pa.int64(), "index of the curve point (final rows: the number of curve points)"),
    "trajectories": (pa.int64(), "environment trajectories consumed so far"),
    "score": (pa.float64(), "raw score: the curve's evaluation, or the final policy's exact/protocol score"),
    "normalised": (pa.float64(), "(score − own demonstrator) / (reference − own), CLARIFICATIONS 6"),
    "demonstrator_score": (pa.float64(), "raw score of the run's demonstrator"),
    "reference_score": (pa.float64(), "raw score of 1: the optimum, else the task's best demonstrator"),
    "crossings": (pa.float64(), "mean boundary crossings per evaluation trajectory (quadrotor)"),
    "crossing_fraction": (pa.float64(), "share of evaluation trajectories with a crossing (quadrotor)"),
    "error": (pa.string(), "failed rows: why the method could not learn from this demonstration; else empty"),
}
"""The columns of the benchmark's results.parquet: name → (type, meaning)."""

DEFAULT_TASKS = tuple(TASKS)
DEFAULT_METHODS = tuple(METHODS)


@dataclass(frozen=True)
class BenchmarkConfig(Config):
    """Everything that determines the benchmark's results but the seeds (``--set benchmark.key=value``)."""

    tasks: tuple[str, ...] = DEFAULT_TASKS
    """Task ids (short or Gymnasium ids; salrl.experiments.benchmark_tasks.TASKS)."""
    methods: tuple[str, ...] = DEFAULT_METHODS
    """Method ids (salrl.methods.registry.METHODS)."""
    quick: bool = False
    """Run every task at its small --quick budget instead of its default budget."""
    iterations: int | None = None
    """Iterations (phases) for every task and method; None: each task's budget."""
    train_trajectories: int | None = None
    """Training trajectories per iteration for every task; None: each task's budget."""
    demonstrators: tuple[str, ...] = ()
    """Learn only from the task's demonstrators of these names (a task with none of them: from all of its own);
    empty: from every demonstrator. The references are every demonstrator's all the same."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", resolve_task_ids(tuple(self.tasks)))
        object.__setattr__(self, "methods", resolve_methods(tuple(self.methods)))
        for name in ("iterations", "train_trajectories"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise ValueError(f"benchmark.{name} must be a positive integer or none, got {value!r}")

    @classmethod
    def quick_config(cls) -> BenchmarkConfig:
        """``--quick``: the small budgets, from one noisy-optimal and the scripted demonstrator (the bad PD on the
        quadrotor)."""
        return cls(quick=True, demonstrators=("optimal-eps0.3", "scripted", "bad"))

    def chosen(self, spec: BenchmarkTask) -> list[str]:
        """The demonstrators of ``spec`` that runs learn from."""
        names = [d.name for d in spec.demonstrators]
        picked = [n for n in names if n in self.demonstrators]
        return picked or names

    def budget(self, spec: BenchmarkTask) -> Budget:
        """The task's budget (default or quick), with the overrides of this configuration."""
        base = spec.quick_budget if self.quick else spec.budget
        return Budget(self.iterations or base.iterations, self.train_trajectories or base.train_trajectories)


# ---------------------------------------------------------------------------- units
def benchmark_units(
    specs: Sequence[BenchmarkTask], methods: Sequence[str], seeds: int, config: BenchmarkConfig | None = None
) -> list[Unit]:
    """One unit per (source method, task, demonstrator learnt from, seed), for the methods that apply to the task
    (:meth:`~salrl.methods.registry.MethodSpec.applies_to`: a model where one is needed, ...)."""
    sources = []
    for method in methods:
        source = get_method(method).source
        if source not in sources:
            sources.append(source)
    units: list[Unit] = []
    for spec in specs:
        for source in sources:
            if not get_method(source).applies_to(spec.task):
                continue
            for name in (config or BenchmarkConfig()).chosen(spec):
                units.extend(Unit(source, f"{spec.name}.{name}", s) for s in range(seeds))
    return units


_PREPARED: dict[tuple[str, int, int], tuple[dict[str, TrajectoryDataset], References]] = {}


def _prepared(spec: BenchmarkTask, base_seed: int) -> tuple[dict[str, TrajectoryDataset], References]:
    """The task's demonstrations and reference scores for a base seed (computed once per process)."""
    key = (spec.name, id(spec), int(base_seed))  # built-in tasks are built once per process; yours live in the run
    if key not in _PREPARED:
        demos = {}
        for d in spec.demonstrators:
            rng = np.random.default_rng(derive_seed(base_seed, "benchmark-demo", spec.name, d.name))
            demos[d.name] = demonstration_of(spec, d, rng)
        rng = np.random.default_rng(derive_seed(base_seed, "benchmark-references", spec.name))
        _PREPARED[key] = (demos, references(spec, demos, rng))
    return _PREPARED[key]


def _rows(
    result: MethodResult, spec: BenchmarkTask, demonstrator: str, seed: int, refs: References, score: float
) -> pa.Table:
    info = information_label(result.information)  # what this run consumed (MCE IRL: the model only if given)
    own, reference = refs.demonstrators[demonstrator], refs.reference
    curve = result.curve
    n = len(curve) + 1
    curve_scores = np.array([p.performance for p in curve] + [score], dtype=np.float64)
    columns = {
        "task": [spec.name] * n,
        "demonstrator": [demonstrator] * n,
        "method": [result.method] * n,
        "information": [info] * n,
        "seed": [seed] * n,
        "kind": ["curve"] * (n - 1) + ["final"],
        "point": list(range(n)),
        "trajectories": [p.trajectories for p in curve] + [curve[-1].trajectories if curve else 0],
        "score": curve_scores,
        "normalised": np.asarray(refs.normalised(curve_scores, demonstrator), dtype=np.float64),
        "demonstrator_score": [own] * n,
        "reference_score": [reference] * n,
        "crossings": [p.crossings for p in curve] + [float("nan")],
        "crossing_fraction": [p.crossing_fraction for p in curve] + [float("nan")],
        "error": [""] * n,
    }
    return pa.table({k: pa.array(v, type=BENCHMARK_COLUMNS[k][0]) for k, v in columns.items()})


def _failed(
    method: str, spec: BenchmarkTask, demonstrator: str, seed: int, refs: References, exc: Exception
) -> pa.Table:
    columns = {
        "task": [spec.name], "demonstrator": [demonstrator], "method": [method],
        "information": [get_method(method).label], "seed": [seed], "kind": ["failed"], "point": [0],
        "trajectories": [0], "score": [float("nan")], "normalised": [float("nan")],
        "demonstrator_score": [refs.demonstrators[demonstrator]], "reference_score": [refs.reference],
        "crossings": [float("nan")], "crossing_fraction": [float("nan")], "error": [f"{type(exc).__name__}: {exc}"],
    }  # fmt: skip
    return pa.table({k: pa.array(v, type=BENCHMARK_COLUMNS[k][0]) for k, v in columns.items()})


def _spec(name: str, user_tasks: Mapping[str, BenchmarkTask] | None) -> BenchmarkTask:
    if user_tasks and name in user_tasks:
        return user_tasks[name]
    return builtin_task(name)


def run_benchmark_unit(
    unit: Unit,
    config_dict: Mapping[str, Any],
    seed_sequence: np.random.SeedSequence,
    user_tasks: Mapping[str, BenchmarkTask] | None = None,
) -> UnitResult:
    """One unit: run the source method, then score it and every selected method its run yields."""
    config = BenchmarkConfig.from_dict(dict(config_dict["benchmark"]))
    base_seed = int(config_dict["base_seed"])
    task_name, demonstrator = unit.demo.split(".", 1)
    spec = _spec(task_name, user_tasks)
    demos, refs = _prepared(spec, base_seed)
    selected = set(config.methods)
    try:
        result = get_method(unit.method).run(spec.task, demos[demonstrator], seed_sequence, config.budget(spec))
    except ValueError as exc:
        # A method refuses, with a ValueError, data it cannot learn from (T-REX when every demonstrated
        # trajectory scores the same). That is a result of the benchmark, not a crash of it: one failed row.
        names = [m for m in config.methods if get_method(m).source == unit.method]
        return UnitResult(pa.concat_tables([_failed(m, spec, demonstrator, unit.seed_index, refs, exc) for m in names]))
    outputs = [result] + list(result.extras.get("also", {}).values())
    tables, arrays = [], {}
    for output in outputs:
        if output.method not in selected:
            continue
        # Every method of one (task, demonstrator, seed) is scored on the same draws (common random numbers).
        rng = np.random.default_rng(derive_seed(base_seed, "benchmark-score", task_name, demonstrator, unit.seed_index))
        score = policy_score(spec.task, output.policy, rng)
        tables.append(_rows(output, spec, demonstrator, unit.seed_index, refs, score))
        arrays[f"{output.method}__policy"] = output.policy.probs
    return UnitResult(pa.concat_tables(tables), arrays)


# ---------------------------------------------------------------------------- the study
@dataclass
class BenchmarkRun:
    """What a benchmark run produced: the rows of results.parquet and the references per task."""

    results: pa.Table
    references: dict[str, References]
    manifest: dict[str, Any] = field(default_factory=dict)

    def final(self) -> pa.Table:
        """The ``kind == "final"`` rows: one score per run."""
        mask = np.asarray(self.results.column("kind").to_pylist()) == "final"
        return self.results.filter(pa.array(mask))


def _manifest(
    specs: Sequence[BenchmarkTask], config: BenchmarkConfig, methods: Sequence[str], seeds: int, base_seed: int,
    refs: Mapping[str, References], user: Mapping[str, str],
) -> dict[str, Any]:  # fmt: skip
    tasks = {}
    for spec in specs:
        budget = config.budget(spec)
        r = refs[spec.name]
        tasks[spec.name] = {
            "description": spec.description,
            "measure": spec.task.measure.name,
            "lower_is_better": r.lower_is_better,
            "model": spec.task.mdp is not None,
            "initial_states": int(spec.task.engine.initial_states.shape[0]),
            "budget": {"iterations": budget.iterations, "train_trajectories": budget.train_trajectories,
                       "total": budget.total(int(spec.task.engine.initial_states.shape[0]))},
            "demonstrators": {d.name: {"description": d.description, "score": r.demonstrators[d.name],
                                       "scale": r.scale(d.name)} for d in spec.demonstrators},
            "learned_from": config.chosen(spec),
            "optimum": r.optimum,
            "reference": r.reference,
            "fingerprint": user.get(spec.name),
        }  # fmt: skip
    return {
        "study": "benchmark",
        "config": config.to_dict(),
        "base_seed": int(base_seed),
        "seeds": int(seeds),
        "tasks": tasks,
        "methods": {m: {"information": get_method(m).label, "description": get_method(m).description,
                        "needs_model": get_method(m).needs_model, "computed_by": get_method(m).computed_by}
                    for m in methods},
    }  # fmt: skip


def _plan(
    tasks: Sequence[str | BenchmarkTask] | None, config: BenchmarkConfig
) -> tuple[list[BenchmarkTask], dict[str, BenchmarkTask]]:
    if tasks is None:
        return [builtin_task(t) for t in config.tasks], {}
    specs, user = [], {}
    for t in tasks:
        spec = t if isinstance(t, BenchmarkTask) else builtin_task(t)
        if isinstance(t, BenchmarkTask):
            if t.name in TASKS or t.name in user:
                raise ValueError(f"task name {t.name!r} is taken (a built-in task or another of yours): rename it")
            user[t.name] = t
        specs.append(spec)
    if len({s.name for s in specs}) != len(specs):
        raise ValueError("a task is listed twice")
    return specs, user


def run_benchmark(
    tasks: Sequence[str | BenchmarkTask] | None = None,
    methods: Sequence[str] | None = None,
    seeds: int = 10,
    *,
    out_dir: Path | None = None,
    base_seed: int = 0,
    quick: bool = False,
    config: BenchmarkConfig | None = None,
    **runner: Any,
) -> BenchmarkRun:
    """The benchmark from Python, on built-in task ids and on your own :class:`BenchmarkTask` s alike
    (CLARIFICATIONS 24): an engine, a feature map, a measure and demonstrators in a
    :class:`~salrl.methods.base.Task`.

    Without ``out_dir`` every unit runs in this process and nothing is written; with it, through the resumable
    runner (``runner`` keywords: workers, backend, scheduler, force, progress) into that folder, with a
    manifest. Your own tasks reach worker processes by pickling (workers > 1); the run configuration records
    each by name and :func:`~salrl.experiments.benchmark_tasks.task_fingerprint`. Rank the result with
    :func:`salrl.reporting.benchmark.leaderboard`.
    """
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    config = config or BenchmarkConfig(quick=quick)
    if methods is not None:
        config = replace(config, methods=tuple(methods))
    specs, user = _plan(tasks, config)
    if tasks is not None:
        builtin = tuple(s.name for s in specs if s.name not in user)
        config = replace(config, tasks=builtin or config.tasks)
    units = benchmark_units(specs, config.methods, seeds, config)
    if not units:
        raise ValueError("nothing to run: the methods chosen need a model and no task chosen has one")
    fingerprints = {name: task_fingerprint(spec) for name, spec in user.items()}
    run_config = {"benchmark": config.to_dict(), "base_seed": int(base_seed), "methods": list(config.methods),
                  "tasks": [s.name for s in specs], "user_tasks": fingerprints}  # fmt: skip
    unit_fn = functools.partial(run_benchmark_unit, user_tasks=user) if user else run_benchmark_unit
    started = time.perf_counter()
    refs = {spec.name: _prepared(spec, base_seed)[1] for spec in specs}
    manifest = _manifest(specs, config, config.methods, seeds, base_seed, refs, fingerprints)
    if out_dir is None:
        tables = [unit_fn(u, run_config, u.seed(base_seed)).rows for u in sorted(units)]
        rows = pa.concat_tables(tables).sort_by([(c, "ascending") for c in SORT_COLUMNS])
        manifest["timings"] = {"total_seconds": time.perf_counter() - started, "units_run": len(units)}
        return BenchmarkRun(rows, refs, manifest)
    summary: RunSummary = run_units(
        units, unit_fn, run_config, Path(out_dir), base_seed=base_seed, sort_columns=SORT_COLUMNS, **runner
    )
    rows = pq.read_table(summary.results_path)
    manifest |= {
        "units": len(units),
        "provenance": provenance(),
        "versions": versions(),
        "timings": {"units_run": summary.units_run, "units_skipped": summary.units_skipped,
                    "unit_seconds": summary.seconds_per_unit, "total_seconds": time.perf_counter() - started,
                    "workers": runner.get("workers", 1), "backend": runner.get("backend", "local")},
        "files": {"results": "results.parquet"},
    }  # fmt: skip
    atomic_write_bytes(Path(out_dir) / "manifest.json", json.dumps(manifest, indent=2, sort_keys=True).encode())
    return BenchmarkRun(rows, refs, manifest)


def run_benchmark_study(
    config: BenchmarkConfig, out_dir: Path, seeds: int, base_seed: int = 0, **runner: Any
) -> BenchmarkRun:
    """``salrl reproduce benchmark``: the configured tasks and methods into ``out_dir`` (resumably)."""
    return run_benchmark(None, None, seeds, out_dir=out_dir, base_seed=base_seed, config=config, **runner)

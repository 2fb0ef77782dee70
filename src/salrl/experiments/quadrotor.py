"""The quadrotor study of Section VI: RL, AL and SAL with the good and the bad demonstration.

A unit of work is one (method, demonstration, seed) cell; :func:`run_quadrotor_unit` computes it and
:func:`run_quadrotor_study` runs all of them through :mod:`salrl.experiments.runner`, then writes the manifest
and the time traces that the report needs.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from salrl.al.apprenticeship import run_apprenticeship
from salrl.al.history import ApprenticeshipResult
from salrl.data.trajectories import TrajectoryDataset
from salrl.demos.pd import generate_demonstration, pd_controller
from salrl.demos.unavoidable import unavoidable_initial_states
from salrl.envs.quadrotor import QuadrotorEngine
from salrl.envs.quadrotor.traces import time_trace
from salrl.experiments.config import BASELINES, DEMOS, METHODS, QuadrotorExperimentConfig
from salrl.experiments.provenance import provenance, versions
from salrl.experiments.runner import RunSummary, Unit, UnitResult, load_unit_arrays, map_on_workers, run_units
from salrl.rl.algorithms import QLearningRL
from salrl.rl.baseline import run_q_learning_baseline
from salrl.rl.evaluation import evaluate
from salrl.rl.features import OneHotFeatures
from salrl.rl.policies import Policy
from salrl.sal.algorithm import run_sal
from salrl.seeding import derive_seed
from salrl.utils import atomic_write_bytes, atomic_write_npz

__all__ = [
    "advantage",
    "demonstration",
    "demonstration_summary",
    "quadrotor_units",
    "run_quadrotor_study",
    "run_quadrotor_unit",
    "with_crash",
]


def quadrotor_units(
    config: QuadrotorExperimentConfig, seeds: int, methods: tuple[str, ...] = METHODS, demos: tuple[str, ...] = DEMOS
) -> list[Unit]:
    """The units of the experiment: rl once per seed (no demonstration), al and sal per demonstration."""
    units: list[Unit] = []
    for method in methods:
        for demo in ("none",) if method in BASELINES else demos:
            units.extend(Unit(method, demo, s) for s in range(seeds))
    return units


def demonstration(config: QuadrotorExperimentConfig, name: str, base_seed: int) -> TrajectoryDataset:
    """The good or bad demonstration: one per base seed, shared by all seeds of a run (as in the seed's Figures 5-7)."""
    seed = derive_seed(base_seed, "demonstration", name)
    controller = pd_controller(name, reading=config.demo.pd_reading, tie_action=config.demo.pd_tie_action)
    return generate_demonstration(controller, np.random.default_rng(seed), config.env, config.demo.trajectories)


def run_quadrotor_unit(unit: Unit, config_dict: Mapping[str, Any], seed_sequence: np.random.SeedSequence) -> UnitResult:
    """Compute one (method, demo, seed) unit: its long-format rows and its final policies."""
    config = QuadrotorExperimentConfig.from_dict(dict(config_dict["experiment"]))
    rng = np.random.default_rng(seed_sequence)
    engine = QuadrotorEngine(config.env, gamma=config.gamma, crash_penalty=config.crash_penalty)
    features = OneHotFeatures(engine.n_states, engine.n_actions)
    rl = QLearningRL(config.qlearning, config.al.train_trajectories, config.al.warm_start)
    if unit.method in BASELINES:
        baseline = config.baseline_config(unit.method)
        baseline_result = run_q_learning_baseline(engine, features, rng, baseline, qlearning=config.qlearning)
        return UnitResult(
            rows=with_crash(baseline_result.to_table(unit.seed_index, unit.method), config.crash_penalty),
            arrays={"rl_policy": baseline_result.policy.actions, "q": baseline_result.q},
        )
    demo = demonstration(config, unit.demo, int(config_dict["base_seed"]))
    result: ApprenticeshipResult  # a SALResult for sal
    if unit.method == "al":
        result = run_apprenticeship(engine, features, demo, rng, config.al, rl=rl)
        rows = result.to_table(unit.demo, unit.seed_index)
    elif unit.method in ("sal", "sal-no-buffer"):
        sal = config.sal_config()
        if unit.method == "sal-no-buffer":
            sal = dataclasses.replace(sal, freeze_buffer=True)
        result = run_sal(engine, features, demo, rng, sal, rl=rl)
        rows = result.to_table(unit.demo, unit.seed_index)
        if unit.method == "sal-no-buffer":  # only π̂_i: its π_i and ρ_i are not the ablation's subject
            rows = _renamed(rows.filter(pc.equal(rows["method"], "sal")), "sal-no-buffer")
    else:
        raise ValueError(f"unknown method {unit.method!r}")
    final = result.final
    return UnitResult(
        rows=with_crash(rows, config.crash_penalty),
        arrays={
            "rl_policy": final.policy,
            "pfp_policy": final.fused,
            "w": final.w,
            "mixture": final.mixture,
            "policies": np.stack([r.policy for r in result.history]),
        },
    )


def with_crash(rows: pa.Table, penalty: float) -> pa.Table:
    """Fill ``performance_crash``: tracking+crash is eq. 10 plus ``penalty`` per crossing, so its mean over the
    evaluation trajectories is M + penalty × (mean crossings), exact from the rollout's own crossing counts."""
    crash = pc.add(rows["performance"], pc.multiply(rows["crossings"], float(penalty)))
    return rows.set_column(rows.schema.get_field_index("performance_crash"), "performance_crash", crash)


def _renamed(rows: pa.Table, method: str) -> pa.Table:
    index = rows.schema.get_field_index("method")
    return rows.set_column(index, "method", pa.array([method] * rows.num_rows, type=pa.string()))


def _traces(out_dir: Path, config: QuadrotorExperimentConfig, base_seed: int, units: list[Unit]) -> Path:
    """Figures 3-4: z(t), ż(t) of the demonstrators and of seed 0's final AL-PFP and SAL policies."""
    sources: list[tuple[str, str, Unit | None]] = [(f"demo-{name}", name, None) for name in DEMOS]
    for unit in units:
        if unit.seed_index == 0 and unit.method in ("al", "sal"):  # the thesis's Figures 3-4
            sources.append((f"{'al-pfp' if unit.method == 'al' else 'sal'}-{unit.demo}", "", unit))
    tasks = [(out_dir, config.to_dict(), base_seed, [source]) for source in sources]
    arrays: dict[str, np.ndarray] = {}
    for traced in map_on_workers(_traced, tasks):
        arrays.update(traced)
    env = config.env
    half_z, half_v = env.z_bin_width_m / 2, env.v_bin_width_m_s / 2
    z_c = env.z_range_m[0] + (env.target_z_bin + 0.5) * env.z_bin_width_m
    v_c = env.v_range_m_s[0] + (env.target_v_bin + 0.5) * env.v_bin_width_m_s
    arrays["target_z_band"] = np.array([z_c - half_z, z_c + half_z])
    arrays["target_z_dot_band"] = np.array([v_c - half_v, v_c + half_v])
    arrays["start_state"] = np.array(config.trace_start_state)
    return atomic_write_npz(out_dir / "traces.npz", arrays)


def _source_policy(out_dir: Path, config: QuadrotorExperimentConfig, demo: str, unit: Unit | None) -> Policy:
    """The demonstrator ``demo`` (``unit`` None), or ``unit``'s final policy: SAL's and AL's π̂, a baseline's
    greedy policy."""
    if unit is None:
        return pd_controller(demo, config.demo.pd_reading, config.demo.pd_tie_action).policy(config.env)
    arrays = load_unit_arrays(out_dir, unit)
    return Policy.from_actions(arrays["rl_policy" if unit.method in BASELINES else "pfp_policy"], 2)


def _traced(task: tuple[Path, dict[str, Any], int, list[tuple[str, str, Unit | None]]]) -> dict[str, np.ndarray]:
    """The time traces of some policies (a task of :func:`_traces`, run wherever :func:`map_on_workers` puts it):
    each starts from the same state on a generator of the base seed, as the thesis's Figures 3-4 do."""
    out_dir, config_dict, base_seed, sources = task
    config = QuadrotorExperimentConfig.from_dict(config_dict)
    arrays: dict[str, np.ndarray] = {}
    for label, demo, unit in sources:
        policy = _source_policy(out_dir, config, demo, unit)
        trace = time_trace(policy, config.trace_start_state, np.random.default_rng(base_seed), config.env)
        arrays[f"{label}__t_s"], arrays[f"{label}__z_m"] = trace.t_s, trace.z_m
        arrays[f"{label}__z_dot_m_s"] = trace.z_dot_m_s
        arrays[f"{label}__left_range"] = trace.left_range  # the report's animation marks the crossings
    return arrays


_EXECUTED_PER_TASK = 8
"""Policies executed per task of :func:`advantage`: enough to amortise a task's engine, few enough to share."""


def _executed(
    task: tuple[Path, dict[str, Any], int, list[tuple[str, Unit | None]]],
) -> list[tuple[np.ndarray, np.ndarray]]:
    """M and whether the trajectory left the range, per initial state, of some policies executed once from every
    initial state (a task of :func:`advantage`); each on the stream of its own key."""
    out_dir, config_dict, base_seed, sources = task
    config = QuadrotorExperimentConfig.from_dict(config_dict)
    engine = QuadrotorEngine(config.env, gamma=config.gamma, crash_penalty=config.crash_penalty)
    out = []
    for demo, unit in sources:
        key = ("demo", demo) if unit is None else (unit.key,)
        policy = _source_policy(out_dir, config, demo, unit)
        batch = engine.execute(
            policy, engine.initial_states, np.random.default_rng(derive_seed(base_seed, "advantage", *key))
        )
        out.append((np.asarray(batch.measure, dtype=np.float64), np.asarray(batch.crossings) > 0))
    return out


def advantage(out_dir: Path, config: QuadrotorExperimentConfig, base_seed: int, units: list[Unit]) -> dict[str, Any]:
    """What each final policy's M is made of, start state by start state (the report's plain statements).

    Every final policy (SAL's π̂, each baseline's greedy policy) and each demonstrator is executed once from
    every initial state on a stream of its own (derived from the base seed and the unit, never a learning
    stream). Per (method, demo): the mean M, the share of starts whose trajectory leaves the range, and the
    margin over the demonstration and over each baseline, M_ref − M, split into the part earned on starts where
    the policy's own trajectory crosses the boundary and the rest (the margin is a mean over starts, so the two
    parts add up to it exactly).
    """
    sources: list[tuple[str, Unit | None]] = [(name, None) for name in DEMOS]
    sources += [("", unit) for unit in units if unit.method in (*BASELINES, "sal")]
    chunks = [sources[k : k + _EXECUTED_PER_TASK] for k in range(0, len(sources), _EXECUTED_PER_TASK)]
    tasks = [(out_dir, config.to_dict(), base_seed, chunk) for chunk in chunks]
    executed = [result for results in map_on_workers(_executed, tasks) for result in results]
    refs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    per_seed: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for (demo, unit), result in zip(sources, executed, strict=True):
        if unit is None:
            refs[f"demo-{demo}"] = result
        else:
            per_seed.setdefault(unit.method if unit.method in BASELINES else f"sal-{unit.demo}", []).append(result)
    out: dict[str, Any] = {"penalty": config.crash_penalty, "references": {}, "policies": {}}
    for name, (m, crossed) in refs.items():
        out["references"][name] = {"M": float(m.mean()), "crossing_share": float(crossed.mean())}
    baseline_means = {b: np.mean([m for m, _ in per_seed[b]], axis=0) for b in BASELINES if b in per_seed}
    for label, runs in per_seed.items():
        entry: dict[str, Any] = {
            "M": float(np.mean([m.mean() for m, _ in runs])),
            "crossing_share": float(np.mean([c.mean() for _, c in runs])),
            "seeds": len(runs),
            "margins": {},
        }
        references = {k: v[0] for k, v in refs.items()} | baseline_means
        for ref, ref_m in references.items():
            if ref == label:
                continue
            total = np.mean([(ref_m - m).mean() for m, _ in runs])
            crossing = np.mean([((ref_m - m) * c).mean() for m, c in runs])
            entry["margins"][ref] = {"margin": float(total), "from_crossing_starts": float(crossing)}
        out["policies"][label] = entry
    return out


def demonstration_summary(config: QuadrotorExperimentConfig, base_seed: int) -> dict[str, dict[str, float | str]]:
    """Each demonstration's performance by the evaluation protocol and over its own trajectories."""
    tasks = [(config.to_dict(), base_seed, name) for name in DEMOS]
    return dict(zip(DEMOS, map_on_workers(_demonstration_entry, tasks), strict=True))


def _demonstration_entry(task: tuple[dict[str, Any], int, str]) -> dict[str, float | str]:
    """One demonstration's entry of :func:`demonstration_summary` (a task for :func:`map_on_workers`)."""
    config_dict, base_seed, name = task
    config = QuadrotorExperimentConfig.from_dict(config_dict)
    engine = QuadrotorEngine(config.env, gamma=config.gamma)
    features = OneHotFeatures(engine.n_states, engine.n_actions)
    controller = pd_controller(name, config.demo.pd_reading, config.demo.pd_tie_action)
    rng = np.random.default_rng(derive_seed(base_seed, "demonstration-evaluation", name))
    ev = evaluate(engine, controller.policy(config.env), features, rng)
    demo = demonstration(config, name, base_seed)
    measure = engine.measure_fn(demo)
    return {
        "performance": ev.performance,
        "performance_crash": ev.performance + config.crash_penalty * ev.crossings,
        "crossings": ev.crossings,
        "crossing_fraction": ev.crossing_fraction,
        "demonstration_performance": float(measure.mean()),
        "controller": controller.name,
        "k_p": controller.k_p,
        "k_d": controller.k_d,
    }


def run_quadrotor_study(
    out_dir: Path, config: QuadrotorExperimentConfig, seeds: int, *, base_seed: int = 0, **runner: Any
) -> tuple[RunSummary, dict[str, Any]]:
    """Run every unit (resumably, ``runner`` keywords: workers, backend, scheduler, force, progress), then write
    ``manifest.json`` and ``traces.npz``."""
    started = time.perf_counter()
    units = quadrotor_units(config, seeds)
    run_config = {"experiment": config.to_dict(), "base_seed": base_seed}
    summary = run_units(units, run_quadrotor_unit, run_config, out_dir, base_seed=base_seed, **runner)
    traces_path = _traces(out_dir, config, base_seed, units)
    atomic_write_bytes(
        out_dir / "advantage.json", json.dumps(advantage(out_dir, config, base_seed, units), indent=2).encode()
    )
    (unavoidable,) = map_on_workers(unavoidable_initial_states, [config.env])  # compiled: where the kernels are
    manifest = {
        "study": "quadrotor",
        "config": config.to_dict(),
        "base_seed": base_seed,
        "seeds": seeds,
        "iterations": config.al.iterations,
        "units": [u.key for u in units],
        "demonstrations": demonstration_summary(config, base_seed),
        "unavoidable_initial_states": int(unavoidable.n_doomed),
        "provenance": provenance(),
        "versions": versions(),
        "timings": {
            "units_run": summary.units_run,
            "units_skipped": summary.units_skipped,
            "unit_seconds": summary.seconds_per_unit,
            "total_seconds": time.perf_counter() - started,
            "workers": runner.get("workers", 1),
            "backend": runner.get("backend", "local"),
        },
        "files": {"results": "results.parquet", "traces": traces_path.name, "advantage": "advantage.json"},
    }
    atomic_write_bytes(out_dir / "manifest.json", json.dumps(manifest, indent=2, sort_keys=True).encode())
    return summary, manifest

"""The continuous study: Section VI's experiment on the continuous quadrotor with linear function approximation.

The thesis closes (Section VII) by asking for SAL "with function approximators … to extend the state space". This
study runs the quadrotor study's methods on ``salrl/Quadrotor1DContinuous-v0`` through the same loops
(:func:`~salrl.al.apprenticeship.run_apprenticeship`, :func:`~salrl.sal.algorithm.run_sal`): linear Q-learning on
tile-coded (z, ż) as the RL step, the PFP vote over linear greedy policies, SAL's buffer keyed by start cell and
holding raw continuous trajectories, and the PD demonstrators acting on the continuous state.

Units: ``rl`` (Q-learning on the handcrafted reward, as printed: eq. 8's t runs on across phases), ``rl-restart``
(eq. 8 restarted every phase, SEED-NOTES 26), and ``al``/``sal`` with the good and the bad demonstration. Its
results have the quadrotor study's schema, so the report re-checks claims C1-C8 with the same rules and draws
Figures 3-7's counterparts; each AL/SAL unit also records its final policies' M in metres.

Ablations run as the same study with one setting changed (``--set continuous.KEY=VALUE``): ``features.tilings=1``
(the grid's resolution: one tiling is the tabular study exactly), ``pd_on=bin-centre`` (the demonstrator's own
improvement), ``buffer_measure=tracking+crash`` (eq. 10 vs the crash-aware buffer).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from salrl.al.apprenticeship import ALConfig, run_apprenticeship
from salrl.al.history import ApprenticeshipResult
from salrl.al.projection import pfp_vote
from salrl.demos.continuous import ContinuousPD, generate_continuous_demonstration
from salrl.demos.pd import pd_controller
from salrl.demos.unavoidable import unavoidable_initial_states
from salrl.envs.quadrotor import QuadrotorConfig, TrackingWithCrashes
from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine
from salrl.envs.quadrotor.measures import DEFAULT_CRASH_PENALTY
from salrl.experiments.config import DEMOS, DemoConfig
from salrl.experiments.provenance import provenance, versions
from salrl.experiments.quadrotor import with_crash
from salrl.experiments.runner import RunSummary, Unit, UnitResult, load_unit_arrays, run_units
from salrl.rl.algorithms import QLearningRL, RLAlgorithm
from salrl.rl.baseline import BaselineConfig, BaselineResult, run_q_learning_baseline
from salrl.rl.continuous import ContinuousTrajectories, LinearPolicy, RBFFeatures, StateFeatures, TileCoding
from salrl.rl.engine import RolloutBatch, RolloutEngine
from salrl.rl.policies import ExecutablePolicy, Policy
from salrl.rl.qlearning import QLearningConfig
from salrl.sal.algorithm import SALConfig, run_sal
from salrl.seeding import derive_seed
from salrl.settings import Config
from salrl.utils import atomic_write_bytes, atomic_write_npz

__all__ = [
    "CONTINUOUS_METHODS",
    "ContinuousRun",
    "ContinuousStudyConfig",
    "FeatureConfig",
    "continuous_units",
    "run_continuous_method",
    "run_continuous_study",
    "run_continuous_unit",
]

CONTINUOUS_METHODS = ("rl", "rl-restart", "al", "sal")


@dataclass(frozen=True)
class FeatureConfig(Config):
    """The linear features φ(s, a) = ψ(s) ⊗ e_a (:mod:`salrl.rl.continuous`)."""

    kind: Literal["tiles", "rbf"] = "tiles"
    """Tile coding (default) or Gaussian radial basis functions."""
    tilings: int = 8
    """Tilings (tile coding): 8 by Sutton & Barto's rule (:class:`~salrl.rl.continuous.TileCoding`); 1 is the
    tabular grid exactly."""
    tile_grid: tuple[int, int] | None = None
    """Tiles per tiling along (z, ż); None: the environment's bins (21 × 11)."""
    rbf_centres: tuple[int, int] = (11, 7)
    """RBF centres along (z, ż)."""
    rbf_width: float = 1.0
    """RBF σ in centre spacings."""

    def __post_init__(self) -> None:
        if self.kind not in ("tiles", "rbf"):
            raise ValueError(f"features.kind must be 'tiles' or 'rbf', got {self.kind!r}")
        if isinstance(self.tilings, bool) or not isinstance(self.tilings, int) or self.tilings < 1:
            raise ValueError(f"features.tilings must be a positive integer, got {self.tilings!r}")
        if self.tile_grid is not None and (len(self.tile_grid) != 2 or min(self.tile_grid) < 1):
            raise ValueError(f"features.tile_grid must be two positive integers, got {self.tile_grid!r}")
        if len(self.rbf_centres) != 2 or min(self.rbf_centres) < 2:
            raise ValueError(f"features.rbf_centres must be two integers >= 2, got {self.rbf_centres!r}")
        if not (np.isfinite(self.rbf_width) and self.rbf_width > 0):
            raise ValueError(f"features.rbf_width must be positive, got {self.rbf_width!r}")

    def build(self, env: QuadrotorConfig) -> StateFeatures:
        if self.kind == "rbf":
            return RBFFeatures.for_config(env, *self.rbf_centres, width=self.rbf_width)
        n_z, n_v = self.tile_grid or (env.n_z_bins, env.n_v_bins)
        return TileCoding.for_config(env, self.tilings, n_z, n_v)


@dataclass(frozen=True)
class ContinuousStudyConfig(Config):
    """Everything that determines the results of ``salrl reproduce continuous`` (but the seeds)."""

    env: QuadrotorConfig = field(default_factory=QuadrotorConfig)
    """The quadrotor (Tables 1-2, SEED-NOTES 1-5); ``env.start=random`` starts uniformly in the range."""
    features: FeatureConfig = field(default_factory=FeatureConfig)
    gamma: float = 0.9
    qlearning: QLearningConfig = field(default_factory=QLearningConfig)
    """Linear Q-learning's ε and eq. 8 schedule, as the tabular study's."""
    al: ALConfig = field(default_factory=ALConfig)
    sal: SALConfig = field(default_factory=lambda: SALConfig(al=None))
    demo: DemoConfig = field(default_factory=DemoConfig)
    pd_on: Literal["state", "bin-centre"] = "state"
    """The PD acts on the continuous state (default) or on bin centres as in the tabular study."""
    buffer_measure: Literal["tracking", "tracking+crash"] = "tracking"
    """The measure that decides what enters SAL's buffer: eq. 10, or eq. 10 plus 100 per crossing."""
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    trace_start_state: int = 38
    """Start cell of the time traces (Figures 3-4's counterparts)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.gamma, (int, float)) and 0.0 <= self.gamma < 1.0):
            raise ValueError(f"gamma must lie in [0, 1), got {self.gamma!r}")
        if self.pd_on not in ("state", "bin-centre"):
            raise ValueError(f"pd_on must be 'state' or 'bin-centre', got {self.pd_on!r}")
        if self.buffer_measure not in ("tracking", "tracking+crash"):
            raise ValueError(f"buffer_measure must be 'tracking' or 'tracking+crash', got {self.buffer_measure!r}")
        if isinstance(self.trace_start_state, bool) or not 0 <= self.trace_start_state < self.env.n_states:
            raise ValueError(f"trace_start_state must lie in [0, {self.env.n_states - 1}]")
        sal = self.sal_config().al
        assert sal is not None
        for name in ("iterations", "train_trajectories"):
            if getattr(sal, name) != getattr(self.al, name):
                raise ValueError(f"sal.al.{name} differs from al.{name}: AL and SAL are compared at equal budgets")

    def sal_config(self) -> SALConfig:
        return self.sal if self.sal.al is not None else dataclasses.replace(self.sal, al=self.al)

    def baseline_config(self) -> BaselineConfig:
        return self.baseline.resolved(self.al.iterations, self.al.train_trajectories + self.env.n_states)

    def engine(self) -> ContinuousQuadrotorEngine:
        return ContinuousQuadrotorEngine(self.env, self.features.build(self.env), gamma=self.gamma)

    @classmethod
    def quick(cls) -> ContinuousStudyConfig:
        """A small budget for a first look (``--quick``): 5 iterations of 300 training trajectories."""
        return cls(al=ALConfig(iterations=5, train_trajectories=300))


def continuous_units(config: ContinuousStudyConfig, seeds: int) -> list[Unit]:
    units: list[Unit] = []
    for method in CONTINUOUS_METHODS:
        for demo in ("none",) if method.startswith("rl") else DEMOS:
            units.extend(Unit(method, demo, s) for s in range(seeds))
    return units


def demonstration(
    config: ContinuousStudyConfig, name: str, base_seed: int, engine: ContinuousQuadrotorEngine
) -> ContinuousTrajectories:
    """The good or bad demonstration on the continuous quadrotor, one per base seed (as the tabular study's)."""
    controller = pd_controller(name, reading=config.demo.pd_reading, tie_action=config.demo.pd_tie_action)
    rng = np.random.default_rng(derive_seed(base_seed, "demonstration", name))
    return generate_continuous_demonstration(
        controller, rng, config.env, config.demo.trajectories, on=config.pd_on, engine=engine
    )


def _demonstrator(config: ContinuousStudyConfig, name: str) -> ContinuousPD | Policy:
    controller = pd_controller(name, reading=config.demo.pd_reading, tie_action=config.demo.pd_tie_action)
    return ContinuousPD(controller, config.env) if config.pd_on == "state" else controller.policy(config.env)


class _Recording(RLAlgorithm):
    """The study's RL step with every π_i kept, so that the final policies can be evaluated in metres."""

    def __init__(self, inner: RLAlgorithm):
        self.inner = inner
        self.policies: list[ExecutablePolicy] = []

    def start_run(self) -> None:
        self.inner.start_run()
        self.policies = []

    def optimal_policy(
        self,
        engine: RolloutEngine,
        reward: np.ndarray,
        rng: np.random.Generator,
        record: bool = False,
    ) -> tuple[ExecutablePolicy, RolloutBatch | None]:
        policy, batch = self.inner.optimal_policy(engine, reward, rng, record)
        self.policies.append(policy)
        return policy, batch


def _metres(engine: ContinuousQuadrotorEngine, policy: object, rng: np.random.Generator) -> tuple[float, float, float]:
    """(M in bins, M in metres, crossings) of one evaluation (one trajectory per start cell)."""
    batch = engine.execute(policy, engine.initial_states, rng)
    if batch.tracking_m is None:
        raise RuntimeError("the continuous engine's batch carries no tracking error in metres")
    return batch.performance, float(batch.tracking_m.mean()), float(batch.crossings.mean())


@dataclass(frozen=True, eq=False)
class ContinuousRun:
    """One run of a method on the continuous quadrotor (:func:`run_continuous_method`)."""

    result: ApprenticeshipResult | BaselineResult
    policy: LinearPolicy
    """The final policy: π̂, the PFP vote over π_0..π_i (eq. 4), for AL and SAL; the greedy policy of the learned
    linear Q for Q-learning."""
    members: list[ExecutablePolicy] = field(default_factory=list)
    """π_0..π_i as executed (AL and SAL): π_0 a cell table, the others greedy linear policies."""


def run_continuous_method(
    method: str,
    config: ContinuousStudyConfig,
    engine: ContinuousQuadrotorEngine,
    demo: ContinuousTrajectories | None,
    rng: np.random.Generator,
    callback: Callable[[Any], None] | None = None,
) -> ContinuousRun:
    """``rl``/``rl-restart`` (Q-learning on the handcrafted reward), ``al`` (Algorithm 1) or ``sal`` (Algorithm 2)
    with linear Q-learning as the RL step; ``callback`` sees every iteration's (or phase's) record as it ends. The
    study's units and ``salrl train --env quadrotor-continuous`` both run this."""
    if method in ("rl", "rl-restart"):
        baseline = dataclasses.replace(config.baseline_config(), restart_step_size=method == "rl-restart")
        result = run_q_learning_baseline(
            engine, engine.features, rng, baseline, callback=callback, qlearning=config.qlearning
        )
        return ContinuousRun(result, LinearPolicy.greedy(result.q, engine.features, engine.anchors))
    if method not in ("al", "sal"):
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(CONTINUOUS_METHODS)}")
    if demo is None:
        raise ValueError(f"{method} learns from a demonstration: pass one")
    rl = _Recording(QLearningRL(config.qlearning, config.al.train_trajectories, config.al.warm_start))
    run: ApprenticeshipResult  # SAL's is one too
    if method == "al":
        run = run_apprenticeship(engine, engine.features, demo, rng, config.al, callback=callback, rl=rl)
    else:
        measure = (
            TrackingWithCrashes(config.env.target_z_bin, config.env.n_v_bins)
            if config.buffer_measure != "tracking"
            else None
        )
        sal = config.sal_config()
        run = run_sal(engine, engine.features, demo, rng, sal, measure=measure, callback=callback, rl=rl)
    pi0 = Policy.from_actions(run.history[0].policy, engine.n_actions)
    members: list[ExecutablePolicy] = [pi0, *rl.policies[: len(run.history) - 1]]
    fused = pfp_vote(members, run.final.mixture)
    if not isinstance(fused, LinearPolicy):  # π_1.. are the engine's greedy linear policies
        raise TypeError(f"the vote of the continuous policies is a {type(fused).__name__}, not a LinearPolicy")
    return ContinuousRun(run, fused, members)


def run_continuous_unit(
    unit: Unit, config_dict: Mapping[str, Any], seed_sequence: np.random.SeedSequence
) -> UnitResult:
    """One (method, demo, seed) unit: its long-format rows and its final policies' evaluations in metres."""
    config = ContinuousStudyConfig.from_dict(dict(config_dict["experiment"]))
    learn_seed, metres_seed = seed_sequence.spawn(2)
    rng = np.random.default_rng(learn_seed)
    engine = config.engine()
    demo = None if unit.demo == "none" else demonstration(config, unit.demo, int(config_dict["base_seed"]), engine)
    run = run_continuous_method(unit.method, config, engine, demo, rng)
    metres_rng = np.random.default_rng(metres_seed)
    if isinstance(run.result, BaselineResult):
        rows = with_crash(run.result.to_table(unit.seed_index, method=unit.method), DEFAULT_CRASH_PENALTY)
        m = _metres(engine, run.policy, metres_rng)
        return UnitResult(rows=rows, arrays={"rl_policy": run.result.policy.actions, "metres_rl": np.array(m)})
    final = run.result.final
    members = [_metres(engine, p, metres_rng) for p in run.members]
    proj = np.asarray(final.mixture) @ np.array(members)
    return UnitResult(
        rows=with_crash(run.result.to_table(unit.demo, unit.seed_index), DEFAULT_CRASH_PENALTY),
        arrays={
            "rl_policy": final.policy,
            "pfp_policy": final.fused,
            "w": final.w,
            "mixture": final.mixture,
            "metres_rl": np.array(members[-1]),
            "metres_proj": proj,
            "metres_pfp": np.array(_metres(engine, run.policy, metres_rng)),
            "metres_pfp_distilled": np.array(_metres(engine, engine.distill(run.policy), metres_rng)),
        },
    )


def _traces(out_dir: Path, config: ContinuousStudyConfig, base_seed: int, units: list[Unit]) -> Path:
    """z(t), ż(t) from the trace start cell: the demonstrators and seed 0's final AL-PFP and SAL policies (their
    action tables at the cells' anchors; the continuous policies themselves are not stored)."""
    engine = config.engine()
    policies: dict[str, Any] = {f"demo-{name}": _demonstrator(config, name) for name in DEMOS}
    for unit in units:
        if unit.seed_index == 0 and unit.method in ("al", "sal"):
            label = "al-pfp" if unit.method == "al" else "sal"
            policies[f"{label}-{unit.demo}"] = Policy.from_actions(load_unit_arrays(out_dir, unit)["pfp_policy"], 2)
    arrays: dict[str, np.ndarray] = {}
    start = np.array([config.trace_start_state])
    for label, policy in policies.items():
        data = engine.execute(policy, start, np.random.default_rng(base_seed), record=True).trajectories
        if not isinstance(data, ContinuousTrajectories) or data.observations is None or data.final_observations is None:
            raise RuntimeError("a recorded continuous batch carries its continuous observations")
        obs, final = data.observations, data.final_observations
        z = np.r_[obs[0, :, 0], final[0, 0]]
        v = np.r_[obs[0, :, 1], final[0, 1]]
        arrays[f"{label}__t_s"] = np.arange(z.size) * config.env.dt_s
        arrays[f"{label}__z_m"], arrays[f"{label}__z_dot_m_s"] = z, v
    env = config.env
    z_c = env.z_range_m[0] + (env.target_z_bin + 0.5) * env.z_bin_width_m
    v_c = env.v_range_m_s[0] + (env.target_v_bin + 0.5) * env.v_bin_width_m_s
    arrays["target_z_band"] = np.array([z_c - env.z_bin_width_m / 2, z_c + env.z_bin_width_m / 2])
    arrays["target_z_dot_band"] = np.array([v_c - env.v_bin_width_m_s / 2, v_c + env.v_bin_width_m_s / 2])
    arrays["start_state"] = np.array(config.trace_start_state)
    return atomic_write_npz(out_dir / "traces.npz", arrays)


def demonstration_summary(config: ContinuousStudyConfig, base_seed: int) -> dict[str, dict[str, float | str]]:
    """Each demonstrator by the evaluation protocol (bins and metres) and over its own trajectories."""
    engine = config.engine()
    out: dict[str, dict[str, float | str]] = {}
    for name in DEMOS:
        rng = np.random.default_rng(derive_seed(base_seed, "demonstration-evaluation", name))
        m_bins, m_metres, crossings = _metres(engine, _demonstrator(config, name), rng)
        demo = demonstration(config, name, base_seed, engine)
        controller = pd_controller(name, config.demo.pd_reading, config.demo.pd_tie_action)
        out[name] = {
            "performance": m_bins,
            "performance_crash": m_bins + DEFAULT_CRASH_PENALTY * crossings,  # as the rows' (with_crash)
            "performance_m": m_metres,
            "crossings": crossings,
            "demonstration_performance": float(engine.measure_fn(demo).mean()),
            "controller": controller.name,
            "k_p": controller.k_p,
            "k_d": controller.k_d,
            "pd_on": config.pd_on,
        }
    return out


def _final_metres(out_dir: Path, units: list[Unit]) -> dict[str, dict[str, list[float]]]:
    """Per reported method and demo, the seeds' final (M bins, M metres, crossings)."""
    names = {"rl": {"rl": "metres_rl"}, "rl-restart": {"rl-restart": "metres_rl"},
             "al": {"al-rl": "metres_rl", "al-proj": "metres_proj", "al-pfp": "metres_pfp",
                    "al-pfp-distilled": "metres_pfp_distilled"},
             "sal": {"sal-rl": "metres_rl", "sal-proj": "metres_proj", "sal": "metres_pfp",
                     "sal-distilled": "metres_pfp_distilled"}}  # fmt: skip
    out: dict[str, dict[str, list[float]]] = {}
    for unit in units:
        arrays = load_unit_arrays(out_dir, unit)
        for method, key in names[unit.method].items():
            cell = out.setdefault(f"{method}|{unit.demo}", {"bins": [], "metres": [], "crossings": []})
            bins, metres, crossings = (float(x) for x in arrays[key])
            cell["bins"].append(bins)
            cell["metres"].append(metres)
            cell["crossings"].append(crossings)
    return out


def _previous_unit_seconds(out_dir: Path, keys: set[str]) -> dict[str, float]:
    path = Path(out_dir) / "manifest.json"
    if not path.is_file():
        return {}
    try:
        previous = json.loads(path.read_text(encoding="utf-8")).get("timings", {}).get("unit_seconds", {})
    except (OSError, ValueError):
        return {}
    return {k: float(v) for k, v in previous.items() if k in keys}


def run_continuous_study(
    out_dir: Path, config: ContinuousStudyConfig, seeds: int, *, base_seed: int = 0, **runner: Any
) -> tuple[RunSummary, dict[str, Any]]:
    """Run every unit (resumably), then write ``manifest.json`` (demonstrators, final M in metres, timings) and
    ``traces.npz``."""
    started = time.perf_counter()
    units = continuous_units(config, seeds)
    run_config = {"experiment": config.to_dict(), "base_seed": base_seed}
    summary = run_units(units, run_continuous_unit, run_config, out_dir, base_seed=base_seed, **runner)
    traces_path = _traces(out_dir, config, base_seed, units)
    engine = config.engine()
    # A resumed run keeps the seconds of the units an earlier call computed.
    unit_seconds = dict(_previous_unit_seconds(out_dir, {u.key for u in units}))
    unit_seconds.update(summary.seconds_per_unit)
    manifest = {
        "study": "continuous",
        "config": config.to_dict(),
        "base_seed": base_seed,
        "seeds": seeds,
        "iterations": config.al.iterations,
        "units": [u.key for u in units],
        "features": repr(engine.features),
        "feature_dim": engine.features.dim,
        "demonstrations": demonstration_summary(config, base_seed),
        "unavoidable_initial_states": int(unavoidable_initial_states(config.env).n_doomed),
        "final_metres": _final_metres(out_dir, units),
        "provenance": provenance(),
        "versions": versions(),
        "timings": {
            "units_run": summary.units_run,
            "units_skipped": summary.units_skipped,
            "unit_seconds": unit_seconds,
            "total_seconds": time.perf_counter() - started,
            "workers": runner.get("workers", 1),
            "backend": runner.get("backend", "local"),
        },
        "files": {"results": "results.parquet", "traces": traces_path.name},
    }
    atomic_write_bytes(out_dir / "manifest.json", json.dumps(manifest, indent=2, sort_keys=True).encode())
    return summary, manifest

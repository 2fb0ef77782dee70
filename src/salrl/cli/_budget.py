"""Up-front estimates of the memory and the work a command would need, so that a size that cannot fit is
refused, with the estimate, before anything runs (``--max-memory`` / ``--max-steps`` raise the limits).

The estimates count the arrays that grow with the settings (trajectory batches, demonstrations, Q-tables,
feature expectations and policies kept per iteration, the corridor's transition model and LP), not Python's
fixed overhead; they are meant to be within a small factor, which is all a refusal needs. Work is counted in
environment steps (one state-action pair simulated).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Budget",
    "available_memory",
    "check_budget",
    "continuous_budget",
    "corridor_budget",
    "demo_budget",
    "format_bytes",
    "parse_size",
    "quadrotor_budget",
]

MAX_STEPS = 10**12
"""Default refusal threshold of the work estimate: 10¹² environment steps (days at the kernel's speed)."""
_STEP_BYTES = 8 * 4
"""Per recorded step: state, action, reward and observation, 8 bytes each."""
_PROCESS = 150 * 1024**2
"""A worker process of the local pool: an interpreter with numpy, numba and the compiled kernels."""
_UNIT_OVERHEAD = 2048
"""Per unit of work held by the runner (its key, seed, bookkeeping)."""
_SIZE = re.compile(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(i?[bB])?\s*")


@dataclass(frozen=True)
class Budget:
    """Estimated peak memory (bytes) and work (environment steps) of a command."""

    memory: int
    steps: int
    what: str

    def describe(self) -> str:
        if self.memory <= 0:  # only the work was estimated
            return f"{self.what} needs about {self.steps:.2g} environment steps"
        return f"{self.what} needs about {format_bytes(self.memory)} of memory and {self.steps:.2g} environment steps"


def format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def parse_size(text: str, option: str = "--max-memory") -> int:
    """``"8G"``, ``"512MiB"``, ``"2e9"`` → bytes; ``ValueError`` naming the option otherwise."""
    match = _SIZE.fullmatch(text)
    if not match:
        raise ValueError(f"{option}: expected a size such as 4G, 512M or 2e9 (bytes), got {text!r}")
    factor = 1024 ** " KMGT".index(match.group(2).upper() or " ")
    value = float(match.group(1)) * factor
    if not 1 <= value <= 2**60:
        raise ValueError(f"{option}: {text!r} is out of range")
    return int(value)


def available_memory() -> int:
    """Memory this machine can give a new process now (MemAvailable), else its physical memory."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 8 * 1024**3


def check_budget(budget: Budget, max_memory: int | None, max_steps: int | None, options: bool = True) -> None:
    """Refuse (``ValueError`` with the estimate) what would not fit the memory limit or the work limit; ``options``:
    the command has ``--max-memory`` and ``--max-steps`` (the message then names them)."""
    limit = max_memory if max_memory is not None else available_memory()
    if budget.memory > limit:
        source = "--max-memory" if max_memory is not None else "the memory available on this machine"
        raise ValueError(
            f"{budget.describe()}, more than {source} ({format_bytes(limit)}); lower the sizes"
            + (", or pass --max-memory to raise the limit" if options else "")
        )
    steps_limit = max_steps if max_steps is not None else MAX_STEPS
    if budget.steps > steps_limit:
        raise ValueError(
            f"{budget.describe()}, more than the limit of {steps_limit:.2g} steps; lower the budget"
            + (", or pass --max-steps to raise the limit" if options else "")
        )


def _trajectories(n: int, horizon: int) -> int:
    return n * horizon * _STEP_BYTES


def quadrotor_budget(config: Any, units: int, workers: int, what: str = "this run") -> Budget:
    """A quadrotor run (``salrl reproduce quadrotor`` or ``salrl train``): ``units`` units, ``workers`` at once."""
    n_states = config.env.n_z_bins * config.env.n_v_bins
    dim = n_states * 2
    per_iteration = 8 * (2 * dim + 3 * n_states)  # μ_i, the feature weights, π_i, π̂_i and the vote
    return _study_budget(config, units, workers, what, _STEP_BYTES, per_iteration, 8 * dim)


def continuous_budget(config: Any, units: int, workers: int, what: str = "this run") -> Budget:
    """A continuous-quadrotor run (``salrl reproduce continuous`` or ``salrl train --env quadrotor-continuous``):
    as :func:`quadrotor_budget`, with float observations in every recorded step and the feature tables (θ, μ, w,
    the reward) sized by the state features; every π_i's θ is kept for the PFP vote."""
    env, features = config.env, config.features
    n_cells = env.n_z_bins * env.n_v_bins
    if features.kind == "rbf":
        n_basis = features.rbf_centres[0] * features.rbf_centres[1]
    else:  # a shifted tiling has one tile more along each axis
        n_z, n_v = features.tile_grid or (env.n_z_bins, env.n_v_bins)
        n_basis = features.tilings * (n_z + 1) * (n_v + 1)
    dim = 2 * n_basis
    per_iteration = 8 * (4 * dim + 2 * 2 * n_cells + 3 * n_cells)  # θ_i, μ_i, w_i, R; π_i's cell biases; π_i, π̂_i
    return _study_budget(config, units, workers, what, _STEP_BYTES + 16, per_iteration, 8 * 3 * dim)


def _study_budget(
    config: Any, units: int, workers: int, what: str, step_bytes: int, per_iteration: int, fixed: int
) -> Budget:
    """Memory and steps of ``units`` AL/SAL/RL units on the quadrotor's cells, ``workers`` at once: the parent
    holds the demonstrations and each unit's records, a unit its demonstration, its largest batch of recorded
    trajectories (``step_bytes`` a step), ``per_iteration`` bytes kept per iteration and ``fixed`` more."""
    env, al, sal = config.env, config.al, config.sal_config()
    n_cells, horizon, iterations = env.n_z_bins * env.n_v_bins, env.horizon, al.iterations
    demo = config.demo.trajectories * horizon * step_bytes
    batch = (al.train_trajectories + n_cells * (1 + sal.buffer_size)) * horizon * step_bytes
    unit = 2 * demo + batch + (iterations + 1) * per_iteration + fixed
    parent = 2 * demo + units * (_UNIT_OVERHEAD + (iterations + 1) * 256)
    concurrent = min(max(workers, 1), units)
    memory = parent + concurrent * (unit + (_PROCESS if workers > 1 else 0))
    rl_phase = config.baseline_config().trajectories_per_phase or (al.train_trajectories + n_cells)
    per_unit_steps = (iterations + 1) * max(al.train_trajectories + n_cells, rl_phase) * horizon
    steps = units * per_unit_steps + 2 * config.demo.trajectories * horizon
    return Budget(int(memory), int(steps), what)


def corridor_budget(config: Any, workers: int, what: str = "the corridor study") -> Budget:
    """The corridor study: per unit a Q-learning run or an AL/LP-IRL run on the exact model."""
    env = config.env
    n_states, n_actions = 2 * env.n_blocks, 4
    model = 8 * n_states * n_actions * n_states  # P[s, a, s'] (exact model, Monte Carlo estimate)
    lp_rows = 2 * n_states * (n_actions - 1) + 2 * n_states
    lp = 8 * lp_rows * 3 * n_states + 8 * n_states * n_actions * n_states + 8 * n_states * n_states  # A_ub, D, inv
    runs = config.n_runs * len(config.settings) + config.n_runs + 1 + config.compare_runs
    episodes = config.n_episodes * env.max_steps
    unit = model + lp + 8 * config.n_episodes * 4 + _trajectories(config.al.train_trajectories, env.max_steps)
    concurrent = min(max(workers, 1), runs)
    memory = concurrent * (unit + (_PROCESS if workers > 1 else 0)) + runs * (_UNIT_OVERHEAD + 16 * config.n_episodes)
    memory += 8 * config.n_bootstrap * config.n_runs * config.n_episodes  # the report's bootstrap
    al_steps = config.al.iterations * config.al.train_trajectories * env.max_steps
    mc_steps = n_states * n_actions * config.irl.mc_samples
    steps = runs * episodes + (config.n_runs + config.compare_runs) * al_steps + mc_steps
    return Budget(int(memory), int(steps), what)


def demo_budget(n_trajectories: int, horizon: int, n_states: int, float_observations: bool = False) -> Budget:
    """``salrl demo generate``: the trajectories, written once (with ``float_observations``, their (z, ż) too)."""
    memory = 2 * _trajectories(n_trajectories, horizon) * (2 if float_observations else 1) + 64 * n_states
    return Budget(int(memory), int(n_trajectories) * int(horizon), f"{n_trajectories} trajectories × {horizon} steps")

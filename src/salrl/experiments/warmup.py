"""Tiny units of the default studies, run to make numba load (or, on the first run after installing, compile) the
kernels that the real units call, for the argument types they pass: what the workers' image does before it forks
a worker (:mod:`salrl._worker_image`).

Nothing they compute is kept; their budgets are the smallest that run every code path of a unit (one iteration,
a few trajectories), and they draw from a generator of their own, never from a run's stream.

``python -m salrl.experiments.warmup corridor PARENT_PID`` compiles the corridor's kernels in a process of its
own, which ends with its parent: the image starts it when those kernels are not in numba's cache yet, so that
they compile while the image compiles the quadrotor's, each on its own core, instead of one after the other.
"""

from __future__ import annotations

import contextlib
import sys
import warnings
from typing import Any

import numpy as np

from salrl.demos.pd import pd_controller
from salrl.demos.unavoidable import unavoidable_initial_states
from salrl.envs.quadrotor.config import PhysicsWarning
from salrl.envs.quadrotor.traces import time_trace
from salrl.experiments.corridor import DEMO, CorridorStudyConfig, run_corridor_unit
from salrl.experiments.quadrotor import QuadrotorExperimentConfig, run_quadrotor_unit
from salrl.experiments.runner import Unit
from salrl.settings import apply_overrides

__all__ = ["corridor_kernels_cached", "warm_corridor", "warm_quadrotor"]


def warm_quadrotor() -> None:
    """One tiny AL, SAL and Q-learning-baseline unit of the quadrotor study, one time trace and a coarse
    reading of the unavoidable states."""
    config = apply_overrides(
        QuadrotorExperimentConfig(),
        ["al.iterations=1", "al.train_trajectories=2", "demo.trajectories=231", "baseline.trajectories_per_phase=2"],
    )
    payload = {"experiment": config.to_dict(), "base_seed": 0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        for method, demo in (("al", "bad"), ("sal", "bad"), ("rl", "none")):
            run_quadrotor_unit(Unit(method, demo, 0), payload, np.random.SeedSequence(0))
        # What the study does after its units, on the same workers: the traces and the unavoidable states.
        policy = pd_controller("bad", config.demo.pd_reading, config.demo.pd_tie_action).policy(config.env)
        time_trace(policy, config.trace_start_state, np.random.default_rng(0), config.env)
        unavoidable_initial_states(config.env, horizon=2, grid=1)


def warm_corridor() -> None:
    """One tiny unit of each kind of the corridor study."""
    tiny = ["n_runs=1", "n_episodes=2", "smooth_window=1", "al.iterations=1", "compare_runs=1"]
    payload = {"study": apply_overrides(CorridorStudyConfig(), tiny).to_dict()}
    for method in ("q-learning-1", "al", "irl", "al-compare"):
        run_corridor_unit(Unit(method, DEMO, 0), payload, np.random.SeedSequence(0))


def corridor_kernels_cached() -> bool:
    """Whether numba's cache holds the corridor's kernels for this source (True when it cannot tell: the caller
    then does not compile them aside, and loses nothing but time)."""
    from salrl.kernels import tabular  # noqa: PLC0415

    kernels: tuple[Any, ...] = (tabular.learn, tabular.execute)
    try:
        return all(bool(kernel._cache._cache_file._load_index()) for kernel in kernels)
    except Exception:  # noqa: BLE001  (numba's cache layout is its own; see the docstring)
        return True


def _end_with(parent: int) -> None:
    """End this process when ``parent`` ends (Linux): a run interrupted while this compiles does not leave it
    behind. Checked once more after asking, for a parent gone in between."""
    import ctypes  # noqa: PLC0415
    import os  # noqa: PLC0415
    import signal  # noqa: PLC0415

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        sys.exit(0)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "corridor" or not sys.argv[2].isdigit():
        sys.exit("usage: python -m salrl.experiments.warmup corridor PARENT_PID")
    _end_with(int(sys.argv[2]))
    warm_corridor()

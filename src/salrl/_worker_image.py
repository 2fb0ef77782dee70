"""The image every local worker starts from: imported once by the fork server (:mod:`salrl.processes`), never by
a worker itself and never by ``import salrl``.

On Linux a pool's workers are forked from one server process that imports this module first. Whatever it leaves
loaded, every worker has at no cost of its own: the modules a unit needs (numba and the default studies'
unit functions) and the compiled kernels of the thesis's studies, loaded from
numba's cache (compiled into it on the first run after installing) by one tiny unit of each kind. A worker's
start-up then drops from about 1.4 s of imports and cache loading to a fork. The server holds the image
(about 130 MiB) while it lives; the workers share its compiled code, but copy the pages of the Python objects
they touch, so each still holds about half of what a spawned worker does.

The tiny units compute nothing that is kept: they only make numba load the kernels for the argument types the
real units pass. Their budgets are the smallest that run every code path of a unit (one iteration, a few
trajectories); what they draw from is a generator of their own, not any run's stream. If one fails (it never
should), the server carries on and a worker loads what it needs itself, as a spawned worker does.
"""

from __future__ import annotations

import signal

# Ctrl-C reaches the whole process group; the parent alone handles it (it stops the workers and says what was
# kept). The server ignores it from here on, and every worker it forks inherits that, from its first instruction.
signal.signal(signal.SIGINT, signal.SIG_IGN)

import warnings  # noqa: E402

import numpy as np  # noqa: E402

import salrl.experiments.corridor  # noqa: E402, F401  (the default studies' unit functions; a unit of
import salrl.experiments.quadrotor  # noqa: E402, F401  another study imports its own module when it arrives)
import salrl.experiments.runner  # noqa: E402, F401


def _load_kernels() -> None:
    """Run one tiny unit of each kind of the quadrotor and corridor studies (the default ``salrl reproduce``)."""
    from salrl.envs.quadrotor.config import PhysicsWarning  # noqa: PLC0415
    from salrl.experiments.corridor import DEMO, CorridorStudyConfig, run_corridor_unit  # noqa: PLC0415
    from salrl.experiments.quadrotor import QuadrotorExperimentConfig, run_quadrotor_unit  # noqa: PLC0415
    from salrl.experiments.runner import Unit  # noqa: PLC0415
    from salrl.settings import apply_overrides  # noqa: PLC0415

    seed = np.random.SeedSequence(0)
    quadrotor = apply_overrides(
        QuadrotorExperimentConfig(),
        ["al.iterations=1", "al.train_trajectories=2", "demo.trajectories=231", "baseline.trajectories_per_phase=2"],
    )
    config = {"experiment": quadrotor.to_dict(), "base_seed": 0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicsWarning)
        for method, demo in (("al", "bad"), ("sal", "bad"), ("rl", "none")):
            run_quadrotor_unit(Unit(method, demo, 0), config, seed)
    tiny = ["n_runs=1", "n_episodes=2", "smooth_window=1", "al.iterations=1", "compare_runs=1"]
    corridor = apply_overrides(CorridorStudyConfig(), tiny)
    for method in ("q-learning-1", "al", "irl", "al-compare"):
        run_corridor_unit(Unit(method, DEMO, 0), {"study": corridor.to_dict()}, seed)


try:
    _load_kernels()
except Exception:  # noqa: BLE001  (the workers then load their kernels themselves; see the module's docstring)
    pass

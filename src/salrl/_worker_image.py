"""The image every local worker starts from: imported once by the fork server (:mod:`salrl.processes`), never by
a worker itself and never by ``import salrl``.

On Linux a pool's workers are forked from one server process that imports this module first. Whatever it leaves
loaded, every worker has at no cost of its own: the modules a unit needs (numba and the default studies'
unit functions) and the compiled kernels of the studies the run asked for (``salrl reproduce`` asks for the
ones it runs, of the quadrotor and the corridor; :func:`salrl.processes.start_worker_image`), loaded from
numba's cache (compiled into it on the first run after installing) by one tiny unit of each kind. A worker's
start-up then drops from about 1.4 s of imports and cache loading to a fork. The server holds the image
(about 130 MiB) while it lives; the workers share its compiled code, but copy the pages of the Python objects
they touch, so each still holds about half of what a spawned worker does.

The tiny units (:mod:`salrl.experiments.warmup`) compute nothing that is kept: they only make numba load the
kernels for the argument types the real units pass. If one fails (it never should), the server carries on and a
worker loads what it needs itself, as a spawned worker does. The child that compiles the corridor's kernels on
a first run ends itself if the server ends (:mod:`salrl.experiments.warmup`).
"""

from __future__ import annotations

import signal

# Ctrl-C reaches the whole process group; the parent alone handles it (it stops the workers and says what was
# kept). The server ignores it from here on, and every worker it forks inherits that, from its first instruction.
signal.signal(signal.SIGINT, signal.SIG_IGN)

import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import salrl.experiments.corridor  # noqa: E402, F401  (the default studies' unit functions; a unit of
import salrl.experiments.quadrotor  # noqa: E402, F401  another study imports its own module when it arrives)
import salrl.experiments.runner  # noqa: E402, F401
from salrl.experiments import warmup  # noqa: E402
from salrl.processes import WARM_VARIABLE  # noqa: E402


def _load_kernels(studies: set[str]) -> None:
    """Load the compiled kernels of ``studies`` (of the quadrotor and the corridor; others are not warmed). On the
    first run after installing, the corridor's compile in a child process while this one compiles the
    quadrotor's."""
    aside = None
    if {"quadrotor", "corridor"} <= studies and not warmup.corridor_kernels_cached():
        command = [sys.executable, "-m", "salrl.experiments.warmup", "corridor", str(os.getpid())]
        aside = subprocess.Popen(command, stdin=subprocess.DEVNULL)
    try:
        if studies & {"quadrotor", "robustness"}:  # the robustness study runs the quadrotor's units
            warmup.warm_quadrotor()
    finally:
        if aside is not None:
            aside.wait()
    if "corridor" in studies:
        warmup.warm_corridor()  # from the cache the child has just filled


try:
    _load_kernels(set(filter(None, os.environ.get(WARM_VARIABLE, "").split(","))))
except Exception:  # noqa: BLE001  (the workers then load their kernels themselves; see the module's docstring)
    pass

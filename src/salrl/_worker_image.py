"""The image every local worker starts from: imported once by the fork server (:mod:`salrl.processes`), never by
a worker itself and never by ``import salrl``.

On Linux a pool's workers are forked from one server process that imports this module first. Whatever it leaves
loaded, every worker has at no cost of its own: the modules a unit needs (numba and the default studies'
unit functions) and the compiled kernels of the thesis's studies, loaded from
numba's cache (compiled into it on the first run after installing) by one tiny unit of each kind. A worker's
start-up then drops from about 1.4 s of imports and cache loading to a fork. The server holds the image
(about 130 MiB) while it lives; the workers share its compiled code, but copy the pages of the Python objects
they touch, so each still holds about half of what a spawned worker does.

The tiny units (:mod:`salrl.experiments.warmup`) compute nothing that is kept: they only make numba load the
kernels for the argument types the real units pass. If one fails (it never should), the server carries on and a
worker loads what it needs itself, as a spawned worker does. The fork server runs no thread, so the one child it
starts for the first run's compile (``preexec_fn``) is safe to start.
"""

from __future__ import annotations

import signal

# Ctrl-C reaches the whole process group; the parent alone handles it (it stops the workers and says what was
# kept). The server ignores it from here on, and every worker it forks inherits that, from its first instruction.
signal.signal(signal.SIGINT, signal.SIG_IGN)

import subprocess  # noqa: E402
import sys  # noqa: E402

import salrl.experiments.corridor  # noqa: E402, F401  (the default studies' unit functions; a unit of
import salrl.experiments.quadrotor  # noqa: E402, F401  another study imports its own module when it arrives)
import salrl.experiments.runner  # noqa: E402, F401
from salrl.experiments import warmup  # noqa: E402


def _die_with_the_server() -> None:
    """In the compiling child, before it runs: end it if the server ends (a parent stopped by Ctrl-C)."""
    import ctypes  # noqa: PLC0415

    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _load_kernels() -> None:
    """Load the kernels of the quadrotor and corridor studies (the default ``salrl reproduce``). On the first run
    after installing, the corridor's compile in a child process while this one compiles the quadrotor's."""
    aside = None
    if not warmup.corridor_kernels_cached():
        command = [sys.executable, "-m", "salrl.experiments.warmup", "corridor"]
        aside = subprocess.Popen(command, stdin=subprocess.DEVNULL, preexec_fn=_die_with_the_server)  # noqa: PLW1509
    try:
        warmup.warm_quadrotor()
    finally:
        if aside is not None:
            aside.wait()
    warmup.warm_corridor()  # from the cache the child has just filled


try:
    _load_kernels()
except Exception:  # noqa: BLE001  (the workers then load their kernels themselves; see the module's docstring)
    pass

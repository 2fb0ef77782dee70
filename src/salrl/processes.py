"""Worker processes that behave under Ctrl-C: what the study runner and the report's figure helper share.

A ``salrl`` command handles Ctrl-C in its parent process alone: it stops its workers and says in one line what
was kept. Three things make that hold wherever the Ctrl-C lands:

- :func:`spawn_pool` starts workers that never inherit the parent's state (its threads' locks in whatever
  state they were in): on Linux each is forked from a fork server, a process started for the purpose with
  SIGINT blocked, which has imported :mod:`salrl._worker_image` (the modules and the compiled kernels a worker
  needs) and ignores SIGINT; elsewhere each is a fresh ``spawn`` interpreter that ignores SIGINT from its
  initializer on. A pool waits for the fork server's image with Ctrl-C free, before it starts its workers;
- :func:`interrupts_deferred` holds a Ctrl-C that lands while a pool is starting its workers until they are
  all registered with the pool, so that :func:`stop_pool` reaches every one of them (interrupted half-way
  through handing a new worker its start-up data, the parent would leave that worker to die of an EOFError);
- :func:`stop_pool` terminates the workers at once rather than let them compute after the parent has gone.
"""

from __future__ import annotations

import atexit
import multiprocessing
import multiprocessing.context
import os
import signal
import sys
import threading
import weakref
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, suppress

__all__ = [
    "ignore_interrupts",
    "interrupts_deferred",
    "spawn_pool",
    "start_worker_image",
    "stop_pool",
    "stop_worker_image",
]

WORKER_IMAGE = "salrl._worker_image"
"""The module the fork server imports before it forks a worker (Linux)."""


@contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Run the block with Ctrl-C held back, then act on one that arrived meanwhile as the handler in place before
    the block would have (Python's default raises KeyboardInterrupt; an ignored SIGINT stays ignored).

    Only the main thread may set a signal handler (and Python runs them there anyway); elsewhere the block runs
    as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught and callable(previous):
        previous(signal.SIGINT, None)
    elif caught and previous == signal.SIG_DFL:
        raise KeyboardInterrupt


def ignore_interrupts() -> None:
    """A worker's initializer: Ctrl-C reaches the whole process group, and the parent alone handles it (it stops
    the workers), so a worker never prints a KeyboardInterrupt traceback of its own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _context(image: bool = True) -> multiprocessing.context.BaseContext:
    """The start method of a pool: ``forkserver`` on Linux (``image``), ``spawn`` elsewhere or without ``image``.

    A fork server is a process started (with ``spawn``) for one purpose: to fork workers. It has none of this
    process's threads (rich's refresh thread, Arrow's thread pools), so a worker never inherits a lock that one
    of them held: that is why it is safe where forking this process is not. (Its own import of pyarrow starts
    one allocator thread, jemalloc's, which is fork-aware.) Its image is :data:`WORKER_IMAGE`, imported once,
    so that a worker costs a fork instead of an interpreter start, about 0.9 s of imports and 0.6 s of numba
    cache loading each. macOS and Windows keep ``spawn``: macOS's system libraries are not fork-safe, and
    Windows cannot fork.
    """
    if not (image and sys.platform.startswith("linux")):
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    if _server_pid() is None:  # the preload only counts before the server starts
        context.set_forkserver_preload([WORKER_IMAGE])
    return context


def _server_pid() -> int | None:
    """The running fork server's pid (None: not started, or stopped)."""
    from multiprocessing import forkserver  # noqa: PLC0415

    return getattr(forkserver._forkserver, "_forkserver_pid", None)


def uses_worker_image() -> bool:
    """Whether this platform's workers are forked from the fork server's image (Linux) rather than spawned."""
    return _context().get_start_method() == "forkserver"


WARM_VARIABLE = "SALRL_WORKER_IMAGE_WARM"
"""The environment variable through which :func:`start_worker_image` tells the image which studies' kernels to
load (comma-separated; :mod:`salrl._worker_image`)."""

_IMAGE_POOLS: weakref.WeakSet[ProcessPoolExecutor] = weakref.WeakSet()
"""Every pool whose workers were forked from the current fork server (see :func:`stop_worker_image`)."""


def start_worker_image(warm: Sequence[str] = ()) -> None:
    """Start the fork server now, if it is not running, so that it imports :data:`WORKER_IMAGE` while this process
    gets on with its own work; ``warm`` names the studies whose compiled kernels it loads too (``salrl
    reproduce`` passes the studies it runs; none by default). Returns at once. Nothing happens off Linux.

    The server is started with SIGINT blocked, and keeps it so: until its image has set Ctrl-C aside, a Ctrl-C
    would kill it with a traceback of its own, and a pool waiting for it would fail with an ``EOFError``
    instead of stopping. This process's own Ctrl-C is held for the few milliseconds of the start only.
    """
    if not uses_worker_image():
        return
    from multiprocessing import forkserver  # noqa: PLC0415

    if _server_pid() is None:
        previous_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        previous_warm = os.environ.get(WARM_VARIABLE)
        os.environ[WARM_VARIABLE] = ",".join(warm)  # the server's environment is this one, as it starts
        try:
            forkserver.ensure_running()
        finally:
            if previous_warm is None:
                os.environ.pop(WARM_VARIABLE, None)
            else:
                os.environ[WARM_VARIABLE] = previous_warm
            signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)
    atexit.unregister(stop_worker_image)  # registered once, however often this is called
    atexit.register(stop_worker_image)


def _probe() -> None:
    """What the probe of :func:`_await_image` runs: nothing."""


def _await_image(context: multiprocessing.context.BaseContext) -> None:
    """Wait until the fork server has imported its image, with Ctrl-C free to end the wait. A pool starts its
    workers with Ctrl-C held back (:func:`interrupts_deferred`) and a forked worker's start waits for the image,
    so without this a Ctrl-C during the image's import (seconds; the whole compile on a first run) would wait
    for it. Interrupted, the probe is forked later (or never, if the server ends first) and does nothing."""
    probe = context.Process(target=_probe)  # type: ignore[attr-defined]
    probe.start()
    probe.join()


def stop_worker_image() -> None:
    """End the fork server now, once no more workers are needed: its image (about 130 MiB) is then no longer held
    for workers that will not come. Does nothing while a worker forked from it lives: a pool reads a forked
    worker's end through the server, so it would take the server's end for the worker's and break. A later pool
    starts a new server. Also called at exit: on its own the server ends once this process has gone, but only
    after it has finished importing its image."""
    from multiprocessing import forkserver  # noqa: PLC0415

    pid = _server_pid()
    if pid is None:
        return
    for pool in list(_IMAGE_POOLS):
        if any(process.is_alive() for process in (getattr(pool, "_processes", None) or {}).values()):
            return
    with suppress(OSError):
        os.kill(pid, signal.SIGTERM)
    with suppress(OSError):
        forkserver._forkserver._stop()  # type: ignore[attr-defined]  # reaps it, forgets it: the next pool starts anew
    _IMAGE_POOLS.clear()


def _start_worker(environ: Mapping[str, str], initializer: Callable[[], None]) -> None:
    """A worker's first call: the parent's ``os.environ`` as it is now (a forked worker would otherwise have the
    fork server's, from when it started; multiprocessing already passes the working directory), then
    ``initializer``. What a library read from the environment when the server imported it (numba's
    ``NUMBA_*`` settings) stays as it was then."""
    if os.environ != environ:
        os.environ.clear()
        os.environ.update(environ)
    initializer()


def spawn_pool(
    max_workers: int, initializer: Callable[[], None] = ignore_interrupts, *, image: bool = True
) -> ProcessPoolExecutor:
    """A process pool of workers that inherit nothing from this process's threads (:func:`_context`): forked
    from the fork server on Linux, spawned elsewhere or with ``image=False``. Either way a worker runs in this
    process's current working directory and ``os.environ``, then calls ``initializer``. On Linux this waits,
    Ctrl-C free, until the fork server has its image (:func:`_await_image`), starting it if need be.

    ``image=False`` is for a pool that does not compute units (the report's figure helper): its workers need
    matplotlib, not the kernels, and a spawned one lets the fork server (and its image's memory) go once the
    units are done (:func:`stop_worker_image`).

    ``initializer`` (default :func:`ignore_interrupts`) must make the worker ignore SIGINT. A forked worker
    ignores it from its start (its image does); a spawned one only from its initializer on: a parent that
    ignored SIGINT while starting them (so that they would inherit SIG_IGN) could lose a Ctrl-C meant for
    itself, delivered to one of its other threads at that moment. A Ctrl-C that reaches the process group while
    a spawned worker is still importing may therefore print that worker's KeyboardInterrupt traceback; the
    parent still stops every worker and says what was kept.
    """
    context = _context(image)
    forked = context.get_start_method() == "forkserver"
    if forked:
        start_worker_image()
        _await_image(context)
    pool = ProcessPoolExecutor(
        max_workers=max_workers,
        mp_context=context,
        initializer=_start_worker,
        initargs=(dict(os.environ), initializer),
    )
    if forked:
        _IMAGE_POOLS.add(pool)
    return pool


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and terminate the workers now (for an interrupt or a failure)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with suppress(Exception):
            process.terminate()
    for process in processes:
        with suppress(Exception):
            process.join(timeout=5)

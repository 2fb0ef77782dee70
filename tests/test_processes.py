"""Worker pools: the fork server's image, what a forked worker inherits, and the work mapped onto warm workers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from salrl.experiments.runner import map_on_workers, warm_workers
from salrl.processes import WORKER_IMAGE, spawn_pool, start_worker_image, stop_worker_image

LINUX = sys.platform.startswith("linux")


def _worker_view(name: str) -> tuple[str | None, str, bool, int]:
    """What a worker sees: an environment variable, its working directory, whether it ignores Ctrl-C, its pid."""
    return os.environ.get(name), os.getcwd(), signal.getsignal(signal.SIGINT) == signal.SIG_IGN, os.getpid()


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


def test_the_worker_image_loads_its_kernels_without_error():
    # The server swallows an error of the image's tiny units (a worker then loads its kernels itself), so a
    # renamed setting or a changed unit signature would only show as slower workers: check it directly, in a
    # process of its own (the image ignores Ctrl-C for the whole process that imports it).
    code = f"import {WORKER_IMAGE} as image; image._load_kernels({{'quadrotor', 'corridor'}}); print('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def _leave_ctrl_c_alone() -> None:
    """An initializer that does not touch SIGINT (the default one makes the worker ignore it)."""


@pytest.mark.skipif(not LINUX, reason="workers are forked from the fork server on Linux only")
def test_a_forked_worker_has_the_parents_environment_and_folder_of_now_and_ignores_ctrl_c(tmp_path, monkeypatch):
    start_worker_image()  # the server's own environment and folder are those of this moment
    monkeypatch.setenv("SALRL_TEST_VARIABLE", "set after the server started")
    monkeypatch.chdir(tmp_path)
    pool = spawn_pool(1, initializer=_leave_ctrl_c_alone)  # Ctrl-C ignored by the image itself, from the fork
    try:
        variable, cwd, ignores, _ = pool.submit(_worker_view, "SALRL_TEST_VARIABLE").result(timeout=120)
    finally:
        pool.shutdown(wait=True)
    assert pool._mp_context.get_start_method() == "forkserver"  # type: ignore[attr-defined]
    assert variable == "set after the server started"
    assert os.path.samefile(cwd, tmp_path)
    assert ignores


@pytest.mark.skipif(not LINUX, reason="the fork server exists on Linux only")
def test_a_stopped_image_is_started_again_by_the_next_pool():
    from multiprocessing import forkserver  # noqa: PLC0415

    pool = spawn_pool(1)
    assert pool.submit(_square, 6).result(timeout=120) == 36
    server = forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]
    stop_worker_image()  # its worker still lives: the server must stay, or the pool would break
    assert forkserver._forkserver._forkserver_pid == server  # type: ignore[attr-defined]
    assert pool.submit(_square, 5).result(timeout=120) == 25
    pool.shutdown(wait=True)
    stop_worker_image()
    assert forkserver._forkserver._forkserver_pid is None  # type: ignore[attr-defined]
    with pytest.raises(ChildProcessError):
        os.waitpid(server, os.WNOHANG)  # reaped: no zombie left behind
    pool = spawn_pool(1)
    try:
        assert pool.submit(_square, 7).result(timeout=120) == 49
        assert forkserver._forkserver._forkserver_pid not in (None, server)  # type: ignore[attr-defined]
    finally:
        pool.shutdown(wait=True)


def test_a_pool_without_the_image_spawns_its_workers():
    pool = spawn_pool(1, image=False)
    try:
        assert pool.submit(_square, 3).result(timeout=120) == 9
    finally:
        pool.shutdown(wait=True)
    assert pool._mp_context.get_start_method() == "spawn"  # type: ignore[attr-defined]


def test_map_on_workers_runs_in_this_process_outside_a_warm_block():
    assert map_on_workers(_worker_view, ["PATH"])[0][3] == os.getpid()
    with warm_workers(1):  # one worker: nothing to share the work with
        assert map_on_workers(_worker_view, ["PATH"])[0][3] == os.getpid()
    assert map_on_workers(_square, []) == []


def test_map_on_workers_keeps_the_order_of_its_items_on_the_warm_pool():
    with warm_workers(2):
        views = map_on_workers(_worker_view, ["PATH"] * 4)
        assert map_on_workers(_square, list(range(20))) == [x * x for x in range(20)]
    assert all(pid != os.getpid() for *_, pid in views)


def test_map_on_workers_raises_the_failure_and_stops_the_pool():
    from salrl.experiments import runner  # noqa: PLC0415

    with warm_workers(2):
        assert map_on_workers(_square, [1, 2]) == [1, 4]
        processes = list(runner._WARM[-1].pool._processes.values())
        with pytest.raises(ValueError, match="three"):
            map_on_workers(_fail_on_three, list(range(6)))
        assert runner._WARM[-1].pool is None and not any(p.is_alive() for p in processes)
        assert map_on_workers(_square, [2, 3]) == [4, 9]  # a new pool for what comes next


def test_the_warm_up_knows_whether_the_corridor_kernels_are_cached(tmp_path):
    # An empty cache folder: nothing cached, so the image compiles the corridor's kernels aside.
    code = "from salrl.experiments.warmup import corridor_kernels_cached as c; print(c())"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


@pytest.mark.slow
def test_the_warm_up_finds_the_corridor_kernels_it_has_compiled(tmp_path):
    code = (
        "from salrl.experiments.warmup import corridor_kernels_cached as c, warm_corridor as w; "
        "print(c()); w(); print(c())"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True"]


@pytest.mark.slow
@pytest.mark.skipif(not LINUX, reason="the fork server exists on Linux only")
@pytest.mark.parametrize("delay", [0.0, 1.0])
def test_a_ctrl_c_while_the_workers_image_loads_stops_the_command_at_once_in_one_line(tmp_path, delay):
    """Early (the server still importing salrl, before its image sets Ctrl-C aside) or late (compiling its kernels:
    an empty compile cache makes that last seconds): exit 130, one line, no traceback of the server's, no process
    left behind, and at once (the wait for the image is not held back)."""
    from tests.cli._sandbox import ENV  # noqa: PLC0415
    from tests.cli.test_lifecycle import _group_gone  # noqa: PLC0415

    argv = [sys.executable, "-m", "salrl.cli", "reproduce", "quadrotor", "--quick", "--workers", "2", "--quiet",
            "--out", str(tmp_path / "out")]  # fmt: skip
    env = {**ENV, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    # A test run in the background inherits SIGINT as ignored: give the command the default, as a terminal would.
    default_ctrl_c = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)  # noqa: E731
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_ctrl_c)  # fmt: skip
    # The command starts the image just before it takes its folder, whatever the machine's speed.
    deadline = time.monotonic() + 60
    while not (tmp_path / "out").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(delay)
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    took = time.monotonic() - sent
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "EOFError" not in err and "unexpected" not in err, err
    assert _group_gone(proc.pid), "a process of the command outlived it"
    assert took < 3, f"the Ctrl-C took {took:.1f} s to stop the command"

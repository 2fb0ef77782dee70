"""``salrl bench --scaling``: how the cost of the quadrotor study grows with its size, against the slope expected.

The unit measured is the study's own: one SAL run (Algorithm 2) from the bad demonstration, with the study's
defaults but for the knob being swept, built as :func:`salrl.experiments.quadrotor.run_quadrotor_unit` builds
it (engine, one-hot features, the demonstration generated inside the unit). Its *work* is counted, not
assumed: the engine counts every trajectory it simulates (learning and execution, 200 steps each), so the
expected cost is "linear in work" and the expected log-log slope of a sweep is the slope of its work.

Sweeps (each point the median of ``repeats`` runs, in this process's CPU time, so other load on the machine
inflates it little):

* ``seeds``: n independent cheap units (1 iteration of 20 training trajectories, a 231-trajectory
  demonstration), 10 → 1000: expected slope 1;
* ``iterations``: one unit with i AL/SAL iterations of 1000 training trajectories;
* ``trajectories``: one unit of 2 iterations with T training trajectories per iteration; the 231 evaluation
  trajectories per iteration do not grow with T, so the expected slope is below 1 at small T;
* ``grid``: one unit of 2 iterations on an n_z × n_v state grid (``env.n_z_bins``, ``env.n_v_bins``, 21 × 11 up
  to 201 × 101; the target bin in the middle): the evaluation runs one trajectory per initial state, so its
  work grows with the number of states;
* ``workers``: a fixed set of units through the study's runner (:func:`salrl.experiments.runner.run_units`),
  wall time: 1 worker (in process) and 2 (the local process pool, start-up included, its fork server's image
  too; the target is ≥ 1.8 × the throughput of one), 2 again with the image ready (as ``salrl reproduce``
  finds it, having started it before looking for finished units), and the CPU time of the parent and its workers
  together, which says what the pool adds in work when other load leaves no core free; on a Dask
  ``LocalCluster`` (when ``dask.distributed`` is installed) with 1..N workers, warmed up first so that worker
  start-up is measured apart;
* ``dask``: the per-unit cost of the machinery itself on a LocalCluster: a no-op task (scheduler round trip)
  and a no-op unit through the runner (pickling, result transfer, the parent's atomic Parquet write), from which
  follows the unit size that keeps the overhead under 5 %.

Everything is written to one JSON (``scaling.json``) and one figure (``scaling.png`` and ``scaling.svg`` from
the same drawing). Timing is never asserted in a test; the tests run this on a tiny grid and check the files.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from salrl.envs.quadrotor import QuadrotorEngine
from salrl.experiments.runner import Unit, UnitResult, run_units
from salrl.kernels.quadrotor import QuadrotorReward
from salrl.processes import spawn_pool, start_worker_image, stop_worker_image, uses_worker_image
from salrl.rl.engine import RolloutBatch
from salrl.rl.policies import ExecutablePolicy
from salrl.rl.qlearning import QLearner
from salrl.seeding import SeedLike

if TYPE_CHECKING:  # pragma: no cover
    import distributed

    from salrl.experiments.config import QuadrotorExperimentConfig

__all__ = ["ScalingSizes", "run_scaling", "scaling_unit"]

HORIZON_STEPS = 200
SORT = ("method", "demo", "seed_index")
"""The runner's own columns: the merged results of a sweep are sorted by unit."""


@dataclass(frozen=True)
class ScalingSizes:
    """The values swept; :meth:`full` (the default of ``--scaling``), :meth:`quick` and :meth:`tiny` (tests)."""

    seeds: tuple[int, ...]
    iterations: tuple[int, ...]
    trajectories: tuple[int, ...]
    grids: tuple[tuple[int, int], ...]
    worker_units: int
    """Units in the workers sweep (each a default-size unit of ``worker_iterations`` iterations)."""
    worker_iterations: int
    local_workers: tuple[int, ...]
    """Worker counts of the local process pool (1 runs in this process)."""
    dask_workers: tuple[int, ...]
    dask_noop_tasks: int
    repeats: int
    base: tuple[tuple[str, Any], ...] = ()
    """Settings applied to every unit before the swept one (the study's defaults when empty)."""

    @classmethod
    def full(cls) -> ScalingSizes:
        return cls(
            seeds=(10, 30, 100, 300, 1000),
            iterations=(1, 2, 4, 8, 16, 32),
            trajectories=(100, 300, 1000, 3000, 10000),
            grids=((21, 11), (41, 21), (81, 41), (141, 71), (201, 101)),
            worker_units=32,
            worker_iterations=20,
            local_workers=(1, 2),
            dask_workers=tuple(range(1, max(2, os.cpu_count() or 1) + 1)),
            dask_noop_tasks=400,
            repeats=3,
        )

    @classmethod
    def quick(cls) -> ScalingSizes:
        return cls(
            seeds=(10, 30, 100),
            iterations=(1, 2, 4, 8),
            trajectories=(100, 300, 1000, 3000),
            grids=((21, 11), (41, 21), (81, 41)),
            worker_units=8,
            worker_iterations=5,
            local_workers=(1, 2),
            dask_workers=(1, 2),
            dask_noop_tasks=100,
            repeats=1,
        )

    @classmethod
    def tiny(cls) -> ScalingSizes:
        """A few milliseconds per point: for checking that the machinery runs, not for measuring."""
        return cls(
            seeds=(1, 2),
            iterations=(1, 2),
            trajectories=(5, 10),
            grids=((21, 11), (23, 13)),
            worker_units=2,
            worker_iterations=1,
            local_workers=(1,),
            dask_workers=(),
            dask_noop_tasks=0,
            repeats=1,
            base=(("demo.trajectories", 231), ("al.train_trajectories", 10)),
        )


# ---------------------------------------------------------------------------------------------- the unit
class _CountingEngine(QuadrotorEngine):
    """The quadrotor engine, counting the trajectories it simulates (the unit's work)."""

    trajectories = 0

    def learn(
        self,
        learner: QLearner,
        start_states: np.ndarray,
        rng: SeedLike,
        reward: np.ndarray | QuadrotorReward | None = None,
        record: bool = False,
    ) -> RolloutBatch:
        self.trajectories += len(start_states)
        return super().learn(learner, start_states, rng, reward=reward, record=record)

    def execute(
        self,
        policy: ExecutablePolicy,
        start_states: np.ndarray,
        rng: SeedLike,
        epsilon: float = 0.0,
        record: bool = False,
    ) -> RolloutBatch:
        self.trajectories += len(start_states)
        return super().execute(policy, start_states, rng, epsilon=epsilon, record=record)


def _experiment_config(overrides: Mapping[str, Any]) -> QuadrotorExperimentConfig:
    from salrl.experiments.config import QuadrotorExperimentConfig  # noqa: PLC0415
    from salrl.settings import apply_overrides  # noqa: PLC0415

    return apply_overrides(QuadrotorExperimentConfig(), [f"{k}={v}" for k, v in overrides.items()])


def _sal_unit(overrides: Mapping[str, Any], seed: np.random.SeedSequence) -> int:
    """One SAL unit of the study with ``overrides``; returns its simulated steps."""
    from salrl.experiments.quadrotor import demonstration  # noqa: PLC0415
    from salrl.rl.algorithms import QLearningRL  # noqa: PLC0415
    from salrl.rl.features import OneHotFeatures  # noqa: PLC0415
    from salrl.sal.algorithm import run_sal  # noqa: PLC0415

    config = _experiment_config(overrides)
    engine = _CountingEngine(config.env, gamma=config.gamma)
    demo = demonstration(config, "bad", 0)
    engine.trajectories += demo.n_trajectories  # generated by the same kernel
    rl = QLearningRL(config.qlearning, config.al.train_trajectories, config.al.warm_start)
    run_sal(engine, OneHotFeatures(engine.n_states, engine.n_actions), demo, np.random.default_rng(seed),
            config.sal_config(), rl=rl)  # fmt: skip
    return engine.trajectories * HORIZON_STEPS


def scaling_unit(unit: Unit, config: Mapping[str, Any], seed_sequence: np.random.SeedSequence) -> UnitResult:
    """The runner's unit function for the workers sweep: one SAL unit with ``config["overrides"]``."""
    steps = _sal_unit(config["overrides"], seed_sequence) if unit.method == "sal" else 0
    rows = {"method": [unit.method], "demo": [unit.demo], "seed_index": [unit.seed_index], "steps": [steps]}
    return UnitResult(rows=pa.table(rows))


# ---------------------------------------------------------------------------------------------- sweeps
_Say = Callable[[str], object]
"""Where a sweep reports progress."""


def _cpu_median(fn: Callable[[], int], repeats: int) -> tuple[float, int]:
    times, work = [], 0
    for _ in range(repeats):
        t0 = time.process_time()
        work = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), work


def _grid_overrides(n_z: int, n_v: int) -> dict[str, Any]:
    # The target in the middle of the grid, and a trace start that exists on every grid.
    return {"env.n_z_bins": n_z, "env.n_v_bins": n_v, "env.target_z_bin": n_z // 2, "env.target_v_bin": n_v // 2,
            "trace_start_state": 0}  # fmt: skip


def _fit(x: list[float], y: list[float]) -> float | None:
    """Slope of the least-squares line through (log x, log y); None with fewer than two distinct x."""
    if len(set(x)) < 2:
        return None
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def _sweep(
    name: str, knob: list[float], run: Callable[[Any], tuple[float, int]], values: list[Any], say: _Say
) -> dict[str, Any]:
    seconds, work = [], []
    for value in values:
        say(f"{name} = {value}")
        s, w = run(value)
        seconds.append(s)
        work.append(w)
    return {
        "x": knob,
        "seconds": seconds,
        "work_steps": work,
        "seconds_per_million_steps": [1e6 * s / w for s, w in zip(seconds, work)],
        "slope": _fit(knob, seconds),
        "expected_slope": _fit(knob, [float(w) for w in work]),
        "slope_vs_work": _fit([float(w) for w in work], seconds),
    }


CHEAP = {"al.iterations": 1, "al.train_trajectories": 20, "demo.trajectories": 231}
"""The cheap unit of the seeds sweep."""


def _seeds_sweep(sizes: ScalingSizes, say: _Say) -> dict[str, Any]:
    def run(n: int) -> tuple[float, int]:
        seeds = np.random.SeedSequence(1).spawn(n)
        # A hundred units or more average themselves: one run.
        return _cpu_median(lambda: sum(_sal_unit(CHEAP, s) for s in seeds), sizes.repeats if n < 100 else 1)

    return _sweep("seeds", [float(n) for n in sizes.seeds], run, list(sizes.seeds), say)


def _unit_sweep(
    name: str,
    sizes: ScalingSizes,
    overrides_of: Callable[[Any], dict[str, Any]],
    values: list[Any],
    knob: list[float],
    say: _Say,
) -> dict[str, Any]:
    seed = np.random.SeedSequence(2)

    def run(value: Any) -> tuple[float, int]:
        overrides = dict(sizes.base) | overrides_of(value)
        return _cpu_median(lambda: _sal_unit(overrides, seed), sizes.repeats)

    return _sweep(name, knob, run, values, say)


def _workers_sweep(sizes: ScalingSizes, say: _Say) -> dict[str, Any]:
    overrides = dict(sizes.base) | {"al.iterations": sizes.worker_iterations}
    units = [Unit("sal", "bad", k) for k in range(sizes.worker_units)]
    config = {"overrides": overrides}
    out: dict[str, Any] = {"units": len(units), "unit_overrides": overrides, "local": {}, "dask": {}}
    for workers in sizes.local_workers:
        say(f"workers = {workers} (local)")
        stop_worker_image()  # the pool's start-up is measured whole: its fork server starts cold
        with tempfile.TemporaryDirectory() as tmp:
            t0, cpu0 = time.perf_counter(), _cpu_with_children()
            summary = run_units(units, scaling_unit, config, Path(tmp), workers=workers, sort_columns=SORT)
            # Forked workers are the fork server's children: their CPU time reaches this process's account of
            # its children once the server has reaped them and been reaped itself.
            stop_worker_image()
            wall, cpu = time.perf_counter() - t0, _cpu_with_children() - cpu0
        out["local"][str(workers)] = {"wall_s": wall, "cpu_s": cpu, "unit_s": sum(summary.seconds_per_unit.values())}
    if max(sizes.local_workers) > 1:
        # As in salrl reproduce, where the workers' image loads while the parent checks its options and takes its
        # folder: the fork server ready, each worker a fork (spawned where there is no fork server).
        workers = max(sizes.local_workers)
        say(f"workers = {workers} (local, image ready)")
        image_s = _image_start()
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_units(units, scaling_unit, config, Path(tmp), workers=workers, sort_columns=SORT)
            out["local_image_ready"] = {str(workers): {"wall_s": time.perf_counter() - t0, "image_start_s": image_s}}
        stop_worker_image()
        say("the machine's own ceiling: two independent processes at once")
        out["machine_ceiling_2"] = _machine_ceiling(overrides, len(units))
    local = out["local"]
    if "1" in local and "2" in local:
        out["local_speedup_2"] = local["1"]["wall_s"] / local["2"]["wall_s"]
        out["local_speedup_2_target"] = 1.8
        # What the pool adds in work (start-up, pickling), whatever the load: the speed-up two free cores
        # would give is 2 / this ratio at best.
        out["local_cpu_ratio_2"] = local["2"]["cpu_s"] / local["1"]["cpu_s"]
        ready = out.get("local_image_ready", {}).get("2")
        if ready is not None:
            out["local_speedup_2_image_ready"] = local["1"]["wall_s"] / ready["wall_s"]
    if sizes.dask_workers and _has_distributed():
        out["dask"] = _dask_workers(units, config, sizes, say)
    return out


_CEILING_CODE = """
import json, signal, sys, time
import numpy as np
signal.signal(signal.SIGINT, signal.SIG_IGN)  # the benchmark alone handles Ctrl-C (it ends this process)
from salrl.bench.scaling import _sal_unit
overrides, n = json.loads(sys.argv[1]), int(sys.argv[2])
_sal_unit(overrides, np.random.SeedSequence(0))  # kernels loaded before the clock starts
t0 = time.perf_counter()
for k in range(n):
    _sal_unit(overrides, np.random.SeedSequence([1, k]))
print(time.perf_counter() - t0)
"""


def _machine_ceiling(overrides: Mapping[str, Any], n_units: int) -> dict[str, Any]:
    """What two free cores give with no pool at all: half the units in each of two independent processes at once,
    against one such process alone, in wall time from each one's first unit (start-up and imports left out).
    A 2-worker pool, which adds dispatch and the parent's writes, should not be expected to do better; on a
    virtual machine whose two CPUs slow each other down (shared caches, a host's sibling threads) this is
    below 2. One sample each: read it as a rough bound."""
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    half = max(1, n_units // 2)
    argv = [sys.executable, "-c", _CEILING_CODE, json.dumps(dict(overrides)), str(half)]

    def run(copies: int) -> list[float]:
        procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, text=True) for _ in range(copies)]
        try:
            return [float(proc.communicate()[0].strip().splitlines()[-1]) for proc in procs]
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()

    (alone,) = run(1)
    together = run(2)
    # Two processes do 2 × half units in the time of the slower one; one alone does half in `alone`.
    return {"alone_s": alone, "together_s": together, "speedup": 2 * alone / max(together)}


def _image_start() -> float:
    """Start the workers' image (:func:`salrl.processes.start_worker_image`) and wait until it can fork a
    worker: its seconds (0 where workers are spawned, which have no image to wait for)."""
    if not uses_worker_image():
        return 0.0
    t0 = time.perf_counter()
    start_worker_image(("quadrotor",))  # as salrl reproduce asks for it
    pool = spawn_pool(1)
    try:
        pool.submit(_noop, 0).result()
    finally:
        pool.shutdown(wait=True)
    return time.perf_counter() - t0


def _cpu_with_children() -> float:
    """CPU seconds of this process and of its finished children (the pool's workers, once shut down)."""
    try:
        import resource  # noqa: PLC0415  (POSIX only)
    except ImportError:
        return time.process_time()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def _has_distributed() -> bool:
    try:
        import distributed  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


def _noop(x: int) -> int:
    return x


def _dask_workers(units: list[Unit], config: Mapping[str, Any], sizes: ScalingSizes, say: _Say) -> dict[str, Any]:
    import distributed  # noqa: PLC0415

    out: dict[str, Any] = {}
    for n in sizes.dask_workers:
        say(f"workers = {n} (dask LocalCluster)")
        t0 = time.perf_counter()
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None)  # fmt: skip
        started = time.perf_counter() - t0
        try:
            with tempfile.TemporaryDirectory() as tmp:
                # Warm up: every worker imports salrl and loads the compiled kernels once.
                warm = [Unit("sal", "warmup", k) for k in range(n)]
                t0 = time.perf_counter()
                run_units(warm, scaling_unit, config, Path(tmp) / "warm", backend="dask",
                          scheduler=cluster.scheduler_address, sort_columns=SORT)  # fmt: skip
                warm_s = time.perf_counter() - t0
                t0 = time.perf_counter()
                summary = run_units(units, scaling_unit, config, Path(tmp) / "run", backend="dask",
                                    scheduler=cluster.scheduler_address, sort_columns=SORT)  # fmt: skip
                wall = time.perf_counter() - t0
            entry = {"cluster_start_s": started, "warmup_s": warm_s, "wall_s": wall,
                     "unit_s": sum(summary.seconds_per_unit.values())}  # fmt: skip
            if sizes.dask_noop_tasks:
                entry |= _dask_overhead(cluster, n, sizes.dask_noop_tasks)
            out[str(n)] = entry
        finally:
            cluster.close()
    return out


def _dask_overhead(cluster: distributed.LocalCluster, n_workers: int, n_tasks: int) -> dict[str, float]:
    """Worker-seconds per no-op task (scheduler round trip) and per no-op unit through the runner."""
    import distributed  # noqa: PLC0415

    with distributed.Client(cluster.scheduler_address) as client:
        client.gather(client.map(_noop, range(n_workers * 4), pure=False))  # warm
        t0 = time.perf_counter()
        client.gather(client.map(_noop, range(n_tasks), pure=False))
        task = (time.perf_counter() - t0) * n_workers / n_tasks
    noop_units = [Unit("noop", "none", k) for k in range(n_tasks)]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_units(noop_units, scaling_unit, {"overrides": {}}, Path(tmp), backend="dask",
                  scheduler=cluster.scheduler_address, sort_columns=SORT)  # fmt: skip
        unit = (time.perf_counter() - t0) * n_workers / n_tasks
    return {"task_overhead_s": task, "runner_unit_overhead_s": unit}


# ---------------------------------------------------------------------------------------------- entry point
def run_scaling(
    out_dir: Path | str = Path("bench/scaling"),
    sizes: ScalingSizes | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Measure every sweep of the module docstring; write ``scaling.json``, ``scaling.png`` and ``scaling.svg``
    into ``out_dir`` (created) and return the measurements."""
    from salrl.bench.speed import _load  # noqa: PLC0415

    sizes = sizes or ScalingSizes.full()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    def say(text: str) -> None:
        if progress:
            progress(text)

    started = time.perf_counter()
    _sal_unit(CHEAP, np.random.SeedSequence(0))  # compile or load the kernels before timing anything
    grid_knob = [float(z * v) for z, v in sizes.grids]
    results: dict[str, Any] = {
        "sizes": dataclasses.asdict(sizes),
        "seeds": _seeds_sweep(sizes, say),
        "iterations": _unit_sweep("iterations", sizes, lambda i: {"al.iterations": i}, list(sizes.iterations),
                                  [float(i) for i in sizes.iterations], say),
        "trajectories": _unit_sweep("trajectories", sizes, lambda t: {"al.iterations": 2, "al.train_trajectories": t},
                                    list(sizes.trajectories), [float(t) for t in sizes.trajectories], say),
        "grid": _unit_sweep("grid", sizes, lambda g: {"al.iterations": 2, **_grid_overrides(*g)}, list(sizes.grids),
                            grid_knob, say),
    }  # fmt: skip
    results["grid"]["grids"] = [list(g) for g in sizes.grids]
    results["workers"] = _workers_sweep(sizes, say)
    results["machine"] = {"cpus": os.cpu_count(), "load_average": _load()}
    results["total_s"] = time.perf_counter() - started
    (out_dir / "scaling.json").write_text(json.dumps(results, indent=2, sort_keys=True), encoding="utf-8")
    _plot(results, out_dir)
    return results


def _plot(results: Mapping[str, Any], out_dir: Path) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    panels = [("seeds", "seeds (cheap units)"), ("iterations", "AL/SAL iterations"),
              ("trajectories", "training trajectories per iteration"), ("grid", "states (n_z × n_v)")]  # fmt: skip
    from matplotlib.ticker import FuncFormatter, NullFormatter  # noqa: PLC0415

    # No layout engine and plain tick labels: constrained layout and mathtext labels on log axes made the
    # drawing cost more than a quick sweep.
    fig, axes = plt.subplots(1, 5, figsize=(19, 3.8))
    fig.subplots_adjust(left=0.04, right=0.99, bottom=0.15, top=0.88, wspace=0.3)
    for ax, (key, label) in zip(axes, panels):
        sweep = results[key]
        x, y, w = np.array(sweep["x"]), np.array(sweep["seconds"]), np.array(sweep["work_steps"], dtype=float)
        ax.loglog(x, y, "o-", label=f"measured (slope {_fmt(sweep['slope'])})")
        # The expected cost: proportional to the work, through the largest point.
        ax.loglog(x, w * (y[-1] / w[-1]), "k--", lw=1, label=f"∝ work (slope {_fmt(sweep['expected_slope'])})")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
            axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("CPU seconds")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    ax = axes[-1]
    workers = results["workers"]
    local = workers["local"]
    if "1" in local:
        ns = sorted(int(n) for n in local)
        ax.plot(ns, [local["1"]["wall_s"] / local[str(n)]["wall_s"] for n in ns], "o-",
                label="local pool (start-up included)")  # fmt: skip
        ready = workers.get("local_image_ready") or {}
        if ready:
            ns_ready = sorted(int(n) for n in ready)
            ax.plot([1, *ns_ready], [1.0, *(local["1"]["wall_s"] / ready[str(n)]["wall_s"] for n in ns_ready)], "o--",
                    color="C0", alpha=0.6, label="local pool, workers' image ready")  # fmt: skip
    ceiling = workers.get("machine_ceiling_2")
    if ceiling:
        ax.plot([2], [ceiling["speedup"]], "k^", label="two independent processes (the machine's ceiling)")
    dask = workers.get("dask") or {}
    if dask:
        ns = sorted(int(n) for n in dask)
        ax.plot(ns, [dask["1"]["wall_s"] / dask[str(n)]["wall_s"] if "1" in dask else np.nan for n in ns], "s-",
                label="Dask LocalCluster (warm)")  # fmt: skip
        top = max(ns)
    else:
        top = 2
    ax.plot([1, top], [1, top], "k--", lw=1, label="ideal")
    ax.axhline(1.8, color="grey", lw=0.8, ls=":", label="target at 2 workers (1.8×)")
    ax.set_xlabel("workers")
    ax.set_ylabel("speed-up (wall)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside the panel: its lines fill it
    ax.grid(True, alpha=0.3)
    fig.suptitle(
        f"salrl bench --scaling ({results['machine']['cpus']} CPUs, load {results['machine']['load_average']})"
    )
    for ext in ("png", "svg"):
        fig.savefig(out_dir / f"scaling.{ext}", dpi=120, bbox_inches="tight")
    plt.close(fig)


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"

"""``salrl train``: one run of SAL, AL or the RL baseline, its history and final policy saved."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import pyarrow.parquet as pq
import typer

from salrl.cli._common import OutputFolder, UserError, check_out_path, console, fail, quadrotor_env, run_guarded

if TYPE_CHECKING:
    from salrl.al.history import IterationRecord
    from salrl.rl.baseline import BaselinePhase

__all__ = ["register", "train"]

METHOD_CHOICES = ("sal", "al", "rl")
ENV_CHOICES = ("quadrotor", "quadrotor-continuous")
"""``--env``: the tabular quadrotor (one-hot features of the 231 cells) or the continuous one (linear features)."""


OUTPUT_FILES = ("history.parquet", "history.npz", "policy.npz", "run.json")


def _check_out(out: Path, force: bool) -> None:
    """Refuse an ``--out`` that is a file, a folder of someone else's files, or (without ``--force``) a run."""
    from salrl.utils import FolderLock, is_atomic_temporary  # noqa: PLC0415

    check_out_path(out)
    if not out.exists():
        return
    foreign = sorted(
        p.name
        for p in out.iterdir()
        if p.name not in OUTPUT_FILES and p.name != FolderLock.NAME and not is_atomic_temporary(p.name)
    )
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise UserError(
            f"--out {out} is not empty and is not a salrl train folder (it holds {shown}); refusing to write into "
            "it, even with --force: choose an empty or new folder"
        )
    existing = [name for name in OUTPUT_FILES if (out / name).exists()]
    if existing and not force:
        raise UserError(
            f"{out} already holds a run ({', '.join(existing)}); use another --out or --force to replace it"
        )


def _clear_previous(out: Path) -> None:
    """``--force``: the previous run's files go before the new run starts (none can be taken for the new one's)."""
    for name in OUTPUT_FILES:
        (out / name).unlink(missing_ok=True)


def train(
    method: str,
    env: str,
    demo: Path | None,
    iterations: int | None,
    seed: int,
    sets: list[str],
    out: Path,
    quiet: bool,
    force: bool = False,
    max_memory: str | None = None,
    max_steps: int | None = None,
) -> dict:
    """Check everything (method, seed, settings, sizes, demonstration, ``--out``), then run in the locked folder."""
    from salrl.cli._budget import check_budget, continuous_budget, parse_size, quadrotor_budget  # noqa: PLC0415
    from salrl.data.io import load_dataset  # noqa: PLC0415
    from salrl.seeding import check_seed  # noqa: PLC0415
    from salrl.settings import apply_overrides  # noqa: PLC0415

    if method not in METHOD_CHOICES:
        raise UserError(f"--method must be one of {', '.join(METHOD_CHOICES)}, got {method!r}")
    env = _short_env(env)
    check_seed(seed, "--seed")
    if iterations is not None:
        if iterations < 0:
            raise UserError(f"--iterations must be non-negative, got {iterations}")
        if any(pair.partition("=")[0].strip() == "al.iterations" for pair in sets):
            raise UserError("--iterations and --set al.iterations both given; use one of them")
        sets = [*sets, f"al.iterations={iterations}"]
    config = apply_overrides(_config_class(env)(), sets)
    if max_steps is not None and max_steps < 1:
        raise UserError(f"--max-steps must be at least 1, got {max_steps}")
    limit = None if max_memory is None else parse_size(max_memory)
    budget = quadrotor_budget if env == "quadrotor" else continuous_budget
    check_budget(budget(config, 1, 1, f"this {method} run"), limit, max_steps)
    if method != "rl" and demo is None:
        generate = "salrl demo generate" + (" --env quadrotor-continuous" if env != "quadrotor" else "")
        raise UserError(f"--method {method} needs a demonstration: --demo FILE (make one with '{generate}')")
    engine = _engine(env, config)
    demonstration = None
    if demo is not None:
        demonstration = load_dataset(demo, expected_env_id=engine.env_id, expected_env_config=engine.env_config())
        if env != "quadrotor":  # float observations (format v2): their cells recomputed
            demonstration = engine.trajectories(demonstration)
    _check_out(out, force)
    with OutputFolder(out):
        if force:
            _clear_previous(out)
        return _train(method, demo, seed, out, quiet, config, engine, demonstration)


def _short_env(env: str) -> str:
    """``--env`` as one of :data:`ENV_CHOICES` (a Gymnasium id of one of them is accepted too)."""
    short = quadrotor_env(env)
    if short is None:
        raise UserError(
            f"--env {env!r} is not supported by 'salrl train' (choose {' or '.join(ENV_CHOICES)}); "
            "for your own environment use the Python API (docs/own-environment.md)"
        )
    return short


def _config_class(env: str) -> Any:
    """The settings ``--set`` configures: the quadrotor study's, or the continuous study's (features among them)."""
    if env == "quadrotor":
        from salrl.experiments.config import QuadrotorExperimentConfig  # noqa: PLC0415

        return QuadrotorExperimentConfig
    from salrl.experiments.continuous import ContinuousStudyConfig  # noqa: PLC0415

    return ContinuousStudyConfig


def _engine(env: str, config: Any) -> Any:
    if env == "quadrotor":
        from salrl.envs.quadrotor import QuadrotorEngine  # noqa: PLC0415

        return QuadrotorEngine(config.env, gamma=config.gamma)
    return config.engine()


def _train(
    method: str,
    demo: Path | None,
    seed: int,
    out: Path,
    quiet: bool,
    config: Any,
    engine: Any,
    demonstration: Any,
) -> dict:
    """The run itself, in the locked output folder (:func:`train` has checked everything)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn  # noqa: PLC0415

    from salrl.al.history import IterationRecord  # noqa: PLC0415
    from salrl.api import save_policy  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("M={task.fields[m]}"),
        TimeRemainingColumn(),
        console=console,
        disable=quiet,
    )
    with progress:
        task = progress.add_task(f"{method} iterations", total=config.al.iterations + 1, m="-")

        def tick(record: IterationRecord | BaselinePhase) -> None:
            report = record.reports["pfp"] if isinstance(record, IterationRecord) else record
            progress.update(task, advance=1, m=f"{report.performance:.1f}")

        learn = _learn_tabular if engine.env_id == "salrl/Quadrotor1D-v0" else _learn_continuous
        result, final_policy = learn(method, config, engine, demonstration, rng, tick)
    if method == "rl":
        table = result.to_table(seed)
    else:
        table = result.to_table(demo.stem if demo else "none", seed)
        result.save(out / "history.npz")
    from salrl.utils import atomic_write, atomic_write_bytes  # noqa: PLC0415

    atomic_write(out / "history.parquet", lambda fh: pq.write_table(table, fh))
    meta = {"method": method, "seed": seed}
    save_policy(out / "policy.npz", final_policy, env_id=engine.env_id, env_config=engine.env_config(),
                n_actions=engine.n_actions, **meta)  # fmt: skip
    final = table.filter(table.column("iteration").to_numpy() == table.column("iteration").to_numpy().max())
    summary = {
        "method": method,
        "seed": seed,
        "out": str(out),
        "final": {m: p for m, p in zip(final.column("method").to_pylist(), final.column("performance").to_pylist())},
    }
    atomic_write_bytes(
        out / "run.json", json.dumps({"config": config.to_dict(), **summary}, indent=2, sort_keys=True).encode()
    )
    return summary


def _learn_tabular(
    method: str, config: Any, engine: Any, demonstration: Any, rng: np.random.Generator, tick: Callable
) -> tuple[Any, np.ndarray]:
    """The tabular quadrotor: one-hot features, tabular Q-learning; the final policy as an action table."""
    from salrl.al.apprenticeship import run_apprenticeship  # noqa: PLC0415
    from salrl.rl.algorithms import QLearningRL  # noqa: PLC0415
    from salrl.rl.baseline import run_q_learning_baseline  # noqa: PLC0415
    from salrl.rl.features import OneHotFeatures  # noqa: PLC0415
    from salrl.sal.algorithm import run_sal  # noqa: PLC0415

    features = OneHotFeatures(engine.n_states, engine.n_actions)
    rl = QLearningRL(config.qlearning, config.al.train_trajectories, config.al.warm_start)
    if method == "rl":
        result: Any = run_q_learning_baseline(
            engine, features, rng, config.baseline_config(), callback=tick, qlearning=config.qlearning
        )
        return result, result.policy.actions
    if method == "sal":
        result = run_sal(engine, features, demonstration, rng, config.sal_config(), callback=tick, rl=rl)
    else:
        result = run_apprenticeship(engine, features, demonstration, rng, config.al, callback=tick, rl=rl)
    return result, result.final.fused


def _learn_continuous(
    method: str, config: Any, engine: Any, demonstration: Any, rng: np.random.Generator, tick: Callable
) -> tuple[Any, Any]:
    """The continuous quadrotor: the continuous study's run (its features, linear Q-learning); the final policy
    the linear one itself (π̂ the PFP vote, or the greedy policy of the learned Q)."""
    from salrl.experiments.continuous import run_continuous_method  # noqa: PLC0415

    if method == "rl" and config.baseline.restart_step_size:
        method = "rl-restart"
    run = run_continuous_method(method, config, engine, demonstration, rng, callback=tick)
    return run.result, run.policy


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train_command(
        method: Annotated[str | None, typer.Option(help="sal, al or rl (the Q-learning baseline); required.")] = None,
        out: Annotated[
            Path | None, typer.Option(help="Folder for history.parquet, history.npz, policy.npz, run.json; required.")
        ] = None,
        env: Annotated[
            str, typer.Option(help="quadrotor (tabular) or quadrotor-continuous (linear features, its own --set keys).")
        ] = "quadrotor",
        demo: Annotated[Path | None, typer.Option(help="Demonstration file (salrl demo generate).")] = None,
        iterations: Annotated[int | None, typer.Option(help="AL/SAL iterations or RL phases (default 20).")] = None,
        seed: Annotated[int, typer.Option(help="Seed of the run's random Generator.")] = 0,
        set_: Annotated[
            list[str] | None, typer.Option("--set", help="Override a setting: key=value (repeatable).")
        ] = None,
        quiet: Annotated[bool, typer.Option(help="No progress display.")] = False,
        force: Annotated[bool, typer.Option(help="Replace a run already in --out.")] = False,
        max_memory: Annotated[
            str | None,
            typer.Option(help="Refuse runs estimated to need more memory than this (4G, 512M); default: what is free."),
        ] = None,
        max_steps: Annotated[
            int | None, typer.Option(help="Refuse runs estimated to simulate more environment steps (default 1e12).")
        ] = None,
        list_settings: Annotated[
            bool,
            typer.Option("--list-settings", help="Print every --set key with its type, default and meaning, and exit."),
        ] = False,
    ) -> None:
        """Run one SAL, AL or RL training run and save its per-iteration history and final policy."""
        if list_settings:
            from salrl.cli.reproduce import settings_lines  # noqa: PLC0415

            short = run_guarded(_short_env, env)
            typer.echo("\n".join(settings_lines(_config_class(short), f"salrl train --env {short}")))
            return
        for name, value in (("--method", method), ("--out", out)):
            if value is None:
                fail(f"{name} is required (see salrl train --help)")
        assert out is not None
        summary = run_guarded(
            train, method, env, demo, iterations, seed, set_ or [], out, quiet, force, max_memory, max_steps,
            log_dir=out if out.is_dir() else None,
        )  # fmt: skip
        for name, perf in summary["final"].items():
            console.print(f"{name:10s} final performance M = {perf:.2f}")
        console.print(f"saved to {summary['out']}")

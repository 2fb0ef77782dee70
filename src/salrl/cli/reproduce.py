"""``salrl reproduce``: the thesis's experiments, figures and claims report in one command."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table
from rich.text import Text

from salrl.cli._common import OutputFolder, UserError, check_out_path, console, run_guarded

__all__ = ["register"]

_VERDICT_STYLE = {"holds": "green", "does not hold": "red", "inconclusive": "yellow"}


def _performance_table(path: Path) -> Table:
    """Final-iteration performance of every (method, demonstration): mean and range over seeds."""
    import numpy as np  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    from salrl.reporting.stats import final_values  # noqa: PLC0415

    results = pq.read_table(path)
    table = Table(title="Final performance M (eq. 9, lower is better) over seeds")
    for column in ("method", "demo", "iteration", "trajectories", "mean M", "min", "max"):
        table.add_column(column, justify="left" if column in ("method", "demo") else "right")
    pairs = sorted(set(zip(results.column("method").to_pylist(), results.column("demo").to_pylist())))
    for method, demo in pairs:
        iteration, values = final_values(results, method, demo, "performance")
        _, samples = final_values(results, method, demo, "trajectories")
        table.add_row(
            method,
            demo,
            str(iteration),
            f"{int(np.nanmax(samples)):,}",
            f"{np.nanmean(values):.1f}",
            f"{np.nanmin(values):.1f}",
            f"{np.nanmax(values):.1f}",
        )
    return table


INDEX_NAMES = frozenset({"report.html", "report.md", "claims.json"})
"""What ``salrl reproduce`` writes at the top of ``--out`` beside the study folders."""


def check_results_folder(out: Path, studies: tuple[str, ...] = ()) -> None:
    """Refuse a ``--out`` that exists and is not a salrl results folder: something other than study folders,
    the index files and (refused later with their own message) the old flat layout's files. The report of every
    study present that this run will not rewrite (the index reads it) must be readable; a damaged one is named
    with the command that rebuilds it."""
    from salrl.experiments.runner import RUN_FOLDER_NAMES  # noqa: PLC0415
    from salrl.experiments.studies import STUDIES  # noqa: PLC0415
    from salrl.reproduce import FLAT_LAYOUT_MARKERS  # noqa: PLC0415
    from salrl.utils import is_atomic_temporary  # noqa: PLC0415

    check_out_path(out)
    if not out.exists():
        return
    known = set(STUDIES) | INDEX_NAMES | RUN_FOLDER_NAMES
    foreign = sorted(p.name for p in out.iterdir() if p.name not in known and not is_atomic_temporary(p.name))
    misplaced = sorted(name for name in STUDIES if (out / name).exists() and not (out / name).is_dir())
    flat = any((out / name).exists() for name in FLAT_LAYOUT_MARKERS)
    if not flat and not any((out / name).is_dir() for name in STUDIES):
        # The index is written after a study's folder, never alone: without one (and without the old flat
        # layout, refused later with its own message) it is the user's.
        foreign += sorted(p.name for p in out.iterdir() if p.name in INDEX_NAMES)
    if foreign or misplaced:
        names = foreign + misplaced
        shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
        raise UserError(
            f"--out {out} is not empty and is not a salrl results folder (it holds {shown}); refusing to write "
            "into it, even with --force: choose an empty or new folder"
        )
    from salrl.reporting.studies import StudyReport  # noqa: PLC0415

    for name in STUDIES:
        claims = out / name / "claims.json"
        if name in studies or not (claims.exists() or claims.is_symlink()):
            continue
        try:
            if not claims.is_file() or claims.stat().st_size > 64 * 1024 * 1024:
                raise ValueError("not a regular file of a sensible size")
            StudyReport.read(out / name).claims_json()
        except Exception as exc:  # noqa: BLE001  (any damage: the index cannot be built from it)
            reason = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
            raise UserError(
                f"{claims} is damaged ({reason}); the index links every study present: rebuild it with "
                f"'salrl reproduce {name} --out {out}' (add the settings of that run), or remove {out / name}"
            ) from None


def check_budgets(options: Any, configs: dict[str, Any], max_memory: int | None, max_steps: int | None) -> None:
    """Refuse, with the estimate, a study whose memory or work would not fit (before anything runs)."""
    from salrl.cli._budget import (  # noqa: PLC0415
        Budget,
        check_budget,
        continuous_budget,
        corridor_budget,
        quadrotor_budget,
    )
    from salrl.experiments.config import BASELINES, DEMOS, METHODS  # noqa: PLC0415
    from salrl.experiments.robustness import variant_configs  # noqa: PLC0415
    from salrl.experiments.studies import STUDIES  # noqa: PLC0415

    for name in options.studies:
        study = STUDIES[name]
        seeds = options.seeds or (study.quick_seeds if options.quick else study.default_seeds)
        # Counted, never listed: a list of a billion units is itself what must be refused.
        per_seed = len(BASELINES) + (len(METHODS) - len(BASELINES)) * len(DEMOS)  # quadrotor_units
        if name == "quadrotor":
            units = seeds * per_seed
            budget = quadrotor_budget(configs[name], units, options.workers, f"the quadrotor study ({units} units)")
        elif name == "robustness":
            variants = list(variant_configs(configs[name]).values())
            parts = [quadrotor_budget(v, seeds * per_seed, options.workers) for v in variants]
            what = f"the robustness study ({len(variants)} readings × {seeds * per_seed} units)"
            budget = Budget(max(b.memory for b in parts), sum(b.steps for b in parts), what)
        elif name == "corridor":
            budget = corridor_budget(configs[name], options.workers)
        elif name == "continuous":
            units = seeds * per_seed
            what = f"the continuous study ({units} units)"
            budget = continuous_budget(configs[name], units, options.workers, what)
        elif name == "benchmark":
            # A lower bound: every (task, method, seed) unit runs its budget of trajectories of >= 100 steps.
            config = configs[name]
            units = seeds * len(config.tasks) * len(config.methods)
            per_unit = (config.iterations or 20) * ((config.train_trajectories or 1000) + 1) * 100
            budget = Budget(0, units * per_unit, f"the benchmark ({units} units, at least)")
        else:
            continue
        check_budget(budget, max_memory, max_steps)


def settings_lines(config_type: type, title: str, prefix: str = "") -> list[str]:
    """Every ``--set`` key of a configuration, one plain line each (key, type, default, meaning), for reading and
    for grep alike."""
    from salrl.settings import list_settings  # noqa: PLC0415

    rows = [(f"{prefix}{s.key}", s.type, json.dumps(s.default), s.doc) for s in list_settings(config_type)]
    widths = [max(len(r[k]) for r in rows) for k in range(3)]
    lines = [f"{title}:"]
    lines += [f"  {k:<{widths[0]}}  {tp:<{widths[1]}}  {d:<{widths[2]}}  {doc}" for k, tp, d, doc in rows]
    return lines


def _split(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(part.strip() for part in text.split(",") if part.strip())


def _leaderboard_table(path: Path) -> Table:
    """The benchmark's all-tasks rows: normalised score IQM and mean with their intervals, per method."""
    rows = [r for r in json.loads(path.read_text(encoding="utf-8")) if r["task"] == "all"]
    table = Table(title="Benchmark leaderboard, all tasks (normalised score: 0 = own demonstrator, 1 = optimum)")
    for column in ("method", "information", "runs", "IQM [95 % CI]", "mean [95 % CI]", "verdict"):
        table.add_column(column, justify="right" if column == "runs" else "left")
    for r in sorted(rows, key=lambda r: r["rank"]):
        table.add_row(
            str(r["method"]), str(r["information"]), str(r["runs"]),
            f"{r['iqm']:.3g} [{r['iqm_lo']:.3g}, {r['iqm_hi']:.3g}]",
            f"{r['mean']:.3g} [{r['mean_lo']:.3g}, {r['mean_hi']:.3g}]", str(r["verdict"]),
        )  # fmt: skip
    return table


def register(app: typer.Typer) -> None:
    @app.command("reproduce")
    def reproduce_command(
        study: Annotated[
            str,
            typer.Argument(help="quadrotor, corridor, benchmark, all (the thesis's studies) or everything."),
        ] = "all",
        out: Annotated[
            Path,
            typer.Option(
                help="Output folder; each study writes its own subfolder, resumed if it holds the same configuration."
            ),
        ] = Path("results"),
        seeds: Annotated[
            int | None, typer.Option(help="Seeds per method and demonstration [default: 10, or 2 with --quick].")
        ] = None,
        iterations: Annotated[
            int | None, typer.Option(help="AL/SAL iterations and RL phases (default 20; 5 with --quick).")
        ] = None,
        workers: Annotated[
            int, typer.Option(help="Worker processes; the default is this machine's core count.")
        ] = os.cpu_count() or 1,
        backend: Annotated[str, typer.Option(help="local (process pool) or dask.")] = "local",
        scheduler: Annotated[
            str | None, typer.Option(help="Dask scheduler address, e.g. tcp://host:8786 (backend dask).")
        ] = None,
        set_: Annotated[
            list[str] | None,
            typer.Option(
                "--set", help="Override a setting: key=value; corridor.key=value for the corridor (repeatable)."
            ),
        ] = None,
        list_settings: Annotated[
            bool,
            typer.Option("--list-settings", help="Print every --set key with its type, default and meaning, and exit."),
        ] = False,
        quick: Annotated[bool, typer.Option(help="A small budget for a first look.")] = False,
        force: Annotated[
            bool, typer.Option(help="Discard results of a different configuration in the study folders.")
        ] = False,
        base_seed: Annotated[int, typer.Option(help="Base seed from which every unit's seed is derived.")] = 0,
        quiet: Annotated[bool, typer.Option(help="No progress display.")] = False,
        tasks: Annotated[
            str | None, typer.Option(help="Benchmark only: comma-separated task ids (short or Gymnasium ids).")
        ] = None,
        methods: Annotated[str | None, typer.Option(help="Benchmark only: comma-separated method ids.")] = None,
        max_memory: Annotated[
            str | None,
            typer.Option(help="Refuse runs estimated to need more memory than this (4G, 512M); default: what is free."),
        ] = None,
        max_steps: Annotated[
            int | None, typer.Option(help="Refuse runs estimated to simulate more environment steps (default 1e12).")
        ] = None,
    ) -> None:
        """Reproduce Section VI (Figures 3-7), Chapter 4 (Figure 4.2) and Chapter 3 (Figures 3.4-3.8)."""
        from salrl.experiments.studies import STUDIES  # noqa: PLC0415
        from salrl.reproduce import FLAT_LAYOUT_MARKERS, ReproduceOptions, reproduce  # noqa: PLC0415

        if list_settings:
            for name, s in STUDIES.items():
                typer.echo("\n".join(settings_lines(s.config_type, s.title, "" if name == "quadrotor" else f"{name}.")))
            return

        def prepare() -> Any:
            from salrl.cli._budget import parse_size  # noqa: PLC0415
            from salrl.reproduce import resolve_configs  # noqa: PLC0415

            options = ReproduceOptions(
                study=study, out=out, seeds=seeds, iterations=iterations, workers=workers, backend=backend,
                scheduler=scheduler, sets=tuple(set_ or ()), quick=quick, force=force, base_seed=base_seed,
                progress=not quiet, tasks=_split(tasks), methods=_split(methods),
            )  # fmt: skip
            limit = None if max_memory is None else parse_size(max_memory)
            if max_steps is not None and max_steps < 1:
                raise UserError(f"--max-steps must be at least 1, got {max_steps}")
            check_budgets(options, resolve_configs(options), limit, max_steps)
            check_results_folder(out, options.studies)
            return options

        options = run_guarded(prepare)

        def go() -> Any:
            with OutputFolder(out):
                if options.workers > 1 and options.backend == "local":
                    from salrl.processes import start_worker_image  # noqa: PLC0415

                    # Only once the options hold and the folder is this run's (a command refused for either
                    # starts no process): the workers' image loads in the background while this process looks
                    # for finished units. Refused after this (a results folder of the old layout, say), the
                    # command ends the image at exit.
                    start_worker_image(options.studies)
                flat = any((out / name).exists() for name in FLAT_LAYOUT_MARKERS)
                if force and not flat:
                    _discard_reports(out, options.studies)
                return reproduce(options)

        summary = run_guarded(go, log_dir=out if out.is_dir() else None)
        run_guarded(_print_summary, summary, log_dir=out)


def _discard_reports(out: Path, studies: tuple[str, ...]) -> None:
    """``--force``: what describes the results being replaced goes first (the index, and each selected study's
    report, claims, aggregated tables and figures), so an interrupted forced run cannot leave any of it beside the
    new configuration. Each study's ``run-config.json`` and ``units/`` stay until its runner empties the folder:
    interrupted before that, the folder is the previous run minus what a resume recomputes from its units.
    ``figures/`` goes last, so that its absence means everything else derived is gone too."""
    import shutil  # noqa: PLC0415

    from salrl.experiments.runner import RUN_CONFIG_NAME, UNITS_DIRNAME, remove_run_folder  # noqa: PLC0415
    from salrl.utils import FolderLock  # noqa: PLC0415

    for name in INDEX_NAMES:
        (out / name).unlink(missing_ok=True)

    for folder in (out / name for name in studies):
        if not folder.is_dir() or folder.is_symlink():
            continue
        for entry in folder.iterdir():
            if entry.name in {FolderLock.NAME, RUN_CONFIG_NAME, UNITS_DIRNAME, "figures"}:
                continue
            if entry.is_dir() and not entry.is_symlink() and (entry / RUN_CONFIG_NAME).is_file():
                remove_run_folder(entry)  # a robustness reading: its run-config.json last
            elif entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink(missing_ok=True)
        if (folder / "figures").is_dir() and not (folder / "figures").is_symlink():
            shutil.rmtree(folder / "figures")


def _print_summary(summary: Any) -> None:
    """The final-performance table, the claims and where the files are."""
    if "quadrotor" in summary.seconds:
        console.print(_performance_table(summary.out / "quadrotor" / "results.parquet"))
    if "benchmark" in summary.seconds:
        console.print(_leaderboard_table(summary.out / "benchmark" / "leaderboard.json"))
    table = Table(title="Claims of the thesis, checked against this run", show_lines=False)
    table.add_column("id")
    table.add_column("claim")
    table.add_column("verdict")
    for claim in summary.claims:
        style = _VERDICT_STYLE.get(claim["verdict"], "")
        table.add_row(str(claim["id"]), str(claim["claim"]), Text(str(claim["verdict"]), style=style))
    console.print(table)
    timing = ", ".join(f"{k} {v:.1f} s" for k, v in summary.seconds.items())
    console.print(
        f"wrote {summary.report} and {len(summary.figures)} figure files in {summary.out} ({timing})",
        soft_wrap=True,
    )

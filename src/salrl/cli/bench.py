"""``salrl bench``: speed of the compiled core against the Python reference, Gymnasium and C; ``--scaling``: how
the study's cost grows with its size."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from rich.text import Text

from salrl.cli._common import OutputFolder, console, err_console, fail, run_guarded

__all__ = ["register"]

MAX_REPEATS = 100
"""Each repeat re-runs every measurement (seconds each); more than this is a typo, not a benchmark."""


def register(app: typer.Typer) -> None:
    @app.command("bench")
    def bench_command(
        json_: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
        repeats: Annotated[int, typer.Option(help="Runs per figure (the best is kept).")] = 3,
        pairs: Annotated[int, typer.Option(help="Interleaved kernel/C runs (the median ratio is kept).")] = 11,
        scaling: Annotated[
            bool, typer.Option("--scaling", help="Measure and plot cost growth (seeds, iterations, grid, workers).")
        ] = False,
        quick: Annotated[
            bool, typer.Option("--quick", help="With --scaling: smaller sweeps (a minute or two).")
        ] = False,
        out: Annotated[
            Path, typer.Option(help="With --scaling: folder for scaling.json, scaling.png and scaling.svg.")
        ] = Path("bench/scaling"),
    ) -> None:
        """Measure Q-learning steps per second (kernel, Python, Gymnasium, C) and one RL-baseline run; with
        --scaling, how the cost grows with seeds, iterations, trajectories, the state grid and workers."""
        if not 1 <= repeats <= MAX_REPEATS:
            fail(f"--repeats must lie in [1, {MAX_REPEATS}], got {repeats}")
        if not 1 <= pairs <= MAX_REPEATS:
            fail(f"--pairs must lie in [1, {MAX_REPEATS}], got {pairs}")
        if quick and not scaling:
            fail("--quick only applies to --scaling")
        if out.exists() and not out.is_dir():
            fail(f"--out {out} exists and is not a folder")
        progress = None if json_ else (lambda text: err_console.print(Text(f"measuring {text}…", style="dim")))
        if scaling:
            from salrl.bench.scaling import ScalingSizes, run_scaling  # noqa: PLC0415

            sizes = ScalingSizes.quick() if quick else ScalingSizes.full()

            def go() -> dict:
                with OutputFolder(out):  # one run per folder, as for every command that writes one
                    return run_scaling(out, sizes, progress=progress)

            results = run_guarded(go)
            if json_:
                print(json.dumps(results, sort_keys=True))
                return
            _scaling_table(results, out)
            return
        from salrl.bench import run_benchmark  # noqa: PLC0415

        results = run_guarded(run_benchmark, repeats=repeats, pairs=pairs, progress=progress)
        if json_:
            print(json.dumps(results, sort_keys=True))
            return
        table = Table(title="salrl bench (one core)")
        table.add_column("figure")
        table.add_column("value", justify="right")
        for key, value in results.items():
            if isinstance(value, float):
                table.add_row(key, f"{value:,.3g}")
            elif value is None:
                table.add_row(key, "n/a")
        console.print(table)


def _scaling_table(results: dict, out: Path) -> None:
    table = Table(title="salrl bench --scaling: log-log slope of cost (expected: the slope of the work)")
    for column in ("sweep", "from → to", "seconds", "slope", "expected", "µs per step"):
        table.add_column(column, justify="right" if column != "sweep" else "left")
    for key in ("seeds", "iterations", "trajectories", "grid"):
        sweep = results[key]
        x, s = sweep["x"], sweep["seconds"]
        per_step = sweep["seconds_per_million_steps"]
        table.add_row(
            key,
            f"{x[0]:g} → {x[-1]:g}",
            f"{s[0]:.3g} → {s[-1]:.3g}",
            "n/a" if sweep["slope"] is None else f"{sweep['slope']:.2f}",
            "n/a" if sweep["expected_slope"] is None else f"{sweep['expected_slope']:.2f}",
            f"{per_step[0]:.3g} → {per_step[-1]:.3g}",
        )
    console.print(table)
    workers = results["workers"]
    if "local_speedup_2" in workers:
        console.print(
            f"2 local workers: {workers['local_speedup_2']:.2f}× one in wall time (target ≥ 1.8×, start-up "
            f"included); {workers['local_cpu_ratio_2']:.2f}× the CPU time of one"
        )
    if "local_speedup_2_image_ready" in workers:
        ready = workers["local_image_ready"]["2"]
        console.print(
            f"2 local workers with their image ready (as in salrl reproduce): "
            f"{workers['local_speedup_2_image_ready']:.2f}× one; the image took {ready['image_start_s']:.2f} s"
        )
    if "machine_ceiling_2" in workers:
        console.print(
            f"the machine's own ceiling, two independent processes at once: "
            f"{workers['machine_ceiling_2']['speedup']:.2f}× one"
        )
    for n, entry in sorted((workers.get("dask") or {}).items()):
        line = f"dask, {n} worker(s): {entry['wall_s']:.2f} s wall for {workers['units']} units"
        if "task_overhead_s" in entry:
            line += (f"; overhead per task {1e3 * entry['task_overhead_s']:.2f} ms, "
                     f"per runner unit {1e3 * entry['runner_unit_overhead_s']:.2f} ms")  # fmt: skip
        console.print(line)
    console.print(f"wrote {out / 'scaling.json'}, {out / 'scaling.png'}, {out / 'scaling.svg'}")

"""``salrl demo``: generate the PD demonstrations of Section V.B and inspect trajectory files.

* ``salrl demo generate --controller overdamped|oscillated --out FILE [--seed N]
  [--trajectories 2000] [--set key=value ...]`` runs eq. 7's PD controller (Table 3) from every
  one of the 231 initial states in turn (SEED-NOTES item 7) and writes the file format of
  ``docs/file-formats.md``. ``--set`` overrides :class:`~salrl.envs.quadrotor.QuadrotorConfig`
  fields (``--set physics=fixed-pair --set action_rpm=5275,5425``).
* ``salrl demo info FILE [--json]`` reports the counts, horizon, initial-state coverage, the
  performance M of eq. 9 (mean tracking error M_τ, eq. 10), boundary crossings, the recorded
  controller metadata and the number of initial states from which leaving the range is
  unavoidable (SEED-NOTES item 8). Boundary crossings are the steps whose recorded reward equals
  the configuration's ``crash_reward`` (−100 by default): the environment's other rewards,
  −|Z_target − Z|, lie in [−(n_z − 1), 0], so the two cannot be confused unless ``crash_reward``
  is set inside that interval, which ``info`` then reports as ambiguous.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import typer
from rich.table import Table

from salrl.cli._common import UserError, console, quadrotor_env, run_guarded, warn
from salrl.settings import apply_overrides

if TYPE_CHECKING:
    from salrl.data.trajectories import TrajectoryDataset
    from salrl.envs.quadrotor import QuadrotorConfig

__all__ = ["register", "demo_app", "dataset_summary"]

QUADROTOR_ID = "salrl/Quadrotor1D-v0"
CONTINUOUS_ID = "salrl/Quadrotor1DContinuous-v0"
_MAX_LISTED = 12

demo_app = typer.Typer(
    help="Generate the PD demonstrations (Section V.B) and inspect trajectory files.",
    no_args_is_help=True,
    add_completion=False,
)


def register(app: typer.Typer) -> None:
    """Add the ``demo`` command group to the ``salrl`` app."""
    app.add_typer(demo_app, name="demo")


_warn = warn
_MAX_ANALYSED_STATES = 10**6
"""``demo info`` analyses the unavoidable states of environments up to this size (a file may claim any)."""


def _quadrotor_config(env_config: dict[str, Any]) -> tuple[QuadrotorConfig | None, list[str]]:
    """The file's QuadrotorConfig and any PhysicsWarning text, or (None, reason)."""
    from salrl.envs.quadrotor import QuadrotorConfig  # noqa: PLC0415

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            config = QuadrotorConfig.from_dict(env_config)
        except (TypeError, ValueError) as exc:
            return None, [f"env_config is not a valid quadrotor configuration: {exc}"]
    return config, [str(w.message) for w in caught]


def _cells_of(dataset: TrajectoryDataset) -> TrajectoryDataset:
    """A continuous-quadrotor file's trajectories with the cell of every recorded (z, ż), which coverage, M
    (eq. 10 counts bins) and the unavoidable states read."""
    from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine  # noqa: PLC0415

    config, problems = _quadrotor_config(dataset.env_config)
    if config is None:
        raise ValueError(f"{dataset.env_id!r}: {problems[0]}")
    if dataset.states.ndim != 3 or dataset.states.shape[2] != 2:
        raise ValueError(f"{dataset.env_id!r}: observations must be (z, ż) pairs, got shape {dataset.states.shape}")
    return ContinuousQuadrotorEngine(config).trajectories(dataset)


def dataset_summary(dataset: TrajectoryDataset, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """Everything ``salrl demo info`` reports, as a JSON-able dict."""
    from salrl.demos.unavoidable import unavoidable_initial_states  # noqa: PLC0415
    from salrl.envs.quadrotor import TrackingError  # noqa: PLC0415

    if dataset.n_states is None and dataset.env_id == CONTINUOUS_ID:
        dataset = _cells_of(dataset)
    if dataset.n_states is None:
        # coverage is counted over discrete start states; a float-observation file has none to count
        raise ValueError(f"{dataset.env_id!r}: the trajectories record continuous states, not discrete ones")
    # Counted over the states that occur, not allocated by the file's claimed n_states (which may be huge).
    _, occurring = np.unique(dataset.initial_states.astype(np.int64), return_counts=True)
    missing = dataset.n_states - occurring.size
    summary: dict[str, Any] = {
        "env_id": dataset.env_id,
        "format_version": None if meta is None else meta.get("version"),
        "created_by": None if meta is None else meta.get("created_by"),
        "n_trajectories": dataset.n_trajectories,
        "horizon": dataset.horizon,
        "min_length": int(dataset.lengths.min()),
        "n_states": dataset.n_states,
        "n_actions": dataset.n_actions,
        "coverage": {
            "states_started": int(occurring.size),
            "n_states": dataset.n_states,
            "min_per_state": 0 if missing else int(occurring.min()),
            "max_per_state": int(occurring.max()),
        },
        "metadata": dataset.metadata,
        "performance_M": None,
        "crossings": None,
        "unavoidable": None,
        "notes": [],
    }
    notes: list[str] = summary["notes"]
    if dataset.env_id not in (QUADROTOR_ID, CONTINUOUS_ID):
        notes.append(
            f"environment {dataset.env_id!r} is not the quadrotor: M, crossings and unavoidable states not computed"
        )
        return summary
    config, config_notes = _quadrotor_config(dataset.env_config)
    notes.extend(config_notes)
    if config is None:
        return summary
    if config.n_states != dataset.n_states:
        notes.append(f"n_states {dataset.n_states} disagrees with the env config's {config.n_states}")
        return summary
    measure = TrackingError(config.target_z_bin, config.n_v_bins)(dataset)
    summary["performance_M"] = {
        "mean": float(measure.mean()),
        "min": float(measure.min()),
        "max": float(measure.max()),
        "equation": "eq. 9 (mean over trajectories of eq. 10's M_tau)",
    }
    if dataset.rewards is None:
        notes.append("no rewards recorded: boundary crossings cannot be counted")
    else:
        valid = np.arange(dataset.horizon)[None, :] < dataset.lengths[:, None]
        crashed = (dataset.rewards == config.crash_reward) & valid
        per_trajectory = crashed.sum(axis=1)
        summary["crossings"] = {
            "steps": int(crashed.sum()),
            "trajectories": int(np.count_nonzero(per_trajectory)),
            "detected_by": f"reward == crash_reward ({config.crash_reward:g})",
        }
        if -(config.n_z_bins - 1) <= config.crash_reward <= 0:
            notes.append("crash_reward lies among the tracking rewards: the crossing count is ambiguous")
    if config.n_states > _MAX_ANALYSED_STATES:
        notes.append(f"{config.n_states} states: too many to analyse the unavoidable initial states")
        return summary
    try:
        result = unavoidable_initial_states(config)
    except ValueError as exc:
        notes.append(str(exc))
    else:
        doomed_starts = np.isin(dataset.initial_states, result.doomed)
        summary["unavoidable"] = {
            "n_doomed": result.n_doomed,
            "n_undetermined": int(result.undetermined.size),
            "n_partly_doomed": int(result.partly_doomed.size),
            "doomed_bins": [list(b) for b in result.as_bins(result.doomed)],
            "trajectories_from_doomed_states": int(np.count_nonzero(doomed_starts)),
        }
    return summary


def _print_summary(path: Path, s: dict[str, Any]) -> None:
    table = Table(title=str(path), show_header=False, title_justify="left")
    table.add_column("item", style="bold")
    table.add_column("value")
    table.add_row(
        "environment", f"{s['env_id']}  (format v{s['format_version']}, {s['created_by'] or 'unknown writer'})"
    )
    table.add_row("trajectories", f"{s['n_trajectories']} × horizon {s['horizon']} (shortest {s['min_length']})")
    cov = s["coverage"]
    table.add_row(
        "initial states",
        f"{cov['states_started']} of {cov['n_states']} start a trajectory; "
        f"{cov['min_per_state']}–{cov['max_per_state']} per state",
    )
    if s["performance_M"] is not None:
        m = s["performance_M"]
        table.add_row(
            "performance M (eq. 9)", f"{m['mean']:.2f}  (M_τ from {m['min']:.0f} to {m['max']:.0f}; lower is better)"
        )
    if s["crossings"] is not None:
        c = s["crossings"]
        table.add_row(
            "boundary crossings", f"{c['steps']} steps in {c['trajectories']} trajectories ({c['detected_by']})"
        )
    if s["unavoidable"] is not None:
        u = s["unavoidable"]
        shown = ", ".join(f"({z},{v})" for z, v in u["doomed_bins"][:_MAX_LISTED])
        if len(u["doomed_bins"]) > _MAX_LISTED:
            shown += f", … ({len(u['doomed_bins']) - _MAX_LISTED} more)"
        text = f"{u['n_doomed']}" + (f": (Z, Ż) = {shown}" if shown else "")
        text += f"; {u['trajectories_from_doomed_states']} trajectories start in one"
        if u["n_partly_doomed"]:
            text += f"; {u['n_partly_doomed']} more are doomed from part of their bin"
        if u["n_undetermined"]:
            text += f"; {u['n_undetermined']} undetermined"
        table.add_row("unavoidable initial states (SEED-NOTES 8)", text)
    for key, value in s["metadata"].items():
        table.add_row(f"metadata.{key}", str(value))
    console.print(table)
    for note in s["notes"]:
        _warn(note)


@demo_app.command("generate")
def generate(
    controller: str = typer.Option(..., "--controller", "-c", help="overdamped (good) or oscillated (bad), Table 3."),
    out: Path = typer.Option(..., "--out", "-o", help="File to write (.npz, docs/file-formats.md)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the numpy Generator (resets after leaving the range)."),
    trajectories: int = typer.Option(2000, "--trajectories", "-n", help="Number of trajectories (SEED-NOTES item 7)."),
    set_: list[str] = typer.Option(None, "--set", help="Override a QuadrotorConfig field: key=value (repeatable)."),
    reading: str = typer.Option(
        "literal", "--reading", help="Eq. 7 reading: literal or deviation (SEED-NOTES item 6)."
    ),
    tie_action: int = typer.Option(0, "--tie-action", help="Action on an exact tie under the deviation reading."),
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite an existing file."),
    max_memory: str = typer.Option(
        None, "--max-memory", help="Refuse files estimated to need more memory than this (4G, 512M)."
    ),
    env: str = typer.Option(
        "quadrotor", "--env", help="quadrotor (cells) or quadrotor-continuous (float (z, ż) observations)."
    ),
    pd_on: str = typer.Option(
        "state", "--pd-on", help="quadrotor-continuous: the PD reads the state (default) or its bin centre."
    ),
) -> None:
    """Run a PD demonstrator from every initial state in turn and save the trajectories."""
    run_guarded(
        _generate, controller, out, seed, trajectories, set_, reading, tie_action, force, max_memory, env, pd_on
    )


def _generate(
    controller: str,
    out: Path,
    seed: int,
    trajectories: int,
    set_: list[str] | None,
    reading: str,
    tie_action: int,
    force: bool,
    max_memory: str | None,
    env: str = "quadrotor",
    pd_on: str = "state",
) -> None:
    from salrl.cli._budget import check_budget, demo_budget, parse_size  # noqa: PLC0415
    from salrl.data.io import save_dataset  # noqa: PLC0415
    from salrl.demos.pd import generate_demonstration, pd_controller  # noqa: PLC0415
    from salrl.envs.quadrotor import QuadrotorConfig, TrackingError  # noqa: PLC0415
    from salrl.seeding import check_seed  # noqa: PLC0415

    if trajectories < 1:
        raise UserError(f"--trajectories must be at least 1, got {trajectories}")
    short = quadrotor_env(env)
    if short is None:
        raise UserError(f"--env must be quadrotor or quadrotor-continuous, got {env!r}")
    continuous = short == "quadrotor-continuous"
    if pd_on not in ("state", "bin-centre"):
        raise UserError(f"--pd-on must be state or bin-centre, got {pd_on!r}")
    if pd_on != "state" and not continuous:
        raise UserError("--pd-on applies to --env quadrotor-continuous (on the tabular quadrotor the PD reads bins)")
    check_seed(seed, "--seed")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise UserError(f"cannot write {out}: folder {folder} does not exist")
    if out.is_dir():
        raise UserError(f"cannot write {out}: it is a folder")
    if (out.exists() or out.is_symlink()) and not force:
        raise UserError(f"{out} exists; pass --force to overwrite it")
    if out.exists() and not out.is_file():
        raise UserError(f"cannot write {out}: it exists and is not a regular file")
    pd = pd_controller(controller, reading=reading, tie_action=tie_action)
    config = apply_overrides(QuadrotorConfig(), set_)
    limit = None if max_memory is None else parse_size(max_memory)
    budget = demo_budget(trajectories, config.horizon, config.n_states, float_observations=continuous)
    check_budget(budget, limit, None)  # steps: as memory
    rng = np.random.default_rng(seed)
    if continuous:
        from salrl.demos.continuous import generate_continuous_demonstration  # noqa: PLC0415

        on: Literal["state", "bin-centre"] = "bin-centre" if pd_on == "bin-centre" else "state"
        recorded = generate_continuous_demonstration(pd, rng, config, trajectories, on=on)
        m = TrackingError(config.target_z_bin, config.n_v_bins)(recorded)  # over the cells, as the tabular M
        dataset = recorded.to_float_dataset()
    else:
        dataset = generate_demonstration(pd, rng, config, n_trajectories=trajectories)
        m = TrackingError(config.target_z_bin, config.n_v_bins)(dataset)
    dataset = dataclasses.replace(
        dataset,
        metadata={**dataset.metadata, "seed": seed, "n_trajectories": trajectories, "generator": "salrl demo generate"},
    )
    # Without --force the file is created exclusively: of two runs writing one file, exactly one succeeds.
    save_dataset(dataset, out, exclusive=not force)
    console.print(
        f"wrote {out}: {dataset.n_trajectories} trajectories × {dataset.horizon} steps, "
        f"controller {pd.name} ({dataset.metadata.get('demo')}), seed {seed}, M = {m.mean():.2f}",
        soft_wrap=True,
    )


@demo_app.command("info")
def info(
    file: Path = typer.Argument(..., help="A trajectory file (docs/file-formats.md)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Summarise a trajectory file: coverage, performance M, crossings, unavoidable states."""
    run_guarded(_info, file, as_json)


def _info(file: Path, as_json: bool) -> None:
    from salrl.data.io import load_dataset, read_meta  # noqa: PLC0415

    dataset = load_dataset(file)
    meta = read_meta(file)
    summary = dataset_summary(dataset, meta)
    summary["file"] = str(file)
    if as_json:
        typer.echo(json.dumps(summary, default=lambda v: v.item() if isinstance(v, np.generic) else str(v)))
    else:
        _print_summary(file, summary)

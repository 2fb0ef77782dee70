"""Run many independent units of an experiment, in parallel, resumably, with bit-identical results.

A *unit* is one (method, demonstration, seed index) cell of an experiment. ``run_units`` calls a
user-supplied ``unit_fn(unit, config, seed_sequence) -> UnitResult`` once per unit, on one of two
backends, and writes each finished unit to disk as soon as it completes::

    out_dir/
        run-config.json           canonical JSON of the configuration, its sha256 and the base seed
        units/<key>.parquet       the unit's long-format rows (one row per iteration, say)
        units/<key>.npz           the unit's arrays (final policies, ...)
        results.parquet           every unit's rows, merged and sorted, written once all are done

Guarantees:

* **Determinism.** A unit's randomness comes only from ``Unit.seed(base_seed)``, a
  ``numpy.random.SeedSequence`` derived from the base seed and the unit's own fields, never from
  the order in which units run. The same base seed therefore gives bit-identical files whatever
  the number of workers or the backend.
* **Resumability.** Every file is written atomically (a temporary file in the same folder, then
  ``os.replace``) by the parent process, so an interrupted run (Ctrl-C, a crash, a lost node)
  leaves only complete units behind; running the same command again skips them. A folder that
  holds results of a *different* configuration is refused (:class:`ConfigMismatchError`) unless
  ``force=True``.
* **Failure.** A unit whose function raises stops the run: pending units are cancelled, units
  already running are allowed to finish and are kept, then :class:`UnitFailedError` names the
  failing unit (the original exception is its ``__cause__``). If no unit finished, the run leaves
  ``out_dir`` as it found it (its ``run-config.json`` and empty ``units/`` are removed again).
* **One run per folder.** ``out_dir`` is locked (:class:`~salrl.utils.FolderLock`) for the whole
  call; a second run is refused with :class:`~salrl.utils.FolderLockedError`, naming the holder.
  A non-empty folder that is not a salrl run folder (no ``run-config.json``, and anything but the
  lock, ``units/`` and interrupted temporaries) is refused (:class:`OutputFolderError`), with
  or without ``force``; ``force`` empties a run folder before anything is computed, so nothing of
  the previous run can be mistaken for the new one's.
* **Validated resume.** Every finished unit is checked before it is skipped: its ``.parquet``
  must read, hold the columns the other units of its method hold, and its ``.npz`` must be an
  intact archive. A damaged unit is deleted and recomputed, with a :class:`DamagedUnitWarning`
  naming it; temporary files of interrupted writes are removed.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import time
import uuid
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, BinaryIO, Literal, TypeVar

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from salrl.data.formats import npz_members
from salrl.processes import ignore_interrupts, interrupts_deferred, spawn_pool, stop_pool
from salrl.seeding import check_seed, derive_seed, seed_key
from salrl.utils import FolderLock, atomic_write, is_atomic_temporary

R = TypeVar("R")

__all__ = [
    "ConfigMismatchError",
    "DamagedUnitWarning",
    "OutputFolderError",
    "RunSummary",
    "Unit",
    "UnitFailedError",
    "UnitFn",
    "UnitResult",
    "canonical_json",
    "load_unit_arrays",
    "map_on_workers",
    "remove_run_folder",
    "run_units",
    "warm_workers",
]

RUN_CONFIG_NAME = "run-config.json"
RESULTS_NAME = "results.parquet"
UNITS_DIRNAME = "units"
RUN_CONFIG_FORMAT = 1

SORT_COLUMNS = ("method", "demo", "seed", "iteration")
"""``results.parquet`` is sorted by those of these columns that are present, in this order."""

_NAME_RE = re.compile(r"[A-Za-z0-9]+(?:[._-][A-Za-z0-9]+)*")


class ConfigMismatchError(ValueError):
    """``out_dir`` already holds results of a different configuration (or base seed)."""


class OutputFolderError(OSError):
    """``out_dir`` cannot be created or written to."""


class UnitFailedError(RuntimeError):
    """A unit's function raised; the original exception is the ``__cause__``."""


class DamagedUnitWarning(UserWarning):
    """A finished unit's files were damaged (truncated, unreadable, wrong columns); it is recomputed."""


RUN_FOLDER_NAMES = frozenset(
    {RUN_CONFIG_NAME, RESULTS_NAME, UNITS_DIRNAME, FolderLock.NAME, "manifest.json", "traces.npz", "study.npz",
     "figures", "claims.json", "report.md", "report.html", "advantage.json", "summary.json", "leaderboard.json",
     "leaderboard.csv", "leaderboard.md", "probability_of_improvement.csv", "verdicts.parquet"}
)  # fmt: skip
"""What a salrl study folder may hold (``salrl reproduce`` recognises the old flat layout by these names); a
folder without run-config.json may hold only the lock, ``units/`` and temporaries (:func:`_check_run_folder`)."""


# --------------------------------------------------------------------------------------------
# Units and their results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, order=True)
class Unit:
    """One independent cell of an experiment: a method run on a demonstration with one seed."""

    method: str
    """Name of the method, e.g. ``"sal"``; letters, digits and single ``.``, ``_``, ``-`` separators."""
    demo: str
    """Name of the demonstration set, e.g. ``"bad"``; same alphabet as ``method``."""
    seed_index: int
    """Index of the repetition, 0, 1, 2, ...; together with the base seed it fixes the unit's randomness."""

    def __post_init__(self) -> None:
        for name in ("method", "demo"):
            value = getattr(self, name)
            if not isinstance(value, str) or not _NAME_RE.fullmatch(value):
                raise ValueError(
                    f"unit {name} {value!r} must be letters and digits, optionally joined by single "
                    "'.', '_' or '-' (it is part of file names and of the unit key)"
                )
        if isinstance(self.seed_index, bool) or not isinstance(self.seed_index, (int, np.integer)):
            raise ValueError(f"seed_index must be an integer, got {self.seed_index!r}")
        if self.seed_index < 0:
            raise ValueError(f"seed_index must be non-negative, got {self.seed_index}")
        object.__setattr__(self, "seed_index", int(self.seed_index))

    @property
    def key(self) -> str:
        """Stable, unique, file-name-safe identifier, e.g. ``"sal__bad__s003"``."""
        return f"{self.method}__{self.demo}__s{self.seed_index:03d}"

    def spawn_key(self) -> tuple[int, ...]:
        """The ``SeedSequence`` spawn key: (crc32 of method, crc32 of demo, seed index)."""
        return seed_key(self.method, self.demo, self.seed_index)

    def seed(self, base_seed: int) -> np.random.SeedSequence:
        """The unit's ``SeedSequence``: a function of ``base_seed`` and the unit's fields only."""
        return derive_seed(base_seed, self.method, self.demo, self.seed_index)


@dataclass(frozen=True, eq=False)
class UnitResult:
    """What a unit function returns."""

    rows: pa.Table
    """Long-format rows (e.g. one per iteration). The runner adds ``method``, ``demo`` and
    ``seed_index`` columns if absent (and checks them if present)."""
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    """Named arrays (e.g. final policies), saved to ``<key>.npz``; no object dtypes."""
    seconds: float = 0.0
    """Wall-clock seconds of the unit in its worker; measured and filled in by the runner."""


UnitFn = Callable[[Unit, Mapping[str, Any], np.random.SeedSequence], UnitResult]
"""``unit_fn(unit, config, seed_sequence) -> UnitResult``: a picklable top-level function."""


@dataclass(frozen=True)
class RunSummary:
    """What :func:`run_units` did."""

    units_run: int
    """Units computed by this call."""
    units_skipped: int
    """Units found already finished in ``out_dir`` and not recomputed."""
    seconds_per_unit: dict[str, float]
    """Worker wall-clock seconds of each unit run by this call, by unit key."""
    total_seconds: float
    """Wall-clock seconds of the whole call, merging included."""
    results_path: Path
    """The merged ``results.parquet``."""


def _execute_unit(
    unit_fn: UnitFn, unit: Unit, config: Mapping[str, Any], seed_sequence: np.random.SeedSequence
) -> UnitResult:
    """Worker-side wrapper: call ``unit_fn``, check its result, and record its wall time."""
    start = time.perf_counter()
    result = unit_fn(unit, config, seed_sequence)
    seconds = time.perf_counter() - start
    if not isinstance(result, UnitResult):
        raise TypeError(f"unit_fn must return a UnitResult, got {type(result).__name__}")
    return replace(result, seconds=seconds)


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


def canonical_json(config: Mapping[str, Any]) -> str:
    """The canonical JSON text of ``config``: sorted keys, no spaces, UTF-8, no NaN/infinity."""
    if not isinstance(config, Mapping):
        raise TypeError(f"config must be a mapping, got {type(config).__name__}")
    try:
        return json.dumps(dict(config), sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"config must be JSON-serialisable (str keys, finite numbers): {exc}") from exc


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _check_base_seed(base_seed: int) -> None:
    check_seed(base_seed, "base_seed")


def _first_difference(old: Any, new: Any, path: str = "") -> str | None:
    """Dotted path of the first (in sorted-key order) place where two JSON values differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new)):
            sub = f"{path}.{k}" if path else k
            if k not in old or k not in new:
                return sub
            found = _first_difference(old[k], new[k], sub)
            if found is not None:
                return found
        return None
    if isinstance(old, list) and isinstance(new, list):
        for i, (a, b) in enumerate(zip(old, new)):
            found = _first_difference(a, b, f"{path}[{i}]")
            if found is not None:
                return found
        return None if len(old) == len(new) else f"{path}[{min(len(old), len(new))}]"
    # JSON distinguishes 1, 1.0 and true, which Python's == does not.
    return None if type(old) is type(new) and old == new else (path or "<root>")


def _lookup(value: Any, path: str) -> str:
    """Short repr of the value at a path made by :func:`_first_difference` ("absent" if none)."""
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        if part.startswith("[") and isinstance(value, list) and int(part[1:-1]) < len(value):
            value = value[int(part[1:-1])]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            return "absent"
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 40 else text[:37] + "..."


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def _unit_paths(out_dir: Path, unit: Unit) -> tuple[Path, Path]:
    folder = Path(out_dir) / UNITS_DIRNAME
    return folder / f"{unit.key}.parquet", folder / f"{unit.key}.npz"


def _is_finished(out_dir: Path, unit: Unit) -> bool:
    rows_path, arrays_path = _unit_paths(out_dir, unit)
    return rows_path.is_file() and arrays_path.is_file()


def _unit_damage(out_dir: Path, unit: Unit) -> tuple[str, list[str] | None]:
    """Why a finished unit's files cannot be used ("" if they can), and its rows' column names."""
    rows_path, arrays_path = _unit_paths(out_dir, unit)
    try:
        columns = pq.read_table(rows_path).column_names
    except (OSError, pa.ArrowException, ValueError) as exc:
        return f"{rows_path.name} is unreadable ({' '.join(str(exc).split())[:200]})", None
    try:
        npz_members(arrays_path)  # a member claiming more data than it holds is refused before any allocation
        with zipfile.ZipFile(arrays_path) as zf:
            bad = zf.testzip()
        if bad is not None:
            return f"{arrays_path.name}: member {bad} fails its checksum", columns
        with np.load(arrays_path, allow_pickle=False) as data:
            for name in data.files:
                data[name]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, MemoryError) as exc:
        return f"{arrays_path.name} is unreadable ({' '.join(str(exc).split())[:200]})", columns
    return "", columns


def _finished_units(out_dir: Path, units: list[Unit]) -> set[Unit]:
    """The units whose files are present and sound; damaged ones are deleted (and reported) to be recomputed."""
    present = [u for u in units if _is_finished(out_dir, u)]
    checked = {u: _unit_damage(out_dir, u) for u in present}
    # Units of one method come from one function: their rows have one set of columns. A unit that differs from
    # the most common set of its method was written by something else (or damaged) and would break the merge.
    by_method: dict[str, list[tuple[str, ...]]] = {}
    for u, (_, columns) in checked.items():
        if columns is not None:
            by_method.setdefault(u.method, []).append(tuple(sorted(columns)))
    usual = {m: max(set(sets), key=sets.count) for m, sets in by_method.items()}
    finished = set()
    for u, (damage, columns) in checked.items():
        if not damage and columns is not None and tuple(sorted(columns)) != usual[u.method]:
            damage = f"{u.key}.parquet has columns {sorted(columns)}, not those of the other {u.method} units"
        if damage:
            warnings.warn(f"unit {u.key} is damaged ({damage}); recomputing it", DamagedUnitWarning, stacklevel=3)
            for path in _unit_paths(out_dir, u):
                with suppress(FileNotFoundError):
                    path.unlink()
        else:
            finished.add(u)
    return finished


def _write_bytes(data: bytes, fh: BinaryIO) -> None:
    fh.write(data)


def _copy_shared_units(out_dir: Path, units: list[Unit], reuse_from: Callable[[Unit], Path | None]) -> set[Unit]:
    """Copy the sound finished files of ``units`` that ``reuse_from`` finds elsewhere (arrays first, rows last,
    each atomically, as :func:`_write_unit` writes them); return the units copied."""
    copied = set()
    for unit in units:
        source = reuse_from(unit)
        if source is None or not _is_finished(source, unit) or _unit_damage(source, unit)[0]:
            continue
        for src, dst in zip(_unit_paths(source, unit)[::-1], _unit_paths(out_dir, unit)[::-1], strict=True):
            atomic_write(dst, partial(_write_bytes, src.read_bytes()))
        copied.add(unit)
    return copied


def _write_unit(out_dir: Path, unit: Unit, result: UnitResult) -> None:
    """Save one unit's arrays, then its rows (the rows file last: both present means finished)."""
    if not isinstance(result.rows, pa.Table):
        raise TypeError(f"unit {unit.key}: UnitResult.rows must be a pyarrow.Table, got {type(result.rows).__name__}")
    arrays = {}
    for name, arr in result.arrays.items():
        arr = np.asarray(arr)
        if arr.dtype.hasobject:
            raise TypeError(
                f"unit {unit.key}: array {name!r} has an object dtype, which cannot be saved without pickle"
            )
        arrays[str(name)] = arr
    rows = result.rows
    rows_path, arrays_path = _unit_paths(out_dir, unit)
    atomic_write(arrays_path, lambda f: np.savez(f, **arrays))  # type: ignore[arg-type]  # stubs: **arrays as allow_pickle
    atomic_write(rows_path, lambda f: pq.write_table(rows, f))


def load_unit_arrays(out_dir: Path, unit: Unit) -> dict[str, np.ndarray]:
    """The arrays a finished unit saved (``np.load`` with ``allow_pickle=False``)."""
    _, arrays_path = _unit_paths(Path(out_dir), unit)
    if not arrays_path.is_file():
        raise FileNotFoundError(f"unit {unit.key} has no saved arrays in {Path(out_dir)} (expected {arrays_path})")
    with np.load(arrays_path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def _merge_results(out_dir: Path, units: list[Unit], sort_columns: Sequence[str]) -> Path:
    """Concatenate the units' rows in key order, sort them, and write ``results.parquet``."""
    tables = [pq.read_table(_unit_paths(out_dir, u)[0]) for u in sorted(units)]
    merged = pa.concat_tables(tables, promote_options="default")
    sort_keys = [(c, "ascending") for c in sort_columns if c in merged.column_names]
    merged = merged.sort_by(sort_keys)  # stable, and the input order is fixed too
    path = Path(out_dir) / RESULTS_NAME
    atomic_write(path, lambda f: pq.write_table(merged, f))
    return path


def _check_run_folder(out_dir: Path) -> None:
    """Refuse a non-empty folder that is not a salrl run folder (whatever ``force`` says: it is someone's data)."""
    if not out_dir.is_dir() or (out_dir / RUN_CONFIG_NAME).is_file():
        return
    # A run writes run-config.json before anything else and --force removes it last, so a folder without it holds
    # nothing of a run's but its lock, the temporaries of an interrupted write and units/ (refused later with its
    # own message): a report.md or figures/ there is the user's, however salrl-like its name.
    allowed = {FolderLock.NAME, UNITS_DIRNAME}
    foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in allowed and not is_atomic_temporary(p.name))
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise OutputFolderError(
            errno.ENOTEMPTY,
            f"{out_dir} is not empty and is not a salrl run folder (it holds {shown}); refusing to write into it, "
            "even with --force: choose an empty or new output folder",
        )


def _clear_run_folder(out_dir: Path, keep_lock: bool = True) -> None:
    """``force``: remove everything the previous run left in its folder (but the lock), before anything runs."""
    # run-config.json goes last: a clearing cut short leaves a folder that is still recognisably a run's.
    for entry in sorted(out_dir.iterdir(), key=lambda p: p.name == RUN_CONFIG_NAME):
        if keep_lock and entry.name == FolderLock.NAME:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def remove_run_folder(out_dir: Path) -> None:
    """Remove a run folder that no run holds, its ``run-config.json`` last, so that a removal cut short leaves a
    folder still recognisably a run's (which its runner clears or resumes), never one refused as foreign."""
    _clear_run_folder(out_dir, keep_lock=False)
    out_dir.rmdir()


def _remove_temporaries(out_dir: Path) -> None:
    """Temporary files of atomic writes interrupted by a kill (no one else writes here: we hold the lock)."""
    for root, _, files in os.walk(out_dir):
        for name in files:
            if is_atomic_temporary(name):
                with suppress(OSError):
                    (Path(root) / name).unlink()


def _prepare_out_dir(out_dir: Path) -> None:
    """Create ``out_dir`` and check that files can be written in it, or raise OutputFolderError."""
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputFolderError(errno.ENOTDIR, f"output folder {out_dir} exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".salrl-write-test.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        probe.touch(exist_ok=False)
        probe.unlink()
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise OutputFolderError(exc.errno, f"cannot write to output folder {out_dir}: {reason}") from exc


def _check_or_write_run_config(
    out_dir: Path, text: str, sha: str, base_seed: int, unit_fn: UnitFn, force: bool
) -> None:
    """Refuse a folder holding another configuration's results (or clear it, if ``force``)."""
    config_path = out_dir / RUN_CONFIG_NAME
    units_dir = out_dir / UNITS_DIRNAME
    if not force:
        if config_path.exists():
            try:
                if config_path.stat().st_size > 64 * 1024 * 1024:
                    raise ValueError("larger than 64 MiB")
                recorded = json.loads(config_path.read_text(encoding="utf-8"))
                old_config, old_sha, old_seed = recorded["config"], recorded["sha256"], recorded["base_seed"]
            except (OSError, ValueError, KeyError, TypeError, RecursionError) as exc:
                reason = " ".join(str(exc).split())[:200]
                raise ConfigMismatchError(
                    f"{config_path} is unreadable ({type(exc).__name__}: {reason}); use --force (force=True) to "
                    f"discard the results in {out_dir}"
                ) from None
            if old_sha != sha:
                new_config = json.loads(text)
                where = _first_difference(old_config, new_config) or "<unknown>"
                raise ConfigMismatchError(
                    f"{out_dir} holds results of another configuration: first differing key {where!r} "
                    f"({_lookup(old_config, where)} there, {_lookup(new_config, where)} now); "
                    "use another output folder, or --force (force=True) to discard them"
                )
            if old_seed != base_seed:
                raise ConfigMismatchError(
                    f"{out_dir} holds results of another configuration: first differing key 'base_seed' "
                    f"({old_seed} there, {base_seed} now); use another output folder, or --force (force=True) to "
                    "discard them"
                )
            return
        if units_dir.is_dir() and any(units_dir.iterdir()):
            raise ConfigMismatchError(
                f"{out_dir} holds unit results but no {RUN_CONFIG_NAME}; use --force (force=True) to discard them"
            )
    else:
        _clear_run_folder(out_dir)
    record = {
        "format_version": RUN_CONFIG_FORMAT,
        "sha256": sha,
        "base_seed": int(base_seed),
        "unit_fn": f"{getattr(unit_fn, '__module__', '?')}.{getattr(unit_fn, '__qualname__', repr(unit_fn))}",
        "config": json.loads(text),
    }
    payload = (json.dumps(record, indent=2, sort_keys=True, ensure_ascii=False) + "\n").encode("utf-8")
    atomic_write(config_path, lambda f: f.write(payload))


# --------------------------------------------------------------------------------------------
# Progress display
# --------------------------------------------------------------------------------------------


@contextmanager
def _progress(enabled: bool, total: int, done: int) -> Iterator[Callable[[Unit, float], None]]:
    """Yield ``advance(unit, seconds)``; show a rich progress bar on stderr if ``enabled``."""
    if not enabled:
        yield lambda unit, seconds: None
        return
    from rich.console import Console  # noqa: PLC0415  (only when progress is shown: rich is slow to import)
    from rich.progress import (  # noqa: PLC0415
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("units"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("last {task.fields[last]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=False,
    )
    with bar:
        task = bar.add_task("units", total=total, completed=done, last="-")
        yield lambda unit, seconds: bar.update(task, advance=1, last=f"{unit.key} {seconds:.1f}s")


# --------------------------------------------------------------------------------------------
# Backends
# --------------------------------------------------------------------------------------------

Job = tuple[Unit, np.random.SeedSequence]
OnDone = Callable[[Unit, UnitResult], None]


def _run_in_process(jobs: list[Job], unit_fn: UnitFn, config: Mapping[str, Any], on_done: OnDone) -> None:
    for unit, seq in jobs:
        try:
            result = _execute_unit(unit_fn, unit, config, seq)
        except Exception as exc:
            raise UnitFailedError(f"unit {unit.key} failed: {type(exc).__name__}: {exc}") from exc
        on_done(unit, result)


def _worker_init() -> None:
    ignore_interrupts()
    # A configuration's warnings (an uncontrollable physics, say) were shown once by the parent when it built the
    # configuration; every worker rebuilding it would print them again, once per process.
    from salrl.envs.quadrotor.config import PhysicsWarning  # noqa: PLC0415

    warnings.simplefilter("ignore", PhysicsWarning)


class _WarmPool:
    """The pool of a :func:`warm_workers` block, started on first use."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool: Any = None

    def get(self) -> Any:
        if self.pool is None:
            self.pool = spawn_pool(self.workers, initializer=_worker_init)
        return self.pool

    def stop(self) -> None:
        if self.pool is not None:
            stop_pool(self.pool)
            self.pool = None


_WARM: list[_WarmPool] = []


@contextmanager
def warm_workers(workers: int) -> Iterator[None]:
    """Run every local-pool :func:`run_units` call inside the block on one pool of ``workers`` processes.

    The pool starts on first use and stops at the block's end. Its workers keep their imports and their loaded
    kernels from one run to the next, so that each run after the first does not pay them again
    (``salrl reproduce`` runs its studies, and the robustness study its readings, in one block). Results do
    not depend on which process computes a unit. A Ctrl-C or a dead worker stops the pool; a later run in the
    block starts a new one.
    """
    warm = _WarmPool(int(workers))
    _WARM.append(warm)
    try:
        yield
    except BaseException:
        warm.stop()
        raise
    finally:
        _WARM.remove(warm)
        if warm.pool is not None:
            warm.pool.shutdown(wait=True)


def map_on_workers(fn: Callable[[Any], R], items: Sequence[Any]) -> list[R]:
    """``[fn(item) for item in items]``, computed on the pool of the enclosing :func:`warm_workers` block when it
    has more than one worker, else in this process; the results are in the order of ``items`` either way.

    For the work a study does after its units (executing every final policy once more, say): the warm workers
    already hold the compiled kernels that this process would otherwise load for it. ``fn`` must be picklable
    and its result must not depend on the process that computes it (each item draws from its own stream). A
    Ctrl-C or a failure stops the pool, as it does for units.
    """
    warm = _WARM[-1] if _WARM else None
    if warm is None or warm.workers < 2 or not items:
        return [fn(item) for item in items]
    pool = warm.get()
    try:
        with interrupts_deferred():  # submit() may start the workers
            futures = [pool.submit(fn, item) for item in items]
        return [future.result() for future in futures]
    except BaseException:
        warm.stop()
        raise


def _run_local_pool(jobs: list[Job], unit_fn: UnitFn, config: Mapping[str, Any], workers: int, on_done: OnDone) -> None:
    warm = _WARM[-1] if _WARM else None
    pool = warm.get() if warm is not None else spawn_pool(min(workers, len(jobs)), initializer=_worker_init)
    futures: dict[Future, Unit] = {}
    failure: tuple[Unit, BaseException] | None = None
    try:
        with interrupts_deferred():  # submit() starts the workers
            for unit, seq in jobs:
                futures[pool.submit(_execute_unit, unit_fn, unit, config, seq)] = unit
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: futures[f]):
                if future.cancelled():
                    continue
                exc = future.exception()
                if exc is None:
                    on_done(futures[future], future.result())
                elif isinstance(exc, (KeyboardInterrupt, BrokenProcessPool)):
                    raise exc  # Ctrl-C, or a worker died: not a failure of this unit's function
                elif failure is None:
                    # Stop starting units; let the running ones finish and be saved.
                    failure = (futures[future], exc)
                    for other in pending:
                        other.cancel()
    except BaseException:
        # Ctrl-C or a dead worker: stop the workers now rather than leave them computing after we have gone.
        if warm is not None:
            warm.stop()
        else:
            stop_pool(pool)
        raise
    if warm is None:
        pool.shutdown(wait=True)
    if failure is not None:
        failed_unit, error = failure
        raise UnitFailedError(f"unit {failed_unit.key} failed: {type(error).__name__}: {error}") from error


def _run_dask(
    jobs: list[Job],
    unit_fn: UnitFn,
    config: Mapping[str, Any],
    scheduler: str | None,
    workers: int,
    run_token: str,
    on_done: OnDone,
) -> None:
    try:
        import distributed  # noqa: PLC0415  (an optional extra)
    except ImportError as exc:
        raise ImportError("the dask backend needs dask.distributed: install salrl[dask]") from exc
    if scheduler is None:
        client = distributed.Client(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    else:
        client = distributed.Client(scheduler)
    with client:
        futures = {
            client.submit(
                _execute_unit, unit_fn, unit, config, seq, pure=False, key=f"salrl-{unit.key}-{run_token}"
            ): unit
            for unit, seq in jobs
        }
        failure: tuple[Unit, BaseException] | None = None
        try:
            for future in distributed.as_completed(list(futures)):
                unit = futures[future]
                if future.status == "cancelled":
                    continue
                if future.status == "error":
                    if isinstance(future.exception(), KeyboardInterrupt):
                        raise future.exception()
                    if failure is None:
                        failure = (unit, future.exception())
                        client.cancel([f for f in futures if not f.done()])
                    continue
                on_done(unit, future.result())
        except BaseException:
            client.cancel([f for f in futures if not f.done()])
            raise
    if failure is not None:
        failed_unit, error = failure
        raise UnitFailedError(f"unit {failed_unit.key} failed: {type(error).__name__}: {error}") from error


# --------------------------------------------------------------------------------------------
# The runner
# --------------------------------------------------------------------------------------------


def run_units(
    units: Iterable[Unit],
    unit_fn: UnitFn,
    config: Mapping[str, Any],
    out_dir: Path,
    *,
    workers: int = 1,
    backend: Literal["local", "dask"] = "local",
    scheduler: str | None = None,
    base_seed: int = 0,
    force: bool = False,
    progress: bool = False,
    sort_columns: Sequence[str] = SORT_COLUMNS,
    reuse_from: Callable[[Unit], Path | None] | None = None,
) -> RunSummary:
    """Run ``unit_fn`` on every unit not yet finished in ``out_dir``, then merge all results.

    Args:
        units: the units of the experiment (distinct).
        unit_fn: ``unit_fn(unit, config, seed_sequence) -> UnitResult``; a top-level function, so
            that worker processes can unpickle it. Its randomness must come only from
            ``seed_sequence`` (e.g. ``np.random.default_rng(seed_sequence)``).
        config: the experiment's JSON-serialisable configuration, passed unchanged to ``unit_fn``;
            its canonical JSON and sha256 are recorded in ``out_dir/run-config.json``.
        out_dir: output folder (created). If it already holds a run of the same configuration and
            base seed, finished units are skipped; of another one, :class:`ConfigMismatchError`.
        workers: number of worker processes (local) or of local Dask workers (dask without a
            scheduler). ``workers=1`` with the local backend runs in this process, for debugging.
        backend: ``"local"`` (a process pool) or ``"dask"`` (a ``distributed`` cluster).
        scheduler: Dask scheduler address (``"tcp://host:8786"``); ``None`` starts a local cluster.
            Only for ``backend="dask"``.
        base_seed: root of every unit's ``SeedSequence`` (see :meth:`Unit.seed`).
        force: discard any previous results in ``out_dir`` (its ``units/`` folder,
            ``results.parquet`` and ``run-config.json``) and run every unit.
        progress: show a progress bar (done/total, last unit's time, ETA) on stderr.
        sort_columns: ``results.parquet`` is sorted by those of these columns that are present.
        reuse_from: ``reuse_from(unit)`` names another run folder whose finished files of ``unit`` are exactly
            what this run would compute (or ``None``); they are copied instead of recomputed. The caller
            vouches for the equality (the robustness study shares the units a reading leaves unchanged).

    Raises:
        OutputFolderError: ``out_dir`` cannot be created or written (nothing is run).
        ConfigMismatchError: ``out_dir`` holds another configuration's results and not ``force``.
        UnitFailedError: a unit's function raised (finished units are kept).
        KeyboardInterrupt: re-raised after cancelling pending units; finished units are kept.
    """
    start = time.perf_counter()
    units = list(units)
    if not units:
        raise ValueError("no units to run")
    if backend not in ("local", "dask"):
        raise ValueError(f"backend must be 'local' or 'dask', got {backend!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if scheduler is not None and backend != "dask":
        raise ValueError("a scheduler address is only used with backend='dask'")
    _check_base_seed(base_seed)
    seen: dict[Any, Unit] = {}
    for unit in units:
        if not isinstance(unit, Unit):
            raise TypeError(f"units must be Unit objects, got {type(unit).__name__}")
        for k in (unit, unit.spawn_key()):
            if k in seen:
                raise ValueError(
                    f"units {seen[k].key} and {unit.key} would share a seed (duplicate or crc32 collision)"
                )
            seen[k] = unit
    text = canonical_json(config)
    sha = _sha256(text)

    out_dir = Path(out_dir)
    created = not out_dir.exists()
    _prepare_out_dir(out_dir)
    try:
        with FolderLock(out_dir):
            return _run_locked(units, unit_fn, config, out_dir, text, sha, start, workers=workers, backend=backend,
                               scheduler=scheduler, base_seed=base_seed, force=force, progress=progress,
                               sort_columns=sort_columns, reuse_from=reuse_from)  # fmt: skip
    finally:
        if created:
            with suppress(OSError):
                out_dir.rmdir()  # only if empty: a run refused or failed before any file leaves nothing


def _run_locked(
    units: list[Unit],
    unit_fn: UnitFn,
    config: Mapping[str, Any],
    out_dir: Path,
    text: str,
    sha: str,
    start: float,
    *,
    workers: int,
    backend: str,
    scheduler: str | None,
    base_seed: int,
    force: bool,
    progress: bool,
    sort_columns: Sequence[str],
    reuse_from: Callable[[Unit], Path | None] | None,
) -> RunSummary:
    _check_run_folder(out_dir)
    fresh = force or not (out_dir / RUN_CONFIG_NAME).exists()
    _check_or_write_run_config(out_dir, text, sha, int(base_seed), unit_fn, force)
    _remove_temporaries(out_dir)
    units_dir = out_dir / UNITS_DIRNAME
    units_dir.mkdir(exist_ok=True)

    finished = _finished_units(out_dir, units)
    if reuse_from is not None:
        finished |= _copy_shared_units(out_dir, [u for u in units if u not in finished], reuse_from)
    todo = [u for u in units if u not in finished]
    skipped = len(units) - len(todo)
    jobs = [(u, u.seed(base_seed)) for u in sorted(todo)]
    seconds: dict[str, float] = {}
    try:
        _run_jobs(jobs, unit_fn, config, out_dir, workers, backend, scheduler, sha, progress, len(units), skipped,
                  seconds)  # fmt: skip
    except BaseException:
        if fresh and not any(_is_finished(out_dir, u) for u in units):
            # Nothing finished: put the folder back as it was (the run's bookkeeping goes with it).
            with suppress(OSError):
                (out_dir / RUN_CONFIG_NAME).unlink()
            with suppress(OSError):
                units_dir.rmdir()
        raise
    results_path = _merge_results(out_dir, units, sort_columns)
    return RunSummary(
        units_run=len(jobs),
        units_skipped=skipped,
        seconds_per_unit=seconds,
        total_seconds=time.perf_counter() - start,
        results_path=results_path,
    )


def _run_jobs(
    jobs: list[Job],
    unit_fn: UnitFn,
    config: Mapping[str, Any],
    out_dir: Path,
    workers: int,
    backend: str,
    scheduler: str | None,
    sha: str,
    progress: bool,
    total: int,
    skipped: int,
    seconds: dict[str, float],
) -> None:
    with _progress(progress, total=total, done=skipped) as advance:

        def on_done(unit: Unit, result: UnitResult) -> None:
            _write_unit(out_dir, unit, result)
            seconds[unit.key] = result.seconds
            advance(unit, result.seconds)

        if not jobs:
            pass
        elif backend == "dask":
            _run_dask(jobs, unit_fn, config, scheduler, workers, sha[:12] + "-" + uuid.uuid4().hex[:8], on_done)
        elif workers == 1:
            _run_in_process(jobs, unit_fn, config, on_done)
        else:
            _run_local_pool(jobs, unit_fn, config, workers, on_done)

"""Tests of the experiment runner: seeds, determinism across workers and backends, resume, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from salrl.experiments._testing import failing_unit, fake_unit, interrupting_unit, pid_unit
from salrl.experiments.runner import (
    ConfigMismatchError,
    OutputFolderError,
    Unit,
    UnitFailedError,
    _first_difference,
    load_unit_arrays,
    run_units,
    warm_workers,
)

CONFIG = {"n_iterations": 5, "scale": 2.0, "sal": {"kappa": 0.5, "buffer": [1, 2]}}
UNITS = [Unit(m, d, s) for m in ("sal", "al") for d in ("bad",) for s in range(4)]
BASE_SEED = 12345


def run(out_dir: Path, unit_fn=fake_unit, config=CONFIG, units=UNITS, **kw):
    options = dict(workers=1, backend="local", scheduler=None, base_seed=BASE_SEED, force=False, progress=False)
    return run_units(units, unit_fn, config, out_dir, **{**options, **kw})


def unit_files(out_dir: Path) -> list[str]:
    return sorted(p.name for p in (out_dir / "units").iterdir())


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted in-process run of all units."""
    out = tmp_path_factory.mktemp("reference")
    run(out)
    return out


# ---- units and seeds ---------------------------------------------------------------------------


def test_unit_key_and_golden_spawn_key():
    unit = Unit("sal", "bad", 3)
    assert unit.key == "sal__bad__s003"
    # crc32("sal"), crc32("bad"): fixed forever, unlike Python's salted hash().
    assert unit.spawn_key() == (2434037902, 2183870971, 3)
    seq = unit.seed(7)
    assert seq.entropy == 7 and seq.spawn_key == (2434037902, 2183870971, 3)


def test_seeds_are_deterministic_and_distinct():
    units = [Unit(m, d, s) for m in ("sal", "al", "qlearning") for d in ("bad", "good") for s in range(5)]
    states = [tuple(u.seed(0).generate_state(4)) for u in units]
    assert states == [tuple(u.seed(0).generate_state(4)) for u in units]
    assert len(set(states)) == len(units)
    assert tuple(units[0].seed(1).generate_state(4)) != states[0]


@pytest.mark.parametrize(
    "args",
    [
        ("a__b", "bad", 0),
        ("sal", "", 0),
        ("sal", "x/y", 0),
        ("_sal", "bad", 0),
        ("sal", "bad", -1),
        ("sal", "bad", 1.0),
        ("sal", "bad", True),
    ],
)
def test_invalid_units_are_refused(args):
    with pytest.raises(ValueError):
        Unit(*args)


def test_duplicate_units_are_refused(tmp_path):
    with pytest.raises(ValueError, match="share a seed"):
        run(tmp_path / "out", units=[Unit("sal", "bad", 0), Unit("sal", "bad", 0)])
    assert not (tmp_path / "out").exists()


# ---- results and determinism -------------------------------------------------------------------


def test_results_layout_and_content(reference):
    assert unit_files(reference) == sorted(f"{u.key}.{ext}" for u in UNITS for ext in ("parquet", "npz"))
    recorded = json.loads((reference / "run-config.json").read_text())
    assert recorded["config"] == CONFIG and recorded["base_seed"] == BASE_SEED and len(recorded["sha256"]) == 64
    table = pq.read_table(reference / "results.parquet")
    assert table.column_names[:4] == ["method", "demo", "seed", "iteration"]
    assert table.num_rows == len(UNITS) * CONFIG["n_iterations"]
    keys = list(zip(*(table.column(c).to_pylist() for c in ("method", "demo", "seed", "iteration"))))
    assert keys == sorted(keys)
    # Each unit's arrays are exactly what the unit function computes from the unit's own seed.
    for unit in (UNITS[0], UNITS[-1]):
        expected = fake_unit(unit, CONFIG, unit.seed(BASE_SEED)).arrays
        saved = load_unit_arrays(reference, unit)
        assert saved.keys() == expected.keys()
        for name in expected:
            np.testing.assert_array_equal(saved[name], expected[name])
            assert saved[name].dtype == expected[name].dtype


@pytest.mark.slow
def test_two_workers_equal_one_worker(tmp_path, reference):
    summary = run(tmp_path, workers=2)
    assert (summary.units_run, summary.units_skipped) == (len(UNITS), 0)
    assert set(summary.seconds_per_unit) == {u.key for u in UNITS}
    assert pq.read_table(tmp_path / "results.parquet").equals(pq.read_table(reference / "results.parquet"))
    assert (tmp_path / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()
    for unit in UNITS:
        for name, arr in load_unit_arrays(reference, unit).items():
            np.testing.assert_array_equal(load_unit_arrays(tmp_path, unit)[name], arr)


@pytest.mark.slow
def test_warm_workers_run_every_run_of_the_block_on_one_pool(tmp_path, reference):
    def pids(out: Path) -> set[int]:
        return {int(load_unit_arrays(out, u)["pid"]) for u in UNITS}

    with warm_workers(2):
        run(tmp_path / "a", unit_fn=pid_unit, workers=2)
        with pytest.raises(UnitFailedError):
            run(tmp_path / "b", unit_fn=failing_unit, workers=2)  # a unit's own error: the workers stay
        run(tmp_path / "c", unit_fn=pid_unit, workers=2)
        with pytest.raises(KeyboardInterrupt):
            run(tmp_path / "d", unit_fn=interrupting_unit, workers=2)  # a Ctrl-C stops them ...
        run(tmp_path / "e", unit_fn=pid_unit, workers=2)  # ... and the next run starts new ones
    first = pids(tmp_path / "a") | pids(tmp_path / "c")
    assert len(first) <= 2  # two fresh pools could have been four processes
    assert not first & pids(tmp_path / "e")
    for name in "ace":
        assert (tmp_path / name / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()


def test_unit_order_does_not_matter(tmp_path, reference):
    run(tmp_path, units=UNITS[::-1])
    assert (tmp_path / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()


def test_another_base_seed_changes_results(tmp_path, reference):
    run(tmp_path, base_seed=BASE_SEED + 1)
    assert not pq.read_table(tmp_path / "results.parquet").equals(pq.read_table(reference / "results.parquet"))


# ---- resume ------------------------------------------------------------------------------------


def test_resume_after_keyboard_interrupt_in_process(tmp_path, reference):
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, unit_fn=interrupting_unit)
    # In-process units run in sorted order: al s000, al s001 finished, al s002 interrupted.
    assert unit_files(tmp_path) == [
        "al__bad__s000.npz",
        "al__bad__s000.parquet",
        "al__bad__s001.npz",
        "al__bad__s001.parquet",
    ]
    assert not (tmp_path / "results.parquet").exists()
    inodes = {p.name: p.stat().st_ino for p in (tmp_path / "units").iterdir()}

    summary = run(tmp_path)
    assert (summary.units_run, summary.units_skipped) == (len(UNITS) - 2, 2)
    assert "al__bad__s000" not in summary.seconds_per_unit
    assert all((tmp_path / "units" / name).stat().st_ino == ino for name, ino in inodes.items())  # not rewritten
    assert (tmp_path / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()

    again = run(tmp_path)
    assert (again.units_run, again.units_skipped) == (0, len(UNITS))


@pytest.mark.slow
def test_resume_after_keyboard_interrupt_in_pool(tmp_path, reference):
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, unit_fn=interrupting_unit, workers=2)
    names = unit_files(tmp_path)
    assert not any(n.endswith(".tmp") for n in names)
    finished = [u for u in UNITS if f"{u.key}.parquet" in names]
    assert all(u.seed_index != 2 for u in finished) and len(finished) < len(UNITS)
    summary = run(tmp_path)
    assert summary.units_skipped == len(finished) and summary.units_run == len(UNITS) - len(finished)
    assert (tmp_path / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()


def test_failing_unit_names_the_unit_and_keeps_finished_ones(tmp_path, reference):
    with pytest.raises(UnitFailedError, match="al__bad__s002 failed: ValueError: boom") as info:
        run(tmp_path, unit_fn=failing_unit)
    assert isinstance(info.value.__cause__, ValueError)
    assert "al__bad__s001.parquet" in unit_files(tmp_path)
    assert run(tmp_path).units_skipped == 2
    assert (tmp_path / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()


# ---- configuration mismatch and force ----------------------------------------------------------


def test_config_mismatch_names_first_differing_key(tmp_path, reference):
    run(tmp_path, units=UNITS[:2])
    before = {p.name: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    changed = {**CONFIG, "sal": {"kappa": 0.7, "buffer": [1, 2]}}
    with pytest.raises(ConfigMismatchError, match=r"'sal\.kappa' \(0\.5 there, 0\.7 now\)") as info:
        run(tmp_path, config=changed, units=UNITS[:2])
    assert "\n" not in str(info.value) and isinstance(info.value, ValueError)
    with pytest.raises(ConfigMismatchError, match="'base_seed'"):
        run(tmp_path, base_seed=0, units=UNITS[:2])
    with pytest.raises(ConfigMismatchError, match=r"'n_iterations' \(5 there, 5\.0 now\)"):
        run(tmp_path, config={**CONFIG, "n_iterations": 5.0}, units=UNITS[:2])
    assert {p.name: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before  # untouched


def test_first_difference():
    assert _first_difference({"a": 1, "b": {"c": [1, 2]}}, {"a": 1, "b": {"c": [1, 3]}}) == "b.c[1]"
    assert _first_difference({"a": 1}, {"a": 1, "b": 2}) == "b"
    assert _first_difference({"a": [1]}, {"a": [1, 2]}) == "a[1]"
    assert _first_difference({"a": True}, {"a": 1}) == "a"
    assert _first_difference({"a": {"x": None}}, {"a": {"x": None}}) is None


def test_force_discards_previous_results(tmp_path):
    run(tmp_path)
    changed = {**CONFIG, "n_iterations": 2}
    (tmp_path / "units" / "stray.txt").write_text("left by an old run")
    summary = run(tmp_path, config=changed, force=True, units=UNITS[:3])
    assert (summary.units_run, summary.units_skipped) == (3, 0)
    assert unit_files(tmp_path) == sorted(f"{u.key}.{ext}" for u in UNITS[:3] for ext in ("parquet", "npz"))
    assert pq.read_table(tmp_path / "results.parquet").num_rows == 3 * 2
    assert json.loads((tmp_path / "run-config.json").read_text())["config"] == changed


# ---- bad inputs --------------------------------------------------------------------------------


def test_unwritable_out_dir_is_reported_before_running(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(OutputFolderError, match="cannot write to output folder") as info:
        run(blocker / "out", unit_fn=failing_unit)  # would raise UnitFailedError if anything ran
    assert isinstance(info.value, OSError) and str(blocker / "out") in str(info.value)
    assert [p.name for p in tmp_path.iterdir()] == ["a-file"] and blocker.read_text() == "not a folder"


def test_non_json_config_is_refused_before_writing(tmp_path):
    with pytest.raises(TypeError, match="JSON"):
        run(tmp_path / "out", config={"n_iterations": 5, "bad": object()})
    with pytest.raises(TypeError, match="JSON"):
        run(tmp_path / "out", config={"n_iterations": float("nan")})
    assert not (tmp_path / "out").exists()


def test_load_unit_arrays_of_missing_unit(reference):
    with pytest.raises(FileNotFoundError, match="sal__good__s000"):
        load_unit_arrays(reference, Unit("sal", "good", 0))


def test_progress_goes_to_stderr_only_when_asked(tmp_path, capsys):
    run(tmp_path / "quiet", units=UNITS[:2])
    assert capsys.readouterr() == ("", "")
    run(tmp_path / "loud", units=UNITS[:2], progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "2/2" in err and "sal__bad__s001" in err


# ---- dask --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_dask_backend_equals_local(tmp_path, reference):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        summary = run(tmp_path, backend="dask", scheduler=cluster.scheduler_address, workers=2)
    assert (summary.units_run, summary.units_skipped) == (len(UNITS), 0)
    assert pq.read_table(tmp_path / "results.parquet").equals(pq.read_table(reference / "results.parquet"))
    assert (tmp_path / "results.parquet").read_bytes() == (reference / "results.parquet").read_bytes()
    for unit in UNITS:
        for name, arr in load_unit_arrays(reference, unit).items():
            np.testing.assert_array_equal(load_unit_arrays(tmp_path, unit)[name], arr)


def test_a_ctrl_c_while_workers_start_is_deferred_until_they_are_registered():
    import os  # noqa: PLC0415
    import signal  # noqa: PLC0415

    from salrl.processes import interrupts_deferred  # noqa: PLC0415

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            reached.append("after the signal")
    assert reached == ["after the signal"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with interrupts_deferred():  # no signal, no interrupt
        pass


def test_a_deferred_ctrl_c_is_still_ignored_where_sigint_was_ignored():
    import os  # noqa: PLC0415
    import signal  # noqa: PLC0415

    from salrl.processes import interrupts_deferred  # noqa: PLC0415

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interrupts_deferred():
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)

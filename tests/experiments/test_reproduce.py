"""End to end: ``salrl reproduce`` on a small budget, resume after a real interruption, Dask vs local."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from salrl.al.apprenticeship import ALConfig
from salrl.cli import app
from salrl.data.results import RESULT_COLUMNS, tables_equal
from salrl.experiments.config import DemoConfig, QuadrotorExperimentConfig
from salrl.experiments.quadrotor import run_quadrotor_study

TINY = ["--set", "al.iterations=3", "--set", "al.train_trajectories=60", "--set", "demo.trajectories=462"]
TINY_CONFIG = QuadrotorExperimentConfig(
    al=ALConfig(iterations=3, train_trajectories=60), demo=DemoConfig(trajectories=462)
)


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reproduce") / "out"
    result = CliRunner().invoke(
        app,
        ["reproduce", "quadrotor", "--quick", "--out", str(out), "--workers", "2", "--seeds", "2", "--quiet", *TINY],
    )
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def quick_run(quick_out: Path) -> Path:
    """The quadrotor study's own folder."""
    return quick_out / "quadrotor"


@pytest.mark.slow
def test_each_study_has_its_folder_and_the_index_links_them(quick_out: Path):
    assert sorted(p.name for p in quick_out.iterdir()) == ["claims.json", "quadrotor", "report.html", "report.md"]
    index = (quick_out / "report.html").read_text()
    assert 'href="quadrotor/report.html"' in index and "C8" in index
    assert json.loads((quick_out / "claims.json").read_text())["studies"] == ["quadrotor"]


@pytest.mark.slow
def test_quick_run_writes_every_documented_file(quick_run: Path):
    for name in ("manifest.json", "results.parquet", "traces.npz", "claims.json", "report.md", "report.html"):
        assert (quick_run / name).is_file() and (quick_run / name).stat().st_size > 0, name
    for stem in (
        "fig3",
        "fig4",
        "fig4_2",
        "fig5a",
        "fig5b",
        "fig5c",
        "fig5d",
        "fig6a",
        "fig6b",
        "fig6c",
        "fig6d",
        "fig7",
    ):
        for ext in ("png", "svg"):
            assert (quick_run / "figures" / f"{stem}.{ext}").stat().st_size > 0, f"{stem}.{ext}"
    table = pq.read_table(quick_run / "results.parquet")
    assert table.column_names == list(RESULT_COLUMNS)
    methods = set(table.column("method").to_pylist())
    assert methods == {"rl", "rl-restart", "rl-tracking", "al-rl", "al-proj", "al-pfp", "sal-rl", "sal-proj", "sal",
                       "sal-no-buffer"}  # fmt: skip
    crash = table.column("performance_crash").to_numpy()
    perf, crossings = table.column("performance").to_numpy(), table.column("crossings").to_numpy()
    np.testing.assert_allclose(crash, perf + 100.0 * crossings)  # tracking+crash: 100 per crossing
    assert (quick_run / "advantage.json").is_file()
    # 2 seeds × (3 baselines + (3 AL + 3 SAL policies + sal-no-buffer) × 2 demos) × 4 iterations (0..3)
    assert table.num_rows == 2 * (3 + 7 * 2) * 4
    manifest = json.loads((quick_run / "manifest.json").read_text())
    assert manifest["seeds"] == 2 and manifest["iterations"] == 3
    assert manifest["unavoidable_initial_states"] == 12
    assert manifest["demonstrations"]["good"]["performance"] < manifest["demonstrations"]["bad"]["performance"]
    assert "numpy" in manifest["versions"] and manifest["timings"]["units_run"] == 2 * (3 + 3 * 2)


@pytest.mark.slow
def test_verdicts_are_computed_from_the_parquet_data(quick_run: Path):
    from salrl.reporting.claims import evaluate_claims

    table = pq.read_table(quick_run / "results.parquet")
    manifest = json.loads((quick_run / "manifest.json").read_text())
    verdict = {c.id: c.verdict for c in evaluate_claims(table, manifest, np.random.default_rng(0))}
    # Make SAL with the bad demonstration far worse than the bad demonstration: C3 must flip.
    perf = table.column("performance").to_numpy().copy()
    is_sal_bad = (np.array(table.column("method").to_pylist()) == "sal") & (
        np.array(table.column("demo").to_pylist()) == "bad"
    )
    perf[is_sal_bad] = 5000.0 + np.arange(is_sal_bad.sum())
    altered = table.set_column(table.column_names.index("performance"), "performance", [perf])
    altered_verdict = {c.id: c.verdict for c in evaluate_claims(altered, manifest, np.random.default_rng(0))}
    assert altered_verdict["C3"] == "does not hold"
    assert verdict["C3"] != altered_verdict["C3"] or verdict["C3"] == "does not hold"
    # And make it far better than every demonstration: C3 holds.
    perf[is_sal_bad] = 50.0 + 0.01 * np.arange(is_sal_bad.sum())
    better = table.set_column(table.column_names.index("performance"), "performance", [perf])
    assert {c.id: c.verdict for c in evaluate_claims(better, manifest, np.random.default_rng(0))}["C3"] == "holds"


@pytest.mark.slow
def test_rerun_resumes_without_recomputing(quick_run: Path):
    before = {p.name: p.stat().st_mtime_ns for p in (quick_run / "units").iterdir()}
    result = CliRunner().invoke(
        app,
        [
            "reproduce",
            "quadrotor",
            "--quick",
            "--out",
            str(quick_run.parent),
            "--workers",
            "1",
            "--seeds",
            "2",
            "--quiet",
            *TINY,
        ],
    )
    assert result.exit_code == 0, result.output
    after = {p.name: p.stat().st_mtime_ns for p in (quick_run / "units").iterdir()}
    assert before == after
    assert json.loads((quick_run / "manifest.json").read_text())["timings"]["units_skipped"] == 18


@pytest.mark.slow
def test_interrupt_and_resume_gives_the_same_results(tmp_path: Path):
    # Units of 8 full-size iterations (about 0.15 s each, 18 of them), so that a Ctrl-C after the first two
    # finished units reliably lands while the run is still going.
    budget = ["--seeds", "2", "--quiet", "--set", "demo.trajectories=462", "--set", "al.iterations=8"]
    reference = tmp_path / "uninterrupted"  # the same configuration through the API: units only, no report
    config = QuadrotorExperimentConfig(al=ALConfig(iterations=8), demo=DemoConfig(trajectories=462))
    run_quadrotor_study(reference, config, 2, workers=2, progress=False)
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "salrl.cli", "reproduce", "quadrotor", "--out", str(out), "--workers", "1", *budget]
    # A test run started in the background (as CI may be) inherits SIGINT as ignored, and Python
    # then installs no KeyboardInterrupt handler: give the child the default disposition, as a
    # terminal's Ctrl-C would find it.
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    units = out / "quadrotor" / "units"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (units.is_dir() and len(list(units.glob("*.parquet"))) >= 2):
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr.decode()
    assert b"finished work is kept" in stderr
    done = len(list(units.glob("*.parquet")))
    assert 2 <= done < 18, f"expected a partial run, found {done} finished units"
    assert not (out / "quadrotor" / "results.parquet").exists()
    assert not list(units.glob(".*.tmp")), "an interrupted write left a temporary file"
    finished = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    manifest = json.loads((out / "quadrotor" / "manifest.json").read_text())
    assert manifest["timings"]["units_skipped"] == done
    assert tables_equal(
        pq.read_table(out / "quadrotor" / "results.parquet"),
        pq.read_table(reference / "results.parquet"),
    )


@pytest.mark.slow
def test_dask_backend_gives_identical_results(tmp_path: Path, quick_run: Path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        run_quadrotor_study(
            tmp_path / "dask", TINY_CONFIG, 2, backend="dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert tables_equal(
        pq.read_table(tmp_path / "dask" / "results.parquet"), pq.read_table(quick_run / "results.parquet")
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "nonsense=1"], "--set nonsense: unknown key"),
        (["--set", "qlearning.epsilon=1.5"], "epsilon must lie in [0, 1]"),
        (["--set", "env.mass_kg=-1"], "mass_kg must be a positive"),
        (["--seeds", "0"], "--seeds must be at least 1"),
        (["--backend", "spark"], "--backend must be 'local' or 'dask'"),
    ],
)
def test_bad_options_fail_in_one_line_before_writing(tmp_path: Path, args, message):
    out = tmp_path / "never"
    result = CliRunner().invoke(app, ["reproduce", "quadrotor", "--quick", "--out", str(out), "--quiet", *args])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_unwritable_out_folder(tmp_path: Path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = CliRunner().invoke(
        app, ["reproduce", "quadrotor", "--quick", "--out", str(blocker / "out"), "--quiet", *TINY]
    )
    assert result.exit_code == 2
    assert "error:" in result.output and "Traceback" not in result.output
    assert len([line for line in result.output.splitlines() if line.strip()]) == 1


@pytest.mark.slow
def test_folder_with_another_configuration_is_refused(quick_run: Path):
    before = (quick_run / "results.parquet").read_bytes()
    result = CliRunner().invoke(
        app,
        [
            "reproduce",
            "quadrotor",
            "--quick",
            "--out",
            str(quick_run.parent),
            "--quiet",
            *TINY,
            "--set",
            "sal.exec_epsilon=0.2",
        ],
    )
    assert result.exit_code == 2
    assert "exec_epsilon" in result.output and "--force" in result.output
    assert (quick_run / "results.parquet").read_bytes() == before


def test_a_bad_key_for_the_other_study_is_refused_too(tmp_path: Path):
    out = tmp_path / "never"
    result = CliRunner().invoke(
        app, ["reproduce", "quadrotor", "--quick", "--out", str(out), "--quiet", "--set", "corridor.bogus=1"]
    )
    assert result.exit_code == 2 and "corridor.bogus" in result.output
    assert not out.exists()


def test_an_old_flat_results_folder_is_refused(tmp_path: Path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "run-config.json").write_text("{}")
    result = CliRunner().invoke(app, ["reproduce", "quadrotor", "--quick", "--out", str(out), "--quiet", *TINY])
    assert result.exit_code == 2
    assert "old flat layout" in result.output and "quadrotor/" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["run-config.json"]


def test_list_settings_names_every_key_of_every_study():
    result = CliRunner().invoke(app, ["reproduce", "--list-settings"], terminal_width=200)
    assert result.exit_code == 0, result.output
    for key in ("sal.buffer_size", "al.weight_method", "env.physics", "corridor.qlearning.epsilon", "corridor.n_runs"):
        assert key in result.output, key


@pytest.mark.slow
def test_what_follows_the_units_is_the_same_on_warm_workers_as_in_one_process(tmp_path: Path, quick_run: Path):
    # quick_run did its post-unit work (advantage.json, the traces, the demonstrations' summary, the unavoidable
    # states) on the two warm workers of salrl reproduce; here the same study runs it all in this process.
    from salrl.settings import apply_overrides  # noqa: PLC0415

    config = apply_overrides(QuadrotorExperimentConfig.quick(), [pair for pair in TINY if pair != "--set"])
    run_quadrotor_study(tmp_path, config, 2, workers=1, progress=False)
    assert (tmp_path / "advantage.json").read_bytes() == (quick_run / "advantage.json").read_bytes()
    with np.load(tmp_path / "traces.npz") as one, np.load(quick_run / "traces.npz") as warm:
        assert one.files == warm.files
        for name in one.files:
            np.testing.assert_array_equal(one[name], warm[name], err_msg=name)
    one_manifest = json.loads((tmp_path / "manifest.json").read_text())
    warm_manifest = json.loads((quick_run / "manifest.json").read_text())
    for key in ("demonstrations", "unavoidable_initial_states", "units", "config"):
        assert one_manifest[key] == warm_manifest[key], key

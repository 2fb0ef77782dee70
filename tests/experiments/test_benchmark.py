"""The benchmark: registry, tasks and their demonstrators, normalised scores, the study end to end and its resume."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from salrl.cli import app
from salrl.data.results import tables_equal
from salrl.experiments.benchmark import BENCHMARK_COLUMNS, BenchmarkConfig, benchmark_units, run_benchmark
from salrl.experiments.benchmark_tasks import (
    BenchmarkTask,
    Demonstrator,
    References,
    builtin_task,
    normalised_score,
    resolve_task_id,
    taxi_scripted_actions,
)
from salrl.mdp import TabularMDP, finite_horizon_optimum, finite_horizon_values, stationary_optimum
from salrl.methods.base import INFORMATION, Budget, Task
from salrl.methods.registry import METHODS, get_method, information_label, resolve_methods
from salrl.reporting.benchmark import leaderboard, probability_of_improvement_table
from salrl.rl.features import OneHotFeatures
from salrl.rl.model_engine import TabularModelEngine
from salrl.rl.policies import Policy

SMALL = ["--tasks", "corridor,CliffWalking-v1", "--methods", "sal,sal-no-pfp,q-learning,optimum"]


# ---------------------------------------------------------------------------- registry
def test_every_registered_id_resolves_to_a_runnable_entry():
    assert {"sal", "sal-no-pfp", "al-proj", "al-max-margin", "q-learning", "optimum"} <= set(METHODS)
    for method_id, spec in METHODS.items():
        assert get_method(method_id) is spec and spec.id == method_id and callable(spec.run)
        assert spec.information and spec.information <= set(INFORMATION)
        assert spec.source in METHODS and get_method(spec.source).computed_by is None
    assert get_method("sal-no-pfp").source == "sal"
    assert information_label({"measure", "demo"}) == "demo+measure"


@pytest.mark.slow
def test_every_method_of_the_registry_runs_on_a_users_task_within_its_budget():
    expected = {"sal", "sal-no-pfp", "sal-no-buffer", "al-proj", "al-max-margin", "q-learning", "q-learning-measure",
                "mwal", "mce-irl", "bc", "trex", "drex", "sil", "dqfd", "iql", "optimum"}  # fmt: skip
    assert set(METHODS) == expected
    spec = _user_task()
    run = run_benchmark([spec], None, seeds=1, quick=True)
    final = {r["method"]: r for r in run.final().to_pylist()}
    failed = {r["method"] for r in run.results.to_pylist() if r["kind"] == "failed"}
    assert set(final) | failed == expected
    n0 = spec.task.engine.initial_states.shape[0]
    for method, row in final.items():
        assert np.isfinite(row["score"]) and row["information"] == information_label(set(row["information"].split("+")))
        # |𝒮_0| more for AL/SAL's 𝒯_0 (π_0's run), a Monte Carlo model or a pre-training pass at most.
        assert row["trajectories"] <= spec.quick_budget.total(n0) + 2 * n0 * spec.quick_budget.iterations, method


def test_unknown_methods_and_tasks_are_refused_by_name():
    with pytest.raises(ValueError, match="unknown method 'gail'"):
        get_method("gail")
    with pytest.raises(ValueError, match="unknown task 'pong'"):
        resolve_task_id("pong")
    assert resolve_task_id("Taxi-v4") == "taxi" and resolve_task_id("salrl/Quadrotor1D-v0") == "quadrotor"
    assert resolve_methods(["optimum", "sal", "sal"]) == ("sal", "optimum")
    with pytest.raises(ValueError, match="no method"):
        BenchmarkConfig(methods=())


def test_units_skip_model_methods_where_there_is_no_model_and_run_sal_once_for_its_ablation():
    quad, corridor = builtin_task("quadrotor"), builtin_task("corridor")
    units = benchmark_units([quad, corridor], ["sal", "sal-no-pfp", "optimum"], seeds=2)
    methods = {(u.method, u.demo.split(".")[0]) for u in units}
    assert methods == {("sal", "quadrotor"), ("sal", "corridor"), ("optimum", "corridor")}
    assert len(units) == 2 * (2 + 3) + 2 * 3


# ---------------------------------------------------------------------------- exact scores and normalisation
def _chain(n: int = 4, horizon: int = 6) -> TabularMDP:
    """States 0..n-1 on a line; action 1 moves right, 0 stays; reaching n-1 pays 1 and ends the episode."""
    transition = np.zeros((n, 2, n))
    reward = np.zeros((n, 2, n))
    terminal = np.zeros((n, 2, n), dtype=bool)
    for s in range(n):
        transition[s, 0, s] = 1.0
        nxt = min(s + 1, n - 1)
        transition[s, 1, nxt] = 1.0
        if nxt == n - 1:
            reward[s, 1, nxt], terminal[s, 1, nxt] = 1.0, True
    initial = np.eye(n)[0]
    return TabularMDP(transition, reward, terminal, initial, horizon)


def test_finite_horizon_values_are_the_expected_return_within_the_horizon():
    mdp = _chain(4, horizon=6)
    right = np.ones(4, dtype=np.int64)
    assert finite_horizon_values(mdp, right)[0] == 1.0  # 3 steps to the goal, within 6
    assert finite_horizon_values(mdp, right, horizon=2)[0] == 0.0  # not within 2
    half = np.full((4, 2), 0.5)  # each step moves right with probability 1/2: P(3 successes in 6 trials)
    p = sum(__import__("math").comb(k - 1, 2) * 0.5**k for k in range(3, 7))
    assert finite_horizon_values(mdp, half)[0] == pytest.approx(p)
    v, _ = finite_horizon_optimum(mdp)
    assert v[0] == 1.0


def test_the_stationary_optimum_does_not_wait_for_ever_on_ties():
    # The corridor's goal pays the same at any step before the time limit: the first-step greedy policy of
    # backward induction ties "forward now" with "forward later" and, taking action 0, never picks the cargo up.
    corridor = builtin_task("corridor").task
    _, greedy = finite_horizon_optimum(corridor.mdp, corridor.engine.horizon)
    assert finite_horizon_values(corridor.mdp, greedy, corridor.engine.horizon)[0] == 0.0
    actions, value, bound = stationary_optimum(corridor.mdp, corridor.engine.horizon, corridor.engine.initial_states)
    assert value == bound == 11.0  # pick-up R2 = 1 plus the goal R1 = 10 (Table 3.2, setting 1)


def test_normalised_score_is_zero_at_the_demonstrator_and_one_at_the_reference_in_either_direction():
    assert normalised_score(0.6, 0.2, 0.8 - 0.2) == pytest.approx(2 / 3)
    up = References({"a": 0.2, "b": 0.5}, optimum=0.8, lower_is_better=False)
    assert up.normalised(0.2, "a") == 0.0 and up.normalised(0.8, "a") == pytest.approx(1.0)
    assert up.normalised(0.5, "b") == 0.0 and up.normalised(0.1, "b") == pytest.approx(-4 / 3)
    # No model: 1 is the best demonstrator; lower is better (the quadrotor's tracking error).
    quad = References({"good": 189.0, "bad": 487.0}, optimum=None, lower_is_better=True)
    assert quad.reference == 189.0
    assert quad.normalised(487.0, "bad") == 0.0 and quad.normalised(189.0, "bad") == 1.0
    assert quad.normalised(338.0, "bad") == pytest.approx(0.5)
    # The good demonstrator is the reference itself: the scale falls back to the gap between demonstrators.
    assert quad.scale("good") == 189.0 - 487.0
    assert quad.normalised(189.0, "good") == 0.0 and quad.normalised(40.0, "good") == pytest.approx(0.5)
    assert quad.normalised(487.0, "good") == pytest.approx(-1.0)
    same = References({"a": 1.0}, optimum=1.0, lower_is_better=False)
    assert np.isnan(same.normalised(2.0, "a"))


@pytest.mark.slow
def test_scripted_demonstrators_are_sub_optimal_and_complete():
    cliff = builtin_task("cliffwalking")
    scripted = cliff.demonstrator("scripted").policy
    engine = cliff.task.engine
    assert finite_horizon_values(cliff.task.mdp, scripted.probs, engine.horizon)[engine.initial_states[0]] == -17.0
    taxi = builtin_task("taxi").task
    values = finite_horizon_values(taxi.mdp, taxi_scripted_actions(), taxi.engine.horizon)[taxi.engine.initial_states]
    _, best, _ = stationary_optimum(taxi.mdp, taxi.engine.horizon, taxi.engine.initial_states)
    assert values.min() > 0  # delivers from every start (20 for the delivery, −1 per step)
    assert values.mean() < best  # and not by the shortest routes
    for name in ("corridor", "frozenlake", "cliffwalking", "taxi"):
        noisy = [d for d in builtin_task(name).demonstrators if d.name.startswith("optimal-eps")]
        assert [d.name for d in noisy] == ["optimal-eps0.1", "optimal-eps0.3"]


# ---------------------------------------------------------------------------- a user's own task (Python API)
def _user_task() -> BenchmarkTask:
    mdp = _chain(5, horizon=8)
    engine = TabularModelEngine(mdp, gamma=0.9, initial_states=np.array([0, 1]))
    task = Task("chain", engine, OneHotFeatures(engine.n_states, engine.n_actions), engine.measure_fn, mdp=mdp)
    lazy = Policy(np.tile([0.7, 0.3], (5, 1)))
    return BenchmarkTask(task, (Demonstrator("lazy", lazy, "moves right 30 % of the time"),), Budget(3, 20),
                         Budget(2, 10), demo_trajectories=10)  # fmt: skip


def test_run_benchmark_accepts_a_users_task_and_ranks_it():
    run = run_benchmark([_user_task()], ["sal", "q-learning", "optimum"], seeds=3, quick=True)
    assert set(run.results.column_names) == set(BENCHMARK_COLUMNS)
    final = run.final().to_pylist()
    assert {(r["method"], r["seed"]) for r in final} == {
        (m, s) for m in ("sal", "q-learning", "optimum") for s in range(3)
    }
    assert all(r["task"] == "chain" and r["demonstrator"] == "lazy" for r in final)
    refs = run.references["chain"]
    assert refs.optimum == 1.0 and 0 < refs.demonstrators["lazy"] < 1
    optimum = [r for r in final if r["method"] == "optimum"]
    assert all(r["score"] == 1.0 and r["normalised"] == pytest.approx(1.0) for r in optimum)
    rows = leaderboard(run.results, np.random.default_rng(0), n_resamples=200)
    assert {(r.task, r.method) for r in rows} == {
        (t, m) for t in ("chain", "all") for m in ("sal", "q-learning", "optimum")
    }
    best = next(r for r in rows if r.task == "chain" and r.method == "optimum")
    assert best.rank == 1 and best.verdict == "beyond its demonstrators" and best.information == "model"
    poi = probability_of_improvement_table(run.results, np.random.default_rng(0), n_resamples=200)
    assert set(poi) == {"q-learning", "optimum"}
    assert poi["optimum"].point <= 0.5  # no run beats the optimum; a tie counts 1/2


def test_a_method_that_refuses_the_demonstration_is_reported_not_fatal():
    spec = _user_task()
    other = TabularModelEngine(spec.task.mdp, gamma=0.9, initial_states=np.array([0, 1]), env_id="elsewhere")
    stay = Policy.from_actions(np.zeros(5, dtype=np.int64), 2)  # never reaches the goal: return 0
    data = other.execute(stay, np.array([0, 1, 0, 1]), np.random.default_rng(0), record=True).trajectories
    foreign = BenchmarkTask(spec.task, (Demonstrator("foreign", dataset=data),), spec.budget, spec.quick_budget)
    run = run_benchmark([foreign], ["sal", "sal-no-pfp", "q-learning"], seeds=2, quick=True)
    rows = run.results.to_pylist()
    failed = [r for r in rows if r["kind"] == "failed"]
    assert {(r["method"], r["seed"]) for r in failed} == {(m, s) for m in ("sal", "sal-no-pfp") for s in (0, 1)}
    assert all("recorded on 'elsewhere'" in r["error"] and np.isnan(r["score"]) for r in failed)
    assert {r["method"] for r in rows if r["kind"] == "final"} == {"q-learning"}
    board = {(r.task, r.method): r for r in leaderboard(run.results, np.random.default_rng(0), n_resamples=100)}
    assert board[("chain", "sal")].verdict == "could not run" and board[("chain", "sal")].failed == 2
    assert board[("chain", "q-learning")].runs == 2 and board[("chain", "q-learning")].failed == 0


def test_a_users_task_name_must_not_shadow_a_builtin_one():
    spec = _user_task()
    clash = BenchmarkTask(Task("taxi", spec.task.engine, spec.task.features, spec.task.measure, spec.task.mdp),
                          spec.demonstrators)  # fmt: skip
    with pytest.raises(ValueError, match="taken"):
        run_benchmark([clash], ["optimum"], seeds=1)


# ---------------------------------------------------------------------------- the study end to end
@pytest.fixture(scope="module")
def small_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("benchmark") / "out"
    args = ["reproduce", "benchmark", "--quick", "--seeds", "2", "--workers", "1", "--quiet", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, *SMALL], terminal_width=200)
    assert result.exit_code == 0, result.output
    assert "Benchmark leaderboard" in result.output
    return out / "benchmark"


@pytest.mark.slow
def test_the_cli_writes_results_and_a_leaderboard_with_the_expected_rows(small_out: Path):
    results = pq.read_table(small_out / "results.parquet")
    assert results.column_names == list(BENCHMARK_COLUMNS)
    final = [r for r in results.to_pylist() if r["kind"] == "final"]
    expected = {
        (t, d, m, s)
        for t, demos in (("corridor", ("optimal-eps0.3", "scripted")), ("cliffwalking", ("optimal-eps0.3", "scripted")))
        for d in demos for m in ("sal", "sal-no-pfp", "q-learning", "optimum") for s in (0, 1)
    }  # fmt: skip
    assert {(r["task"], r["demonstrator"], r["method"], r["seed"]) for r in final} == expected
    curves = [r for r in results.to_pylist() if r["kind"] == "curve" and r["method"] == "sal"]
    assert max(r["trajectories"] for r in curves) > 0  # score against samples, not only the end
    board = json.loads((small_out / "leaderboard.json").read_text())
    cells = {(r["task"], r["method"]) for r in board}
    assert cells == {
        (t, m) for t in ("corridor", "cliffwalking", "all") for m in ("sal", "sal-no-pfp", "q-learning", "optimum")
    }
    for row in board:
        assert row["iqm_lo"] <= row["iqm"] <= row["iqm_hi"] and row["runs"] == (8 if row["task"] == "all" else 4)
    for name in ("leaderboard.csv", "leaderboard.md", "probability_of_improvement.csv", "report.html", "manifest.json"):
        assert (small_out / name).is_file(), name
    for stem in ("benchmark_curves", "benchmark_leaderboard", "benchmark_profiles", "benchmark_poi"):
        assert (small_out / "figures" / f"{stem}.png").is_file(), stem
    report = (small_out / "report.md").read_text()
    assert "Where SAL ranks" in report and "Methods that do not beat their demonstrators" in report
    manifest = json.loads((small_out / "manifest.json").read_text())
    assert manifest["tasks"]["corridor"]["optimum"] == 11.0 and manifest["seeds"] == 2
    # --quick learns from two of the three demonstrators, but normalises by all three's scores.
    assert manifest["tasks"]["corridor"]["learned_from"] == ["optimal-eps0.3", "scripted"]
    assert len(manifest["tasks"]["corridor"]["demonstrators"]) == 3


@pytest.mark.slow
def test_a_resumed_run_gives_identical_results(small_out: Path, tmp_path: Path):
    methods = ("sal", "sal-no-pfp", "q-learning", "optimum")
    config = replace(BenchmarkConfig.quick_config(), tasks=("corridor", "cliffwalking"), methods=methods)
    out = tmp_path / "resumed"
    run_benchmark(None, None, 2, out_dir=out, config=config)
    units = sorted((out / "units").glob("*.parquet"))
    for path in units[::3]:  # lose a third of the units, as a killed run would
        path.unlink()
        path.with_suffix(".npz").unlink()
    run = run_benchmark(None, None, 2, out_dir=out, config=config)
    assert run.manifest["timings"]["units_skipped"] == len(units) - len(units[::3])
    assert tables_equal(pq.read_table(out / "results.parquet"), pq.read_table(small_out / "results.parquet"))


def test_benchmark_options_are_refused_before_anything_runs(tmp_path: Path):
    out = tmp_path / "never"
    result = CliRunner().invoke(app, ["reproduce", "benchmark", "--tasks", "pong", "--out", str(out), "--quiet"])
    assert result.exit_code == 2 and "unknown task 'pong'" in result.output
    result = CliRunner().invoke(app, ["reproduce", "quadrotor", "--methods", "sal", "--out", str(out), "--quiet"])
    assert result.exit_code == 2 and "--methods applies to the benchmark study" in result.output
    assert not out.exists()


def test_the_default_reproduce_does_not_include_the_benchmark_but_everything_does():
    from salrl.reproduce import ReproduceOptions  # noqa: PLC0415

    assert "benchmark" not in ReproduceOptions().studies
    assert "benchmark" in ReproduceOptions(study="everything").studies

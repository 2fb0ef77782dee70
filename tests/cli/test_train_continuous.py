"""``salrl train --env quadrotor-continuous``: the continuous study's run from the command line, its linear policy
file (salrl-policy version 2), and ``salrl demo generate/info`` on float observations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from salrl.api import evaluate, load_policy, save_policy
from salrl.cli import app
from salrl.data.formats import FormatError
from salrl.data.io import load_dataset
from salrl.envs.quadrotor import QuadrotorConfig
from salrl.envs.quadrotor.continuous import CONTINUOUS_ENV_ID, ContinuousQuadrotorEngine
from salrl.experiments.continuous import ContinuousStudyConfig, run_continuous_method
from salrl.rl.continuous import LinearPolicy, RBFFeatures, TileCoding, features_from_spec
from salrl.sal.history import load_history

CONTINUOUS = ["--env", "quadrotor-continuous"]
SMALL = ["--iterations", "2", "--set", "al.train_trajectories=50", "--quiet"]


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def bad_demo(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("demo") / "bad.npz"
    result = invoke("demo", "generate", *CONTINUOUS, "-c", "oscillated", "--out", str(path), "-n", "231")
    assert result.exit_code == 0, result.output
    return path


def test_demo_generate_writes_float_observations(bad_demo: Path):
    data = load_dataset(bad_demo)
    assert data.env_id == CONTINUOUS_ENV_ID and data.n_states is None
    assert data.states.shape == (231, 200, 2) and data.states.dtype == np.float64
    assert data.metadata["pd_on"] == "state" and data.metadata["demo"] == "bad"
    # The cells recomputed from the file are the PD's own cells: every start cell once, in order.
    cells = ContinuousQuadrotorEngine().trajectories(data)
    np.testing.assert_array_equal(cells.initial_states, np.arange(231))


def test_demo_info_reads_a_continuous_file(bad_demo: Path):
    result = invoke("demo", "info", str(bad_demo), "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    engine = ContinuousQuadrotorEngine()
    expected = engine.measure_fn(engine.trajectories(load_dataset(bad_demo))).mean()
    assert summary["performance_M"]["mean"] == pytest.approx(expected)
    assert summary["coverage"]["states_started"] == 231 and summary["crossings"] is not None


@pytest.mark.parametrize(("args", "message"), [
    (["--pd-on", "bin-centre"], "--pd-on applies to --env quadrotor-continuous"),
    ([*CONTINUOUS, "--pd-on", "cell"], "--pd-on must be"),
    (["--env", "taxi"], "--env must be quadrotor or quadrotor-continuous"),
])  # fmt: skip
def test_demo_generate_bad_env_options(tmp_path: Path, args, message):
    out = tmp_path / "d.npz"
    result = invoke("demo", "generate", "-c", "overdamped", "--out", str(out), *args)
    assert result.exit_code == 2 and message in result.output and not out.exists()


@pytest.mark.parametrize("method", ["sal", "al"])
def test_train_continuous_writes_history_and_a_linear_policy(tmp_path: Path, bad_demo: Path, method: str):
    out = tmp_path / method
    result = invoke("train", *CONTINUOUS, "--method", method, "--demo", str(bad_demo), "--out", str(out), *SMALL)
    assert result.exit_code == 0, result.output
    table = pq.read_table(out / "history.parquet")
    assert set(table.column("iteration").to_pylist()) == {0, 1, 2}
    saved = load_policy(out / "policy.npz")
    assert saved.env_id == CONTINUOUS_ENV_ID and saved.meta["version"] == 2 and saved.meta["kind"] == "linear"
    assert saved.linear is not None and saved.linear.n_members == 3  # π̂ votes over π_0, π_1, π_2
    np.testing.assert_array_equal(load_history(out / "history.npz").final.fused, saved.actions)
    # The same run through the library: the file holds exactly its π̂.
    config = ContinuousStudyConfig.from_dict(json.loads((out / "run.json").read_text())["config"])
    engine = config.engine()
    demo = engine.trajectories(load_dataset(bad_demo))
    run = run_continuous_method(method, config, engine, demo, np.random.default_rng(0))
    np.testing.assert_array_equal(run.policy.thetas, saved.linear.thetas)
    np.testing.assert_array_equal(run.policy.weights, saved.linear.weights)


def test_train_continuous_one_tiling_and_evaluate(tmp_path: Path):
    out = tmp_path / "rl"
    result = invoke("train", *CONTINUOUS, "--method", "rl", "--out", str(out), *SMALL, "--set", "features.tilings=1")
    assert result.exit_code == 0, result.output
    saved = load_policy(out / "policy.npz")
    assert saved.linear is not None and saved.linear.features.n_basis == 231
    # salrl evaluate executes the linear policy with its own features, not the engine's default 8 tilings.
    summary = json.loads(invoke("evaluate", "--policy", str(out / "policy.npz"), "--json").stdout)
    engine = ContinuousQuadrotorEngine(QuadrotorConfig(), TileCoding.grid(QuadrotorConfig()))
    direct = engine.execute(saved.linear, engine.initial_states, np.random.default_rng(0))
    assert summary["performance"] == pytest.approx(direct.performance)


@pytest.mark.parametrize(("args", "message"), [
    ([*CONTINUOUS, "--method", "sal"], "salrl demo generate --env quadrotor-continuous"),
    ([*CONTINUOUS, "--method", "rl", "--set", "features.tilings=0"], "features.tilings must be a positive integer"),
    ([*CONTINUOUS, "--method", "rl", "--set", "n_z_bins=3"], "unknown key"),
    (["--env", "corridor", "--method", "rl"], "choose quadrotor or quadrotor-continuous"),
])  # fmt: skip
def test_train_continuous_bad_input(tmp_path: Path, args, message):
    out = tmp_path / "never"
    result = invoke("train", "--out", str(out), "--quiet", *args)
    assert result.exit_code == 2 and message in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_train_continuous_refuses_a_tabular_demonstration(tmp_path: Path):
    tabular = tmp_path / "tabular.npz"
    assert invoke("demo", "generate", "-c", "oscillated", "--out", str(tabular), "-n", "231").exit_code == 0
    result = invoke("train", *CONTINUOUS, "--method", "al", "--demo", str(tabular), "--out", str(tmp_path / "x"))
    assert result.exit_code == 2 and "expected 'salrl/Quadrotor1DContinuous-v0'" in result.output


def test_train_lists_the_continuous_settings():
    result = invoke("train", *CONTINUOUS, "--list-settings")
    assert result.exit_code == 0 and "features.tilings" in result.stdout and "pd_on" in result.stdout


# ---------------------------------------------------------------------------------------------- the file format
CONFIG = QuadrotorConfig()


def _vote(features) -> LinearPolicy:
    rng = np.random.default_rng(3)
    engine = ContinuousQuadrotorEngine(CONFIG, features)
    members = [LinearPolicy.greedy(rng.normal(size=features.count_shape), features, engine.anchors) for _ in range(3)]
    return members[0].vote(members, np.array([0.2, 0.5, 0.3]))


@pytest.mark.parametrize("features", [TileCoding.for_config(CONFIG), RBFFeatures.for_config(CONFIG)], ids=repr)
def test_linear_policy_round_trip(tmp_path: Path, features):
    policy = _vote(features)
    path = save_policy(tmp_path / "p.npz", policy, env_id=CONTINUOUS_ENV_ID, env_config=CONFIG.to_dict(), note="x")
    saved = load_policy(path)
    assert saved.linear is not None and saved.meta["note"] == "x"
    np.testing.assert_array_equal(saved.linear.features.params, features.params)
    for name in ("thetas", "biases", "weights", "actions"):
        np.testing.assert_array_equal(getattr(saved.linear, name), getattr(policy, name))
    assert evaluate(saved).performance == evaluate(policy, CONTINUOUS_ENV_ID).performance


def test_the_table_of_a_linear_file_is_its_members_own(tmp_path: Path):
    policy = _vote(TileCoding.for_config(CONFIG))
    path = save_policy(tmp_path / "p.npz", policy, env_id=CONTINUOUS_ENV_ID, env_config=CONFIG.to_dict())
    saved = load_policy(_rewrite(path, actions=1 - policy.actions))  # a copy that disagrees is not believed
    np.testing.assert_array_equal(saved.actions, policy.actions)


def test_a_table_is_still_written_as_version_1(tmp_path: Path):
    path = save_policy(tmp_path / "t.npz", np.zeros(231, dtype=np.int64), env_id="salrl/Quadrotor1D-v0",
                       env_config=CONFIG.to_dict(), n_actions=2)  # fmt: skip
    assert load_policy(path).meta["version"] == 1 and load_policy(path).linear is None


def _rewrite(path: Path, **changes) -> Path:
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(arrays["meta"].item())
    for key, value in changes.items():
        if key in arrays and key != "meta":
            arrays[key] = value
        else:
            meta[key] = value
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(("changes", "message"), [
    ({"thetas": np.zeros((3, 5, 2))}, "'thetas' must be a float array of shape"),
    ({"weights": np.array([0.2, -0.5, 0.3])}, "weights non-negative"),
    ({"biases": np.full((3, 231, 2), np.nan)}, "must be finite"),
    ({"n_members": 10**9}, "n_members must be an integer"),
    ({"features": {"kind": "tiles"}}, "feature spec"),
    ({"features": {"kind": "cubes"}}, "kind 'tiles' or 'rbf'"),
    ({"kind": "forest"}, "unknown policy kind"),
    ({"version": 1}, "unknown policy kind"),
    ({"n_actions": 5}, "n_actions is 5"),
    # A few KB that would make the reader allocate gigabytes (ψ of 231 cells × a million tiles).
    ({"features": TileCoding(n_z=31, n_v=31, offsets=np.zeros((1024, 2))).spec()}, "more than a policy file may hold"),
    ({"features": TileCoding.for_config(CONFIG).spec() | {"offsets": [[10**400, 0.0]]}}, "too large for a float"),
    ({"features": RBFFeatures.for_config(CONFIG).spec() | {"width": 1e-320}}, "width must be a number in"),
    ({"features": TileCoding.for_config(CONFIG).spec() | {"z_range": [0.0, 5e-324]}}, "apart"),
])  # fmt: skip
def test_a_bad_linear_policy_file_is_refused(tmp_path: Path, changes, message):
    path = save_policy(tmp_path / "p.npz", _vote(TileCoding.for_config(CONFIG)), env_id=CONTINUOUS_ENV_ID,
                       env_config=CONFIG.to_dict())  # fmt: skip
    with pytest.raises(FormatError, match=message):
        load_policy(_rewrite(path, **changes))


def test_a_feature_spec_asking_for_too_much_is_refused():
    spec = TileCoding.for_config(CONFIG).spec() | {"n_z": 10_000, "n_v": 10_000}
    with pytest.raises(ValueError, match="more than"):
        features_from_spec(spec)
    assert features_from_spec(RBFFeatures.for_config(CONFIG).spec()).n_basis == 77

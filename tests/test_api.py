"""The public API: a cheap ``import salrl``, every ``__all__`` name, ``salrl.evaluate`` on any policy kind,
policy files, ``salrl evaluate`` and ``salrl animate``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

import salrl
from salrl.api import SavedPolicy, evaluate, load_policy, rollout_frames, save_policy
from salrl.cli import app
from salrl.data.formats import FormatError
from salrl.demos.pd import pd_controller
from salrl.envs.quadrotor import QuadrotorConfig, QuadrotorEngine
from salrl.rl.evaluation import evaluate as evaluate_on_engine
from salrl.rl.features import OneHotFeatures
from salrl.rl.policies import Policy

CONFIG = QuadrotorConfig()
GOOD = pd_controller("good").action_table(CONFIG)
BAD = pd_controller("bad").action_table(CONFIG)
runner = CliRunner()


# ---------------------------------------------------------------------------------------------- the package face
def test_import_salrl_compiles_nothing():
    code = (
        "import sys, salrl; "
        "heavy = sorted(m for m in sys.modules if m == 'numba' or m.startswith(('numba.', 'salrl.kernels'))); "
        "print(len(heavy), 'salrl/Quadrotor1D-v0' in __import__('gymnasium').registry)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["0", "True"]


def test_every_public_name_resolves_and_dir_lists_them():
    assert len(salrl.__all__) == len(set(salrl.__all__)) >= 30
    for name in salrl.__all__:
        assert getattr(salrl, name) is not None, name
    listed = dir(salrl)
    for name in ("run_sal", "evaluate", "load_policy", "QuadrotorEngine", "GymEngine", "TabularMDP", "interop"):
        assert name in listed
    assert salrl.evaluate is evaluate and salrl.Policy is Policy
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = salrl.nope


# ---------------------------------------------------------------------------------------------- evaluate anything
class _Predictor:
    """Stable-Baselines3's ``predict`` contract: (actions, state), batched over Discrete observations."""

    def __init__(self, table, batched=True):
        self.table, self.batched, self.calls = table, batched, 0

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        self.calls += 1
        obs = np.asarray(obs)
        if obs.ndim and not self.batched:
            raise ValueError("single observations only")
        return self.table[obs], state


def test_every_policy_kind_gives_the_same_evaluation():
    results = [
        evaluate(Policy.from_actions(GOOD, 2), seed=3),
        evaluate(GOOD, seed=3),
        evaluate(lambda s: GOOD[s], seed=3),
        evaluate(_Predictor(GOOD), seed=3),
        evaluate(_Predictor(GOOD, batched=False), seed=3),
    ]
    for r in results[1:]:
        assert r.to_dict() == results[0].to_dict()
        np.testing.assert_array_equal(r.per_trajectory, results[0].per_trajectory)


def test_a_batched_predict_is_called_once():
    model = _Predictor(GOOD)
    evaluate(model)
    assert model.calls == 1


def test_evaluate_is_the_engines_protocol():
    engine = QuadrotorEngine(CONFIG)
    own = evaluate_on_engine(engine, Policy.from_actions(BAD, 2), OneHotFeatures(231, 2), np.random.default_rng(5))
    result = evaluate(BAD, "quadrotor", "tracking", seed=np.random.default_rng(5))
    assert result.performance == pytest.approx(own.performance)
    assert result.crossings == pytest.approx(own.crossings)
    assert result.crossing_fraction == pytest.approx(own.crossing_fraction)
    assert result.n_trajectories == 231 and result.measure == "tracking" and result.lower_is_better


def test_measures_and_rollouts_per_start():
    tracking = evaluate(GOOD, measure="tracking", rollouts_per_start=3, seed=1)
    crash = evaluate(GOOD, measure="tracking+crash", rollouts_per_start=3, seed=1)
    ret = evaluate(GOOD, measure="return", rollouts_per_start=3, seed=1)
    assert tracking.n_trajectories == 693 and tracking.per_start.shape == (231,)
    assert crash.performance == pytest.approx(tracking.performance + 100 * tracking.crossings)
    assert ret.performance == pytest.approx(ret.mean_return) and not ret.lower_is_better
    assert tracking.crossings > 0  # the overdamped PD leaves the range from the doomed states
    # starts are the 231 states, each repeated
    np.testing.assert_array_equal(tracking.trajectories.initial_states, np.repeat(np.arange(231), 3))


def test_seeds_are_ints_or_generators_and_determine_the_result():
    a = evaluate(BAD, rollouts_per_start=2, seed=9, epsilon=0.1)
    b = evaluate(BAD, rollouts_per_start=2, seed=np.random.default_rng(9), epsilon=0.1)
    c = evaluate(BAD, rollouts_per_start=2, seed=10, epsilon=0.1)
    np.testing.assert_array_equal(a.per_trajectory, b.per_trajectory)
    assert not np.array_equal(a.per_trajectory, c.per_trajectory)


def test_other_environments_by_id_and_short_id():
    corridor = salrl.CorridorConfig()
    optimal = corridor.optimal_actions()
    result = evaluate(optimal, env="corridor")
    # from every state the optimal policy delivers: R1 = 10, plus R2 = 1 where the pick-up is still ahead
    assert result.measure == "return" and result.trajectories.terminated.all()
    assert result.per_trajectory.min() == 10.0 and result.per_trajectory.max() == 11.0
    lake = evaluate(np.zeros(16, dtype=np.int64), env="FrozenLake-v1")
    assert lake.env_id == "FrozenLake-v1" and lake.n_trajectories == 1
    with pytest.raises(ValueError, match="quadrotor's"):
        evaluate(optimal, env="corridor", measure="tracking")


def test_gym_engine_takes_an_id():
    engine = salrl.GymEngine("FrozenLake-v1", horizon=10, start="toy_text")
    assert engine.n_states == 16 and engine.env_id == "FrozenLake-v1"


@pytest.mark.parametrize(
    "policy, match",
    [
        (np.zeros(5, dtype=np.int64), "shape"),
        (np.zeros(231), "integer"),
        (lambda s: 0.5, "discrete action"),
        (object(), "cannot evaluate"),
    ],
)
def test_bad_policies_are_refused(policy, match):
    with pytest.raises((ValueError, TypeError), match=match):
        evaluate(policy)


def test_bad_rollouts_per_start_refused():
    with pytest.raises(ValueError, match="rollouts_per_start"):
        evaluate(GOOD, rollouts_per_start=0)


# ---------------------------------------------------------------------------------------------- policy files
def test_policy_written_by_salrl_train_loads(tmp_path):
    out = tmp_path / "rl"
    args = ["train", "--method", "rl", "--out", str(out), "--iterations", "1", "--set", "al.train_trajectories=20"]
    assert runner.invoke(app, [*args, "--seed", "4", "--quiet"]).exit_code == 0
    saved = load_policy(out / "policy.npz")
    assert isinstance(saved, SavedPolicy) and saved.meta["method"] == "rl" and saved.meta["seed"] == 4
    assert saved.meta["version"] == 1 and saved.linear is None
    assert evaluate(saved, seed=0).performance == evaluate(saved.actions, seed=0).performance


def test_saved_policy_carries_its_environment(tmp_path):
    config = QuadrotorConfig(horizon=40)
    path = save_policy(
        tmp_path / "p.npz", BAD, env_id="salrl/Quadrotor1D-v0", env_config=config.to_dict(), n_actions=2, note="x"
    )
    saved = load_policy(path)
    assert saved.meta["note"] == "x"
    result = evaluate(saved)
    assert result.trajectories.horizon == 40


def test_policy_files_refuse_what_they_cannot_read(tmp_path):
    bad = tmp_path / "other.npz"
    np.savez(bad, actions=GOOD, meta=np.array(json.dumps({"format": "something-else", "version": 1})))
    with pytest.raises(FormatError, match="not a salrl-policy file"):
        load_policy(bad)
    newer = tmp_path / "newer.npz"
    np.savez(newer, actions=GOOD, meta=np.array(json.dumps({"format": "salrl-policy", "version": 9})))
    with pytest.raises(FormatError, match="newer"):
        load_policy(newer)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, actions=np.array([object()]), meta=np.array("{}"))
    with pytest.raises(FormatError, match="pickled"):
        load_policy(pickled)
    with pytest.raises(FormatError, match="no such file"):
        load_policy(tmp_path / "missing.npz")


# ---------------------------------------------------------------------------------------------- the CLI
@pytest.fixture()
def policy_file(tmp_path):
    return save_policy(
        tmp_path / "policy.npz", GOOD, env_id="salrl/Quadrotor1D-v0", env_config=CONFIG.to_dict(), n_actions=2
    )


def test_cli_evaluate(policy_file):
    result = runner.invoke(app, ["evaluate", "--policy", str(policy_file), "--json", "--measure", "tracking+crash"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    expected = evaluate(GOOD, measure="tracking+crash", seed=0)
    assert summary["performance"] == pytest.approx(expected.performance)
    assert summary["n_trajectories"] == 231 and summary["measure"] == "tracking+crash"
    table = runner.invoke(app, ["evaluate", "--policy", str(policy_file)])
    assert table.exit_code == 0 and "M (tracking" in table.stdout


@pytest.mark.parametrize(
    "args, match",
    [
        (["--measure", "speed"], "--measure must be one of"),
        (["--rollouts-per-start", "0"], "--rollouts-per-start"),
        (["--env", "quadcopter"], "unknown environment"),
        (["--set", "horizon=-1"], "horizon"),
    ],
)
def test_cli_evaluate_refuses_bad_input(policy_file, args, match):
    result = runner.invoke(app, ["evaluate", "--policy", str(policy_file), *args])
    assert result.exit_code == 2 and match in result.stderr and "Traceback" not in result.output


def test_cli_animate_a_demonstrator(tmp_path):
    out = tmp_path / "bad.gif"
    result = runner.invoke(app, ["animate", "--method", "pd-bad", "--start", "3,5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    with Image.open(out) as gif:
        assert gif.size == (160, 240) and gif.n_frames > 1
    again = runner.invoke(app, ["animate", "--method", "pd-bad", "--out", str(out)])
    assert again.exit_code == 2 and "--force" in again.stderr


def test_cli_animate_a_policy_file(policy_file, tmp_path):
    out = tmp_path / "good.gif"
    result = runner.invoke(app, ["animate", "--policy", str(policy_file), "--start", "40", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "from state 40, 201 frames at 5 fps" in result.stdout


@pytest.mark.parametrize(
    "args, match",
    [
        ([], "exactly one of --policy"),
        (["--method", "pd-best"], "--method must be one of"),
        (["--method", "pd-good", "--start", "30,2"], "Z must lie"),
        (["--method", "pd-good", "--fps", "0"], "--fps"),
    ],
)
def test_cli_animate_refuses_bad_input(tmp_path, args, match):
    out = tmp_path / "x.gif"
    result = runner.invoke(app, ["animate", *args, "--out", str(out)])
    assert result.exit_code == 2 and match in result.stderr
    assert not out.exists()


def test_rollout_frames_follow_the_trajectory():
    frames, trajectory = rollout_frames(GOOD, "quadrotor", 0, seed=0)
    assert len(frames) == trajectory.lengths[0] + 1 == 201
    frames, trajectory = rollout_frames(salrl.CorridorConfig().optimal_actions(), "corridor", 0)
    assert len(frames) == 1 + trajectory.lengths[0] and trajectory.terminated[0]


def test_int_seeds_wherever_a_generator_is_expected():
    q = np.zeros((231, 2))  # all ties: the choice is the generator's
    np.testing.assert_array_equal(Policy.greedy(q, 3).actions, Policy.greedy(q, np.random.default_rng(3)).actions)
    np.testing.assert_array_equal(
        Policy.random_deterministic(231, 2, 5).actions,
        Policy.random_deterministic(231, 2, np.random.default_rng(5)).actions,
    )
    engine = QuadrotorEngine(CONFIG)
    np.testing.assert_array_equal(
        engine.sample_start_states(10, 2), engine.sample_start_states(10, np.random.default_rng(2))
    )
    data = salrl.generate_demonstration(salrl.pd_controller("bad"), 4, QuadrotorConfig(horizon=5), n_trajectories=3)
    assert data.n_trajectories == 3


def test_environment_objects_and_engines_are_accepted_too():
    import gymnasium as gym

    optimal = salrl.CorridorConfig().optimal_actions()
    by_id = evaluate(optimal, env="salrl/Corridor-v0", seed=1)
    by_env = evaluate(optimal, env=gym.make("salrl/Corridor-v0"), seed=1)
    engine = salrl.GymEngine("salrl/Corridor-v0", horizon=100)
    by_engine = evaluate(optimal, env=engine, seed=1)
    np.testing.assert_array_equal(by_id.per_trajectory, by_env.per_trajectory)
    np.testing.assert_array_equal(by_id.per_trajectory, by_engine.per_trajectory)


def test_several_rollouts_per_start_differ_where_the_start_is_random():
    config = QuadrotorConfig(start="random")
    result = evaluate(GOOD, env_config=config, rollouts_per_start=4, seed=0)
    spread = result.per_trajectory.reshape(231, 4).std(axis=1)
    assert np.count_nonzero(spread) > 100  # random points inside the start bin give different trajectories

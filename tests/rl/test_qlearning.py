"""Tabular Q-learning (Section V.C, eq. 8; SEED-NOTES items 5, 9, 10).

* the learning-rate schedule of eq. 8, as a formula and as the table the loops read;
* the compiled and the Python loops really apply it: Q updates recomputed by hand from recorded
  trajectories;
* convergence to Q* of value iteration on Gymnasium's toy-text MDPs (MushroomRL's exact checks);
* seeded golden values (MushroomRL ``test_td.py``), which catch any unintended behavioural change.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from salrl.envs.quadrotor import QuadrotorConfig, QuadrotorEngine
from salrl.rl.engine import GymEngine
from salrl.rl.qlearning import QLearner, QLearningConfig, alpha_schedule

from ._helpers import GAMMA, eq8, replay_final_states, replay_q_updates, value_iteration

FLOOR_T = 760_088
"""First step at which eq. 8 sits on its floor: 0.2·0.99999^760086 > 1e-4 > 0.2·0.99999^760087."""


def _ulps(a, b) -> float:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.max(np.abs(a - b) / np.spacing(np.maximum(np.abs(a), np.abs(b)))))


# ------------------------------------------------------------------------------------ eq. 8
def test_floor_step_of_eq8():
    assert 0.2 * 0.99999 ** (FLOOR_T - 2) > 1e-4 > 0.2 * 0.99999 ** (FLOOR_T - 1)


@pytest.mark.parametrize("t", [1, 2, 3, 10, 1000, 100_000, 500_000, FLOOR_T - 1, FLOOR_T, FLOOR_T + 1, 10**6, 10**9])
def test_step_size_follows_eq8(t):
    config = QLearningConfig()
    assert _ulps(config.step_size(t), eq8(t)) <= 2.0
    if t >= FLOOR_T:
        assert config.step_size(t) == 1e-4
    else:
        assert config.step_size(t) > 1e-4


def test_step_size_first_values_and_domain():
    config = QLearningConfig()
    np.testing.assert_allclose(
        [config.step_size(t) for t in (1, 2, 3)], [0.2, 0.2 * 0.99999, 0.2 * 0.99999**2], rtol=1e-15
    )
    assert config.step_size(1) == 0.2
    with pytest.raises(ValueError, match="t >= 1"):
        config.step_size(0)


def test_alpha_table_is_eq8_until_and_at_its_floor():
    config = QLearningConfig()
    table = config.schedule().table
    # Every 11th step, and every step around the floor.
    t = np.union1d(np.arange(1, table.shape[0] + 1, 11), np.arange(FLOOR_T - 500, table.shape[0] + 1))
    expected = np.array([eq8(int(k)) for k in t])
    # The table is the C library's pow, as eq8 (Python's own): exactly, on every machine (numpy's vectorised
    # pow, which it once was, differs in the last bits on AVX-512 machines).
    np.testing.assert_array_equal(table[t - 1], expected)
    assert all(table[k - 1] == config.step_size(int(k)) for k in t[::97])
    # The table reaches the floor and holds it at its end: the loops use alpha_min past the end.
    assert table[FLOOR_T - 2] > 1e-4
    assert table[FLOOR_T - 1] == 1e-4 and table[-1] == 1e-4
    assert table.shape[0] >= FLOOR_T
    assert np.all(np.diff(table) <= 0.0)
    assert config.alpha_min == 1e-4


def test_alpha_table_is_shared_and_read_only():
    config = QLearningConfig()
    assert config.schedule().table is QLearningConfig().schedule().table
    with pytest.raises(ValueError, match="read-only"):
        config.schedule().table[0] = 1.0


def test_alpha_schedule_other_parameters():
    table = alpha_schedule(0.5, 0.9, 0.01)
    expected = [max(0.01, 0.5 * 0.9 ** float(k)) for k in range(table.shape[0])]
    np.testing.assert_array_equal(table, expected)
    # 0.5·0.9^37 ≈ 0.0101 is the last value above the floor.
    assert table[37] > 0.01 and table[38] == 0.01 and table[-1] == 0.01


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"epsilon": 1.5}, r"epsilon must lie in \[0, 1\]"),
        ({"epsilon": -0.01}, r"epsilon must lie in \[0, 1\]"),
        ({"epsilon": float("nan")}, r"epsilon must lie in \[0, 1\]"),
        ({"alpha0": 0.0}, r"alpha0 must lie in \(0, 1\]"),
        ({"alpha_decay": 1.5}, r"alpha_decay must lie in \(0, 1\]"),
        ({"alpha_min": 0.5}, r"alpha_min must lie in \[0, alpha0\]"),
        ({"q_init": float("inf")}, "q_init must be finite"),
    ],
)
def test_config_rejects_bad_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        QLearningConfig(**kwargs)


def test_fresh_learner_restarts():
    learner = QLearner.fresh(5, 3, QLearningConfig(q_init=2.5))
    assert learner.steps == 0 and learner.q.shape == (5, 3) and np.all(learner.q == 2.5)
    copy = learner.copy()
    copy.q[0, 0] = -1.0
    assert learner.q[0, 0] == 2.5


# -------------------------------------------------------------- the loops apply eq. 8
CENTRE_STARTS = np.array([115, 114, 116, 104, 126, 105])  # the target state and neighbours: no range exit in 40 steps


def _next_state(config: QuadrotorConfig, state: int, action: int) -> int:
    states, _ = replay_final_states(config, [state], np.array([[action]]))
    return int(states[0, 1])


def _short_engine(horizon: int) -> tuple[QuadrotorConfig, QuadrotorEngine]:
    config = QuadrotorConfig(horizon=horizon)
    return config, QuadrotorEngine(config)


def test_kernel_reward_table_updates_equal_hand_computation():
    config, engine = _short_engine(40)
    reward = np.random.default_rng(0).normal(size=(config.n_states, 2))
    learner = QLearner.fresh(config.n_states, 2, QLearningConfig(epsilon=0.3))
    batch = engine.learn(learner, CENTRE_STARTS, np.random.default_rng(1), reward=reward, record=True)
    assert batch.crossings.sum() == 0
    recorded = batch.trajectories
    states_ext, _ = replay_final_states(config, CENTRE_STARTS, recorded.actions)
    # The recorded trajectory is the environment's own (deterministic without range exits).
    np.testing.assert_array_equal(states_ext[:, :-1], recorded.states)
    assert len(np.unique(recorded.actions)) == 2
    rewards = reward[recorded.states.astype(np.int64), recorded.actions.astype(np.int64)]
    q_hand, t = replay_q_updates(np.zeros((config.n_states, 2)), states_ext, recorded.actions, rewards, GAMMA, eq8)
    assert learner.steps == t == CENTRE_STARTS.size * 40
    np.testing.assert_allclose(learner.q, q_hand, rtol=1e-13, atol=1e-15)
    assert np.count_nonzero(learner.q) > 20


def test_kernel_handcrafted_updates_cross_the_floor_of_eq8():
    config, engine = _short_engine(40)
    learner = QLearner.fresh(config.n_states, 2, QLearningConfig(epsilon=0.3, q_init=-5.0))
    learner.steps = FLOOR_T - 100  # the next 240 updates straddle the floor of eq. 8
    batch = engine.learn(learner, CENTRE_STARTS, np.random.default_rng(2), record=True)
    assert batch.crossings.sum() == 0
    recorded = batch.trajectories
    states_ext, env_rewards = replay_final_states(config, CENTRE_STARTS, recorded.actions)
    np.testing.assert_array_equal(states_ext[:, :-1], recorded.states)
    # The handcrafted reward of Section V.C: −|10 − Z_{t+1}|.
    np.testing.assert_array_equal(recorded.rewards, env_rewards)
    np.testing.assert_array_equal(recorded.rewards, -np.abs(10 - states_ext[:, 1:] // 11))
    q_hand, t = replay_q_updates(
        np.full((config.n_states, 2), -5.0), states_ext, recorded.actions, env_rewards, GAMMA, eq8, t0=FLOOR_T - 100
    )
    assert learner.steps == t
    np.testing.assert_allclose(learner.q, q_hand, rtol=1e-13)
    # Would a constant α (either end of the schedule) give the same table? It must not.
    for constant in (0.2, 1e-4):
        q_const, _ = replay_q_updates(
            np.full((config.n_states, 2), -5.0),
            states_ext,
            recorded.actions,
            env_rewards,
            GAMMA,
            lambda _t, c=constant: c,
        )
        assert np.max(np.abs(q_const - learner.q)) > 1e-9


def test_one_state_learning_with_a_constant_reward():
    """Horizon 1 from the target state, greedy on a known Q: three updates of Q(115, 0) by eq. 8."""
    config, engine = _short_engine(1)
    learner = QLearner.fresh(config.n_states, 2, QLearningConfig(epsilon=0.0))
    learner.q[:, 0] = 1.0  # action 0 greedy everywhere
    reward = np.full((config.n_states, 2), 5.0)
    s1 = _next_state(config, 115, 0)
    q = learner.q.copy()
    for t in (1, 2, 3):
        batch = engine.learn(learner, np.array([115]), np.random.default_rng(t), reward=reward, record=True)
        assert batch.trajectories.actions[0, 0] == 0
        q[115, 0] += eq8(t) * (5.0 + GAMMA * q[s1].max() - q[115, 0])
        assert learner.steps == t
        assert learner.q[115, 0] == pytest.approx(q[115, 0], rel=1e-15)
        if t == 1:
            assert learner.q[115, 0] == pytest.approx(1.0 + 0.2 * (5.0 + 0.9 - 1.0), rel=1e-15)  # 1.98
    # Nothing else moved.
    untouched = np.ones(config.n_states, dtype=bool)
    untouched[115] = False
    assert np.all(learner.q[untouched, 0] == 1.0) and np.all(learner.q[:, 1] == 0.0)


def _frozen_lake_goal_updates(learner: QLearner, n: int) -> list[float]:
    """FrozenLake 4x4, deterministic: from state 14 action 2 (right) reaches the goal, r = 1, terminal."""
    engine = GymEngine(gym.make("FrozenLake-v1", is_slippery=False), horizon=1, gamma=GAMMA, start="toy_text")
    learner.q[14] = [-1.0, -1.0, 0.0, -1.0]
    values = []
    for k in range(n):
        batch = engine.learn(learner, np.array([14]), np.random.default_rng(k), record=True)
        assert batch.trajectories.actions[0, 0] == 2 and batch.trajectories.rewards[0, 0] == 1.0
        values.append(float(learner.q[14, 2]))
    return values


def test_gym_engine_applies_eq8_and_does_not_bootstrap_at_termination():
    learner = QLearner.fresh(16, 4, QLearningConfig(epsilon=0.0))
    values = _frozen_lake_goal_updates(learner, 3)
    q, expected = 0.0, []
    for t in (1, 2, 3):
        q += eq8(t) * (1.0 - q)  # terminal: target is the reward alone
        expected.append(q)
    np.testing.assert_allclose(values, expected, rtol=1e-15)


def test_constant_learning_rate_is_used_by_the_kernel():
    """alpha_decay = 1: a one-entry table whose value must hold for every step (regression, fixed in 422ddc5)."""
    config, engine = _short_engine(1)
    learner = QLearner.fresh(config.n_states, 2, QLearningConfig(alpha0=0.1, alpha_decay=1.0, epsilon=0.0))
    learner.q[:, 0] = 1.0
    reward = np.full((config.n_states, 2), 5.0)
    s1 = _next_state(config, 115, 0)
    q = learner.q.copy()
    for t in (1, 2, 3):
        engine.learn(learner, np.array([115]), np.random.default_rng(t), reward=reward)
        q[115, 0] += learner.config.step_size(t) * (5.0 + GAMMA * q[s1].max() - q[115, 0])
    assert learner.q[115, 0] == pytest.approx(q[115, 0], rel=1e-12)


def test_constant_learning_rate_is_used_by_the_gym_engine():
    """The same for the plain-Python loop: α ≡ 0.5 gives 0.5, 0.75, 0.875 on a terminal reward of 1."""
    learner = QLearner.fresh(16, 4, QLearningConfig(alpha0=0.5, alpha_decay=1.0, epsilon=0.0))
    values = _frozen_lake_goal_updates(learner, 3)
    np.testing.assert_allclose(values, [0.5, 0.75, 0.875], rtol=1e-15)


def test_learning_rate_past_the_table_cap_follows_eq8():
    config, engine = _short_engine(1)
    qconfig = QLearningConfig(alpha_decay=0.9999999, epsilon=0.0)
    learner = QLearner.fresh(config.n_states, 2, qconfig)
    learner.steps = 7_000_000
    learner.q[:, 0] = 1.0
    reward = np.full((config.n_states, 2), 5.0)
    # max_a Q(s', a) = 1 whatever s' is; eq. 8 gives α ≈ 0.0993 at this step, far above its floor.
    alpha = qconfig.step_size(7_000_001)
    assert alpha == pytest.approx(0.2 * 0.9999999**7_000_000) and 0.09 < alpha < 0.1
    expected = 1.0 + alpha * (5.0 + GAMMA * 1.0 - 1.0)
    engine.learn(learner, np.array([115]), np.random.default_rng(0), reward=reward)
    assert learner.q[115, 0] == pytest.approx(expected, rel=1e-12)


# ---------------------------------------------------------- convergence to Q* (value iteration)
def _learn_toy_text(env_id, kwargs, config, n_trajectories, seed, start="toy_text", initial_states=None, horizon=100):
    env = gym.make(env_id, **kwargs)
    n_s, n_a = env.observation_space.n, env.action_space.n
    q_star = value_iteration(env, GAMMA)
    engine = GymEngine(env, horizon=horizon, gamma=GAMMA, start=start, initial_states=initial_states)
    learner = QLearner.fresh(n_s, n_a, config)
    rng = np.random.default_rng(seed)
    batch = engine.learn(learner, engine.sample_start_states(n_trajectories, rng), rng)
    visited = batch.counts > 0
    return q_star, learner, visited


def _assert_greedy_matches(q, q_star, states, min_gap):
    ordered = np.sort(q_star, axis=1)
    clear = states & (ordered[:, -1] - ordered[:, -2] > min_gap)
    assert clear.sum() >= 3
    np.testing.assert_array_equal(q.argmax(axis=1)[clear], q_star.argmax(axis=1)[clear])


def test_frozen_lake_deterministic_default_decay_converges_to_q_star():
    q_star, learner, visited = _learn_toy_text(
        "FrozenLake-v1", {"is_slippery": False}, QLearningConfig(epsilon=1.0), 1500, seed=1
    )
    assert visited[:, :].sum() == 64  # every pair seen from uniformly random starts
    assert q_star[14, 2] == 1.0 and q_star[0].max() == pytest.approx(0.9**5)
    np.testing.assert_allclose(learner.q[visited], q_star[visited], atol=1e-3)
    _assert_greedy_matches(learner.q, q_star, visited.any(axis=1), 1e-6)


def test_frozen_lake_natural_resets_unit_alpha_is_exact():
    # α ≡ 1 on a deterministic MDP: each update is a Bellman backup, so Q reaches Q* exactly.
    config = QLearningConfig(epsilon=1.0, alpha0=1.0, alpha_decay=1.0, alpha_min=1.0)
    q_star, learner, visited = _learn_toy_text(
        "FrozenLake-v1", {"is_slippery": False}, config, 1000, seed=2, start=None
    )
    assert visited.sum() >= 30  # holes and the goal are never left
    np.testing.assert_allclose(learner.q[visited], q_star[visited], rtol=0, atol=1e-12)
    _assert_greedy_matches(learner.q, q_star, visited.any(axis=1), 1e-6)


@pytest.mark.slow
def test_frozen_lake_slippery_converges_to_q_star():
    config = QLearningConfig(epsilon=1.0, alpha0=0.3, alpha_decay=0.9999, alpha_min=0.005)
    q_star, learner, visited = _learn_toy_text("FrozenLake-v1", {"is_slippery": True}, config, 4000, seed=1)
    assert visited.sum() == 64
    err = np.abs(learner.q - q_star)[visited]
    assert err.mean() < 0.04 and err.max() < 0.15
    # The learnt Q is far closer to Q* than the initial table is.
    assert err.mean() < 0.25 * np.abs(q_star).mean()
    _assert_greedy_matches(learner.q, q_star, visited.any(axis=1), 0.03)


def test_cliff_walking_converges_to_q_star():
    config = QLearningConfig(epsilon=0.5, alpha0=1.0, alpha_decay=1.0, alpha_min=1.0)
    q_star, learner, visited = _learn_toy_text("CliffWalking-v1", {}, config, 200, seed=3, initial_states=np.arange(36))
    assert visited.sum() >= 140
    assert q_star.min() < -50  # the −100 of the cliff shows in Q*
    np.testing.assert_allclose(learner.q[visited], q_star[visited], rtol=0, atol=1e-9)
    _assert_greedy_matches(learner.q, q_star, visited.any(axis=1), 0.03)


# ----------------------------------------------------------------------------- golden values
def test_golden_values_kernel_handcrafted_reward():
    engine = QuadrotorEngine()
    learner = QLearner.fresh(231, 2)
    rng = np.random.default_rng(20240611)
    batch = engine.learn(learner, engine.sample_start_states(50, rng), rng)
    assert learner.steps == 10_000
    assert batch.performance == 1036.44
    golden = {
        0: (-86.76847717961107, -83.39105720535565),
        60: (-20.831215963878513, -28.989168491245415),
        115: (-0.3938612015985758, -0.16949417790471083),
        116: (-0.2505788824045448, -0.3471966958629512),
        230: (-89.54562223587946, -95.00220212400563),
    }
    for s, values in golden.items():
        np.testing.assert_allclose(learner.q[s], values, rtol=0, atol=1e-12)
    assert learner.q.sum() == pytest.approx(-8629.38341242011, abs=1e-9)


def test_golden_values_kernel_reward_table():
    engine = QuadrotorEngine()
    learner = QLearner.fresh(231, 2)
    reward = np.linspace(-1, 1, 462).reshape(231, 2)
    rng = np.random.default_rng(7)
    engine.learn(learner, engine.sample_start_states(30, rng), rng, reward=reward)
    golden = {
        104: (-0.3799051100847357, -0.34470081951813),
        115: (-0.0006878356315088059, 0.019706974845129455),
        126: (0.0, 0.16521981042171752),
    }
    for s, values in golden.items():
        np.testing.assert_allclose(learner.q[s], values, rtol=0, atol=1e-12)
    assert learner.q.sum() == pytest.approx(25.338654122406382, abs=1e-10)


def test_golden_values_gym_engine_frozen_lake():
    engine = GymEngine(gym.make("FrozenLake-v1", is_slippery=True), horizon=100, gamma=GAMMA, start="toy_text")
    learner = QLearner.fresh(16, 4, QLearningConfig(epsilon=0.5))
    rng = np.random.default_rng(11)
    engine.learn(learner, engine.sample_start_states(300, rng), rng)
    assert learner.steps == 968
    golden = {
        10: (0.19454542761031346, 0.28042830847409084, 0.03824110351811496, 0.03591553576456957),
        13: (0.074853872455512, 0.21085419971193708, 0.23141259787784946, 0.0),
        14: (0.017476543805195623, 0.4474587407504058, 0.7165165591393541, 0.5986815624181276),
    }
    for s, values in golden.items():
        np.testing.assert_allclose(learner.q[s], values, rtol=0, atol=1e-12)
    assert learner.q.sum() == pytest.approx(3.5262197522571705, abs=1e-12)

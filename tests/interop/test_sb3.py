"""Stable-Baselines3 as AL/SAL's RL step (salrl.interop.sb3), at a tiny budget. Runs where the ``sb3`` extra is
installed (CLARIFICATIONS 18: the README's test command does not install torch), skipped otherwise."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the sb3 extra (stable-baselines3 and torch)")

from salrl.al.apprenticeship import ALConfig, run_apprenticeship  # noqa: E402
from salrl.demos.continuous import generate_continuous_demonstration  # noqa: E402
from salrl.demos.pd import generate_demonstration, pd_controller  # noqa: E402
from salrl.envs.quadrotor import QuadrotorEngine  # noqa: E402
from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine  # noqa: E402
from salrl.interop.sb3 import SB3RL, RewardWrapper, env_for, mlp_policy  # noqa: E402
from salrl.rl.continuous import LinearPolicy  # noqa: E402
from salrl.rl.features import OneHotFeatures  # noqa: E402
from salrl.rl.policies import Policy  # noqa: E402

pytestmark = pytest.mark.slow  # each SB3 training takes seconds


def test_the_wrapper_pays_the_reward_of_the_state_acted_in():
    engine = QuadrotorEngine()
    table = np.arange(engine.n_states * 2, dtype=float).reshape(-1, 2)
    env = RewardWrapper(env_for(engine)(), lambda s, a: table[int(s), a])
    s, _ = env.reset(seed=0)
    for a in (1, 0, 1):
        s_next, r, *_ = env.step(a)
        assert r == table[s, a]
        s = s_next
    assert env.episodes == 1
    env.reset()
    assert env.episodes == 1  # a reset alone takes no step


def test_tabular_al_with_dqn_is_reproducible_and_counts_its_cost():
    engine = QuadrotorEngine()
    features = OneHotFeatures(engine.n_states, engine.n_actions)
    demo = generate_demonstration(pd_controller("bad"), 0, n_trajectories=231)
    config = ALConfig(iterations=1, train_trajectories=5)
    runs = []
    for _ in range(2):
        rl = SB3RL("dqn", total_timesteps=600, algorithm_kwargs={"learning_starts": 100})
        runs.append((run_apprenticeship(engine, features, demo, 7, config, rl=rl), rl))
    (a, rl_a), (b, rl_b) = runs
    np.testing.assert_array_equal(a.w, b.w)
    np.testing.assert_array_equal(a.final.policy, b.final.policy)
    assert [c.seed for c in rl_a.costs] == [c.seed for c in rl_b.costs] and len(rl_a.costs) == 1
    cost = rl_a.costs[0]
    assert cost.timesteps == 600 and cost.episodes == 3 and cost.seconds > 0 and np.isnan(cost.agreement)
    # π_1 is the network's own greedy table.
    table = rl_a.model.predict(np.arange(engine.n_states), deterministic=True)[0]
    np.testing.assert_array_equal(a.history[-1].policy, table)


def test_continuous_pi_is_the_networks_action_fitted_on_the_grid():
    engine = ContinuousQuadrotorEngine()
    demo = generate_continuous_demonstration(pd_controller("good"), np.random.default_rng(0), n_trajectories=231,
                                             engine=engine)  # fmt: skip
    rl = SB3RL("ppo", total_timesteps=256, algorithm_kwargs={"n_steps": 128, "batch_size": 64})
    reward = np.random.default_rng(1).normal(size=engine.count_shape)
    policy, batch = rl.optimal_policy(engine, reward, np.random.default_rng(2))
    assert isinstance(policy, LinearPolicy) and batch is None
    obs, cells = engine.grid_states(rl.per_cell)
    predicted = rl.model.predict(obs.astype(np.float32), deterministic=True)[0]
    assert rl.costs[0].agreement == np.mean(policy.act(obs, cells) == predicted)
    network = mlp_policy(rl.model, engine)  # the network itself, run by the compiled engine
    np.testing.assert_array_equal(network.act(obs), predicted)
    assert demo.n_trajectories == 231 and not isinstance(policy, Policy)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="algorithm"):
        SB3RL("a2c-ish")
    with pytest.raises(ValueError, match="total_timesteps"):
        SB3RL("dqn", total_timesteps=0)
    with pytest.raises(TypeError, match="make_env"):
        env_for(object())


def test_the_example_runs():
    import importlib.util  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    path = Path(__file__).resolve().parents[2] / "examples" / "sb3_sal_continuous.py"
    spec = importlib.util.spec_from_file_location("sb3_sal_continuous", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main("dqn", iterations=1, timesteps=300)
    sb3 = out["SB3 dqn"]
    assert len(sb3["M (SAL, eq. 4)"]) == 2 and len(sb3["costs"]) == 1 and sb3["costs"][0].timesteps == 300
    assert np.isfinite(sb3["M of the last network itself"]) and out["demonstration"] > 0

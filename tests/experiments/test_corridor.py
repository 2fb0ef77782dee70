"""The corridor study of Chapter 3: AL and IRL rewards, Q-learning, claims, figures, persistence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow.parquet as pq
import pytest

from salrl.envs.corridor import DROP, PICK_UP, CorridorConfig
from salrl.experiments.corridor import (
    CorridorStudyConfig,
    corridor_engine,
    demonstrator_optimal_states,
    episode_success,
    episodes_to_plateau,
    run_al,
    run_corridor_study,
)
from salrl.mdp import q_values
from salrl.reporting.claims import claims_to_json
from salrl.reporting.corridor_claims import corridor_claims
from salrl.reporting.corridor_figures import CORRIDOR_FIGURES, write_corridor_figures
from salrl.rl.policies import Policy
from salrl.rl.qlearning import QLearner
from salrl.settings import apply_overrides

CONFIG = CorridorStudyConfig()
ENV = CONFIG.env
DEMO = ENV.optimal_actions()
PATH = np.array([0, *range(10, 20)])
"""The 11 states the demonstrator visits from the start: block 1 without the cargo, then blocks 1-10 with it."""


@pytest.fixture(scope="module")
def al_reward():
    """AL with the default, exact RL algorithm (planning on the model): its fixed point is a reward
    under which the demonstrator is optimal. (With Q-learning inside, see the test of the loop below.)"""
    assert CONFIG.al_inner_rl == "planning"
    reward, result = run_al(CONFIG, np.random.default_rng(3))
    return reward, result


def test_al_reward_makes_the_demonstrator_optimal(al_reward):
    reward, result = al_reward
    assert np.linalg.norm(result.demo_mu - result.final.mu_bar) <= CONFIG.al.tolerance
    np.testing.assert_array_equal(reward, result.w.reshape(20, 4))  # Algorithm 1's output w, as a table
    model = ENV.model()
    q = q_values(model.mdp, CONFIG.gamma, reward, method="value-iteration")  # exact model, episodic
    mine = q[np.arange(20), DEMO]
    assert np.all(mine >= q.max(axis=1) - 1e-7 * np.abs(q).max())
    # Strictly optimal along the demonstrator's own path.
    assert demonstrator_optimal_states(model, reward, DEMO, CONFIG.gamma, strict=True)[PATH].all()
    # The goal carries the largest reward of its state (Figure 3.6).
    assert reward[ENV.goal_state].argmax() == DROP and reward[ENV.goal_state, DROP] > 0


def test_q_learning_from_the_al_reward_reaches_the_optimal_policy(al_reward):
    reward, _ = al_reward
    engine = corridor_engine(ENV, CONFIG.gamma)
    learner = QLearner.fresh(20, 4, CONFIG.qlearning)
    rng = np.random.default_rng(4)
    batch = engine.learn(learner, np.zeros(600, dtype=np.int64), rng, reward=reward, record=True)
    greedy = Policy.greedy(learner.q, rng)
    np.testing.assert_array_equal(greedy.actions[PATH], DEMO[PATH])
    run = engine.execute(greedy, np.zeros(1, dtype=np.int64), rng, record=True)
    success, steps = episode_success(run, ENV.goal_state)
    assert success[0] and steps[0] == 11
    # The training episodes' plateau is the exact ceiling (success of the optimal policy under ε).
    success, _ = episode_success(batch, ENV.goal_state)
    late = success[200:]
    p = ENV.model().success_probability(DEMO, CONFIG.epsilon)
    assert abs(late.mean() - p) < 4 * np.sqrt(p * (1 - p) / late.size)


def test_q_learning_inside_al_can_stop_on_a_reward_with_loops():
    """The diagnostic behind ``al_inner_rl``: a reward that Q-learning-inside-AL accepted, yet a loop pays more."""
    config = dataclasses.replace(CONFIG, al_inner_rl="q-learning")
    reward, result = run_al(config, np.random.default_rng(1))
    assert np.linalg.norm(result.demo_mu - result.final.mu_bar) <= config.al.tolerance  # it stopped at μ_D
    optimal = demonstrator_optimal_states(ENV.model(), reward, DEMO, CONFIG.gamma)
    assert not optimal.all()


def test_plateau_measure():
    s = np.zeros((2, 50), dtype=bool)
    s[:, 20:] = True
    assert episodes_to_plateau(s, 0.9, 10) == 29  # episodes 20..29 (0-based 20..28 true, 9/10 = 0.9)
    assert episodes_to_plateau(np.zeros((2, 50), dtype=bool), 0.5, 10) == 51


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("corridor")
    config = dataclasses.replace(CorridorStudyConfig.quick(), compare_runs=1)
    return run_corridor_study(config, 7, out), out


@pytest.mark.slow
def test_study_rows_and_persistence(quick):
    result, out = quick
    config = result.config
    table = pq.read_table(out / "results.parquet")
    assert table.equals(result.rows)
    assert {"method", "reward_setting", "seed", "episode", "success"} <= set(table.column_names)
    labels = {"1", "2", "3", "4", "al", "irl"}
    other = "planning" if config.al_inner_rl == "q-learning" else "q-learning"  # the other inner RL's AL reward
    assert set(table.column("reward_setting").to_pylist()) == labels | {other}
    assert table.num_rows == (len(labels) * config.n_runs + config.compare_runs) * config.n_episodes
    methods = dict(zip(table.column("reward_setting").to_pylist(), table.column("method").to_pylist()))
    assert methods["al"] == "al-reward" and methods["irl"] == "irl-reward" and methods["1"] == "q-learning"
    np.testing.assert_array_equal(
        np.array(
            table.filter(np.array(table.column("reward_setting").to_pylist()) == "al").column("success").to_pylist()
        ).reshape(config.n_runs, -1),
        result.success["al"],
    )
    # A second call with the same configuration and seed resumes (nothing recomputed); another one is refused.
    units = {p.name: p.stat().st_mtime_ns for p in (out / "units").iterdir()}
    again = run_corridor_study(config, 7, out)
    np.testing.assert_array_equal(again.al_rewards, result.al_rewards)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "units").iterdir()} == units
    with pytest.raises(ValueError, match="another configuration"):
        run_corridor_study(dataclasses.replace(config, n_episodes=20), 7, out)
    # In-process and through the runner give the same study.
    assert run_corridor_study(config, 7, None).rows.equals(result.rows)


@pytest.mark.slow
def test_study_is_deterministic():
    config = CorridorStudyConfig(n_runs=2, n_episodes=30, compare_runs=0, settings=(1,), n_bootstrap=50)
    a = run_corridor_study(config, 5, None)
    b = run_corridor_study(config, 5, None)
    assert a.rows.equals(b.rows)
    np.testing.assert_array_equal(a.final_q["al"], b.final_q["al"])
    c = run_corridor_study(config, 6, None)
    assert not c.rows.equals(a.rows)


def _claims(result) -> dict[str, dict]:
    return {c.id: c.__dict__ for c in corridor_claims(result, np.random.default_rng(0))}


@pytest.mark.slow
def test_claims_are_computed_from_the_data(quick):
    result, _ = quick
    claims = list(_claims(result).values())
    payload = claims_to_json(claims)  # the report's own validation of keys and verdicts
    ids = [c["id"] for c in payload["claims"]]
    other = "planning" if result.config.al_inner_rl == "q-learning" else "q-learning"
    assert ids == [
        "corridor-al-goal-pickup",
        "corridor-al-faster",
        f"corridor-al-faster-{other}",
        "corridor-irl-goal-only",
        "corridor-al-reward-optimal",
    ]
    by_id = {c["id"]: c for c in claims}
    assert by_id["corridor-irl-goal-only"]["verdict"] == "holds"
    optimal = by_id["corridor-al-reward-optimal"]
    n_ok, n_runs = optimal["measured"]["runs_demonstrator_optimal_everywhere"], optimal["measured"]["runs"]
    assert optimal["verdict"] == ("holds" if n_ok == n_runs else "does not hold" if n_ok == 0 else "inconclusive")
    assert by_id["corridor-al-goal-pickup"]["measured"]["goal_identified_fraction"] == 1.0
    # Break the data and the verdicts follow.
    broken = dataclasses.replace(result, success={**result.success, "al": np.zeros_like(result.success["al"])})
    assert _claims(broken)["corridor-al-faster"]["verdict"] == "does not hold"
    # No success anywhere (the literal ε = 0.9): a plateau of 0 is "reached" at once, but nothing is claimed.
    nothing = dataclasses.replace(result, ceiling=0.0, success={k: np.zeros_like(v) for k, v in result.success.items()})
    assert {_claims(nothing)[k]["verdict"] for k in ("corridor-al-faster", f"corridor-al-faster-{other}")} == {
        "inconclusive"
    }
    flat = result.al_rewards.copy()
    flat[:, ENV.goal_state, :] = 0.0
    flat[:, ENV.pickup_state, PICK_UP] = -1.0
    verdicts = {k: c["verdict"] for k, c in _claims(dataclasses.replace(result, al_rewards=flat)).items()}
    assert verdicts["corridor-al-goal-pickup"] == "does not hold"
    assert verdicts["corridor-al-reward-optimal"] == "does not hold"
    irl = result.irl_reward.copy()
    irl[3] = 5.0
    verdict = _claims(dataclasses.replace(result, irl_reward=irl))
    assert verdict["corridor-irl-goal-only"]["verdict"] == "does not hold"


@pytest.mark.slow
def test_figures(quick, tmp_path):
    result, _ = quick
    paths = write_corridor_figures(result, tmp_path, np.random.default_rng(0))
    assert sorted(p.name for p in paths) == sorted(f"{s}.{ext}" for s in CORRIDOR_FIGURES for ext in ("png", "svg"))
    for p in paths:
        head = p.read_bytes()[:8]
        assert head.startswith(b"\x89PNG") if p.suffix == ".png" else b"<?xml" in p.read_bytes()[:100]
    # Drawn by the report's helper and the parent (salrl reproduce): the same files, in the same order.
    from salrl.reporting.figures import drawing_helper  # noqa: PLC0415

    with drawing_helper():
        shared = write_corridor_figures(result, tmp_path / "shared", np.random.default_rng(0), workers=2)
    assert [p.name for p in shared] == [p.name for p in paths]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(paths, shared, strict=True))


def test_overrides_and_config_round_trip():
    config = apply_overrides(
        CorridorStudyConfig(),
        ["n_runs=4", "env.max_steps=50", "irl.l1_penalty=0", "qlearning.epsilon=0.9", "al_inner_rl=q-learning"],
    )
    assert config.n_runs == 4 and config.env.max_steps == 50 and config.irl.l1_penalty == 0.0
    assert config.qlearning.epsilon == config.epsilon == 0.9 and config.qlearning.alpha0 == 0.1
    assert CorridorStudyConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown key"):
        apply_overrides(config, ["nope=1"])
    with pytest.raises(ValueError):
        CorridorStudyConfig(settings=(5,))
    assert CorridorStudyConfig(env=CorridorConfig(max_steps=20)).env.max_steps == 20

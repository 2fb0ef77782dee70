"""``q-learning-measure``: the benchmark's entry for the quadrotor study's fair baseline ``rl-tracking`` — Q-learning
on the step reward matching the measure, its step size restarted every phase."""

from __future__ import annotations

import numpy as np
import pytest

from salrl.al.apprenticeship import ALConfig
from salrl.experiments.benchmark_tasks import builtin_task
from salrl.experiments.config import QuadrotorExperimentConfig
from salrl.methods.base import Budget
from salrl.methods.registry import METHODS
from salrl.methods.thesis import run_optimum, run_q_learning, run_q_learning_measure
from salrl.rl.baseline import run_q_learning_baseline
from tests.methods.tiny_mdps import RIGHT, position_chain


def test_on_the_quadrotor_it_is_the_studys_rl_tracking_baseline():
    task = builtin_task("quadrotor").task
    budget = Budget(2, 40)
    study = QuadrotorExperimentConfig(al=ALConfig(iterations=2, train_trajectories=40))
    tracking = run_q_learning_baseline(task.engine, task.features, 5, study.baseline_config("rl-tracking"))
    result = run_q_learning_measure(task, None, 5, budget)
    np.testing.assert_array_equal(result.extras["q"], tracking.q)
    # ... and not the environment's reward: the thesis's baseline learns another Q-table from the same draws.
    assert not np.array_equal(run_q_learning(task, None, 5, budget).extras["q"], tracking.q)
    assert [p.trajectories for p in result.curve] == [0, 271, 542]  # 40 + 231 per phase, as one AL/SAL iteration
    assert result.information == frozenset({"measure"}) == METHODS["q-learning-measure"].information


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_where_the_measure_is_the_return_it_learns_the_optimum(seed):
    task = position_chain()  # every step pays the position reached: the optimum goes right at once
    result = run_q_learning_measure(task, None, seed, Budget(5, 500))
    optimum = run_optimum(task, None, seed, Budget(5, 500))
    np.testing.assert_array_equal(result.policy.actions, np.full(8, RIGHT))
    assert result.final.performance == optimum.final.performance == optimum.extras["bound"] == 7.0


def test_it_does_not_apply_where_the_engine_has_no_step_reward_for_the_measure():
    from salrl.experiments.benchmark import benchmark_units  # noqa: PLC0415
    from salrl.experiments.benchmark_tasks import BenchmarkTask, Demonstrator  # noqa: PLC0415
    from salrl.methods.base import Task  # noqa: PLC0415
    from salrl.rl.measures import TrajectoryMeasure  # noqa: PLC0415
    from salrl.rl.policies import Policy  # noqa: PLC0415

    class Steps(TrajectoryMeasure):  # a user's own measure: no engine has a step reward for it
        name = "steps"

        def __call__(self, trajectories):
            return trajectories.lengths.astype(float)

    chain = position_chain()
    mine = Task("mine", chain.engine, chain.features, Steps(), chain.mdp)
    spec = METHODS["q-learning-measure"]
    assert spec.applies_to(chain) and not spec.applies_to(mine)
    bench = BenchmarkTask(mine, (Demonstrator("right", Policy.from_actions(np.full(8, RIGHT), 2)),), Budget(2, 5),
                          Budget(1, 5), demo_trajectories=5)  # fmt: skip
    units = benchmark_units([bench], ["q-learning", "q-learning-measure"], seeds=2)
    assert {u.method for u in units} == {"q-learning"}  # not run, so no "failed" rows that would read as refusals

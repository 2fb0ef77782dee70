"""A multilayer perceptron on (z, ż) as a policy of the continuous engine (kernels.linear's MLP mode): the compiled
forward pass is numpy's, and the executed actions are the policy's own."""

from __future__ import annotations

import numpy as np
import pytest

from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine
from salrl.rl.continuous import MLPPolicy


def _network(rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray, str]]:
    return [
        (rng.normal(size=(16, 2)), rng.normal(size=16), "relu"),
        (rng.normal(size=(8, 16)), rng.normal(size=8), "tanh"),
        (rng.normal(size=(2, 8)), rng.normal(size=2), "identity"),
    ]


def _forward(layers, x):
    for w, b, activation in layers:
        x = x @ w.T + b
        x = {"relu": lambda y: np.maximum(y, 0.0), "tanh": np.tanh, "identity": lambda y: y}[activation](x)
    return x


def test_the_compiled_forward_pass_is_numpys():
    rng = np.random.default_rng(0)
    layers = _network(rng)
    engine = ContinuousQuadrotorEngine()
    policy = MLPPolicy(layers, engine.anchors)
    obs = rng.uniform([-1.0, -2.0], [1.0, 2.0], size=(500, 2))
    np.testing.assert_allclose(policy.values(obs), _forward(layers, obs), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(policy.actions, _forward(layers, engine.anchors).argmax(axis=1))
    assert repr(policy) == "MLPPolicy(2→16→8→2)"


def test_the_engine_executes_the_networks_greedy_action():
    rng = np.random.default_rng(1)
    engine = ContinuousQuadrotorEngine()
    policy = MLPPolicy(_network(rng), engine.anchors)
    batch = engine.execute(policy, engine.initial_states, np.random.default_rng(2), record=True)
    data = batch.trajectories
    obs = data.observations.reshape(-1, 2)
    np.testing.assert_array_equal(data.actions.reshape(-1), policy.act(obs))
    assert len(set(data.actions.reshape(-1).tolist())) == 2  # the network does switch: the test is not vacuous


@pytest.mark.parametrize(
    ("layers", "message"),
    [
        ([], "at least one layer"),
        ([(np.zeros((2, 3)), np.zeros(2), "identity")], "do not take 2 inputs"),
        ([(np.zeros((3, 2)), np.zeros(3), "identity")], "one value per action"),
        ([(np.zeros((2, 2)), np.zeros(2), "sigmoid")], "activation"),
        ([(np.full((2, 2), np.nan), np.zeros(2), "relu")], "not finite"),
    ],
)
def test_malformed_networks_are_refused(layers, message):
    with pytest.raises(ValueError, match=message):
        MLPPolicy(layers, ContinuousQuadrotorEngine().anchors)

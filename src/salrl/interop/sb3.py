"""Stable-Baselines3 as the RL step of AL and SAL (``pip install "salrl[sb3]"``).

Algorithm 1, line 8 (and Algorithm 2's RL step) computes "the optimal policy π_i for R = w_iᵀφ". By default salrl
does it with tabular or linear Q-learning on its compiled engines (:class:`~salrl.rl.algorithms.QLearningRL`);
:class:`SB3RL` does it instead with a Stable-Baselines3 algorithm (DQN or PPO, or any SB3 class) trained on the
task's Gymnasium environment with its reward replaced by the iteration's R (:class:`RewardWrapper`):

* on a discrete-state engine (the tabular quadrotor, a Gymnasium toy-text task), R(s, a) = ``reward[s, a]``,
  and π_i is SB3's deterministic action in every state, one batched ``predict``: a table the compiled engine
  executes, so μ_i (eq. 1), M (eq. 9) and the PFP vote (eq. 4) are computed by the same code as for Q-learning;
* on the continuous quadrotor, R(s, a) = Σ_k ψ_k(s) W[k, a] for the engine's state features ψ. AL and SAL vote
  over π_0..π_i (eq. 4) in the compiled engine, where a member is a linear policy of ψ; so π_i is SB3's greedy
  action at a grid of states in every cell (:meth:`~salrl.envs.quadrotor.continuous.ContinuousQuadrotorEngine.
  grid_states`) fitted as one linear greedy policy (:meth:`~salrl.rl.continuous.LinearPolicy.fitted`). The
  share of grid states where the two agree is recorded (:attr:`SB3Cost.agreement`), and :func:`mlp_policy`
  runs the network itself in the compiled engine (its weights read from the torch module and evaluated in
  float64), to measure what the fit loses.

**Cost, reported honestly.** SB3 steps the Python environment, not the compiled engine: the steps it takes
are not in the AL/SAL history's ``trajectories`` column (which counts the engine's), and :attr:`SB3RL.costs`
records, per call, the environment steps it was given, the episodes they made and the wall time.

**SAL's buffer.** Algorithm 2 offers the buffer 𝒯_i = 𝒯_i^train ∪ 𝒯_i^eval. SB3's training episodes run in the
Python environment and are not returned (``optimal_policy`` returns no batch), so with SB3 the buffer is offered
π_i's evaluation trajectories only (one per start state), where Q-learning's training trajectories join them.

**Determinism.** SB3 seeds from an int (CLARIFICATIONS 22): each call draws it from the learning stream it is
given, records it in :attr:`SB3RL.costs`, and runs torch on one thread, so a run is reproducible on one
machine (torch does not promise the same bits across machines or versions).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from salrl.rl.algorithms import RLAlgorithm
from salrl.rl.continuous import LinearPolicy, MLPPolicy
from salrl.rl.engine import RolloutBatch, RolloutEngine
from salrl.rl.policies import ExecutablePolicy

if TYPE_CHECKING:
    from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine

__all__ = ["SB3Cost", "SB3RL", "RewardWrapper", "env_for", "mlp_policy"]

ALGORITHMS = ("dqn", "ppo")
"""The algorithms named by a string; any other SB3 class may be passed itself."""


class RewardWrapper(gym.Wrapper):
    """The environment with its reward replaced by ``reward(observation, action)``, the observation being the one
    the action was taken in (R(s, a) of eq. 1's μ); termination, truncation and the dynamics are the
    environment's own."""

    def __init__(self, env: gym.Env, reward: Callable[[Any, int], float]):
        super().__init__(env)
        self._reward = reward
        self._last: Any = None
        self._fresh = False
        self.episodes = 0
        """Episodes that took at least one step (an automatic reset after the last one is not counted)."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._last = obs
        self._fresh = True
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = self.env.step(action)
        self.episodes += self._fresh
        self._fresh = False
        reward = float(self._reward(self._last, int(action)))
        self._last = obs
        return obs, reward, terminated, truncated, info


@dataclass(frozen=True)
class SB3Cost:
    """One call of the RL step."""

    seed: int
    """The int SB3 was seeded with (drawn from the learning stream)."""
    timesteps: int
    """Environment steps SB3 took."""
    episodes: int
    """Episodes those steps were taken in (the last one possibly unfinished)."""
    seconds: float
    """Wall time of the training."""
    agreement: float = float("nan")
    """Continuous states: the share of the fitting grid where π_i acts as SB3's network (NaN on discrete states,
    where π_i is the network's own table)."""


def env_for(engine: RolloutEngine) -> Callable[[], gym.Env]:
    """A factory of the Gymnasium environment that ``engine`` simulates, for salrl's own engines (the tabular and
    the continuous quadrotor, with the engine's configuration); for any other engine, pass your own."""
    from salrl.envs.quadrotor import QuadrotorEngine  # noqa: PLC0415
    from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine, Quadrotor1DContinuousEnv  # noqa: PLC0415
    from salrl.envs.quadrotor.env import Quadrotor1DEnv  # noqa: PLC0415

    if isinstance(engine, ContinuousQuadrotorEngine):
        return lambda: Quadrotor1DContinuousEnv(config=engine.config)
    if isinstance(engine, QuadrotorEngine):
        return lambda: Quadrotor1DEnv(config=engine.config)
    raise TypeError(f"no known Gymnasium environment for {engine!r}: pass make_env= to SB3RL")


class SB3RL(RLAlgorithm):
    """π_i computed by a Stable-Baselines3 algorithm on the reward-wrapped environment (module docstring).

    Parameters
    ----------
    algorithm:
        ``"dqn"``, ``"ppo"`` or an SB3 algorithm class.
    total_timesteps:
        Environment steps per call (per AL/SAL iteration): SB3's ``learn(total_timesteps)``.
    make_env:
        A zero-argument factory of the engine's environment; None: :func:`env_for` the engine.
    policy:
        SB3's policy name (``"MlpPolicy"``).
    algorithm_kwargs:
        Passed to the algorithm's constructor (its γ is the engine's unless given here).
    per_cell:
        Continuous states: π_i is fitted on ``per_cell`` × ``per_cell`` states of every cell.
    """

    def __init__(
        self,
        algorithm: str | type = "dqn",
        total_timesteps: int = 20_000,
        make_env: Callable[[], gym.Env] | None = None,
        policy: str = "MlpPolicy",
        algorithm_kwargs: Mapping[str, Any] | None = None,
        per_cell: int = 3,
    ):
        if isinstance(algorithm, str) and algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)} or an SB3 class, got {algorithm!r}")
        if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, int) or total_timesteps < 1:
            raise ValueError(f"total_timesteps must be a positive integer, got {total_timesteps!r}")
        self.algorithm = algorithm
        self.total_timesteps = total_timesteps
        self.make_env = make_env
        self.policy = policy
        self.algorithm_kwargs = dict(algorithm_kwargs or {})
        if isinstance(per_cell, bool) or not isinstance(per_cell, int) or per_cell < 1:
            raise ValueError(f"per_cell must be a positive integer, got {per_cell!r}")
        self.per_cell = per_cell
        self.costs: list[SB3Cost] = []
        self.model: Any = None
        """The last trained SB3 model."""

    def __repr__(self) -> str:
        name = self.algorithm if isinstance(self.algorithm, str) else self.algorithm.__name__
        return f"SB3RL({name}, {self.total_timesteps} steps per call, {len(self.costs)} calls)"

    def start_run(self) -> None:
        self.costs = []
        self.model = None

    def _algorithm_class(self) -> type:
        if not isinstance(self.algorithm, str):
            return self.algorithm
        import stable_baselines3  # noqa: PLC0415  (the sb3 extra)

        return {"dqn": stable_baselines3.DQN, "ppo": stable_baselines3.PPO}[self.algorithm]

    def optimal_policy(
        self, engine: RolloutEngine, reward: np.ndarray, rng: np.random.Generator, record: bool = False
    ) -> tuple[ExecutablePolicy, RolloutBatch | None]:
        import torch  # noqa: PLC0415  (the sb3 extra)

        from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine  # noqa: PLC0415

        table = engine.check_reward(reward)
        if table is None:
            raise ValueError("SB3RL learns the reward it is given: pass a reward table")
        step_reward: Callable[[Any, int], float]
        if isinstance(engine, ContinuousQuadrotorEngine):
            psi = engine.features.psi

            def step_reward(obs: Any, action: int) -> float:
                return float(psi(np.array([obs[0]]), np.array([obs[1]]))[0] @ table[:, action])
        else:

            def step_reward(obs: Any, action: int) -> float:
                return float(table[int(obs), action])

        seed = int(rng.integers(0, 2**31 - 1))
        torch.set_num_threads(1)
        env = RewardWrapper((self.make_env or env_for(engine))(), step_reward)
        env.reset(seed=seed)  # seeds the environment's own draws (its resets); SB3 resets it again to start
        kwargs = {"gamma": engine.gamma, "seed": seed, "device": "cpu", "verbose": 0, **self.algorithm_kwargs}
        model = self._algorithm_class()(self.policy, env, **kwargs)
        started = time.perf_counter()
        model.learn(total_timesteps=self.total_timesteps)
        cost = SB3Cost(seed, int(model.num_timesteps), env.episodes, time.perf_counter() - started)
        self.model = model
        if isinstance(engine, ContinuousQuadrotorEngine):
            obs, cells = engine.grid_states(self.per_cell)
            target = np.asarray(model.predict(obs.astype(np.float32), deterministic=True)[0], dtype=np.int64)
            fitted = LinearPolicy.fitted(target, obs, engine.features, engine.anchors)
            self.costs.append(dataclasses.replace(cost, agreement=float(np.mean(fitted.act(obs, cells) == target))))
            return fitted, None
        from salrl.api import policy_table  # noqa: PLC0415

        self.costs.append(cost)
        return policy_table(model, engine.n_states, engine.n_actions), None


def mlp_policy(model: Any, engine: ContinuousQuadrotorEngine) -> MLPPolicy:
    """An SB3 model's greedy action as an :class:`~salrl.rl.continuous.MLPPolicy` that the continuous engine runs
    in its compiled loop: DQN's Q-network, or PPO's policy network and action head (their logits' argmax, which
    is ``predict(deterministic=True)``). Only the default feature extractor (a flattening, no normalisation) is
    read; any other is refused."""
    from torch import nn  # noqa: PLC0415  (the sb3 extra)

    policy = model.policy
    if hasattr(policy, "q_net"):
        extractor, modules = policy.q_net.features_extractor, list(policy.q_net.q_net)
    elif hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):
        extractor = getattr(policy, "pi_features_extractor", policy.features_extractor)
        modules = [*policy.mlp_extractor.policy_net, policy.action_net]
    else:
        raise TypeError(f"cannot read the network of a {type(model).__name__}: DQN and PPO are supported")
    if type(extractor).__name__ != "FlattenExtractor":
        raise TypeError(f"only SB3's default FlattenExtractor is read, not {type(extractor).__name__}")
    activations = {nn.ReLU: "relu", nn.Tanh: "tanh"}
    layers: list[tuple[np.ndarray, np.ndarray, str]] = []
    for module in modules:
        if isinstance(module, nn.Linear):
            w = module.weight.detach().cpu().double().numpy()
            b = module.bias.detach().cpu().double().numpy() if module.bias is not None else np.zeros(w.shape[0])
            layers.append((w, b, "identity"))
        elif type(module) in activations and layers and layers[-1][2] == "identity":
            layers[-1] = (*layers[-1][:2], activations[type(module)])
        else:
            raise TypeError(f"cannot read a {type(module).__name__} layer: Linear, ReLU and Tanh are supported")
    return MLPPolicy(layers, engine.anchors)

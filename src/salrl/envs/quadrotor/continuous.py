"""The quadrotor on its continuous state (z, ż): ``salrl/Quadrotor1DContinuous-v0`` and its compiled engine.

Same physics, options, actions, reset-on-leaving rule, reward and horizon as the tabular environment
(:class:`~salrl.envs.quadrotor.QuadrotorConfig`; Section V.A, SEED-NOTES 1-5): only the observation changes, the
continuous (z, ż) as a ``Box`` instead of the 21 × 11 bin index. Start states are the 231 bin centres by default,
so that results compare with the tabular study, or uniform in the range with ``start="random"`` (a uniform cell,
then a uniform point inside it). The cell of a state is still recorded: eq. 10's M_τ is defined on it and SAL's
buffer keys trajectories by their start cell (the nearest anchor, for uniform starts).

:class:`ContinuousQuadrotorEngine` runs the learners through :mod:`salrl.kernels.linear` with a linear feature
map (tile coding by default) and draws its random numbers exactly as the tabular kernel does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from salrl.data.trajectories import TrajectoryDataset
from salrl.envs.quadrotor.config import QuadrotorConfig
from salrl.envs.quadrotor.measures import TrackingError
from salrl.kernels import linear as kernel
from salrl.kernels import quadrotor as qkernel
from salrl.rl.continuous import ContinuousTrajectories, LinearPolicy, StateFeatures, TileCoding
from salrl.rl.engine import RolloutBatch, RolloutEngine, check_gamma
from salrl.rl.measures import TrajectoryMeasure, valid_steps
from salrl.rl.policies import Policy
from salrl.rl.qlearning import QLearner

__all__ = [
    "CONTINUOUS_ENV_ID",
    "ContinuousBatch",
    "ContinuousQuadrotorEngine",
    "Quadrotor1DContinuousEnv",
    "TrackingErrorMetres",
    "make_continuous",
]

CONTINUOUS_ENV_ID = "salrl/Quadrotor1DContinuous-v0"


def make_continuous(**kwargs: Any) -> gym.Env:
    """Entry point of ``salrl/Quadrotor1DContinuous-v0`` (registered with the package's other environments in
    :mod:`salrl.envs.registration`); ``config`` may be a :class:`QuadrotorConfig` or its ``to_dict()`` form."""
    from salrl.envs.registration import ENVIRONMENTS, time_limit_for  # noqa: PLC0415

    if isinstance(kwargs.get("config"), Mapping):
        kwargs["config"] = QuadrotorConfig.from_dict(kwargs["config"])
    env = Quadrotor1DContinuousEnv(**kwargs)
    return time_limit_for(ENVIRONMENTS[CONTINUOUS_ENV_ID], env, env.config.horizon)


make_continuous.metadata = {"render_modes": ["ansi"], "render_fps": 5}  # type: ignore[attr-defined]


@dataclass
class _State:
    z_m: float = 0.0
    v_m_s: float = 0.0
    t: int = 0


class Quadrotor1DContinuousEnv(gym.Env):
    """Gymnasium view of the continuous quadrotor (``salrl/Quadrotor1DContinuous-v0``).

    Observation ``Box([z_min, ż_min], [z_max, ż_max])`` (float64), action ``Discrete(2)``. Reward, reset on
    leaving the range (the episode goes on) and truncation after ``horizon`` steps are the tabular environment's
    (:class:`~salrl.envs.quadrotor.Quadrotor1DEnv`); ``info`` carries the cell (``state``), its bins and
    ``left_range``. ``reset(options={"state": s})`` starts in cell ``s`` (its centre, or a uniform point in it
    with ``start="random"``); ``options={"z": z, "z_dot": ż}`` starts at that exact state.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 5}

    def __init__(self, config: QuadrotorConfig | None = None, render_mode: str | None = None, **overrides: Any):
        if config is None:
            config = QuadrotorConfig(**overrides)
        elif overrides:
            config = dataclasses.replace(config, **overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        low = np.array([config.z_range_m[0], config.v_range_m_s[0]])
        high = np.array([config.z_range_m[1], config.v_range_m_s[1]])
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self._params = config.kernel_params()
        self._state = _State()

    def _cell(self) -> int:
        return int(qkernel.observe(self._params, self._state.z_m, self._state.v_m_s))

    def _obs(self) -> np.ndarray:
        return np.array([self._state.z_m, self._state.v_m_s], dtype=np.float64)

    def _info(self, left_range: bool) -> dict[str, Any]:
        cell = self._cell()
        z_bin, v_bin = self.config.split_state(cell)
        return {"state": cell, "z_bin": int(z_bin), "z_dot_bin": int(v_bin), "left_range": left_range}

    def _place(self, cell: int) -> None:
        z, v = qkernel.place_in_state(self._params, cell, self.np_random)
        self._state.z_m, self._state.v_m_s = float(z), float(v)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        if "z" in options or "z_dot" in options:
            z, v = float(options.get("z", 0.0)), float(options.get("z_dot", 0.0))
            if not self.observation_space.contains(np.array([z, v])):
                raise ValueError(f"reset: state ({z}, {v}) outside the ranges {self.observation_space}")
            self._state.z_m, self._state.v_m_s = z, v
        else:
            cell = options.get("state")
            if cell is None:
                cell = int(qkernel.uniform_int(self.np_random.random(), self.config.n_states))
            elif not 0 <= int(cell) < self.config.n_states:
                raise ValueError(f"reset: state {cell} outside [0, {self.config.n_states - 1}]")
            self._place(int(cell))
        self._state.t = 0
        return self._obs(), self._info(False)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"step: action {action!r} is not in {self.action_space}")
        z, v, left = qkernel.integrate(self._params, self._state.z_m, self._state.v_m_s, int(action))
        self._state.t += 1
        if left:
            reward = self.config.crash_reward
            self._place(int(qkernel.uniform_int(self.np_random.random(), self.config.n_states)))
        else:
            self._state.z_m, self._state.v_m_s = float(z), float(v)
            reward = -abs(self.config.target_z_bin - self.config.split_state(self._cell())[0])
        truncated = self._state.t >= self.config.horizon
        return self._obs(), float(reward), False, truncated, self._info(bool(left))

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        z_bin = self.config.split_state(self._cell())[0]
        row = ["."] * self.config.n_z_bins
        row[self.config.target_z_bin] = "|"
        row[z_bin] = "Q"
        return f"t={self._state.t:3d} z={self._state.z_m:+.3f} m ż={self._state.v_m_s:+.3f} m/s  {''.join(row)}"


@dataclass(frozen=True)
class TrackingErrorMetres(TrajectoryMeasure):
    """Eq. 10 in metres: M_τ = Σ_t |z_target − z_t|, z_target the target bin's centre (lower is better). Needs the
    continuous observations (:class:`~salrl.rl.continuous.ContinuousTrajectories`)."""

    target_z_m: float = 0.0
    lower_is_better: bool = True
    name: str = "tracking-m"

    def __call__(self, trajectories: TrajectoryDataset) -> np.ndarray:
        obs = getattr(trajectories, "observations", None)
        if obs is None:
            raise ValueError("tracking in metres needs the continuous observations")
        return (np.abs(self.target_z_m - obs[:, :, 0]) * valid_steps(trajectories)).sum(axis=1)


@dataclass(frozen=True, eq=False)
class ContinuousBatch(RolloutBatch):
    """A batch of the continuous engine: also eq. 10 in metres."""

    tracking_m: np.ndarray | None = None
    """(n,) Σ_t |z_target − z_t| in metres."""


class ContinuousQuadrotorEngine(RolloutEngine):
    """The continuous quadrotor through :mod:`salrl.kernels.linear`, learning with linear ``features``.

    ``n_states`` counts the cells (initial states, eq. 10, the buffer's keys, tabular policies such as π_0 and the
    PD on bin centres); the learners' tables and the count tables have the features' shape (``count_shape``).
    Executes a :class:`~salrl.rl.policies.Policy` over cells, a :class:`~salrl.rl.continuous.LinearPolicy`, or
    any object with ``exec_policy()`` (the PD of eq. 7 on the continuous state, :mod:`salrl.demos.continuous`).
    """

    env_id = CONTINUOUS_ENV_ID

    def __init__(
        self, config: QuadrotorConfig | None = None, features: StateFeatures | None = None, gamma: float = 0.9
    ):
        self.config = config or QuadrotorConfig()
        self.features = features or TileCoding.for_config(self.config)
        if not isinstance(self.features, StateFeatures):
            raise TypeError(f"features must be a StateFeatures map (tile coding, RBF), got {type(features).__name__}")
        if self.features.n_actions != self.config.n_actions:
            raise ValueError(f"features are for {self.features.n_actions} actions, the quadrotor has 2")
        self.n_states = self.config.n_states
        self.n_actions = self.config.n_actions
        self.horizon = self.config.horizon
        self.gamma = check_gamma(gamma)
        self.measure_fn = TrackingError(self.config.target_z_bin, self.config.n_v_bins)
        self._params = self.config.kernel_params()
        self._initial_states = np.arange(self.n_states, dtype=np.int64)
        z, v = self.config.bin_centres()
        self.anchors = np.stack([z, v], axis=1)
        """(cells, 2) the bin centres: where a cell's trajectories start by default."""

    def __repr__(self) -> str:
        return f"ContinuousQuadrotorEngine({self.features!r}, start={self.config.start!r})"

    @property
    def count_shape(self) -> tuple[int, int]:
        return self.features.count_shape

    @property
    def initial_states(self) -> np.ndarray:
        return self._initial_states

    def env_config(self) -> dict[str, Any]:
        return self.config.to_dict()

    def greedy_policy(self, q: np.ndarray, rng: np.random.Generator) -> LinearPolicy:
        """π(s) = argmax_a θᵀψ(s)[a]; ties are drawn when the policy acts, so nothing is drawn here."""
        return LinearPolicy.greedy(q, self.features, self.anchors)

    def trajectories(self, data: TrajectoryDataset) -> ContinuousTrajectories:
        """A float-observation dataset (demonstration format v2, e.g. a loaded file) as this engine's trajectories:
        the cell of every recorded state recomputed."""
        if data.env_id != self.env_id:
            raise ValueError(f"these trajectories were recorded on {data.env_id!r}, not {self.env_id!r}")
        obs = np.asarray(data.states, dtype=np.float64)
        flat = obs.reshape(-1, obs.shape[-1])
        cells = np.array([qkernel.observe(self._params, z, v) for z, v in flat[:, :2]], dtype=np.int64)
        return ContinuousTrajectories.from_float_dataset(data, cells.reshape(obs.shape[:2]), self.n_states)

    def distill(self, policy: LinearPolicy, per_cell: int = 3, ridge: float = 1e-3) -> LinearPolicy:
        """π̂ distilled into one greedy linear policy, fitted on a ``per_cell`` × ``per_cell`` grid of states in
        every cell (:meth:`grid_states`, :meth:`~salrl.rl.continuous.LinearPolicy.distilled`)."""
        obs, cells = self.grid_states(per_cell)
        return policy.distilled(obs, cells, ridge)

    def grid_states(self, per_cell: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """A ``per_cell`` × ``per_cell`` grid of states in every cell, at the centres of its sub-cells: the states
        (n, 2) and their cells (n,), where a policy of the continuous state is read to be fitted."""
        if isinstance(per_cell, bool) or not isinstance(per_cell, int) or per_cell < 1:
            raise ValueError(f"per_cell must be a positive integer, got {per_cell!r}")
        c = self.config
        frac = (np.arange(per_cell) + 0.5) / per_cell
        z = c.z_range_m[0] + (np.arange(c.n_z_bins)[:, None] + frac[None, :]).reshape(-1) * c.z_bin_width_m
        v = c.v_range_m_s[0] + (np.arange(c.n_v_bins)[:, None] + frac[None, :]).reshape(-1) * c.v_bin_width_m_s
        zz, vv = np.meshgrid(z, v, indexing="ij")
        obs = np.stack([zz.reshape(-1), vv.reshape(-1)], axis=1)
        cells = np.array([qkernel.observe(self._params, a, b) for a, b in obs], dtype=np.int64)
        return obs, cells

    def handcrafted_reward(self) -> kernel.LinearReward:
        """The RL baseline's reward (Section V.C): −|Z_target − Z_{t+1}| on the next cell, ``crash_reward`` on leaving
        the range."""
        z_next = np.arange(self.n_states) // self.config.n_v_bins
        return kernel.LinearReward(
            np.zeros(self.count_shape),
            -np.abs(self.config.target_z_bin - z_next).astype(np.float64),
            float(self.config.crash_reward),
        )

    def _outputs(self, n: int, record: bool) -> kernel.LinearRollouts:
        rows = n if record else 0
        return kernel.LinearRollouts(
            counts=np.zeros(self.count_shape),
            tracking=np.zeros(n),
            tracking_m=np.zeros(n),
            crossings=np.zeros(n, dtype=np.int32),
            returns=np.zeros(n),
            states=np.zeros((rows, self.horizon), dtype=np.int16),
            actions=np.zeros((rows, self.horizon), dtype=np.int8),
            rewards=np.zeros((rows, self.horizon), dtype=np.float32),
            observations=np.zeros((rows, self.horizon, 2)),
            final_states=np.zeros(rows, dtype=np.int16),
            final_observations=np.zeros((rows, 2)),
        )

    def _batch(self, starts: np.ndarray, out: kernel.LinearRollouts, record: bool) -> ContinuousBatch:
        dataset = None
        if record:
            dataset = ContinuousTrajectories(
                states=out.states,
                actions=out.actions,
                lengths=np.full(starts.shape[0], self.horizon, dtype=np.int32),
                env_id=self.env_id,
                env_config=self.env_config(),
                n_states=self.n_states,
                n_actions=self.n_actions,
                rewards=out.rewards,
                final_states=out.final_states,
                crossings=out.crossings,
                observations=out.observations,
                final_observations=out.final_observations,
            )
        return ContinuousBatch(starts, out.tracking, out.crossings, out.counts, out.returns, dataset, out.tracking_m)

    def learn(
        self,
        learner: QLearner,
        start_states: np.ndarray,
        rng: np.random.Generator,
        reward: np.ndarray | None = None,
        record: bool = False,
    ) -> ContinuousBatch:
        starts, table = self.prepare_learning(learner, start_states, reward)
        spec = self.handcrafted_reward() if table is None else kernel.LinearReward(table, np.zeros(self.n_states), 0.0)
        out = self._outputs(starts.shape[0], record)
        config = learner.config
        learner.steps = int(
            kernel.learn(
                self._params,
                self.features.params,
                starts,
                self.horizon,
                self.gamma,
                learner.q,
                float(config.epsilon),
                config.schedule(),
                learner.steps,
                spec,
                kernel.no_policy(),
                rng,
                out,
            )
        )
        return self._batch(starts, out, record)

    def exec_policy(self, policy: Any) -> kernel.ExecPolicy:
        """The kernel's view of a policy this engine can execute."""
        if isinstance(policy, Policy):
            if policy.probs.shape != (self.n_states, self.n_actions):
                raise ValueError(f"policy has shape {policy.probs.shape}, expected {(self.n_states, self.n_actions)}")
            return kernel.no_policy()._replace(cdf=policy.cdf(), deterministic=policy.is_deterministic)
        if isinstance(policy, LinearPolicy):
            if policy.features.count_shape != self.count_shape or policy.n_states != self.n_states:
                raise ValueError("the linear policy was built for other features or another grid")
        if hasattr(policy, "exec_policy"):
            return policy.exec_policy()
        raise TypeError(f"cannot execute a {type(policy).__name__} on the continuous quadrotor")

    def execute(
        self,
        policy: object,
        start_states: np.ndarray,
        rng: np.random.Generator,
        epsilon: float = 0.0,
        record: bool = False,
    ) -> ContinuousBatch:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must lie in [0, 1], got {epsilon!r}")
        spec = self.exec_policy(policy)
        starts = self.check_starts(start_states)
        out = self._outputs(starts.shape[0], record)
        kernel.execute(
            self._params, self.features.params, starts, self.horizon, self.gamma, spec, float(epsilon), rng, out
        )
        return self._batch(starts, out, record)

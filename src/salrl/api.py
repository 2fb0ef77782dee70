"""Evaluate any policy on the thesis's protocol, and read and write the policy files ``salrl train`` writes.

:func:`evaluate` scores a policy with the thesis's measure M (eq. 9: the mean of M_τ over one greedy trajectory
from each initial state, SEED-NOTES item 20), optionally with several rollouts per start, and reports beside it
the crossings (mean per trajectory and the share of trajectories with at least one, CLARIFICATIONS item 4) and
the environment's own return. It accepts

* a :class:`~salrl.rl.policies.Policy` (any table of action probabilities),
* an action table: an integer array with one action per discrete state (231 for the quadrotor),
* a callable ``obs -> action``,
* any object with Stable-Baselines3's ``predict(obs, deterministic=True) -> (action, state)``,
* a :class:`SavedPolicy` (what :func:`load_policy` returns), whose environment is then the default.

On an environment with discrete observations a policy of the observation is the table of its actions on every
state, so a callable or a ``predict`` is asked once per state (once for all states where ``predict`` takes a
batch) and the table runs on the compiled engine: an SB3 model is scored with exactly the protocol and the code
that score salrl's own methods.

:func:`rollout_frames` runs one trajectory of any such policy in the environment's ``rgb_array`` render mode
and returns its frames, for :func:`salrl.envs.animation.save_animation` (``salrl animate``).

The policy file (``policy.npz``, format ``salrl-policy``, docs/file-formats.md) holds the array ``actions``
((n_states,) int64, the action of every discrete state) and the JSON string ``meta``: ``{"format":
"salrl-policy", "version": 1, "n_states", "n_actions", "env_id", "env_config", ...}`` plus what the writer adds
(``method``, ``seed``). Version 2 adds ``"kind": "linear"``: a policy of the continuous state (a
:class:`~salrl.rl.continuous.LinearPolicy`, one greedy linear policy or the PFP vote of several, eq. 4), its
members' arrays ``thetas``, ``biases`` and ``weights`` beside ``actions`` (its action at every cell's anchor), and
its features' spec in ``meta["features"]``. A table is still written as version 1, which every reader reads.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from salrl.data.formats import FormatError, check_regular_file, make_header, npz_members, parse_header
from salrl.data.trajectories import TrajectoryDataset
from salrl.envs.corridor import CorridorConfig
from salrl.envs.quadrotor import QuadrotorConfig, QuadrotorEngine, TrackingError, TrackingWithCrashes
from salrl.envs.registration import ENVIRONMENTS, resolve_env_id
from salrl.rl.engine import GymEngine, RolloutEngine
from salrl.rl.measures import Return, TrajectoryMeasure
from salrl.rl.policies import Policy
from salrl.seeding import SeedLike, as_generator
from salrl.utils import atomic_write_npz

if TYPE_CHECKING:
    from salrl.rl.continuous import LinearPolicy

__all__ = [
    "MEASURES",
    "POLICY_FORMAT",
    "POLICY_VERSION",
    "EvaluationResult",
    "SavedPolicy",
    "evaluate",
    "load_policy",
    "make_engine",
    "measure_by_name",
    "policy_table",
    "rollout_frames",
    "save_policy",
]

POLICY_FORMAT = "salrl-policy"
POLICY_VERSION = 2
"""The newest version :func:`load_policy` reads. :func:`save_policy` writes a table as version 1 (every reader's)
and a linear policy as version 2."""
_MAX_MEMBERS = 100_000
"""Members a linear policy file may hold (a vote over every AL/SAL iteration has iterations + 1)."""
_MAX_POLICY_ENTRIES = 2**25
"""Entries (members or cells × state features × actions) a linear policy file may make its reader allocate: 256 MiB
of float64 at most (the default vote of 21 members holds 87,318)."""
MEASURES = ("tracking", "tracking+crash", "return")
"""User-facing measure names (CLARIFICATIONS item 4)."""
QUADROTOR_ID = "salrl/Quadrotor1D-v0"
_CONFIG_CLASSES: dict[str, type[QuadrotorConfig] | type[CorridorConfig]] = {
    QUADROTOR_ID: QuadrotorConfig,
    "salrl/Corridor-v0": CorridorConfig,
}


# ---------------------------------------------------------------------------------------------- policy files
@dataclass(frozen=True, eq=False)
class SavedPolicy:
    """A policy read from a ``policy.npz``, with the environment it was trained on."""

    policy: Policy
    """The action of every discrete state (for a linear policy: at every cell's anchor, the bin centre)."""
    env_id: str
    env_config: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)
    """The whole JSON ``meta`` of the file (``method``, ``seed``, ``created_by``, ...)."""
    linear: LinearPolicy | None = None
    """A policy of the continuous state (version 2's ``"kind": "linear"``), which :func:`evaluate` executes on the
    continuous quadrotor with its own features; None for a table."""

    @property
    def actions(self) -> np.ndarray:
        return self.policy.actions


def save_policy(
    path: str | os.PathLike[str],
    policy: Policy | np.ndarray | LinearPolicy,
    *,
    env_id: str,
    env_config: Mapping[str, Any],
    n_actions: int | None = None,
    **meta: Any,
) -> Path:
    """Write a deterministic policy (a :class:`Policy`'s most probable actions, an action table, or a
    :class:`~salrl.rl.continuous.LinearPolicy`) as ``policy.npz`` (module docstring), atomically. Extra keyword
    arguments go into ``meta``."""
    from salrl.rl.continuous import LinearPolicy  # noqa: PLC0415

    if isinstance(policy, LinearPolicy):
        return _save_linear(path, policy, env_id, env_config, meta)
    if isinstance(policy, Policy):
        actions, n_actions = policy.actions, policy.n_actions
    else:
        actions = np.asarray(policy)
        if n_actions is None:
            raise ValueError("save_policy: pass n_actions with an action table")
        Policy.from_actions(actions, n_actions)  # validates the table
    fields = {"n_states": int(actions.shape[0]), "n_actions": int(n_actions), "env_id": env_id}
    header = make_header(POLICY_FORMAT, 1, {**fields, "env_config": dict(env_config), **meta})
    text = json.dumps(header, sort_keys=True, allow_nan=False)
    return atomic_write_npz(path, {"actions": np.asarray(actions, dtype=np.int64), "meta": np.array(text)})


def _save_linear(
    path: str | os.PathLike[str], policy: LinearPolicy, env_id: str, env_config: Mapping[str, Any], meta: dict
) -> Path:
    fields = {"kind": "linear", "n_states": policy.n_states, "n_actions": policy.n_actions, "env_id": env_id,
              "n_members": policy.n_members, "features": policy.features.spec()}  # fmt: skip
    header = make_header(POLICY_FORMAT, 2, {**fields, "env_config": dict(env_config), **meta})
    arrays = {"actions": policy.actions, "thetas": policy.thetas, "biases": policy.biases, "weights": policy.weights}
    return atomic_write_npz(path, {**arrays, "meta": np.array(json.dumps(header, sort_keys=True, allow_nan=False))})


def load_policy(path: str | os.PathLike[str]) -> SavedPolicy:
    """Read a ``policy.npz`` written by ``salrl train`` or :func:`save_policy` (no pickle is ever loaded).

    Raises :class:`~salrl.data.formats.FormatError` (a ``ValueError``), one line naming the file, for a file
    that is not a readable salrl policy of a version this code reads.
    """
    path = check_regular_file(path)
    with open(path, "rb") as fh:
        if fh.read(4) not in (b"PK\x03\x04", b"PK\x05\x06"):
            raise FormatError(f"{path}: not a .npz (zip) file")
    members = npz_members(path)
    for name in ("actions", "meta"):
        if name not in members:
            raise FormatError(f"{path}: has no {name!r} array; not a {POLICY_FORMAT} file")
    if any(dtype.hasobject for _, dtype in members.values()):
        raise FormatError(f"{path}: holds pickled Python objects; refusing to unpickle")
    try:
        with np.load(path, allow_pickle=False) as npz:
            meta = parse_header(path, str(npz["meta"][()]), POLICY_FORMAT, POLICY_VERSION, what="meta")
            actions = npz["actions"]
    except FormatError:
        raise
    except (zipfile.BadZipFile, EOFError, zlib.error, ValueError, OSError) as exc:
        raise FormatError(f"{path}: truncated or corrupt .npz file ({' '.join(str(exc).split())})") from None
    n_actions = meta.get("n_actions")
    if isinstance(n_actions, bool) or not isinstance(n_actions, int) or n_actions < 1:
        raise FormatError(f"{path}: meta n_actions must be a positive integer, got {n_actions!r}")
    if actions.ndim != 1 or actions.dtype.kind not in "iu" or actions.shape[0] != meta.get("n_states"):
        raise FormatError(f"{path}: 'actions' must be a 1-d integer array of n_states entries, got {actions.shape}")
    try:
        policy = Policy.from_actions(actions.astype(np.int64), n_actions)
    except ValueError as exc:
        raise FormatError(f"{path}: {exc}") from None
    env_id, env_config = meta.get("env_id"), meta.get("env_config", {})
    if not isinstance(env_id, str) or not env_id or not isinstance(env_config, dict):
        raise FormatError(f"{path}: meta must name env_id (a string) and env_config (an object)")
    kind = meta.get("kind", "table")
    if kind == "table":
        return SavedPolicy(policy, env_id, env_config, meta)
    if kind != "linear" or meta["version"] < 2:
        raise FormatError(f"{path}: unknown policy kind {kind!r} (salrl-policy version {meta['version']})")
    linear = _load_linear(path, meta, members, env_config)
    # The table is the members' own action at every anchor, not the file's copy of it: one policy, whichever way
    # it is read (a copy that disagrees would give another policy on the tabular quadrotor).
    return SavedPolicy(Policy.from_actions(linear.actions, linear.n_actions), env_id, env_config, meta, linear)


def _load_linear(
    path: Path, meta: dict[str, Any], members: dict[str, tuple[tuple[int, ...], np.dtype]], env_config: dict
) -> LinearPolicy:
    """The linear policy of a version-2 file, every shape checked from the array headers before an array is read
    (the compiled kernels index with them)."""
    from salrl.rl.continuous import LinearPolicy, features_from_spec  # noqa: PLC0415

    try:
        features = features_from_spec(meta.get("features"))
        config = QuadrotorConfig.from_dict(env_config)
    except (TypeError, ValueError, OverflowError) as exc:
        raise FormatError(f"{path}: {' '.join(str(exc).split())}") from None
    n_members = meta.get("n_members")
    if isinstance(n_members, bool) or not isinstance(n_members, int) or not 1 <= n_members <= _MAX_MEMBERS:
        raise FormatError(f"{path}: meta n_members must be an integer in [1, {_MAX_MEMBERS}], got {n_members!r}")
    if meta["n_states"] != config.n_states:
        raise FormatError(f"{path}: {meta['n_states']} states, but its env_config has {config.n_states} cells")
    if meta["n_actions"] != features.n_actions:
        raise FormatError(f"{path}: meta n_actions is {meta['n_actions']}, its features' {features.n_actions}")
    # What reading it allocates (the members' tables; ψ at every cell's anchor), bounded before anything is read:
    # a small file of zeros can claim gigabytes.
    if max(n_members, config.n_states) * features.n_basis * features.n_actions > _MAX_POLICY_ENTRIES:
        raise FormatError(
            f"{path}: {n_members} members of {features.n_basis} state features over {config.n_states} cells is "
            f"more than a policy file may hold ({_MAX_POLICY_ENTRIES} entries)"
        )
    expected = {
        "thetas": (n_members, features.n_basis, features.n_actions),
        "biases": (n_members, config.n_states, features.n_actions),
        "weights": (n_members,),
    }
    for name, shape in expected.items():
        if name not in members:
            raise FormatError(f"{path}: a linear policy needs the array {name!r}")
        if members[name][0] != shape or members[name][1].kind != "f":
            raise FormatError(f"{path}: {name!r} must be a float array of shape {shape}, got {members[name][0]}")
    with np.load(path, allow_pickle=False) as npz:
        arrays = {name: np.asarray(npz[name], dtype=np.float64) for name in expected}
    if not all(np.isfinite(a).all() for a in arrays.values()) or np.any(arrays["weights"] < 0.0):
        raise FormatError(f"{path}: a linear policy's arrays must be finite and its weights non-negative")
    z, v = config.bin_centres()
    try:
        return LinearPolicy(arrays["thetas"], arrays["biases"], arrays["weights"], features, np.stack([z, v], axis=1))
    except ValueError as exc:
        raise FormatError(f"{path}: {exc}") from None


# ---------------------------------------------------------------------------------------------- engines and measures
def make_engine(
    env: str | gym.Env | RolloutEngine = QUADROTOR_ID,
    env_config: Mapping[str, Any] | QuadrotorConfig | None = None,
    gamma: float = 0.9,
) -> RolloutEngine:
    """The rollout engine for ``env``: the compiled :class:`QuadrotorEngine` for the quadrotor (short id or
    Gymnasium id, configured by ``env_config``), a :class:`GymEngine` for any other id or environment with
    discrete spaces (horizon: its registered ``max_episode_steps``), or ``env`` itself if it is an engine."""
    if isinstance(env, RolloutEngine):
        return env
    if isinstance(env, str):
        env_id = resolve_env_id(env)
        if env_id == QUADROTOR_ID:
            if isinstance(env_config, QuadrotorConfig):
                return QuadrotorEngine(env_config, gamma=gamma)
            return QuadrotorEngine(QuadrotorConfig.from_dict(dict(env_config or {})), gamma=gamma)
        if env_id == "salrl/Quadrotor1DContinuous-v0":  # its compiled engine, with the default tile coding
            from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine  # noqa: PLC0415

            continuous = (
                env_config
                if isinstance(env_config, QuadrotorConfig)
                else QuadrotorConfig.from_dict(dict(env_config or {}))
            )
            return ContinuousQuadrotorEngine(continuous, gamma=gamma)
        if isinstance(env_config, QuadrotorConfig):
            raise ValueError(f"a QuadrotorConfig does not configure {env_id}")
        config = dict(env_config or {})
        # salrl's own environments take their configuration whole (the JSON form datasets and policy files record)
        env = gym.make(env_id, **({"config": config} if env_id in ENVIRONMENTS and config else config))
    elif env_config:
        raise ValueError("env_config applies to an environment id; configure an environment object yourself")
    spec = env.spec
    horizon = getattr(getattr(env.unwrapped, "config", None), "horizon", None)
    horizon = horizon or getattr(getattr(env.unwrapped, "config", None), "max_steps", None)
    horizon = horizon or (spec.max_episode_steps if spec is not None else None)
    if not horizon:
        raise ValueError("the environment has no time limit; wrap it in a TimeLimit or pass a RolloutEngine")
    start = "options" if spec is not None and spec.id in ENVIRONMENTS else None
    return GymEngine(env, horizon=int(horizon), gamma=gamma, start=start)


def measure_by_name(name: str | TrajectoryMeasure, engine: RolloutEngine) -> TrajectoryMeasure:
    """The :class:`TrajectoryMeasure` of a user-facing name (``tracking``, ``tracking+crash``, ``return``)."""
    if isinstance(name, TrajectoryMeasure):
        return name
    aliases = {"tracking_crash": "tracking+crash", "tracking-crash": "tracking+crash", "M": "tracking"}
    key = aliases.get(name, name)
    if key not in MEASURES:
        raise ValueError(f"unknown measure {name!r}; choose {', '.join(MEASURES)} or pass a TrajectoryMeasure")
    if key == "return":
        return Return()
    config = getattr(engine, "config", None)
    if not isinstance(config, QuadrotorConfig):
        raise ValueError(f"the {key!r} measure is the quadrotor's (eq. 10); use 'return' on {engine.env_id}")
    if key == "tracking":
        return TrackingError(config.target_z_bin, config.n_v_bins)
    return TrackingWithCrashes(config.target_z_bin, config.n_v_bins)


# ---------------------------------------------------------------------------------------------- any policy -> a table
def _as_action(value: Any) -> int:
    action = np.asarray(value)
    if action.size != 1 or action.dtype.kind not in "iub":
        raise ValueError(f"a policy returned {value!r}; a discrete action (one integer) was expected")
    return int(action.reshape(()))


def _predicted_actions(predict: Callable[..., Any], n_states: int) -> np.ndarray:
    """SB3's ``predict`` on every state: one batched call where the model takes a batch, else one per state."""
    states = np.arange(n_states)
    try:
        batch = np.asarray(predict(states, deterministic=True)[0]).reshape(-1)
    except Exception:  # noqa: BLE001  (a model that only takes single observations: ask it one by one)
        batch = None
    if batch is not None and batch.shape == (n_states,) and batch.dtype.kind in "iu":
        return batch.astype(np.int64)
    return np.array([_as_action(predict(np.int64(s), deterministic=True)[0]) for s in states], dtype=np.int64)


def policy_table(policy: Any, n_states: int, n_actions: int) -> Policy:
    """``policy`` (any of the kinds :func:`evaluate` accepts) as an (n_states, n_actions) :class:`Policy`."""
    from salrl.rl.continuous import LinearPolicy  # noqa: PLC0415

    if isinstance(policy, SavedPolicy):
        policy = policy.policy
    if isinstance(policy, LinearPolicy):  # read at the cells' anchors (the bin centres)
        policy = policy.actions
    if isinstance(policy, Policy):
        table = policy
    elif isinstance(policy, np.ndarray) or isinstance(policy, (list, tuple)):
        actions = np.asarray(policy)
        if actions.ndim != 1 or actions.dtype.kind not in "iu":
            raise ValueError(f"an action table must be a 1-d integer array, got shape {actions.shape} {actions.dtype}")
        table = Policy.from_actions(actions.astype(np.int64), n_actions)
    elif callable(getattr(policy, "predict", None)):
        table = Policy.from_actions(_predicted_actions(policy.predict, n_states), n_actions)
    elif callable(policy):
        table = Policy.from_actions(np.array([_as_action(policy(s)) for s in range(n_states)]), n_actions)
    else:
        raise TypeError(
            f"cannot evaluate a {type(policy).__name__}: pass a Policy, an action table, a callable obs -> action "
            "or an object with predict(obs, deterministic=True)"
        )
    if table.probs.shape != (n_states, n_actions):
        raise ValueError(f"the policy has shape {table.probs.shape}; the environment needs {(n_states, n_actions)}")
    return table


# ---------------------------------------------------------------------------------------------- evaluate
@dataclass(frozen=True, eq=False)
class EvaluationResult:
    """A policy scored on the evaluation protocol (SEED-NOTES item 20)."""

    performance: float
    """M (eq. 9): the mean of the measure over all evaluation trajectories."""
    measure: str
    """Name of the measure (``tracking``, ``tracking+crash``, ``return`` or a custom one's)."""
    lower_is_better: bool
    crossings: float
    """Mean boundary crossings per trajectory (0 where the environment has no range)."""
    crossing_fraction: float
    """Share of the trajectories with at least one crossing."""
    mean_return: float
    """Mean undiscounted return of the environment's own reward."""
    per_trajectory: np.ndarray
    """(n_starts · rollouts_per_start,) M_τ of every trajectory, start-major."""
    initial_states: np.ndarray
    """(n_starts,) the initial states evaluated from, each ``rollouts_per_start`` times."""
    rollouts_per_start: int
    env_id: str
    trajectories: TrajectoryDataset
    """The evaluation trajectories themselves."""

    @property
    def n_trajectories(self) -> int:
        return int(self.per_trajectory.shape[0])

    @property
    def per_start(self) -> np.ndarray:
        """(n_starts,) the mean measure from each initial state."""
        return self.per_trajectory.reshape(-1, self.rollouts_per_start).mean(axis=1)

    def to_dict(self) -> dict[str, Any]:
        """The scalar results, JSON-able."""
        return {
            "env_id": self.env_id,
            "measure": self.measure,
            "lower_is_better": self.lower_is_better,
            "performance": self.performance,
            "crossings": self.crossings,
            "crossing_fraction": self.crossing_fraction,
            "mean_return": self.mean_return,
            "n_trajectories": self.n_trajectories,
            "rollouts_per_start": self.rollouts_per_start,
        }

    def __repr__(self) -> str:
        return (
            f"EvaluationResult({self.measure} M={self.performance:.4g}, crossings={self.crossings:.3g}, "
            f"crossing_fraction={self.crossing_fraction:.3g}, return={self.mean_return:.4g}, "
            f"n={self.n_trajectories})"
        )


def evaluate(
    policy: Any,
    env: str | gym.Env | RolloutEngine | None = None,
    measure: str | TrajectoryMeasure | None = None,
    *,
    rollouts_per_start: int = 1,
    seed: SeedLike = 0,
    env_config: Mapping[str, Any] | QuadrotorConfig | None = None,
    epsilon: float = 0.0,
) -> EvaluationResult:
    """Score ``policy`` with M on the thesis's protocol: one trajectory from every initial state, greedily.

    ``env`` is a Gymnasium id or salrl's short id (default: the policy file's environment, else the quadrotor),
    an environment, or a :class:`~salrl.rl.engine.RolloutEngine`; ``env_config`` configures an id (default: the
    policy file's configuration when the ids agree). ``measure`` is ``tracking`` (eq. 10, the default on the
    quadrotor), ``tracking+crash``, ``return`` (the default elsewhere) or any :class:`TrajectoryMeasure`.
    ``rollouts_per_start`` > 1 runs that many trajectories from each initial state (they differ where the
    environment is random: resets after leaving the range, random start points, ``epsilon``). ``seed`` is an
    int, a SeedSequence or a Generator; the same seed gives the same result.
    """
    if isinstance(rollouts_per_start, bool) or not isinstance(rollouts_per_start, (int, np.integer)):
        raise ValueError(f"rollouts_per_start must be a positive integer, got {rollouts_per_start!r}")
    if rollouts_per_start < 1:
        raise ValueError(f"rollouts_per_start must be a positive integer, got {rollouts_per_start!r}")
    if env is None:
        env = policy.env_id if isinstance(policy, SavedPolicy) else QUADROTOR_ID
    if (
        env_config is None
        and isinstance(policy, SavedPolicy)
        and isinstance(env, str)
        and resolve_env_id(env) == policy.env_id
    ):
        env_config = policy.env_config
    engine = make_engine(env, env_config)
    if measure is None:
        measure = "tracking" if isinstance(getattr(engine, "config", None), QuadrotorConfig) else "return"
    measure_fn = measure_by_name(measure, engine)
    executed, engine = _on_continuous_states(policy, engine)
    if executed is None:
        executed = policy_table(policy, engine.n_states, engine.n_actions)
    starts = np.repeat(engine.initial_states, int(rollouts_per_start))
    batch = engine.execute(executed, starts, as_generator(seed), epsilon=float(epsilon), record=True)
    data = batch.trajectories
    assert data is not None  # record=True
    values = np.asarray(measure_fn(data), dtype=np.float64)
    crossings = np.asarray(batch.crossings, dtype=np.float64)
    return EvaluationResult(
        performance=float(values.mean()),
        measure=measure_fn.name,
        lower_is_better=measure_fn.lower_is_better,
        crossings=float(crossings.mean()),
        crossing_fraction=float(np.mean(crossings > 0)),
        mean_return=float(np.mean(batch.returns)),
        per_trajectory=values,
        initial_states=engine.initial_states.copy(),
        rollouts_per_start=int(rollouts_per_start),
        env_id=engine.env_id,
        trajectories=data,
    )


def _on_continuous_states(policy: Any, engine: RolloutEngine) -> tuple[Any, RolloutEngine]:
    """A policy of the continuous state and the engine to execute it on, when ``engine`` is the continuous
    quadrotor's; else (None, ``engine``), and the policy is read as a table of the cells.

    A linear policy (a saved one too) is executed with its own features, whatever features ``engine`` was made
    with: the kernel evaluates ψ(s) from the engine's. Any other object the engine executes (the PD of eq. 7, an
    SB3 network as :class:`~salrl.rl.continuous.MLPPolicy`) acts on the state as it is.
    """
    from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine  # noqa: PLC0415
    from salrl.rl.continuous import LinearPolicy  # noqa: PLC0415

    if not isinstance(engine, ContinuousQuadrotorEngine):
        return None, engine
    if isinstance(policy, SavedPolicy):
        policy = policy.linear
    if isinstance(policy, LinearPolicy):
        if not np.array_equal(policy.features.params, engine.features.params):
            engine = ContinuousQuadrotorEngine(engine.config, policy.features, gamma=engine.gamma)
        return policy, engine
    if not isinstance(policy, Policy) and callable(getattr(policy, "exec_policy", None)):
        return policy, engine
    return None, engine


# ---------------------------------------------------------------------------------------------- see a policy fly
def rollout_frames(
    policy: Any,
    env: str | None = None,
    start: int | None = None,
    *,
    seed: SeedLike = 0,
    env_config: Mapping[str, Any] | QuadrotorConfig | None = None,
    steps: int | None = None,
) -> tuple[list[np.ndarray], TrajectoryDataset]:
    """One greedy trajectory of ``policy`` from discrete state ``start`` (default: the environment's own start),
    drawn frame by frame: the frame after ``reset`` and one after every step (horizon + 1 frames by default,
    or ``steps`` + 1). Returns the frames and the trajectory. ``policy``, ``env`` and ``env_config`` are as in
    :func:`evaluate`."""
    if env is None:
        env = policy.env_id if isinstance(policy, SavedPolicy) else QUADROTOR_ID
    env_id = resolve_env_id(env)
    if env_config is None and isinstance(policy, SavedPolicy) and env_id == policy.env_id:
        env_config = policy.env_config
    config: dict[str, Any] = dict(env_config.to_dict() if isinstance(env_config, QuadrotorConfig) else env_config or {})
    kwargs: dict[str, Any] = dict(config)
    if env_id in _CONFIG_CLASSES:  # salrl's own environments take their configuration dataclass
        kwargs = {"config": _CONFIG_CLASSES[env_id].from_dict(config)}
        config = kwargs["config"].to_dict()
    # The environment's own horizon ends the trajectory; no TimeLimit is needed for one rollout.
    instance = gym.make(env_id, render_mode="rgb_array", max_episode_steps=-1, **kwargs)
    space_n = getattr(instance.observation_space, "n", None)
    n_actions = int(getattr(instance.action_space, "n", 0))
    if space_n is None:
        raise ValueError(f"{env_id} does not have discrete observations; rollout_frames needs a tabular policy")
    table = policy_table(policy, int(space_n), n_actions)
    rng = as_generator(seed)
    options = None if start is None else {"state": int(start)}
    obs, _ = instance.reset(seed=int(rng.integers(0, 2**31 - 1)), options=options)
    if start is not None and int(obs) != int(start):
        raise ValueError(f"{env_id} started in state {int(obs)}, not {int(start)}")
    horizon = steps if steps is not None else _horizon(instance)
    frames: list[np.ndarray] = [np.asarray(instance.render())]
    states, actions, rewards = [], [], []
    crossings = 0
    terminated = False
    for _ in range(horizon):
        action = int(table.actions[int(obs)])
        states.append(int(obs))
        actions.append(action)
        obs, reward, terminated, truncated, info = instance.step(action)
        rewards.append(float(reward))
        crossings += bool(info.get("left_range", False))
        frames.append(np.asarray(instance.render()))
        if terminated or truncated:
            break
    instance.close()
    n = len(states)
    data = TrajectoryDataset(
        states=np.array([states], dtype=np.int64),
        actions=np.array([actions], dtype=np.int64),
        lengths=np.array([n]),
        env_id=env_id,
        env_config=config,
        n_states=int(space_n),
        n_actions=n_actions,
        rewards=np.array([rewards]),
        final_states=np.array([int(obs)]),
        crossings=np.array([crossings]),
        terminated=np.array([bool(terminated)]),
    )
    return frames, data


def _horizon(env: gym.Env) -> int:
    config = getattr(env.unwrapped, "config", None)
    for name in ("horizon", "max_steps"):
        if isinstance(getattr(config, name, None), int):
            return int(getattr(config, name))
    spec = env.spec
    if spec is not None and spec.max_episode_steps:
        return int(spec.max_episode_steps)
    raise ValueError("the environment has no horizon; pass steps")

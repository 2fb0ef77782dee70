"""Feature maps, policies and trajectories on continuous states (the thesis's future work: SAL with function
approximation, Part I, Section VII).

Features are linear in a state basis: φ(s, a) = ψ(s) ⊗ e_a, one copy of the K state features per action, so
μ (eq. 1) is the (K, n_actions) table Σ_τ Σ_t γ^t ψ(s_t) [a_t = a] / |𝒯| flattened, R = wᵀφ(s, a) =
Σ_k ψ_k(s) W[k, a], and a linear Q-function Q(s, a) = Σ_k ψ_k(s) θ[k, a] is learned by the tabular learner's
own table θ (:class:`~salrl.rl.algorithms.QLearningRL` on an engine with these features). The tabular one-hot
features are the special case ψ(s) = e_cell(s); :func:`TileCoding.grid` with one tiling reproduces them exactly.

* :class:`TileCoding`: several offset tilings of a grid over (z, ż) (Sutton & Barto 2018, Section 9.5.4).
* :class:`RBFFeatures`: Gaussian radial basis functions on a grid of centres (Section 9.5.5).
* :class:`LinearPolicy`: π(s) = argmax_a Q(s, a), and the weighted vote of several such policies (eq. 4),
  evaluated at the state it is executed in.
* :class:`ContinuousTrajectories`: a :class:`~salrl.data.trajectories.TrajectoryDataset` of the cells that also
  keeps the continuous observations; :meth:`~ContinuousTrajectories.to_float_dataset` is its file form (format
  v2's float observations).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from salrl.data.trajectories import TrajectoryDataset
from salrl.kernels import linear as kernel
from salrl.rl.features import FeatureMap
from salrl.rl.policies import Policy

__all__ = [
    "DEFAULT_OFFSETS",
    "ContinuousTrajectories",
    "LinearPolicy",
    "MLPPolicy",
    "RBFFeatures",
    "StateFeatures",
    "TileCoding",
    "features_from_spec",
    "sutton_offsets",
]


def sutton_offsets(n_tilings: int, displacement: tuple[int, int] = (1, 3)) -> np.ndarray:
    """Offsets of ``n_tilings`` tilings in tile widths: tiling j is shifted by j·displacement / n_tilings (mod 1),
    the asymmetric displacement (1, 3) of Sutton & Barto (2018, Section 9.5.4) that avoids the diagonal artefacts
    of uniform offsets. Tiling 0 is never shifted."""
    if isinstance(n_tilings, bool) or not isinstance(n_tilings, (int, np.integer)) or n_tilings < 1:
        raise ValueError(f"n_tilings must be a positive integer, got {n_tilings!r}")
    j = np.arange(n_tilings)[:, None]
    return (j * np.asarray(displacement, dtype=np.float64)[None, :] / n_tilings) % 1.0


DEFAULT_OFFSETS = sutton_offsets(8)
"""The default: 8 tilings (TileCoding docstring)."""


class GridConfig(Protocol):
    """What the features read of an environment configuration (the quadrotor's, which lives a layer above)."""

    @property
    def z_range_m(self) -> tuple[float, float]: ...

    @property
    def v_range_m_s(self) -> tuple[float, float]: ...

    @property
    def n_z_bins(self) -> int: ...

    @property
    def n_v_bins(self) -> int: ...


class StateFeatures(FeatureMap):
    """φ(s, a) = ψ(s) ⊗ e_a for a state basis ψ of ``n_basis`` functions evaluated by the compiled kernel.

    The count table it reads is (n_basis, n_actions); ``n_states`` is that table's rows (the basis functions),
    not the environment's cells.
    """

    def __init__(self, params: np.ndarray, n_actions: int, name: str):
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.params.setflags(write=False)
        self.n_basis = int(self.params[kernel.F_N_BASIS])
        self.n_states = self.n_basis
        self.n_actions = int(n_actions)
        self.name = name

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name}, {self.n_basis} state features × {self.n_actions} actions)"

    def spec(self) -> dict[str, Any]:
        """A JSON description that :func:`features_from_spec` rebuilds these features from (a policy file's)."""
        raise NotImplementedError(f"{type(self).__name__} has no file form")

    @property
    def dim(self) -> int:
        return self.n_basis * self.n_actions

    def expectation(self, counts: np.ndarray, n_trajectories: int) -> np.ndarray:
        self._check_counts(counts, n_trajectories)
        return counts.reshape(-1) / n_trajectories

    def reward_table(self, w: np.ndarray) -> np.ndarray:
        """W with R(s, a) = Σ_k ψ_k(s) W[k, a] = wᵀφ(s, a)."""
        return self._check_w(w).reshape(self.n_basis, self.n_actions).copy()

    def psi(self, z: np.ndarray, z_dot: np.ndarray) -> np.ndarray:
        """ψ of each state (z_i, ż_i): (n, n_basis)."""
        z = np.ascontiguousarray(z, dtype=np.float64).reshape(-1)
        z_dot = np.ascontiguousarray(z_dot, dtype=np.float64).reshape(-1)
        return kernel.feature_matrix(self.params, z, z_dot)

    def phi(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """φ(s_i, a_i): (n, dim), for observations (n, 2) and actions (n,)."""
        observations = np.asarray(observations, dtype=np.float64).reshape(-1, 2)
        psi = self.psi(observations[:, 0], observations[:, 1])
        out = np.zeros((psi.shape[0], self.n_basis, self.n_actions))
        out[np.arange(psi.shape[0]), :, np.asarray(actions)] = psi
        return out.reshape(psi.shape[0], -1)

    def reward(self, w: np.ndarray, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """R(s_i, a_i) = wᵀφ(s_i, a_i)."""
        return self.phi(observations, actions) @ self._check_w(w)

    def trajectory_counts(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        gamma: float,
        lengths: np.ndarray | None = None,
        observations: np.ndarray | None = None,
    ) -> np.ndarray:
        if observations is None:
            raise ValueError(
                f"{self!r} reads continuous states: these trajectories record only discrete states "
                "(record them on the continuous environment)"
            )
        observations = np.ascontiguousarray(observations, dtype=np.float64)
        actions = np.ascontiguousarray(actions, dtype=np.int64)
        if lengths is None:
            lengths = np.full(actions.shape[0], actions.shape[1], dtype=np.int64)
        lengths = np.ascontiguousarray(lengths, dtype=np.int64)
        return kernel.observation_counts(self.params, observations, actions, lengths, float(gamma), self.n_actions)


class TileCoding(StateFeatures):
    """Tile coding of (z, ż): ``offsets.shape[0]`` tilings of an n_z × n_v grid over the ranges, each shifted by
    its offset (in tile widths); ψ_k(s) = 1 for the one tile of each tiling that contains s.

    Default (:meth:`default`): 8 tilings of the thesis's own 21 × 11 grid with Sutton & Barto's (1, 3)
    displacement. Tiles as wide as the thesis's bins keep its generalisation width (a tile spans 0.29 m and
    0.09 m/s), so what changes against the tabular study is only the resolution: 8 tilings give 8 × finer
    distinctions along each axis (Sutton & Barto 2018, Section 9.5.4: the number of tilings a power of 2 at least
    4 × the number of dimensions, i.e. 8 for (z, ż)). Tiling 0 is the unshifted grid, so with one tiling
    (:meth:`grid`) the features are the tabular one-hot features of the 231 cells, index for index.
    """

    def __init__(
        self,
        z_range: tuple[float, float] = (-3.0, 3.0),
        v_range: tuple[float, float] = (-0.5, 0.5),
        n_z: int = 21,
        n_v: int = 11,
        offsets: np.ndarray = DEFAULT_OFFSETS,
        n_actions: int = 2,
    ):
        offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
        if offsets.shape[0] < 1 or np.any((offsets < 0.0) | (offsets >= 1.0)) or not np.all(np.isfinite(offsets)):
            raise ValueError("tile offsets must be a non-empty (n_tilings, 2) array in [0, 1) tile widths")
        for name, value in (("n_z", n_z), ("n_v", n_v)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        self.offsets = offsets
        self.grid_shape = (int(n_z), int(n_v))
        self.ranges = (tuple(map(float, z_range)), tuple(map(float, v_range)))
        params = kernel.pack_tiles(z_range, v_range, int(n_z), int(n_v), offsets)
        super().__init__(params, n_actions, f"{offsets.shape[0]} tilings of {n_z} × {n_v}")

    @classmethod
    def for_config(
        cls, config: GridConfig, n_tilings: int = 8, n_z: int | None = None, n_v: int | None = None
    ) -> TileCoding:
        """Tilings of a quadrotor configuration's ranges (its own grid unless ``n_z``/``n_v`` are given)."""
        return cls(
            config.z_range_m,
            config.v_range_m_s,
            n_z or config.n_z_bins,
            n_v or config.n_v_bins,
            sutton_offsets(n_tilings),
        )

    @classmethod
    def grid(cls, config: GridConfig) -> TileCoding:
        """One unshifted tiling on the configuration's grid: the tabular one-hot features (CLARIFICATIONS 23)."""
        return cls.for_config(config, n_tilings=1)

    @property
    def n_tilings(self) -> int:
        return int(self.offsets.shape[0])

    def spec(self) -> dict[str, Any]:
        return {"kind": "tiles", "z_range": list(self.ranges[0]), "v_range": list(self.ranges[1]),
                "n_z": self.grid_shape[0], "n_v": self.grid_shape[1], "offsets": self.offsets.tolist(),
                "n_actions": self.n_actions}  # fmt: skip


class RBFFeatures(StateFeatures):
    """Gaussian radial basis functions ψ_k(s) = exp(−½((z − c_z)/σ_z)² − ½((ż − c_v)/σ_v)²) on an evenly spaced
    n_z × n_v grid of centres spanning the ranges; σ is the centre spacing times ``width`` (1 by default: a
    neighbour's feature is e^{−½} ≈ 0.61 of the peak, smooth without washing out). Every feature is active at
    every state, so a step costs K, not the number of tilings."""

    def __init__(
        self,
        z_range: tuple[float, float] = (-3.0, 3.0),
        v_range: tuple[float, float] = (-0.5, 0.5),
        n_z: int = 11,
        n_v: int = 7,
        width: float = 1.0,
        n_actions: int = 2,
    ):
        if n_z < 2 or n_v < 2 or not (np.isfinite(width) and width > 0):
            raise ValueError("RBF features need at least 2 × 2 centres and a positive width")
        self.ranges = (tuple(map(float, z_range)), tuple(map(float, v_range)))
        self.grid_shape, self.width = (int(n_z), int(n_v)), float(width)
        zc, vc = np.linspace(*z_range, n_z), np.linspace(*v_range, n_v)
        params = kernel.pack_rbf(zc, vc, width * (zc[1] - zc[0]), width * (vc[1] - vc[0]))
        super().__init__(params, n_actions, f"RBF {n_z} × {n_v}, width {width:g}")

    @classmethod
    def for_config(cls, config: GridConfig, n_z: int = 11, n_v: int = 7, width: float = 1.0) -> RBFFeatures:
        return cls(config.z_range_m, config.v_range_m_s, n_z, n_v, width)

    def spec(self) -> dict[str, Any]:
        return {"kind": "rbf", "z_range": list(self.ranges[0]), "v_range": list(self.ranges[1]),
                "n_z": self.grid_shape[0], "n_v": self.grid_shape[1], "width": self.width,
                "n_actions": self.n_actions}  # fmt: skip


_SPEC_KEYS = {
    "tiles": {"kind", "z_range", "v_range", "n_z", "n_v", "offsets", "n_actions"},
    "rbf": {"kind", "z_range", "v_range", "n_z", "n_v", "width", "n_actions"},
}


def features_from_spec(spec: object) -> StateFeatures:
    """The features a :meth:`StateFeatures.spec` describes, every value checked (the spec may come from a file,
    and the compiled kernels index arrays with what it holds): ``ValueError`` for anything else."""
    try:
        features = _features_from_spec(spec)
    except OverflowError:  # a JSON integer too large for a float
        raise ValueError("a feature spec holds a number too large for a float") from None
    if not np.all(np.isfinite(features.params)):
        raise ValueError("the feature spec's tile widths or RBF widths are too small or too large to compute with")
    return features


def _features_from_spec(spec: object) -> StateFeatures:
    if not isinstance(spec, Mapping) or spec.get("kind") not in _SPEC_KEYS:
        raise ValueError(f"a feature spec is an object with kind 'tiles' or 'rbf', got {spec!r:.80}")
    kind = str(spec["kind"])
    if set(spec) != _SPEC_KEYS[kind]:
        raise ValueError(f"a {kind!r} feature spec has the keys {sorted(_SPEC_KEYS[kind])}, got {sorted(spec)}")

    def integer(name: str, low: int, high: int) -> int:
        value = spec[name]
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ValueError(f"feature spec {name} must be an integer in [{low}, {high}], got {value!r}")
        return value

    def number(value: object) -> float | None:
        return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None

    def span(name: str) -> tuple[float, float]:
        value = spec[name]
        ends = [number(x) for x in value] if isinstance(value, (list, tuple)) and len(value) == 2 else []
        lo, hi = (ends[0], ends[1]) if len(ends) == 2 and ends[0] is not None and ends[1] is not None else (0.0, 0.0)
        if not (math.isfinite(lo) and math.isfinite(hi) and _MIN_SPAN <= hi - lo <= _MAX_SPAN):
            raise ValueError(
                f"feature spec {name} must be two finite numbers, low < high, {_MIN_SPAN:g} to {_MAX_SPAN:g} apart, "
                f"got {value!r:.80}"
            )
        return lo, hi

    ranges = span("z_range"), span("v_range")
    n_z, n_v = integer("n_z", 1, _MAX_TILES), integer("n_v", 1, _MAX_TILES)
    n_actions = integer("n_actions", 2, 2)
    if kind == "rbf":
        width = number(spec["width"])
        if width is None or not 1e-6 <= width <= 1e6:
            raise ValueError(f"feature spec width must be a number in [1e-6, 1e6] centre spacings, got {width!r}")
        if n_z * n_v > _MAX_RBF:  # every RBF is active at every state: each step costs all of them
            raise ValueError(f"the feature spec asks for {n_z * n_v} RBF centres, more than {_MAX_RBF}")
        return RBFFeatures(*ranges, n_z, n_v, width, n_actions=n_actions)
    try:
        offsets = np.asarray(spec["offsets"], dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("feature spec offsets must be a list of [z, ż] pairs") from None
    if offsets.ndim != 2 or offsets.shape[1] != 2 or not 1 <= offsets.shape[0] <= _MAX_TILINGS:
        raise ValueError(f"feature spec offsets must be 1 to {_MAX_TILINGS} [z, ż] pairs, got shape {offsets.shape}")
    _check_basis(offsets.shape[0] * (n_z + 1) * (n_v + 1))
    return TileCoding(*ranges, n_z, n_v, offsets, n_actions=n_actions)


def _check_basis(n_basis: int) -> None:
    if n_basis > MAX_BASIS:
        raise ValueError(f"the feature spec asks for about {n_basis} state features, more than {MAX_BASIS}")


_MAX_TILES = 10_000
"""Tiles (or RBF centres) along one axis that a spec may ask for."""
_MAX_TILINGS = 1024
MAX_BASIS = 2**20
"""State features a spec may ask for in all (θ of one policy is then 16 MiB)."""
_MAX_RBF = 10_000
_MIN_SPAN, _MAX_SPAN = 1e-9, 1e9
"""How far apart a range's ends may be (as :class:`~salrl.envs.quadrotor.QuadrotorConfig`'s ranges)."""


@dataclass(frozen=True, eq=False)
class LinearPolicy:
    """π(s) = argmax_a Σ_j p_j [a = argmax_b (B_j[cell(s), b] + Σ_k ψ_k(s) θ_j[k, b])]: the weighted vote of
    linear greedy policies (eq. 4), one member (p = 1) being a greedy policy of Q = θᵀψ.

    Each member acts greedily on its own action values, ties at random (SEED-NOTES 9); the vote's ties go to the
    newest voter, as :func:`salrl.al.projection.vote` (SEED-NOTES 15). The cell biases B let a tabular policy
    (π_0, a random action per cell) be a member. ``actions`` is the policy at the cells' anchor states (the bin
    centres), with ties to action 0: what the histories record of it.
    """

    thetas: np.ndarray
    """(J, n_basis, n_actions)."""
    biases: np.ndarray
    """(J, n_cells, n_actions)."""
    weights: np.ndarray
    """(J,) p_j."""
    features: StateFeatures
    anchors: np.ndarray
    """(n_cells, 2) the (z, ż) of each cell's anchor (bin centre)."""
    actions: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        thetas = np.ascontiguousarray(self.thetas, dtype=np.float64)
        biases = np.ascontiguousarray(self.biases, dtype=np.float64)
        weights = np.ascontiguousarray(self.weights, dtype=np.float64)
        if thetas.ndim != 3 or thetas.shape[1:] != self.features.count_shape:
            raise ValueError(f"thetas have shape {thetas.shape}, expected (J, {self.features.count_shape})")
        if biases.shape != (thetas.shape[0], self.anchors.shape[0], thetas.shape[2]) or weights.shape != (
            thetas.shape[0],
        ):
            raise ValueError("a linear policy needs one bias table and one weight per member")
        for name, value in (("thetas", thetas), ("biases", biases), ("weights", weights)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "actions", self._anchor_actions())

    @classmethod
    def greedy(cls, theta: np.ndarray, features: StateFeatures, anchors: np.ndarray) -> LinearPolicy:
        theta = np.asarray(theta, dtype=np.float64)
        return cls(theta[None].copy(), np.zeros((1, anchors.shape[0], theta.shape[1])), np.ones(1), features, anchors)

    @classmethod
    def from_table(cls, policy: Policy, features: StateFeatures, anchors: np.ndarray) -> LinearPolicy:
        """A deterministic cell table as a (bias-only) member."""
        if not policy.is_deterministic:
            raise ValueError("only a deterministic table can be a member of a vote")
        biases = np.asarray(policy.probs, dtype=np.float64)[None].copy()
        return cls(np.zeros((1, *features.count_shape)), biases, np.ones(1), features, anchors)

    @property
    def n_members(self) -> int:
        return int(self.thetas.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.thetas.shape[2])

    @property
    def n_states(self) -> int:
        return int(self.anchors.shape[0])

    is_deterministic = True
    """The members' tie draws aside, a vote of greedy policies."""

    def _anchor_actions(self) -> np.ndarray:
        psi = self.features.psi(self.anchors[:, 0], self.anchors[:, 1])
        q = self.biases + np.matmul(psi, self.thetas)  # (J, cells, A); matmul, not einsum: BLAS
        chosen = q.argmax(axis=2)  # (J, cells)
        if self.n_members == 1:
            return chosen[0].astype(np.int64)
        votes = np.zeros((self.anchors.shape[0], self.n_actions))
        for j in range(self.n_members):
            votes[np.arange(self.anchors.shape[0]), chosen[j]] += self.weights[j]
        return votes.argmax(axis=1).astype(np.int64)

    def values(self, observations: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Every member's action values at the given states: (J, n, n_actions)."""
        observations = np.asarray(observations, dtype=np.float64).reshape(-1, 2)
        psi = self.features.psi(observations[:, 0], observations[:, 1])
        return self.biases[:, np.asarray(cells)] + np.matmul(psi, self.thetas)

    def act(self, observations: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """The policy's action at the given states, deterministically: a member's tie goes to action 0, the vote's
        to the newest voter with weight (the executed policy draws the members' ties instead)."""
        chosen = self.values(observations, cells).argmax(axis=2)  # (J, n)
        if self.n_members == 1:
            return chosen[0].astype(np.int64)
        n = chosen.shape[1]
        votes = np.zeros((n, self.n_actions))
        for j in range(self.n_members):
            votes[np.arange(n), chosen[j]] += self.weights[j]
        best = votes.max(axis=1, keepdims=True)
        tied = votes >= best - 1e-12 * max(1.0, float(best.max()))
        out = votes.argmax(axis=1)
        voters = np.flatnonzero(self.weights > 0.0)[::-1]  # newest first, as salrl.al.projection.vote
        for s in np.flatnonzero(tied.sum(axis=1) > 1):
            for j in voters:
                if tied[s, chosen[j, s]]:
                    out[s] = chosen[j, s]
                    break
        return out.astype(np.int64)

    def distilled(self, observations: np.ndarray, cells: np.ndarray, ridge: float = 1e-3) -> LinearPolicy:
        """One greedy linear policy fitted to this vote (the issue's "distilled π̂", :meth:`fitted` to its actions
        at the given states), so executing it costs one member whatever the number of policies voting."""
        observations = np.asarray(observations, dtype=np.float64).reshape(-1, 2)
        return LinearPolicy.fitted(self.act(observations, cells), observations, self.features, self.anchors, ridge)

    @classmethod
    def fitted(
        cls,
        actions: np.ndarray,
        observations: np.ndarray,
        features: StateFeatures,
        anchors: np.ndarray,
        ridge: float = 1e-3,
    ) -> LinearPolicy:
        """The greedy linear policy whose θ̂ minimises Σ_s ‖θ̂ᵀψ(s) − e_{a(s)}‖² + ridge·‖θ̂‖² over the given states
        and target actions: any policy of the continuous state (a vote, an SB3 network) as one linear member."""
        observations = np.asarray(observations, dtype=np.float64).reshape(-1, 2)
        actions = np.asarray(actions, dtype=np.int64).reshape(-1)
        if actions.shape[0] != observations.shape[0]:
            raise ValueError(
                f"need one target action per state: {actions.shape[0]} actions, {observations.shape[0]} states"
            )
        targets = np.eye(features.n_actions)[actions]
        from scipy import sparse  # noqa: PLC0415  (only distillation needs scipy)
        from scipy.sparse.linalg import spsolve  # noqa: PLC0415

        # Tiles overlap only locally, so the normal equations are sparse: a sparse solve, not a dense K³ one.
        psi = sparse.csr_matrix(features.psi(observations[:, 0], observations[:, 1]))
        gram = (psi.T @ psi + ridge * sparse.identity(psi.shape[1])).tocsc()
        theta = np.asarray(spsolve(gram, sparse.csc_matrix(psi.T @ targets)).toarray())
        return cls.greedy(theta, features, anchors)

    def exec_policy(self) -> kernel.ExecPolicy:
        base = kernel.no_policy()
        return base._replace(mode=kernel.MODE_VOTE, thetas=self.thetas, biases=self.biases, weights=self.weights)

    def vote(self, policies: Sequence[LinearPolicy | Policy], weights: np.ndarray) -> LinearPolicy:
        """π̂ of eq. 4 over π_0..π_i (single-member policies or cell tables) with weights p_0..p_i."""
        members = [p if isinstance(p, LinearPolicy) else LinearPolicy.from_table(p, self.features, self.anchors)
                   for p in policies]  # fmt: skip
        if any(m.n_members != 1 for m in members):
            raise ValueError("a vote is over single policies (each π_j one greedy member)")
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (len(members),):
            raise ValueError(f"need one weight per policy: {weights.shape[0]} weights, {len(members)} policies")
        return LinearPolicy(
            np.concatenate([m.thetas for m in members]),
            np.concatenate([m.biases for m in members]),
            weights,
            self.features,
            self.anchors,
        )


class MLPPolicy:
    """π(s) = argmax_a f(z, ż)[a] for a multilayer perceptron f on the raw state (a Stable-Baselines3 network read
    by :func:`salrl.interop.sb3.mlp_policy`), executed in the compiled continuous engine (its ties drawn, as a
    greedy policy's). ``layers`` are (W, b, activation) with W of shape (outputs, inputs), activation one of
    ``identity``, ``relu``, ``tanh``; the first layer reads (z, ż), the last has one output per action."""

    ACTIVATIONS = {"identity": kernel.ACT_IDENTITY, "relu": kernel.ACT_RELU, "tanh": kernel.ACT_TANH}

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray, str]], anchors: np.ndarray):
        if not layers:
            raise ValueError("an MLP policy needs at least one layer")
        flat, rows, n_in = [], [], 2
        for k, (w, b, activation) in enumerate(layers):
            w, b = np.asarray(w, dtype=np.float64), np.asarray(b, dtype=np.float64)
            if w.ndim != 2 or w.shape[1] != n_in or b.shape != (w.shape[0],):
                raise ValueError(f"layer {k}: weights {w.shape} and biases {b.shape} do not take {n_in} inputs")
            if activation not in self.ACTIVATIONS:
                raise ValueError(
                    f"layer {k}: activation must be one of {', '.join(self.ACTIVATIONS)}, got {activation!r}"
                )
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise ValueError(f"layer {k}: weights or biases are not finite")
            flat += [w.reshape(-1), b]
            rows.append((n_in, w.shape[0], self.ACTIVATIONS[activation]))
            n_in = w.shape[0]
        if n_in != 2:
            raise ValueError(f"the last layer must give one value per action (2), gives {n_in}")
        self.weights = np.ascontiguousarray(np.concatenate(flat))
        self.layers = np.array(rows, dtype=np.int64)
        self.anchors = np.asarray(anchors, dtype=np.float64)
        self.n_actions = 2
        self.actions = self.act(self.anchors)
        """The greedy action at each cell's anchor (ties to action 0): what a history records of the policy."""

    def __repr__(self) -> str:
        widths = "→".join(str(int(n)) for n in [2, *self.layers[:, 1]])
        return f"MLPPolicy({widths})"

    def values(self, observations: np.ndarray) -> np.ndarray:
        """The network's outputs at each state: (n, 2)."""
        obs = np.ascontiguousarray(np.asarray(observations, dtype=np.float64).reshape(-1, 2))
        return kernel.mlp_values(self.weights, self.layers, obs)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The greedy action at each state, ties to action 0 (the executed policy draws them)."""
        return self.values(observations).argmax(axis=1).astype(np.int64)

    def exec_policy(self) -> kernel.ExecPolicy:
        return kernel.no_policy()._replace(mode=kernel.MODE_MLP, mlp=self.weights, mlp_layers=self.layers)


@dataclass(frozen=True, eq=False)
class ContinuousTrajectories(TrajectoryDataset):
    """Trajectories of the continuous quadrotor: the discrete record (``states`` are the cells, which eq. 10 and
    SAL's buffer key on) plus the continuous states the learner saw.

    On file it is format v2's float-observation dataset (:meth:`to_float_dataset`; back with
    :meth:`salrl.envs.quadrotor.continuous.ContinuousQuadrotorEngine.trajectories`).
    """

    observations: np.ndarray | None = None
    """(n, horizon, 2) (z_t, ż_t)."""
    final_observations: np.ndarray | None = None
    """(n, 2) (z, ż) after the last step."""

    def validate(self) -> None:
        super().validate()
        n, horizon = self.states.shape
        if self.observations is not None:
            obs = self.observations
            if not isinstance(obs, np.ndarray) or obs.ndim != 3 or obs.shape[:2] != (n, horizon):
                raise ValueError(f"observations must have shape ({n}, {horizon}, d), got {getattr(obs, 'shape', obs)}")
            if not np.all(np.isfinite(obs)):
                raise ValueError("observations must be finite")
        if self.final_observations is not None and self.final_observations.shape[0] != n:
            raise ValueError(f"final_observations need one row per trajectory ({n})")

    def to_float_dataset(self) -> TrajectoryDataset:
        """The same trajectories in the demonstration format's float-observation form (format v2): states are
        the (z, ż) themselves and the final states the last observations, so :func:`salrl.data.io.save_dataset`
        writes them. The cells are dropped; :meth:`from_float_dataset` recomputes them."""
        if self.observations is None or self.final_observations is None:
            raise ValueError("these trajectories recorded no continuous observations")
        return TrajectoryDataset(
            states=np.ascontiguousarray(self.observations, dtype=np.float64),
            actions=self.actions,
            lengths=self.lengths,
            env_id=self.env_id,
            env_config=self.env_config,
            n_states=None,
            n_actions=self.n_actions,
            rewards=self.rewards,
            metadata=dict(self.metadata),
            final_states=np.ascontiguousarray(self.final_observations, dtype=np.float64),
            crossings=self.crossings,
        )

    @classmethod
    def from_float_dataset(cls, data: TrajectoryDataset, cells: np.ndarray, n_cells: int) -> ContinuousTrajectories:
        """Back from the float form, given each recorded state's cell (the environment's discrete observation)."""
        obs = np.asarray(data.states, dtype=np.float64)
        if obs.ndim != 3:
            raise ValueError("expected float observations (n, horizon, obs_dim)")
        valid = np.arange(obs.shape[1])[None, :] < np.asarray(data.lengths)[:, None]
        return cls(
            states=np.where(valid, np.asarray(cells, dtype=np.int64), 0),
            actions=np.asarray(data.actions),
            lengths=np.asarray(data.lengths),
            env_id=data.env_id,
            env_config=data.env_config,
            n_states=int(n_cells),
            n_actions=data.n_actions,
            rewards=data.rewards,
            metadata=dict(data.metadata),
            crossings=data.crossings,
            observations=obs,
            final_observations=None if data.final_states is None else np.asarray(data.final_states, dtype=np.float64),
        )

    def subset(self, index: np.ndarray) -> ContinuousTrajectories:
        base = super().subset(index)
        return ContinuousTrajectories(
            **{f: getattr(base, f) for f in _BASE_FIELDS},
            observations=None if self.observations is None else self.observations[index],
            final_observations=None if self.final_observations is None else self.final_observations[index],
        )

    @staticmethod
    def concatenate(parts: list[TrajectoryDataset]) -> ContinuousTrajectories:
        base = TrajectoryDataset.concatenate(parts)

        def joined(name: str) -> np.ndarray | None:
            arrays: list[np.ndarray] = []
            for p in parts:
                value = getattr(p, name, None)
                if value is None:
                    return None
                arrays.append(value)
            return np.concatenate(arrays)

        return ContinuousTrajectories(
            **{f: getattr(base, f) for f in _BASE_FIELDS},
            observations=joined("observations"),
            final_observations=joined("final_observations"),
        )


_BASE_FIELDS = tuple(TrajectoryDataset.__dataclass_fields__)

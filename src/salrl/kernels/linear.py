"""Compiled (numba) kernels of the continuous quadrotor: linear features, semi-gradient Q-learning, policy execution.

The state is the continuous (z, ż) of :mod:`salrl.kernels.quadrotor` (same step, same reset-on-leaving rule, same
draws); only what the learner sees changes. A linear feature map φ(s, a) = ψ(s) ⊗ e_a (one copy of the state
features ψ per action) is packed into a float vector (:func:`pack_tiles`, :func:`pack_rbf`) and evaluated per step
as a sparse list of active features (:func:`active_features`): the indices and values of the non-zero ψ_k(s).

:func:`learn` is semi-gradient ε-greedy Q-learning with Q(s, a) = Σ_k ψ_k(s) θ[k, a] (Sutton & Barto 2018, eq.
10.2 with the max target of eq. 6.8):

    θ[·, a_t] += α_t / ‖ψ(s_t)‖² · (r_t + γ max_a' Q(s_{t+1}, a') − Q(s_t, a_t)) · ψ(s_t),

α_t the eq. 8 schedule of the tabular study, divided by the squared norm of the features (the number of active
tiles for tile coding), so that one update moves Q(s_t, a_t) by α_t times the TD error as in the tabular rule.
The ε test, the random action, the greedy tie draw and the step size are the tabular core's
(:mod:`salrl.kernels.core`), drawn in the same order; with one tiling on the 21 × 11 grid (ψ the one-hot of the
cell) every quantity is the tabular kernel's to the bit (CLARIFICATIONS 23).

:func:`execute` runs a policy given by :class:`ExecPolicy`: a table over the cells (the PD on bin centres, π_0), the
weighted vote of linear greedy policies (eq. 4 on function approximators; one member is a greedy policy), the PD
of eq. 7 on the continuous state, or the greedy action of a multilayer perceptron on (z, ż) (a Stable-Baselines3
network, :mod:`salrl.interop.sb3`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from salrl.kernels.core import Schedule, eq8_step_size, explores, policy_action, uniform_int
from salrl.kernels.quadrotor import (
    ACC0,
    ACC1,
    CRASH_REWARD,
    DT,
    N_V,
    N_Z,
    SCALE_V,
    SCALE_Z,
    SLOPE0,
    SLOPE1,
    TARGET_Z,
    V_MAX,
    V_MIN,
    Z_MAX,
    Z_MIN,
    _integrate,
    _observe,
    place_in_state,
)

__all__ = [
    "ExecPolicy",
    "LinearReward",
    "LinearRollouts",
    "MODE_PD",
    "MODE_TABLE",
    "MODE_MLP",
    "MODE_VOTE",
    "active_features",
    "execute",
    "feature_matrix",
    "learn",
    "mlp_values",
    "observation_counts",
    "pack_rbf",
    "pack_tiles",
]

KIND_TILES, KIND_RBF = 0.0, 1.0
# Feature vector layout: [kind, n_basis, max_active, …kind-specific].
F_KIND, F_N_BASIS, F_MAX_ACTIVE = 0, 1, 2
# Tiles: z_min, v_min, tiles per metre, tiles per m/s, n_tilings, then 5 numbers per tiling.
T_Z_MIN, T_V_MIN, T_SCALE_Z, T_SCALE_V, T_N_TILINGS, T_FIRST = 3, 4, 5, 6, 7, 8
T_PER_TILING = 5  # offset_z, offset_v (in tile widths), tiles along z, tiles along ż, index of the first tile
# RBF: centres z0 + i·dz (n_cz of them), v0 + j·dv (n_cv), 1/σ_z, 1/σ_v.
R_N_CZ, R_N_CV, R_Z0, R_DZ, R_V0, R_DV, R_INV_SZ, R_INV_SV = 3, 4, 5, 6, 7, 8, 9, 10

MODE_TABLE, MODE_VOTE, MODE_PD, MODE_MLP = 0, 1, 2, 3
ACT_IDENTITY, ACT_RELU, ACT_TANH = 0, 1, 2
"""An MLP layer's activation (MODE_MLP's ``mlp_layers[:, 2]``)."""

TILING = np.dtype(
    [("offset_z", np.float64), ("offset_v", np.float64), ("last_z", np.int64), ("last_v", np.int64),
     ("n_v", np.int64), ("first", np.int64)]
)  # fmt: skip
"""One tiling as the compiled loop reads it (:func:`_unpack_tiles`): offsets in tile widths, the last tile along z
and along ż, tiles along ż (a row of the tiling) and the index of its first tile. One record per tiling, so that
a step walks one array with a constant stride."""
ONE = np.uint64(1)
"""1 as a feature index. The rollout loop's feature indices are unsigned: numba wraps every signed index around (a
negative one counts from the end), a compare and an add per array access that an unsigned one does not need, and
it would type arithmetic mixing unsigned and signed integers (a literal 1 among them) as float."""


def pack_tiles(
    z_range: tuple[float, float], v_range: tuple[float, float], n_z: int, n_v: int, offsets: np.ndarray
) -> np.ndarray:
    """The feature vector of tile coding: one tiling per row of ``offsets`` (in tile widths, each in [0, 1)).

    A tiling with a non-zero offset along an axis has one tile more along it, so that it covers the range; a
    tiling with offset (0, 0) is the n_z × n_v grid itself, its tile index the cell index Z·n_v + Ż.
    """
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
    n_tilings = offsets.shape[0]
    fp = np.zeros(T_FIRST + T_PER_TILING * n_tilings)
    base = 0
    for j in range(n_tilings):
        oz, ov = offsets[j]
        n_zt, n_vt = n_z + (oz != 0.0), n_v + (ov != 0.0)
        fp[T_FIRST + T_PER_TILING * j : T_FIRST + T_PER_TILING * (j + 1)] = (oz, ov, n_zt, n_vt, base)
        base += n_zt * n_vt
    fp[F_KIND], fp[F_N_BASIS], fp[F_MAX_ACTIVE] = KIND_TILES, base, n_tilings
    fp[T_Z_MIN], fp[T_V_MIN] = z_range[0], v_range[0]
    # Tiles per metre (per m/s) computed as the tabular kernel's bins per metre: the same float, the same floor.
    fp[T_SCALE_Z] = n_z / (z_range[1] - z_range[0])
    fp[T_SCALE_V] = n_v / (v_range[1] - v_range[0])
    fp[T_N_TILINGS] = n_tilings
    return fp


def pack_rbf(z_centres: np.ndarray, v_centres: np.ndarray, sigma_z: float, sigma_v: float) -> np.ndarray:
    """The feature vector of Gaussian radial basis functions on the grid of centres ``z_centres × v_centres``
    (each evenly spaced), widths σ_z and σ_v."""
    z_centres, v_centres = np.asarray(z_centres, dtype=np.float64), np.asarray(v_centres, dtype=np.float64)
    n = z_centres.size * v_centres.size
    fp = np.zeros(R_INV_SV + 1)
    fp[F_KIND], fp[F_N_BASIS], fp[F_MAX_ACTIVE] = KIND_RBF, n, n
    fp[R_N_CZ], fp[R_N_CV] = z_centres.size, v_centres.size
    fp[R_Z0] = z_centres[0]
    fp[R_DZ] = z_centres[1] - z_centres[0] if z_centres.size > 1 else 0.0
    fp[R_V0] = v_centres[0]
    fp[R_DV] = v_centres[1] - v_centres[0] if v_centres.size > 1 else 0.0
    fp[R_INV_SZ], fp[R_INV_SV] = 1.0 / sigma_z, 1.0 / sigma_v
    return fp


@njit(cache=True, nogil=True)
def active_features(fp, z, v, idx, val):
    """The non-zero ψ_k(z, ż): writes their indices and values, returns (count, Σ ψ_k²)."""
    if fp[F_KIND] == KIND_TILES:
        n_tilings = int(fp[T_N_TILINGS])
        x = (z - fp[T_Z_MIN]) * fp[T_SCALE_Z]
        y = (v - fp[T_V_MIN]) * fp[T_SCALE_V]
        for j in range(n_tilings):
            o = T_FIRST + T_PER_TILING * j
            n_zt, n_vt = int(fp[o + 2]), int(fp[o + 3])
            iz = min(max(int(math.floor(x + fp[o])), 0), n_zt - 1)
            iv = min(max(int(math.floor(y + fp[o + 1])), 0), n_vt - 1)
            idx[j] = int(fp[o + 4]) + iz * n_vt + iv
            val[j] = 1.0
        return n_tilings, float(n_tilings)
    n_cz, n_cv = int(fp[R_N_CZ]), int(fp[R_N_CV])
    total = 0.0
    k = 0
    for i in range(n_cz):
        dz = (z - (fp[R_Z0] + i * fp[R_DZ])) * fp[R_INV_SZ]
        gz = math.exp(-0.5 * dz * dz)
        for jv in range(n_cv):
            dv = (v - (fp[R_V0] + jv * fp[R_DV])) * fp[R_INV_SV]
            g = gz * math.exp(-0.5 * dv * dv)
            idx[k] = k
            val[k] = g
            total += g * g
            k += 1
    return k, total


@njit(cache=True, nogil=True)
def _tile(tiling, x, y):
    """The active tile of one tiling (a :data:`TILING` record) in the tile-coding branch of
    :func:`active_features`, ``x``, ``y`` the state in tile widths."""
    # Truncation instead of floor: they differ only below 0, which the clip maps to tile 0 either way.
    iz = min(max(int(x + tiling.offset_z), 0), tiling.last_z)
    iv = min(max(int(y + tiling.offset_v), 0), tiling.last_v)
    return np.uint64(tiling.first + iz * tiling.n_v + iv)


@njit(cache=True, nogil=True)
def _tiles(x, y, tilings, idx):
    """The active tile of every tiling (:func:`_tile`)."""
    for j in range(tilings.shape[0]):
        idx[j] = _tile(tilings[j], x, y)


@njit(cache=True, nogil=True)
def _unpack_tiles(fp):
    """The tilings of a feature vector as :data:`TILING` records (none for RBF features)."""
    n_tilings = int(fp[T_N_TILINGS]) if fp[F_KIND] == KIND_TILES else 0
    tilings = np.empty(n_tilings, dtype=TILING)
    for j in range(n_tilings):
        o = T_FIRST + T_PER_TILING * j
        tiling = tilings[j]
        tiling.offset_z, tiling.offset_v = fp[o], fp[o + 1]
        tiling.last_z, tiling.last_v = int(fp[o + 2]) - 1, int(fp[o + 3]) - 1
        tiling.n_v, tiling.first = int(fp[o + 3]), int(fp[o + 4])
    return tilings


@njit(cache=True, nogil=True)
def _dot(theta, idx, val, n, a):
    """Σ_k ψ_k θ[k, a] over the active features, starting from the first term (so one active feature of value 1
    gives θ[k, a] itself, signed zero included)."""
    total = val[0] * theta[idx[0], a]
    for k in range(1, n):
        total += val[k] * theta[idx[k], a]
    return total


@njit(cache=True, nogil=True)
def _member_value(thetas, biases, j, cell, idx, val, n, a):
    """Member j's action value B_j[cell, a] + Σ_k ψ_k θ_j[k, a] (indexing the stacks: no per-step views)."""
    total = biases[j, cell, a]
    for k in range(n):
        total += val[k] * thetas[j, idx[k], a]
    return total


@njit(cache=True, nogil=True)
def _dot2(theta, idx, val, n, tiles):
    """(Σ_k ψ_k θ[k, 0], Σ_k ψ_k θ[k, 1]); with tiles every ψ_k is 1 and the products are skipped."""
    if tiles:
        q0 = theta[idx[0], 0]
        q1 = theta[idx[0], 1]
        for k in range(1, n):
            q0 += theta[idx[k], 0]
            q1 += theta[idx[k], 1]
        return q0, q1
    return _dot(theta, idx, val, n, 0), _dot(theta, idx, val, n, 1)


@njit(cache=True, nogil=True)
def _greedy(q0, q1, rng):
    """argmax of two action values, a tie broken with one draw (:func:`salrl.kernels.core.greedy_action`'s rule)."""
    if q0 > q1:
        return 0
    if q1 > q0:
        return 1
    return uniform_int(rng.random(), 2)


class LinearReward(NamedTuple):
    """The reward :func:`learn` learns: ``Σ_k ψ_k(s) sa[k, a] + (crash if left else next_cell[cell(s')])``."""

    sa: np.ndarray
    """(n_basis, 2) the weights W of R(s, a) = wᵀφ(s, a) = Σ_k ψ_k(s) W[k, a]."""
    next_cell: np.ndarray
    """(n_cells,) reward for arriving in a cell without leaving the range (the handcrafted −|Z_target − Z|)."""
    crash: float


class ExecPolicy(NamedTuple):
    """A policy for :func:`execute`; the arrays a mode does not use may be empty."""

    mode: int
    cdf: np.ndarray
    """MODE_TABLE: (n_cells, 2) cumulative action probabilities per cell."""
    deterministic: bool
    thetas: np.ndarray
    """MODE_VOTE: (J, n_basis, 2) the members' weights; member j acts greedily on B_j[cell] + Σ ψ_k θ_j[k]."""
    biases: np.ndarray
    """MODE_VOTE: (J, n_cells, 2) per-cell action values added to member j's (a cell table as a member)."""
    weights: np.ndarray
    """MODE_VOTE: (J,) p_j of eq. 4."""
    pd: np.ndarray
    """MODE_PD: (k_P, k_D, z_target, threshold, tie_action) of eq. 7."""
    mlp: np.ndarray
    """MODE_MLP: every layer's weights W_l (out × in, row-major) then its biases b_l, layer after layer."""
    mlp_layers: np.ndarray
    """MODE_MLP: (L, 3) int64 rows (inputs, outputs, activation) of x ↦ act(W_l x + b_l); the first layer reads
    (z, ż), the last has two outputs, the action values (DQN's Q, PPO's logits)."""


class LinearRollouts(NamedTuple):
    """The kernels' outputs, filled in place. Record arrays with no rows are not filled."""

    counts: np.ndarray
    """(n_basis, 2) Σ_τ Σ_t γ^t ψ_k(s_t) [a_t = a]: n·μ of eq. 1 for φ = ψ ⊗ e_a."""
    tracking: np.ndarray
    """(n,) M_τ of eq. 10 in bins: Σ_t |Z_target − Z_t|."""
    tracking_m: np.ndarray
    """(n,) the same in metres: Σ_t |z_target − z_t|, z_target the target bin's centre."""
    crossings: np.ndarray
    returns: np.ndarray
    states: np.ndarray
    """(n or 0, horizon) the cell of s_t."""
    actions: np.ndarray
    rewards: np.ndarray
    observations: np.ndarray
    """(n or 0, horizon, 2) the continuous (z_t, ż_t)."""
    final_states: np.ndarray
    final_observations: np.ndarray
    """(n or 0, 2) (z, ż) after the last step."""


@njit(cache=True, nogil=True)
def _vote_action(policy, cell, idx, val, n, member_actions, rng):
    """Eq. 4: the p-weighted vote of the members' greedy actions; ties (to 1e-12) go to the newest voter with
    p_j > 0 that chose a tied action, as :func:`salrl.al.projection.vote`."""
    thetas, biases, weights = policy.thetas, policy.biases, policy.weights
    n_members = thetas.shape[0]
    if n_members == 1:
        q0 = _member_value(thetas, biases, 0, cell, idx, val, n, 0)
        return _greedy(q0, _member_value(thetas, biases, 0, cell, idx, val, n, 1), rng)
    vote0 = 0.0
    vote1 = 0.0
    for j in range(n_members):
        if weights[j] > 0.0:
            b = _greedy(
                _member_value(thetas, biases, j, cell, idx, val, n, 0),
                _member_value(thetas, biases, j, cell, idx, val, n, 1),
                rng,
            )
            member_actions[j] = b
            if b == 0:
                vote0 += weights[j]
            else:
                vote1 += weights[j]
    best = max(vote0, vote1)
    tol = best - 1e-12 * max(1.0, best)
    tied0, tied1 = vote0 >= tol, vote1 >= tol
    if not (tied0 and tied1):
        return 0 if tied0 else 1
    for j in range(n_members - 1, -1, -1):
        if weights[j] > 0.0:
            return member_actions[j]
    return 0


@njit(cache=True, nogil=True)
def _mlp_pair(weights, layers, z, v):
    """The MLP's two outputs at (z, ż) (``ExecPolicy.mlp``, ``ExecPolicy.mlp_layers``)."""
    width = 2
    for layer in range(layers.shape[0]):
        width = max(width, layers[layer, 1])
    x = np.empty(width)
    y = np.empty(width)
    x[0] = z
    x[1] = v
    offset = 0
    for layer in range(layers.shape[0]):
        n_in, n_out, activation = layers[layer, 0], layers[layer, 1], layers[layer, 2]
        for o in range(n_out):
            total = weights[offset + n_in * n_out + o]
            row = offset + o * n_in
            for i in range(n_in):
                total += weights[row + i] * x[i]
            if activation == ACT_RELU:
                total = max(total, 0.0)
            elif activation == ACT_TANH:
                total = math.tanh(total)
            y[o] = total
        offset += n_in * n_out + n_out
        x, y = y, x
    return x[0], x[1]


@njit(cache=True, nogil=True)
def mlp_values(weights, layers, observations):
    """The MLP's two outputs at every state of ``observations`` ((n, 2) → (n, 2))."""
    out = np.empty((observations.shape[0], 2))
    for i in range(observations.shape[0]):
        out[i, 0], out[i, 1] = _mlp_pair(weights, layers, observations[i, 0], observations[i, 1])
    return out


@njit(cache=True, nogil=True)
def _pd_action(pd, z, v):
    """Eq. 7 on the continuous state: action 1 iff k_P (z_target − z) − k_D ż exceeds the threshold."""
    target = pd[0] * (pd[2] - z) + pd[1] * (0.0 - v)
    if target == pd[3]:
        return int(pd[4])
    return 1 if target > pd[3] else 0


@njit(cache=True, nogil=True)
def _rollouts(  # noqa: C901  (one loop, inlined)
    p, fp, tiles, learning, starts, horizon, gamma, theta, epsilon, schedule, steps, reward, policy, rng, out
):
    """The loop behind :func:`learn` (``learning``) and :func:`execute`. ``tiles`` and ``learning`` are constants
    of each compiled copy, so the tile-coding learner carries neither the dense-feature branch nor the policies'."""
    n_cells = int(p[N_Z]) * int(p[N_V])
    z_min, z_max, v_min, v_max, dt = p[Z_MIN], p[Z_MAX], p[V_MIN], p[V_MAX], p[DT]
    scale_z, scale_v, n_z, n_v = p[SCALE_Z], p[SCALE_V], int(p[N_Z]), int(p[N_V])
    acc0, acc1, slope0, slope1 = p[ACC0], p[ACC1], p[SLOPE0], p[SLOPE1]
    target_z, crash_reward = int(p[TARGET_Z]), p[CRASH_REWARD]
    target_z_m = z_min + (target_z + 0.5) * (z_max - z_min) / n_z
    max_active = int(fp[F_MAX_ACTIVE])
    tilings = _unpack_tiles(fp)
    t_z0, t_v0, t_sz, t_sv = fp[T_Z_MIN], fp[T_V_MIN], fp[T_SCALE_Z], fp[T_SCALE_V]
    idx = np.empty(max_active, dtype=np.uint64)
    val = np.empty(max_active)
    idx1 = np.empty(max_active, dtype=np.uint64)
    val1 = np.empty(max_active)
    # θ, W and the counts as flat views, entry (k, a) at 2k + a: a constant stride, where the row length of a 2-d
    # index is a run-time number to multiply by.
    theta_w, sa_w, counts_w = theta.reshape(-1), reward.sa.reshape(-1), out.counts.reshape(-1)
    z_next, v_next, left_next = np.empty(2), np.empty(2), np.empty(2, dtype=np.bool_)
    member_actions = np.zeros(max(policy.thetas.shape[0], 1), dtype=np.int64)
    z_bin_of = np.empty(n_cells, dtype=np.int64)  # a table, not an integer division per step
    for cell in range(n_cells):
        z_bin_of[cell] = cell // n_v
    record = out.states.shape[0] > 0
    # With 2^k tiles per state, dividing by ‖ψ‖² is multiplying by its reciprocal 2^−k, exactly (both round the same
    # real number) and without a division's latency on the chain from one step's update to the next's.
    exact_inverse = (max_active & (max_active - 1)) == 0
    inv_norm2 = 1.0 / max_active
    for i in range(starts.shape[0]):
        s = starts[i]
        z, v = place_in_state(p, s, rng)
        if tiles:
            _tiles((z - t_z0) * t_sz, (v - t_v0) * t_sv, tilings, idx)
            val[:] = 1.0
            n, norm2 = max_active, float(max_active)
        else:
            n, norm2 = active_features(fp, z, v, idx, val)
        q0 = q1 = 0.0
        if learning:
            q0, q1 = _dot2(theta, idx, val, n, tiles)
        discount = 1.0
        tracking = 0
        tracking_m = 0.0
        crossings = 0
        total = 0.0
        for t in range(horizon):
            # The next state under either action, integrated before the action is chosen: the choice is a branch
            # the processor mispredicts about every other step (the greedy action changes that often), and what
            # follows a misprediction then need not wait for the integration too. The same arithmetic, the same
            # floats.
            z_next[0], v_next[0], left_next[0] = _integrate(acc0, slope0, dt, z_min, z_max, v_min, v_max, z, v)
            z_next[1], v_next[1], left_next[1] = _integrate(acc1, slope1, dt, z_min, z_max, v_min, v_max, z, v)
            if explores(epsilon, rng):
                a = uniform_int(rng.random(), 2)
            elif learning:
                a = _greedy(q0, q1, rng)
            elif policy.mode == MODE_TABLE:
                a = policy_action(policy.cdf, policy.deterministic, s, rng)
            elif policy.mode == MODE_VOTE:
                a = _vote_action(policy, s, idx, val, n, member_actions, rng)
            elif policy.mode == MODE_MLP:
                m0, m1 = _mlp_pair(policy.mlp, policy.mlp_layers, z, v)
                a = _greedy(m0, m1, rng)
            else:
                a = _pd_action(policy.pd, z, v)
            tracking += abs(target_z - z_bin_of[s])
            tracking_m += abs(target_z_m - z)
            if record:
                out.observations[i, t, 0] = z
                out.observations[i, t, 1] = v
            left = left_next[a]
            if left:
                crossings += 1
                s1 = uniform_int(rng.random(), n_cells)
                z, v = place_in_state(p, s1, rng)
                env_reward = crash_reward
            else:
                z, v = z_next[a], v_next[a]
                s1 = _observe(z_min, scale_z, n_z, v_min, scale_v, n_v, z, v)
                env_reward = -float(abs(target_z - z_bin_of[s1]))
            total += env_reward
            if record:
                out.states[i, t] = s
                out.actions[i, t] = a
                out.rewards[i, t] = env_reward
            if tiles:
                # One pass over the tilings: the counts and R(s, a) = Σ_k W[k, a] at s's tiles, s''s tiles and
                # Q(s', ·) before the update. Each sum starts from −0.0, which adds to any w as w itself: a sum is
                # its first term, signed zero included, as in _dot. The pass only reads θ and W and writes one
                # count per tiling, so interleaving the tilings' work changes no number.
                x, y = (z - t_z0) * t_sz, (v - t_v0) * t_sv
                r_sa = next0 = next1 = -0.0
                ua = np.uint64(a)
                for j in range(n):
                    k = idx[j]
                    counts_w[k + k + ua] += discount
                    k1 = _tile(tilings[j], x, y)
                    idx1[j] = k1
                    if learning:
                        r_sa += sa_w[k + k + ua]
                        next0 += theta_w[k1 + k1]
                        next1 += theta_w[k1 + k1 + ONE]
                if learning:
                    r = r_sa + (reward.crash if left else reward.next_cell[s1])
                    steps += 1
                    alpha = eq8_step_size(steps, schedule)
                    target = r + gamma * max(next0, next1)
                    delta = alpha * (target - (q1 if a == 1 else q0))
                    step = delta * inv_norm2 if exact_inverse else delta / norm2
                    for j in range(n):
                        theta_w[idx[j] + idx[j] + ua] += step
                # Copied, not swapped: rebinding array variables costs reference-count updates on every step. The
                # tiles s' shares with s are counted on the way, in a loop the compiler vectorises.
                shared = 0
                for j in range(n):
                    shared += idx[j] == idx1[j]
                    idx[j] = idx1[j]
                if learning:
                    # Q(s', ·) for the next step: the update moved Q(s', a) by step·ψ(s)ᵀψ(s'), ψ(s)ᵀψ(s') the
                    # number of shared tiles (a float sum of ones is that count exactly).
                    if shared != 0:
                        if a == 1:
                            next1 += step * float(shared)
                        else:
                            next0 += step * float(shared)
                    q0, q1 = next0, next1
            else:
                for k in range(n):
                    out.counts[idx[k], a] += discount * val[k]
                n1, norm2_1 = active_features(fp, z, v, idx1, val1)
                if learning:
                    r = _dot(reward.sa, idx, val, n, a) + (reward.crash if left else reward.next_cell[s1])
                    steps += 1
                    alpha = eq8_step_size(steps, schedule)
                    next0, next1 = _dot2(theta, idx1, val1, n1, tiles)
                    target = r + gamma * max(next0, next1)
                    step = alpha * (target - (q1 if a == 1 else q0)) / norm2
                    overlap = 0.0
                    for k in range(n):
                        theta[idx[k], a] += step * val[k]
                        # Feature k of s and of s' are the same RBF: they share a weight when their indices agree.
                        if idx[k] == idx1[k]:
                            overlap += val[k] * val1[k]
                    # Q(s', ·) for the next step: the update moved Q(s', a) by step·ψ(s)ᵀψ(s') and nothing else.
                    if overlap != 0.0:
                        if a == 1:
                            next1 += step * overlap
                        else:
                            next0 += step * overlap
                    q0, q1 = next0, next1
                n, norm2 = n1, norm2_1
                for k in range(n):
                    idx[k] = idx1[k]
                    val[k] = val1[k]
            discount *= gamma
            s = s1
        out.tracking[i] = tracking
        out.tracking_m[i] = tracking_m
        out.crossings[i] = crossings
        out.returns[i] = total
        if record:
            out.final_states[i] = s
            out.final_observations[i, 0] = z
            out.final_observations[i, 1] = v
    return steps


def no_policy() -> ExecPolicy:
    """The placeholder policy of a learning call."""
    return ExecPolicy(
        MODE_TABLE, np.zeros((0, 2)), True, np.zeros((0, 0, 2)), np.zeros((0, 0, 2)), np.zeros(0), np.zeros(5),
        np.zeros(0), np.zeros((0, 3), dtype=np.int64),
    )  # fmt: skip


@njit(cache=True, nogil=True)
def learn(p, fp, starts, horizon, gamma, theta, epsilon, schedule, steps, reward, policy, rng, out):
    """Semi-gradient ε-greedy Q-learning along one trajectory per start cell, updating ``theta`` in place.
    ``theta``, ``reward.sa`` and ``out.counts`` are C-contiguous (the loop reads them as flat arrays).

    It bootstraps through resets and the horizon cut, as the tabular kernel (SEED-NOTES 5, 9). ``steps`` is the
    learner's step count before the call (the t of eq. 8); the new count is returned. ``policy`` is unused
    (:func:`no_policy`), passed so that both entry points compile one loop.
    """
    if fp[F_KIND] == KIND_TILES:
        return _rollouts(
            p, fp, True, True, starts, horizon, gamma, theta, epsilon, schedule, steps, reward, policy, rng, out
        )
    return _rollouts(
        p, fp, False, True, starts, horizon, gamma, theta, epsilon, schedule, steps, reward, policy, rng, out
    )


@njit(cache=True, nogil=True)
def execute(p, fp, starts, horizon, gamma, policy, epsilon, rng, out):
    """Execute ``policy`` from every start cell, with probability ``epsilon`` of a uniformly random action.
    ``out.counts`` is C-contiguous (the loop reads it as a flat array)."""
    no_theta = np.zeros((0, 2))
    unused = Schedule(np.zeros(0), 0.0, 1.0, 0.0)
    tiles = fp[F_KIND] == KIND_TILES
    _rollouts(
        p,
        fp,
        tiles,
        False,
        starts,
        horizon,
        gamma,
        no_theta,
        epsilon,
        unused,
        0,
        LinearReward(no_theta, np.zeros(0), 0.0),
        policy,
        rng,
        out,
    )


@njit(cache=True, nogil=True)
def feature_matrix(fp, z, v):
    """ψ(z_i, ż_i) for arrays of states: (n, n_basis), dense."""
    n_basis, max_active = int(fp[F_N_BASIS]), int(fp[F_MAX_ACTIVE])
    out = np.zeros((z.shape[0], n_basis))
    idx = np.empty(max_active, dtype=np.int64)
    val = np.empty(max_active)
    for i in range(z.shape[0]):
        n, _ = active_features(fp, z[i], v[i], idx, val)
        for k in range(n):
            out[i, idx[k]] += val[k]
    return out


@njit(cache=True, nogil=True)
def observation_counts(fp, observations, actions, lengths, gamma, n_actions):
    """Σ_τ Σ_t γ^t ψ(s_t) [a_t = a] of recorded trajectories (``observations``: (n, horizon, 2))."""
    n_basis, max_active = int(fp[F_N_BASIS]), int(fp[F_MAX_ACTIVE])
    counts = np.zeros((n_basis, n_actions))
    idx = np.empty(max_active, dtype=np.int64)
    val = np.empty(max_active)
    for i in range(observations.shape[0]):
        discount = 1.0
        for t in range(lengths[i]):
            n, _ = active_features(fp, observations[i, t, 0], observations[i, t, 1], idx, val)
            a = actions[i, t]
            for k in range(n):
                counts[idx[k], a] += discount * val[k]
            discount *= gamma
    return counts

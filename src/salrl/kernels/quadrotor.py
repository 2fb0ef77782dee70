"""Compiled (numba) kernels for the quadrotor: one step function and one batched rollout loop.

Everything here is small and pure: arrays and a ``numpy.random.Generator`` in, arrays out. The
parameter vector ``p`` comes from :meth:`salrl.envs.quadrotor.QuadrotorConfig.kernel_params`, the
only place the physics is defined. The Gymnasium environment calls :func:`integrate`,
:func:`observe` and :func:`place_in_state` directly, and :func:`rollouts` draws its random numbers
with the same Generator calls in the same order, so a seeded env and a seeded kernel produce
identical trajectories.

:func:`rollouts` serves every use with one code path (issue: tabular learning core):

* ``MODE_LEARN_HANDCRAFTED``: ε-greedy Q-learning on the RL baseline's reward (Section V.C);
* ``MODE_LEARN_TABLE``: ε-greedy Q-learning on a reward table R(s, a) = w·φ(s, a) (Algorithm 1/2);
* ``MODE_EXECUTE_TABLE``: execute a deterministic action table, with probability ε of a uniformly
  random action (the seed's "stochastic policy execution", Section IV.B);
* ``MODE_EXECUTE_STOCHASTIC``: execute a distribution per state (given as a cumulative table).

For every trajectory it accumulates the discounted visit counts Σ_t γ^t [s_t = s, a_t = a] into one
state-action table (from which any linear feature expectation, eq. 1, follows), its tracking
error M_τ (eq. 10), its boundary crossings and, on request, its full record.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from salrl.envs.quadrotor import (
    P_ACC0,
    P_CRASH_REWARD,
    P_DT,
    P_NV,
    P_NZ,
    P_SCALE_V,
    P_SCALE_Z,
    P_SLOPE0,
    P_START_RANDOM,
    P_TARGET_Z,
    P_V_MAX,
    P_V_MIN,
    P_Z_MAX,
    P_Z_MIN,
)

MODE_LEARN_HANDCRAFTED = 0
MODE_LEARN_TABLE = 1
MODE_EXECUTE_TABLE = 2
MODE_EXECUTE_STOCHASTIC = 3


@njit(cache=True, nogil=True)
def _observe(z_min, scale_z, n_z, v_min, scale_v, n_v, z, v):
    zb = min(max(int(math.floor((z - z_min) * scale_z)), 0), n_z - 1)
    vb = min(max(int(math.floor((v - v_min) * scale_v)), 0), n_v - 1)
    return zb * n_v + vb


@njit(cache=True, nogil=True)
def observe(p, z, v):
    """Discrete observation Z·n_v + Ż of the continuous state (z, ż)."""
    return _observe(p[P_Z_MIN], p[P_SCALE_Z], int(p[P_NZ]), p[P_V_MIN], p[P_SCALE_V], int(p[P_NV]), z, v)


@njit(cache=True, nogil=True)
def uniform_int(rng, n):
    """A uniform integer in [0, n) from one ``rng.random()`` draw.

    Numba's ``Generator.integers`` costs ~70 ns a call, ten times ``random()``; with n ≤ a few
    hundred the bias of the floor is below 1e-13. The Gymnasium environment uses this too.
    """
    return min(int(rng.random() * n), n - 1)


@njit(cache=True, nogil=True)
def place_in_state(p, state, rng):
    """Continuous (z, ż) for a trajectory that starts (or is reset) in discrete ``state``.

    The bin centre by default; a uniform point inside the bin when ``start == "random"``
    (SEED-NOTES item 4). Draws two uniforms from ``rng`` only in the random case.
    """
    nv = int(p[P_NV])
    zb = state // nv
    vb = state - zb * nv
    wz = (p[P_Z_MAX] - p[P_Z_MIN]) / p[P_NZ]
    wv = (p[P_V_MAX] - p[P_V_MIN]) / p[P_NV]
    if p[P_START_RANDOM] != 0.0:
        uz = rng.random()
        uv = rng.random()
    else:
        uz = 0.5
        uv = 0.5
    return p[P_Z_MIN] + (zb + uz) * wz, p[P_V_MIN] + (vb + uv) * wv


@njit(cache=True, nogil=True)
def _integrate(acc_const, acc_slope, dt, z_min, z_max, v_min, v_max, z, v):
    acc = acc_const + acc_slope * v
    v1 = min(max(v + acc * dt, v_min), v_max)
    z1 = z + 0.5 * (v + v1) * dt
    return z1, v1, (z1 < z_min or z1 > z_max)


@njit(cache=True, nogil=True)
def integrate(p, z, v, action):
    """One step of eq. 5 (SEED-NOTES item 3): returns (z', ż', left_range).

    The acceleration is taken at the start of the step, ż is clipped to the speed range and z
    follows the trapezoid rule.
    """
    return _integrate(p[P_ACC0 + action], p[P_SLOPE0 + action], p[P_DT], p[P_Z_MIN], p[P_Z_MAX],
                      p[P_V_MIN], p[P_V_MAX], z, v)


@njit(cache=True, nogil=True)
def greedy_action(q, s, rng):
    """argmax_a Q(s, a) with ties broken uniformly at random (SEED-NOTES item 9)."""
    n_actions = q.shape[1]
    if n_actions == 2:  # the quadrotor's case, written out: it is most of the loop's time
        q0 = q[s, 0]
        q1 = q[s, 1]
        if q0 > q1:
            return 0
        if q1 > q0:
            return 1
        return uniform_int(rng, 2)
    best = q[s, 0]
    n_best = 1
    for a in range(1, n_actions):
        value = q[s, a]
        if value > best:
            best = value
            n_best = 1
        elif value == best:
            n_best += 1
    if n_best == 1:
        for a in range(n_actions):
            if q[s, a] == best:
                return a
    pick = uniform_int(rng, n_best)
    for a in range(n_actions):
        if q[s, a] == best:
            if pick == 0:
                return a
            pick -= 1
    return 0  # unreachable


@njit(cache=True, nogil=True)
def sample_action(cdf, s, rng):
    """An action drawn from the cumulative distribution ``cdf[s]`` (inverse CDF, one uniform)."""
    u = rng.random()
    last = cdf.shape[1] - 1
    for b in range(last):
        if u < cdf[s, b]:
            return b
    return last


@njit(cache=True, nogil=True)
def max_value(q, s):
    """max_a Q(s, a)."""
    if q.shape[1] == 2:
        return max(q[s, 0], q[s, 1])
    best = q[s, 0]
    for b in range(1, q.shape[1]):
        best = max(best, q[s, b])
    return best


@njit(cache=True, nogil=True)
def rollouts(
    p,
    start_states,
    horizon,
    mode,
    q,
    reward_table,
    policy_table,
    policy_cdf,
    epsilon,
    gamma,
    alpha_table,
    step_count,
    rng,
    counts,
    measure_out,
    crossings_out,
    states_out,
    actions_out,
    rewards_out,
):
    """Run ``len(start_states)`` trajectories of ``horizon`` steps; see the module docstring.

    In the learning modes ``q`` is updated in place (bootstrapping through resets and through the
    horizon cut, SEED-NOTES items 5 and 9); ``step_count`` is the learner's step count before the
    call and the new count is returned. The learning rate of step t is ``alpha_table[t − 1]``
    (eq. 8 tabulated by :func:`salrl.rl.qlearning.alpha_schedule` until it reaches its floor),
    and the table's last entry after its end. ``counts`` (n_states × n_actions)
    receives Σ_τ Σ_t γ^t [s_t, a_t]. ``states_out``/``actions_out``/``rewards_out`` are filled when
    they have a row per trajectory and ignored when they have zero rows. ``rewards_out`` holds the
    environment's handcrafted reward of each step.
    """
    n_actions = q.shape[1]
    # The physics as locals: the compiler cannot keep p's entries in registers across the stores
    # to q and counts (they might alias), and this loop runs a quarter of a billion times.
    z_min, z_max, v_min, v_max, dt = p[P_Z_MIN], p[P_Z_MAX], p[P_V_MIN], p[P_V_MAX], p[P_DT]
    scale_z, scale_v, nz = p[P_SCALE_Z], p[P_SCALE_V], int(p[P_NZ])
    acc0, acc1, slope0, slope1 = p[P_ACC0], p[P_ACC0 + 1], p[P_SLOPE0], p[P_SLOPE0 + 1]
    nv = int(p[P_NV])
    target_z = int(p[P_TARGET_Z])
    crash_reward = p[P_CRASH_REWARD]
    n_states = counts.shape[0]
    n_alpha = alpha_table.shape[0]
    z_bin_of = np.empty(n_states, dtype=np.int64)
    for st in range(n_states):
        z_bin_of[st] = st // nv
    record = states_out.shape[0] > 0
    record_rewards = rewards_out.shape[0] > 0
    learning = mode == MODE_LEARN_HANDCRAFTED or mode == MODE_LEARN_TABLE
    t_global = step_count
    for i in range(start_states.shape[0]):
        s = start_states[i]
        z, v = place_in_state(p, s, rng)
        discount = 1.0
        measure = 0
        crossings = 0
        for t in range(horizon):
            # --- choose the action
            if epsilon > 0.0 and rng.random() < epsilon:
                a = uniform_int(rng, n_actions)
            elif learning:
                a = greedy_action(q, s, rng)
            elif mode == MODE_EXECUTE_TABLE:
                a = policy_table[s]
            else:
                a = sample_action(policy_cdf, s, rng)
            # --- record (s_t, a_t)
            counts[s, a] += discount
            discount *= gamma
            measure += abs(target_z - z_bin_of[s])
            if record:
                states_out[i, t] = s
                actions_out[i, t] = a
            # --- environment step
            acc_const = acc1 if a == 1 else acc0
            acc_slope = slope1 if a == 1 else slope0
            z1, v1, left = _integrate(acc_const, acc_slope, dt, z_min, z_max, v_min, v_max, z, v)
            if left:
                crossings += 1
                s1 = uniform_int(rng, n_states)
                z, v = place_in_state(p, s1, rng)
                env_reward = crash_reward
            else:
                z = z1
                v = v1
                s1 = _observe(z_min, scale_z, nz, v_min, scale_v, nv, z, v)
                env_reward = -float(abs(target_z - z_bin_of[s1]))
            if record_rewards:
                rewards_out[i, t] = env_reward
            # --- Q-learning update (eq. 8), bootstrapping through resets and the horizon cut
            if learning:
                t_global += 1
                if mode == MODE_LEARN_HANDCRAFTED:
                    r = env_reward
                else:
                    r = reward_table[s, a]
                best_next = max_value(q, s1)
                alpha = alpha_table[min(t_global, n_alpha) - 1]
                q[s, a] += alpha * (r + gamma * best_next - q[s, a])
            s = s1
        measure_out[i] = measure
        crossings_out[i] = crossings
    return t_global


@njit(cache=True, nogil=True)
def simulate_actions(p, start_state, actions, rng, states_out, z_out, v_out, left_out):
    """Replay a fixed action sequence from ``start_state`` (for tests and time-trace figures).

    Makes exactly the Generator calls of :func:`rollouts` and of the Gymnasium environment, so the
    three agree bit for bit. ``states_out[t]``, ``z_out[t]``, ``v_out[t]`` hold the state before
    action ``t``; index ``len(actions)`` holds the final state.
    """
    n_states = int(p[P_NZ]) * int(p[P_NV])
    z, v = place_in_state(p, start_state, rng)
    s = start_state
    for t in range(actions.shape[0]):
        states_out[t] = s
        z_out[t] = z
        v_out[t] = v
        z1, v1, left = integrate(p, z, v, actions[t])
        left_out[t] = left
        if left:
            s = uniform_int(rng, n_states)
            z, v = place_in_state(p, s, rng)
        else:
            z = z1
            v = v1
            s = observe(p, z, v)
    n = actions.shape[0]
    states_out[n] = s
    z_out[n] = z
    v_out[n] = v

"""The one tabular Q-learning core, shared by every compiled rollout loop (Section V.C, eq. 8).

Each piece is a small numba function compiled with ``inline="always"``, so a kernel that calls it pays
no call overhead and passes no reference-counted object per step (passing the Generator or an array to
a non-inlined helper costs reference-count updates on every call, which tripled the loop's time):

* :func:`uniform_int`: a uniform integer from one ``rng.random()`` draw; every path draws integers so.
* :func:`eq8_step_size`: α_t of eq. 8, read from the tabulated schedule, the floor or the formula past its end.
* :func:`greedy_action`: argmax_a Q(s, a) with ties broken uniformly at random, with one draw and only
  when there is a tie (SEED-NOTES 9); :func:`greedy_policy` applies it to every state (π_i of a Q-table).
  It is :func:`unique_greedy_action` (the argmax, or the size of the tie) then :func:`tied_action`; a hot
  loop calls those two itself and draws the tie-break between them.
* :func:`explores`: whether a step takes a uniformly random action (probability ε), in learning and in
  stochastic policy execution alike.
* :func:`q_update`: Q(s, a) += α (r + γ max_a' Q(s', a') − Q(s, a)), without the bootstrap term on a
  terminal step.
* :func:`policy_action`: the action of a policy given by cumulative probabilities (deterministic
  policies draw nothing).

A loop picks its action as ``uniform_int(rng.random(), n) if explores(ε, rng) else greedy_action(...)``
(or ``policy_action``): the one ε test shared by learning and execution keeps the loop's branches few.

Inlining does not make an argument free: numba reference-counts an array or Generator passed to an inlined
helper (two atomic operations each way) wherever its last use falls in another branch, and in the quadrotor
loop that was a third of the time per step. So the helpers a loop calls on every step take no Generator
(the loop draws for them), the two-action ones (:func:`unique_greedy_of_two`, :func:`policy_action_of_two`)
take scalars only, and those that read an array (:func:`unique_greedy_action`, :func:`tied_action`,
:func:`policy_action_given`) are ordinary compiled functions, which LLVM inlines without the counting.

The Python engines call the same functions through ``.py_func``; the pure-Python reference
(:mod:`salrl.envs.quadrotor.reference`) deliberately keeps its own code, so that it can catch a bug here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "Schedule",
    "eq8_step_size",
    "eq8_table",
    "explores",
    "greedy_action",
    "greedy_policy",
    "policy_action",
    "policy_action_given",
    "policy_action_of_two",
    "tied_action",
    "unique_greedy_action",
    "unique_greedy_of_two",
    "q_update",
    "uniform_int",
]


class Schedule(NamedTuple):
    """Eq. 8, α_t = max(α_min, α0 · decay^(t−1)), as the kernels read it."""

    table: np.ndarray
    """α_1, α_2, … until the floor (:func:`salrl.rl.qlearning.alpha_schedule`)."""
    alpha0: float
    decay: float
    alpha_min: float


@njit(cache=True, nogil=True, inline="always")
def uniform_int(u, n):
    """A uniform integer in [0, n) from one uniform draw ``u = rng.random()``.

    Numba's ``Generator.integers`` costs ~70 ns a call, ten times ``random()``; with n ≤ a few hundred
    the bias of the floor is below 1e-13.
    """
    return min(int(u * n), n - 1)


@njit(cache=True, nogil=True)
def eq8_table(alpha0, decay, alpha_min, n):
    """max(α_min, α0·decay^k) for k = 0..n−1: eq. 8's α_t for t = 1..n, each power the C library's ``pow``.

    The scalar ``pow`` of compiled code, the one :func:`eq8_step_size` evaluates past the table, and never
    numpy's vectorised power: numpy dispatches that by CPU (an AVX-512 machine takes its own approximation,
    which differs in the last bit), and the learners' results must not depend on the machine.
    """
    table = np.empty(n)
    for k in range(n):
        table[k] = max(alpha_min, alpha0 * decay ** float(k))  # a float exponent: pow, not repeated products
    return table


@njit(cache=True, nogil=True, inline="always")
def eq8_step_size(t, schedule):
    """Eq. 8's α_t for the learner's step t ≥ 1: the table while it lasts (exact, no ``pow`` per step),
    then the formula itself.

    A table that ends on the floor (:func:`salrl.rl.qlearning.alpha_schedule` runs at least one full
    decay step past the crossing) gives α_min for every later t without a ``pow``: α0·decay^(t−1) only
    falls further below α_min, by far more than ``pow``'s rounding. A long learner (the RL baseline's
    ≈ 5 M steps) spends most of its steps there, and a ``pow`` per step was the loop's largest cost.
    """
    n = schedule.table.shape[0]
    if t <= n:
        return schedule.table[t - 1]
    if schedule.decay < 1.0 and n > 0 and schedule.table[n - 1] == schedule.alpha_min:
        return schedule.alpha_min
    return max(schedule.alpha_min, schedule.alpha0 * schedule.decay ** (t - 1))


@njit(cache=True, nogil=True, inline="always")
def unique_greedy_of_two(q0, q1):
    """:func:`unique_greedy_action` of a two-action state from its two values: 0 or 1, or −2 on a tie.

    Scalars only: an array passed to an inlined helper is reference-counted on every call (two atomic
    operations), which cost the quadrotor loop a third of its time.
    """
    if q0 > q1:
        return 0
    if q1 > q0:
        return 1
    return -2


@njit(cache=True, nogil=True)
def unique_greedy_action(q, s):
    """argmax_a Q(s, a) when one action attains it, else −k for a tie among k actions (then
    :func:`tied_action` picks one with a draw). Takes no Generator: a compiled loop draws the tie-break
    itself, so that the inlined helper holds no reference it must count on every step."""
    n_actions = q.shape[1]
    if n_actions == 2:  # the quadrotor's two actions: a branch-light path (the general loop costs ~25 %)
        return unique_greedy_of_two(q[s, 0], q[s, 1])
    best = q[s, 0]
    first = 0
    n_best = 1
    for b in range(1, n_actions):
        if q[s, b] > best:
            best = q[s, b]
            first = b
            n_best = 1
        elif q[s, b] == best:
            n_best += 1
    return first if n_best == 1 else -n_best


@njit(cache=True, nogil=True)
def tied_action(q, s, pick):
    """The ``pick``-th (from 0) of the actions attaining max_a Q(s, a)."""
    best = q[s, 0]
    for b in range(1, q.shape[1]):
        best = max(best, q[s, b])
    for b in range(q.shape[1]):
        if q[s, b] == best:
            if pick == 0:
                return b
            pick -= 1
    return q.shape[1] - 1  # unreachable: pick < the number of tied actions


@njit(cache=True, nogil=True, inline="always")
def greedy_action(q, s, rng):
    """argmax_a Q(s, a); ties broken uniformly at random with one draw, made only when there is a tie."""
    a = unique_greedy_action(q, s)
    if a >= 0:
        return a
    return tied_action(q, s, uniform_int(rng.random(), -a))


@njit(cache=True, nogil=True, inline="always")
def explores(epsilon, rng):
    """Whether this step takes a uniformly random action: with probability ε, in ε-greedy learning (SEED-NOTES
    9) and in stochastic policy execution (Section IV.B) alike. Draws nothing when ε = 0."""
    return epsilon > 0.0 and rng.random() < epsilon


@njit(cache=True, nogil=True, inline="always")
def q_update(q, s, a, r, s1, bootstrap, gamma, alpha):
    """One Q-learning step. ``bootstrap`` is False on a terminal step only: a time limit and the
    quadrotor's reset on leaving the range are not terminal (SEED-NOTES 5, 9)."""
    target = r
    if bootstrap:
        if q.shape[1] == 2:
            best = max(q[s1, 0], q[s1, 1])
        else:
            best = q[s1, 0]
            for b in range(1, q.shape[1]):
                best = max(best, q[s1, b])
        target += gamma * best
    q[s, a] += alpha * (target - q[s, a])


@njit(cache=True, nogil=True)
def policy_action_given(cdf, deterministic, s, u):
    """:func:`policy_action` with its draw ``u`` made by the caller, and only for a stochastic policy (pass
    any ``u`` for a deterministic one, whose action is read off its one-hot row)."""
    n_actions = cdf.shape[1]
    if deterministic:
        for b in range(n_actions):
            if cdf[s, b] > 0.5:
                return b
        return n_actions - 1
    for b in range(n_actions - 1):
        if u < cdf[s, b]:
            return b
    return n_actions - 1


@njit(cache=True, nogil=True, inline="always")
def policy_action(cdf, deterministic, s, rng):
    """The action of a policy with cumulative probabilities ``cdf[s]``: a deterministic policy's is read
    off its one-hot row and draws nothing; a stochastic one draws one uniform."""
    return policy_action_given(cdf, deterministic, s, 0.0 if deterministic else rng.random())


@njit(cache=True, nogil=True, inline="always")
def policy_action_of_two(cdf0, deterministic, u):
    """:func:`policy_action` of a two-action state from P(a = 0) = ``cdf0`` and the draw ``u``, which a
    deterministic policy does not make (pass any ``u``: the loop draws only when ``deterministic`` is
    False). Scalars only, for the reason given at :func:`unique_greedy_of_two`."""
    if deterministic:
        return 0 if cdf0 > 0.5 else 1
    return 0 if u < cdf0 else 1


@njit(cache=True, nogil=True)
def greedy_policy(q, rng):
    """The greedy action of every state, ties broken at random by :func:`greedy_action` (one draw per tied state)."""
    actions = np.empty(q.shape[0], dtype=np.int64)
    for s in range(q.shape[0]):
        actions[s] = greedy_action(q, s, rng)
    return actions

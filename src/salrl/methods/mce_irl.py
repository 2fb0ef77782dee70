"""Maximum (causal) entropy IRL: Ziebart et al. 2008 (MaxEnt IRL), Ziebart, Bagnell & Dey 2010 (MCE IRL).

The reward is linear in the task's features, R_θ(s, a) = θᵀφ(s, a). Among all policies whose discounted
feature expectations match the demonstration's, MCE IRL picks the one of maximum discounted causal entropy;
its Lagrange dual is the convex function of θ

    g(θ) = Σ_s ρ_0(s) V_0^θ(s) − θᵀμ_D,                                                      (dual)

with V^θ the *soft* value of R_θ, whose gradient is μ_θ − μ_D: the demonstration's feature expectations
against those of the soft-optimal policy π_θ (Ziebart et al. 2008, the gradient f̃ − Σ_s D_s f_s of their
Section "Maximum Entropy IRL" and the forward pass of their Algorithm 1; Ziebart et al. 2010, the soft
Bellman recursion of the causal model). Each iteration therefore runs (both passes compiled, :mod:`salrl.kernels.soft`)

* a backward pass, soft value iteration over the horizon T with the engine's γ,
  Q_t(s, a) = R_θ(s, a) + γ Σ_s' P_c(s' | s, a) V_{t+1}(s'),  V_t(s) = log Σ_a exp Q_t(s, a),  V_T = 0,
  π_t(a | s) = exp(Q_t(s, a) − V_t(s)), where P_c excludes terminal transitions (nothing follows them);
* a forward pass, the exact discounted occupancy d(s, a) = Σ_{t<T} γ^t Pr(s_t = s, a_t = a) of π_θ from
  ρ_0, and μ_θ = Σ d(s, a) φ(s, a);
* a gradient step on θ along μ_D − μ_θ (Adam, Kingma & Ba 2015).

**Horizon and discount.** The demonstration's feature expectations are salrl's μ_D
(:func:`salrl.al.loop.demonstration_mu`): Σ_t γ^t φ(s_t, a_t) with the engine's γ, summed over each recorded
trajectory, i.e. discounted *and* truncated at the horizon (or at a terminal step). The occupancy above is
exactly that quantity for π_θ, so the moment-matching condition μ_θ = μ_D compares like with like; the
time-indexed soft recursion is the exact dual of the discounted, finite-horizon problem (a stationary,
infinite-horizon soft policy would match μ_D only approximately when γ^T is not negligible).

**Initial distribution.** ρ_0 is by default the demonstration's empirical start distribution: only then can
π_θ match μ_D exactly (a demonstration of 2000 quadrotor trajectories starts 9 times in some states and 8 in
others). ``initial="engine"`` uses the uniform distribution over the engine's 𝒮_0 instead, the distribution
the evaluation protocol starts from; the two coincide when the demonstration covers 𝒮_0 evenly.

**The method's policy** is the argmax of the soft-optimal policy at t = 0, i.e. the greedy policy of Q_0
(ties at random from the learning stream): deterministic, like every other policy the benchmark evaluates,
and computed from the model without environment samples. It is not RL on the recovered reward: with an exact
model that would only re-solve the same problem with the entropy removed.

**Model.** With ``task.mdp`` (and ``model="auto"``), the exact model is used: ``information = {"demo",
"model"}``, no environment trajectory is run, and the curve has one point, evaluated once at 0 trajectories
and repeated at each budget checkpoint k·(train + |𝒮_0|) so that curves align (``extras
["environment_trajectories"]`` is 0). Without one, the model is estimated by :func:`sample_model` (the
maximum-likelihood model of :func:`salrl.mdp.estimate.estimate_mdp`) from uniformly random rollouts spending
``model_iterations`` budget iterations (an approximation on the quadrotor, whose bins are not Markov); those
trajectories are charged; ``information = {"demo"}`` (the model is learnt, not given); the curve shows the
uniformly random policy until the checkpoint at which the estimate is complete, and the fitted policy from there
on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from salrl.al.loop import check_demonstration, check_features, demonstration_mu
from salrl.data.trajectories import TrajectoryDataset
from salrl.kernels.soft import soft_passes
from salrl.mdp import TabularMDP
from salrl.mdp.estimate import ModelEstimate, estimate_mdp
from salrl.methods.base import Budget, MethodResult, Recorder, Task
from salrl.rl.engine import RolloutEngine
from salrl.rl.features import FeatureMap
from salrl.rl.policies import Policy
from salrl.seeding import SeedLike, streams
from salrl.settings import Config

__all__ = [
    "INFORMATION",
    "MCEIRLConfig",
    "MCEIRLFit",
    "SoftSolution",
    "mce_irl",
    "run_mce_irl",
    "sample_model",
    "soft_value_iteration",
]

INFORMATION = frozenset({"demo", "model"})
"""With the task's exact model; a run on an estimated model reads only the demonstration (and spends budget on
the estimate): its :attr:`MethodResult.information` is ``{"demo"}``."""


@dataclass(frozen=True)
class MCEIRLConfig(Config):
    """Settings of MCE IRL (module docstring). Neither paper fixes an optimiser: these are salrl's choices."""

    iterations: int = 300
    """Gradient steps at most. On the tests' 8-state chains 300 steps bring max_k |μ_D,k − μ_θ,k| to ~1e-3 with
    one-hot features and a deterministic demonstrator (θ must diverge there) and below 1e-6 with three dense
    features; on the quadrotor the estimated model cannot reproduce the demonstration exactly (its bins are
    not Markov) and the gradient levels off near 0.05 (‖μ_D‖₁ ≈ 10) well before."""
    learning_rate: float = 0.3
    """Adam's step size α (Kingma & Ba 2015): each θ_k moves by at most about α per step, so a feature the
    demonstration never shows is driven to θ_k ≈ −α·iterations. 0.1 converges as well on dense features but
    three times slower where θ must diverge; 1.0 is faster there but noisier on dense features."""
    beta1: float = 0.9
    """Adam's β₁ (Kingma & Ba's default)."""
    beta2: float = 0.999
    """Adam's β₂ (Kingma & Ba's default)."""
    tolerance: float = 1e-8
    """Stop once max_k |μ_D,k − μ_θ,k| ≤ tolerance (the gradient of the dual, in feature units)."""
    initial: Literal["demonstration", "engine"] = "demonstration"
    """ρ_0 of the forward pass: the demonstration's empirical start distribution (exact moment matching), or
    uniform over the engine's 𝒮_0 (module docstring)."""
    model: Literal["auto", "estimate"] = "auto"
    """``auto``: the task's exact model where there is one, else an estimate; ``estimate``: always estimate."""
    model_iterations: int = 1
    """Budget iterations spent estimating the model when there is no exact one: ⌊k·(train + |𝒮_0|) / |𝒮_0|⌋
    uniformly random trajectories from each initial state (5 × 231 on the default quadrotor budget)."""

    def __post_init__(self) -> None:
        for name in ("iterations", "model_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"MCE IRL: {name} must be an integer >= 1, got {value!r}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"MCE IRL: learning_rate must be > 0, got {self.learning_rate!r}")
        for name in ("beta1", "beta2"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"MCE IRL: {name} must lie in [0, 1), got {getattr(self, name)!r}")
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise ValueError(f"MCE IRL: tolerance must be >= 0, got {self.tolerance!r}")
        if self.initial not in ("demonstration", "engine"):
            raise ValueError(f"MCE IRL: initial must be 'demonstration' or 'engine', got {self.initial!r}")
        if self.model not in ("auto", "estimate"):
            raise ValueError(f"MCE IRL: model must be 'auto' or 'estimate', got {self.model!r}")


# --------------------------------------------------------------------------------------------- soft passes
@dataclass(frozen=True, eq=False)
class SoftSolution:
    """The soft-optimal policy of a reward table over a finite horizon, and its discounted occupancy."""

    q0: np.ndarray
    """(S, A) soft Q at t = 0."""
    v0: np.ndarray
    """(S,) soft value at t = 0: log Σ_a exp Q_0(s, a)."""
    occupancy: np.ndarray
    """(S, A) Σ_{t<T} γ^t Pr(s_t = s, a_t = a) from the initial distribution."""
    policy: np.ndarray
    """(T, S, A) π_t(a | s) = exp(Q_t(s, a) − V_t(s))."""


def _continuation_csr(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P_c as a sparse (S·A, S) matrix in CSR arrays: row s·A + a holds P(s' | s, a) for non-terminal s'."""
    import scipy.sparse  # noqa: PLC0415  (only when solving: CLI start-up)

    matrix = scipy.sparse.csr_matrix(mdp.continuation().reshape(mdp.n_states * mdp.n_actions, mdp.n_states))
    return matrix.indptr.astype(np.int64), matrix.indices.astype(np.int64), matrix.data.astype(np.float64)


class _SoftSolver:
    """The passes of one model, its sparse P_c built once."""

    def __init__(self, mdp: TabularMDP, gamma: float, horizon: int, initial: np.ndarray):
        self.indptr, self.indices, self.data = _continuation_csr(mdp)
        self.gamma, self.horizon = float(gamma), int(horizon)
        self.initial = np.ascontiguousarray(initial, dtype=np.float64)
        self.shape = (mdp.n_states, mdp.n_actions)

    def solve(self, reward: np.ndarray) -> SoftSolution:
        n_states, n_actions = self.shape
        policy = np.empty((self.horizon, n_states, n_actions))
        occupancy, q0, v0 = np.zeros(self.shape), np.zeros(self.shape), np.zeros(n_states)
        soft_passes(
            self.indptr, self.indices, self.data, np.ascontiguousarray(reward, dtype=np.float64), self.gamma,
            self.horizon, self.initial, policy, occupancy, q0, v0,
        )  # fmt: skip
        return SoftSolution(q0=q0, v0=v0, occupancy=occupancy, policy=policy)


def _check_initial(initial: np.ndarray, n_states: int) -> np.ndarray:
    initial = np.asarray(initial, dtype=np.float64)
    if initial.shape != (n_states,) or np.any(initial < 0) or not np.isclose(initial.sum(), 1.0):
        raise ValueError(f"the initial distribution must be a distribution over the {n_states} states")
    return initial


def soft_value_iteration(
    mdp: TabularMDP, reward: np.ndarray, gamma: float, horizon: int, initial: np.ndarray | None = None
) -> SoftSolution:
    """The soft-optimal (maximum discounted causal entropy) policy of the (S, A) ``reward`` over ``horizon``
    steps with discount ``gamma``, and its occupancy from ``initial`` (the model's own by default)."""
    reward = np.asarray(reward, dtype=np.float64)
    if reward.shape != (mdp.n_states, mdp.n_actions) or not np.all(np.isfinite(reward)):
        raise ValueError(f"reward must be a finite ({mdp.n_states}, {mdp.n_actions}) table, got {reward.shape}")
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must lie in [0, 1), got {gamma!r}")
    rho = _check_initial(mdp.initial if initial is None else initial, mdp.n_states)
    return _SoftSolver(mdp, gamma, int(horizon), rho).solve(reward)


# --------------------------------------------------------------------------------------------- the fit
@dataclass(frozen=True, eq=False)
class MCEIRLFit:
    """θ found by :func:`mce_irl` and how the fit went."""

    theta: np.ndarray
    """(K,) the recovered reward weights: R(s, a) = θᵀφ(s, a)."""
    reward: np.ndarray
    """(S, A) the recovered reward table."""
    solution: SoftSolution
    """The soft-optimal policy of the recovered reward."""
    mu: np.ndarray
    """(K,) μ_θ, the soft-optimal policy's feature expectations."""
    demo_mu: np.ndarray
    """(K,) μ_D."""
    gradient_norms: np.ndarray
    """(n,) max_k |μ_D − μ_θ| before each step (and after the last)."""
    duals: np.ndarray
    """(n,) g(θ) of the module docstring along the way (it decreases towards its minimum)."""

    @property
    def gradient(self) -> np.ndarray:
        """μ_D − μ_θ at the returned θ: zero at the solution."""
        return self.demo_mu - self.mu

    @property
    def iterations(self) -> int:
        return int(self.gradient_norms.shape[0] - 1)


def mce_irl(
    mdp: TabularMDP,
    features: FeatureMap,
    demo_mu: np.ndarray,
    gamma: float,
    horizon: int,
    initial: np.ndarray,
    config: MCEIRLConfig | None = None,
) -> MCEIRLFit:
    """Fit θ so that the soft-optimal policy of θᵀφ matches ``demo_mu`` (module docstring), by Adam from θ = 0.

    Adam ascends the (concave) negative dual −g(θ), whose gradient is μ_D − μ_θ; it returns the last iterate.
    """
    config = config or MCEIRLConfig()
    if (features.n_states, features.n_actions) != (mdp.n_states, mdp.n_actions):
        raise ValueError(
            f"feature map is for {features.n_states} states × {features.n_actions} actions, the model has "
            f"{mdp.n_states} × {mdp.n_actions}"
        )
    demo_mu = np.asarray(demo_mu, dtype=np.float64)
    if demo_mu.shape != (features.dim,) or not np.all(np.isfinite(demo_mu)):
        raise ValueError(f"μ_D must be a finite vector of length {features.dim}, got shape {demo_mu.shape}")
    solver = _SoftSolver(mdp, gamma, horizon, _check_initial(initial, mdp.n_states))
    theta = np.zeros(features.dim)
    m, v = np.zeros_like(theta), np.zeros_like(theta)
    norms, duals = [], []
    for step in range(1, config.iterations + 2):
        reward = features.reward_table(theta)
        solution = solver.solve(reward)  # backward pass, then forward pass
        mu = features.expectation(solution.occupancy, 1)
        gradient = demo_mu - mu  # ∇ of −g(θ): μ_D − μ_θ
        norms.append(float(np.max(np.abs(gradient))))
        duals.append(float(solver.initial @ solution.v0 - theta @ demo_mu))
        if norms[-1] <= config.tolerance or step > config.iterations:
            break
        m = config.beta1 * m + (1.0 - config.beta1) * gradient  # Adam (Kingma & Ba 2015, Algorithm 1)
        v = config.beta2 * v + (1.0 - config.beta2) * gradient**2
        m_hat = m / (1.0 - config.beta1**step)
        v_hat = v / (1.0 - config.beta2**step)
        theta = theta + config.learning_rate * m_hat / (np.sqrt(v_hat) + 1e-8)
    return MCEIRLFit(
        theta=theta,
        reward=reward,
        solution=solution,
        mu=mu,
        demo_mu=demo_mu,
        gradient_norms=np.array(norms),
        duals=np.array(duals),
    )


# --------------------------------------------------------------------------------------------- the method
def sample_model(
    engine: RolloutEngine,
    rng: np.random.Generator,
    trajectories_per_state: int,
    policy: Policy | None = None,
) -> ModelEstimate:
    """A Monte Carlo model of ``engine``: ``policy`` (uniformly random by default) run ``trajectories_per_state``
    times from every initial state, its records turned into the maximum-likelihood model of
    :func:`salrl.mdp.estimate.estimate_mdp` with ρ_0 uniform over 𝒮_0. Every draw comes from ``rng``, so the
    estimate is a function of the generator's state; ``ModelEstimate.trajectories`` is what it cost."""
    if isinstance(trajectories_per_state, bool) or not isinstance(trajectories_per_state, (int, np.integer)):
        raise ValueError(f"trajectories_per_state must be a positive integer, got {trajectories_per_state!r}")
    if trajectories_per_state < 1:
        raise ValueError(f"trajectories_per_state must be a positive integer, got {trajectories_per_state!r}")
    if policy is None:
        policy = Policy(np.full((engine.n_states, engine.n_actions), 1.0 / engine.n_actions))
    batch = engine.execute(policy, np.repeat(engine.initial_states, int(trajectories_per_state)), rng, record=True)
    assert batch.trajectories is not None
    initial = np.zeros(engine.n_states)
    initial[engine.initial_states] = 1.0 / engine.initial_states.shape[0]
    return estimate_mdp(batch.trajectories, initial, engine.horizon)


def _start_distribution(task: Task, demonstration: TrajectoryDataset, kind: str) -> np.ndarray:
    engine = task.engine
    if kind == "demonstration":
        counts = np.bincount(demonstration.initial_states.astype(np.int64), minlength=engine.n_states)
        return counts / counts.sum()
    rho = np.zeros(engine.n_states)
    rho[engine.initial_states] = 1.0 / engine.initial_states.shape[0]
    return rho


def hold(recorder: Recorder, policy: Policy, first: int, last: int, per_iteration: int) -> None:
    """Evaluate ``policy`` once at checkpoint ``first`` and repeat that point at checkpoints ``first + 1 ..
    last`` (k·``per_iteration`` trajectories): the curve of a policy that no longer changes, aligned with the
    curves of methods that learn throughout the budget."""
    recorder.point(first * per_iteration, policy)
    point = recorder.curve[-1]
    recorder.curve.extend(
        dataclasses.replace(point, trajectories=k * per_iteration) for k in range(first + 1, last + 1)
    )


def run_mce_irl(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: MCEIRLConfig | None = None,
) -> MethodResult:
    """MCE IRL on ``task`` from ``demonstration`` (module docstring): the greedy policy of the soft-optimal Q of
    the recovered reward, on the exact model (0 trajectories) or on one estimated within ``budget``."""
    config = config or MCEIRLConfig()
    engine = task.engine
    check_demonstration(demonstration, engine)
    check_features(task.features, engine)
    if int(demonstration.lengths.max()) > engine.horizon:
        raise ValueError(f"demonstration has trajectories longer than the engine's horizon {engine.horizon}")
    learning, reporting = streams(rng)
    recorder = Recorder(task, reporting)
    per_iteration = budget.train_trajectories + engine.initial_states.shape[0]
    exact = task.mdp is not None and config.model == "auto"
    if task.mdp is not None and exact:
        mdp, used, unvisited, fitted_at = task.mdp, 0, 0, 0
        if (mdp.n_states, mdp.n_actions) != (engine.n_states, engine.n_actions):
            raise ValueError(f"the task's model has {mdp.n_states} × {mdp.n_actions} pairs, the engine another size")
    else:
        if config.model_iterations > budget.iterations:
            raise ValueError(f"model_iterations={config.model_iterations} exceeds the budget's {budget.iterations}")
        # Until the estimate is complete nothing is known: the uniformly random policy.
        uniform = Policy(np.full((engine.n_states, engine.n_actions), 1.0 / engine.n_actions))
        hold(recorder, uniform, 0, config.model_iterations - 1, per_iteration)
        per_state = config.model_iterations * per_iteration // engine.initial_states.shape[0]
        estimate = sample_model(engine, learning, per_state)
        mdp, used, unvisited = estimate.mdp, estimate.trajectories, int(estimate.unvisited.sum())
        fitted_at = config.model_iterations
    demo_mu = demonstration_mu(demonstration, task.features, engine.gamma)
    initial = _start_distribution(task, demonstration, config.initial)
    fit = mce_irl(mdp, task.features, demo_mu, engine.gamma, engine.horizon, initial, config)
    policy = Policy.greedy(fit.solution.q0, learning)  # argmax of the soft-optimal policy at t = 0
    hold(recorder, policy, fitted_at, budget.iterations, per_iteration)
    return MethodResult(
        method="mce-irl",
        information=INFORMATION if exact else frozenset({"demo"}),
        policy=policy,
        curve=recorder.curve,
        extras={
            "theta": fit.theta,
            "reward": fit.reward,
            "gradient_norm": float(fit.gradient_norms[-1]),
            "gradient_norms": fit.gradient_norms,
            "duals": fit.duals,
            "iterations": fit.iterations,
            "environment_trajectories": used,
            "model": "exact" if exact else "estimated",
            "unvisited_pairs": unvisited,
        },
    )

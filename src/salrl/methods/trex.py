"""T-REX: a reward learned from ranked trajectories, then RL on it (Brown, Goo, Nagarajan & Niekum 2019,
"Extrapolating beyond suboptimal demonstrations via inverse reinforcement learning from observations", ICML).

T-REX learns from observations: its reward is a function of the state, r̂_θ(s), summed without discount over a
trajectory's states. Here it is linear in the task's features averaged over the actions, r̂_θ(s) = θᵀψ(s) with
ψ(s) = mean_a φ(s, a) (for one-hot φ: the state's indicator), so a trajectory's predicted return is θᵀΦ(τ),
Φ(τ) = Σ_t ψ(s_t) its *undiscounted* feature counts (:class:`LinearReward`). ``reward_inputs="state-action"``
uses φ(s, a) itself instead; with one-hot φ that leaves every action the demonstrator never took at r̂ = 0,
above the demonstrated actions of the states it ranks badly, and on the quadrotor RL then follows those
untried actions out of the range (mean M_τ ≈ 555 against the state reward's ≈ 480, demonstration 490). Given
pairs τ_i ≺ τ_j (τ_j ranked better), eq. 1 is the Bradley–Terry (softmax) likelihood of the rankings,

    L(θ) = − Σ_{τ_i ≺ τ_j} log [ exp θᵀΦ(τ_j) / (exp θᵀΦ(τ_i) + exp θᵀΦ(τ_j)) ]
         =   Σ_{τ_i ≺ τ_j} log(1 + exp(θᵀΦ(τ_i) − θᵀΦ(τ_j))),

minimised here with an L2 penalty (λ/2)‖θ‖², mean over pairs, by L-BFGS (scipy) from θ = 0. Φ is the raw
count (not divided by the horizon: on the quadrotor that shrinks every gradient below L-BFGS's tolerance and
held-out accuracy falls from 0.975 to 0.82 at the same λ).

Rankings. The benchmark's T-REX ranks the demonstration's own trajectories by the task's measure M_τ
(``task.measure``, in its direction: lower is better for the quadrotor's tracking error, eq. 10), the same
M_τ SAL's buffer ranks by (Algorithm 2), so T-REX consumes ``{"demo", "rankings"}``. Pairs of equal M_τ carry
no label and are dropped. A share of the trajectories (:attr:`TREXConfig.holdout_fraction`) is held out; the
reward's ranking accuracy on the pairs among them is reported in ``extras["ranking_accuracy"]``.

RL. Bradley–Terry identifies r̂ only up to a positive factor (the temperature), so the table
R(s, a) = θᵀψ(s) is scaled to max |R| = 1, the scale of the thesis's Q-learning step sizes (eq. 8); then one
fresh Q-learner (:class:`~salrl.rl.qlearning.QLearner`) learns on it through ``engine.learn(..., reward=R)``,
every budget iteration's ``train_trajectories + |𝒮_0|`` trajectories spent on training (T-REX needs no other
rollouts), a checkpoint after each. Checkpoint policies break greedy ties with the reporting stream, as the RL
baseline's do, so that recording the curve changes nothing learned.

:mod:`salrl.methods.drex` reuses the loss (:func:`fit_preferences`) and the RL phase (:func:`reinforce`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from salrl.al.loop import check_demonstration, check_features
from salrl.data.trajectories import TrajectoryDataset
from salrl.methods.base import Budget, MethodResult, Recorder, Task
from salrl.rl.features import FeatureMap, MatrixFeatures, OneHotFeatures
from salrl.rl.measures import TrajectoryMeasure
from salrl.rl.policies import Policy
from salrl.rl.qlearning import QLearner, QLearningConfig
from salrl.seeding import SeedLike, streams
from salrl.settings import Config

__all__ = [
    "LinearReward",
    "RewardFit",
    "RewardInputs",
    "TREXConfig",
    "check_budget",
    "check_reward_inputs",
    "fit_preferences",
    "pair_accuracy",
    "ranked_pairs",
    "reinforce",
    "run_trex",
    "trajectory_measure",
]

INFORMATION = frozenset({"demo", "rankings"})

RewardInputs = Literal["state", "state-action"]


@dataclass(frozen=True)
class TREXConfig(Config):
    """T-REX's settings: the preference loss of eq. 1 and the RL that follows."""

    n_pairs: int = 6000
    """Training pairs τ_i ≺ τ_j drawn (with replacement, learning stream) among the ranked trajectories; every
    pair when there are fewer. 6000 is the paper's number of training pairs (Section 5.2)."""
    holdout_fraction: float = 0.2
    """Share of the ranked trajectories held out of training; the ranking accuracy is measured on pairs among
    them (none are held out when either side would have fewer than 2 trajectories)."""
    l2: float = 0.1
    """λ of the L2 penalty (λ/2)‖θ‖² on the reward weights (not in eq. 1: linear θ over one-hot features is
    otherwise unbounded on separable rankings, and rarely visited states get noisy weights). 0.1 from a sweep
    over {10⁻³, 10⁻², 0.1, 1} on the quadrotor (3 seeds, both PD demonstrations): the best final M for T-REX."""
    max_iter: int = 500
    """L-BFGS iterations at most."""
    reward_inputs: Literal["state", "state-action"] = "state"
    """What r̂_θ reads: the state, through ψ(s) = mean_a φ(s, a) (the paper's r̂_θ(s), learned from observations),
    or the state-action pair through φ(s, a) (module docstring)."""
    qlearning: QLearningConfig | None = None
    """Q-learning of the RL phase; None: the thesis's settings (Section V.C)."""

    def __post_init__(self) -> None:
        check_preference_settings(self.n_pairs, self.holdout_fraction, self.l2, self.max_iter, "T-REX")
        check_reward_inputs(self.reward_inputs, "T-REX")


def check_preference_settings(n_pairs: int, holdout_fraction: float, l2: float, max_iter: int, who: str) -> None:
    """The checks T-REX's and D-REX's configurations share: one-line ``ValueError``s."""
    for name, value in (("n_pairs", n_pairs), ("max_iter", max_iter)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{who}: {name} must be a positive integer, got {value!r}")
    if not (isinstance(holdout_fraction, (int, float)) and 0.0 <= holdout_fraction < 1.0):
        raise ValueError(f"{who}: holdout_fraction must lie in [0, 1), got {holdout_fraction!r}")
    if not (isinstance(l2, (int, float)) and np.isfinite(l2) and l2 >= 0.0):
        raise ValueError(f"{who}: l2 must be a finite number >= 0, got {l2!r}")


def check_reward_inputs(inputs: str, who: str) -> None:
    if inputs not in ("state", "state-action"):
        raise ValueError(f"{who}: reward_inputs must be 'state' or 'state-action', got {inputs!r}")


def check_budget(budget: Budget) -> Budget:
    if not isinstance(budget, Budget):
        raise TypeError(f"budget must be a Budget, got {type(budget).__name__}")
    return budget


# --------------------------------------------------------------------------------------------- features, measure
def _visit_counts(data: TrajectoryDataset, inputs: RewardInputs) -> np.ndarray:
    """(n, S·A) undiscounted visits of every state-action pair, or (n, S) of every state, one row per
    trajectory."""
    if data.n_states is None:
        raise ValueError("visit counts need a discrete state space (the dataset's n_states is None)")
    n, width = data.states.shape
    valid = np.arange(width)[None, :] < data.lengths[:, None]
    states = data.states.astype(np.int64)
    if inputs == "state":
        size, cell = data.n_states, states
    else:
        size, cell = data.n_states * data.n_actions, states * data.n_actions + data.actions.astype(np.int64)
    flat = (np.arange(n)[:, None] * size + cell)[valid]
    return np.bincount(flat, minlength=n * size).reshape(n, size).astype(np.float64)


def _feature_matrix(features: FeatureMap) -> np.ndarray:
    """φ as an (S·A, d) matrix, for a feature map known only through its (linear) ``expectation``."""
    size = features.n_states * features.n_actions
    unit = np.zeros(size)
    rows = []
    for k in range(size):
        unit[k] = 1.0
        rows.append(features.expectation(unit.reshape(features.n_states, features.n_actions), 1))
        unit[k] = 0.0
    return np.asarray(rows, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class LinearReward:
    """r̂_θ = θᵀψ: ψ(s) = mean_a φ(s, a) (``inputs="state"``; the state indicator for one-hot φ) or
    ψ(s, a) = φ(s, a) (``"state-action"``), ψ given by the rows of ``matrix`` (None: the indicators themselves)."""

    inputs: RewardInputs
    n_states: int
    n_actions: int
    matrix: np.ndarray | None
    """(S, d) or (S·A, d) rows ψ; None for indicators (d = S or S·A), which are never built densely."""

    @classmethod
    def of(cls, features: FeatureMap, inputs: RewardInputs) -> LinearReward:
        if inputs not in ("state", "state-action"):
            raise ValueError(f"reward inputs must be 'state' or 'state-action', got {inputs!r}")
        n_states, n_actions = features.n_states, features.n_actions
        if isinstance(features, OneHotFeatures):
            return cls(inputs, n_states, n_actions, None)
        matrix = features.matrix if isinstance(features, MatrixFeatures) else _feature_matrix(features)
        if matrix.shape[0] != n_states * n_actions:
            raise ValueError(f"feature matrix has {matrix.shape[0]} rows, expected {n_states * n_actions}")
        if inputs == "state":
            matrix = matrix.reshape(n_states, n_actions, -1).mean(axis=1)
        return cls(inputs, n_states, n_actions, np.asarray(matrix, dtype=np.float64))

    def trajectory_features(self, data: TrajectoryDataset) -> np.ndarray:
        """(n, d) Φ(τ) = Σ_t ψ(s_t[, a_t]): undiscounted feature counts over each trajectory's valid steps."""
        if (data.n_states, data.n_actions) != (self.n_states, self.n_actions):
            raise ValueError(
                f"trajectories have {data.n_states} states × {data.n_actions} actions, the feature map "
                f"{self.n_states} × {self.n_actions}"
            )
        counts = _visit_counts(data, self.inputs)
        return counts if self.matrix is None else counts @ self.matrix

    def table(self, theta: np.ndarray) -> np.ndarray:
        """R(s, a) = θᵀψ(s[, a]) scaled to max |R| = 1 (eq. 1 fixes θ only up to a positive factor); zero stays
        zero. A state reward is the same for every action."""
        values = theta if self.matrix is None else self.matrix @ theta
        if self.inputs == "state":
            table = np.repeat(values[:, None], self.n_actions, axis=1)
        else:
            table = values.reshape(self.n_states, self.n_actions).copy()
        peak = float(np.max(np.abs(table)))
        return table / peak if peak > 0.0 else table


def trajectory_measure(data: TrajectoryDataset, measure: TrajectoryMeasure, what: str) -> np.ndarray:
    """M_τ of every trajectory; a one-line ``ValueError`` if the measure cannot score them."""
    try:
        values = np.asarray(measure(data), dtype=np.float64)
    except Exception as exc:  # the measure's own error, e.g. a Return without recorded rewards
        raise ValueError(f"the measure {type(measure).__name__} failed on the {what}: {exc}") from None
    if values.shape != (data.n_trajectories,) or not np.all(np.isfinite(values)):
        raise ValueError(f"the measure {type(measure).__name__} gave no finite score per trajectory of the {what}")
    return values


# --------------------------------------------------------------------------------------------- eq. 1
def ranked_pairs(key: np.ndarray, index: np.ndarray, n_pairs: int, rng: np.random.Generator) -> np.ndarray:
    """(m, 2) pairs (worse, better) among the trajectories ``index``, a smaller ``key`` being better; pairs of
    equal key are dropped. Every pair when there are at most ``n_pairs``, else ``n_pairs`` draws (with
    replacement) from ``rng``."""
    index = np.asarray(index, dtype=np.int64)
    if index.size < 2:
        return np.zeros((0, 2), dtype=np.int64)
    if index.size * (index.size - 1) // 2 <= n_pairs:
        i, j = np.triu_indices(index.size, k=1)
        a, b = index[i], index[j]
    else:
        a, b = index[rng.integers(0, index.size, n_pairs)], index[rng.integers(0, index.size, n_pairs)]
    keep = key[a] != key[b]
    a, b = a[keep], b[keep]
    a_better = key[a] < key[b]
    return np.stack([np.where(a_better, b, a), np.where(a_better, a, b)], axis=1)


def pair_accuracy(theta: np.ndarray, phi: np.ndarray, pairs: np.ndarray) -> float:
    """Share of ``pairs`` (worse, better) whose better trajectory has the strictly higher predicted return
    θᵀΦ (a tie counts as a miss); NaN without pairs."""
    if pairs.shape[0] == 0:
        return float("nan")
    predicted = phi @ theta
    return float(np.mean(predicted[pairs[:, 1]] > predicted[pairs[:, 0]]))


def _loss_and_gradient(theta: np.ndarray, phi: np.ndarray, pairs: np.ndarray, l2: float) -> tuple[float, np.ndarray]:
    """Eq. 1 (mean over pairs) + (λ/2)‖θ‖² and its gradient, through the n trajectories rather than the m
    pair differences (n ≪ m, and no (m, d) matrix is built)."""
    predicted = phi @ theta
    margin = predicted[pairs[:, 1]] - predicted[pairs[:, 0]]  # better − worse
    loss = float(np.mean(np.logaddexp(0.0, -margin))) + 0.5 * l2 * float(theta @ theta)
    from scipy.special import expit  # noqa: PLC0415  (scipy's submodules only when fitting: CLI start-up)

    weight = expit(-margin) / pairs.shape[0]  # −∂loss/∂margin per pair
    per_trajectory = np.bincount(pairs[:, 0], weight, phi.shape[0]) - np.bincount(pairs[:, 1], weight, phi.shape[0])
    return loss, phi.T @ per_trajectory + l2 * theta


@dataclass(frozen=True, eq=False)
class RewardFit:
    """θ of eq. 1 and how well it ranks."""

    theta: np.ndarray
    loss: float
    """Final penalised loss (mean over training pairs)."""
    train_accuracy: float
    holdout_accuracy: float
    """Ranking accuracy on the pairs among the held-out trajectories (NaN when none are held out)."""
    n_train_pairs: int
    n_holdout_pairs: int
    iterations: int
    converged: bool

    def extras(self) -> dict[str, Any]:
        return {
            "theta": self.theta,
            "preference_loss": self.loss,
            "train_accuracy": self.train_accuracy,
            "ranking_accuracy": self.holdout_accuracy,
            "n_train_pairs": self.n_train_pairs,
            "n_holdout_pairs": self.n_holdout_pairs,
            "lbfgs_iterations": self.iterations,
            "lbfgs_converged": self.converged,
        }


def fit_preferences(
    phi: np.ndarray,
    key: np.ndarray,
    rng: np.random.Generator,
    n_pairs: int = 6000,
    holdout_fraction: float = 0.2,
    l2: float = 0.1,
    max_iter: int = 500,
) -> RewardFit:
    """Minimise eq. 1 + (λ/2)‖θ‖² over pairs of the trajectories with features ``phi`` (n, d), ranked by ``key``
    (smaller is better); a ``holdout_fraction`` of the trajectories is kept out for :attr:`RewardFit.holdout_accuracy`.
    """
    key = np.asarray(key, dtype=np.float64)
    n = phi.shape[0]
    if key.shape != (n,):
        raise ValueError(f"one ranking key per trajectory is needed: {key.shape} keys for {n} trajectories")
    order = rng.permutation(n)
    n_holdout = int(round(holdout_fraction * n))
    if n_holdout < 2 or n - n_holdout < 2:
        n_holdout = 0
    holdout, train = order[:n_holdout], order[n_holdout:]
    train_pairs = ranked_pairs(key, train, n_pairs, rng)
    if train_pairs.shape[0] == 0:
        raise ValueError("no two trajectories to learn from are ranked differently: nothing to learn a reward from")
    holdout_pairs = ranked_pairs(key, holdout, n_pairs, rng)
    from scipy.optimize import minimize  # noqa: PLC0415  (only when fitting: CLI start-up)

    result = minimize(
        _loss_and_gradient,
        np.zeros(phi.shape[1]),
        args=(phi, train_pairs, float(l2)),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": int(max_iter)},
    )
    theta = np.asarray(result.x, dtype=np.float64)
    return RewardFit(
        theta=theta,
        loss=float(result.fun),
        train_accuracy=pair_accuracy(theta, phi, train_pairs),
        holdout_accuracy=pair_accuracy(theta, phi, holdout_pairs),
        n_train_pairs=int(train_pairs.shape[0]),
        n_holdout_pairs=int(holdout_pairs.shape[0]),
        iterations=int(result.nit),
        converged=bool(result.success),
    )


# --------------------------------------------------------------------------------------------- RL
def reinforce(
    task: Task,
    reward: np.ndarray,
    allotments: Sequence[int],
    learning: np.random.Generator,
    reporting: np.random.Generator,
    recorder: Recorder,
    consumed: int,
    qlearning: QLearningConfig | None = None,
) -> tuple[Policy, QLearner, int]:
    """Q-learning on the reward table, one fresh learner carried through ``allotments`` (training trajectories
    per budget iteration), a checkpoint after each; returns the final greedy policy, the learner and the
    trajectories consumed in all (``consumed`` before, plus these)."""
    if len(allotments) == 0:
        raise ValueError("the RL phase needs at least one budget iteration")
    engine = task.engine
    learner = QLearner.fresh(engine.n_states, engine.n_actions, qlearning)
    policy: Policy | None = None
    for n in allotments:
        if n > 0:
            engine.learn(learner, engine.sample_start_states(int(n), learning), learning, reward=reward)
            consumed += int(n)
        policy = Policy.greedy(learner.q, reporting)
        recorder.point(consumed, policy)
    assert policy is not None
    return policy, learner, consumed


def run_trex(
    task: Task,
    demonstration: TrajectoryDataset,
    rng: SeedLike,
    budget: Budget,
    config: TREXConfig | None = None,
) -> MethodResult:
    """T-REX on ``task``: eq. 1 on the demonstration's trajectories ranked by ``task.measure``, then Q-learning on
    the learned reward for the whole budget (module docstring).

    The curve starts (0 trajectories) with the fresh learner's greedy policy, ties at random. ``extras``: θ, the
    reward table, the loss, train and held-out (``ranking_accuracy``) accuracies, the pair counts.
    """
    config = config or TREXConfig()
    check_budget(budget)
    engine = task.engine
    check_features(task.features, engine)
    check_demonstration(demonstration, engine)
    learning, reporting = streams(rng)
    scores = trajectory_measure(demonstration, task.measure, "demonstration trajectories")  # M_τ
    key = scores if task.measure.lower_is_better else -scores  # ranking: smaller key = better
    model = LinearReward.of(task.features, config.reward_inputs)
    phi = model.trajectory_features(demonstration)  # Φ(τ)
    fit = fit_preferences(phi, key, learning, config.n_pairs, config.holdout_fraction, config.l2, config.max_iter)
    reward = model.table(fit.theta)  # R = θᵀψ, max |R| = 1
    recorder = Recorder(task, reporting)
    recorder.point(0, Policy.greedy(np.zeros((engine.n_states, engine.n_actions)), reporting))
    per_iteration = budget.train_trajectories + len(engine.initial_states)
    policy, learner, _ = reinforce(
        task, reward, [per_iteration] * budget.iterations, learning, reporting, recorder, 0, config.qlearning
    )
    extras = fit.extras() | {"reward": reward, "q": learner.q.copy(), "demo_measure": scores}
    return MethodResult("trex", INFORMATION, policy, recorder.curve, extras)

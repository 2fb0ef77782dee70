"""Aggregate results over tasks and few runs, after Agarwal et al. 2021.

R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare, "Deep Reinforcement Learning
at the Edge of the Statistical Precipice", NeurIPS 2021 (arXiv:2108.13264). Section 4 recommends:
stratified bootstrap confidence intervals (4.1), performance profiles / score distributions (4.2),
and robust aggregate metrics: interquartile mean, optimality gap, probability of improvement (4.3).

One method's scores are a mapping ``task -> 1-d array of per-run scores`` (runs may differ in
number between tasks) or a 2-d ``(n_runs, n_tasks)`` array whose columns are tasks ``"0", "1", ...``;
higher is better. Mapping tasks are taken in sorted name order, array columns in column order, so
that the random draws are independent of dict insertion order.

Every random number comes from an explicit ``numpy.random.Generator``. A bootstrap draws, for each
task in that order, one ``(n_resamples, n_runs)`` index matrix; statistics that take ``axis`` are
then evaluated on all resamples at once, as a ``(n_resamples, n_pooled)`` array of pooled values
(tasks concatenated in that order; ``task_sizes`` gives the block lengths if the statistic asks).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from salrl.reporting.stats import average_ranks, trimmed_mean

__all__ = [
    "Interval",
    "ScoreDistribution",
    "aggregate_table",
    "iqm",
    "mean_score",
    "median_score",
    "optimality_gap",
    "performance_profile",
    "probability_of_improvement",
    "stratified_bootstrap_ci",
]

Scores = Mapping[str, ArrayLike] | ArrayLike
Statistic = Callable[..., Any]


@dataclass(frozen=True)
class Interval:
    """A point estimate and its percentile-bootstrap interval (``lo``, ``hi`` are NaN when not computed)."""

    point: float
    lo: float
    hi: float


@dataclass(frozen=True, eq=False)  # arrays have no single truth value, so compare fields yourself
class ScoreDistribution:
    """Score distribution: fraction of runs scoring above each ``tau``, with a bootstrap band (NaN without rng)."""

    taus: np.ndarray
    fraction: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def _as_tasks(scores: Scores) -> dict[str, np.ndarray]:
    """The one normalising helper: ``{task: 1-d float runs}`` in the canonical order, validated."""
    if isinstance(scores, Mapping):
        tasks = {str(name): np.asarray(scores[name], dtype=float) for name in sorted(scores)}
    else:
        matrix = np.asarray(scores, dtype=float)
        if matrix.ndim != 2:
            raise ValueError(
                f"scores must be a mapping task -> runs or a 2-d (n_runs, n_tasks) array, got {matrix.shape}"
            )
        tasks = {str(j): matrix[:, j] for j in range(matrix.shape[1])}
    if not tasks:
        raise ValueError("scores are empty: no tasks")
    for name, runs in tasks.items():
        if runs.ndim != 1:
            raise ValueError(f"scores of task {name!r} must be 1-d (runs,), got shape {runs.shape}")
        if runs.size == 0:
            raise ValueError(f"task {name!r} has no runs")
        if not np.all(np.isfinite(runs)):
            raise ValueError(f"scores of task {name!r} contain non-finite values")
    return tasks


def _pooled(scores: ArrayLike | Scores, axis: int | None) -> np.ndarray:
    # axis=None: a method's scores, pooled over runs and tasks; otherwise pooled values already, batch-first.
    if axis is None:
        return np.concatenate(list(_as_tasks(scores).values()))
    values = np.moveaxis(np.asarray(scores, dtype=float), axis, -1)
    if values.shape[-1] == 0:
        raise ValueError(f"pooled values are empty along axis {axis}")
    if not np.all(np.isfinite(values)):
        raise ValueError("pooled values contain non-finite values")
    return values


def _task_means(scores: ArrayLike | Scores, axis: int | None, task_sizes: Sequence[int] | None) -> np.ndarray:
    """(..., n_tasks) per-task mean scores; for pooled values, ``task_sizes`` are the tasks' block lengths."""
    if axis is None:
        if task_sizes is not None:
            raise ValueError("task_sizes applies only to pooled values (give axis)")
        return np.array([runs.mean() for runs in _as_tasks(scores).values()])
    values = _pooled(scores, axis)
    sizes = np.ones(values.shape[-1], dtype=int) if task_sizes is None else np.asarray(task_sizes, dtype=int)
    if sizes.sum() != values.shape[-1] or np.any(sizes < 1):
        raise ValueError(f"task_sizes {sizes.tolist()} do not partition {values.shape[-1]} pooled values")
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    return np.add.reduceat(values, starts, axis=-1) / sizes


def _result(value: np.ndarray) -> float | np.ndarray:
    return float(value) if np.ndim(value) == 0 else np.asarray(value)


def iqm(scores: ArrayLike | Scores, axis: int | None = None) -> float | np.ndarray:
    """Interquartile mean (Agarwal et al. 2021, Sec. 4.3): the 25 % trimmed mean of all runs x tasks pooled.

    ``axis=None``: ``scores`` are a method's scores, returns a float. ``axis=k``: ``scores`` are pooled
    values along axis ``k`` with any batch axes (e.g. bootstrap resamples), returns one IQM per batch entry.
    """
    return _result(trimmed_mean(_pooled(scores, axis), 0.25, axis=-1))


def mean_score(
    scores: ArrayLike | Scores, axis: int | None = None, task_sizes: Sequence[int] | None = None
) -> float | np.ndarray:
    """Mean over tasks of the per-task mean scores (the "mean" aggregate of Agarwal et al. 2021, Sec. 4.3).

    ``axis`` as in :func:`iqm`; pooled values are split into tasks by ``task_sizes`` (default: one value
    per task, i.e. the plain mean along ``axis``). With equally many runs per task this is the pooled mean.
    """
    return _result(_task_means(scores, axis, task_sizes).mean(axis=-1))


def median_score(
    scores: ArrayLike | Scores, axis: int | None = None, task_sizes: Sequence[int] | None = None
) -> float | np.ndarray:
    """Median over tasks of the per-task mean scores (the "median" aggregate of Agarwal et al. 2021, Sec. 4.3).

    ``axis`` and ``task_sizes`` as in :func:`mean_score`; without ``task_sizes`` it is the plain median.
    """
    return _result(np.median(_task_means(scores, axis, task_sizes), axis=-1))


def optimality_gap(scores: ArrayLike | Scores, gamma: float = 1.0, axis: int | None = None) -> float | np.ndarray:
    """Optimality gap (Agarwal et al. 2021, Sec. 4.3): mean of ``max(gamma - x, 0)`` over all runs x tasks.

    Scores above ``gamma`` count as ``gamma``: beating the target by much does not hide failing elsewhere.
    ``axis`` as in :func:`iqm`.
    """
    return _result(np.maximum(gamma - _pooled(scores, axis), 0.0).mean(axis=-1))


def _check_bootstrap(n_resamples: int, level: float) -> None:
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be at least 1, got {n_resamples}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")


def _resample(tasks: Mapping[str, np.ndarray], rng: np.random.Generator, n_resamples: int) -> list[np.ndarray]:
    """Stratified bootstrap (Sec. 4.1): each task's runs resampled with replacement, tasks independently."""
    return [runs[rng.integers(0, runs.size, size=(n_resamples, runs.size))] for runs in tasks.values()]


def _accepts(function: Statistic, name: str) -> bool:
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):  # some builtins have no signature: treat as taking only the values
        return False
    # only a parameter of that very name counts: a bare **kwargs would take axis=-1 and may well ignore it
    return any(p.name == name and p.kind is not inspect.Parameter.POSITIONAL_ONLY for p in parameters)


def _evaluate(statistic: Statistic, batch: np.ndarray, task_sizes: tuple[int, ...]) -> np.ndarray:
    """(n_batch,) values of ``statistic`` on each row of a (n_batch, n_pooled) array."""
    kwargs = {"task_sizes": task_sizes} if _accepts(statistic, "task_sizes") else {}
    if _accepts(statistic, "axis"):
        out = np.asarray(statistic(batch, axis=-1, **kwargs), dtype=float)
    else:  # a statistic of one pooled 1-d array: correct but a Python loop over resamples
        out = np.array([float(statistic(row, **kwargs)) for row in batch])
    if out.shape != (batch.shape[0],):
        raise ValueError(f"statistic must return one number per resample, got shape {out.shape}")
    return out


def _interval(point: float, replicates: np.ndarray, level: float) -> Interval:
    lo, hi = np.quantile(replicates, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return Interval(float(point), float(lo), float(hi))


def _bootstrap(
    tasks: Mapping[str, np.ndarray],
    statistics: Mapping[str, Statistic],
    rng: np.random.Generator,
    n_resamples: int,
    level: float,
) -> dict[str, Interval]:
    """Every statistic on one and the same stratified resample: one draw per task, whatever the statistics."""
    sizes = tuple(runs.size for runs in tasks.values())
    original = np.concatenate(list(tasks.values()))[None, :]
    resampled = np.concatenate(_resample(tasks, rng, n_resamples), axis=-1)
    return {
        name: _interval(_evaluate(stat, original, sizes)[0], _evaluate(stat, resampled, sizes), level)
        for name, stat in statistics.items()
    }


def stratified_bootstrap_ci(
    scores: Scores,
    statistic: Statistic,
    rng: np.random.Generator,
    n_resamples: int = 2000,
    level: float = 0.95,
) -> Interval:
    """Statistic and its stratified-bootstrap percentile interval (Agarwal et al. 2021, Sec. 4.1).

    Runs are resampled with replacement within each task, so every resample keeps each task's number
    of runs and no task can borrow another's scores. ``statistic`` gets pooled values (tasks in the
    canonical order): as ``statistic(values, axis=-1[, task_sizes=...])`` on all resamples at once if it
    takes ``axis`` (as :func:`iqm` and friends do), else once per resample on a 1-d array.
    """
    tasks = _as_tasks(scores)
    _check_bootstrap(n_resamples, level)
    return _bootstrap(tasks, {"statistic": statistic}, rng, n_resamples, level)["statistic"]


def _fraction_above(runs: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """(..., n_taus) fraction of runs (last axis) scoring strictly above each tau."""
    return (runs[..., None, :] > taus[:, None]).mean(axis=-1)


def performance_profile(
    scores: Scores,
    taus: ArrayLike,
    rng: np.random.Generator | None = None,
    n_resamples: int = 2000,
    level: float = 0.95,
) -> ScoreDistribution:
    """Score distribution (Agarwal et al. 2021, Sec. 4.2): per tau, the fraction of runs above tau.

    The fraction is taken per task and averaged over tasks, so each task weighs the same whatever its
    number of runs. With ``rng``, a pointwise stratified-bootstrap percentile band (Sec. 4.1).
    """
    tasks = _as_tasks(scores)
    thresholds = np.asarray(taus, dtype=float)
    if thresholds.ndim != 1 or thresholds.size == 0:
        raise ValueError(f"taus must be a non-empty 1-d array, got shape {thresholds.shape}")
    fraction = np.mean([_fraction_above(runs, thresholds) for runs in tasks.values()], axis=0)
    lo, hi = np.full(thresholds.size, np.nan), np.full(thresholds.size, np.nan)
    if rng is not None:
        _check_bootstrap(n_resamples, level)
        replicates = np.mean([_fraction_above(r, thresholds) for r in _resample(tasks, rng, n_resamples)], axis=0)
        lo, hi = np.quantile(replicates, [(1.0 - level) / 2.0, (1.0 + level) / 2.0], axis=0)
    return ScoreDistribution(thresholds, fraction, lo, hi)


def _prob_greater(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 along the last axis: the Mann-Whitney U of x over y divided by n * m."""
    n, m = x.shape[-1], y.shape[-1]
    ranks = average_ranks(np.concatenate([x, y], axis=-1), axis=-1)  # average ranks count ties as 1/2
    return (ranks[..., :n].sum(axis=-1) - n * (n + 1) / 2.0) / (n * m)


def probability_of_improvement(
    scores_x: Scores,
    scores_y: Scores,
    rng: np.random.Generator | None = None,
    n_resamples: int = 2000,
    level: float = 0.95,
) -> Interval:
    """Average probability of improvement of X over Y (Agarwal et al. 2021, Sec. 4.3).

    The mean over tasks of P(X_m > Y_m), a run of X against a run of Y on task m, ties counted 1/2. Both
    must have the same tasks. With ``rng``, X's and Y's runs are resampled independently within each task
    (X's indices before Y's, task by task); without, ``lo`` and ``hi`` are NaN.
    """
    tasks_x, tasks_y = _as_tasks(scores_x), _as_tasks(scores_y)
    if tasks_x.keys() != tasks_y.keys():
        raise ValueError(f"X and Y must have the same tasks, got {sorted(tasks_x)} and {sorted(tasks_y)}")
    point = float(np.mean([_prob_greater(tasks_x[t], tasks_y[t]) for t in tasks_x]))
    if rng is None:
        return Interval(point, float("nan"), float("nan"))
    _check_bootstrap(n_resamples, level)
    per_task = []
    for name in tasks_x:
        (resampled_x,) = _resample({name: tasks_x[name]}, rng, n_resamples)
        (resampled_y,) = _resample({name: tasks_y[name]}, rng, n_resamples)
        per_task.append(_prob_greater(resampled_x, resampled_y))
    return _interval(point, np.mean(per_task, axis=0), level)


def aggregate_table(
    methods: Mapping[str, Scores],
    rng: np.random.Generator,
    n_resamples: int = 2000,
    level: float = 0.95,
    statistics: Mapping[str, Statistic] | None = None,
) -> dict[str, dict[str, Interval]]:
    """``{method: {statistic name: Interval}}``, by default IQM and mean (Agarwal et al. 2021, Table 1, Sec. 4).

    Methods are taken in sorted name order; each draws one stratified resample from ``rng`` (as
    :func:`stratified_bootstrap_ci` would) and every statistic is evaluated on that same resample. So
    a seed gives the same table whatever the dict order, and the first method's intervals equal
    :func:`stratified_bootstrap_ci` with a fresh generator of that seed.
    """
    if not methods:
        raise ValueError("methods are empty: nothing to aggregate")
    _check_bootstrap(n_resamples, level)
    chosen = {"iqm": iqm, "mean": mean_score} if statistics is None else dict(statistics)
    return {
        method: _bootstrap(_as_tasks(methods[method]), chosen, rng, n_resamples, level) for method in sorted(methods)
    }

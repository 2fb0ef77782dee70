"""Statistics for the report: percentile bootstrap over seeds, and pivots of the results table.

Every number the report states about a method is a mean over independent runs (seeds) with a
percentile-bootstrap confidence interval: the seeds are resampled with replacement, the mean is
recomputed for each resample, and the interval is the ``(1 - level)/2`` and ``(1 + level)/2``
quantiles of those means. The resampling is vectorised as a multinomial count matrix times the
data, so a whole learning curve (seeds × iterations) costs one matrix product. Missing values
(NaN) are skipped: a resample's mean is taken over the seeds it drew that have a value there.

The results table is the runner's long format (one row per method, demonstration, seed,
iteration; see :mod:`salrl.reporting.claims`); :func:`pivot` turns one (method, demo, column)
of it into a ``(n_seeds, n_iterations)`` array.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

__all__ = [
    "Pivot",
    "average_ranks",
    "bootstrap_ci",
    "bootstrap_diff_ci",
    "final_values",
    "pivot",
    "seed_column",
    "spearman",
    "trimmed_mean",
    "values_at_samples",
]

SEED_COLUMNS = ("seed", "seed_index")
"""Accepted names of the seed column, in order of preference (the runner's key column is ``seed_index``)."""


def trimmed_mean(values: np.ndarray, proportion: float, axis: int = -1) -> np.ndarray:
    """The mean along ``axis`` of what is left once ⌊proportion·n⌋ values are cut from each end (NaN if empty).

    The same partition and mean as ``scipy.stats.trim_mean``, hence the same bits, without importing
    ``scipy.stats`` (two seconds of every command's start-up on a small machine for two functions).
    """
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return np.asarray(np.nan)
    n = values.shape[axis]
    low = int(proportion * n)
    high = n - low
    if low > high:
        raise ValueError(f"cannot cut {proportion!r} of the values from each end")
    kept = [slice(None)] * values.ndim
    kept[axis] = slice(low, high)
    return np.mean(np.partition(values, (low, high - 1), axis)[tuple(kept)], axis=axis)


def average_ranks(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Ranks 1..n along ``axis``, ties sharing the mean of their ranks, NaN for a slice holding a NaN: what
    ``scipy.stats.rankdata`` gives (its ``average`` method; ranks are half-integers, so the same bits)."""
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    n = x.shape[-1]
    order = np.argsort(x, axis=-1, kind="mergesort")
    ordered = np.take_along_axis(x, order, axis=-1)
    new = np.ones(x.shape, dtype=bool)  # where a run of equal values starts, in sorted order
    new[..., 1:] = ordered[..., 1:] != ordered[..., :-1]
    ends = np.ones(x.shape, dtype=bool)
    ends[..., :-1] = new[..., 1:]
    position = np.broadcast_to(np.arange(n), x.shape)
    first = np.maximum.accumulate(np.where(new, position, 0), axis=-1)
    last = np.minimum.accumulate(np.where(ends, position, n)[..., ::-1], axis=-1)[..., ::-1]
    ranks = np.empty(x.shape)
    np.put_along_axis(ranks, order, 0.5 * (first + last) + 1.0, axis=-1)
    ranks[np.isnan(x).any(axis=-1)] = np.nan
    return np.moveaxis(ranks, -1, axis)


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's ρ of two equal-length 1-d samples: Pearson's r of their average ranks, computed as
    ``scipy.stats.spearmanr`` computes it (``np.corrcoef`` of the stacked ranks), hence the same bits."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"spearman needs two 1-d samples of one length, got shapes {x.shape} and {y.shape}")
    ranks = np.column_stack((average_ranks(x), average_ranks(y)))
    return float(np.corrcoef(ranks, rowvar=False)[1, 0])


def _resample_means(values: np.ndarray, rng: np.random.Generator, n_resamples: int) -> np.ndarray:
    """(n_resamples, n_points) bootstrap means of the rows (seeds) of a 2-d array, NaN-aware."""
    n = values.shape[0]
    counts = rng.multinomial(n, np.full(n, 1.0 / n), size=n_resamples).astype(float)
    present = ~np.isnan(values)
    filled = np.where(present, values, 0.0)
    # Σ_j counts[:, j]·x_j one seed at a time, in seed order, rather than a matrix product: the BLAS sums in an
    # order that follows the CPU, so an interval (and a verdict at its edge) could differ between machines in
    # its last bits. Element-wise products and sums are rounded the same everywhere.
    total = np.zeros((n_resamples, values.shape[1]))
    term = np.empty_like(total)
    for j in range(n):
        total += np.multiply(counts[:, j, None], filled[j], out=term)
    if present.all():  # every weight is Σ_j c_j = n, exactly (small integers)
        return total / n
    weight = np.zeros_like(total)
    for j in range(n):
        weight += np.multiply(counts[:, j, None], present[j], out=term)
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / weight


def _as_2d(values: np.ndarray | list[float]) -> tuple[np.ndarray, bool]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        return arr[:, None], True
    if arr.ndim == 2:
        return arr, False
    raise ValueError(f"values must be 1-d (n_seeds,) or 2-d (n_seeds, n_points), got shape {arr.shape}")


def _check(arr: np.ndarray, n_resamples: int, level: float) -> None:
    if arr.shape[0] == 0:
        raise ValueError("bootstrap needs at least one seed, got none")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be at least 1, got {n_resamples}")


def _nanmean0(arr: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(arr, axis=0)


def _quantiles(means: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    alpha = (1.0 - level) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns give NaN
        lo, hi = np.nanquantile(means, [alpha, 1.0 - alpha], axis=0)
    return lo, hi


def bootstrap_ci(
    values_by_seed: np.ndarray | list[float],
    rng: np.random.Generator,
    n_resamples: int = 2000,
    level: float = 0.95,
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    """Mean over seeds and its percentile-bootstrap confidence interval.

    ``values_by_seed`` is ``(n_seeds,)`` (returns three floats) or ``(n_seeds, n_points)``, e.g.
    a learning curve per seed (returns three ``(n_points,)`` arrays, one interval per point).
    NaNs are skipped; a point with no value at all gives NaN. One seed gives ``lo = hi = mean``.
    """
    arr, one_d = _as_2d(values_by_seed)
    _check(arr, n_resamples, level)
    mean = _nanmean0(arr)
    lo, hi = _quantiles(_resample_means(arr, rng, n_resamples), level)
    if one_d:
        return float(mean[0]), float(lo[0]), float(hi[0])
    return mean, lo, hi


def bootstrap_diff_ci(
    a: np.ndarray | list[float],
    b: np.ndarray | list[float],
    rng: np.random.Generator,
    n_resamples: int = 2000,
    level: float = 0.95,
    paired: bool = False,
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    """Difference of means ``mean(a) - mean(b)`` over seeds with a percentile-bootstrap interval.

    Unpaired (default): the seeds of ``a`` and of ``b`` are resampled independently (two groups of
    independent runs, possibly of different sizes). ``paired=True``: ``a`` and ``b`` must have the
    same shape and the per-seed differences are bootstrapped (one run measured twice).
    """
    a2, one_d = _as_2d(a)
    b2, one_d_b = _as_2d(b)
    if one_d != one_d_b or a2.shape[1] != b2.shape[1]:
        raise ValueError(f"a and b must have the same number of points, got shapes {np.shape(a)} and {np.shape(b)}")
    if paired:
        if a2.shape != b2.shape:
            raise ValueError(f"paired bootstrap needs equal shapes, got {a2.shape} and {b2.shape}")
        return bootstrap_ci(a2[:, 0] - b2[:, 0] if one_d else a2 - b2, rng, n_resamples, level)
    _check(a2, n_resamples, level)
    _check(b2, n_resamples, level)
    diff = _nanmean0(a2) - _nanmean0(b2)
    means = _resample_means(a2, rng, n_resamples) - _resample_means(b2, rng, n_resamples)
    lo, hi = _quantiles(means, level)
    if one_d:
        return float(diff[0]), float(lo[0]), float(hi[0])
    return diff, lo, hi


# --------------------------------------------------------------------------------------------
# Pivots of the long-format results table
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pivot:
    """One (method, demo, column) of the results as a seeds × iterations array."""

    seeds: np.ndarray
    """(n_seeds,) seed indices, ascending."""
    iterations: np.ndarray
    """(n_iterations,) iteration numbers, ascending (0 = the initial policy)."""
    values: np.ndarray
    """(n_seeds, n_iterations) float values; NaN where a (seed, iteration) has no row."""

    @property
    def empty(self) -> bool:
        return self.values.size == 0


def seed_column(table: pa.Table) -> str:
    """Name of the seed column of ``table`` (``seed``, or the runner's ``seed_index``)."""
    for name in SEED_COLUMNS:
        if name in table.column_names:
            return name
    raise ValueError(f"the results table has no seed column (expected one of {SEED_COLUMNS})")


def _select(table: pa.Table, method: str, demo: str | None) -> pa.Table:
    if method == "rl" and demo is None:
        demo = "none"
    mask = pc.equal(table.column("method"), method)
    if demo is not None:
        mask = pc.and_(mask, pc.equal(table.column("demo"), demo))
    return table.filter(mask)


def _to_float(column: pa.ChunkedArray) -> np.ndarray:
    if pa.types.is_integer(column.type) or pa.types.is_boolean(column.type):
        column = pc.cast(column, pa.float64())
    return np.asarray(column.to_numpy(zero_copy_only=False), dtype=float)


def pivot(table: pa.Table, method: str, demo: str | None, column: str) -> Pivot:
    """``column`` of the rows of ``(method, demo)`` as a (seeds × iterations) array.

    ``demo`` ``None`` for ``rl`` means ``"none"``. An absent (method, demo) gives an empty pivot;
    an absent column, or two rows for one (seed, iteration), raises ``ValueError``.
    """
    if column not in table.column_names:
        raise ValueError(f"the results table has no column {column!r}")
    sub = _select(table, method, demo)
    seeds_raw = _to_float(sub.column(seed_column(table))).astype(np.int64)
    iters_raw = _to_float(sub.column("iteration")).astype(np.int64)
    values_raw = _to_float(sub.column(column))
    seeds, seed_pos = np.unique(seeds_raw, return_inverse=True)
    iterations, iter_pos = np.unique(iters_raw, return_inverse=True)
    values = np.full((seeds.size, iterations.size), np.nan)
    if np.any(np.bincount(seed_pos * max(iterations.size, 1) + iter_pos) > 1):
        raise ValueError(f"{method}/{demo}: more than one row for a (seed, iteration)")
    values[seed_pos, iter_pos] = values_raw
    return Pivot(seeds=seeds, iterations=iterations, values=values)


def final_values(table: pa.Table, method: str, demo: str | None, column: str) -> tuple[int, np.ndarray]:
    """``(last iteration, (n_seeds,) values there)`` of one (method, demo, column)."""
    p = pivot(table, method, demo, column)
    if p.empty:
        raise LookupError(f"no rows for method {method!r} with demonstration {demo!r}")
    return int(p.iterations[-1]), p.values[:, -1]


def values_at_samples(
    table: pa.Table, method: str, demo: str | None, column: str, samples: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per seed, ``column`` at the last iteration whose ``trajectories`` is at most ``samples``.

    Returns ``(values, trajectories)``, both ``(n_seeds,)``: the latest policy each seed had
    produced with no more than that many environment trajectories (NaN if none had).
    """
    traj = pivot(table, method, demo, "trajectories")
    vals = pivot(table, method, demo, column)
    if traj.empty:
        raise LookupError(f"no rows for method {method!r} with demonstration {demo!r}")
    ok = traj.values <= samples
    n_seeds, n_iter = ok.shape
    # index of the last True per row, -1 if none
    last = np.where(ok.any(axis=1), n_iter - 1 - np.argmax(ok[:, ::-1], axis=1), -1)
    rows = np.arange(n_seeds)
    safe = np.maximum(last, 0)
    out = np.where(last >= 0, vals.values[rows, safe], np.nan)
    used = np.where(last >= 0, traj.values[rows, safe], np.nan)
    return out, used

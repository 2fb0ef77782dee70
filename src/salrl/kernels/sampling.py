"""Scalar helpers shared by the compiled kernels and the Python paths (random integers, eq. 8)."""

from __future__ import annotations

from numba import njit

__all__ = ["uniform_int", "eq8_learning_rate"]


@njit(cache=True, nogil=True)
def uniform_int(u, n):
    """A uniform integer in [0, n) from one uniform draw ``u = rng.random()``.

    Numba's ``Generator.integers`` costs ~70 ns a call, ten times ``random()``; with n ≤ a few
    hundred the bias of the floor is below 1e-13. It takes the draw, not the Generator, so that
    calling it in a hot loop passes no reference-counted object. Every path that draws a uniform
    integer (kernels, Gymnasium environment, Python engines) uses it, so they draw identically.
    """
    return min(int(u * n), n - 1)


@njit(cache=True, nogil=True)
def eq8_learning_rate(t, alpha0, decay, alpha_min):
    """Eq. 8: α_t = max(α_min, α0 · decay^(t−1)) for the learner's step t ≥ 1 (scalars only)."""
    return max(alpha_min, alpha0 * decay ** (t - 1))

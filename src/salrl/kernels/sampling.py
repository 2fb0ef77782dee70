"""Random-number helpers shared by the compiled kernels and the Python paths."""

from __future__ import annotations

from numba import njit

__all__ = ["uniform_int"]


@njit(cache=True, nogil=True)
def uniform_int(u, n):
    """A uniform integer in [0, n) from one uniform draw ``u = rng.random()``.

    Numba's ``Generator.integers`` costs ~70 ns a call, ten times ``random()``; with n ≤ a few
    hundred the bias of the floor is below 1e-13. It takes the draw, not the Generator, so that
    calling it in a hot loop passes no reference-counted object. Every path that draws a uniform
    integer (kernels, Gymnasium environment, Python engines) uses it, so they draw identically.
    """
    return min(int(u * n), n - 1)

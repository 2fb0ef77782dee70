"""Cheap fake unit functions for testing :mod:`salrl.experiments.runner`.

They live in the package, not in ``tests/``, so that worker processes started with ``spawn`` (and
Dask workers) can import them by name.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import pyarrow as pa

from salrl.experiments.runner import Unit, UnitResult

__all__ = ["FAIL_AT_SEED_INDEX", "failing_unit", "fake_unit", "interrupting_unit", "pid_unit"]

FAIL_AT_SEED_INDEX = 2
"""``failing_unit`` and ``interrupting_unit`` raise on units with this seed index."""


def fake_unit(unit: Unit, config: Mapping[str, Any], seed_sequence: np.random.SeedSequence) -> UnitResult:
    """``config["n_iterations"]`` rows of random draws and a small random "policy", all from the seed."""
    rng = np.random.default_rng(seed_sequence)
    n = int(config["n_iterations"])
    iteration = np.arange(n, dtype=np.int64)[::-1]  # deliberately unsorted: the runner sorts
    rows = pa.table(
        {
            "method": pa.array([unit.method] * n, type=pa.string()),
            "demo": pa.array([unit.demo] * n, type=pa.string()),
            "seed": pa.array([unit.seed_index] * n, type=pa.int64()),
            "iteration": iteration,
            "performance": rng.normal(size=n) * float(config.get("scale", 1.0)),
            "draw": rng.integers(0, 2**31, size=n),
        }
    )
    policy = rng.integers(0, int(config.get("n_actions", 3)), size=(4, 5)).astype(np.int64)
    return UnitResult(rows=rows, arrays={"policy": policy, "q": rng.random((4, 5))})


def interrupting_unit(unit: Unit, config: Mapping[str, Any], seed_sequence: np.random.SeedSequence) -> UnitResult:
    """Like :func:`fake_unit`, but raises ``KeyboardInterrupt`` on seed index ``FAIL_AT_SEED_INDEX``."""
    if unit.seed_index == FAIL_AT_SEED_INDEX:
        raise KeyboardInterrupt
    return fake_unit(unit, config, seed_sequence)


def failing_unit(unit: Unit, config: Mapping[str, Any], seed_sequence: np.random.SeedSequence) -> UnitResult:
    """Like :func:`fake_unit`, but raises ``ValueError`` on seed index ``FAIL_AT_SEED_INDEX``."""
    if unit.seed_index == FAIL_AT_SEED_INDEX:
        raise ValueError("boom")
    return fake_unit(unit, config, seed_sequence)


def pid_unit(unit: Unit, config: Mapping[str, Any], seed_sequence: np.random.SeedSequence) -> UnitResult:
    """:func:`fake_unit`, with the id of the process that computed it in its arrays (``pid``)."""
    result = fake_unit(unit, config, seed_sequence)
    return UnitResult(rows=result.rows, arrays={**result.arrays, "pid": np.array(os.getpid())})

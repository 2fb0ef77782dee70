"""SAL's history (Algorithm 2): AL's per-iteration record extended with the buffer and its target μ_D(i)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from salrl.al.history import HISTORY_FORMAT, HISTORY_VERSION, ApprenticeshipResult, IterationRecord, PolicyReport
from salrl.data.formats import FormatError, read_npz_header
from salrl.sal.buffer import TrajectoryBuffer
from salrl.utils import norm

__all__ = ["BUFFER_COLUMNS", "SALIterationRecord", "SALResult", "load_history"]

BUFFER_COLUMNS = ("buffer_replaced", "buffer_original_fraction", "buffer_mean_measure", "buffer_left_range_fraction")
"""The buffer diagnostics every SAL record carries (docs/results.md)."""


@dataclass(frozen=True, eq=False)
class SALIterationRecord(IterationRecord):
    """One iteration of Algorithm 2: AL's record, the buffer's μ_D(i) that the κ's were computed against, and the
    buffer's state after the iteration."""

    target_mu: np.ndarray = field(default_factory=lambda: np.empty(0))
    """μ_D(i) of the buffer (μ_D(0) at iteration 0)."""
    buffer: dict[str, float] = field(default_factory=dict)
    """:data:`BUFFER_COLUMNS`: trajectories replaced this iteration, share still from 𝒯_D, mean M_τ, share that
    left the range."""


@dataclass(eq=False)
class SALResult(ApprenticeshipResult):
    """The history of one SAL run, and its final buffer (not saved by :meth:`save`)."""

    history: list[SALIterationRecord]  # type: ignore[assignment]
    buffer: TrajectoryBuffer | None = None
    algorithm: ClassVar[str] = "sal"
    method_names: ClassVar[dict[str, str]] = {"rl": "sal-rl", "proj": "sal-proj", "pfp": "sal"}

    def _row(self, record: IterationRecord, report: PolicyReport) -> dict[str, Any]:
        assert isinstance(record, SALIterationRecord)
        row = super()._row(record, report)
        row["fe_distance_buffer"] = norm(report.mu - record.target_mu)
        return row | {key: record.buffer.get(key, np.nan) for key in BUFFER_COLUMNS}

    def _arrays(self) -> dict[str, np.ndarray]:
        arrays = super()._arrays()
        arrays["target_mu"] = np.stack([r.target_mu for r in self.history])
        for key in BUFFER_COLUMNS:
            arrays[f"buffer__{key}"] = np.array([r.buffer.get(key, np.nan) for r in self.history], dtype=np.float64)
        return arrays

    @classmethod
    def _from_arrays(cls, header: dict[str, Any], a: dict[str, np.ndarray]) -> SALResult:
        history = []
        for i in range(a["iteration"].shape[0]):
            buffer = {key: float(a[f"buffer__{key}"][i]) for key in BUFFER_COLUMNS}
            buffer["buffer_replaced"] = int(buffer["buffer_replaced"])
            history.append(SALIterationRecord(**cls._record_fields(a, i), target_mu=a["target_mu"][i], buffer=buffer))
        return cls(demo_mu=a["demo_mu"], history=history, config=header["config"], n_actions=int(header["n_actions"]))


def load_history(path: str | os.PathLike[str]) -> ApprenticeshipResult:
    """An AL or a SAL history written by ``result.save(path)`` (``salrl train`` writes ``history.npz``)."""
    kinds: dict[str, type[ApprenticeshipResult]] = {"al": ApprenticeshipResult, "sal": SALResult}
    algorithm = read_npz_header(path, HISTORY_FORMAT, HISTORY_VERSION).get("algorithm")
    if algorithm not in kinds:
        raise FormatError(f"{path}: unknown algorithm {algorithm!r} in the history header")
    return kinds[algorithm].load(path)

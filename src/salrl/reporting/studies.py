"""Each study's report: its claims (verdicts computed from its data) and its figures, from its folder alone.

A reporter reads what a study wrote into its folder and returns a :class:`StudyReport`; it never runs a method.
Its bootstrap draws from the generator it is given (derived from the base seed and the study's name), so reports
are reproducible and never share randomness with learning.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow.parquet as pq

from salrl.experiments.corridor import CorridorStudyResult
from salrl.experiments.studies import STUDIES
from salrl.reporting.advantage import advantage_statements, robustness_statements
from salrl.reporting.benchmark import report_benchmark
from salrl.reporting.claims import Claim, evaluate_claims, normalise_claim
from salrl.reporting.continuous import report_continuous
from salrl.reporting.corridor_claims import corridor_claims
from salrl.reporting.corridor_figures import CORRIDOR_FIGURES, corridor_drawing
from salrl.reporting.figures import FIGURES, SharedDrawing, figure_key, reuse_or_draw, write_figures
from salrl.reporting.flight import FLIGHT_CAPTION, FLIGHT_STEM, write_flight
from salrl.reporting.robustness import report_robustness

__all__ = ["REPORTERS", "StudyReport", "report_corridor", "report_order", "report_quadrotor"]


@dataclass
class StudyReport:
    """What one study's report holds."""

    study: str
    title: str
    claims: list[Claim] | list[dict[str, Any]]
    figures: list[Path] = field(default_factory=list)
    captions: dict[str, str] = field(default_factory=dict)
    """Figure stem → caption."""
    sections: list[dict[str, Any]] = field(default_factory=list)
    """Extra sections: ``{"title", "text", "figures"}``."""
    manifest: dict[str, Any] | None = None

    def claims_json(self) -> list[dict[str, Any]]:
        return [normalise_claim(c) for c in self.claims]

    @classmethod
    def read(cls, study_dir: Path) -> StudyReport:
        """The report a previous run wrote into ``study_dir`` (its claims.json), for the index."""
        payload = json.loads((Path(study_dir) / "claims.json").read_text(encoding="utf-8"))
        name = Path(study_dir).name
        title = STUDIES[name].title if name in STUDIES else name
        return cls(name, title, list(payload["claims"]))


def _manifest(study_dir: Path) -> dict[str, Any]:
    path = Path(study_dir) / "manifest.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


def report_quadrotor(study_dir: Path, rng: np.random.Generator, *, workers: int = 1) -> StudyReport:
    """The claims, Figures 3-7 and 4.2 with the fair baselines, and the plain statements of the quadrotor study
    (``workers`` > 1: a helper process draws a share of the figures)."""
    study_dir = Path(study_dir)
    manifest = _manifest(study_dir)
    claims_rng, figures_rng = rng.spawn(2)
    results = pq.read_table(study_dir / "results.parquet")
    claims = evaluate_claims(results, manifest, claims_rng)
    figures = write_figures(study_dir, figures_rng, workers=workers)
    flight_key = figure_key([study_dir / "traces.npz", study_dir / "manifest.json"], FLIGHT_STEM)
    flight_drawing = SharedDrawing(_draw_flight, (study_dir,), workers)
    flight = reuse_or_draw(study_dir / "figures", flight_key, flight_drawing, ".drawn-flight.json")
    advantage_path = study_dir / "advantage.json"
    advantage = json.loads(advantage_path.read_text(encoding="utf-8")) if advantage_path.is_file() else None
    sections: list[dict[str, Any]] = [
        {"title": "What SAL's advantage is made of", "text": "\n\n".join(
            advantage_statements(results, manifest, advantage, claims)), "figures": []},
        {"title": "How fragile each verdict is", "text": "\n\n".join(robustness_statements(study_dir)),
         "figures": []},
        {"title": "See the policies fly", "text": "Fig. 3's trajectories as an animation, 20 steps a second.",
         "figures": flight},
    ]  # fmt: skip
    captions = {**FIGURES, FLIGHT_STEM: FLIGHT_CAPTION}
    return StudyReport("quadrotor", STUDIES["quadrotor"].title, claims, figures, captions, sections, manifest=manifest)


def _draw_flight(study_dirs: Sequence[Path]) -> list[Path]:
    """The flight animation of each study folder (a :class:`SharedDrawing` of one item)."""
    return [path for study_dir in study_dirs for path in write_flight(study_dir)]


def report_corridor(study_dir: Path, rng: np.random.Generator, *, workers: int = 1) -> StudyReport:
    """The corridor's claims and Figures 3.3-3.8, from ``study_dir``'s study.npz and results.parquet (``workers``
    > 1: the figures are drawn by several processes)."""
    study_dir = Path(study_dir)
    result = CorridorStudyResult.load(study_dir / "study.npz", pq.read_table(study_dir / "results.parquet"))
    claims_rng, figures_rng = rng.spawn(2)
    claims = corridor_claims(result, claims_rng)
    key = figure_key([study_dir / "study.npz", study_dir / "results.parquet"], "corridor-figures",
                     figures_rng.bit_generator.state)  # fmt: skip
    drawing = corridor_drawing(result, study_dir / "figures", figures_rng, workers=workers)
    figures = reuse_or_draw(study_dir / "figures", key, drawing)
    manifest = _manifest(study_dir)
    return StudyReport(
        "corridor", STUDIES["corridor"].title, claims, figures, dict(CORRIDOR_FIGURES), manifest=manifest
    )


class Reporter(Protocol):
    """A study's reporter: its claims, figures and report from ``study_dir``; ``rng`` is the reporting stream
    (never the learning one); ``workers`` bounds the processes it may use for its figures."""

    def __call__(self, study_dir: Path, rng: np.random.Generator, *, workers: int = 1) -> Any: ...


REPORTERS: dict[str, Reporter] = {
    "quadrotor": report_quadrotor,
    "corridor": report_corridor,
    "robustness": report_robustness,
    "benchmark": report_benchmark,
    "continuous": report_continuous,
}
"""Every study's reporter; :func:`report_order` puts robustness first, as the quadrotor report reads its table."""


def report_order(studies: tuple[str, ...] | list[str]) -> list[str]:
    """``studies`` in the order their reports must be written (robustness before the quadrotor)."""
    return sorted(studies, key=lambda name: name != "robustness")

"""``salrl reproduce``: run the chosen studies, each into its own folder, then report on each and on all.

Output layout (docs/results.md)::

    OUT/report.html, report.md, claims.json     every study present: its claims, linked to its own report
    OUT/<study>/run-config.json, units/          the study's resume state (one run owns one study folder)
    OUT/<study>/results.parquet, manifest.json   its results and the run's provenance
    OUT/<study>/figures/, claims.json, report.md, report.html

Studies never share a folder, so one study's ``--force`` leaves the others alone. Every selected study's
configuration is resolved (and every ``--set`` key checked, the other studies' included) before anything is run
or written.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from salrl.experiments.runner import warm_workers
from salrl.experiments.studies import STUDIES, THESIS_STUDIES
from salrl.processes import stop_worker_image
from salrl.seeding import check_seed, derive_seed
from salrl.settings import Config, apply_overrides

if TYPE_CHECKING:
    from salrl.reporting.studies import StudyReport

__all__ = ["CHOICES", "ReproduceOptions", "ReproduceSummary", "reproduce", "resolve_configs", "split_sets"]

CHOICES = (*STUDIES, "all", "everything")
"""What ``salrl reproduce`` accepts: one study, ``all`` (the thesis's studies) or ``everything``."""

FLAT_LAYOUT_MARKERS = ("run-config.json", "results.parquet", "units")
"""Names at the top of ``--out`` that mark the old flat layout (one study's files, no study folders)."""


@dataclass(frozen=True)
class ReproduceOptions:
    """The command's options, validated before anything runs or is written."""

    study: str = "all"
    out: Path = Path("results")
    seeds: int | None = None
    """Seeds per method and demonstration; None: 10, or 2 with ``quick``."""
    iterations: int | None = None
    """AL/SAL iterations and RL phases of the quadrotor study; None: its configuration's (20, 5 with ``quick``)."""
    workers: int = 2
    backend: str = "local"
    scheduler: str | None = None
    sets: tuple[str, ...] = ()
    quick: bool = False
    force: bool = False
    base_seed: int = 0
    progress: bool = True
    tasks: tuple[str, ...] | None = None
    """The benchmark's tasks (``--tasks``); None: its configuration's."""
    methods: tuple[str, ...] | None = None
    """The benchmark's methods (``--methods``); None: its configuration's."""

    def __post_init__(self) -> None:
        if self.study not in CHOICES:
            raise ValueError(f"study must be one of {', '.join(CHOICES)}, got {self.study!r}")
        if self.seeds is not None and self.seeds < 1:
            raise ValueError(f"--seeds must be at least 1, got {self.seeds}")
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers}")
        if self.backend not in ("local", "dask"):
            raise ValueError(f"--backend must be 'local' or 'dask', got {self.backend!r}")
        if self.scheduler is not None and self.backend != "dask":
            raise ValueError("--scheduler only applies with --backend dask")
        if self.iterations is not None and self.iterations < 1:
            raise ValueError(f"--iterations must be at least 1, got {self.iterations}")
        check_seed(self.base_seed, "--base-seed")
        for flag, value in (("--tasks", self.tasks), ("--methods", self.methods)):
            if value is not None and "benchmark" not in self.studies:
                raise ValueError(f"{flag} applies to the benchmark study: run 'salrl reproduce benchmark {flag} ...'")

    @property
    def studies(self) -> tuple[str, ...]:
        if self.study == "all":
            return THESIS_STUDIES
        if self.study == "everything":
            return tuple(STUDIES)
        return (self.study,)


@dataclass
class ReproduceSummary:
    out: Path
    reports: list[StudyReport] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    report: Path | None = None

    @property
    def claims(self) -> list[dict[str, Any]]:
        return [claim for report in self.reports for claim in report.claims_json()]

    @property
    def figures(self) -> list[Path]:
        return [path for report in self.reports for path in report.figures]


def split_sets(sets: Sequence[str]) -> dict[str, list[str]]:
    """``--set`` pairs by study: ``<study>.key=value`` goes to that study, anything else to the quadrotor's."""
    out: dict[str, list[str]] = {name: [] for name in STUDIES}
    for pair in sets:
        head, dot, rest = pair.partition(".")
        if dot and head in STUDIES:
            out[head].append(rest)
        else:
            out["quadrotor"].append(pair)
    return out


def resolve_configs(options: ReproduceOptions) -> dict[str, Config]:
    """Every study's configuration with its ``--set`` overrides, the studies not run included, so that a bad
    key for any of them fails before anything is written."""
    sets = split_sets(options.sets)
    if options.iterations is not None:
        sets["quadrotor"].append(f"al.iterations={options.iterations}")
    for key, value in (("tasks", options.tasks), ("methods", options.methods)):
        if value is not None:
            sets["benchmark"].append(f"{key}={','.join(value)}")
    configs = {}
    for name, study in STUDIES.items():
        label = "" if name == "quadrotor" else f"{name}."
        configs[name] = apply_overrides(study.default(options.quick), sets[name], label=label)
    return configs


def _check_layout(out: Path) -> None:
    """Refuse a results folder of the old flat layout (one study's files at the top)."""
    found = [name for name in FLAT_LAYOUT_MARKERS if (out / name).exists()]
    if found:
        raise ValueError(
            f"{out} holds results in the old flat layout ({', '.join(found)} at its top); each study now has its own "
            f"folder ({out}/quadrotor/, {out}/corridor/): move those files into {out}/quadrotor/ or use another --out"
        )


def reproduce(options: ReproduceOptions) -> ReproduceSummary:
    """Run the chosen studies (resumably), then each study's figures, claims and report, then the index."""
    configs = resolve_configs(options)
    _check_layout(options.out)
    summary = ReproduceSummary(out=options.out)
    runner = {"workers": options.workers, "backend": options.backend, "scheduler": options.scheduler,
              "force": options.force, "progress": options.progress}  # fmt: skip
    # One pool for every study (and every robustness reading): its workers import salrl and load the compiled
    # kernels once, not once per study. It stops before the report, whose one drawing helper takes its place.
    with warm_workers(options.workers) if options.backend == "local" else nullcontext():
        for name in options.studies:
            study = STUDIES[name]
            seeds = options.seeds or (study.quick_seeds if options.quick else study.default_seeds)
            started = time.perf_counter()
            study.run(configs[name], options.out / name, seeds, options.base_seed, **runner)
            summary.seconds[name] = time.perf_counter() - started
    stop_worker_image()  # every worker has exited: the image they were forked from goes too (its memory)
    started = time.perf_counter()
    from salrl.reporting.drawing import drawing_helper  # noqa: PLC0415  (no matplotlib: the helper starts first)

    with drawing_helper(options.workers > 1) as drawing:
        # The report's modules (matplotlib among them) are imported here, not at start-up: a refused or listing
        # command never pays for them, the report's time includes them, and the helper imports its own meanwhile.
        from salrl.reporting.report import write_index, write_study_report  # noqa: PLC0415
        from salrl.reporting.studies import REPORTERS, report_order  # noqa: PLC0415

        # Every study's claims first (its figures are queued meanwhile), then every figure at once, then the
        # reports, which embed the figures.
        order = report_order(options.studies)
        for name in order:
            rng = np.random.default_rng(derive_seed(options.base_seed, "report", name))
            summary.reports.append(REPORTERS[name](options.out / name, rng, workers=options.workers))
        if drawing is not None:
            drawing.finish()
    for name, report in zip(order, summary.reports, strict=True):
        write_study_report(options.out / name, report)
    summary.report = write_index(options.out, _present_reports(options.out, summary.reports))
    summary.seconds["report"] = time.perf_counter() - started
    return summary


def _present_reports(out: Path, fresh: list[StudyReport]) -> list[StudyReport]:
    """The reports of this run and of every other study already reported in ``out`` (the index links them all)."""
    from salrl.reporting.studies import StudyReport  # noqa: PLC0415

    by_name = {r.study: r for r in fresh}
    for name in STUDIES:
        if name not in by_name and (out / name / "claims.json").is_file():
            by_name[name] = StudyReport.read(out / name)
    return [by_name[name] for name in STUDIES if name in by_name]

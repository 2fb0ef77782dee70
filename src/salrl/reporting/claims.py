"""The thesis's claims about its results (Part I Section VI, Chapter 5), checked against our data.

Each claim is a short quotation or paraphrase of the seed with a section reference, the numbers
we measured (means over seeds with percentile-bootstrap 95 % intervals, :mod:`.stats`), a
verdict, and the rule that computed it. Verdicts are one of ``holds``, ``does not hold`` and
``inconclusive``; a rule is always stated in terms of those intervals, never by eye. Performance
is M of eq. 9, **lower is better**; "surpasses" means a lower M. "Final" means the last iteration
in the results (20 by default); the demonstrations' M are the fixed numbers of the manifest.

The input is the runner's long-format table ``results.parquet`` (one row per method, demo, seed,
iteration) and its ``manifest.json``; see the module docstring of :mod:`salrl.reporting.report`.
Claims of other studies (the corridor of Chapter 3) can be given as plain dicts with the same
keys as :class:`Claim` and are accepted by :func:`claims_to_json` and the report.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from salrl.reporting.stats import (
    Pivot,
    bootstrap_ci,
    bootstrap_diff_ci,
    final_values,
    pivot,
    spearman,
)

__all__ = [
    "Claim",
    "ClaimSettings",
    "DOES_NOT_HOLD",
    "HOLDS",
    "INCONCLUSIVE",
    "VERDICTS",
    "equivalence",
    "non_inferiority",
    "non_superiority",
    "superiority",
    "claims_to_json",
    "evaluate_claims",
    "normalise_claim",
]

HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
INCONCLUSIVE = "inconclusive"
VERDICTS = (HOLDS, DOES_NOT_HOLD, INCONCLUSIVE)
CLAIM_KEYS = ("id", "section", "claim", "measured", "verdict", "rule")


@dataclass
class Claim:
    """One checked claim. ``measured`` maps names to numbers or ``{"mean", "lo", "hi"}`` dicts."""

    id: str
    section: str
    claim: str
    measured: dict[str, Any]
    verdict: str
    rule: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"claim {self.id}: verdict must be one of {VERDICTS}, got {self.verdict!r}")


@dataclass(frozen=True)
class ClaimSettings:
    """Every number a verdict depends on, fixed before any data is read; the report prints each rule with them.

    The rules test intervals against these margins, so each can fail: on data where a claim's effect is absent
    (or, for a non-superiority claim, just beyond its margin) a rule says ``holds`` only when a one-sided
    {level} interval misses, about (1 − level)/2 = 2.5 % of the time (checked by simulation in the tests).
    """

    level: float = 0.95
    """Confidence level of every bootstrap interval."""
    n_resamples: int = 2000
    """Bootstrap resamples."""
    margin: float = 0.02
    """Non-superiority margin δ of C1 and C6 (one margin for both): a method "outperforms" a demonstration only
    if its M is lower by more than δ × the demonstration's M."""
    much: float = 0.05
    """C4's effect size: "much better" means an area under the M-vs-samples curve lower by more than this
    fraction of the baseline's area."""
    min_gap: float = 0.05
    """C5's guard: the bad and the good demonstration must differ by at least this fraction of the good one's M,
    or "almost as well as the good demonstration" cannot be told from "as well as the bad one"."""
    almost: float = 0.05
    """C5's non-inferiority margin: "almost as well" means M at most this fraction of the reference's M above it."""
    drift_from: float = 0.25
    """C7: drift is measured from iteration ⌈drift_from × I⌉ (at least 1) to the last iteration I, fixed in
    advance rather than at the curve's observed minimum."""
    close: float = 0.5
    """C7: SAL-Proj "stays close" to μ_D if its final ‖μ − μ_D‖ is below this fraction of the initial random
    policy's (iteration 0), against the original μ_D and the buffer's μ_D(i)."""
    alike: float = 0.05
    """C10's equivalence margin: SAL ends "alike" from both demonstrations if the difference of their final M
    lies within ± this fraction of the good demonstration's M."""
    few_replaced: float = 0.5
    """C8: "few" replaced means less than this fraction of the buffer (and fewer than with the bad
    demonstration)."""

    def __post_init__(self) -> None:
        if not 0.5 <= self.level < 1.0:
            raise ValueError(f"level must lie in [0.5, 1), got {self.level!r}")
        for name in ("margin", "much", "min_gap", "almost", "drift_from", "close", "alike", "few_replaced"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got {value!r}")


class _Missing(LookupError):
    """Data a claim needs is absent from the results."""


def _ci(mean: float | np.ndarray, lo: float | np.ndarray, hi: float | np.ndarray) -> dict[str, float]:
    # Called on one value per seed, where the bootstrap helpers return floats (or one-element arrays).
    return {"mean": float(mean), "lo": float(lo), "hi": float(hi)}


def _combine(verdicts: Iterable[str]) -> str:
    """All parts hold → holds; any part does not hold → does not hold; otherwise inconclusive."""
    vs = list(verdicts)
    if any(v == DOES_NOT_HOLD for v in vs):
        return DOES_NOT_HOLD
    if vs and all(v == HOLDS for v in vs):
        return HOLDS
    return INCONCLUSIVE


def _below(ci: Mapping[str, float], bound: float = 0.0) -> str:
    """Claimed: the quantity is below ``bound``. Holds if the CI is below it, fails if above."""
    if ci["hi"] < bound:
        return HOLDS
    if ci["lo"] > bound:
        return DOES_NOT_HOLD
    return INCONCLUSIVE


def _above(ci: Mapping[str, float], bound: float = 0.0) -> str:
    """Claimed: the quantity is above ``bound``; :func:`_below` mirrored."""
    return _below({"lo": -ci["hi"], "hi": -ci["lo"]}, -bound)


@dataclass(frozen=True)
class _Ctx:
    """What every claim reads: the results, the manifest, the bootstrap's randomness and settings."""

    results: pa.Table
    manifest: Mapping[str, Any]
    rng: np.random.Generator
    settings: ClaimSettings

    def demo_m(self, demo: str, column: str = "performance") -> float:
        try:
            return float(self.manifest["demonstrations"][demo][column])
        except (KeyError, TypeError, ValueError) as exc:
            raise _Missing(f"manifest has no demonstrations.{demo}.{column}") from exc

    def final(self, method: str, demo: str, column: str = "performance") -> tuple[int, np.ndarray]:
        try:
            it, vals = final_values(self.results, method, demo, column)
        except (LookupError, ValueError) as exc:
            raise _Missing(str(exc)) from exc
        if np.all(np.isnan(vals)):
            raise _Missing(f"{method}/{demo}: {column} is missing at the final iteration")
        return it, vals

    def curve(self, method: str, demo: str, column: str) -> Pivot:
        try:
            p = pivot(self.results, method, demo, column)
        except ValueError as exc:
            raise _Missing(str(exc)) from exc
        if p.empty:
            raise _Missing(f"no rows for method {method!r} with demonstration {demo!r}")
        return p

    def ci(self, values: np.ndarray) -> dict[str, float]:
        return _ci(*bootstrap_ci(values, self.rng, self.settings.n_resamples, self.settings.level))

    def diff(self, a: np.ndarray, b: np.ndarray) -> dict[str, float]:
        """mean(a) − mean(b), unpaired: ``a`` and ``b`` are independent groups of runs."""
        return _ci(*bootstrap_diff_ci(a, b, self.rng, self.settings.n_resamples, self.settings.level))

    def area(self, method: str, demo: str, column: str) -> tuple[np.ndarray, np.ndarray]:
        """Per seed, the mean of ``column`` over iterations 1..I (the area under the M-vs-samples curve divided
        by its length: iterations are equally spaced in samples), and the iterations used."""
        p = self.curve(method, demo, column)
        later = p.iterations >= 1
        if not later.any() or np.all(np.isnan(p.values[:, later])):
            raise _Missing(f"{method}/{demo} has no {column} after the initial policy")
        return np.nanmean(p.values[:, later], axis=1), p.iterations[later]

    def strongest_baseline(self, column: str) -> str:
        """The fair Q-learning baseline with the lowest mean area (the hardest one for SAL to beat), among those
        present; the choice is made on the baselines' own data before any comparison with SAL."""
        areas = {}
        for method in BASELINES:
            try:
                areas[method] = float(np.nanmean(self.area(method, "none", column)[0]))
            except _Missing:
                continue
        if not areas:
            raise _Missing("no Q-learning baseline in the results")
        return min(areas, key=areas.__getitem__)


def _pct(level: float) -> str:
    return f"{100 * level:g} %"


# --------------------------------------------------------------------------------------------
# The claims
# --------------------------------------------------------------------------------------------


#: Where in the thesis each claim is made (one place, used by the claims and by their fallbacks).
SECTIONS = {
    "C1": "VI.B, Fig. 5b/5d",
    "C2": "VI.B, Fig. 5a/5c",
    "C3": "VI.C, VII",
    "C4": "VI.C, Fig. 7, VII",
    "C4-fair": "VI.C, Fig. 7 (strongest fair baseline)",
    "C4-crash": "VI.C, Fig. 7 (tracking+crash)",
    "C4-fair-crash": "VI.C, Fig. 7 (strongest fair baseline, tracking+crash)",
    "C5": "VI.C, Fig. 6b, Fig. 7",
    "C5-fair": "VI.C, Fig. 7 (strongest fair baseline)",
    "C5-crash": "VI.C, Fig. 6b (tracking+crash)",
    "C6": "VI.C, Fig. 7",
    "C7": "VI.C, Fig. 6a/6c",
    "C8": "VI.C, Ch. 5 (Conclusion)",
    "C9": "VI.B, Fig. 5 caption",
    "C10": "VI.C, Fig. 7",
    "C11": "Ch. 4, Fig. 4.2",
}

#: The Q-learning baselines, the thesis's first; "fair" ones get AL/SAL's step-size restart or M's reward.
BASELINES = ("rl", "rl-restart", "rl-tracking")

#: The two readings of M every performance claim can be read under (results columns).
READINGS = {"performance": "tracking (eq. 10)", "performance_crash": "tracking+crash"}


# ---------------------------------------------------------------- the rules, on intervals only
def superiority(ci: Mapping[str, float], bound: float = 0.0) -> str:
    """ "Lower than ``bound``": holds if the whole CI is below it, does not hold if the whole CI is above it."""
    return _below(ci, bound)


def non_superiority(ci: Mapping[str, float], margin: float) -> str:
    """ "Not lower than 0 by more than ``margin``" for a difference d: holds if the CI lies above −margin
    (confidently not surpassing), does not hold if it lies below −margin (confidently surpassing)."""
    return _above(ci, -margin)


def non_inferiority(ci: Mapping[str, float], margin: float) -> str:
    """ "At most ``margin`` above 0" for a difference d (lower is better): holds if the CI lies below +margin,
    does not hold if it lies above it."""
    return _below(ci, margin)


def equivalence(ci: Mapping[str, float], margin: float) -> str:
    """ "Within ±``margin``": holds if the CI lies inside the band, does not hold if it lies entirely outside."""
    if -margin < ci["lo"] and ci["hi"] < margin:
        return HOLDS
    if ci["lo"] > margin or ci["hi"] < -margin:
        return DOES_NOT_HOLD
    return INCONCLUSIVE


def _reading(column: str) -> str:
    return READINGS.get(column, column)


# ---------------------------------------------------------------- the claims
def _c1(c: _Ctx, cid: str) -> Claim:
    measured: dict[str, Any] = {}
    parts = []
    for method in ("al-rl", "al-pfp"):
        for demo in ("bad", "good"):
            it, vals = c.final(method, demo)
            d_m = c.demo_m(demo)
            diff = c.ci(vals - d_m)
            measured[f"{method}_{demo}_final_M"] = c.ci(vals)
            measured[f"{method}_{demo}_minus_demo_M"] = diff
            parts.append(non_superiority(diff, c.settings.margin * d_m))
    measured["demo_good_M"] = c.demo_m("good")
    measured["demo_bad_M"] = c.demo_m("bad")
    measured["final_iteration"] = it
    return Claim(
        cid,
        SECTIONS[cid],
        "AL with or without the PFP method cannot outperform the demonstration (AL-RL and AL-PFP, both "
        "demonstrations).",
        measured,
        _combine(parts),
        f"Non-superiority with margin δ = {c.settings.margin:g}·M(demo) (shared with C6): for each of AL-RL and AL-PFP "
        f"with each demonstration, d = M(final) − M(demo) over seeds with a {_pct(c.settings.level)} bootstrap CI. "
        f"Holds if all four CIs lie above −δ; does not hold if any lies below −δ (that group outperforms its "
        f"demonstration by more than δ); else inconclusive.",
    )


def _c2(c: _Ctx, cid: str) -> Claim:
    measured: dict[str, Any] = {}
    parts = []
    for demo in ("bad", "good"):
        pfp_mean, _ = c.area("al-pfp", demo, "fe_distance")
        rl_mean, _ = c.area("al-rl", demo, "fe_distance")
        measured[f"al-pfp_{demo}_mean_fe_distance"] = c.ci(pfp_mean)
        measured[f"al-rl_{demo}_mean_fe_distance"] = c.ci(rl_mean)
        diff = c.diff(pfp_mean, rl_mean)
        measured[f"{demo}_pfp_minus_rl"] = diff
        parts.append(superiority(diff))
    return Claim(
        cid,
        SECTIONS[cid],
        "The feature expectations of the AL-PFP policies are generally more similar to the demonstration's than "
        "AL-RL's.",
        measured,
        _combine(parts),
        f"Per seed, ||μ − μ_D|| averaged over iterations 1..I; d = AL-PFP − AL-RL (unpaired bootstrap over seeds, "
        f"{_pct(c.settings.level)} CI). Holds if d's CI lies below 0 for both demonstrations; does not hold if it lies "
        f"above 0 for either; else inconclusive.",
    )


def _c3(c: _Ctx, cid: str) -> Claim:
    it, vals = c.final("sal", "bad")
    d_m = c.demo_m("bad")
    diff = c.ci(vals - d_m)
    measured = {"sal_bad_final_M": c.ci(vals), "demo_bad_M": d_m, "sal_minus_demo_M": diff, "final_iteration": it}
    return Claim(
        cid,
        SECTIONS[cid],
        "SAL with the bad demonstration surpasses the bad demonstration.",
        measured,
        superiority(diff),
        f"d = M(SAL, bad, final) − M(bad demo) over seeds, {_pct(c.settings.level)} bootstrap CI: holds if the CI lies "
        f"below 0 (lower M is better), does not hold if it lies above 0, else inconclusive.",
    )


def _c4_variant(fair: bool, column: str) -> Callable[[_Ctx, str], Claim]:
    def claim(c: _Ctx, cid: str) -> Claim:
        baseline = c.strongest_baseline(column) if fair else "rl"
        sal, sal_its = c.area("sal", "bad", column)
        base, base_its = c.area(baseline, "none", column)
        if not np.array_equal(sal_its, base_its):
            raise _Missing(f"SAL's iterations {sal_its.tolist()} and {baseline}'s phases {base_its.tolist()} differ")
        diff = c.diff(sal, base)
        threshold = c.settings.much * float(np.nanmean(base))
        _, sal_final = c.final("sal", "bad", column)
        _, base_final = c.final(baseline, "none", column)
        measured = {
            "baseline": baseline,
            "measure": _reading(column),
            "sal_bad_area": c.ci(sal),
            "baseline_area": c.ci(base),
            "sal_minus_baseline_area": diff,
            "much_threshold": -threshold,
            "sal_minus_baseline_final_M": c.diff(sal_final, base_final),
            "iterations": int(sal_its[-1]),
        }
        which = (
            "the strongest fair Q-learning baseline (of rl, rl-restart, rl-tracking, the one with the lowest mean "
            "area, chosen on the baselines' data alone)"
            if fair
            else "the thesis's Q-learning (rl)"
        )
        return Claim(
            cid,
            SECTIONS[cid],
            "When trained with the same number of samples, SAL performs much better than RL in the case of the bad "
            f"demonstration ({'strongest fair baseline' if fair else 'as printed'}; M read as {_reading(column)}).",
            measured,
            superiority(diff, -threshold),
            f"The whole M-vs-samples curve: per seed, the mean of M over iterations (phases) 1..I, which are the same "
            f"sample counts for both (1231 trajectories each). d = area(SAL, bad) − area(baseline), against {which}, "
            f"unpaired bootstrap over seeds (different runs), {_pct(c.settings.level)} CI. 'Much' = lower by more "
            f"than {c.settings.much:g} × the baseline's mean area. Holds if d's CI lies below "
            f"−{c.settings.much:g}·area; "
            "does not hold if it lies above it; else inconclusive. The final-iteration difference is shown, not "
            "tested.",
        )

    return claim


def _c5_variant(reference: str, column: str) -> Callable[[_Ctx, str], Claim]:
    def claim(c: _Ctx, cid: str) -> Claim:
        it, vals = c.final("sal", "bad", column)
        good, bad = c.demo_m("good", column), c.demo_m("bad", column)
        gap = bad - good
        measured: dict[str, Any] = {
            "measure": _reading(column),
            "sal_bad_final_M": c.ci(vals),
            "demo_good_M": good,
            "demo_bad_M": bad,
            "demo_gap_fraction": gap / good if good else float("nan"),
            "final_iteration": it,
        }
        rule = (
            f"Guard: the demonstrations must differ by at least {c.settings.min_gap:g} × M(good demo), else "
            f"inconclusive. Non-inferiority with margin {c.settings.almost:g} × M(reference): d = M(SAL, bad, final) − "
        )
        if not gap >= c.settings.min_gap * good:
            verdict = INCONCLUSIVE
            measured["guard"] = "the two demonstrations are too close to tell 'almost as good' from 'as bad'"
        if reference == "good":
            diff = c.ci(vals - good)
            margin = c.settings.almost * good
            rule += f"M(good demo), {_pct(c.settings.level)} bootstrap CI over seeds."
        else:
            baseline = c.strongest_baseline(column)
            _, base = c.final(baseline, "none", column)
            diff = c.diff(vals, base)
            margin = c.settings.almost * float(np.nanmean(base))
            measured["baseline"] = baseline
            measured["baseline_final_M"] = c.ci(base)
            rule += (
                f"M({baseline}, final): the strongest fair baseline, unpaired bootstrap, {_pct(c.settings.level)} CI."
            )
        measured["sal_minus_reference_M"] = diff
        measured["margin"] = margin
        if gap >= c.settings.min_gap * good:
            verdict = non_inferiority(diff, margin)
        rule += " Holds if d's CI lies below the margin; does not hold if it lies above; else inconclusive."
        target = "the good demonstration" if reference == "good" else "the strongest fair Q-learning baseline"
        return Claim(
            cid,
            SECTIONS[cid],
            f"SAL with the bad demonstration performs almost as well as {target} (M read as {_reading(column)}).",
            measured,
            verdict,
            rule,
        )

    return claim


def _c6(c: _Ctx, cid: str) -> Claim:
    it, vals = c.final("rl", "none")
    good, bad = c.demo_m("good"), c.demo_m("bad")
    vs_good, vs_bad = c.ci(vals - good), c.ci(vals - bad)
    verdict = _combine([non_superiority(vs_good, c.settings.margin * good), superiority(vs_bad)])
    measured = {
        "rl_final_M": c.ci(vals),
        "rl_minus_good_demo_M": vs_good,
        "rl_minus_bad_demo_M": vs_bad,
        "demo_good_M": good,
        "demo_bad_M": bad,
        "final_iteration": it,
    }
    return Claim(
        cid,
        SECTIONS[cid],
        "Q-learning with the handcrafted reward fails to perform better than the good demonstration but outperforms "
        "the bad one.",
        measured,
        verdict,
        f"Two parts on M(RL, final) over seeds, {_pct(c.settings.level)} bootstrap CIs: (a) non-superiority to the "
        "good "
        f"demonstration with the margin of C1, δ = {c.settings.margin:g}·M(good): holds if the CI of M(RL) − M(good) "
        "lies above −δ, fails if below; (b) superiority to the bad one: holds if the CI of M(RL) − M(bad) lies below "
        "0, "
        f"fails if above. Holds if both hold; does not hold if either fails; else inconclusive.",
    )


def _c7(c: _Ctx, cid: str) -> Claim:
    measured: dict[str, Any] = {}
    parts = []
    for demo in ("bad", "good"):
        sal = c.curve("sal", demo, "fe_distance")
        last = int(sal.iterations[-1])
        start = max(1, math.ceil(c.settings.drift_from * last))
        if start >= last:
            raise _Missing(f"too few iterations ({last}) to measure drift from iteration {start}")
        at = {int(i): k for k, i in enumerate(sal.iterations)}
        drift = c.ci(sal.values[:, at[last]] - sal.values[:, at[start]])
        measured[f"sal_{demo}_drift_from_iteration_{start}"] = drift
        parts.append(superiority({"lo": -drift["hi"], "hi": -drift["lo"]}))  # drift > 0
        for column in ("fe_distance", "fe_distance_buffer"):  # the original μ_D and the buffer's μ_D(i)
            proj = c.curve("sal-proj", demo, column)
            first = c.curve("sal-rl", demo, column).values[:, 0]  # iteration 0: the random π̂_0
            ratio = c.ci(proj.values[:, -1] / first)
            measured[f"sal-proj_{demo}_final_over_initial_{column}"] = ratio
            parts.append(superiority(ratio, c.settings.close))
        vs_proj = c.diff(sal.values[:, -1], c.curve("sal-proj", demo, "fe_distance").values[:, -1])
        measured[f"sal_minus_sal-proj_{demo}_final_fe_distance"] = vs_proj
        parts.append(superiority({"lo": -vs_proj["hi"], "hi": -vs_proj["lo"]}))
    return Claim(
        cid,
        SECTIONS[cid],
        "The feature expectations of the SAL policies drift away from the demonstration's, while SAL-Proj stays close "
        "to it.",
        measured,
        _combine(parts),
        f"For each demonstration, {_pct(c.settings.level)} bootstrap CIs over seeds: (a) drift of SAL's ||μ − μ_D|| "
        "from "
        f"the pre-stated iteration ⌈{c.settings.drift_from:g}·I⌉ to I, paired per seed, holds if above 0; (b) SAL-Proj "
        f"stays close: its final distance divided by the initial random policy's, to the original μ_D and to the "
        f"buffer's μ_D(i), holds if below {c.settings.close:g}; (c) SAL is farther than SAL-Proj at I (unpaired), "
        "holds "
        f"if above 0. Each part fails if its CI lies wholly on the other side. Holds if all six parts hold; does not "
        f"hold if any fails; else inconclusive.",
    )


def _c8(c: _Ctx, cid: str) -> Claim:
    measured: dict[str, Any] = {}
    cum = {}
    frac = {}
    for demo in ("good", "bad"):
        rep = c.curve("sal", demo, "buffer_replaced")
        cum[demo] = np.nansum(rep.values[:, rep.iterations >= 1], axis=1)
        it, orig = c.final("sal", demo, "buffer_original_fraction")
        frac[demo] = 1.0 - orig
        measured[f"{demo}_cumulative_replaced"] = c.ci(cum[demo])
        measured[f"{demo}_buffer_fraction_replaced"] = c.ci(frac[demo])
    diff = c.diff(cum["good"], cum["bad"])
    measured["good_minus_bad_cumulative_replaced"] = diff
    few = c.settings.few_replaced
    verdict = _combine([superiority(diff), superiority(measured["good_buffer_fraction_replaced"], few)])
    return Claim(
        cid,
        SECTIONS[cid],
        "With a poor demonstration SAL replaces a large amount of its trajectories; with a good one, a small amount.",
        measured,
        verdict,
        f"Cumulative buffer_replaced over iterations per seed (SAL), d = good − bad (unpaired bootstrap, "
        f"{_pct(c.settings.level)} CI), and the fraction of the good buffer no longer from the demonstration at the "
        "end. "
        f"Holds if d's CI lies below 0 and that fraction's CI lies below {few:g}; does not hold if d's CI lies above 0 "
        f"or the fraction's CI lies above {few:g}; else inconclusive.",
    )


def _c9(c: _Ctx, cid: str) -> Claim:
    measured: dict[str, Any] = {}
    parts = []
    for demo in ("bad", "good"):
        _, pfp = c.final("al-pfp", demo)
        _, rl = c.final("al-rl", demo)
        perf = c.diff(pfp, rl)
        measured[f"{demo}_al-pfp_minus_al-rl_final_M"] = perf
        parts.append(superiority(perf))
        pfp_d, _ = c.area("al-pfp", demo, "fe_distance")
        proj_d, _ = c.area("al-proj", demo, "fe_distance")
        dist = c.diff(pfp_d, proj_d)
        measured[f"{demo}_al-pfp_minus_al-proj_mean_fe_distance"] = dist
        parts.append(superiority(dist))
    return Claim(
        cid,
        SECTIONS[cid],
        "AL-PFP performs better than AL-RL, and its feature expectations are closer to the demonstration's than "
        "AL-Proj's.",
        measured,
        _combine(parts),
        f"For each demonstration, unpaired bootstrap over seeds, {_pct(c.settings.level)} CIs: (a) M(AL-PFP) − "
        "M(AL-RL) "
        f"at the final iteration, holds if below 0; (b) mean ||μ − μ_D|| over iterations 1..I, AL-PFP − AL-Proj, holds "
        f"if below 0. Each part fails if its CI lies above 0. Holds if all four parts hold; does not hold if any "
        f"fails; else inconclusive.",
    )


def _c10(c: _Ctx, cid: str) -> Claim:
    it, bad = c.final("sal", "bad")
    _, good = c.final("sal", "good")
    margin = c.settings.alike * c.demo_m("good")
    diff = c.diff(bad, good)
    measured = {"sal_bad_final_M": c.ci(bad), "sal_good_final_M": c.ci(good), "bad_minus_good": diff, "margin": margin}
    measured["final_iteration"] = it
    return Claim(
        cid,
        SECTIONS[cid],
        "SAL ends alike from the good and from the bad demonstration.",
        measured,
        equivalence(diff, margin),
        f"Equivalence: d = M(SAL, bad, final) − M(SAL, good, final), unpaired bootstrap over seeds, "
        f"{_pct(c.settings.level)} CI, margin ± {c.settings.alike:g}·M(good demo). Holds if the CI lies inside the "
        "band, "
        f"does not hold if it lies wholly outside, else inconclusive.",
    )


def _spearman_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's ρ of each row pair (NaNs dropped per row; NaN where fewer than 3 points or no variation)."""
    out = np.full(x.shape[0], np.nan)
    for k in range(x.shape[0]):
        ok = np.isfinite(x[k]) & np.isfinite(y[k])
        if ok.sum() >= 3 and np.ptp(x[k][ok]) > 0 and np.ptp(y[k][ok]) > 0:
            out[k] = spearman(x[k][ok], y[k][ok])
    return out


def _c11(c: _Ctx, cid: str) -> Claim:
    measured: dict[str, Any] = {}
    parts = []
    for demo in ("bad", "good"):
        lam = c.curve("al-rl", demo, "lambda_raw")
        step = c.curve("al-rl", demo, "fe_distance_step")
        later = lam.iterations >= 2  # λ_1 = 1 by definition (μ̄_0 = μ_0)
        rho = _spearman_rows(lam.values[:, later], step.values[:, later])
        if np.all(np.isnan(rho)):
            raise _Missing(f"al-rl/{demo}: λ_i or ||μ_i − μ̄_(i−1)|| has no variation to correlate")
        ci = c.ci(rho)
        measured[f"{demo}_spearman_lambda_vs_step_distance"] = ci
        parts.append(superiority(ci))
    return Claim(
        cid,
        SECTIONS[cid],
        "When μ_i is close to μ̄_(i−1), λ_i increases (Chapter 4's reading of Fig. 4.2).",
        measured,
        _combine(parts),
        f"Per AL run (AL-RL rows), Spearman's ρ between λ_i (raw) and ||μ_i − μ̄_(i−1)|| over iterations 2..I; mean ρ "
        f"over seeds with a {_pct(c.settings.level)} bootstrap CI. Holds if the CI lies below 0 for both "
        "demonstrations "
        f"(closer ⇒ larger λ); does not hold if it lies above 0 for either; else inconclusive.",
    )


CLAIMS: tuple[tuple[str, str, Callable[[_Ctx, str], Claim]], ...] = (
    ("C1", "AL-RL and AL-PFP do not surpass their demonstration.", _c1),
    ("C2", "AL-PFP is closer to μ_D than AL-RL.", _c2),
    ("C3", "SAL with the bad demonstration surpasses the bad demonstration.", _c3),
    (
        "C4",
        "SAL (bad demonstration) is much better than Q-learning at equal samples.",
        _c4_variant(False, "performance"),
    ),
    ("C4-fair", "C4 against the strongest fair baseline.", _c4_variant(True, "performance")),
    ("C4-crash", "C4 under tracking+crash.", _c4_variant(False, "performance_crash")),
    (
        "C4-fair-crash",
        "C4 against the strongest fair baseline, under tracking+crash.",
        _c4_variant(True, "performance_crash"),
    ),
    ("C5", "SAL with the bad demonstration approaches the good demonstration.", _c5_variant("good", "performance")),
    ("C5-fair", "SAL (bad) approaches the strongest fair baseline.", _c5_variant("fair", "performance")),
    ("C5-crash", "C5 under tracking+crash.", _c5_variant("good", "performance_crash")),
    ("C6", "Q-learning lies between the two demonstrations.", _c6),
    ("C7", "SAL's feature expectations drift away from the demonstration.", _c7),
    ("C8", "With the good demonstration few buffer trajectories are replaced.", _c8),
    ("C9", "AL-PFP beats AL-RL and is closer to μ_D than AL-Proj.", _c9),
    ("C10", "SAL ends alike from both demonstrations.", _c10),
    ("C11", "λ_i grows as μ_i approaches μ̄_(i−1).", _c11),
)
"""(id, short claim, evaluator) of every claim, in report order; sections are in :data:`SECTIONS`."""


def evaluate_claims(
    results: pa.Table,
    manifest: Mapping[str, Any],
    rng: np.random.Generator,
    settings: ClaimSettings | None = None,
) -> list[Claim]:
    """Check claims C1–C11 and their fair-baseline and crash-aware readings against ``results`` and
    ``manifest``; randomness (bootstrap) from ``rng``.

    A claim whose data is absent (a method not run, a column missing) is returned as
    ``inconclusive`` with ``measured = {"missing": reason}`` rather than raising.
    """
    ctx = _Ctx(results, manifest, rng, settings or ClaimSettings())
    out = []
    for cid, short, fn in CLAIMS:
        try:
            out.append(fn(ctx, cid))
        except _Missing as exc:
            out.append(
                Claim(
                    cid,
                    SECTIONS[cid],
                    short,
                    {"missing": str(exc)},
                    INCONCLUSIVE,
                    "Inconclusive because the data this claim needs is absent from the results.",
                )
            )
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value if value is None or isinstance(value, str) else str(value)


def normalise_claim(claim: Claim | Mapping[str, Any]) -> dict[str, Any]:
    """A claim (dataclass or dict with :data:`CLAIM_KEYS`) as a JSON-ready dict; checks keys and verdict."""
    d = asdict(claim) if isinstance(claim, Claim) else dict(claim)
    missing = [k for k in CLAIM_KEYS if k not in d]
    if missing:
        raise ValueError(f"claim {d.get('id', '?')!r} lacks the keys {missing}")
    if d["verdict"] not in VERDICTS:
        raise ValueError(f"claim {d['id']!r}: verdict must be one of {VERDICTS}, got {d['verdict']!r}")
    if not isinstance(d["measured"], Mapping):
        raise ValueError(f"claim {d['id']!r}: measured must be a mapping")
    return _jsonable({k: d[k] for k in CLAIM_KEYS} | {k: v for k, v in d.items() if k not in CLAIM_KEYS})


def claims_to_json(
    claims: Sequence[Claim | Mapping[str, Any]], *extra: Sequence[Claim | Mapping[str, Any]]
) -> dict[str, Any]:
    """``{"claims": [...], "summary": {verdict: count}}`` of ``claims`` and any further lists ``extra``."""
    rows = [normalise_claim(c) for group in (claims, *extra) for c in group]
    ids = [r["id"] for r in rows]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ValueError(f"duplicate claim ids: {dup}")
    return {"claims": rows, "summary": {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}}

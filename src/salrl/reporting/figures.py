"""The thesis's result figures (Part I Figs. 3–7, Chapter 4 Fig. 4.2) from a run's output folder.

:func:`write_figures` reads ``results.parquet``, ``manifest.json`` and ``traces.npz`` of an
output folder and writes every figure to ``out_dir/figures/`` as PNG and SVG. Each learning curve
is the mean over seeds with a shaded percentile-bootstrap 95 % band (:func:`.stats.bootstrap_ci`);
Fig. 4.2 is one representative run (seed 0), as in the thesis. Figures are drawn on
:class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no global state) and saved with
a fixed SVG hash salt and without dates, so that equal data give byte-identical files.

Colours are the Okabe–Ito colour-blind-safe palette, one per method in every figure; line style
encodes the demonstration (good: solid, bad: dash-dot); the demonstrations themselves are grey.
"""

from __future__ import annotations

import io
import json
import warnings
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import matplotlib
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from matplotlib.typing import RcKeyType

from salrl.reporting.drawing import DRAWN_NAME, SharedDrawing, draw_shared, drawing_helper, figure_key, reuse_or_draw
from salrl.reporting.stats import bootstrap_ci, pivot
from salrl.utils import atomic_write_bytes

__all__ = [
    "DEMO_STYLE",
    "DRAWN_NAME",
    "FIGURES",
    "METHOD_COLOURS",
    "METHOD_LABELS",
    "SharedDrawing",
    "draw_shared",
    "drawing_helper",
    "figure_key",
    "reuse_or_draw",
    "write_figures",
]

T = TypeVar("T")

METHOD_COLOURS = {
    "rl": "#000000",
    "rl-restart": "#555555",
    "rl-tracking": "#999933",
    "sal-no-buffer": "#882255",
    "al-rl": "#009E73",
    "al-proj": "#E69F00",
    "al-pfp": "#0072B2",
    "sal-rl": "#CC79A7",
    "sal-proj": "#56B4E9",
    "sal": "#D55E00",
    "demo": "#7F7F7F",
}
"""Okabe–Ito colours, one per method (and grey for the demonstrations)."""

METHOD_LABELS = {
    "rl": "Q-learning (handcrafted reward)",
    "rl-restart": "Q-learning, eq. 8 restarted per phase",
    "rl-tracking": "Q-learning on M's reward, restarted",
    "sal-no-buffer": "SAL without buffer updates",
    "al-rl": "AL-RL",
    "al-proj": "AL-Proj",
    "al-pfp": "AL-PFP",
    "sal-rl": "SAL-RL",
    "sal-proj": "SAL-Proj",
    "sal": "SAL",
}

DEMO_STYLE = {"good": "-", "bad": "-.", "none": ":"}
"""Line style per demonstration used (``none``: Q-learning)."""

FIGURES: dict[str, str] = {
    "fig3": "Fig. 3 — Time traces of one trajectory (seed 0): AL-PFP policies against the demonstrations. "
    "Black dashed lines: the target state's bin.",
    "fig4": "Fig. 4 — Time traces of one trajectory (seed 0): SAL policies against the demonstrations.",
    "fig5a": "Fig. 5a — AL, bad demonstration: distance of the policies' feature expectations to μ_D.",
    "fig5b": "Fig. 5b — AL, bad demonstration: performance M (eq. 9, lower is better).",
    "fig5c": "Fig. 5c — AL, good demonstration: distance of the policies' feature expectations to μ_D.",
    "fig5d": "Fig. 5d — AL, good demonstration: performance M (eq. 9, lower is better).",
    "fig6a": "Fig. 6a — SAL, bad demonstration: distance of the policies' feature expectations to the original μ_D.",
    "fig6b": "Fig. 6b — SAL, bad demonstration: performance M (eq. 9, lower is better).",
    "fig6c": "Fig. 6c — SAL, good demonstration: distance of the policies' feature expectations to the original μ_D.",
    "fig6d": "Fig. 6d — SAL, good demonstration: performance M (eq. 9, lower is better).",
    "fig7": "Fig. 7 — Performance against environment trajectories consumed: Q-learning, AL-PFP and SAL.",
    "fig7_fair": "Fig. 7 with the fair baselines: SAL against Q-learning as printed, with eq. 8 restarted every phase "
    "(as inside AL/SAL) and on the reward that M measures; SAL without buffer updates; M as tracking (eq. 10).",
    "fig7_crash": "Fig. 7's comparison under tracking+crash: every crossing of the range costs the crash penalty.",
    "crossings": "Share of the evaluation trajectories that leave the range at least once, per method (final "
    "iteration, mean over seeds with 95 % bootstrap intervals); grey: the demonstrations.",
    "fig4_2": "Fig. 4.2 — One AL run (seed 0): λ_i (raw, before clipping) and the distances ||μ_i − μ_D||, "
    "||μ̄_i − μ_D|| and ||μ_i − μ̄_(i−1)|| over iterations.",
}
"""Stem → caption of every figure :func:`write_figures` writes, in report order."""

STYLE: dict[RcKeyType, Any] = {
    "svg.hashsalt": "salrl",
    # Text stays text: an SVG a reader can search and copy from, drawn faster than glyph outlines.
    "svg.fonttype": "none",
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
}
_PNG_DPI = 150
_SVG_METADATA = {"Date": None, "Creator": "salrl"}
_PNG_METADATA = {"Software": "salrl"}
_PNG_COMPRESSION = 1
"""zlib level of the PNGs: at 1 rather than the default 6, these flat-coloured plots take 7 % more bytes and
encode in 70 % of the time."""

_SVG_STYLE = {key: value for key, value in STYLE.items() if key.startswith("svg.")}

PERF_LABEL = "performance M (eq. 9), lower is better"
FE_LABEL = "||μ − μ_D||₂ (dimensionless)"
ITER_LABEL = "iteration i (1231 environment trajectories each; 0 = initial policy)"
TRAJ_LABEL = "environment trajectories consumed"


# --------------------------------------------------------------------------------------------
# Saving
# --------------------------------------------------------------------------------------------


def new_figure(
    nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (6.4, 4.2), **kw: Any
) -> tuple[Figure, np.ndarray]:
    """A constrained-layout figure on its own Agg canvas and its ``(nrows, ncols)`` array of axes."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def save_figure(fig: Figure, fig_dir: Path, stem: str) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.svg``, drawing it twice in all (once per format), never more.

    The first draw, at the PNG's resolution, solves the constrained layout and is itself the PNG (its Agg
    buffer is written out as ``savefig`` would write it); the layout engine is then removed, which freezes
    the axes where it put them, so that the SVG's drawing neither solves it again nor draws twice.
    """
    import matplotlib.image  # noqa: PLC0415

    fig.set_dpi(_PNG_DPI)
    fig.canvas.draw()
    # None, not "none": "none" leaves a placeholder engine, for which savefig draws the figure once more
    # (without output) before drawing it for real.
    fig.set_layout_engine(None)
    png = io.BytesIO()
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)
    matplotlib.image.imsave(png, np.asarray(canvas.buffer_rgba()), format="png", dpi=_PNG_DPI,
                            metadata=_PNG_METADATA, pil_kwargs={"compress_level": _PNG_COMPRESSION})  # fmt: skip
    svg = io.BytesIO()
    # The SVG settings are read when the file is written, not when the figure was made: applied here, so that
    # every caller's SVG has its text as text and ids from the fixed salt (the same bytes on every run).
    with matplotlib.rc_context(_SVG_STYLE):
        fig.savefig(svg, format="svg", metadata=_SVG_METADATA)
    paths = []
    for fmt, buf in (("png", png), ("svg", svg)):
        path = fig_dir / f"{stem}.{fmt}"
        atomic_write_bytes(path, buf.getvalue(), make_parents=True)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------------------------
# Drawing helpers
# --------------------------------------------------------------------------------------------


def _label(method: str, demo: str) -> str:
    name = METHOD_LABELS.get(method, method)
    return name if demo == "none" else f"{name}, {demo} demo"


def _curve(
    ax: Axes,
    table: pa.Table,
    method: str,
    demo: str,
    column: str,
    rng: np.random.Generator,
    x: str = "iteration",
    label: str | None = None,
) -> bool:
    """Mean over seeds with a bootstrap band; ``False`` (nothing drawn) if there is no data."""
    p = pivot(table, method, demo, column)
    if p.empty or np.all(np.isnan(p.values)):
        return False
    # Per seed a whole curve, so the mean and band are arrays (one point per iteration), never floats.
    mean, lo, hi = (np.asarray(v) for v in bootstrap_ci(p.values, rng))
    if x == "trajectories":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            xs = np.nanmean(pivot(table, method, demo, "trajectories").values, axis=0)
    else:
        xs = p.iterations.astype(float)
    ok = ~np.isnan(mean)
    colour = METHOD_COLOURS.get(method, "#444444")
    n = p.values.shape[0]
    ax.plot(
        xs[ok],
        mean[ok],
        color=colour,
        ls=DEMO_STYLE.get(demo, "-"),
        lw=1.8,
        marker="o",
        ms=2.5,
        label=(label or _label(method, demo)) + f" (n={n})",
    )
    ax.fill_between(xs[ok], lo[ok], hi[ok], color=colour, alpha=0.18, lw=0)
    return True


def _demo_lines(
    ax: Axes, manifest: dict[str, Any], demos: Sequence[str] = ("good", "bad"), key: str = "performance"
) -> None:
    for demo in demos:
        try:
            m = float(manifest["demonstrations"][demo][key])
        except (KeyError, TypeError, ValueError):
            continue
        ax.axhline(
            m, color=METHOD_COLOURS["demo"], ls=DEMO_STYLE[demo], lw=1.3, label=f"{demo} demonstration (M = {m:.0f})"
        )


def _finish(ax: Axes, title: str, xlabel: str, ylabel: str, drew: bool) -> None:
    if xlabel != TRAJ_LABEL:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if drew:
        ax.legend(loc="best", framealpha=0.85)
    else:
        ax.text(0.5, 0.5, "no data in the results", transform=ax.transAxes, ha="center", va="center")


def _learning_figure(
    table: pa.Table,
    manifest: dict[str, Any],
    rng: np.random.Generator,
    methods: Sequence[str],
    demo: str,
    column: str,
    title: str,
    with_rl: bool,
) -> Figure:
    fig, axes = new_figure()
    ax = axes[0, 0]
    drew = False
    for method in methods:
        drew |= _curve(ax, table, method, demo, column, rng)
    if column == "performance":
        if with_rl:
            drew |= _curve(ax, table, "rl", "none", column, rng)
        _demo_lines(ax, manifest)
    _finish(ax, title, ITER_LABEL, PERF_LABEL if column == "performance" else FE_LABEL, drew)
    return fig


def _traces_figure(traces: dict[str, np.ndarray], policies: Sequence[tuple[str, str, str, str]], title: str) -> Figure:
    fig, axes = new_figure(2, 1, size=(6.4, 5.6), sharex=True)
    specs = (("z_m", "height z (m)", "target_z_band"), ("z_dot_m_s", "vertical speed ż (m/s)", "target_z_dot_band"))
    drew = False
    for ax, (key, ylabel, band) in zip(axes[:, 0], specs):
        for policy, label, colour, ls in policies:
            t, y = traces.get(f"{policy}__t_s"), traces.get(f"{policy}__{key}")
            if t is None or y is None:
                continue
            ax.plot(t, y, color=colour, ls=ls, lw=1.5, label=label)
            drew = True
        if band in traces:
            for k, v in enumerate(np.asarray(traces[band], dtype=float)):
                ax.axhline(v, color="black", ls="--", lw=1.0, label="target bin" if k == 0 else None)
        ax.set_ylabel(ylabel)
    axes[0, 0].set_title(title)
    axes[1, 0].set_xlabel("time t (s)")
    if drew:
        fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncols=3)
    else:
        axes[0, 0].text(0.5, 0.5, "no time traces", transform=axes[0, 0].transAxes, ha="center")
    return fig


def _fig4_2(table: pa.Table, method: str = "al-rl") -> Figure:
    fig, axes = new_figure(2, 2, size=(9.0, 5.6), sharex="col")
    for col, demo in enumerate(("good", "bad")):
        top, bottom = axes[0, col], axes[1, col]
        columns = ("fe_distance", "fe_distance_bar", "fe_distance_step", "lambda_raw")
        curves = {c: pivot(table, method, demo, c) for c in columns if c in table.column_names}
        p = curves["fe_distance"]
        if p.empty:
            for ax in (top, bottom):
                ax.text(0.5, 0.5, "no data in the results", transform=ax.transAxes, ha="center")
            continue
        row = int(np.argmin(p.seeds))  # seed 0, or the lowest seed present
        seed = int(p.seeds[row])
        for column, label, ls, colour in (
            ("fe_distance", "||μ_i − μ_D||  (RL policy π_i)", "-", METHOD_COLOURS["al-rl"]),
            ("fe_distance_bar", "||μ̄_i − μ_D||  (projection μ̄_i)", "--", METHOD_COLOURS["al-proj"]),
            ("fe_distance_step", "||μ_i − μ̄_(i−1)||  (Chapter 4)", ":", METHOD_COLOURS["al-pfp"]),
        ):
            q = curves.get(column)
            if q is not None and not q.empty:
                top.plot(q.iterations, q.values[row], ls=ls, color=colour, marker="o", ms=3, lw=1.6, label=label)
        q = curves["lambda_raw"]
        if not q.empty:
            bottom.plot(
                q.iterations, q.values[row], color=METHOD_COLOURS["al-pfp"], marker="s", ms=3, lw=1.6, label="λ_i (raw)"
            )
        bottom.axhspan(0.0, 1.0, color=METHOD_COLOURS["demo"], alpha=0.12, label="[0, 1] (clipping range)")
        top.set_title(f"AL, {demo} demonstration, seed {seed}")
        top.set_ylabel("distance to μ_D (dimensionless)")
        bottom.set_ylabel("λ_i (eq. 4.1, dimensionless)")
        bottom.set_xlabel("iteration i")
        bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
        top.legend(loc="best", framealpha=0.85)
        bottom.legend(loc="best", framealpha=0.85)
    fig.suptitle("Fig. 4.2 — λ and feature-expectation distances in one representative AL run")
    return fig


# --------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------


def _load(out_dir: Path) -> tuple[pa.Table, dict[str, Any], dict[str, np.ndarray]]:
    results_path = out_dir / "results.parquet"
    if not results_path.is_file():
        raise FileNotFoundError(f"no results in {out_dir} (expected {results_path})")
    table = pq.read_table(results_path)
    manifest_path = out_dir / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    traces: dict[str, np.ndarray] = {}
    traces_path = out_dir / "traces.npz"
    if traces_path.is_file():
        with np.load(traces_path, allow_pickle=False) as data:
            traces = {k: data[k] for k in data.files}
    else:
        warnings.warn(f"{traces_path} is missing: Figs. 3 and 4 show no time traces", stacklevel=3)
    return table, manifest, traces


def _fig7(table: pa.Table, manifest: dict[str, Any], rng: np.random.Generator) -> Figure:
    fig, axes = new_figure(size=(7.0, 4.6))
    ax = axes[0, 0]
    drew = _curve(ax, table, "rl", "none", "performance", rng, x="trajectories")
    for method in ("al-pfp", "sal"):
        for demo in ("good", "bad"):
            drew |= _curve(ax, table, method, demo, "performance", rng, x="trajectories")
    _demo_lines(ax, manifest)
    _finish(ax, "Fig. 7 — Performance at equal samples: SAL, AL-PFP and Q-learning", TRAJ_LABEL, PERF_LABEL, drew)
    return fig


def _fig7_variant(
    table: pa.Table, manifest: dict[str, Any], rng: np.random.Generator, column: str, title: str
) -> Figure:
    fig, axes = new_figure(size=(7.6, 4.8))
    ax = axes[0, 0]
    drew = False
    if column in table.column_names:
        for method in ("rl", "rl-restart", "rl-tracking"):
            drew |= _curve(ax, table, method, "none", column, rng, x="trajectories")
        for method in ("sal", "sal-no-buffer"):
            for demo in ("good", "bad"):
                drew |= _curve(ax, table, method, demo, column, rng, x="trajectories")
    _demo_lines(ax, manifest, key=column)
    label = PERF_LABEL if column == "performance" else "M under tracking+crash (lower is better)"
    _finish(ax, title, TRAJ_LABEL, label, drew)
    return fig


def _crossings_figure(table: pa.Table, manifest: dict[str, Any], rng: np.random.Generator) -> Figure:
    fig, axes = new_figure(size=(7.6, 4.4))
    ax = axes[0, 0]
    labels, means, los, his, colours = [], [], [], [], []
    present = set(table.column("method").to_pylist()) if "crossing_fraction" in table.column_names else set()
    for method in METHOD_COLOURS:
        if method == "demo" or method not in present:
            continue
        for demo in ("none",) if method.startswith("rl") else ("good", "bad"):
            p = pivot(table, method, demo, "crossing_fraction")
            if p.empty or np.all(np.isnan(p.values[:, -1])):
                continue
            mean, lo, hi = bootstrap_ci(p.values[:, -1], rng)
            labels.append(METHOD_LABELS.get(method, method) + ("" if demo == "none" else f", {demo}"))
            means.append(mean)
            los.append(mean - lo)
            his.append(hi - mean)
            colours.append(METHOD_COLOURS[method])
    for demo in ("good", "bad"):
        value = manifest.get("demonstrations", {}).get(demo, {}).get("crossing_fraction")
        if value is not None:
            labels.append(f"{demo} demonstration")
            means.append(float(value))
            los.append(0.0)
            his.append(0.0)
            colours.append(METHOD_COLOURS["demo"])
    y = np.arange(len(labels))
    ax.barh(y, means, xerr=[los, his], color=colours, alpha=0.85)
    ax.set_yticks(y, labels)
    ax.invert_yaxis()
    ax.set_xlabel("share of evaluation trajectories with a crossing")
    ax.set_title("Boundary crossings of the final policies")
    if not labels:
        ax.text(0.5, 0.5, "no data in the results", transform=ax.transAxes, ha="center")
    return fig


def _builders(table: pa.Table, manifest: dict[str, Any], traces: dict[str, np.ndarray]) -> dict[str, Any]:
    """Stem → ``f(rng) -> Figure`` for every figure of :data:`FIGURES`."""
    demo_colour = METHOD_COLOURS["demo"]
    out: dict[str, Any] = {}
    for stem, number, prefix, label in (("fig3", "3", "al-pfp", "AL-PFP"), ("fig4", "4", "sal", "SAL")):
        colour = METHOD_COLOURS[prefix]
        policies = [
            (f"{prefix}-bad", f"{label}, bad demo", colour, DEMO_STYLE["bad"]),
            ("demo-bad", "bad demonstration (oscillating PD)", demo_colour, DEMO_STYLE["bad"]),
            (f"{prefix}-good", f"{label}, good demo", colour, DEMO_STYLE["good"]),
            ("demo-good", "good demonstration (overdamped PD)", demo_colour, DEMO_STYLE["good"]),
        ]
        title = f"Fig. {number} — {label} control history of one trajectory (seed 0)"
        out[stem] = lambda rng, p=policies, t=title: _traces_figure(traces, p, t)
    for number, family, methods in (
        ("5", "AL", ("al-rl", "al-proj", "al-pfp")),
        ("6", "SAL", ("sal-rl", "sal-proj", "sal")),
    ):
        for letters, demo in (("ab", "bad"), ("cd", "good")):
            fe_title = f"Fig. {number}{letters[0]} — {family}: feature-expectation distance, {demo} demonstration"
            perf_title = f"Fig. {number}{letters[1]} — {family}: performance, {demo} demonstration"
            out[f"fig{number}{letters[0]}"] = lambda rng, m=methods, d=demo, t=fe_title: _learning_figure(
                table, manifest, rng, m, d, "fe_distance", t, with_rl=False
            )
            out[f"fig{number}{letters[1]}"] = lambda rng, m=methods, d=demo, t=perf_title: _learning_figure(
                table, manifest, rng, m, d, "performance", t, with_rl=True
            )
    out["fig7"] = lambda rng: _fig7(table, manifest, rng)
    out["fig7_fair"] = lambda rng: _fig7_variant(
        table, manifest, rng, "performance", "Fig. 7 with the fair baselines (tracking, eq. 10)"
    )
    out["fig7_crash"] = lambda rng: _fig7_variant(
        table, manifest, rng, "performance_crash", "Fig. 7 under tracking+crash"
    )
    out["crossings"] = lambda rng: _crossings_figure(table, manifest, rng)
    out["fig4_2"] = lambda rng: _fig4_2(table)
    return out


def write_figures(
    out_dir: Path, rng: np.random.Generator, only: Sequence[str] | None = None, *, workers: int = 1
) -> list[Path]:
    """Write the figures of :data:`FIGURES` to ``out_dir/figures/`` as PNG and SVG; return the paths.

    ``only`` restricts the output to some stems (e.g. ``["fig7"]``). ``rng`` drives the bootstrap
    bands only: one seed is drawn from it and each figure gets its own generator from that seed
    and its stem, so a figure is byte-identical whether drawn alone or with the others, and
    whichever process draws it (``workers`` > 1 hands a share to a helper, :func:`draw_shared`; inside a
    :func:`drawing_helper` block they are queued, and the list returned is filled when the block draws them).
    """
    out_dir = Path(out_dir)
    stems = list(FIGURES) if only is None else list(only)
    unknown = [s for s in stems if s not in FIGURES]
    if unknown:
        raise ValueError(f"unknown figures {unknown}; known: {list(FIGURES)}")
    if not (out_dir / "results.parquet").is_file():  # before a helper is started for nothing
        raise FileNotFoundError(f"no results in {out_dir} (expected {out_dir / 'results.parquet'})")
    root = int(rng.integers(0, 2**63 - 1))
    selected = [(k, stem) for k, stem in enumerate(FIGURES) if stem in stems]
    inputs = [out_dir / name for name in ("results.parquet", "manifest.json", "traces.npz")]
    key = figure_key(inputs, "quadrotor-figures", root, selected)
    drawing = SharedDrawing(partial(_draw_figures, out_dir, root), tuple(selected), workers)
    return reuse_or_draw(out_dir / "figures", key, drawing)


def _draw_figures(out_dir: Path, root: int, selected: Sequence[tuple[int, str]]) -> list[Path]:
    """Draw the figures ``selected`` (index into :data:`FIGURES`, stem); the unit :func:`draw_shared` hands out."""
    table, manifest, traces = _load(out_dir)
    builders = _builders(table, manifest, traces)
    paths: list[Path] = []
    with matplotlib.rc_context(STYLE):
        for k, stem in selected:
            paths += save_figure(builders[stem](np.random.default_rng([root, k])), out_dir / "figures", stem)
    return paths

"""Figures 3.3-3.8 of the corridor study (Chapter 3.3), from a :class:`CorridorStudyResult`.

Heat maps (Figures 3.4-3.7) follow the seed's layout: two panels, the left without the cargo and
the right with it; in each, the ten blocks run down the rows (block 1 at the top) and the four
actions across the columns; yellow is high and blue low (viridis), one colour scale per figure,
every cell annotated with its value. Each shows run 0 of the study (the thesis shows one run).
The IRL reward R(s) does not depend on the action: it is drawn in every column of its state.

Figure 3.8 is the success rate of the Q-learning training episodes, as the mean over runs of the
success of the last ``smooth_window`` episodes, with a shaded percentile-bootstrap 95 % band over
runs (:func:`salrl.reporting.stats.bootstrap_ci`) and the exact ceiling as a dashed line.

Drawn with the Agg canvas and saved as PNG and SVG by the same helpers as the quadrotor figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.image import AxesImage

from salrl.envs.corridor import ACTION_NAMES
from salrl.reporting.figures import STYLE, SharedDrawing, new_figure, save_figure
from salrl.reporting.stats import bootstrap_ci

if TYPE_CHECKING:  # pragma: no cover
    from salrl.experiments.corridor import CorridorStudyResult

__all__ = ["CORRIDOR_FIGURES", "corridor_drawing", "heatmap_figure", "success_figure", "write_corridor_figures"]

CORRIDOR_FIGURES: dict[str, str] = {
    "corridor_fig3_3": "Fig. 3.3 — Corridor: the demonstrator's policy (1 marks the action it takes in each state): "
    "forward to the cargo, pick it up, forward to block 10, drop.",
    "corridor_fig3_4": "Fig. 3.4 — Corridor: Q(s, a) learned by Q-learning with reward setting 1 (Table 3.2), run 0.",
    "corridor_fig3_5": "Fig. 3.5 — Corridor: reward R(s) recovered by LP IRL (eqs. 3.2-3.4), shown in every action "
    "column.",
    "corridor_fig3_6": "Fig. 3.6 — Corridor: reward R(s, a) = w·φ(s, a) recovered by AL (projection method), run 0.",
    "corridor_fig3_7": "Fig. 3.7 — Corridor: Q(s, a) learned by Q-learning with the AL reward of Fig. 3.6.",
    "corridor_fig3_8": "Fig. 3.8 — Corridor: success rate of the Q-learning training episodes, mean over runs "
    "with a 95 % bootstrap band; dashed: the exact ceiling.",
}
"""Stem → caption of every corridor figure, in report order."""

SERIES_STYLE = {
    "1": ("#E69F00", "-", "setting 1 (10, 1, −1, 0)"),
    "2": ("#56B4E9", "-", "setting 2 (10, 5, −1, 0)"),
    "3": ("#009E73", "-", "setting 3 (10, 10, −1, 0)"),
    "4": ("#CC79A7", "-", "setting 4 (10, 10, −10, 0)"),
    "al": ("#D55E00", "-", "AL reward"),
    "irl": ("#7F7F7F", "--", "IRL reward"),
}
"""Label → (colour, line style, legend text); Okabe–Ito colours."""

_TICK_LABELS = tuple(name.replace(" ", "\n", 1) for name in ACTION_NAMES)  # "1\nforward", …


def heatmap_figure(values: np.ndarray, title: str, colour_label: str, n_blocks: int = 10) -> Figure:
    """Two-panel heat map of an (2·n_blocks, 4) table, or of an (2·n_blocks,) state table broadcast over actions."""
    n_actions = len(ACTION_NAMES)
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = np.repeat(values[:, None], n_actions, axis=1)
    if values.shape != (2 * n_blocks, n_actions):
        raise ValueError(f"expected a ({2 * n_blocks}, {n_actions}) table, got {values.shape}")
    with matplotlib.rc_context(STYLE | {"axes.grid": False}):
        fig, axes = new_figure(1, 2, size=(7.0, 5.4))
        vmin, vmax = float(values.min()), float(values.max())
        if vmin == vmax:
            vmin, vmax = vmin - 1.0, vmax + 1.0
        span = vmax - vmin
        images: list[AxesImage] = []
        for k, (ax, panel) in enumerate(zip(axes[0], ("without the cargo", "with the cargo"))):
            block = values[k * n_blocks : (k + 1) * n_blocks]
            images.append(ax.imshow(block, cmap="viridis", vmin=vmin, vmax=vmax, aspect="auto"))
            ax.set_title(panel)
            ax.set_xticks(range(n_actions), _TICK_LABELS)
            ax.set_yticks(range(n_blocks), [str(b) for b in range(1, n_blocks + 1)])
            ax.set_xlabel("action")
            ax.set_ylabel("block")
            for i in range(n_blocks):
                for j in range(n_actions):
                    v = block[i, j]
                    light = (v - vmin) / span > 0.6
                    colour = "black" if light else "white"
                    # Inside its cell, so out of the layout: the layout engine need not measure 80 labels per panel.
                    ax.text(j, i, _fmt(v), ha="center", va="center", fontsize=6.5, color=colour, in_layout=False)
        # Both panels share vmin/vmax, so either image carries the common colour scale.
        fig.colorbar(images[-1], ax=axes[0].tolist(), shrink=0.85, label=colour_label)
        fig.suptitle(title)
    return fig


def _fmt(v: float) -> str:
    a = abs(v)
    if a < 5e-9:  # LP and planning round-off
        return "0"
    if a >= 100:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    return f"{v:.2f}"


def success_figure(result: CorridorStudyResult, rng: np.random.Generator) -> Figure:
    """Figure 3.8: success rate over training episodes per reward, mean and 95 % band over runs."""
    config = result.config
    window = config.smooth_window
    with matplotlib.rc_context(STYLE):
        fig, axes = new_figure(1, 1, size=(7.0, 4.4))
        ax = axes[0, 0]
        others = [k for k in result.success if k.startswith("al-")]  # AL's reward with the other inner RL
        for label in [str(s) for s in config.settings] + ["al", *others, "irl"]:
            if label not in result.success:
                continue
            s = result.success[label].astype(np.float64)
            # Mean of each run over its last `window` episodes, at every episode from `window` on.
            c = np.cumsum(np.concatenate([np.zeros((s.shape[0], 1)), s], axis=1), axis=1)
            curves = (c[:, window:] - c[:, :-window]) / window
            x = np.arange(window, s.shape[1] + 1)
            mean, lo, hi = bootstrap_ci(curves, rng, n_resamples=config.n_bootstrap)
            colour, style, name = SERIES_STYLE.get(label, ("#D55E00", ":", f"AL reward (inner RL: {label[3:]})"))
            ax.plot(x, mean, color=colour, linestyle=style, linewidth=2.0 if label == "al" else 1.3, label=name)
            ax.fill_between(x, lo, hi, color=colour, alpha=0.18, linewidth=0)
        ax.axhline(
            result.ceiling,
            color="black",
            linestyle="--",
            linewidth=1.0,
            label=f"exact ceiling {result.ceiling:.3f} (optimal policy, ε = {config.epsilon:g})",
        )
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlim(1, config.n_episodes)
        ax.set_xlabel("training episode (Q-learning, one episode = one trajectory from block 1)")
        ax.set_ylabel(f"success rate (last {window} episodes)")
        ax.set_title(f"Fig. 3.8 — success rate, mean over {config.n_runs} runs, 95 % bootstrap band")
        ax.legend(loc="lower right", frameon=False)
    return fig


def write_corridor_figures(
    result: CorridorStudyResult, fig_dir: Path, rng: np.random.Generator, *, workers: int = 1
) -> list[Path]:
    """Write Figures 3.3-3.8 as PNG and SVG into ``fig_dir``; returns the paths (PNG, SVG per figure).

    One seed is drawn from ``rng``; each figure's bootstrap draws from its own generator of that seed and its
    place, so a figure's bytes do not depend on which process draws it (``workers`` > 1:
    :func:`~salrl.reporting.figures.draw_shared`)."""
    return corridor_drawing(result, fig_dir, rng, workers=workers)()


def corridor_drawing(
    result: CorridorStudyResult, fig_dir: Path, rng: np.random.Generator, *, workers: int = 1
) -> SharedDrawing:
    """Figures 3.3-3.8 as a set to draw (:class:`~salrl.reporting.figures.SharedDrawing`); one seed is drawn
    from ``rng`` now, as :func:`write_corridor_figures` does."""
    root = int(rng.integers(0, 2**63 - 1))
    items = tuple(enumerate(CORRIDOR_FIGURES))
    return SharedDrawing(partial(_draw_corridor_figures, result, Path(fig_dir), root), items, workers)


def _draw_corridor_figures(
    result: CorridorStudyResult, fig_dir: Path, root: int, selected: Sequence[tuple[int, str]]
) -> list[Path]:
    """Draw the figures ``selected`` (index into :data:`CORRIDOR_FIGURES`, stem)."""
    n = result.config.env.n_blocks
    demonstrator = np.zeros((result.demonstrator_actions.shape[0], len(ACTION_NAMES)))
    demonstrator[np.arange(demonstrator.shape[0]), result.demonstrator_actions] = 1.0
    heatmaps = {
        "corridor_fig3_3": (demonstrator, "Fig. 3.3 — the demonstrator's action in each state", "demonstrated action"),
        "corridor_fig3_4": (result.q_setting1, "Fig. 3.4 — Q(s, a), Q-learning with reward setting 1", "Q(s, a)"),
        "corridor_fig3_5": (
            result.irl_reward,
            "Fig. 3.5 — reward R(s) recovered by LP IRL (same in every action column)",
            "R(s)",
        ),
        "corridor_fig3_6": (result.al_reward, "Fig. 3.6 — reward R(s, a) = w·φ(s, a) recovered by AL", "R(s, a)"),
        "corridor_fig3_7": (result.q_al, "Fig. 3.7 — Q(s, a), Q-learning with the AL reward", "Q(s, a)"),
    }
    paths: list[Path] = []
    for k, stem in selected:
        if stem in heatmaps:
            fig = heatmap_figure(*heatmaps[stem], n_blocks=n)
        else:
            fig = success_figure(result, np.random.default_rng([root, k]))
        paths.extend(save_figure(fig, fig_dir, stem))
    return paths

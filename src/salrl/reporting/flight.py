"""The report's animation: Fig. 3's flight, SAL beside the two demonstrators, drawn from ``traces.npz``.

The frames are :func:`salrl.envs.rendering.quadrotor_frame` s (numpy only, no matplotlib), one panel per policy,
side by side, one frame per time step of the traces Figures 3 and 4 plot (the same trajectories: seed 0's final
π̂ and the PD controllers from the study's trace start state); a vermillion border marks a step that left the
range, after which the quadrotor is reset to a random cell as the environment does. The GIF is lossless and
deterministic (:func:`salrl.envs.animation.gif_bytes`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from salrl.envs import rendering
from salrl.envs.animation import gif_bytes
from salrl.utils import atomic_write_bytes

__all__ = ["FLIGHT_CAPTION", "FLIGHT_PANELS", "FLIGHT_STEM", "write_flight"]

FLIGHT_STEM = "flight"
FLIGHT_PANELS = ("sal-bad", "demo-bad", "demo-good")
"""The traces shown, left to right: SAL from the bad demonstration, the bad and the good PD demonstrators."""
FLIGHT_CAPTION = (
    "A flight from Fig. 3's start state, left to right: SAL learnt from the bad demonstration (seed 0's π̂), the "
    "bad PD demonstrator, the good PD demonstrator. Bluish green: the target height's bin; the bar beside the "
    "quadrotor is its speed (blue climbing, orange sinking), the bar along the bottom the time step; a vermillion "
    "border marks a step that left the range (the quadrotor is then reset to a random cell)."
)
_GAP = 6
"""Pixels of background between two panels."""
_FPS = 20


def write_flight(study_dir: Path, size: tuple[int, int] = (200, 120)) -> list[Path]:
    """Write ``figures/flight.gif`` from the study's ``traces.npz`` and ``manifest.json``; return its path (none if
    the traces lack one of :data:`FLIGHT_PANELS` or their crossing record, as those of older runs do)."""
    study_dir = Path(study_dir)
    traces_path, manifest_path = study_dir / "traces.npz", study_dir / "manifest.json"
    if not traces_path.is_file() or not manifest_path.is_file():
        return []
    with np.load(traces_path, allow_pickle=False) as data:
        keys = [f"{p}__{k}" for p in FLIGHT_PANELS for k in ("z_m", "z_dot_m_s", "left_range")]
        if not all(k in data.files for k in keys):
            return []
        traces = {k: data[k] for k in keys}
    env = json.loads(manifest_path.read_text(encoding="utf-8"))["config"]["env"]
    z_range, v_range = tuple(env["z_range_m"]), tuple(env["v_range_m_s"])
    band = rendering.quadrotor_target_band_m(z_range, int(env["n_z_bins"]), int(env["target_z_bin"]))
    horizon = traces[f"{FLIGHT_PANELS[0]}__left_range"].shape[0]
    gap = np.full((size[0], _GAP, 3), 255, dtype=np.uint8)
    frames = []
    for t in range(horizon + 1):
        panels = []
        for policy in FLIGHT_PANELS:
            left = bool(traces[f"{policy}__left_range"][t - 1]) if t > 0 else False
            panels.append(rendering.quadrotor_frame(
                traces[f"{policy}__z_m"][t], traces[f"{policy}__z_dot_m_s"][t], z_range_m=z_range,
                target_band_m=band, v_range_m_s=v_range, t_step=t, horizon=horizon, left_range=left, size=size,
            ))  # fmt: skip
            panels.append(gap)
        frames.append(np.concatenate(panels[:-1], axis=1))
    path = study_dir / "figures" / f"{FLIGHT_STEM}.gif"
    atomic_write_bytes(path, gif_bytes(frames, _FPS), make_parents=True)
    return [path]

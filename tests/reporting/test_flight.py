"""The report's animation (reporting.flight): Fig. 3's traces as a GIF, one panel per policy, crossings marked."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image

from salrl.envs import rendering
from salrl.envs.quadrotor import QuadrotorConfig
from salrl.reporting.flight import FLIGHT_PANELS, write_flight


def _study(tmp_path, horizon=12, with_left=True):
    config = QuadrotorConfig()
    (tmp_path / "manifest.json").write_text(json.dumps({"config": {"env": config.to_dict()}}))
    arrays = {}
    for k, policy in enumerate(FLIGHT_PANELS):
        arrays[f"{policy}__z_m"] = np.linspace(-2.5, 2.5, horizon + 1) * (1 - 0.3 * k)
        arrays[f"{policy}__z_dot_m_s"] = np.full(horizon + 1, 0.1 * k)
        if with_left:
            arrays[f"{policy}__left_range"] = np.arange(horizon) == 4 + k  # panel k leaves the range at step 4 + k
    np.savez(tmp_path / "traces.npz", **arrays)
    return tmp_path


def test_one_frame_per_step_three_panels_and_the_crossings_marked(tmp_path):
    (path,) = write_flight(_study(tmp_path), size=(100, 60))
    first = path.read_bytes()
    assert write_flight(tmp_path, size=(100, 60))[0].read_bytes() == first  # deterministic
    with Image.open(path) as gif:
        assert gif.size == (3 * 60 + 2 * 6, 100)
        frames = []
        for t in range(13):
            gif.seek(t)
            frames.append(np.asarray(gif.convert("RGB")))
    limit = np.array(rendering.QUAD_FLASH, dtype=np.uint8)
    for k in range(3):
        corner = [tuple(f[0, k * 66]) for f in frames]  # the top-left border pixel of panel k
        flagged = [t for t, c in enumerate(corner) if c == tuple(limit)]
        assert flagged == [5 + k], (k, flagged)  # the frame after the step that left the range


def test_traces_without_a_crossing_record_give_no_animation(tmp_path):
    assert write_flight(_study(tmp_path, with_left=False)) == []
    assert write_flight(tmp_path / "nowhere") == []

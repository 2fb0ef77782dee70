"""Loop-level golden values: a small AL run (Algorithm 1), a small SAL run (Algorithm 2) and a small RL
baseline on the quadrotor, pinned bit for bit.

A refactor of the loops must leave these unchanged; a change that deliberately alters a random stream
re-pins them and says so in its commit. Nothing in these loops is known to depend on the CPU: eq. 8's table is
the C library's ``pow`` (:func:`salrl.kernels.core.eq8_table`) and the projection's inner products are correctly
rounded (:func:`salrl.utils.dot`). The values were re-pinned when those two were made so: numpy's vectorised power
and the BLAS's dot products had made the last bits differ between machines (an AVX-512 and an AVX2 one).
To re-pin, run ``python tests/test_golden_loops.py`` and paste
its output over ``GOLDEN``.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from salrl.al.apprenticeship import ALConfig, run_apprenticeship
from salrl.demos.pd import generate_demonstration, pd_controller
from salrl.envs.quadrotor import QuadrotorEngine
from salrl.rl.baseline import BaselineConfig, run_q_learning_baseline
from salrl.rl.features import OneHotFeatures
from salrl.sal.algorithm import SALConfig, run_sal


def _sha(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:16]


def fingerprints() -> dict[str, dict[str, object]]:
    engine = QuadrotorEngine()
    features = OneHotFeatures(engine.n_states, engine.n_actions)
    demo = generate_demonstration(pd_controller("bad"), np.random.default_rng(100), n_trajectories=462)
    out: dict[str, dict[str, object]] = {}
    al = run_apprenticeship(
        engine, features, demo, np.random.default_rng(1), ALConfig(iterations=3, train_trajectories=100)
    )
    sal_config = SALConfig(al=ALConfig(iterations=3, train_trajectories=100))
    sal = run_sal(engine, features, demo, np.random.default_rng(2), sal_config)
    for name, result in (("al", al), ("sal", sal)):
        final = result.final
        out[name] = {
            "w": _sha(np.asarray(final.w, dtype=np.float64)),
            "policy": _sha(np.asarray(final.policy, dtype=np.int64)),
            "fused": _sha(np.asarray(final.fused, dtype=np.int64)),
            "mixture": [float(x) for x in final.mixture],
            "M": {kind: float(final.reports[kind].performance) for kind in ("rl", "proj", "pfp")},
        }
    rl = run_q_learning_baseline(
        engine, features, np.random.default_rng(3), BaselineConfig(phases=3, trajectories_per_phase=200)
    )
    out["rl"] = {
        "q": _sha(rl.q),
        "policy": _sha(np.asarray(rl.policy.actions, dtype=np.int64)),
        "M": [float(h.performance) for h in rl.history],
    }
    return out


GOLDEN: dict[str, dict[str, object]] = {
    "al": {
        "w": "64088a10f0d82b4a",
        "policy": "488a6221700f3be9",
        "fused": "2a4477e71d12047d",
        "mixture": [0.13839547246896475, 0.2818763791169864, 0.3338334000623758, 0.2458947483516732],
        "M": {"rl": 766.1038961038961, "proj": 702.070674095372, "pfp": 567.3463203463203},
    },
    "sal": {
        "w": "90f65bf919681598",
        "policy": "23e1da5267a75586",
        "fused": "23e1da5267a75586",
        "mixture": [0.060194726201092535, 0.11338703631009475, 0.27113400096744456, 0.5552842365213682],
        "M": {"rl": 465.987012987013, "proj": 569.6931435005315, "pfp": 456.5194805194805},
    },
    "rl": {
        "q": "0602030b88541e13",
        "policy": "dd04dcf21d5a27b2",
        "M": [995.1341991341991, 299.54112554112555, 229.4935064935065, 219.23809523809524],
    },
}


def test_loops_are_bit_identical_to_the_pinned_runs():
    assert fingerprints() == GOLDEN


if __name__ == "__main__":
    print(json.dumps(fingerprints(), indent=4))

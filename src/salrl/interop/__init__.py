"""Data to and from the wider ecosystem: imitation, Minari, and tabular models for model-based IRL.

Everything here is optional: the core never imports this package, and each converter imports its library only
when called (``pip install salrl[minari]``; imitation: see docs/ecosystem.md for the install that works with
Gymnasium 1.x).

* :func:`to_imitation` / :func:`from_imitation`: a :class:`~salrl.data.trajectories.TrajectoryDataset` as a list
  of imitation's ``Trajectory`` / ``TrajectoryWithRew`` (plain :class:`ImitationTrajectory` records, with the
  same fields, where imitation is not installed), and back.
* :func:`to_minari` / :func:`from_minari`: a dataset as a Minari dataset (arrow storage, built from
  ``EpisodeBuffer`` s; reference scores the bad and good demonstrators' returns, M-based scores in metadata of
  their own), and back.
* :class:`SB3RL`: a Stable-Baselines3 algorithm (DQN, PPO) as AL/SAL's RL step, on the tabular or the continuous
  quadrotor, its cost recorded; :func:`mlp_policy` runs a trained SB3 network in the compiled continuous engine
  (``pip install salrl[sb3]``).
* :func:`to_tabular_model`: the corridor's exact model, or the quadrotor's estimated by Monte Carlo on the
  compiled simulator, in seals' ``TabularModelPOMDP`` layout (what imitation's MCE IRL reads).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from salrl.interop.imitation_data import ImitationTrajectory, from_imitation, to_imitation
    from salrl.interop.minari_data import from_minari, reference_scores, to_minari
    from salrl.interop.sb3 import SB3RL, mlp_policy
    from salrl.interop.tabular import TabularModel, to_tabular_model

__all__ = [
    "SB3RL",
    "ImitationTrajectory",
    "TabularModel",
    "from_imitation",
    "from_minari",
    "mlp_policy",
    "reference_scores",
    "to_imitation",
    "to_minari",
    "to_tabular_model",
]

_LAZY = {
    "ImitationTrajectory": "salrl.interop.imitation_data",
    "from_imitation": "salrl.interop.imitation_data",
    "to_imitation": "salrl.interop.imitation_data",
    "from_minari": "salrl.interop.minari_data",
    "reference_scores": "salrl.interop.minari_data",
    "to_minari": "salrl.interop.minari_data",
    "SB3RL": "salrl.interop.sb3",
    "mlp_policy": "salrl.interop.sb3",
    "TabularModel": "salrl.interop.tabular",
    "to_tabular_model": "salrl.interop.tabular",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'salrl.interop' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)

"""Environments: the thesis's quadrotor (Section V.A) and corridor (Chapter 3.1).

Importing :mod:`salrl` registers ``salrl/Quadrotor1D-v0`` and ``salrl/Corridor-v0`` with Gymnasium.
"""

from __future__ import annotations

import gymnasium as gym

from salrl.envs.quadrotor import PhysicsWarning, Quadrotor1DEnv, QuadrotorConfig

__all__ = ["PhysicsWarning", "Quadrotor1DEnv", "QuadrotorConfig", "register_envs"]


def register_envs() -> None:
    """Register the package's environments with Gymnasium (idempotent)."""
    if "salrl/Quadrotor1D-v0" not in gym.registry:
        gym.register(id="salrl/Quadrotor1D-v0", entry_point="salrl.envs.quadrotor:Quadrotor1DEnv")
    if "salrl/Corridor-v0" not in gym.registry:
        gym.register(id="salrl/Corridor-v0", entry_point="salrl.envs.corridor:CorridorEnv")


register_envs()

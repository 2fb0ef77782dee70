"""SAL on the continuous quadrotor with a Stable-Baselines3 algorithm as its RL step, beside linear Q-learning.

Algorithm 2's "compute the optimal policy for R = wᵀφ" is done here by DQN (or PPO) on the continuous quadrotor
with its reward replaced by the iteration's R (``salrl.interop.sb3.SB3RL``), and, for comparison, by the compiled
linear Q-learning of the continuous study, from the same bad PD demonstration and the same seed. The cost is
printed as it is: SB3 steps the Python environment a few hundred times a second, the compiled learner millions
of times.

Needs the ``sb3`` extra (``pip install "salrl[sb3]"``; see docs/continuous.md for a CPU-only torch)::

    python examples/sb3_sal_continuous.py                       # 3 iterations, DQN, 5000 steps each (~1 min)
    python examples/sb3_sal_continuous.py --algorithm ppo --iterations 5 --timesteps 20000
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from salrl.al.apprenticeship import ALConfig
from salrl.demos.continuous import generate_continuous_demonstration
from salrl.demos.pd import pd_controller
from salrl.envs.quadrotor.continuous import ContinuousQuadrotorEngine
from salrl.interop.sb3 import SB3RL, mlp_policy
from salrl.rl.algorithms import QLearningRL
from salrl.rl.evaluation import evaluate
from salrl.sal.algorithm import SALConfig, run_sal


def main(algorithm: str = "dqn", iterations: int = 3, timesteps: int = 5000, seed: int = 0) -> dict:
    engine = ContinuousQuadrotorEngine()  # 8 offset tilings of the 21 × 11 grid (docs/continuous.md)
    demo = generate_continuous_demonstration(pd_controller("bad"), np.random.default_rng(seed), n_trajectories=231,
                                             engine=engine)  # fmt: skip
    config = SALConfig(al=ALConfig(iterations=iterations, train_trajectories=1000))
    out: dict = {"demonstration": float(engine.measure_fn(demo).mean())}
    for name, rl in (("linear Q-learning", QLearningRL(train_trajectories=1000)),
                     (f"SB3 {algorithm}", SB3RL(algorithm, total_timesteps=timesteps))):  # fmt: skip
        started = time.perf_counter()
        result = run_sal(engine, engine.features, demo, seed, config, rl=rl)
        seconds = time.perf_counter() - started
        out[name] = {"M (SAL, eq. 4)": [round(r.reports["pfp"].performance, 1) for r in result.history],
                     "seconds": round(seconds, 1)}  # fmt: skip
        if isinstance(rl, SB3RL):
            out[name]["costs"] = rl.costs
            network = evaluate(engine, mlp_policy(rl.model, engine), engine.features, np.random.default_rng(seed))
            out[name]["M of the last network itself"] = round(network.performance, 1)
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algorithm", choices=("dqn", "ppo"), default="dqn")
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--timesteps", type=int, default=5000, help="SB3 environment steps per iteration")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    results = main(args.algorithm, args.iterations, args.timesteps, args.seed)
    print(f"bad PD demonstration: M = {results.pop('demonstration'):.1f} (eq. 10, lower is better)")
    for name, row in results.items():
        print(f"{name}: M per iteration {row['M (SAL, eq. 4)']}, {row['seconds']} s")
        for cost in row.get("costs", []):
            print(f"    seed {cost.seed}: {cost.timesteps} steps in {cost.episodes} episodes, {cost.seconds:.1f} s, "
                  f"fit agrees with the network on {cost.agreement:.1%} of the grid")  # fmt: skip
        if "M of the last network itself" in row:
            print(f"    the last network itself, run by the compiled engine: M = {row['M of the last network itself']}")

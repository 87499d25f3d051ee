"""BOAC's greedy policy against its learning curve on Pendulum-v1, during training.

The paper's learning curve (ALGORITHM.md, "Learning curve") is an exponential average of
the behaviour's rewards with weight 0.0003: it remembers about 3,300 rewards, so at 10k
steps a third of it is still the rewards from before 6.4k. This script shows how far the
curve lags behind the policy: every ``--every`` env steps it prints the curve, the mean
reward per step of ``--episodes`` evaluation episodes of the actor's mean ("greedy",
``predict(deterministic=True)``) and of the exploring policy ("exploring", actions drawn
from ``N(mu, S^2)``), and the actor's predictive std averaged over 32 fixed states. The
evaluation episodes run in their own environment (seeds 1000 + i) and do not touch
training. Pendulum-v1's episodes are 200 steps long, so a return / 200 is the reward per
step the curve averages. Run: ``python benchmarks/boac_greedy_vs_curve.py --seed 0``;
``--boac "n_envs=8 action_clip=0.9"`` overrides BOAC's config as in
``offpolicy_pendulum.py``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np

from ba2c import BOAC
from ba2c.evaluation import run_episodes
from offpolicy_pendulum import ENV, overrides_of

EPISODE_STEPS = 200  # Pendulum-v1's time limit; it never terminates earlier


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=12_000)
    parser.add_argument("--every", type=int, default=1_000)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--boac", default="", help='config overrides, e.g. "n_envs=8"')
    args = parser.parse_args()
    if min(args.steps, args.every, args.episodes) < 1:
        parser.error("--steps, --every and --episodes must be >= 1")

    model = BOAC(ENV, seed=args.seed, **overrides_of(args.boac))
    evaluation = gym.make(ENV)
    states = np.stack([evaluation.reset(seed=2000 + i)[0] for i in range(32)])
    print(f"BOAC seed {args.seed} {overrides_of(args.boac) or 'defaults'}")
    print(
        f"{'steps':>7} {'curve':>8} {'greedy':>8} {'exploring':>10} {'actor std':>10} {'time s':>7}"
    )
    start = time.perf_counter()
    try:
        while model.num_timesteps < args.steps:
            model.learn(min(args.every, args.steps - model.num_timesteps))
            per_step = {
                label: np.mean(run_episodes(model, evaluation, args.episodes, 1000, deterministic))
                / EPISODE_STEPS
                for label, deterministic in (("greedy", True), ("exploring", False))
            }
            actor_std = float(np.mean(model.actor.net.predict(states)[1]))
            print(
                f"{model.num_timesteps:7,d} {model.curve_value:8.3f} {per_step['greedy']:8.3f} "
                f"{per_step['exploring']:10.3f} {actor_std:10.3f} "
                f"{time.perf_counter() - start:7.0f}",
                flush=True,
            )
    finally:
        model.close()
        evaluation.close()


if __name__ == "__main__":
    main()

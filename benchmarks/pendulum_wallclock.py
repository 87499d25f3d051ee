"""Wall time of a full default BA2C run on Pendulum against SB3 PPO, on this machine.

BA2C: 256 envs x 1000 updates = 256k steps, FG-BNN actor and critic (the paper's
defaults). PPO: Stable-Baselines3 with gamma 0.9 and batch size 256, otherwise its
defaults, 256k steps, one torch thread. Run one after the other; prints both wall times
and the ratio BA2C/PPO. Run: ``python benchmarks/pendulum_wallclock.py [--steps N]``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def time_ba2c(steps: int, seed: int) -> tuple[float, float]:
    from ba2c import BA2C

    started = time.perf_counter()
    model = BA2C("Pendulum-v1", seed=seed)
    model.learn(steps)
    elapsed = time.perf_counter() - started
    model.close()
    return elapsed, model.curve_value


def time_ppo(steps: int, seed: int) -> float:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    started = time.perf_counter()
    model = PPO(
        "MlpPolicy", "Pendulum-v1", gamma=0.9, batch_size=256, seed=seed, device="cpu", verbose=0
    )
    model.learn(total_timesteps=steps)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=256_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    from ba2c.fg import FactorGraphNet, default_layers

    FactorGraphNet(3, default_layers(1, 0.05)).train_batch([[0.0, 0.0, 0.0]], [[0.0]])  # JIT
    ba2c_seconds, final = time_ba2c(args.steps, args.seed)
    print(
        f"BA2C (fg/fg, 256 envs): {args.steps:,} steps in {ba2c_seconds:.1f} s "
        f"({args.steps / ba2c_seconds:,.0f} steps/s), final curve {final:.3f}"
    )
    ppo_seconds = time_ppo(args.steps, args.seed)
    print(
        f"SB3 PPO (gamma 0.9, batch 256): {args.steps:,} steps in {ppo_seconds:.1f} s "
        f"({args.steps / ppo_seconds:,.0f} steps/s)"
    )
    ratio = ba2c_seconds / ppo_seconds
    verdict = "meets goal" if ratio <= 0.5 else "meets requirement" if ratio <= 1.0 else "SLOWER"
    print(f"ratio BA2C/PPO = {ratio:.2f} (required <= 1.0, goal <= 0.5): {verdict}")


if __name__ == "__main__":
    main()

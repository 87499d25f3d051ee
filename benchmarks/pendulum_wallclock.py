"""Wall time of a full default BA2C run on Pendulum against SB3 PPO, on this machine.

BA2C: 256 envs x 1000 updates = 256k steps, FG-BNN actor and critic (the paper's
defaults), in three forms run one after the other: the default (``threads=None``: actor
and critic trained side by side on a machine with two physical cores), ``threads=1``
(the sequential form, what a default run was before the option), and the default with
``precision='float32'``. The default and ``threads=1`` must give the same curve bit for
bit (printed). PPO: Stable-Baselines3 with gamma 0.9 and batch size 256, otherwise its
defaults, 256k steps, one torch thread. Prints the wall times, the speed-up of each form
over ``threads=1`` and each form's ratio to PPO; each BA2C time includes the run's
start-up (making and pre-executing the 256 environments), also printed on its own.
Run: ``python benchmarks/pendulum_wallclock.py [--steps N] [--no-ppo]``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

#: Name -> config overrides of the BA2C forms timed.
FORMS = {
    "default": {},
    "threads=1": {"threads": 1},
    "float32": {"precision": "float32"},
}
#: Issue 28: goal BA2C/PPO.
GOAL_PPO_RATIO = 0.25


def time_ba2c(steps: int, seed: int, overrides: dict) -> tuple[float, float, np.ndarray, int]:
    """Wall seconds of one whole run and of its start-up (making the environments and
    pre-executing them, part of the run's time), its curve and its threads."""
    from ba2c import BA2C

    started = time.perf_counter()
    model = BA2C("Pendulum-v1", seed=seed, **overrides)
    model._ensure_envs()  # what learn() does first
    startup = time.perf_counter() - started
    model.learn(steps)
    elapsed = time.perf_counter() - started
    model.close()
    return elapsed, startup, np.asarray(model.curve), model._trainer.threads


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
    parser.add_argument("--no-ppo", action="store_true", help="time BA2C only")
    args = parser.parse_args()
    from ba2c.fg import FactorGraphNet, default_layers

    for precision in ("float64", "float32"):  # JIT compile / cache load
        FactorGraphNet(3, default_layers(1, 0.05), precision=precision).train_batch(
            [[0.0, 0.0, 0.0]], [[0.0]]
        )
    seconds, curves = {}, {}
    for name, overrides in FORMS.items():
        seconds[name], startup, curves[name], threads = time_ba2c(args.steps, args.seed, overrides)
        print(
            f"BA2C {name} ({threads} thread(s)): {args.steps:,} steps in {seconds[name]:.1f} s "
            f"({args.steps / seconds[name]:,.0f} steps/s; start-up {startup:.1f} s), final "
            f"curve {curves[name][-1]:.3f}",
            flush=True,
        )
    same = np.array_equal(curves["default"], curves["threads=1"])
    print(f"default and threads=1 curves bit-identical: {'yes' if same else 'NO'}")
    speedup = seconds["threads=1"] / seconds["default"]
    # Not the measure since later changes sped up threads=1 too: that is the A/B
    # against the version before the thread changes (README Speed, ba2c_train_ab).
    print(f"default / threads=1 speed-up {speedup:.2f}")
    print(f"float32 / threads=1 speed-up {seconds['threads=1'] / seconds['float32']:.2f}")
    if args.no_ppo:
        return
    ppo_seconds = time_ppo(args.steps, args.seed)
    print(
        f"SB3 PPO (gamma 0.9, batch 256): {args.steps:,} steps in {ppo_seconds:.1f} s "
        f"({args.steps / ppo_seconds:,.0f} steps/s)"
    )
    for name in FORMS:
        ratio = seconds[name] / ppo_seconds
        verdict = "meets goal" if ratio <= GOAL_PPO_RATIO else "above goal"
        print(f"ratio BA2C {name}/PPO = {ratio:.2f} (goal <= {GOAL_PPO_RATIO}): {verdict}")


if __name__ == "__main__":
    main()

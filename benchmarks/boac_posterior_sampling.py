"""Exploration from samples of the actor's posterior, against BOAC's per-step noise.

BOAC explores as BA2C does: every step, ``a = mu(s) + S eps`` with ``S = expansion * s``
and a fresh ``eps`` (docs/offpolicy.md §5). The alternative that §5 names, Thompson-style
exploration, acts for a stretch of steps on one sample of the actor's weights: a
perturbation that is consistent in time instead of white. This script measures it on
Pendulum-v1. Each environment acts on its own draw of all the actor's weights and biases
from the posterior marginals, each weight's std multiplied by ``scale``
(``FactorGraphNet.sample_parameters``), drawn anew every ``every`` steps (200 = once per
Pendulum-v1 episode: its episodes are 200 steps and all environments start together); the
drawn network is evaluated as a plain network (``FactorGraphNet.evaluate``), its output
clipped as BOAC clips the actor's mean. Everything else (warm-up,
updates, targets, the greedy policy) is BOAC's.

It prints the learning curve every 1,000 env steps for BOAC as it is ("noise") and for
each ``scale x every``, and, at the end of each of BOAC's own runs, how well the actor's
predictive std describes its posterior: the std over 200 weight draws of the drawn
network's output on 64 buffered states, against the predictive std without its
regression noise (``sqrt(s^2 - beta_actor^2)``; the median ratio is 1 when moment
propagation is exact). Run: ``python benchmarks/boac_posterior_sampling.py --seeds 0 1``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from ba2c import BOAC
from offpolicy_pendulum import ENV

REPORT_EVERY = 1_000
CALIBRATION_DRAWS = 200
CALIBRATION_STATES = 64


class PosteriorSamplingBOAC(BOAC):
    """BOAC whose environments act on draws of the actor's weights (module docstring)."""

    def __init__(self, *args, scale: float, every: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.scale, self.every = scale, every
        self.draws: np.ndarray | None = None

    def _acting(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.draws is None or self.num_updates % self.every == 0:
            self.draws = self.actor.net.sample_parameters(len(obs), self.rng, self.scale)
        rows = np.arange(len(obs))
        cfg = self.config
        action = np.clip(
            self.actor.net.evaluate(obs, self.draws)[rows, rows],  # env i on its draw i
            cfg.action_clip * self.action_low,
            cfg.action_clip * self.action_high,
        )
        return action, np.zeros_like(action)  # no per-step noise on top


def calibration(model: BOAC) -> float:
    """Median over buffered states of (std of drawn outputs) / (epistemic predictive std)."""
    net = model.actor.net
    obs = model.buffer.block(0)[0][:CALIBRATION_STATES]
    _, std = net.predict(obs)
    outputs = net.evaluate(obs, net.sample_parameters(CALIBRATION_DRAWS, rng=0))
    epistemic = np.sqrt(np.maximum(std**2 - model.config.beta_actor**2, 1e-12))
    return float(np.median(outputs.std(axis=0) / epistemic))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--scales", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    parser.add_argument("--every", type=int, nargs="+", default=[200, 25])
    args = parser.parse_args()
    variants = [("noise", None, None)] + [
        (f"scale {scale:g} x every {every}", scale, every)
        for every in args.every
        for scale in args.scales
    ]
    for seed in args.seeds:
        for name, scale, every in variants:
            if scale is None:
                model = BOAC(ENV, seed=seed)
            else:
                model = PosteriorSamplingBOAC(ENV, seed=seed, scale=scale, every=every)
            start = time.perf_counter()
            values = []
            while model.num_timesteps < args.steps:
                model.learn(REPORT_EVERY)
                values.append(f"{model.curve[-1]:.2f}")
            line = f"seed {seed} {name:>22}: " + " ".join(values)
            if scale is None:
                line += f"   draws/moment std {calibration(model):.2f}"
            print(f"{line}   ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()

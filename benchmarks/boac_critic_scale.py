"""How much of HalfCheetah's reward gradient an FG-BNN critic learns, by the targets' scale.

BOAC's critics learn ``value_scale * Q`` with a noise floor ``beta_critic = 0.4`` fixed in
those units (docs/offpolicy.md §3). The actor follows the critics' gradient with respect
to the action (docs/offpolicy.md §4), so what matters is whether that gradient is learned.
This script takes the simplest part of it, the immediate reward ``r(s, a)``:

1. it collects ``--transitions`` HalfCheetah-v5 steps under actions ``N(0, 0.2^2)`` (BOAC's
   exploration std once the actor's std sits at its floor ``beta_actor``: 4 x 0.05), and at
   every tenth step (up to 400) the true gradient ``dr/da`` by central differences of the
   simulator (the state restored before each probe); those steps are the held-out set;
2. for each scale ``c`` it fits a fresh 64-64 FG-BNN (BOAC's critic shape, ``beta`` 0.4) to
   ``c r`` block by block (256 rows, one EP pass, target std 0.17: BOAC's ``gamma^8`` times a
   critic's floor), as BOAC trains a new block;
3. it prints, in reward units: R^2 of the predicted reward on the held-out steps, the
   correlation of the predicted gradient ``(1/c) d(c r)/da`` with the true one over every
   action dimension, and the ratio of their mean magnitudes.

``python benchmarks/boac_critic_scale.py`` (about a minute)
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

from ba2c.fg import FactorGraphNet, default_layers

ACTION_STD = 0.2
PROBE = 1e-3
BLOCK = 256


def collect(transitions: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Inputs ``[obs, action]``, rewards, the probed rows and their true gradients."""
    rng = np.random.default_rng(seed)
    env = gym.make("HalfCheetah-v5").unwrapped
    obs, _ = env.reset(seed=seed)
    rows, rewards, probed, gradients = [], [], [], []
    for step in range(transitions):
        action = np.clip(ACTION_STD * rng.standard_normal(6), -1.0, 1.0)
        if step % 10 == 0 and len(probed) < 400:
            qpos, qvel = env.data.qpos.copy(), env.data.qvel.copy()
            gradient = np.zeros(6)
            for j in range(6):
                ends = []
                for sign in (1.0, -1.0):
                    env.set_state(qpos, qvel)
                    moved = action.copy()
                    moved[j] += sign * PROBE
                    ends.append(env.step(moved)[1])
                gradient[j] = (ends[0] - ends[1]) / (2 * PROBE)
            env.set_state(qpos, qvel)
            probed.append(len(rows))
            gradients.append(gradient)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        rows.append(np.concatenate([obs, action]))
        rewards.append(reward)
        obs = next_obs
        if terminated or truncated or (step + 1) % 1000 == 0:
            obs, _ = env.reset()
    env.close()
    return np.array(rows), np.array(rewards), np.array(probed), np.array(gradients)


def fit_and_score(
    X: np.ndarray, r: np.ndarray, probed: np.ndarray, true: np.ndarray, scale: float
) -> tuple[float, float, float]:
    """R^2, gradient correlation and gradient magnitude ratio of a critic fitted to
    ``scale * r`` (everything reported in reward units)."""
    held_out = np.zeros(len(X), dtype=bool)
    held_out[probed] = True
    train = np.flatnonzero(~held_out)
    net = FactorGraphNet(X.shape[1], default_layers(1, 0.4, (64, 64), 0.1), seed=1)
    for start in range(0, len(train) - BLOCK + 1, BLOCK):
        rows = train[start : start + BLOCK]
        targets = scale * r[rows][:, None]
        net.train_batch(X[rows], targets, np.full_like(targets, 0.17), num_iterations=1)
    predicted = net.predict(X[held_out])[0][:, 0] / scale
    r2 = 1.0 - np.mean((predicted - r[held_out]) ** 2) / np.var(r[held_out])
    gradient = net.input_gradient(X[probed], output=0)[:, -6:] / scale
    correlation = float(np.corrcoef(gradient.ravel(), true.ravel())[0, 1])
    ratio = float(np.abs(gradient).mean() / np.abs(true).mean())
    return float(r2), correlation, ratio


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--transitions", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scales", type=float, nargs="+", default=[0.1, 0.4, 1.0, 2.0])
    args = parser.parse_args(argv)
    X, r, probed, true = collect(args.transitions, args.seed)
    print(
        f"HalfCheetah-v5, {len(X):,} steps under N(0, {ACTION_STD}^2) actions: reward std "
        f"{r.std():.3f}, mean |dr/da| {np.abs(true).mean():.3f} ({len(probed)} probed steps)"
    )
    print("| targets | R^2 (held out) | gradient correlation | predicted / true gradient |")
    print("|---|---|---|---|")
    for scale in args.scales:
        r2, correlation, ratio = fit_and_score(X, r, probed, true, scale)
        print(f"| {scale:g} r | {r2:.3f} | {correlation:.3f} | {ratio:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

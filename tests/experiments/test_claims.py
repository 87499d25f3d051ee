"""The claims check measures "barely improves" from the untrained policy's level, which it
recovers from the curve (the curve's base case is a fixed number, not the policy's)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ba2c.agent.curve import LearningCurve, rewards_from_curve
from ba2c.experiments.report import INITIAL_STEPS, LabelResult, claims_rows

STEPS = 6000


def _curve(first: float, last: float, seed: int) -> np.ndarray:
    """A Pendulum-like curve whose rewards move linearly from ``first`` to ``last``."""
    noise = np.random.default_rng(seed).normal(0.0, 0.5, STEPS)
    curve = LearningCurve(-7.0)
    curve.extend(np.linspace(first, last, STEPS) + noise)
    return curve.values()


def _label(algorithm: str, first: float, last: float) -> LabelResult:
    entry = LabelResult(algorithm, algorithm, {}, "#000000")
    entry.curves["Pendulum-v1"] = np.stack([_curve(first, last, s) for s in range(3)])
    return entry


def _rows(rllib_last: float) -> dict[str, tuple]:
    fig1d = [_label("ba2c", -6.0, -1.0), _label("sb3", -6.0, -2.0),
             _label("rllib", -6.0, rllib_last), _label("dopamine", -6.0, -6.0)]
    rows = claims_rows({"fig1d": fig1d}, Path("unused"))
    return {row[0]: row for row in rows}


def test_rewards_are_recovered_from_the_curve():
    rewards = np.random.default_rng(1).normal(-6.0, 3.0, 5000)
    curve = LearningCurve(-7.0)
    curve.extend(rewards)
    np.testing.assert_allclose(rewards_from_curve(curve.values(), -7.0), rewards, atol=1e-10)


def test_a_flat_learner_barely_improves_and_a_learning_one_does_not():
    rows = _rows(rllib_last=-3.0)
    flat = rows["Pendulum: Dopamine PPO barely improves"]
    assert flat[3] == "consistent"
    # the untrained level is about -6 (not the base case -7): a flat learner gains ~0
    assert f"vs its first {INITIAL_STEPS:,} steps" in flat[2]
    assert abs(float(flat[2].split()[0])) < 0.5
    assert rows["Pendulum: RLlib PPO barely improves"][3] == "not reproduced"


def test_claims_that_were_not_run_say_so():
    fig1d = [_label("ba2c", -6.0, -1.0)]
    rows = {row[0]: row for row in claims_rows({"fig1d": fig1d}, Path("unused"))}
    assert rows["Pendulum: RLlib PPO barely improves"][2:] == ("not run", "not measured")

"""BA2C learns Pendulum: a run small enough for CI raises the curve by a wide margin."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c import BA2C


@pytest.mark.slow
def test_pendulum_fg_fg_learns():
    rewards: list[float] = []
    model = BA2C("Pendulum-v1", seed=0, n_envs=64)
    model.learn(
        64 * 600, callback=lambda m, info: rewards.append(m.last_metrics["reward/step/mean"])
    )
    rewards = np.asarray(rewards)
    early, late = rewards[:50].mean(), rewards[-50:].mean()
    # A random policy earns about -6.2 per step. Measured over seeds 0-4 (600 updates of
    # 64 envs): the last 50 updates earn 1.3-2.7 more per step than the first 50, and the
    # curve ends at -5.0 to -3.5 (seed 0 is the slowest of the five).
    assert late > early + 1.0, (early, late)
    assert model.curve_value > -5.5

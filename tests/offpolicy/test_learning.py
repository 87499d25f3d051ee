"""BOAC learns Pendulum: the episodes after 8k steps beat the random warm-up's."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c import BOAC


@pytest.mark.slow
def test_boac_learns_pendulum_in_8k_steps():
    model = BOAC("Pendulum-v1", seed=0)
    model.learn(8_000)
    model.close()
    n_envs = model.config.n_envs
    episodes = np.array(model.episodes)
    first = episodes[:n_envs, 1]  # the first episode of every env: mostly warm-up actions
    last = episodes[episodes[:, 0] > 6_400, 1]
    assert len(first) == n_envs and len(last) >= n_envs
    # measured (seed 0): first mean {first}, last mean {last} (see the assertion message)
    assert last.mean() > first.mean() + 250, (first.mean(), last.mean())

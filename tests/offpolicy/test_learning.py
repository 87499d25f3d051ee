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


@pytest.mark.slow
def test_the_preset_scaled_gives_halfcheetahs_actor_a_direction():
    """docs/presets.md §6: at the default value scale the critics' action gradients on
    HalfCheetah are so small that the pseudo targets hardly move from the actor's mean;
    with the critics learning Q itself they move by a sizeable part of their clip."""
    pytest.importorskip("mujoco")

    def shifts(**overrides) -> float:
        found = []

        def watch(model, info):
            value = info["metrics"].get("pseudo_target/shift/p90")
            if value is not None and model.num_timesteps > 2_000:
                found.append(float(value))

        model = BOAC("HalfCheetah-v5", seed=105, threads=1, **overrides)
        model.learn(3_000, callback=watch)
        model.close()
        return float(np.median(found))

    default, scaled = shifts(), shifts(preset="scaled")
    # the clip kappa * S is 1.25 * 4 * 0.05 = 0.25
    assert default < 0.005 < 0.02 < scaled, (default, scaled)

"""Environment faults: a clear error by default; with on_env_error='reset' the faulting
env is reset, its transition dropped and counted, and training goes on."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ba2c import BA2C, EnvironmentFaultError
from tests.conftest import FaultyPendulum


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("nan_obs", r"env 0 returned a non-finite observation in step at step 6"),
        ("inf_reward", r"env 0 returned a non-finite reward inf in step at step 6"),
        ("raise", r"env 0 raised in step at step 6: RuntimeError\('simulator exploded'\)"),
    ],
)
def test_default_is_a_clear_error(mode, message):
    model = BA2C(lambda: FaultyPendulum(mode), n_envs=3, pre_execution_factor=0, seed=0)
    with pytest.raises(EnvironmentFaultError, match=message):
        model.learn(3 * 20)


@pytest.mark.parametrize("mode", ["nan_obs", "inf_reward", "raise"])
def test_reset_mode_drops_and_counts(mode):
    model = BA2C(
        lambda: FaultyPendulum(mode, every=5),
        n_envs=4,
        pre_execution_factor=1,
        seed=0,
        on_env_error="reset",
    )
    faults = []
    model.learn(4 * 12, callback=lambda m, info: faults.append(m.last_metrics["env/faults"]))
    assert model.num_updates == 12
    assert sum(faults) > 0
    assert model.last_metrics["env/faults_total"] >= sum(faults)
    # every dropped transition is missing from the curve
    assert len(model.curve) == 4 * 12 - int(sum(faults))
    assert np.all(np.isfinite(model.curve))
    for key, value in model.last_metrics.items():
        assert np.isfinite(value), key


def test_fault_in_reset_is_an_error_even_in_reset_mode():
    class BadReset(gym.Wrapper):
        def __init__(self):
            super().__init__(gym.make("Pendulum-v1"))
            self.resets = 0

        def reset(self, **kwargs):
            self.resets += 1
            if self.resets > 1:
                raise OSError("device lost")
            return self.env.reset(**kwargs)

        def step(self, action):
            obs, _, terminated, truncated, info = self.env.step(action)
            return obs, float("nan"), terminated, truncated, info

    model = BA2C(BadReset, n_envs=2, pre_execution_factor=0, on_env_error="reset")
    with pytest.raises(EnvironmentFaultError, match="raised in reset.*device lost"):
        model.learn(2 * 3)


class HugeReward(gym.Wrapper):
    """Finite but absurd rewards: the critic's messages overflow."""

    def __init__(self):
        super().__init__(gym.make("Pendulum-v1"))

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        return obs, 1e308, terminated, truncated, info


def test_numerical_failure_stops_with_a_diagnostic():
    from ba2c.fg import NumericalHealthError

    model = BA2C(HugeReward, n_envs=3, pre_execution_factor=0)
    with pytest.raises(NumericalHealthError, match="Linear layer 2.*posterior was left"):
        model.learn(3 * 2)


def test_numerical_failure_skip_option_counts_skipped_batches():
    model = BA2C(HugeReward, n_envs=3, pre_execution_factor=0, on_numerical_error="skip")
    model.learn(3 * 3)
    assert model.last_metrics["critic/skipped_batches"] == 3
    assert model.critic.last_problem.startswith("numerical failure")

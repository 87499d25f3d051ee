"""Shared test fixtures and fakes.

The fake environments (``DiscreteEnv``, ``NaNEnv``, ``TerminatingEnv``, ``FaultyPendulum``)
and ``host_has_avx2`` are imported by the tests that use them:
``from tests.conftest import NaNEnv``.

Golden vectors live in ``../shared/golden`` beside the checkout (present in development and
CI); ``BA2C_GOLDEN_DIR`` overrides the location. Where they are absent the tests that need
them are skipped with that reason.
"""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

GOLDEN_DIR = Path(
    os.environ.get("BA2C_GOLDEN_DIR", Path(__file__).resolve().parents[2] / "shared" / "golden")
)


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    """Folder of the FG-BNN golden vectors, or skip."""
    if not GOLDEN_DIR.is_dir():
        pytest.skip(f"golden vectors not found at {GOLDEN_DIR} (set BA2C_GOLDEN_DIR)")
    return GOLDEN_DIR


def host_has_avx2() -> bool:
    """Whether this CPU has AVX2 (tests that inspect vectorised machine code need it)."""
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    return bool(llvm.get_host_cpu_features().get("avx2", False))


class DiscreteEnv(gym.Env):
    """A discrete action space: refused by BA2C."""

    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(2, dtype=np.float32), 0.0, False, False, {}


class NaNEnv(gym.Env):
    """Returns a NaN observation at its 5th step."""

    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.full(2, np.nan if self.t == 5 else 0.1, dtype=np.float32)
        return obs, 1.0, False, False, {}


class TerminatingEnv(gym.Env):
    """Terminates every 3rd step, reward 1 per step."""

    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 0.5], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        return (
            np.array([self.t / 3, float(action[0])], dtype=np.float32),
            1.0,
            self.t == 3,
            False,
            {},
        )


class FaultyPendulum(gym.Wrapper):
    """Pendulum that misbehaves at given step counts of its own: NaN observation, inf
    reward, or an exception."""

    def __init__(self, mode: str, every: int = 7):
        super().__init__(gym.make("Pendulum-v1"))
        self.mode, self.every, self.count = mode, every, 0

    def step(self, action):
        self.count += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.count % self.every == 0:
            if self.mode == "nan_obs":
                obs = np.full_like(obs, np.nan)
            elif self.mode == "inf_reward":
                reward = float("inf")
            else:
                raise RuntimeError("simulator exploded")
        return obs, reward, terminated, truncated, info

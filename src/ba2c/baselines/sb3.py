"""Stable-Baselines3 PPO with the paper's settings and SAC with the library's defaults, both
with the paper's learning curve."""

from __future__ import annotations

import numpy as np

from ..errors import MissingDependencyError
from .common import PAPER_PPO_SETTINGS, BaselineResult, RewardTape

try:
    import stable_baselines3
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise MissingDependencyError(
        "the SB3 baseline needs Stable-Baselines3: pip install 'ba2c[sb3]'"
    ) from error


class _TapeCallback(BaseCallback):
    """Records every reward of the (single) environment on the tape."""

    def __init__(self, tape: RewardTape) -> None:
        super().__init__()
        self.tape = tape

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=np.float64).ravel()
        dones = np.asarray(self.locals["dones"], dtype=bool).ravel()
        for reward, done in zip(rewards, dones, strict=True):
            self.tape.record(float(reward), bool(done))
        return True


def _run(algorithm: type, env_id: str, steps: int, seed: int, options: dict) -> BaselineResult:
    """``algorithm("MlpPolicy")`` with ``options`` on one ``env_id`` environment for
    ``steps`` env steps, one torch thread, on the CPU; every reward on the tape."""
    import torch

    torch.set_num_threads(1)
    tape = RewardTape(env_id)
    model = algorithm("MlpPolicy", env_id, seed=seed, device="cpu", verbose=0, **options)
    model.learn(total_timesteps=steps, callback=_TapeCallback(tape))
    model.get_env().close()
    return tape.result(
        steps, {"library": "stable-baselines3", "version": stable_baselines3.__version__, **options}
    )


def run_sb3_ppo(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """PPO("MlpPolicy") on one ``env_id`` environment for ``steps`` env steps, one torch
    thread, on the CPU. ``settings`` override the paper's (gamma 0.9, batch_size 256)."""
    return _run(stable_baselines3.PPO, env_id, steps, seed, {**PAPER_PPO_SETTINGS, **settings})


def run_sb3_sac(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """SAC("MlpPolicy") on one ``env_id`` environment for ``steps`` env steps, one torch
    thread, on the CPU, with SB3's defaults (the paper runs no SAC, so none of its PPO
    settings apply); ``settings`` override them."""
    return _run(stable_baselines3.SAC, env_id, steps, seed, dict(settings))

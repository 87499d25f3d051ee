"""Stable-Baselines3 PPO with the paper's settings and the paper's learning curve."""

from __future__ import annotations

import numpy as np

from ..agent.curve import CURVE_WEIGHT, LearningCurve, base_case
from .common import PAPER_PPO_SETTINGS, BaselineResult

try:
    import stable_baselines3
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError("the SB3 baseline needs Stable-Baselines3: pip install 'ba2c[sb3]'"
                      ) from error


class _CurveCallback(BaseCallback):
    """Feeds every reward of the (single) environment into the learning curve."""

    def __init__(self, curve: LearningCurve) -> None:
        super().__init__()
        self.curve = curve
        self.episode_returns: list[float] = []
        self._running = 0.0

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=np.float64)
        self.curve.extend(rewards)
        self._running += float(rewards.sum())
        if bool(np.any(self.locals["dones"])):
            self.episode_returns.append(self._running)
            self._running = 0.0
        return True


def run_sb3_ppo(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """PPO("MlpPolicy") on one ``env_id`` environment for ``steps`` env steps, one torch
    thread, on the CPU. ``settings`` override the paper's (gamma 0.9, batch_size 256)."""
    import torch

    torch.set_num_threads(1)
    options = {**PAPER_PPO_SETTINGS, **settings}
    curve = LearningCurve(base_case(env_id), CURVE_WEIGHT)
    callback = _CurveCallback(curve)
    model = stable_baselines3.PPO("MlpPolicy", env_id, seed=seed, device="cpu", verbose=0,
                                  **options)
    model.learn(total_timesteps=steps, callback=callback)
    values = curve.values()[:steps]  # PPO collects whole rollouts; keep exactly `steps`
    model.get_env().close()
    return BaselineResult(values, np.asarray(callback.episode_returns),
                          {"library": "stable-baselines3",
                           "version": stable_baselines3.__version__, **options})

"""Baselines run the same way as BA2C (docs/algorithm.md §3.3, §3.4; paper §5).

Three libraries run PPO with the paper's settings — gamma 0.9, batch size 256, otherwise the
library's defaults — seeded, on a single environment, and yield the same learning curve
as BA2C (the base case, then an EMA over every reward, one value per env step) plus the
returns of completed episodes. ``sb3_sac``, an off-policy baseline the paper does not run,
yields the same curve with SAC's library defaults.

- ``sb3``: Stable-Baselines3 PPO (``pip install 'ba2c[sb3]'``).
- ``rllib``: Ray RLlib PPO, new API stack, PyTorch (``pip install 'ba2c[rllib]'``).
- ``dopamine``: Dopamine's JAX PPO (``./scripts/setup.sh --baselines``: it needs pinned JAX
  and brings TensorFlow).
- ``sb3_sac``: Stable-Baselines3 SAC, every setting the library's default
  (``pip install 'ba2c[sb3]'``).
"""

from __future__ import annotations

from .common import BaselineResult
from .dispatch import BASELINES, run_baseline

__all__ = ["BASELINES", "BaselineResult", "run_baseline"]

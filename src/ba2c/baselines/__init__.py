"""PPO baselines run the same way as BA2C (spec §2, last paragraphs; paper §5).

Each library runs PPO with the paper's settings — gamma 0.9, batch size 256, otherwise the
library's defaults — seeded, on a single environment, and yields the same learning curve
as BA2C (the base case, then an EMA over every reward, one value per env step) plus the
returns of completed episodes.

- ``sb3``: Stable-Baselines3 (``pip install 'ba2c[sb3]'``).
- ``rllib``: Ray RLlib, new API stack, PyTorch (``pip install 'ba2c[rllib]'``).
- ``dopamine``: Dopamine's JAX PPO (``./scripts/setup.sh --baselines``: it needs pinned JAX
  and brings TensorFlow).
"""

from __future__ import annotations

from .common import BASELINES, BaselineResult, run_baseline

__all__ = ["BASELINES", "BaselineResult", "run_baseline"]

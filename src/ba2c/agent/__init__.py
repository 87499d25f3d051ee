"""The BA2C agent (docs/algorithm.md §2): configuration, targets, environments, curve, metrics."""

from .ba2c import BA2C, CorruptRunError
from .config import BA2CConfig
from .envs import EnvironmentFaultError

__all__ = ["BA2C", "BA2CConfig", "CorruptRunError", "EnvironmentFaultError"]

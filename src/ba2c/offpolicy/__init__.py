"""``ba2c.offpolicy``: BOAC, a Bayesian off-policy actor-critic on FG-BNNs (docs/offpolicy.md)."""

from .agent import BOAC
from .config import BOACConfig

__all__ = ["BOAC", "BOACConfig"]

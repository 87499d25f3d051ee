"""ba2c: Bayesian Advantage Actor Critic with factor-graph Bayesian neural networks.

>>> from ba2c import BA2C
>>> model = BA2C("Pendulum-v1", actor="fg", critic="fg", seed=0).learn(256_000)
>>> from ba2c import BOAC  # the off-policy counterpart (docs/offpolicy.md)

The agent (and with it Gymnasium and PyTorch) is imported on first use of one of its
names, so that ``import ba2c.fg`` loads only the FG-BNN library and its NumPy/numba needs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .agent import BA2C, BA2CConfig, CorruptRunError, EnvironmentFaultError
    from .offpolicy import BOAC, BOACConfig

_MODULE_OF = {
    "BA2C": ".agent",
    "BA2CConfig": ".agent",
    "CorruptRunError": ".agent",
    "EnvironmentFaultError": ".agent",
    "BOAC": ".offpolicy",
    "BOACConfig": ".offpolicy",
}
__all__ = ["BA2C", "BOAC", "BA2CConfig", "BOACConfig", "CorruptRunError", "EnvironmentFaultError"]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """The agent's public names, imported when first asked for (PEP 562)."""
    if name in _MODULE_OF:
        return getattr(importlib.import_module(_MODULE_OF[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

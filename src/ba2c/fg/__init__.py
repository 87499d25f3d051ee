"""``ba2c.fg``: factor-graph Bayesian neural networks trained by expectation propagation.

Usable on its own, it knows nothing about reinforcement learning (docs/algorithm.md §1).

>>> from ba2c.fg import FactorGraphNet, Linear, LeakyReLU, Regression
>>> net = FactorGraphNet(in_dim=3, layers=[Linear(64), LeakyReLU(0.1), Linear(64),
...                      LeakyReLU(0.1), Linear(1), Regression(beta=0.05)], seed=0)
"""

from typing import TYPE_CHECKING

from .layers import LeakyReLU, Linear, Regression, default_layers
from .network import BatchResult, CorruptModelFileError, FactorGraphNet, NumericalHealthError
from .sites import SiteNet

if TYPE_CHECKING:
    from .regressor import FGRegressor

__all__ = [
    "BatchResult",
    "CorruptModelFileError",
    "FGRegressor",
    "FactorGraphNet",
    "LeakyReLU",
    "Linear",
    "NumericalHealthError",
    "Regression",
    "SiteNet",
    "default_layers",
]


def __getattr__(name: str):
    """``FGRegressor`` is imported on first use: it needs scikit-learn, whose import takes
    longer than the rest of the library's (PEP 562)."""
    if name == "FGRegressor":
        from .regressor import FGRegressor

        return FGRegressor
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

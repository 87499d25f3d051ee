"""``ba2c.fg``: factor-graph Bayesian neural networks trained by expectation propagation.

Usable on its own, it knows nothing about reinforcement learning (spec §1).

>>> from ba2c.fg import FactorGraphNet, Linear, LeakyReLU, Regression
>>> net = FactorGraphNet(in_dim=3, layers=[Linear(64), LeakyReLU(0.1), Linear(64),
...                      LeakyReLU(0.1), Linear(1), Regression(beta=0.05)], seed=0)
"""

from .layers import LeakyReLU, Linear, Regression, default_layers
from .network import BatchResult, CorruptModelFileError, FactorGraphNet, NumericalHealthError
from .regressor import FGRegressor
from .sites import SiteNet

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

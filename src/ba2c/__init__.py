"""ba2c: Bayesian Advantage Actor Critic with factor-graph Bayesian neural networks.

>>> from ba2c import BA2C
>>> model = BA2C("Pendulum-v1", actor="fg", critic="fg", seed=0).learn(256_000)
"""

from .agent import BA2C, BA2CConfig, CorruptRunError, EnvironmentFaultError

__all__ = ["BA2C", "BA2CConfig", "CorruptRunError", "EnvironmentFaultError"]
__version__ = "0.1.0"

"""Layer descriptions of an FG-BNN stack (docs/algorithm.md §1.2).

A network is a list such as ``[Linear(64), LeakyReLU(0.1), Linear(64), LeakyReLU(0.1),
Linear(1), Regression(beta=0.05)]``: linear layers, each optionally followed by one
LeakyReLU, ending in exactly one Gaussian ``Regression`` likelihood.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class Linear:
    """Fully connected layer with Gaussian weights and biases: ``out = in @ W + b``."""

    out_dim: int

    def __post_init__(self) -> None:
        if not isinstance(self.out_dim, int) or isinstance(self.out_dim, bool) or self.out_dim < 1:
            raise ValueError(f"Linear(out_dim={self.out_dim!r}): the width must be a positive int")


@dataclass(frozen=True)
class LeakyReLU:
    """``y = z`` for ``z >= 0``, ``alpha * z`` otherwise (the paper's ``alpha = 0.1``)."""

    alpha: float = 0.1

    def __post_init__(self) -> None:
        if not (isinstance(self.alpha, int | float) and 0.0 < self.alpha < 1.0):
            raise ValueError(
                f"LeakyReLU(alpha={self.alpha!r}): the slope must lie in (0, 1); the "
                "negative-side message divides by it"
            )


@dataclass(frozen=True)
class Regression:
    """Gaussian likelihood ``N(target; output, beta^2 + target_std^2)`` (docs/algorithm.md §1.7)."""

    beta: float

    def __post_init__(self) -> None:
        if not (isinstance(self.beta, int | float) and math.isfinite(self.beta) and self.beta > 0):
            raise ValueError(
                f"Regression(beta={self.beta!r}): beta is the minimum predictive std and "
                "must be a positive finite number"
            )


Layer = Linear | LeakyReLU | Regression

_LAYER_TYPES: dict[str, type] = {"Linear": Linear, "LeakyReLU": LeakyReLU, "Regression": Regression}


def layer_to_dict(layer: Layer) -> dict[str, Any]:
    """JSON-ready description of one layer (used by save files)."""
    return {"type": type(layer).__name__, **asdict(layer)}


def layer_from_dict(data: dict[str, Any]) -> Layer:
    """Inverse of :func:`layer_to_dict`."""
    kind = _LAYER_TYPES[data["type"]]
    return kind(**{key: value for key, value in data.items() if key != "type"})


def default_layers(
    out_dim: int = 1, beta: float = 0.05, hidden: int | Sequence[int] = (64, 64), alpha: float = 0.1
) -> list[Layer]:
    """The hidden-layer stack of every FG-BNN ba2c builds: ``Linear(w) LeakyReLU(alpha)``
    per hidden width ``w``, then ``Linear(out_dim) Regression(beta)``. The defaults give
    the BA2C shape ``Linear(64) LeakyReLU Linear(64) LeakyReLU Linear(1) Regression(0.05)``;
    ``hidden`` is the widths (``()``: Bayesian linear regression), or one int for two
    hidden layers of that width."""
    widths = (hidden, hidden) if isinstance(hidden, int) else tuple(hidden)
    layers: list[Layer] = []
    for width in widths:
        layers += [Linear(int(width)), LeakyReLU(alpha)]
    return [*layers, Linear(out_dim), Regression(beta)]

"""The approximator protocol and the factory that builds one by name."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Approximator(Protocol):
    """``predict(X) -> (mean, std)`` and ``train(X, target_mean, target_std)``."""

    kind: str

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gaussian prediction per output: mean and std, each (n, k)."""
        ...

    def train(self, X: np.ndarray, target_mean: np.ndarray, target_std: np.ndarray) -> None:
        """Learn from one batch of Gaussian targets (n, k)."""
        ...

    def to_bytes(self) -> bytes:
        """Complete state (parameters, optimiser, RNG) for saving."""
        ...

    def load_bytes(self, data: bytes) -> None:
        """Restore a state written by :meth:`to_bytes`."""
        ...


def make_approximator(
    kind: str,
    in_dim: int,
    out_dim: int,
    beta: float,
    seed: int,
    hidden_sizes: Sequence[int] = (64, 64),
    *,
    leak: float = 0.1,
    num_iterations: int = 3,
    independent: bool = False,
    on_numerical_error: str = "raise",
    torch_lr: float = 0.003,
    ivon_lr: float = 0.1,
    ivon_ess: float = 256000.0,
    ivon_train_samples: int = 1,
    ivon_predict_samples: int = 10,
    ivon_std_ddof: int = 0,
) -> Approximator:
    """Build the approximator ``kind`` ('fg', 'torch' or 'ivon') for ``in_dim -> out_dim``."""
    if kind == "fg":
        from .factor_graph import FactorGraphApproximator

        return FactorGraphApproximator(in_dim, out_dim, beta, seed, hidden_sizes, leak=leak,
                                       num_iterations=num_iterations, independent=independent,
                                       on_numerical_error=on_numerical_error)
    if kind == "torch":
        from .torch_mlp import TorchMLPApproximator

        return TorchMLPApproximator(in_dim, out_dim, beta, seed, hidden_sizes, lr=torch_lr)
    if kind == "ivon":
        from .ivon_mlp import IVONApproximator

        return IVONApproximator(in_dim, out_dim, beta, seed, hidden_sizes, lr=ivon_lr,
                                ess=ivon_ess, train_samples=ivon_train_samples,
                                predict_samples=ivon_predict_samples, std_ddof=ivon_std_ddof)
    raise ValueError(f"unknown approximator {kind!r}: expected 'fg', 'torch' or 'ivon'")

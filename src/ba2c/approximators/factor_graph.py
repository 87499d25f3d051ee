"""FG-BNN approximator: :class:`ba2c.fg.FactorGraphNet` behind the agent's interface.

With ``independent=True`` (option ``independent_networks``) every output dimension gets
its own single-output network, seeded ``seed + j``.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

from ..fg import FactorGraphNet, LeakyReLU, Linear, Regression


class FactorGraphApproximator:
    """Gaussian regression with one (or one per output) factor-graph BNN."""

    kind = "fg"

    def __init__(self, in_dim: int, out_dim: int, beta: float, seed: int,
                 hidden_sizes: Sequence[int] = (64, 64), *, leak: float = 0.1,
                 num_iterations: int = 3, independent: bool = False,
                 on_numerical_error: str = "raise") -> None:
        self.num_iterations = num_iterations
        self.on_numerical_error = on_numerical_error
        self.skipped_batches = 0
        self.last_problem: str | None = None
        self.independent = independent
        outputs = [1] * out_dim if independent else [out_dim]
        self.nets = [FactorGraphNet(in_dim, self._layers(k, beta, hidden_sizes, leak),
                                    seed=seed + j) for j, k in enumerate(outputs)]
        self.last_counts: dict[str, int] = {}

    @staticmethod
    def _layers(out_dim: int, beta: float, hidden_sizes: Sequence[int], leak: float) -> list:
        layers: list = []
        for width in hidden_sizes:
            layers += [Linear(int(width)), LeakyReLU(leak)]
        return [*layers, Linear(out_dim), Regression(beta)]

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(self.nets) == 1:
            return self.nets[0].predict(X)
        parts = [net.predict(X) for net in self.nets]
        return (np.concatenate([p[0] for p in parts], axis=1),
                np.concatenate([p[1] for p in parts], axis=1))

    def train(self, X: np.ndarray, target_mean: np.ndarray, target_std: np.ndarray) -> None:
        counts: dict[str, int] = {}
        for j, net in enumerate(self.nets):
            columns = slice(None) if len(self.nets) == 1 else slice(j, j + 1)
            result = net.train_batch(X, target_mean[:, columns], target_std[:, columns],
                                     num_iterations=self.num_iterations,
                                     on_numerical_error=self.on_numerical_error)
            if result.skipped:
                self.skipped_batches += 1
                self.last_problem = result.problem
            for name, value in result.counts.items():
                counts[name] = counts.get(name, 0) + value
        self.last_counts = counts

    def to_bytes(self) -> bytes:
        buffer = io.BytesIO()
        np.savez(buffer, **{f"net{j}": np.frombuffer(net.to_bytes(), dtype=np.uint8)
                            for j, net in enumerate(self.nets)})
        return buffer.getvalue()

    def load_bytes(self, data: bytes) -> None:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            nets = [FactorGraphNet.from_bytes(archive[f"net{j}"].tobytes(), source=f"net{j}")
                    for j in range(len(archive.files))]
        if len(nets) != len(self.nets) or any(
                a.num_params != b.num_params for a, b in zip(nets, self.nets, strict=True)):
            raise ValueError("saved FG-BNN state does not match this architecture")
        self.nets = nets

"""FG-BNN approximator: :class:`ba2c.fg.FactorGraphNet` behind the agent's interface.

With ``independent=True`` (option ``independent_networks``) every output dimension gets
its own single-output network, seeded ``seed + j``. Its diagnostics are how hard the
approximation worked in the last update: the LeakyReLU fallbacks and precision floors of
docs/algorithm.md §1.10 (the counters of :mod:`ba2c.fg.kernels`, each also on its own) and
the batches skipped after a numerical failure (``on_numerical_error='skip'``). Its saved
state is one member per network, ``net0.npz``, ``net1.npz``, ... (each the network's own
file format).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..fg import FactorGraphNet, default_layers
from ..fg.kernels import FALLBACK_STATS, FLOOR_STATS


class FactorGraphApproximator:
    """Gaussian regression with one (or one per output) factor-graph BNN."""

    kind = "fg"

    def __init__(
        self,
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
    ) -> None:
        self.num_iterations = num_iterations
        self.on_numerical_error = on_numerical_error
        self.skipped_batches = 0
        self.last_problem: str | None = None
        self.independent = independent
        outputs = [1] * out_dim if independent else [out_dim]
        self.nets = [
            FactorGraphNet(in_dim, default_layers(k, beta, hidden_sizes, leak), seed=seed + j)
            for j, k in enumerate(outputs)
        ]
        #: The kernel's counters (``stats_to_counts`` names) summed over the nets, of the
        #: last :meth:`train`.
        self.last_counts: dict[str, int] = {}

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(self.nets) == 1:
            return self.nets[0].predict(X)
        parts = [net.predict(X) for net in self.nets]
        return (
            np.concatenate([p[0] for p in parts], axis=1),
            np.concatenate([p[1] for p in parts], axis=1),
        )

    def train(self, X: np.ndarray, target_mean: np.ndarray, target_std: np.ndarray) -> None:
        counts: dict[str, int] = {}
        for j, net in enumerate(self.nets):
            columns = slice(None) if len(self.nets) == 1 else slice(j, j + 1)
            result = net.train_batch(
                X,
                target_mean[:, columns],
                target_std[:, columns],
                num_iterations=self.num_iterations,
                on_numerical_error=self.on_numerical_error,
            )
            if result.skipped:
                self.skipped_batches += 1
                self.last_problem = result.problem
            for name, value in result.counts.items():
                counts[name] = counts.get(name, 0) + value
        self.last_counts = counts

    def diagnostics(self) -> dict[str, float]:
        if not self.last_counts:  # not trained yet
            return {}
        counts = self.last_counts
        return {
            "fallbacks": float(sum(counts[key] for key in FALLBACK_STATS)),
            "precision_floors": float(sum(counts[key] for key in FLOOR_STATS)),
            **{f"fg/{key}": float(value) for key, value in counts.items()},
            "skipped_batches": float(self.skipped_batches),
        }

    def state_members(self) -> dict[str, bytes]:
        return {f"net{j}.npz": net.to_bytes() for j, net in enumerate(self.nets)}

    def load_state_members(self, members: Mapping[str, bytes]) -> None:
        names = [f"net{j}.npz" for j in range(len(self.nets))]
        if sorted(members) != sorted(names):
            raise ValueError(
                f"saved FG-BNN state has members {sorted(members)}, this architecture needs {names}"
            )
        nets = [FactorGraphNet.from_bytes(members[name], source=name) for name in names]
        if any(a.num_params != b.num_params for a, b in zip(nets, self.nets, strict=True)):
            raise ValueError("saved FG-BNN state does not match this architecture")
        self.nets = nets

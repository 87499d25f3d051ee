"""PyTorch MLP approximator (docs/algorithm.md §2.8): 64-64 tanh, linear output (no tanh:
the agent clips), one Adam step (lr 0.003) on the MSE to the target mean per batch; the
predicted std is the fixed ``beta`` (actor 0.05, critic 0.4). Runs on one CPU thread, the
fastest setting for networks this small."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

try:
    import torch
except ImportError as error:  # pragma: no cover - exercised only without torch
    raise ImportError(
        "the 'torch' and 'ivon' approximators need PyTorch: pip install torch==2.13.0 (see README)"
    ) from error


def build_mlp(in_dim: int, out_dim: int, hidden_sizes: Sequence[int]) -> torch.nn.Sequential:
    """``in -> [Linear -> tanh] * len(hidden) -> Linear`` (float32)."""
    layers: list[torch.nn.Module] = []
    width = in_dim
    for hidden in hidden_sizes:
        layers += [torch.nn.Linear(width, int(hidden)), torch.nn.Tanh()]
        width = int(hidden)
    layers.append(torch.nn.Linear(width, out_dim))
    return torch.nn.Sequential(*layers)


class TorchMLPApproximator:
    """Deterministic MLP with a constant predicted std ``beta``."""

    kind = "torch"

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        beta: float,
        seed: int,
        hidden_sizes: Sequence[int] = (64, 64),
        *,
        lr: float = 0.003,
    ) -> None:
        torch.set_num_threads(1)
        self.beta = float(beta)
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            self.model = build_mlp(in_dim, out_dim, hidden_sizes)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=lr)

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with torch.no_grad():
            mean = self.model(torch.as_tensor(X, dtype=torch.float32)).double().numpy()
        return mean, np.full_like(mean, self.beta)

    def train(self, X: np.ndarray, target_mean: np.ndarray, target_std: np.ndarray) -> None:
        inputs = torch.as_tensor(X, dtype=torch.float32)
        targets = torch.as_tensor(target_mean, dtype=torch.float32)
        self.optimizer.zero_grad()
        loss = torch.nn.functional.mse_loss(self.model(inputs), targets)
        loss.backward()
        self.optimizer.step()

    def diagnostics(self) -> dict[str, float]:
        return {}

    def state_members(self) -> dict[str, bytes]:
        buffer = io.BytesIO()
        torch.save(
            {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict()}, buffer
        )
        return {"state.pt": buffer.getvalue()}

    def load_state_members(self, members: Mapping[str, bytes]) -> None:
        state = torch.load(io.BytesIO(members["state.pt"]), weights_only=True)
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])

"""The approximator protocol and the factory that builds one from the config and its role."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from ..agent.config import BA2CConfig

#: The two places an approximator takes in BA2C.
ROLES = ("actor", "critic")


@runtime_checkable
class Approximator(Protocol):
    """``predict(X) -> (mean, std)`` and ``train(X, target_mean, target_std)``, with what it
    reports about the last training (``diagnostics``) and its saved state (``state_members``)."""

    kind: str

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gaussian prediction per output: mean and std, each (n, k)."""
        ...

    def train(self, X: np.ndarray, target_mean: np.ndarray, target_std: np.ndarray) -> None:
        """Learn from one batch of Gaussian targets (n, k)."""
        ...

    def diagnostics(self) -> dict[str, float]:
        """How the last :meth:`train` went, as metrics named relative to the approximator
        (the agent prefixes ``actor/`` or ``critic/``); empty when there is nothing to say."""
        ...

    def state_members(self) -> dict[str, bytes]:
        """Complete state (parameters, optimiser, RNG) as named files of a saved model,
        e.g. ``{"net0.npz": ...}`` or ``{"state.pt": ...}``."""
        ...

    def load_state_members(self, members: Mapping[str, bytes]) -> None:
        """Restore a state written by :meth:`state_members`; raises ``ValueError`` (or
        ``KeyError`` for a missing member) if it does not fit this approximator."""
        ...


def make_approximator(config: BA2CConfig, role: str, in_dim: int, out_dim: int) -> Approximator:
    """The approximator of ``role`` ('actor' or 'critic') for ``in_dim -> out_dim``, of the
    kind ``config.actor`` / ``config.critic`` ('fg', 'torch' or 'ivon'), with that role's
    beta, its seed (stream ``role`` of the run's seed) and its options."""
    from ..agent.seeding import integer_seed  # the agent package imports this one

    if role not in ROLES:
        raise ValueError(f"unknown approximator role {role!r}: expected 'actor' or 'critic'")
    actor = role == "actor"
    kind = config.actor if actor else config.critic
    beta = config.beta_actor if actor else config.beta_critic
    seed = integer_seed(config.seed, role)
    if kind == "fg":
        from .factor_graph import FactorGraphApproximator

        return FactorGraphApproximator(
            in_dim,
            out_dim,
            beta,
            seed,
            config.hidden_sizes,
            leak=config.leak,
            num_iterations=config.num_iterations,
            independent=actor and config.independent_networks,
            on_numerical_error=config.on_numerical_error,
            precision=config.precision,
            window=getattr(config, f"{role}_window", 0),
        )
    if kind == "torch":
        from .torch_mlp import TorchMLPApproximator

        return TorchMLPApproximator(
            in_dim,
            out_dim,
            beta,
            seed,
            config.hidden_sizes,
            lr=config.torch_lr,
            steps=getattr(config, "torch_steps", 1),
        )
    if kind == "ivon":
        from .ivon_mlp import IVONApproximator

        return IVONApproximator(
            in_dim,
            out_dim,
            beta,
            seed,
            config.hidden_sizes,
            lr=config.ivon_lr,
            ess=config.ivon_ess,
            train_samples=(
                config.ivon_actor_train_samples if actor else config.ivon_critic_train_samples
            ),
            predict_samples=config.ivon_predict_samples,
            # The reference's IVON std: population std for the actor, sample std (n - 1)
            # for the critic, each plus its beta.
            std_ddof=0 if actor else 1,
        )
    raise ValueError(f"unknown approximator {kind!r}: expected 'fg', 'torch' or 'ivon'")

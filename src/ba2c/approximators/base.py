"""The approximator protocol: what an agent asks of a network, whichever kind it is.

The factory that builds one from an agent's config is the agent's
(:func:`ba2c.agent.networks.make_approximator`): this layer knows no agent."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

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

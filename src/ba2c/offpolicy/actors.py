"""BOAC's two actors behind one interface (docs/offpolicy.md §4): the FG-BNN with its
window of EP sites (``actor='fg'``) and the PyTorch MLP (``actor='torch'``).

The agent acts, trains, saves and restores through :class:`SiteActor` or
:class:`TorchActor` and never asks which one it holds: what differs between them (the
FG actor trains a block into its own EP site and is saved with the critics' site
networks; the PyTorch actor takes one Adam step and is saved as its parameters and
optimiser) lives here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..fg import SiteNet

if TYPE_CHECKING:
    from ..approximators.torch_mlp import TorchMLPApproximator

__all__ = ["SiteActor", "TorchActor"]

#: Trains one block into a site network; returns whether the batch was skipped.
BlockFit = Callable[[SiteNet, int, np.ndarray, np.ndarray, np.ndarray], bool]
#: Member-name prefix of the PyTorch actor's state in a saved model.
TORCH_PREFIX = "actor/"


class SiteActor:
    """The FG-BNN actor: a :class:`~ba2c.fg.SiteNet` whose posterior is the product of
    the EP sites of its last ``actor_window`` blocks; a block trained again replaces its
    own site. ``fit`` trains a block into it (the agent's, shared with the critics)."""

    def __init__(self, model: SiteNet, fit: BlockFit) -> None:
        self.model = model
        self._fit = fit

    def predict(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and std of the actions for ``obs``."""
        return self.model.net.predict(obs)

    def train(
        self, block: int, obs: np.ndarray, target: np.ndarray, target_std: np.ndarray
    ) -> bool:
        """Train ``block``'s pseudo targets into its site; whether the batch was skipped."""
        return self._fit(self.model, block, obs, target, target_std)

    def site_networks(self) -> dict[str, SiteNet]:
        """The actor's site network, saved beside the critics'."""
        return {"actor": self.model}

    def state_members(self) -> dict[str, bytes]:
        """Nothing of its own: it is saved with the site networks."""
        return {}

    def load_state_members(self, members: dict[str, bytes]) -> None:
        """Nothing of its own: it is restored with the site networks."""


class TorchActor:
    """The PyTorch MLP actor: one Adam step per block on the same pseudo targets; its
    predicted std is the fixed ``beta_actor``."""

    def __init__(self, model: TorchMLPApproximator) -> None:
        self.model = model

    def predict(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and (fixed) std of the actions for ``obs``."""
        return self.model.predict(obs)

    def train(
        self, block: int, obs: np.ndarray, target: np.ndarray, target_std: np.ndarray
    ) -> bool:
        """One Adam step toward the pseudo targets (it keeps no per-block state, and never
        skips a batch)."""
        self.model.train(obs, target, target_std)
        return False

    def site_networks(self) -> dict[str, SiteNet]:
        """None: it has no EP sites."""
        return {}

    def state_members(self) -> dict[str, bytes]:
        """Its parameters and optimiser state, under ``actor/`` in the saved model."""
        return {f"{TORCH_PREFIX}{name}": data for name, data in self.model.state_members().items()}

    def load_state_members(self, members: dict[str, bytes]) -> None:
        """Restore from a saved model's members (those under ``actor/``)."""
        self.model.load_state_members(
            {
                name[len(TORCH_PREFIX) :]: data
                for name, data in members.items()
                if name.startswith(TORCH_PREFIX)
            }
        )

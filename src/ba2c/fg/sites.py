"""A posterior made of named EP sites: data that is trained again without being counted twice.

Sequential EP (docs/algorithm.md §1.9) folds each batch's message into the posterior
once. Replaying data (an off-policy learner trains on a replay buffer, and its targets
move as it learns) would count a batch again each time it is trained. :class:`SiteNet`
keeps every trained batch's message under a key, so that the posterior is always

    q = prior * prod_{key} M_key

and training a key again first divides its old message out (the cavity), trains the
batch on the cavity and stores the new message: the EP site update. Each batch is in the
posterior exactly once, however often it is trained; removing a key takes its data out.
With ``max_sites`` the posterior holds only the most recently trained keys (the least
recently trained is removed first): a sliding window that follows targets which move,
where a posterior of everything ever trained would stay with the old targets.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterator

import numpy as np

from .network import BatchResult, FactorGraphNet, is_positive_int


class SiteNet:
    """A :class:`FactorGraphNet` whose posterior is its prior times one message per key.

    Args:
        net: the network (its current posterior is taken as the prior of the sites).
        max_sites: keep at most this many keys (the least recently trained is removed);
            None keeps every key until :meth:`remove`.

    Example:
        >>> sites = SiteNet(FactorGraphNet(2, seed=0))
        >>> sites.fit("block 0", X, Y)      # trained once
        >>> sites.fit("block 0", X, Y)      # trained again: replaces its own message
        >>> sites.remove("block 0")         # the posterior is the prior again
    """

    def __init__(self, net: FactorGraphNet, max_sites: int | None = None) -> None:
        if max_sites is not None and not is_positive_int(max_sites):
            raise ValueError(f"max_sites={max_sites!r}: must be an int >= 1 or None")
        self.net = net
        self.max_sites = None if max_sites is None else int(max_sites)
        self._base_tau, self._base_rho = net.posterior_natural()
        # insertion order = order of the last training: the first key is the oldest
        self._messages: dict[Hashable, tuple[np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------ the sites
    def __len__(self) -> int:
        return len(self._messages)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._messages

    def __iter__(self) -> Iterator[Hashable]:
        return iter(list(self._messages))

    def keys(self) -> list[Hashable]:
        """The keys in the posterior, least recently trained first."""
        return list(self._messages)

    def message(self, key: Hashable) -> tuple[np.ndarray, np.ndarray]:
        """The stored message ``(tau, rho)`` of ``key`` (copies)."""
        tau, rho = self._messages[key]
        return tau.copy(), rho.copy()

    def fit(
        self,
        key: Hashable,
        X: np.ndarray,
        Y: np.ndarray,
        Y_std: np.ndarray | None = None,
        num_iterations: int = 1,
        order: np.ndarray | None = None,
        on_numerical_error: str = "raise",
    ) -> BatchResult:
        """Train the batch of ``key`` on the cavity (the posterior without its old message,
        if it has one) and store its new message (arguments as
        :meth:`FactorGraphNet.train_batch`). A batch skipped for numerical health
        (``on_numerical_error='skip'``) leaves the posterior and the sites as they were.
        Returns the training result."""
        net = self.net
        before = net.posterior_natural()
        old = self._messages.pop(key, None)
        if old is not None:
            self._divide_out(*old)
        result = net.train_batch(
            X,
            Y,
            Y_std,
            num_iterations=num_iterations,
            order=order,
            on_numerical_error=on_numerical_error,
        )
        if result.skipped:
            net.set_posterior_natural(*before)
            if old is not None:
                self._messages[key] = old
            return result
        self._messages[key] = (result.message_tau, result.message_rho)
        while self.max_sites is not None and len(self._messages) > self.max_sites:
            self.remove(next(iter(self._messages)))
        return result

    def remove(self, key: Hashable) -> None:
        """Take the data of ``key`` out of the posterior (``KeyError`` if it has none)."""
        self._divide_out(*self._messages.pop(key))

    def clear(self) -> None:
        """Remove every site: the posterior becomes the prior of the sites."""
        self._messages.clear()
        self.net.set_posterior_natural(self._base_tau, self._base_rho)

    def _divide_out(self, tau: np.ndarray, rho: np.ndarray) -> None:
        try:
            self.net.divide_out(tau, rho)
        except ValueError:
            # a negative-precision message whose removal would leave a non-positive
            # precision after rounding: rebuild from the prior and the remaining sites
            self.rebuild()

    def rebuild(self) -> None:
        """Recompute the posterior as the prior times every stored message (removes the
        rounding that many divisions and multiplications accumulate)."""
        tau, rho = self._base_tau.copy(), self._base_rho.copy()
        for message_tau, message_rho in self._messages.values():
            tau += message_tau
            rho += message_rho
        if not np.all(rho > 0):
            raise ValueError(
                "the sites' product has a non-positive precision: the stored messages do "
                "not form a proper posterior"
            )
        self.net.set_posterior_natural(tau, rho)

    # ------------------------------------------------------------------ persistence
    def state_arrays(self) -> dict[str, np.ndarray]:
        """The sites as arrays: the prior of the sites and one row of messages per key
        (keys themselves are the caller's: :meth:`keys` gives their order)."""
        count, size = len(self._messages), self.net.num_params
        taus = np.empty((count, size))
        rhos = np.empty((count, size))
        for row, (tau, rho) in enumerate(self._messages.values()):
            taus[row], rhos[row] = tau, rho
        return {
            "base_tau": self._base_tau,
            "base_rho": self._base_rho,
            "site_tau": taus,
            "site_rho": rhos,
        }

    def load_state_arrays(self, keys: list[Hashable], arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state_arrays` gave, with the keys in :meth:`keys` order (the
        network's posterior is restored separately, with the network)."""
        size = self.net.num_params
        taus, rhos = np.asarray(arrays["site_tau"]), np.asarray(arrays["site_rho"])
        if taus.shape != (len(keys), size) or rhos.shape != taus.shape:
            raise ValueError(
                f"saved sites have shape {taus.shape}, expected ({len(keys)}, {size}) "
                "for these keys and this network"
            )
        self._base_tau = np.array(arrays["base_tau"], dtype=np.float64)
        self._base_rho = np.array(arrays["base_rho"], dtype=np.float64)
        self._messages = {key: (taus[row].copy(), rhos[row].copy()) for row, key in enumerate(keys)}

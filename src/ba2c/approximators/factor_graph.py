"""FG-BNN approximator: :class:`ba2c.fg.FactorGraphNet` behind the agent's interface.

With ``independent=True`` (option ``independent_networks``) every output dimension gets
its own single-output network, seeded ``seed + j``. Its diagnostics are how hard the
approximation worked in the last update: the LeakyReLU fallbacks and precision floors of
docs/algorithm.md §1.10 (the counters of :mod:`ba2c.fg.kernels`, each also on its own) and
the batches skipped after a numerical failure (``on_numerical_error='skip'``).
``precision`` is the networks' (:class:`ba2c.fg.FactorGraphNet`; option ``precision``).
Its saved state is one member per network, ``net0.npz``, ``net1.npz``, ... (each the
network's own file format).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from ..fg import FactorGraphNet, SiteNet, default_layers
from ..fg.kernels import FALLBACK_STATS, FLOOR_STATS


class FactorGraphApproximator:
    """Gaussian regression with one (or one per output) factor-graph BNN."""

    kind = "fg"
    #: Its training touches only its own networks and releases the GIL: it may run beside
    #: another's (:mod:`.parallel`).
    parallel_training = True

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
        precision: str = "float64",
        window: int = 0,
    ) -> None:
        self.num_iterations = num_iterations
        self.on_numerical_error = on_numerical_error
        self.skipped_batches = 0
        self.last_problem: str | None = None
        self.independent = independent
        self.in_dim, self.out_dim = in_dim, out_dim
        outputs = [1] * out_dim if independent else [out_dim]
        self.nets = [
            FactorGraphNet(
                in_dim,
                default_layers(k, beta, hidden_sizes, leak),
                seed=seed + j,
                precision=precision,
            )
            for j, k in enumerate(outputs)
        ]
        #: Option ``actor_window`` / ``critic_window``: each network's posterior is its
        #: prior times the EP messages of the last ``window`` batches (0: of every batch).
        self.window = int(window)
        self.sites = [SiteNet(net, self.window) for net in self.nets] if self.window else None
        #: Batches trained (the key of each batch's site).
        self.batches = 0
        #: The kernel's counters (``stats_to_counts`` names) summed over the nets, of the
        #: last :meth:`train`.
        self.last_counts: dict[str, int] = {}

    def scale_output_prior(self, target_std: np.ndarray, probe_rows: int = 256) -> None:
        """Scale each untrained network's output-layer prior (weight means and stds, bias
        std) so that its predictive std beyond ``beta`` (root mean square over unit-scale inputs:
        ``probe_rows`` standard-normal rows of a fixed generator) is ``target_std`` per
        output. Moment propagation (docs/algorithm.md §1.4) makes the output's variance from
        the weights scale with the square of that factor exactly, so one factor per output
        suffices. Used by the option ``actor_prior_std``: a fresh actor then explores at
        a chosen fraction of the action range instead of one set by the input scale."""
        target_std = np.broadcast_to(np.asarray(target_std, dtype=np.float64), (self.out_dim,))
        probe = np.random.default_rng(0).standard_normal((probe_rows, self.in_dim))
        start = 0
        for net in self.nets:
            if net.num_batches_trained:
                raise ValueError("scale_output_prior: the network is already trained")
            _, std = net.predict(probe)
            width = std.shape[1]
            weight_std = np.sqrt(np.maximum(np.mean(std**2, axis=0) - net.beta**2, 1e-300))
            factor = target_std[start : start + width] / weight_std
            start += width
            prior = net.posterior()
            last = prior[-1]
            last["W_mean"] = last["W_mean"] * factor
            last["W_var"] = last["W_var"] * factor**2
            last["b_mean"] = last["b_mean"] * factor
            last["b_var"] = last["b_var"] * factor**2
            net.set_prior(prior)
        if self.sites is not None:  # the sites' prior is the scaled one
            self.sites = [SiteNet(net, self.window) for net in self.nets]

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
            batch = (X, target_mean[:, columns], target_std[:, columns])
            options = {
                "num_iterations": self.num_iterations,
                "on_numerical_error": self.on_numerical_error,
            }
            result = (
                net.train_batch(*batch, **options)
                if self.sites is None
                else self.sites[j].fit(self.batches, *batch, **options)
            )
            if result.skipped:
                self.skipped_batches += 1
                self.last_problem = result.problem
            for name, value in result.counts.items():
                counts[name] = counts.get(name, 0) + value
        self.last_counts = counts
        self.batches += 1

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
        members = {f"net{j}.npz": net.to_bytes() for j, net in enumerate(self.nets)}
        for j, sites in enumerate(self.sites or ()):
            arrays = {**sites.state_arrays(), "keys": np.array(sites.keys(), dtype=np.int64)}
            buffer = io.BytesIO()
            np.savez(buffer, **arrays, batches=np.int64(self.batches))
            members[f"sites{j}.npz"] = buffer.getvalue()
        return members

    def load_state_members(self, members: Mapping[str, bytes]) -> None:
        names = [f"net{j}.npz" for j in range(len(self.nets))]
        if self.sites is not None:
            names += [f"sites{j}.npz" for j in range(len(self.nets))]
        if sorted(members) != sorted(names):
            raise ValueError(
                f"saved FG-BNN state has members {sorted(members)}, this architecture needs "
                f"{sorted(names)}"
            )
        nets = [
            FactorGraphNet.from_bytes(members[f"net{j}.npz"], source=f"net{j}.npz")
            for j in range(len(self.nets))
        ]
        if any(a.num_params != b.num_params for a, b in zip(nets, self.nets, strict=True)):
            raise ValueError("saved FG-BNN state does not match this architecture")
        self.nets = nets
        if self.sites is not None:
            self.sites = [SiteNet(net, self.window) for net in nets]
            for j, sites in enumerate(self.sites):
                with np.load(io.BytesIO(members[f"sites{j}.npz"]), allow_pickle=False) as saved:
                    arrays = {name: saved[name] for name in saved.files}
                sites.load_state_arrays([int(k) for k in arrays["keys"]], arrays)
                self.batches = int(arrays["batches"])

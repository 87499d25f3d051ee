"""The one interface the BA2C agent sees (docs/algorithm.md §2.8).

An approximator maps inputs (n, d) to a Gaussian per output: ``predict(X) -> (mean, std)``,
and learns from one batch of Gaussian targets: ``train(X, target_mean, target_std)``. The
agent code is the same for all of them:

- ``"fg"``: the factor-graph BNN trained by expectation propagation (:mod:`.factor_graph`).
- ``"torch"``: a 64-64 tanh MLP with one Adam step per batch and a fixed std (:mod:`.torch_mlp`).
- ``"ivon"``: the same MLP trained by the IVON variational optimiser (:mod:`.ivon_mlp`).
"""

from __future__ import annotations

from .base import ROLES, Approximator

__all__ = ["ROLES", "Approximator"]

"""The agent's networks: the approximator of each role built from a :class:`BA2CConfig`
(docs/algorithm.md §2.8).

The factory lives with the agent because it reads the agent's config and derives each
role's seed from the run's (docs/algorithm.md §2.9); the approximators themselves
(:mod:`ba2c.approximators`) know nothing of either.
"""

from __future__ import annotations

from ..approximators import ROLES, Approximator
from ..approximators.factor_graph import FactorGraphApproximator
from .config import BA2CConfig
from .seeding import integer_seed


def make_approximator(config: BA2CConfig, role: str, in_dim: int, out_dim: int) -> Approximator:
    """The approximator of ``role`` ('actor' or 'critic') for ``in_dim -> out_dim``, of the
    kind ``config.actor`` / ``config.critic`` ('fg', 'torch' or 'ivon'), with that role's
    beta, its seed (stream ``role`` of the run's seed) and its options."""
    if role not in ROLES:
        raise ValueError(f"unknown approximator role {role!r}: expected 'actor' or 'critic'")
    actor = role == "actor"
    kind = config.actor if actor else config.critic
    beta = config.beta_actor if actor else config.beta_critic
    seed = integer_seed(config.seed, role)
    if kind == "fg":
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
            window=config.actor_window if actor else config.critic_window,
        )
    if kind == "torch":
        # PyTorch is an optional dependency, and heavy to import: only a torch network loads it
        from ..approximators.torch_mlp import TorchMLPApproximator

        return TorchMLPApproximator(
            in_dim,
            out_dim,
            beta,
            seed,
            config.hidden_sizes,
            lr=config.torch_lr,
            steps=config.torch_steps,
        )
    if kind == "ivon":
        # IVON and PyTorch are optional dependencies: only an IVON network loads them
        from ..approximators.ivon_mlp import IVONApproximator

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

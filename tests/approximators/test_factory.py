"""make_approximator builds each approximator from the config and its role."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c import BA2CConfig
from ba2c.agent.networks import make_approximator
from ba2c.agent.seeding import integer_seed
from ba2c.approximators import Approximator
from ba2c.approximators.factor_graph import FactorGraphApproximator
from ba2c.approximators.ivon_mlp import IVONApproximator
from ba2c.approximators.torch_mlp import TorchMLPApproximator

X = np.random.default_rng(0).normal(size=(5, 3))


@pytest.mark.parametrize(
    ("kind", "cls"),
    [("fg", FactorGraphApproximator), ("torch", TorchMLPApproximator), ("ivon", IVONApproximator)],
)
def test_each_kind_in_each_role(kind, cls):
    config = BA2CConfig(
        actor=kind, critic=kind, hidden_sizes=(8,), beta_actor=0.07, beta_critic=0.3
    )
    actor = make_approximator(config, "actor", 3, 2)
    critic = make_approximator(config, "critic", 3, 1)
    for approximator, out_dim, beta in ((actor, 2, 0.07), (critic, 1, 0.3)):
        assert isinstance(approximator, cls) and isinstance(approximator, Approximator)
        mean, std = approximator.predict(X)
        assert mean.shape == std.shape == (5, out_dim)
        assert std.min() >= beta - 1e-12


def test_the_roles_get_their_options():
    config = BA2CConfig(
        actor="ivon",
        critic="ivon",
        ivon_actor_train_samples=2,
        ivon_critic_train_samples=5,
        ivon_predict_samples=4,
        hidden_sizes=(8,),
    )
    actor, critic = (make_approximator(config, role, 3, 1) for role in ("actor", "critic"))
    assert (actor.train_samples, actor.std_ddof) == (2, 0)
    assert (critic.train_samples, critic.std_ddof) == (5, 1)
    assert actor.predict_samples == critic.predict_samples == 4
    config = BA2CConfig(independent_networks=True, num_iterations=2, hidden_sizes=(8,))
    actor, critic = (make_approximator(config, role, 3, 3) for role in ("actor", "critic"))
    assert len(actor.nets) == 3 and len(critic.nets) == 1  # independence is the actor's
    assert actor.num_iterations == critic.num_iterations == 2


def test_the_seed_is_the_roles_stream():
    config = BA2CConfig(hidden_sizes=(8,), seed=4)
    actor = make_approximator(config, "actor", 3, 1)
    critic = make_approximator(config, "critic", 3, 1)
    assert actor.nets[0].seed == integer_seed(4, "actor")
    assert critic.nets[0].seed == integer_seed(4, "critic")
    again = make_approximator(config, "actor", 3, 1)
    np.testing.assert_array_equal(again.predict(X)[0], actor.predict(X)[0])


def test_unknown_role_is_named():
    with pytest.raises(ValueError, match="unknown approximator role 'policy'"):
        make_approximator(BA2CConfig(), "policy", 3, 1)

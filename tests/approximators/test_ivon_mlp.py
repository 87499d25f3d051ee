"""The IVON approximator's predictive std is the posterior samples' std plus beta, as in
the reference implementation (population std for the actor, sample std for the critic)."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c import BA2C
from ba2c.approximators.ivon_mlp import IVONApproximator

X = np.random.default_rng(0).normal(size=(64, 3))


def _spread(beta: float, ddof: int, samples: int = 10) -> np.ndarray:
    """The predicted std minus beta of a fresh approximator (same seed: same samples)."""
    approximator = IVONApproximator(3, 1, beta, seed=0, std_ddof=ddof, predict_samples=samples)
    return approximator.predict(X)[1] - beta


def test_beta_is_added_to_the_sample_std_not_in_quadrature():
    small, large = _spread(0.05, 0), _spread(0.4, 0)
    np.testing.assert_allclose(small, large, rtol=0, atol=1e-12)
    assert np.all(small > 0.001)  # the posterior's spread is visible beside beta


def test_sample_std_uses_n_minus_1_for_ddof_1():
    population, sample = _spread(0.4, 0), _spread(0.4, 1)
    np.testing.assert_allclose(sample, population * np.sqrt(10 / 9), rtol=1e-9)


def test_one_sample_predicts_beta():
    for ddof in (0, 1):
        np.testing.assert_array_equal(_spread(0.05, ddof, samples=1), 0.0)


def test_agent_uses_population_std_for_actor_and_sample_std_for_critic():
    model = BA2C("Pendulum-v1", actor="ivon", critic="ivon", n_envs=4, seed=0)
    assert model.actor.std_ddof == 0 and model.critic.std_ddof == 1
    std = model.actor.predict(X)[1]
    # a fresh IVON actor's std is about 0.055 (0.0505 if beta were added in quadrature)
    assert std.mean() == pytest.approx(0.055, abs=0.003)


class _RecordingCritic:
    """Wraps a critic and records the inputs of every prediction."""

    def __init__(self, critic) -> None:
        self.critic, self.calls = critic, []

    def predict(self, X):
        self.calls.append(np.array(X))
        return self.critic.predict(X)

    def __getattr__(self, name):
        return getattr(self.critic, name)


def test_values_at_s_and_next_s_are_separate_predictions():
    model = BA2C(
        "Pendulum-v1",
        critic="ivon",
        n_envs=6,
        seed=0,
        pre_execution_factor=0,
        log_realised_shift=False,
    )
    envs = model._ensure_envs()
    obs = envs.obs.copy()
    model.critic = _RecordingCritic(model.critic)
    model.learn(6)
    assert [call.shape for call in model.critic.calls] == [(6, 3), (6, 3)]
    np.testing.assert_array_equal(model.critic.calls[0], obs)
    assert not np.array_equal(model.critic.calls[1], obs)


def test_state_member_round_trip_includes_the_sampling_generator():
    approximator = IVONApproximator(3, 1, 0.05, seed=0, hidden_sizes=(8,))
    approximator.train(X, X[:, :1], np.ones((64, 1)))
    members = approximator.state_members()
    assert list(members) == ["state.pt"]
    fresh = IVONApproximator(3, 1, 0.05, seed=3, hidden_sizes=(8,))
    fresh.load_state_members(members)
    # posterior samples drawn with the restored generator: the same prediction
    for a, b in zip(fresh.predict(X), approximator.predict(X), strict=True):
        np.testing.assert_array_equal(a, b)
    assert fresh.diagnostics() == {}

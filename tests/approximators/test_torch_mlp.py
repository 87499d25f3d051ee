"""The PyTorch MLP approximator: fixed std, one Adam step per batch, its state member."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.approximators.torch_mlp import TorchMLPApproximator

rng = np.random.default_rng(0)
X = rng.normal(size=(16, 3))
Y = rng.normal(size=(16, 2))


def test_std_is_beta_and_one_step_lowers_the_loss():
    approximator = TorchMLPApproximator(3, 2, 0.05, 0, (8,), lr=0.01)
    mean, std = approximator.predict(X)
    np.testing.assert_array_equal(std, np.full((16, 2), 0.05))
    before = np.mean((mean - Y) ** 2)
    approximator.train(X, Y, np.ones_like(Y))
    assert np.mean((approximator.predict(X)[0] - Y) ** 2) < before
    assert approximator.diagnostics() == {}


def test_state_member_round_trip_includes_the_optimiser():
    approximator = TorchMLPApproximator(3, 2, 0.05, 0, (8,))
    approximator.train(X, Y, np.ones_like(Y))
    members = approximator.state_members()
    assert list(members) == ["state.pt"]
    fresh = TorchMLPApproximator(3, 2, 0.05, 5, (8,))
    fresh.load_state_members(members)
    np.testing.assert_array_equal(fresh.predict(X)[0], approximator.predict(X)[0])
    fresh.train(X, Y, np.ones_like(Y))  # Adam's moments came back: the same next step
    approximator.train(X, Y, np.ones_like(Y))
    np.testing.assert_array_equal(fresh.predict(X)[0], approximator.predict(X)[0])


def test_missing_member_is_named():
    with pytest.raises(KeyError, match="state.pt"):
        TorchMLPApproximator(3, 2, 0.05, 0, (8,)).load_state_members({})

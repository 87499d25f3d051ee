"""The FG-BNN approximator: its layer stack, its diagnostics and its state members."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.approximators.factor_graph import FactorGraphApproximator
from ba2c.fg import LeakyReLU, Linear, Regression, default_layers
from ba2c.fg.kernels import FALLBACK_STATS, FLOOR_STATS, STAT_NAMES

rng = np.random.default_rng(0)
X = rng.normal(size=(16, 3))
Y = rng.normal(size=(16, 2))
S = np.full((16, 2), 0.3)


def test_default_layers_is_the_one_stack_builder():
    assert default_layers() == [
        Linear(64),
        LeakyReLU(0.1),
        Linear(64),
        LeakyReLU(0.1),
        Linear(1),
        Regression(0.05),
    ]
    assert default_layers(2, 0.4, (8, 4), 0.2) == [
        Linear(8),
        LeakyReLU(0.2),
        Linear(4),
        LeakyReLU(0.2),
        Linear(2),
        Regression(0.4),
    ]
    assert default_layers(1, 0.05, 16) == default_layers(1, 0.05, (16, 16))
    assert default_layers(3, 0.1, ()) == [Linear(3), Regression(0.1)]
    approximator = FactorGraphApproximator(3, 2, 0.05, 0, (8,), leak=0.3)
    assert approximator.nets[0].layers == default_layers(2, 0.05, (8,), 0.3)


def test_diagnostics_name_the_kernel_statistics():
    approximator = FactorGraphApproximator(3, 2, 0.05, 0, (8,))
    assert approximator.diagnostics() == {}  # before any training
    approximator.train(X, Y, S)
    diagnostics = approximator.diagnostics()
    counts = approximator.last_counts
    assert set(counts) == set(STAT_NAMES)
    assert list(diagnostics) == [
        "fallbacks",
        "precision_floors",
        *(f"fg/{name}" for name in counts),
        "skipped_batches",
    ]
    assert diagnostics["fallbacks"] == sum(counts[name] for name in FALLBACK_STATS)
    assert diagnostics["precision_floors"] == sum(counts[name] for name in FLOOR_STATS)
    # every example passes the 8 LeakyReLUs of the forward sweep, 3 EP passes
    forward = sum(counts[name] for name in STAT_NAMES if name.startswith("fwd_"))
    assert forward == 16 * 8 * 3
    assert diagnostics["skipped_batches"] == 0.0
    assert all(isinstance(value, float) for value in diagnostics.values())


def test_independent_nets_sum_their_counts():
    joint = FactorGraphApproximator(3, 2, 0.05, 0, (8,))
    independent = FactorGraphApproximator(3, 2, 0.05, 0, (8,), independent=True)
    assert len(independent.nets) == 2
    joint.train(X, Y, S)
    independent.train(X, Y, S)
    forward = [
        sum(a.last_counts[n] for n in STAT_NAMES if n.startswith("fwd_"))
        for a in (joint, independent)
    ]
    assert forward[1] == 2 * forward[0]


def test_skipped_batches_are_counted():
    approximator = FactorGraphApproximator(3, 1, 0.05, 0, (8,), on_numerical_error="skip")
    approximator.train(X, np.full((16, 1), 1e308), np.full((16, 1), 0.1))
    assert approximator.diagnostics()["skipped_batches"] == 1.0
    assert approximator.last_problem.startswith("numerical failure")


def test_state_members_round_trip():
    approximator = FactorGraphApproximator(3, 2, 0.05, 1, (8,), independent=True)
    approximator.train(X, Y, S)
    members = approximator.state_members()
    assert sorted(members) == ["net0.npz", "net1.npz"]
    fresh = FactorGraphApproximator(3, 2, 0.05, 9, (8,), independent=True)
    fresh.load_state_members(members)
    for a, b in zip(fresh.predict(X), approximator.predict(X), strict=True):
        np.testing.assert_array_equal(a, b)
    fresh.train(X, Y, S)  # the example-order generators came back too
    approximator.train(X, Y, S)
    np.testing.assert_array_equal(fresh.predict(X)[0], approximator.predict(X)[0])


def test_state_members_of_another_architecture_are_refused():
    members = FactorGraphApproximator(3, 2, 0.05, 0, (8,)).state_members()
    with pytest.raises(
        ValueError,
        match=r"has members \['net0.npz'\], this architecture "
        r"needs \['net0.npz', 'net1.npz'\]",
    ):
        FactorGraphApproximator(3, 2, 0.05, 0, (8,), independent=True).load_state_members(members)
    with pytest.raises(ValueError, match="does not match this architecture"):
        FactorGraphApproximator(3, 2, 0.05, 0, (4,)).load_state_members(members)

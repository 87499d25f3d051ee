"""Numerical health: a non-finite message stops training with a diagnostic (or skips the
batch) and never reaches the posterior; fallbacks and floors are counted. Training checks
run for both precisions of the sweeps."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, NumericalHealthError, Regression


@pytest.fixture(params=["float64", "float32"])
def precision(request) -> str:
    return request.param


def _net(precision: str = "float64"):
    return FactorGraphNet(
        2, [Linear(4), LeakyReLU(0.1), Linear(1), Regression(0.05)], seed=0, precision=precision
    )


def _overflowing_batch():
    X = np.ones((6, 2))
    Y = np.zeros((6, 1))
    Y[3] = 1e306  # finite, but its regression message's tau = y / 0.05^2 overflows to inf
    return X, Y


def test_non_finite_message_raises_a_diagnostic_and_keeps_the_posterior(precision):
    net = _net(precision)
    before = net.posterior_natural()
    X, Y = _overflowing_batch()
    with pytest.raises(
        NumericalHealthError,
        match=r"example 3 sent the .* of Linear layer 1"
        r".*posterior was left as before",
    ) as info:
        net.train_batch(X, Y, order=np.arange(6))
    details = info.value.details
    assert details["example"] == 3 and details["layer"] == 1 and details["pass"] == 0
    assert not np.isfinite(details["message_tau"])
    after = net.posterior_natural()
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])
    assert net.num_batches_trained == 0


def test_diagnostic_names_the_parameter_of_a_layer_stored_transposed(precision):
    """The kernel stores a narrow last layer (out, in); the diagnostic still names the
    parameter by its place in the flat vector."""
    net = FactorGraphNet(
        2, [Linear(4), LeakyReLU(0.1), Linear(3), Regression(0.05)], seed=0, precision=precision
    )
    X = np.ones((6, 2))
    Y = np.zeros((6, 3))
    Y[3, 2] = 1e306  # overflows output 2's messages only
    with pytest.raises(NumericalHealthError, match=r"example 3 sent the weight W1\[0, 2\]"):
        net.train_batch(X, Y, order=np.arange(6))


def test_skip_option_drops_the_batch(precision):
    net = _net(precision)
    before = net.posterior_natural()
    result = net.train_batch(*_overflowing_batch(), on_numerical_error="skip")
    assert result.skipped and "non-finite" in result.problem
    np.testing.assert_array_equal(before[1], net.posterior_natural()[1])
    healthy = net.train_batch(np.ones((6, 2)), np.zeros(6), on_numerical_error="skip")
    assert not healthy.skipped and net.num_batches_trained == 1
    with pytest.raises(ValueError, match="on_numerical_error"):
        net.train_batch(np.ones((6, 2)), np.zeros(6), on_numerical_error="ignore")


def test_non_finite_prediction_is_reported():
    net = _net()
    with pytest.raises(NumericalHealthError, match="prediction for row 1 is not finite"):
        net.predict(np.array([[0.0, 0.0], [1e300, -1e300]]))


def test_locate_maps_flat_indices_to_parameters():
    net = _net()
    assert net.locate(0) == (0, "W", (0, 0))
    assert net.locate(5) == (0, "W", (1, 1))
    assert net.locate(8) == (0, "b", (0,))
    assert net.locate(12) == (1, "W", (0, 0))
    assert net.locate(16) == (1, "b", (0,))


def test_fallbacks_and_floors_are_counted(precision):
    rng = np.random.default_rng(0)
    net = FactorGraphNet(
        3,
        [Linear(16), LeakyReLU(0.1), Linear(16), LeakyReLU(0.1), Linear(1), Regression(0.05)],
        seed=0,
        precision=precision,
    )
    X = rng.normal(size=(64, 3)) * 3
    result = net.train_batch(X, np.sin(X[:, :1]) * 5, num_iterations=3)
    counts = result.counts
    # every LeakyReLU unit sends one forward and one backward message per example and pass
    forward = sum(v for k, v in counts.items() if k.startswith("fwd_"))
    backward = sum(v for k, v in counts.items() if k.startswith("bwd_") and k != "bwd_floored")
    assert forward == backward == 64 * 3 * 32
    assert counts["fwd_flat_backward"] == 64 * 32  # the first pass has no message from above
    assert counts["bwd_clamped"] + counts["fwd_fallback_precision"] > 0

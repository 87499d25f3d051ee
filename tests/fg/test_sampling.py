"""``FactorGraphNet.sample_parameters`` and ``evaluate``: draws from the posterior
marginals and the network as a plain function of them, against closed forms (a single
Linear layer, where moment propagation is exact) and against ``predict`` (hidden layers)."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, Regression, default_layers

BETA = 0.05


def trained(net: FactorGraphNet, batches: int = 3) -> FactorGraphNet:
    rng = np.random.default_rng(1)
    for _ in range(batches):
        X = rng.normal(size=(64, net.in_dim))
        Y = np.sin(X[:, :1] + 0.5 * X[:, -1:]) * np.ones((1, net.out_dim))
        net.train_batch(X, Y + 0.05 * rng.normal(size=Y.shape), num_iterations=1)
    return net


def linear_net() -> FactorGraphNet:
    return trained(FactorGraphNet(4, [Linear(2), Regression(beta=BETA)], seed=0))


def deep_net() -> FactorGraphNet:
    return trained(FactorGraphNet(3, default_layers(1, BETA), seed=0))


def test_draws_have_the_posterior_marginals() -> None:
    net = linear_net()
    mean = np.concatenate([np.r_[p["W_mean"].ravel(), p["b_mean"]] for p in net.posterior()])
    std = np.sqrt(np.concatenate([np.r_[p["W_var"].ravel(), p["b_var"]] for p in net.posterior()]))
    draws = net.sample_parameters(40_000, rng=0)
    assert draws.shape == (40_000, net.num_params)
    assert np.all(np.abs(draws.mean(axis=0) - mean) < 4.5 * std / np.sqrt(40_000))
    np.testing.assert_allclose(draws.std(axis=0), std, rtol=0.03)


def test_std_scale_scales_the_deviation_from_the_mean_exactly() -> None:
    net = deep_net()
    mean = net.sample_parameters(1, rng=0, std_scale=0.0)[0]
    one = net.sample_parameters(5, rng=7)
    two = net.sample_parameters(5, rng=7, std_scale=2.0)
    np.testing.assert_allclose(two - mean, 2.0 * (one - mean), rtol=1e-12, atol=1e-15)


def test_draws_are_reproducible_and_leave_the_network_stream_alone() -> None:
    net = deep_net()
    state = net.rng.bit_generator.state
    first = net.sample_parameters(3, rng=11)
    np.testing.assert_array_equal(first, net.sample_parameters(3, rng=11))
    generator = np.random.default_rng(11)
    np.testing.assert_array_equal(first, net.sample_parameters(3, rng=generator))
    assert net.rng.bit_generator.state == state


def test_evaluate_is_the_plain_network_at_the_given_weights() -> None:
    net = deep_net()
    X = np.random.default_rng(2).normal(size=(7, 3))
    draws = net.sample_parameters(4, rng=3)
    outputs = net.evaluate(X, draws)
    assert outputs.shape == (4, 7, 1)
    for draw, output in zip(draws, outputs, strict=True):
        hidden = X
        layers = net.unflatten(draw)
        for index, layer in enumerate(layers):
            hidden = hidden @ layer["W"] + layer["b"]
            if index < len(layers) - 1:
                hidden = np.maximum(hidden, 0.1 * hidden)
        np.testing.assert_allclose(output, hidden, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(net.evaluate(X, draw), output)


def test_an_activation_after_the_last_linear_layer_is_applied() -> None:
    net = FactorGraphNet(2, [Linear(3), LeakyReLU(0.2), Regression(beta=BETA)], seed=0)
    X = np.array([[1.0, -2.0], [0.5, 0.5]])
    draw = net.sample_parameters(1, rng=0)[0]
    layer = net.unflatten(draw)[0]
    pre = X @ layer["W"] + layer["b"]
    np.testing.assert_allclose(net.evaluate(X, draw), np.where(pre >= 0, pre, 0.2 * pre))


def test_draws_of_a_linear_network_match_predict_in_closed_form() -> None:
    """One Linear layer: the output is Gaussian, and predict's mean and std (without
    beta) are its exact moments, so the draws agree up to Monte Carlo error."""
    net = linear_net()
    X = np.random.default_rng(4).normal(size=(6, 4))
    mean, std = net.predict(X)
    outputs = net.evaluate(X, net.sample_parameters(40_000, rng=5))
    epistemic = np.sqrt(std**2 - BETA**2)
    assert np.all(np.abs(outputs.mean(axis=0) - mean) < 4.5 * epistemic / np.sqrt(40_000))
    np.testing.assert_allclose(outputs.std(axis=0), epistemic, rtol=0.03)


def test_draws_of_a_deep_network_agree_with_moment_propagation() -> None:
    """Hidden LeakyReLU layers: moment propagation treats every unit as Gaussian, so it
    is close, not exact. Measured on this net: the draws' std 1.04-1.08 times predict's
    without beta, their mean within 0.03 of that std; allowed: 15% and a fifth."""
    net = deep_net()
    X = np.random.default_rng(6).normal(size=(16, 3))
    mean, std = net.predict(X)
    outputs = net.evaluate(X, net.sample_parameters(4_000, rng=7))
    epistemic = np.sqrt(std**2 - BETA**2)
    ratio = outputs.std(axis=0) / epistemic
    assert 0.85 < np.median(ratio) < 1.15
    assert np.all(np.abs(outputs.mean(axis=0) - mean) < 0.2 * epistemic)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_samples": 0}, "num_samples=0"),
        ({"num_samples": True}, "num_samples=True"),
        ({"num_samples": 2.0}, "num_samples=2.0"),
        ({"num_samples": 2, "std_scale": -1.0}, "std_scale=-1.0"),
        ({"num_samples": 2, "std_scale": float("nan")}, "std_scale=nan"),
    ],
)
def test_impossible_draws_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        deep_net().sample_parameters(**kwargs)


def test_evaluate_refuses_parameters_of_the_wrong_shape_or_not_finite() -> None:
    net = linear_net()
    X = np.zeros((2, 4))
    with pytest.raises(ValueError, match=r"expected \(10,\) or \(s, 10\)"):
        net.evaluate(X, np.zeros(9))
    with pytest.raises(ValueError, match=r"expected \(10,\) or \(s, 10\)"):
        net.evaluate(X, np.zeros((2, 2, 10)))
    bad = np.zeros((3, 10))
    bad[2, 4] = np.nan
    with pytest.raises(ValueError, match="parameters contains a non-finite value .* row 2"):
        net.evaluate(X, bad)
    with pytest.raises(ValueError, match=r"X has shape \(2, 3\)"):
        net.evaluate(np.zeros((2, 3)), np.zeros(10))

"""Predictions always reflect the current posterior, although ``predict`` keeps the layer
moments between calls: after training, dividing out, replacing the prior and loading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, Regression
from ba2c.fg.prediction import MAX_REUSED_ROWS


def reference_predict(net: FactorGraphNet, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spec §1 prediction written out plainly from :meth:`FactorGraphNet.posterior`."""
    mean, var = X, np.zeros_like(X)
    for layer, moments in enumerate(net.posterior()):
        w_mean, w_var = moments["W_mean"], moments["W_var"]
        mean, var = (
            mean @ w_mean + moments["b_mean"],
            var @ (w_var + w_mean**2) + mean**2 @ w_var + moments["b_var"],
        )
        alpha = net._leak[layer]
        if not math.isnan(alpha):
            s = np.sqrt(var)
            t = mean / s
            pdf = np.exp(-0.5 * t * t) / math.sqrt(2 * math.pi)
            cdf = 0.5 * np.vectorize(math.erfc)(-t / math.sqrt(2))
            e1 = s * pdf + mean * cdf
            e2 = s * mean * pdf + (var + mean**2) * cdf
            out_mean = (1 - alpha) * e1 + alpha * mean
            var = (1 - alpha**2) * e2 + alpha**2 * (var + mean**2) - out_mean**2
            mean = out_mean
    return mean, np.sqrt(var + net.beta**2)


def assert_predicts_posterior(net: FactorGraphNet, X: np.ndarray) -> None:
    mean, std = net.predict(X)
    ref_mean, ref_std = reference_predict(net, X)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(std, ref_std, rtol=1e-10)
    fresh = FactorGraphNet.from_bytes(net.to_bytes())  # has never predicted
    for got, expected in zip((mean, std), fresh.predict(X), strict=True):
        np.testing.assert_array_equal(got, expected)


@pytest.fixture
def net_and_data():
    rng = np.random.default_rng(3)
    net = FactorGraphNet(
        3,
        [Linear(16), LeakyReLU(0.1), Linear(16), LeakyReLU(0.2), Linear(2), Regression(0.1)],
        seed=5,
    )
    X = rng.normal(size=(40, 3))
    Y = np.stack([np.sin(X[:, 0]), X[:, 1] * X[:, 2]], axis=1)
    return net, X, Y


def test_predictions_follow_training_and_divide_out(net_and_data):
    net, X, Y = net_and_data
    assert_predicts_posterior(net, X)
    before = net.predict(X)[0]
    result = net.train_batch(X, Y)
    assert_predicts_posterior(net, X)
    assert not np.array_equal(net.predict(X)[0], before)
    net.train_batch(X[::-1], Y[::-1])
    assert_predicts_posterior(net, X)
    net.divide_out(result.message_tau, result.message_rho)
    assert_predicts_posterior(net, X)


def test_predictions_follow_set_prior(net_and_data):
    net, X, Y = net_and_data
    net.train_batch(X, Y)
    net.predict(X)
    prior = [
        {key: value * 0.5 if key.endswith("mean") else value * 2.0 for key, value in layer.items()}
        for layer in net.posterior()
    ]
    net.set_prior(prior)
    assert_predicts_posterior(net, X)
    np.testing.assert_allclose(net.posterior()[1]["W_var"], prior[1]["W_var"], rtol=1e-12)


def test_a_skipped_batch_keeps_the_predictions(net_and_data):
    net, X, Y = net_and_data
    net.train_batch(X, Y)
    before = net.predict(X)
    result = net.train_batch(X * 1e200, Y, on_numerical_error="skip")
    assert result.skipped
    for got, expected in zip(net.predict(X), before, strict=True):
        np.testing.assert_array_equal(got, expected)
    assert_predicts_posterior(net, X)


def test_loaded_net_predicts_its_own_posterior(tmp_path, net_and_data):
    net, X, Y = net_and_data
    saved = net.save(tmp_path / "net")
    net.predict(X)
    net.train_batch(X, Y)
    loaded = FactorGraphNet.load(saved)
    untrained = FactorGraphNet(3, net.layers, seed=5)
    for got, expected in zip(loaded.predict(X), untrained.predict(X), strict=True):
        np.testing.assert_array_equal(got, expected)
    assert_predicts_posterior(loaded, X)
    assert_predicts_posterior(net, X)


def test_batches_of_any_size_predict_the_same_rows(net_and_data):
    net, X, Y = net_and_data
    net.train_batch(X, Y)
    rng = np.random.default_rng(8)
    big = rng.normal(size=(MAX_REUSED_ROWS + 7, 3))
    full_mean, full_std = net.predict(big)
    for rows in (slice(0, 5), slice(0, 300), slice(3, 4), slice(0, MAX_REUSED_ROWS)):
        mean, std = net.predict(big[rows])  # BLAS may round differently for other sizes
        np.testing.assert_allclose(mean, full_mean[rows], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(std, full_std[rows], rtol=1e-13)
    earlier = net.predict(X[:5])
    net.predict(X)  # reuses the intermediate arrays: earlier results stay intact
    np.testing.assert_array_equal(earlier[0], net.predict(X[:5])[0])
    assert_predicts_posterior(net, big)

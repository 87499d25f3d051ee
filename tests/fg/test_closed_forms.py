"""Messages and posteriors against closed forms and numerical integration."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import integrate

from ba2c.fg import FactorGraphNet, FGRegressor, Linear, Regression
from ba2c.fg.factors.leaky_relu import (
    BWD_NORMAL,
    FWD_TILTED,
    backward_message,
    forward_message,
    predict_message,
)

ALPHA = 0.1


def _density(x, tau, rho):
    mean, var = tau / rho, 1.0 / rho
    return math.exp(-0.5 * (x - mean) ** 2 / var) / math.sqrt(2 * math.pi * var)


def _lrelu(z):
    return z if z >= 0 else ALPHA * z


def _tilted_moments(f, g, of_output: bool):
    """Moments of y = lrelu(z) (or of z) under f(z) g(lrelu(z)) by adaptive quadrature,
    split at the kink and over +-12 std of f."""
    f_mean, f_std = f[0] / f[1], 1.0 / math.sqrt(f[1])
    lo, hi = f_mean - 12 * f_std, f_mean + 12 * f_std
    points = sorted({lo, min(max(0.0, lo), hi), hi})

    def moment(power):
        def integrand(z):
            value = _lrelu(z) if of_output else z
            return value**power * _density(z, *f) * _density(_lrelu(z), *g)

        return sum(
            integrate.quad(integrand, a, b, epsabs=0, epsrel=1e-12, limit=200)[0]
            for a, b in itertools.pairwise(points)
            if b > a
        )

    m0, m1, m2 = moment(0), moment(1), moment(2)
    mean = m1 / m0
    return mean, m2 / m0 - mean * mean


def _cases():
    rng = np.random.default_rng(7)
    cases = []
    while len(cases) < 25:
        f = (rng.normal() * 2, float(np.exp(rng.uniform(-1.5, 1.5))))
        f = (f[0] * f[1], f[1])
        g = (rng.normal() * 2, float(np.exp(rng.uniform(-1.5, 1.5))))
        g = (g[0] * g[1], g[1])
        if (
            forward_message(*f, *g, ALPHA)[2] == FWD_TILTED
            and backward_message(*f, *g, ALPHA)[2] == BWD_NORMAL
        ):
            cases.append((f, g))
    return cases


@pytest.mark.parametrize(("f", "g"), _cases())
def test_forward_message_matches_integral(f, g):
    mean, var = _tilted_moments(f, g, of_output=True)
    tau, rho, _ = forward_message(*f, *g, ALPHA)
    expected_rho = 1.0 / var - g[1]
    expected_tau = mean / var - g[0]
    assert rho == pytest.approx(expected_rho, rel=1e-7, abs=1e-9)
    assert tau == pytest.approx(expected_tau, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize(("f", "g"), _cases())
def test_backward_message_matches_integral(f, g):
    mean, var = _tilted_moments(f, g, of_output=False)
    tau, rho, _ = backward_message(*f, *g, ALPHA)
    assert rho == pytest.approx(1.0 / var - f[1], rel=1e-7, abs=1e-9)
    assert tau == pytest.approx(mean / var - f[0], rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("mean", [-3.0, -0.4, 0.0, 0.7, 5.0])
@pytest.mark.parametrize("var", [0.01, 1.0, 9.0])
def test_predict_message_matches_integral(mean, var):
    std = math.sqrt(var)
    f = (mean / var, 1.0 / var)
    pts = (mean - 12 * std, min(max(0.0, mean - 12 * std), mean + 12 * std), mean + 12 * std)

    def moment(power):
        return sum(
            integrate.quad(
                lambda z: _lrelu(z) ** power * _density(z, *f), a, b, epsabs=0, epsrel=1e-12
            )[0]
            for a, b in itertools.pairwise(pts)
            if b > a
        )

    m1, m2 = moment(1), moment(2)
    out_var = m2 - m1 * m1
    tau, rho = predict_message(*f, ALPHA)
    assert rho == pytest.approx(1.0 / out_var, rel=1e-8)
    assert tau / rho == pytest.approx(m1, rel=1e-8, abs=1e-12)


def test_single_example_gives_exact_gaussian_posterior_marginals():
    """With one example, the first layer's EP messages use only prior cavities, so each
    weight's marginal is the exact marginal of the Gaussian posterior of linear
    regression with a diagonal prior."""
    rng = np.random.default_rng(3)
    d, beta = 4, 0.3
    net = FactorGraphNet(d, [Linear(1), Regression(beta)], seed=1)
    x = rng.normal(size=d)
    y, y_std = 0.8, 0.2
    net.train_batch(x[None], [[y]], [[y_std]], num_iterations=1)
    prior = FactorGraphNet(d, [Linear(1), Regression(beta)], seed=1).posterior()[0]
    features = np.append(x, 1.0)  # the bias is a weight on a constant input
    prior_mean = np.append(prior["W_mean"][:, 0], prior["b_mean"][0])
    prior_cov = np.diag(np.append(prior["W_var"][:, 0], prior["b_var"][0]))
    noise = beta**2 + y_std**2
    precision = np.linalg.inv(prior_cov) + np.outer(features, features) / noise
    cov = np.linalg.inv(precision)
    mean = cov @ (np.linalg.inv(prior_cov) @ prior_mean + features * y / noise)
    post = net.posterior()[0]
    np.testing.assert_allclose(post["W_mean"][:, 0], mean[:d], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(post["b_mean"][0], mean[d], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(post["W_var"][:, 0], np.diag(cov)[:d], rtol=1e-12)
    np.testing.assert_allclose(post["b_var"][0], cov[d, d], rtol=1e-12)


def test_bayesian_linear_regression_recovers_weights_and_gets_more_certain():
    rng = np.random.default_rng(0)
    d = 5
    w_true = rng.normal(size=(d, 2))
    b_true = np.array([0.5, -1.0])
    net = FactorGraphNet(d, [Linear(2), Regression(0.05)], seed=0)
    X_test = rng.normal(size=(50, d))
    stds = []
    for _ in range(8):
        X = rng.normal(size=(256, d))
        net.train_batch(X, X @ w_true + b_true)
        stds.append(float(np.mean(net.predict(X_test)[1] ** 2 - 0.05**2)))
    post = net.posterior()[0]
    np.testing.assert_allclose(post["W_mean"], w_true, atol=2e-3)
    np.testing.assert_allclose(post["b_mean"], b_true, atol=2e-3)
    # The epistemic part of the predictive variance shrinks with every batch.
    assert all(later < earlier for earlier, later in itertools.pairwise(stds))
    assert stds[-1] < stds[0] / 5


def test_sine_fit_is_accurate_in_range_and_uncertain_outside():
    """y = sin(x) + noise on [-3, 3], 20 batches of 256: in-range RMSE < 0.1 and the
    predictive std at |x| >= 6 at least 1.5x the std inside the data."""
    for seed in (0, 1, 2):
        rng = np.random.default_rng(100 + seed)
        model = FGRegressor(
            hidden_layer_sizes=(64, 64), noise="fixed", standardize=False, random_state=seed
        )
        for _ in range(20):
            x = rng.uniform(-3, 3, size=(256, 1))
            model.partial_fit(x, np.sin(x[:, 0]) + 0.05 * rng.normal(size=256))
        grid = np.linspace(-3, 3, 301)[:, None]
        mean, std_inside = model.predict(grid, return_std=True)
        rmse = float(np.sqrt(np.mean((mean - np.sin(grid[:, 0])) ** 2)))
        far = np.concatenate([np.linspace(-12, -6, 61), np.linspace(6, 12, 61)])[:, None]
        _, std_far = model.predict(far, return_std=True)
        assert rmse < 0.1, (seed, rmse)
        assert std_far.min() >= 1.5 * std_inside.mean(), (seed, std_far.min(), std_inside.mean())

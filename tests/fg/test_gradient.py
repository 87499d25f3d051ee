"""``FactorGraphNet.input_gradient``: the exact input gradient of the predictive mean and
variance, against central finite differences of ``predict`` itself."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, NumericalHealthError, Regression

#: (in_dim, hidden widths, LeakyReLU slope, outputs, activation after the last Linear too)
ARCHITECTURES = {
    "linear-regression": (5, [], 0.1, 2, False),
    "3-64-64-1": (3, [64, 64], 0.1, 1, False),
    "17-16-16-6": (17, [16, 16], 0.2, 6, False),
    "4-8-2-lrelu-out": (4, [8], 0.3, 2, True),
}


def make_net(name: str, trained: bool) -> FactorGraphNet:
    in_dim, hidden, alpha, k, activate_out = ARCHITECTURES[name]
    layers: list = []
    for width in hidden:
        layers += [Linear(width), LeakyReLU(alpha)]
    layers.append(Linear(k))
    if activate_out:
        layers.append(LeakyReLU(0.1))
    layers.append(Regression(beta=0.05))
    net = FactorGraphNet(in_dim, layers, seed=3)
    if trained:
        rng = np.random.default_rng(1)
        for _ in range(3):
            X = rng.normal(size=(32, in_dim))
            Y = np.sin(X @ rng.normal(size=(in_dim, k))) + 0.1 * rng.normal(size=(32, k))
            net.train_batch(X, Y, num_iterations=1)
    return net


def finite_differences(net: FactorGraphNet, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central differences (n, k, in_dim) of the predictive mean and variance std**2."""
    n, d = X.shape
    d_mean = np.empty((n, net.out_dim, d))
    d_var = np.empty((n, net.out_dim, d))
    for i in range(d):
        step = 1e-5 * np.maximum(1.0, np.abs(X[:, i]))
        up, down = X.copy(), X.copy()
        up[:, i] += step
        down[:, i] -= step
        mean_up, std_up = net.predict(up)
        mean_down, std_down = net.predict(down)
        width = (up[:, i] - down[:, i])[:, None]
        d_mean[:, :, i] = (mean_up - mean_down) / width
        d_var[:, :, i] = (std_up**2 - std_down**2) / width
    return d_mean, d_var


def assert_matches(exact: np.ndarray, numeric: np.ndarray, rtol: float = 1e-6) -> None:
    """Error relative to the size of each (row, output) gradient vector."""
    scale = np.abs(numeric).max(axis=-1, keepdims=True)
    assert (scale > 0).all()
    error = np.abs(exact - numeric) / scale
    assert error.max() < rtol, f"largest relative error {error.max():.2e}"


@pytest.mark.parametrize("trained", [False, True], ids=["prior", "trained"])
@pytest.mark.parametrize("name", list(ARCHITECTURES))
def test_gradient_matches_finite_differences(name: str, trained: bool) -> None:
    net = make_net(name, trained)
    if trained:
        assert net.num_batches_trained == 3
    X = np.random.default_rng(7).normal(size=(12, net.in_dim)) * 1.5
    d_mean, d_var = net.input_gradient(X, return_variance=True)
    assert d_mean.shape == d_var.shape == (12, net.out_dim, net.in_dim)
    numeric_mean, numeric_var = finite_differences(net, X)
    assert_matches(d_mean, numeric_mean)
    assert_matches(d_var, numeric_var)
    # The mean-only call (which skips the zero variance adjoints) gives the same numbers.
    np.testing.assert_allclose(net.input_gradient(X), d_mean, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("trained", [False, True], ids=["prior", "trained"])
def test_bayesian_linear_regression_gradient_is_the_weight_means(trained: bool) -> None:
    net = make_net("linear-regression", trained)
    X = np.random.default_rng(2).normal(size=(6, net.in_dim))
    posterior = net.posterior()[0]
    d_mean, d_var = net.input_gradient(X, return_variance=True)
    expected_mean = np.broadcast_to(posterior["W_mean"].T, d_mean.shape)
    expected_var = 2.0 * X[:, None, :] * posterior["W_var"].T[None]
    np.testing.assert_allclose(d_mean, expected_mean, rtol=1e-14, atol=0)
    np.testing.assert_allclose(d_var, expected_var, rtol=1e-14, atol=0)


def test_output_selects_one_column() -> None:
    net = make_net("17-16-16-6", trained=True)
    X = np.random.default_rng(4).normal(size=(5, 17))
    d_mean, d_var = net.input_gradient(X, return_variance=True)
    for column in (0, 3, 5):
        one_mean, one_var = net.input_gradient(X, output=column, return_variance=True)
        assert one_mean.shape == one_var.shape == (5, 17)
        np.testing.assert_allclose(one_mean, d_mean[:, column], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(one_var, d_var[:, column], rtol=1e-12, atol=1e-15)
        only_mean = net.input_gradient(X, output=np.int64(column))
        assert isinstance(only_mean, np.ndarray) and only_mean.shape == (5, 17)
        np.testing.assert_allclose(only_mean, d_mean[:, column], rtol=1e-12, atol=1e-15)


def test_action_slice_of_a_critic_gradient() -> None:
    """The documented use: dQ/da of a critic Q(s, a) trained on [s, a]."""
    net = make_net("3-64-64-1", trained=True)
    rng = np.random.default_rng(5)
    s, a = rng.normal(size=(8, 2)), rng.normal(size=(8, 1))
    dq_da = net.input_gradient(np.concatenate([s, a], 1), output=0)[:, s.shape[1] :]
    step = 1e-5
    q_up, _ = net.predict(np.concatenate([s, a + step], 1))
    q_down, _ = net.predict(np.concatenate([s, a - step], 1))
    np.testing.assert_allclose(dq_da, (q_up - q_down) / (2 * step), rtol=1e-6)


def test_gradient_follows_the_posterior() -> None:
    net = make_net("3-64-64-1", trained=False)
    X = np.random.default_rng(6).normal(size=(4, 3))
    before = net.input_gradient(X)
    rng = np.random.default_rng(8)
    X_train = rng.normal(size=(32, 3))
    net.train_batch(X_train, np.cos(X_train[:, :1]), num_iterations=1)
    after = net.input_gradient(X)
    assert np.abs(after - before).max() > 1e-3
    assert_matches(after, finite_differences(net, X)[0])


def test_one_input_feature_accepts_a_vector() -> None:
    net = FactorGraphNet(1, [Linear(8), LeakyReLU(0.1), Linear(1), Regression(beta=0.05)])
    x = np.linspace(-1.0, 1.0, 7)
    np.testing.assert_array_equal(net.input_gradient(x), net.input_gradient(x[:, None]))
    assert net.input_gradient(x).shape == (7, 1, 1)


def test_bad_input_raises() -> None:
    net = make_net("17-16-16-6", trained=False)
    X = np.zeros((3, 17))
    with pytest.raises(ValueError, match=r"X has shape \(3, 16\), expected \(n, 17\)"):
        net.input_gradient(X[:, :16])
    with pytest.raises(ValueError, match=r"X has shape \(17,\)"):
        net.input_gradient(X[0])
    bad = X.copy()
    bad[2, 4] = np.nan
    with pytest.raises(ValueError, match="non-finite value .* in row 2"):
        net.input_gradient(bad)
    for output in (6, -1, 1.0, True, "0"):
        with pytest.raises(ValueError, match=r"output=.*an int in \[0, 6\)"):
            net.input_gradient(X, output=output)
    with pytest.raises(NumericalHealthError, match="input gradient for row 1 is not finite"):
        net.input_gradient(np.array([[0.0] * 17, [1e200] * 17]))

"""Property-based robustness: extreme but finite data never produce NaN/inf predictions
or negative precisions."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, Regression

N, D, K = 12, 3, 2

inputs = arrays(np.float64, (N, D), elements=st.floats(-1e3, 1e3, allow_nan=False))
targets = arrays(np.float64, (N, K), elements=st.floats(-1e3, 1e3, allow_nan=False))
log_stds = arrays(np.float64, (N, K), elements=st.floats(-6, 3))


def _net(seed: int) -> FactorGraphNet:
    return FactorGraphNet(
        D,
        [Linear(8), LeakyReLU(0.1), Linear(8), LeakyReLU(0.1), Linear(K), Regression(0.05)],
        seed=seed,
    )


def _assert_healthy(net: FactorGraphNet, result, X_test: np.ndarray) -> None:
    tau, rho = net.posterior_natural()
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(rho))
    assert np.all(rho > 0)
    assert np.all(result.message_rho >= 0)
    mean, std = net.predict(X_test)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std))
    assert np.all(std >= net.beta)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(X=inputs, Y=targets, log_std=log_stds, seed=st.integers(0, 2**16))
def test_extreme_batches_stay_finite(X, Y, log_std, seed):
    net = _net(seed)
    for _ in range(2):
        result = net.train_batch(X, Y, 10.0**log_std)
        _assert_healthy(net, result, np.concatenate([X, -X, np.zeros((1, D))]))


@settings(max_examples=25, deadline=None)
@given(
    scale=st.floats(1e-3, 1e3),
    target_scale=st.floats(1e-3, 1e3),
    log_std=st.floats(-6, 3),
    seed=st.integers(0, 2**16),
)
def test_scaled_smooth_data_stays_finite_over_many_batches(scale, target_scale, log_std, seed):
    rng = np.random.default_rng(seed)
    net = _net(seed)
    for _ in range(4):
        X = rng.uniform(-1, 1, size=(32, D)) * scale
        Y = target_scale * np.stack([np.sin(X[:, 0] / scale), np.cos(X[:, 1] / scale)], axis=1)
        result = net.train_batch(X, Y, np.full((32, K), 10.0**log_std))
        _assert_healthy(net, result, X)

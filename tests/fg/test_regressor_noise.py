"""FGRegressor's learned observation noise: the predictive std covers weight uncertainty
and noise, so it is calibrated where a fixed beta is badly over-confident."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.datasets import load_diabetes
from sklearn.linear_model import RidgeCV
from sklearn.model_selection import train_test_split

from ba2c.fg import FGRegressor
from ba2c.fg.regressor import noise_variance_ml


def test_noise_ml_closed_form_for_constant_weight_variance():
    """With v_i = v for all rows, argmax sum log N(r_i; 0, v + s2) is mean(r^2) - v."""
    r2 = np.random.default_rng(0).chisquare(1, size=500) * 0.7
    estimate = noise_variance_ml(r2, np.full(500, 0.1), floor=1e-6)
    assert estimate == pytest.approx(r2.mean() - 0.1, rel=1e-6)
    # the floor binds when the weights' variance alone explains the residuals
    assert noise_variance_ml(r2, np.full(500, 5.0), floor=1e-3) == pytest.approx(1e-3, rel=1e-3)


def _noisy_sine(n: int, noise: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(-3, 3, size=(n, 1))
    return X, np.sin(X[:, 0]) + noise * rng.normal(size=n)


def _mean_squared_z(model: FGRegressor, X: np.ndarray, y: np.ndarray) -> float:
    mean, std = model.predict(X, return_std=True)
    return float(np.mean(((y - mean) / std) ** 2))


def test_learned_noise_recovers_the_true_noise_and_is_calibrated():
    X, y = _noisy_sine(2000, 0.3, seed=0)
    X_test, y_test = _noisy_sine(2000, 0.3, seed=1)
    learned = FGRegressor(standardize=False).fit(X, y)
    assert learned.noise_std_[0] == pytest.approx(0.3, rel=0.15)
    assert 0.8 < _mean_squared_z(learned, X_test, y_test) < 1.25
    fixed = FGRegressor(noise="fixed", standardize=False).fit(X, y)
    assert fixed.noise_std_[0] == pytest.approx(0.05)
    assert _mean_squared_z(fixed, X_test, y_test) > 10  # a fixed beta is over-confident


def test_partial_fit_learns_the_noise_batch_by_batch():
    model = FGRegressor(standardize=False)
    for seed in range(8):
        model.partial_fit(*_noisy_sine(256, 0.2, seed))
    assert model.noise_std_[0] == pytest.approx(0.2, rel=0.25)


def test_bad_noise_settings_are_refused():
    X, y = _noisy_sine(50, 0.1, seed=0)
    with pytest.raises(ValueError, match="noise='guess'"):
        FGRegressor(noise="guess").fit(X, y)
    with pytest.raises(ValueError, match="beta=0"):
        FGRegressor(beta=0).fit(X, y)


@pytest.mark.slow
def test_defaults_beat_ridge_on_diabetes():
    """The issue's bar for the defaults, over 10 random 90/10 splits of the diabetes
    data: RMSE <= 1.10x ridge and test log-likelihood >= ridge's with its residual std
    (``benchmarks/fg_regression.py`` prints the full table)."""
    X, y = load_diabetes(return_X_y=True)
    ours, ridge = [], []
    for split in range(10):
        X_train, X_test, y_train, y_test = train_test_split(X, y, test_size=0.1, random_state=split)
        mean, std = FGRegressor().fit(X_train, y_train).predict(X_test, return_std=True)
        model = RidgeCV(alphas=np.logspace(-3, 3, 13)).fit(X_train, y_train)
        residual = y_train - model.predict(X_train)
        ridge_std = math.sqrt(np.sum(residual**2) / (len(y_train) - X.shape[1] - 1))
        for store, m, s in ((ours, mean, std), (ridge, model.predict(X_test), ridge_std)):
            store.append(
                (
                    np.sqrt(np.mean((y_test - m) ** 2)),
                    np.mean(-0.5 * np.log(2 * math.pi * s**2) - 0.5 * ((y_test - m) / s) ** 2),
                )
            )
    (rmse, loglik), (ridge_rmse, ridge_loglik) = np.mean(ours, axis=0), np.mean(ridge, axis=0)
    assert rmse <= 1.10 * ridge_rmse, (rmse, ridge_rmse)
    assert loglik >= ridge_loglik, (loglik, ridge_loglik)

"""FGRegressor: scikit-learn conventions on top of the FG-BNN."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from ba2c.fg import FGRegressor


def _data(n=1024, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, 2))
    y = np.sin(X[:, 0]) + 0.5 * X[:, 1] ** 2
    return X, y


def test_fit_predict_score_in_original_units():
    X, y = _data()
    y_big = 1000.0 * y + 5000.0
    model = FGRegressor(random_state=0).fit(X, y_big)
    mean, std = model.predict(X[:100], return_std=True)
    assert mean.shape == std.shape == (100,)
    assert model.score(X, y_big) > 0.97
    assert np.all(std >= model.beta * 1000.0 * y.std() * 0.999)
    assert abs(mean.mean() - y_big[:100].mean()) < 100


def test_multi_output_shapes():
    X, y = _data(512)
    Y = np.stack([y, -y], axis=1)
    model = FGRegressor(hidden_layer_sizes=(16,)).fit(X, Y)
    mean, std = model.predict(X, return_std=True)
    assert mean.shape == std.shape == (512, 2)
    assert model.score(X, Y) > 0.9


def test_epochs_replace_batch_messages_instead_of_counting_data_twice():
    X, y = _data(512)
    fixed = {"hidden_layer_sizes": (), "noise": "fixed", "random_state": 1}
    one = FGRegressor(epochs=1, **fixed).fit(X, y)
    three = FGRegressor(epochs=3, **fixed).fit(X, y)
    rho_one = one.net_.posterior_natural()[1]
    rho_three = three.net_.posterior_natural()[1]
    np.testing.assert_allclose(rho_three, rho_one, rtol=0.05)
    # Training the same batches again as new data does count them again.
    again = FGRegressor(epochs=1, **fixed).fit(X, y)
    for start in range(0, 512, 256):
        again.partial_fit(X[start : start + 256], y[start : start + 256])
    assert np.all(again.net_.posterior_natural()[1] > 1.5 * rho_one)


def test_partial_fit_learns_incrementally():
    X, y = _data(2048, seed=3)
    model = FGRegressor(random_state=0)
    scores = []
    for start in range(0, 2048, 256):
        model.partial_fit(X[start : start + 256], y[start : start + 256])
        scores.append(model.score(X, y))
    assert scores[-1] > 0.95
    assert scores[-1] > scores[0]


def test_target_std_lowers_confidence():
    X, y = _data(512)
    sure = FGRegressor(hidden_layer_sizes=(), noise="fixed", standardize=False).fit(X, y)
    unsure = FGRegressor(hidden_layer_sizes=(), noise="fixed", standardize=False)
    unsure.fit(X, y, y_std=np.full(512, 2.0))
    assert unsure.predict(X, return_std=True)[1].mean() > sure.predict(X, return_std=True)[1].mean()


def test_get_and_set_params():
    model = FGRegressor(batch_size=64)
    params = model.get_params()
    assert params["batch_size"] == 64 and params["hidden_layer_sizes"] == (50,)
    assert model.set_params(epochs=2, beta=0.1) is model
    assert model.epochs == 2 and model.beta == 0.1
    assert "epochs=2" in repr(model)
    with pytest.raises(ValueError, match="(?i)invalid parameter 'learning_rate'"):
        model.set_params(learning_rate=0.1)
    clone = FGRegressor(**model.get_params())
    assert clone.get_params() == model.get_params()


def test_overrides_of_scikit_learn_are_only_the_intended_ones():
    """A helper named like one of scikit-learn's methods would replace it silently
    (``_validate_params`` once did): FGRegressor overrides none of them (dunder methods
    such as ``__init__`` and ``__sklearn_tags__`` are overridden on purpose)."""
    from sklearn.base import BaseEstimator, RegressorMixin

    inherited = set(dir(BaseEstimator)) | set(dir(RegressorMixin))
    overridden = {
        name for name in vars(FGRegressor) if name in inherited and not name.startswith("__")
    }
    assert overridden == set()
    assert "_validate_params" in inherited  # the name the test exists for


def test_errors():
    X, y = _data(64)
    with pytest.raises(NotFittedError, match="not fitted"):
        FGRegressor().predict(X)
    with pytest.raises(ValueError, match="batch_size"):
        FGRegressor(batch_size=0).fit(X, y)
    with pytest.raises(ValueError, match=r"y has shape \(3,\)"):
        FGRegressor().fit(X, y[:3])
    bad = X.copy()
    bad[10, 0] = np.nan
    with pytest.raises(ValueError, match="row 10"):
        FGRegressor().fit(bad, y)
    model = FGRegressor().fit(X, y)
    with pytest.raises(ValueError, match="features"):
        model.partial_fit(X[:, :1], y)


def test_sample_y_draws_functions_with_predicts_moments_without_the_noise():
    """Bayesian linear regression (no hidden layer): a drawn function's value is Gaussian
    with predict's mean and std without the noise, in the target's units."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, size=(400, 2))
    y = 300.0 * (X @ np.array([1.0, -0.5])) + 40.0 + 30.0 * rng.normal(size=400)
    model = FGRegressor(hidden_layer_sizes=()).fit(X, y)
    mean, std = model.predict(X[:8], return_std=True)
    samples = model.sample_y(X[:8], n_samples=40_000, random_state=1)
    assert samples.shape == (8, 40_000)
    epistemic = np.sqrt(std**2 - model.noise_std_[0] ** 2)
    assert np.all(np.abs(samples.mean(axis=1) - mean) < 4.5 * epistemic / np.sqrt(40_000))
    np.testing.assert_allclose(samples.std(axis=1), epistemic, rtol=0.03)


def test_sample_y_shapes_seeds_and_errors():
    X, y = _data(256)
    Y = np.stack([y, -y], axis=1)
    model = FGRegressor(hidden_layer_sizes=(16,)).fit(X, Y)
    samples = model.sample_y(X[:5], n_samples=3, random_state=4)
    assert samples.shape == (5, 2, 3)
    np.testing.assert_array_equal(samples, model.sample_y(X[:5], 3, random_state=4))
    generator = np.random.default_rng(4)
    np.testing.assert_array_equal(samples, model.sample_y(X[:5], 3, random_state=generator))
    assert not np.array_equal(samples, model.sample_y(X[:5], 3, random_state=5))
    assert FGRegressor().fit(X, y).sample_y(X[:5]).shape == (5, 1)
    with pytest.raises(NotFittedError, match="not fitted"):
        FGRegressor().sample_y(X)
    with pytest.raises(ValueError, match="n_samples=0"):
        model.sample_y(X, n_samples=0)
    with pytest.raises(ValueError, match="features"):
        model.sample_y(X[:, :1])

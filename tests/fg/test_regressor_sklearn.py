"""FGRegressor is a real scikit-learn estimator: it passes ``check_estimator`` and works in
cross-validation, grid search and pipelines."""

from __future__ import annotations

import pickle

import numpy as np
from sklearn.model_selection import GridSearchCV, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

from ba2c.fg import FGRegressor


@parametrize_with_checks([FGRegressor(), FGRegressor(noise="fixed", hidden_layer_sizes=(8, 8))])
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


def _data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, 3))
    y = np.sin(X[:, 0]) + 0.5 * X[:, 1] + 0.1 * rng.normal(size=n)
    return X, y


def test_cross_validation_grid_search_and_pipeline():
    X, y = _data()
    scores = cross_val_score(FGRegressor(), X, y, cv=3)
    assert scores.shape == (3,) and scores.min() > 0.8
    search = GridSearchCV(FGRegressor(), {"hidden_layer_sizes": [(), (16,)]}, cv=3).fit(X, y)
    assert search.best_params_ == {"hidden_layer_sizes": (16,)}  # the sine needs a hidden layer
    pipeline = make_pipeline(StandardScaler(), FGRegressor(standardize=False)).fit(X, y)
    assert pipeline.score(X, y) > 0.9
    mean, std = pipeline.predict(X[:5], return_std=True)
    assert mean.shape == std.shape == (5,)


def test_a_pickled_regressor_predicts_the_same():
    X, y = _data()
    model = FGRegressor().fit(X, y)
    copy = pickle.loads(pickle.dumps(model))
    for got, expected in zip(
        copy.predict(X, return_std=True), model.predict(X, return_std=True), strict=True
    ):
        np.testing.assert_array_equal(got, expected)
    copy.partial_fit(X[:50], y[:50])  # still trainable

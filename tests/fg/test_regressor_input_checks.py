"""FGRegressor refuses what it cannot fit with a clear ValueError: values too large to
standardise in float64, and targets that are not numbers."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ba2c.errors import UsageError
from ba2c.fg import FGRegressor


@pytest.fixture
def data():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 2))
    return X, X.sum(axis=1)


@pytest.mark.parametrize("which", ["X", "y"])
def test_values_that_overflow_the_scaling_are_refused(data, which):
    X, y = data
    X, y = (X * 1e300, y) if which == "X" else (X, y * 1e300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow warning first
        with pytest.raises(
            ValueError, match=rf"{which} has values up to .*e\+30\d in magnitude"
        ) as caught:
            FGRegressor(epochs=1).fit(X, y)
    assert isinstance(caught.value, UsageError)
    assert "Rescale" in str(caught.value)


def test_inputs_that_overflow_at_prediction_are_refused(data):
    X, y = data
    model = FGRegressor(epochs=1).fit(X * 0.01, y)  # inputs' spread 0.01: scaled up 100x
    with pytest.raises(ValueError, match="X has values up to .* scaled, they overflow"):
        model.predict(np.full((2, 2), 1e307))


@pytest.mark.parametrize("targets", [["a", "b"], [object(), object()]], ids=["str", "object"])
def test_non_numeric_targets_are_refused(targets):
    X = np.zeros((20, 1))
    y = np.array(targets * 10)
    with pytest.raises(ValueError, match="y holds .* values, not numbers"):
        FGRegressor(epochs=1).fit(X, y)


def test_large_but_representable_values_fit(data):
    X, y = data
    model = FGRegressor(epochs=2, random_state=0).fit(X * 1e100, y * 1e100)
    assert np.all(np.isfinite(model.predict(X[:5] * 1e100)))

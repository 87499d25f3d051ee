"""Bad input gets a ValueError that names the problem."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, Regression


@pytest.fixture
def net():
    return FactorGraphNet(2, [Linear(4), LeakyReLU(0.1), Linear(1), Regression(0.1)], seed=0)


def test_non_finite_inputs_name_the_row(net):
    X = np.zeros((5, 2))
    X[3, 1] = np.nan
    with pytest.raises(ValueError, match="X contains a non-finite value.*row 3"):
        net.train_batch(X, np.zeros(5))
    with pytest.raises(ValueError, match="X contains a non-finite value.*row 3"):
        net.predict(X)
    Y = np.zeros((5, 1))
    Y[2] = np.inf
    with pytest.raises(ValueError, match="Y contains a non-finite value.*row 2"):
        net.train_batch(np.zeros((5, 2)), Y)
    with pytest.raises(ValueError, match="Y_std contains a non-finite value.*row 0"):
        net.train_batch(np.zeros((5, 2)), np.zeros(5), np.full((5, 1), np.nan))


def test_shapes_name_the_expected_shape(net):
    with pytest.raises(ValueError, match=r"X has shape \(5, 3\), expected \(n, 2\)"):
        net.train_batch(np.zeros((5, 3)), np.zeros(5))
    with pytest.raises(ValueError, match=r"Y has shape \(4, 1\), expected \(5, 1\)"):
        net.train_batch(np.zeros((5, 2)), np.zeros((4, 1)))
    with pytest.raises(ValueError, match=r"expected \(n, 2\)"):
        net.predict(np.zeros(2))


def test_negative_target_std(net):
    with pytest.raises(ValueError, match="Y_std must be >= 0.*row 1"):
        net.train_batch(np.zeros((3, 2)), np.zeros(3), np.array([[0.1], [-0.2], [0.0]]))


def test_bad_order_and_iterations(net):
    with pytest.raises(ValueError, match="permutation"):
        net.train_batch(np.zeros((3, 2)), np.zeros(3), order=[0, 0, 1])
    with pytest.raises(ValueError, match="num_iterations"):
        net.train_batch(np.zeros((3, 2)), np.zeros(3), num_iterations=0)


@pytest.mark.parametrize(
    ("layers", "message"),
    [
        ([Linear(4), LeakyReLU(0.1), Linear(1)], "must end in Regression"),
        ([Linear(4), Regression(0.1), Linear(1), Regression(0.1)], "exactly one Regression"),
        ([LeakyReLU(0.1), Linear(1), Regression(0.1)], "first layer must be Linear"),
        (
            [Linear(4), LeakyReLU(0.1), LeakyReLU(0.1), Linear(1), Regression(0.1)],
            "two activations in a row",
        ),
    ],
)
def test_bad_architectures(layers, message):
    with pytest.raises(ValueError, match=message):
        FactorGraphNet(2, layers)


@pytest.mark.parametrize("beta", [0.0, -1.0, float("nan"), float("inf")])
def test_non_positive_beta(beta):
    with pytest.raises(ValueError, match="beta"):
        Regression(beta)


@pytest.mark.parametrize("width", [0, -3, 2.5, True])
def test_bad_widths(width):
    with pytest.raises(ValueError, match="width must be a positive int"):
        Linear(width)


def test_bad_leak_and_input_size():
    with pytest.raises(ValueError, match="slope"):
        LeakyReLU(0.0)
    with pytest.raises(ValueError, match="in_dim"):
        FactorGraphNet(0)


def test_set_prior_checks_structure(net):
    with pytest.raises(ValueError, match="expected 2 layer dicts"):
        net.set_prior([])
    prior = net.posterior()
    prior[0]["W_var"] = -prior[0]["W_var"]
    with pytest.raises(ValueError, match="variances"):
        net.set_prior(prior)

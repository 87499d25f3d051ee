"""Gaussian regression factor (``ba2c.fg.factors.regression``): its message to the output."""

from __future__ import annotations

import pytest

from ba2c.fg.factors.regression import regression_message


@pytest.mark.parametrize(
    ("target", "target_std", "beta"), [(0.7, 0.0, 0.05), (-3.0, 0.2, 0.4), (20.0, 10.0, 0.05)]
)
def test_message_is_the_likelihood_with_both_variances(target, target_std, beta):
    tau, rho = regression_message(target, target_std, beta * beta)
    variance = beta**2 + target_std**2
    assert rho == pytest.approx(1.0 / variance, rel=1e-15)
    assert tau / rho == pytest.approx(target, rel=1e-15)

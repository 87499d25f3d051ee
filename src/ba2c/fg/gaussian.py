"""Scalar helpers for Gaussians held in natural parameters (docs/algorithm.md §1.1).

A Gaussian is ``(tau, rho)`` with ``tau = mean / var`` and ``rho = 1 / var``. Multiplying
densities adds natural parameters, dividing subtracts them, and ``(0, 0)`` is the flat,
"no information" message whose mean is taken to be 0 by convention.

The precision floor and the health predicate live here and nowhere else: the training
kernel, the LeakyReLU layer and the tests all call these. Both are branch-free, so the
loops that inline them still vectorise. Compile options and constants: :mod:`.options`.
"""

from __future__ import annotations

import math

from numba import njit

from .options import INV_SQRT_2, INV_SQRT_2PI, JIT, JIT_INLINE, MIN_PRECISION
from .vecmath import like

__all__ = [
    "MIN_PRECISION",
    "floor_precision",
    "gaussian_density",
    "is_healthy",
    "normal_cdf",
    "normal_pdf",
]


@njit(**JIT_INLINE)
def is_healthy(tau: float, rho: float, allow_flat: bool) -> bool:
    """Finite, with precision > 0 (``>= 0`` if ``allow_flat``); false for NaN.

    Messages may be flat (``allow_flat``: the per-example check of the training kernel),
    marginals may not (the check after each pass). Bitwise ``&``/``|`` keep it
    branch-free."""
    positive = (rho > 0.0) | ((rho == 0.0) & allow_flat)
    return positive & (rho < math.inf) & (abs(tau) < math.inf)


@njit(**JIT_INLINE)
def floor_precision(tau: float, rho: float, min_rho: float) -> tuple[float, float]:
    """Raise the precision to at least ``min_rho`` keeping the mean (docs/algorithm.md §1.10).

    A flat ``(0, 0)`` message becomes ``(0, min_rho)``, a NaN precision gives
    ``(NaN, min_rho)``. Branch-free (selects), so loops over units vectorise. Callers that
    count the floors taken count ``rho < min_rho``. In the type of its arguments (all
    float64, or all float32).
    """
    keep = rho >= min_rho
    mean = tau / rho
    zero = like(rho, 0.0)
    mean = zero if rho == zero else mean
    return (tau if keep else mean * min_rho), (rho if keep else min_rho)


@njit(**JIT)
def normal_pdf(t: float) -> float:
    """Standard normal density ``phi(t)``."""
    return math.exp(-0.5 * t * t) * INV_SQRT_2PI


@njit(**JIT)
def normal_cdf(t: float) -> float:
    """Standard normal distribution function ``Phi(t)``, via ``erfc`` for accurate tails."""
    return 0.5 * math.erfc(-t * INV_SQRT_2)


@njit(**JIT)
def gaussian_density(x: float, mean: float, var: float) -> float:
    """Density of ``N(mean, var)`` at ``x``."""
    std = math.sqrt(var)
    return normal_pdf((x - mean) / std) / std

"""Scalar helpers for Gaussians held in natural parameters (spec §1, "Notation").

A Gaussian is ``(tau, rho)`` with ``tau = mean / var`` and ``rho = 1 / var``. Multiplying
densities adds natural parameters, dividing subtracts them, and ``(0, 0)`` is the flat,
"no information" message whose mean is taken to be 0 by convention.

All functions are numba-compiled so the message-passing kernels can inline them. They are
compiled with ``error_model='numpy'``: the flat message has infinite variance and the
formulas rely on ``1/0 = inf`` instead of raising.
"""

from __future__ import annotations

import math

from numba import njit

#: Precision floor of spec §1 (linear-layer input messages, LeakyReLU backward messages).
MIN_PRECISION = 1e-8

_INV_SQRT_2 = 0.7071067811865476
_INV_SQRT_2PI = 0.3989422804014327

JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: For the linear-factor loops: lets LLVM vectorise their sums (reassociation) and fuse
#: multiply-adds. Deliberately not ``fastmath=True``, which assumes no NaN/inf and would
#: delete the non-finite handling the messages rely on (DESIGN.md, numba pitfalls).
JIT_VECTOR = {**JIT, "fastmath": {"reassoc", "contract", "nsz", "arcp"}}

#: Small per-element helpers are inlined into their callers at numba-IR level: a call with
#: many array arguments costs more than the arithmetic it performs.
JIT_INLINE = {**JIT, "inline": "always"}
JIT_VECTOR_INLINE = {**JIT_VECTOR, "inline": "always"}

#: For kernels that allocate nothing: no reference counting of array views (functions they
#: call inherit it), which otherwise costs two atomic operations per view.
JIT_NO_REFCOUNT = {**JIT, "_nrt": False}


@njit(**JIT_INLINE)
def message_is_healthy(tau: float, rho: float) -> bool:
    """A message is finite with precision >= 0 (false for NaN): the per-example health
    check of the training kernel. Bitwise ``&`` instead of ``and`` keeps it branch-free,
    so the loops that use it vectorise."""
    return (rho >= 0.0) & (rho < math.inf) & (abs(tau) < math.inf)


@njit(**JIT)
def normal_pdf(t: float) -> float:
    """Standard normal density ``phi(t)``."""
    return math.exp(-0.5 * t * t) * _INV_SQRT_2PI


@njit(**JIT)
def normal_cdf(t: float) -> float:
    """Standard normal distribution function ``Phi(t)``, via ``erfc`` for accurate tails."""
    return 0.5 * math.erfc(-t * _INV_SQRT_2)


@njit(**JIT)
def gaussian_density(x: float, mean: float, var: float) -> float:
    """Density of ``N(mean, var)`` at ``x``."""
    std = math.sqrt(var)
    return normal_pdf((x - mean) / std) / std


@njit(**JIT)
def mean_of(tau: float, rho: float) -> float:
    """Mean ``tau / rho`` of a natural-parameter Gaussian; 0 for the flat message."""
    if rho == 0.0:
        return 0.0
    return tau / rho


@njit(**JIT)
def floor_precision(tau: float, rho: float, min_rho: float) -> tuple[float, float]:
    """Raise the precision to at least ``min_rho`` keeping the mean (spec §1 floors).

    A flat ``(0, 0)`` message becomes ``(0, min_rho)``.
    """
    if rho >= min_rho:
        return tau, rho
    return mean_of(tau, rho) * min_rho, min_rho

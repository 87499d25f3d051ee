"""LeakyReLU factor ``y = z if z >= 0 else alpha * z`` (docs/algorithm.md §1.4, §1.6: the
prediction, forward and backward messages).

Three messages, each a scalar numba function on natural parameters:

- :func:`predict_message`: moment matching of ``y`` when ``z ~ f`` (prediction, and the
  forward fallback).
- :func:`forward_message`: factor -> y. Moments of ``y`` under the tilted distribution
  ``f(z) g(lrelu(z))``, divided by ``g``; falls back to :func:`predict_message`.
- :func:`backward_message`: factor -> z. Moments of ``z`` under the same tilted
  distribution, divided by ``f``; returns the flat message where docs/algorithm.md §1.6
  says so. The caller floors its precision at 1e-8.

Both tilted integrals split at the kink into two Gaussian pieces, each computed by
:func:`truncated_block`.
"""

from __future__ import annotations

import math

from numba import njit

from ...gaussian import gaussian_density, normal_cdf, normal_pdf
from ...options import JIT, MIN_PRECISION

#: Branch codes of :func:`forward_message` (as in the golden table's ``fwd_branch``).
FWD_TILTED, FWD_FALLBACK_NORMALISER, FWD_FALLBACK_NAN, FWD_FALLBACK_PRECISION = 0, 1, 2, 3
#: Flat ``g`` (first pass of a batch): the prediction formula by definition, not a fallback.
#: The reference reaches the same result through a vanishing normaliser (its code 1).
FWD_FLAT_BACKWARD = 4
#: Branch codes of :func:`backward_message` (as in the golden table's ``bwd_branch``).
BWD_NORMAL, BWD_CLAMPED, BWD_FLAT_NONFINITE, BWD_FLAT_WEAK_NEGATIVE = 0, 1, 2, 3

#: Below this normaliser the forward tilted moments are not trusted (docs/algorithm.md §1.6).
MIN_NORMALISER = 1e-8
#: A backward input with ``tau < 0`` and ``rho`` below this gives the flat message
#: (docs/algorithm.md §1.6).
WEAK_BACKWARD_PRECISION = 2e-8


@njit(**JIT)
def relu_moments(mean: float, var: float) -> tuple[float, float]:
    """``E[relu(Z)]`` and ``E[relu(Z)^2]`` for ``Z ~ N(mean, var)``.

    With ``t = mean / s``: ``E[relu] = s phi(t) + mean Phi(t)`` and
    ``E[relu^2] = s mean phi(t) + (s^2 + mean^2) Phi(t)``.
    """
    s = math.sqrt(var)
    t = mean / s
    pdf = normal_pdf(t)
    cdf = normal_cdf(t)
    return s * pdf + mean * cdf, s * mean * pdf + (var + mean * mean) * cdf


@njit(**JIT)
def predict_moments(mean: float, var: float, alpha: float) -> tuple[float, float]:
    """Mean and variance of ``lrelu(Z)`` for ``Z ~ N(mean, var)`` (docs/algorithm.md §1.4).

    Output mean ``(1-alpha) E[relu] + alpha mean``; second moment
    ``(1-alpha^2) E[relu^2] + alpha^2 (var + mean^2)``.
    """
    e1, e2 = relu_moments(mean, var)
    out_mean = (1.0 - alpha) * e1 + alpha * mean
    out_m2 = (1.0 - alpha * alpha) * e2 + alpha * alpha * (var + mean * mean)
    return out_mean, out_m2 - out_mean * out_mean


@njit(**JIT)
def predict_message(tau_f: float, rho_f: float, alpha: float) -> tuple[float, float]:
    """Message-free moment matching of ``y`` when ``z ~ f``, in natural parameters."""
    var_f = 1.0 / rho_f
    out_mean, out_var = predict_moments(tau_f * var_f, var_f, alpha)
    return out_mean / out_var, 1.0 / out_var


@njit(**JIT)
def truncated_block(
    tau1: float, rho1: float, tau2: float, rho2: float
) -> tuple[float, float, float]:
    """Positive-half moments of the product of two Gaussian densities over one variable.

    With ``f1 f2 = n N(M, V)`` and ``n = N(mean1; mean2, var1 + var2)``, returns
    ``(n Phi(M/sqrt V), n E[relu], n E[relu^2])`` under ``N(M, V)``: the zeroth, first and
    second moments of the product restricted to the positive half-line.
    """
    var1 = 1.0 / rho1
    var2 = 1.0 / rho2
    n = gaussian_density(tau1 * var1, tau2 * var2, var1 + var2)
    rho = rho1 + rho2
    var = 1.0 / rho
    mean = (tau1 + tau2) * var
    s = math.sqrt(var)
    t = mean / s
    pdf = normal_pdf(t)
    cdf = normal_cdf(t)
    e1 = s * pdf + mean * cdf
    e2 = s * mean * pdf + (var + mean * mean) * cdf
    return n * cdf, n * e1, n * e2


@njit(**JIT)
def forward_message(
    tau_f: float, rho_f: float, tau_g: float, rho_g: float, alpha: float
) -> tuple[float, float, int]:
    """Factor -> y message given ``f`` (over z, from below) and ``g`` (over y, from above).

    Returns ``(tau, rho, branch)``. A flat ``g`` means the plain prediction formula.
    Otherwise the tilted marginal of ``y`` is matched: positive part ``block(f, g)``,
    negative part ``block(-g, -alpha f)`` added as ``m0 += n0, m1 -= n1, m2 += n2`` (the
    Jacobians cancel), and the message is the marginal divided by ``g``. Falls back to the
    prediction formula when the normaliser is below 1e-8, a result is NaN, or the matched
    precision is below ``rho_f + rho_g``. No floor is applied.
    """
    if rho_g == 0.0:
        tau, rho = predict_message(tau_f, rho_f, alpha)
        return tau, rho, FWD_FLAT_BACKWARD
    p0, p1, p2 = truncated_block(tau_f, rho_f, tau_g, rho_g)
    q0, q1, q2 = truncated_block(-tau_g, rho_g, -tau_f / alpha, rho_f / (alpha * alpha))
    m0 = p0 + q0
    m1 = p1 - q1
    m2 = p2 + q2
    if m0 < MIN_NORMALISER:
        tau, rho = predict_message(tau_f, rho_f, alpha)
        return tau, rho, FWD_FALLBACK_NORMALISER
    mean = m1 / m0
    var = m2 / m0 - mean * mean
    rho_marginal = 1.0 / var
    tau_marginal = mean * rho_marginal
    if math.isnan(rho_marginal) or math.isnan(tau_marginal):
        tau, rho = predict_message(tau_f, rho_f, alpha)
        return tau, rho, FWD_FALLBACK_NAN
    if rho_marginal < rho_f + rho_g:
        tau, rho = predict_message(tau_f, rho_f, alpha)
        return tau, rho, FWD_FALLBACK_PRECISION
    return tau_marginal - tau_g, rho_marginal - rho_g, FWD_TILTED


@njit(**JIT)
def backward_message(
    tau_f: float, rho_f: float, tau_g: float, rho_g: float, alpha: float
) -> tuple[float, float, int]:
    """Factor -> z message given ``f`` (over z, from below) and ``g`` (over y, from above).

    Returns ``(tau, rho, branch)`` before the precision floor. Tilted marginal of ``z``:
    positive part ``block(f, g)``, negative part ``block(-f, g/(-alpha))`` added as
    ``m0 += n0/alpha, m1 -= n1/alpha, m2 += n2/alpha`` (a real 1/alpha Jacobian). Matched
    precision ``max(rho_f + 1e-8, 1/var)``; message = marginal / f. Flat ``(0, 0)`` if any
    value is non-finite, or if ``tau_g < 0`` and ``rho_g < 2e-8``.
    """
    if tau_g < 0.0 and rho_g < WEAK_BACKWARD_PRECISION:
        return 0.0, 0.0, BWD_FLAT_WEAK_NEGATIVE
    p0, p1, p2 = truncated_block(tau_f, rho_f, tau_g, rho_g)
    q0, q1, q2 = truncated_block(-tau_f, rho_f, -alpha * tau_g, alpha * alpha * rho_g)
    inv_alpha = 1.0 / alpha
    m0 = p0 + q0 * inv_alpha
    m1 = p1 - q1 * inv_alpha
    m2 = p2 + q2 * inv_alpha
    mean = m1 / m0
    var = m2 / m0 - mean * mean
    rho_matched = 1.0 / var
    branch = BWD_NORMAL
    # Written so that a NaN precision stays NaN (a plain max() would drop it).
    if rho_matched < rho_f + MIN_PRECISION:
        rho_matched = rho_f + MIN_PRECISION
        branch = BWD_CLAMPED
    tau_matched = mean * rho_matched
    if not (math.isfinite(rho_matched) and math.isfinite(tau_matched)):
        return 0.0, 0.0, BWD_FLAT_NONFINITE
    return tau_matched - tau_f, rho_matched - rho_f, branch

"""LeakyReLU messages of a whole layer at once, written so that LLVM vectorises the loop.

Same messages, fallbacks and branch codes as the scalar functions of :mod:`.leaky_relu`
(:func:`~.leaky_relu.forward_message`, :func:`~.leaky_relu.backward_message`), applied to
contiguous arrays of units. Why a second implementation: the scalar functions cost about
63 ns per message, mostly calls into the C library's ``exp``/``erfc`` and long chains of
divisions, and LLVM cannot vectorise a loop that calls the C library. Here

- ``exp``/``erfc`` come from :mod:`ba2c.fg.vecmath` (arithmetic only, inlined), and the
  density and distribution function of one argument share a single exponential;
- every branch of the scalar code becomes a ``select``: the tilted message and its
  fallback (the prediction formula) are both computed and one is kept, and the branch
  code is a select chain in the scalar code's order of tests;
- branch counts are integer sums of comparison results (vector reductions), not a
  scattered ``counts[code] += 1``;
- the algebra is rearranged to use 4 square roots and 10 (forward) or 8 (backward)
  divisions per unit instead of about 5 and 21, the main cost left after vectorisation.
  For instance ``t = mean / s = S sqrt(var)``, ``1/sqrt(var1 + var2) =
  sqrt(rho1 rho2) / sqrt(rho1 + rho2)`` and ``m1/m0, m2/m0`` share one reciprocal.

The rearranged formulas round differently from the scalar ones, by a few ulp per step.
On well-conditioned inputs the two agree to about 1e-14 in the golden table's error
measure; where the scalar result is itself rounding noise (the variance ``E[y^2] - E[y]^2``
cancels) they differ as any two correct float64 implementations do (golden README §6).

Special values. The scalar code's handling of NaN, infinities, underflow to 0 and
``1/0 = inf`` is part of its semantics (e.g. a flat ``g`` in the backward message gives
NaN moments and so the flat message with code 2). The vectorised formulas reproduce it
for every unit whose inputs lie in the *safe domain*
``1e-30 <= rho <= 1e30, |tau| <= 1e30`` (for the forward message also ``rho_g = 0``
with any ``tau_g``), where no intermediate can overflow and only exponentials underflow,
exactly where the scalar code's do. Units outside it (``rho <= 0``, NaN, ``inf``,
``rho_g = 0`` in the backward message, absurd magnitudes) are recomputed afterwards by the
scalar function itself, so their results and codes are the scalar ones bit for bit. A
slope ``alpha`` outside ``[1e-6, 1e6]`` (or NaN) sends the whole layer to the scalar
functions. In training none of this happens, so the extra loop costs one integer test.

Outputs must not overlap the inputs: LLVM then proves at run time that the arrays are
distinct and runs the vector loop (overlapping arrays still give correct results, through
LLVM's scalar copy of the loop, but slowly).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..gaussian import MIN_PRECISION
from ..vecmath import JIT_MATH, exp_neg_half_square, normal_pdf_cdf
from .leaky_relu import (
    BWD_CLAMPED,
    BWD_FLAT_NONFINITE,
    BWD_FLAT_WEAK_NEGATIVE,
    BWD_NORMAL,
    FWD_FALLBACK_NAN,
    FWD_FALLBACK_NORMALISER,
    FWD_FALLBACK_PRECISION,
    FWD_FLAT_BACKWARD,
    FWD_TILTED,
    MIN_NORMALISER,
    WEAK_BACKWARD_PRECISION,
    backward_message,
    forward_message,
)

#: Compile options of the layer loops: no fastmath flags at all (the NaN tests and the
#: rounding tricks of :mod:`..vecmath` must survive), ``1/0 = inf`` instead of raising.
JIT_LAYER = {"cache": True, "error_model": "numpy", "nogil": True, "fastmath": {"contract"}}

#: Safe domain of the vectorised formulas (see the module docstring).
SAFE_RHO_MIN = 1e-30
SAFE_RHO_MAX = 1e30
SAFE_TAU_MAX = 1e30
#: Slopes for which the vectorised formulas are used; others go to the scalar functions.
SAFE_ALPHA_MIN = 1e-6
SAFE_ALPHA_MAX = 1e6

_INV_SQRT_2PI = 0.3989422804014327
_INF = math.inf


@njit(**JIT_MATH)
def _in_range(tau: float, rho: float) -> bool:
    """``(tau, rho)`` lies in the safe domain (false for NaN)."""
    return (rho >= SAFE_RHO_MIN) & (rho <= SAFE_RHO_MAX) & (abs(tau) <= SAFE_TAU_MAX)


@njit(**JIT_MATH)
def _forward_safe(tf: float, rf: float, tg: float, rg: float) -> bool:
    return _in_range(tf, rf) & ((rg == 0.0) | _in_range(tg, rg))


@njit(**JIT_MATH)
def _backward_safe(tf: float, rf: float, tg: float, rg: float) -> bool:
    return _in_range(tf, rf) & _in_range(tg, rg)


@njit(**JIT_MATH)
def _positive_part(tau_sum: float, s: float, n: float) -> tuple[float, float, float]:
    """Body of :func:`~.leaky_relu.truncated_block` once ``n`` and ``s`` are known.

    ``tau_sum = tau1 + tau2``, ``s = 1/sqrt(rho1 + rho2)`` and ``n`` the normaliser of the
    product of the two densities. Returns ``n (Phi(t), E[relu], E[relu^2])`` under
    ``N(mean, var)``, ``var = s^2``, ``mean = tau_sum var``, ``t = mean / s = tau_sum s``.
    """
    var = s * s
    mean = tau_sum * var
    pdf, cdf = normal_pdf_cdf(tau_sum * s)
    e1 = s * pdf + mean * cdf
    e2 = s * mean * pdf + (var + mean * mean) * cdf
    return n * cdf, n * e1, n * e2


@njit(**JIT_MATH)
def _predict(tf: float, vf: float, sf: float, alpha: float) -> tuple[float, float]:
    """:func:`~.leaky_relu.predict_message` from ``vf = 1/rho_f`` and ``sf = sqrt(vf)``."""
    mean = tf * vf
    pdf, cdf = normal_pdf_cdf(tf * sf)
    second = vf + mean * mean
    e1 = sf * pdf + mean * cdf
    e2 = sf * mean * pdf + second * cdf
    out_mean = (1.0 - alpha) * e1 + alpha * mean
    out_m2 = (1.0 - alpha * alpha) * e2 + alpha * alpha * second
    rho = 1.0 / (out_m2 - out_mean * out_mean)
    return out_mean * rho, rho


@njit(**JIT_MATH)
def _forward_unit(
    tf: float, rf: float, tg: float, rg: float, alpha: float, inv_alpha: float,
    inv_alpha2: float,
) -> tuple[float, float, int]:
    """Branch-free :func:`~.leaky_relu.forward_message` (safe domain): ``(tau, rho, code)``.

    Blocks of the scalar code: ``P = block(f, g)`` and
    ``Q = block(-g, (-tau_f/alpha, rho_f/alpha^2))``. With ``r = sqrt(rho_f rho_g)``:
    ``P`` has ``1/sqrt(var_f + var_g) = r s1``, ``s1 = 1/sqrt(rho_f + rho_g)``, and ``Q``
    has ``1/sqrt(var_g + alpha^2 var_f) = r s2 / alpha``, ``s2 = 1/sqrt(rho_g +
    rho_f/alpha^2)``; the normaliser is ``phi(z) / sqrt(var1 + var2)`` with ``z`` the
    difference of the means over the same square root.
    """
    vf = 1.0 / rf
    vg = 1.0 / rg
    sf = math.sqrt(vf)
    r = math.sqrt(rf * rg)
    s1 = 1.0 / math.sqrt(rf + rg)
    s2 = 1.0 / math.sqrt(rg + rf * inv_alpha2)
    mf = tf * vf
    mg = tg * vg
    k1 = r * s1
    k2 = r * s2 * inv_alpha
    n1 = exp_neg_half_square((mf - mg) * k1) * (k1 * _INV_SQRT_2PI)
    n2 = exp_neg_half_square((alpha * mf - mg) * k2) * (k2 * _INV_SQRT_2PI)
    p0, p1, p2 = _positive_part(tf + tg, s1, n1)
    q0, q1, q2 = _positive_part(-tg - tf * inv_alpha, s2, n2)
    m0 = p0 + q0
    m1 = p1 - q1
    m2 = p2 + q2
    inv_m0 = 1.0 / m0
    mean = m1 * inv_m0
    rho_marginal = 1.0 / (m2 * inv_m0 - mean * mean)
    tau_marginal = mean * rho_marginal
    pred_tau, pred_rho = _predict(tf, vf, sf, alpha)
    # The scalar code's tests, last one first, so the first that holds wins.
    code = FWD_FALLBACK_PRECISION if rho_marginal < rf + rg else FWD_TILTED
    is_nan = (rho_marginal != rho_marginal) | (tau_marginal != tau_marginal)
    code = FWD_FALLBACK_NAN if is_nan else code
    code = FWD_FALLBACK_NORMALISER if m0 < MIN_NORMALISER else code
    code = FWD_FLAT_BACKWARD if rg == 0.0 else code
    tilted = code == FWD_TILTED
    tau = tau_marginal - tg if tilted else pred_tau
    rho = rho_marginal - rg if tilted else pred_rho
    return tau, rho, code


@njit(**JIT_MATH)
def _backward_unit(
    tf: float, rf: float, tg: float, rg: float, alpha: float, inv_alpha: float,
    alpha2: float,
) -> tuple[float, float, int]:
    """Branch-free :func:`~.leaky_relu.backward_message` (safe domain), before the floor.

    Blocks ``P = block(f, g)`` and ``Q = block(-f, (-alpha tau_g, alpha^2 rho_g))``; with
    ``r = sqrt(rho_f rho_g)``, ``1/sqrt(var1 + var2)`` is ``r s1`` for ``P`` and
    ``alpha r s2`` for ``Q``, ``s2 = 1/sqrt(rho_f + alpha^2 rho_g)``.
    """
    vf = 1.0 / rf
    vg = 1.0 / rg
    r = math.sqrt(rf * rg)
    s1 = 1.0 / math.sqrt(rf + rg)
    s2 = 1.0 / math.sqrt(rf + alpha2 * rg)
    mf = tf * vf
    mg = tg * vg
    k1 = r * s1
    k2 = alpha * r * s2
    n1 = exp_neg_half_square((mf - mg) * k1) * (k1 * _INV_SQRT_2PI)
    n2 = exp_neg_half_square((mg * inv_alpha - mf) * k2) * (k2 * _INV_SQRT_2PI)
    p0, p1, p2 = _positive_part(tf + tg, s1, n1)
    q0, q1, q2 = _positive_part(-tf - alpha * tg, s2, n2)
    m0 = p0 + q0 * inv_alpha
    m1 = p1 - q1 * inv_alpha
    m2 = p2 + q2 * inv_alpha
    inv_m0 = 1.0 / m0
    mean = m1 * inv_m0
    rho_matched = 1.0 / (m2 * inv_m0 - mean * mean)
    # As in the scalar code: a NaN precision is not clamped and stays NaN.
    clamped = rho_matched < rf + MIN_PRECISION
    rho_matched = rf + MIN_PRECISION if clamped else rho_matched
    tau_matched = mean * rho_matched
    finite = (abs(rho_matched) < _INF) & (abs(tau_matched) < _INF)
    weak = (tg < 0.0) & (rg < WEAK_BACKWARD_PRECISION)
    code = BWD_CLAMPED if clamped else BWD_NORMAL
    code = code if finite else BWD_FLAT_NONFINITE
    code = BWD_FLAT_WEAK_NEGATIVE if weak else code
    keep = code <= BWD_CLAMPED
    tau = tau_matched - tf if keep else 0.0
    rho = rho_matched - rf if keep else 0.0
    return tau, rho, code


@njit(**JIT_MATH)
def _floor(tau: float, rho: float) -> tuple[float, float]:
    """:func:`~ba2c.fg.gaussian.floor_precision` at ``MIN_PRECISION``, branch-free."""
    mean = tau / rho
    mean = 0.0 if rho == 0.0 else mean
    low = rho < MIN_PRECISION
    return (mean * MIN_PRECISION if low else tau), (MIN_PRECISION if low else rho)


def check_layer_arguments(
    f_tau: np.ndarray, f_rho: np.ndarray, g_tau: np.ndarray, g_rho: np.ndarray,
    out_tau: np.ndarray, out_rho: np.ndarray, branch_counts: np.ndarray, backward: bool,
) -> None:
    """Raise ``ValueError`` if the arrays of one layer call do not fit together.

    The compiled functions do not check (they run inside the training kernel); call this
    once when setting up the buffers.
    """
    n = f_tau.shape[0]
    for name, arr in (("f_rho", f_rho), ("g_tau", g_tau), ("g_rho", g_rho),
                      ("out_tau", out_tau), ("out_rho", out_rho)):
        if arr.shape[0] != n:
            raise ValueError(f"{name} has {arr.shape[0]} units, f_tau has {n}")
    num_codes = 4 if backward else 5
    if branch_counts.dtype != np.int64 or branch_counts.shape[0] < num_codes:
        raise ValueError(f"branch_counts must be int64 with at least {num_codes} entries")


@njit(**JIT_LAYER)
def forward_messages(
    f_tau: np.ndarray, f_rho: np.ndarray, g_tau: np.ndarray, g_rho: np.ndarray,
    alpha: float, out_tau: np.ndarray, out_rho: np.ndarray, branch_counts: np.ndarray,
) -> None:
    """Forward (factor -> y) LeakyReLU messages of ``n`` units.

    Inputs: ``f_tau, f_rho`` (n,) the messages over the pre-activations ``z`` from the
    layer below, ``g_tau, g_rho`` (n,) the messages over the outputs ``y`` from above
    (``g_rho = 0``: flat), ``alpha`` the slope for negative inputs. Outputs, overwritten:
    ``out_tau, out_rho`` (n,) the messages, as :func:`~.leaky_relu.forward_message`
    computes them (no floor). ``branch_counts`` (int64, at least 5 entries): entry ``c``
    is increased by the number of units that took branch ``c`` (``FWD_TILTED`` ..
    ``FWD_FLAT_BACKWARD``, codes 0..4). Outputs must not overlap the inputs.
    """
    n = f_tau.shape[0]
    if not (alpha >= SAFE_ALPHA_MIN and alpha <= SAFE_ALPHA_MAX):
        for i in range(n):
            tau, rho, code = forward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha)
            out_tau[i] = tau
            out_rho[i] = rho
            branch_counts[code] += 1
        return
    inv_alpha = 1.0 / alpha
    inv_alpha2 = inv_alpha * inv_alpha
    c0 = 0
    c1 = 0
    c2 = 0
    c3 = 0
    c4 = 0
    unsafe = 0
    for i in range(n):
        tf = f_tau[i]
        rf = f_rho[i]
        tg = g_tau[i]
        rg = g_rho[i]
        tau, rho, code = _forward_unit(tf, rf, tg, rg, alpha, inv_alpha, inv_alpha2)
        out_tau[i] = tau
        out_rho[i] = rho
        # Integer sums of comparison results: LLVM keeps them as vector reductions
        # (conditional increments here can stop the loop from being vectorised).
        safe = np.int64(_forward_safe(tf, rf, tg, rg))
        unsafe += 1 - safe
        c0 += np.int64(code == 0) * safe
        c1 += np.int64(code == 1) * safe
        c2 += np.int64(code == 2) * safe
        c3 += np.int64(code == 3) * safe
        c4 += np.int64(code == 4) * safe
    if unsafe > 0:
        for i in range(n):
            if not _forward_safe(f_tau[i], f_rho[i], g_tau[i], g_rho[i]):
                tau, rho, code = forward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i],
                                                 alpha)
                out_tau[i] = tau
                out_rho[i] = rho
                branch_counts[code] += 1
    branch_counts[0] += c0
    branch_counts[1] += c1
    branch_counts[2] += c2
    branch_counts[3] += c3
    branch_counts[4] += c4


@njit(**JIT_LAYER)
def _backward_layer(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts,
                    floor):
    """Shared loop of :func:`backward_messages` and :func:`backward_messages_floored`;
    returns the number of floored units (0 when ``floor`` is false)."""
    n = f_tau.shape[0]
    floored = 0
    if not (alpha >= SAFE_ALPHA_MIN and alpha <= SAFE_ALPHA_MAX):
        for i in range(n):
            tau, rho, code = backward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i],
                                              alpha)
            branch_counts[code] += 1
            if floor:
                floored += 1 if rho < MIN_PRECISION else 0
                tau, rho = _floor(tau, rho)
            out_tau[i] = tau
            out_rho[i] = rho
        return floored
    inv_alpha = 1.0 / alpha
    alpha2 = alpha * alpha
    c0 = 0
    c1 = 0
    c2 = 0
    c3 = 0
    unsafe = 0
    if floor:
        for i in range(n):
            tf = f_tau[i]
            rf = f_rho[i]
            tg = g_tau[i]
            rg = g_rho[i]
            tau, rho, code = _backward_unit(tf, rf, tg, rg, alpha, inv_alpha, alpha2)
            safe = np.int64(_backward_safe(tf, rf, tg, rg))
            floored += np.int64(rho < MIN_PRECISION) * safe
            tau, rho = _floor(tau, rho)
            out_tau[i] = tau
            out_rho[i] = rho
            unsafe += 1 - safe
            c0 += np.int64(code == 0) * safe
            c1 += np.int64(code == 1) * safe
            c2 += np.int64(code == 2) * safe
            c3 += np.int64(code == 3) * safe
    else:
        for i in range(n):
            tf = f_tau[i]
            rf = f_rho[i]
            tg = g_tau[i]
            rg = g_rho[i]
            tau, rho, code = _backward_unit(tf, rf, tg, rg, alpha, inv_alpha, alpha2)
            out_tau[i] = tau
            out_rho[i] = rho
            safe = np.int64(_backward_safe(tf, rf, tg, rg))
            unsafe += 1 - safe
            c0 += np.int64(code == 0) * safe
            c1 += np.int64(code == 1) * safe
            c2 += np.int64(code == 2) * safe
            c3 += np.int64(code == 3) * safe
    if unsafe > 0:
        for i in range(n):
            if not _backward_safe(f_tau[i], f_rho[i], g_tau[i], g_rho[i]):
                tau, rho, code = backward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i],
                                                  alpha)
                branch_counts[code] += 1
                if floor:
                    floored += 1 if rho < MIN_PRECISION else 0
                    tau, rho = _floor(tau, rho)
                out_tau[i] = tau
                out_rho[i] = rho
    branch_counts[0] += c0
    branch_counts[1] += c1
    branch_counts[2] += c2
    branch_counts[3] += c3
    return floored


@njit(**JIT_LAYER)
def backward_messages(
    f_tau: np.ndarray, f_rho: np.ndarray, g_tau: np.ndarray, g_rho: np.ndarray,
    alpha: float, out_tau: np.ndarray, out_rho: np.ndarray, branch_counts: np.ndarray,
) -> None:
    """Backward (factor -> z) LeakyReLU messages of ``n`` units, before the floor.

    Inputs: ``f_tau, f_rho`` (n,) the messages over ``z`` from below, ``g_tau, g_rho``
    (n,) the messages over ``y`` from above, ``alpha`` the slope. Outputs, overwritten:
    ``out_tau, out_rho`` (n,) the raw messages of :func:`~.leaky_relu.backward_message`
    (``(0, 0)`` where it returns the flat message). ``branch_counts`` (int64, at least 4
    entries): entry ``c`` is increased by the number of units with branch code ``c``
    (``BWD_NORMAL`` .. ``BWD_FLAT_WEAK_NEGATIVE``, 0..3). Outputs must not overlap inputs.
    """
    _backward_layer(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts,
                    False)


@njit(**JIT_LAYER)
def backward_messages_floored(
    f_tau: np.ndarray, f_rho: np.ndarray, g_tau: np.ndarray, g_rho: np.ndarray,
    alpha: float, out_tau: np.ndarray, out_rho: np.ndarray, branch_counts: np.ndarray,
) -> int:
    """:func:`backward_messages`, then the precision floor the factor actually sends.

    Each message's precision is raised to at least ``MIN_PRECISION`` (1e-8) keeping its
    mean, as :func:`~ba2c.fg.gaussian.floor_precision` does (a flat message becomes
    ``(0, 1e-8)``). Same arguments and ``branch_counts`` as :func:`backward_messages`;
    returns the number of units whose raw precision was below the floor.
    """
    return _backward_layer(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho,
                           branch_counts, True)

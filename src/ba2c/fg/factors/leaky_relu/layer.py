"""LeakyReLU messages of a whole layer at once, written so that LLVM vectorises the loop.

Same messages, fallbacks and branch codes as the scalar functions of :mod:`.scalar`
(:func:`~.scalar.forward_message`, :func:`~.scalar.backward_message`), applied to
contiguous arrays of units. Why a second implementation: the scalar functions spend their
time in calls into the C library's ``exp``/``erfc`` and in long chains of divisions, and
LLVM cannot vectorise a loop that calls the C library (``benchmarks/leaky_relu_speed.py``
times both forms). Here

- ``exp`` and ``erfcx`` come from :mod:`ba2c.fg.vecmath` (arithmetic only, inlined);
- every branch of the scalar code becomes a ``select``, and the branch code is a select
  chain in the scalar code's order of tests;
- branch counts are one integer sum per unit: code ``c >= 1`` adds ``1 << 16 (c - 1)``, so
  the counters live in 16-bit fields of one int64 (a vector reduction);
- the algebra is rearranged so that a unit costs 3 square roots, 3 (forward) or 5
  (backward) divisions, 3 exponentials and 2 ``erfcx`` polynomials (scalar code: 4
  square roots, about 20 divisions, 4 ``exp`` and 2 ``erfc``, plus the prediction
  formula's 1, 4, 1 and 1 in the forward message): ``t = mean/s = tau_sum s``;
  ``1/sqrt(var1 + var2) = sqrt(rho1 rho2) / sqrt(rho1 + rho2)``; the reciprocals
  ``1/rho_f, 1/rho_g`` and the two ``1/sqrt(rho1 + rho2)`` come from one division of
  their product, and the two ``erfcx`` share another; in the forward message the matched
  precision ``m0^2 / (m2 m0 - m1^2)`` and its ``tau`` share one division (the backward
  one keeps the true divisions ``m1/m0, m2/m0``: its ``m0`` can be subnormal, and
  ``m0^2`` would underflow where ``m1/m0`` does not); and the
  normaliser ``n`` times the density ``phi(t)`` of both blocks is the product of the two
  input densities at 0, ``exp(-(tau_f m_f + tau_g m_g)/2)``, so ``n phi(t)`` and
  ``n Phi(-|t|) = n phi(t) sqrt(pi/2) erfcx(|t|/sqrt 2)`` need no exponential of their
  own (``n`` itself is needed only for ``t >= 0``).

The forward message's fallback, the prediction formula, is needed by few units once
``g`` is informative: the vector pass marks them (``out_rho = NaN``, never a tilted
result in the safe domain below) and a second pass computes the prediction for the marked
units only. When every ``g`` is flat (the first pass over a batch), only the prediction
formula runs, vectorised.

Rounding. The rearranged formulas round differently from the scalar ones, by a few ulp
per step. On well-conditioned inputs the two agree to about 1e-14 in the golden table's
error measure; where the scalar result is itself rounding noise (the variance
``E[y^2] - E[y]^2`` or the division by ``f`` cancels) they differ as any two correct
float64 implementations do (golden README §6), and a test that sits on a rounding-level
margin (e.g. forward "precision < rho_f + rho_g" when ``g`` hardly matters) can go either
way. The loops are compiled with the ``contract`` flag only (fused multiply-adds; no
``fastmath=True``, which would delete the NaN tests).

Special values. The scalar code's handling of NaN, infinities, underflow to 0 and
``1/0 = inf`` is part of its semantics (e.g. a flat ``g`` in the backward message gives
NaN moments and so the flat message with code 2). The vectorised formulas reproduce it
for inputs in the *safe domain* ``1e-30 <= rho <= 1e30, |tau| <= 1e30`` (for the
forward message also ``rho_g = 0`` with any ``tau_g``), where no intermediate can
overflow and only exponentials underflow, where the scalar code's do. A first, cheap pass
checks the inputs; if any unit is outside the safe domain (``rho <= 0``, NaN, ``inf``,
``rho_g = 0`` in the backward message, absurd magnitudes) or ``alpha`` is outside
``[1e-6, 1e6]``, the whole layer is computed by the scalar functions themselves, so such
calls give the scalar results and codes bit for bit. Training (precisions floored at
1e-8) does not get there.

Types. The loops compute in the type of their unit arrays: float64, or float32 with
:mod:`ba2c.fg.vecmath`'s float32 ``exp``/``erfcx``, float32 constants (``like``), int32
branch counters (8-bit packed fields, so that LLVM gives the loop float32's 16 lanes), a
float32 safe domain (:data:`SAFE32_RHO_MIN` ...) and, in the backward message, the two
blocks scaled by a common factor so that their exponentials do not underflow
(:func:`_two_blocks`). The float64 code is the same as before the float32 form existed.
The float32 backward message has a form of its own (:func:`_backward_unit32`): the
mixture's moments where ``g`` narrows ``f`` to less than half its variance, and Stein's
form (the moments from the log-likelihood's slopes and curvature) where ``g`` is weak
against ``f``, where ``1/var - rho_f`` is below float32's resolution; the blocks'
exponents are summed in float64; the weak-g units where even Stein's terms cancel by more
than :data:`ILL32_RATIO` are recomputed in float64 by the scalar function
(:func:`_refine_marked`). The float32 forward message keeps the float64 form: its
precision minus ``rho_g`` can cancel where ``g`` dominates ``f``, but the training kernel
uses only the marginal (message times ``g``), which float32 gives to its rounding.

Outputs must not overlap the inputs: LLVM checks at run time that the arrays are distinct
before it runs the vector loop (overlapping arrays still give correct results, through
LLVM's scalar copy of the loop, but slowly). The arrays must have the same length; the
compiled functions do not check it (see :func:`check_layer_arguments`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import intrinsic, overload

from ...gaussian import floor_precision
from ...options import (
    HALF_INV_SQRT_2PI,
    INF,
    INV_2PI,
    INV_SQRT_2,
    INV_SQRT_2PI,
    JIT_CONTRACT,
    JIT_CONTRACT_INLINE,
    JIT_MATH,
    MIN_PRECISION,
    NAN,
)
from ...vecmath import (
    ERFC_Y_MAX,
    ERFCX_K,
    like,
    typed_erfcx_from_reciprocal,
    typed_exp,
    typed_normal_pdf_cdf,
)
from .scalar import (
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


class Units(NamedTuple):
    """Gaussian messages over a layer's units in natural parameters, one array of
    ``tau`` and one of ``rho`` (n,): the messages from below ``f`` over the
    pre-activations, those from above ``g`` over the outputs, or the messages computed."""

    tau: np.ndarray
    rho: np.ndarray


#: Compile options of the layer loops (:data:`~ba2c.fg.options.JIT_CONTRACT`): of the
#: fastmath flags only ``contract``, which keeps NaN/inf handling and the rounding tricks
#: of :mod:`ba2c.fg.vecmath`.
JIT_LAYER = JIT_CONTRACT
JIT_LAYER_INLINE = JIT_CONTRACT_INLINE

#: Safe domain of the vectorised formulas (see the module docstring).
SAFE_RHO_MIN = 1e-30
SAFE_RHO_MAX = 1e30
SAFE_TAU_MAX = 1e30
#: Slopes for which the vectorised formulas are used; others go to the scalar functions.
SAFE_ALPHA_MIN = 1e-6
SAFE_ALPHA_MAX = 1e6
#: Safe domain of the float32 formulas: ``1e-12 <= rho <= 1e10``, means ``|tau / rho| <=
#: 1e6`` and slopes in ``[1e-3, 1e3]`` keep every intermediate of :func:`_two_blocks`
#: (products of three precisions, squared means times a normaliser) inside float32's
#: range, from 1.2e-38 to 3.4e38.
SAFE32_RHO_MIN = 1e-12
SAFE32_RHO_MAX = 1e10
SAFE32_MEAN_MAX = 1e6
SAFE32_ALPHA_MIN = 1e-3
SAFE32_ALPHA_MAX = 1e3
#: The float32 clamp of ``|t| / sqrt 2`` (:func:`_tail_argument`): far beyond any ``t`` of
#: the safe domain, it only keeps ``inf`` out of the ``erfcx`` variable.
TAIL32_MAX = 1e15

# The packed counters below rely on these codes (those of the golden table).
if (FWD_TILTED, FWD_FLAT_BACKWARD, BWD_NORMAL, BWD_FLAT_WEAK_NEGATIVE) != (0, 4, 0, 3):
    raise ImportError("LeakyReLU branch codes changed: update the layer's packed counters")

#: Branch counting: each unit adds ``1 << (16 (code - 1))`` (0 for code 0) to one int64,
#: so four 16-bit counters cost one vector add; chunks of at most 65535 units.
_PACK_BITS = 16
_PACK_MASK = (1 << _PACK_BITS) - 1
_PACK_CHUNK = _PACK_MASK
_PACK_BITS_32 = 8
_PACK_FWD_NORMALISER = 1 << (_PACK_BITS * (FWD_FALLBACK_NORMALISER - 1))
_PACK_FWD_NAN = 1 << (_PACK_BITS * (FWD_FALLBACK_NAN - 1))
_PACK_FWD_PRECISION = 1 << (_PACK_BITS * (FWD_FALLBACK_PRECISION - 1))
_PACK_FWD_FLAT = 1 << (_PACK_BITS * (FWD_FLAT_BACKWARD - 1))
_PACK_BWD_CLAMPED = 1 << (_PACK_BITS * (BWD_CLAMPED - 1))
_PACK_BWD_NONFINITE = 1 << (_PACK_BITS * (BWD_FLAT_NONFINITE - 1))
_PACK_BWD_WEAK = 1 << (_PACK_BITS * (BWD_FLAT_WEAK_NEGATIVE - 1))
# --- counters in the units' type -----------------------------------------------------------
# The vector loops' integer sums (packed branch counts, floors) are int64 for float64
# units and int32 for float32 units: LLVM sizes a loop's vectors by its widest type, so
# int64 sums would give a float32 loop as few lanes as a float64 one. Numba widens int32
# arithmetic to int64, hence an intrinsic for the int32 sum. float32 packs 8-bit fields
# (chunks of at most 255 units), float64 16-bit fields.


@intrinsic
def _add_int32(typingctx, a, b):
    """``a + b`` for int32 values, as int32 (numba's ``+`` widens to int64)."""
    if a != types.int32 or b != types.int32:
        return None

    def codegen(context, builder, signature, args):
        return builder.add(args[0], args[1])

    return types.int32(types.int32, types.int32), codegen


def _counter(x: float) -> int:
    """A zero of the counter type for units of the type of ``x``."""
    return 0


@overload(_counter, inline="always")
def _counter_typed(x):
    if x == types.float32:
        return lambda x: np.int32(0)
    return lambda x: np.int64(0)


def _tally(total: int, flag: bool) -> int:
    """``total + flag`` in the type of ``total``."""
    return total + int(flag)


@overload(_tally, inline="always")
def _tally_typed(total, flag):
    if total == types.int32:
        return lambda total, flag: _add_int32(total, np.int32(flag))
    return lambda total, flag: total + np.int64(flag)


def _add_counts(total: int, count: int) -> int:
    """``total + count`` in the type of ``total``."""
    return total + count


@overload(_add_counts, inline="always")
def _add_counts_typed(total, count):
    if total == types.int32:
        return lambda total, count: _add_int32(total, count)
    return lambda total, count: total + count


def _pack_bits(counter: int) -> int:
    """Width of one packed field in the type of ``counter``."""
    return _PACK_BITS


@overload(_pack_bits, inline="always")
def _pack_bits_typed(counter):
    bits = _PACK_BITS_32 if counter == types.int32 else _PACK_BITS
    return lambda counter: bits


def _packed(x: float, code: int) -> int:
    """The packed count of one unit with branch ``code >= 1``, in the counter type of the
    units' type of ``x`` (:func:`_counter`)."""
    return 1 << (_PACK_BITS * (code - 1))


@overload(_packed, inline="always")
def _packed_typed(x, code):
    if x == types.float32:
        return lambda x, code: np.int32(1 << (_PACK_BITS_32 * (code - 1)))
    return lambda x, code: np.int64(1 << (_PACK_BITS * (code - 1)))


def _pack_chunk(units: np.ndarray) -> int:
    """Units per chunk of the packed counters for arrays of the type of ``units``."""
    return _PACK_CHUNK


@overload(_pack_chunk, inline="always")
def _pack_chunk_typed(units):
    chunk = (1 << _PACK_BITS_32) - 1 if units.dtype == types.float32 else _PACK_CHUNK
    return lambda units: chunk


#: Marked units get the prediction formula one by one (a branch per unit) when they are
#: fewer than 1/5 of the layer, else in a branch-free pass over all units.
_DENSE_PREDICT_RATIO = 5


def _in_range(tau: float, rho: float) -> bool:
    """``(tau, rho)`` lies in the safe domain of its type (false for NaN): the float64 one
    for float64 values, the float32 one (:data:`SAFE32_RHO_MIN` ...) for float32."""
    return bool((rho >= SAFE_RHO_MIN) & (rho <= SAFE_RHO_MAX) & (abs(tau) <= SAFE_TAU_MAX))


@overload(_in_range, inline="always")
def _in_range_typed(tau, rho):
    if rho == types.float32:

        def in_range32(tau, rho):
            low = rho >= np.float32(SAFE32_RHO_MIN)
            high = rho <= np.float32(SAFE32_RHO_MAX)
            return low & high & (abs(tau) <= np.float32(SAFE32_MEAN_MAX) * rho)

        return in_range32

    def in_range(tau, rho):
        return (rho >= SAFE_RHO_MIN) & (rho <= SAFE_RHO_MAX) & (abs(tau) <= SAFE_TAU_MAX)

    return in_range


def _alpha_in_range(alpha: float, units: np.ndarray) -> bool:
    """``alpha`` is a slope the vectorised formulas of the type of ``units`` accept."""
    return bool((alpha >= SAFE_ALPHA_MIN) & (alpha <= SAFE_ALPHA_MAX))


@overload(_alpha_in_range, inline="always")
def _alpha_in_range_typed(alpha, units):
    if units.dtype == types.float32:
        return lambda alpha, units: (alpha >= SAFE32_ALPHA_MIN) & (alpha <= SAFE32_ALPHA_MAX)
    return lambda alpha, units: (alpha >= SAFE_ALPHA_MIN) & (alpha <= SAFE_ALPHA_MAX)


def _tail_limit(t: float) -> float:
    """The clamp of :func:`_tail_argument` in the type of ``t``."""
    return ERFC_Y_MAX


@overload(_tail_limit, inline="always")
def _tail_limit_typed(t):
    if t == types.float32:
        return lambda t: np.float32(TAIL32_MAX)
    return lambda t: ERFC_Y_MAX


def _shifted(exponent: float, shift: float) -> float:
    """``exponent`` of an exponential of :func:`_two_blocks`, in float32 plus the common
    ``shift`` of a scaled backward message (at most 0; NaN stays NaN). float64 values
    are never shifted (``shift`` is unused)."""
    return exponent


@overload(_shifted, inline="always")
def _shifted_typed(exponent, shift):
    if exponent == types.float32:

        def shifted32(exponent, shift):
            a = exponent + shift
            return np.float32(0.0) if a > np.float32(0.0) else a

        return shifted32
    return lambda exponent, shift: exponent


@njit(**JIT_MATH)
def _tail_argument(t: float) -> float:
    """``|t| / sqrt 2`` clamped to the fitted range of the type's ``erfcx``
    (:func:`~ba2c.fg.vecmath.erfcx_from_reciprocal` up to 27.5; float32's
    :func:`~ba2c.fg.vecmath.erfcx32_from_reciprocal` covers the half-line and the clamp
    only keeps ``inf`` out)."""
    y = abs(t) * like(t, INV_SQRT_2)
    limit = _tail_limit(t)
    return limit if y > limit else y


@njit(**JIT_MATH)
def _block(
    tau_sum: float,
    s: float,
    k: float,
    z: float,
    e0: float,
    erfcx_t: float,
    t: float,
    shift: float,
) -> tuple[float, float, float]:
    """:func:`~.scalar.truncated_block` from precomputed pieces.

    ``s = 1/sqrt(rho1 + rho2)``, ``t = tau_sum s``, ``k = 1/sqrt(var1 + var2)``, ``z`` the
    difference of the two means times ``k``, ``erfcx_t = erfcx(|t|/sqrt 2)`` and
    ``e0 = exp(-(z^2 + t^2)/2)`` (the product of the two densities at 0, the same for both
    blocks). With ``n = k phi(z)``: ``n phi(t) = k e0 / (2 pi)`` and
    ``n Phi(-|t|) = k e0 erfcx_t / (2 sqrt(2 pi))``; ``n Phi(t)`` is that for ``t < 0`` and
    ``n - n Phi(-|t|)`` otherwise, so only ``t >= 0`` needs ``n`` itself. ``shift``: see
    :func:`_two_blocks` (``e0`` comes shifted alike).
    """
    n = typed_exp(_shifted(like(z, -0.5) * z * z, shift)) * (k * like(k, INV_SQRT_2PI))
    n_pdf = (k * like(k, INV_2PI)) * e0
    n_tail = (k * like(k, HALF_INV_SQRT_2PI)) * e0 * erfcx_t
    n_cdf = n_tail if t < like(t, 0.0) else n - n_tail
    var = s * s
    mean = tau_sum * var
    return n_cdf, s * n_pdf + mean * n_cdf, s * mean * n_pdf + (var + mean * mean) * n_cdf


@njit(**JIT_MATH)
def predict_moments_vectorised(
    mean: float, var: float, sd: float, t: float, alpha: float
) -> tuple[float, float]:
    """Vectorisable :func:`~.scalar.predict_moments`: mean and variance of ``lrelu(Z)``,
    ``Z ~ N(mean, var)``, given also ``sd = sqrt(var)`` and ``t = mean / sd`` (callers
    have them without a division). The one vectorised form of the prediction formula:
    the forward fallback here and batched prediction (:mod:`ba2c.fg.prediction`) use it.
    In the type of its arguments (all float64, or all float32).
    """
    pdf, cdf = typed_normal_pdf_cdf(t)
    one = like(alpha, 1.0)
    second = var + mean * mean
    e1 = sd * pdf + mean * cdf
    e2 = sd * mean * pdf + second * cdf
    out_mean = (one - alpha) * e1 + alpha * mean
    out_m2 = (one - alpha * alpha) * e2 + alpha * alpha * second
    return out_mean, out_m2 - out_mean * out_mean


@njit(**JIT_MATH)
def _predict(tf: float, rf: float, alpha: float) -> tuple[float, float]:
    """:func:`~.scalar.predict_message`, vectorisable (``alpha`` in the type of ``tf``)."""
    sf = like(rf, 1.0) / math.sqrt(rf)
    vf = sf * sf
    out_mean, out_var = predict_moments_vectorised(tf * vf, vf, sf, tf * sf, alpha)
    rho = like(out_var, 1.0) / out_var
    return out_mean * rho, rho


@njit(**JIT_MATH)
def _two_blocks(
    tau_sum1: float,
    x1: float,
    tau_sum2: float,
    x2: float,
    rf: float,
    rg: float,
    tf: float,
    tg: float,
    c_mf: float,
    c_mg: float,
    k2_scale: float,
    scale: bool,
) -> tuple[float, float, float, float, float, float]:
    """Both blocks of a message: ``(p0, p1, p2, q0, q1, q2)``.

    Block 1 has ``rho1 + rho2 = x1``, block 2 ``x2``; both have ``rho1 rho2`` equal to
    ``rf rg`` times ``k2_scale^2`` for block 2, and the difference of the means is
    ``mf - mg`` (block 1) and ``c_mf mf - c_mg mg`` (block 2). One division serves the
    reciprocals ``1/rf, 1/rg, 1/sqrt(x1), 1/sqrt(x2)`` (all inputs are in the safe domain,
    so the product neither overflows nor underflows), one more the two ``erfcx``.

    ``scale`` (float32 only; the float64 blocks are never scaled): all six values are
    multiplied by a common ``exp(L)`` that makes the larger block's leading exponential
    1, so that they do not underflow where ``f`` and ``g`` conflict (float32's
    exponentials underflow beyond 87 to 104, where float64's reach 708 to 745). ``L`` is
    the smaller of the blocks' leading exponents: ``z^2/2`` for a block with ``t >= 0``
    (its ``n``), ``(z^2 + t^2)/2`` otherwise (its ``e0``). The backward message uses only
    ratios of these sums; the forward message tests its normaliser against 1e-8 and is
    not scaled.
    """
    q1 = math.sqrt(x1)
    q2 = math.sqrt(x2)
    prod = rf * rg
    r = math.sqrt(prod)
    q12 = q1 * q2
    inv = like(prod, 1.0) / (prod * q12)
    vf = (rg * q12) * inv
    vg = (rf * q12) * inv
    s1 = (prod * q2) * inv
    s2 = (prod * q1) * inv
    mf = tf * vf
    mg = tg * vg
    k1 = r * s1
    k2 = k2_scale * r * s2
    t1 = tau_sum1 * s1
    t2 = tau_sum2 * s2
    z1 = (mf - mg) * k1
    z2 = (c_mf * mf - c_mg * mg) * k2
    half = like(tf, 0.5)
    lead0 = half * (tf * mf + tg * mg)
    lead1 = half * z1 * z1 if t1 >= like(t1, 0.0) else lead0
    lead2 = half * z2 * z2 if t2 >= like(t2, 0.0) else lead0
    shift = (lead1 if lead1 < lead2 else lead2) if scale else like(tf, 0.0)
    e0 = typed_exp(_shifted(like(tf, -0.5) * (tf * mf + tg * mg), shift))
    y1 = _tail_argument(t1)
    y2 = _tail_argument(t2)
    d1 = y1 + like(y1, ERFCX_K)
    d2 = y2 + like(y2, ERFCX_K)
    inv_d = like(d1, 1.0) / (d1 * d2)
    erfcx1 = typed_erfcx_from_reciprocal(y1, d2 * inv_d)
    erfcx2 = typed_erfcx_from_reciprocal(y2, d1 * inv_d)
    p0, p1, p2 = _block(tau_sum1, s1, k1, z1, e0, erfcx1, t1, shift)
    q0, q1_, q2_ = _block(tau_sum2, s2, k2, z2, e0, erfcx2, t2, shift)
    return p0, p1, p2, q0, q1_, q2_


@njit(**JIT_MATH)
def _forward_tilted(
    tf: float,
    rf: float,
    tg: float,
    rg: float,
    alpha: float,
    inv_alpha: float,
    inv_alpha2: float,
) -> tuple[float, float, int]:
    """Branch-free tilted part of :func:`~.scalar.forward_message` (safe domain).

    Returns ``(tau, rho, count)``: the tilted message, and ``count`` = 0 if the scalar
    code would return it (branch 0) or ``_PACK[c]`` for its fallback branch ``c``
    (then ``tau, rho`` are meaningless and the prediction formula is the message).

    Blocks of the scalar code: ``P = block(f, g)`` and
    ``Q = block(-g, (-tau_f/alpha, rho_f/alpha^2))``: ``x1 = rho_f + rho_g``,
    ``x2 = rho_g + rho_f/alpha^2``, ``1/sqrt(var1 + var2)`` is ``sqrt(rho_f rho_g / x)``
    for ``P`` and that over ``alpha`` for ``Q``, whose means differ by
    ``alpha m_f - m_g``. A flat ``g`` computes the blocks with ``rho_g = 1`` (finite,
    discarded).
    """
    rgs = like(rg, 1.0) if rg == like(rg, 0.0) else rg
    p0, p1, p2, q0, q1, q2 = _two_blocks(
        tf + tg,
        rf + rgs,
        -tg - tf * inv_alpha,
        rgs + rf * inv_alpha2,
        rf,
        rgs,
        tf,
        tg,
        alpha,
        like(alpha, 1.0),
        inv_alpha,
        False,
    )
    m0 = p0 + q0
    m1 = p1 - q1
    m2 = p2 + q2
    # The matched Gaussian's precision m0^2 / (m2 m0 - m1^2) and tau = mean * precision
    # m1 m0 / (m2 m0 - m1^2) from one division, not two in a row: the loop is limited by
    # the latency of its longest chain. The result is used only when m0 >= 1e-8, so m0^2
    # does not underflow.
    inv_den = like(m0, 1.0) / (m2 * m0 - m1 * m1)
    rho_marginal = (m0 * m0) * inv_den
    tau_marginal = (m1 * m0) * inv_den
    # The scalar code's tests, last one first, so that the first one that holds wins.
    none = _counter(rf)
    count = _packed(rf, FWD_FALLBACK_PRECISION) if rho_marginal < rf + rg else none
    is_nan = (rho_marginal != rho_marginal) | (tau_marginal != tau_marginal)
    count = _packed(rf, FWD_FALLBACK_NAN) if is_nan else count
    count = _packed(rf, FWD_FALLBACK_NORMALISER) if m0 < like(m0, MIN_NORMALISER) else count
    count = _packed(rf, FWD_FLAT_BACKWARD) if rg == like(rg, 0.0) else count
    return tau_marginal - tg, rho_marginal - rg, count


@njit(**JIT_MATH)
def _backward_unit(
    tf: float,
    rf: float,
    tg: float,
    rg: float,
    alpha: float,
    inv_alpha: float,
    alpha2: float,
) -> tuple[float, float, int]:
    """Branch-free :func:`~.scalar.backward_message` (safe domain), before the floor.

    Returns ``(tau, rho, count)`` with ``count = _PACK[code]`` (0 for code 0).
    Blocks ``P = block(f, g)`` and ``Q = block(-f, (-alpha tau_g, alpha^2 rho_g))``:
    ``x1 = rho_f + rho_g``, ``x2 = rho_f + alpha^2 rho_g``, ``1/sqrt(var1 + var2)`` is
    ``sqrt(rho_f rho_g / x)`` for ``P`` and ``alpha`` times that for ``Q``, whose means
    differ by ``m_g/alpha - m_f``.
    """
    p0, p1, p2, q0, q1, q2 = _two_blocks(
        tf + tg,
        rf + rg,
        -tf - alpha * tg,
        rf + alpha2 * rg,
        rf,
        rg,
        tf,
        tg,
        like(alpha, -1.0),
        -inv_alpha,
        alpha,
        True,
    )
    m0 = p0 + q0 * inv_alpha
    m1 = p1 - q1 * inv_alpha
    m2 = p2 + q2 * inv_alpha
    # Two true divisions, as in the scalar code: m0 may be subnormal (the normalisers
    # underflow when f and g conflict), and then 1/m0 overflows where m1/m0 does not.
    mean = m1 / m0
    rho_matched = like(mean, 1.0) / (m2 / m0 - mean * mean)
    # As in the scalar code: a NaN precision is not clamped and stays NaN.
    floor = rf + like(rf, MIN_PRECISION)
    clamped = rho_matched < floor
    rho_matched = floor if clamped else rho_matched
    tau_matched = mean * rho_matched
    finite = (abs(rho_matched) < like(mean, INF)) & (abs(tau_matched) < like(mean, INF))
    tau, rho, count, _ = _backward_outcome(
        tau_matched - tf, rho_matched - rf, rf, tg, rg, clamped, finite
    )
    return tau, rho, count


@njit(**JIT_MATH)
def _backward_outcome(
    tau_message: float,
    rho_message: float,
    rf: float,
    tg: float,
    rg: float,
    clamped: bool,
    finite: bool,
) -> tuple[float, float, int, bool]:
    """The end of both backward forms (:func:`_backward_unit`, :func:`_backward_unit32`):
    the unit's packed branch count, and the flat message where the message is not finite or
    ``g`` is weak and negative, as :func:`~.scalar.backward_message` decides. Returns
    ``(tau, rho, count, keep)``, ``keep`` whether the message was kept."""
    weak = (tg < like(tg, 0.0)) & (rg < like(rg, WEAK_BACKWARD_PRECISION))
    count = _packed(rf, BWD_CLAMPED) if clamped else _counter(rf)
    count = count if finite else _packed(rf, BWD_FLAT_NONFINITE)
    count = _packed(rf, BWD_FLAT_WEAK_NEGATIVE) if weak else count
    keep = finite & ~weak
    tau = tau_message if keep else like(rf, 0.0)
    rho = rho_message if keep else like(rf, 0.0)
    return tau, rho, count, keep


#: Beyond this common exponent (``L`` of :func:`_two_blocks`) float64's normalisers
#: underflow and the scalar code sends the flat message (code 2); the float32 backward
#: message does the same there, although its scaled blocks stay finite.
FLAT32_EXPONENT = 708.0
#: A weak-g float32 backward message is recomputed in float64 where its curvature ``H`` or
#: mean shift is smaller than the sum of the magnitudes of its terms by this factor.
ILL32_RATIO = 1000.0
#: A strong-g float32 backward message is recomputed in float64 where a block with weight
#: above TAIL32_WEIGHT has its truncation point beyond TAIL32 of its standard deviations.
TAIL32 = 4.0
TAIL32_WEIGHT = 1e-6


@njit(**JIT_MATH)
def _backward_unit32(
    tf: float,
    rf: float,
    tg: float,
    rg: float,
    alpha: float,
    inv_alpha: float,
    alpha2: float,
) -> tuple[float, float, int]:
    """:func:`_backward_unit` for float32 units, in two forms each accurate where it is
    used (docs/algorithm.md §5.12).

    The tilted distribution of ``z`` is the mixture of block ``P`` (``z >= 0``, weight
    ``W1``) and block ``Q`` (``z < 0``, weight ``W2``), each a Gaussian (mean ``mu``,
    variance ``c``) truncated at 0 with hazard ``lam = phi(t) / Phi(t)``: mean
    ``m = mu +- s lam``, variance ``V = c (1 - lam (lam + t))``. The message is the
    tilted moments divided by ``f``; which way they are computed depends on how much ``g``
    narrows ``f``:

    - ``g`` strong (tilted variance ``var < vf / 2``): the mixture's moments directly,
      ``mean = W1 m1 + W2 m2``, ``var = W1 V1 + W2 V2 + W1 W2 (m1 - m2)^2`` (terms of one
      sign), and ``rho = 1/var - rho_f`` (at least ``rho_f``: no cancellation).
    - ``g`` weak (``var >= vf / 2``): there ``1/var - rho_f`` and ``vf - var`` are below
      float32's resolution of ``rho_f`` and ``vf`` (the lower layers, once their weights
      are well known). Stein's lemma gives the moments from the log-likelihood
      ``l(z) = log g(lrelu(z))`` instead: ``mean - mf = vf E[l']`` and
      ``vf - var = vf^2 H`` with ``H = E[-l''] - Var[l']``. ``l'`` is linear on each side
      (``tg - rg z`` above the kink, ``alpha tg - alpha^2 rg z`` below) and jumps by
      ``(1 - alpha) tg`` at 0, which adds the tilted density there, ``W1 lam1 / s1``, to
      ``E[l'']``; every term is of the message's own size, and ``rho = H / (1 - vf H)``.

    The float64 form (:func:`_backward_unit`) takes ``1/var - rho_f`` everywhere, which
    float64 resolves. The clamp ``rho >= 1e-8`` is the float64 form's (``rho_f + 1e-8``
    for the matched precision), and beyond :data:`FLAT32_EXPONENT` the message is flat
    (code 2), as float64's underflow makes it.
    """
    half = like(tf, 0.5)
    zero = like(tf, 0.0)
    one = like(tf, 1.0)
    x1 = rf + rg
    x2 = rf + alpha2 * rg
    q1 = math.sqrt(x1)
    q2 = math.sqrt(x2)
    prod = rf * rg
    r = math.sqrt(prod)
    q12 = q1 * q2
    inv = one / (prod * q12)
    vf = (rg * q12) * inv
    vg = (rf * q12) * inv
    s1 = (prod * q2) * inv
    s2 = (prod * q1) * inv
    mf = tf * vf
    k1 = r * s1
    k2 = alpha * r * s2
    t1 = (tf + tg) * s1
    t2 = (-tf - alpha * tg) * s2
    # The exponents of the blocks' normalisers in float64: where f and g conflict each is
    # large, and its float32 rounding (6e-8 of it) would move the blocks' weights by far
    # more than the inputs' own rounding does; only their differences, at most 0, go to
    # float32's exp. The float32 reciprocals are refined by a Newton step.
    tf_, rf_, tg_, rg_ = np.float64(tf), np.float64(rf), np.float64(tg), np.float64(rg)
    alpha_ = np.float64(alpha)
    vf_ = _refined_reciprocal(vf, rf_)
    vg_ = _refined_reciprocal(vg, rg_)
    mf_ = tf_ * vf_
    mg_ = tg_ * vg_
    prod_ = rf_ * rg_
    lead0 = 0.5 * (tf_ * mf_ + tg_ * mg_)
    gap1 = mf_ - mg_
    gap2 = mg_ - alpha_ * mf_
    exponent1 = 0.5 * gap1 * gap1 * prod_ * _refined_reciprocal(s1 * s1, rf_ + rg_)
    exponent2 = (
        0.5 * gap2 * gap2 * prod_ * _refined_reciprocal(s2 * s2, rf_ + alpha_ * alpha_ * rg_)
    )
    lead1 = exponent1 if t1 >= zero else lead0
    lead2 = exponent2 if t2 >= zero else lead0
    shift = lead1 if lead1 < lead2 else lead2
    e0 = typed_exp(_scaled_exponent(lead0, shift, tf))
    n1 = typed_exp(_scaled_exponent(exponent1, shift, tf))
    n2 = typed_exp(_scaled_exponent(exponent2, shift, tf))
    y1 = _tail_argument(t1)
    y2 = _tail_argument(t2)
    d1_ = y1 + like(y1, ERFCX_K)
    d2_ = y2 + like(y2, ERFCX_K)
    inv_d = one / (d1_ * d2_)
    erfcx1 = typed_erfcx_from_reciprocal(y1, d2_ * inv_d)
    erfcx2 = typed_erfcx_from_reciprocal(y2, d1_ * inv_d)
    w1, pdf1 = _block_weights32(k1, n1, e0, erfcx1, t1)
    w2, pdf2 = _block_weights32(k2, n2, e0, erfcx2, t2)
    lam1 = pdf1 / w1 if w1 > zero else zero
    lam2 = pdf2 / w2 if w2 > zero else zero
    c1 = s1 * s1
    c2 = s2 * s2
    w2 = w2 * inv_alpha
    inv_w = one / (w1 + w2)
    weight1 = w1 * inv_w
    weight2 = w2 * inv_w
    # The blocks' truncated means and variances.
    m1 = (tf + tg) * c1 + s1 * lam1
    m2 = (tf + alpha * tg) * c2 - s2 * lam2
    var1 = c1 - c1 * (lam1 * (lam1 + t1))
    var2 = c2 - c2 * (lam2 * (lam2 + t2))
    var1 = var1 if var1 > zero else zero
    var2 = var2 if var2 > zero else zero
    # g strong: the mixture's moments.
    spread = m1 - m2
    var_direct = weight1 * var1 + weight2 * var2 + (weight1 * weight2) * (spread * spread)
    mean_direct = weight1 * m1 + weight2 * m2
    rho_direct = one / var_direct - rf
    # g weak: Stein's form, from the slopes of l on either side at the blocks' means.
    slope1 = tg - rg * m1
    slope2 = alpha * tg - alpha2 * rg * m2
    slopes = slope1 - slope2
    spread_l = (rg * rg) * (weight1 * var1 + (alpha2 * alpha2) * (weight2 * var2))
    spread_l = spread_l + (weight1 * weight2) * (slopes * slopes)
    kink = (one - alpha) * tg * (weight1 * lam1 * q1)
    curvature = rg * (weight1 + alpha2 * weight2) - kink - spread_l
    kept = one - vf * curvature
    weak_g = var_direct >= half * vf
    delta = vf * (weight1 * slope1 + weight2 * slope2) if weak_g else mean_direct - mf
    mean = mf + delta if weak_g else mean_direct
    var = vf * kept if weak_g else var_direct
    rho_raw = curvature / kept if weak_g else rho_direct
    min_rho = like(rf, MIN_PRECISION)
    # As in the float64 form: a NaN precision is not clamped and stays NaN.
    clamped = rho_raw < min_rho
    rho_message = min_rho if clamped else rho_raw
    tau_message = delta * rf + mean * rho_message
    inf = like(tf, INF)
    finite = (abs(rho_message) < inf) & (abs(tau_message) < inf) & (var > zero)
    finite = finite & (shift <= FLAT32_EXPONENT)
    tau, rho, count, keep = _backward_outcome(tau_message, rho_message, rf, tg, rg, clamped, finite)
    # Where H or E[l'] is a small difference of its terms, float32 does not resolve it:
    # such units are marked (tau = NaN, code 0, precision above the floor) and recomputed
    # in float64 (:func:`_refine_marked`).
    terms_h = rg * (weight1 + alpha2 * weight2) + abs(kink) + spread_l
    terms_g = weight1 * abs(slope1) + weight2 * abs(slope2)
    ratio = like(tf, ILL32_RATIO)
    ill = (terms_h > ratio * abs(curvature)) | (
        terms_g > ratio * abs(weight1 * slope1 + weight2 * slope2)
    )
    ill = ill & keep & weak_g
    # g strong and a block deep in its tail with weight: its truncated mean and variance
    # (s (t + lam) and c (1 - lam (lam + t))) cancel by about t^2 and t^4.
    tail = like(tf, -TAIL32)
    weighty = like(tf, TAIL32_WEIGHT)
    deep = ((t1 < tail) & (weight1 > weighty)) | ((t2 < tail) & (weight2 > weighty))
    ill = ill | (deep & keep & ~weak_g)
    tau = like(tf, NAN) if ill else tau
    rho = one if ill else rho
    count = _counter(rf) if ill else count
    return tau, rho, count


def _refine_marked(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, floor):
    """Recompute in float64 the float32 backward messages marked by
    :func:`_backward_unit32` (``out_tau = NaN``); float64 units have none. Returns the
    number of recomputed units whose raw precision is below the floor."""
    return 0


@overload(_refine_marked, inline="always")
def _refine_marked_typed(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, floor):
    if f_tau.dtype != types.float32:
        return lambda f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, floor: 0

    def refine(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, floor):
        floored = 0
        for i in range(f_tau.shape[0]):
            if out_tau[i] != out_tau[i]:
                tau, rho, code = backward_message(
                    np.float64(f_tau[i]),
                    np.float64(f_rho[i]),
                    np.float64(g_tau[i]),
                    np.float64(g_rho[i]),
                    alpha,
                )
                branch_counts[BWD_NORMAL] -= 1
                branch_counts[code] += 1
                if floor:
                    floored += 1 if rho < MIN_PRECISION else 0
                    tau, rho = floor_precision(tau, rho, MIN_PRECISION)
                out_tau[i] = tau
                out_rho[i] = rho
        return floored

    return refine


@njit(**JIT_MATH)
def _refined_reciprocal(inverse32: float, x: float) -> float:
    """``1 / x`` in float64 from its float32 value ``inverse32`` (one Newton step: the
    float32 error squared, about 1e-15)."""
    y = np.float64(inverse32)
    return y * (2.0 - x * y)


@njit(**JIT_MATH)
def _scaled_exponent(lead: float, shift: float, like_value: float) -> float:
    """``-(lead - shift)`` (float64 arguments), at most 0, in the type of ``like_value``."""
    a = shift - lead
    return like(like_value, 0.0) if a > 0.0 else like(like_value, a)


@njit(**JIT_MATH)
def _block_weights32(
    k: float, n_scaled: float, e0: float, erfcx_t: float, t: float
) -> tuple[float, float]:
    """:func:`_block_weights` with the block's scaled Gaussian factor ``n_scaled`` given."""
    n = n_scaled * (k * like(k, INV_SQRT_2PI))
    n_pdf = (k * like(k, INV_2PI)) * e0
    n_tail = (k * like(k, HALF_INV_SQRT_2PI)) * e0 * erfcx_t
    n_cdf = n_tail if t < like(t, 0.0) else n - n_tail
    return n_cdf, n_pdf


@njit(**JIT_MATH)
def _block_weights(
    k: float, z: float, e0: float, erfcx_t: float, t: float, shift: float
) -> tuple[float, float]:
    """The normaliser ``n Phi(t)`` and ``n phi(t)`` of one block (as in :func:`_block`)."""
    n = typed_exp(_shifted(like(z, -0.5) * z * z, shift)) * (k * like(k, INV_SQRT_2PI))
    n_pdf = (k * like(k, INV_2PI)) * e0
    n_tail = (k * like(k, HALF_INV_SQRT_2PI)) * e0 * erfcx_t
    n_cdf = n_tail if t < like(t, 0.0) else n - n_tail
    return n_cdf, n_pdf


def _typed_backward_unit(
    tf: float,
    rf: float,
    tg: float,
    rg: float,
    alpha: float,
    inv_alpha: float,
    alpha2: float,
) -> tuple[float, float, int]:
    """:func:`_backward_unit32` for float32 units, else :func:`_backward_unit`."""
    return _backward_unit(tf, rf, tg, rg, alpha, inv_alpha, alpha2)


@overload(_typed_backward_unit, inline="always")
def _typed_backward_unit_impl(
    tf: float,
    rf: float,
    tg: float,
    rg: float,
    alpha: float,
    inv_alpha: float,
    alpha2: float,
) -> tuple[float, float, int]:
    return (_backward_unit32 if rf == types.float32 else _backward_unit).py_func


@njit(**JIT_MATH)
def _unpack(packed: int, chunk: int, branch_counts: np.ndarray, num_codes: int) -> int:
    """Add the 16-bit fields of ``packed`` (codes 1..) and the rest (code 0) of a chunk of
    ``chunk`` units to ``branch_counts``; returns the number of units not in code 0."""
    others = 0
    bits = _pack_bits(packed)
    mask = (1 << bits) - 1
    for code in range(1, num_codes):
        c = (packed >> (bits * (code - 1))) & mask
        branch_counts[code] += c
        others += c
    branch_counts[0] += chunk - others
    return others


def check_layer_arguments(
    below: Units, above: Units, out: Units, branch_counts: np.ndarray, backward: bool
) -> None:
    """Raise ``ValueError`` if the arrays of one layer call do not fit together.

    The compiled functions do not check (they run inside the training kernel); call this
    once when setting up the buffers.
    """
    n = below.tau.shape[0]
    for name, arr in (
        ("below.rho", below.rho),
        ("above.tau", above.tau),
        ("above.rho", above.rho),
        ("out.tau", out.tau),
        ("out.rho", out.rho),
    ):
        if arr.shape[0] != n:
            raise ValueError(f"{name} has {arr.shape[0]} units, below.tau has {n}")
    num_codes = 4 if backward else 5
    if branch_counts.dtype != np.int64 or branch_counts.shape[0] < num_codes:
        raise ValueError(f"branch_counts must be int64 with at least {num_codes} entries")


@njit(**JIT_LAYER_INLINE)
def _predict_marked(f_tau, f_rho, alpha, out_tau, out_rho, num_marked):
    """Overwrite the units whose ``out_rho`` is the NaN marker with the prediction.

    LLVM's cost model declines to vectorise the branch-free loop (it reads and writes both
    outputs), but without branches consecutive units still overlap in the CPU: it costs
    about as much as 5 marked units done one by one.
    """
    n = f_tau.shape[0]
    alpha = f_tau.dtype.type(alpha)
    if num_marked * _DENSE_PREDICT_RATIO >= n:
        for i in range(n):
            old_tau = out_tau[i]
            old_rho = out_rho[i]
            tau, rho = _predict(f_tau[i], f_rho[i], alpha)
            marked = old_rho != old_rho
            out_tau[i] = tau if marked else old_tau
            out_rho[i] = rho if marked else old_rho
    else:
        for i in range(n):
            if out_rho[i] != out_rho[i]:
                out_tau[i], out_rho[i] = _predict(f_tau[i], f_rho[i], alpha)


@njit(**JIT_LAYER_INLINE)
def _forward_tilted_range(
    f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, start, stop
):
    """Vector pass of :func:`forward_messages` over units ``start..stop-1`` (at most 65535):
    tilted messages, fallback units marked by ``out_rho = NaN``; returns the number marked.
    """
    alpha = f_tau.dtype.type(alpha)
    inv_alpha = like(alpha, 1.0) / alpha
    inv_alpha2 = inv_alpha * inv_alpha
    marker = like(alpha, NAN)
    packed = _counter(alpha)
    # An unsigned index: numba then emits no negative-index test, which would turn the
    # loads into gathers.
    for i in range(np.uint64(start), np.uint64(stop)):
        tau, rho, count = _forward_tilted(
            f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha, inv_alpha, inv_alpha2
        )
        out_tau[i] = tau
        out_rho[i] = rho if count == _counter(alpha) else marker
        packed = _add_counts(packed, count)
    return _unpack(packed, stop - start, branch_counts, 5)


@njit(**JIT_LAYER)
def forward_messages(
    below: Units, above: Units, alpha: float, out: Units, branch_counts: np.ndarray
) -> None:
    """Forward (factor -> y) LeakyReLU messages of ``n`` units.

    Inputs: ``below`` (``f``) the messages over the pre-activations ``z`` from the layer
    below, ``above`` (``g``) the messages over the outputs ``y`` from above (``rho = 0``:
    flat), ``alpha`` the slope for negative inputs. Outputs, overwritten: ``out`` the
    messages, as :func:`~.scalar.forward_message` computes them (no floor).
    ``branch_counts`` (int64, at least 5 entries): entry ``c`` is increased by the number
    of units that took branch ``c`` (``FWD_TILTED`` .. ``FWD_FLAT_BACKWARD``, codes
    0..4). Outputs must not overlap the inputs.

    Passes: a check of the inputs (any unit outside the safe domain, or an unusual
    ``alpha``: the whole layer goes to the scalar function); if every ``g`` is flat, the
    prediction formula for all; otherwise the tilted messages with the fallback units
    marked, then the prediction formula for the marked units. Everything is inlined into
    this one function: a call between compiled functions costs reference-count updates
    of every array argument on every call.
    """
    f_tau, f_rho = below
    g_tau, g_rho = above
    out_tau, out_rho = out
    n = f_tau.shape[0]
    bad = 0 if _alpha_in_range(alpha, f_tau) else 1
    flat = 0
    zero = f_tau.dtype.type(0.0)
    for i in range(n):
        is_flat = g_rho[i] == zero
        ok = _in_range(f_tau[i], f_rho[i]) & (is_flat | _in_range(g_tau[i], g_rho[i]))
        bad += 1 - np.int64(ok)
        flat += np.int64(is_flat)
    if bad > 0:
        for i in range(n):
            tau, rho, code = forward_message(
                np.float64(f_tau[i]),
                np.float64(f_rho[i]),
                np.float64(g_tau[i]),
                np.float64(g_rho[i]),
                alpha,
            )
            out_tau[i] = tau
            out_rho[i] = rho
            branch_counts[code] += 1
        return
    if flat == n:
        alpha_t = f_tau.dtype.type(alpha)
        for i in range(n):
            out_tau[i], out_rho[i] = _predict(f_tau[i], f_rho[i], alpha_t)
        branch_counts[FWD_FLAT_BACKWARD] += n
        return
    marked = 0
    start = 0
    while start < n:
        stop = min(n, start + _pack_chunk(f_tau))
        marked += _forward_tilted_range(
            f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, start, stop
        )
        start = stop
    if marked > 0:
        _predict_marked(f_tau, f_rho, alpha, out_tau, out_rho, marked)


@njit(**JIT_LAYER_INLINE)
def _backward_range(
    f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, start, stop
):
    """Vector pass of :func:`backward_messages` over units ``start..stop-1`` (at most
    65535)."""
    alpha = f_tau.dtype.type(alpha)
    inv_alpha = like(alpha, 1.0) / alpha
    alpha2 = alpha * alpha
    packed = _counter(alpha)
    for i in range(np.uint64(start), np.uint64(stop)):
        tau, rho, count = _typed_backward_unit(
            f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha, inv_alpha, alpha2
        )
        packed = _add_counts(packed, count)
        out_tau[i] = tau
        out_rho[i] = rho
    _unpack(packed, stop - start, branch_counts, 4)


@njit(**JIT_LAYER_INLINE)
def _backward_floored_range(
    f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, start, stop
):
    """Vector pass of :func:`backward_messages_floored` over units ``start..stop-1`` (at
    most 65535): the floored messages; returns the number below the floor.

    The floor is applied to every unit in the loop (a select; its division is paid by all
    units). A second pass over only the floored units would save those divisions, but in
    training about one message in nine is floored, so nearly every layer would need that
    second, scalar pass: it cost more than the divisions."""
    alpha = f_tau.dtype.type(alpha)
    inv_alpha = like(alpha, 1.0) / alpha
    alpha2 = alpha * alpha
    min_rho = like(alpha, MIN_PRECISION)
    packed = _counter(alpha)
    floored = _counter(alpha)
    # Two units per iteration, one from each half of the range: a unit's dependency chain
    # is longer than the CPU's out-of-order window reaches, so two independent chains in
    # the loop body overlap where consecutive iterations would not.
    half = np.uint64((stop - start) // 2)
    first = np.uint64(start)
    for i in range(first, first + half):
        j = i + half
        tau_i, rho_i, count_i = _typed_backward_unit(
            f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha, inv_alpha, alpha2
        )
        tau_j, rho_j, count_j = _typed_backward_unit(
            f_tau[j], f_rho[j], g_tau[j], g_rho[j], alpha, inv_alpha, alpha2
        )
        packed = _add_counts(_add_counts(packed, count_i), count_j)
        floored = _tally(_tally(floored, rho_i < min_rho), rho_j < min_rho)
        out_tau[i], out_rho[i] = floor_precision(tau_i, rho_i, min_rho)
        out_tau[j], out_rho[j] = floor_precision(tau_j, rho_j, min_rho)
    for i in range(first + 2 * half, np.uint64(stop)):
        tau, rho, count = _typed_backward_unit(
            f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha, inv_alpha, alpha2
        )
        packed = _add_counts(packed, count)
        floored = _tally(floored, rho < min_rho)
        out_tau[i], out_rho[i] = floor_precision(tau, rho, min_rho)
    _unpack(packed, stop - start, branch_counts, 4)
    return floored


@njit(**JIT_LAYER_INLINE)
def _backward_safe(f_tau, f_rho, g_tau, g_rho, alpha):
    """Whether the vectorised backward formulas may be used for the whole layer."""
    bad = 0 if _alpha_in_range(alpha, f_tau) else 1
    for i in range(f_tau.shape[0]):
        ok = _in_range(f_tau[i], f_rho[i]) & _in_range(g_tau[i], g_rho[i])
        bad += 1 - np.int64(ok)
    return bad == 0


@njit(**JIT_LAYER)
def backward_messages(
    below: Units, above: Units, alpha: float, out: Units, branch_counts: np.ndarray
) -> None:
    """Backward (factor -> z) LeakyReLU messages of ``n`` units, before the floor.

    Inputs: ``below`` (``f``) the messages over ``z`` from below, ``above`` (``g``) the
    messages over ``y`` from above, ``alpha`` the slope. Outputs, overwritten: ``out`` the
    raw messages of :func:`~.scalar.backward_message` (``(0, 0)`` where it returns the
    flat message). ``branch_counts`` (int64, at least 4 entries): entry ``c`` is
    increased by the number of units with branch code ``c`` (``BWD_NORMAL`` ..
    ``BWD_FLAT_WEAK_NEGATIVE``, 0..3). Outputs must not overlap inputs. Passes: a check
    of the inputs (any unit outside the safe domain, or an unusual ``alpha``: the whole
    layer goes to the scalar function), then one vector pass.
    """
    f_tau, f_rho = below
    g_tau, g_rho = above
    out_tau, out_rho = out
    n = f_tau.shape[0]
    if not _backward_safe(f_tau, f_rho, g_tau, g_rho, alpha):
        for i in range(n):
            tau, rho, code = backward_message(
                np.float64(f_tau[i]),
                np.float64(f_rho[i]),
                np.float64(g_tau[i]),
                np.float64(g_rho[i]),
                alpha,
            )
            out_tau[i] = tau
            out_rho[i] = rho
            branch_counts[code] += 1
        return
    start = 0
    while start < n:
        stop = min(n, start + _pack_chunk(f_tau))
        _backward_range(
            f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, start, stop
        )
        start = stop
    _refine_marked(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, False)


@njit(**JIT_LAYER)
def backward_messages_floored(
    below: Units, above: Units, alpha: float, out: Units, branch_counts: np.ndarray
) -> int:
    """:func:`backward_messages`, then the precision floor the factor actually sends.

    Each message's precision is raised to at least ``MIN_PRECISION`` (1e-8) keeping its
    mean, as :func:`~ba2c.fg.gaussian.floor_precision` does (a flat message becomes
    ``(0, 1e-8)``). Same arguments and ``branch_counts`` as :func:`backward_messages`;
    returns the number of units whose raw precision was below the floor.
    """
    f_tau, f_rho = below
    g_tau, g_rho = above
    out_tau, out_rho = out
    n = f_tau.shape[0]
    floored = 0
    if not _backward_safe(f_tau, f_rho, g_tau, g_rho, alpha):
        for i in range(n):
            tau, rho, code = backward_message(
                np.float64(f_tau[i]),
                np.float64(f_rho[i]),
                np.float64(g_tau[i]),
                np.float64(g_rho[i]),
                alpha,
            )
            branch_counts[code] += 1
            floored += 1 if rho < MIN_PRECISION else 0
            out_tau[i], out_rho[i] = floor_precision(tau, rho, MIN_PRECISION)
        return floored
    start = 0
    while start < n:
        stop = min(n, start + _pack_chunk(f_tau))
        floored += _backward_floored_range(
            f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, start, stop
        )
        start = stop
    floored += _refine_marked(
        f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, branch_counts, True
    )
    return floored

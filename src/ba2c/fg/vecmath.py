"""Vectorisable ``exp``, ``erfc`` and normal-distribution helpers for numba loops.

Why: ``math.exp`` and ``math.erfc`` compile to calls into the C library. LLVM cannot
vectorise a loop that contains such a call (this llvmlite has no SVML), so the LeakyReLU
messages were computed one unit at a time, and the calls plus the divisions around them
were most of the training time. The functions here use only IEEE arithmetic (``+ - * /``,
``sqrt``, fused multiply-add), comparisons turned into selects, and integer bit operations
on the binary representation. All are compiled with ``inline='always'`` so numba pastes
them into the caller's loop, where LLVM can turn them into packed AVX2/AVX-512 code.

Rules followed (checked by ``tests/fg/test_vecmath.py``):

- No data-dependent branches: every ``a if c else b`` is a clamp or a final choice between
  two values already computed, which LLVM turns into a ``select`` (a blend).
- Never ``fastmath=True``: the clamps are written so that a NaN input compares false and
  passes through unchanged, and ``inf`` inputs are clamped to finite values whose result
  is the right limit. ``fastmath`` would be allowed to delete both. The functions use no
  flags of their own; after inlining the caller's flags apply, and the rounding tricks
  below need the caller not to allow ``reassoc`` (the ``x + 1.5*2**52 - 1.5*2**52``
  rounding would be folded away); ``contract``, ``nsz`` and ``arcp`` are harmless.
- The argument reductions, the exact squares and the polynomials use explicit fused
  multiply-adds (:func:`fma`, the ``llvm.fma.f64`` intrinsic), so they do not depend on
  the caller's ``contract`` flag. On an x86-64 CPU with FMA an ``fma`` is one
  ``vfmadd`` instruction; a CPU without FMA gets the C library's exactly rounded ``fma``
  (same results, but slow and no longer vectorised).

Accuracy (maximum relative error against ``math.exp`` / ``math.erfc`` as measured by the
tests on dense grids and random points, in units of ``2**-52``; the references are
themselves good to about one unit):

- :func:`exp`: below 1 for normal results, ``x`` in ``[-708.39,
  709.78]``. Subnormal results (``x < -708.4``) are rounded once from an accurate value,
  so they are within 1-2 units of the last subnormal place (4.9e-324), not flushed.
  ``exp(x) = inf`` for ``x > 709.782712893384``, 0 for ``x < -745.1332191019412``,
  ``exp(-inf) = 0``, ``exp(inf) = inf``, NaN -> NaN.
- :func:`erfc`: below 4 where the result is at least ``1e-300``; below
  that the results become subnormal and keep the same relative accuracy until they run
  out of bits (error at most a few units of 4.9e-324). ``erfc(-inf) = 2``,
  ``erfc(inf) = 0``, NaN -> NaN.
- :func:`erfcx_reduced` on ``[0, 27.5]``: below 3 against a 40-digit evaluation;
  :func:`normal_pdf_cdf` inherits these (its exponential sees the exact ``t^2/2``).

Public functions: :func:`fma`, :func:`exp`, :func:`exp_sum` (``exp`` of a double-double
argument), :func:`exp_neg_half_square`, :func:`erfc`, :func:`erfcx_reduced` and
:func:`erfcx_from_reciprocal` (``erfcx`` when the caller supplies ``1/(y + 3)``, so that
several can share a division), :func:`normal_pdf_cdf`; :func:`fit_coefficients` refits
the tables.

Methods:

- ``exp``: Cody and Waite argument reduction (W. J. Cody and W. Waite, *Software Manual
  for the Elementary Functions*, 1980): ``x = k ln2 + r`` with ``k`` the nearest integer
  to ``x / ln2`` (by the add-and-subtract-``1.5*2**52`` rounding trick) and ``ln2`` split
  into a 32-bit head (``k ln2_hi`` is exact) and a tail, so ``|r| <= ln2/2`` has almost no
  error. ``exp(r) = 1 + r + r^2 Q(r)`` with ``Q`` a degree-9 Chebyshev approximation
  (truncation error 1.3e-17). ``2^k`` is built directly from the exponent bits, as two
  factors ``2^(k//2) 2^(k - k//2)`` so that results which overflow or become subnormal
  are rounded once, correctly, without a branch.
- ``erfc``: ``erfc(y) = exp(-y^2) erfcx(y)`` for ``y = |x|`` and
  ``erfc(x) = 2 - erfc(|x|)`` for ``x < 0`` (no cancellation: the result is >= 1 there).
  ``erfcx`` uses the change of variable of M. M. Shepherd and J. G. Laframboise,
  "Chebyshev approximation of (1 + 2x) exp(x^2) erfc x in 0 <= x < inf",
  Math. Comp. 36 (1981) 249-253, in the form ``u = y / (y + K)``, ``K = 3``, which maps the
  needed range ``0 <= y <= 27.5`` into ``[0, 0.9017]``: ``(y + K) erfcx(y)`` is a smooth,
  bounded function of ``u`` approximated by one polynomial of degree 22 (Chebyshev fit,
  truncation error 1.2e-17), so ``erfcx(y) = G(u) / (y + K)`` costs a single division.
  ``exp(-y^2)`` is evaluated as ``exp(-(h + l))`` with ``y^2 = h + l`` split exactly by
  an FMA (as in T. J. Dekker, "A floating-point technique for extending the available
  precision", Numer. Math. 18 (1971)); rounding ``y^2`` first would cost up to
  ``y^2 * 2**-53`` relative error (about 170 units at ``y = 26``).

The coefficients were fitted for this module with :func:`fit_coefficients` (mpmath,
50 digits); rerun it to check or change them.
"""

from __future__ import annotations

import warnings

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import intrinsic, overload

from .options import INV_SQRT_2 as _INV_SQRT_2
from .options import INV_SQRT_2PI as _INV_SQRT_2PI
from .options import JIT_MATH

# --- exp -----------------------------------------------------------------------------------
_LOG2E = 1.4426950408889634
#: ln 2 split into a 32-bit head (``k * _LN2_HI`` is exact for |k| < 2**20) and a tail.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
#: Adding then subtracting 1.5 * 2**52 rounds a double of magnitude < 2**51 to an integer,
#: which is then also the low bits of the sum's representation.
_SHIFTER = 6755399441055744.0
_SHIFTER_BITS = 0x4338000000000000
#: Clamps: every result beyond them is already inf (above) or 0 (below), and the clamped
#: exponent ``k`` keeps both halves of ``2^k`` in the normal range.
_EXP_ARG_MAX = 710.0
_EXP_ARG_MIN = -750.0
#: ``Q(r) = (exp(r) - 1 - r) / r^2`` on ``|r| <= ln2/2 + 5e-4``, highest degree first.
_EXP_Q = (
    2.5100515333382707e-08,
    2.7620257282985725e-07,
    2.755726818666448e-06,
    2.4801520940521364e-05,
    0.00019841269863229763,
    0.0013888888917442772,
    0.008333333333330027,
    0.04166666666662367,
    0.16666666666666669,
    0.5000000000000001,
)

# --- erfc ----------------------------------------------------------------------------------
#: Shepherd-Laframboise constant of ``u = y / (y + K)``.
ERFCX_K = 3.0
#: Largest |x| that matters: erfc(27.5) = 1e-330 is below the smallest subnormal.
ERFC_Y_MAX = 27.5
#: Centre of the fitted ``u`` interval ``[0, 27.5 / 30.5]``; the polynomial variable is
#: ``u - centre`` so that its monomial coefficients stay small.
_ERFCX_CENTRE = 0.45081967213114754
#: ``G(s) = (y + K) erfcx(y)`` with ``u = y / (y + K) = s + centre``, highest degree first.
_ERFCX_G = (
    -0.006821740944752269,
    -0.006086090337492708,
    0.012709129847742633,
    0.017488480899739686,
    -0.010404868153936061,
    -0.03006202481977131,
    0.0002680002687419023,
    0.04299430258687703,
    0.016017518108404526,
    -0.060438903857771425,
    -0.038713687779666606,
    0.09547392030723857,
    0.06659854846300968,
    -0.18591076473451446,
    -0.06706787169850392,
    0.4298104483809204,
    -0.21925641659379075,
    -0.8150257966782036,
    2.1190596444332916,
    -2.8804543081202363,
    2.7561323832903986,
    -2.0179670851428155,
    1.1669153980554936,
)

# --- normal distribution -------------------------------------------------------------------
#: ``|t|`` clamp of :func:`normal_pdf_cdf`: exp(-t^2/2) is 0 beyond (and t/sqrt 2 stays in
#: the fitted erfcx range).
_NORMAL_T_MAX = 38.89


# --- float32 ---------------------------------------------------------------------------
#: The float32 forms (:func:`exp32`, :func:`erfcx32_from_reciprocal`): the same methods
#: with float32 constants and shorter polynomials, fitted to float32 accuracy.
#: ``ln 2`` split into a head of 9 significant bits (``k * _LN2_HI_F32`` is exact for
#: ``|k| <= 2**15``) and a tail.
_LOG2E_F32 = 1.4426950408889634
_LN2_HI_F32 = 0.693359375
_LN2_LO_F32 = -2.1219444005469057e-04
_SHIFTER_F32 = 12582912.0  # 1.5 * 2**23
_SHIFTER_BITS_F32 = 0x4B400000
#: Every result beyond is inf (exp(89) > 3.4e38) or 0 (exp(-104) < 1.4e-45 / 2).
_EXP_ARG_MAX_F32 = 89.0
_EXP_ARG_MIN_F32 = -104.0
#: ``Q(r) = (exp(r) - 1 - r) / r^2`` on ``|r| <= ln2/2 + 5e-4``, highest degree first
#: (truncation error of ``exp`` 7.9e-9).
_EXP_Q_F32 = (
    0.0013926284154877067,
    0.00836325902491808,
    0.04166655242443085,
    0.16666576266288757,
    0.5,
)
#: ``G(s) = (y + 3) erfcx(y)`` with ``u = y / (y + 3) = s + 1/2`` on the whole half-line
#: ``0 <= u <= 1`` (``G(1) = 1/sqrt(pi)``), highest degree first (truncation error 5.9e-9,
#: ``G >= 0.56``).
_ERFCX_CENTRE_F32 = 0.5
_ERFCX_G_F32 = (
    0.04148046299815178,
    0.06935928016901016,
    -0.1365170031785965,
    -0.12994810938835144,
    0.3877227008342743,
    -0.07888529449701309,
    -0.8584352135658264,
    1.91251802444458,
    -2.483738899230957,
    2.3609118461608887,
    -1.7667889595031738,
    1.0740069150924683,
)
#: ``|t|`` clamp of :func:`normal_pdf_cdf` in float32: exp(-t^2/2) is 0 beyond.
_NORMAL_T_MAX_F32 = 14.5


# --- LLVM intrinsics -----------------------------------------------------------------------
@intrinsic
def _fma_intrinsic(typingctx, a, b, c):
    """``llvm.fma.f64``: ``a * b + c`` rounded once (``llvm.fma.f32`` if all three are
    float32)."""
    if not all(isinstance(v, types.Float) for v in (a, b, c)):
        return None
    single = all(v == types.float32 for v in (a, b, c))
    real = types.float32 if single else types.float64
    sig = real(real, real, real)

    def codegen(context, builder, signature, args):
        kind = ir.FloatType() if single else ir.DoubleType()
        fnty = ir.FunctionType(kind, [kind, kind, kind])
        name = "llvm.fma.f32" if single else "llvm.fma.f64"
        fn = cgutils.get_or_insert_function(builder.module, fnty, name)
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def _float_bits(typingctx, x):
    """Reinterpret the bits of a float64 as an int64."""
    if not isinstance(x, types.Float):
        return None
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _bits_float(typingctx, n):
    """Reinterpret the bits of an int64 as a float64."""
    if not isinstance(n, types.Integer):
        return None
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


def _pow2_factor_f32(upper: bool):
    """An intrinsic for one factor of :func:`exp32`'s ``2^k``: ``2^(k//2)``, or
    ``2^(k - k//2)`` if ``upper``, as float32, where the float32 ``shifted = k + 1.5 *
    2**23`` holds the integer ``k`` in its low bits. In 32-bit integer arithmetic (numba's
    own would widen to int64, and the vector loops to half as many lanes)."""

    @intrinsic
    def factor(typingctx, shifted):
        if shifted != types.float32:
            return None
        sig = types.float32(types.float32)

        def codegen(context, builder, signature, args):
            i32 = ir.IntType(32)
            bits = builder.bitcast(args[0], i32)
            n = builder.sub(bits, ir.Constant(i32, _SHIFTER_BITS_F32))
            half = builder.ashr(n, ir.Constant(i32, 1))
            part = builder.sub(n, half) if upper else half
            biased = builder.add(part, ir.Constant(i32, 127))
            return builder.bitcast(builder.shl(biased, ir.Constant(i32, 23)), ir.FloatType())

        return sig, codegen

    return factor


_pow2_low_f32 = _pow2_factor_f32(False)
_pow2_high_f32 = _pow2_factor_f32(True)


@intrinsic
def prefetch_line(typingctx, array, index):
    """Hint the CPU to fetch the cache line of ``array[index]`` (a 1-D contiguous array) for
    writing (``llvm.prefetch``: write, moderate locality, data cache). No effect on any
    value; the training kernel uses it to fetch the next example's message rows while it
    computes the current one's."""
    if not (isinstance(array, types.Array) and array.ndim == 1 and array.layout == "C"):
        return None
    if not isinstance(index, types.Integer):
        return None
    sig = types.void(array, index)

    def codegen(context, builder, signature, args):
        array_type = signature.args[0]
        view = context.make_array(array_type)(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, array_type, view, [args[1]])
        byte_pointer = ir.PointerType(ir.IntType(8))
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [byte_pointer, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(pointer, byte_pointer), i32(1), i32(2), i32(1)])
        return context.get_dummy_value()

    return sig, codegen


# --- public functions ----------------------------------------------------------------------
@njit(**JIT_MATH)
def fma(a: float, b: float, c: float) -> float:
    """``a * b + c`` with a single rounding (vectorisable ``llvm.fma``)."""
    return _fma_intrinsic(a, b, c)


@njit(**JIT_MATH)
def _exp_poly(r: float) -> float:
    """``exp(r)`` for ``|r| <= ln2/2 + 5e-4`` as ``1 + r + r^2 Q(r)``.

    ``Q`` by Estrin's scheme: a dependency chain of 4 multiply-adds after the powers
    ``r^2, r^4, r^8`` instead of Horner's 9; the LeakyReLU loops are limited by the latency
    of their chains, not by the number of operations."""
    c = _EXP_Q  # c[9 - i] multiplies r^i
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    p0 = fma(c[8], r, c[9])
    p1 = fma(c[6], r, c[7])
    p2 = fma(c[4], r, c[5])
    p3 = fma(c[2], r, c[3])
    p4 = fma(c[0], r, c[1])
    q0 = fma(p1, r2, p0)
    q1 = fma(p3, r2, p2)
    q = fma(p4, r8, fma(q1, r4, q0))
    return 1.0 + fma(r2, q, r)


@njit(**JIT_MATH)
def exp_sum(hi: float, lo: float) -> float:
    """``exp(hi + lo)`` for a double-double argument (``|lo|`` at most a few ulp of ``hi``).

    Lets callers pass a rounding error they know exactly (e.g. the low part of a square)
    instead of losing it. Cody-Waite reduction on ``hi``; ``lo`` joins the reduced argument.
    Same special values as :func:`exp` (decided by ``hi``).
    """
    x = _EXP_ARG_MAX if hi > _EXP_ARG_MAX else hi
    x = _EXP_ARG_MIN if x < _EXP_ARG_MIN else x
    shifted = fma(x, _LOG2E, _SHIFTER)
    k = shifted - _SHIFTER
    r = fma(-k, _LN2_HI, x)
    r = fma(-k, _LN2_LO, r) + lo
    p = _exp_poly(r)
    n = _float_bits(shifted) - _SHIFTER_BITS
    n_half = n >> 1
    scale_1 = _bits_float((n_half + 1023) << 52)
    scale_2 = _bits_float((n - n_half + 1023) << 52)
    return p * scale_1 * scale_2


@njit(**JIT_MATH)
def exp(x: float) -> float:
    """Vectorisable ``math.exp`` (Cody-Waite reduction + degree-11 polynomial).

    Relative error below ``2**-52`` for normal results; overflow gives ``inf``, underflow
    gives correctly scaled subnormals then 0; ``exp(nan)`` is NaN.
    """
    x = _EXP_ARG_MAX if x > _EXP_ARG_MAX else x
    x = _EXP_ARG_MIN if x < _EXP_ARG_MIN else x
    shifted = fma(x, _LOG2E, _SHIFTER)
    k = shifted - _SHIFTER
    r = fma(-k, _LN2_HI, x)
    r = fma(-k, _LN2_LO, r)
    p = _exp_poly(r)
    n = _float_bits(shifted) - _SHIFTER_BITS
    n_half = n >> 1
    scale_1 = _bits_float((n_half + 1023) << 52)
    scale_2 = _bits_float((n - n_half + 1023) << 52)
    return p * scale_1 * scale_2


@njit(**JIT_MATH)
def exp_neg_half_square(t: float) -> float:
    """``exp(-t^2 / 2)`` without the rounding error of ``t * t`` (the Gaussian kernel).

    ``t^2 = h + l`` exactly (``l`` from an FMA), then :func:`exp_sum`. ``|t|`` is clamped at
    38.89, where the result is already 0, so ``inf`` gives 0 and NaN stays NaN.
    """
    a = abs(t)
    a = _NORMAL_T_MAX if a > _NORMAL_T_MAX else a
    h = a * a
    low = fma(a, a, -h)
    return exp_sum(-0.5 * h, -0.5 * low)


@njit(**JIT_MATH)
def erfcx_from_reciprocal(y: float, inv: float) -> float:
    """``erfcx(y) = exp(y^2) erfc(y)`` for ``0 <= y <= 27.5``, given ``inv = 1/(y + 3)``.

    ``G(u) inv`` with ``u = y inv`` and ``G`` a degree-22 polynomial (the
    Shepherd-Laframboise variable, see the module docstring). Taking the reciprocal from
    the caller lets a loop that needs several ``erfcx`` values share one division
    (``1/(d1 d2) * d2 = 1/d1``). Outside ``[0, 27.5]`` the polynomial is extrapolated and
    the result is meaningless: callers clamp first (NaN passes through).
    """
    s = fma(y, inv, -_ERFCX_CENTRE)
    # Estrin's scheme: the same polynomial with a dependency chain of 5 multiply-adds
    # (after the powers s^2 .. s^16) instead of Horner's 22, whose latency (not the number
    # of operations) limited the loops that call this.
    c = _ERFCX_G  # c[22 - i] multiplies s^i
    s2 = s * s
    s4 = s2 * s2
    s8 = s4 * s4
    s16 = s8 * s8
    p0 = fma(c[21], s, c[22])
    p1 = fma(c[19], s, c[20])
    p2 = fma(c[17], s, c[18])
    p3 = fma(c[15], s, c[16])
    p4 = fma(c[13], s, c[14])
    p5 = fma(c[11], s, c[12])
    p6 = fma(c[9], s, c[10])
    p7 = fma(c[7], s, c[8])
    p8 = fma(c[5], s, c[6])
    p9 = fma(c[3], s, c[4])
    p10 = fma(c[1], s, c[2])
    q0 = fma(p1, s2, p0)
    q1 = fma(p3, s2, p2)
    q2 = fma(p5, s2, p4)
    q3 = fma(p7, s2, p6)
    q4 = fma(p9, s2, p8)
    q5 = fma(c[0], s2, p10)
    r0 = fma(q1, s4, q0)
    r1 = fma(q3, s4, q2)
    r2 = fma(q5, s4, q4)
    g = fma(r2, s16, fma(r1, s8, r0))
    return g * inv


@njit(**JIT_MATH)
def erfcx_reduced(y: float) -> float:
    """Scaled complementary error function ``exp(y^2) erfc(y)`` for ``0 <= y <= 27.5``
    (:func:`erfcx_from_reciprocal` with its own division)."""
    return erfcx_from_reciprocal(y, 1.0 / (y + ERFCX_K))


@njit(**JIT_MATH)
def erfc(x: float) -> float:
    """Vectorisable ``math.erfc``: ``exp(-y^2) erfcx(y)`` with ``y = |x|``, reflected for
    ``x < 0``.

    ``|x|`` is clamped at 27.5, beyond which ``erfc`` is 0 (2 for ``x < 0``), so infinite
    inputs give the limits; NaN -> NaN.
    """
    y = abs(x)
    y = ERFC_Y_MAX if y > ERFC_Y_MAX else y
    h = y * y
    low = fma(y, y, -h)
    tail = exp_sum(-h, -low) * erfcx_reduced(y)
    return 2.0 - tail if x < 0.0 else tail


@njit(**JIT_MATH)
def normal_pdf_cdf(t: float) -> tuple[float, float]:
    """Standard normal density and distribution function ``(phi(t), Phi(t))``.

    One exponential serves both: ``Phi(-|t|) = 0.5 exp(-t^2/2) erfcx(|t|/sqrt 2)`` and
    ``phi(t) = exp(-t^2/2) / sqrt(2 pi)``; ``Phi(t) = 1 - Phi(-t)`` for ``t >= 0``, which is
    how ``0.5 * erfc(-t / sqrt 2)`` rounds as well. ``t = -inf, inf, nan`` give
    ``(0, 0), (0, 1), (nan, nan)``.
    """
    a = abs(t)
    a = _NORMAL_T_MAX if a > _NORMAL_T_MAX else a
    h = a * a
    low = fma(a, a, -h)
    q = exp_sum(-0.5 * h, -0.5 * low)
    tail = 0.5 * q * erfcx_reduced(a * _INV_SQRT_2)
    cdf = tail if t < 0.0 else 1.0 - tail
    return q * _INV_SQRT_2PI, cdf


# --- float32 forms ---------------------------------------------------------------------
_F = np.float32


@njit(**JIT_MATH)
def exp32_sum(hi: float, lo: float) -> float:
    """:func:`exp_sum` in float32 (``hi, lo`` float32): Cody-Waite reduction with the
    float32 split of ``ln 2`` and a degree-6 polynomial; relative error about 1 ulp of
    float32 for normal results, ``inf`` above 88.72, correctly scaled subnormals, 0 below
    -103.98, NaN -> NaN."""
    x = _F(_EXP_ARG_MAX_F32) if hi > _F(_EXP_ARG_MAX_F32) else hi
    x = _F(_EXP_ARG_MIN_F32) if x < _F(_EXP_ARG_MIN_F32) else x
    shifted = fma(x, _F(_LOG2E_F32), _F(_SHIFTER_F32))
    k = shifted - _F(_SHIFTER_F32)
    r = fma(-k, _F(_LN2_HI_F32), x)
    r = fma(-k, _F(_LN2_LO_F32), r) + lo
    c = _EXP_Q_F32
    r2 = r * r
    p01 = fma(_F(c[3]), r, _F(c[4]))
    p23 = fma(_F(c[1]), r, _F(c[2]))
    q = fma(fma(_F(c[0]), r2, p23), r2, p01)
    p = _F(1.0) + fma(r2, q, r)
    return p * _pow2_low_f32(shifted) * _pow2_high_f32(shifted)


@njit(**JIT_MATH)
def exp32(x: float) -> float:
    """:func:`exp` in float32 (:func:`exp32_sum` without a low part)."""
    return exp32_sum(x, _F(0.0))


@njit(**JIT_MATH)
def erfcx32_from_reciprocal(y: float, inv: float) -> float:
    """:func:`erfcx_from_reciprocal` in float32, for any ``y >= 0`` (not only up to 27.5):
    the Shepherd-Laframboise variable ``u = y / (y + 3)`` covers the half-line, with
    ``G`` a degree-11 polynomial; relative error a few ulp of float32. ``inv = 1/(y + 3)``
    from the caller; ``y = inf`` needs a clamp first (``inf * 0``)."""
    s = fma(y, inv, _F(-_ERFCX_CENTRE_F32))
    c = _ERFCX_G_F32  # c[11 - i] multiplies s^i
    s2 = s * s
    s4 = s2 * s2
    s8 = s4 * s4
    p0 = fma(_F(c[10]), s, _F(c[11]))
    p1 = fma(_F(c[8]), s, _F(c[9]))
    p2 = fma(_F(c[6]), s, _F(c[7]))
    p3 = fma(_F(c[4]), s, _F(c[5]))
    p4 = fma(_F(c[2]), s, _F(c[3]))
    p5 = fma(_F(c[0]), s, _F(c[1]))
    q0 = fma(p1, s2, p0)
    q1 = fma(p3, s2, p2)
    q2 = fma(p5, s2, p4)
    g = fma(q2, s8, fma(q1, s4, q0))
    return g * inv


@njit(**JIT_MATH)
def normal_pdf_cdf32(t: float) -> tuple[float, float]:
    """:func:`normal_pdf_cdf` in float32."""
    a = abs(t)
    a = _F(_NORMAL_T_MAX_F32) if a > _F(_NORMAL_T_MAX_F32) else a
    h = a * a
    low = fma(a, a, -h)
    q = exp32_sum(_F(-0.5) * h, _F(-0.5) * low)
    y = a * _F(_INV_SQRT_2)
    tail = _F(0.5) * q * erfcx32_from_reciprocal(y, _F(1.0) / (y + _F(ERFCX_K)))
    cdf = tail if t < _F(0.0) else _F(1.0) - tail
    return q * _F(_INV_SQRT_2PI), cdf


# --- the type's form ----------------------------------------------------------------------
# Generic loops (the LeakyReLU layer, the precision floor) call these: a float32 argument
# gets the float32 form, anything else the float64 one unchanged. Numba types each call
# for its argument types and inlines the chosen implementation at its IR level (so the
# caller's fastmath flags apply, as to the functions it inlines directly), and a float64
# loop compiles to the same code as with the float64 functions called directly.
# Inlining an overload whose implementation has branches (the clamps of ``exp``, the
# float32 LeakyReLU backward unit and its float64 recomputation of marked units) makes
# numba's SSA pass note variables it did not expect in the caller's scope; it renames them
# and the code is correct (the golden tests hold float64 to its old results), so that note
# is silenced for these names only.
warnings.filterwarnings(
    "ignore",
    message=(
        r"variable '.*(exp|erfcx|normal_pdf_cdf|_shifted|_tally|_add_counts|_backward_unit"
        r"|_refine_marked).*' "
        r"is not in scope"
    ),
    category=NumbaIRAssumptionWarning,
)


def like(x: float, c: float) -> float:
    """``c`` in the type of ``x`` (float32 or float64), for constants in generic loops
    (a float64 literal would turn float32 arithmetic into float64)."""
    return np.float32(c) if isinstance(x, np.float32) else c


@overload(like, inline="always")
def _like(x, c):
    if x == types.float32:
        return lambda x, c: np.float32(c)
    return lambda x, c: c


def typed_exp(x: float) -> float:
    """:func:`exp32` for a float32 ``x``, else :func:`exp`."""
    return exp(x)


@overload(typed_exp, inline="always")
def _typed_exp(x: float):
    return (exp32 if x == types.float32 else exp).py_func


def typed_erfcx_from_reciprocal(y: float, inv: float) -> float:
    """:func:`erfcx32_from_reciprocal` for float32 arguments, else
    :func:`erfcx_from_reciprocal`."""
    return erfcx_from_reciprocal(y, inv)


@overload(typed_erfcx_from_reciprocal, inline="always")
def _typed_erfcx_from_reciprocal(y: float, inv: float):
    single = y == types.float32 and inv == types.float32
    return (erfcx32_from_reciprocal if single else erfcx_from_reciprocal).py_func


def typed_normal_pdf_cdf(t: float) -> tuple[float, float]:
    """:func:`normal_pdf_cdf32` for a float32 ``t``, else :func:`normal_pdf_cdf`."""
    return normal_pdf_cdf(t)


@overload(typed_normal_pdf_cdf, inline="always")
def _typed_normal_pdf_cdf(t: float):
    return (normal_pdf_cdf32 if t == types.float32 else normal_pdf_cdf).py_func


def fit_coefficients(digits: int = 50) -> dict[str, object]:
    """Refit the polynomial coefficients of this module (maintenance tool, needs mpmath).

    Returns ``{"exp_q": ..., "erfcx_centre": ..., "erfcx_g": ..., "errors": ...}`` with
    the coefficient tuples (highest degree first) and the truncation errors of the fits
    (from ``mpmath.chebyfit``: ``exp(r)`` absolute, i.e. that of ``Q`` times ``r^2``, and
    ``G`` absolute). They reproduce ``_EXP_Q``, ``_ERFCX_CENTRE`` and ``_ERFCX_G``.
    """
    import mpmath as mp

    with mp.workdps(digits):
        half = mp.log(2) / 2 + mp.mpf("0.0005")

        def q_of(r):
            if abs(r) < mp.mpf("1e-20"):
                return mp.mpf(1) / 2 + r / 6
            return (mp.exp(r) - 1 - r) / r**2

        exp_q, exp_err = mp.chebyfit(q_of, [-half, half], len(_EXP_Q), error=True)
        k = mp.mpf(ERFCX_K)
        u_max = mp.mpf(ERFC_Y_MAX) / (mp.mpf(ERFC_Y_MAX) + k)
        centre = float(u_max / 2)
        centre_mp = mp.mpf(centre)

        def g_of(s):
            u = s + centre_mp
            y = k * u / (1 - u)
            return (y + k) * mp.exp(y * y) * mp.erfc(y)

        upper = mp.mpf(float(u_max)) - centre_mp
        erfcx_g, g_err = mp.chebyfit(g_of, [-centre_mp, upper], len(_ERFCX_G), error=True)
        return {
            "exp_q": tuple(float(c) for c in exp_q),
            "erfcx_centre": centre,
            "erfcx_g": tuple(float(c) for c in erfcx_g),
            "errors": (float(exp_err * half**2), float(g_err)),
        }

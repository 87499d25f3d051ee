"""Accuracy, special values and vectorisation of :mod:`ba2c.fg.vecmath`.

References are the C library's ``math.exp`` / ``math.erfc`` (themselves within about
1 ulp), evaluated on dense grids, random points and edge values. Errors are measured in
units of ``EPS = 2**-52`` relative to the reference value.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np
import pytest
from numba import njit

from ba2c.fg import vecmath
from ba2c.fg.gaussian import normal_cdf, normal_pdf
from tests.conftest import host_has_avx2

EPS = 2.0**-52
TINY = 2.2250738585072014e-308  # smallest normal double
SUBNORMAL_UNIT = 5e-324


@njit(error_model="numpy")
def _map_exp(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = vecmath.exp(x[i])
    return out


@njit(error_model="numpy")
def _map_erfc(x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = vecmath.erfc(x[i])
    return out


@njit(error_model="numpy")
def _map_normal(t):
    pdf = np.empty_like(t)
    cdf = np.empty_like(t)
    for i in range(t.size):
        pdf[i], cdf[i] = vecmath.normal_pdf_cdf(t[i])
    return pdf, cdf


@njit(error_model="numpy")
def _map_erfcx(y):
    out = np.empty_like(y)
    for i in range(y.size):
        out[i] = vecmath.erfcx_reduced(y[i])
    return out


@njit(error_model="numpy")
def _map_exp_sum(hi, lo):
    out = np.empty_like(hi)
    for i in range(hi.size):
        out[i] = vecmath.exp_sum(hi[i], lo[i])
    return out


@njit(error_model="numpy")
def _map_fma(a, b, c):
    out = np.empty_like(a)
    for i in range(a.size):
        out[i] = vecmath.fma(a[i], b[i], c[i])
    return out


@njit(error_model="numpy")
def _libm_reference(x):
    exp = np.empty_like(x)
    erfc = np.empty_like(x)
    pdf = np.empty_like(x)
    cdf = np.empty_like(x)
    for i in range(x.size):
        exp[i] = math.exp(x[i])
        erfc[i] = math.erfc(x[i])
        pdf[i] = normal_pdf(x[i])
        cdf[i] = normal_cdf(x[i])
    return exp, erfc, pdf, cdf


def _rel_err_eps(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(got - ref) / np.abs(ref) / EPS


RNG = np.random.default_rng(20261214)


def test_exp_accuracy_over_the_whole_range():
    x = np.concatenate(
        [
            np.linspace(-745.2, 709.79, 400_001),
            RNG.uniform(-745.2, 709.79, 100_000),
            RNG.uniform(-1.0, 1.0, 50_000),
            RNG.normal(0.0, 1e-8, 1000),
            np.linspace(-0.3466, 0.3466, 10_001),  # the reduced range itself
        ]
    )
    got = _map_exp(x)
    ref = _libm_reference(x)[0]
    normal = (ref >= TINY) & np.isfinite(ref)
    assert _rel_err_eps(got[normal], ref[normal]).max() <= 1.0
    # Subnormal results are rounded once from an accurate value: within a unit or two of
    # the last subnormal place; the zeros and infinities are the same.
    sub = ref < TINY
    assert np.abs(got[sub] - ref[sub]).max() <= 2 * SUBNORMAL_UNIT
    assert np.array_equal(got == 0.0, ref == 0.0)
    assert np.array_equal(np.isinf(got), np.isinf(ref))


def test_exp_special_values():
    cases = [
        (math.inf, math.inf),
        (-math.inf, 0.0),
        (0.0, 1.0),
        (-0.0, 1.0),
        (1e-300, 1.0),
        (709.782712893384, 1.7976931348622732e308),  # largest finite result
        (709.7827128933841, math.inf),
        (-745.1332191019411, 5e-324),  # smallest subnormal result
        (-745.1332191019412, 0.0),
        (1e300, math.inf),
        (-1e300, 0.0),
        (710.0, math.inf),
        (-750.0, 0.0),
    ]
    got = _map_exp(np.array([x for x, _ in cases]))
    for (value, expected), result in zip(cases, got, strict=True):
        assert result == expected, (value, result, expected)
    assert np.isnan(_map_exp(np.array([math.nan]))[0])


def test_exp_sum_keeps_the_low_part():
    """exp(hi + lo) with lo below half an ulp of hi: the low part must not be lost."""
    hi = RNG.uniform(-700.0, 700.0, 20_000)
    lo = hi * EPS * RNG.uniform(-0.5, 0.5, hi.size)
    got = _map_exp_sum(hi, lo)
    # exp(hi) * (1 + lo) is exact to second order in lo (|lo| < 4e-14).
    ref = _map_exp(hi) * (1.0 + lo)
    assert _rel_err_eps(got, ref).max() <= 2.0
    assert np.abs(lo).max() > 1e-15  # the test has teeth: dropping lo costs > 2 units
    assert _rel_err_eps(_map_exp(hi), ref).max() > 2.0


def test_erfc_accuracy():
    x = np.concatenate(
        [
            np.linspace(-8.0, 27.3, 400_001),
            RNG.uniform(-3.0, 3.0, 100_000),
            RNG.uniform(0.0, 1.0, 50_000) ** 4 * 26.5,
            RNG.normal(0.0, 1e-6, 1000),
        ]
    )
    got = _map_erfc(x)
    ref = _libm_reference(x)[1]
    big = ref >= 1e-300
    assert _rel_err_eps(got[big], ref[big]).max() <= 4.0
    tiny = ~big
    assert tiny.sum() > 1000
    # Below 1e-300 the relative error grows only as the result loses bits (subnormals).
    assert np.all(np.abs(got[tiny] - ref[tiny]) <= 4 * EPS * ref[tiny] + 4 * SUBNORMAL_UNIT)


def test_erfc_special_values():
    x = np.array(
        [math.inf, -math.inf, 0.0, -0.0, 5e-324, -5e-324, 27.5, 30.0, -30.0, 1e300, -1e300, 27.2]
    )
    got = _map_erfc(x)
    expected = [0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 2.0, 0.0, 2.0, math.erfc(27.2)]
    assert got.tolist() == expected
    assert math.erfc(27.2) > 0.0  # a subnormal result, reproduced exactly
    assert np.isnan(_map_erfc(np.array([math.nan]))[0])


def test_erfcx_against_mpmath():
    """``erfcx_reduced`` over its whole range against 40-digit values (scipy's erfcx is
    itself off by up to 4 units near 0, so it is not a sharp enough reference)."""
    mp = pytest.importorskip("mpmath")
    y = np.concatenate([np.linspace(0.0, 27.5, 3001), RNG.uniform(0.0, 3.0, 1000)])
    got = _map_erfcx(y)
    with mp.workdps(40):
        ref = np.array([float(mp.exp(mp.mpf(v) ** 2) * mp.erfc(mp.mpf(v))) for v in y])
    assert _rel_err_eps(got, ref).max() <= 3.0


def test_normal_pdf_cdf():
    t = np.concatenate([np.linspace(-38.0, 9.0, 200_001), RNG.normal(0.0, 2.0, 50_000)])
    pdf, cdf = _map_normal(t)
    _, _, ref_pdf, ref_cdf = _libm_reference(t)
    # The libm-based reference rounds t*t / 2 and -t/sqrt(2) first: its own relative error
    # grows like t^2 ulp, hence the allowance.
    allowance = 4.0 + 2.0 * t * t
    ok = ref_pdf >= 1e-300
    assert np.all(_rel_err_eps(pdf[ok], ref_pdf[ok]) <= allowance[ok])
    ok = ref_cdf >= 1e-300
    assert np.all(_rel_err_eps(cdf[ok], ref_cdf[ok]) <= allowance[ok])
    specials = np.array([-math.inf, math.inf, 0.0, 40.0, -40.0])
    pdf, cdf = _map_normal(specials)
    assert pdf.tolist() == [0.0, 0.0, 0.3989422804014327, 0.0, 0.0]
    assert cdf.tolist() == [0.0, 1.0, 0.5, 1.0, 0.0]
    pdf, cdf = _map_normal(np.array([math.nan]))
    assert np.isnan(pdf[0]) and np.isnan(cdf[0])


def test_fma_is_exactly_rounded():
    a = RNG.normal(size=2000) * 10.0 ** RNG.integers(-20, 20, 2000)
    b = RNG.normal(size=2000)
    c = -a * b * (1 + RNG.normal(size=2000) * 1e-10)  # cancellation: only an FMA gets it
    got = _map_fma(a, b, c)
    for ai, bi, ci, gi in zip(a, b, c, got, strict=True):
        exact = Fraction(ai) * Fraction(bi) + Fraction(ci)
        assert gi == float(exact)


def test_coefficients_reproduce():
    pytest.importorskip("mpmath")
    fitted = vecmath.fit_coefficients()
    assert fitted["erfcx_centre"] == vecmath._ERFCX_CENTRE
    np.testing.assert_allclose(fitted["exp_q"], vecmath._EXP_Q, rtol=1e-15, atol=0)
    np.testing.assert_allclose(fitted["erfcx_g"], vecmath._ERFCX_G, rtol=1e-13, atol=1e-17)
    assert max(fitted["errors"]) < 2e-17


# --- vectorisation ---------------------------------------------------------------------------
PACKED = re.compile(r"^\s*v\w+pd\s.*%[yz]mm", re.MULTILINE)


def packed_and_calls(dispatcher) -> tuple[int, list[str]]:
    (asm,) = dispatcher.inspect_asm().values()
    calls = re.findall(r"call\w*\s+(\S+)", asm)
    return len(PACKED.findall(asm)), calls


@pytest.mark.skipif(not host_has_avx2(), reason="the check looks for AVX2/AVX-512 code")
def test_loops_are_vectorised_and_call_no_libm():
    """A loop over exp / erfc compiles to packed ymm/zmm arithmetic without calls.

    Compiled here without the cache (cached code cannot be inspected).
    """

    @njit(error_model="numpy")
    def loop(x, out):
        for i in range(x.size):
            out[i] = vecmath.erfc(x[i]) + vecmath.exp(x[i])

    x = np.linspace(-3.0, 3.0, 64)
    loop(x, np.empty_like(x))
    packed, calls = packed_and_calls(loop)
    assert packed >= 40, packed
    assert not [c for c in calls if "exp" in c or "erf" in c], calls

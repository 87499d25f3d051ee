"""The vectorised LeakyReLU layer messages against the scalar functions and the golden table.

- golden table (``../shared/golden/leaky_relu_messages.npz``): every case within its
  ``*_rtol`` (cases with ``*_noise > 1e-6`` are informational only, golden README §4-5),
  branch codes equal where the table does not mark them fragile;
- random moderate and extreme inputs against the scalar functions: same branch codes
  except where the decision sits on a rounding-level margin, agreement to 1e-13 where the
  float64 evaluation is well-conditioned, and never much less accurate than the scalar
  code against a 60-digit evaluation (mpmath);
- special inputs (NaN, inf, zero or negative precisions, extreme ``alpha``): the scalar
  results bit for bit; no NaN where the scalar code has none;
- the loops compile to packed AVX2/AVX-512 code.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from ba2c.fg.factors.leaky_relu import (
    FWD_FALLBACK_NORMALISER,
    FWD_FLAT_BACKWARD,
    FWD_TILTED,
    MIN_NORMALISER,
    backward_message,
    forward_message,
    layer,
    truncated_block,
)
from ba2c.fg.gaussian import MIN_PRECISION, floor_precision
from tests.conftest import host_has_avx2

ALPHA = 0.1
INFORMATIONAL_NOISE = 1e-6
GOLDEN_DIR = Path(
    os.environ.get("BA2C_GOLDEN_DIR", Path(__file__).resolve().parents[3] / "shared" / "golden")
)
GOLDEN_TABLE = GOLDEN_DIR / "leaky_relu_messages.npz"


# --- helpers ---------------------------------------------------------------------------------
def pair_err(tau, rho, tau0, rho0) -> np.ndarray:
    """Golden README §5 error, elementwise; a flat golden pair (rho0 == 0) must match exactly."""
    tau, rho, tau0, rho0 = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, float)) for v in (tau, rho, tau0, rho0))
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.maximum(
            np.abs(tau - tau0) / (np.abs(tau0) + np.sqrt(rho0)), np.abs(rho - rho0) / rho0
        )
    flat = rho0 == 0.0
    err[flat] = np.where((tau[flat] == tau0[flat]) & (rho[flat] == rho0[flat]), 0.0, np.inf)
    return err


@njit(error_model="numpy")
def scalar_messages(f_tau, f_rho, g_tau, g_rho, alpha, backward):
    """The scalar functions over arrays: (tau, rho, code) per unit."""
    n = f_tau.size
    tau = np.empty(n)
    rho = np.empty(n)
    code = np.empty(n, np.int64)
    for i in range(n):
        if backward:
            tau[i], rho[i], code[i] = backward_message(
                f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha
            )
        else:
            tau[i], rho[i], code[i] = forward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha)
    return tau, rho, code


@njit(error_model="numpy")
def scalar_internals(f_tau, f_rho, g_tau, g_rho, alpha, backward):
    """The scalar code's normaliser ``m0``, matched precision and ``var / E[x^2]`` (how
    much the variance cancelled), to tell rounding-level branch decisions."""
    n = f_tau.size
    out = np.empty((n, 3))
    for i in range(n):
        tf, rf, tg, rg = f_tau[i], f_rho[i], g_tau[i], g_rho[i]
        p0, p1, p2 = truncated_block(tf, rf, tg, rg)
        if backward:
            q0, q1, q2 = truncated_block(-tf, rf, -alpha * tg, alpha * alpha * rg)
            q0, q1, q2 = q0 / alpha, q1 / alpha, q2 / alpha
        else:
            q0, q1, q2 = truncated_block(-tg, rg, -tf / alpha, rf / (alpha * alpha))
        m0 = p0 + q0
        second = (p2 + q2) / m0
        mean = (p1 - q1) / m0
        var = second - mean * mean
        out[i, 0] = m0
        out[i, 1] = 1.0 / var
        out[i, 2] = var / second
    return out


def layer_messages(
    which: str, f_tau, f_rho, g_tau, g_rho, alpha=ALPHA, units: int = 64, dtype=np.float64
):
    """Run a layer function over the arrays in layers of ``units`` (units of type
    ``dtype``); returns (tau, rho, branch_counts, floored), tau and rho as float64."""
    fn = {
        "fwd": layer.forward_messages,
        "bwd": layer.backward_messages,
        "bwd_floored": layer.backward_messages_floored,
    }[which]
    n = len(f_tau)
    tau = np.empty(n)
    rho = np.empty(n)
    counts = np.zeros(5, np.int64)
    floored = 0
    for s in range(0, max(n, 1), units):
        sl = slice(s, min(n, s + units))
        args = [np.ascontiguousarray(a[sl], dtype=dtype) for a in (f_tau, f_rho, g_tau, g_rho)]
        t = np.empty(len(args[0]), dtype)
        r = np.empty(len(args[0]), dtype)
        result = fn(
            layer.Units(*args[:2]), layer.Units(*args[2:]), alpha, layer.Units(t, r), counts
        )
        floored += result or 0
        tau[sl] = t
        rho[sl] = r
    return tau, rho, counts, floored


def unit_codes(which: str, f_tau, f_rho, g_tau, g_rho, alpha=ALPHA) -> np.ndarray:
    """Branch code of each unit, from one-unit layer calls."""
    codes = np.empty(len(f_tau), np.int64)
    for i in range(len(f_tau)):
        counts = layer_messages(
            which, f_tau[i : i + 1], f_rho[i : i + 1], g_tau[i : i + 1], g_rho[i : i + 1], alpha
        )[2]
        assert counts.sum() == 1
        codes[i] = int(np.argmax(counts))
    return codes


def rounding_fragile(which: str, f_tau, f_rho, g_tau, g_rho, alpha=ALPHA) -> np.ndarray:
    """Units whose branch is decided by rounding: a tested quantity within 1e-9 (relative)
    of its threshold, a variance that cancelled to below 1e-12 of E[x^2], or normalisers
    below 1e-290 (they underflow and are computed from subnormal numbers)."""
    backward = which != "fwd"
    internals = scalar_internals(f_tau, f_rho, g_tau, g_rho, alpha, backward)
    m0, rho_matched, var_share = internals.T
    threshold = f_rho + MIN_PRECISION if backward else f_rho + g_rho
    with np.errstate(invalid="ignore", divide="ignore"):
        near = np.abs(rho_matched - threshold) <= 1e-9 * threshold
        if not backward:
            near |= np.abs(m0 - MIN_NORMALISER) <= 1e-9 * MIN_NORMALISER
        cancelled = np.abs(var_share) <= 1e-12
    return near | cancelled | ~(m0 >= 1e-290)


def output_conditioning(
    which: str, tau, rho, f_tau, f_rho, g_tau, g_rho, alpha=ALPHA
) -> np.ndarray:
    """Rough condition number of a message: cancellation of the variance
    (``1 + mean^2 rho``, from the scalar output) times that of the division by ``f`` (or
    ``g``) times that of the truncated moments ``s phi(t) + mean Phi(t)`` of a block deep
    in its tail (``1 + t^4`` for the most negative ``t`` of the two blocks)."""
    base_tau, base_rho = (g_tau, g_rho) if which == "fwd" else (f_tau, f_rho)
    tau_m = tau + base_tau
    rho_m = rho + base_rho
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        variance = 1.0 + tau_m**2 / np.abs(rho_m)
        division = np.maximum(
            np.abs(rho_m / rho), (np.abs(tau_m) + np.abs(base_tau)) / (np.abs(tau) + np.sqrt(rho))
        )
        t1 = (f_tau + g_tau) / np.sqrt(f_rho + g_rho)
        if which == "fwd":
            t2 = -(g_tau + f_tau / alpha) / np.sqrt(g_rho + f_rho / alpha**2)
        else:
            t2 = -(f_tau + alpha * g_tau) / np.sqrt(f_rho + alpha**2 * g_rho)
        tail = 1.0 + np.minimum(np.minimum(t1, t2), 0.0) ** 4
    return np.nan_to_num(variance * division * tail, nan=np.inf)


def moderate_inputs(rng, n):
    """Messages like the ones training produces (golden ``network_*`` cases)."""
    return (
        rng.normal(0.0, 1.5, n),
        np.exp(rng.uniform(np.log(0.1), np.log(3.0), n)),
        rng.normal(0.0, 1.0, n),
        np.exp(rng.uniform(np.log(0.05), np.log(3.0), n)),
    )


def extreme_inputs(rng, n):
    """Precisions 1e-8 ... 1e8 and means up to hundreds of standard deviations."""
    f_rho = 10.0 ** rng.uniform(-8, 8, n)
    g_rho = 10.0 ** rng.uniform(-8, 8, n)
    f_tau = rng.normal(0, 3, n) * np.sqrt(f_rho) * 10.0 ** rng.uniform(-1, 2, n)
    g_tau = rng.normal(0, 3, n) * np.sqrt(g_rho) * 10.0 ** rng.uniform(-1, 2, n)
    return f_tau, f_rho, g_tau, g_rho


# --- golden table ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def golden():
    if not GOLDEN_TABLE.is_file():
        pytest.skip(f"golden LeakyReLU table not found at {GOLDEN_TABLE} (set BA2C_GOLDEN_DIR)")
    with np.load(GOLDEN_TABLE, allow_pickle=False) as z:
        return {key: z[key] for key in z.files}


def golden_inputs(table, index=slice(None)):
    return tuple(table[k][index] for k in ("in_fwd_tau", "in_fwd_rho", "in_bwd_tau", "in_bwd_rho"))


@pytest.mark.parametrize("units", [1, 64])
@pytest.mark.parametrize(
    ("function", "which"), [("fwd", "fwd"), ("bwd_raw", "bwd"), ("bwd", "bwd_floored")]
)
def test_golden_within_case_tolerance(golden, function, which, units):
    """Each case alone (units=1), and the table in layers of 64 units. A layer holding a
    unit outside the safe domain (e.g. a flat g in the backward message) is computed by the
    scalar functions, so the per-case run is the one that tests the vector code on every
    case it can take; the table also has layers that are all vectorised."""
    alpha = float(golden["leak"])
    tau, rho, _, _ = layer_messages(which, *golden_inputs(golden), alpha=alpha, units=units)
    err = pair_err(tau, rho, golden[f"{function}_tau"], golden[f"{function}_rho"])
    checked = golden[f"{function}_noise"] <= INFORMATIONAL_NOISE
    bad = np.flatnonzero(checked & ~(err <= golden[f"{function}_rtol"]))
    assert not bad.size, [(int(i), str(golden["case_label"][i]), err[i]) for i in bad]
    assert checked.sum() >= 180


def test_golden_branch_codes(golden):
    alpha = float(golden["leak"])
    inputs = golden_inputs(golden)
    fwd = unit_codes("fwd", *inputs, alpha=alpha)
    # A flat g takes the prediction formula directly; the reference got the same result
    # through its vanishing normaliser (code 1).
    fwd = np.where(fwd == FWD_FLAT_BACKWARD, FWD_FALLBACK_NORMALISER, fwd)
    bwd = unit_codes("bwd", *inputs, alpha=alpha)
    for name, codes in (("fwd", fwd), ("bwd", bwd)):
        solid = golden[f"{name}_branch_fragile"] == 0
        wrong = np.flatnonzero(solid & (codes != golden[f"{name}_branch"]))
        assert not wrong.size, [(name, int(i), str(golden["case_label"][i])) for i in wrong]
    assert set(fwd) >= {0, 1, 3} and set(bwd) == {0, 1, 2, 3}


def test_golden_floored_flags(golden):
    alpha = float(golden["leak"])
    inputs = golden_inputs(golden)
    _, raw_rho, _, _ = layer_messages("bwd", *inputs, alpha=alpha, units=1)
    solid = golden["bwd_raw_noise"] <= INFORMATIONAL_NOISE
    floored = raw_rho < MIN_PRECISION
    assert np.array_equal(floored[solid], golden["bwd_floored"][solid] == 1)
    total = layer_messages("bwd_floored", *inputs, alpha=alpha, units=1)[3]
    assert total == floored.sum()


# --- against the scalar functions ------------------------------------------------------------
@pytest.mark.parametrize("which", ["fwd", "bwd"])
@pytest.mark.parametrize("kind", ["moderate", "extreme"])
def test_random_inputs_match_scalar(which, kind):
    rng = np.random.default_rng(12 if kind == "moderate" else 13)
    n = 6400
    inputs = (moderate_inputs if kind == "moderate" else extreme_inputs)(rng, n)
    backward = which == "bwd"
    tau0, rho0, code0 = scalar_messages(*inputs, ALPHA, backward)
    tau, rho, counts, _ = layer_messages(which, *inputs)
    # No NaN where the scalar code has none.
    assert not np.any((np.isnan(tau) | np.isnan(rho)) & ~(np.isnan(tau0) | np.isnan(rho0)))
    # Branch codes: the counts match, up to units decided by rounding, and each of those
    # units is one whose decision sits on a rounding-level margin.
    fragile = rounding_fragile(which, *inputs)
    sample = np.flatnonzero(fragile)[:200]
    sample = np.concatenate([sample, np.arange(0, n, 97)])
    codes = unit_codes(which, *(a[sample] for a in inputs))
    assert np.all((codes == code0[sample]) | fragile[sample])
    difference = np.abs(counts[:5] - np.bincount(code0, minlength=5)).sum()
    assert difference <= 2 * fragile.sum()
    if kind == "moderate":
        assert fragile.mean() < 0.01
    # Values, where the branch is not fragile.
    same = ~fragile
    err = pair_err(tau[same], rho[same], tau0[same], rho0[same])
    cond = output_conditioning(which, tau0[same], rho0[same], *(a[same] for a in inputs))
    well = cond <= 10.0
    assert well.sum() > 0.1 * same.sum()
    # Well-conditioned by this estimate: agreement to 1e-13. Extreme backward messages
    # keep a few percent beyond it (up to ~1e-12): cancellations the estimate misses, in
    # the scalar code as much as in the layer (see the mpmath test).
    if kind == "moderate" or not backward:
        assert np.all(err[well] <= 1e-13)
    else:
        assert np.mean(err[well] <= 1e-13) >= 0.95
        assert np.all(err[well] <= 1e-11)
    assert np.all(err <= (1e-13 if kind == "moderate" else 1e-11) * np.maximum(cond, 1.0))
    assert np.median(err) <= (1e-14 if kind == "moderate" else 1e-13)


def test_flat_results_are_exact():
    """Where the scalar backward message is flat (codes 2 and 3) the layer's is exactly
    (0, 0), unless the decision is rounding-level."""
    rng = np.random.default_rng(14)
    inputs = extreme_inputs(rng, 6400)
    _, _, code0 = scalar_messages(*inputs, ALPHA, True)
    tau, rho, _, _ = layer_messages("bwd", *inputs)
    fragile = rounding_fragile("bwd", *inputs)
    flat0 = (code0 >= 2) & ~fragile
    assert flat0.sum() > 20
    assert np.all(tau[flat0] == 0.0) and np.all(rho[flat0] == 0.0)


@pytest.mark.parametrize("which", ["fwd", "bwd"])
@pytest.mark.parametrize("kind", ["moderate", "extreme"])
def test_accuracy_against_60_digit_evaluation(which, kind):
    """The layer is about as accurate as the scalar code. Where the problem is
    well-conditioned (the output-based estimate is at most 10 and the scalar result agrees
    with a 60-digit evaluation of the same formulas to 1e-14) the layer agrees with the
    scalar result to 1e-13; everywhere, its error is within 10 times the scalar error plus
    what the conditioning allows (on ill-conditioned units the scalar code can be lucky)."""
    mp = pytest.importorskip("mpmath")
    rng = np.random.default_rng(15)
    inputs = (moderate_inputs if kind == "moderate" else extreme_inputs)(rng, 256)
    backward = which == "bwd"
    tau0, rho0, code0 = scalar_messages(*inputs, ALPHA, backward)
    tau, rho, _, _ = layer_messages(which, *inputs)
    keep = ~rounding_fragile(which, *inputs)
    if not backward:
        keep &= code0 == FWD_TILTED
    truth = np.array(
        [_exact_message(mp, backward, *(float(a[i]) for a in inputs)) for i in np.flatnonzero(keep)]
    )
    err_scalar = pair_err(tau0[keep], rho0[keep], truth[:, 0], truth[:, 1])
    err_layer = pair_err(tau[keep], rho[keep], truth[:, 0], truth[:, 1])
    err_between = pair_err(tau[keep], rho[keep], tau0[keep], rho0[keep])
    cond = output_conditioning(which, tau0[keep], rho0[keep], *(a[keep] for a in inputs))
    accurate = (err_scalar <= 1e-14) & (cond <= 10.0)
    assert accurate.sum() >= 0.1 * keep.sum()
    assert np.all(err_between[accurate] <= 1e-13)
    assert np.all(err_layer <= 10 * err_scalar + 1e-14 * cond + 1e-13)
    assert np.median(err_layer) <= 2 * np.median(err_scalar) + 1e-15


#: Float32 layers against the 60-digit evaluation of their own (float32-rounded) inputs:
#: the error allowed per unit of the conditioning estimate, in units of float32's epsilon
#: (2^-23), and the error allowed where the problem is well-conditioned.
FLOAT32_EPS = float(np.finfo(np.float32).eps)
FLOAT32_ERROR_PER_CONDITION = 64 * FLOAT32_EPS
FLOAT32_WELL_CONDITIONED_ERROR = 1e-5


@pytest.mark.parametrize("which", ["fwd", "bwd"])
@pytest.mark.parametrize("kind", ["moderate", "extreme"])
def test_float32_accuracy_against_60_digit_evaluation(which, kind):
    """float32 units (``precision='float32'``): the layer computes in float32 where float32
    resolves the message and recomputes in float64 where it does not (docs/algorithm.md
    §5.12). Against a 60-digit evaluation of the float32-rounded inputs: within
    1e-5 where the problem is well-conditioned (conditioning estimate at most 10), within
    64 float32 epsilons times the estimate everywhere, and a median error of a few
    epsilons: float32's own rounding, not a formula's cancellation."""
    mp = pytest.importorskip("mpmath")
    rng = np.random.default_rng(16)
    inputs = (moderate_inputs if kind == "moderate" else extreme_inputs)(rng, 256)
    inputs = tuple(a.astype(np.float32).astype(np.float64) for a in inputs)
    backward = which == "bwd"
    tau0, rho0, code0 = scalar_messages(*inputs, ALPHA, backward)
    tau, rho, _, _ = layer_messages(which, *inputs, dtype=np.float32)
    assert not np.any(np.isnan(tau) | np.isnan(rho))
    keep = ~rounding_fragile(which, *inputs)
    if backward:
        # beyond float64's underflow the scalar code is flat; float32 matches it exactly
        flat = keep & (code0 >= 2)
        assert np.all((tau[flat] == 0.0) & (rho[flat] == 0.0))
        keep &= code0 < 2
    else:
        keep &= code0 == FWD_TILTED
    truth = np.array(
        [_exact_message(mp, backward, *(float(a[i]) for a in inputs)) for i in np.flatnonzero(keep)]
    )
    err = pair_err(tau[keep], rho[keep], truth[:, 0], truth[:, 1])
    cond = output_conditioning(which, tau0[keep], rho0[keep], *(a[keep] for a in inputs))
    well = cond <= 10.0
    assert well.sum() >= 0.1 * keep.sum()
    assert np.all(err[well] <= FLOAT32_WELL_CONDITIONED_ERROR), np.max(err[well])
    worst = np.max(err / np.maximum(cond, 1.0))
    assert worst <= FLOAT32_ERROR_PER_CONDITION, worst / FLOAT32_EPS
    assert np.median(err) <= 8 * FLOAT32_EPS


def _exact_message(mp, backward, tf, rf, tg, rg):
    """The scalar code's formulas (no fallbacks) in 60-digit arithmetic."""
    with mp.workdps(60):
        tf, rf, tg, rg, a = (mp.mpf(v) for v in (tf, rf, tg, rg, ALPHA))

        def block(t1, r1, t2, r2):
            v1, v2 = 1 / r1, 1 / r2
            w = v1 + v2
            n = mp.exp(-((t1 * v1 - t2 * v2) ** 2) / (2 * w)) / mp.sqrt(2 * mp.pi * w)
            var = 1 / (r1 + r2)
            mean = (t1 + t2) * var
            s = mp.sqrt(var)
            pdf = mp.npdf(mean / s)
            cdf = mp.ncdf(mean / s)
            return n * cdf, n * (s * pdf + mean * cdf), n * (s * mean * pdf + (var + mean**2) * cdf)

        p = block(tf, rf, tg, rg)
        if backward:
            q = [v / a for v in block(-tf, rf, -a * tg, a * a * rg)]
        else:
            q = block(-tg, rg, -tf / a, rf / (a * a))
        m0, m1, m2 = p[0] + q[0], p[1] - q[1], p[2] + q[2]
        mean = m1 / m0
        rho = 1 / (m2 / m0 - mean**2)
        if backward:
            rho = max(rho, rf + mp.mpf(MIN_PRECISION))
            return float(mean * rho - tf), float(rho - rf)
        return float(mean * rho - tg), float(rho - rg)


# --- layer mechanics -------------------------------------------------------------------------
@pytest.mark.parametrize("n", [0, 1, 3, 5, 63, 64, 65, 257])
def test_any_layer_size(n):
    rng = np.random.default_rng(n)
    inputs = moderate_inputs(rng, n)
    for which, backward in (("fwd", False), ("bwd", True)):
        tau0, rho0, _ = scalar_messages(*inputs, ALPHA, backward)
        tau, rho, counts, _ = layer_messages(which, *inputs, units=max(n, 1))
        assert counts.sum() == n
        assert np.all(pair_err(tau, rho, tau0, rho0) <= 1e-9)


def test_mixed_and_all_flat_forward():
    rng = np.random.default_rng(16)
    f_tau, f_rho, g_tau, g_rho = moderate_inputs(rng, 200)
    g_rho[::3] = 0.0
    g_tau[::6] = np.nan  # ignored where g is flat, as in the scalar code
    for gr in (g_rho, np.zeros_like(g_rho)):
        tau0, rho0, code0 = scalar_messages(f_tau, f_rho, g_tau, gr, ALPHA, False)
        tau, rho, counts, _ = layer_messages("fwd", f_tau, f_rho, g_tau, gr, units=200)
        assert np.array_equal(counts, np.bincount(code0, minlength=5))
        assert np.all(pair_err(tau, rho, tau0, rho0) <= 1e-12)
    assert counts[FWD_FLAT_BACKWARD] == 200


def test_many_units_use_chunked_counters():
    """More units than one 16-bit counter field holds."""
    rng = np.random.default_rng(17)
    inputs = moderate_inputs(rng, 70_000)
    for which, backward in (("fwd", False), ("bwd", True)):
        tau0, rho0, code0 = scalar_messages(*inputs, ALPHA, backward)
        tau, rho, counts, _ = layer_messages(which, *inputs, units=70_000)
        fragile = rounding_fragile(which, *inputs)
        assert counts.sum() == 70_000
        assert np.abs(counts - np.bincount(code0, minlength=5)).sum() <= 2 * fragile.sum()
        assert np.median(pair_err(tau, rho, tau0, rho0)) <= 1e-14


def test_counts_accumulate():
    rng = np.random.default_rng(18)
    f_tau, f_rho, g_tau, g_rho = (np.ascontiguousarray(a) for a in moderate_inputs(rng, 64))
    below, above = layer.Units(f_tau, f_rho), layer.Units(g_tau, g_rho)
    out = layer.Units(np.empty(64), np.empty(64))
    counts = np.zeros(5, np.int64)
    layer.forward_messages(below, above, ALPHA, out, counts)
    once = counts.copy()
    layer.forward_messages(below, above, ALPHA, out, counts)
    assert np.array_equal(counts, 2 * once) and once.sum() == 64
    counts = np.zeros(4, np.int64)
    layer.backward_messages(below, above, ALPHA, out, counts)
    assert counts.sum() == 64


@pytest.mark.parametrize("n", [1000, 999, 7])
def test_floored_variant_is_the_floor_of_the_raw_message(n):
    """Bitwise, for even and odd layer sizes (the vector pass takes units in pairs, one
    from each half, and the last unit of an odd layer alone)."""
    rng = np.random.default_rng(19)
    inputs = [a[:n] for a in extreme_inputs(rng, 1000)]
    raw_tau, raw_rho, raw_counts, _ = layer_messages("bwd", *inputs, units=n)
    tau, rho, counts, floored = layer_messages("bwd_floored", *inputs, units=n)
    assert np.array_equal(counts, raw_counts)
    assert floored == np.sum(raw_rho < MIN_PRECISION)
    assert floored > 0 or n < 100  # the large layers do take the floor
    expected = np.array(
        [floor_precision(t, r, MIN_PRECISION) for t, r in zip(raw_tau, raw_rho, strict=True)]
    )
    assert np.array_equal(tau, expected[:, 0]) and np.array_equal(rho, expected[:, 1])
    assert np.all(rho >= MIN_PRECISION)


SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e-320, 1e300, -1e300, 1e-40, 1e40]


@pytest.mark.parametrize("which", ["fwd", "bwd", "bwd_floored"])
def test_special_inputs_give_the_scalar_results_exactly(which):
    """A layer with any unit outside the safe domain is computed by the scalar functions."""
    rng = np.random.default_rng(20)
    n = 4 * len(SPECIAL)
    f_tau, f_rho, g_tau, g_rho = (np.array(a) for a in moderate_inputs(rng, n))
    for k, value in enumerate(SPECIAL):
        for j, arr in enumerate((f_tau, f_rho, g_tau, g_rho)):
            arr[4 * k + j] = value
    backward = which != "fwd"
    tau0, rho0, code0 = scalar_messages(f_tau, f_rho, g_tau, g_rho, ALPHA, backward)
    if which == "bwd_floored":
        pairs = [floor_precision(t, r, MIN_PRECISION) for t, r in zip(tau0, rho0, strict=True)]
        tau0, rho0 = np.array(pairs).T
    tau, rho, counts, _ = layer_messages(which, f_tau, f_rho, g_tau, g_rho, units=n)
    np.testing.assert_array_equal(tau, tau0)
    np.testing.assert_array_equal(rho, rho0)
    assert np.array_equal(counts, np.bincount(code0, minlength=5))


@pytest.mark.parametrize("alpha", [0.0, -0.1, math.nan, 1e-9, 1e9])
def test_unusual_alpha_gives_the_scalar_results_exactly(alpha):
    rng = np.random.default_rng(21)
    inputs = moderate_inputs(rng, 64)
    with np.errstate(all="ignore"):
        for which, backward in (("fwd", False), ("bwd", True)):
            tau0, rho0, code0 = scalar_messages(*inputs, alpha, backward)
            tau, rho, counts, _ = layer_messages(which, *inputs, alpha=alpha)
            np.testing.assert_array_equal(tau, tau0)
            np.testing.assert_array_equal(rho, rho0)
            assert np.array_equal(counts, np.bincount(code0, minlength=5))


def test_check_layer_arguments():
    a = layer.Units(np.zeros(4), np.zeros(4))
    short = layer.Units(np.zeros(4), np.zeros(3))
    layer.check_layer_arguments(a, a, a, np.zeros(5, np.int64), backward=False)
    with pytest.raises(ValueError, match="above.rho has 3 units"):
        layer.check_layer_arguments(a, short, a, np.zeros(5, np.int64), False)
    with pytest.raises(ValueError, match="branch_counts"):
        layer.check_layer_arguments(a, a, a, np.zeros(4, np.int64), backward=False)


# --- vectorisation ---------------------------------------------------------------------------
PACKED = re.compile(r"^\s*v\w+pd\s.*%[yz]mm", re.MULTILINE)


@pytest.mark.slow
@pytest.mark.skipif(not host_has_avx2(), reason="the check looks for AVX2/AVX-512 code")
@pytest.mark.parametrize("name", ["forward_messages", "backward_messages_floored"])
def test_main_loops_are_vectorised(name):
    """Recompiled here without the cache (cached code cannot be inspected): the loop over
    units is packed ymm/zmm arithmetic without calls (only the scalar fallback path, for
    inputs outside the safe domain, calls the scalar functions). The raw backward loop is
    the floored one without the floor."""
    options = {k: v for k, v in layer.JIT_LAYER.items() if k != "cache"}
    fn = njit(**options)(getattr(layer, name).py_func)
    rng = np.random.default_rng(22)
    f_tau, f_rho, g_tau, g_rho = (np.ascontiguousarray(a) for a in moderate_inputs(rng, 64))
    out = layer.Units(np.empty(64), np.empty(64))
    fn(layer.Units(f_tau, f_rho), layer.Units(g_tau, g_rho), ALPHA, out, np.zeros(5, np.int64))
    (asm,) = fn.inspect_asm().values()
    # The loop body over units is one basic block: the largest one, all packed, no calls.
    blocks = re.split(r"\n(?=\.?\w+:)", asm)
    body = max(blocks, key=lambda block: len(PACKED.findall(block)))
    assert len(PACKED.findall(body)) >= 240
    assert "call" not in body

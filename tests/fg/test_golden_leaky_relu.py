"""LeakyReLU messages against the golden table, case by case within ``*_rtol``
(golden README §4-5). Cases whose rounding noise exceeds 1e-6 are informational only."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg.factors.leaky_relu import (
    FWD_FALLBACK_NORMALISER,
    FWD_FLAT_BACKWARD,
    backward_message,
    forward_message,
    predict_message,
)
from ba2c.fg.gaussian import MIN_PRECISION, floor_precision

INFORMATIONAL_NOISE = 1e-6


def pair_err(tau, rho, tau0, rho0) -> float:
    """Golden README §5 error; a flat golden pair (rho0 == 0) must match exactly."""
    if rho0 == 0.0:
        return 0.0 if (tau == tau0 and rho == rho0) else np.inf
    return max(abs(tau - tau0) / (abs(tau0) + np.sqrt(rho0)), abs(rho - rho0) / rho0)


@pytest.fixture(scope="module")
def table(golden_dir):
    with np.load(golden_dir / "leaky_relu_messages.npz", allow_pickle=False) as z:
        return {key: z[key] for key in z.files}


def computed(table, i):
    alpha = float(table["leak"])
    args = (
        table["in_fwd_tau"][i],
        table["in_fwd_rho"][i],
        table["in_bwd_tau"][i],
        table["in_bwd_rho"][i],
    )
    pred = predict_message(args[0], args[1], alpha)
    fwd = forward_message(*args, alpha)
    bwd_raw = backward_message(*args, alpha)
    bwd = floor_precision(bwd_raw[0], bwd_raw[1], MIN_PRECISION)
    return {"pred": pred, "fwd": fwd, "bwd_raw": bwd_raw, "bwd": bwd}


@pytest.mark.parametrize("function", ["pred", "fwd", "bwd_raw", "bwd"])
def test_messages_within_case_tolerance(table, function):
    checked = 0
    failures = []
    for i in range(len(table["case_label"])):
        noise_key = f"{function}_noise"
        if table[noise_key][i] > INFORMATIONAL_NOISE:
            continue
        out = computed(table, i)[function]
        err = pair_err(out[0], out[1], table[f"{function}_tau"][i], table[f"{function}_rho"][i])
        if not err <= table[f"{function}_rtol"][i]:
            failures.append((i, str(table["case_label"][i]), err, table[f"{function}_rtol"][i]))
        checked += 1
    assert not failures, failures
    assert checked >= 180


def test_branch_codes(table):
    """Same path as the reference wherever the branch is not rounding-fragile. A flat
    backward input takes the prediction formula directly; the reference reaches the same
    result through its vanishing normaliser (code 1)."""
    for i in range(len(table["case_label"])):
        out = computed(table, i)
        fwd_branch = out["fwd"][2]
        if fwd_branch == FWD_FLAT_BACKWARD:
            fwd_branch = FWD_FALLBACK_NORMALISER
        if not table["fwd_branch_fragile"][i]:
            assert fwd_branch == table["fwd_branch"][i], (i, table["case_label"][i])
        if not table["bwd_branch_fragile"][i]:
            assert out["bwd_raw"][2] == table["bwd_branch"][i], (i, table["case_label"][i])


def test_every_branch_is_exercised(table):
    codes_fwd = {computed(table, i)["fwd"][2] for i in range(len(table["case_label"]))}
    codes_bwd = {computed(table, i)["bwd_raw"][2] for i in range(len(table["case_label"]))}
    assert {0, 1, 3, FWD_FLAT_BACKWARD} <= codes_fwd
    assert {0, 1, 2, 3} <= codes_bwd

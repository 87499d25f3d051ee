"""Sequential EP against the golden network files (golden README §5: err <= 1e-9).

For every batch: the posterior marginal, the batch message, the marginal after every pass,
the batch's prior and the prediction right after the batch; finally the prediction.
"""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg import FactorGraphNet, LeakyReLU, Linear, Regression

NETWORK_FILES = ["fg_tiny_d3_h8_k1", "fg_small_d17_h16_k2", "fg_edge_d2_h4_k1"]
TOLERANCE = 1e-9


def natural_err(tau, rho, tau0, rho0) -> float:
    """Golden README §5 error of (tau, rho) against (tau0, rho0) (rho0 > 0 here)."""
    return float(
        max(
            np.max(np.abs(tau - tau0) / (np.abs(tau0) + np.sqrt(rho0))),
            np.max(np.abs(rho - rho0) / rho0),
        )
    )


def moment_err(mean, std, mean0, std0) -> float:
    return float(
        max(
            np.max(np.abs(mean - mean0) / (np.abs(mean0) + std0)), np.max(np.abs(std - std0) / std0)
        )
    )


def build_net(z) -> FactorGraphNet:
    leak = float(z["leak"])
    net = FactorGraphNet(
        int(z["d"]),
        [
            Linear(int(z["H"])),
            LeakyReLU(leak),
            Linear(int(z["H"])),
            LeakyReLU(leak),
            Linear(int(z["k"])),
            Regression(float(z["beta"])),
        ],
    )
    net.set_prior(
        [
            {
                "W_mean": z[f"prior_W{l}_mean"],
                "W_var": z[f"prior_W{l}_var"],
                "b_mean": z[f"prior_b{l}_mean"],
                "b_var": z[f"prior_b{l}_var"],
            }
            for l in range(3)
        ]
    )
    return net


def split(net: FactorGraphNet, tau: np.ndarray, rho: np.ndarray):
    """{(P, l): (tau, rho)} for P in W/b and l a layer index, from flat vectors."""
    parts = net.unflatten(np.stack([tau, rho], axis=0))
    return {
        (name, l): (part[name][0], part[name][1])
        for l, part in enumerate(parts)
        for name in ("W", "b")
    }


@pytest.mark.parametrize("name", NETWORK_FILES)
def test_network_file(golden_dir, name):
    z = np.load(golden_dir / f"{name}.npz", allow_pickle=False)
    net = build_net(z)
    assert net.beta * net.beta == float(z["beta2"])
    errors: dict[str, float] = {}
    for b in range(int(z["num_batches"])):
        batch_prior = split(net, *net.posterior_natural())
        result = net.train_batch(
            z[f"batch{b}_X"],
            z[f"batch{b}_Y"],
            z[f"batch{b}_Ystd"],
            num_iterations=int(z["num_iterations"]),
            order=z[f"batch{b}_order"],
        )
        post = split(net, *net.posterior_natural())
        message = split(net, result.message_tau, result.message_rho)
        passes = split(net, result.pass_tau, result.pass_rho)
        for (P, l), (tau, rho) in post.items():
            key = f"batch{b}_{{}}_{P}{l}"
            errors[key.format("prior")] = natural_err(
                *batch_prior[(P, l)],
                z[key.format("prior") + "_tau"],
                z[key.format("prior") + "_rho"],
            )
            errors[key.format("post")] = natural_err(
                tau, rho, z[key.format("post") + "_tau"], z[key.format("post") + "_rho"]
            )
            errors[key.format("msg")] = natural_err(
                *message[(P, l)], z[key.format("msg") + "_tau"], z[key.format("msg") + "_rho"]
            )
            errors[key.format("iters")] = natural_err(
                *passes[(P, l)], z[key.format("iters") + "_tau"], z[key.format("iters") + "_rho"]
            )
        layer_post = net.posterior()
        for l in range(3):
            for P in ("W", "b"):
                mean, var = layer_post[l][f"{P}_mean"], layer_post[l][f"{P}_var"]
                errors[f"batch{b}_post_{P}{l}_moments"] = moment_err(
                    mean,
                    np.sqrt(var),
                    z[f"batch{b}_post_{P}{l}_mean"],
                    np.sqrt(z[f"batch{b}_post_{P}{l}_var"]),
                )
        mean, std = net.predict(z["test_X"])
        errors[f"batch{b}_pred"] = moment_err(
            mean, std, z[f"batch{b}_pred_mean"], z[f"batch{b}_pred_std"]
        )
    mean, std = net.predict(z["test_X"])
    errors["pred"] = moment_err(mean, std, z["pred_mean"], z["pred_std"])
    pred_rho = 1.0 / std**2
    errors["pred_natural"] = natural_err(mean * pred_rho, pred_rho, z["pred_tau"], z["pred_rho"])
    worst = max(errors, key=errors.get)
    assert errors[worst] <= TOLERANCE, f"{name}: {worst} err={errors[worst]:.3g}"
    assert len(errors) == int(z["num_batches"]) * (4 * 6 + 6 + 1) + 2


def test_message_trace_first_example_matches(golden_dir):
    """The tiny file's trace: the first example's marginals after pass 0 agree, i.e. the
    messages of the first visited example are those recorded (checked through the
    marginal it leaves behind when it is the only example)."""
    z = np.load(golden_dir / "fg_tiny_d3_h8_k1.npz", allow_pickle=False)
    net = build_net(z)
    i = int(z["trace_example"])
    # One pass over this single example reproduces the trace of pass 0, whose regression
    # message and final backward message into layer 0 we can check via the batch message.
    result = net.train_batch(
        z["batch0_X"][i : i + 1],
        z["batch0_Y"][i : i + 1],
        z["batch0_Ystd"][i : i + 1],
        num_iterations=1,
        order=[0],
    )
    x = z["batch0_X"][i]
    g_tau, g_rho = z["trace_it0_bwd_A0_to_input_tau"], z["trace_it0_bwd_A0_to_input_rho"]
    f_tau, f_rho = z["trace_it0_fwd_L0_out_tau"], z["trace_it0_fwd_L0_out_rho"]
    prior_var = z["prior_W0_var"]
    prior_mean = z["prior_W0_mean"]
    # First-layer backward (docs/algorithm.md §1.5) from the traced messages, for every weight.
    f_var = 1.0 / f_rho
    f_mean = f_tau * f_var
    d = 1.0 + g_rho * (f_var - x[:, None] ** 2 * prior_var)
    rho = x[:, None] ** 2 * g_rho / d
    tau = x[:, None] * (g_tau - g_rho * (f_mean - x[:, None] * prior_mean)) / d
    W0 = net.unflatten(np.stack([result.message_tau, result.message_rho]))[0]["W"]
    assert natural_err(W0[0], W0[1], tau, rho) <= TOLERANCE

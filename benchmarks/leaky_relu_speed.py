"""Speed of the LeakyReLU messages: the scalar functions one unit at a time against the
vectorised layer functions of :mod:`ba2c.fg.factors.leaky_relu.layer`.

Prints ns per message (median over ``--repeats`` samples after a JIT warm-up; each sample
times ``--calls`` layer calls of ``--units`` units inside a compiled loop, so Python's
call overhead is not counted) for

- forward, informative ``g`` (passes after the first over a batch);
- forward, flat ``g`` (the first pass: the prediction formula);
- backward, raw and floored at precision 1e-8 (what the training kernel sends).

Inputs resemble the messages a LeakyReLU receives in training (golden table,
``network_*`` cases): ``f`` with mean ~ N(0, 1.5^2) and precision log-uniform in
[0.1, 3], ``g`` with mean ~ N(0, 1) and precision log-uniform in [0.05, 3]. The scalar
loops count branch codes and apply the floor as ``ba2c.fg.kernels`` does. The machine is
shared (2 vCPUs ~ one core): expect noise of 10-30 %; medians are printed, minima too.

Run: ``python benchmarks/leaky_relu_speed.py [--units 64] [--repeats 200] [--calls 100]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from numba import njit

from ba2c.fg.factors.leaky_relu import (
    Units,
    backward_message,
    backward_messages,
    backward_messages_floored,
    forward_message,
    forward_messages,
)
from ba2c.fg.gaussian import MIN_PRECISION, floor_precision

ALPHA = 0.1


@njit(error_model="numpy", nogil=True)
def _scalar_forward(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, counts, calls):
    for _ in range(calls):
        for i in range(f_tau.size):
            tau, rho, code = forward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha)
            out_tau[i] = tau
            out_rho[i] = rho
            counts[code] += 1


@njit(error_model="numpy", nogil=True)
def _scalar_backward(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, counts, calls):
    for _ in range(calls):
        for i in range(f_tau.size):
            tau, rho, code = backward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha)
            out_tau[i] = tau
            out_rho[i] = rho
            counts[code] += 1


@njit(error_model="numpy", nogil=True)
def _scalar_backward_floored(f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, counts, calls):
    for _ in range(calls):
        for i in range(f_tau.size):
            tau, rho, code = backward_message(f_tau[i], f_rho[i], g_tau[i], g_rho[i], alpha)
            counts[code] += 1
            if rho < MIN_PRECISION:
                counts[4] += 1
            out_tau[i], out_rho[i] = floor_precision(tau, rho, MIN_PRECISION)


@njit(error_model="numpy", nogil=True)
def _repeat_layer(fn, f_tau, f_rho, g_tau, g_rho, alpha, out_tau, out_rho, counts, calls):
    below, above, out = Units(f_tau, f_rho), Units(g_tau, g_rho), Units(out_tau, out_rho)
    for _ in range(calls):
        fn(below, above, alpha, out, counts)


def realistic_inputs(units: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """``(f_tau, f_rho, g_tau, g_rho)`` as described in the module docstring."""
    rng = np.random.default_rng(seed)
    f_rho = np.exp(rng.uniform(np.log(0.1), np.log(3.0), units))
    g_rho = np.exp(rng.uniform(np.log(0.05), np.log(3.0), units))
    return (rng.normal(0.0, 1.5, units) * f_rho, f_rho, rng.normal(0.0, 1.0, units) * g_rho, g_rho)


def ns_per_message(run, units: int, calls: int, repeats: int) -> tuple[float, float]:
    """(median, min) over ``repeats`` samples of ``run(calls)``, in ns per message."""
    run(1)
    run(calls)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        run(calls)
        samples.append((time.perf_counter_ns() - start) / (calls * units))
    return statistics.median(samples), min(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--units", type=int, default=64, help="units per layer call")
    parser.add_argument("--repeats", type=int, default=200, help="timed samples per case")
    parser.add_argument("--calls", type=int, default=100, help="layer calls per sample")
    args = parser.parse_args()
    n = args.units
    f_tau, f_rho, g_tau, g_rho = realistic_inputs(n)
    flat_tau = np.zeros(n)
    flat_rho = np.zeros(n)
    out_tau = np.empty(n)
    out_rho = np.empty(n)
    counts = np.zeros(5, np.int64)

    def scalar(fn, gt, gr):
        return lambda c: fn(f_tau, f_rho, gt, gr, ALPHA, out_tau, out_rho, counts, c)

    def vector(fn, gt, gr):
        return lambda c: _repeat_layer(fn, f_tau, f_rho, gt, gr, ALPHA, out_tau, out_rho, counts, c)

    cases = [
        ("forward", scalar(_scalar_forward, g_tau, g_rho), vector(forward_messages, g_tau, g_rho)),
        (
            "forward, flat g",
            scalar(_scalar_forward, flat_tau, flat_rho),
            vector(forward_messages, flat_tau, flat_rho),
        ),
        (
            "backward (raw)",
            scalar(_scalar_backward, g_tau, g_rho),
            vector(backward_messages, g_tau, g_rho),
        ),
        (
            "backward, floored",
            scalar(_scalar_backward_floored, g_tau, g_rho),
            vector(backward_messages_floored, g_tau, g_rho),
        ),
    ]
    fallback = np.zeros(5, np.int64)
    forward_messages(
        Units(f_tau, f_rho), Units(g_tau, g_rho), ALPHA, Units(out_tau, out_rho), fallback
    )
    print(
        f"LeakyReLU messages, {n} units per layer, ns per message "
        f"(median / min of {args.repeats} samples of {args.calls} calls)"
    )
    print(f"forward branch counts of these inputs (codes 0..4): {fallback.tolist()}")
    print(f"{'message':<20} {'scalar':>16} {'layer':>16} {'speed-up':>9}")
    for name, run_scalar, run_vector in cases:
        s_med, s_min = ns_per_message(run_scalar, n, args.calls, args.repeats)
        v_med, v_min = ns_per_message(run_vector, n, args.calls, args.repeats)
        print(
            f"{name:<20} {s_med:8.1f} /{s_min:6.1f} {v_med:8.1f} /{v_min:6.1f} "
            f"{s_med / v_med:8.1f}x"
        )


if __name__ == "__main__":
    main()

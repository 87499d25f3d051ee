"""The compiled sequential-EP training kernel: one call per ``train_batch`` (spec §1,
"Training one batch"; DESIGN.md, speed).

Network layout is flat so any depth works in one compiled function:

- ``dims[0..L]``: input size, then each linear layer's output size (``L`` linear layers).
- ``w_off[l]``, ``b_off[l]``: offsets of layer ``l``'s weights (row-major ``[in, out]``) and
  bias in every parameter vector (length ``P``).
- ``unit_off[l]``: offset of layer ``l``'s outputs in every per-unit vector (length ``U``).
  Layer ``l >= 1`` reads its input from the units of layer ``l - 1``.
- ``leak[l]``: slope of the LeakyReLU after layer ``l``, or ``NaN`` when the layer's output
  feeds the next layer (or the regression factor) directly.

Per-example state lives in ``msg_tau/msg_rho`` (n, P) — each example's last message to
every parameter — and ``back_tau/back_rho`` (n, U) — what each later layer last sent back
to its input for this example (the ``g`` a LeakyReLU reads in its forward message). In the
first pass both are treated as flat without being read, so the arrays need no reset.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .factors.leaky_relu import backward_message, forward_message
from .factors.linear import backward_first, backward_later, forward_first, forward_later
from .factors.regression import regression_message
from .gaussian import JIT, MIN_PRECISION, floor_precision

#: Layout of the ``stats`` counters written by :func:`train_batch_kernel`.
STAT_FWD_BRANCH = 0  # 5 counters: LeakyReLU forward branch codes 0..4
STAT_BWD_BRANCH = 5  # 4 counters: LeakyReLU backward branch codes 0..3
STAT_BWD_FLOORED = 9  # LeakyReLU backward messages raised to the precision floor
STAT_INPUT_FLOORED = 10  # later-layer input marginals / messages to inputs floored
NUM_STATS = 11


@njit(**JIT)
def _floor_count(tau, rho, stats):
    if rho < MIN_PRECISION:
        stats[STAT_INPUT_FLOORED] += 1
    return floor_precision(tau, rho, MIN_PRECISION)


@njit(**JIT)
def _forward_example(x, i, first_pass, dims, w_off, b_off, unit_off, leak, q_tau, q_rho,
                     msg_tau, msg_rho, back_tau, back_rho, moment_mean, moment_var,
                     out_mean, out_var, in_mean, in_var, stats):
    """Forward sweep of example ``i``: fills each layer's output moments ``out_*`` and each
    later layer's input marginal ``in_*`` (forward message times the cached message back,
    precision floored)."""
    num_layers = dims.size - 1
    for layer in range(num_layers):
        n_in = dims[layer]
        n_out = dims[layer + 1]
        uo = unit_off[layer]
        o_mean = out_mean[uo:uo + n_out]
        o_var = out_var[uo:uo + n_out]
        if layer == 0:
            forward_first(x, q_tau, q_rho, msg_tau[i], msg_rho[i], w_off[0], b_off[0],
                          n_in, n_out, moment_mean, moment_var, o_mean, o_var, first_pass)
        else:
            ui = unit_off[layer - 1]
            forward_later(in_mean[ui:ui + n_in], in_var[ui:ui + n_in], q_tau, q_rho,
                          msg_tau[i], msg_rho[i], w_off[layer], b_off[layer], n_in, n_out,
                          moment_mean, moment_var, o_mean, o_var, first_pass)
        if layer == num_layers - 1:
            break
        alpha = leak[layer]
        for j in range(n_out):
            f_rho = 1.0 / o_var[j]
            f_tau = o_mean[j] * f_rho
            if first_pass:
                g_tau = 0.0
                g_rho = 0.0
            else:
                g_tau = back_tau[i, uo + j]
                g_rho = back_rho[i, uo + j]
            if math.isnan(alpha):
                h_tau, h_rho = f_tau, f_rho
            else:
                h_tau, h_rho, branch = forward_message(f_tau, f_rho, g_tau, g_rho, alpha)
                stats[STAT_FWD_BRANCH + branch] += 1
            a_tau, a_rho = _floor_count(h_tau + g_tau, h_rho + g_rho, stats)
            in_var[uo + j] = 1.0 / a_rho
            in_mean[uo + j] = a_tau / a_rho


@njit(**JIT)
def _backward_example(x, y, y_std, beta2, i, first_pass, dims, w_off, b_off, unit_off, leak,
                      q_tau, q_rho, msg_tau, msg_rho, back_tau, back_rho, moment_mean,
                      moment_var, out_mean, out_var, in_mean, in_var, g_tau, g_rho, up_tau,
                      up_rho, stats):
    """Backward sweep of example ``i``: regression message, then each layer from the top,
    replacing the example's weight/bias messages in the marginals at once."""
    num_layers = dims.size - 1
    top = num_layers - 1
    uo = unit_off[top]
    for j in range(dims[num_layers]):
        tau, rho = regression_message(y[j], y_std[j], beta2)
        alpha = leak[top]
        if not math.isnan(alpha):
            # A LeakyReLU between the last linear layer and the regression factor.
            f_rho = 1.0 / out_var[uo + j]
            tau, rho, branch = backward_message(out_mean[uo + j] * f_rho, f_rho, tau, rho, alpha)
            stats[STAT_BWD_BRANCH + branch] += 1
            if rho < MIN_PRECISION:
                stats[STAT_BWD_FLOORED] += 1
            tau, rho = floor_precision(tau, rho, MIN_PRECISION)
        g_tau[uo + j] = tau
        g_rho[uo + j] = rho
    for layer in range(top, -1, -1):
        n_in = dims[layer]
        n_out = dims[layer + 1]
        uo = unit_off[layer]
        if layer == 0:
            backward_first(x, g_tau[uo:uo + n_out], g_rho[uo:uo + n_out],
                           out_mean[uo:uo + n_out], out_var[uo:uo + n_out], q_tau, q_rho,
                           msg_tau[i], msg_rho[i], w_off[0], b_off[0], n_in, n_out,
                           moment_mean, moment_var, first_pass)
            break
        ui = unit_off[layer - 1]
        backward_later(in_mean[ui:ui + n_in], in_var[ui:ui + n_in], g_tau[uo:uo + n_out],
                       g_rho[uo:uo + n_out], out_mean[uo:uo + n_out], out_var[uo:uo + n_out],
                       q_tau, q_rho, msg_tau[i], msg_rho[i], w_off[layer], b_off[layer],
                       n_in, n_out, moment_mean, moment_var, up_tau, up_rho, first_pass)
        alpha = leak[layer - 1]
        for k in range(n_in):
            m_tau, m_rho = _floor_count(up_tau[k], up_rho[k], stats)
            back_tau[i, ui + k] = m_tau
            back_rho[i, ui + k] = m_rho
            if not math.isnan(alpha):
                f_rho = 1.0 / out_var[ui + k]
                m_tau, m_rho, branch = backward_message(out_mean[ui + k] * f_rho, f_rho,
                                                        m_tau, m_rho, alpha)
                stats[STAT_BWD_BRANCH + branch] += 1
                if m_rho < MIN_PRECISION:
                    stats[STAT_BWD_FLOORED] += 1
                m_tau, m_rho = floor_precision(m_tau, m_rho, MIN_PRECISION)
            g_tau[ui + k] = m_tau
            g_rho[ui + k] = m_rho


@njit(**JIT)
def train_batch_kernel(X, Y, Y_std, order, num_iterations, beta2, dims, w_off, b_off,
                       unit_off, leak, prior_tau, prior_rho, msg_tau, msg_rho, back_tau,
                       back_rho, q_tau, q_rho, batch_tau, batch_rho, pass_tau, pass_rho,
                       stats):
    """Sequential EP over one batch (spec §1).

    ``prior_*`` is the batch prior (the posterior so far). On return ``q_*`` is the new
    posterior marginal, ``batch_*`` the batch's message (product of the final pass's
    per-example messages, without the prior), ``pass_*[t]`` the marginal after pass ``t``.
    Every pass visits the rows in ``order``; after each pass the marginals are recomputed
    from the prior and the per-example messages (removes drift).
    """
    n = X.shape[0]
    num_params = prior_tau.size
    num_units = back_tau.shape[1]
    moment_mean = np.empty(num_params)
    moment_var = np.empty(num_params)
    out_mean = np.empty(num_units)
    out_var = np.empty(num_units)
    in_mean = np.empty(num_units)
    in_var = np.empty(num_units)
    g_tau = np.empty(num_units)
    g_rho = np.empty(num_units)
    widest = dims.max()
    up_tau = np.empty(widest)
    up_rho = np.empty(widest)
    q_tau[:] = prior_tau
    q_rho[:] = prior_rho
    for it in range(num_iterations):
        first_pass = it == 0
        for pos in range(n):
            i = order[pos]
            _forward_example(X[i], i, first_pass, dims, w_off, b_off, unit_off, leak, q_tau,
                             q_rho, msg_tau, msg_rho, back_tau, back_rho, moment_mean,
                             moment_var, out_mean, out_var, in_mean, in_var, stats)
            _backward_example(X[i], Y[i], Y_std[i], beta2, i, first_pass, dims, w_off, b_off,
                              unit_off, leak, q_tau, q_rho, msg_tau, msg_rho, back_tau,
                              back_rho, moment_mean, moment_var, out_mean, out_var, in_mean,
                              in_var, g_tau, g_rho, up_tau, up_rho, stats)
        # Recompute the marginals from prior and messages (the batch message comes with it).
        batch_tau[:] = 0.0
        batch_rho[:] = 0.0
        for i in range(n):
            batch_tau += msg_tau[i]
            batch_rho += msg_rho[i]
        for p in range(num_params):
            q_tau[p] = prior_tau[p] + batch_tau[p]
            q_rho[p] = prior_rho[p] + batch_rho[p]
        pass_tau[it] = q_tau
        pass_rho[it] = q_rho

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

from numba import njit

from .factors.leaky_relu import backward_message
from .factors.leaky_relu_layer import backward_messages_floored, forward_messages
from .factors.linear import (
    backward_bias,
    backward_first,
    backward_later,
    cavity_moments,
    forward_first,
    forward_later,
    marginal_variances,
)
from .factors.regression import regression_message
from .gaussian import (
    JIT,
    JIT_INLINE,
    JIT_NO_REFCOUNT,
    MIN_PRECISION,
    floor_precision,
    message_is_healthy,
)

#: Layout of the ``stats`` counters written by :func:`train_batch_kernel`.
STAT_FWD_BRANCH = 0  # 5 counters: LeakyReLU forward branch codes 0..4
STAT_BWD_BRANCH = 5  # 4 counters: LeakyReLU backward branch codes 0..3
STAT_BWD_FLOORED = 9  # LeakyReLU backward messages raised to the precision floor
STAT_INPUT_FLOORED = 10  # later-layer input marginals / messages to inputs floored
NUM_STATS = 11


#: ``health[0]`` codes written by :func:`train_batch_kernel`.
HEALTH_OK, HEALTH_BAD_MESSAGE, HEALTH_BAD_MARGINAL = 0, 1, 2


@njit(**JIT_INLINE)
def _marginal_is_healthy(tau, rho):
    """A marginal is finite with precision > 0 (false for NaN); branch-free."""
    return (rho > 0.0) & (rho < math.inf) & (abs(tau) < math.inf)


@njit(**JIT)
def _first_unhealthy_message(tau, rho):
    """Index of the first message that is non-finite or has negative precision, else -1.
    Needed only when the backward sweep's probes flagged a possibly unhealthy message."""
    for p in range(tau.size):
        if not message_is_healthy(tau[p], rho[p]):
            return p
    return -1


@njit(**JIT)
def _first_unhealthy_marginal(tau, rho):
    """Index of the first marginal that is non-finite or has precision <= 0, else -1.

    The common case (all healthy) is one vectorised count without early exit; only a
    failure pays for the search."""
    num_bad = 0
    for p in range(tau.size):
        num_bad += 0 if _marginal_is_healthy(tau[p], rho[p]) else 1
    if num_bad == 0:
        return -1
    for p in range(tau.size):
        if not _marginal_is_healthy(tau[p], rho[p]):
            return p
    return -1


@njit(**JIT_INLINE)
def _floor_input_message(tau, rho):
    """:func:`~.gaussian.floor_precision` at ``MIN_PRECISION`` (same results, NaN
    included), branch-free so that the loops over units vectorise; also returns 1 if
    ``rho < MIN_PRECISION`` (the floors counted in ``stats``), else 0."""
    keep = rho >= MIN_PRECISION
    mean = tau / rho
    mean = 0.0 if rho == 0.0 else mean
    floored = 1 if rho < MIN_PRECISION else 0
    return (tau if keep else mean * MIN_PRECISION), (rho if keep else MIN_PRECISION), floored


@njit(**JIT)
def _refresh_marginal_variances(dims, w_off, q_rho, moment_var):
    """Variances of the current marginals of every later layer's weights into
    ``moment_var`` (what :func:`~.factors.linear.forward_later` reads; after ``q`` is set
    as a whole)."""
    for layer in range(1, dims.size - 1):
        w = slice(w_off[layer], w_off[layer] + dims[layer] * dims[layer + 1])
        marginal_variances(q_rho[w], moment_var[w])


@njit(**JIT_INLINE)
def _weights(flat, w0, n_in, n_out):
    """(in, out) view of one layer's weights in a flat parameter vector."""
    return flat[w0:w0 + n_in * n_out].reshape((n_in, n_out))


@njit(**JIT)
def _forward_example(x, first_pass, dims, w_off, b_off, unit_off, leak, q_tau, q_rho,
                     msg_tau, msg_rho, back_tau, back_rho, moment_mean, moment_var,
                     out_mean, out_var, in_mean, in_var, stats, lrelu_scratch):
    """Forward sweep of one example: fills each layer's output moments ``out_*`` and each
    later layer's input marginal ``in_*`` (forward message times the cached message back,
    precision floored). ``msg_*`` and ``back_*`` are the example's rows."""
    num_layers = dims.size - 1
    for layer in range(num_layers):
        n_in = dims[layer]
        n_out = dims[layer + 1]
        w0 = w_off[layer]
        b0 = b_off[layer]
        b = slice(b0, b0 + n_out)
        u = slice(unit_off[layer], unit_off[layer] + n_out)
        o_mean = out_mean[u]
        o_var = out_var[u]
        cavity_moments(q_tau[b], q_rho[b], msg_tau[b], msg_rho[b], moment_mean[b],
                       moment_var[b], first_pass)
        for j in range(n_out):
            o_mean[j] = moment_mean[b0 + j]
            o_var[j] = moment_var[b0 + j]
        w = slice(w0, w0 + n_in * n_out)
        if layer == 0:
            cavity_moments(q_tau[w], q_rho[w], msg_tau[w], msg_rho[w], moment_mean[w],
                           moment_var[w], first_pass)
            forward_first(x, _weights(moment_mean, w0, n_in, n_out),
                          _weights(moment_var, w0, n_in, n_out), o_mean, o_var)
        else:
            ui = slice(unit_off[layer - 1], unit_off[layer - 1] + n_in)
            forward_later(in_mean[ui], in_var[ui], _weights(q_tau, w0, n_in, n_out),
                          _weights(moment_var, w0, n_in, n_out), o_mean, o_var)
        if layer == num_layers - 1:
            break
        alpha = leak[layer]
        uo = unit_off[layer]
        f_tau = lrelu_scratch[0, :n_out]
        f_rho = lrelu_scratch[1, :n_out]
        g_tau = lrelu_scratch[2, :n_out]
        g_rho = lrelu_scratch[3, :n_out]
        h_tau = lrelu_scratch[4, :n_out]
        h_rho = lrelu_scratch[5, :n_out]
        for j in range(n_out):
            f_rho[j] = 1.0 / o_var[j]
            f_tau[j] = o_mean[j] * f_rho[j]
            if first_pass:
                g_tau[j] = 0.0
                g_rho[j] = 0.0
            else:
                g_tau[j] = back_tau[uo + j]
                g_rho[j] = back_rho[uo + j]
        if math.isnan(alpha):
            for j in range(n_out):
                h_tau[j] = f_tau[j]
                h_rho[j] = f_rho[j]
        else:
            forward_messages(f_tau, f_rho, g_tau, g_rho, alpha, h_tau, h_rho,
                             stats[STAT_FWD_BRANCH:STAT_FWD_BRANCH + 5])
        a_mean = in_mean[uo:uo + n_out]
        a_var = in_var[uo:uo + n_out]
        num_floored = 0
        for j in range(n_out):
            a_tau, a_rho, floored = _floor_input_message(h_tau[j] + g_tau[j],
                                                         h_rho[j] + g_rho[j])
            num_floored += floored
            a_var[j] = 1.0 / a_rho
            a_mean[j] = a_tau / a_rho
        stats[STAT_INPUT_FLOORED] += num_floored


@njit(**JIT)
def _lrelu_backward_floored(f_mean, f_var, g_tau, g_rho, alpha, stats):
    """LeakyReLU backward message to z (``f`` given as moments), floored and counted."""
    f_rho = 1.0 / f_var
    tau, rho, branch = backward_message(f_mean * f_rho, f_rho, g_tau, g_rho, alpha)
    stats[STAT_BWD_BRANCH + branch] += 1
    if rho < MIN_PRECISION:
        stats[STAT_BWD_FLOORED] += 1
    return floor_precision(tau, rho, MIN_PRECISION)


@njit(**JIT)
def _backward_example(x, y, y_std, beta2, first_pass, dims, w_off, b_off, unit_off, leak,
                      q_tau, q_rho, msg_tau, msg_rho, acc_tau, acc_rho, back_tau, back_rho,
                      moment_mean, moment_var, out_mean, out_var, in_mean, in_var, g_tau,
                      g_rho, up_tau, up_rho, stats, lrelu_scratch):
    """Backward sweep of example ``i``: regression message, then each layer from the top,
    replacing the example's weight/bias messages in the marginals at once. Returns whether
    a message it sent may be unhealthy (cheap probes of the linear factors; the caller
    checks exactly)."""
    suspect = False
    num_layers = dims.size - 1
    top = num_layers - 1
    u0 = unit_off[top]
    alpha = leak[top]
    for j in range(dims[num_layers]):
        tau, rho = regression_message(y[j], y_std[j], beta2)
        if not math.isnan(alpha):
            # A LeakyReLU between the last linear layer and the regression factor.
            tau, rho = _lrelu_backward_floored(out_mean[u0 + j], out_var[u0 + j], tau, rho,
                                               alpha, stats)
        g_tau[u0 + j] = tau
        g_rho[u0 + j] = rho
    for layer in range(top, -1, -1):
        n_in = dims[layer]
        n_out = dims[layer + 1]
        w0 = w_off[layer]
        b = slice(b_off[layer], b_off[layer] + n_out)
        u = slice(unit_off[layer], unit_off[layer] + n_out)
        suspect |= backward_bias(g_tau[u], g_rho[u], out_mean[u], out_var[u], moment_mean[b],
                      moment_var[b], q_tau[b], q_rho[b], msg_tau[b], msg_rho[b], acc_tau[b],
                      acc_rho[b], first_pass)
        if layer == 0:
            suspect |= backward_first(x, g_tau[u], g_rho[u], out_mean[u], out_var[u],
                           _weights(moment_mean, w0, n_in, n_out),
                           _weights(moment_var, w0, n_in, n_out),
                           _weights(q_tau, w0, n_in, n_out), _weights(q_rho, w0, n_in, n_out),
                           _weights(msg_tau, w0, n_in, n_out),
                           _weights(msg_rho, w0, n_in, n_out),
                           _weights(acc_tau, w0, n_in, n_out),
                           _weights(acc_rho, w0, n_in, n_out), first_pass)
            break
        ui = unit_off[layer - 1]
        ins = slice(ui, ui + n_in)
        suspect |= backward_later(
            in_mean[ins], in_var[ins], g_tau[u], g_rho[u], out_mean[u], out_var[u],
            _weights(moment_var, w0, n_in, n_out), _weights(q_tau, w0, n_in, n_out),
            _weights(q_rho, w0, n_in, n_out),
            _weights(msg_tau, w0, n_in, n_out), _weights(msg_rho, w0, n_in, n_out),
            _weights(acc_tau, w0, n_in, n_out), _weights(acc_rho, w0, n_in, n_out),
            up_tau, up_rho, first_pass)
        alpha = leak[layer - 1]
        to_input_tau = back_tau[ui:ui + n_in]
        to_input_rho = back_rho[ui:ui + n_in]
        num_floored = 0
        for k in range(n_in):
            m_tau, m_rho, floored = _floor_input_message(up_tau[k], up_rho[k])
            num_floored += floored
            to_input_tau[k] = m_tau
            to_input_rho[k] = m_rho
        stats[STAT_INPUT_FLOORED] += num_floored
        if math.isnan(alpha):
            for k in range(n_in):
                g_tau[ui + k] = back_tau[ui + k]
                g_rho[ui + k] = back_rho[ui + k]
        else:
            f_tau = lrelu_scratch[0, :n_in]
            f_rho = lrelu_scratch[1, :n_in]
            for k in range(n_in):
                f_rho[k] = 1.0 / out_var[ui + k]
                f_tau[k] = out_mean[ui + k] * f_rho[k]
            stats[STAT_BWD_FLOORED] += backward_messages_floored(
                f_tau, f_rho, back_tau[ui:ui + n_in], back_rho[ui:ui + n_in], alpha,
                g_tau[ui:ui + n_in], g_rho[ui:ui + n_in],
                stats[STAT_BWD_BRANCH:STAT_BWD_BRANCH + 4])
    return suspect


@njit(**JIT_NO_REFCOUNT)
def train_batch_kernel(X, Y, Y_std, order, num_iterations, beta2, dims, w_off, b_off,
                       unit_off, leak, prior_tau, prior_rho, msg_tau, msg_rho, back_tau,
                       back_rho, q_tau, q_rho, batch_tau, batch_rho, pass_tau, pass_rho,
                       stats, scratch_params, scratch_units, health):
    """Sequential EP over one batch (spec §1).

    ``prior_*`` is the batch prior (the posterior so far). On return ``q_*`` is the new
    posterior marginal, ``batch_*`` the batch's message (product of the final pass's
    per-example messages, without the prior), ``pass_*[t]`` the marginal after pass ``t``.
    Every pass visits the rows in ``order``. Each new message is also added to ``batch_*``
    as it is written, so at the end of a pass ``batch_*`` is the product of all per-example
    messages and the marginals are recomputed as ``prior * batch`` (removes drift) without
    another sweep over the stored messages.

    ``scratch_params`` (2, P) and ``scratch_units`` (14, max(U, widest input)) are work
    space. The kernel allocates nothing, so it is compiled without reference counting
    (every array view would otherwise cost two atomic operations in the hot loop).

    Numerical health: after each example the messages it sent are checked (finite, precision
    >= 0; probed cheaply as they are written, searched exactly if flagged), and after each
    pass the marginals (finite, precision > 0). At the first problem the kernel stops and
    writes ``health = (status, pass, example, parameter index)``; ``q_*`` are then
    incomplete and must be discarded.
    """
    n = X.shape[0]
    moment_mean = scratch_params[0]
    moment_var = scratch_params[1]
    out_mean = scratch_units[0]
    out_var = scratch_units[1]
    in_mean = scratch_units[2]
    in_var = scratch_units[3]
    g_tau = scratch_units[4]
    g_rho = scratch_units[5]
    up_tau = scratch_units[6]
    up_rho = scratch_units[7]
    lrelu_scratch = scratch_units[8:14]
    num_params = prior_tau.size
    for p in range(num_params):
        q_tau[p] = prior_tau[p]
        q_rho[p] = prior_rho[p]
    _refresh_marginal_variances(dims, w_off, q_rho, moment_var)
    for it in range(num_iterations):
        first_pass = it == 0
        batch_tau[:] = 0.0
        batch_rho[:] = 0.0
        for pos in range(n):
            i = order[pos]
            x = X[i]
            m_tau = msg_tau[i]
            m_rho = msg_rho[i]
            _forward_example(x, first_pass, dims, w_off, b_off, unit_off, leak, q_tau,
                             q_rho, m_tau, m_rho, back_tau[i], back_rho[i], moment_mean,
                             moment_var, out_mean, out_var, in_mean, in_var, stats,
                             lrelu_scratch)
            suspect = _backward_example(
                x, Y[i], Y_std[i], beta2, first_pass, dims, w_off, b_off, unit_off, leak,
                q_tau, q_rho, m_tau, m_rho, batch_tau, batch_rho, back_tau[i], back_rho[i],
                moment_mean, moment_var, out_mean, out_var, in_mean, in_var, g_tau, g_rho,
                up_tau, up_rho, stats, lrelu_scratch)
            bad = _first_unhealthy_message(m_tau, m_rho) if suspect else -1
            if bad >= 0:
                health[0], health[1], health[2], health[3] = HEALTH_BAD_MESSAGE, it, i, bad
                return
        for p in range(num_params):
            q_tau[p] = prior_tau[p] + batch_tau[p]
            q_rho[p] = prior_rho[p] + batch_rho[p]
            pass_tau[it, p] = q_tau[p]
            pass_rho[it, p] = q_rho[p]
        bad = _first_unhealthy_marginal(q_tau, q_rho)
        if bad >= 0:
            health[0], health[1], health[2], health[3] = HEALTH_BAD_MARGINAL, it, -1, bad
            return
        _refresh_marginal_variances(dims, w_off, q_rho, moment_var)

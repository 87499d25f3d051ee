"""Linear factor ``out_j = sum_k in_k W_kj + b_j`` (spec §1: Prediction, Forward and
Backward of the first and of later linear layers).

Every weight and bias has a Gaussian marginal. The functions here run the forward and the
backward message of one layer for one example; the training kernel chains them.

Flat layout (shared by all functions): a layer's weights occupy ``w_size = n_in * n_out``
consecutive entries, row-major ``[in, out]``, starting at ``w_off``; its bias occupies
``n_out`` entries from ``b_off``. ``msg_tau/msg_rho`` are this example's stored messages to
every parameter and ``q_tau/q_rho`` the current marginals. ``moment_mean/moment_var`` cache
the moments the forward sweep used (cavities in the first layer and for biases, marginals
for later-layer weights): the layer's marginals do not change between its forward and its
backward message for an example, so the backward sweep reuses them.

Each backward function replaces the example's old messages by the new ones in the marginal
at once (``q += new - old``). ``first_pass`` means the example has no message yet (treated
as flat without reading the stored arrays, so they need no reset between batches).
"""

from __future__ import annotations

from numba import njit

from ..gaussian import JIT


@njit(**JIT)
def _cavity(q_tau, q_rho, msg_tau, msg_rho, idx, first_pass):
    """Marginal divided by the example's current message, as ``(mean, var)``."""
    if first_pass:
        var = 1.0 / q_rho[idx]
        return q_tau[idx] * var, var
    var = 1.0 / (q_rho[idx] - msg_rho[idx])
    return (q_tau[idx] - msg_tau[idx]) * var, var


@njit(**JIT)
def _replace_message(q_tau, q_rho, msg_tau, msg_rho, idx, tau, rho, first_pass):
    """``q += new - old`` and store ``new`` as the example's message."""
    if first_pass:
        q_tau[idx] += tau
        q_rho[idx] += rho
    else:
        q_tau[idx] += tau - msg_tau[idx]
        q_rho[idx] += rho - msg_rho[idx]
    msg_tau[idx] = tau
    msg_rho[idx] = rho


@njit(**JIT)
def forward_bias(q_tau, q_rho, msg_tau, msg_rho, b_off, n_out, moment_mean, moment_var,
                 out_mean, out_var, first_pass):
    """Start the output moments with the bias cavity (every layer uses the bias cavity)."""
    for j in range(n_out):
        mean, var = _cavity(q_tau, q_rho, msg_tau, msg_rho, b_off + j, first_pass)
        moment_mean[b_off + j] = mean
        moment_var[b_off + j] = var
        out_mean[j] = mean
        out_var[j] = var


@njit(**JIT)
def forward_first(x, q_tau, q_rho, msg_tau, msg_rho, w_off, b_off, n_in, n_out,
                  moment_mean, moment_var, out_mean, out_var, first_pass):
    """First layer, inputs are numbers: cavity moments of every weight and bias.

    ``mean_j = sum_k x_k E[c_kj] + E[cb_j]``, ``var_j = sum_k x_k^2 Var[c_kj] + Var[cb_j]``.
    """
    forward_bias(q_tau, q_rho, msg_tau, msg_rho, b_off, n_out, moment_mean, moment_var,
                 out_mean, out_var, first_pass)
    for k in range(n_in):
        xk = x[k]
        xk2 = xk * xk
        row = w_off + k * n_out
        for j in range(n_out):
            mean, var = _cavity(q_tau, q_rho, msg_tau, msg_rho, row + j, first_pass)
            moment_mean[row + j] = mean
            moment_var[row + j] = var
            out_mean[j] += xk * mean
            out_var[j] += xk2 * var


@njit(**JIT)
def forward_later(in_mean, in_var, q_tau, q_rho, msg_tau, msg_rho, w_off, b_off, n_in, n_out,
                  moment_mean, moment_var, out_mean, out_var, first_pass):
    """Later layer, Gaussian inputs: full weight marginals, bias cavity.

    ``mean_j = sum_k E[a_k] E[W_kj] + E[b_j]`` and
    ``var_j = sum_k (m2(a_k) m2(W_kj) - E[a_k]^2 E[W_kj]^2) + Var[b_j]``, evaluated in the
    cancellation-free form ``Var[a] m2(W) + E[a]^2 Var[W]``.
    """
    forward_bias(q_tau, q_rho, msg_tau, msg_rho, b_off, n_out, moment_mean, moment_var,
                 out_mean, out_var, first_pass)
    for k in range(n_in):
        a_mean = in_mean[k]
        a_var = in_var[k]
        a_mean2 = a_mean * a_mean
        row = w_off + k * n_out
        for j in range(n_out):
            var = 1.0 / q_rho[row + j]
            mean = q_tau[row + j] * var
            moment_mean[row + j] = mean
            moment_var[row + j] = var
            out_mean[j] += a_mean * mean
            out_var[j] += a_var * (var + mean * mean) + a_mean2 * var


@njit(**JIT)
def backward_bias(g_tau, g_rho, out_mean, out_var, q_tau, q_rho, msg_tau, msg_rho, b_off,
                  n_out, moment_mean, moment_var, first_pass):
    """Exact EP message to each bias through the sum factor (``a = 1``, bias cavity).

    ``D = 1 + rho_g (var p - var c)``, ``rho = rho_g / D``,
    ``tau = (tau_g - rho_g (mean p - mean c)) / D``.
    """
    for j in range(n_out):
        idx = b_off + j
        rg = g_rho[j]
        inv_d = 1.0 / (1.0 + rg * (out_var[j] - moment_var[idx]))
        rho = rg * inv_d
        tau = (g_tau[j] - rg * (out_mean[j] - moment_mean[idx])) * inv_d
        _replace_message(q_tau, q_rho, msg_tau, msg_rho, idx, tau, rho, first_pass)


@njit(**JIT)
def backward_first(x, g_tau, g_rho, out_mean, out_var, q_tau, q_rho, msg_tau, msg_rho,
                   w_off, b_off, n_in, n_out, moment_mean, moment_var, first_pass):
    """First layer: exact EP with cavities ``c`` (spec §1, "Backward, first layer").

    ``D = 1 + rho_g (var p - x^2 Var c)``, ``rho = x^2 rho_g / D``,
    ``tau = x (tau_g - rho_g (mean p - x E c)) / D``.
    """
    backward_bias(g_tau, g_rho, out_mean, out_var, q_tau, q_rho, msg_tau, msg_rho, b_off,
                  n_out, moment_mean, moment_var, first_pass)
    for k in range(n_in):
        xk = x[k]
        xk2 = xk * xk
        row = w_off + k * n_out
        for j in range(n_out):
            idx = row + j
            rg = g_rho[j]
            inv_d = 1.0 / (1.0 + rg * (out_var[j] - xk2 * moment_var[idx]))
            rho = xk2 * rg * inv_d
            tau = xk * (g_tau[j] - rg * (out_mean[j] - xk * moment_mean[idx])) * inv_d
            _replace_message(q_tau, q_rho, msg_tau, msg_rho, idx, tau, rho, first_pass)


@njit(**JIT)
def backward_later(in_mean, in_var, g_tau, g_rho, out_mean, out_var, q_tau, q_rho, msg_tau,
                   msg_rho, w_off, b_off, n_in, n_out, moment_mean, moment_var, up_tau, up_rho,
                   first_pass):
    """Later layer (spec §1, "Backward, later linear layer").

    For each product term ``a_k W_kj`` with ``e = E[a]E[W]`` and ``v`` its variance,
    ``D = 1 + rho_g (var p - v)``: the message to the term is ``(tau, rho) =
    ((tau_g - rho_g (mean p - e)) / D, rho_g / D)``; to ``W_kj`` it is
    ``(E[a_k] tau, m2(a_k) rho)``; to ``a_k`` the sum over ``j`` of
    ``(E[W_kj] tau, m2(W_kj) rho)``, written to ``up_tau/up_rho`` (unfloored).
    """
    backward_bias(g_tau, g_rho, out_mean, out_var, q_tau, q_rho, msg_tau, msg_rho, b_off,
                  n_out, moment_mean, moment_var, first_pass)
    for k in range(n_in):
        a_mean = in_mean[k]
        a_var = in_var[k]
        a_mean2 = a_mean * a_mean
        a_m2 = a_var + a_mean2
        row = w_off + k * n_out
        acc_tau = 0.0
        acc_rho = 0.0
        for j in range(n_out):
            idx = row + j
            w_mean = moment_mean[idx]
            w_var = moment_var[idx]
            w_m2 = w_var + w_mean * w_mean
            term_var = a_var * w_m2 + a_mean2 * w_var
            rg = g_rho[j]
            inv_d = 1.0 / (1.0 + rg * (out_var[j] - term_var))
            rho = rg * inv_d
            tau = (g_tau[j] - rg * (out_mean[j] - a_mean * w_mean)) * inv_d
            _replace_message(q_tau, q_rho, msg_tau, msg_rho, idx, a_mean * tau, a_m2 * rho,
                             first_pass)
            acc_tau += w_mean * tau
            acc_rho += w_m2 * rho
        up_tau[k] = acc_tau
        up_rho[k] = acc_rho


def predict_first(x, w_mean, w_var, b_mean, b_var):
    """Batched moment propagation of exact inputs ``x`` (n, in): returns ``(mean, var)``."""
    return x @ w_mean + b_mean, (x * x) @ w_var + b_var


def predict_later(a_mean, a_var, w_mean, w_var, b_mean, b_var):
    """Batched moment propagation of Gaussian inputs: two GEMMs for the variance,
    ``Var[a] m2(W) + E[a]^2 Var[W]`` (the stable form of ``m2 m2 - mean^2 mean^2``)."""
    w_m2 = w_var + w_mean * w_mean
    return a_mean @ w_mean + b_mean, a_var @ w_m2 + (a_mean * a_mean) @ w_var + b_var

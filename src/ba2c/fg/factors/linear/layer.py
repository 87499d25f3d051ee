"""Vectorised sweeps of the Linear factor ``out_j = sum_k in_k W_kj + b_j`` (docs/algorithm.md §1.5:
Forward and Backward of the first and of later linear layers; the formulas per term are
those of :mod:`.scalar`; batched prediction is in :mod:`ba2c.fg.prediction`).

Every weight and bias has a Gaussian marginal. The functions here run the forward and the
backward message of one layer for one example; the training kernel chains them.

Arguments are views of one layer: weight arrays are (in, out), bias and unit arrays 1-D.
``msg_tau/msg_rho`` are this example's stored messages to the parameters, ``q_tau/q_rho``
the current marginals, ``acc_tau/acc_rho`` the pass's running sum of the new messages (the
batch message). ``moment_mean/moment_var`` cache
the moments the forward sweep used (cavities in the first layer and for biases, marginals
for later-layer weights): the layer's marginals do not change between its forward and its
backward message for an example, so the backward sweep reuses them. For a later layer's
weights only ``moment_var`` is used, and it always holds the current marginals' variances
``1/q_rho``: :func:`backward_later` refreshes it as it updates the marginals
(:func:`marginal_variances` after any other change). Their means are ``q_tau * var``,
computed where needed (exactly the product a stored mean would hold): one array fewer to
stream per weight and example.

Each backward function replaces the example's old messages by the new ones in the marginal
at once (``q += new - old``) and returns whether any message it sent may be unhealthy
(see :func:`health_probes`), so the kernel's per-example health check needs no second
sweep over the messages. ``first_pass`` means the example has no message
yet: it is treated as flat (the stored arrays' stale contents are loaded but discarded, so
they need no reset between batches).
"""

from __future__ import annotations

import math

from numba import njit

from ...options import JIT_VECTOR, JIT_VECTOR_INLINE


@njit(**JIT_VECTOR_INLINE)
def _store_message(q_tau, q_rho, msg_tau, msg_rho, acc_tau, acc_rho, p, tau, rho, first_pass):
    """Replace the example's message to entry ``p`` (an index or a ``(k, j)`` pair):
    ``q += new - old``; also add the new message to the pass accumulator ``acc`` (the
    batch message, docs/algorithm.md §1.8).

    Inlined into the loops (numba IR level). The old message is always loaded and replaced
    by the flat one in the first pass (``tau - 0.0`` is ``tau`` exactly): a select, where a
    branch would make LLVM emit both variants of the update as masked loads and stores."""
    old_tau = msg_tau[p]
    old_rho = msg_rho[p]
    if first_pass:
        old_tau = 0.0
        old_rho = 0.0
    q_tau[p] += tau - old_tau
    q_rho[p] += rho - old_rho
    msg_tau[p] = tau
    msg_rho[p] = rho
    acc_tau[p] += tau
    acc_rho[p] += rho


@njit(**JIT_VECTOR_INLINE)
def health_probes(tau, rho):
    """Per-message terms of two sums that flag unhealthy messages cheaply in the loops:
    ``rho + |tau|`` (the sum is non-finite if any message is non-finite) and ``rho`` if
    negative, else 0 (the sum is negative if any precision is). The exact test
    (:func:`~ba2c.fg.gaussian.is_healthy`) costs several operations per message in the
    hottest loop, where two additions suffice; a false alarm (the first sum overflowing on
    huge but finite messages) is cleared by the kernel's exact search."""
    return rho + abs(tau), (rho if rho < 0.0 else 0.0)


@njit(**JIT_VECTOR_INLINE)
def probes_suspect(size_sum, negative_sum):
    """Whether the sums of :func:`health_probes` flag a possibly unhealthy message."""
    return not ((size_sum < math.inf) & (negative_sum == 0.0))


@njit(**JIT_VECTOR)
def cavity_moments(q_tau, q_rho, msg_tau, msg_rho, moment_mean, moment_var, first_pass):
    """Cavity ``q / m_i`` of every entry as ``(mean, var)`` into ``moment_*`` (1-D views;
    used for the first layer's weights and for every bias)."""
    if first_pass:
        for p in range(q_tau.size):
            var = 1.0 / q_rho[p]
            moment_var[p] = var
            moment_mean[p] = q_tau[p] * var
    else:
        for p in range(q_tau.size):
            var = 1.0 / (q_rho[p] - msg_rho[p])
            moment_var[p] = var
            moment_mean[p] = (q_tau[p] - msg_tau[p]) * var


@njit(**JIT_VECTOR)
def forward_first(x, moment_mean, moment_var, out_mean, out_var):
    """First layer, inputs are numbers; the weights' cavity moments (in, out) are in
    ``moment_*`` and ``out_*`` already hold the bias cavity.

    ``mean_j = sum_k x_k E[c_kj] + E[cb_j]``, ``var_j = sum_k x_k^2 Var[c_kj] + Var[cb_j]``.
    """
    for k in range(x.size):
        xk = x[k]
        xk2 = xk * xk
        for j in range(out_mean.size):
            out_mean[j] += xk * moment_mean[k, j]
            out_var[j] += xk2 * moment_var[k, j]


@njit(**JIT_VECTOR)
def marginal_variances(q_rho, var):
    """Variances ``1/q_rho`` of the marginals into ``var`` (any matching shapes): the cache
    :func:`forward_later` and :func:`backward_later` read for a later layer's weights."""
    flat_rho = q_rho.reshape(-1)
    flat_var = var.reshape(-1)
    for p in range(flat_rho.size):
        flat_var[p] = 1.0 / flat_rho[p]


@njit(**JIT_VECTOR)
def forward_later(in_mean, in_var, q_tau, w_var, out_mean, out_var):
    """Later layer, Gaussian inputs: full weight marginals (in, out), given by ``q_tau``
    and their variances ``w_var`` (kept up to date by :func:`backward_later`, which computes
    them right after it changes the marginals; ``out_*`` hold the bias cavity).

    ``mean_j = sum_k E[a_k] E[W_kj] + E[b_j]`` and
    ``var_j = sum_k (m2(a_k) m2(W_kj) - E[a_k]^2 E[W_kj]^2) + Var[b_j]``, evaluated in the
    cancellation-free form ``Var[a] m2(W) + E[a]^2 Var[W]``.
    """
    for k in range(in_mean.size):
        a_mean = in_mean[k]
        a_var = in_var[k]
        a_mean2 = a_mean * a_mean
        for j in range(out_mean.size):
            var = w_var[k, j]
            mean = q_tau[k, j] * var
            out_mean[j] += a_mean * mean
            out_var[j] += a_var * (var + mean * mean) + a_mean2 * var


@njit(**JIT_VECTOR)
def backward_bias(
    g_tau,
    g_rho,
    out_mean,
    out_var,
    moment_mean,
    moment_var,
    q_tau,
    q_rho,
    msg_tau,
    msg_rho,
    acc_tau,
    acc_rho,
    first_pass,
):
    """Exact EP message to each bias through the sum factor (``a = 1``, bias cavity in
    ``moment_*`` from the forward sweep).

    ``D = 1 + rho_g (var p - var c)``, ``rho = rho_g / D``,
    ``tau = (tau_g - rho_g (mean p - mean c)) / D``. Returns whether a message may be
    unhealthy (:func:`health_probes`).
    """
    size_sum = 0.0
    negative_sum = 0.0
    for j in range(out_mean.size):
        rg = g_rho[j]
        inv_d = 1.0 / (1.0 + rg * (out_var[j] - moment_var[j]))
        tau = (g_tau[j] - rg * (out_mean[j] - moment_mean[j])) * inv_d
        rho = rg * inv_d
        _store_message(q_tau, q_rho, msg_tau, msg_rho, acc_tau, acc_rho, j, tau, rho, first_pass)
        size, negative = health_probes(tau, rho)
        size_sum += size
        negative_sum += negative
    return probes_suspect(size_sum, negative_sum)


@njit(**JIT_VECTOR)
def backward_first(
    x,
    g_tau,
    g_rho,
    out_mean,
    out_var,
    moment_mean,
    moment_var,
    q_tau,
    q_rho,
    msg_tau,
    msg_rho,
    acc_tau,
    acc_rho,
    first_pass,
):
    """First layer: exact EP with the cavities ``c`` of the forward sweep
    (docs/algorithm.md §1.5, backward, first layer). Weight arrays are (in, out) views.

    ``D = 1 + rho_g (var p - x^2 Var c)``, ``rho = x^2 rho_g / D``,
    ``tau = x (tau_g - rho_g (mean p - x E c)) / D``. Returns whether a message may be
    unhealthy (:func:`health_probes`).
    """
    size_sum = 0.0
    negative_sum = 0.0
    for k in range(x.size):
        xk = x[k]
        xk2 = xk * xk
        for j in range(out_mean.size):
            rg = g_rho[j]
            inv_d = 1.0 / (1.0 + rg * (out_var[j] - xk2 * moment_var[k, j]))
            tau = xk * (g_tau[j] - rg * (out_mean[j] - xk * moment_mean[k, j])) * inv_d
            rho = xk2 * rg * inv_d
            _store_message(
                q_tau, q_rho, msg_tau, msg_rho, acc_tau, acc_rho, (k, j), tau, rho, first_pass
            )
            size, negative = health_probes(tau, rho)
            size_sum += size
            negative_sum += negative
    return probes_suspect(size_sum, negative_sum)


@njit(**JIT_VECTOR_INLINE)
def _backward_later_rows(
    in_mean,
    in_var,
    g_rho,
    c_one,
    c_tau,
    w_var,
    q_tau,
    q_rho,
    msg_tau,
    msg_rho,
    acc_tau,
    acc_rho,
    up_tau,
    up_rho,
    first_pass,
):
    """The loops of :func:`backward_later`; ``first_pass`` is a constant at both call
    sites, so each variant compiles without its test (and the first pass without loading
    the stale messages). ``c_one = 1 + rho_g var p`` and
    ``c_tau = tau_g - rho_g mean p`` per output. Returns the probe sums."""
    sum_rho_all = 0.0
    sum_tau_all = 0.0
    negative_sum = 0.0
    for k in range(in_mean.size):
        a_mean = in_mean[k]
        a_var = in_var[k]
        a_mean2 = a_mean * a_mean
        a_m2 = a_var + a_mean2
        sum_tau = 0.0
        sum_rho = 0.0
        for j in range(g_rho.size):
            var = w_var[k, j]
            w_mean = q_tau[k, j] * var
            w_m2 = var + w_mean * w_mean
            rg = g_rho[j]
            d = c_one[j] - rg * (a_var * w_m2 + a_mean2 * var)
            # The next example's forward message needs the new marginal's variance
            # 1/q_rho_new, and q_rho_new = cavity + a_m2 rg / d = e / d. Both reciprocals
            # come from one division: 1/d = e r and 1/q_rho_new = d^2 r with r = 1/(d e)
            # (d >= 1 and e = d q_rho_new: no overflow for any healthy marginal).
            cav_rho = q_rho[k, j] if first_pass else q_rho[k, j] - msg_rho[k, j]
            cav_tau = q_tau[k, j] if first_pass else q_tau[k, j] - msg_tau[k, j]
            rga = a_m2 * rg
            e = cav_rho * d + rga
            r = 1.0 / (d * e)
            inv_d = e * r
            tau = (c_tau[j] + rg * (a_mean * w_mean)) * inv_d
            rho = rg * inv_d
            new_tau = a_mean * tau
            new_rho = rga * inv_d
            q_tau[k, j] = cav_tau + new_tau
            q_rho[k, j] = cav_rho + new_rho
            msg_tau[k, j] = new_tau
            msg_rho[k, j] = new_rho
            acc_tau[k, j] += new_tau
            acc_rho[k, j] += new_rho
            w_var[k, j] = d * (d * r)
            sum_tau += w_mean * tau
            sum_rho += w_m2 * rho
            sum_rho_all += new_rho
            sum_tau_all += abs(new_tau)
            negative_sum += new_rho if new_rho < 0.0 else 0.0
        up_tau[k] = sum_tau
        up_rho[k] = sum_rho
    return sum_rho_all + sum_tau_all, negative_sum


@njit(**JIT_VECTOR)
def backward_later(
    in_mean,
    in_var,
    g_tau,
    g_rho,
    out_mean,
    out_var,
    w_var,
    q_tau,
    q_rho,
    msg_tau,
    msg_rho,
    acc_tau,
    acc_rho,
    up_tau,
    up_rho,
    c_one,
    c_tau,
    first_pass,
):
    """Later layer (docs/algorithm.md §1.5, backward, later layer). Weight arrays are (in, out)
    views.

    For each product term ``a_k W_kj`` with ``e = E[a]E[W]`` and ``v`` its variance
    (marginal moments: ``w_var`` as cached for the forward message, the mean
    ``q_tau w_var``; the layer's marginal has not changed since),
    ``D = 1 + rho_g (var p - v)``: the message to the term is
    ``((tau_g - rho_g (mean p - e)) / D, rho_g / D)``; to ``W_kj`` it is
    ``(E[a_k] tau, m2(a_k) rho)``; to ``a_k`` the sum over ``j`` of
    ``(E[W_kj] tau, m2(W_kj) rho)``, written unfloored to ``up_tau/up_rho[k]``.
    The new marginal is the cavity times the new message. Afterwards ``w_var`` holds the
    variances of the updated marginals. ``c_one, c_tau`` (out,) are work space. Returns
    whether a message to the weights may be unhealthy (:func:`probes_suspect`: the sum of
    ``rho + |tau|`` and the sum of the negative ``rho``, kept as three independent running
    sums so that no dependency chain of two additions per weight limits the loop).
    """
    for j in range(g_rho.size):
        rg = g_rho[j]
        c_one[j] = 1.0 + rg * out_var[j]
        c_tau[j] = g_tau[j] - rg * out_mean[j]
    if first_pass:
        size_sum, negative = _backward_later_rows(
            in_mean,
            in_var,
            g_rho,
            c_one,
            c_tau,
            w_var,
            q_tau,
            q_rho,
            msg_tau,
            msg_rho,
            acc_tau,
            acc_rho,
            up_tau,
            up_rho,
            True,
        )
    else:
        size_sum, negative = _backward_later_rows(
            in_mean,
            in_var,
            g_rho,
            c_one,
            c_tau,
            w_var,
            q_tau,
            q_rho,
            msg_tau,
            msg_rho,
            acc_tau,
            acc_rho,
            up_tau,
            up_rho,
            False,
        )
    return probes_suspect(size_sum, negative)


# --- Layers with few outputs, weights stored (out, in) ----------------------------------
# With (in, out) storage the inner loops run over the outputs; for a layer with a handful
# of outputs (a critic's or an actor's last layer) they are too short to vectorise and
# every weight pays a scalar loop's overhead. The training kernel stores such layers
# transposed, so that the inner loops run over the inputs instead.


@njit(**JIT_VECTOR)
def forward_later_transposed(in_mean, in_var, q_tau, w_var, out_mean, out_var):
    """:func:`forward_later` for weights stored (out, in)."""
    for j in range(out_mean.size):
        sum_mean = 0.0
        sum_var = 0.0
        for k in range(in_mean.size):
            a_mean = in_mean[k]
            var = w_var[j, k]
            mean = q_tau[j, k] * var
            sum_mean += a_mean * mean
            sum_var += in_var[k] * (var + mean * mean) + (a_mean * a_mean) * var
        out_mean[j] += sum_mean
        out_var[j] += sum_var


@njit(**JIT_VECTOR_INLINE)
def _backward_later_columns(
    in_mean,
    in_var,
    g_tau,
    g_rho,
    out_mean,
    out_var,
    w_var,
    q_tau,
    q_rho,
    msg_tau,
    msg_rho,
    acc_tau,
    acc_rho,
    up_tau,
    up_rho,
    first_pass,
):
    """The loops of :func:`backward_later_transposed` (``first_pass`` constant as in
    :func:`_backward_later_rows`); returns the probe sums."""
    sum_rho_all = 0.0
    sum_tau_all = 0.0
    negative_sum = 0.0
    for k in range(in_mean.size):
        up_tau[k] = 0.0
        up_rho[k] = 0.0
    for j in range(g_rho.size):
        rg = g_rho[j]
        c_one = 1.0 + rg * out_var[j]
        c_tau = g_tau[j] - rg * out_mean[j]
        for k in range(in_mean.size):
            a_mean = in_mean[k]
            a_var = in_var[k]
            a_mean2 = a_mean * a_mean
            a_m2 = a_var + a_mean2
            var = w_var[j, k]
            w_mean = q_tau[j, k] * var
            w_m2 = var + w_mean * w_mean
            d = c_one - rg * (a_var * w_m2 + a_mean2 * var)
            cav_rho = q_rho[j, k] if first_pass else q_rho[j, k] - msg_rho[j, k]
            cav_tau = q_tau[j, k] if first_pass else q_tau[j, k] - msg_tau[j, k]
            rga = a_m2 * rg
            e = cav_rho * d + rga
            r = 1.0 / (d * e)
            inv_d = e * r
            tau = (c_tau + rg * (a_mean * w_mean)) * inv_d
            rho = rg * inv_d
            new_tau = a_mean * tau
            new_rho = rga * inv_d
            q_tau[j, k] = cav_tau + new_tau
            q_rho[j, k] = cav_rho + new_rho
            msg_tau[j, k] = new_tau
            msg_rho[j, k] = new_rho
            acc_tau[j, k] += new_tau
            acc_rho[j, k] += new_rho
            w_var[j, k] = d * (d * r)
            up_tau[k] += w_mean * tau
            up_rho[k] += w_m2 * rho
            sum_rho_all += new_rho
            sum_tau_all += abs(new_tau)
            negative_sum += new_rho if new_rho < 0.0 else 0.0
    return sum_rho_all + sum_tau_all, negative_sum


@njit(**JIT_VECTOR)
def backward_later_transposed(
    in_mean,
    in_var,
    g_tau,
    g_rho,
    out_mean,
    out_var,
    w_var,
    q_tau,
    q_rho,
    msg_tau,
    msg_rho,
    acc_tau,
    acc_rho,
    up_tau,
    up_rho,
    first_pass,
):
    """:func:`backward_later` for weight arrays stored (out, in): the same messages, with
    the sums to the inputs accumulated in ``up_*`` output by output."""
    if first_pass:
        size_sum, negative = _backward_later_columns(
            in_mean,
            in_var,
            g_tau,
            g_rho,
            out_mean,
            out_var,
            w_var,
            q_tau,
            q_rho,
            msg_tau,
            msg_rho,
            acc_tau,
            acc_rho,
            up_tau,
            up_rho,
            True,
        )
    else:
        size_sum, negative = _backward_later_columns(
            in_mean,
            in_var,
            g_tau,
            g_rho,
            out_mean,
            out_var,
            w_var,
            q_tau,
            q_rho,
            msg_tau,
            msg_rho,
            acc_tau,
            acc_rho,
            up_tau,
            up_rho,
            False,
        )
    return probes_suspect(size_sum, negative)

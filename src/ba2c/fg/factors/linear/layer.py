"""Vectorised sweeps of the Linear factor ``out_j = sum_k in_k W_kj + b_j`` (docs/algorithm.md §1.5:
Forward and Backward of the first and of later linear layers; the formulas per term are
those of :mod:`.scalar`; batched prediction is in :mod:`ba2c.fg.prediction`).

Every weight and bias has a Gaussian marginal. The functions here run the forward and the
backward message of one layer for one example; the training kernel chains them.

Arguments are named tuples of views of one layer (the kernel builds them from its
workspace): a :class:`Block` of parameters (a layer's weights, 2-D, or its biases, 1-D),
the layer's :class:`Outputs`, a later layer's :class:`Inputs` and the per-output
:class:`Columns` work space. In a :class:`Block`, ``msg_tau/msg_rho`` are this example's
stored messages to the parameters, ``q_tau/q_rho`` the current marginals,
``acc_tau/acc_rho`` the pass's running sum of the new messages (the batch message).
``moment_mean/moment_var`` cache the moments the forward sweep used (cavities in the
first layer and for biases, marginals for later-layer weights): the layer's marginals do
not change between its forward and its backward message for an example, so the backward
sweep reuses them. For a later layer's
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

Precision. The per-parameter arrays (messages, marginals, accumulators, cached moments)
are all float64 or all float32 (the network's ``precision``); the unit arrays are float64
either way. The loops compute in the parameters' type ``T`` (``q_rho.dtype.type``): unit
values are converted to ``T`` once per row or copied into ``T`` work space first, and
constants are written ``T(1.0)``, so a float32 network's loops run on float32 vectors
(8 lanes of AVX2 instead of 4). In float64 every such conversion is the identity.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from ...options import JIT_VECTOR, JIT_VECTOR_INLINE
from ...vecmath import prefetch_line


class Block(NamedTuple):
    """Views of one block of parameters: a layer's weights, (in, out) or, for the
    ``_transposed`` sweeps, (out, in), or its biases (1-D). All in the parameters' type;
    ``moment_mean`` is not read for a later layer's weights (module docstring)."""

    q_tau: np.ndarray
    q_rho: np.ndarray
    msg_tau: np.ndarray
    msg_rho: np.ndarray
    acc_tau: np.ndarray
    acc_rho: np.ndarray
    moment_mean: np.ndarray
    moment_var: np.ndarray


class Outputs(NamedTuple):
    """A layer's output units for one example: the forward message's moments
    ``mean/var`` and the message from above ``g_tau/g_rho``."""

    mean: np.ndarray
    var: np.ndarray
    g_tau: np.ndarray
    g_rho: np.ndarray


class Inputs(NamedTuple):
    """A later layer's input units for one example: the input marginal's moments
    ``mean/var`` and the sums ``up_tau/up_rho`` the backward sweep writes, the unfloored
    messages to the inputs."""

    mean: np.ndarray
    var: np.ndarray
    up_tau: np.ndarray
    up_rho: np.ndarray


class Columns(NamedTuple):
    """Per-output work space of the later-layer backward sweeps, in the parameters' type:
    ``one = 1 + rho_g var p``, ``tau = tau_g - rho_g mean p`` and ``rho = rho_g``, and the
    health probes' sums (:func:`health_probes`) over the layer's inputs, output by output:
    ``size`` of ``rho + |tau|``, ``negative`` of the negative ``rho``."""

    one: np.ndarray
    tau: np.ndarray
    rho: np.ndarray
    size: np.ndarray
    negative: np.ndarray


@njit(**JIT_VECTOR_INLINE)
def _store_message(block, p, tau, rho, first_pass):
    """Replace the example's message to entry ``p`` (an index or a ``(k, j)`` pair) of
    ``block``: ``q += new - old``; also add the new message to the pass accumulator
    ``acc`` (the batch message, docs/algorithm.md §1.8).

    Inlined into the loops (numba IR level). The old message is always loaded and replaced
    by the flat one in the first pass (``tau - 0.0`` is ``tau`` exactly): a select, where a
    branch would make LLVM emit both variants of the update as masked loads and stores."""
    old_tau = block.msg_tau[p]
    old_rho = block.msg_rho[p]
    if first_pass:
        old_tau = block.msg_tau.dtype.type(0.0)
        old_rho = block.msg_rho.dtype.type(0.0)
    block.q_tau[p] += tau - old_tau
    block.q_rho[p] += rho - old_rho
    block.msg_tau[p] = tau
    block.msg_rho[p] = rho
    block.acc_tau[p] += tau
    block.acc_rho[p] += rho


@njit(**JIT_VECTOR_INLINE)
def health_probes(tau, rho, zero):
    """Per-message terms of two sums that flag unhealthy messages cheaply in the loops:
    ``rho + |tau|`` (the sum is non-finite if any message is non-finite) and ``rho`` if
    negative, else ``zero`` (0 in the sums' type; the sum is negative if any precision
    is). The exact test (:func:`~ba2c.fg.gaussian.is_healthy`) costs several operations
    per message in the hottest loop, where two additions suffice; a false alarm (the first
    sum overflowing on huge but finite messages) is cleared by the kernel's exact search."""
    return rho + abs(tau), (rho if rho < zero else zero)


@njit(**JIT_VECTOR_INLINE)
def probes_suspect(size_sum, negative_sum):
    """Whether the sums of :func:`health_probes` flag a possibly unhealthy message."""
    return not ((size_sum < math.inf) & (negative_sum == 0.0))


@njit(**JIT_VECTOR)
def cavity_moments(block, first_pass):
    """Cavity ``q / m_i`` of every entry of ``block`` (1-D views) as ``(mean, var)`` into
    its ``moment_*`` (used for the first layer's weights and for every bias)."""
    q_tau, q_rho = block.q_tau, block.q_rho
    msg_tau, msg_rho = block.msg_tau, block.msg_rho
    moment_mean, moment_var = block.moment_mean, block.moment_var
    one = q_rho.dtype.type(1.0)
    if first_pass:
        for p in range(q_tau.size):
            var = one / q_rho[p]
            moment_var[p] = var
            moment_mean[p] = q_tau[p] * var
    else:
        for p in range(q_tau.size):
            var = one / (q_rho[p] - msg_rho[p])
            moment_var[p] = var
            moment_mean[p] = (q_tau[p] - msg_tau[p]) * var


@njit(**JIT_VECTOR)
def forward_first(x, moment_mean, moment_var, out_mean, out_var):
    """First layer, inputs are numbers; the weights' cavity moments (in, out) are in
    ``moment_*`` and ``out_*`` already hold the bias cavity.

    ``mean_j = sum_k x_k E[c_kj] + E[cb_j]``, ``var_j = sum_k x_k^2 Var[c_kj] + Var[cb_j]``.

    The forward sweeps take their few arrays as such: a :class:`Block` (eight views, of
    which they read two) made ``train_batch`` about 2 to 4% slower.
    """
    T = moment_var.dtype.type
    for k in range(x.size):
        xk = T(x[k])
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
    one = q_rho.dtype.type(1.0)
    for p in range(flat_rho.size):
        flat_var[p] = one / flat_rho[p]


@njit(**JIT_VECTOR)
def backward_bias(out, biases, first_pass):
    """Exact EP message to each bias through the sum factor (``a = 1``, bias cavity in
    ``biases.moment_*`` from the forward sweep).

    ``D = 1 + rho_g (var p - var c)``, ``rho = rho_g / D``,
    ``tau = (tau_g - rho_g (mean p - mean c)) / D``. Returns whether a message may be
    unhealthy (:func:`health_probes`).
    """
    T = biases.moment_var.dtype.type
    one = T(1.0)
    size_sum = T(0.0)
    negative_sum = T(0.0)
    for j in range(out.mean.size):
        rg = T(out.g_rho[j])
        inv_d = one / (one + rg * (T(out.var[j]) - biases.moment_var[j]))
        tau = (T(out.g_tau[j]) - rg * (T(out.mean[j]) - biases.moment_mean[j])) * inv_d
        rho = rg * inv_d
        _store_message(biases, j, tau, rho, first_pass)
        size, negative = health_probes(tau, rho, T(0.0))
        size_sum += size
        negative_sum += negative
    return probes_suspect(size_sum, negative_sum)


@njit(**JIT_VECTOR)
def backward_first(x, out, weights, first_pass):
    """First layer: exact EP with the cavities ``c`` of the forward sweep
    (docs/algorithm.md §1.5, backward, first layer). Weight views are (in, out).

    ``D = 1 + rho_g (var p - x^2 Var c)``, ``rho = x^2 rho_g / D``,
    ``tau = x (tau_g - rho_g (mean p - x E c)) / D``. Returns whether a message may be
    unhealthy (:func:`health_probes`). ``x`` is float64; the loop computes in the type of
    the other arrays (the kernel passes the layer's :class:`Outputs` as copies in that
    type).
    """
    moment_mean, moment_var = weights.moment_mean, weights.moment_var
    T = moment_var.dtype.type
    zero = T(0.0)
    one = T(1.0)
    size_sum = zero
    negative_sum = zero
    for k in range(x.size):
        xk = T(x[k])
        xk2 = xk * xk
        for j in range(out.mean.size):
            rg = out.g_rho[j]
            inv_d = one / (one + rg * (out.var[j] - xk2 * moment_var[k, j]))
            tau = xk * (out.g_tau[j] - rg * (out.mean[j] - xk * moment_mean[k, j])) * inv_d
            rho = xk2 * rg * inv_d
            _store_message(weights, (k, j), tau, rho, first_pass)
            size, negative = health_probes(tau, rho, zero)
            size_sum += size
            negative_sum += negative
    return probes_suspect(size_sum, negative_sum)


@njit(**JIT_VECTOR)
def forward_later(in_mean, in_var, q_tau, w_var, out_mean, out_var):
    """Later layer, Gaussian inputs: full weight marginals (in, out), given by ``q_tau``
    and their variances ``w_var`` (kept up to date by :func:`backward_later`, which computes
    them right after it changes the marginals; ``out_*`` hold the bias cavity; positional
    arguments as in :func:`forward_first`).

    ``mean_j = sum_k E[a_k] E[W_kj] + E[b_j]`` and
    ``var_j = sum_k (m2(a_k) m2(W_kj) - E[a_k]^2 E[W_kj]^2) + Var[b_j]``, evaluated in the
    cancellation-free form ``Var[a] m2(W) + E[a]^2 Var[W]``.
    """
    T = w_var.dtype.type
    for k in range(in_mean.size):
        a_mean = T(in_mean[k])
        a_var = T(in_var[k])
        a_mean2 = a_mean * a_mean
        for j in range(out_mean.size):
            var = w_var[k, j]
            mean = q_tau[k, j] * var
            out_mean[j] += a_mean * mean
            out_var[j] += a_var * (var + mean * mean) + a_mean2 * var


def _prefetch_row(next_tau, next_rho, k):
    """Fetch row ``k`` of the next example's messages to a later layer's weights (views
    (in, out) like the current ones) into the caches, for float32 weights; nothing for
    float64. While the current example's row is computed, the next one's lines arrive:
    in float32, where a row is half as long and computed in half the time, the loop
    otherwise waits for them (``benchmarks/train_batch_ab.py``); float64's loop was slower
    with the hints."""


@overload(_prefetch_row, inline="always")
def _prefetch_row_typed(next_tau, next_rho, k):
    if next_tau.dtype != types.float32:
        return lambda next_tau, next_rho, k: None

    def prefetch(next_tau, next_rho, k):
        row_tau = next_tau[k]
        row_rho = next_rho[k]
        for j in range(0, row_tau.size, 16):  # 16 float32 to a 64-byte line
            prefetch_line(row_tau, j)
            prefetch_line(row_rho, j)

    return prefetch


@njit(**JIT_VECTOR_INLINE)
def _backward_later_rows(ins, weights, c, first_pass, next_tau, next_rho):
    """The loops of :func:`backward_later`; ``first_pass`` is a constant at both call
    sites, so each variant compiles without its test (and the first pass without loading
    the stale messages). ``c`` holds the per-output terms (:class:`Columns`). Returns the
    probe sums.

    The probes are summed per output (``c.size``, ``c.negative``, vector loads and stores
    in the loop) and over the outputs once at the end: a running scalar sum would be
    reduced across the vector lanes at the end of every input's row, and each row's sum
    would wait for the row before it. ``next_*``: the next example's messages to these
    weights, fetched row by row (:func:`_prefetch_row`)."""
    in_mean, in_var, up_tau, up_rho = ins
    c_one, c_tau, g_rho, probe_size, probe_negative = c
    q_tau, q_rho = weights.q_tau, weights.q_rho
    msg_tau, msg_rho = weights.msg_tau, weights.msg_rho
    acc_tau, acc_rho = weights.acc_tau, weights.acc_rho
    w_var = weights.moment_var
    T = q_rho.dtype.type
    zero = T(0.0)
    one = T(1.0)
    for j in range(g_rho.size):
        probe_size[j] = zero
        probe_negative[j] = zero
    for k in range(in_mean.size):
        a_mean = T(in_mean[k])
        a_var = T(in_var[k])
        a_mean2 = a_mean * a_mean
        a_m2 = a_var + a_mean2
        sum_tau = zero
        sum_rho = zero
        _prefetch_row(next_tau, next_rho, k)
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
            r = one / (d * e)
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
            probe_size[j] += new_rho + abs(new_tau)
            probe_negative[j] += new_rho if new_rho < zero else zero
        up_tau[k] = sum_tau
        up_rho[k] = sum_rho
    size_sum = zero
    negative_sum = zero
    for j in range(g_rho.size):
        size_sum += probe_size[j]
        negative_sum += probe_negative[j]
    return size_sum, negative_sum


@njit(**JIT_VECTOR)
def backward_later(ins, out, weights, c, first_pass, next_tau, next_rho):
    """Later layer (docs/algorithm.md §1.5, backward, later layer). Weight views are
    (in, out).

    For each product term ``a_k W_kj`` with ``e = E[a]E[W]`` and ``v`` its variance
    (marginal moments: ``weights.moment_var`` as cached for the forward message, the mean
    ``q_tau moment_var``; the layer's marginal has not changed since),
    ``D = 1 + rho_g (var p - v)``: the message to the term is
    ``((tau_g - rho_g (mean p - e)) / D, rho_g / D)``; to ``W_kj`` it is
    ``(E[a_k] tau, m2(a_k) rho)``; to ``a_k`` the sum over ``j`` of
    ``(E[W_kj] tau, m2(W_kj) rho)``, written unfloored to ``ins.up_tau/up_rho[k]``.
    The new marginal is the cavity times the new message. Afterwards
    ``weights.moment_var`` holds the variances of the updated marginals. ``c`` is work
    space (:class:`Columns`, as long as the outputs). ``next_tau/next_rho`` are the next
    example's message views of the same weights (only fetched, in float32: see
    :func:`_prefetch_row`). Returns whether a message to the
    weights may be unhealthy (:func:`probes_suspect`: the sum of ``rho + |tau|`` and the
    sum of the negative ``rho``, summed per output as in :func:`_backward_later_rows`).
    """
    T = c.one.dtype.type
    for j in range(out.g_rho.size):
        rg = T(out.g_rho[j])
        c.one[j] = T(1.0) + rg * T(out.var[j])
        c.tau[j] = T(out.g_tau[j]) - rg * T(out.mean[j])
        c.rho[j] = rg
    if first_pass:
        size_sum, negative = _backward_later_rows(ins, weights, c, True, next_tau, next_rho)
    else:
        size_sum, negative = _backward_later_rows(ins, weights, c, False, next_tau, next_rho)
    return probes_suspect(size_sum, negative)


# --- Layers with few outputs, weights stored (out, in) ----------------------------------
# With (in, out) storage the inner loops run over the outputs; for a layer with a handful
# of outputs (a critic's or an actor's last layer) they are too short to vectorise and
# every weight pays a scalar loop's overhead. The training kernel stores such layers
# transposed, so that the inner loops run over the inputs instead.
#
# Why the loops below are not one body with those above: one body over an outer and an
# inner index (weight ``[o, i]``, with ``(k, j)`` either ``(o, i)`` or ``(i, o)`` by a
# storage order that is a constant at each call site, so numba compiles each order
# alone) changed the results in the last bits wherever a layer is stored transposed:
# of six short trainings (3-64-64-1 and 17-64-64-6 nets in float64 and float32,
# 5-64-64-9 in float64, 5-64-64-3 in float32) only the one without a transposed layer
# kept its results. Under the ``reassoc`` and ``contract`` flags LLVM orders some operations of
# the merged loops differently, so merging them would change every trained network.


@njit(**JIT_VECTOR)
def forward_later_transposed(in_mean, in_var, q_tau, w_var, out_mean, out_var):
    """:func:`forward_later` for weights stored (out, in)."""
    T = w_var.dtype.type
    for j in range(out_mean.size):
        sum_mean = T(0.0)
        sum_var = T(0.0)
        for k in range(in_mean.size):
            a_mean = T(in_mean[k])
            var = w_var[j, k]
            mean = q_tau[j, k] * var
            sum_mean += a_mean * mean
            sum_var += T(in_var[k]) * (var + mean * mean) + (a_mean * a_mean) * var
        out_mean[j] += sum_mean
        out_var[j] += sum_var


@njit(**JIT_VECTOR_INLINE)
def _backward_later_columns(ins, out, weights, first_pass):
    """The loops of :func:`backward_later_transposed` (``first_pass`` constant as in
    :func:`_backward_later_rows`); returns the probe sums. The sums to the inputs run in
    float64 (``ins.up_*``), the rest in the parameters' type ``T``."""
    in_mean, in_var, up_tau, up_rho = ins
    out_mean, out_var, g_tau, g_rho = out
    q_tau, q_rho = weights.q_tau, weights.q_rho
    msg_tau, msg_rho = weights.msg_tau, weights.msg_rho
    acc_tau, acc_rho = weights.acc_tau, weights.acc_rho
    w_var = weights.moment_var
    T = q_rho.dtype.type
    zero = T(0.0)
    one = T(1.0)
    sum_rho_all = zero
    sum_tau_all = zero
    negative_sum = zero
    for k in range(in_mean.size):
        up_tau[k] = up_tau.dtype.type(0.0)
        up_rho[k] = up_rho.dtype.type(0.0)
    for j in range(g_rho.size):
        rg = T(g_rho[j])
        c_one = T(1.0) + rg * T(out_var[j])
        c_tau = T(g_tau[j]) - rg * T(out_mean[j])
        for k in range(in_mean.size):
            a_mean = T(in_mean[k])
            a_var = T(in_var[k])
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
            r = one / (d * e)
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
            negative_sum += new_rho if new_rho < zero else zero
    return sum_rho_all + sum_tau_all, negative_sum


@njit(**JIT_VECTOR)
def backward_later_transposed(ins, out, weights, first_pass):
    """:func:`backward_later` for weight views stored (out, in): the same messages, with
    the sums to the inputs accumulated in ``ins.up_*`` output by output."""
    if first_pass:
        size_sum, negative = _backward_later_columns(ins, out, weights, True)
    else:
        size_sum, negative = _backward_later_columns(ins, out, weights, False)
    return probes_suspect(size_sum, negative)

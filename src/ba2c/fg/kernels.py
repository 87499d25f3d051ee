"""The compiled sequential-EP training kernel: one call per ``train_batch``
(docs/algorithm.md §1.8), in which every pass over every example runs without returning to
Python.

The kernel's arguments are four named tuples (numba compiles attribute access on them to
plain field loads), so an array cannot be passed in the wrong position; the backward
factor functions it calls take named tuples of one layer's views in the same way
(:class:`~.factors.linear.Block`, :class:`~.factors.linear.Outputs`,
:class:`~.factors.linear.Inputs`, :class:`~.factors.linear.Columns`):

- :class:`Layout`, the network, flat so that any depth works in one compiled function:
  ``dims[0..L]`` the input size, then each linear layer's output size; ``w_off[l]``,
  ``b_off[l]`` the offsets of layer ``l``'s weights (row-major ``[in, out]``) and bias in
  every parameter vector (length ``P``); ``unit_off[l]`` the offset of layer ``l``'s
  outputs in every per-unit vector (length ``U``; layer ``l >= 1`` reads its input from
  the units of layer ``l - 1``); ``leak[l]`` the slope of the LeakyReLU after layer ``l``,
  or ``NaN`` when the layer's output feeds the next layer (or the regression) directly;
  ``transposed[l]`` is 1 if layer ``l``'s weights are stored ``[out, in]`` instead
  (:func:`transposed_layers`: later layers with few outputs; :func:`kernel_order` maps
  the kernel's parameter order to the network's).
- :class:`Messages`, the per-example state: ``params[i, 0/1]`` (tau/rho) is example ``i``'s
  last message to every parameter, ``units[i, 0/1]`` what each later layer last sent back
  to its input for this example (the ``g`` a LeakyReLU reads in its forward message). In
  the first pass both are treated as flat without being read, so they need no reset.
- :class:`Marginals`: the batch prior, the running marginal ``q``, the batch message being
  accumulated and the marginal after every pass.
- :class:`Scratch`: named work vectors, the statistics counters (:data:`STAT_NAMES`) and
  the health record.

Precision (:data:`PRECISIONS`). In a ``float32`` workspace the per-parameter arrays of the
sweeps (the per-example message rows, the running marginal ``q``, the batch message being
accumulated and the cached moments) are float32 and the loops compute in float32
(:mod:`.factors.linear.layer`); the prior, the marginal after every pass and so the new
posterior stay float64: at the end of each pass the marginal is ``prior + batch``
summed in float64 (the posterior's natural-parameter sums across batches, whose
precision grows with every batch, never pass through float32), and ``q`` restarts from
it. The health checks read the float32 messages and the float64 marginals. The per-unit
arrays (the layers' output moments, the LeakyReLU messages, the messages to the inputs) are
in the workspace's type as well, and the LeakyReLU layer computes in their type
(:mod:`.factors.leaky_relu.layer`; its float32 backward messages are recomputed in float64
where float32 cannot resolve them). The LeakyReLU between the last linear layer and the
regression factor, one unit per output, is computed in float64 in both.

Memory layout (:func:`allocate_workspace`): the per-parameter streams of the hot loops
(the example's two message rows, ``q``, the batch message and the cached moments) start at
distinct offsets modulo 4096 bytes. Streams at equal offsets modulo 4 KiB make the CPU
mistake loads for dependants of earlier stores ("4K aliasing") and stall the later-layer
backward loop, which loads and stores these streams in every iteration.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .factors.leaky_relu import (
    Units,
    backward_message,
    backward_messages_floored,
    forward_messages,
)
from .factors.linear import (
    Block,
    Columns,
    Inputs,
    Outputs,
    backward_bias,
    backward_first,
    backward_later,
    backward_later_transposed,
    cavity_moments,
    forward_first,
    forward_later,
    forward_later_transposed,
    marginal_variances,
)
from .factors.regression import regression_message
from .gaussian import floor_precision, is_healthy
from .options import JIT, JIT_INLINE, JIT_NO_REFCOUNT, MIN_PRECISION

#: Names of the ``stats`` counters written by :func:`train_batch_kernel`, in index order:
#: the LeakyReLU forward branch codes 0..4 and backward branch codes 0..3 (as in
#: :mod:`.factors.leaky_relu`), the backward messages raised to the precision floor, and
#: the later-layer input marginals / messages to inputs floored. The network's
#: ``BatchResult.counts`` and the agent's metrics use these names.
STAT_NAMES = (
    "fwd_tilted",
    "fwd_fallback_normaliser",
    "fwd_fallback_nan",
    "fwd_fallback_precision",
    "fwd_flat_backward",
    "bwd_normal",
    "bwd_clamped",
    "bwd_flat_nonfinite",
    "bwd_flat_weak_negative",
    "bwd_floored",
    "input_floored",
)
NUM_STATS = len(STAT_NAMES)
STAT_FWD_BRANCH = STAT_NAMES.index("fwd_tilted")  # 5 counters, codes 0..4
STAT_BWD_BRANCH = STAT_NAMES.index("bwd_normal")  # 4 counters, codes 0..3
STAT_BWD_FLOORED = STAT_NAMES.index("bwd_floored")
STAT_INPUT_FLOORED = STAT_NAMES.index("input_floored")
#: The LeakyReLU fallbacks of docs/algorithm.md §1.6 (forward: prediction formula; backward: clamped
#: precision or flat message).
FALLBACK_STATS = (
    "fwd_fallback_normaliser",
    "fwd_fallback_nan",
    "fwd_fallback_precision",
    "bwd_clamped",
    "bwd_flat_nonfinite",
    "bwd_flat_weak_negative",
)
#: The precision floors of docs/algorithm.md §1.10.
FLOOR_STATS = ("bwd_floored", "input_floored")


def stats_to_counts(stats: np.ndarray) -> dict[str, int]:
    """The ``stats`` counters as ``{name: count}`` (names of :data:`STAT_NAMES`)."""
    return {name: int(stats[index]) for index, name in enumerate(STAT_NAMES)}


#: ``health[0]`` codes written by :func:`train_batch_kernel`.
HEALTH_OK, HEALTH_BAD_MESSAGE, HEALTH_BAD_MARGINAL = 0, 1, 2


class Layout(NamedTuple):
    """The network's shape (module docstring); int64 arrays except ``leak``."""

    dims: np.ndarray
    w_off: np.ndarray
    b_off: np.ndarray
    unit_off: np.ndarray
    leak: np.ndarray
    transposed: np.ndarray


#: Later layers with fewer outputs than this are stored transposed in the kernel
#: (:mod:`.factors.linear.layer`: their inner loops then run over the inputs).
TRANSPOSE_BELOW = 8


def transposed_layers(dims: np.ndarray) -> np.ndarray:
    """``Layout.transposed`` for layer sizes ``dims``: 1 for each later layer with fewer
    than :data:`TRANSPOSE_BELOW` outputs."""
    flags = [int(layer > 0 and dims[layer + 1] < TRANSPOSE_BELOW) for layer in range(len(dims) - 1)]
    return np.asarray(flags, dtype=np.int64)


def kernel_order(
    dims: np.ndarray, w_off: np.ndarray, transposed: np.ndarray, num_params: int
) -> np.ndarray | None:
    """Where the kernel's parameter ``i`` is in the network's flat order: ``kernel =
    flat[order]`` and ``flat[order] = kernel``; ``None`` if the orders are the same
    (no transposed layer has more than one output)."""
    order = np.arange(num_params)
    changed = False
    for layer in range(len(w_off)):
        n_in, n_out = int(dims[layer]), int(dims[layer + 1])
        if transposed[layer] and n_out > 1:
            w = slice(int(w_off[layer]), int(w_off[layer]) + n_in * n_out)
            order[w] = order[w].reshape(n_in, n_out).T.ravel()
            changed = True
    return order if changed else None


class Messages(NamedTuple):
    """Per-example state: ``params`` (n, 2, >= P) and ``units`` (n, 2, >= U); index 0 of
    the middle axis is tau, 1 is rho."""

    params: np.ndarray
    units: np.ndarray


class Marginals(NamedTuple):
    """``prior_*`` (P,) the batch prior (read only); ``q_*`` (P,) the running marginal,
    the new posterior on return; ``batch_*`` (P,) the batch message; ``pass_*``
    (num_iterations, P) the marginal after each pass."""

    prior_tau: np.ndarray
    prior_rho: np.ndarray
    q_tau: np.ndarray
    q_rho: np.ndarray
    batch_tau: np.ndarray
    batch_rho: np.ndarray
    pass_tau: np.ndarray
    pass_rho: np.ndarray


class Scratch(NamedTuple):
    """Work space of one example's sweeps, the counters and the health record.

    ``moment_mean/moment_var`` (P,): the moments the forward sweep used, reused by the
    backward sweep (:mod:`.factors.linear.layer`). Per unit (U,): ``out_*`` each layer's
    output moments, ``in_*`` each later layer's input marginal, ``g_*`` the messages
    arriving at each layer's outputs from above, ``up_*`` a later layer's unfloored
    messages to its inputs, ``f_*`` each layer's output moments as a message (the
    LeakyReLU input ``f``, computed in the forward sweep and reused by the backward one).
    Per unit of one layer (widest layer): ``lr_*`` the LeakyReLU's other input ``g`` and
    its outputs ``h``; ``col_*`` the per-output terms of
    :func:`~.factors.linear.backward_later` (its :class:`~.factors.linear.Columns`), and
    ``t_*`` copies of one layer's output moments and messages from above for the loops
    over its weights (also the accumulators of the forward sums); ``col_*`` and ``t_*``
    are in the parameters' type. ``stats`` (NUM_STATS,) int64 counters;
    ``health`` (4,) int64 ``(status, pass, example, parameter index)``.
    """

    moment_mean: np.ndarray
    moment_var: np.ndarray
    out_mean: np.ndarray
    out_var: np.ndarray
    in_mean: np.ndarray
    in_var: np.ndarray
    g_tau: np.ndarray
    g_rho: np.ndarray
    up_tau: np.ndarray
    up_rho: np.ndarray
    f_tau: np.ndarray
    f_rho: np.ndarray
    lr_g_tau: np.ndarray
    lr_g_rho: np.ndarray
    lr_h_tau: np.ndarray
    lr_h_rho: np.ndarray
    col_one: np.ndarray
    col_tau: np.ndarray
    col_rho: np.ndarray
    col_size: np.ndarray
    col_negative: np.ndarray
    t_out_mean: np.ndarray
    t_out_var: np.ndarray
    t_g_tau: np.ndarray
    t_g_rho: np.ndarray
    stats: np.ndarray
    health: np.ndarray


_PAGE = 4096

#: The ``precision`` settings of a network and the type of its per-parameter sweeps.
PRECISIONS = {"float64": np.float64, "float32": np.float32}


def _aligned_empty(shape: tuple[int, ...], phase: int, dtype: type = np.float64) -> np.ndarray:
    """Empty C-contiguous array whose data starts ``phase`` bytes (a multiple of the
    item size) after a 4 KiB boundary."""
    size = int(np.prod(shape))
    itemsize = np.dtype(dtype).itemsize
    buffer = np.empty(size + _PAGE // itemsize, dtype=dtype)
    start = ((phase - buffer.ctypes.data) % _PAGE) // itemsize
    return buffer[start : start + size].reshape(shape)


def _row_stride(length: int, itemsize: int = 8) -> int:
    """A row length >= ``length`` whose size in bytes is 512 modulo 4096: consecutive rows
    then start 512 bytes apart modulo 4 KiB."""
    return length + (512 // itemsize - length) % (_PAGE // itemsize)


def allocate_workspace(
    num_params: int,
    num_units: int,
    width: int,
    num_examples: int,
    dtype: type = np.float64,
) -> tuple[Messages, Scratch, np.ndarray]:
    """Per-example messages, scratch and the arena of the per-parameter vectors (rows:
    ``q_tau, q_rho, batch_tau, batch_rho``, taken by :func:`marginals_for`), laid out so
    that the streams of the hot loops do not alias modulo 4 KiB: message rows start at
    multiples of 512 bytes, the arena's rows at 256 + multiples of 512. ``dtype`` is the
    type of the per-parameter arrays (float64 or float32, module docstring)."""
    itemsize = np.dtype(dtype).itemsize
    stride = _row_stride(num_params, itemsize)
    params = _aligned_empty((num_examples, 2, stride), 0, dtype)
    units = _aligned_empty((num_examples, 2, _row_stride(num_units, itemsize)), 128, dtype)
    arena = _aligned_empty((6, stride), 256, dtype)
    unit_rows = np.empty((10, num_units), dtype=dtype)
    layer_rows = np.empty((4, width), dtype=dtype)
    column_rows = np.empty((9, width), dtype=dtype)
    scratch = Scratch(
        arena[4, :num_params],
        arena[5, :num_params],
        *unit_rows,
        *layer_rows,
        *column_rows,
        np.zeros(NUM_STATS, dtype=np.int64),
        np.zeros(4, dtype=np.int64),
    )
    return Messages(params, units), scratch, arena


def marginals_for(
    arena: np.ndarray, prior_tau: np.ndarray, prior_rho: np.ndarray, num_iterations: int
) -> Marginals:
    """The :class:`Marginals` of one batch: ``q`` and the batch message in the arena of
    :func:`allocate_workspace` (in its type), fresh float64 arrays for the marginal after
    each pass."""
    num_params = prior_tau.size
    return Marginals(
        prior_tau,
        prior_rho,
        arena[0, :num_params],
        arena[1, :num_params],
        arena[2, :num_params],
        arena[3, :num_params],
        np.empty((num_iterations, num_params)),
        np.empty((num_iterations, num_params)),
    )


@njit(**JIT)
def _first_unhealthy(tau, rho, allow_flat):
    """Index of the first entry that is not :func:`~.gaussian.is_healthy`, else -1.

    The common case (all healthy) is one vectorised count without early exit; only a
    failure pays for the search."""
    num_bad = 0
    for p in range(tau.size):
        num_bad += 0 if is_healthy(tau[p], rho[p], allow_flat) else 1
    if num_bad == 0:
        return -1
    for p in range(tau.size):
        if not is_healthy(tau[p], rho[p], allow_flat):
            return p
    return -1


@njit(**JIT_INLINE)
def _floor_where_needed(tau, rho):
    """:func:`~.gaussian.floor_precision` at ``MIN_PRECISION`` in place, only for the
    entries it changes: the vector loops store the raw messages and call this only if
    some need the floor, so the floor's division is not paid for every unit."""
    min_rho = rho.dtype.type(MIN_PRECISION)
    for p in range(rho.size):
        if not rho[p] >= min_rho:
            tau[p], rho[p] = floor_precision(tau[p], rho[p], min_rho)


@njit(**JIT_INLINE)
def _typed_copies(a, b, a_work, b_work):
    """``a, b`` (unit views) copied into the first ``a.size`` entries of the work rows
    ``a_work, b_work`` (in the parameters' type); returns those views."""
    n = a.size
    for j in range(n):
        a_work[j] = a[j]
        b_work[j] = b[j]
    return a_work[:n], b_work[:n]


@njit(**JIT_INLINE)
def _copy_back(a, b, a_out, b_out):
    """``a_out[:] = a`` and ``b_out[:] = b`` (the sums of :func:`_typed_copies`' rows)."""
    for j in range(a.size):
        a_out[j] = a[j]
        b_out[j] = b[j]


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
    return flat[w0 : w0 + n_in * n_out].reshape((n_in, n_out))


@njit(**JIT_INLINE)
def _flat_block(q, m_tau, m_rho, sc, b):
    """The :class:`~.factors.linear.Block` of the parameters in slice ``b`` (a layer's
    biases, or the first layer's weights as a flat vector): the marginals and the batch
    message of ``q``, the example's messages ``m_*``, the cached moments of ``sc``."""
    return Block(
        q.q_tau[b],
        q.q_rho[b],
        m_tau[b],
        m_rho[b],
        q.batch_tau[b],
        q.batch_rho[b],
        sc.moment_mean[b],
        sc.moment_var[b],
    )


@njit(**JIT_INLINE)
def _weight_block(q, m_tau, m_rho, sc, w0, rows, cols):
    """The :class:`~.factors.linear.Block` of one layer's weights as (rows, cols) views:
    (in, out), or (out, in) for a transposed layer."""
    return Block(
        _weights(q.q_tau, w0, rows, cols),
        _weights(q.q_rho, w0, rows, cols),
        _weights(m_tau, w0, rows, cols),
        _weights(m_rho, w0, rows, cols),
        _weights(q.batch_tau, w0, rows, cols),
        _weights(q.batch_rho, w0, rows, cols),
        _weights(sc.moment_mean, w0, rows, cols),
        _weights(sc.moment_var, w0, rows, cols),
    )


@njit(**JIT_INLINE)
def _inputs(layout, sc, layer):
    """The :class:`~.factors.linear.Inputs` of later layer ``layer``: the input marginal
    ``sc.in_*`` of the units of layer ``layer - 1``, the messages back in ``sc.up_*``."""
    ui = layout.unit_off[layer - 1]
    ins = slice(ui, ui + layout.dims[layer])
    return Inputs(sc.in_mean[ins], sc.in_var[ins], sc.up_tau, sc.up_rho)


@njit(**JIT)
def _forward_example(x, first_pass, layout, q, m_tau, m_rho, back_tau, back_rho, sc):
    """Forward sweep of one example: fills each layer's output moments ``sc.out_*`` and
    each later layer's input marginal ``sc.in_*`` (forward message times the cached
    message back, precision floored). ``m_*`` and ``back_*`` are the example's rows of
    :class:`Messages`, ``q`` the :class:`Marginals`."""
    dims = layout.dims
    num_layers = dims.size - 1
    stats = sc.stats
    for layer in range(num_layers):
        n_in = dims[layer]
        n_out = dims[layer + 1]
        w0 = layout.w_off[layer]
        b0 = layout.b_off[layer]
        b = slice(b0, b0 + n_out)
        uo = layout.unit_off[layer]
        o_mean = sc.out_mean[uo : uo + n_out]
        o_var = sc.out_var[uo : uo + n_out]
        cavity_moments(_flat_block(q, m_tau, m_rho, sc, b), first_pass)
        for j in range(n_out):
            o_mean[j] = sc.moment_mean[b0 + j]
            o_var[j] = sc.moment_var[b0 + j]
        if layer == 0:
            cavity_moments(
                _flat_block(q, m_tau, m_rho, sc, slice(w0, w0 + n_in * n_out)), first_pass
            )
            t_mean, t_var = _typed_copies(o_mean, o_var, sc.t_out_mean, sc.t_out_var)
            forward_first(
                x,
                _weights(sc.moment_mean, w0, n_in, n_out),
                _weights(sc.moment_var, w0, n_in, n_out),
                t_mean,
                t_var,
            )
            _copy_back(t_mean, t_var, o_mean, o_var)
        elif layout.transposed[layer]:
            ui = layout.unit_off[layer - 1]
            forward_later_transposed(
                sc.in_mean[ui : ui + n_in],
                sc.in_var[ui : ui + n_in],
                _weights(q.q_tau, w0, n_out, n_in),
                _weights(sc.moment_var, w0, n_out, n_in),
                o_mean,
                o_var,
            )
        else:
            ui = layout.unit_off[layer - 1]
            t_mean, t_var = _typed_copies(o_mean, o_var, sc.t_out_mean, sc.t_out_var)
            forward_later(
                sc.in_mean[ui : ui + n_in],
                sc.in_var[ui : ui + n_in],
                _weights(q.q_tau, w0, n_in, n_out),
                _weights(sc.moment_var, w0, n_in, n_out),
                t_mean,
                t_var,
            )
            _copy_back(t_mean, t_var, o_mean, o_var)
        if layer == num_layers - 1:
            break
        alpha = layout.leak[layer]
        f_tau = sc.f_tau[uo : uo + n_out]
        f_rho = sc.f_rho[uo : uo + n_out]
        g_tau = sc.lr_g_tau[:n_out]
        g_rho = sc.lr_g_rho[:n_out]
        h_tau = sc.lr_h_tau[:n_out]
        h_rho = sc.lr_h_rho[:n_out]
        T = o_var.dtype.type
        min_rho = T(MIN_PRECISION)
        for j in range(n_out):
            f_rho[j] = T(1.0) / o_var[j]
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
            forward_messages(
                Units(f_tau, f_rho),
                Units(g_tau, g_rho),
                alpha,
                Units(h_tau, h_rho),
                stats[STAT_FWD_BRANCH : STAT_FWD_BRANCH + 5],
            )
        a_mean = sc.in_mean[uo : uo + n_out]
        a_var = sc.in_var[uo : uo + n_out]
        # The floor's division is paid only where it applies: a second pass for those.
        num_floored = 0
        num_to_floor = 0
        for j in range(n_out):
            a_rho = h_rho[j] + g_rho[j]
            num_floored += 1 if a_rho < min_rho else 0
            num_to_floor += 0 if a_rho >= min_rho else 1
            a_var[j] = T(1.0) / a_rho
            a_mean[j] = (h_tau[j] + g_tau[j]) * a_var[j]
        stats[STAT_INPUT_FLOORED] += num_floored
        if num_to_floor > 0:
            for j in range(n_out):
                a_tau, a_rho = floor_precision(h_tau[j] + g_tau[j], h_rho[j] + g_rho[j], min_rho)
                a_var[j] = T(1.0) / a_rho
                a_mean[j] = a_tau / a_rho


@njit(**JIT)
def _lrelu_backward_floored(f_mean, f_var, g_tau, g_rho, alpha, stats):
    """LeakyReLU backward message to z (``f`` given as moments), floored and counted."""
    f_rho = 1.0 / np.float64(f_var)
    tau, rho, branch = backward_message(np.float64(f_mean) * f_rho, f_rho, g_tau, g_rho, alpha)
    stats[STAT_BWD_BRANCH + branch] += 1
    if rho < MIN_PRECISION:
        stats[STAT_BWD_FLOORED] += 1
    return floor_precision(tau, rho, MIN_PRECISION)


@njit(**JIT)
def _backward_example(
    x, y, y_std, beta2, first_pass, layout, q, m_tau, m_rho, back_tau, back_rho, sc, next_m
):
    """Backward sweep of one example: regression message, then each layer from the top,
    replacing the example's weight/bias messages in the marginals at once (and adding
    them to the batch message). Returns whether a message it sent may be unhealthy (cheap
    probes of the linear factors; the caller checks exactly). ``next_m`` is the next
    example's row pair of :class:`Messages` ``params`` (tau, rho), which the later layers'
    sweeps fetch into the caches as they go (:func:`~.factors.linear.backward_later`)."""
    suspect = False
    dims = layout.dims
    stats = sc.stats
    num_layers = dims.size - 1
    top = num_layers - 1
    u0 = layout.unit_off[top]
    alpha = layout.leak[top]
    for j in range(dims[num_layers]):
        tau, rho = regression_message(y[j], y_std[j], beta2)
        if not math.isnan(alpha):
            # A LeakyReLU between the last linear layer and the regression factor.
            tau, rho = _lrelu_backward_floored(
                sc.out_mean[u0 + j], sc.out_var[u0 + j], tau, rho, alpha, stats
            )
        sc.g_tau[u0 + j] = tau
        sc.g_rho[u0 + j] = rho
    for layer in range(top, -1, -1):
        n_in = dims[layer]
        n_out = dims[layer + 1]
        w0 = layout.w_off[layer]
        b = slice(layout.b_off[layer], layout.b_off[layer] + n_out)
        u = slice(layout.unit_off[layer], layout.unit_off[layer] + n_out)
        out = Outputs(sc.out_mean[u], sc.out_var[u], sc.g_tau[u], sc.g_rho[u])
        suspect |= backward_bias(out, _flat_block(q, m_tau, m_rho, sc, b), first_pass)
        if layer == 0:
            t_g_tau, t_g_rho = _typed_copies(out.g_tau, out.g_rho, sc.t_g_tau, sc.t_g_rho)
            t_mean, t_var = _typed_copies(out.mean, out.var, sc.t_out_mean, sc.t_out_var)
            suspect |= backward_first(
                x,
                Outputs(t_mean, t_var, t_g_tau, t_g_rho),
                _weight_block(q, m_tau, m_rho, sc, w0, n_in, n_out),
                first_pass,
            )
            break
        inputs = _inputs(layout, sc, layer)
        if layout.transposed[layer]:
            weights = _weight_block(q, m_tau, m_rho, sc, w0, n_out, n_in)
            suspect |= backward_later_transposed(inputs, out, weights, first_pass)
        else:
            weights = _weight_block(q, m_tau, m_rho, sc, w0, n_in, n_out)
            columns = Columns(
                sc.col_one[:n_out],
                sc.col_tau[:n_out],
                sc.col_rho[:n_out],
                sc.col_size[:n_out],
                sc.col_negative[:n_out],
            )
            suspect |= backward_later(
                inputs,
                out,
                weights,
                columns,
                first_pass,
                _weights(next_m[0], w0, n_in, n_out),
                _weights(next_m[1], w0, n_in, n_out),
            )
        ui = layout.unit_off[layer - 1]
        ins = slice(ui, ui + n_in)
        alpha = layout.leak[layer - 1]
        to_input_tau = back_tau[ins]
        to_input_rho = back_rho[ins]
        min_rho = sc.up_rho.dtype.type(MIN_PRECISION)
        num_floored = 0
        num_to_floor = 0
        for k in range(n_in):
            r = sc.up_rho[k]
            num_floored += 1 if r < min_rho else 0
            num_to_floor += 0 if r >= min_rho else 1
            to_input_tau[k] = sc.up_tau[k]
            to_input_rho[k] = r
        stats[STAT_INPUT_FLOORED] += num_floored
        if num_to_floor > 0:
            _floor_where_needed(to_input_tau, to_input_rho)
        if math.isnan(alpha):
            for k in range(n_in):
                sc.g_tau[ui + k] = to_input_tau[k]
                sc.g_rho[ui + k] = to_input_rho[k]
        else:
            stats[STAT_BWD_FLOORED] += backward_messages_floored(
                Units(sc.f_tau[ins], sc.f_rho[ins]),
                Units(to_input_tau, to_input_rho),
                alpha,
                Units(sc.g_tau[ins], sc.g_rho[ins]),
                stats[STAT_BWD_BRANCH : STAT_BWD_BRANCH + 4],
            )
    return suspect


@njit(**JIT_NO_REFCOUNT)
def train_batch_kernel(X, Y, Y_std, order, num_iterations, beta2, layout, messages, q, sc):
    """Sequential EP over one batch (docs/algorithm.md §1.8).

    ``layout`` a :class:`Layout`, ``messages`` the :class:`Messages` (at least n rows),
    ``q`` the :class:`Marginals`, ``sc`` the :class:`Scratch`. On return ``q.pass_*[-1]``
    is the new posterior marginal (``q.q_*`` too, in the workspace's type), ``q.batch_*``
    the batch's message (product of the final pass's per-example messages, without the
    prior), ``q.pass_*[t]`` the marginal after pass ``t``. Every pass visits the rows in
    ``order``. Each new message is also added to ``q.batch_*`` as it is written, so at
    the end of a pass that is the product of all per-example messages and the marginals
    are recomputed as ``prior * batch`` (removes drift) without another sweep over the
    stored messages. ``sc.stats`` is added to.

    The kernel allocates nothing, so it is compiled without reference counting (every
    array view would otherwise cost two atomic operations in the hot loop).

    Numerical health: after each example the messages it sent are checked (finite,
    precision >= 0; probed cheaply as they are written, searched exactly if flagged), and
    after each pass the marginals (finite, precision > 0). At the first problem the kernel
    stops and writes ``sc.health = (status, pass, example, parameter index)``; ``q.q_*``
    are then incomplete and must be discarded.
    """
    n = X.shape[0]
    num_params = q.prior_tau.size
    health = sc.health
    for p in range(num_params):
        q.q_tau[p] = q.prior_tau[p]
        q.q_rho[p] = q.prior_rho[p]
    _refresh_marginal_variances(layout.dims, layout.w_off, q.q_rho, sc.moment_var)
    for it in range(num_iterations):
        first_pass = it == 0
        q.batch_tau[:] = 0.0
        q.batch_rho[:] = 0.0
        for pos in range(n):
            i = order[pos]
            m_tau = messages.params[i, 0, :num_params]
            m_rho = messages.params[i, 1, :num_params]
            back_tau = messages.units[i, 0]
            back_rho = messages.units[i, 1]
            _forward_example(X[i], first_pass, layout, q, m_tau, m_rho, back_tau, back_rho, sc)
            suspect = _backward_example(
                X[i],
                Y[i],
                Y_std[i],
                beta2,
                first_pass,
                layout,
                q,
                m_tau,
                m_rho,
                back_tau,
                back_rho,
                sc,
                # every pass visits the rows in the same order: after the last, the first
                messages.params[order[(pos + 1) % n]],
            )
            bad = _first_unhealthy(m_tau, m_rho, True) if suspect else -1
            if bad >= 0:
                health[0], health[1], health[2], health[3] = HEALTH_BAD_MESSAGE, it, i, bad
                return
        for p in range(num_params):
            # in float64 whatever the workspace's type (module docstring)
            tau = q.prior_tau[p] + q.batch_tau[p]
            rho = q.prior_rho[p] + q.batch_rho[p]
            q.pass_tau[it, p] = tau
            q.pass_rho[it, p] = rho
            q.q_tau[p] = tau
            q.q_rho[p] = rho
        bad = _first_unhealthy(q.pass_tau[it], q.pass_rho[it], False)
        if bad >= 0:
            health[0], health[1], health[2], health[3] = HEALTH_BAD_MARGINAL, it, -1, bad
            return
        _refresh_marginal_variances(layout.dims, layout.w_off, q.q_rho, sc.moment_var)

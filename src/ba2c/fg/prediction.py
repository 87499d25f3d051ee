"""Batched moment propagation through the posterior marginals (docs/algorithm.md §1.4).

Each Linear layer maps input moments ``(E[a], Var[a])`` to output moments
``E[a] E[W] + E[b]`` and ``Var[a] m2(W) + E[a]^2 Var[W] + Var[b]`` with
``m2(W) = Var[W] + E[W]^2`` (the numerically stable form of ``m2(a) m2(W) - E[a]^2 E[W]^2``);
an optional LeakyReLU then replaces them by the moments of its output. The products with the
weight matrices are BLAS matrix products; everything element-wise that follows them (bias,
activation, the squared means the next layer needs, the predictive std and its finiteness)
is one compiled pass per layer, and the layers' intermediate arrays are reused between calls
(:class:`PredictionBuffers`): a prediction allocates little more than its result.

The weight moments depend only on the posterior, so :class:`~ba2c.fg.network.FactorGraphNet`
computes them once (:func:`layer_moments`) and reuses them until the posterior changes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .factors.leaky_relu.layer import predict_moments_vectorised
from .options import JIT, JIT_CONTRACT


class LayerMoments(NamedTuple):
    """Posterior moments of one Linear layer, C-contiguous: weights (in, out), biases (out,).
    ``w_second`` is ``m2(W) = Var[W] + E[W]^2``."""

    w_mean: np.ndarray
    w_var: np.ndarray
    w_second: np.ndarray
    b_mean: np.ndarray
    b_var: np.ndarray


def layer_moments(
    tau: np.ndarray, rho: np.ndarray, dims: np.ndarray, w_off: np.ndarray, b_off: np.ndarray
) -> list[LayerMoments]:
    """Moments of every Linear layer from the flat natural parameters ``(tau, rho)``."""
    var = 1.0 / rho
    mean = tau * var
    layers = []
    for layer in range(len(w_off)):
        n_in, n_out = int(dims[layer]), int(dims[layer + 1])
        w = slice(int(w_off[layer]), int(w_off[layer]) + n_in * n_out)
        b = slice(int(b_off[layer]), int(b_off[layer]) + n_out)
        w_mean = mean[w].reshape(n_in, n_out)
        w_var = var[w].reshape(n_in, n_out)
        layers.append(LayerMoments(w_mean, w_var, w_var + w_mean * w_mean, mean[b], var[b]))
    return layers


@njit(**JIT_CONTRACT)
def finish_layer(mean, var, var_extra, b_mean, b_var, alpha, mean_sq, scratch):
    """Complete a layer's output moments in place (2-D C-contiguous arrays).

    ``mean`` holds ``E[a] E[W]`` and becomes the output mean; ``var`` holds
    ``Var[a] m2(W)``, ``var_extra`` is added to it if it has any rows (``E[a]^2 Var[W]``
    of a layer with Gaussian inputs), then the bias moments. A finite ``alpha`` applies
    the LeakyReLU moments (:func:`~ba2c.fg.factors.leaky_relu.predict_moments_vectorised`,
    branch-free so the loop vectorises).
    ``mean_sq`` (same shape, or no rows) receives the squared output means.

    ``scratch`` (same shape, or no rows; may be ``var_extra``, which is read first) is work
    space: with it and ``mean_sq`` the activation runs as two passes over the whole array,
    the standard deviations and ``mean / std`` first, then the moments. The loop of the
    moments is limited by the latency of its dependency chain, which the first pass
    shortens (a square root and a division), and long loops over all units cost less
    than one short loop per row. The results are the same as one pass per row.
    """
    n, n_out = mean.shape
    with_extra = var_extra.shape[0] > 0
    with_square = mean_sq.shape[0] > 0
    activate = not math.isnan(alpha)
    for i in range(n):
        row_mean = mean[i]
        row_var = var[i]
        if with_extra:
            row_extra = var_extra[i]
            for j in range(n_out):
                row_var[j] = row_var[j] + row_extra[j]
        for j in range(n_out):
            row_mean[j] = row_mean[j] + b_mean[j]
            row_var[j] = row_var[j] + b_var[j]
    if activate and with_square and scratch.shape[0] > 0:
        flat_mean = mean.reshape(-1)
        flat_var = var.reshape(-1)
        flat_sd = scratch.reshape(-1)
        flat_t = mean_sq.reshape(-1)
        for p in range(flat_mean.size):
            sd = math.sqrt(flat_var[p])
            flat_sd[p] = sd
            flat_t[p] = flat_mean[p] / sd
        for p in range(flat_mean.size):
            flat_mean[p], flat_var[p] = predict_moments_vectorised(
                flat_mean[p], flat_var[p], flat_sd[p], flat_t[p], alpha
            )
    elif activate:
        for i in range(n):
            row_mean = mean[i]
            row_var = var[i]
            for j in range(n_out):
                m = row_mean[j]
                v = row_var[j]
                sd = math.sqrt(v)
                row_mean[j], row_var[j] = predict_moments_vectorised(m, v, sd, m / sd, alpha)
    if with_square:
        flat_mean = mean.reshape(-1)
        flat_sq = mean_sq.reshape(-1)
        for p in range(flat_mean.size):
            flat_sq[p] = flat_mean[p] * flat_mean[p]


@njit(**JIT)
def predictive_std(mean, var, beta2):
    """Overwrite ``var`` (n, k) with the predictive std ``sqrt(var + beta^2)``
    (docs/algorithm.md §1.4). Returns the first row whose mean or std is not finite, or -1."""
    n, k = mean.shape
    first_bad = -1
    for i in range(n):
        for j in range(k):
            std = math.sqrt(var[i, j] + beta2)
            var[i, j] = std
            if first_bad < 0 and not (math.isfinite(mean[i, j]) and math.isfinite(std)):
                first_bad = i
    return first_bad


_NO_ROWS = np.empty((0, 0))

#: Batches up to this many rows reuse the intermediate arrays of :func:`propagate` (fresh
#: arrays of 128 KiB and more cost page faults on every call); larger ones allocate anew.
MAX_REUSED_ROWS = 1024


class PredictionBuffers:
    """Intermediate arrays of :func:`propagate` for up to ``rows`` rows, reused between
    calls: per Linear layer its output mean, the two parts of its output variance and its
    squared output means (the last layer's mean and variance are returned, so they are
    always fresh)."""

    def __init__(self, widths: list[int], rows: int) -> None:
        self.rows = rows
        self.layers = [tuple(np.empty((rows, width)) for _ in range(4)) for width in widths]


def propagate(
    X: np.ndarray,
    layers: list[LayerMoments],
    leaks: np.ndarray,
    beta2: float,
    buffers: PredictionBuffers | None = None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Predictive ``(mean, std, first non-finite row or -1)`` for exact inputs X (n, in)
    (C-contiguous), through the layers' moments; ``leaks[l]`` is the LeakyReLU slope after
    Linear layer ``l`` (NaN: none). ``buffers`` (with at least n rows) saves allocations."""
    n = X.shape[0]
    last = len(layers) - 1
    a_mean = X
    a_var = a_mean_sq = _NO_ROWS
    for index, moments in enumerate(layers):
        n_out = moments.w_mean.shape[1]
        if buffers is None:
            mean_out, var_out, extra_out, sq_out = (np.empty((n, n_out)) for _ in range(4))
        else:
            mean_out, var_out, extra_out, sq_out = (array[:n] for array in buffers.layers[index])
        if index == last:
            mean_out, var_out, sq_out = np.empty((n, n_out)), np.empty((n, n_out)), _NO_ROWS
        out_mean = np.matmul(a_mean, moments.w_mean, out=mean_out)
        if index == 0:
            out_var = np.matmul(X * X, moments.w_var, out=var_out)
            out_extra = _NO_ROWS
        else:
            out_var = np.matmul(a_var, moments.w_second, out=var_out)
            out_extra = np.matmul(a_mean_sq, moments.w_var, out=extra_out)
        finish_layer(
            out_mean,
            out_var,
            out_extra,
            moments.b_mean,
            moments.b_var,
            float(leaks[index]),
            sq_out,
            extra_out,
        )
        a_mean, a_var, a_mean_sq = out_mean, out_var, sq_out
    first_bad = predictive_std(a_mean, a_var, beta2)
    return a_mean, a_var, first_bad

"""Exact input gradient of the predictive mean and variance (docs/algorithm.md §1.11).

:meth:`~ba2c.fg.network.FactorGraphNet.predict` is moment propagation (:mod:`.prediction`),
a smooth function of the input x, so its derivative follows in closed form by the chain
rule. Per layer, with Gaussian inputs of mean ``m_k`` and variance ``v_k``:

- Linear: ``mu_j = sum_k m_k E[W_kj] + E[b_j]`` and
  ``var_j = sum_k (v_k m2(W_kj) + m_k^2 Var[W_kj]) + Var[b_j]``, so
  ``dmu_j/dm_k = E[W_kj]``, ``dvar_j/dm_k = 2 m_k Var[W_kj]``, ``dvar_j/dv_k = m2(W_kj)``.
  The first layer's inputs are the numbers x (``v = 0``).
- LeakyReLU(alpha) of ``Z ~ N(mu, var)``, ``s = sqrt(var)``, ``t = mu/s``, output mean
  ``M = (1-alpha) E[relu] + alpha mu`` and variance ``V = m2_out - M^2`` with
  ``m2_out = (1-alpha^2) E[relu^2] + alpha^2 (var + mu^2)``. From
  ``dE[relu]/dmu = Phi(t)``, ``dE[relu]/dvar = phi(t)/(2s)``,
  ``dE[relu^2]/dmu = 2 E[relu]``, ``dE[relu^2]/dvar = Phi(t)``:

  ``dM/dmu = alpha + (1-alpha) Phi(t)``, ``dM/dvar = (1-alpha) phi(t) / (2s)``,
  ``dV/dmu = 2 ((1+alpha) M - alpha mu - M dM/dmu)`` (using
  ``(1-alpha^2) E[relu] = (1+alpha)(M - alpha mu)``, so no division by ``1-alpha``),
  ``dV/dvar = alpha^2 + (1-alpha^2) Phi(t) - 2 M dM/dvar``.
- Regression adds the constant ``beta^2`` to the variance: no effect on the gradient.

Reverse mode: one forward pass keeps every layer's input moments and the LeakyReLU partial
derivatives, then the adjoints of the selected outputs (one seed per output column and
quantity, stacked) run back through the layers as up to three matrix products per layer
(``(seeds * n, out) @ (out, in)``, the sizes of a prediction's). The cost grows with the
number of seeds, not with the input dimension; forward mode (Jacobians
``(n, d_in, units)`` through every layer) would cost ``d_in`` times a prediction's
products, more for the intended use (a critic ``Q(s, a)``: a few dozen inputs, one
output). The element-wise backward steps are NumPy; the forward activation is one
compiled pass (it needs the compiled LeakyReLU moments anyway).

The forward pass uses the same layer moments (:class:`~.prediction.LayerMoments`), the same
matrix products and the same LeakyReLU moments
(:func:`~ba2c.fg.factors.leaky_relu.predict_moments_vectorised`, with ``phi, Phi`` from
:func:`~ba2c.fg.vecmath.normal_pdf_cdf` as it uses them) as :func:`~.prediction.propagate`,
so the gradient is that of the function ``predict`` computes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .factors.leaky_relu.layer import predict_moments_vectorised
from .options import JIT_CONTRACT
from .prediction import LayerMoments
from .vecmath import normal_pdf_cdf


@njit(**JIT_CONTRACT)
def activate_with_partials(mean, var, alpha, d_mean_mu, d_mean_var, d_var_mu, d_var_var):
    """LeakyReLU(alpha) moments in place, row by row (2-D C-contiguous arrays): ``mean`` and
    ``var`` hold those of the pre-activation ``Z`` and become those of the output; the four
    arrays of the same shape receive ``dM/dmu, dM/dvar, dV/dmu, dV/dvar`` (module docstring).
    """
    n, units = mean.shape
    alpha2 = alpha * alpha
    one_minus = 1.0 - alpha
    one_plus = 1.0 + alpha
    for i in range(n):
        row_mean = mean[i]
        row_var = var[i]
        for j in range(units):
            mu = row_mean[j]
            v = row_var[j]
            s = math.sqrt(v)
            t = mu / s
            out_mean, out_var = predict_moments_vectorised(mu, v, s, t, alpha)
            pdf, cdf = normal_pdf_cdf(t)
            dm_dmu = alpha + one_minus * cdf
            dm_dvar = one_minus * pdf / (2.0 * s)
            d_mean_mu[i, j] = dm_dmu
            d_mean_var[i, j] = dm_dvar
            d_var_mu[i, j] = 2.0 * (one_plus * out_mean - alpha * mu - out_mean * dm_dmu)
            d_var_var[i, j] = alpha2 + (1.0 - alpha2) * cdf - 2.0 * out_mean * dm_dvar
            row_mean[j] = out_mean
            row_var[j] = out_var


def input_gradient(
    X: np.ndarray,
    layers: list[LayerMoments],
    leaks: np.ndarray,
    output: int | None,
    with_variance: bool,
) -> tuple[np.ndarray, np.ndarray | None, int]:
    """Gradients with respect to the inputs X (n, d_in) (C-contiguous, float64) of the
    predictive mean, and if ``with_variance`` of the predictive variance, through the
    layers' moments; ``leaks[l]`` is the LeakyReLU slope after Linear layer ``l`` (NaN:
    none). ``output`` selects one output column (``None``: all k).

    Returns ``(d mean / dX, d var / dX or None, first row with a non-finite value or -1)``,
    each gradient (n, k, d_in), or (n, d_in) for one selected ``output``.
    """
    k_out = layers[-1].w_mean.shape[1]
    if output is None:
        outputs = list(range(k_out))
    elif (
        not isinstance(output, int | np.integer)
        or isinstance(output, bool)
        or not 0 <= output < k_out
    ):
        raise ValueError(
            f"output={output!r}: expected None (all outputs) or an output column, an int in "
            f"[0, {k_out})"
        )
    else:
        outputs = [int(output)]
    d_mean, d_var = _reverse_mode(X, layers, leaks, outputs, bool(with_variance))
    bad = ~np.isfinite(d_mean).all(axis=(1, 2))
    if d_var is not None:
        bad |= ~np.isfinite(d_var).all(axis=(1, 2))
    first_bad = int(np.argmax(bad)) if bad.any() else -1
    if output is not None:
        d_mean = d_mean[:, 0]
        d_var = None if d_var is None else d_var[:, 0]
    return d_mean, d_var, first_bad


def _reverse_mode(
    X: np.ndarray,
    layers: list[LayerMoments],
    leaks: np.ndarray,
    outputs: list[int],
    with_variance: bool,
) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`input_gradient` of the output columns ``outputs``: ``(d mean / dX, d var / dX
    or None)``, each (n, len(outputs), d_in)."""
    n = X.shape[0]
    # Forward: keep each Linear layer's input moments and the activations' partials.
    inputs: list[tuple[np.ndarray, np.ndarray | None]] = []
    partials: list[tuple[np.ndarray, ...] | None] = []
    a_mean, a_var = X, None
    for index, moments in enumerate(layers):
        inputs.append((a_mean, a_var))
        mean = a_mean @ moments.w_mean
        if a_var is None:
            var = (a_mean * a_mean) @ moments.w_var
        else:
            var = a_var @ moments.w_second
            var += (a_mean * a_mean) @ moments.w_var
        mean += moments.b_mean
        var += moments.b_var
        alpha = float(leaks[index])
        if math.isnan(alpha):
            partials.append(None)
        else:
            derivatives = tuple(np.empty_like(mean) for _ in range(4))
            activate_with_partials(mean, var, alpha, *derivatives)
            partials.append(derivatives)
        a_mean, a_var = mean, var

    # Seeds: adjoints of (output mean, output variance), one per selected column and
    # quantity, stacked on a leading axis. ``g_var`` is None while it is identically zero
    # (gradients of the mean only, down to the first activation): no products for it.
    k_out = a_mean.shape[1]
    num = len(outputs)
    seeds = 2 * num if with_variance else num
    g_mean = np.zeros((seeds, n, k_out))
    g_var = np.zeros((seeds, n, k_out)) if with_variance else None
    for position, column in enumerate(outputs):
        g_mean[position, :, column] = 1.0
        if g_var is not None:
            g_var[num + position, :, column] = 1.0

    # Backward through the layers (the adjoint arrays are fresh: updated in place).
    for index in range(len(layers) - 1, -1, -1):
        moments = layers[index]
        derivatives = partials[index]
        if derivatives is not None:
            d_mean_mu, d_mean_var, d_var_mu, d_var_var = derivatives
            new_var = g_mean * d_mean_var
            g_mean *= d_mean_mu
            if g_var is not None:
                new_var += g_var * d_var_var
                g_mean += g_var * d_var_mu
            g_var = new_var
        in_mean, in_var = inputs[index]
        n_in, n_out = moments.w_mean.shape
        new_mean = (g_mean.reshape(seeds * n, n_out) @ moments.w_mean.T).reshape(seeds, n, n_in)
        if g_var is not None:
            flat_var = g_var.reshape(seeds * n, n_out)
            through_var = (flat_var @ moments.w_var.T).reshape(seeds, n, n_in)
            through_var *= in_mean
            through_var *= 2.0
            new_mean += through_var
            g_var = (
                None if in_var is None else (flat_var @ moments.w_second.T).reshape(seeds, n, n_in)
            )
        g_mean = new_mean

    grad = np.ascontiguousarray(g_mean.transpose(1, 0, 2))  # (n, seeds, d_in)
    if with_variance:
        return grad[:, :num], grad[:, num:]
    return grad, None

"""Scalar form of the Linear factor's messages, one product term at a time
(docs/algorithm.md §1.5: the backward messages of the first and of later layers).

``out_j = sum_k in_k W_kj + b_j``. Each message concerns one term ``in_k W_kj`` (or the
bias) of one output ``j``, given the output's forward moments ``(out_mean, out_var)``
(the sum over all terms, this one included) and the message ``g = (tau_g, rho_g)`` that
arrives at the output from above. The vectorised sweeps of :mod:`.layer` compute the same
formulas for whole layers; these are their tested reference.
"""

from __future__ import annotations

from numba import njit

from ...options import JIT


@njit(**JIT)
def exact_input_message(
    x: float,
    c_mean: float,
    c_var: float,
    out_mean: float,
    out_var: float,
    tau_g: float,
    rho_g: float,
) -> tuple[float, float]:
    """Message to a weight ``w`` multiplied by an exact input ``x`` (first layer; a bias is
    ``x = 1``), given ``w``'s cavity ``(c_mean, c_var)``.

    ``D = 1 + rho_g (out_var - x^2 c_var)``, ``rho = x^2 rho_g / D``,
    ``tau = x (tau_g - rho_g (out_mean - x c_mean)) / D``.
    """
    d = 1.0 + rho_g * (out_var - x * x * c_var)
    return x * (tau_g - rho_g * (out_mean - x * c_mean)) / d, x * x * rho_g / d


@njit(**JIT)
def product_term_messages(
    a_mean: float,
    a_var: float,
    w_mean: float,
    w_var: float,
    out_mean: float,
    out_var: float,
    tau_g: float,
    rho_g: float,
) -> tuple[float, float, float, float]:
    """Messages of a product term ``a W`` with Gaussian ``a`` and ``W`` (later layers; the
    weight's full marginal, not a cavity): ``(tau_W, rho_W, tau_a, rho_a)``.

    The term has mean ``e = E[a]E[W]`` and variance ``v = m2(a) m2(W) - e^2``; with
    ``D = 1 + rho_g (out_var - v)`` the message to the term is
    ``t = ((tau_g - rho_g (out_mean - e)) / D, rho_g / D)``; to ``W`` it is
    ``(E[a] t_tau, m2(a) t_rho)``, to ``a`` ``(E[W] t_tau, m2(W) t_rho)``.
    """
    a_m2 = a_var + a_mean * a_mean
    w_m2 = w_var + w_mean * w_mean
    e = a_mean * w_mean
    v = a_var * w_m2 + a_mean * a_mean * w_var
    d = 1.0 + rho_g * (out_var - v)
    t_tau = (tau_g - rho_g * (out_mean - e)) / d
    t_rho = rho_g / d
    return a_mean * t_tau, a_m2 * t_rho, w_mean * t_tau, w_m2 * t_rho

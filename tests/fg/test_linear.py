"""Linear factor messages (``ba2c.fg.factors.linear``): the scalar spec forms against
closed forms from Gaussian conditioning, and the vectorised sweeps against the scalar forms.
"""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg.factors.linear import (
    Block,
    Columns,
    Inputs,
    Outputs,
    backward_bias,
    backward_first,
    backward_later,
    backward_later_transposed,
    cavity_moments,
    exact_input_message,
    forward_first,
    forward_later,
    forward_later_transposed,
    product_term_messages,
)
from ba2c.fg.kernels import _row_stride, allocate_workspace, kernel_order, transposed_layers


def conditioned_message(x, c_mean, c_var, rest_mean, rest_var, g_mean, g_var):
    """Message to ``w`` when ``out = x w + s``, ``s ~ N(rest_mean, rest_var)``, and ``out``
    is observed through ``N(g_mean, g_var)``: the posterior of ``w`` by conditioning the
    joint Gaussian of ``(w, y)``, divided by the cavity ``N(c_mean, c_var)``."""
    cov_wy = x * c_var
    var_y = x * x * c_var + rest_var + g_var
    post_mean = c_mean + cov_wy / var_y * (g_mean - x * c_mean - rest_mean)
    post_var = c_var - cov_wy * cov_wy / var_y
    return post_mean / post_var - c_mean / c_var, 1.0 / post_var - 1.0 / c_var


def _cases(seed, count):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (
            rng.normal() * 2,
            rng.normal(),
            rng.uniform(0.05, 2.0),
            rng.normal(),
            rng.uniform(0.1, 5.0),
            rng.normal(),
            rng.uniform(0.01, 3.0),
        )


@pytest.mark.parametrize("case", list(_cases(0, 20)))
def test_exact_input_message_is_gaussian_conditioning(case):
    x, c_mean, c_var, rest_mean, rest_var, g_mean, g_var = case
    out_mean = x * c_mean + rest_mean
    out_var = x * x * c_var + rest_var
    tau, rho = exact_input_message(x, c_mean, c_var, out_mean, out_var, g_mean / g_var, 1.0 / g_var)
    tau0, rho0 = conditioned_message(x, c_mean, c_var, rest_mean, rest_var, g_mean, g_var)
    assert rho == pytest.approx(rho0, rel=1e-11)
    assert tau == pytest.approx(tau0, rel=1e-11, abs=1e-12)


def test_exact_input_message_of_a_zero_input_is_flat():
    assert exact_input_message(0.0, 0.3, 0.5, 1.0, 2.0, 0.4, 2.0) == (0.0, 0.0)


def test_exact_input_message_of_a_flat_output_message_is_flat():
    tau, rho = exact_input_message(1.5, 0.3, 0.5, 1.0, 2.0, 0.0, 0.0)
    assert (tau, rho) == (0.0, 0.0)


@pytest.mark.parametrize("case", list(_cases(1, 20)))
def test_product_term_messages(case):
    """The message to the term ``a W`` is the sum factor's exact message for a term
    ``N(E[a]E[W], Var[aW])`` (conditioning with ``x = 1``); the messages to ``W`` and ``a``
    scale it by the other factor's first and second moments (docs/algorithm.md §1.5)."""
    a_mean, w_mean, w_var, rest_mean, rest_var, g_mean, g_var = case
    a_var = 0.3 * w_var + 0.1
    e = a_mean * w_mean
    v = (a_var + a_mean**2) * (w_var + w_mean**2) - e * e
    out_mean, out_var = e + rest_mean, v + rest_var
    w_tau, w_rho, a_tau, a_rho = product_term_messages(
        a_mean, a_var, w_mean, w_var, out_mean, out_var, g_mean / g_var, 1.0 / g_var
    )
    t_tau, t_rho = conditioned_message(1.0, e, v, rest_mean, rest_var, g_mean, g_var)
    assert w_tau == pytest.approx(a_mean * t_tau, rel=1e-10, abs=1e-12)
    assert w_rho == pytest.approx((a_var + a_mean**2) * t_rho, rel=1e-10)
    assert a_tau == pytest.approx(w_mean * t_tau, rel=1e-10, abs=1e-12)
    assert a_rho == pytest.approx((w_var + w_mean**2) * t_rho, rel=1e-10)


def _layer(seed, n_in, n_out):
    """Random marginals, old messages (proper parts of the marginals) and output messages
    of one layer."""
    rng = np.random.default_rng(seed)
    msg_rho = rng.uniform(0.0, 2.0, (n_in, n_out))
    msg_tau = rng.normal(size=(n_in, n_out)) * msg_rho
    q_rho = msg_rho + rng.uniform(1.0, 20.0, (n_in, n_out))
    q_tau = rng.normal(size=(n_in, n_out)) * q_rho
    g_rho = rng.uniform(0.1, 3.0, n_out)
    g_tau = rng.normal(size=n_out) * g_rho
    return rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho


@pytest.mark.parametrize("first_pass", [False, True])
def test_first_layer_sweeps_match_the_scalar_form(first_pass):
    rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(2, 3, 5)
    x = rng.normal(size=3)
    x[1] = 0.0  # an exact zero input sends flat messages
    old_tau = np.zeros_like(msg_tau) if first_pass else msg_tau
    old_rho = np.zeros_like(msg_rho) if first_pass else msg_rho
    c_var = 1.0 / (q_rho - old_rho)
    c_mean = (q_tau - old_tau) * c_var
    moment_mean = np.empty_like(q_tau)
    moment_var = np.empty_like(q_tau)
    unused = np.empty_like(q_tau)
    flat = (q_tau, q_rho, msg_tau, msg_rho, unused, unused, moment_mean, moment_var)
    cavity_moments(Block(*(a.ravel() for a in flat)), first_pass)
    np.testing.assert_allclose(moment_var, c_var, rtol=1e-15)
    np.testing.assert_allclose(moment_mean, c_mean, rtol=1e-15)
    bias_mean, bias_var = rng.normal(size=5), rng.uniform(0.1, 1.0, 5)
    out_mean, out_var = bias_mean.copy(), bias_var.copy()
    forward_first(x, moment_mean, moment_var, out_mean, out_var)
    np.testing.assert_allclose(out_mean, x @ c_mean + bias_mean, rtol=1e-13)
    np.testing.assert_allclose(out_var, (x * x) @ c_var + bias_var, rtol=1e-13)
    new_q_tau, new_q_rho = q_tau.copy(), q_rho.copy()
    new_msg_tau, new_msg_rho = msg_tau.copy(), msg_rho.copy()
    acc_tau, acc_rho = np.full_like(q_tau, 0.5), np.full_like(q_tau, 0.25)
    weights = Block(
        new_q_tau, new_q_rho, new_msg_tau, new_msg_rho, acc_tau, acc_rho, moment_mean, moment_var
    )
    suspect = backward_first(x, Outputs(out_mean, out_var, g_tau, g_rho), weights, first_pass)
    assert not suspect
    expected = np.array(
        [
            [
                exact_input_message(
                    x[k], c_mean[k, j], c_var[k, j], out_mean[j], out_var[j], g_tau[j], g_rho[j]
                )
                for j in range(5)
            ]
            for k in range(3)
        ]
    )
    np.testing.assert_allclose(new_msg_tau, expected[..., 0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(new_msg_rho, expected[..., 1], rtol=1e-13, atol=1e-15)
    assert np.all(new_msg_rho[1] == 0.0) and np.all(new_msg_tau[1] == 0.0)
    np.testing.assert_allclose(new_q_tau, q_tau - old_tau + new_msg_tau, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(new_q_rho, q_rho - old_rho + new_msg_rho, rtol=1e-14)
    np.testing.assert_array_equal(acc_tau, 0.5 + new_msg_tau)
    np.testing.assert_array_equal(acc_rho, 0.25 + new_msg_rho)


def test_bias_sweep_matches_the_scalar_form():
    rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(3, 1, 6)
    q_tau, q_rho, msg_tau, msg_rho = q_tau[0], q_rho[0], msg_tau[0], msg_rho[0]
    c_var = 1.0 / (q_rho - msg_rho)
    c_mean = (q_tau - msg_tau) * c_var
    out_mean = c_mean + rng.normal(size=6)
    out_var = c_var + rng.uniform(0.5, 2.0, 6)
    new = [a.copy() for a in (q_tau, q_rho, msg_tau, msg_rho)]
    acc_tau, acc_rho = np.zeros(6), np.zeros(6)
    biases = Block(*new, acc_tau, acc_rho, c_mean, c_var)
    assert not backward_bias(Outputs(out_mean, out_var, g_tau, g_rho), biases, False)
    expected = np.array(
        [
            exact_input_message(
                1.0, c_mean[j], c_var[j], out_mean[j], out_var[j], g_tau[j], g_rho[j]
            )
            for j in range(6)
        ]
    )
    np.testing.assert_allclose(new[2], expected[:, 0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(new[3], expected[:, 1], rtol=1e-13)
    np.testing.assert_array_equal(acc_tau, new[2])


@pytest.mark.parametrize("first_pass", [False, True])
def test_later_layer_sweeps_match_the_scalar_form(first_pass):
    n_in, n_out = 4, 7
    rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(4, n_in, n_out)
    a_mean, a_var = rng.normal(size=n_in), rng.uniform(0.1, 2.0, n_in)
    w_var = 1.0 / q_rho
    w_mean = q_tau * w_var
    b_mean, b_var = rng.normal(size=n_out), rng.uniform(0.1, 1.0, n_out)
    out_mean, out_var = b_mean.copy(), b_var.copy()
    unused = np.empty_like(q_tau)
    forward_later(a_mean, a_var, q_tau, w_var.copy(), out_mean, out_var)
    np.testing.assert_allclose(out_mean, a_mean @ w_mean + b_mean, rtol=1e-13)
    second = (a_var + a_mean**2)[:, None] * (w_var + w_mean**2) - (a_mean[:, None] * w_mean) ** 2
    np.testing.assert_allclose(out_var, second.sum(axis=0) + b_var, rtol=1e-12)
    cache = w_var.copy()
    new = [a.copy() for a in (q_tau, q_rho, msg_tau, msg_rho)]
    acc_tau, acc_rho = np.full_like(q_tau, 0.5), np.full_like(q_tau, 0.25)
    up_tau, up_rho = np.empty(n_in), np.empty(n_in)
    assert not backward_later(
        Inputs(a_mean, a_var, up_tau, up_rho),
        Outputs(out_mean, out_var, g_tau, g_rho),
        Block(*new, acc_tau, acc_rho, unused, cache),
        Columns(*np.empty((5, n_out))),
        first_pass,
        *np.zeros((2, n_in, n_out)),
    )
    expected = np.array(
        [
            [
                product_term_messages(
                    a_mean[k],
                    a_var[k],
                    w_mean[k, j],
                    w_var[k, j],
                    out_mean[j],
                    out_var[j],
                    g_tau[j],
                    g_rho[j],
                )
                for j in range(n_out)
            ]
            for k in range(n_in)
        ]
    )
    np.testing.assert_allclose(new[2], expected[..., 0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(new[3], expected[..., 1], rtol=1e-12)
    old_tau = 0.0 if first_pass else msg_tau
    old_rho = 0.0 if first_pass else msg_rho
    np.testing.assert_allclose(new[0], q_tau - old_tau + new[2], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(new[1], q_rho - old_rho + new[3], rtol=1e-13)
    np.testing.assert_array_equal(acc_tau, 0.5 + new[2])
    np.testing.assert_array_equal(acc_rho, 0.25 + new[3])
    # The cached variances are those of the updated marginals.
    np.testing.assert_allclose(cache, 1.0 / new[1], rtol=1e-14)
    # The messages to the inputs are the products over the outputs, unfloored.
    np.testing.assert_allclose(up_tau, expected[..., 2].sum(axis=1), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(up_rho, expected[..., 3].sum(axis=1), rtol=1e-12)


@pytest.mark.parametrize("first_pass", [False, True])
def test_float32_later_sweep_leaves_the_next_examples_rows_alone(first_pass):
    """In float32 the sweep fetches the next example's message rows into the caches as it
    goes: the hint changes no value, neither the sweep's results nor those rows."""
    n_in, n_out = 5, 40
    rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(6, n_in, n_out)
    a_mean, a_var = rng.normal(size=n_in), rng.uniform(0.1, 2.0, n_in)
    out_mean, out_var = rng.normal(size=n_out), rng.uniform(0.1, 1.0, n_out)  # the bias
    forward_later(a_mean, a_var, q_tau, 1.0 / q_rho, out_mean, out_var)
    f32 = np.float32
    results = []
    for next_rows in (
        np.zeros((2, n_in, n_out), f32),
        rng.normal(size=(2, n_in, n_out)).astype(f32),
    ):
        before = next_rows.copy()
        rows = [a.astype(f32) for a in (q_tau, q_rho, msg_tau, msg_rho)]
        rows += [np.zeros_like(rows[0]), np.zeros_like(rows[0]), rows[0].copy(), 1 / rows[1]]
        ins = Inputs(*(a.astype(f32) for a in (a_mean, a_var)), *np.empty((2, n_in), f32))
        outputs = Outputs(*(a.astype(f32) for a in (out_mean, out_var, g_tau, g_rho)))
        suspect = backward_later(
            ins, outputs, Block(*rows), Columns(*np.empty((5, n_out), f32)), first_pass, *next_rows
        )
        assert not suspect
        np.testing.assert_array_equal(next_rows, before)
        results.append([*rows, *ins[2:]])
    for a, b in zip(*results, strict=True):
        np.testing.assert_array_equal(a, b)


def test_sweeps_flag_a_non_finite_message():
    _, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(5, 2, 3)
    g_tau[1] = np.inf
    moment_mean, moment_var = q_tau / q_rho, 1.0 / q_rho
    out_mean, out_var = moment_mean.sum(axis=0), moment_var.sum(axis=0)
    acc = np.zeros_like(q_tau)
    assert backward_first(
        np.array([1.0, -2.0]),
        Outputs(out_mean, out_var, g_tau, g_rho),
        Block(q_tau, q_rho, msg_tau, msg_rho, acc, acc.copy(), moment_mean, moment_var),
        False,
    )


@pytest.mark.parametrize("num_params", [1, 64, 448, 512, 4481, 4096])
def test_workspace_streams_do_not_alias_modulo_4k(num_params):
    """Message rows start at multiples of 512 bytes modulo 4 KiB, the marginals' arena at
    256 + multiples of 512: no two streams of the hot loops share an offset."""
    assert _row_stride(num_params) >= num_params
    messages, scratch, arena = allocate_workspace(num_params, 10, 8, 5)
    offsets = [messages.params[i, c].ctypes.data % 4096 for i in range(4) for c in (0, 1)]
    assert sorted(offsets) == list(range(0, 4096, 512))
    arena_offsets = [arena[r].ctypes.data % 4096 for r in range(6)]
    assert len(set(arena_offsets)) == 6
    assert all(offset % 512 == 256 for offset in arena_offsets)
    assert scratch.moment_mean.ctypes.data == arena[4].ctypes.data


@pytest.mark.parametrize("first_pass", [False, True])
def test_transposed_later_layer_sweeps_match_the_row_major_ones(first_pass):
    """A layer stored (out, in) gets the same messages, marginals and input messages."""
    n_in, n_out = 9, 3
    rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(6, n_in, n_out)
    a_mean, a_var = rng.normal(size=n_in), rng.uniform(0.1, 2.0, n_in)
    w_var = 1.0 / q_rho
    b_mean, b_var = rng.normal(size=n_out), rng.uniform(0.1, 1.0, n_out)
    out = [b_mean.copy(), b_var.copy()]
    out_t = [b_mean.copy(), b_var.copy()]
    unused = np.empty_like(q_tau)
    forward_later(a_mean, a_var, q_tau, w_var, *out)
    forward_later_transposed(a_mean, a_var, q_tau.T.copy(), w_var.T.copy(), *out_t)
    np.testing.assert_allclose(out_t, out, rtol=1e-14)
    rows = [a.copy() for a in (q_tau, q_rho, msg_tau, msg_rho)]
    rows += [np.full_like(q_tau, 0.5), np.full_like(q_tau, 0.25), unused, w_var.copy()]
    cols = [a.T.copy() for a in rows]
    up, up_t = [np.empty(n_in), np.empty(n_in)], [np.full(n_in, 7.0), np.full(n_in, 7.0)]
    outputs = Outputs(*out, g_tau, g_rho)
    assert not backward_later(
        Inputs(a_mean, a_var, *up),
        outputs,
        Block(*rows),
        Columns(*np.empty((5, n_out))),
        first_pass,
        *np.zeros((2, n_in, n_out)),
    )
    assert not backward_later_transposed(
        Inputs(a_mean, a_var, *up_t), outputs, Block(*cols), first_pass
    )
    rows, cols = rows[:6] + rows[7:], cols[:6] + cols[7:]  # without the unused moments
    for got, expected in zip(cols, rows, strict=True):
        np.testing.assert_allclose(got.T, expected, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(up_t, up, rtol=1e-13, atol=1e-15)


def test_transposed_sweep_flags_a_non_finite_message():
    _, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(7, 4, 2)
    g_tau[1] = np.inf
    w_var = 1.0 / q_rho
    out_mean, out_var = np.zeros(2), np.ones(2)
    weights = (q_tau, q_rho, msg_tau, msg_rho, q_tau, q_tau, q_tau, w_var)
    assert backward_later_transposed(
        Inputs(np.ones(4), np.ones(4), np.empty(4), np.empty(4)),
        Outputs(out_mean, out_var, g_tau, g_rho),
        Block(*(a.T.copy() for a in weights)),
        False,
    )


def test_kernel_order_transposes_only_narrow_later_layers():
    dims = np.array([3, 8, 8, 2])
    transposed = transposed_layers(dims)
    assert transposed.tolist() == [0, 0, 1]
    assert transposed_layers(np.array([3, 64, 64, 1])).tolist() == [0, 0, 1]
    w_off = np.array([0, 32, 104])
    order = kernel_order(dims, w_off, transposed, 122)
    flat = np.arange(122.0)
    kernel = flat[order]
    np.testing.assert_array_equal(kernel[:104], flat[:104])
    np.testing.assert_array_equal(kernel[104:120].reshape(2, 8), flat[104:120].reshape(8, 2).T)
    np.testing.assert_array_equal(kernel[120:], flat[120:])
    # A single output needs no reordering: (in, 1) and (1, in) are the same memory.
    assert kernel_order(np.array([3, 8, 1]), np.array([0, 32]), np.array([0, 1]), 41) is None


@pytest.mark.parametrize("transposed", [False, True])
@pytest.mark.parametrize("fault", ["infinite", "negative"])
def test_later_layer_sweeps_flag_unhealthy_messages(fault, transposed):
    """The probes flag a non-finite message and a negative precision (an output variance
    below the term's own makes D negative), and stay quiet otherwise."""
    n_in, n_out = 4, 3
    rng, q_tau, q_rho, msg_tau, msg_rho, g_tau, g_rho = _layer(8, n_in, n_out)
    a_mean, a_var = rng.normal(size=n_in), rng.uniform(0.1, 2.0, n_in)
    out_mean, out_var = rng.normal(size=n_out), np.full(n_out, 50.0)

    def suspect():
        arrays = [a.copy() for a in (q_tau, q_rho, msg_tau, msg_rho, q_tau, q_rho, q_tau)]
        arrays.append(1.0 / q_rho)
        ins = Inputs(a_mean, a_var, np.empty(n_in), np.empty(n_in))
        outputs = Outputs(out_mean, out_var, g_tau, g_rho)
        if transposed:
            return backward_later_transposed(
                ins, outputs, Block(*(a.T.copy() for a in arrays)), False
            )
        return backward_later(
            ins, outputs, Block(*arrays), Columns(*np.empty((5, n_out))), False, *arrays[2:4]
        )

    assert not suspect()
    if fault == "infinite":
        g_tau[1] = np.inf
    else:
        out_var[2] = -50.0 / g_rho[2]
    assert suspect()

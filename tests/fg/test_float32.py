"""The float32 sweeps (``precision='float32'``): float32 where the option says, float64
where sums must stay exact, results near float64's, and the option carried through saving,
the regressor, the approximator and the agents. The golden files at the float32 tolerance
and the health checks in both precisions: ``test_golden_networks.py`` and
``test_numerical_health.py``."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from ba2c import BA2C, BOAC
from ba2c.approximators.factor_graph import FactorGraphApproximator
from ba2c.fg import FactorGraphNet, FGRegressor, default_layers
from ba2c.fg.kernels import allocate_workspace

rng = np.random.default_rng(3)
X = rng.normal(size=(128, 3))
Y = np.sin(X[:, :1]) + 0.1 * rng.normal(size=(128, 1))


def _net(precision: str, seed: int = 0) -> FactorGraphNet:
    return FactorGraphNet(3, default_layers(1, 0.1, (32, 32), 0.1), seed=seed, precision=precision)


def test_workspace_types_and_alignment():
    messages, scratch, arena = allocate_workspace(1000, 65, 32, 7, np.float32)
    assert messages.params.dtype == np.float32 and arena.dtype == np.float32
    assert scratch.moment_var.dtype == np.float32 and scratch.col_rho.dtype == np.float32
    assert scratch.t_g_rho.dtype == np.float32
    assert messages.units.dtype == np.float32 and scratch.out_mean.dtype == np.float32
    assert scratch.lr_h_rho.dtype == np.float32
    # message rows 512 bytes apart modulo 4 KiB, as in float64
    row_bytes = messages.params.strides[1]
    assert row_bytes % 4096 == 512 and messages.params.ctypes.data % 4096 == 0
    assert arena.ctypes.data % 4096 == 256


def test_float32_training_is_float32_rounding_of_float64_and_posterior_stays_float64():
    net64, net32 = _net("float64"), _net("float32")
    for _ in range(4):
        r64 = net64.train_batch(X, Y)
        r32 = net32.train_batch(X, Y)
    _, rho64 = net64.posterior_natural()
    tau32, rho32 = net32.posterior_natural()
    assert tau32.dtype == rho32.dtype == np.float64
    assert r32.message_tau.dtype == r32.pass_rho.dtype == np.float64
    np.testing.assert_array_equal(r32.pass_tau[-1], tau32)  # the posterior is the last pass
    relative = np.max(np.abs(rho32 - rho64) / rho64)
    assert 1e-9 < relative < 1e-3  # float32, not float64, yet close
    mean64, std64 = net64.predict(X)
    mean32, std32 = net32.predict(X)
    np.testing.assert_allclose(mean32, mean64, atol=1e-3)
    np.testing.assert_allclose(std32, std64, rtol=1e-3)
    assert r64.counts.keys() == r32.counts.keys()


def test_posterior_sums_keep_small_batches_against_a_large_prior():
    """After many batches the prior's precision dwarfs one batch's message; the sum
    prior + batch is float64, so a batch still moves the posterior by its whole message
    (in float32 a relative change below 6e-8 would round away). The messages themselves
    agree with float64's as closely as float64's own agree under a 1e-7 change of the
    prior, at 1e3 times the prior (1000 batches' worth; at 1e6 and more both are
    ill-conditioned alike, benchmarks/fg_float32_learning.py checks learning)."""
    results = {}
    for precision in ("float32", "float64"):
        net = _net(precision)
        tau, rho = net.posterior_natural()
        net.set_posterior_natural(tau * 1e3, rho * 1e3)
        before = net.posterior_natural()[1]
        results[precision] = net.train_batch(X, Y, order=np.arange(128))
        change = net.posterior_natural()[1] - before
        np.testing.assert_array_equal(change, (before + results[precision].message_rho) - before)
        assert np.all(change > 0)
    perturbed = _net("float64")
    tau, rho = perturbed.posterior_natural()
    perturbed.set_posterior_natural(tau * 1e3 * (1 + 1e-7), rho * 1e3)
    reference = perturbed.train_batch(X, Y, order=np.arange(128)).message_rho
    exact = results["float64"].message_rho
    spread = np.max(np.abs(reference - exact) / exact)
    error = np.max(np.abs(results["float32"].message_rho - exact) / exact)
    assert error < max(10 * spread, 1e-4)


def test_precision_survives_save_load_and_pickle(tmp_path):
    net = _net("float32")
    net.train_batch(X, Y)
    loaded = FactorGraphNet.load(net.save(tmp_path / "net"))
    clone = pickle.loads(pickle.dumps(net))
    assert loaded.precision == clone.precision == "float32"
    order = np.arange(128)
    expected = net.train_batch(X, Y, order=order).message_rho
    for other in (loaded, clone):
        np.testing.assert_array_equal(other.train_batch(X, Y, order=order).message_rho, expected)
    # a float64 file has no precision entry: files of the default are unchanged
    plain = _net("float64")
    assert "precision" not in plain._metadata()


def test_bad_precision_is_refused():
    with pytest.raises(ValueError, match="precision='float16'"):
        _net("float16")
    with pytest.raises(ValueError, match="precision"):
        FGRegressor(precision="half").fit(X, Y[:, 0])


def test_regressor_and_approximator_pass_the_precision_on():
    model = FGRegressor(hidden_layer_sizes=(16,), epochs=2, precision="float32").fit(X, Y[:, 0])
    assert model.net_.precision == "float32"
    assert model.score(X, Y[:, 0]) > 0.5
    approximator = FactorGraphApproximator(
        3, 2, 0.1, 0, (8,), independent=True, precision="float32"
    )
    approximator.train(X, np.hstack([Y, -Y]), np.zeros((128, 2)))
    assert [net.precision for net in approximator.nets] == ["float32", "float32"]
    restored = FactorGraphApproximator(3, 2, 0.1, 0, (8,), independent=True)
    restored.load_state_members(approximator.state_members())
    assert [net.precision for net in restored.nets] == ["float32", "float32"]


def test_agents_build_float32_networks_and_learn_close_to_float64():
    small = {"n_envs": 16, "hidden_sizes": (16, 16), "seed": 1}
    runs = {
        p: BA2C("Pendulum-v1", precision=p, **small).learn(16 * 20) for p in ("float64", "float32")
    }
    assert runs["float32"].actor.nets[0].precision == "float32"
    assert runs["float32"].critic.nets[0].precision == "float32"
    assert runs["float64"].actor.nets[0].precision == "float64"
    curve64, curve32 = np.asarray(runs["float64"].curve), np.asarray(runs["float32"].curve)
    assert not np.array_equal(curve64, curve32)
    np.testing.assert_allclose(curve32, curve64, atol=0.05)
    boac = BOAC("Pendulum-v1", precision="float32", n_envs=4, hidden_sizes=(8, 8))
    assert all(c.net.precision == "float32" for c in boac.critics)
    assert boac.actor.net.precision == "float32"

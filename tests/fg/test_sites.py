"""SiteNet: a posterior made of named EP sites (replay without double counting)."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.fg import BatchResult, FactorGraphNet, SiteNet, default_layers


def _net(seed: int = 0) -> FactorGraphNet:
    return FactorGraphNet(2, default_layers(1, 0.1, (8, 8)), seed=seed)


def _batch(seed: int, n: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 2))
    return X, np.sin(X[:, :1]) + 0.5 * X[:, 1:], np.arange(n)


def test_training_a_key_again_replaces_its_message():
    sites = SiteNet(_net())
    X, Y, order = _batch(1)
    sites.fit("a", X, Y, order=order)
    once = sites.net.posterior_natural()
    for _ in range(3):  # unchanged data: the cavity is the prior every time
        sites.fit("a", X, Y, order=order)
    again = sites.net.posterior_natural()
    np.testing.assert_allclose(again[0], once[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(again[1], once[1], rtol=1e-9, atol=1e-9)
    assert len(sites) == 1


def test_counting_a_batch_twice_is_what_sites_prevent():
    # the same batch trained twice with plain train_batch doubles its precision gain
    plain = _net()
    X, Y, order = _batch(1)
    prior_rho = plain.posterior_natural()[1]
    plain.train_batch(X, Y, num_iterations=1, order=order)
    plain.train_batch(X, Y, num_iterations=1, order=order)
    sites = SiteNet(_net())
    sites.fit("a", X, Y, order=order)
    sites.fit("a", X, Y, order=order)
    gain_plain = np.sum(plain.posterior_natural()[1] - prior_rho)
    gain_sites = np.sum(sites.net.posterior_natural()[1] - prior_rho)
    assert gain_plain > 1.5 * gain_sites > 0


def test_posterior_is_the_prior_times_the_stored_messages():
    sites = SiteNet(_net())
    prior_tau, prior_rho = sites.net.posterior_natural()
    for key in range(4):
        X, Y, order = _batch(key)
        sites.fit(key, X, Y, order=order)
    sites.fit(1, *_batch(7)[:2])  # key 1 trained again on other data
    tau, rho = sites.net.posterior_natural()
    messages = [sites.message(key) for key in sites]
    np.testing.assert_allclose(tau, prior_tau + sum(m[0] for m in messages), atol=1e-9)
    np.testing.assert_allclose(rho, prior_rho + sum(m[1] for m in messages), atol=1e-9)
    assert sites.keys() == [0, 2, 3, 1]  # least recently trained first


def test_removing_every_key_gives_the_prior_back():
    sites = SiteNet(_net())
    prior_tau, prior_rho = sites.net.posterior_natural()
    for key in range(5):
        sites.fit(key, *_batch(key)[:2])
    for key in [3, 0, 4, 1, 2]:
        sites.remove(key)
    tau, rho = sites.net.posterior_natural()
    np.testing.assert_allclose(tau, prior_tau, atol=1e-9)
    np.testing.assert_allclose(rho, prior_rho, rtol=1e-12, atol=1e-9)
    with pytest.raises(KeyError):
        sites.remove(0)


def test_window_keeps_the_most_recently_trained_keys():
    sites = SiteNet(_net(), max_sites=2)
    prior_rho = sites.net.posterior_natural()[1]
    for key in ["a", "b", "c"]:
        sites.fit(key, *_batch(ord(key))[:2])
    assert sites.keys() == ["b", "c"]
    sites.fit("b", *_batch(9)[:2])
    assert sites.keys() == ["c", "b"]
    rho = sites.net.posterior_natural()[1]
    np.testing.assert_allclose(
        rho, prior_rho + sites.message("b")[1] + sites.message("c")[1], atol=1e-9
    )
    sites.clear()
    np.testing.assert_array_equal(sites.net.posterior_natural()[1], prior_rho)
    with pytest.raises(ValueError, match="max_sites"):
        SiteNet(_net(), max_sites=0)


def test_a_skipped_batch_leaves_posterior_and_sites_unchanged(monkeypatch):
    sites = SiteNet(_net())
    sites.fit("a", *_batch(1)[:2])
    before = sites.net.posterior_natural()
    message = sites.message("a")
    size = sites.net.num_params

    def skipped(*args, **kwargs):
        sites.net.divide_out(np.zeros(size), np.zeros(size))
        return BatchResult(
            np.zeros(size),
            np.zeros(size),
            np.zeros((0, size)),
            np.zeros((0, size)),
            skipped=True,
            problem="test",
        )

    monkeypatch.setattr(sites.net, "train_batch", skipped)
    result = sites.fit("a", *_batch(2)[:2], on_numerical_error="skip")
    assert result.skipped
    after = sites.net.posterior_natural()
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_array_equal(after[1], before[1])
    np.testing.assert_array_equal(sites.message("a")[0], message[0])


def test_state_arrays_round_trip():
    sites = SiteNet(_net(), max_sites=3)
    for key in range(4):
        sites.fit(key, *_batch(key)[:2])
    arrays = sites.state_arrays()
    copy = SiteNet(FactorGraphNet.from_bytes(sites.net.to_bytes()), max_sites=3)
    copy.load_state_arrays(sites.keys(), arrays)
    assert copy.keys() == [1, 2, 3]
    for key in copy:
        np.testing.assert_array_equal(copy.message(key)[1], sites.message(key)[1])
    copy.clear()
    np.testing.assert_array_equal(copy.net.posterior_natural()[1], sites._base_rho)
    with pytest.raises(ValueError, match="shape"):
        copy.load_state_arrays([0], arrays)


def test_set_posterior_natural_copies_and_validates():
    source, target = _net(0), _net(1)
    source.train_batch(*_batch(3)[:2])
    target.set_posterior_natural(*source.posterior_natural())
    X = _batch(4)[0]
    np.testing.assert_array_equal(target.predict(X)[0], source.predict(X)[0])
    tau, rho = source.posterior_natural()
    with pytest.raises(ValueError, match="shape"):
        target.set_posterior_natural(tau[:-1], rho)
    with pytest.raises(ValueError, match="rho finite and > 0"):
        target.set_posterior_natural(tau, -rho)

"""Advantages, normalisation, pseudo targets and the lr schedule against hand-computed
numbers (docs/algorithm.md §2.3-§2.6, steps 1, 4, 5, 7)."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.agent.targets import (
    MIN_TARGET_STD,
    advantage_scale,
    advantages,
    learning_rate,
    pseudo_targets,
    td_targets,
)


def test_learning_rate_decays_and_levels_off_at_a_tenth():
    assert learning_rate(0.05, 0.999, 1, 0.1) == pytest.approx(0.05 * 0.999)
    assert learning_rate(0.05, 0.999, 100, 0.1) == pytest.approx(0.05 * 0.999**100)
    # 0.999^t falls below 0.1 after t = ln(0.1)/ln(0.999) = 2301.4 updates.
    assert learning_rate(0.05, 0.999, 2301, 0.1) > 0.005
    assert learning_rate(0.05, 0.999, 2302, 0.1) == pytest.approx(0.005)
    assert learning_rate(0.05, 0.999, 10_000, 0.1) == pytest.approx(0.005)
    # R-2, the reference: the floor never binds.
    assert learning_rate(0.05, 0.999, 10_000, 0.0) == pytest.approx(0.05 * 0.999**10_000)
    # lr_decay = 1: constant.
    assert learning_rate(0.05, 1.0, 777, 0.1) == 0.05


def test_td_targets_terminal_modes():
    rewards = np.array([1.0, -2.0, 0.5])
    v_next = np.array([10.0, 4.0, -1.0])
    s_next = np.array([0.5, 1.0, 2.0])
    terminated = np.array([False, True, False])
    mean, std = td_targets(rewards, v_next, s_next, terminated, 0.9, False)
    np.testing.assert_allclose(mean, [1.0 + 9.0, -2.0, 0.5 - 0.9])
    np.testing.assert_allclose(std, [0.45, 0.0, 1.8])
    mean, std = td_targets(rewards, v_next, s_next, terminated, 0.9, True)  # R-3 reference
    np.testing.assert_allclose(mean, [10.0, -2.0 + 3.6, -0.4])
    np.testing.assert_allclose(std, [0.45, 0.9, 1.8])


def test_advantages_and_normalisation():
    mean, std = advantages(
        np.array([3.0, 1.0]), np.array([0.3, 0.4]), np.array([1.0, 2.0]), np.array([0.4, 0.3])
    )
    np.testing.assert_allclose(mean, [2.0, -1.0])
    np.testing.assert_allclose(std, [0.5, 0.5])
    # sample std (n - 1) of [2, -1] is 3/sqrt(2)
    assert advantage_scale(mean, 10.0) == pytest.approx(1.0 / (3.0 / np.sqrt(2.0) + 1e-8))
    # capped at 10 when the advantages barely vary
    assert advantage_scale(np.array([1.0, 1.01, 0.99]), 10.0) == 10.0


BOUNDS = {"low": np.array([-2.0]), "high": np.array([2.0])}


def _reference(action, mean, s, expansion, adv, adv_std, lr=0.1, kappa=1.25, clip=0.9):
    S = expansion * s
    return pseudo_targets(
        np.array([[action]]),
        np.array([[mean]]),
        np.array([[s]]),
        np.array([[S]]),
        np.array([adv]),
        np.array([adv_std]),
        lr=lr,
        kappa=kappa,
        action_clip=clip,
        **BOUNDS,
        variant="reference",
    )


def test_reference_pseudo_target_unclipped_case():
    # S = 0.4, f = (0.5 - 0.3) / 0.16 = 1.25; mean 0.3 + 0.1*2*1.25 = 0.55; std 0.4+0.1*0.5*1.25
    mean, std, raw = _reference(0.5, 0.3, 0.1, 4.0, 2.0, 0.5)
    assert mean[0, 0] == pytest.approx(0.55)
    assert raw[0, 0] == pytest.approx(0.55)
    assert std[0, 0] == pytest.approx(0.4625)


def test_reference_pseudo_target_kappa_clip():
    # f = 1.25, shift 0.1 * 10 * 1.25 = 1.25 > kappa S = 0.5: mean clipped to 0.3 + 0.5
    mean, _, raw = _reference(0.5, 0.3, 0.1, 4.0, 10.0, 0.5)
    assert raw[0, 0] == pytest.approx(1.55)
    assert mean[0, 0] == pytest.approx(0.8)
    # and downwards
    mean, _, _ = _reference(0.1, 0.3, 0.1, 4.0, 10.0, 0.5)
    assert mean[0, 0] == pytest.approx(-0.2)


def test_reference_pseudo_target_action_clip():
    # mean 1.7, S = 1.2, f = 0.5/1.44; shift 0.1*5*0.3472 = 0.1736 < kappa S; 1.8736 > 1.8
    mean, _, raw = _reference(2.2, 1.7, 0.3, 4.0, 5.0, 0.5)
    assert raw[0, 0] == pytest.approx(1.7 + 0.1 * 5 * 0.5 / 1.44)
    assert mean[0, 0] == pytest.approx(1.8)


def test_pseudo_target_std_clipping_both_ends():
    # negative advantage std * f pushes the std below 0.01: clipped up
    _, std, _ = _reference(0.1, 0.3, 0.01, 4.0, 1.0, 100.0)
    assert std[0, 0] == MIN_TARGET_STD
    # huge std clipped down to max |bound| = 2
    _, std, _ = _reference(1.5, 0.3, 1.0, 1.0, 1.0, 100.0)
    assert std[0, 0] == 2.0


def test_paper_pseudo_target_variant():
    """R-4, eqs. 11-13: f = (a - mu) / (2 s^2) with the un-expanded s, variance form."""
    action, mu, s, S = 0.5, 0.3, 0.2, 0.8
    mean, std, raw = pseudo_targets(
        np.array([[action]]),
        np.array([[mu]]),
        np.array([[s]]),
        np.array([[S]]),
        np.array([2.0]),
        np.array([0.5]),
        lr=0.1,
        kappa=1.25,
        action_clip=0.9,
        **BOUNDS,
        variant="paper",
    )
    f = (action - mu) / (2 * s**2)  # 2.5
    assert raw[0, 0] == pytest.approx(mu + 0.1 * 2.0 * f)
    assert mean[0, 0] == pytest.approx(0.8)
    assert std[0, 0] == pytest.approx(np.sqrt(s**2 + 0.1**2 * 0.5**2 * f**2))


def test_pseudo_targets_per_dimension_bounds():
    low, high = np.array([-1.0, 0.0]), np.array([1.0, 10.0])
    action = np.array([[0.9, 9.5]])
    mean = np.array([[0.85, 8.9]])
    std = np.array([[0.05, 0.5]])
    target_mean, target_std, _ = pseudo_targets(
        action,
        mean,
        std,
        4 * std,
        np.array([3.0]),
        np.array([0.0]),
        lr=0.5,
        kappa=1.25,
        action_clip=0.9,
        low=low,
        high=high,
    )
    assert target_mean[0, 0] == pytest.approx(0.9)  # 0.9 * high of dimension 0
    assert target_mean[0, 1] == pytest.approx(9.0)  # 0.9 * high of dimension 1
    np.testing.assert_allclose(target_std, 4 * std)  # advantage std 0: the std stays S


def test_unknown_variant():
    with pytest.raises(ValueError, match="variant"):
        _reference_args = (np.zeros((1, 1)),) * 4
        pseudo_targets(
            *_reference_args,
            np.zeros(1),
            np.zeros(1),
            lr=0.1,
            kappa=1.0,
            action_clip=0.9,
            **BOUNDS,
            variant="other",
        )

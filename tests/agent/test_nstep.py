"""n-step transitions: returns, discounts and bootstrap states against the closed form."""

from __future__ import annotations

import numpy as np

from ba2c.agent.nstep import NStepAccumulator

GAMMA = 0.5


def _step(acc, envs, t, rewards, terminated=(), truncated=()):
    """Environments ``envs`` step at time ``t``: obs ``10 e + t``, next obs ``10 e + t + 1``."""
    envs = np.asarray(envs)
    obs = (10.0 * envs + t)[:, None]
    ended = np.isin(envs, list(terminated) + list(truncated))
    return acc.add(
        envs,
        obs,
        -obs,
        np.asarray(rewards, dtype=float),
        obs + 1.0,
        np.isin(envs, list(terminated)),
        ended,
    )


def test_one_step_passes_every_transition_through_at_once():
    acc = NStepAccumulator(1, GAMMA, obs_dim=1, action_dim=1)
    _obs, _actions, returns, next_obs, _terminated, discounts = _step(acc, [0, 1], 0, [1.0, 2.0])
    np.testing.assert_array_equal(returns, [1.0, 2.0])
    np.testing.assert_array_equal(discounts, [GAMMA, GAMMA])
    np.testing.assert_array_equal(next_obs[:, 0], [1.0, 11.0])
    assert acc.pending == 0


def test_three_step_returns_discounts_and_bootstrap_states():
    acc = NStepAccumulator(3, GAMMA, obs_dim=1, action_dim=1)
    assert _step(acc, [0, 1], 0, [1.0, 10.0])[0].size == 0
    assert _step(acc, [0, 1], 1, [2.0, 20.0])[0].size == 0
    obs, actions, returns, next_obs, terminated, discounts = _step(acc, [0, 1], 2, [4.0, 40.0])
    # the transitions of t = 0 are complete: R = r0 + g r1 + g^2 r2, bootstrap at s_3
    np.testing.assert_array_equal(obs[:, 0], [0.0, 10.0])
    np.testing.assert_array_equal(actions[:, 0], [-0.0, -10.0])
    np.testing.assert_allclose(returns, [1 + 0.5 * 2 + 0.25 * 4, 10 + 0.5 * 20 + 0.25 * 40])
    np.testing.assert_array_equal(next_obs[:, 0], [3.0, 13.0])
    np.testing.assert_array_equal(discounts, [GAMMA**3, GAMMA**3])
    assert not terminated.any() and acc.pending == 4


def test_an_ended_episode_emits_its_pending_transitions_with_fewer_steps():
    acc = NStepAccumulator(3, GAMMA, obs_dim=1, action_dim=1)
    _step(acc, [0, 1], 0, [1.0, 1.0])
    # env 0 terminates at t = 1, env 1 is truncated there: both bootstrap at s_2 (env 1 only)
    obs, _, returns, next_obs, terminated, discounts = _step(
        acc, [0, 1], 1, [2.0, 2.0], terminated=[0], truncated=[1]
    )
    np.testing.assert_array_equal(obs[:, 0], [0.0, 10.0, 1.0, 11.0])  # arrival order
    np.testing.assert_allclose(returns, [2.0, 2.0, 2.0, 2.0])
    np.testing.assert_array_equal(discounts, [GAMMA**2, GAMMA**2, GAMMA, GAMMA])
    np.testing.assert_array_equal(next_obs[:, 0], [2.0, 12.0, 2.0, 12.0])
    np.testing.assert_array_equal(terminated, [True, False, True, False])
    assert acc.pending == 0


def test_a_faulted_environment_is_cut_at_its_last_valid_state():
    acc = NStepAccumulator(3, GAMMA, obs_dim=1, action_dim=1)
    _step(acc, [0, 1], 0, [1.0, 1.0])
    _step(acc, [0, 1], 1, [2.0, 2.0])
    obs, _, returns, next_obs, terminated, discounts = acc.cut(1, np.array([12.0]))
    np.testing.assert_array_equal(obs[:, 0], [10.0, 11.0])
    np.testing.assert_allclose(returns, [2.0, 2.0])
    np.testing.assert_array_equal(discounts, [GAMMA**2, GAMMA])
    np.testing.assert_array_equal(next_obs[:, 0], [12.0, 12.0])
    assert not terminated.any()
    # env 1 faulted at t = 2: only env 0 steps; its t = 0 transition completes
    obs, *_ = _step(acc, [0], 2, [4.0])
    np.testing.assert_array_equal(obs[:, 0], [0.0])
    assert acc.pending == 2


def test_pending_transitions_survive_a_checkpoint():
    acc = NStepAccumulator(3, GAMMA, obs_dim=1, action_dim=1)
    _step(acc, [0, 1], 0, [1.0, 1.0])
    _step(acc, [0, 1], 1, [2.0, 2.0])
    copy = NStepAccumulator(3, GAMMA, obs_dim=1, action_dim=1)
    copy.load_state_arrays(acc.state_arrays())
    for a, b in zip(
        _step(acc, [0, 1], 2, [4.0, 4.0]), _step(copy, [0, 1], 2, [4.0, 4.0]), strict=True
    ):
        np.testing.assert_array_equal(a, b)

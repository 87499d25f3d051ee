"""Every option of spec §2 changes what it should."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ba2c import BA2C

SMALL = {"n_envs": 8, "pre_execution_factor": 1, "seed": 2}


def _run(updates=4, **options):
    return BA2C("Pendulum-v1", **{**SMALL, **options}).learn(8 * updates)


@pytest.fixture(scope="module")
def baseline():
    return _run()


@pytest.mark.parametrize("options", [
    {"ignore_std": True}, {"pseudo_target": "paper"},
    {"normalize_advantages": False}, {"lr_decay": 1.0}, {"expansion": 3.0}, {"kappa": 1e-4},
    {"action_clip": 0.001}, {"p_reset": 0.2}, {"num_iterations": 1}, {"beta_actor": 0.1},
    {"beta_critic": 0.2}, {"gamma": 0.99}, {"alpha": 0.07}, {"lr_floor": 0.0, "lr_decay": 0.5},
    {"observe_after_preexecution": False},
    {"actor": "torch", "torch_lr": 0.01}, {"actor": "ivon", "ivon_lr": 0.05},
])
def test_option_changes_the_run(baseline, options):
    run = _run(**options)
    obs = np.random.default_rng(1).normal(size=(16, 3))
    changed = (not np.array_equal(run.curve, baseline.curve)
               or not np.array_equal(run.predict(obs, deterministic=True)[0],
                                     baseline.predict(obs, deterministic=True)[0]))
    assert changed, options


def test_torch_and_ivon_learning_rates_matter():
    obs = np.random.default_rng(1).normal(size=(16, 3))
    for kind, field in (("torch", "torch_lr"), ("ivon", "ivon_lr")):
        a = _run(actor=kind, critic=kind)
        b = _run(actor=kind, critic=kind, **{field: 0.5})
        assert not np.array_equal(a.predict(obs, deterministic=True)[0],
                                  b.predict(obs, deterministic=True)[0]), field


def test_ignore_std_uses_the_betas():
    run = _run(ignore_std=True, beta_actor=0.07)
    assert run.last_metrics["action/std/p10"] == pytest.approx(0.07)
    assert run.last_metrics["action/std/p90"] == pytest.approx(0.07)
    assert run.last_metrics["critic/value_std/mean"] == pytest.approx(0.4)


def test_action_clip_bounds_the_action_means():
    run = _run(action_clip=0.25, updates=6)
    actions, _ = run.predict(np.random.default_rng(0).normal(size=(200, 3)) * 5,
                             deterministic=True)
    assert np.all(np.abs(actions) <= 0.25 * 2.0 + 1e-12)


def test_expansion_scales_exploration():
    narrow = _run(expansion=1.0, ignore_std=True, beta_actor=0.1)
    wide = _run(expansion=8.0, ignore_std=True, beta_actor=0.1)
    assert wide.last_metrics["action/deviation/mean"] > 3 * narrow.last_metrics[
        "action/deviation/mean"]


def test_p_reset_one_resets_every_step():
    run = BA2C("Pendulum-v1", n_envs=4, pre_execution_factor=0, p_reset=1.0, seed=0)
    run.learn(4 * 3)
    assert np.all(run.envs.episode_length == 0)
    assert run.episodes == []  # random resets are not completed episodes


def test_learning_rate_schedule_in_metrics():
    run = _run(alpha=0.05, lr_decay=0.5, updates=6)
    assert run.last_metrics["train/learning_rate"] == pytest.approx(0.005)  # floor 0.1 alpha
    run = _run(alpha=0.05, lr_decay=0.5, lr_floor=0.0, updates=6)
    assert run.last_metrics["train/learning_rate"] == pytest.approx(0.05 * 0.5**6)


def test_n_envs_and_num_iterations_reach_the_parts():
    run = BA2C("Pendulum-v1", n_envs=5, num_iterations=2, pre_execution_factor=0)
    assert run.actor.num_iterations == 2 and run.critic.num_iterations == 2
    run.learn(7)  # rounds up to whole updates of all environments
    assert run.num_timesteps == 10 and run.envs.n_envs == 5


def test_beta_reaches_the_regression_factor():
    run = BA2C("Pendulum-v1", beta_actor=0.08, beta_critic=0.3, **{"n_envs": 4})
    assert run.actor.nets[0].beta == 0.08 and run.critic.nets[0].beta == 0.3
    _, std = run.actor.predict(np.zeros((1, 3)))
    assert std.min() >= 0.08


def test_preexecution_gives_each_env_its_own_phase():
    run = BA2C("Pendulum-v1", n_envs=4, pre_execution_factor=3, seed=0)
    run.learn(4)
    # env i took 3 (i + 1) random steps before the first update, then one more
    np.testing.assert_array_equal(run.envs.episode_length, [4, 7, 10, 13])


class _TerminatingEnv(gym.Env):
    """Terminates every 3rd step, reward 1 per step."""

    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 0.5], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        return (np.array([self.t / 3, float(action[0])], dtype=np.float32), 1.0, self.t == 3,
                False, {})


def test_bootstrap_on_terminal_changes_terminal_td_targets():
    options = {"n_envs": 6, "pre_execution_factor": 0, "p_reset": 0.0, "seed": 0}
    correct = BA2C(_TerminatingEnv, **options).learn(6 * 3)
    reference = BA2C(_TerminatingEnv, bootstrap_on_terminal=True, **options).learn(6 * 3)
    # at the third step every env terminates: the correct targets are the reward alone
    assert correct.last_metrics["critic/td_target_mean/p10"] == 1.0
    assert correct.last_metrics["critic/td_target_std/p90"] == 0.0
    assert reference.last_metrics["critic/td_target_std/p10"] > 0.0

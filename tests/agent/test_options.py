"""Every option of docs/algorithm.md §2 changes what it should: beyond "the curve differs", each is
checked where it acts, on the inputs the actor and critic are given in one update
(recorded, and recomputed here from the formulas of docs/algorithm.md §2)."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pytest

from ba2c import BA2C
from tests.conftest import TerminatingEnv

SMALL = {"n_envs": 8, "pre_execution_factor": 1, "seed": 2}


def _run(updates=4, **options):
    return BA2C("Pendulum-v1", **{**SMALL, **options}).learn(8 * updates)


class _Recorder:
    """Wraps an approximator and records what it predicts and what it is trained on."""

    def __init__(self, inner) -> None:
        self.inner, self.predictions, self.trained = inner, [], []

    def predict(self, X):
        mean, std = self.inner.predict(X)
        self.predictions.append((np.array(X), mean.copy(), std.copy()))
        return mean, std

    def train(self, X, target_mean, target_std):
        self.trained.append((np.array(X), target_mean.copy(), target_std.copy()))
        self.inner.train(X, target_mean, target_std)

    def __getattr__(self, name):
        return getattr(self.inner, name)


@dataclass
class _Update:
    """One recorded update: what the actor and critic saw, the action noise, the step."""

    model: BA2C
    actor: _Recorder
    critic: _Recorder
    noise: np.ndarray
    result: object
    action: np.ndarray


def _recorded_update(env="Pendulum-v1", updates_before=0, **options) -> _Update:
    model = BA2C(env, **{**SMALL, "log_realised_shift": False, **options})
    if updates_before:
        model.learn(model.config.n_envs * updates_before)
    envs = model._ensure_envs()
    model.actor, model.critic = _Recorder(model.actor), _Recorder(model.critic)
    noise = copy.deepcopy(model.rng).standard_normal((envs.n_envs, model.action_dim))
    results, actions = [], []
    step = envs.step
    envs.step = lambda action: (
        actions.append(np.array(action)) or results.append(step(action)) or results[-1]
    )
    model.learn(envs.n_envs)
    return _Update(model, model.actor, model.critic, noise, results[0], actions[0])


def _distribution(update: _Update):
    """Spec §2 step 2 recomputed from the actor's recorded prediction."""
    cfg, model = update.model.config, update.model
    _, raw_mean, std = update.actor.predictions[0]
    if cfg.ignore_std:
        std = np.full_like(raw_mean, cfg.beta_actor)
    mean = np.clip(
        raw_mean, cfg.action_clip * model.action_low, cfg.action_clip * model.action_high
    )
    t = model.num_updates  # the recorded update was the t-th
    expansion = max(cfg.expansion * cfg.expansion_decay**t, cfg.expansion_floor * cfg.expansion)
    exploration = expansion * std
    action = np.clip(mean + exploration * update.noise, model.action_low, model.action_high)
    return mean, std, exploration, action


def _advantages(update: _Update):
    """Spec §2 step 4-5 recomputed from the critic's recorded predictions."""
    cfg = update.model.config
    (_, v, v_std), (_, v_next, v_next_std) = update.critic.predictions[:2]
    v, v_std, v_next, v_next_std = v[:, 0], v_std[:, 0], v_next[:, 0], v_next_std[:, 0]
    if cfg.ignore_std:
        v_std, v_next_std = np.full_like(v, cfg.beta_critic), np.full_like(v, cfg.beta_critic)
    keep = 1.0 if cfg.bootstrap_on_terminal else 1.0 - update.result.terminated
    td_mean = update.result.rewards + cfg.gamma * keep * v_next
    td_std = cfg.gamma * keep * v_next_std
    adv_mean, adv_std = td_mean - v, np.sqrt(td_std**2 + v_std**2)
    scale = min(1 / (np.std(adv_mean, ddof=1) + 1e-8), 10.0) if cfg.normalize_advantages else 1.0
    return td_mean, td_std, adv_mean * scale, adv_std * scale, scale


@pytest.fixture(scope="module")
def baseline():
    return _run()


@pytest.mark.parametrize(
    "options",
    [
        {"ignore_std": True},
        {"pseudo_target": "paper"},
        {"normalize_advantages": False},
        {"lr_decay": 1.0},
        {"expansion": 3.0},
        {"kappa": 1e-4},
        {"action_clip": 0.001},
        {"p_reset": 0.2},
        {"num_iterations": 1},
        {"beta_actor": 0.1},
        {"beta_critic": 0.2},
        {"gamma": 0.99},
        {"alpha": 0.07},
        {"lr_floor": 0.0, "lr_decay": 0.5},
        {"expansion_decay": 0.5},
        {"observe_after_preexecution": False},
        {"actor": "torch", "torch_lr": 0.01},
        {"actor": "ivon", "ivon_lr": 0.05},
    ],
)
def test_option_changes_the_run(baseline, options):
    run = _run(**options)
    obs = np.random.default_rng(1).normal(size=(16, 3))
    changed = not np.array_equal(run.curve, baseline.curve) or not np.array_equal(
        run.predict(obs, deterministic=True)[0], baseline.predict(obs, deterministic=True)[0]
    )
    assert changed, options


def test_torch_and_ivon_learning_rates_matter():
    obs = np.random.default_rng(1).normal(size=(16, 3))
    for kind, field in (("torch", "torch_lr"), ("ivon", "ivon_lr")):
        a = _run(actor=kind, critic=kind)
        b = _run(actor=kind, critic=kind, **{field: 0.5})
        assert not np.array_equal(
            a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0]
        ), field


def test_ignore_std_uses_the_betas():
    run = _run(ignore_std=True, beta_actor=0.07)
    assert run.last_metrics["action/std/p10"] == pytest.approx(0.07)
    assert run.last_metrics["action/std/p90"] == pytest.approx(0.07)
    assert run.last_metrics["critic/value_std/mean"] == pytest.approx(0.4)


def test_action_clip_bounds_the_action_means():
    run = _run(action_clip=0.25, updates=6)
    actions, _ = run.predict(np.random.default_rng(0).normal(size=(200, 3)) * 5, deterministic=True)
    assert np.all(np.abs(actions) <= 0.25 * 2.0 + 1e-12)


def test_expansion_scales_exploration():
    narrow = _run(expansion=1.0, ignore_std=True, beta_actor=0.1)
    wide = _run(expansion=8.0, ignore_std=True, beta_actor=0.1)
    assert (
        wide.last_metrics["action/deviation/mean"]
        > 3 * narrow.last_metrics["action/deviation/mean"]
    )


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


def test_bootstrap_on_terminal_changes_terminal_td_targets():
    options = {"n_envs": 6, "pre_execution_factor": 0, "p_reset": 0.0, "seed": 0}
    correct = BA2C(TerminatingEnv, **options).learn(6 * 3)
    reference = BA2C(TerminatingEnv, bootstrap_on_terminal=True, **options).learn(6 * 3)
    # at the third step every env terminates: the correct targets are the reward alone
    assert correct.last_metrics["critic/td_target_mean/p10"] == 1.0
    assert correct.last_metrics["critic/td_target_std/p90"] == 0.0
    assert reference.last_metrics["critic/td_target_std/p10"] > 0.0


def test_ignore_std_uses_beta_in_every_step():
    update = _recorded_update(ignore_std=True, beta_actor=0.07, beta_critic=0.3)
    model = update.model
    obs = np.random.default_rng(0).normal(size=(5, 3))
    _, _, std, exploration = model._action_distribution(obs)
    np.testing.assert_array_equal(std, np.full((5, 1), 0.07))
    np.testing.assert_array_equal(exploration, np.full((5, 1), 4.0 * 0.07))
    # the critic's targets: TD std gamma * beta_critic (Pendulum never terminates)
    _, _, td_std = update.critic.trained[0]
    np.testing.assert_array_equal(td_std, np.full((8, 1), 0.9 * 0.3))
    assert update.actor.predictions[0][2].min() > 0.07  # the predicted std was not beta


@pytest.mark.parametrize("variant", ["reference", "paper"])
def test_pseudo_targets_follow_the_variants_formulas(variant):
    update = _recorded_update(pseudo_target=variant, updates_before=2)
    cfg, model = update.model.config, update.model
    mean, std, exploration, action = _distribution(update)
    _, _, adv_mean, adv_std, _ = _advantages(update)
    lr = 0.05 * 0.999**3
    a_mean, a_std = adv_mean[:, None], adv_std[:, None]
    if variant == "paper":  # eqs. 11-13: the un-expanded s, 1 / (2 s^2), a variance
        f = (action - mean) / (2 * std**2)
        target_std = np.sqrt(std**2 + lr**2 * a_std**2 * f**2)
    else:
        f = (action - mean) / exploration**2
        target_std = exploration + lr * a_std * f
    target_mean = np.clip(
        np.clip(
            mean + lr * a_mean * f, mean - cfg.kappa * exploration, mean + cfg.kappa * exploration
        ),
        cfg.action_clip * model.action_low,
        cfg.action_clip * model.action_high,
    )
    target_std = np.clip(target_std, 0.01, 2.0)
    _, trained_mean, trained_std = update.actor.trained[0]
    np.testing.assert_allclose(trained_mean, target_mean, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(trained_std, target_std, rtol=1e-12, atol=1e-15)


def test_bootstrap_on_terminal_gives_the_terminal_td_target():
    options = {"n_envs": 6, "pre_execution_factor": 0, "p_reset": 0.0, "seed": 0}
    for bootstrap in (False, True):
        # the third step of every env terminates
        update = _recorded_update(
            TerminatingEnv, updates_before=2, bootstrap_on_terminal=bootstrap, **options
        )
        assert update.result.terminated.all()
        v_next = update.critic.predictions[1][1][:, 0]
        _, td_mean, td_std = update.critic.trained[0]
        if bootstrap:  # the reference: r + gamma V(s') even at termination
            np.testing.assert_allclose(td_mean[:, 0], 1.0 + 0.9 * v_next, rtol=1e-15)
            assert np.all(td_std > 0)
        else:
            np.testing.assert_array_equal(td_mean[:, 0], 1.0)
            np.testing.assert_array_equal(td_std[:, 0], 0.0)


@pytest.mark.parametrize("normalize", [True, False])
def test_normalize_advantages_scales_the_advantages(normalize):
    update = _recorded_update(normalize_advantages=normalize, updates_before=1)
    td_mean, _, _, _, scale = _advantages(update)
    np.testing.assert_allclose(update.critic.trained[0][1][:, 0], td_mean, rtol=1e-15)
    metrics = update.model.last_metrics
    if normalize:
        assert scale != 1.0
        assert metrics["advantage/scaling_factor"] == pytest.approx(scale, rel=1e-12)
    else:
        assert metrics["advantage/scaling_factor"] == 1.0


def test_lr_floor_is_the_learning_rate_of_late_updates():
    for floor, expected in ((0.5, 0.5 * 0.05), (0.0, 0.05 * 0.5**4)):
        update = _recorded_update(
            lr_decay=0.5, lr_floor=floor, kappa=100.0, updates_before=3, action_clip=1.0
        )
        mean, _, exploration, action = _distribution(update)
        _, _, adv_mean, _, _ = _advantages(update)
        shift = update.actor.trained[0][1] - mean
        inside = np.abs(mean + shift) < 2.0 - 1e-9  # not clipped to the bounds
        f = (action - mean) / exploration**2
        np.testing.assert_allclose(
            shift[inside], (expected * adv_mean[:, None] * f)[inside], rtol=1e-10
        )


def test_independent_networks_gives_one_net_per_action_dimension():
    model = BA2C(
        "BipedalWalker-v3",
        seed=0,
        independent_networks=True,
        n_envs=4,
        pre_execution_factor=1,
        hidden_sizes=(8,),
    )
    assert [net.out_dim for net in model.actor.nets] == [1, 1, 1, 1]
    assert [net.out_dim for net in model.critic.nets] == [1]
    joint = BA2C("BipedalWalker-v3", seed=0, n_envs=4, hidden_sizes=(8,))
    assert [net.out_dim for net in joint.actor.nets] == [4]


def test_expansion_and_kappa_shape_exploration_and_targets():
    update = _recorded_update(expansion=2.5, kappa=1e-6, updates_before=1)
    mean, std, exploration, _ = _distribution(update)
    np.testing.assert_array_equal(exploration, 2.5 * std)
    # every shift is far larger than kappa S: each target sits on mu +- kappa S
    shift = update.actor.trained[0][1] - mean
    np.testing.assert_allclose(np.abs(shift), 1e-6 * exploration, rtol=1e-6)


def test_expansion_decay_narrows_exploration_down_to_its_floor():
    """The t-th update explores with ``max(expansion * decay^t, floor * expansion)`` times
    the actor's std: decayed on the 2nd update, at the floor on the 4th, constant (the
    paper) with the default decay 1."""
    for options, before, factor in (
        ({"expansion_decay": 0.8}, 1, 4.0 * 0.8**2),
        ({"expansion_decay": 0.5, "expansion_floor": 0.3}, 3, 0.3 * 4.0),
        ({}, 3, 4.0),
    ):
        update = _recorded_update(updates_before=before, **options)
        _, std, _, _ = _distribution(update)
        model = update.model
        expected = np.clip(
            update.actor.predictions[0][1].clip(0.9 * model.action_low, 0.9 * model.action_high)
            + factor * std * update.noise,
            model.action_low,
            model.action_high,
        )
        np.testing.assert_allclose(update.action, expected, rtol=1e-12, atol=1e-15)
        # the pseudo targets use the same exploration std (they sit within kappa S of mu)
        np.testing.assert_array_less(
            np.abs(update.actor.trained[0][1] - update.actor.predictions[0][1].clip(-1.8, 1.8)),
            1.25 * factor * std + 1e-12,
        )


def test_action_clip_bounds_means_and_targets():
    update = _recorded_update(action_clip=0.3, updates_before=1)
    mean, _, _, _ = _distribution(update)
    assert np.all(np.abs(mean) <= 0.3 * 2.0)
    assert np.all(np.abs(update.actor.trained[0][1]) <= 0.3 * 2.0 + 1e-12)


def test_p_reset_zero_never_resets():
    run = BA2C("Pendulum-v1", n_envs=4, pre_execution_factor=0, p_reset=0.0, seed=0)
    run.learn(4 * 5)
    np.testing.assert_array_equal(run.envs.episode_length, [5, 5, 5, 5])

"""The scale options beyond the paper (docs/presets.md): observation and reward
normalisation, the FG actor's output prior, Adam steps per update, and presets.

Each is off by default (the paper's runs keep their keys); each does what it says, is saved
with the model, and a run killed with SIGKILL and resumed equals an uninterrupted one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ba2c import BA2C
from ba2c.agent.config import BA2CConfig
from ba2c.agent.normalization import ObservationNormalizer, ReturnScaler, RunningMeanStd
from ba2c.cli import main
from ba2c.errors import UsageError

from .test_resume import _family_args, _kill_after_checkpoint, _read, _resume, _train

NEW_FIELDS = (
    "normalize_observations",
    "observation_clip",
    "observation_stats_updates",
    "normalize_rewards",
    "reward_clip",
    "actor_prior_std",
    "torch_steps",
    "n_step",
    "pseudo_target_base",
    "actor_window",
    "critic_window",
    "expansion_decay",
    "expansion_floor",
    "decay_target_std",
    "preset",
)


def test_running_statistics_equal_numpys_over_all_rows():
    rng = np.random.default_rng(1)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) for n in (5, 17, 1, 40)]
    stats = RunningMeanStd((4,), epsilon=0.0)
    stats.count = 0.0  # no prior pseudo-count: the plain mean and variance
    for batch in batches:
        stats.update(batch)
    rows = np.concatenate(batches)
    np.testing.assert_allclose(stats.mean, rows.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(stats.var, rows.var(axis=0), rtol=1e-12)
    assert stats.count == len(rows)


def test_observation_normalizer_standardises_clips_and_freezes():
    rng = np.random.default_rng(2)
    normalizer = ObservationNormalizer(2, clip=3.0, stats_updates=2)
    for _ in range(2):
        normalizer.update(rng.normal([10.0, -5.0], [4.0, 0.5], size=(2000, 2)))
    assert normalizer.frozen
    frozen_mean = normalizer.stats.mean.copy()
    normalizer.update(rng.normal(100.0, 1.0, size=(50, 2)))  # ignored once frozen
    np.testing.assert_array_equal(normalizer.stats.mean, frozen_mean)
    scaled = normalizer(rng.normal([10.0, -5.0], [4.0, 0.5], size=(4000, 2)))
    np.testing.assert_allclose(scaled.mean(axis=0), 0.0, atol=0.05)
    np.testing.assert_allclose(scaled.std(axis=0), 1.0, atol=0.05)
    assert normalizer(np.array([[1e6, -1e6]])).tolist() == [[3.0, -3.0]]


def test_return_scaler_divides_by_the_std_of_the_discounted_returns():
    scaler = ReturnScaler(n_envs=2, gamma=0.5, clip=100.0)
    scaler.stats.count = 0.0
    rewards = np.array([1.0, 2.0])
    returns = []
    expected_returns = np.zeros(2)
    for step in range(6):
        ended = np.array([step == 2, False])
        scaled = scaler(rewards, ended)
        expected_returns = expected_returns * 0.5 + rewards
        returns.append(expected_returns.copy())
        std = np.sqrt(np.var(np.concatenate(returns)) + 1e-8)
        np.testing.assert_allclose(scaled, rewards / std, rtol=1e-12)
        expected_returns[ended] = 0.0
    assert scaler.returns[0] == 1.0 + 0.5 * 1.0 + 0.25 * 1.0  # reset after step 2


def test_paper_defaults_keep_their_run_keys():
    key = BA2CConfig().key_dict()
    assert not set(NEW_FIELDS) & set(key)
    assert BA2CConfig.from_dict(key) == BA2CConfig()


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("observation_clip", 0.0, "> 0"),
        ("reward_clip", float("inf"), "> 0"),
        ("observation_stats_updates", -1, ">= 0"),
        ("actor_prior_std", -0.1, ">= 0"),
        ("torch_steps", 0, ">= 1"),
        ("expansion_decay", 0.0, r"\(0, 1\]"),
        ("expansion_decay", 1.5, r"\(0, 1\]"),
        ("expansion_floor", 0.0, r"\(0, 1\]"),
        ("normalize_rewards", "yes", "True or False"),
    ],
)
def test_bad_values_name_the_field(field, value, allowed):
    with pytest.raises(ValueError, match=f"{field}=.*{allowed}"):
        BA2CConfig().replace(**{field: value})


def test_an_unknown_preset_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown preset 'fastest'; known presets: "):
        BA2CConfig().replace(preset="fastest")


def test_a_preset_sets_its_fields_and_later_changes_win(monkeypatch):
    monkeypatch.setitem(
        BA2CConfig.PRESETS, "probe", {"normalize_observations": True, "alpha": 0.07}
    )
    config = BA2CConfig().replace(preset="probe", alpha=0.06)
    assert (config.preset, config.normalize_observations, config.alpha) == ("probe", True, 0.06)
    # a saved config is read as it was saved, not expanded again
    assert BA2CConfig.from_dict(config.to_dict()).alpha == 0.06


def test_actor_prior_std_sets_a_fresh_actors_std_to_that_share_of_the_range():
    model = BA2C("Pendulum-v1", n_envs=4, actor_prior_std=0.3, seed=3)  # bounds +-2
    plain = BA2C("Pendulum-v1", n_envs=4, seed=3)
    probe = np.random.default_rng(0).standard_normal((256, 3))
    beta = model.config.beta_actor
    weight_std = np.sqrt(np.mean(model.actor.predict(probe)[1] ** 2) - beta**2)
    assert weight_std == pytest.approx(0.3 * 2.0, rel=1e-9)
    assert np.sqrt(np.mean(plain.actor.predict(probe)[1] ** 2) - beta**2) > 1.0
    # the prior's shape is kept: the means are the plain prior's, scaled
    ratio = model.actor.predict(probe)[0] / plain.actor.predict(probe)[0]
    np.testing.assert_allclose(ratio, ratio[0, 0], rtol=1e-9)


def test_torch_steps_take_that_many_adam_steps():
    obs = np.random.default_rng(0).normal(size=(64, 3))
    target = np.full((64, 1), 0.5)
    errors = []
    for steps in (1, 5):
        model = BA2C("Pendulum-v1", n_envs=4, actor="torch", torch_steps=steps, seed=0)
        model.actor.train(obs, target, np.full_like(target, 0.05))
        errors.append(float(np.mean((model.actor.predict(obs)[0] - target) ** 2)))
    assert errors[1] < errors[0]


def test_normalised_inputs_reach_the_networks_and_predict_uses_them():
    model = BA2C("Pendulum-v1", n_envs=8, normalize_observations=True, seed=1)
    model.learn(8 * 5)
    stats = model.obs_normalizer.stats
    assert model.obs_normalizer.updates == 5
    obs = np.array([[1.0, 0.0, 8.0]])
    expected = np.clip((obs - stats.mean) / np.sqrt(stats.var + 1e-8), -10, 10)
    np.testing.assert_allclose(
        model.predict(obs, deterministic=True)[0],
        np.clip(model.actor.predict(expected)[0], -1.8, 1.8),
    )


def test_normalisers_are_saved_and_a_loaded_model_continues_identically(tmp_path):
    settings = {"n_envs": 8, "normalize_observations": True, "normalize_rewards": True}
    whole = BA2C("Pendulum-v1", seed=2, **settings).learn(8 * 20)
    first = BA2C("Pendulum-v1", seed=2, **settings).learn(8 * 10)
    first.save(tmp_path / "half", include_envs=True)
    loaded = BA2C.load(tmp_path / "half")
    assert loaded.obs_normalizer.state() == first.obs_normalizer.state()
    assert loaded.reward_scaler.state() == first.reward_scaler.state()
    loaded.learn(8 * 10)
    np.testing.assert_array_equal(loaded.curve, whole.curve)
    assert loaded.obs_normalizer.state() == whole.obs_normalizer.state()


SCALE_FLAGS = ["--normalize-observations", "--normalize-rewards", "--actor-prior-std", "0.3"]


@pytest.mark.slow
@pytest.mark.parametrize("env", ["Pendulum-v1", "Reacher-v5"])
def test_scaled_run_killed_and_resumed_equals_an_uninterrupted_one(env, tmp_path):
    args = [*_family_args(env), *SCALE_FLAGS]
    warm = _train(
        *args[:2],
        "--n-envs",
        "4",
        "--steps",
        "8",
        "--no-progress",
        "--no-tensorboard",
        "--runs-dir",
        str(tmp_path / "warm"),
        "--name",
        "w",
    )
    assert warm.returncode == 0, warm.stderr  # fills numba's cache for both runs
    reference = _train(*args, "--runs-dir", str(tmp_path / "full"), "--name", "run")
    assert reference.returncode == 0, reference.stderr
    folder = _kill_after_checkpoint(tmp_path, args)
    _resume(folder)
    full = tmp_path / "full" / "run"
    for name in ("curve.csv", "episodes.csv", "metrics.csv"):
        assert _read(folder / name) == _read(full / name), name


# ---------------------------------------------------------------------- BOAC
BOAC_SCALED = {
    "n_envs": 2,
    "warmup_steps": 64,
    "block_size": 16,
    "buffer_size": 256,
    "hidden_sizes": (8,),
    "normalize_observations": True,
    "normalize_rewards": True,
}


def test_boac_defaults_keep_their_run_keys():
    from ba2c.offpolicy.config import BOACConfig

    added = set(NEW_FIELDS) - {"n_step", "actor_window", "critic_window", "torch_steps"}
    added -= {"actor_prior_std", "pseudo_target_base", "expansion_decay", "expansion_floor"}
    added -= {"decay_target_std"}
    assert not added & set(BOACConfig().key_dict())  # BOAC has its own windows and n_step


def test_boac_measures_the_reward_scale_over_the_warm_up_only():
    from ba2c import BOAC

    model = BOAC("Pendulum-v1", seed=3, **BOAC_SCALED)
    model.learn(64)
    scale = model.reward_scaler.scale
    assert scale > 1.0  # Pendulum's returns spread over several units
    model.learn(64)
    assert model.reward_scaler.scale == scale
    assert model.obs_normalizer.updates == 64  # one per step of all environments


@pytest.mark.parametrize("env", ["Pendulum-v1", "Reacher-v5"])
def test_boac_with_normalisation_resumes_bit_for_bit(env, tmp_path):
    from ba2c import BOAC

    whole = BOAC(env, seed=4, **BOAC_SCALED).learn(160)
    first = BOAC(env, seed=4, **BOAC_SCALED).learn(80)
    first.save(tmp_path / "half", include_envs=True)
    loaded = BOAC.load(tmp_path / "half")
    assert loaded.obs_normalizer.state() == first.obs_normalizer.state()
    assert loaded.reward_scaler.state() == first.reward_scaler.state()
    loaded.learn(80)
    np.testing.assert_array_equal(loaded.curve, whole.curve)
    obs = np.random.default_rng(0).normal(size=(8, loaded.obs_dim))
    np.testing.assert_array_equal(loaded.predict(obs)[0], whole.predict(obs)[0])


def test_a_window_keeps_the_prior_times_the_last_batches_only():
    model = BA2C("Pendulum-v1", n_envs=8, actor_window=3, critic_window=2, seed=5)
    prior_tau, prior_rho = model.actor.nets[0].posterior_natural()
    model.learn(8 * 6)
    for approximator, window in ((model.actor, 3), (model.critic, 2)):
        sites = approximator.sites[0]
        assert sites.keys() == list(range(6 - window, 6))
    tau, rho = model.actor.nets[0].posterior_natural()
    messages = [model.actor.sites[0].message(k) for k in range(3, 6)]
    np.testing.assert_allclose(tau, prior_tau + sum(m[0] for m in messages), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rho, prior_rho + sum(m[1] for m in messages), rtol=1e-9)


def test_a_windowed_model_is_saved_and_continues_identically(tmp_path):
    settings = {"n_envs": 8, "actor_window": 3, "critic_window": 4, "actor_prior_std": 0.3}
    whole = BA2C("Pendulum-v1", seed=7, **settings).learn(8 * 12)
    first = BA2C("Pendulum-v1", seed=7, **settings).learn(8 * 6)
    first.save(tmp_path / "half", include_envs=True)
    loaded = BA2C.load(tmp_path / "half")
    assert loaded.actor.sites[0].keys() == [3, 4, 5]
    loaded.learn(8 * 6)
    np.testing.assert_array_equal(loaded.curve, whole.curve)
    obs = np.random.default_rng(0).normal(size=(8, 3))
    np.testing.assert_array_equal(loaded.predict(obs)[0], whole.predict(obs)[0])


def test_n_step_targets_sum_the_next_rewards_and_bootstrap_gamma_n_on(monkeypatch):
    import ba2c.agent.ba2c as ba2c_module
    from ba2c.agent.envs import EnvBatch

    targets, step_rewards = [], []
    td_targets, step = ba2c_module.td_targets, EnvBatch.step

    def recording_targets(rewards, v_next, v_next_std, terminated, gamma, bootstrap):
        targets.append((rewards.copy(), np.broadcast_to(gamma, rewards.shape).copy()))
        return td_targets(rewards, v_next, v_next_std, terminated, gamma, bootstrap)

    def recording_step(self, action):
        result = step(self, action)
        step_rewards.append(result.rewards.copy())
        return result

    monkeypatch.setattr(ba2c_module, "td_targets", recording_targets)
    monkeypatch.setattr(EnvBatch, "step", recording_step)
    model = BA2C("Pendulum-v1", n_envs=4, n_step=3, p_reset=0.0, pre_execution_factor=0, seed=8)
    model.learn(4 * 6)
    # nothing is complete before the third step; then one 3-step transition per env
    assert len(targets) == 4 and model.nstep.pending == 4 * 2
    gamma = model.config.gamma
    for k, (rewards, discounts) in enumerate(targets):
        r = step_rewards[k : k + 3]
        np.testing.assert_allclose(rewards, r[0] + gamma * r[1] + gamma**2 * r[2], rtol=1e-12)
        np.testing.assert_allclose(discounts, gamma**3, rtol=1e-12)


def test_an_n_step_model_resumes_bit_for_bit(tmp_path):
    settings = {"n_envs": 8, "n_step": 4, "p_reset": 0.05, "normalize_observations": True}
    whole = BA2C("Pendulum-v1", seed=9, **settings).learn(8 * 30)
    first = BA2C("Pendulum-v1", seed=9, **settings).learn(8 * 15)
    first.save(tmp_path / "half", include_envs=True)
    loaded = BA2C.load(tmp_path / "half")
    assert loaded.nstep.pending == first.nstep.pending > 0
    loaded.learn(8 * 15)
    np.testing.assert_array_equal(loaded.curve, whole.curve)
    obs = np.random.default_rng(0).normal(size=(8, 3))
    np.testing.assert_array_equal(loaded.predict(obs)[0], whole.predict(obs)[0])


def test_pseudo_targets_step_from_the_base_they_are_given():
    from ba2c.agent.targets import pseudo_targets

    action, mean, std = np.array([[0.3]]), np.array([[0.1]]), np.array([[0.05]])
    exploration = 4 * std
    arguments = (action, mean, std, exploration, np.array([1.0]), np.array([0.0]))
    settings = {"lr": 0.05, "kappa": 1.25, "action_clip": 0.9}
    bounds = {"low": np.array([-2.0]), "high": np.array([2.0])}
    drawn = pseudo_targets(*arguments, **settings, **bounds)[0]
    moved = pseudo_targets(*arguments, **settings, **bounds, base=np.array([[0.5]]))[0]
    step = 0.05 * (0.3 - 0.1) / exploration**2  # the same step, from the other mean
    np.testing.assert_allclose(drawn, 0.1 + step)
    np.testing.assert_allclose(moved, 0.5 + step)


def test_current_base_changes_n_step_runs_only():
    one = [
        BA2C("Pendulum-v1", n_envs=4, seed=10, pseudo_target_base=b).learn(4 * 8).curve
        for b in ("sampled", "current")
    ]
    np.testing.assert_array_equal(*one)  # one-step targets: the mean has not moved
    n = [
        BA2C("Pendulum-v1", n_envs=4, seed=10, n_step=3, pseudo_target_base=b).learn(4 * 12)
        for b in ("sampled", "current")
    ]
    assert not np.array_equal(
        n[0].actor.predict(np.ones((1, 3)))[0], n[1].actor.predict(np.ones((1, 3)))[0]
    )


def _assert_documented_and_listed(
    preset: str, capsys: pytest.CaptureFixture, config_class: type = BA2CConfig
) -> None:
    """Every setting of ``preset`` is written in docs/presets.md as `name=value`, and
    ``ba2c train --help`` lists the preset with its settings under its algorithm."""
    docs = (Path(__file__).parents[2] / "docs" / "presets.md").read_text()
    settings = config_class.PRESETS[preset]
    for name, value in settings.items():
        assert f"`{name}={value}`" in docs, name
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    title = "BA2C" if config_class is BA2CConfig else "BOAC"
    listed = ", ".join(f"--{name.replace('_', '-')} {value}" for name, value in settings.items())
    assert f"{title} '{preset}': {listed}" in " ".join(capsys.readouterr().out.split())


def test_the_tuned_preset_is_what_the_docs_say_and_help_lists_it(capsys):
    model = BA2C("Pendulum-v1", n_envs=4, preset="tuned", seed=0)
    config = model.config
    assert (config.preset, config.normalize_observations, config.n_step) == ("tuned", True, 3)
    assert (config.observation_stats_updates, config.alpha, config.actor) == (
        0,
        BA2CConfig().alpha,
        "fg",
    )
    model.close()
    _assert_documented_and_listed("tuned", capsys)
    with pytest.raises(UsageError, match="unknown preset"):
        BA2CConfig().replace(preset="fastest")


def test_the_annealed_preset_is_what_the_docs_say_and_narrows_exploration(capsys):
    model = BA2C("Pendulum-v1", n_envs=4, preset="annealed", seed=0)
    config = model.config
    assert (config.preset, config.actor, config.critic) == ("annealed", "torch", "fg")
    assert (config.normalize_observations, config.n_step) == (True, 3)
    # the exploration factor: 4 x 0.999 at the first update, 4 x 0.999^1000 at the last
    # of 256k steps (256 environments), a quarter of 4 from update 1,386 on
    assert model._expansion() == pytest.approx(4 * 0.999)
    model.num_updates = 999
    assert model._expansion() == pytest.approx(4 * 0.999**1000)
    model.num_updates = 5_000
    assert model._expansion() == 1.0
    model.close()
    _assert_documented_and_listed("annealed", capsys)


def test_the_boac_preset_scaled_is_what_the_docs_say_and_sets_the_critics_scale(capsys):
    from ba2c import BOAC, BOACConfig

    model = BOAC("Pendulum-v1", preset="scaled", seed=0)
    config = model.config
    # the critics learn Q itself, not (1 - gamma) Q: their TD targets scale with it
    assert (config.preset, config.value_scale, config.critic_scale) == ("scaled", 1.0, 1.0)
    assert BOACConfig().critic_scale == pytest.approx(0.1)
    assert (config.gamma, config.actor, config.normalize_rewards) == (0.9, "fg", False)
    model.close()
    _assert_documented_and_listed("scaled", capsys, BOACConfig)
    with pytest.raises(UsageError, match="unknown preset 'scaled'; known presets: tuned"):
        BA2CConfig().replace(preset="scaled")


def test_the_boac_preset_quick_is_what_the_docs_say_and_explores_less(capsys):
    from ba2c import BOAC, BOACConfig

    model = BOAC("Pendulum-v1", preset="quick", seed=0)
    config = model.config
    assert (config.preset, config.critic_scale, config.alpha) == ("quick", 1.0, 1.0)
    assert (config.updates_per_step, config.expansion) == (2, 3.0)
    assert (BOACConfig().alpha, BOACConfig().updates_per_step, BOACConfig().expansion) == (
        0.5,
        1,
        4.0,
    )
    # the exploration std is 3, not 4, times the actor's predicted std
    obs = np.random.default_rng(0).normal(size=(5, model.obs_dim))
    mean, std = model._policy(obs)
    acting_mean, exploration = model._acting(obs)
    np.testing.assert_array_equal(acting_mean, mean)
    np.testing.assert_allclose(exploration, 3.0 * std, rtol=0, atol=0)
    # a setting given beside the preset wins over it
    other = BOAC("Pendulum-v1", preset="quick", expansion=4.0)
    assert other.config.expansion == 4.0
    model.close()
    other.close()
    _assert_documented_and_listed("quick", capsys, BOACConfig)

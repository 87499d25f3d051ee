"""BOAC: replay bookkeeping, TD and pseudo targets, seeds, and learning on Pendulum."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c import BOAC, BOACConfig

SMALL = {
    "n_envs": 4,
    "block_size": 32,
    "buffer_size": 128,
    "warmup_steps": 64,
    "critic_window": 3,
    "actor_window": 2,
    "hidden_sizes": (8, 8),
    "n_step": 1,  # one-step transitions: the buffer's rows are the env steps, in order
}


def _model(seed: int = 0, **overrides) -> BOAC:
    return BOAC("Pendulum-v1", seed=seed, **{**SMALL, **overrides})


def test_replay_never_counts_a_block_twice():
    model = _model()
    model.learn(800)  # 25 blocks through a buffer of 4: many replays and evictions
    held = set(model.buffer.held_blocks())
    assert model.buffer.complete_blocks >= 20
    for network, window in [(model.actor, 2)] + [(critic, 3) for critic in model.critics]:
        keys = network.keys()
        assert len(keys) == window and len(set(keys)) == len(keys)
        assert set(keys) <= held  # evicted blocks left every posterior
        # the posterior is the prior times exactly one message per key
        arrays = network.state_arrays()
        tau, rho = network.net.posterior_natural()
        np.testing.assert_allclose(tau, arrays["base_tau"] + arrays["site_tau"].sum(0), atol=1e-8)
        np.testing.assert_allclose(rho, arrays["base_rho"] + arrays["site_rho"].sum(0), atol=1e-8)


def test_new_blocks_are_trained_before_replays():
    model = _model(warmup_steps=96)
    model.learn(92)  # warm-up only: two complete blocks, none trained
    assert model.blocks_trained == 0 and model.buffer.complete_blocks == 2
    first = model._next_block(), model._next_block()
    assert first == (0, 1)
    draws = {model._next_block() for _ in range(40)}
    assert draws == {0, 1}  # then replays over the buffer


def test_td_targets_clip_to_the_lower_critic_and_stop_at_termination():
    model = _model()
    model.learn(96)
    rng = np.random.default_rng(0)
    next_obs = rng.normal(size=(6, 3))
    reward = rng.normal(size=6)
    terminated = np.array([False, True, False, False, True, False])
    gamma = model.config.gamma
    discount = gamma ** np.array([1, 1, 2, 3, 3, 1])  # n-step transitions of 1 to 3 steps
    mean, std = model._td_targets(reward, next_obs, terminated, discount)
    action, _ = model._policy(next_obs)
    inputs = np.concatenate([next_obs, model._scaled(action)], axis=1)
    q = [target.predict(inputs) for target in model.target_critics]
    lowest = np.minimum(q[0][0][:, 0], q[1][0][:, 0])
    scale = model.config.critic_scale
    assert scale == pytest.approx(1 - gamma)
    np.testing.assert_allclose(mean, scale * reward + discount * (1 - terminated) * lowest)
    assert np.all(std[terminated] == 0) and np.all(std[~terminated] > 0)


@pytest.mark.parametrize("n_critics", [1, 2])
def test_td_targets_with_a_std_penalty_take_the_lowest_mean_minus_penalty_std(n_critics):
    penalty = 1.5
    model = _model(n_critics=n_critics, target_std_penalty=penalty)
    model.learn(96)
    rng = np.random.default_rng(1)
    next_obs = rng.normal(size=(8, 3))
    reward = rng.normal(size=8)
    terminated = np.array([False, False, True, False, False, False, True, False])
    discount = np.full(8, model.config.gamma)
    mean, std = model._td_targets(reward, next_obs, terminated, discount)
    action, _ = model._policy(next_obs)
    inputs = np.concatenate([next_obs, model._scaled(action)], axis=1)
    q = [target.predict(inputs) for target in model.target_critics]
    values = np.stack([m[:, 0] - penalty * s[:, 0] for m, s in q])
    chosen = np.argmin(values, axis=0)
    rows = np.arange(8)
    keep = discount * (1 - terminated)
    q_std = np.stack([s[:, 0] for _, s in q])
    assert np.all(q_std > 0)  # the penalty lowers every value it bootstraps from
    np.testing.assert_allclose(
        mean, model.config.critic_scale * reward + keep * values[chosen, rows]
    )
    np.testing.assert_allclose(std, keep * q_std[chosen, rows])


def test_n_step_transitions_hold_the_discounted_rewards_of_one_environment():
    one, three = _model(), _model(n_step=3)
    one.learn(48)  # 12 warm-up steps of 4 envs: the same random actions in both runs
    three.learn(48)
    gamma, n = one.config.gamma, one.config.n_envs
    rewards = one.buffer.rewards[:48].reshape(12, n)  # one-step rows: step t, env e
    returns = three.buffer.rewards[: 10 * n].reshape(10, n)  # complete from step 2 on
    expected = rewards[:10] + gamma * rewards[1:11] + gamma**2 * rewards[2:12]
    np.testing.assert_allclose(returns, expected)
    np.testing.assert_allclose(three.buffer.obs[: 10 * n], one.buffer.obs[: 10 * n])
    np.testing.assert_allclose(three.buffer.next_obs[:n], one.buffer.next_obs[2 * n : 3 * n])
    np.testing.assert_allclose(three.buffer.discounts[: 10 * n], gamma**3)
    assert three.buffer.stored == 10 * n and three.nstep.pending == 2 * n


def test_pseudo_targets_move_along_the_critics_gradient():
    model = _model()
    model.learn(160)
    obs = np.random.default_rng(1).normal(size=(32, 3))
    mean, std, target = model._pseudo_targets(obs, lr=0.5)
    inputs = np.concatenate([obs, model._scaled(mean)], axis=1)
    gradient = np.mean(
        [critic.net.input_gradient(inputs, output=0)[:, 3:] for critic in model.critics], axis=0
    )
    moved = np.abs(target - mean) > 1e-12
    assert moved.any()
    assert np.all(np.sign(target - mean)[moved] == np.sign(gradient)[moved])
    bound = model.config.kappa * model.config.expansion * std
    assert np.all(np.abs(target - mean) <= bound + 1e-12)


def test_optimism_moves_the_targets_along_the_gradient_of_mean_plus_std():
    """Option ``optimism``: each critic's gradient is that of its mean plus ``k`` of its
    predictive std, checked against central differences in the action inputs; 0 is the
    mean's gradient alone, and a negative value is refused."""
    model = _model(optimism=2.0)
    model.learn(160)
    obs = np.random.default_rng(2).normal(size=(16, 3))
    inputs = np.concatenate([obs, model._scaled(model._policy(obs)[0])], axis=1)
    critic = model.critics[0].net

    def upper(x: np.ndarray) -> np.ndarray:
        mean, std = critic.predict(x)
        return mean[:, 0] + 2.0 * std[:, 0]

    step = 1e-5
    shifted = inputs.copy()
    shifted[:, 3] += step
    lowered = inputs.copy()
    lowered[:, 3] -= step
    numeric = (upper(shifted) - upper(lowered)) / (2 * step)
    gradient = model._value_gradient(critic, inputs)
    np.testing.assert_allclose(gradient[:, 0], numeric, rtol=1e-4, atol=1e-8)
    plain = critic.input_gradient(inputs, output=0)[:, 3:]
    assert not np.allclose(gradient, plain)
    model.config = model.config.replace(optimism=0.0)
    np.testing.assert_array_equal(model._value_gradient(critic, inputs), plain)
    with pytest.raises(ValueError, match="optimism"):
        BOACConfig(optimism=-1.0).validate()


def test_same_seed_same_run_other_seed_other_run():
    first, second, other = _model(0), _model(0), _model(1)
    for model in (first, second, other):
        model.learn(256)
    np.testing.assert_array_equal(first.curve, second.curve)
    np.testing.assert_array_equal(
        first.actor.net.posterior_natural()[0], second.actor.net.posterior_natural()[0]
    )
    assert not np.array_equal(first.curve, other.curve)
    assert len(first.curve) == 256


def test_predict_has_sb3_shapes_and_leaves_training_streams_alone():
    model = _model()
    model.learn(128)
    action, state = model.predict(np.zeros(3), deterministic=True)
    assert action.shape == (1,) and state is None
    batch, _ = model.predict(np.zeros((5, 3)))
    assert batch.shape == (5, 1) and np.all(np.abs(batch) <= 2.0)
    before = model.rng.bit_generator.state
    model.predict(np.zeros((5, 3)))
    assert model.rng.bit_generator.state == before
    with pytest.raises(ValueError, match="expected \\(3,\\)"):
        model.predict(np.zeros(4))


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("n_critics", 3, "1 or 2"),
        ("gamma", 1.0, r"\[0, 1\)"),
        ("buffer_size", 300, "two blocks"),
        ("value_scale", 0.0, "> 0"),
        ("critic_window", 0, ">= 1"),
        ("n_step", 0, ">= 1"),
        ("target_std_penalty", -0.5, ">= 0"),
        ("actor", "ivon", "'fg' or 'torch'"),
        ("torch_lr", 0.0, "> 0"),
    ],
)
def test_impossible_config_names_the_field(field, value, message):
    with pytest.raises(ValueError, match=f"{field}={value!r}.*{message}"):
        BOACConfig().replace(**{field: value})


@pytest.mark.parametrize("n_step", [1, 8])
def test_save_load_predicts_the_same_and_a_checkpoint_resumes_bit_for_bit(tmp_path, n_step):
    whole = _model(n_step=n_step)
    whole.learn(320)
    first = _model(n_step=n_step)
    first.learn(160, checkpoint_path=tmp_path / "run")
    saved = first.save(tmp_path / "model")
    loaded = BOAC.load(saved)
    obs = np.random.default_rng(3).normal(size=(7, 3))
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], first.predict(obs, deterministic=True)[0]
    )
    resumed = BOAC.load(tmp_path / "run.zip")
    assert resumed.resumes_exactly and resumed.num_timesteps == 160
    assert resumed.nstep.pending == first.nstep.pending == (n_step - 1) * 4
    resumed.learn(160)
    np.testing.assert_array_equal(resumed.curve, whole.curve)
    for a, b in zip(resumed.critics + [resumed.actor], whole.critics + [whole.actor], strict=True):
        assert a.keys() == b.keys()
        np.testing.assert_array_equal(a.net.posterior_natural()[1], b.net.posterior_natural()[1])
    assert resumed.episodes == whole.episodes


def test_a_torch_actor_resumes_bit_for_bit_and_explores_at_expansion_times_beta(tmp_path):
    pytest.importorskip("torch")
    whole = _model(actor="torch")
    whole.learn(320)
    first = _model(actor="torch")
    first.learn(160, checkpoint_path=tmp_path / "run")
    loaded = BOAC.load(first.save(tmp_path / "model"))
    obs = np.random.default_rng(3).normal(size=(7, 3))
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], first.predict(obs, deterministic=True)[0]
    )
    resumed = BOAC.load(tmp_path / "run.zip")
    assert resumed.resumes_exactly and type(resumed.actor).__name__ == "TorchMLPApproximator"
    resumed.learn(160)
    np.testing.assert_array_equal(resumed.curve, whole.curve)
    for a, b in zip(resumed.actor.model.parameters(), whole.actor.model.parameters(), strict=True):
        np.testing.assert_array_equal(a.detach().numpy(), b.detach().numpy())
    _, exploration = whole._acting(obs)
    np.testing.assert_array_equal(exploration, np.full((7, 1), 4.0 * 0.05))
    # only the critics hold EP sites: an evicted block leaves the actor alone
    assert set(whole._site_networks()) == {"critic0", "critic1"}


def test_a_torch_actor_moves_toward_its_pseudo_targets():
    pytest.importorskip("torch")
    # the steps normalised without a cap: shifts of std alpha, clipped at kappa * S = 0.25
    model = _model(actor="torch", torch_lr=0.01, max_step_scale=1e6)
    model.learn(96)  # a few updates: the critics have a gradient
    obs = model._inputs(model.buffer.block(0)[0])
    mean, _, target = model._pseudo_targets(obs, 0.5)
    assert np.abs(target - mean).max() == pytest.approx(1.25 * 4.0 * 0.05)
    before = np.mean((mean - target) ** 2)
    for _ in range(20):
        model.actor.train(obs, target, np.full_like(target, 0.2))
    after = np.mean((model._policy(obs)[0] - target) ** 2)
    assert after < 0.5 * before, (before, after)


def test_a_model_saved_before_n_step_existed_loads_with_one_step_targets(tmp_path):
    import io
    import json
    import zipfile

    model = _model()
    model.learn(96)
    path = model.save(tmp_path / "model")
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    config = json.loads(members["config.json"])
    del config["n_step"]
    members["config.json"] = json.dumps(config).encode()
    with np.load(io.BytesIO(members["replay.npz"])) as replay:
        arrays = {k: replay[k] for k in replay.files if k != "discounts" and "nstep" not in k}
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    members["replay.npz"] = buffer.getvalue()
    old = tmp_path / "old.zip"
    with zipfile.ZipFile(old, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    loaded = BOAC.load(old)
    assert loaded.config.n_step == 1
    np.testing.assert_array_equal(loaded.buffer.discounts, model.buffer.discounts)


def test_a_damaged_or_foreign_file_is_a_clear_error(tmp_path):
    from ba2c import BA2C
    from ba2c.agent.persistence import CorruptRunError

    model = _model()
    model.learn(96)
    path = model.save(tmp_path / "model")
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CorruptRunError, match="truncated or damaged"):
        BOAC.load(path)
    ba2c_file = BA2C("Pendulum-v1", n_envs=2, hidden_sizes=(4,)).save(tmp_path / "ba2c")
    with pytest.raises(CorruptRunError, match="expected a 'ba2c.BOAC' file"):
        BOAC.load(ba2c_file)


def test_several_updates_per_step_count_each_update():
    model = _model(updates_per_step=3, target_every=2)
    copies = []
    model.update_targets = lambda: copies.append(model.num_updates)  # type: ignore[method-assign]
    model.learn(96)  # 24 env steps of 4 envs; the 16th (index 15) ends the warm-up of 64
    # 9 steps with updates x 3 updates each, a copy after every second update
    indices = [15 * 3 + k for k in range(9 * 3)]
    assert len(copies) == sum((i + 1) % 2 == 0 for i in indices)


def test_several_updates_per_step_log_the_metrics_of_all_of_them():
    model = _model(updates_per_step=2)
    logged = []
    update = model._train_block

    def recording_update(index):
        metrics = update(index)
        logged.append(metrics)
        return metrics

    model._train_block = recording_update  # type: ignore[method-assign]
    model.learn(64)  # the 16th env step ends the warm-up: its two updates are the only ones
    assert len(logged) == 2
    row = model.last_metrics
    # the step's row averages both updates' scalars, and its percentiles cover both blocks
    ages = [metrics["replay/block_age"] for metrics in logged]
    assert row["replay/block_age"] == pytest.approx(np.mean(ages))
    both = np.concatenate([metrics["action/mean"].ravel() for metrics in logged])
    assert row["action/mean/p50"] == pytest.approx(np.median(both))
    assert row["action/mean/mean"] == pytest.approx(both.mean())

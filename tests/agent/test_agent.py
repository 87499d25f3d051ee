"""BA2C end to end: approximator combinations, environments, reproducibility, save/load,
bad input."""

from __future__ import annotations

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest

from ba2c import BA2C, BA2CConfig, CorruptRunError, EnvironmentFaultError

SMALL = {"n_envs": 8, "pre_execution_factor": 1}


@pytest.mark.parametrize(
    ("actor", "critic"),
    [("fg", "fg"), ("torch", "fg"), ("fg", "torch"), ("torch", "torch"), ("ivon", "ivon")],
)
def test_short_runs_of_the_paper_combinations(actor, critic):
    model = BA2C("Pendulum-v1", actor=actor, critic=critic, seed=3, **SMALL)
    model.learn(8 * 6)
    curve = model.curve
    assert curve.shape == (48,)
    assert np.all(np.isfinite(curve))
    assert abs(curve[0] - (-7.0)) < 0.01  # starts at Pendulum's base case
    assert model.num_updates == 6 and model.num_timesteps == 48
    metrics = model.last_metrics
    for key in (
        "action/mean/mean",
        "pseudo_target/std/p90",
        "critic/value_mean/p50",
        "critic/mse_value_vs_td_target",
        "advantage/scaling_factor",
        "train/learning_rate",
        "actor/realised_shift/mean",
        "reward/sliding",
    ):
        assert np.isfinite(metrics[key]), key
    action, state = model.predict(np.zeros(3))
    assert action.shape == (1,) and state is None
    assert -2.0 <= action[0] <= 2.0


def test_independent_networks_option():
    model = BA2C(
        "BipedalWalker-v3", seed=0, independent_networks=True, n_envs=4, pre_execution_factor=1
    )
    assert len(model.actor.nets) == 4
    model.learn(4 * 2)
    assert model.predict(np.zeros(24))[0].shape == (4,)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["HalfCheetah-v5", "BipedalWalker-v3"])
def test_mujoco_and_box2d_environments(env_id):
    model = BA2C(env_id, seed=1, n_envs=6, pre_execution_factor=1)
    model.learn(6 * 4)
    assert model.curve.shape == (24,)
    assert np.all(np.isfinite(model.curve))
    assert model.action_dim == (6 if env_id == "HalfCheetah-v5" else 4)


def test_same_seed_same_curve_bit_for_bit():
    curves = [BA2C("Pendulum-v1", seed=11, **SMALL).learn(8 * 5).curve for _ in range(2)]
    np.testing.assert_array_equal(curves[0], curves[1])
    other = BA2C("Pendulum-v1", seed=12, **SMALL).learn(8 * 5).curve
    assert not np.array_equal(curves[0], other)


@pytest.mark.parametrize(("actor", "critic"), [("fg", "fg"), ("torch", "ivon")])
def test_save_load_round_trip(tmp_path, actor, critic):
    model = BA2C("Pendulum-v1", actor=actor, critic=critic, seed=5, **SMALL).learn(8 * 4)
    obs = np.random.default_rng(0).normal(size=(20, 3))
    before = model.predict(obs, deterministic=True)[0]
    path = model.save(tmp_path / "model")
    assert path.name == "model.zip"
    loaded = BA2C.load(tmp_path / "model")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], before)
    np.testing.assert_array_equal(loaded.curve, model.curve)
    assert loaded.config == model.config
    loaded.learn(8 * 2)  # continues training
    assert loaded.num_timesteps == 48 and loaded.curve.shape == (48,)
    assert not np.array_equal(loaded.predict(obs, deterministic=True)[0], before)


def test_corrupt_and_missing_model_files(tmp_path):
    path = BA2C("Pendulum-v1", seed=0, **SMALL).save(tmp_path / "m.zip")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(CorruptRunError, match="m.zip"):
        BA2C.load(path)
    with pytest.raises(FileNotFoundError, match="no such model"):
        BA2C.load(tmp_path / "absent.zip")


class _DiscreteEnv(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(2, dtype=np.float32), 0.0, False, False, {}


class _NaNEnv(gym.Env):
    """Returns a NaN observation at its 5th step."""

    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.full(2, np.nan if self.t == 5 else 0.1, dtype=np.float32)
        return obs, 1.0, False, False, {}


def test_discrete_action_space_is_rejected():
    with pytest.raises(ValueError, match="continuous action space"):
        BA2C(_DiscreteEnv, **SMALL)


def test_image_observations_are_rejected():
    class ImageEnv(_NaNEnv):
        observation_space = gym.spaces.Box(0, 255, (4, 4, 3))

    with pytest.raises(ValueError, match="flat vector observations"):
        BA2C(ImageEnv, **SMALL)


def test_nan_from_environment_names_env_and_step():
    model = BA2C(_NaNEnv, n_envs=3, pre_execution_factor=0)
    with pytest.raises(
        EnvironmentFaultError, match=r"env 0 returned a non-finite observation.*step 4"
    ):
        model.learn(3 * 10)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("gamma", 1.5, "gamma=1.5 is invalid: allowed \\[0, 1\\]"),
        ("n_envs", 1, "n_envs=1"),
        ("actor", "mlp", "one of"),
        ("kappa", -1.0, "kappa=-1.0"),
        ("pseudo_target", "both", "'reference' or 'paper'"),
    ],
)
def test_bad_config_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        BA2CConfig().replace(**{field: value})
    with pytest.raises(ValueError, match=field):
        BA2C("Pendulum-v1", **{field: value})


def test_unknown_config_field():
    with pytest.raises(ValueError, match="unknown config field"):
        BA2CConfig.from_dict({"gama": 0.9})


def test_unknown_environment_id():
    with pytest.raises(ValueError, match="cannot create environment 'NoSuchEnv-v0'"):
        BA2C("NoSuchEnv-v0")


def test_a_version_1_model_still_loads(tmp_path):
    """Models saved before the named random streams (format version 1, one generator)
    load: predictions are the same and training continues."""
    model = BA2C("Pendulum-v1", seed=0, **SMALL).learn(8 * 2)
    path = model.save(tmp_path / "new.zip")
    old = tmp_path / "old.zip"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(old, "w") as target:
        for name in source.namelist():
            data = source.read(name)
            if name == "metadata.json":
                metadata = json.loads(data)
                states = metadata.pop("rng_states")
                metadata.pop("env_spec")
                metadata.update(version=1, rng_state=states["rng"])
                data = json.dumps(metadata).encode()
            target.writestr(name, data)
    loaded = BA2C.load(old)
    obs = np.random.default_rng(0).normal(size=(4, 3))
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0],
                                  model.predict(obs, deterministic=True)[0])
    assert loaded.rng.bit_generator.state == model.rng.bit_generator.state
    loaded.learn(8)
    assert loaded.num_timesteps == 24
    metadata["version"] = 7
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(tmp_path / "future.zip", "w") as f:
        for name in source.namelist():
            f.writestr(name, json.dumps(metadata) if name == "metadata.json"
                       else source.read(name))
    with pytest.raises(CorruptRunError, match="version 7; this ba2c reads versions 1, 2"):
        BA2C.load(tmp_path / "future.zip")

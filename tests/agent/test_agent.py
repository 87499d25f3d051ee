"""BA2C end to end: approximator combinations, environments, reproducibility, bad input
(save and load: test_persistence.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ba2c import BA2C, BA2CConfig, EnvironmentFaultError
from tests.conftest import DiscreteEnv, NaNEnv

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


def test_discrete_action_space_is_rejected():
    with pytest.raises(ValueError, match="continuous action space"):
        BA2C(DiscreteEnv, **SMALL)


def test_image_observations_are_rejected():
    class ImageEnv(NaNEnv):
        observation_space = gym.spaces.Box(0, 255, (4, 4, 3))

    with pytest.raises(ValueError, match="flat vector observations"):
        BA2C(ImageEnv, **SMALL)


def test_nan_from_environment_names_env_and_step():
    model = BA2C(NaNEnv, n_envs=3, pre_execution_factor=0)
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
    with pytest.raises(ValueError, match="cannot create environment 'NoSuchEnv-v0'") as error:
        BA2C("NoSuchEnv-v0")
    # gymnasium's own sentence is ended once, however it ends ("Did you mean: ...?")
    assert "?." not in str(error.value) and ".." not in str(error.value)
    # an id gymnasium does not know: check it (the extras would not help)
    assert str(error.value).endswith(
        "Check the id (gymnasium.pprint_registry() lists those registered)."
    )
    assert "ba2c[mujoco]" not in str(error.value)

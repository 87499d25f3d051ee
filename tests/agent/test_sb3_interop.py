"""BA2C works with the tools of its ecosystem: Stable-Baselines3's ``evaluate_policy`` (gym
env and VecEnv), SB3's ``predict`` signature and shapes, and an env instance in place of
its id."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RescaleAction
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from ba2c import BA2C
from ba2c.agent.env_source import SpecFactory

SMALL = {"n_envs": 4, "pre_execution_factor": 0, "seed": 0}


@pytest.fixture(scope="module")
def model() -> BA2C:
    return BA2C("Pendulum-v1", **SMALL).learn(4 * 3)


def test_predict_has_sb3s_signature_and_shapes(model):
    state = (np.zeros(2),)
    action, returned = model.predict(
        np.zeros(3), state=state, episode_start=np.ones(1), deterministic=True
    )
    assert action.shape == (1,) and returned is state
    actions, returned = model.predict(np.zeros((5, 3)), None, np.ones(5), True)
    assert actions.shape == (5, 1) and returned is None
    low, high = model.action_low, model.action_high
    sampled, _ = model.predict(np.zeros((200, 3)))  # deterministic=False, as in SB3
    assert np.all(sampled >= low) and np.all(sampled <= high)
    assert np.unique(sampled).size > 40  # sampled (many are clipped to the bounds)


def test_evaluate_policy_on_a_gym_env(model):
    env = gym.make("Pendulum-v1")
    mean, std = evaluate_policy(model, env, n_eval_episodes=2, deterministic=True, warn=False)
    assert -2000 < mean < 0 and std >= 0
    returns, lengths = evaluate_policy(
        model, env, n_eval_episodes=2, warn=False, return_episode_rewards=True
    )
    assert lengths == [200, 200] and len(returns) == 2


def test_evaluate_policy_on_a_vec_env(model):
    vec_env = make_vec_env("Pendulum-v1", n_envs=3, seed=0)
    returns, lengths = evaluate_policy(
        model, vec_env, n_eval_episodes=3, warn=False, return_episode_rewards=True
    )
    assert len(returns) == 3 and set(lengths) == {200}
    vec_env.close()


def test_an_env_instance_is_copied_from_its_spec():
    instance = gym.make("Pendulum-v1", render_mode="rgb_array")
    model = BA2C(instance, **SMALL)
    assert model.env_source == "Pendulum-v1" and model.env_id == "Pendulum-v1"
    model.learn(8)
    assert model.curve.shape == (8,)
    # the instance itself was never stepped: it still asks for a reset
    with pytest.raises(gym.error.ResetNeeded):
        instance.step(instance.action_space.sample())
    model.close()


@pytest.mark.filterwarnings("ignore:.*precision lowered by casting to float32")
def test_a_wrapped_instance_keeps_its_wrappers(tmp_path):
    instance = RescaleAction(gym.make("Pendulum-v1", g=9.0), -1.0, 1.0)
    model = BA2C(instance, **SMALL)
    assert isinstance(model.env_source, SpecFactory)
    np.testing.assert_array_equal(model.action_high, [1.0])  # not Pendulum's 2.0
    model.learn(4)
    envs = model.envs.envs
    assert all(isinstance(env, RescaleAction) for env in envs)
    assert envs[0].unwrapped.g == 9.0
    loaded = BA2C.load(model.save(tmp_path / "m"))
    assert isinstance(loaded.env_source, SpecFactory)
    assert loaded.env_source.spec == model.env_source.spec
    model.close()
    # a spec whose arguments are not JSON (arrays) is not stored: load asks for the env
    bound = np.ones(1, dtype=np.float32)
    arrays = BA2C(RescaleAction(gym.make("Pendulum-v1"), -bound, bound), **SMALL)
    with pytest.raises(ValueError, match="pass it again, BA2C.load"):
        BA2C.load(arrays.save(tmp_path / "arrays"))


class _Unregistered(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))


class _Unrecordable(gym.Wrapper):
    pass


def test_instances_that_cannot_be_copied_are_refused_clearly():
    with pytest.raises(ValueError, match="not created by gymnasium.make.*factory"):
        BA2C(_Unregistered())
    with pytest.raises(ValueError, match="cannot make copies of this Pendulum-v1 instance"):
        BA2C(_Unrecordable(gym.make("Pendulum-v1")))

"""EnvBatch (ba2c.agent.envs): its state, the one validator of what environments return,
the fault policy, pre-execution and the resets of step 9."""

from __future__ import annotations

import dataclasses
import pickle
from typing import ClassVar

import gymnasium as gym
import numpy as np
import pytest

from ba2c.agent import envs as envs_module
from ba2c.agent.env_source import env_source_of
from ba2c.agent.envs import BatchState, EnvBatch, EnvironmentFaultError, presampled_actions
from tests.conftest import FaultyPendulum, NaNEnv, TerminatingEnv


class _Scripted(gym.Env):
    """Returns what ``script`` holds for its n-th reset (key ``("reset", n)``) or step
    (key ``n``); otherwise zeros and reward 1."""

    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Box(-1, 1, (1,))
    script: ClassVar[dict] = {}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets = getattr(self, "resets", 0) + 1
        self.t = 0
        return self.script.get(("reset", self.resets), np.zeros(2)), {}

    def step(self, action):
        self.t += 1
        obs, reward = self.script.get(self.t, (np.zeros(2), 1.0))
        return obs, reward, False, False, {}


def _scripted(script: dict) -> type:
    return type("Scripted", (_Scripted,), {"script": script})


def _batch(source, n=3, on_error="raise", p_reset=0.0) -> EnvBatch:
    return EnvBatch(source, n, 0, p_reset, np.random.default_rng(0), on_error=on_error)


def test_the_state_is_one_object_that_the_snapshot_holds():
    batch = _batch("Pendulum-v1")
    assert isinstance(batch.state, BatchState)
    batch.start(2)
    batch.advance(batch.step(np.zeros((3, 1))))
    np.testing.assert_array_equal(batch.episode_length, [3, 5, 7])
    assert batch.step_count == 1 and batch.obs is batch.state.obs
    saved = pickle.loads(batch.snapshot())["batch"]
    assert set(saved) == {"on_error"} | {f.name for f in dataclasses.fields(BatchState)}
    restored = EnvBatch.restore(batch.snapshot(), "Pendulum-v1", 0, 0.0, np.random.default_rng(0))
    for field in dataclasses.fields(BatchState):
        np.testing.assert_array_equal(
            getattr(restored.state, field.name), getattr(batch.state, field.name)
        )


@pytest.mark.parametrize(
    ("script", "where", "message"),
    [
        (
            {("reset", 1): np.zeros(3)},
            "reset",
            "env 0 returned an observation of size 3 in reset, expected 2",
        ),
        (
            {("reset", 1): np.array([0.0, np.inf])},
            "reset",
            r"env 0 returned a non-finite observation in reset at step 0: \[0.0, inf\]",
        ),
        (
            {2: (np.zeros(2), np.nan)},
            "pre-execution",
            "env 0 returned a non-finite reward nan in pre-execution at step 0",
        ),
        (
            {1: (np.array([np.nan, 0.0]), 1.0)},
            "pre-execution",
            r"env 0 returned a non-finite observation in pre-execution at step 0: \[nan, 0.0\]",
        ),
    ],
)
def test_reset_and_pre_execution_faults_name_env_place_and_value(script, where, message):
    batch = _batch(_scripted(script), n=1)
    with pytest.raises(EnvironmentFaultError, match=message):
        batch.start(3)


@pytest.mark.parametrize(
    ("script", "message"),
    [
        ({1: (np.zeros(2), np.inf)}, "env 1 returned a non-finite reward inf in step at step 0"),
        (
            {1: (np.array([0.0, np.nan]), 0.0)},
            r"env 1 returned a non-finite observation in step at step 0: \[0.0, nan\]",
        ),
        ({1: (np.zeros(4), 0.0)}, "env 1 returned an observation of size 4 in step, expected 2"),
        ({1: (np.zeros(2), "much")}, r"env 1 raised in step at step 0: ValueError"),
    ],
)
def test_step_faults_use_the_same_validator(script, message):
    class Second(gym.Wrapper):  # only env 1 of the batch misbehaves
        count = 0

        def __init__(self):
            Second.count += 1
            super().__init__((_scripted(script) if Second.count % 2 == 0 else _Scripted)())

    batch = _batch(Second, n=2)
    batch.start(0)
    with pytest.raises(EnvironmentFaultError, match=message):
        batch.step(np.zeros((2, 1)))


def test_reset_policy_drops_counts_and_restarts_the_env():
    batch = _batch(lambda: FaultyPendulum("nan_obs", every=2), n=2, on_error="reset")
    batch.start(0)
    first = batch.step(np.zeros((2, 1)))
    assert first.valid.all() and first.dropped == 0
    batch.advance(first)
    second = batch.step(np.zeros((2, 1)))
    assert not second.valid.any() and second.dropped == 2 and batch.fault_count == 2
    assert len(second.faults) == 2 and "non-finite observation" in second.faults[0]
    np.testing.assert_array_equal(second.rewards, [0.0, 0.0])
    np.testing.assert_array_equal(second.next_obs, batch.obs)  # the new first observations
    np.testing.assert_array_equal(batch.episode_length, [0, 0])
    kept = second.kept(np.arange(2), np.ones((2, 3)))
    assert kept[0].shape == (0,) and kept[1].shape == (0, 3)
    arrays = (np.arange(2),)
    assert first.kept(*arrays)[0] is arrays[0]  # nothing dropped: the arrays themselves


def test_faults_in_pre_execution_are_counted_in_reset_mode():
    batch = _batch(lambda: FaultyPendulum("raise", every=3), n=2, on_error="reset")
    batch.start(2)  # env 0 takes 2 steps, env 1 takes 4 (its 3rd raises)
    assert batch.fault_count == 1
    np.testing.assert_array_equal(batch.episode_length, [2, 1])


def test_advance_reports_ended_episodes_and_resets_them():
    batch = _batch(TerminatingEnv, n=2)
    batch.start(0)
    finished = []
    for _ in range(3):
        finished += batch.advance(batch.step(np.zeros((2, 1))))
    assert finished == [(0, 3.0, 3), (1, 3.0, 3)]
    np.testing.assert_array_equal(batch.episode_length, [0, 0])
    np.testing.assert_array_equal(batch.obs, [[0.0, 0.5], [0.0, 0.5]])


def test_random_resets_follow_p_reset():
    batch = _batch("Pendulum-v1", n=64, p_reset=0.5)
    batch.start(0)
    assert batch.advance(batch.step(np.zeros((64, 1)))) == []  # random resets: no episodes
    reset = batch.episode_length == 0
    assert 16 < reset.sum() < 48


def test_env_source_of_an_instance():
    assert env_source_of(gym.make("Pendulum-v1")) == "Pendulum-v1"
    assert env_source_of(NaNEnv) is NaNEnv
    with pytest.raises(ValueError, match="it was not created by gymnasium.make"):
        env_source_of(NaNEnv())


@pytest.mark.parametrize(
    "space",
    [
        gym.spaces.Box(-2.0, 2.0, (1,)),
        gym.spaces.Box(np.array([-1.0, 0.0, -3.0]), np.array([1.0, 0.5, 3.0]), dtype=np.float32),
        gym.spaces.Box(-1.0, 1.0, (2, 3), dtype=np.float64),
    ],
)
def test_presampled_actions_are_the_samples_and_leave_the_stream_as_sample_does(space):
    twin = pickle.loads(pickle.dumps(space))
    space.seed(7)
    twin.seed(7)
    drawn = presampled_actions(space, 25)
    expected = np.stack([twin.sample() for _ in range(25)])
    assert drawn.dtype == expected.dtype == space.dtype
    np.testing.assert_array_equal(drawn, expected)
    np.testing.assert_array_equal(space.sample(), twin.sample())  # the streams go on alike


@pytest.mark.parametrize(
    "space",
    [
        gym.spaces.Discrete(3),
        gym.spaces.Box(-np.inf, 1.0, (2,)),
        gym.spaces.Box(0, 5, (2,), dtype=np.int64),
        gym.spaces.Box(-1.0, 1.0, ()),
    ],
)
def test_presampled_actions_leave_other_spaces_to_sample(space):
    assert presampled_actions(space, 4) is None


def test_pre_execution_with_presampled_actions_ends_where_one_sample_per_step_does(monkeypatch):
    fast = _batch("Pendulum-v1", n=3)
    fast.start(2)
    monkeypatch.setattr(envs_module, "presampled_actions", lambda space, count: None)
    slow = _batch("Pendulum-v1", n=3)
    slow.start(2)
    np.testing.assert_array_equal(fast.obs, slow.obs)
    np.testing.assert_array_equal(fast.episode_return, slow.episode_return)
    np.testing.assert_array_equal(fast.episode_length, slow.episode_length)

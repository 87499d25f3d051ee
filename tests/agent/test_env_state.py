"""Environment snapshots: every MuJoCo env restored from its saved state steps bit-identically
to the original; classic control pickles; Box2D and anything that would be saved wrongly
(EzPickle, unknown wrappers, a pickle that does not reproduce) is classified unsaveable."""

from __future__ import annotations

import pickle
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.pendulum import PendulumEnv
from gymnasium.utils.ezpickle import EzPickle

from ba2c import BA2C, CorruptRunError
from ba2c.agent import env_state
from ba2c.agent.env_state import MUJOCO, NONE, PICKLE, EnvStateError, resume_guarantee
from ba2c.agent.envs import EnvBatch
from ba2c.cli import main

PAPER_MUJOCO = [
    "Swimmer-v5",
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "HalfCheetah-v5",
    "Reacher-v5",
]
OTHER_MUJOCO = [
    "Ant-v5",
    "Humanoid-v5",
    "HumanoidStandup-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "Pusher-v5",
]


def _make(env_id: str) -> gym.Env:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MuJoCo's deprecation notes on some models
        return gym.make(env_id)


def _same_info(first: dict, second: dict) -> bool:
    return set(first) == set(second) and all(
        np.asarray(first[key]).tobytes() == np.asarray(second[key]).tobytes() for key in first
    )


def _compare(original: gym.Env, restored: gym.Env, rng: np.random.Generator, steps: int) -> int:
    """Step both with the same actions (resetting both at episode ends) and require
    bit-identical observations, rewards, flags and infos; returns the number of resets."""
    space = original.action_space
    resets = 0
    for step in range(steps):
        action = rng.uniform(space.low, space.high).astype(space.dtype)
        first, second = original.step(action), restored.step(action)
        assert first[0].tobytes() == second[0].tobytes(), f"observation at step {step}"
        assert np.float64(first[1]).tobytes() == np.float64(second[1]).tobytes(), step
        assert first[2:4] == second[2:4], step
        assert _same_info(first[4], second[4]), f"info at step {step}"
        if first[2] or first[3]:
            resets += 1
            assert original.reset()[0].tobytes() == restored.reset()[0].tobytes()
    return resets


def _played(env_id: str, seed: int, steps: int, rng: np.random.Generator) -> gym.Env:
    env = _make(env_id)
    env.reset(seed=seed)
    space = env.action_space
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(
            rng.uniform(space.low, space.high).astype(space.dtype)
        )
        if terminated or truncated:
            env.reset()
    return env


@pytest.mark.parametrize("env_id", PAPER_MUJOCO + OTHER_MUJOCO)
def test_restored_mujoco_env_steps_bit_identically(env_id):
    rng = np.random.default_rng(7)
    original = _played(env_id, seed=3, steps=25, rng=rng)
    # Through bytes, as in a checkpoint.
    state = pickle.loads(pickle.dumps(env_state.capture([original], MUJOCO)))
    restored = env_state.apply([_make(env_id)], state, MUJOCO)[0]
    _compare(original, restored, rng, 40)
    # A reset draws from the restored np_random (e.g. Reacher's new goal).
    assert original.reset()[0].tobytes() == restored.reset()[0].tobytes()
    _compare(original, restored, rng, 20)
    original.close()
    restored.close()


def test_inverted_pendulum_restore_is_exact_across_episode_ends():
    rng = np.random.default_rng(1)
    original = _played("InvertedPendulum-v5", seed=0, steps=10, rng=rng)
    state = pickle.loads(pickle.dumps(env_state.capture([original], MUJOCO)))
    restored = env_state.apply([_make("InvertedPendulum-v5")], state, MUJOCO)[0]
    # Random actions topple the pendulum within a few steps: many episodes end and restart.
    assert _compare(original, restored, rng, 60) >= 3


@pytest.mark.parametrize("env_id", ["Ant-v5", "Humanoid-v5"])
def test_derived_quantities_are_needed_where_the_step_reads_them(env_id):
    """Ant and Humanoid read body positions before they step (left there by the last
    mj_step, from the start of its last sub-step): the integration state alone is not
    enough."""
    rng = np.random.default_rng(7)
    original = _played(env_id, seed=3, steps=10, rng=rng)
    state = pickle.loads(pickle.dumps(env_state.capture([original], MUJOCO)))
    state[0]["derived"] = {}
    restored = env_state.apply([_make(env_id)], state, MUJOCO)[0]
    with pytest.raises(AssertionError):
        _compare(original, restored, rng, 5)


def test_wrapper_state_is_restored():
    rng = np.random.default_rng(0)
    original = _played("Reacher-v5", seed=0, steps=30, rng=rng)  # Reacher truncates at 50
    state = pickle.loads(pickle.dumps(env_state.capture([original], MUJOCO)))
    restored = env_state.apply([_make("Reacher-v5")], state, MUJOCO)[0]
    assert restored._elapsed_steps == original._elapsed_steps == 30
    assert restored.env._has_reset and restored.env.env.checked_step
    assert _compare(original, restored, rng, 25) == 1  # the truncation comes at the same step


@pytest.mark.parametrize(
    ("env_id", "kind", "family"),
    [
        ("Pendulum-v1", PICKLE, "classic control"),
        ("MountainCarContinuous-v0", PICKLE, "classic control"),
        ("Reacher-v5", MUJOCO, "MuJoCo"),
        ("HalfCheetah-v5", MUJOCO, "MuJoCo"),
        ("BipedalWalker-v3", NONE, "Box2D"),
        ("LunarLanderContinuous-v3", NONE, "Box2D"),
    ],
)
def test_each_family_has_its_guarantee(env_id, kind, family):
    guarantee = resume_guarantee(env_id)
    assert (guarantee.kind, guarantee.family) == (kind, family)
    assert guarantee.exact == (kind != NONE)
    text = guarantee.describe(env_id)
    if guarantee.exact:
        assert "bit-identical" in text
    else:
        assert "Box2D world cannot be stored" in text and "reproducible" in text


class RebuiltPendulum(PendulumEnv, EzPickle):
    """A classic-control env that pickles by its constructor, like the Box2D ones."""

    def __init__(self) -> None:
        PendulumEnv.__init__(self)
        EzPickle.__init__(self)


class ForgetfulPendulum(PendulumEnv):
    """Pickles genuinely except that its pickle forgets the angle: a copy steps
    differently."""

    def __getstate__(self):
        state = dict(vars(self))
        state["state"] = np.zeros(2)
        return state


class BrokenPendulum(PendulumEnv):
    """A copy cannot step: its pickle drops the state entirely."""

    def __getstate__(self):
        return {key: value for key, value in vars(self).items() if key != "state"}


def _wrapped(env_class: type) -> gym.Env:
    return gym.wrappers.TimeLimit(env_class(), 200)


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (lambda: _wrapped(RebuiltPendulum), "RebuiltPendulum pickles by rebuilding itself"),
        (lambda: _wrapped(ForgetfulPendulum), "steps differently"),
        (lambda: _wrapped(BrokenPendulum), "a restored copy fails"),
        (lambda: gym.wrappers.RescaleAction(_make("Reacher-v5"), -0.5, 0.5), "wrapper"),
    ],
)
def test_envs_that_would_be_saved_wrongly_are_unsaveable(factory, message):
    guarantee = resume_guarantee(factory)
    assert guarantee.kind == NONE
    assert message in guarantee.reason
    batch = EnvBatch(factory, 2, 0, 0.0, np.random.default_rng(0))
    batch.start(1)
    assert batch.snapshot() is None  # no checkpoint holds a wrong state
    batch.close()


def test_unknown_wrapper_is_named():
    guarantee = resume_guarantee(lambda: gym.wrappers.RescaleAction(_make("Reacher-v5"), -0.5, 0.5))
    assert "RescaleAction is not known" in guarantee.reason


def test_ezpickle_anywhere_is_refused():
    with pytest.raises(EnvStateError, match="EzPickle"):
        env_state.genuine_dumps({"inner": [_make("BipedalWalker-v3")]})
    assert pickle.loads(env_state.genuine_dumps(_make("Pendulum-v1"))).spec.id == "Pendulum-v1"


def _batch(env_id: str, rng_seed: int = 5) -> EnvBatch:
    batch = EnvBatch(env_id, 3, 11, 0.2, np.random.default_rng(rng_seed))
    batch.start(1)
    return batch


def _run(batch: EnvBatch, actions: np.ndarray) -> list[tuple]:
    """Step and advance the batch, returning everything it reports."""
    out = []
    for action in actions:
        result = batch.step(action)
        out.append(
            (
                result.next_obs.tobytes(),
                result.rewards.tobytes(),
                result.terminated.tobytes(),
                result.truncated.tobytes(),
                tuple(batch.advance(result)),
                batch.obs.tobytes(),
                batch.episode_length.tobytes(),
                batch.step_count,
            )
        )
    return out


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Reacher-v5", "InvertedPendulum-v5"])
def test_env_batch_restore_continues_exactly(env_id):
    batch = _batch(env_id)
    rng = np.random.default_rng(0)
    low, high = batch.low, batch.high
    _run(batch, rng.uniform(low, high, size=(20, 3, low.size)))
    data = batch.snapshot()
    assert data is not None
    restored = EnvBatch.restore(
        data, env_id, 11, 0.2, np.random.Generator(type(batch.rng.bit_generator)())
    )
    restored.rng.bit_generator.state = batch.rng.bit_generator.state
    assert restored.step_count == batch.step_count == 20
    actions = rng.uniform(low, high, size=(60, 3, low.size))
    assert _run(restored, actions) == _run(batch, actions)


def test_box2d_batch_has_no_snapshot():
    batch = EnvBatch("LunarLanderContinuous-v3", 2, 0, 0.0, np.random.default_rng(0))
    batch.start(1)
    assert batch.snapshot() is None


def _legacy_snapshot(batch: EnvBatch) -> bytes:
    """``envs.pkl`` as ba2c wrote it before the snapshot format had a version."""
    return pickle.dumps(
        {
            "envs": batch.envs,
            "obs": batch.obs,
            "episode_return": batch.episode_return,
            "episode_length": batch.episode_length,
            "step_count": batch.step_count,
            "on_error": batch.on_error,
            "fault_count": batch.fault_count,
        }
    )


def test_legacy_snapshot_of_rebuilt_envs_is_discarded():
    batch = _batch("Reacher-v5")
    assert (
        EnvBatch.restore(_legacy_snapshot(batch), "Reacher-v5", 11, 0.2, np.random.default_rng(0))
        is None
    )


def test_legacy_pickled_snapshot_still_restores():
    batch = _batch("Pendulum-v1")
    rng = np.random.default_rng(3)
    restored = EnvBatch.restore(
        _legacy_snapshot(batch), "Pendulum-v1", 11, 0.2, np.random.default_rng(3)
    )
    batch.rng = np.random.default_rng(3)
    actions = rng.uniform(-2, 2, size=(30, 3, 1))
    assert _run(restored, actions) == _run(batch, actions)


def test_snapshot_of_another_kind_restarts_with_a_warning():
    data = _batch("Reacher-v5").snapshot()
    with pytest.warns(RuntimeWarning, match="state of kind mujoco, but 'Pendulum-v1' is now"):
        assert EnvBatch.restore(data, "Pendulum-v1", 11, 0.2, np.random.default_rng(0)) is None


SMALL = {"n_envs": 4, "pre_execution_factor": 1, "hidden_sizes": (8,)}


@pytest.mark.parametrize(
    ("env_id", "exact"), [("Pendulum-v1", True), ("Reacher-v5", True), ("BipedalWalker-v3", False)]
)
def test_model_knows_its_guarantee_before_its_envs_exist(env_id, exact):
    model = BA2C(env_id, seed=0, **SMALL)
    assert model.envs is None
    assert model.resumes_exactly is exact


def test_mujoco_checkpoint_continues_like_the_original(tmp_path):
    model = BA2C("Reacher-v5", seed=2, **SMALL)
    model.learn(4 * 15)
    model.save(tmp_path / "checkpoint.zip", include_envs=True)
    loaded = BA2C.load(tmp_path / "checkpoint.zip")
    assert loaded.envs is not None  # the environments' state came back
    model.learn(4 * 30)
    loaded.learn(4 * 30)
    np.testing.assert_array_equal(loaded.curve, model.curve)
    assert loaded.episodes == model.episodes


def test_damaged_env_state_is_a_corrupt_run(tmp_path):
    model = BA2C("Reacher-v5", seed=2, **SMALL)
    model.learn(4 * 2)
    path = model.save(tmp_path / "checkpoint.zip", include_envs=True)
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    state = pickle.loads(entries["envs.pkl"])
    state["envs"][0]["integration"] = state["envs"][0]["integration"][:5]
    entries["envs.pkl"] = pickle.dumps(state)
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    with pytest.raises(CorruptRunError, match="cannot restore the environments' state"):
        BA2C.load(path)


@pytest.mark.parametrize(
    ("env_id", "note"),
    [("Pendulum-v1", False), ("Reacher-v5", False), ("LunarLanderContinuous-v3", True)],
)
def test_train_notes_only_unsaveable_environments(env_id, note, tmp_path, capsys):
    assert (
        main(
            [
                "train",
                "--env",
                env_id,
                "--n-envs",
                "2",
                "--steps",
                "4",
                "--pre-execution-factor",
                "1",
                "--hidden-sizes",
                "8",
                "--no-progress",
                "--no-tensorboard",
                "--runs-dir",
                str(tmp_path),
                "--name",
                "r",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert ("Note: the state of" in out) is note
    if note:
        assert "cannot be saved: its Box2D world cannot be stored" in out
        assert "reproducible" in out and "not identical" in out

"""Baselines: each PPO library and SB3's SAC trains a few hundred steps and yields the
paper's curve (right length, starting one EMA step from the base case), seeded; missing
libraries and unusable environments give errors that say what to do."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.agent.curve import CURVE_WEIGHT
from ba2c.agent.envs import EnvironmentFaultError
from ba2c.baselines import BASELINES, common, run_baseline
from ba2c.baselines.common import RewardTape, unavailable_reason

PENDULUM_EPISODE = 200  # Pendulum-v1's time limit
PPO_LIBRARIES = sorted(set(BASELINES) - {"sb3_sac"})
#: A short SAC run that trains: 100 random steps first, then a gradient step per env step.
SAC_SHORT = {"learning_starts": 100, "buffer_size": 1000}


def _require(library: str) -> None:
    reason = unavailable_reason(library)
    if reason:
        pytest.skip(reason)


@pytest.mark.slow
@pytest.mark.parametrize("library", PPO_LIBRARIES)
def test_curve_has_the_right_length_starts_at_the_base_case_and_is_seeded(library):
    _require(library)
    steps = 300
    first = run_baseline(library, "Pendulum-v1", steps, seed=0)
    assert first.curve.shape == (steps,)
    assert np.all(np.isfinite(first.curve))
    # one EMA step from the base case -7, with a Pendulum reward in [-16.3, 0]
    assert -7.0 - CURVE_WEIGHT * 16.3 <= first.curve[0] <= -7.0 * (1 - CURVE_WEIGHT)
    assert first.settings["gamma"] == 0.9 and first.settings["batch_size"] == 256
    # one whole 200-step episode inside 300 steps; its return is a Pendulum return
    assert first.episode_returns.shape == (steps // PENDULUM_EPISODE,)
    assert -16.3 * PENDULUM_EPISODE <= first.episode_returns[0] <= 0.0
    again = run_baseline(library, "Pendulum-v1", steps, seed=0)
    np.testing.assert_array_equal(again.curve, first.curve)
    other = run_baseline(library, "Pendulum-v1", steps, seed=1)
    assert not np.array_equal(other.curve, first.curve)


def test_settings_override_the_paper_defaults():
    _require("sb3")
    result = run_baseline("sb3", "Pendulum-v1", 64, seed=0, n_steps=64, batch_size=32)
    assert result.settings["batch_size"] == 32 and result.settings["gamma"] == 0.9
    assert result.curve.shape == (64,)


def _record_pendulum_rewards(monkeypatch) -> list[float]:
    """Every reward Pendulum-v1 returns from now on, straight from the environment."""
    from gymnasium.envs.classic_control.pendulum import PendulumEnv

    rewards: list[float] = []
    step = PendulumEnv.step

    def recording(self, action):
        outcome = step(self, action)
        rewards.append(float(outcome[1]))
        return outcome

    monkeypatch.setattr(PendulumEnv, "step", recording)
    return rewards


@pytest.mark.slow
def test_sac_curve_is_the_paper_ema_of_its_rewards_and_is_seeded(monkeypatch):
    _require("sb3_sac")
    import stable_baselines3

    rewards = _record_pendulum_rewards(monkeypatch)
    steps = 300
    first = run_baseline("sb3_sac", "Pendulum-v1", steps, seed=0, **SAC_SHORT)
    assert len(rewards) == steps  # off-policy: one env step per step asked for, no overshoot
    # SB3's vector env keeps rewards as float32; the curve is the EMA from the base case -7
    kept = np.asarray(rewards, dtype=np.float32).astype(np.float64)
    expected, ema = [], -7.0
    for reward in kept:
        ema = (1 - CURVE_WEIGHT) * ema + CURVE_WEIGHT * reward
        expected.append(ema)
    assert first.curve.shape == (steps,)
    np.testing.assert_allclose(first.curve, expected, rtol=0, atol=1e-12)
    assert first.episodes == [(PENDULUM_EPISODE, pytest.approx(kept[:200].sum()), 200)]
    # the library's defaults, nothing of the paper's PPO settings
    assert first.settings == {
        "library": "stable-baselines3",
        "version": stable_baselines3.__version__,
        **SAC_SHORT,
    }
    again = run_baseline("sb3_sac", "Pendulum-v1", steps, seed=0, **SAC_SHORT)
    np.testing.assert_array_equal(again.curve, first.curve)
    other = run_baseline("sb3_sac", "Pendulum-v1", steps, seed=1, **SAC_SHORT)
    assert not np.array_equal(other.curve, first.curve)


def test_sac_runs_with_the_library_defaults():
    _require("sb3_sac")
    result = run_baseline("sb3_sac", "Pendulum-v1", 50, seed=0)  # before learning starts
    assert result.curve.shape == (50,) and np.all(np.isfinite(result.curve))
    assert set(result.settings) == {"library", "version"}


def test_dopamine_refuses_a_discrete_action_space():
    _require("dopamine")
    with pytest.raises(ValueError, match="continuous"):
        run_baseline("dopamine", "CartPole-v1", 100, seed=0)


def test_unknown_baseline_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown baseline 'acme'.*dopamine, rllib, sb3, sb3_sac"):
        run_baseline("acme", "Pendulum-v1", 100, 0)
    assert "no baseline called 'acme'" in unavailable_reason("acme")
    assert unavailable_reason("acme").endswith("(known: sb3, rllib, dopamine, sb3_sac)")
    assert unavailable_reason("ba2c") is None


@pytest.mark.parametrize(
    ("library", "command"),
    [
        ("sb3", "pip install 'ba2c[sb3]'"),
        ("sb3_sac", "pip install 'ba2c[sb3]'"),
        ("rllib", "pip install 'ba2c[rllib]'"),
        ("dopamine", "./scripts/setup.sh --baselines"),
    ],
)
def test_a_missing_library_names_its_install_command(monkeypatch, library, command):
    def refuse(name):
        raise ImportError(f"No module named {name!r}")

    monkeypatch.setattr(common.importlib, "import_module", refuse)
    reason = unavailable_reason(library)
    assert reason is not None and reason.endswith(command)
    with pytest.raises(ImportError, match=command.replace("[", r"\[").replace("]", r"\]")):
        run_baseline(library, "Pendulum-v1", 10, 0)


def test_reward_tape_cuts_the_overshoot_and_keeps_whole_episodes_within_it():
    tape = RewardTape("Pendulum-v1")
    for step in range(1, 8):
        tape.record(-1.0, episode_over=step % 3 == 0)
    result = tape.result(5, {"library": "test"})
    expected = -7.0
    for value in result.curve:
        expected = (1 - CURVE_WEIGHT) * expected + CURVE_WEIGHT * -1.0
        assert value == pytest.approx(expected, abs=1e-15)
    assert result.curve.shape == (5,)
    np.testing.assert_array_equal(result.episode_returns, [-3.0])  # ends at step 3, not 6
    assert result.episodes == [(3, -3.0, 3)]
    with pytest.raises(RuntimeError, match="recorded 7 env steps, fewer than the 9"):
        tape.result(9, {})


def test_reward_tape_refuses_a_non_finite_reward():
    tape = RewardTape("Pendulum-v1")
    tape.record(-1.0, episode_over=False)
    with pytest.raises(EnvironmentFaultError, match="reward nan at env step 2"):
        tape.record(float("nan"), episode_over=False)


@pytest.mark.slow
def test_dopamine_runs_its_mujoco_ppo_gin_configuration_as_an_option():
    _require("dopamine")
    default = run_baseline("dopamine", "Pendulum-v1", 300, seed=0)
    gin_file = run_baseline("dopamine", "Pendulum-v1", 300, seed=0, configuration="ppo.gin")
    assert default.settings["configuration"] == "defaults"
    assert gin_file.settings["configuration"] == "ppo.gin"
    assert gin_file.curve.shape == (300,) and np.all(np.isfinite(gin_file.curve))
    # the same seed, but its actions are clipped and its observations normalised
    assert not np.array_equal(gin_file.curve, default.curve)
    with pytest.raises(ValueError, match="unknown Dopamine configuration 'tuned'.*ppo.gin"):
        run_baseline("dopamine", "Pendulum-v1", 10, seed=0, configuration="tuned")

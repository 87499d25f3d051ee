"""The paper's learning curve (ba2c.agent.curve) against the EMA written out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.agent.curve import (
    CURVE_WEIGHT,
    LearningCurve,
    base_case,
    rewards_from_curve,
    steps_to_reach,
    value_at,
)


def test_each_reward_moves_the_curve_by_its_weight():
    curve = LearningCurve(-7.0)
    out = curve.extend(np.array([1.0, -3.0]))
    first = (1 - CURVE_WEIGHT) * -7.0 + CURVE_WEIGHT * 1.0
    second = (1 - CURVE_WEIGHT) * first + CURVE_WEIGHT * -3.0
    np.testing.assert_allclose(out, [first, second], rtol=1e-15)
    assert curve.value == pytest.approx(second, rel=1e-15)
    assert len(curve) == 2


def test_steps_in_chunks_equal_one_long_step():
    rewards = np.random.default_rng(0).normal(size=50)
    whole, chunked = LearningCurve(0.8, 0.01), LearningCurve(0.8, 0.01)
    whole.extend(rewards)
    for chunk in np.split(rewards, [7, 20, 33]):
        chunked.extend(chunk)
    np.testing.assert_array_equal(chunked.values(), whole.values())
    values = chunked.values()
    values[0] = 99.0  # values() is a copy
    assert chunked.values()[0] != 99.0


def test_rebuilt_curve_continues_where_it_ended():
    rewards = np.random.default_rng(1).normal(size=30)
    original = LearningCurve(-0.5)
    original.extend(rewards[:20])
    rebuilt = LearningCurve.from_values(-0.5, original.values())
    original.extend(rewards[20:])
    rebuilt.extend(rewards[20:])
    np.testing.assert_array_equal(rebuilt.values(), original.values())
    assert LearningCurve.from_values(3.0, np.empty(0)).value == 3.0


def test_rewards_from_curve_inverts_the_ema():
    rewards = np.random.default_rng(2).normal(size=40)
    curve = LearningCurve(-7.0)
    curve.extend(rewards)
    np.testing.assert_allclose(rewards_from_curve(curve.values(), -7.0), rewards, atol=1e-9)


def test_base_cases_and_readers():
    assert base_case("Pendulum-v1") == -7.0
    assert base_case("InvertedDoublePendulum-v5") == 7.0
    assert base_case("MyEnv-v0") == 0.0 and base_case(None, default=1.5) == 1.5
    curve = np.array([-3.0, -2.0, -1.0, -2.5])
    assert steps_to_reach(curve, -2.0) == 2
    assert steps_to_reach(curve, 0.0) is None
    assert value_at(curve, 3) == -1.0
    assert value_at(curve, 0) is None and value_at(curve, 5) is None

"""Seeds: every random stream of a run derives from its seed (SeedSequence children), two
runs share no environment seed, and evaluating a model never moves its training streams."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c import BA2C
from ba2c.agent import seeding

SMALL = {"n_envs": 8, "pre_execution_factor": 1}


def test_streams_are_the_spawned_children_of_the_run_seed():
    for index, name in enumerate(seeding.STREAMS):
        child = np.random.SeedSequence(7).spawn(len(seeding.STREAMS))[index]
        assert (
            seeding.stream(7, name).generate_state(4).tolist() == child.generate_state(4).tolist()
        )
    with pytest.raises(ValueError, match="unknown random stream 'noise'"):
        seeding.stream(0, "noise")


def test_five_seeds_share_no_environment_seed():
    seeds = [
        seed
        for run in range(5)
        for restart in (0, 50)
        for seed in seeding.env_seeds(run, 256, restart)
    ]
    assert len(set(seeds)) == len(seeds) == 5 * 2 * 256
    # the reset seeds and the pre-execution seeds are separate streams too
    assert not set(seeding.env_seeds(0, 256)) & set(seeding.pre_execution_seeds(0, 256))


def test_runs_of_two_seeds_start_from_different_observations():
    first = BA2C("Pendulum-v1", seed=0, n_envs=16, pre_execution_factor=0)
    second = BA2C("Pendulum-v1", seed=1, n_envs=16, pre_execution_factor=0)
    obs_a, obs_b = first._ensure_envs().obs, second._ensure_envs().obs
    # with seed + i, env i + 1 of seed 0 started exactly where env i of seed 1 did
    for i in range(16):
        for j in range(16):
            assert not np.array_equal(obs_a[i], obs_b[j]), (i, j)
    assert len({tuple(row) for row in obs_a}) == 16
    first.close()
    second.close()


def test_same_seed_same_run_other_seed_other_run():
    def run(seed: int) -> BA2C:
        return BA2C("Pendulum-v1", seed=seed, **SMALL).learn(8 * 6)

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.curve, b.curve)
    assert a.last_metrics == b.last_metrics
    assert not np.array_equal(a.curve, c.curve)


def test_stochastic_predict_between_learn_calls_leaves_the_curve_unchanged():
    obs = np.random.default_rng(0).normal(size=(5, 3))
    plain = BA2C("Pendulum-v1", seed=2, **SMALL).learn(8 * 3)
    plain.learn(8 * 3)
    evaluated = BA2C("Pendulum-v1", seed=2, **SMALL).learn(8 * 3)
    sampled = [evaluated.predict(obs, deterministic=False)[0] for _ in range(3)]
    assert not np.array_equal(sampled[0], sampled[1])  # really sampled
    evaluated.learn(8 * 3)
    np.testing.assert_array_equal(plain.curve, evaluated.curve)
    np.testing.assert_array_equal(
        plain.predict(obs, deterministic=True)[0], evaluated.predict(obs, deterministic=True)[0]
    )


def test_predict_with_an_explicit_rng_is_reproducible():
    model = BA2C("Pendulum-v1", seed=0, **SMALL)
    obs = np.zeros(3)
    first = model.predict(obs, rng=np.random.default_rng(5))[0]
    again = model.predict(obs, rng=np.random.default_rng(5))[0]
    np.testing.assert_array_equal(first, again)


def test_random_resets_draw_from_their_own_stream():
    """Step 9's random resets are the draws of the run's ``p_reset`` stream, apart from
    the exploration noise (which stays the ``exploration`` stream's)."""
    model = BA2C("Pendulum-v1", seed=6, n_envs=32, pre_execution_factor=0, p_reset=0.5)
    model.learn(32)
    expected_resets = seeding.generator(6, "p_reset").random(32) < 0.5
    # Pendulum episodes last 200 steps: after one update only the reset envs are at 0
    np.testing.assert_array_equal(model.envs.episode_length == 0, expected_resets)
    assert 5 < expected_resets.sum() < 27
    exploration = seeding.generator(6, "exploration")
    exploration.standard_normal((32, 1))
    assert model.rng.bit_generator.state == exploration.bit_generator.state
    model.close()

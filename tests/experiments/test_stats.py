"""Statistics against hand-computed values on small fixed examples."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.experiments.stats import (
    iqm,
    median_curve,
    median_value_at,
    probability_of_improvement,
    steps_to_level,
    stratified_bootstrap_ci,
)


def test_median_curve_and_steps_to_level():
    curves = np.array(
        [[-7.0, -5.0, -3.5, -2.9], [-7.0, -6.0, -4.0, -3.0], [-7.0, -4.0, -2.0, -1.0]]
    )
    np.testing.assert_array_equal(median_curve(curves), [-7.0, -5.0, -3.5, -2.9])
    assert steps_to_level(curves, -4.0) == 3
    assert steps_to_level(curves, -3.0) == 4
    assert steps_to_level(curves, 0.0) is None
    assert median_value_at(curves, 2) == -5.0
    assert median_value_at(curves, 5) is None


def test_iqm_of_eight_scores():
    # middle 50% of 1..8 is 3, 4, 5, 6
    assert iqm(np.arange(1.0, 9.0)) == pytest.approx(4.5)
    # with 5 scores the quartile boundaries count fractionally: scipy trims int(0.25*5)=1
    assert iqm(np.array([0.0, 1.0, 2.0, 3.0, 100.0])) == pytest.approx(2.0)


def test_probability_of_improvement_by_hand():
    x = np.array([3.0, 5.0])
    y = np.array([1.0, 3.0, 4.0])
    # pairs: 3>1, 3=3 (half), 3<4, 5>1, 5>3, 5>4  -> (1 + 0.5 + 0 + 1 + 1 + 1) / 6
    assert probability_of_improvement(x, y) == pytest.approx(4.5 / 6)
    # two tasks are averaged
    x2 = np.array([[3.0, 0.0], [5.0, 0.0]])
    y2 = np.array([[1.0, 1.0], [3.0, 1.0], [4.0, 1.0]])
    assert probability_of_improvement(x2, y2) == pytest.approx((4.5 / 6 + 0.0) / 2)


def test_stratified_bootstrap_ci_brackets_the_estimate_and_resamples_within_tasks():
    rng = np.random.default_rng(0)
    scores = rng.normal(size=(10, 3))
    low, high = stratified_bootstrap_ci(iqm, scores, reps=500)
    assert low < iqm(scores) < high
    # a task whose runs all score the same contributes no variance
    constant = np.ones((6, 2))
    assert stratified_bootstrap_ci(iqm, constant, reps=50) == (1.0, 1.0)
    # resampling within tasks: task 0 always 0, task 1 always 10 -> IQM of every
    # resample is 5 (half the scores are 0, half 10)
    split = np.stack([np.zeros(8), np.full(8, 10.0)], axis=1)
    assert stratified_bootstrap_ci(iqm, split, reps=50) == (5.0, 5.0)


def test_curves_kept_every_few_steps_give_the_steps_of_their_columns():
    full = np.stack([np.linspace(-7.0, -1.0, 1000), np.linspace(-7.0, -2.0, 1000)])
    steps, kept = np.array([256, 512, 768, 1000]), full[:, [255, 511, 767, 999]]
    # the full median first reaches -4 at step 546; the kept one at the next kept step
    assert steps_to_level(full, -4.0) == 546
    assert steps_to_level(kept, -4.0, steps) == 768
    assert steps_to_level(kept, 0.0, steps) is None
    assert median_value_at(kept, 512, steps) == median_value_at(full, 512)
    assert median_value_at(kept, 1000, steps) == median_value_at(full, 1000)
    assert median_value_at(kept, 1024, steps) is None
    with pytest.raises(ValueError, match="kept every 256 env steps, not at step 500"):
        median_value_at(kept, 500, steps)
    # at_or_before: any step, the last kept column at or before it
    assert median_value_at(kept, 500, steps, at_or_before=True) == median_value_at(full, 256)
    assert median_value_at(kept, 767, steps, at_or_before=True) == median_value_at(full, 512)
    assert median_value_at(kept, 100, steps, at_or_before=True) is None
    assert median_value_at(kept, 1024, steps, at_or_before=True) is None
    with pytest.raises(ValueError, match="3 env steps for 4 curve values"):
        steps_to_level(kept, -4.0, steps[:3])


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError as error:  # pragma: no cover - the dev extra installs it
        pytest.skip(f"rliable is not installed ({error}): pip install -e '.[dev]'")
    return library, metrics


def test_point_estimates_are_rliables():
    _, metrics = _rliable()
    rng = np.random.default_rng(3)
    for runs, tasks in ((5, 1), (5, 3), (7, 2)):
        scores = rng.normal(size=(runs, tasks))
        assert iqm(scores) == pytest.approx(metrics.aggregate_iqm(scores), rel=1e-12)
        other = rng.normal(0.3, 1.0, size=(runs, tasks))
        assert probability_of_improvement(scores, other) == pytest.approx(
            metrics.probability_of_improvement(scores, other), rel=1e-12
        )
    # ties count half, as in rliable's Mann-Whitney U; run counts may differ
    x, y = np.array([[3.0], [5.0]]), np.array([[1.0], [3.0], [4.0]])
    assert probability_of_improvement(x, y) == pytest.approx(
        metrics.probability_of_improvement(x, y)
    )


def test_bootstrap_intervals_are_rliables_up_to_sampling_error():
    library, metrics = _rliable()
    rng = np.random.default_rng(4)
    x = rng.normal(size=(5, 2))
    y = rng.normal(0.5, 1.0, size=(4, 2))  # another run count: resampled on its own
    reps = 4000
    np.random.seed(0)  # rliable resamples with NumPy's global generator
    _, theirs = library.get_interval_estimates(
        {"iqm": x}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps
    )
    _, pairs = library.get_interval_estimates(
        {"poi": (x, y)},
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        reps=reps,
    )
    # quantiles of two Monte Carlo samples of one bootstrap distribution: equal up to
    # sampling error (the IQM's scores are N(0, 1); the probability's steps are 1/40)
    mine = stratified_bootstrap_ci(iqm, x, reps=reps)
    np.testing.assert_allclose(mine, theirs["iqm"][:, 0], atol=0.05)
    mine = stratified_bootstrap_ci(probability_of_improvement, x, y, reps=reps)
    np.testing.assert_allclose(mine, pairs["poi"][:, 0], atol=0.026)

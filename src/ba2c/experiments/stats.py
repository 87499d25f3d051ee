"""Statistics of learning curves over seeds (spec §2; rliable's methods, Agarwal et al. 2021).

- Steps until the median curve first reaches a level, and the median curve at given steps.
- Interquartile mean (IQM) of per-run scores with stratified-bootstrap 95% confidence
  intervals: runs are resampled with replacement within each task (environment).
- Probability of improvement ``P(X > Y)``: per task the Mann-Whitney statistic
  ``mean_ij [x_i > y_j] + 0.5 [x_i = y_j]``, averaged over tasks, with its bootstrap CI.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..agent.curve import steps_to_reach, value_at


def median_curve(curves: np.ndarray) -> np.ndarray:
    """Pointwise median over seeds of curves (seeds, steps)."""
    return np.median(np.asarray(curves, dtype=np.float64), axis=0)


def steps_to_level(curves: np.ndarray, level: float) -> int | None:
    """Env steps until the median curve first reaches ``level`` (None: never)."""
    return steps_to_reach(median_curve(curves), level)


def median_value_at(curves: np.ndarray, step: int) -> float | None:
    """The median curve after ``step`` env steps (None if shorter)."""
    return value_at(median_curve(curves), step)


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of all scores (runs x tasks),
    counting the boundary scores fractionally as rliable does (scipy's trim_mean)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(scores, dtype=np.float64).ravel(), 0.25))


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """``P(X > Y)`` for scores (runs, tasks) of two algorithms, averaged over tasks."""
    x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
    y = np.asarray(y, dtype=np.float64).reshape(len(y), -1)
    per_task = [np.mean((x[:, t, None] > y[None, :, t]) + 0.5 * (x[:, t, None] == y[None, :, t]))
                for t in range(x.shape[1])]
    return float(np.mean(per_task))


def stratified_bootstrap_ci(
    statistic: Callable[..., float], *samples: np.ndarray, reps: int = 2000, seed: int = 0,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """Percentile CI of ``statistic(*samples)``; each sample (runs, tasks) is resampled
    over runs independently within every task."""
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(s, dtype=np.float64).reshape(len(s), -1) for s in samples]
    values = np.empty(reps)
    for r in range(reps):
        resampled = []
        for a in arrays:
            idx = rng.integers(0, a.shape[0], size=a.shape)
            resampled.append(np.take_along_axis(a, idx, axis=0))
        values[r] = statistic(*resampled)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail])
    return float(low), float(high)

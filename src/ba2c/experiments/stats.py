"""Statistics of learning curves over seeds (docs/algorithm.md §3; rliable's methods,
Agarwal et al. 2021).

- Steps until the median curve first reaches a level, and the median curve at given steps.
  Curves may be kept at some env steps only (``steps``: the env step of each column; the
  report keeps every 256th, see :func:`ba2c.run_folder.downsample`): the level is then
  found at the first kept step where the median reaches it (exact to the spacing), and a
  value is read at a kept step. IQM and the probability of improvement take per-run
  scores; the report and the claims pass each run's final value (the mean over the last
  tenth of its curve, :func:`ba2c.experiments.claims.finals`).
- Interquartile mean (IQM) of per-run scores with stratified-bootstrap 95% confidence
  intervals: runs are resampled with replacement within each task (environment).
- Probability of improvement ``P(X > Y)``: per task the Mann-Whitney statistic
  ``mean_ij [x_i > y_j] + 0.5 [x_i = y_j]``, averaged over tasks, with its bootstrap CI.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def median_curve(curves: np.ndarray) -> np.ndarray:
    """Pointwise median over seeds of curves (seeds, steps)."""
    return np.median(np.asarray(curves, dtype=np.float64), axis=0)


def _column_steps(curves: np.ndarray, steps: np.ndarray | None) -> np.ndarray:
    """The env step of each column of ``curves`` (default: 1, 2, ..., one per step)."""
    count = np.shape(curves)[-1]
    if steps is None:
        return np.arange(1, count + 1)
    steps = np.asarray(steps)
    if steps.shape != (count,):
        raise ValueError(f"steps: {steps.shape[0]} env steps for {count} curve values")
    return steps


def steps_to_level(curves: np.ndarray, level: float, steps: np.ndarray | None = None) -> int | None:
    """Env steps until the median curve first reaches ``level`` (None: never); with
    ``steps``, the first of those env steps at which it does."""
    hits = np.flatnonzero(median_curve(curves) >= level)
    return int(_column_steps(curves, steps)[hits[0]]) if hits.size else None


def median_value_at(
    curves: np.ndarray, step: int, steps: np.ndarray | None = None, at_or_before: bool = False
) -> float | None:
    """The median curve after ``step`` env steps (None if the runs are shorter); ``step``
    must be one of ``steps`` (a ValueError names the spacing otherwise). With
    ``at_or_before``, any step will do: the value at the last kept step at or before it
    (None if the first kept step is later), for curves kept at different spacings."""
    columns = _column_steps(curves, steps)
    if not 0 < step <= columns[-1]:
        return None
    if at_or_before:
        where = np.flatnonzero(columns <= step)[-1:]
        return float(median_curve(curves)[where[0]]) if where.size else None
    where = np.flatnonzero(columns == step)
    if not where.size:
        raise ValueError(
            f"the curves are kept every {columns[0]} env steps, not at step "
            f"{step}: ask for a kept step"
        )
    return float(median_curve(curves)[where[0]])


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all scores (runs x tasks), as rliable computes it: scipy's
    ``trim_mean(scores, 0.25)``, which sorts the n scores, drops the lowest and the highest
    ``floor(n / 4)`` of them and averages the rest (for n not a multiple of 4 slightly more
    than the middle half: of 5 runs, the middle 3)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(scores, dtype=np.float64).ravel(), 0.25))


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """``P(X > Y)`` for scores (runs, tasks) of two algorithms, averaged over tasks."""
    x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
    y = np.asarray(y, dtype=np.float64).reshape(len(y), -1)
    per_task = [
        np.mean((x[:, t, None] > y[None, :, t]) + 0.5 * (x[:, t, None] == y[None, :, t]))
        for t in range(x.shape[1])
    ]
    return float(np.mean(per_task))


def stratified_bootstrap_ci(
    statistic: Callable[..., float],
    *samples: np.ndarray,
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """Percentile CI of ``statistic(*samples)``; each sample (runs, tasks) is resampled
    over runs within every task, independently of the other samples: rliable's
    ``get_interval_estimates`` (its ``StratifiedBootstrap`` for one sample, its
    ``StratifiedIndependentBootstrap`` for several, which also allows different run
    counts)."""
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

"""The paper's learning curve (docs/algorithm.md §3.1).

``L(0)`` is the environment's base case; then for every single reward, in env order within
a step, ``L <- (1 - w) L + w r`` with ``w = 0.0003``. The curve has one value per env step.
PPO baselines use the same curve over their single environment's rewards.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Base cases of docs/algorithm.md §3.2 (the curve's starting value per environment).
BASE_CASES: dict[str, float] = {
    "Pendulum-v1": -7.0,
    "MountainCarContinuous-v0": -0.06,
    "BipedalWalker-v3": -0.5,
    "Swimmer-v5": 0.0,
    "InvertedPendulum-v5": 0.8,
    "InvertedDoublePendulum-v5": 7.0,
    "HalfCheetah-v5": -0.5,
    "Reacher-v5": -1.4,
}
CURVE_WEIGHT = 0.0003


def base_case(env_id: str | None, default: float = 0.0) -> float:
    """The curve's start for ``env_id`` (``default`` for environments not in the paper)."""
    return BASE_CASES.get(env_id or "", default)


@njit(cache=True)
def _ema(start: float, rewards: np.ndarray, weight: float, out: np.ndarray) -> float:
    value = start
    keep = 1.0 - weight
    for i in range(rewards.size):
        value = keep * value + weight * rewards[i]
        out[i] = value
    return value


def rewards_from_curve(curve: np.ndarray, start: float, weight: float = CURVE_WEIGHT) -> np.ndarray:
    """The rewards a curve was made of: the EMA inverted, ``r_t = (L_t - (1 - w) L_{t-1}) / w``
    with ``L_0 = start``. Rounding in the stored curve is amplified by ``1 / w``, so the
    rewards are exact to about 1e-12 of the curve's scale (enough for averages)."""
    curve = np.asarray(curve, dtype=np.float64)
    previous = np.concatenate(([start], curve[:-1]))
    return (curve - (1.0 - weight) * previous) / weight


class LearningCurve:
    """Incremental learning curve: append rewards in env order, read one value per step."""

    def __init__(self, start: float, weight: float = CURVE_WEIGHT) -> None:
        self.start = float(start)
        self.weight = float(weight)
        self.value = float(start)
        self._chunks: list[np.ndarray] = []

    def extend(self, rewards: np.ndarray) -> np.ndarray:
        """Add the rewards of one step (env order); returns their curve values."""
        rewards = np.ascontiguousarray(rewards, dtype=np.float64).ravel()
        out = np.empty_like(rewards)
        self.value = _ema(self.value, rewards, self.weight, out)
        self._chunks.append(out)
        return out

    def values(self) -> np.ndarray:
        """The curve so far, one value per env step (a copy)."""
        if not self._chunks:
            return np.empty(0)
        if len(self._chunks) > 1:
            self._chunks = [np.concatenate(self._chunks)]
        return self._chunks[0].copy()

    def __len__(self) -> int:
        return sum(chunk.size for chunk in self._chunks)

    @classmethod
    def from_values(
        cls, start: float, values: np.ndarray, weight: float = CURVE_WEIGHT
    ) -> LearningCurve:
        """Rebuild a curve from saved values (continues from the last one)."""
        curve = cls(start, weight)
        values = np.asarray(values, dtype=np.float64).ravel()
        if values.size:
            curve._chunks = [values.copy()]
            curve.value = float(values[-1])
        return curve


def steps_to_reach(curve: np.ndarray, level: float) -> int | None:
    """Env steps until the curve first reaches ``level`` (1-based), or None if never."""
    hits = np.flatnonzero(np.asarray(curve) >= level)
    return int(hits[0]) + 1 if hits.size else None


def value_at(curve: np.ndarray, step: int) -> float | None:
    """The curve after ``step`` env steps, or None if the run is shorter."""
    return float(curve[step - 1]) if 0 < step <= len(curve) else None

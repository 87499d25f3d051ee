"""Running statistics that put an agent's inputs and rewards on a unit scale.

The FG-BNN's first-layer prior (variance 1.5/d_in, docs/algorithm.md §1.3) assumes inputs of
unit scale, and the critic's noise floor ``beta_critic`` is fixed in reward units. Two
options of the agents' configs therefore rescale what the networks see, never what the
environment or the learning curve sees:

- :class:`ObservationNormalizer` (``normalize_observations``): each observation dimension
  shifted by its running mean and divided by its running std, clipped to ``+-clip``, the
  transform that Stable-Baselines3's ``VecNormalize`` applies. Its statistics may be frozen
  after a number of updates (``observation_stats_updates``), so that the posterior, which is
  fitted to the inputs as they were, is not moved under its feet later on.
- :class:`ReturnScaler` (``normalize_rewards``): rewards divided by the running std of each
  environment's discounted return, so the critic's targets have a scale near one whatever
  the task's reward units.

Both are plain arrays and counters, saved with the model (:meth:`state` / :meth:`from_state`,
JSON numbers, exact) so that a resumed run continues bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Added to the variance before the square root (as VecNormalize does).
VARIANCE_EPSILON = 1e-8


class RunningMeanStd:
    """Mean and (population) variance of every row seen so far, merged batch by batch
    (Chan et al.'s parallel update). Starts with the count ``epsilon`` at mean 0 and
    variance 1, so that the first batch is not divided by a zero variance."""

    def __init__(self, shape: tuple[int, ...], epsilon: float = 1e-4) -> None:
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = float(epsilon)

    def update(self, batch: np.ndarray) -> None:
        """Merge the rows of ``batch`` (n, *shape)."""
        batch = np.asarray(batch, dtype=np.float64)
        n = batch.shape[0]
        if n == 0:
            return
        batch_mean = batch.mean(axis=0)
        batch_var = batch.var(axis=0)
        delta = batch_mean - self.mean
        total = self.count + n
        self.mean = self.mean + delta * (n / total)
        self.var = (self.var * self.count + batch_var * n + delta**2 * (self.count * n / total)) / (
            total
        )
        self.count = total

    def state(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": self.count}

    def load_state(self, state: dict[str, Any]) -> None:
        mean = np.asarray(state["mean"], dtype=np.float64)
        var = np.asarray(state["var"], dtype=np.float64)
        if mean.shape != self.mean.shape or var.shape != self.var.shape:
            raise ValueError(
                f"saved statistics have shape {mean.shape}, this agent needs {self.mean.shape}"
            )
        self.mean, self.var, self.count = mean, var, float(state["count"])


class ObservationNormalizer:
    """``clip((obs - mean) / sqrt(var + 1e-8), -clip, clip)`` with running statistics.

    :meth:`update` merges one batch of observations while the statistics are not frozen
    (``stats_updates`` batches; 0 = never frozen); :meth:`__call__` applies the transform
    without changing anything."""

    def __init__(self, dim: int, clip: float, stats_updates: int = 0) -> None:
        self.stats = RunningMeanStd((dim,))
        self.clip = float(clip)
        self.stats_updates = int(stats_updates)
        self.updates = 0

    @property
    def frozen(self) -> bool:
        return 0 < self.stats_updates <= self.updates

    def update(self, obs: np.ndarray) -> None:
        if not self.frozen:
            self.stats.update(obs)
            self.updates += 1

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        scaled = (obs - self.stats.mean) / np.sqrt(self.stats.var + VARIANCE_EPSILON)
        return np.clip(scaled, -self.clip, self.clip)

    def state(self) -> dict[str, Any]:
        return {"stats": self.stats.state(), "updates": self.updates}

    def load_state(self, state: dict[str, Any]) -> None:
        self.stats.load_state(state["stats"])
        self.updates = int(state["updates"])


class ReturnScaler:
    """Rewards divided by the running std of the discounted return ``R <- gamma R + r`` of
    each environment (reset where its episode ended), clipped to ``+-clip``: the reward
    scaling of VecNormalize. The return's mean is not subtracted (a shift of the rewards
    would change the task)."""

    def __init__(self, n_envs: int, gamma: float, clip: float) -> None:
        self.stats = RunningMeanStd(())
        self.returns = np.zeros(n_envs, dtype=np.float64)
        self.gamma = float(gamma)
        self.clip = float(clip)

    @property
    def scale(self) -> float:
        """The current divisor of the rewards."""
        return float(np.sqrt(self.stats.var + VARIANCE_EPSILON))

    def __call__(self, rewards: np.ndarray, ended: np.ndarray) -> np.ndarray:
        """Update with one step of all environments (``rewards``, ``ended`` over the whole
        batch) and return the scaled rewards."""
        self.returns = self.returns * self.gamma + rewards
        self.stats.update(self.returns)
        self.returns[np.asarray(ended, dtype=bool)] = 0.0
        return np.clip(rewards / self.scale, -self.clip, self.clip)

    def state(self) -> dict[str, Any]:
        return {"stats": self.stats.state(), "returns": self.returns.tolist()}

    def load_state(self, state: dict[str, Any]) -> None:
        self.stats.load_state(state["stats"])
        returns = np.asarray(state["returns"], dtype=np.float64)
        if returns.shape != self.returns.shape:
            raise ValueError(
                f"saved returns are for {returns.size} environments, this agent has "
                f"{self.returns.size}"
            )
        self.returns = returns

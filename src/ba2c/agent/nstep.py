"""n-step transitions: each environment's one-step transitions turned into ``n``-step ones.

Used by BOAC's replay buffer (docs/offpolicy.md §3, "n-step targets") and by BA2C's option
``n_step`` (docs/presets.md). With ``n_step = n`` a transition is ``(s_t, a_t, R, s_{t+m},
terminated, gamma^m)`` with ``R = r_t + gamma r_{t+1} + ... + gamma^(m-1) r_{t+m-1}`` and
``m = n``, or fewer steps where the episode ended (terminated or truncated) or the
environment faulted or was reset first (:meth:`NStepAccumulator.cut`): the TD target
bootstraps ``gamma^m V(s_{t+m})``, so a reward reaches the values ``n`` steps back in one
backup instead of ``n`` backups. With ``n = 1`` every transition is emitted at once, as one
step. The "actions" rows are carried along unchanged, so a caller may append to them
whatever else it needs of the step the transition began with.

Each environment keeps its pending transitions (at most ``n - 1`` between steps) in
arrival order; everything pending is one set of arrays, so that a checkpoint saves it
and a resumed run emits the same transitions.
"""

from __future__ import annotations

import numpy as np

#: Arrays of one pending transition set, in checkpoint order.
STATE_ARRAYS = ("env", "obs", "actions", "returns", "steps")


class NStepAccumulator:
    """Turns each environment's one-step transitions into ``n``-step transitions."""

    def __init__(self, n_step: int, gamma: float, obs_dim: int, action_dim: int) -> None:
        self.n_step = int(n_step)
        self.gamma = float(gamma)
        self.env = np.zeros(0, dtype=np.int64)
        self.obs = np.zeros((0, obs_dim))
        self.actions = np.zeros((0, action_dim))
        self.returns = np.zeros(0)
        self.steps = np.zeros(0, dtype=np.int64)

    @property
    def pending(self) -> int:
        """Transitions started but not yet emitted."""
        return int(self.env.size)

    def add(
        self,
        env: np.ndarray,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        ended: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """One step's valid transitions (rows over the environments ``env``, in increasing
        order, that stepped without a fault; ``ended`` = terminated or truncated); returns
        the transitions completed by it, ``(obs, actions, returns, next_obs, terminated,
        discounts)``, in the order their first steps arrived (environment order within a
        step).

        Pending transitions of an environment that faulted (not in ``env``) must be
        emitted with :meth:`cut` before this step's rows are added."""
        if self.n_step == 1:
            discounts = np.full(rewards.shape, self.gamma)
            return obs, actions, rewards, next_obs, terminated, discounts
        env = np.asarray(env, dtype=np.int64)
        # Every pending transition of a stepping environment takes this step's reward.
        rows = self._rows_in(env)
        stepped = rows >= 0
        self.returns[stepped] += self.gamma ** self.steps[stepped] * rewards[rows[stepped]]
        self.steps[stepped] += 1
        self._append(env, obs, actions, rewards, np.ones(env.size, dtype=np.int64))
        # Emitted: n steps done, or the episode ended (bootstrap through this next_obs).
        rows = self._rows_in(env)
        stepped = rows >= 0
        ended_here = stepped & ended[np.maximum(rows, 0)]
        done = stepped & ((self.steps >= self.n_step) | ended_here)
        return self._emit(done, next_obs[rows[done]], terminated[rows[done]] & ended_here[done])

    def _rows_in(self, env: np.ndarray) -> np.ndarray:
        """Each pending transition's row in this step's ``env`` (sorted, as the valid
        environments of a step are), or -1 where its environment did not step."""
        position = np.minimum(np.searchsorted(env, self.env), max(env.size - 1, 0))
        found = env.size > 0 and env[position] == self.env
        return np.where(found, position, -1)

    def cut(self, env: int, last_obs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Emit the pending transitions of environment ``env`` early, bootstrapping at
        ``last_obs`` (its last valid observation, not terminal): for an environment that
        faulted and was reset."""
        done = self.env == env
        count = int(done.sum())
        return self._emit(done, np.repeat(last_obs[None], count, axis=0), np.zeros(count, bool))

    def _append(self, env, obs, actions, returns, steps) -> None:
        self.env = np.concatenate([self.env, env])
        self.obs = np.concatenate([self.obs, obs])
        self.actions = np.concatenate([self.actions, actions])
        self.returns = np.concatenate([self.returns, returns.astype(np.float64)])
        self.steps = np.concatenate([self.steps, steps])

    def _emit(
        self, done: np.ndarray, next_obs: np.ndarray, terminated: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        out = (
            self.obs[done],
            self.actions[done],
            self.returns[done],
            next_obs,
            terminated,
            self.gamma ** self.steps[done].astype(np.float64),
        )
        keep = ~done
        for name in STATE_ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        return out

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The pending transitions, for a checkpoint."""
        return {f"nstep_{name}": getattr(self, name) for name in STATE_ARRAYS}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays` (absent in checkpoints of ``n_step = 1``)."""
        for name in STATE_ARRAYS:
            key = f"nstep_{name}"
            if key in arrays:
                setattr(self, name, np.asarray(arrays[key]).astype(getattr(self, name).dtype))

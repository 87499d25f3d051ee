"""The replay buffer as a ring of fixed blocks (docs/offpolicy.md §2).

Transitions are stored in arrival order; block ``b`` (ids count up for ever) holds
transitions ``b * B ... (b + 1) * B - 1`` and lives in slot ``b % num_blocks``. A block is
*complete* once all its ``B`` transitions are stored; only complete blocks are trained.
When the buffer wraps, the first transition written into a slot evicts the block that
lived there: :meth:`BlockBuffer.add` returns its id, so that the learner removes its EP
messages before any of its data is overwritten.
"""

from __future__ import annotations

import numpy as np


class BlockBuffer:
    """Ring buffer of ``num_blocks`` blocks of ``block_size`` transitions."""

    def __init__(
        self,
        num_blocks: int,
        block_size: int,
        obs_dim: int,
        action_dim: int,
        discount: float = 1.0,
    ) -> None:
        self.num_blocks = int(num_blocks)
        self.block_size = int(block_size)
        capacity = self.num_blocks * self.block_size
        self.obs = np.zeros((capacity, obs_dim))
        self.actions = np.zeros((capacity, action_dim))
        self.rewards = np.zeros(capacity)
        self.next_obs = np.zeros((capacity, obs_dim))
        self.terminated = np.zeros(capacity, dtype=bool)
        #: Each transition's bootstrap discount ``gamma^m`` (``m`` its steps, see
        #: :mod:`ba2c.agent.nstep`); ``discount`` fills it, as for buffers saved before it was kept.
        self.discounts = np.full(capacity, float(discount))
        #: Transitions stored since the start (the next one's position in arrival order).
        self.stored = 0

    @property
    def capacity(self) -> int:
        return self.num_blocks * self.block_size

    @property
    def complete_blocks(self) -> int:
        """Id of the first block not yet complete (= complete blocks since the start)."""
        return self.stored // self.block_size

    @property
    def oldest_block(self) -> int:
        """Id of the oldest block still (wholly) in the buffer."""
        newest_partial = self.stored // self.block_size
        return max(0, newest_partial - self.num_blocks + (self.stored % self.block_size > 0))

    def held_blocks(self) -> range:
        """Ids of the complete blocks in the buffer."""
        return range(self.oldest_block, self.complete_blocks)

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        discounts: np.ndarray,
    ) -> list[int]:
        """Store transitions (rows, in env order); returns the ids of the blocks whose
        slots they began to overwrite (evicted, in order)."""
        evicted = []
        for row in range(len(rewards)):
            position = self.stored % self.capacity
            if position % self.block_size == 0 and self.stored >= self.capacity:
                evicted.append(self.stored // self.block_size - self.num_blocks)
            self.obs[position] = obs[row]
            self.actions[position] = actions[row]
            self.rewards[position] = rewards[row]
            self.next_obs[position] = next_obs[row]
            self.terminated[position] = terminated[row]
            self.discounts[position] = discounts[row]
            self.stored += 1
        return evicted

    def block(self, block_id: int) -> tuple[np.ndarray, ...]:
        """``(obs, actions, rewards, next_obs, terminated, discounts)`` of a complete block
        in the buffer."""
        if not self.oldest_block <= block_id < self.complete_blocks:
            raise KeyError(
                f"block {block_id} is not in the buffer (it holds blocks "
                f"{self.oldest_block} to {self.complete_blocks - 1})"
            )
        start = (block_id % self.num_blocks) * self.block_size
        rows = slice(start, start + self.block_size)
        return (
            self.obs[rows],
            self.actions[rows],
            self.rewards[rows],
            self.next_obs[rows],
            self.terminated[rows],
            self.discounts[rows],
        )

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything the buffer holds, for a checkpoint."""
        return {
            "obs": self.obs,
            "actions": self.actions,
            "rewards": self.rewards,
            "next_obs": self.next_obs,
            "terminated": self.terminated,
            "discounts": self.discounts,
            "stored": np.array(self.stored, dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays` (shapes must match this buffer; a buffer saved
        before discounts were kept has the one-step discount throughout)."""
        for name in ("obs", "actions", "rewards", "next_obs", "terminated", "discounts"):
            if name == "discounts" and name not in arrays:
                continue
            value = np.asarray(arrays[name])
            current = getattr(self, name)
            if value.shape != current.shape:
                raise ValueError(
                    f"saved replay buffer {name} has shape {value.shape}, expected {current.shape}"
                )
            setattr(self, name, value.astype(current.dtype, copy=True))
        self.stored = int(arrays["stored"])

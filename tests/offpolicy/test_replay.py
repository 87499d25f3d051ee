"""The block replay buffer: which blocks it holds and which it evicts."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.offpolicy.replay import BlockBuffer


def _add(buffer: BlockBuffer, start: int, count: int) -> list[int]:
    values = np.arange(start, start + count, dtype=np.float64)
    return buffer.add(
        values[:, None],
        -values[:, None],
        values,
        values[:, None] + 0.5,
        values % 7 == 0,
        0.9 ** (1 + values % 3),
    )


def test_blocks_fill_wrap_and_evict_in_order():
    buffer = BlockBuffer(num_blocks=3, block_size=4, obs_dim=1, action_dim=1)
    assert _add(buffer, 0, 10) == []
    assert buffer.complete_blocks == 2
    assert list(buffer.held_blocks()) == [0, 1]
    assert _add(buffer, 10, 2) == []  # blocks 0-2 fill the three slots
    assert list(buffer.held_blocks()) == [0, 1, 2]
    # the first transition of block 3 goes into block 0's slot: block 0 is evicted
    assert _add(buffer, 12, 1) == [0]
    assert list(buffer.held_blocks()) == [1, 2]
    assert _add(buffer, 13, 8) == [1, 2]
    assert list(buffer.held_blocks()) == [3, 4]
    _, actions, rewards, next_obs, terminated, _discounts = buffer.block(4)
    np.testing.assert_array_equal(rewards, [16, 17, 18, 19])
    np.testing.assert_array_equal(actions[:, 0], -rewards)
    np.testing.assert_array_equal(next_obs[:, 0], rewards + 0.5)
    np.testing.assert_array_equal(terminated, rewards % 7 == 0)
    with pytest.raises(KeyError, match="block 2 is not in the buffer"):
        buffer.block(2)
    with pytest.raises(KeyError, match="block 5"):
        buffer.block(5)  # not complete yet


def test_state_arrays_round_trip():
    buffer = BlockBuffer(3, 4, 1, 1)
    _add(buffer, 0, 14)
    copy = BlockBuffer(3, 4, 1, 1)
    copy.load_state_arrays(buffer.state_arrays())
    assert copy.stored == 14 and list(copy.held_blocks()) == [1, 2]
    np.testing.assert_array_equal(copy.block(2)[2], buffer.block(2)[2])
    with pytest.raises(ValueError, match="shape"):
        BlockBuffer(2, 4, 1, 1).load_state_arrays(buffer.state_arrays())

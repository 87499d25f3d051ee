"""TensorBoard shows every step once after a crash and resume (the events the crashed run
logged after its checkpoint are purged), read back from the event files."""

from __future__ import annotations

from pathlib import Path

import pytest

from ba2c import BA2C

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import (
    EventAccumulator,
)
from tensorboard.backend.event_processing.event_file_loader import (
    EventFileLoader,
)

TAG = "reward/sliding"


def _raw_steps(folder: Path) -> list[int]:
    """Steps of TAG in the event files as written (purged events included)."""
    steps = []
    for path in sorted(folder.glob("events.out.tfevents.*")):
        for event in EventFileLoader(str(path)).Load():
            if any(value.tag == TAG for value in event.summary.value):
                steps.append(event.step)
    return steps


def test_resumed_run_has_each_step_once_in_tensorboard(tmp_path):
    class CrashError(Exception):
        pass

    def crash_after_five(model, info):
        if info["update"] == 5:
            raise CrashError

    settings = {"n_envs": 4, "pre_execution_factor": 1, "seed": 2}
    model = BA2C("Pendulum-v1", log_dir=tmp_path, **settings)
    checkpoint = tmp_path / "checkpoint.zip"
    with pytest.raises(CrashError):
        model.learn(
            4 * 6, callback=crash_after_five, checkpoint_path=checkpoint, checkpoint_every=2
        )
    resumed = BA2C.load(checkpoint, log_dir=tmp_path)
    assert resumed.num_timesteps == 16
    resumed.learn(4 * 6 - resumed.num_timesteps)

    board = tmp_path / "tensorboard"
    assert len(list(board.glob("events.out.tfevents.*"))) == 2
    raw = _raw_steps(board)
    # the crashed run's events after its checkpoint (step 16) are dropped from its file:
    # every step is in the files once, for any reader of them
    assert sorted(raw) == sorted(set(raw)) and raw.count(20) == 1
    accumulator = EventAccumulator(str(board))
    accumulator.Reload()
    tags = accumulator.Tags()["scalars"]
    assert TAG in tags and len(tags) > 20
    for tag in tags:
        steps = [event.step for event in accumulator.Scalars(tag)]
        assert steps == [4, 8, 12, 16, 20, 24], tag

"""What the training loop of every agent (:meth:`ba2c.agent.base.Agent.learn`) works with:
the checkpoint file a caller follows, the number of updates a step count asks for, the
run's metric logs (which move with the run) and BLAS's threads held to one meanwhile.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..files import atomic_path
from .metrics import MetricsLogger


class CheckpointTarget(os.PathLike):
    """A checkpoint file whose writes the caller follows: give it as ``checkpoint_path``
    (of ``learn``) and :meth:`written` is called after every
    checkpoint. When :meth:`wants_move` says so after a checkpoint, the run moves to the
    folder :meth:`move` returns (its logs are closed before and reopened there after):
    how ``ba2c train --overwrite`` puts a new run in place of the old one only once it has
    a checkpoint. The base class only names the file."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r})"

    def wants_move(self, model: Any) -> bool:
        """Whether the run of ``model`` must move now (after a checkpoint); the base class
        never."""
        return False

    def move(self) -> Path:
        """Move the run; returns its new log folder (and updates :attr:`path`)."""
        raise NotImplementedError

    def written(self, model: Any) -> None:
        """Called after every checkpoint (``model``: the agent); the base class does
        nothing."""


def updates_for(total_timesteps: int | None, steps_per_update: int, default: int) -> int:
    """Updates that cover ``total_timesteps`` env steps (rounded up to whole updates of
    ``steps_per_update`` steps), or ``default`` when no step count is given."""
    if total_timesteps is None:
        return default
    if not isinstance(total_timesteps, int | np.integer) or total_timesteps < 0:
        raise UsageError(f"total_timesteps={total_timesteps!r}: must be an int >= 0")
    return -(-int(total_timesteps) // steps_per_update)


def load_numba_blas() -> None:
    """Load the BLAS that numba's compiled matrix products call (SciPy's), so that a limit
    on BLAS's threads covers it too: a library loaded after the limit keeps all its
    threads."""
    with contextlib.suppress(ImportError):  # SciPy comes with scikit-learn
        import scipy.linalg.cython_blas  # noqa: F401


class RunLogs:
    """A run's :class:`MetricsLogger` (CSV, TensorBoard, W&B under ``log_dir``), which a
    :class:`CheckpointTarget` can move: it is closed before the move (:meth:`detach`) and
    opened again in the new folder (:meth:`move_to`) at the next row, so a move at the last
    checkpoint opens nothing more; the W&B run is kept across. Opened at env step ``step``
    (a resumed run's: the rows and events an earlier attempt logged after it are dropped)."""

    def __init__(
        self,
        log_dir: Path | None,
        tensorboard: bool,
        wandb: bool,
        config: dict[str, Any],
        step: int,
    ) -> None:
        self.log_dir, self.tensorboard, self.wandb, self.config = (
            log_dir,
            tensorboard,
            wandb,
            config,
        )
        self._logger: MetricsLogger | None = self._open(step, wandb=wandb)
        self._wandb_run: Any = None

    def _open(self, step: int, wandb: bool) -> MetricsLogger:
        if self.log_dir is not None and self.tensorboard and step:
            drop_tensorboard_events_after(Path(self.log_dir) / "tensorboard", step)
        return MetricsLogger(
            self.log_dir,
            tensorboard=self.tensorboard,
            wandb=wandb,
            run_name=self.log_dir.name if self.log_dir else None,
            config=self.config,
            resume_step=step,
        )

    def log(self, step: int, row: dict[str, Any]) -> None:
        """One update's summarised metrics at env step ``step``."""
        if self._logger is None:
            self._logger = self._open(step, wandb=False)
            self._logger._wandb_run, self._wandb_run = self._wandb_run, None
        self._logger.log(step, row)

    def flush(self) -> None:
        if self._logger is not None:
            self._logger.flush()

    def move_to(self, log_dir: Path) -> None:
        """The run's folder is now ``log_dir``: the next row opens the logs there."""
        self.log_dir = log_dir

    def detach(self) -> None:
        """Close the files (before the run's folder moves); the W&B run stays open."""
        if self._logger is not None:
            self._wandb_run, self._logger._wandb_run = self._logger._wandb_run, None
            self._logger.close()
            self._logger = None

    def close(self) -> None:
        if self._logger is None and self._wandb_run is not None:
            self._logger = MetricsLogger(None)
            self._logger._wandb_run, self._wandb_run = self._wandb_run, None
        if self._logger is not None:
            self._logger.close()
            self._logger = None


def drop_tensorboard_events_after(folder: Path, step: int) -> None:
    """Rewrite the TensorBoard event files in ``folder`` without the events after env
    step ``step``: those an earlier attempt of a resumed run logged after its last
    checkpoint, which the resumed run logs again. TensorBoard itself hides them (the new
    writer's ``purge_step``), but other readers of the files would see every such step
    twice. Each file is replaced atomically; files with nothing to drop stay as they are."""
    files = sorted(folder.glob("events.out.tfevents.*")) if folder.is_dir() else []
    if not files:
        return
    from tensorboard.backend.event_processing.event_file_loader import RawEventFileLoader
    from tensorboard.compat.proto import event_pb2
    from tensorboard.summary.writer.record_writer import RecordWriter

    for path in files:
        records = list(RawEventFileLoader(str(path)).Load())
        kept = [record for record in records if event_pb2.Event.FromString(record).step <= step]
        if len(kept) == len(records):
            continue
        with atomic_path(path) as temp, open(temp, "wb") as handle:
            writer = RecordWriter(handle)
            for record in kept:
                writer.write(record)
            writer.flush()

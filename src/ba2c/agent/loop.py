"""The training loop every agent of the package shares: updates, metrics, progress, stop
requests and checkpoints.

An agent (``BA2C``, ``BOAC``) provides one update (a callable returning the update's raw
metrics), its counters (``num_timesteps``, ``num_updates``, ``curve_value``), the
``_stop_requested`` flag that ``request_stop`` sets and ``save(path, include_envs=True)``;
:func:`run_updates` does the rest the same way for all of them, so that ``learn`` behaves
identically whatever the algorithm.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import UsageError
from .metrics import MetricsLogger, summarize


class CheckpointTarget(os.PathLike):
    """A checkpoint file whose writes the caller follows: give it as ``checkpoint_path``
    (of ``learn`` or :func:`run_updates`) and :meth:`written` is called after every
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


def _load_numba_blas() -> None:
    """Load the BLAS that numba's compiled matrix products call (SciPy's), so that the
    limit below covers it too: a library loaded after the limit keeps all its threads."""
    with contextlib.suppress(ImportError):  # SciPy comes with scikit-learn
        import scipy.linalg.cython_blas  # noqa: F401


def run_updates(
    model: Any,
    updates: int,
    steps_per_update: int,
    update: Callable[[], dict[str, Any]],
    *,
    config: dict[str, Any],
    description: str,
    callback: Callable[[Any, dict[str, Any]], bool | None] | None = None,
    progress_bar: bool = False,
    checkpoint_path: str | os.PathLike[str] | None = None,
    checkpoint_every: int = 50,
) -> None:
    """Run ``updates`` calls of ``update`` (each ``steps_per_update`` env steps).

    After every update its metrics are summarised and logged (CSV / TensorBoard / W&B
    under ``model.log_dir``) and ``callback(model, info)`` is called (returning False
    stops). With ``checkpoint_path``, the complete training state is saved there every
    ``checkpoint_every`` updates, when a stop is requested (the current update is finished
    first) and at the end (a :class:`CheckpointTarget` is told of each, and may move the
    run). A stop requested before the call (``model.request_stop()``, e.g. by a signal while
    the environments were being made) ends it before the first update, with a checkpoint;
    the request that ended the previous call does not end the next one. NumPy's BLAS runs
    on one thread meanwhile (restored after).
    """
    if checkpoint_every < 1:
        raise UsageError(f"checkpoint_every={checkpoint_every!r}: must be >= 1")
    # a stop requested before this call (e.g. a signal while the environments were made)
    # is honoured at once; one that ended the previous call is forgotten
    if getattr(model, "_stop_consumed", False):
        model._stop_requested = False
    model._stop_requested = bool(getattr(model, "_stop_requested", False))
    model._stop_consumed = False
    logger = _Logs(model, config)
    bar = None
    if progress_bar:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=updates * steps_per_update,
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            desc=description,
        )
    started = time.perf_counter()
    # NumPy's BLAS would split every small matrix product of the networks over all cores
    # and spin-wait between them: much slower than one thread when the machine is busy
    # (the threads wait for cores that other work holds), and never faster (the products
    # are too small to share)
    _load_numba_blas()
    blas = threadpool_limits(limits=1, user_api="blas")
    try:
        stop = model._stop_requested
        if stop:  # requested before the first update: nothing more to do but save
            if checkpoint_path is not None:
                _checkpoint(model, checkpoint_path, logger)
        else:
            for _ in range(updates):
                row = summarize(update())
                model.last_metrics = row
                logger.log(model.num_timesteps, row)
                if bar is not None:
                    bar.update(steps_per_update)
                    bar.set_postfix(reward=f"{model.curve_value:.3f}", refresh=False)
                stop = model._stop_requested
                if callback is not None:
                    info = {
                        "update": model.num_updates,
                        "timesteps": model.num_timesteps,
                        "curve": model.curve_value,
                        "metrics": row,
                        "elapsed": time.perf_counter() - started,
                    }
                    stop = callback(model, info) is False or stop
                if checkpoint_path is not None and (
                    stop or model.num_updates % checkpoint_every == 0
                ):
                    _checkpoint(model, checkpoint_path, logger)
                if stop:
                    break
            else:
                if checkpoint_path is not None:
                    _checkpoint(model, checkpoint_path, logger)
        model._stop_consumed = model._stop_requested
    finally:
        blas.restore_original_limits()
        logger.close()
        if bar is not None:
            bar.close()


class _Logs:
    """The run's :class:`MetricsLogger`, which a :class:`CheckpointTarget` can move: it is
    closed before the move and opened again in the new folder at the next row (so a move
    at the last checkpoint opens nothing more), the W&B run kept across."""

    def __init__(self, model: Any, config: dict[str, Any]) -> None:
        self.model, self.config = model, config
        self._logger: MetricsLogger | None = self._open(wandb=True)
        self._wandb_run: Any = None

    def _open(self, wandb: bool) -> MetricsLogger:
        model = self.model
        if model.log_dir is not None and model._tensorboard and model.num_timesteps:
            drop_tensorboard_events_after(Path(model.log_dir) / "tensorboard", model.num_timesteps)
        return MetricsLogger(
            model.log_dir,
            tensorboard=model._tensorboard,
            wandb=model._wandb and wandb,
            run_name=model.log_dir.name if model.log_dir else None,
            config=self.config,
            resume_step=model.num_timesteps,
        )

    def log(self, step: int, row: dict[str, Any]) -> None:
        if self._logger is None:
            self._logger = self._open(wandb=False)
            self._logger._wandb_run, self._wandb_run = self._wandb_run, None
        self._logger.log(step, row)

    def flush(self) -> None:
        if self._logger is not None:
            self._logger.flush()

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


def _checkpoint(model: Any, path: str | os.PathLike[str], logs: _Logs) -> None:
    """Write a checkpoint (the logs flushed first) and, for a :class:`CheckpointTarget`,
    follow it: move the run where it asks (the logs closed around the move) and tell it."""
    logs.flush()
    model.save(path, include_envs=True)
    if isinstance(path, CheckpointTarget):
        if path.wants_move(model):
            logs.detach()
            model.log_dir = path.move()
        path.written(model)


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

    from ..files import atomic_path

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

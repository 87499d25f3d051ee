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
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from .metrics import MetricsLogger, summarize


def updates_for(total_timesteps: int | None, steps_per_update: int, default: int) -> int:
    """Updates that cover ``total_timesteps`` env steps (rounded up to whole updates of
    ``steps_per_update`` steps), or ``default`` when no step count is given."""
    if total_timesteps is None:
        return default
    if not isinstance(total_timesteps, int | np.integer) or total_timesteps < 0:
        raise ValueError(f"total_timesteps={total_timesteps!r}: must be an int >= 0")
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
    first) and at the end. NumPy's BLAS runs on one thread meanwhile (restored after).
    """
    if checkpoint_every < 1:
        raise ValueError(f"checkpoint_every={checkpoint_every!r}: must be >= 1")
    model._stop_requested = False
    logger = MetricsLogger(
        model.log_dir,
        tensorboard=model._tensorboard,
        wandb=model._wandb,
        run_name=model.log_dir.name if model.log_dir else None,
        config=config,
        resume_step=model.num_timesteps,
    )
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
            if checkpoint_path is not None and (stop or model.num_updates % checkpoint_every == 0):
                logger.flush()
                model.save(checkpoint_path, include_envs=True)
            if stop:
                break
        else:
            if checkpoint_path is not None:
                logger.flush()
                model.save(checkpoint_path, include_envs=True)
    finally:
        blas.restore_original_limits()
        logger.close()
        if bar is not None:
            bar.close()

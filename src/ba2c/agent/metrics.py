"""Per-batch metrics of a BA2C run and where they go (docs/algorithm.md §2; the paper's
App. C.1 logs these after every batch).

Each array-valued metric is summarised by its mean and its 10/25/50/75/90th percentiles
over the batch; scalar metrics are logged as they are. Sinks: a CSV file (always), TensorBoard
(on by default) and Weights & Biases (``wandb=True``; offline unless the user is logged in
and online).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MissingDependencyError
from ..files import atomic_text

PERCENTILES = (10, 25, 50, 75, 90)
_QUANTILES = np.true_divide(np.asarray(PERCENTILES), 100)


def percentiles(flat: np.ndarray) -> np.ndarray:
    """``np.percentile(flat, PERCENTILES)`` of a 1-D float64 array, from one sort: the same
    values bit for bit (NumPy's default "linear" method: the same index, weight and
    interpolation arithmetic, NaN if any value is NaN) except that a zero may have the
    other sign (NumPy partitions, which orders -0.0 and 0.0 differently); NaN for an empty
    array (where NumPy raises). Why: NumPy's general function has a large fixed cost per
    call, and the summaries call it for every metric of every update."""
    n = flat.size
    ordered = np.sort(flat)
    if n == 0 or np.isnan(ordered[-1]):  # NaN sorts last
        return np.full(len(PERCENTILES), np.nan)
    virtual = (n - 1) * _QUANTILES
    below = np.floor(virtual)
    above = below + 1
    last = virtual >= n - 1
    below[last] = above[last] = -1
    below_index, above_index = below.astype(np.intp), above.astype(np.intp)
    weight = virtual - below_index
    low, high = ordered[below_index], ordered[above_index]
    step = high - low
    return np.where(weight >= 0.5, high - step * (1 - weight), low + step * weight)


def summarize(values: Mapping[str, np.ndarray | float]) -> dict[str, float]:
    """Flatten metrics: arrays -> ``name/mean``, ``name/p10`` ... ``name/p90`` (NaN for an
    empty array); scalars -> ``name``."""
    row: dict[str, float] = {}
    for name, value in values.items():
        array = np.asarray(value, dtype=np.float64)
        if array.ndim == 0:
            row[name] = float(array)
            continue
        flat = array.ravel()
        row[f"{name}/mean"] = float(flat.mean())
        for q, p in zip(PERCENTILES, percentiles(flat), strict=True):
            row[f"{name}/p{q}"] = float(p)
    return row


def merge_updates(updates: Sequence[Mapping[str, np.ndarray | float]]) -> dict[str, Any]:
    """One env step's raw metrics from those of its several updates (BOAC's
    ``updates_per_step``): each array metric is the concatenation of the updates' arrays
    (its percentiles then cover all of them), each scalar the mean over the updates that
    logged it."""
    merged: dict[str, list[np.ndarray]] = {}
    for metrics in updates:
        for name, value in metrics.items():
            merged.setdefault(name, []).append(np.asarray(value, dtype=np.float64))
    return {
        name: float(np.mean(parts))
        if parts[0].ndim == 0
        else np.concatenate([part.ravel() for part in parts])
        for name, parts in merged.items()
    }


class MetricsLogger:
    """Writes one row of summarised metrics per batch to every enabled sink.

    With ``resume_step`` (a run continued from its checkpoint at that step), the CSV rows
    and the TensorBoard events a killed run logged after it are dropped (TensorBoard's
    ``purge_step``), so that every step appears once."""

    def __init__(
        self,
        folder: str | os.PathLike[str] | None,
        tensorboard: bool = True,
        wandb: bool = False,
        run_name: str | None = None,
        config: dict[str, Any] | None = None,
        resume_step: int | None = None,
    ) -> None:
        self.folder = Path(folder) if folder is not None else None
        self._csv_file = None
        self._csv_writer: csv.DictWriter | None = None
        self._columns: list[str] | None = None
        self._known: set[str] = set()
        self._tb = None
        self._wandb_run = None
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        if resume_step is not None:
            self._drop_rows_after(resume_step)
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError as error:
                raise MissingDependencyError(
                    "TensorBoard logging needs the tensorboard package "
                    "(pip install tensorboard), or turn it off "
                    "(--no-tensorboard / tensorboard=False)"
                ) from error
            # on resume, hide the events a killed run logged after its checkpoint (the
            # steps after resume_step are logged again), so each step is there once
            purge = resume_step + 1 if resume_step else None
            self._tb = SummaryWriter(log_dir=str(self.folder / "tensorboard"), purge_step=purge)
        if wandb:
            self._wandb_run = _start_wandb(self.folder, run_name, config or {})

    def _drop_rows_after(self, step: int) -> None:
        """On resume, forget rows a crashed run logged after its last checkpoint."""
        path = self.csv_path
        if path is None or not path.exists():
            return
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
        if not rows:
            return
        kept = [rows[0]] + [row for row in rows[1:] if row and float(row[0]) <= step]
        if len(kept) == len(rows):
            return
        with atomic_text(path, newline="") as handle:
            csv.writer(handle).writerows(kept)

    @property
    def csv_path(self) -> Path | None:
        return None if self.folder is None else self.folder / "metrics.csv"

    def _open_csv(self, names: list[str]) -> None:
        """Open metrics.csv for appending rows with columns ``names``: the columns of the
        file there (a resumed run's) come first, and a column it lacks is added to it (its
        rows blank there), so that no metric is ever dropped, whether an agent starts to
        log it later (BOAC's update metrics after its warm-up) or a resumed run logs it."""
        path = self.csv_path
        rows: list[list[str]] = []
        if path.exists() and path.stat().st_size > 0:
            with open(path, newline="") as handle:
                rows = list(csv.reader(handle))
        header = rows[0] if rows else []
        columns = header + [name for name in names if name not in header]
        if rows and columns != header:
            blank = [""] * (len(columns) - len(header))
            with atomic_text(path, newline="") as handle:
                csv.writer(handle).writerows([columns] + [row + blank for row in rows[1:]])
        self._columns, self._known = columns, set(columns)
        self._csv_file = open(path, "a", newline="")  # noqa: SIM115
        self._csv_writer = csv.DictWriter(self._csv_file, fieldnames=columns, restval="")
        if not rows:
            self._csv_writer.writeheader()

    def log(self, step: int, row: Mapping[str, float]) -> None:
        """Record one batch (``step`` = env steps so far)."""
        if self.folder is None:
            return
        names = ["step", *row.keys()]
        if self._csv_writer is not None and not self._known.issuperset(names):
            self._csv_file.close()  # a new metric: its column is added to the file
            self._csv_writer = None
        if self._csv_writer is None:
            self._open_csv(names)
        self._csv_writer.writerow({"step": step, **row})
        if self._tb is not None:
            self._write_tensorboard(step, row)
        if self._wandb_run is not None:
            self._wandb_run.log(dict(row), step=step)

    def _write_tensorboard(self, step: int, row: Mapping[str, float]) -> None:
        """One TensorBoard event per batch holding all its scalars: what ``add_scalar``
        writes, a scalar a value, without building and writing an event per metric (a
        BA2C update logs over a hundred metrics; README, Speed)."""
        from tensorboard.compat.proto.summary_pb2 import Summary

        values = [Summary.Value(tag=name, simple_value=float(value)) for name, value in row.items()]
        self._tb._get_file_writer().add_summary(Summary(value=values), step)

    def flush(self) -> None:
        if self._csv_file is not None:
            self._csv_file.flush()
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        self.flush()
        if self._csv_file is not None:
            self._csv_file.close()
            self._csv_file = None
            self._csv_writer = None
        if self._tb is not None:
            self._tb.close()
            self._tb = None
        if self._wandb_run is not None:
            self._wandb_run.finish()
            self._wandb_run = None


def _start_wandb(folder: Path, run_name: str | None, config: dict[str, Any]):
    """A W&B run: online only if the user is logged in and has not asked for offline."""
    try:
        import wandb
    except ImportError as error:
        raise MissingDependencyError(
            "--wandb needs the wandb package: pip install wandb"
        ) from error
    mode = os.environ.get("WANDB_MODE")
    if mode is None:
        mode = "online" if _wandb_logged_in() else "offline"
    return wandb.init(
        project=os.environ.get("WANDB_PROJECT", "ba2c"),
        name=run_name,
        config=config,
        dir=str(folder),
        mode=mode,
    )


def _wandb_logged_in() -> bool:
    if os.environ.get("WANDB_API_KEY"):
        return True
    netrc = Path.home() / ".netrc"
    return netrc.exists() and "api.wandb.ai" in netrc.read_text(errors="ignore")

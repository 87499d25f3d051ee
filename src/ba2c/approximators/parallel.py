"""Independent trainings of one update on several threads, with the sequential results.

A BA2C update trains its actor and its critic on the same batch, and neither training
reads the other's network; BOAC trains its critics on the same block. The FG-BNN's
compiled training kernel releases the GIL (``nogil``), so on a machine with two real
cores two such trainings run side by side in about the time of one. Each network owns
its random stream and its buffers, so the results are bit-identical to training them one
after the other, whatever the number of threads: the option does not change a run's
result (and is left out of a run's key, ``ConfigFields.KEY_NEUTRAL_FIELDS``).

How many threads (:func:`resolve_threads`): a config's ``threads`` if it is set, else
the process default if one was set (:func:`set_default_threads`; a grid whose worker
processes already use every core sets 1 in each worker), else the number of distinct
physical cores among the CPUs this process may run on (:func:`physical_cores`): two
hyperthreads of one core count once, since two trainings on them run hardly faster
than one after the other.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import numpy as np

from .base import Approximator

T = TypeVar("T")


class TrainingJob(NamedTuple):
    """One approximator's training on one batch: ``approximator.train(X, target_mean,
    target_std)``."""

    approximator: Approximator
    X: np.ndarray
    target_mean: np.ndarray
    target_std: np.ndarray

    def run(self) -> None:
        self.approximator.train(self.X, self.target_mean, self.target_std)


#: Where Linux describes each CPU's core (``cpuN/topology/{physical_package_id,core_id}``).
SYSFS_CPU = Path("/sys/devices/system/cpu")

_default_threads: int | None = None


def physical_cores(cpus: Iterable[int] | None = None, sysfs: Path = SYSFS_CPU) -> int:
    """The number of distinct physical cores (package, core id) among ``cpus`` (default:
    the CPUs this process may run on, ``os.sched_getaffinity(0)``), read from Linux's
    CPU topology in ``sysfs``. 1 where the topology cannot be read (another OS, a
    restricted container): without knowing that the cores are real, one thread is the
    safe choice."""
    if cpus is None:
        if not hasattr(os, "sched_getaffinity"):
            return 1
        cpus = os.sched_getaffinity(0)
    cores = set()
    for cpu in cpus:
        topology = Path(sysfs) / f"cpu{cpu}" / "topology"
        try:
            package = (topology / "physical_package_id").read_text().strip()
            core = (topology / "core_id").read_text().strip()
        except OSError:
            return 1
        cores.add((package, core))
    return max(1, len(cores))


def set_default_threads(threads: int | None) -> None:
    """Set (an int >= 1) or clear (``None``) this process's default for configs whose
    ``threads`` is ``None``: e.g. 1 in each worker of a grid that runs one run per core."""
    global _default_threads
    if threads is not None and not (is_thread_count(threads)):
        raise ValueError(f"threads={threads!r}: must be None or an int >= 1")
    _default_threads = threads


def is_thread_count(value: Any) -> bool:
    """An int >= 1 (not a bool): a valid ``threads`` setting other than ``None``."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 1


def resolve_threads(threads: int | None) -> int:
    """The threads to use for a config's ``threads`` (module docstring): the value if it
    is an int >= 1, else the process default, else :func:`physical_cores`."""
    if threads is not None:
        if not is_thread_count(threads):
            raise ValueError(f"threads={threads!r}: must be None (decided here) or an int >= 1")
        return int(threads)
    if _default_threads is not None:
        return _default_threads
    return physical_cores()


class TrainingThreads:
    """Runs an update's independent trainings, on up to ``threads`` threads (``None``:
    :func:`resolve_threads`), with the results of running them in order.

    The threads are started at first use and kept for the object's lifetime (an agent
    holds one); the calling thread runs the first job itself. A pickled or copied object
    starts its own threads again.
    """

    def __init__(self, threads: int | None = None) -> None:
        self.threads = resolve_threads(threads)
        self._pool: ThreadPoolExecutor | None = None
        self._lock = threading.Lock()

    def __getstate__(self) -> dict[str, Any]:
        return {"threads": self.threads}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["threads"])  # type: ignore[misc]

    def run(self, jobs: Sequence[Callable[[], T]], parallel: bool = True) -> list[T]:
        """Call every job and return their results in order. The jobs must be
        independent (no job reads or writes what another writes) and release the GIL for
        most of their time to gain anything. With one thread, one job or ``parallel``
        False, they run one after the other here. Either way every job runs, and then the
        first error in job order, if any, is raised: the state left behind is the same
        with and without threads."""
        if self.threads <= 1 or len(jobs) <= 1 or not parallel:
            return _gather([_call(job) for job in jobs])
        with self._lock:  # one update at a time uses the pool
            futures: list[Future] = [self._get_pool().submit(_call, job) for job in jobs[1:]]
            first = _call(jobs[0])
            return _gather([first, *(future.result() for future in futures)])

    def start(self, job: Callable[[], T]) -> Callable[[], T]:
        """Start ``job`` on a pool thread (with one thread: call it here, now) and return
        a function that waits for its result and returns it (or raises its error). The
        caller must wait before it touches anything the job reads or writes, and before
        its next :meth:`run`."""
        if self.threads <= 1:
            outcome = _call(job)
            return lambda: _gather([outcome])[0]
        with self._lock:
            future = self._get_pool().submit(_call, job)
        return lambda: _gather([future.result()])[0]

    def side_by_side(self, approximators: Iterable[Approximator]) -> bool:
        """Whether :meth:`train` runs these approximators' trainings on several threads:
        more than one thread, and every approximator says its training may run beside
        another's (``parallel_training``: the FG-BNN, whose training and prediction draw
        no random numbers; the torch-based ones share torch's global random stream and
        run in order)."""
        return self.threads > 1 and all(
            getattr(approximator, "parallel_training", False) for approximator in approximators
        )

    def train(self, jobs: Sequence[TrainingJob]) -> None:
        """Run each job's training, side by side if :meth:`side_by_side` says so, else in
        order."""
        self.run(
            [job.run for job in jobs],
            parallel=self.side_by_side(job.approximator for job in jobs),
        )

    def _get_pool(self) -> ThreadPoolExecutor:
        """The pool of ``threads - 1`` threads, started at first use (hold the lock)."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(
                max_workers=self.threads - 1, thread_name_prefix="ba2c-train"
            )
        return self._pool

    def close(self) -> None:
        """Stop the threads (they are started again if needed)."""
        with self._lock:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None


def _call(job: Callable[[], T]) -> tuple[bool, Any]:
    try:
        return True, job()
    except Exception as error:  # re-raised by _gather, in job order
        return False, error


def _gather(outcomes: Sequence[tuple[bool, Any]]) -> list[Any]:
    for ok, value in outcomes:
        if not ok:
            raise value
    return [value for _, value in outcomes]

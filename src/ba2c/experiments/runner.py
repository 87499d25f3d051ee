"""Run an experiment grid: locally on K worker processes or as Ray tasks on a cluster.

Every run of a grid (variant x environment x seed) is keyed by a hash of its complete
configuration (algorithm, environment, steps, seed and every config field of an agent
of ba2c, BA2C or BOAC, or the baseline's settings), so a finished run is never run twice —
not even when another experiment asks for the same configuration. Results live in
``RESULTS/runs/<key>/``, run folders of :mod:`ba2c.run_folder`: ``curve.csv``,
``episodes.csv``, ``metrics.csv`` (an agent's per-update metrics) and ``run.json`` (the
record, written last; its presence marks the run finished, and it is written only with a
complete curve: one value per step).
A BA2C or BOAC run checkpoints into its folder every ``checkpoint_every`` updates of its
algorithm (:data:`ba2c.algorithms.AGENTS`), so a grid killed mid-way continues
each unfinished run from its checkpoint, not from zero. Baselines (PPO, SAC) have no
checkpoints and restart an unfinished run. A run that fails is logged (its traceback in
``error.txt`` in its folder) and the grid goes on with the others; Ctrl-C stops the grid
(:class:`GridInterruptedError`) with every finished run stored.

With a data folder (``data``, ``--data``; the committed one is ``docs/results/data``), each
run's compact record (``<key>.json.gz``, see :mod:`ba2c.run_folder`) is written there as
soon as the run is stored, and a run whose record is there counts as finished: the grid
skips it even when the results folder does not hold it (a fresh clone), and the report
reads it (:func:`load_run`) without any run folder. A run finished in the results folder
but not yet in the data folder is exported when the grid meets it;
:func:`export_results` exports every finished run of a results folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import run_folder as rf
from ..algorithms import AGENTS
from ..approximators.parallel import set_default_threads
from ..baselines import run_baseline
from ..baselines.common import unavailable_reason
from ..errors import MissingDependencyError, MissingFileError, UnreachableError, UsageError
from ..files import write_atomically
from ..runs import RunSpec
from .specs import ExperimentSpec

#: After Ctrl-C, how long the pool's workers get to finish their update and checkpoint.
STOP_GRACE_SECONDS = 30.0
#: How long to wait for a Ray cluster's address to accept a connection.
RAY_CONNECT_TIMEOUT = 5.0


class GridInterruptedError(Exception):
    """Ctrl-C stopped the grid; every run finished until then is stored. ``counts`` as
    returned by :func:`run_grid`."""

    def __init__(self, counts: dict[str, int]) -> None:
        super().__init__(f"grid interrupted after {counts['ran']} runs")
        self.counts = counts


class RunStoppedError(Exception):
    """A run stopped on request before its last step (its checkpoint is kept)."""


class IncompleteRunError(ValueError):
    """A run's result does not have one curve value per step; it is not finished."""


# Set when the grid is asked to stop: in this process (in-process runs) or, shared, in
# the pool's worker processes (see _init_worker). An agent's run checks it after every update.
_STOP: Any = threading.Event()


def expand(
    spec: ExperimentSpec, seeds: int | None = None, steps: int | None = None
) -> list[RunSpec]:
    """Every run of ``spec`` (``seeds``/``steps`` override the spec's; both must be >= 1)."""
    for name, value in (("seeds", seeds), ("steps", steps)):
        if value is not None and (not isinstance(value, int) or value < 1):
            raise UsageError(f"{name}={value!r}: must be an integer >= 1")
    steps = spec.steps if steps is None else steps
    seeds = spec.seeds if seeds is None else seeds
    return [
        RunSpec(variant.label, variant.algorithm, env, seed, steps, dict(variant.overrides))
        for env in spec.envs
        for variant in spec.variants
        for seed in range(seeds)
    ]


def run_folder(results: Path, run: RunSpec) -> Path:
    return results / "runs" / run.key


def is_finished(results: Path | None, run: RunSpec, data: Path | None = None) -> bool:
    """Whether ``run`` is finished: its run folder in ``results`` has its ``run.json``, or
    the data folder ``data`` has its compact record (either may be None)."""
    return rf.has_data(data, run.key) or (
        results is not None and rf.has_record(run_folder(results, run))
    )


def load_run(results: Path | None, run: RunSpec, data: Path | None = None) -> rf.RunData:
    """A finished run as the report reads it: its compact record in ``data`` if there is
    one, else its run folder in ``results`` (read as the same record)."""
    if rf.has_data(data, run.key):
        return rf.RunData.read(rf.data_path(data, run.key))
    if results is None:
        raise MissingFileError(f"{_describe(run)}: no record {run.key}{rf.DATA_SUFFIX} in {data}")
    return rf.RunData.from_folder(run_folder(results, run))


def measured_run_times(
    results: Path | None, data: Path | None
) -> list[tuple[dict[str, Any], float]]:
    """``(run, seconds)`` of every finished run with a recorded wall time: the compact
    records in ``data`` and the run folders of ``results`` (each run once, its record in
    ``data`` first; either folder may be None or absent). ``run`` is the record's
    description (algorithm, env, steps, overrides)."""
    found: dict[str, tuple[dict[str, Any], Any]] = {}
    if data is not None and Path(data).is_dir():
        for path in sorted(Path(data).glob(f"*{rf.DATA_SUFFIX}")):
            record = rf.read_data(path)
            found[record["key"]] = (record.get("run") or {}, record.get("seconds"))
    if results is not None and (Path(results) / "runs").is_dir():
        for path in sorted((Path(results) / "runs").glob(f"*/{rf.RECORD}")):
            if path.parent.name not in found:
                record = rf.read_record(path.parent)
                found[path.parent.name] = (record.get("run") or {}, record.get("seconds"))
    return [(run, float(seconds)) for run, seconds in found.values() if seconds is not None]


#: The overrides that decide most of an agent run's cost: its function approximators
#: (training them is most of a BA2C run; an FG-BNN update costs several times an Adam one).
COST_OVERRIDES = ("actor", "critic")


def _likeness(algorithm: str, env: str, overrides: dict[str, Any]) -> tuple[tuple, ...]:
    """Keys of the groups of runs whose speed predicts a run's, most alike first: the same
    configuration, the same approximators (:data:`COST_OVERRIDES`), the same algorithm, on
    the same environment; then the same algorithm anywhere."""
    config = json.dumps(overrides, sort_keys=True, default=str)
    approximators = tuple(str(overrides.get(name, "")) for name in COST_OVERRIDES)
    return (
        (algorithm, env, config),
        (algorithm, env, approximators),
        (algorithm, env),
        (algorithm,),
    )


def estimate_seconds(
    pending: Iterable[RunSpec], measured: Iterable[tuple[dict[str, Any], float]]
) -> list[float | None]:
    """Expected wall time of each pending run: its env steps times the median recorded
    seconds per env step of the finished runs most like it (``measured``, from
    :func:`measured_run_times`): the same configuration (algorithm and overrides) on the
    same environment, else the same actor and critic kinds on it (a learning-rate grid of
    PyTorch networks runs at their speed, not the FG-BNN's), else the same algorithm on
    that environment, else the same algorithm on any; None when no run of its algorithm
    has finished. The recorded times are those of the machine and the load the finished
    runs had."""
    groups: dict[tuple, list[float]] = {}
    for run, seconds in measured:
        if not run.get("steps") or "algorithm" not in run or "env" not in run:
            continue
        for key in _likeness(run["algorithm"], run["env"], run.get("overrides") or {}):
            groups.setdefault(key, []).append(seconds / run["steps"])
    rates = {key: float(np.median(values)) for key, values in groups.items()}
    estimates: list[float | None] = []
    for run in pending:
        keys = _likeness(run.algorithm, run.env, run.overrides)
        rate = next((rates[key] for key in keys if key in rates), None)
        estimates.append(None if rate is None else rate * run.steps)
    return estimates


def export_results(results: Path, data: Path, log: Callable[[str], None] = print) -> dict[str, int]:
    """Write the compact record of every finished run folder of ``results`` into ``data``
    (those already there are kept); counts of ``exported`` and ``present``."""
    counts = {"exported": 0, "present": 0}
    folders = sorted(path.parent for path in (results / "runs").glob(f"*/{rf.RECORD}"))
    for folder in folders:
        written = rf.export_run(folder, data)
        counts["exported" if written else "present"] += 1
        if written:
            log(f"exported {folder.name} ({written.stat().st_size / 1000:.1f} KB)")
    return counts


@dataclass(frozen=True)
class GridJob:
    """One job of a grid, as a worker process or a Ray task receives it (picklable)."""

    run: RunSpec
    folder: Path
    """The run's folder in the grid's results (:func:`run_folder`)."""
    progress_every: float | None = None
    """Seconds between the run's progress lines (None: none)."""


def _describe(run: RunSpec) -> str:
    return f"{run.label} | {run.env} | seed {run.seed}"


def _progress_callback(spec: RunSpec, every: float | None) -> Callable:
    """Stops the run when the grid is asked to stop; prints a line with the steps and the
    curve value at most every ``every`` seconds (None: never)."""
    name = _describe(spec)
    last = time.monotonic()

    def callback(model, info: dict[str, Any]) -> bool:
        nonlocal last
        if _STOP.is_set():
            return False
        now = time.monotonic()
        if every is not None and now - last >= every:
            last = now
            done = min(info["timesteps"], spec.steps)
            print(
                f"  {name}: {done:,}/{spec.steps:,} steps ({100 * done / spec.steps:.0f}%),"
                f" curve {info['curve']:.3f}, {info['elapsed']:.0f} s",
                flush=True,
            )
        return True

    return callback


def execute_run(job: GridJob) -> dict[str, Any]:
    """Run one grid job (in a worker process or a Ray task) and return its results.

    An agent's run (BA2C, BOAC) resumes from the ``checkpoint.zip`` of the job's folder if
    a killed attempt left one, prints a progress line at most every ``progress_every``
    seconds, and stops (keeping its checkpoint, raising :class:`RunStoppedError`) when the
    grid is asked to stop.
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    spec, path = job.run, Path(job.folder)
    path.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    seconds: float | None = None
    if spec.algorithm in AGENTS:
        agent = AGENTS[spec.algorithm]
        if _STOP.is_set():
            raise RunStoppedError(f"{_describe(spec)}: not started, the grid is stopping")
        checkpoint = rf.RunCheckpoint(path)
        if checkpoint.path.exists():
            model = agent.model_class.load(checkpoint.path, log_dir=path, tensorboard=False)
        else:
            config = agent.config_class().replace(**spec.overrides, seed=spec.seed)
            model = agent.model_class(spec.env, config=config, log_dir=path, tensorboard=False)
        resumed_at = model.num_timesteps
        checkpoint.begin(resumed_at)
        checkpoint.started = started
        try:
            model.learn(
                max(0, spec.steps - model.num_timesteps),
                checkpoint_path=checkpoint,
                checkpoint_every=agent.checkpoint_every,
                callback=_progress_callback(spec, job.progress_every),
            )
        finally:
            model.close()
        if model.num_timesteps < spec.steps:
            raise RunStoppedError(
                f"{_describe(spec)}: stopped at step {model.num_timesteps:,} of "
                f"{spec.steps:,}; its checkpoint is in {checkpoint.path}"
            )
        curve, episodes = model.curve[: spec.steps], model.episodes
        segments = checkpoint.current(model.num_timesteps)
        seconds = rf.total_seconds(segments)
        extra = {"resumed_at": resumed_at, "segments": segments}
    else:
        result = run_baseline(spec.algorithm, spec.env, spec.steps, spec.seed, **spec.overrides)
        curve, episodes, extra = result.curve, result.episodes, result.settings
    return {
        "run": asdict(spec),
        "key": spec.key,
        "curve": np.asarray(curve).tolist(),
        "episodes": [(int(step), float(ret), int(length)) for step, ret, length in episodes],
        "seconds": time.perf_counter() - started if seconds is None else seconds,
        "extra": extra,
        "provenance": rf.provenance(),
    }


def store_result(results: Path, payload: dict[str, Any]) -> None:
    """Write a run's result files on the driver; ``run.json`` last (marks it finished).
    Refuses (:class:`IncompleteRunError`) a curve without exactly one value per step."""
    folder = results / "runs" / payload["key"]
    curve = payload["curve"]
    run = RunSpec(**payload["run"])
    steps = run.steps
    if len(curve) != steps or not np.all(np.isfinite(curve)):
        raise IncompleteRunError(
            f"{_describe(run)}: the curve has {len(curve)} finite values of the "
            f"{steps} steps of the run; not stored as finished"
        )
    folder.mkdir(parents=True, exist_ok=True)
    rf.write_curve(folder, curve)
    rf.write_episodes(folder, payload["episodes"])
    rf.write_record(
        folder,
        {
            "run": payload["run"],
            "key": payload["key"],
            "config": run.full_config(),
            "provenance": payload.get("provenance"),
            "seconds": payload["seconds"],
            "done": steps,
            "extra": payload["extra"],
        },
    )
    (folder / rf.CHECKPOINT).unlink(missing_ok=True)
    (folder / rf.SEGMENTS).unlink(missing_ok=True)


def load_curve(results: Path, run: RunSpec) -> np.ndarray:
    """The stored curve of a finished run."""
    return rf.read_curve(run_folder(results, run))


def run_grid(
    runs: list[RunSpec],
    results: Path,
    workers: int = 1,
    ray_address: str | None = None,
    log: Callable[[str], None] = print,
    progress_every: float | None = None,
    data: Path | None = None,
) -> dict[str, int]:
    """Run every unfinished run; returns counts of ``skipped`` (finished before), ``ran``
    (finished and stored now), ``failed`` (raised, or gave no complete curve; logged,
    with the traceback in the run's ``error.txt``; the other runs go on) and ``busy``
    (another process holds the run's lock, :class:`~ba2c.run_folder.RunLock`: it is
    running the run, so this grid leaves it alone; each run's lock is taken before it
    starts and released once it is stored). Locally with
    ``workers`` processes (1 = in this process), or with ``ray_address`` ('auto', 'local',
    'host:port' or 'ray://host:port') as Ray tasks whose results are gathered and written
    here on the driver. ``progress_every`` seconds: at most that often a progress line of
    each running agent's run (and, with several workers or Ray, of the grid). ``data``: a
    data folder that receives each run's compact record as it is stored (and the records
    of runs finished before in ``results``); a run with a record there is finished.

    Ctrl-C (SIGINT) stops the grid: agents' runs (BA2C, BOAC) finish their current update
    and keep their checkpoint (a second Ctrl-C stops at once), a pool's workers are shut
    down, Ray tasks are cancelled; then :class:`GridInterruptedError` is raised.
    """
    if workers < 1:
        raise UsageError(f"workers={workers!r}: must be >= 1")
    results.mkdir(parents=True, exist_ok=True)
    reasons = {
        run.algorithm: None if run.algorithm in AGENTS else unavailable_reason(run.algorithm)
        for run in runs
    }
    for algorithm, reason in reasons.items():
        if reason:
            count = sum(run.algorithm == algorithm for run in runs)
            log(f"skipping {count} {algorithm} runs: {reason}")
    runs = [run for run in runs if not reasons[run.algorithm]]
    if data is not None:
        data.mkdir(parents=True, exist_ok=True)
        # finished here before, not yet in the data folder
        late = {
            run.key: run
            for run in runs
            if not rf.has_data(data, run.key) and is_finished(results, run)
        }
        for run in late.values():
            rf.export_run(run_folder(results, run), data)
        if late:
            log(f"{len(late)} runs finished before: records written to {data}")
    todo = [run for run in runs if not is_finished(results, run, data)]
    skipped = len(runs) - len(todo)
    if skipped:
        log(f"{skipped} of {len(runs)} runs already finished: skipped")
    unique = {run.key: run for run in todo}
    counts = {"skipped": skipped, "ran": 0, "failed": 0, "busy": 0}
    if not unique:
        return counts
    log(f"{len(unique)} runs to do")
    done = 0
    locks: dict[str, rf.RunLock] = {}

    def count(outcome: str) -> str:
        """Count a run's outcome; ``[done/total]`` for its line."""
        nonlocal done
        counts[outcome] += 1
        done += 1
        return f"[{done}/{len(unique)}]"

    def claim(job: GridJob) -> bool:
        """Take the run's lock before it starts: False (and the run left alone) when
        another process holds it, or finished the run meanwhile."""
        spec = job.run
        lock = rf.RunLock(job.folder)
        if not lock.try_acquire():
            log(
                f"{count('busy')} {_describe(spec)}: not run here: "
                f"{lock.holder()} is running it (it holds {lock.path})"
            )
            return False
        try:
            finished_meanwhile = is_finished(results, spec, data)
        except BaseException:
            lock.release()
            raise
        if finished_meanwhile:
            lock.release()
            log(f"{count('skipped')} {_describe(spec)}: finished by another process")
            return False
        locks[spec.key] = lock
        return True

    def release(run: RunSpec) -> None:
        lock = locks.pop(run.key, None)
        if lock is not None:
            lock.release()

    def finished(payload: dict[str, Any]) -> None:
        """Store a result (or count it failed if its curve is incomplete)."""
        run = RunSpec(**payload["run"])
        try:
            store_result(results, payload)
        except IncompleteRunError as error:
            failed(run, error)
            return
        try:
            if data is not None:
                rf.export_run(results / "runs" / payload["key"], data, overwrite=True)
        finally:
            release(run)
        curve = payload["curve"]
        log(
            f"{count('ran')} {_describe(run)}: final curve "
            f"{curve[-1]:.3f} in {payload['seconds']:.0f} s"
        )

    def failed(run: RunSpec, error: BaseException) -> None:
        position = count("failed")
        folder = run_folder(results, run)
        where = ""
        try:
            folder.mkdir(parents=True, exist_ok=True)
            write_atomically(folder / rf.ERROR, "".join(traceback.format_exception(error)))
            where = f" (traceback in {folder / rf.ERROR})"
        except OSError:
            pass
        finally:
            release(run)
        log(f"{position} {_describe(run)}: FAILED: {type(error).__name__}: {error}{where}")

    jobs = [GridJob(run, run_folder(results, run), progress_every) for run in unique.values()]
    _STOP.clear()
    try:
        if ray_address is not None:
            _run_on_ray(jobs, ray_address, claim, finished, failed, log, progress_every)
        elif workers <= 1:
            _run_here(jobs, claim, finished, failed, log)
        else:
            _run_on_pool(jobs, workers, claim, finished, failed, log, progress_every)
    except KeyboardInterrupt:
        raise GridInterruptedError(counts) from None
    finally:
        _STOP.clear()
        for lock in locks.values():  # runs stopped or cancelled
            lock.release()
    return counts


def _run_here(
    jobs: list[GridJob],
    claim: Callable[[GridJob], bool],
    finished: Callable,
    failed: Callable,
    log: Callable[[str], None],
) -> None:
    """The runs one after the other in this process. The first SIGINT lets a running agent's
    run (BA2C, BOAC) finish its update and checkpoint; a second one (or one during a
    baseline run, which cannot checkpoint) interrupts at once."""
    current = ""  # the algorithm of the running run

    def handle(signum, frame) -> None:
        if _STOP.is_set() or current not in AGENTS:
            raise KeyboardInterrupt
        _STOP.set()
        log(
            "Ctrl-C: the running run finishes its current update and saves its checkpoint "
            "(Ctrl-C again to stop at once)"
        )

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, handle) if in_main else None
    try:
        for job in jobs:
            if not claim(job):
                continue
            current = job.run.algorithm
            try:
                payload = execute_run(job)
            except RunStoppedError:
                raise KeyboardInterrupt from None
            except Exception as error:  # one run's failure; the others go on
                failed(job.run, error)
                continue
            finished(payload)
            if _STOP.is_set():
                raise KeyboardInterrupt
    finally:
        if in_main:
            signal.signal(signal.SIGINT, previous)


def _init_worker(stop_event) -> None:
    """In each pool worker: the driver decides when to stop (shared ``stop_event``), so the
    terminal's Ctrl-C, which reaches the whole process group, is ignored here. The
    workers share the cores: each run trains on one thread unless its config says else."""
    global _STOP
    _STOP = stop_event
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_default_threads(1)


def _execute_on_one_thread(job: GridJob) -> dict[str, Any]:
    """:func:`execute_run` in a Ray worker, which has one of the cluster's CPUs."""
    set_default_threads(1)
    return execute_run(job)


def _run_on_pool(
    jobs: list[GridJob],
    workers: int,
    claim: Callable[[GridJob], bool],
    finished: Callable,
    failed: Callable,
    log: Callable[[str], None],
    progress_every: float | None,
) -> None:
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(stop,)
    )
    # runs are claimed (their locks taken) only shortly before a worker is free for them
    queue = iter(jobs)
    futures: dict[Future, GridJob] = {}
    pending: set[Future] = set()

    def submit() -> None:
        while len(pending) < 2 * workers:
            job = next(queue, None)
            if job is None:
                return
            if claim(job):
                future = pool.submit(execute_run, job)
                futures[future] = job
                pending.add(future)

    started = time.monotonic()
    # Ctrl-C raises KeyboardInterrupt here even where SIGINT was ignored at start (a
    # background job of a shell without job control)
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.default_int_handler) if in_main else None

    def collect(done: Iterable[Future]) -> None:
        for future in done:
            error = future.exception()
            if error is None:
                finished(future.result())
            elif not isinstance(error, RunStoppedError):
                failed(futures[future].run, error)

    try:
        submit()
        while pending:
            done, pending = wait(pending, timeout=progress_every, return_when=FIRST_COMPLETED)
            collect(done)
            submit()
            if not done and progress_every is not None:
                log(
                    f"{len(futures) - len(pending)}/{len(jobs)} runs done, "
                    f"{min(workers, len(pending))} running, "
                    f"{(time.monotonic() - started) / 60:.0f} min"
                )
    except KeyboardInterrupt:
        stop.set()
        for future in pending:
            future.cancel()
        running = [future for future in pending if not future.cancelled()]
        log(
            f"Ctrl-C: stopping; {len(running)} running runs finish their current update and "
            f"save a checkpoint (up to {STOP_GRACE_SECONDS:.0f} s; Ctrl-C again to stop them "
            "at once)"
        )
        try:
            done, _ = wait(running, timeout=STOP_GRACE_SECONDS)
            collect(done)
        except KeyboardInterrupt:
            pass
        raise
    finally:
        # a worker still busy (a baseline, or after a second Ctrl-C) is ended here
        for child in set(multiprocessing.active_children()) - before:
            if stop.is_set():
                child.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        if in_main:
            signal.signal(signal.SIGINT, previous)


def _check_ray_address(address: str) -> None:
    """Fail fast (ConnectionError) when nothing listens at a Ray address: ``ray.init``
    would otherwise retry for minutes."""
    import ray

    target = address
    if address == "auto":
        # where ray.init(address="auto") would connect; it raises ConnectionError itself
        # when there is no cluster at all
        try:
            from ray._private.services import canonicalize_bootstrap_address_or_die
        except ImportError:
            return
        try:
            target = canonicalize_bootstrap_address_or_die("auto")
        except ConnectionError as error:
            raise UnreachableError(
                "--ray-address auto: no running Ray cluster found on this machine (nor in "
                "RAY_ADDRESS); start one with 'ray start --head', give the address of a "
                "cluster, or use --ray-address local for a Ray instance on this machine"
            ) from error
    host, _, port = target.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise UsageError(
            f"--ray-address {address}: expected 'auto', 'local', 'host:port' or 'ray://host:port'"
        )
    try:
        with socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT):
            pass
    except OSError as error:
        reason = error.strerror or str(error) or type(error).__name__
        raise UnreachableError(
            f"--ray-address {address}: no Ray cluster answers at {host}:{port} ({reason}); "
            "start one with 'ray start --head', or use --ray-address local for a Ray "
            f"instance on this machine (ray {ray.__version__})"
        ) from error


def _run_on_ray(
    jobs: list[GridJob],
    address: str,
    claim: Callable[[GridJob], bool],
    finished: Callable,
    failed: Callable,
    log: Callable[[str], None],
    progress_every: float | None,
) -> None:
    try:
        import ray
    except ImportError as error:
        raise MissingDependencyError("--ray-address needs Ray: pip install 'ray>=2.40'") from error
    started_here = not ray.is_initialized()
    if started_here:
        try:
            if address == "local":
                ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
            else:
                _check_ray_address(address)
                ray.init(address=address, log_to_driver=False)
        except ConnectionError as error:
            if str(error).startswith("--ray-address"):
                raise
            message = " ".join(str(error).split())
            raise UnreachableError(f"--ray-address {address}: {message}") from error
    remote = ray.remote(num_cpus=1)(_execute_on_one_thread)
    # runs are claimed (their locks taken) only shortly before the cluster has room
    room = 2 * max(1, int(ray.cluster_resources().get("CPU", 1)))
    queue = iter(jobs)
    refs: dict[Any, GridJob] = {}
    pending: list[Any] = []

    def submit() -> None:
        while len(pending) < room:
            job = next(queue, None)
            if job is None:
                return
            if claim(job):
                ref = remote.remote(job)
                refs[ref] = job
                pending.append(ref)

    started = time.monotonic()
    try:
        submit()
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=progress_every)
            submit()
            if not done:
                if progress_every is not None:
                    log(
                        f"{len(refs) - len(pending)}/{len(jobs)} runs done, {len(pending)} "
                        f"running or queued on Ray, {(time.monotonic() - started) / 60:.0f} "
                        "min"
                    )
                continue
            try:
                payload = ray.get(done[0])
            except ray.exceptions.RayError as error:
                failed(refs[done[0]].run, error)
                continue
            finished(payload)
    except KeyboardInterrupt:
        log(
            f"Ctrl-C: cancelling {len(pending)} Ray tasks (BA2C and BOAC runs keep their last "
            "checkpoint)"
        )
        for ref in pending:
            with contextlib.suppress(ray.exceptions.RayError, ValueError):
                ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()

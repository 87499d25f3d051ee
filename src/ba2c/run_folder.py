"""One run folder: the files a run is stored as, written and read in this module only.

``ba2c train`` (``runs/<name>/``) and the experiment grid (``results/runs/<key>/``) write
the same files through these functions, and ``ba2c experiment add``, ``ba2c report``,
``ba2c eval`` and ``ba2c render`` read them through them:

- ``curve.csv``: ``env_step,curve``, one row per env step, at full precision (the shortest
  text that reads back as the same float64: statistics and exact comparisons of runs need
  every bit);
- ``episodes.csv``: ``env_step,return,length``, one row per finished episode (env_step:
  the env step at which it ended, counted over all environments);
- ``metrics.csv``: the per-update metrics (written by the agent while it learns);
- ``run.json``: the run's record (:func:`write_record`), written last: what ran (``run``:
  algorithm, env, seed, steps, overrides, label), its grid ``key``, the complete ``config``
  that determines the result, ``provenance`` (package version, git commit, Python and
  library versions, host), the wall time ``seconds``, the env steps ``done`` and ``extra``
  (e.g. the step a run resumed at). In a grid's results folder only complete runs have one
  (its presence marks the run finished);
- ``config.json`` (``ba2c train``): env, algorithm (``ba2c`` or ``boac``; none in runs of
  older versions, which are BA2C runs), total_steps and every field of that algorithm's
  configuration; what ``--resume`` continues with;
- ``model.zip`` (``ba2c train``), ``checkpoint.zip`` (while a run is unfinished),
  ``curve.png`` (``ba2c train``), ``error.txt`` (a grid run's traceback when it failed);
- ``segments.json`` (while a run is unfinished): the wall time of each process that trained
  it, up to its last checkpoint (:class:`RunCheckpoint`), so that a resumed run's record
  holds its total time and its segments.

Beside a run folder: its lock ``.<name>.lock`` (:class:`RunLock`, held by the one process
that writes the run) and, while ``ba2c train --overwrite`` builds a run in place of an old
one, the new run's folder ``.<name>.new`` (:class:`Replacement`, swapped in atomically at
its first checkpoint). A file of a run folder that cannot be read is a
:class:`~ba2c.errors.DamagedRunError` naming it and the fix.

Everything here is written atomically (:mod:`ba2c.files`). Results of older versions still
read: a grid's ``episodes.csv`` with only a ``return`` column gives NaN steps and lengths.

The compact record of a finished run (for committing runs, ``docs/results/data/``): one
gzip'd JSON file per run, ``<key>.json.gz`` (:func:`export_record`, :func:`write_data`,
:func:`read_data`; :class:`RunData` is what the report reads, from a record or from a run
folder alike). Its members (format :data:`DATA_FORMAT`):

- ``format``, ``key``, ``run``, ``config``, ``provenance``, ``seconds`` (wall time),
  ``done``, ``extra``: as in ``run.json``;
- ``curve``: ``{"every": 256, "steps": N, "scale": 1e6, "delta": [...]}``, the curve's
  values at env steps 256, 512, ... and at the last step N when N is not a multiple of 256
  (:func:`downsample`), as integers of ``1 / scale`` (1e-6: the learning curve is an
  average reward, so that is far below any difference a figure or a level shows), each
  the difference from the previous one (the curve moves slowly: small numbers, which gzip
  packs tightly); steps to a level are exact to 256 steps;
- ``initial``: ``{"steps": 2000, "mean_reward": r}``, the mean reward of the first
  :data:`INITIAL_STEPS` env steps (the untrained policy's level), recovered exactly from the
  full curve (it cannot be recovered from the downsampled one);
- ``episodes``: ``{"env_step_diff": [...], "return": [...], "length": [...]}``, the
  columns of ``episodes.csv``: each episode's env step as the difference from the previous
  episode's (the first from 0; small repeating numbers, which gzip packs tightly), returns
  rounded to 0.01, unknown steps and lengths (older results) null;
- ``metrics``: per column of :data:`DATA_METRICS` (the critic's MSE to its TD targets, Fig.
  10 and the ``critic_mse_lower`` claim) ``{"every": 2048, "mean": [...], "count":
  [...]}``: the mean (float32) and the number of the updates that ended in each 2,048 env
  steps ``(i * 2048, (i + 1) * 2048]``; the mean over all updates is exact from them.

The size of a record is dominated by the curve (1,000 values per 256k steps) and
by the episode returns (environments with short episodes have many);
:data:`DATA_BYTES_PER_256K` is the bound the tests hold a 256k-step Pendulum record to.
The file is gzip'd with a zero timestamp, so the same run gives the same bytes. A run folder
is read through the same record (:meth:`RunData.from_folder` builds it in memory), so a
record and its run folder give the same numbers everywhere.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import errno
import functools
import gzip
import json
import math
import os
import platform
import shutil
import socket
import subprocess
import sys
import time
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX (Windows): runs are not locked
    fcntl = None

from . import __version__
from .agent.curve import base_case, rewards_from_curve
from .agent.loop import CheckpointTarget
from .agent.persistence import MODEL_FILE
from .errors import DamagedRunError, RunBusyError, UsageError
from .files import atomic_text, fsync_folder, write_atomically

CONFIG, RECORD, CURVE, EPISODES, METRICS = (
    "config.json",
    "run.json",
    "curve.csv",
    "episodes.csv",
    "metrics.csv",
)
MODEL, CHECKPOINT, CURVE_PLOT, ERROR = MODEL_FILE, "checkpoint.zip", "curve.png", "error.txt"
#: The entries of a ``ba2c train`` run's config.json beside the config fields (runs of
#: older versions have no ``algorithm``: they are BA2C runs).
CONFIG_KEYS = ("env", "algorithm", "total_steps")
CURVE_HEADER = ("env_step", "curve")
EPISODES_HEADER = ("env_step", "return", "length")
#: Version of the layout of ``run.json``; records without one are version 0 (older grids).
RECORD_FORMAT = 1
#: Libraries whose versions go into a run's provenance (those that shape its numbers).
PROVENANCE_LIBRARIES = (
    "numpy",
    "numba",
    "torch",
    "gymnasium",
    "ivon-opt",
    "mujoco",
    "box2d",
    "stable-baselines3",
    "ray",
    "dopamine-rl",
    "jax",
)


# ---------------------------------------------------------------------------- folders
def require_writable(folder: Path, flag: str, given: object = None) -> None:
    """Create ``folder`` (and its parents) and check that a file can be written in it, so
    that a read-only or uncreatable folder is a one-line error before any work is done.
    ``flag``: the option that named the folder (the error says to change it); ``given``:
    its value as the user wrote it (default: ``folder``)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".ba2c-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        reason = error.strerror or str(error)
        blocker = next(
            (
                parent
                for parent in (folder, *folder.parents)
                if parent.exists() and not parent.is_dir()
            ),
            None,
        )
        if blocker is not None:
            reason = f"{blocker} is a file, not a folder"
        elif error.filename and str(error.filename) != str(folder):
            reason += f" ({error.filename})"
        what = (
            " this folder"
            if given is None or str(given) == str(folder)
            else f" the folder {folder}"
        )
        raise UsageError(
            f"{flag} {given if given is not None else folder}: cannot create or "
            f"write{what}: {reason}; choose a writable folder with {flag}"
        ) from error


# ---------------------------------------------------------------------------- locks
def lock_path(folder: Path) -> Path:
    """The lock file of the run folder ``folder``: beside it (``.<name>.lock``), so that it
    exists before the folder does and stays put when a replaced run's folder is swapped."""
    return folder.parent / f".{folder.name}.lock"


def _holder(path: Path) -> str:
    """Who holds the lock file ``path``, as its holder wrote it (best effort)."""
    try:
        info = json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        info = {}
    if not isinstance(info, dict) or "pid" not in info:
        return "another process"
    since = info.get("since")
    when = f", since {since}" if since else ""
    command = f", '{info['command']}'" if info.get("command") else ""
    return f"process {info['pid']} on {info.get('host', '?')}{command}{when}"


class RunLock:
    """An exclusive lock on one run folder, held while a process writes the run, so that
    two processes (two ``ba2c experiment run`` on the same results, a grid and a Ray task,
    two ``ba2c train --resume``) never write the same run. It is an advisory ``flock`` on
    :func:`lock_path` (POSIX; without ``fcntl`` nothing is locked), released when the
    holder ends in any way (even ``kill -9``), so it never goes stale; the file names its
    holder (pid, host, command, since) for the error of the one that does not get it, and
    is removed on release."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = lock_path(self.folder)
        self._descriptor: int | None = None

    @property
    def held(self) -> bool:
        return self._descriptor is not None

    def try_acquire(self) -> bool:
        """Take the lock if no other process holds it; whether it was taken."""
        if self._descriptor is not None:
            return True
        if fcntl is None:  # pragma: no cover - no advisory locks here: nothing is locked
            return True
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            descriptor = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                os.close(descriptor)
                if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    return False
                raise
            # the holder before may have removed the file between our open and lock
            try:
                same = os.stat(self.path).st_ino == os.fstat(descriptor).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(descriptor)
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "command": " ".join(["ba2c", *sys.argv[1:]])
            if Path(sys.argv[0]).name in ("ba2c", "__main__.py")
            else " ".join(sys.argv)[:200],
            "since": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        }
        os.ftruncate(descriptor, 0)
        os.pwrite(descriptor, json.dumps(info).encode(), 0)
        self._descriptor = descriptor
        return True

    def holder(self) -> str:
        """Who holds the lock (when :meth:`try_acquire` failed)."""
        return _holder(self.path)

    def acquire(self, what: str = "write") -> RunLock:
        """Take the lock, or raise :class:`~ba2c.errors.RunBusyError` naming its holder
        (``what``: what could not be done, for the message)."""
        if not self.try_acquire():
            raise RunBusyError(
                f"cannot {what} {self.folder}: {self.holder()} is writing this run (it "
                f"holds {self.path}); wait until it has finished or stop it, then try again"
            )
        return self

    def release(self) -> None:
        if self._descriptor is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self._descriptor)
        self._descriptor = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


# ---------------------------------------------------------------------------- replacing
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(first: Path, second: Path) -> bool:
    """Swap two folders in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``);
    whether it could be done that way."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_uint,
    ]
    result = renameat2(
        _AT_FDCWD, os.fsencode(first), _AT_FDCWD, os.fsencode(second), _RENAME_EXCHANGE
    )
    return result == 0


class Replacement:
    """A new run built beside the old run folder it replaces (``--overwrite``), so that
    the old run stays whole until the new one can be resumed: the new run is written to
    the hidden sibling :attr:`stage` (``.<name>.new``), and :meth:`commit` (at its first
    checkpoint, or at its end without checkpoints) swaps the two folders in one atomic
    rename and only then deletes the old run. A kill before that leaves the old run as it
    was (and a stale stage, which the next replacement or resume of the run removes).
    The caller holds the run's :class:`RunLock`."""

    def __init__(self, target: Path) -> None:
        self.target = Path(target)
        self.stage = self.target.parent / f".{self.target.name}.new"
        self._old = self.target.parent / f".{self.target.name}.old"
        self.committed = False

    def start(self) -> Path:
        """Create the (empty) stage; returns it."""
        clean_replacements(self.target)
        self.stage.mkdir(parents=True)
        return self.stage

    def commit(self) -> Path:
        """Put the new run in place of the old one; returns the run folder."""
        if self.committed:
            return self.target
        if not _exchange(self.stage, self.target):
            os.replace(self.target, self._old)
            os.replace(self.stage, self.target)
            old = self._old
        else:
            old = self.stage
        fsync_folder(self.target.parent)
        self.committed = True
        shutil.rmtree(old, ignore_errors=True)
        return self.target

    def abandon(self) -> None:
        """Remove the stage (the new run failed before :meth:`commit`)."""
        if not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)


def clean_replacements(folder: Path) -> None:
    """Remove what an interrupted :class:`Replacement` of ``folder`` left: a stale stage,
    or the old run when it was moved aside but the new one was not moved in (then the old
    run goes back in place). The caller holds the run's lock."""
    folder = Path(folder)
    old = folder.parent / f".{folder.name}.old"
    if old.is_dir():
        if folder.exists():
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(old, folder)
    shutil.rmtree(folder.parent / f".{folder.name}.new", ignore_errors=True)


# ---------------------------------------------------------------------------- damage
def damaged_fix(folder: Path) -> str:
    """The fix of a damaged file in the run folder ``folder``."""
    return (
        f"delete the run folder {folder} and run it again ('ba2c experiment run' runs a "
        "grid's missing runs again), or restore the file from a backup"
    )


@contextlib.contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Reading a file of a run folder: a file that is missing or cannot be parsed is a
    :class:`~ba2c.errors.DamagedRunError` naming it and the fix."""
    try:
        yield
    except UsageError:
        raise
    except (OSError, ValueError, IndexError, KeyError, TypeError, csv.Error, EOFError) as error:
        reason = getattr(error, "strerror", None) or error
        raise DamagedRunError(
            f"{path} is damaged or unreadable ({reason}); {damaged_fix(path.parent)}"
        ) from error


# ---------------------------------------------------------------------------- tables
def _write_csv(path: Path, header: Iterable[str], rows: Iterable[Iterable]) -> None:
    with atomic_text(path, newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def write_curve(folder: Path, curve: Sequence[float] | np.ndarray) -> Path:
    """``curve.csv``: one row per env step at full precision."""
    values = np.asarray(curve, dtype=np.float64).tolist()
    _write_csv(folder / CURVE, CURVE_HEADER, zip(range(1, len(values) + 1), values, strict=True))
    return folder / CURVE


def read_curve(folder: Path) -> np.ndarray:
    """The curve of a run folder, one value per env step."""
    with _reading(folder / CURVE):
        data = np.loadtxt(folder / CURVE, delimiter=",", skiprows=1, ndmin=2)
        return data[:, 1]


def write_episodes(folder: Path, episodes: Iterable[Sequence]) -> Path:
    """``episodes.csv``: ``(env_step, return, length)`` per finished episode."""
    _write_csv(
        folder / EPISODES,
        EPISODES_HEADER,
        ((int(step), float(ret), int(length)) for step, ret, length in episodes),
    )
    return folder / EPISODES


def read_episodes(folder: Path) -> np.ndarray:
    """The episodes of a run folder as an array ``(episodes, 3)``: env step, return,
    length. Older grid results stored only the returns: their steps and lengths are NaN."""
    with _reading(folder / EPISODES):
        with open(folder / EPISODES, newline="") as handle:
            rows = list(csv.reader(handle))
        if not rows:
            return np.empty((0, 3))
        header, body = rows[0], rows[1:]
        table = np.full((len(body), 3), np.nan)
        for column, name in enumerate(EPISODES_HEADER):
            if name in header:
                index = header.index(name)
                table[:, column] = [float(row[index]) for row in body]
        return table


def read_metrics(folder: Path) -> dict[str, np.ndarray]:
    """The per-update metrics of a run folder, column by column (empty if it has none)."""
    path = folder / METRICS
    if not path.exists():
        return {}
    with _reading(path):
        with open(path, newline="") as handle:
            rows = list(csv.DictReader(handle))
        if not rows:
            return {}
        return {
            name: np.array(
                [float(row[name]) if row[name] not in ("", None) else np.nan for row in rows]
            )
            for name in rows[0]
        }


# ---------------------------------------------------------------------------- config
def write_config(
    folder: Path, env: str, total_steps: int, config: dict[str, Any], algorithm: str = "ba2c"
) -> Path:
    """``config.json`` of a ``ba2c train`` run: env, algorithm, total_steps and the config
    fields (of that algorithm's config)."""
    return write_atomically(
        folder / CONFIG,
        json.dumps(
            {"env": env, "algorithm": algorithm, "total_steps": total_steps, **config}, indent=2
        ),
    )


def config_settings(saved: dict[str, Any]) -> dict[str, Any]:
    """The config fields of a ``config.json`` read by :func:`read_config` (without env,
    algorithm and total_steps)."""
    return {k: v for k, v in saved.items() if k not in CONFIG_KEYS}


def read_config(folder: Path, action: str = "resume") -> dict[str, Any]:
    """``config.json`` of a run folder, with a one-line error naming the file and the bad
    or missing key (``action``: what could not be done, for the message)."""
    path = folder / CONFIG
    fix = "restore it from a backup, or start a new run (ba2c train --name ...)"
    try:
        saved = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise DamagedRunError(
            f"cannot {action} {folder}: cannot read {path}: "
            f"{getattr(error, 'strerror', None) or error}; {fix}"
        ) from error
    except json.JSONDecodeError as error:
        raise DamagedRunError(
            f"cannot {action} {folder}: {path} is not valid JSON ({error}); {fix}"
        ) from error
    if not isinstance(saved, dict):
        raise DamagedRunError(
            f"cannot {action} {folder}: {path} holds {type(saved).__name__}, "
            f"expected a JSON object; {fix}"
        )
    for key, kind in (("env", str), ("total_steps", int)):
        if key not in saved:
            raise DamagedRunError(f"cannot {action} {folder}: {path} has no {key!r} key; {fix}")
        if not isinstance(saved[key], kind) or isinstance(saved[key], bool):
            raise DamagedRunError(
                f"cannot {action} {folder}: {path} has {key}={saved[key]!r}, "
                f"expected {'a string' if kind is str else 'an integer'}; {fix}"
            )
    return saved


# ---------------------------------------------------------------------------- wall time
#: The wall time of a run's segments so far (one per process that trained it, each up to
#: its last checkpoint): written at every checkpoint, so a resumed run records its total.
SEGMENTS = "segments.json"


def write_segments(folder: Path, segments: Sequence[dict[str, Any]]) -> Path:
    """``segments.json``: each segment's ``from`` and ``to`` env step and ``seconds``."""
    return write_atomically(folder / SEGMENTS, json.dumps(list(segments), indent=1))


def read_segments(folder: Path) -> list[dict[str, Any]]:
    """The segments of an unfinished run (empty when it has none, or they are unreadable:
    they are a record of the time, not of the run's state)."""
    try:
        segments = json.loads((Path(folder) / SEGMENTS).read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(segments, list):
        return []
    return [
        segment
        for segment in segments
        if isinstance(segment, dict)
        and all(isinstance(segment.get(key), int | float) for key in ("from", "to", "seconds"))
    ]


def total_seconds(segments: Iterable[dict[str, Any]]) -> float:
    """The wall time of a run over its segments."""
    return float(sum(segment["seconds"] for segment in segments))


class RunCheckpoint(CheckpointTarget):
    """The checkpoint of a run (``ba2c train`` or a grid's): after each one the wall time
    of the run's segments so far is written to the run folder (:func:`write_segments`:
    a resumed run records its total time, not only its last segment's) and, for a run
    that replaces an old one (``replacement``), the first one moves the new run into
    place (:meth:`~ba2c.run_folder.Replacement.commit`)."""

    def __init__(self, folder: Path, replacement: Replacement | None = None) -> None:
        self.folder = Path(folder)
        super().__init__(self.folder / CHECKPOINT)
        self.replacement = replacement
        self.segments = read_segments(self.folder)
        self.started = time.perf_counter()
        self.start_step: int | None = None

    def begin(self, step: int) -> None:
        """The segment of this process starts at env step ``step`` (the checkpoint's);
        segments of earlier attempts beyond it (lost with their process) are dropped."""
        self.start_step = step
        self.segments = [segment for segment in self.segments if segment["to"] <= step]
        self.started = time.perf_counter()

    def current(self, step: int) -> list[dict[str, Any]]:
        """The segments, this process's up to env step ``step`` included."""
        segment = {
            "from": self.start_step or 0,
            "to": int(step),
            "seconds": time.perf_counter() - self.started,
        }
        return [*self.segments, segment]

    def wants_move(self, model) -> bool:
        """A replacing run moves in at its first checkpoint after an update (a checkpoint
        of a stop before any update leaves the old run in place)."""
        return (
            self.replacement is not None
            and not self.replacement.committed
            and model.num_timesteps > (self.start_step or 0)
        )

    def move(self) -> Path:
        self.folder = self.replacement.commit()
        self.path = self.folder / CHECKPOINT
        return self.folder

    def written(self, model) -> None:
        with contextlib.suppress(OSError):  # the time is a record, not the run's state
            write_segments(self.folder, self.current(model.num_timesteps))


# ---------------------------------------------------------------------------- record
@functools.cache
def _git_commit() -> dict[str, Any]:
    """The commit of the source tree ba2c is imported from (None outside a git checkout),
    and whether tracked files differ from it."""
    where = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        status = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_dirty": None}
    return {"git_commit": commit.stdout.strip(), "git_dirty": bool(status.stdout.strip())}


def provenance() -> dict[str, Any]:
    """Where a run was made: ba2c's version and git commit, Python, the versions of the
    installed libraries of :data:`PROVENANCE_LIBRARIES`, the platform and the host."""
    libraries = {}
    for name in PROVENANCE_LIBRARIES:
        try:
            libraries[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return {
        "ba2c": __version__,
        **_git_commit(),
        "python": platform.python_version(),
        "libraries": libraries,
        "platform": platform.platform(),
        "host": socket.gethostname(),
    }


def write_record(folder: Path, record: dict[str, Any]) -> Path:
    """``run.json``: the run's record (see the module docstring); write it last."""
    return write_atomically(
        folder / RECORD, json.dumps({"format": RECORD_FORMAT, **record}, indent=1, default=str)
    )


def read_record(folder: Path) -> dict[str, Any]:
    """The record of a run folder (``run.json``); a damaged one is a
    :class:`~ba2c.errors.DamagedRunError` naming it."""
    with _reading(folder / RECORD):
        record = json.loads((folder / RECORD).read_text())
        if not isinstance(record, dict):
            raise ValueError(f"it holds {type(record).__name__}, expected a JSON object")
        return record


def has_record(folder: Path) -> bool:
    """Whether the run folder holds a record (in a grid: the run is finished)."""
    return (folder / RECORD).exists()


# ---------------------------------------------------------------------------- compact record
#: Version of the compact record's layout (see the module docstring).
DATA_FORMAT = 1
DATA_SUFFIX = ".json.gz"
#: The curve is kept at every CURVE_EVERY-th env step (and at the last one).
CURVE_EVERY = 256
#: The curve is kept as integers of 1 / CURVE_SCALE (see the module docstring).
CURVE_SCALE = 1e6
#: Per-update metrics are kept as means over bins of METRICS_EVERY env steps.
METRICS_EVERY = 2048
#: The untrained policy's level: the mean reward of a run's first INITIAL_STEPS env steps.
INITIAL_STEPS = 2000
#: The metrics.csv columns a record keeps (what the figures and claims read).
DATA_METRICS = ("critic/mse_value_vs_td_target",)
#: Bytes a record may take per 256k env steps of a Pendulum run (1,280 episodes): what the
#: format needs (1,000 curve differences, 1,280 returns to 0.01, 125 metric bins, about
#: 2 KB of config and provenance) with room to spare.
DATA_BYTES_PER_256K = 12_000


def downsample(
    curve: Sequence[float] | np.ndarray, every: int = CURVE_EVERY
) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, values)``: the curve (one value per env step) at env steps ``every``,
    ``2 every``, ... and at its last step when its length is not a multiple of ``every``."""
    values = np.asarray(curve, dtype=np.float64)
    steps = sample_steps(len(values), every)
    return steps, values[steps - 1]


def sample_steps(length: int, every: int = CURVE_EVERY) -> np.ndarray:
    """The env steps :func:`downsample` keeps of a curve of ``length`` steps."""
    steps = np.arange(every, length + 1, every)
    if length % every:
        steps = np.append(steps, length)
    return steps


def _floats(values: Iterable[float], float32: bool = False) -> list[float | None]:
    """JSON-ready floats (None for NaN or infinite); ``float32``: rounded to float32 and
    written as the shortest text of that float32 (half the bytes, 7 significant digits)."""
    if float32:
        return [float(str(np.float32(v))) if math.isfinite(v) else None for v in values]
    return [float(v) if math.isfinite(v) else None for v in values]


def _ints(values: Iterable[float]) -> list[int | None]:
    return [int(v) if math.isfinite(v) else None for v in values]


def _array(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=np.float64)


def _read_columns(folder: Path, names: Sequence[str]) -> dict[str, np.ndarray]:
    """The columns ``step`` and ``names`` of metrics.csv (those it has; NaN for empty
    cells)."""
    path = folder / METRICS
    if not path.exists():
        return {}
    with _reading(path), open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if not header or "step" not in header:
            return {}
        wanted = {name: header.index(name) for name in ("step", *names) if name in header}
        columns: dict[str, list[float]] = {name: [] for name in wanted}
        for row in reader:
            for name, index in wanted.items():
                cell = row[index] if index < len(row) else ""
                columns[name].append(float(cell) if cell else np.nan)
    return {name: np.array(column) for name, column in columns.items()}


def bin_metric(
    steps: np.ndarray, values: np.ndarray, length: int, every: int = METRICS_EVERY
) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, count)`` per bin of ``every`` env steps ``(i * every, (i + 1) * every]``
    over a run of ``length`` steps, of the updates (logged at env step ``steps``) with a
    finite value; NaN where a bin has none."""
    bins = -(-length // every)
    keep = np.isfinite(values) & (steps >= 1) & (steps <= length)
    index = ((steps[keep] - 1) // every).astype(np.int64)
    count = np.bincount(index, minlength=bins)[:bins]
    total = np.bincount(index, weights=values[keep], minlength=bins)[:bins]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return mean, count


def initial_reward(curve: np.ndarray, start: float, steps: int = INITIAL_STEPS) -> float:
    """The mean reward of the curve's first ``steps`` env steps, recovered from the curve
    (the EMA inverted; ``start``: the curve's value before the first step)."""
    return float(rewards_from_curve(np.asarray(curve[:steps]), start).mean())


def _curve_start(record: dict[str, Any]) -> float:
    """The curve's start of a run: its config's ``curve_base`` if set, else its env's base
    case (as the agent and the baselines start it)."""
    settings = (record.get("config") or {}).get("settings") or {}
    if settings.get("curve_base") is not None:
        return float(settings["curve_base"])
    return base_case((record.get("run") or {}).get("env"))


def export_record(folder: Path) -> dict[str, Any]:
    """The compact record (JSON-ready, see the module docstring) of the finished run in
    ``folder`` (one with ``run.json``)."""
    record = read_record(folder)
    curve = read_curve(folder)
    _, values = downsample(curve)
    episodes = read_episodes(folder)
    columns = _read_columns(folder, DATA_METRICS)
    metrics = {}
    for name in DATA_METRICS:
        if name in columns and np.isfinite(columns[name]).any():
            mean, count = bin_metric(columns["step"], columns[name], len(curve))
            metrics[name] = {
                "every": METRICS_EVERY,
                "mean": _floats(mean, float32=True),
                "count": count.tolist(),
            }
    initial = min(INITIAL_STEPS, len(curve))
    return {
        "format": DATA_FORMAT,
        "key": record.get("key", folder.name),
        "run": record.get("run"),
        "config": record.get("config"),
        "provenance": record.get("provenance"),
        "seconds": record.get("seconds"),
        "done": record.get("done", len(curve)),
        "extra": record.get("extra") or {},
        "curve": {
            "every": CURVE_EVERY,
            "steps": len(curve),
            "scale": CURVE_SCALE,
            "delta": np.diff(np.round(values * CURVE_SCALE).astype(np.int64), prepend=0).tolist(),
        },
        "initial": {
            "steps": initial,
            "mean_reward": _floats([initial_reward(curve, _curve_start(record), initial)])[0]
            if initial
            else None,
        },
        "episodes": {
            "env_step_diff": _ints(np.diff(episodes[:, 0], prepend=0.0)),
            "return": [round(float(v), 2) if math.isfinite(v) else None for v in episodes[:, 1]],
            "length": _ints(episodes[:, 2]),
        },
        "metrics": metrics,
    }


def data_path(data: Path, key: str) -> Path:
    """Where the compact record of the run ``key`` lives in the data folder ``data``."""
    return Path(data) / f"{key}{DATA_SUFFIX}"


def has_data(data: Path | None, key: str) -> bool:
    """Whether the data folder holds the record of run ``key`` (the run is finished). The
    record is read (once per version of the file) with :func:`read_data`, so a damaged one
    is the same :class:`~ba2c.errors.DamagedRunError` for every command, never a finished
    run to one and an error to another."""
    if data is None:
        return False
    path = data_path(data, key)
    try:
        stat = path.stat()
    except FileNotFoundError:
        return False
    _check_data(str(path), stat.st_mtime_ns, stat.st_size)
    return True


@functools.lru_cache(maxsize=8192)
def _check_data(path: str, mtime_ns: int, size: int) -> None:
    """Read a record once per version of its file (a damaged one raises every time)."""
    read_data(Path(path))


def write_data(data: Path, record: dict[str, Any]) -> Path:
    """Write a compact record as ``data/<key>.json.gz`` (atomically; same run, same
    bytes)."""
    text = json.dumps(record, separators=(",", ":"), allow_nan=False, default=str)
    Path(data).mkdir(parents=True, exist_ok=True)
    return write_atomically(
        data_path(data, record["key"]), gzip.compress(text.encode(), compresslevel=9, mtime=0)
    )


def read_data(path: Path) -> dict[str, Any]:
    """A compact record file, with a one-line error naming the file when it cannot be
    read or is of another format."""
    fix = (
        "delete it, then write it again: 'ba2c experiment export' from its run folder, or "
        "'ba2c experiment run --data' runs the run again"
    )
    try:
        record = json.loads(gzip.decompress(Path(path).read_bytes()))
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError, zlib.error) as error:
        reason = getattr(error, "strerror", None) or error
        raise DamagedRunError(f"cannot read the run record {path}: {reason}; {fix}") from error
    if not isinstance(record, dict) or record.get("format") != DATA_FORMAT:
        found = record.get("format") if isinstance(record, dict) else type(record).__name__
        raise DamagedRunError(
            f"{path}: run record of format {found!r}, this ba2c reads format "
            f"{DATA_FORMAT}; {fix}, or use the ba2c that wrote it"
        )
    return record


def export_run(folder: Path, data: Path, overwrite: bool = False) -> Path | None:
    """Write the compact record of the finished run in ``folder`` into ``data``; None (and
    nothing written) when the record is there already and ``overwrite`` is off."""
    key = read_record(folder).get("key", folder.name)
    if has_data(data, key) and not overwrite:
        return None
    return write_data(data, export_record(folder))


@dataclass(frozen=True)
class RunData:
    """A finished run as the report and the claims read it, from a compact record or a run
    folder (through the same record, so both give the same numbers)."""

    key: str
    run: dict[str, Any]
    seconds: float | None
    steps: int
    """Env steps of the run (the full curve's length)."""
    curve_steps: np.ndarray
    """The env step of each value of ``curve``."""
    curve: np.ndarray
    initial_reward: float | None
    """Mean reward of the first ``initial_steps`` env steps."""
    initial_steps: int
    episodes: np.ndarray
    """``(episodes, 3)``: env step, return, length (NaN where unknown)."""
    metrics: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Name -> (mean, count) per bin of ``METRICS_EVERY`` env steps."""
    record: dict[str, Any] = field(default_factory=dict, repr=False)
    """The whole record (config, provenance, extra, ...)."""

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> RunData:
        curve = record["curve"]
        steps = int(curve["steps"])
        episodes = record.get("episodes") or {}
        table = np.column_stack(
            [
                np.cumsum(_array(episodes.get("env_step_diff", []))),
                *(_array(episodes.get(name, [])) for name in ("return", "length")),
            ]
        ).reshape(-1, 3)
        metrics = {
            name: (_array(value["mean"]), np.asarray(value["count"], dtype=np.int64))
            for name, value in (record.get("metrics") or {}).items()
        }
        initial = record.get("initial") or {}
        return cls(
            record["key"],
            record.get("run") or {},
            record.get("seconds"),
            steps,
            sample_steps(steps, int(curve["every"])),
            np.cumsum(np.asarray(curve["delta"], dtype=np.int64)) / curve["scale"],
            initial.get("mean_reward"),
            int(initial.get("steps", 0)),
            table,
            metrics,
            record,
        )

    @classmethod
    def from_folder(cls, folder: Path) -> RunData:
        """A finished run folder (one with ``run.json``), read as its compact record."""
        return cls.from_record(export_record(folder))

    @classmethod
    def read(cls, path: Path) -> RunData:
        """A compact record file (``<key>.json.gz``)."""
        return cls.from_record(read_data(path))

    def metric_mean(self, name: str) -> float | None:
        """The mean of a kept metric over all the run's updates (None if it has none)."""
        if name not in self.metrics:
            return None
        mean, count = self.metrics[name]
        keep = count > 0
        return float(np.sum(mean[keep] * count[keep]) / count[keep].sum()) if keep.any() else None

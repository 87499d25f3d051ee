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
- ``config.json`` (``ba2c train``): env, total_steps and every configuration field; what
  ``--resume`` continues with;
- ``model.zip`` (``ba2c train``), ``checkpoint.zip`` (while a run is unfinished),
  ``curve.png`` (``ba2c train``), ``error.txt`` (a grid run's traceback when it failed).

Everything here is written atomically (:mod:`ba2c.files`). Results of older versions still
read: a grid's ``episodes.csv`` with only a ``return`` column gives NaN steps and lengths.
A compact export for committing runs (not written yet) takes everything from here:
``read_record`` (run, key, config, provenance, seconds), ``read_curve`` downsampled to one
value per 256 env steps, the returns of ``read_episodes`` and the columns of
``read_metrics`` a figure needs (e.g. the critic's MSE); a grid treats a run as finished by
its key, so an imported record only has to be found under that key.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import platform
import socket
import subprocess
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_text, write_atomically

CONFIG, RECORD, CURVE, EPISODES, METRICS = ("config.json", "run.json", "curve.csv",
                                            "episodes.csv", "metrics.csv")
MODEL, CHECKPOINT, CURVE_PLOT, ERROR = "model.zip", "checkpoint.zip", "curve.png", "error.txt"
CURVE_HEADER = ("env_step", "curve")
EPISODES_HEADER = ("env_step", "return", "length")
#: Version of the layout of ``run.json``; records without one are version 0 (older grids).
RECORD_FORMAT = 1
#: Libraries whose versions go into a run's provenance (those that shape its numbers).
PROVENANCE_LIBRARIES = ("numpy", "numba", "torch", "gymnasium", "ivon-opt", "mujoco", "box2d",
                        "stable-baselines3", "ray", "dopamine-rl", "jax")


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
        blocker = next((parent for parent in (folder, *folder.parents)
                        if parent.exists() and not parent.is_dir()), None)
        if blocker is not None:
            reason = f"{blocker} is a file, not a folder"
        elif error.filename and str(error.filename) != str(folder):
            reason += f" ({error.filename})"
        what = (" this folder" if given is None or str(given) == str(folder)
                else f" the folder {folder}")
        raise ValueError(f"{flag} {given if given is not None else folder}: cannot create or "
                         f"write{what}: {reason}; choose a writable folder with {flag}"
                         ) from error


def model_path(run: str | os.PathLike[str]) -> Path:
    """The trained model of a run folder (``model.zip``), or ``run`` itself if it is the
    model file; a one-line FileNotFoundError when there is none."""
    path = Path(run)
    if path.is_dir():
        path = path / MODEL
    if not path.exists():
        raise FileNotFoundError(
            f"no trained model at {path}: give a run folder written by "
            "'ba2c train' (it holds model.zip) or the model file itself"
        )
    return path


# ---------------------------------------------------------------------------- tables
def _write_csv(path: Path, header: Iterable[str], rows: Iterable[Iterable]) -> None:
    with atomic_text(path, newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def write_curve(folder: Path, curve: Sequence[float] | np.ndarray) -> Path:
    """``curve.csv``: one row per env step at full precision."""
    values = np.asarray(curve, dtype=np.float64).tolist()
    _write_csv(folder / CURVE, CURVE_HEADER, zip(range(1, len(values) + 1), values,
                                                 strict=True))
    return folder / CURVE


def read_curve(folder: Path) -> np.ndarray:
    """The curve of a run folder, one value per env step."""
    data = np.loadtxt(folder / CURVE, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 1]


def write_episodes(folder: Path, episodes: Iterable[Sequence]) -> Path:
    """``episodes.csv``: ``(env_step, return, length)`` per finished episode."""
    _write_csv(folder / EPISODES, EPISODES_HEADER,
               ((int(step), float(ret), int(length)) for step, ret, length in episodes))
    return folder / EPISODES


def read_episodes(folder: Path) -> np.ndarray:
    """The episodes of a run folder as an array ``(episodes, 3)``: env step, return,
    length. Older grid results stored only the returns: their steps and lengths are NaN."""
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
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}
    return {name: np.array([float(row[name]) if row[name] not in ("", None) else np.nan
                            for row in rows]) for name in rows[0]}


def write_curve_plot(folder: Path, curve: np.ndarray, title: str) -> Path:
    """``curve.png``: the run's learning curve (drawn by :mod:`ba2c.experiments.plots`,
    like the report's figures)."""
    from .experiments.plots import plot_run

    return plot_run(curve, title, folder / CURVE_PLOT)


# ---------------------------------------------------------------------------- config
def write_config(folder: Path, env: str, total_steps: int, config: dict[str, Any]) -> Path:
    """``config.json`` of a ``ba2c train`` run: env, total_steps and the config fields."""
    return write_atomically(folder / CONFIG, json.dumps(
        {"env": env, "total_steps": total_steps, **config}, indent=2))


def read_config(folder: Path, action: str = "resume") -> dict[str, Any]:
    """``config.json`` of a run folder, with a one-line error naming the file and the bad
    or missing key (``action``: what could not be done, for the message)."""
    path = folder / CONFIG
    fix = "restore it from a backup, or start a new run (ba2c train --name ...)"
    try:
        saved = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot {action} {folder}: cannot read {path}: "
                         f"{getattr(error, 'strerror', None) or error}; {fix}") from error
    except json.JSONDecodeError as error:
        raise ValueError(f"cannot {action} {folder}: {path} is not valid JSON ({error}); "
                         f"{fix}") from error
    if not isinstance(saved, dict):
        raise ValueError(f"cannot {action} {folder}: {path} holds {type(saved).__name__}, "
                         f"expected a JSON object; {fix}")
    for key, kind in (("env", str), ("total_steps", int)):
        if key not in saved:
            raise ValueError(f"cannot {action} {folder}: {path} has no {key!r} key; {fix}")
        if not isinstance(saved[key], kind) or isinstance(saved[key], bool):
            raise ValueError(f"cannot {action} {folder}: {path} has {key}={saved[key]!r}, "
                             f"expected {'a string' if kind is str else 'an integer'}; {fix}")
    return saved


# ---------------------------------------------------------------------------- record
@functools.cache
def _git_commit() -> dict[str, Any]:
    """The commit of the source tree ba2c is imported from (None outside a git checkout),
    and whether tracked files differ from it."""
    where = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"],
                                capture_output=True, text=True, timeout=10, check=True)
        status = subprocess.run(["git", "-C", str(where), "status", "--porcelain",
                                 "--untracked-files=no"], capture_output=True, text=True,
                                timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_dirty": None}
    return {"git_commit": commit.stdout.strip(), "git_dirty": bool(status.stdout.strip())}


def provenance() -> dict[str, Any]:
    """Where a run was made: ba2c's version and git commit, Python, the versions of the
    installed libraries of :data:`PROVENANCE_LIBRARIES`, the platform and the host."""
    from . import __version__

    libraries = {}
    for name in PROVENANCE_LIBRARIES:
        try:
            libraries[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return {"ba2c": __version__, **_git_commit(), "python": platform.python_version(),
            "libraries": libraries, "platform": platform.platform(),
            "host": socket.gethostname()}


def write_record(folder: Path, record: dict[str, Any]) -> Path:
    """``run.json``: the run's record (see the module docstring); write it last."""
    return write_atomically(folder / RECORD, json.dumps(
        {"format": RECORD_FORMAT, **record}, indent=1, default=str))


def read_record(folder: Path) -> dict[str, Any]:
    """The record of a run folder (``run.json``)."""
    return json.loads((folder / RECORD).read_text())


def has_record(folder: Path) -> bool:
    """Whether the run folder holds a record (in a grid: the run is finished)."""
    return (folder / RECORD).exists()

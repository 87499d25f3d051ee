"""Training a run into a run folder: what ``ba2c train`` does, for every algorithm of
:data:`ba2c.algorithms.AGENTS` (BA2C, BOAC) alike.

:func:`train` checks a new run completely (config values, environment, writable folder) and
builds its model before anything is written; a run that replaces an old one of the same
name (``overwrite``) is built beside it and takes its place only at its first checkpoint
(:class:`~ba2c.run_folder.Replacement`), so a kill before then keeps the old run. It holds
the run's lock (:class:`~ba2c.run_folder.RunLock`) throughout, trains with checkpoints,
stops cleanly on SIGINT/SIGTERM (from the moment it starts), records the wall time of each
segment of the run, and writes the run folder through :mod:`ba2c.run_folder`;
:func:`train` with ``resume`` continues a run from its checkpoint with the run's own
settings (and its own algorithm, which its ``config.json`` names).
"""

from __future__ import annotations

import shutil
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import algorithms
from . import run_folder as rf
from .errors import DamagedRunError, ExistingRunError, MissingFileError, UsageError
from .plots import plot_run
from .runs import RunSpec, run_identity

DEFAULT_ENV, DEFAULT_RUNS_DIR = "Pendulum-v1", "runs"
#: The files of a ``ba2c train`` run folder (besides the checkpoint and tensorboard/).
RUN_FILES = (rf.CONFIG, rf.MODEL, rf.CURVE, rf.CURVE_PLOT, rf.METRICS, rf.EPISODES, rf.RECORD)
#: Settings of ``ba2c train`` that ``--resume`` applies (the run's own config.json decides
#: the rest).
RESUME_APPLIES = ("steps", "tensorboard", "wandb", "progress", "checkpoint_every", "threads")
#: BA2C's default updates between checkpoints (each algorithm has its own,
#: ``algorithms.AGENTS[name].checkpoint_every``, the default of ``--checkpoint-every``).
CHECKPOINT_EVERY = algorithms.AGENTS[algorithms.DEFAULT].checkpoint_every


@dataclass(frozen=True)
class TrainOptions:
    """What a ``ba2c train`` is asked to do: its flags, checked once when made.

    ``config_changes``: the fields of the algorithm's config that differ from its defaults
    (a field of another algorithm's config is an error naming it). ``resume``: the folder
    of a run to continue with its own algorithm and settings; ``refused``: the flags given
    that a resume cannot apply (not empty is an error). ``checkpoint_every``: updates
    between checkpoints (None: the algorithm's default; 0: none)."""

    config_changes: dict[str, Any] = field(default_factory=dict)
    env: str | None = None
    steps: int | None = None
    name: str | None = None
    runs_dir: str | None = None
    overwrite: bool = False
    tensorboard: bool = True
    wandb: bool = False
    progress: bool = True
    checkpoint_every: int | None = None
    resume: str | None = None
    refused: Sequence[str] = ()
    algorithm: str = algorithms.DEFAULT

    def __post_init__(self) -> None:
        if self.checkpoint_every is not None and self.checkpoint_every < 0:
            raise UsageError(f"--checkpoint-every {self.checkpoint_every}: must be >= 0")
        if self.steps is not None and self.steps < 1:
            raise UsageError(f"--steps {self.steps}: must be >= 1")


def default_name(env: str, config: Any) -> str:
    """``<env>-<actor>-<critic>-s<seed>-<date>-<time>`` (BA2C), ``<env>-boac-s<seed>-...``
    (BOAC): the algorithm is the config's."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    part = algorithms.of_config(config).name_part(config)
    return f"{env}-{part}-s{config.seed}-{stamp}"


class _StopOnSignal:
    """SIGINT/SIGTERM ask the model to stop after the current update (it then writes a
    checkpoint); a second SIGINT interrupts at once. Installed when ``ba2c train`` starts:
    a signal that comes before the model exists (while it is checked and built) is kept in
    ``requested`` and stops the run before training starts (:meth:`attach`). Once
    :meth:`saving` is called (the run's final files are being written), signals are only
    recorded in ``late_signal``: the files are finished first, so that a run never ends
    with half of them."""

    def __init__(self) -> None:
        self.model = None
        self.previous: dict[int, object] = {}
        self._saving = False
        self.requested = False
        self.late_signal: int | None = None

    def attach(self, model) -> None:
        """The run's model now exists; a signal that came before stops it at once."""
        self.model = model
        if self.requested:
            model.request_stop()

    def saving(self) -> None:
        self._saving = True

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self._saving:
            self.late_signal = signum
            print(f"\n{name}: writing the run's files first, then stopping", file=sys.stderr)
            return
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        if self.model is None:
            print(
                f"\n{name}: stopping before training starts (Ctrl-C again to stop at once)",
                file=sys.stderr,
            )
            return
        print(
            f"\n{name}: finishing the current update, then saving (Ctrl-C again to stop at once)",
            file=sys.stderr,
        )
        self.model.request_stop()

    def __enter__(self):
        for signum in (signal.SIGINT, signal.SIGTERM):
            self.previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)


def _resume_run(options: TrainOptions, lock_of: Any):
    """The checkpointed model of ``options.resume``, of the algorithm its config.json names (BA2C
    when it names none); refuses the flags it would ignore, a total below the run's own,
    and a folder it cannot write (before any work: training there would fail at its first
    checkpoint); takes the run's lock (another process writing it is an error naming it)."""
    folder, steps, refused = Path(str(options.resume)), options.steps, options.refused
    if refused:
        raise UsageError(
            f"--resume {folder} continues the run with its own settings (its config.json); "
            f"it cannot apply {', '.join(refused)}. Drop them (--steps, --tensorboard, "
            "--progress, --checkpoint-every, --wandb and --threads apply), or start a new "
            "run instead"
        )
    config_path, checkpoint = folder / rf.CONFIG, folder / rf.CHECKPOINT
    if not folder.is_dir():
        raise MissingFileError(
            f"--resume {folder}: no such folder; give the folder of a run written by "
            "'ba2c train' (the path 'Run folder:' printed)"
        )
    try:
        rf.require_writable(folder, "--resume")
    except UsageError as error:
        reason = str(error).split("write this folder: ", 1)[-1].split("; choose", 1)[0]
        raise UsageError(
            f"cannot resume {folder}: the run folder is not writable ({reason}), and a run "
            "writes its checkpoints and files there; copy it to a writable folder and "
            "resume the copy (ba2c train --resume COPY)"
        ) from error
    lock_of(folder, "resume")
    rf.clean_replacements(folder)
    missing = [path.name for path in (config_path, checkpoint) if not path.exists()]
    if missing:
        if missing == [rf.CHECKPOINT] and (folder / rf.MODEL).exists():
            hint = (
                f"it has {rf.MODEL} but no {rf.CHECKPOINT} (it ran with --checkpoint-every "
                "0, or the checkpoint was removed), so there is nothing to continue from; "
                "start a new run to train longer"
            )
        elif missing == [rf.CHECKPOINT]:
            hint = (
                f"it has no {rf.CHECKPOINT}: the run stopped before its first checkpoint; "
                "start it again (ba2c train --overwrite with the same --name)"
            )
        else:
            hint = (
                f"it has no {' and no '.join(missing)} (is it a run folder written by "
                "'ba2c train'?)"
            )
        raise MissingFileError(f"cannot resume {folder}: {hint}")
    saved = rf.read_config(folder)
    total = saved["total_steps"] if steps is None else steps
    algorithm = algorithms.of_run_config(saved, folder, "resume")
    model = algorithm.model_class.load(
        checkpoint, log_dir=folder, tensorboard=options.tensorboard, wandb=options.wandb
    )
    if total < saved["total_steps"] and model.num_timesteps < saved["total_steps"]:
        model.close()
        raise UsageError(
            f"--steps {total:,} is below the run's total of {saved['total_steps']:,} steps "
            f"({config_path}): a resumed run keeps its total or raises it; drop --steps to "
            "finish it (or give more to raise it)"
        )
    if model.env_id != saved["env"]:
        raise DamagedRunError(
            f"{checkpoint} holds a model of {model.env_id!r} but {config_path} "
            f"names {saved['env']!r}; the run folder is inconsistent; "
            f"{rf.damaged_fix(folder)}"
        )
    if total > saved["total_steps"] and model.num_timesteps < total:
        rf.write_config(folder, saved["env"], total, rf.config_settings(saved), algorithm.name)
        print(
            f"--steps {total:,} raises the run's total from {saved['total_steps']:,} "
            f"(written to {config_path})"
        )
    return model, saved["env"], model.config, total


def _start_run(options: TrainOptions, config: Any, lock_of: Any):
    """A new run folder and model of ``config``, and the
    :class:`~ba2c.run_folder.Replacement` of the old run of the same name with
    ``options.overwrite`` (else None).

    The run is checked completely and its model built before anything is written; a new
    run that replaces an old one is written beside it and takes its place only at its
    first checkpoint (or its end), so that a kill before then keeps the old run whole.
    ``lock_of(folder)``: takes the run's lock (another process writing the run is an
    error naming it)."""
    algorithm = algorithms.of_config(config)
    env = options.env if options.env is not None else DEFAULT_ENV
    name = options.name or default_name(env, config)
    parent = Path(options.runs_dir if options.runs_dir is not None else DEFAULT_RUNS_DIR)
    folder = parent / name
    if folder.exists() and not folder.is_dir():
        raise ExistingRunError(
            f"{folder} exists and is not a run folder; choose another --name or --runs-dir"
        )
    rf.require_writable(parent, "--runs-dir")
    lock_of(folder)
    rf.clean_replacements(folder)
    old_run = folder.is_dir() and any(folder.iterdir())
    if old_run and not options.overwrite:
        resumable = (folder / rf.CHECKPOINT).exists() and (folder / rf.CONFIG).exists()
        raise ExistingRunError(
            f"run folder {folder} already exists; choose another --name, "
            + (
                f"pass --overwrite, or continue it with --resume {folder}"
                if resumable
                else "or pass --overwrite to replace it"
            )
        )
    if old_run:
        rf.require_writable(folder, "--runs-dir")
    total = options.steps if options.steps is not None else algorithm.default_steps(config)
    replacement = rf.Replacement(folder) if old_run else None
    where = replacement.stage if replacement is not None else folder
    model = algorithm.model_class(
        env, config=config, log_dir=where, tensorboard=options.tensorboard, wandb=options.wandb
    )
    try:
        if replacement is not None:
            replacement.start()
        else:
            folder.mkdir(parents=True, exist_ok=True)
        rf.write_config(where, env, total, config.to_dict(), algorithm.name)
    except BaseException:
        model.close()
        if replacement is not None:
            replacement.abandon()
        raise
    return folder, model, env, total, replacement


def write_run_files(
    folder: Path,
    model,
    env_id: str,
    total: int,
    seconds: float | Sequence[dict[str, Any]],
    resumed_at: int,
) -> None:
    """The run folder's results after training: model, curve (CSV and plot), episodes and,
    last, the record. ``seconds``: the wall time, or the run's segments (each ``from``,
    ``to`` env step and ``seconds``; the record's time is their total and keeps them)."""
    config = model.config
    algorithm = algorithms.of_config(config)
    model.save(folder / rf.MODEL)
    rf.write_curve(folder, model.curve)
    details = algorithm.details(config)
    plot_run(
        model.curve,
        f"{algorithm.title} on {env_id} ({details + ', ' if details else ''}seed {config.seed})",
        folder / rf.CURVE_PLOT,
    )
    rf.write_episodes(folder, model.episodes)
    extra: dict[str, Any] = {"resumed_at": resumed_at}
    if not isinstance(seconds, int | float):
        extra["segments"] = list(seconds)
        seconds = rf.total_seconds(seconds)
    run = run_identity(env_id, config, total, folder.name)
    spec = RunSpec(**run)
    rf.write_record(
        folder,
        {
            "run": run,
            "key": spec.key,
            "config": spec.full_config(),
            "provenance": rf.provenance(),
            "seconds": seconds,
            "done": model.num_timesteps,
            "extra": extra,
        },
    )


def train(options: TrainOptions) -> int:
    """Train a new run of ``options.algorithm`` or continue the run in folder
    ``options.resume`` (:class:`TrainOptions`). The run's lock is held throughout
    (:class:`~ba2c.run_folder.RunLock`). Prints what it does; returns the exit code (0
    done, 130 stopped)."""
    locks: list[rf.RunLock] = []

    def lock_of(folder: Path, what: str = "train") -> rf.RunLock:
        lock = rf.RunLock(folder)
        locks.append(lock)
        return lock.acquire(what)

    guard = _StopOnSignal()
    try:
        with guard:
            return _train(guard, lock_of, options)
    except KeyboardInterrupt:
        if guard.model is not None:
            raise
        print("Interrupted before training started; nothing was written", file=sys.stderr)
        return 130
    finally:
        for lock in locks:
            lock.release()


def _train(guard: _StopOnSignal, lock_of: Any, options: TrainOptions) -> int:
    """:func:`train` with its signals handled by ``guard`` and the run's lock taken by
    ``lock_of(folder, what)``."""
    replacement = None
    resume, checkpoint_every = options.resume, options.checkpoint_every
    if resume:
        folder = Path(resume)
        model, env_id, config, total = _resume_run(options, lock_of)
        if "threads" in options.config_changes:  # never changes the run's result (not in its key)
            model.use_threads(options.config_changes["threads"])
            config = model.config
    else:
        agent = algorithms.get(options.algorithm)
        foreign = algorithms.foreign_settings(agent, list(options.config_changes))
        if foreign:
            raise UsageError(foreign)
        config = agent.config_class().replace(**options.config_changes)
        folder, model, env_id, total, replacement = _start_run(options, config, lock_of)
    guard.attach(model)
    if guard.requested:  # a signal came while the run was checked and its model built
        model.close()
        if replacement is not None:
            replacement.abandon()
            kept = f"; the old run in {folder} is kept"
        elif resume:
            kept = f"; the run in {folder} is as it was"
        else:
            shutil.rmtree(folder, ignore_errors=True)  # it holds only the new config.json
            kept = "; nothing was written"
        print(f"Stopped before training started{kept}", file=sys.stderr)
        return 130
    if resume and model.num_timesteps >= total:
        model.close()
        print(
            f"{folder} is complete: it has {model.num_timesteps:,} steps of the {total:,} "
            f"asked for, so there is nothing to do and the run is left as it is. Pass a "
            f"larger --steps (more than {model.num_timesteps}) to continue it."
        )
        return 0
    agent = algorithms.of_config(config)
    if checkpoint_every is None:
        checkpoint_every = agent.checkpoint_every
    resumed_at = model.num_timesteps
    remaining = max(0, total - model.num_timesteps)
    verb = f"Resuming at step {model.num_timesteps:,} of" if resume else "Training"
    details = agent.details(config)
    print(
        f"{verb} {agent.title}{f' ({details})' if details else ''} on {env_id}: "
        f"{total:,} steps with {config.n_envs} envs, seed {config.seed}"
    )
    steps_per_update = getattr(model, "steps_per_update", config.n_envs)
    if remaining % steps_per_update:
        print(
            f"Note: {agent.title} trains whole updates of {steps_per_update} env steps, so "
            f"it runs {-(-remaining // steps_per_update) * steps_per_update:,} steps for the "
            f"{remaining:,} asked for"
        )
    print(f"Run folder: {folder}")
    if replacement is not None:
        print(
            f"Note: the old run in {folder} is kept until this one has "
            + ("its first checkpoint" if checkpoint_every else "finished")
        )
    if checkpoint_every and not model.resumes_exactly:
        print(f"Note: {model.resume_guarantee.describe(env_id)}")
    target = rf.RunCheckpoint(replacement.stage if replacement is not None else folder, replacement)
    target.begin(model.num_timesteps)
    checkpoint = target if checkpoint_every else None
    try:
        model.learn(
            total_timesteps=remaining,
            progress_bar=options.progress,
            checkpoint_path=checkpoint,
            checkpoint_every=checkpoint_every or 1,
        )
        if model.stop_requested and model.num_timesteps == resumed_at:
            return _stopped_at_once(model, folder, replacement, checkpoint, resume)
        guard.saving()
        if replacement is not None:
            replacement.commit()
        segments = target.current(model.num_timesteps)
        write_run_files(folder, model, env_id, total, segments, resumed_at)
        if checkpoint is not None:
            rf.write_segments(folder, segments)
    except KeyboardInterrupt:
        model.close()
        _abandon(replacement)
        where = f"; the last checkpoint is in {checkpoint.path}" if checkpoint else ""
        print(
            f"Interrupted at once{where}. Continue with: ba2c train --resume {folder}"
            if checkpoint is not None and checkpoint.path.exists()
            else "Interrupted at once, before the run's first checkpoint"
            + (f"; the old run in {folder} is kept" if replacement is not None else ""),
            file=sys.stderr,
        )
        return 130
    except BaseException as error:
        model.close()
        _abandon(replacement)
        if checkpoint is not None and checkpoint.path.exists():
            print(
                f"Training failed; the last checkpoint is in {checkpoint.path}. Continue "
                f"with: ba2c train --resume {folder}",
                file=sys.stderr,
            )
        elif replacement is not None:
            print(f"Training failed; the old run in {folder} is kept", file=sys.stderr)
        if isinstance(error, OSError) and error.errno is not None and error.filename is None:
            # a full disk while the logs were appended: name the run's folder
            raise OSError(error.errno, error.strerror or str(error), str(folder)) from error
        raise
    model.close()
    elapsed = time.perf_counter() - target.started
    stopped = model.stop_requested
    status = "Stopped" if stopped else "Finished"
    print(
        f"{status} after {model.num_timesteps:,} steps in {elapsed:.1f} s; final curve "
        f"value {model.curve_value:.3f}"
    )
    print(
        f"Wrote {folder}/: "
        + ", ".join(name for name in (*RUN_FILES, rf.CHECKPOINT) if (folder / name).exists())
        + (", tensorboard/" if (folder / "tensorboard").exists() else "")
    )
    if stopped:
        print(f"Continue with: ba2c train --resume {folder}")
    if guard.late_signal is not None:
        print(
            f"{signal.Signals(guard.late_signal).name} came while the run's files were "
            "written; they were finished first and are complete.",
            file=sys.stderr,
        )
        return 130
    return 130 if stopped else 0


def _stopped_at_once(
    model, folder: Path, replacement: rf.Replacement | None, checkpoint, resume: str | None
) -> int:
    """A stop requested before the first update: nothing new to write."""
    model.close()
    if replacement is not None:
        replacement.abandon()
        where = f"the old run in {folder} is kept"
    elif resume:
        where = f"the run in {folder} is as it was; continue with: ba2c train --resume {folder}"
    elif checkpoint is not None and checkpoint.path.exists():
        where = f"continue with: ba2c train --resume {folder}"
    else:
        shutil.rmtree(folder, ignore_errors=True)
        where = "nothing was written"
    print(f"Stopped before the first update; {where}", file=sys.stderr)
    return 130


def _abandon(replacement: rf.Replacement | None) -> None:
    """A run that replaced an old one failed before it was put in place: the old stays."""
    if replacement is not None:
        replacement.abandon()

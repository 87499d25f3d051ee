"""Training a run into a run folder: what ``ba2c train`` does, for every algorithm of
:data:`ba2c.algorithms.AGENTS` (BA2C, BOAC) alike.

:func:`train` checks a new run completely (config values, environment, writable folder) and
builds its model before anything of an old run of the same name is touched, trains with
checkpoints, stops cleanly on SIGINT/SIGTERM, and writes the run folder through
:mod:`ba2c.run_folder`; :func:`train` with ``resume`` continues a run from its checkpoint
with the run's own settings (and its own algorithm, which its ``config.json`` names).
"""

from __future__ import annotations

import shutil
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import algorithms
from . import run_folder as rf

DEFAULT_ENV, DEFAULT_RUNS_DIR = "Pendulum-v1", "runs"
#: The files of a ``ba2c train`` run folder (besides the checkpoint and tensorboard/).
RUN_FILES = (rf.CONFIG, rf.MODEL, rf.CURVE, rf.CURVE_PLOT, rf.METRICS, rf.EPISODES, rf.RECORD)
#: Settings of ``ba2c train`` that ``--resume`` applies (the run's own config.json decides
#: the rest).
RESUME_APPLIES = ("steps", "tensorboard", "wandb", "progress", "checkpoint_every")
#: BA2C's default updates between checkpoints (each algorithm has its own,
#: ``algorithms.AGENTS[name].checkpoint_every``, the default of ``--checkpoint-every``).
CHECKPOINT_EVERY = algorithms.AGENTS[algorithms.DEFAULT].checkpoint_every


def default_name(env: str, config: Any) -> str:
    """``<env>-<actor>-<critic>-s<seed>-<date>-<time>`` (BA2C), ``<env>-boac-s<seed>-...``
    (BOAC): the algorithm is the config's."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    part = algorithms.of_config(config).name_part(config)
    return f"{env}-{part}-s{config.seed}-{stamp}"


def run_identity(env: str, config: Any, total_steps: int, label: str) -> dict[str, Any]:
    """The ``run`` entry of a run's record (the algorithm is the config's): as a grid
    would describe the same run (the overrides are the fields that differ from the
    algorithm's defaults, the seed aside)."""
    algorithm = algorithms.of_config(config)
    defaults = algorithm.config_class().to_dict()
    overrides = {
        name: value
        for name, value in config.to_dict().items()
        if name != "seed" and value != defaults[name]
    }
    return {
        "label": label,
        "algorithm": algorithm.name,
        "env": env,
        "seed": config.seed,
        "steps": total_steps,
        "overrides": overrides,
    }


class _StopOnSignal:
    """SIGINT/SIGTERM ask the model to stop after the current update (it then writes a
    checkpoint); a second SIGINT interrupts at once. Once :meth:`saving` is called (the
    run's final files are being written), signals are only recorded in ``late_signal``:
    the files are finished first, so that a run never ends with half of them."""

    def __init__(self, model) -> None:
        self.model = model
        self.previous: dict[int, object] = {}
        self._saving = False
        self.late_signal: int | None = None

    def saving(self) -> None:
        self._saving = True

    def _handle(self, signum, frame) -> None:
        if self._saving:
            self.late_signal = signum
            print(
                f"\n{signal.Signals(signum).name}: writing the run's files first, then stopping",
                file=sys.stderr,
            )
            return
        if self.model.stop_requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        print(
            f"\n{signal.Signals(signum).name}: finishing the current update, then saving "
            "(Ctrl-C again to stop at once)",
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


def _resume_run(
    folder: Path, steps: int | None, tensorboard: bool, wandb: bool, refused: Sequence[str]
):
    """The checkpointed model of ``resume``, of the algorithm its config.json names (BA2C
    when it names none); refuses the flags it would ignore."""
    if refused:
        raise ValueError(
            f"--resume {folder} continues the run with its own settings (its config.json); "
            f"it cannot apply {', '.join(refused)}. Drop them (--steps, --tensorboard, "
            "--progress, --checkpoint-every and --wandb apply), or start a new run instead"
        )
    config_path, checkpoint = folder / rf.CONFIG, folder / rf.CHECKPOINT
    if not config_path.exists() or not checkpoint.exists():
        raise FileNotFoundError(
            f"cannot resume {folder}: it has no {rf.CHECKPOINT} and "
            "config.json (is it a run folder written by 'ba2c train'?)"
        )
    saved = rf.read_config(folder)
    algorithm = algorithms.of_run_config(saved, folder, "resume")
    model = algorithm.model_class.load(
        checkpoint, log_dir=folder, tensorboard=tensorboard, wandb=wandb
    )
    if model.env_id != saved["env"]:
        raise ValueError(
            f"{checkpoint} holds a model of {model.env_id!r} but {config_path} "
            f"names {saved['env']!r}; the run folder is inconsistent"
        )
    total = saved["total_steps"] if steps is None else steps
    if total > saved["total_steps"] and model.num_timesteps < total:
        rf.require_writable(folder, "--resume")
        rf.write_config(folder, saved["env"], total, rf.config_settings(saved), algorithm.name)
        print(
            f"--steps {total:,} raises the run's total from {saved['total_steps']:,} "
            f"(written to {config_path})"
        )
    return model, saved["env"], model.config, total


def _start_run(
    env: str | None,
    config: Any,
    steps: int | None,
    name: str | None,
    runs_dir: str | None,
    overwrite: bool,
    tensorboard: bool,
    wandb: bool,
):
    """A new run folder and model.

    The run is checked completely and its model built before anything of an old run is
    touched: only then does ``overwrite`` remove the old run's files (and its
    tensorboard/ folder)."""
    algorithm = algorithms.of_config(config)
    env = env if env is not None else DEFAULT_ENV
    name = name or default_name(env, config)
    parent = Path(runs_dir if runs_dir is not None else DEFAULT_RUNS_DIR)
    folder = parent / name
    if folder.exists() and not folder.is_dir():
        raise FileExistsError(
            f"{folder} exists and is not a run folder; choose another --name or --runs-dir"
        )
    old_run = folder.is_dir() and any(folder.iterdir())
    if old_run and not overwrite:
        raise FileExistsError(
            f"run folder {folder} already exists; choose another --name, "
            f"pass --overwrite, or continue it with --resume {folder}"
        )
    rf.require_writable(folder if old_run else parent, "--runs-dir")
    model = algorithm.model_class(
        env, config=config, log_dir=folder, tensorboard=tensorboard, wandb=wandb
    )
    # the new run has started: only now does the old one go
    folder.mkdir(parents=True, exist_ok=True)
    if old_run:
        for leftover in (*RUN_FILES, rf.CHECKPOINT):
            (folder / leftover).unlink(missing_ok=True)
        shutil.rmtree(folder / "tensorboard", ignore_errors=True)
    total = steps if steps is not None else algorithm.default_steps(config)
    rf.write_config(folder, env, total, config.to_dict(), algorithm.name)
    return folder, model, env, total


def write_run_files(
    folder: Path, model, env_id: str, total: int, seconds: float, resumed_at: int
) -> None:
    """The run folder's results after training: model, curve (CSV and plot), episodes and,
    last, the record."""
    config = model.config
    algorithm = algorithms.of_config(config)
    model.save(folder / rf.MODEL)
    rf.write_curve(folder, model.curve)
    details = algorithm.details(config)
    rf.write_curve_plot(
        folder,
        model.curve,
        f"{algorithm.title} on {env_id} ({details + ', ' if details else ''}seed {config.seed})",
    )
    rf.write_episodes(folder, model.episodes)
    from .experiments.runner import RunSpec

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
            "extra": {"resumed_at": resumed_at},
        },
    )


def train(
    *,
    config_changes: dict[str, Any],
    env: str | None = None,
    steps: int | None = None,
    name: str | None = None,
    runs_dir: str | None = None,
    overwrite: bool = False,
    tensorboard: bool = True,
    wandb: bool = False,
    progress: bool = True,
    checkpoint_every: int | None = None,
    resume: str | None = None,
    refused: Sequence[str] = (),
    algorithm: str = algorithms.DEFAULT,
) -> int:
    """Train a new run of ``algorithm`` (``config_changes``: the fields of its config that
    differ from the defaults; a field of another algorithm's config is an error naming it)
    or continue the run in folder ``resume`` with the run's own algorithm and settings
    (``refused``: the flags given that a resume cannot apply; not empty is an error).
    ``checkpoint_every``: updates between checkpoints (None: the algorithm's default; 0:
    none). Prints what it does; returns the exit code (0 done, 130 stopped)."""
    if checkpoint_every is not None and checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every {checkpoint_every}: must be >= 0")
    if steps is not None and steps < 1:
        raise ValueError(f"--steps {steps}: must be >= 1")
    if resume:
        folder = Path(resume)
        model, env_id, config, total = _resume_run(folder, steps, tensorboard, wandb, refused)
    else:
        agent = algorithms.get(algorithm)
        foreign = algorithms.foreign_settings(agent, list(config_changes))
        if foreign:
            raise ValueError(foreign)
        config = agent.config_class().replace(**config_changes)
        folder, model, env_id, total = _start_run(
            env, config, steps, name, runs_dir, overwrite, tensorboard, wandb
        )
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
    print(f"Run folder: {folder}")
    if checkpoint_every and not model.resumes_exactly:
        print(f"Note: {model.resume_guarantee.describe(env_id)}")
    started = time.perf_counter()
    checkpoint = folder / rf.CHECKPOINT if checkpoint_every else None
    guard = _StopOnSignal(model)
    try:
        with guard:
            model.learn(
                total_timesteps=remaining,
                progress_bar=progress,
                checkpoint_path=checkpoint,
                checkpoint_every=checkpoint_every or 1,
            )
            guard.saving()
            write_run_files(folder, model, env_id, total, time.perf_counter() - started, resumed_at)
    except KeyboardInterrupt:
        model.close()
        where = f"; the last checkpoint is in {checkpoint}" if checkpoint else ""
        print(
            f"Interrupted at once{where}. Continue with: ba2c train --resume {folder}",
            file=sys.stderr,
        )
        return 130
    except BaseException:
        if checkpoint is not None and checkpoint.exists():
            print(
                f"Training failed; the last checkpoint is in {checkpoint}. Continue with: "
                f"ba2c train --resume {folder}",
                file=sys.stderr,
            )
        model.close()
        raise
    model.close()
    elapsed = time.perf_counter() - started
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

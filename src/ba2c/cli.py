"""The ``ba2c`` command: train, evaluate and render BA2C agents.

``ba2c train`` with no arguments trains Pendulum-v1 with the paper's defaults (256 envs,
1000 updates, FG-BNN actor and critic) and writes everything to ``runs/<name>/``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import shlex
import shutil
import signal
import sys
import time
import typing
from pathlib import Path

import numpy as np

from .agent.config import BA2CConfig, field_docs
from .files import atomic_path, atomic_text, write_atomically

RUN_FILES = ("config.json", "model.zip", "curve.csv", "curve.png", "metrics.csv", "episodes.csv")
CHECKPOINT = "checkpoint.zip"
DEFAULT_ENV, DEFAULT_N_ENVS, DEFAULT_SEED, DEFAULT_RUNS_DIR = "Pendulum-v1", 256, 0, "runs"
#: Flags of ``ba2c train`` that ``--resume`` applies (the run's own config.json decides the rest).
RESUME_APPLIES = ("steps", "tensorboard", "wandb", "progress", "checkpoint_every")


# ---------------------------------------------------------------------------- folders
def _require_writable(folder: Path, flag: str, given: object = None) -> None:
    """Create ``folder`` (and its parents) and check that a file can be written in it, so
    that a read-only or uncreatable folder is a one-line error before any work is done.
    ``given``: the value of ``flag`` as the user wrote it (default: ``folder``)."""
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


# ---------------------------------------------------------------------------- arguments
def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per :class:`BA2CConfig` field, with its default and documentation."""
    docs = field_docs()
    hints = typing.get_type_hints(BA2CConfig)
    group = parser.add_argument_group("BA2C configuration (defaults: paper Table 1, spec §2)")
    for field in dataclasses.fields(BA2CConfig):
        if field.name in ("extra", "num_batches", "n_envs", "seed"):
            continue
        default = field.default
        help_text = f"{docs.get(field.name, '')} (default: {default})"
        hint = hints[field.name]
        if hint is bool:
            group.add_argument(
                _flag(field.name),
                action=argparse.BooleanOptionalAction,
                default=None,
                help=help_text,
            )
        elif typing.get_origin(hint) is typing.Literal:
            group.add_argument(
                _flag(field.name), choices=typing.get_args(hint), default=None, help=help_text
            )
        elif field.name == "hidden_sizes":
            group.add_argument(
                _flag(field.name),
                type=int,
                nargs="+",
                default=None,
                metavar="WIDTH",
                help=help_text,
            )
        elif field.name == "curve_base":
            group.add_argument(_flag(field.name), type=float, default=None, help=help_text)
        else:
            group.add_argument(_flag(field.name), type=type(default), default=None, help=help_text)


def _config_from_args(args: argparse.Namespace) -> BA2CConfig:
    changes = {}
    for field in dataclasses.fields(BA2CConfig):
        value = getattr(args, field.name, None)
        if value is not None:
            changes[field.name] = tuple(value) if field.name == "hidden_sizes" else value
    return BA2CConfig().replace(**changes)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ba2c",
        description="Bayesian Advantage Actor Critic: continuous control with Bayesian "
        "neural networks trained by expectation propagation.",
        epilog="Run 'ba2c <command> --help' for the options of a command.",
    )
    commands = parser.add_subparsers(dest="command", metavar="command", required=True)

    train = commands.add_parser(
        "train",
        help="train an agent (default: Pendulum-v1 with the paper's settings)",
        description="Train BA2C and write the run to RUNS_DIR/NAME: config.json, model.zip, "
        "curve.csv and curve.png (the paper's learning curve), metrics.csv (per-"
        "update metrics), episodes.csv, checkpoint.zip and TensorBoard logs. Ctrl-C or "
        "SIGTERM finishes the current update, saves and stops; --resume continues.",
    )
    train.add_argument(
        "--env", default=None, help=f"Gymnasium environment id (default: {DEFAULT_ENV})"
    )
    train.add_argument(
        "--steps",
        type=int,
        default=None,
        help="env steps over all environments (default: 1000 updates x n-envs)",
    )
    train.add_argument(
        "--n-envs", type=int, default=None,
        help=f"environments = batch size (default: {DEFAULT_N_ENVS})"
    )
    train.add_argument(
        "--seed", type=int, default=None,
        help=f"seed of agent and environments (default: {DEFAULT_SEED})"
    )
    train.add_argument(
        "--name", default=None, help="run name (default: <env>-<actor>-<critic>-s<seed>-<time>)"
    )
    train.add_argument(
        "--runs-dir", default=None, help=f"folder that holds the runs (default: {DEFAULT_RUNS_DIR})"
    )
    train.add_argument(
        "--overwrite", action="store_true", help="replace an existing run folder of the same name"
    )
    train.add_argument(
        "--tensorboard",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write TensorBoard logs (default: on)",
    )
    train.add_argument(
        "--wandb", action="store_true", help="log to Weights & Biases (offline unless logged in)"
    )
    train.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="show a progress bar (default: on)",
    )
    train.add_argument(
        "--checkpoint-every",
        type=int,
        default=50,
        metavar="K",
        help="write the complete training state to checkpoint.zip every K updates, on "
        "SIGINT/SIGTERM and at the end; 0 disables (default: %(default)s)",
    )
    train.add_argument(
        "--resume",
        metavar="RUN",
        default=None,
        help="continue the run in folder RUN from its last checkpoint (its config is used; "
        "--steps may raise the total; --tensorboard, --progress, --checkpoint-every and "
        "--wandb apply; other flags are refused)",
    )
    _add_config_flags(train)
    train.set_defaults(handler=cmd_train)

    evaluate = commands.add_parser(
        "eval",
        help="mean and std of episode returns of a trained run",
        description="Run N episodes with the deterministic (mean) policy and N with the "
        "stochastic (exploration) policy, and print mean and std of the returns.",
    )
    evaluate.add_argument("run", help="run folder (or its model.zip)")
    evaluate.add_argument(
        "--episodes", type=int, default=10, help="episodes per policy (default: %(default)s)"
    )
    evaluate.add_argument(
        "--seed", type=int, default=12345, help="seed of the episodes (default: %(default)s)"
    )
    evaluate.set_defaults(handler=cmd_eval)

    render = commands.add_parser(
        "render",
        help="write a video of a trained agent (headless)",
        description="Render episodes of the deterministic policy to an .mp4 or .gif file. "
        "MuJoCo renders with MUJOCO_GL=egl unless set otherwise.",
    )
    render.add_argument("run", help="run folder (or its model.zip)")
    render.add_argument("--out", required=True, help="output file, .mp4 or .gif")
    render.add_argument(
        "--episodes", type=int, default=1, help="episodes to record (default: %(default)s)"
    )
    render.add_argument(
        "--max-steps", type=int, default=1000, help="frames per episode (default: %(default)s)"
    )
    render.add_argument(
        "--fps", type=int, default=30, help="frames per second (default: %(default)s)"
    )
    render.add_argument(
        "--seed", type=int, default=0, help="seed of the episodes (default: %(default)s)"
    )
    render.add_argument(
        "--stochastic", action="store_true", help="sample actions instead of using the mean"
    )
    render.set_defaults(handler=cmd_render)

    experiment = commands.add_parser(
        "experiment", help="list or run the paper's experiments (resumable grids)",
        description="The paper's experiments as named grids of configurations x environments "
        "x seeds. Finished runs are never run twice; an interrupted grid continues where it "
        "stopped (BA2C runs from their last checkpoint).")
    actions = experiment.add_subparsers(dest="action", metavar="action", required=True)
    listing = actions.add_parser("list", help="the available experiments")
    listing.set_defaults(handler=cmd_experiment_list)
    run = actions.add_parser("run", help="run (or continue) an experiment grid",
                             description="Run every unfinished run of experiment NAME (a "
                             "built-in name or a .toml/.json spec file) and store the "
                             "results in RESULTS/runs/.")
    run.add_argument("name", help="experiment name (see 'ba2c experiment list') or spec file")
    run.add_argument("--seeds", type=int, default=None, help="seeds per configuration "
                     "(default: the experiment's, 5 for the paper's)")
    run.add_argument("--steps", type=int, default=None,
                     help="env steps per run (default: the experiment's)")
    run.add_argument("--workers", type=int, default=1,
                     help="local worker processes (default: %(default)s)")
    run.add_argument("--ray-address", default=None, metavar="ADDR",
                     help="run each run as a Ray task: 'auto', 'ray://host:port', or 'local' "
                     "for a Ray instance on this machine")
    run.add_argument("--results", default="results",
                     help="results folder (default: %(default)s)")
    run.add_argument("--progress-every", type=float, default=60.0, metavar="SECONDS",
                     help="print a progress line of each running run (steps, curve value) "
                     "and, with several workers, of the grid at most every SECONDS; 0 turns "
                     "them off (default: %(default)s)")
    run.set_defaults(handler=cmd_experiment_run)

    report = commands.add_parser(
        "report", help="Markdown/HTML report of finished experiments",
        description="Figures (PNG, PDF), tables (steps to levels, curve at fixed steps, IQM "
        "with stratified-bootstrap CIs, probability of improvement) and a claims check of "
        "the paper, for the finished runs of the named experiments.")
    report.add_argument("names", nargs="*", help="experiments (default: every experiment "
                        "with finished runs)")
    report.add_argument("--results", default="results",
                        help="results folder (default: %(default)s)")
    report.add_argument("--out", default=None,
                        help="output folder (default: RESULTS/report)")
    report.add_argument("--seeds", type=int, default=None, help="as given to experiment run")
    report.add_argument("--steps", type=int, default=None, help="as given to experiment run")
    report.set_defaults(handler=cmd_report)
    return parser


def cmd_experiment_list(args: argparse.Namespace) -> int:
    from .experiments.specs import EXPERIMENTS

    for spec in EXPERIMENTS.values():
        envs = spec.envs[0] if len(spec.envs) == 1 else f"{len(spec.envs)} environments"
        print(f"{spec.name:<7} {spec.title}")
        print(f"        {len(spec.variants)} configurations x {envs} x {spec.seeds} seeds, "
              f"{spec.steps:,} steps: " + "; ".join(v.label for v in spec.variants))
    return 0


def _grid_flags(args: argparse.Namespace) -> str:
    """The --seeds/--steps/--results flags of an experiment command, to repeat in hints."""
    flags = [f"--{name} {value}" for name, value in (("seeds", args.seeds),
                                                    ("steps", args.steps))
             if value is not None]
    if args.results != "results":
        flags.append(f"--results {shlex.quote(args.results)}")
    return "".join(" " + flag for flag in flags)


def _check_grid_args(args: argparse.Namespace) -> None:
    """--seeds, --steps (and --workers) of 'experiment run' / 'report' must be >= 1."""
    for name in ("seeds", "steps", "workers"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise ValueError(f"--{name} {value}: must be >= 1")
    if getattr(args, "progress_every", 0) < 0:
        raise ValueError(f"--progress-every {args.progress_every}: must be >= 0 (0 turns the "
                         "progress lines off)")


def cmd_experiment_run(args: argparse.Namespace) -> int:
    from .experiments.runner import GridInterruptedError, expand, run_grid
    from .experiments.specs import get_spec

    _check_grid_args(args)
    spec = get_spec(args.name)
    runs = expand(spec, args.seeds, args.steps)
    results = Path(args.results)
    _require_writable(results, "--results")
    where = (f"Ray at {args.ray_address}" if args.ray_address else
             f"{args.workers} local worker(s)")
    print(f"{spec.name}: {len(runs)} runs on {where}; results in {results}/runs/")
    # the same command continues the grid; a spec file is named by its path
    again = f"{shlex.quote(args.name)}{_grid_flags(args)}"
    started = time.perf_counter()
    try:
        counts = run_grid(runs, results, workers=args.workers, ray_address=args.ray_address,
                          progress_every=args.progress_every or None)
    except GridInterruptedError as stop:
        print(f"{spec.name}: interrupted; {stop.counts['ran']} runs finished in this call "
              f"and every finished run is stored in {results}/runs/ (unfinished BA2C runs "
              "keep their last checkpoint). Continue with: ba2c experiment run "
              f"{again}" + (f" --ray-address {args.ray_address}" if args.ray_address else
                            f" --workers {args.workers}" if args.workers != 1 else ""),
              file=sys.stderr)
        return 130
    print(f"{spec.name}: ran {counts['ran']}, skipped {counts['skipped']} finished, in "
          f"{time.perf_counter() - started:.0f} s. Report: ba2c report {again}")
    if counts["failed"]:
        print(f"{spec.name}: {counts['failed']} runs failed (see the lines above and the "
              f"error.txt in their folders); they are not finished: fix the cause and run "
              f"'ba2c experiment run {again}' again", file=sys.stderr)
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from .experiments.report import write_report
    from .experiments.runner import expand, is_finished
    from .experiments.specs import EXPERIMENTS, get_spec

    _check_grid_args(args)
    results = Path(args.results)
    names = args.names or [name for name, spec in EXPERIMENTS.items()
                           if any(is_finished(results, r)
                                  for r in expand(spec, args.seeds, args.steps))]
    if not names:
        raise FileNotFoundError(f"no finished experiment runs in {results}: run "
                                "'ba2c experiment run NAME' first")
    for name in names:
        get_spec(name)
    out = Path(args.out) if args.out else results / "report"
    _require_writable(out, "--out" if args.out else "--results")
    path = write_report(names, results, out, args.seeds, args.steps)
    print(f"Wrote {path} and {path.with_suffix('.html')} ({', '.join(names)})")
    return 0


# ---------------------------------------------------------------------------- train
def _default_name(env: str, config: BA2CConfig) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return f"{env}-{config.actor}-{config.critic}-s{config.seed}-{stamp}"


def write_curve_files(folder: Path, curve: np.ndarray, title: str) -> None:
    """``curve.csv`` (one row per env step) and ``curve.png``."""
    with atomic_text(folder / "curve.csv", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["env_step", "curve"])
        writer.writerows(zip(range(1, len(curve) + 1), np.round(curve, 8).tolist(), strict=True))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4))
    axis.plot(np.arange(1, len(curve) + 1), curve, color="tab:blue", label="BA2C")
    axis.set_xlabel("environment steps")
    axis.set_ylabel("learning curve (EMA of rewards)")
    axis.set_title(title)
    axis.grid(alpha=0.3)
    axis.legend()
    figure.tight_layout()
    with atomic_path(folder / "curve.png") as temp:
        figure.savefig(temp, dpi=120)
    plt.close(figure)


def write_episodes(folder: Path, episodes: list[tuple[int, float, int]]) -> None:
    with atomic_text(folder / "episodes.csv", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["env_step", "return", "length"])
        writer.writerows(episodes)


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
            print(f"\n{signal.Signals(signum).name}: writing the run's files first, then "
                  "stopping", file=sys.stderr)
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


def _given_flags(args: argparse.Namespace) -> list[str]:
    """The flags of ``ba2c train`` given on the command line that --resume cannot apply."""
    given = [_flag(name) for name in ("env", "n_envs", "seed", "name", "runs_dir")
             if getattr(args, name) is not None]
    if args.overwrite:
        given.append("--overwrite")
    given += [_flag(field.name) for field in dataclasses.fields(BA2CConfig)
              if field.name not in ("n_envs", "seed")
              and getattr(args, field.name, None) is not None]
    return given


def _read_run_config(folder: Path) -> dict:
    """``config.json`` of a run folder, with a one-line error naming the file and the bad
    or missing key."""
    path = folder / "config.json"
    fix = "restore it from a backup, or start a new run (ba2c train --name ...)"
    try:
        saved = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot resume {folder}: cannot read {path}: "
                         f"{getattr(error, 'strerror', None) or error}; {fix}") from error
    except json.JSONDecodeError as error:
        raise ValueError(f"cannot resume {folder}: {path} is not valid JSON ({error}); "
                         f"{fix}") from error
    if not isinstance(saved, dict):
        raise ValueError(f"cannot resume {folder}: {path} holds {type(saved).__name__}, "
                         f"expected a JSON object; {fix}")
    for key, kind in (("env", str), ("total_steps", int)):
        if key not in saved:
            raise ValueError(f"cannot resume {folder}: {path} has no {key!r} key; {fix}")
        if not isinstance(saved[key], kind) or isinstance(saved[key], bool):
            raise ValueError(f"cannot resume {folder}: {path} has {key}={saved[key]!r}, "
                             f"expected {'a string' if kind is str else 'an integer'}; {fix}")
    return saved


def _resume_run(args: argparse.Namespace):
    """The checkpointed model of ``--resume``; refuses flags it would ignore."""
    from .agent.ba2c import BA2C

    folder = Path(args.resume)
    refused = _given_flags(args)
    if refused:
        raise ValueError(
            f"--resume {folder} continues the run with its own settings (its config.json); "
            f"it cannot apply {', '.join(refused)}. Drop them (--steps, --tensorboard, "
            "--progress, --checkpoint-every and --wandb apply), or start a new run instead"
        )
    config_path, checkpoint = folder / "config.json", folder / CHECKPOINT
    if not config_path.exists() or not checkpoint.exists():
        raise FileNotFoundError(
            f"cannot resume {folder}: it has no {CHECKPOINT} and "
            "config.json (is it a run folder written by 'ba2c train'?)"
        )
    saved = _read_run_config(folder)
    model = BA2C.load(checkpoint, log_dir=folder, tensorboard=args.tensorboard, wandb=args.wandb)
    if model.env_id != saved["env"]:
        raise ValueError(
            f"{checkpoint} holds a model of {model.env_id!r} but {config_path} "
            f"names {saved['env']!r}; the run folder is inconsistent"
        )
    total = saved["total_steps"] if args.steps is None else args.steps
    if total > saved["total_steps"] and model.num_timesteps < total:
        _require_writable(folder, "--resume")
        write_atomically(config_path, json.dumps({**saved, "total_steps": total},
                                                       indent=2))
        print(f"--steps {total:,} raises the run's total from {saved['total_steps']:,} "
              f"(written to {config_path})")
    return folder, model, saved["env"], model.config, total


def _start_run(args: argparse.Namespace):
    """A new run folder and model, or the checkpointed model of ``--resume``.

    A new run is checked completely (config values, environment id, writable folder) and
    its model built before anything of an old run is touched: only then does
    ``--overwrite`` remove the old run's files (and its tensorboard/ folder)."""
    from .agent.ba2c import BA2C

    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps {args.steps}: must be >= 1")
    if args.resume:
        return _resume_run(args)
    env = args.env if args.env is not None else DEFAULT_ENV
    config = _config_from_args(args).replace(
        n_envs=args.n_envs if args.n_envs is not None else DEFAULT_N_ENVS,
        seed=args.seed if args.seed is not None else DEFAULT_SEED)
    name = args.name or _default_name(env, config)
    runs_dir = Path(args.runs_dir if args.runs_dir is not None else DEFAULT_RUNS_DIR)
    folder = runs_dir / name
    if folder.exists() and not folder.is_dir():
        raise FileExistsError(f"{folder} exists and is not a run folder; choose another "
                              "--name or --runs-dir")
    old_run = folder.is_dir() and any(folder.iterdir())
    if old_run and not args.overwrite:
        raise FileExistsError(
            f"run folder {folder} already exists; choose another --name, "
            f"pass --overwrite, or continue it with --resume {folder}"
        )
    _require_writable(folder if old_run else runs_dir, "--runs-dir")
    model = BA2C(env, config=config, log_dir=folder, tensorboard=args.tensorboard,
                 wandb=args.wandb)
    # the new run has started: only now does the old one go
    folder.mkdir(parents=True, exist_ok=True)
    if old_run:
        for leftover in (*RUN_FILES, CHECKPOINT):
            (folder / leftover).unlink(missing_ok=True)
        shutil.rmtree(folder / "tensorboard", ignore_errors=True)
    total = args.steps if args.steps is not None else config.num_batches * config.n_envs
    write_atomically(folder / "config.json", json.dumps(
        {"env": env, "total_steps": total, **config.to_dict()}, indent=2))
    return folder, model, env, config, total


def cmd_train(args: argparse.Namespace) -> int:
    if args.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every {args.checkpoint_every}: must be >= 0")
    folder, model, env_id, config, total = _start_run(args)
    if args.resume and model.num_timesteps >= total:
        model.close()
        print(f"{folder} is complete: it has {model.num_timesteps:,} steps of the {total:,} "
              f"asked for, so there is nothing to do and the run is left as it is. Pass a "
              f"larger --steps (more than {model.num_timesteps}) to continue it.")
        return 0
    remaining = max(0, total - model.num_timesteps)
    verb = f"Resuming at step {model.num_timesteps:,} of" if args.resume else "Training"
    print(
        f"{verb} BA2C ({config.actor} actor, {config.critic} critic) on {env_id}: "
        f"{total:,} steps with {config.n_envs} envs, seed {config.seed}"
    )
    print(f"Run folder: {folder}")
    if args.checkpoint_every and not model.resumes_exactly:
        print(f"Note: {model.resume_guarantee.describe(env_id)}")
    started = time.perf_counter()
    checkpoint = folder / CHECKPOINT if args.checkpoint_every else None
    guard = _StopOnSignal(model)
    try:
        with guard:
            model.learn(
                total_timesteps=remaining,
                progress_bar=args.progress,
                checkpoint_path=checkpoint,
                checkpoint_every=args.checkpoint_every or 1,
            )
            guard.saving()
            model.save(folder / "model.zip")
            write_curve_files(
                folder,
                model.curve,
                f"BA2C on {env_id} ({config.actor}/{config.critic}, seed {config.seed})",
            )
            write_episodes(folder, model.episodes)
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
        + ", ".join(name for name in (*RUN_FILES, CHECKPOINT) if (folder / name).exists())
        + (", tensorboard/" if (folder / "tensorboard").exists() else "")
    )
    if stopped:
        print(f"Continue with: ba2c train --resume {folder}")
    if guard.late_signal is not None:
        print(f"{signal.Signals(guard.late_signal).name} came while the run's files were "
              "written; they were finished first and are complete.", file=sys.stderr)
        return 130
    return 130 if stopped else 0


# ---------------------------------------------------------------------------- eval / render
def _model_path(run: str) -> Path:
    path = Path(run)
    if path.is_dir():
        path = path / "model.zip"
    if not path.exists():
        raise FileNotFoundError(
            f"no trained model at {path}: give a run folder written by "
            "'ba2c train' (it holds model.zip) or the model file itself"
        )
    return path


def run_episodes(
    model,
    env,
    episodes: int,
    seed: int,
    deterministic: bool,
    frames: list | None = None,
    max_steps: int | None = None,
) -> list[float]:
    """Returns of ``episodes`` full episodes of ``model`` in ``env``."""
    rng = np.random.default_rng(seed)
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, done, steps = 0.0, False, 0
        while not done:
            action, _ = model.predict(obs, deterministic=deterministic, rng=rng)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated or (max_steps is not None and steps >= max_steps)
            if frames is not None:
                frames.append(env.render())
        returns.append(total)
    return returns


def _require_positive(args: argparse.Namespace, *names: str) -> None:
    for name in names:
        value = getattr(args, name)
        if value < 1:
            raise ValueError(f"{_flag(name)} {value}: must be >= 1")


def cmd_eval(args: argparse.Namespace) -> int:
    from .agent.ba2c import BA2C
    from .agent.envs import make_env

    _require_positive(args, "episodes")
    model = BA2C.load(_model_path(args.run))
    env = make_env(model.env_source)
    print(
        f"{model.env_id}: {args.episodes} episodes per policy "
        f"(model trained for {model.num_timesteps:,} steps)"
    )
    for label, deterministic in (("deterministic", True), ("stochastic", False)):
        returns = np.array(run_episodes(model, env, args.episodes, args.seed, deterministic))
        print(
            f"  {label:<13} return {returns.mean():10.2f} +- {returns.std():.2f} "
            f"(min {returns.min():.2f}, max {returns.max():.2f})"
        )
    env.close()
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")  # headless: no ALSA messages
    from .agent.ba2c import BA2C
    from .agent.envs import make_env

    out = Path(args.out)
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out {out}: the file must end in .mp4 or .gif")
    _require_positive(args, "episodes", "max_steps", "fps")
    _require_writable(out.parent, "--out", args.out)
    model = BA2C.load(_model_path(args.run))
    if model.env_id is None:
        raise ValueError(
            "this run was trained on an environment factory; render it from "
            "Python with the same factory"
        )
    env = make_env(model.env_id, render_mode="rgb_array")
    frames: list = []
    returns = run_episodes(
        model, env, args.episodes, args.seed, not args.stochastic, frames, args.max_steps
    )
    env.close()
    import imageio.v2 as imageio

    with atomic_path(out) as temp:
        if out.suffix.lower() == ".gif":
            imageio.mimsave(temp, frames, duration=1000 / args.fps, loop=0)
        else:
            imageio.mimsave(temp, frames, fps=args.fps, macro_block_size=1)
    print(
        f"Wrote {out}: {len(frames)} frames, episode returns "
        + ", ".join(f"{r:.2f}" for r in returns)
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ba2c`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except (ValueError, FileNotFoundError, FileExistsError, ImportError, RuntimeError) as error:
        print(f"ba2c {args.command}: error: {error}", file=sys.stderr)
        return 2
    except ConnectionError as error:  # e.g. no Ray cluster at --ray-address
        print(f"ba2c {args.command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a file or folder the command cannot read or write
        where = f": {error.filename}" if error.filename else ""
        print(f"ba2c {args.command}: error: {error.strerror or error}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ba2c {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

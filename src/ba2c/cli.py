"""The ``ba2c`` command: it parses the command line and calls the module that does the job.

========================  ==============================================================
``ba2c train``            :func:`ba2c.training.train`
``ba2c eval``             :func:`ba2c.evaluation.evaluate`
``ba2c render``           :func:`ba2c.evaluation.render`
``ba2c experiment ...``   :mod:`ba2c.experiments.commands` (list, run, status, add, export)
``ba2c report``           :func:`ba2c.experiments.commands.write_report_command`
========================  ==============================================================

The configuration flags of ``ba2c train`` are built from the config dataclasses of the
algorithms themselves (:data:`ba2c.algorithms.AGENTS`: :class:`BA2CConfig`, and
:class:`BOACConfig` for ``--algo boac``): one flag per field of any of them, its type,
choices and help text taken from the field's annotation and documentation, its default(s)
shown from the dataclass(es). A new field is then a flag without touching this module, and
no default is written twice (a flag left out is not passed on, so the dataclass's default
applies). A flag of a field the chosen algorithm's config does not have is an error naming
the flag and the algorithm.

Errors: a user's mistake (a :class:`ba2c.errors.UsageError`: a bad value, a missing or
unwritable file, an unknown environment, a run another process holds, a missing optional
library), and what the system says of a full disk or a read-only folder, is one line naming
the problem and the fix, exit code 2 (a bad flag value too, without argparse's usage
block). Anything else is a bug, whatever its type (a ``ValueError`` too): its traceback is
written to a log file whose path the one-line message names (exit code 1). ``--debug``
shows the traceback of every error instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import sys
import tempfile
import threading
import time
import traceback
import typing
from pathlib import Path

from . import algorithms, evaluation, training
from .agent.config import field_docs
from .errors import UsageError
from .experiments.commands import (
    DEFAULT_RESULTS,
    GridOptions,
    add_run,
    experiment_status,
    export_command,
    list_experiments,
    run_experiment,
    write_report_command,
)
from .files import write_atomically
from .training import DEFAULT_ENV, DEFAULT_RUNS_DIR, RESUME_APPLIES

#: Config fields without a flag: ``extra`` is free-form, ``num_batches`` is ``--steps``.
_NOT_FLAGS = ("extra", "num_batches")
#: Exceptions of the environment rather than of ba2c, by the module that defines them
#: (imported only when that module ran): one line, like a :class:`UsageError`.
ENVIRONMENT_ERRORS = (
    ("ba2c.fg.network", "NumericalHealthError"),
    ("ba2c.agent.env_state", "EnvStateError"),
    ("ba2c.agent.envs", "EnvironmentFaultError"),
)
#: What the system says about a file that no fix in ba2c can change, and what the user
#: can do about it: one line naming the file and the fix.
OS_ERRORS = {
    errno.ENOSPC: "free space on that disk (or choose a folder on another one) and run "
    "again; a run continues from its last checkpoint with 'ba2c train --resume'",
    errno.EDQUOT: "free space within your quota (or choose a folder elsewhere) and run "
    "again; a run continues from its last checkpoint with 'ba2c train --resume'",
    errno.EROFS: "the file system is read-only: choose a writable folder",
    errno.EACCES: "check the permissions, or choose a folder you can write",
    errno.EPERM: "check the permissions, or choose a folder you can write",
    errno.EIO: "the disk reported an I/O error: check it, then run again",
}


# ---------------------------------------------------------------------------- arguments
class _Parser(argparse.ArgumentParser):
    """argparse's parser with its errors as one line naming the problem and where the
    options are listed (not the whole usage block first); exit code 2 as argparse's."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _optional(kind: type, field: dataclasses.Field) -> typing.Callable[[str], typing.Any]:
    """The flag type of a field ``kind | None`` whose default is None: ``none`` (any case)
    gives that default, as the flag's help shows it."""

    def parse(text: str) -> typing.Any:
        if text.strip().lower() == "none" and field.default is None:
            return None
        return kind(text)

    parse.__name__ = kind.__name__  # argparse names the type in its error
    return parse


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _config_fields() -> dict[str, list[tuple[algorithms.Algorithm, dataclasses.Field]]]:
    """Every config field of any algorithm (without :data:`_NOT_FLAGS`), in the order of
    the algorithms and their fields, with the algorithms that have it."""
    fields: dict[str, list[tuple[algorithms.Algorithm, dataclasses.Field]]] = {}
    for algorithm in algorithms.AGENTS.values():
        for field in dataclasses.fields(algorithm.config_class):
            if field.name not in _NOT_FLAGS:
                fields.setdefault(field.name, []).append((algorithm, field))
    return fields


def _flag_options(
    hint: typing.Any, field: dataclasses.Field | None = None
) -> dict[str, typing.Any]:
    """argparse options of a flag for a field annotated ``hint``."""
    if hint is bool:
        return {"action": argparse.BooleanOptionalAction}
    if typing.get_origin(hint) is typing.Literal:
        return {"choices": typing.get_args(hint)}
    if typing.get_origin(hint) is tuple:  # tuple[int, ...]
        return {"type": typing.get_args(hint)[0], "nargs": "+", "metavar": "WIDTH"}
    arguments = [arg for arg in typing.get_args(hint) if arg is not type(None)]
    if arguments:  # X | None: the flag gives an X (or "none", when that is the default)
        if field is not None and type(None) in typing.get_args(hint):
            return {"type": _optional(arguments[0], field)}
        return {"type": arguments[0]}
    return {"type": hint}


def _add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per field of the algorithms' configs, with its documentation and default
    (each algorithm's where they differ), grouped by the algorithms that have it."""
    agents = list(algorithms.AGENTS.values())
    docs = {algorithm.name: field_docs(algorithm.config_class) for algorithm in agents}
    hints = {algorithm.name: typing.get_type_hints(algorithm.config_class) for algorithm in agents}
    groups: dict[tuple[str, ...], argparse._ArgumentGroup] = {}
    for name, owners in _config_fields().items():
        key = tuple(algorithm.name for algorithm, _ in owners)
        if key not in groups:
            if len(key) == len(agents):
                title = (
                    "configuration of every algorithm (defaults: BA2C's, paper Table 1; "
                    "another algorithm's where it differs)"
                )
            else:
                titles = " and ".join(algorithms.AGENTS[n].title for n in key)
                title = f"{titles} only ({', '.join(f'--algo {n}' for n in key)})"
            groups[key] = parser.add_argument_group(title)
        first, field = owners[0]
        defaults = [f"{field.default}"] + [
            f"{algorithm.title}: {other.default}"
            for algorithm, other in owners[1:]
            if other.default != field.default
        ]
        help_text = f"{docs[first.name].get(name, '')} (default: {'; '.join(defaults)})"
        options = _flag_options(hints[first.name][name], field)
        if name == "preset":
            help_text += "; " + _preset_list(agents)
            presets = sorted({p for a in agents for p in a.config_class.PRESETS})
            if presets:
                options["choices"] = presets
        groups[key].add_argument(_flag(name), default=None, help=help_text, **options)


def _preset_list(agents: list[algorithms.Algorithm]) -> str:
    """Each algorithm's presets with their settings, for ``--preset``'s help."""
    parts = []
    for algorithm in agents:
        for preset, settings in algorithm.config_class.PRESETS.items():
            values = ", ".join(f"{_flag(k)} {v}" for k, v in settings.items())
            parts.append(f"{algorithm.title} '{preset}': {values}")
    return "; ".join(parts) if parts else "no presets are defined yet"


def _config_changes(args: argparse.Namespace) -> dict[str, typing.Any]:
    """The configuration fields given on the command line."""
    changes = {}
    for name in _config_fields():
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = tuple(value) if isinstance(value, list) else value
    return changes


def _refused_by_resume(args: argparse.Namespace) -> list[str]:
    """The flags of ``ba2c train`` given on the command line that --resume cannot apply."""
    given = [
        _flag(name)
        for name in ("algo", "env", "n_envs", "seed", "name", "runs_dir")
        if getattr(args, name) is not None
    ]
    if args.overwrite:
        given.append("--overwrite")
    given += [
        _flag(name)
        for name in _config_fields()
        if name not in ("n_envs", "seed", *RESUME_APPLIES) and getattr(args, name, None) is not None
    ]
    return given


def _debug_flag() -> argparse.ArgumentParser:
    """``--debug``, accepted before and after the command's name."""
    parent = _Parser(add_help=False)
    parent.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show the full traceback of any error",
    )
    return parent


def _add_train(commands, common) -> None:
    ba2c, boac = algorithms.AGENTS["ba2c"], algorithms.AGENTS["boac"]
    defaults = ba2c.config_class()
    train = commands.add_parser(
        "train",
        parents=[common],
        help="train an agent (default: BA2C on Pendulum-v1 with the paper's settings)",
        description="Train BA2C (or BOAC, --algo boac) and write the run to RUNS_DIR/NAME: "
        "config.json, model.zip, "
        "curve.csv and curve.png (the paper's learning curve), metrics.csv (per-"
        "update metrics), episodes.csv, run.json (the record: provenance, wall time), "
        "checkpoint.zip and TensorBoard logs. Ctrl-C or SIGTERM finishes the current "
        "update, saves and stops; --resume continues.",
    )
    train.add_argument(
        "--algo",
        choices=tuple(algorithms.AGENTS),
        default=None,
        help=f"the algorithm: {'; '.join(f'{a.name} ({a.summary})' for a in (ba2c, boac))} "
        f"(default: {algorithms.DEFAULT})",
    )
    train.add_argument(
        "--env", default=None, help=f"Gymnasium environment id (default: {DEFAULT_ENV})"
    )
    train.add_argument(
        "--steps",
        type=int,
        default=None,
        help=f"env steps over all environments (default: {defaults.num_batches} updates x "
        f"n-envs; BOAC: {boac.default_steps(boac.config_class()):,})",
    )
    train.add_argument(
        "--name",
        default=None,
        help="run name (default: <env>-<actor>-<critic>-s<seed>-<time>; BOAC: "
        "<env>-boac-s<seed>-<time>)",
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
        default=None,
        metavar="K",
        help="write the complete training state to checkpoint.zip every K updates, on "
        f"SIGINT/SIGTERM and at the end; 0 disables (default: {ba2c.checkpoint_every}; "
        f"BOAC: {boac.checkpoint_every})",
    )
    train.add_argument(
        "--resume",
        metavar="RUN",
        default=None,
        help="continue the run in folder RUN from its last checkpoint (its config is used; "
        "--steps may raise the total; --tensorboard, --progress, --checkpoint-every, "
        "--wandb and --threads apply; other flags are refused)",
    )
    _add_config_flags(train)
    train.set_defaults(handler=cmd_train)


def _add_eval_and_render(commands, common) -> None:
    evaluate = commands.add_parser(
        "eval",
        parents=[common],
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
        parents=[common],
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


def _add_grid_selection(parser: argparse.ArgumentParser) -> None:
    """The runs of a grid, as 'experiment run' and 'experiment status' name them: the
    experiments, their seeds and steps, and the results folder."""
    parser.add_argument(
        "names",
        nargs="+",
        metavar="NAME",
        help="experiment names (see 'ba2c experiment list'), spec files, or all",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="seeds per configuration (default: the experiment's, 5 for the paper's)",
    )
    parser.add_argument(
        "--steps", type=int, default=None, help="env steps per run (default: the experiment's)"
    )
    parser.add_argument(
        "--results", default=DEFAULT_RESULTS, help="results folder (default: %(default)s)"
    )


def _add_experiment_and_report(commands, common) -> None:
    experiment = commands.add_parser(
        "experiment",
        parents=[common],
        help="list, run, check or add to the paper's experiments (resumable grids)",
        description="The paper's experiments as named grids of configurations x environments "
        "x seeds. Finished runs are never run twice; an interrupted grid continues where it "
        "stopped (BA2C runs from their last checkpoint).",
    )
    actions = experiment.add_subparsers(dest="action", metavar="action", required=True)
    listing = actions.add_parser("list", parents=[common], help="the available experiments")
    listing.set_defaults(handler=cmd_experiment_list)
    run = actions.add_parser(
        "run",
        parents=[common],
        help="run (or continue) an experiment grid",
        description="Run every unfinished run of the experiments NAME "
        "(built-in names, .toml/.json spec files, or 'all' for every "
        "built-in experiment: the whole paper) and store the results in "
        "RESULTS/runs/. A run that several experiments share runs once.",
    )
    _add_grid_selection(run)
    run.add_argument(
        "--workers", type=int, default=1, help="local worker processes (default: %(default)s)"
    )
    run.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run each run as a Ray task: 'auto', 'ray://host:port', or 'local' "
        "for a Ray instance on this machine",
    )
    run.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="also write each finished run's compact record (<key>.json.gz) "
        "to DIR, e.g. docs/results/data; runs with a record in DIR are "
        "finished and skipped",
    )
    run.add_argument(
        "--progress-every",
        type=float,
        default=60.0,
        metavar="SECONDS",
        help="print a progress line of each running run (steps, curve value) "
        "and, with several workers, of the grid at most every SECONDS; 0 turns "
        "them off (default: %(default)s)",
    )
    run.set_defaults(handler=cmd_experiment_run)
    status = actions.add_parser(
        "status",
        parents=[common],
        help="what is finished and what is left of an experiment grid",
        description="For the experiments NAME (as for 'run'), how many runs are finished "
        "and, per environment, how many are left and about how long they take: the "
        "recorded wall times of the finished runs (in RESULTS and DIR) per env step of the "
        "most alike configuration. Reads only.",
    )
    _add_grid_selection(status)
    status.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="data folder of compact run records (e.g. docs/results/data): runs with a "
        "record there are finished",
    )
    status.add_argument(
        "--workers",
        type=int,
        default=1,
        help="the wall-clock estimate is the run time over this many workers "
        "(default: %(default)s)",
    )
    status.set_defaults(handler=cmd_experiment_status)
    add = actions.add_parser(
        "add",
        parents=[common],
        help="file a finished 'ba2c train' run into grid results",
        description="Copy the finished run in RUN_FOLDER (written by 'ba2c train') into "
        "RESULTS/runs/ under the key a grid gives the same configuration (env, seed, "
        "steps and every config field), so that 'ba2c report' counts it and 'ba2c "
        "experiment run' does not run it again.",
    )
    add.add_argument("run", metavar="RUN_FOLDER", help="a run folder of 'ba2c train'")
    add.add_argument(
        "--results", default=DEFAULT_RESULTS, help="results folder (default: %(default)s)"
    )
    add.set_defaults(handler=cmd_experiment_add)
    export = actions.add_parser(
        "export",
        parents=[common],
        help="write compact records of finished runs",
        description="Write the compact record (<key>.json.gz: config, provenance, wall time, "
        "the curve every 256 env steps, the episodes, the critic's MSE) of every finished run "
        "in RESULTS/runs/ into DIR, for committing (docs/results/data); 'ba2c report --data "
        "DIR' reads them without the run folders.",
    )
    export.add_argument(
        "--results", default=DEFAULT_RESULTS, help="results folder (default: %(default)s)"
    )
    export.add_argument(
        "--data",
        required=True,
        metavar="DIR",
        help="data folder of the records, e.g. docs/results/data",
    )
    export.set_defaults(handler=cmd_experiment_export)

    report = commands.add_parser(
        "report",
        parents=[common],
        help="Markdown/HTML report of finished experiments",
        description="Figures (PNG, PDF), tables (steps to levels, curve at fixed steps, IQM "
        "with stratified-bootstrap CIs, probability of improvement) and a claims check of "
        "the paper, for the finished runs of the named experiments.",
    )
    report.add_argument(
        "names",
        nargs="*",
        help="experiments, or all (default: every experiment with finished runs)",
    )
    report.add_argument(
        "--results",
        default=None,
        help=f"results folder (default: {DEFAULT_RESULTS}, unless --data is given)",
    )
    report.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="data folder of compact run records (e.g. docs/results/data); "
        "a run's record is read in place of its run folder",
    )
    report.add_argument(
        "--out",
        default=None,
        help="output folder (default: RESULTS/report; needed with --data alone)",
    )
    report.add_argument("--seeds", type=int, default=None, help="as given to experiment run")
    report.add_argument("--steps", type=int, default=None, help="as given to experiment run")
    report.set_defaults(handler=cmd_report)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every ``ba2c`` command."""
    common = _debug_flag()
    parser = _Parser(
        prog="ba2c",
        parents=[common],
        description="Bayesian Advantage Actor Critic: continuous control with Bayesian "
        "neural networks trained by expectation propagation.",
        epilog="Run 'ba2c <command> --help' for the options of a command.",
    )
    commands = parser.add_subparsers(dest="command", metavar="command", required=True)
    _add_train(commands, common)
    _add_eval_and_render(commands, common)
    _add_experiment_and_report(commands, common)
    return parser


# ---------------------------------------------------------------------------- dispatch
def cmd_train(args: argparse.Namespace) -> int:
    return training.train(
        training.TrainOptions(
            config_changes=_config_changes(args),
            env=args.env,
            steps=args.steps,
            name=args.name,
            runs_dir=args.runs_dir,
            overwrite=args.overwrite,
            tensorboard=args.tensorboard,
            wandb=args.wandb,
            progress=args.progress,
            checkpoint_every=args.checkpoint_every,
            resume=args.resume,
            refused=_refused_by_resume(args) if args.resume else (),
            algorithm=args.algo or algorithms.DEFAULT,
        )
    )


def cmd_eval(args: argparse.Namespace) -> int:
    evaluation.evaluate(args.run, args.episodes, args.seed)
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    evaluation.render(
        args.run,
        args.out,
        episodes=args.episodes,
        max_steps=args.max_steps,
        fps=args.fps,
        seed=args.seed,
        stochastic=args.stochastic,
    )
    return 0


def _grid_options(args: argparse.Namespace) -> GridOptions:
    """The grid flags of an ``experiment run|status`` or ``report`` command line (each
    command has its own of them), checked once."""
    given = vars(args)
    return GridOptions(
        **{
            field.name: given[field.name]
            for field in dataclasses.fields(GridOptions)
            if field.name in given
        }
    )


def cmd_experiment_list(args: argparse.Namespace) -> int:
    return list_experiments()


def cmd_experiment_run(args: argparse.Namespace) -> int:
    return run_experiment(args.names, _grid_options(args))


def cmd_experiment_status(args: argparse.Namespace) -> int:
    return experiment_status(args.names, _grid_options(args))


def cmd_experiment_add(args: argparse.Namespace) -> int:
    add_run(args.run, args.results)
    return 0


def cmd_experiment_export(args: argparse.Namespace) -> int:
    export_command(args.results, args.data)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    write_report_command(args.names, _grid_options(args), args.out)
    return 0


def _is_user_error(error: BaseException) -> bool:
    """Whether ``error`` is the user's or the environment's, not a bug: a
    :class:`~ba2c.errors.UsageError`, one of :data:`ENVIRONMENT_ERRORS`, or an
    ``OSError`` of :data:`OS_ERRORS` (a full disk, a read-only folder). Anything else,
    a ``ValueError`` or ``OSError`` from a mistake in ba2c included, is a bug."""
    if isinstance(error, UsageError):
        return True
    if isinstance(error, OSError) and error.errno in OS_ERRORS:
        return True
    for module, name in ENVIRONMENT_ERRORS:
        kind = getattr(sys.modules.get(module), name, None)
        if kind is not None and isinstance(error, kind):
            return True
    return False


def _one_line(error: BaseException) -> str:
    """The message of a user's or the environment's error, as one line."""
    if isinstance(error, OSError) and error.errno in OS_ERRORS:
        where = f": {error.filename}" if error.filename else ""
        return f"{error.strerror or error}{where}; {OS_ERRORS[error.errno]}"
    return " ".join(str(error).split())


def _log_traceback(command: str, error: BaseException) -> Path | None:
    """Write the traceback of a bug to a log file; its path (None if it cannot be
    written)."""
    path = (
        Path(tempfile.gettempdir())
        / f"ba2c-{command}-error-{time.strftime('%Y%m%d-%H%M%S')}-{id(error):x}.log"
    )
    try:
        write_atomically(path, "".join(traceback.format_exception(error)))
    except OSError:
        return None
    return path


def _quiet_threads(command: str, debug: bool) -> None:
    """A background thread (TensorBoard's event writer) that meets a full disk or a
    read-only folder says so in one line, as the main thread does, not with a traceback
    (``--debug`` keeps Python's)."""
    if debug:
        return
    default = threading.excepthook

    def hook(info: threading.ExceptHookArgs) -> None:
        error = info.exc_value
        if isinstance(error, OSError) and error.errno in OS_ERRORS:
            name = info.thread.name if info.thread is not None else "a background thread"
            print(
                f"ba2c {command}: error in a background thread ({name}): {_one_line(error)}",
                file=sys.stderr,
            )
            return
        default(info)

    threading.excepthook = hook


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ba2c`` command."""
    args = build_parser().parse_args(argv)
    command = " ".join(
        part for part in (args.command, getattr(args, "action", None)) if part is not None
    )
    _quiet_threads(command, getattr(args, "debug", False))
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print(f"ba2c {command}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        if getattr(args, "debug", False):
            raise
        if _is_user_error(error):
            print(f"ba2c {command}: error: {_one_line(error)}", file=sys.stderr)
            return 2
        log = _log_traceback(command.replace(" ", "-"), error)
        where = (
            f"the traceback is in {log}"
            if log is not None
            else "run again with --debug for the traceback"
        )
        print(
            f"ba2c {command}: internal error: {type(error).__name__}: {error} "
            f"({where}; --debug shows it here). Please report it.",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())

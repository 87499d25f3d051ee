"""What ``ba2c experiment list|run|status|add|export`` and ``ba2c report`` do, with the
messages and hints they print: the command line parses the flags and calls these (the work
itself is in :mod:`.runner` and :mod:`.report`)."""

from __future__ import annotations

import math
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import run_folder as rf
from ..algorithms import AGENTS, DEFAULT, of_run_config
from ..baselines.common import TITLES
from ..errors import ExistingRunError, MissingFileError, UsageError
from ..files import write_atomically
from ..runs import RunSpec, run_identity
from .claims import ClaimRow
from .report import claims_summary, write_report
from .runner import (
    GridInterruptedError,
    estimate_seconds,
    expand,
    export_results,
    is_finished,
    measured_run_times,
    run_folder,
    run_grid,
)
from .specs import ALGORITHMS, EXPERIMENTS, PAPER_EXPERIMENTS, get_spec

DEFAULT_RESULTS = "results"


@dataclass(frozen=True)
class GridOptions:
    """The flags that ``ba2c experiment run``, ``experiment status`` and ``report`` share,
    checked once when made: --seeds, --steps and --workers >= 1, --progress-every >= 0
    (0 turns the progress lines off). ``results`` None (``report`` only): the results
    folder is not read unless no data folder is given."""

    seeds: int | None = None
    steps: int | None = None
    results: str | None = DEFAULT_RESULTS
    data: str | None = None
    workers: int = 1
    ray_address: str | None = None
    progress_every: float = 60.0

    def __post_init__(self) -> None:
        for name in ("seeds", "steps", "workers"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise UsageError(f"--{name} {value}: must be >= 1")
        if not math.isfinite(self.progress_every) or self.progress_every < 0:
            raise UsageError(
                f"--progress-every {self.progress_every}: must be >= 0 (0 turns the progress "
                "lines off)"
            )

    def flags(self) -> str:
        """The --seeds/--steps/--results/--data flags given, to repeat in hints."""
        flags = [
            f"--{name} {value}"
            for name, value in (("seeds", self.seeds), ("steps", self.steps))
            if value is not None
        ]
        if self.results is not None and self.results != DEFAULT_RESULTS:
            flags.append(f"--results {shlex.quote(self.results)}")
        if self.data is not None:
            flags.append(f"--data {shlex.quote(self.data)}")
        return "".join(" " + flag for flag in flags)


def list_experiments() -> int:
    """Print every built-in experiment: name, title, configurations and size (the paper's,
    which ``all`` names, then those beyond it); then the algorithms a variant of a spec
    file can name."""
    width = max(len(name) for name in EXPERIMENTS)

    def show(spec) -> None:
        envs = spec.envs[0] if len(spec.envs) == 1 else f"{len(spec.envs)} environments"
        print(f"{spec.name:<{width}} {spec.title}")
        print(
            f"{'':<{width}} {len(spec.variants)} configurations x {envs} x {spec.seeds} "
            f"seeds, {spec.steps:,} steps: " + "; ".join(v.label for v in spec.variants)
        )

    for name in PAPER_EXPERIMENTS:
        show(EXPERIMENTS[name])
    beyond = [spec for name, spec in EXPERIMENTS.items() if name not in PAPER_EXPERIMENTS]
    if beyond:
        print("\nBeyond the paper (not in 'all'):")
        for spec in beyond:
            show(spec)
    titles = {
        **{
            name: f"{agent.title}, {agent.summary}" + (", the default" if name == DEFAULT else "")
            for name, agent in AGENTS.items()
        },
        **TITLES,
    }
    print(
        "\nAlgorithms of a spec file's variants: "
        + "; ".join(f"{name} ({titles[name]})" for name in ALGORITHMS)
        + ". PPO runs with the paper's settings, SAC with its library's defaults."
    )
    return 0


def experiment_names(names: list[str]) -> list[str]:
    """``names`` with ``all`` replaced by the paper's experiments (every built-in one but
    those beyond the paper, such as ``offpolicy``), each name once, in order."""
    expanded = [
        name for given in names for name in (PAPER_EXPERIMENTS if given == "all" else [given])
    ]
    return list(dict.fromkeys(expanded))


def run_experiment(names: str | list[str], options: GridOptions = GridOptions()) -> int:
    """Run every unfinished run of the experiments ``names`` (built-in names, spec files,
    or ``all`` for the paper's experiments) as one grid, in the order given (a run that
    several of them share runs once); returns the exit code (0 all finished, 1 some
    failed, 130 interrupted). ``data``: a data folder that receives each finished run's
    compact record; runs with a record there are finished."""
    seeds, steps, data, workers = options.seeds, options.steps, options.data, options.workers
    ray_address, progress_every = options.ray_address, options.progress_every
    results = options.results or DEFAULT_RESULTS
    names = [names] if isinstance(names, str) else list(names)
    specs = [get_spec(name) for name in experiment_names(names)]
    runs = [run for spec in specs for run in expand(spec, seeds, steps)]
    title = (
        ", ".join(spec.name for spec in specs) if len(specs) <= 3 else (f"{len(specs)} experiments")
    )
    name = " ".join(shlex.quote(given) for given in names)
    folder = Path(results)
    rf.require_writable(folder, "--results")
    if data is not None:
        rf.require_writable(Path(data), "--data")
    where = f"Ray at {ray_address}" if ray_address else f"{workers} local worker(s)"
    print(
        f"{title}: {len(runs)} runs on {where}; results in {folder}/runs/"
        + (f", run records in {data}/" if data is not None else "")
    )
    # the same command continues the grid; a spec file is named by its path
    again = f"{name}{options.flags()}"
    started = time.perf_counter()
    try:
        counts = run_grid(
            runs,
            folder,
            workers=workers,
            ray_address=ray_address,
            progress_every=progress_every or None,
            data=Path(data) if data is not None else None,
        )
    except GridInterruptedError as stop:
        print(
            f"{title}: interrupted; {stop.counts['ran']} runs finished in this call "
            f"and every finished run is stored in {folder}/runs/ (unfinished BA2C and BOAC "
            "runs keep their last checkpoint). Continue with: ba2c experiment run "
            f"{again}"
            + (
                f" --ray-address {ray_address}"
                if ray_address
                else f" --workers {workers}"
                if workers != 1
                else ""
            ),
            file=sys.stderr,
        )
        return 130
    print(
        f"{title}: ran {counts['ran']}, skipped {counts['skipped']} finished, in "
        f"{time.perf_counter() - started:.0f} s. Report: ba2c report {again}"
    )
    if counts.get("busy"):
        print(
            f"{title}: {counts['busy']} runs were left to the other processes that are "
            "running them (see the lines above); they are finished once those have stored "
            f"them ('ba2c experiment status {again}' tells)"
        )
    if counts["failed"]:
        print(
            f"{title}: {counts['failed']} runs failed (see the lines above and the "
            f"error.txt in their folders); they are not finished: fix the cause and run "
            f"'ba2c experiment run {again}' again",
            file=sys.stderr,
        )
        return 1
    return 0


def _hours(estimates: list[float | None]) -> str:
    """The sum of the known estimates, in hours, and how many runs had none."""
    known = [seconds for seconds in estimates if seconds is not None]
    unknown = len(estimates) - len(known)
    if not known:
        return "no estimate yet (no run of their algorithm has finished)"
    text = f"about {sum(known) / 3600:.1f} h of run time"
    return text + (
        f" + {unknown} runs with no estimate yet (no run of their algorithm has finished)"
        if unknown
        else ""
    )


def experiment_status(names: list[str], options: GridOptions = GridOptions()) -> int:
    """Print, for each experiment ``names`` (as for :func:`run_experiment`), how many of its
    runs are finished and, per environment, what is left with its expected run time
    (:func:`~.runner.estimate_seconds`, from the recorded wall times of every finished run
    in ``results`` and ``data``); then the same over the distinct runs of them all (a run
    that several experiments share counts once), the wall-clock time on ``workers``
    workers, and the command that runs the rest. Reads only; returns 0."""
    seeds, steps, data, workers = options.seeds, options.steps, options.data, options.workers
    results = options.results or DEFAULT_RESULTS
    if data is not None and not Path(data).is_dir():
        raise UsageError(f"--data {data}: no such folder")
    folder = Path(results)
    data_folder = Path(data) if data is not None else None
    measured = measured_run_times(folder, data_folder)
    every: dict[str, RunSpec] = {}
    left: dict[str, RunSpec] = {}
    for spec in (get_spec(name) for name in experiment_names(names)):
        runs = expand(spec, seeds, steps)
        pending = [run for run in runs if not is_finished(folder, run, data_folder)]
        every.update((run.key, run) for run in runs)
        left.update((run.key, run) for run in pending)
        line = f"{spec.name}: {len(runs) - len(pending)} of {len(runs)} runs finished"
        if pending:
            line += f", {len(pending)} left, {_hours(estimate_seconds(pending, measured))}"
        print(line)
        for env in spec.envs:
            here = [run for run in pending if run.env == env]
            if here:
                total = sum(run.env == env for run in runs)
                print(
                    f"  {env}: {total - len(here)} of {total} finished, "
                    f"{_hours(estimate_seconds(here, measured))}"
                )
    estimates = estimate_seconds(list(left.values()), measured)
    known = sum(seconds for seconds in estimates if seconds is not None)
    started = sum((run_folder(folder, run) / rf.CHECKPOINT).is_file() for run in left.values())
    print(
        f"In all: {len(every) - len(left)} of {len(every)} distinct runs finished"
        + (f", {len(left)} left, {_hours(estimates)}" if left else "")
    )
    if started:
        print(
            f"  {started} of those left have a checkpoint in {folder}/runs/ and continue "
            "from it (the estimate counts them in full)"
        )
    if left:
        print(
            f"  about {known / 3600 / workers:.1f} h on {workers} worker(s), from the "
            "finished runs' recorded times (their machine, their load)"
        )
        again = " ".join(shlex.quote(name) for name in names)
        print(f"Run the rest: ba2c experiment run {again}{options.flags()} --workers {workers}")
    return 0


def add_run(run: str, results: str = DEFAULT_RESULTS) -> Path:
    """File the finished ``ba2c train`` run (BA2C or BOAC) in folder ``run`` into the grid
    results ``results`` under the key a grid gives the same configuration (algorithm, env,
    seed, steps, every config field), so that ``ba2c report`` counts it like a grid run and
    ``ba2c experiment run`` does not run it again. Returns the new run folder."""
    source = Path(run)
    if not (source / rf.CONFIG).exists():
        raise MissingFileError(
            f"{source} has no {rf.CONFIG}: give a run folder written by 'ba2c train'"
        )
    saved = rf.read_config(source, action="add")
    env, total = saved["env"], saved["total_steps"]
    algorithm = of_run_config(saved, source, "add")
    try:
        config = algorithm.config_class.from_dict(rf.config_settings(saved))
    except (TypeError, ValueError) as error:
        raise UsageError(f"cannot add {source}: {source / rf.CONFIG}: {error}") from error
    for name in (rf.CURVE, rf.EPISODES):
        if not (source / name).exists():
            raise MissingFileError(
                f"cannot add {source}: it has no {name} (training has "
                f"not finished); continue it with: ba2c train --resume "
                f"{source}"
            )
    curve = rf.read_curve(source)
    if len(curve) < total or not np.all(np.isfinite(curve[:total])):
        raise UsageError(
            f"cannot add {source}: its curve has {len(curve):,} of its "
            f"{total:,} steps; finish it first: ba2c train --resume {source}"
        )
    spec = RunSpec(**run_identity(env, config, total, source.name))
    target = run_folder(Path(results), spec)
    if rf.has_record(target):
        raise ExistingRunError(
            f"{target} already holds a finished run of this configuration "
            f"(key {spec.key}); nothing added"
        )
    rf.require_writable(target, "--results", results)
    record = rf.read_record(source) if rf.has_record(source) else {}
    with rf.RunLock(target).acquire("add a run to"):  # a grid may be running this run
        if rf.has_record(target):
            raise ExistingRunError(
                f"{target} already holds a finished run of this configuration "
                f"(key {spec.key}); nothing added"
            )
        rf.write_curve(target, curve[:total])
        episodes = rf.read_episodes(source)
        rf.write_episodes(target, [(int(step), ret, int(length)) for step, ret, length in episodes])
        if (source / rf.METRICS).exists():
            write_atomically(target / rf.METRICS, (source / rf.METRICS).read_bytes())
        rf.write_record(
            target,
            {
                "run": asdict(spec),
                "key": spec.key,
                "config": spec.full_config(),
                "provenance": record.get("provenance"),
                "seconds": record.get("seconds"),
                "done": total,
                "extra": {**record.get("extra", {}), "added_from": str(source.resolve())},
            },
        )
    print(
        f"Added {source} to {results} as {target} ({algorithm.name} on {env}, "
        f"seed {config.seed}, "
        f"{total:,} steps); 'ba2c report' counts it in every experiment with this "
        "configuration (give --steps/--seeds as for 'ba2c experiment run')"
    )
    return target


def export_command(results: str = DEFAULT_RESULTS, data: str | None = None) -> dict[str, int]:
    """Write the compact record of every finished run of the results folder ``results``
    into the data folder ``data`` (records already there are kept)."""
    folder = Path(results)
    if data is None:
        raise UsageError(
            "experiment export: give the data folder with --data DIR (e.g. "
            "--data docs/results/data)"
        )
    if not (folder / "runs").is_dir():
        raise MissingFileError(
            f"--results {results}: no runs/ folder there; give the "
            "results folder of 'ba2c experiment run'"
        )
    rf.require_writable(Path(data), "--data")
    counts = export_results(folder, Path(data), log=lambda message: None)
    print(
        f"Exported {counts['exported']} finished runs of {folder} to {data} "
        f"({counts['present']} were there already)"
    )
    return counts


def write_report_command(
    names: list[str], options: GridOptions = GridOptions(results=None), out: str | None = None
) -> Path:
    """Write the report of experiments ``names`` (``all``: every built-in experiment;
    default: every experiment with finished runs) from the records in ``data`` and the
    run folders in ``results`` (default ``results`` when no data folder is given) to
    ``out`` (default ``RESULTS/report``; needed when only a data folder is given)."""
    seeds, steps, results, data = options.seeds, options.steps, options.results, options.data
    if results is None and data is None:
        results = DEFAULT_RESULTS
    folder = Path(results) if results is not None else None
    records = Path(data) if data is not None else None
    if records is not None and not records.is_dir():
        raise MissingFileError(
            f"--data {data}: no such folder; give the data folder the "
            "runs were exported to (e.g. docs/results/data)"
        )
    if out is None and folder is None:
        raise UsageError(
            "report --data without --results: give the output folder with "
            "--out DIR (e.g. --out docs/results)"
        )
    names = experiment_names(names or []) or [
        name
        for name, spec in EXPERIMENTS.items()
        if any(is_finished(folder, r, records) for r in expand(spec, seeds, steps))
    ]
    if not names:
        where = " or ".join(str(path) for path in (records, folder) if path is not None)
        raise MissingFileError(
            f"no finished experiment runs in {where}: run 'ba2c experiment run NAME' first"
        )
    specs = [get_spec(name) for name in names]
    if not any(
        is_finished(folder, run, records) for spec in specs for run in expand(spec, seeds, steps)
    ):
        where = " or ".join(str(path) for path in (records, folder) if path is not None)
        raise MissingFileError(
            f"no finished runs of {', '.join(names)} in {where} (with the --seeds/--steps "
            "given), so the report would be empty: run 'ba2c experiment run "
            f"{' '.join(names)}' first, or give the folder that holds its runs"
        )
    target = Path(out) if out else folder / "report"
    rf.require_writable(target, "--out" if out else "--results")
    claims: list[ClaimRow] = []
    path = write_report(names, folder, target, seeds, steps, data=records, claims=claims)
    print(f"Wrote {path} and {path.with_suffix('.html')} ({', '.join(names)})")
    for line in claims_summary(claims):
        print(line)
    return path

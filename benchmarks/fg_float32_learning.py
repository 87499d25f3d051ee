"""Learning equivalence of the FG-BNN's float32 sweeps: default BA2C (fg/fg) in both
precisions, on study seeds, compared to the float64 runs' 95% confidence intervals.

The grid: Pendulum-v1 with seeds 100-104 and HalfCheetah-v5 with seeds 100-102 (study
seeds: never reported elsewhere), 51,200 env steps each, ``precision`` float64 and
float32, everything else the paper's defaults. It runs through the package's grid runner,
so it is resumable: finished runs are skipped, a killed run resumes from its checkpoint.
For each environment and two scores per run, its final value (the curve's mean over the
last tenth of the run) and its curve at 51.2k steps, it prints the IQM over seeds of
each precision and the float64 IQM's stratified-bootstrap 95% CI, and whether the
float32 IQM lies inside it.

``--more-seeds N`` adds N further study seeds to each environment and prints a second
table over all of them, after the first: the check itself stays the one on the grid above
(with three seeds a bootstrap CI of the IQM spans little more than the seeds' own spread,
so a second look on more seeds tells a difference of learning from one of the draw).

``--paired-study START STOP`` is a study, not the check: both precisions on the study seeds
START..STOP-1 of every environment (pick seeds the check and the second look do not use,
110 and above), compared seed by seed. A float32 run and the float64 run of its seed start
from the same weights and environments, so their difference (float32 minus float64) leaves
out most of what varies between seeds. It prints, per environment and score, the mean
paired difference with its 95% bootstrap CI over seeds, the median difference and on how
many seeds float32 ended lower. Its reading, fixed before it ran: a CI that excludes 0
says float32 shifts learning on that environment; one that holds 0 says no shift larger
than the CI's half-width was found. It runs with two worker processes.

Added once the study had run, to read the check's failure (not part of the study's fixed
reading): the column ``corr``, the correlation over seeds of the two precisions' scores
(how much of a seed's result a float32 run keeps), and a second table that replays the
check on random subsets of the study's seeds, as many per environment as the check has
(:data:`GRID`): how often float32 on a subset falls outside the float64 CI of the same
subset, and, for reference, how often float64 on one subset falls outside the float64 CI
of another, disjoint one (a check that compares a precision with itself, on other seeds).

Run: ``python benchmarks/fg_float32_learning.py [--results DIR] [--data DIR]
[--more-seeds N] [--paired-study START STOP]`` (default results folder
``runs/fg_float32_learning``; ``--data`` also keeps each run's compact record there, e.g.
to commit them).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from ba2c.experiments.runner import RunSpec, is_finished, load_run, run_grid
from ba2c.experiments.stats import iqm, stratified_bootstrap_ci

STEPS = 51_200
#: Environment -> study seeds.
GRID = {"Pendulum-v1": range(100, 105), "HalfCheetah-v5": range(100, 103)}
PRECISIONS = ("float64", "float32")
#: Share of the run whose mean is its final value (as the report's "final").
FINAL_FRACTION = 0.1


#: Random seed subsets per environment, and bootstrap resamples per CI, of the check's replay.
REPLAY_SUBSETS = 2000
REPLAY_RESAMPLES = 2000
#: Worker processes of the paired study (one per physical core of the benchmark machine).
STUDY_WORKERS = 2


def grid_with(more_seeds: int) -> dict[str, range]:
    """:data:`GRID` with ``more_seeds`` further study seeds for each environment."""
    return {env: range(seeds.start, seeds.stop + more_seeds) for env, seeds in GRID.items()}


def runs(grid: dict[str, range] = GRID) -> list[RunSpec]:
    """Every run of ``grid``; float64 runs have no override (the default's run key)."""
    return [
        RunSpec(
            f"ba2c {precision}",
            "ba2c",
            env,
            seed,
            STEPS,
            {} if precision == "float64" else {"precision": precision},
        )
        for env, seeds in grid.items()
        for precision in PRECISIONS
        for seed in seeds
    ]


def scores(curve: np.ndarray) -> tuple[float, float]:
    """(final value, curve at the last step) of one run's curve (one value per step)."""
    tail = max(1, round(curve.size * FINAL_FRACTION))
    return float(np.mean(curve[-tail:])), float(curve[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("runs/fg_float32_learning"))
    parser.add_argument("--data", type=Path, default=None)
    parser.add_argument(
        "--report-only", action="store_true", help="compare the finished runs, run nothing"
    )
    parser.add_argument(
        "--more-seeds",
        type=int,
        default=0,
        help="further study seeds per environment, compared in a second table",
    )
    parser.add_argument(
        "--paired-study",
        type=int,
        nargs=2,
        metavar=("START", "STOP"),
        default=None,
        help="a study, not the check: both precisions on the seeds START..STOP-1, "
        "compared seed by seed",
    )
    args = parser.parse_args()
    if args.more_seeds < 0:
        parser.error(f"--more-seeds {args.more_seeds}: must be >= 0")
    if args.paired_study is not None:
        start, stop = args.paired_study
        if not 100 <= start < stop:
            parser.error(f"--paired-study {start} {stop}: give study seeds, 100 <= START < STOP")
        study = {env: range(start, stop) for env in GRID}
        if not args.report_only:
            run_grid(
                runs(study),
                args.results,
                workers=STUDY_WORKERS,
                progress_every=120,
                data=args.data,
            )
        return 0 if compare_paired(study, args.results, args.data) else 1
    grids = [GRID] + ([grid_with(args.more_seeds)] if args.more_seeds else [])
    if not args.report_only:
        run_grid(runs(grids[-1]), args.results, workers=1, progress_every=120, data=args.data)
    verdict = compare(GRID, args.results, args.data)
    if args.more_seeds:
        print()
        print(f"With {args.more_seeds} more study seeds per environment (not the check):")
        compare(grids[-1], args.results, args.data)
    return 0 if verdict else 1


def finished_scores(
    grid: dict[str, range], results: Path, data: Path | None
) -> dict[tuple[str, str, int], tuple[float, float]]:
    """(env, precision, seed) -> (final, at the last step) of every finished run of ``grid``."""
    found = {}
    for run in runs(grid):
        if is_finished(results, run, data):
            precision = run.overrides.get("precision", "float64")
            curve = np.asarray(load_run(results, run, data).curve)
            found[(run.env, precision, run.seed)] = scores(curve)
    return found


def compare_paired(grid: dict[str, range], results: Path, data: Path | None) -> bool:
    """Print the paired study's table (float32 minus float64, seed by seed); whether every
    environment had both precisions finished on every seed."""
    found = finished_scores(grid, results, data)
    print(
        f"Paired study (not the check): BA2C fg/fg, {STEPS:,} env steps; difference = "
        "float32 minus float64 of the same seed; CI: 95% bootstrap over seeds"
    )
    print(
        f"{'env':<16}{'score':<10}{'seeds':>6}{'mean diff':>11}{'95% CI':>20}"
        f"{'median':>9}{'f32 lower':>11}{'sd f64':>8}{'corr':>6}"
    )
    complete = True
    for env, seeds in grid.items():
        pairs = [
            (found[(env, "float64", s)], found[(env, "float32", s)])
            for s in seeds
            if (env, "float64", s) in found and (env, "float32", s) in found
        ]
        if len(pairs) < len(seeds):
            print(f"{env:<16}incomplete: {len(pairs)} of {len(seeds)} seeds have both runs")
            complete = False
            continue
        both = np.asarray(pairs)  # (seeds, precision, score)
        for column, name in enumerate(("final", "@51.2k")):
            x64, x32 = both[:, 0, column], both[:, 1, column]
            diff = x32 - x64
            low, high = stratified_bootstrap_ci(np.mean, diff[:, None])
            lower = int(np.sum(diff < 0))
            print(
                f"{env:<16}{name:<10}{len(diff):>6}{np.mean(diff):11.4f}"
                f"{f'[{low:.4f}, {high:.4f}]':>20}{np.median(diff):9.4f}"
                f"{f'{lower}/{len(diff)}':>11}{np.std(x64, ddof=1):8.3f}"
                f"{np.corrcoef(x64, x32)[0, 1]:6.2f}"
            )
        replay_check(both, len(GRID[env]))
    return complete


def iqm_ci_of_rows(values: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """The check's 95% percentile bootstrap CI of the IQM of ``values`` (one per seed):
    :func:`~ba2c.experiments.stats.stratified_bootstrap_ci` of
    :func:`~ba2c.experiments.stats.iqm` for one task, with the resamples drawn at once."""
    count = len(values)
    cut = count // 4
    resampled = np.sort(values[rng.integers(0, count, (REPLAY_RESAMPLES, count))], axis=1)
    low, high = np.quantile(resampled[:, cut : count - cut].mean(axis=1), [0.025, 0.975])
    return float(low), float(high)


def replay_check(both: np.ndarray, size: int) -> None:
    """Print how often the check fails on random ``size``-seed subsets of the paired runs
    ``both`` (seeds, precision, score): float32 against float64 on the same seeds, and
    float64 against float64 on disjoint seeds."""
    rng = np.random.default_rng(0)
    failures = np.zeros((2, 3))  # (float32 paired, float64 disjoint) x (final, @51.2k, any)
    for _ in range(REPLAY_SUBSETS):
        seeds = rng.permutation(len(both))
        first, second = seeds[:size], seeds[size : 2 * size]
        for row, (reference, tested) in enumerate(
            ((both[first, 0], both[first, 1]), (both[first, 0], both[second, 0]))
        ):
            outside = []
            for column in range(2):
                low, high = iqm_ci_of_rows(reference[:, column], rng)
                outside.append(not low <= iqm(tested[:, column]) <= high)
            failures[row] += [*outside, any(outside)]
    rates = failures / REPLAY_SUBSETS
    print(
        f"{'':<16}the check replayed on {REPLAY_SUBSETS} random {size}-seed subsets, "
        f"share outside the CI (final, @51.2k, either): float32 vs float64 "
        f"{rates[0, 0]:.2f}, {rates[0, 1]:.2f}, {rates[0, 2]:.2f}; float64 vs float64 "
        f"on other seeds {rates[1, 0]:.2f}, {rates[1, 1]:.2f}, {rates[1, 2]:.2f}"
    )


def compare(grid: dict[str, range], results: Path, data: Path | None) -> bool:
    """Print the table of ``grid``'s finished runs; whether float32 is inside every CI."""
    table: dict[tuple[str, str], list[tuple[float, float]]] = {}
    seconds: dict[tuple[str, str], list[float]] = {}
    for run in runs(grid):
        if not is_finished(results, run, data):
            continue
        record = load_run(results, run, data)
        precision = run.overrides.get("precision", "float64")
        table.setdefault((run.env, precision), []).append(scores(np.asarray(record.curve)))
        if record.seconds is not None:
            seconds.setdefault((run.env, precision), []).append(float(record.seconds))
    print(f"BA2C fg/fg, {STEPS:,} env steps; IQM over seeds; CI: float64's 95% bootstrap CI")
    print(
        f"{'env':<16}{'score':<10}{'float64':>9}{'95% CI':>20}{'float32':>9}"
        f"{'inside':>8}{'seeds':>7}{'s/run 64':>10}{'s/run 32':>10}"
    )
    verdicts = []
    for env, seeds in grid.items():
        runs64 = np.asarray(table.get((env, "float64"), []))
        runs32 = np.asarray(table.get((env, "float32"), []))
        if len(runs64) < len(seeds) or len(runs32) < len(seeds):
            print(f"{env:<16}incomplete: {len(runs64)} float64 and {len(runs32)} float32 runs")
            verdicts.append(False)
            continue
        for column, name in enumerate(("final", "@51.2k")):
            x64, x32 = runs64[:, column], runs32[:, column]
            low, high = stratified_bootstrap_ci(iqm, x64[:, None])
            inside = low <= iqm(x32) <= high
            verdicts.append(inside)
            time64 = np.mean(seconds.get((env, "float64"), [np.nan]))
            time32 = np.mean(seconds.get((env, "float32"), [np.nan]))
            print(
                f"{env:<16}{name:<10}{iqm(x64):9.3f}{f'[{low:.3f}, {high:.3f}]':>20}"
                f"{iqm(x32):9.3f}{'yes' if inside else 'NO':>8}{len(x64):>7}"
                f"{time64:10.0f}{time32:10.0f}"
            )
    verdict = all(verdicts)
    print(
        "float32 within the float64 runs' 95% CIs on every score: "
        + ("yes (learning equivalent)" if verdict else "NO")
    )
    return verdict


if __name__ == "__main__":
    raise SystemExit(main())

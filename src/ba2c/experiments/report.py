"""The report: figures, tables and a claims check for finished experiment runs.

``write_report`` reads the finished runs of each experiment — their compact records in a
data folder (``docs/results/data``, the committed runs), their run folders in a results
folder, or both — and writes ``report.md`` and ``report.html``. The page opens with what a
reader wants first: the claims check's tally of distinct findings and a one-table summary
per environment (BA2C against the best PPO library, early and late, with 95% CIs); then a
contents list, every experiment's figure (PNG + PDF), the claims check (each claim of the
paper that an experiment's spec names beside what was measured here, with the bootstrap
probability over seeds that the paper's direction holds; the checks are in
:mod:`ba2c.experiments.claims`) with the claims the runs contradict and what bears on each,
and last the detailed tables of each experiment: env steps until the median curve reaches
each level, the median curve at fixed steps, the final value (median and IQM with a
stratified-bootstrap 95% CI) and the probability of improvement of the figure's default
configuration over each other label.

Every run is read as its compact record (:class:`ba2c.run_folder.RunData`; a run folder is
read through the same record), so the curves are kept at every 256th env step and the
report of a record and of its run folder are the same: steps to a level are exact to 256
steps, the curve is tabulated at multiples of 256 steps (:data:`CHECKPOINTS`). A run's
final value is everywhere its curve's mean over the last tenth of the run
(:func:`ba2c.experiments.claims.finals`), in the tables as in the claims. Each
experiment's section gives its runs' measured wall time (the sum of their records'
``seconds``).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..agent.config import BA2CConfig
from ..files import write_atomically
from ..plots import colour_of, distinct_colours, plot_experiment
from ..run_folder import CURVE_EVERY, METRICS_EVERY, RunData
from .claims import (  # noqa: F401 (re-exported for the report's users)
    BARELY,
    DIFFERENCES,
    FINAL_FRACTION,
    INITIAL_STEPS,
    NOT_CONSISTENT,
    VERDICTS,
    ClaimRow,
    LabelResult,
    critic_mse,
    finals,
    judge_report,
)
from .claims.base import DECISIVE, MOUNTAIN_CAR, PAPER_SEEDS
from .claims.measures import settle_step, settling
from .runner import expand, is_finished, load_run
from .specs import EXPERIMENTS, LEVELS, ExperimentSpec, get_spec
from .stats import (
    iqm,
    median_value_at,
    probability_of_improvement,
    steps_to_level,
    stratified_bootstrap_ci,
)

#: Env steps at which the median curve is tabulated: multiples of the curve's spacing (256).
CHECKPOINTS = (25_600, 51_200, 102_400, 256_000)
#: Environments whose tables also give the step at which the reward per step settles
#: (MountainCar's "finds the 0-policy", :func:`ba2c.experiments.claims.measures.settle_step`).
SETTLING_ENVS = (MOUNTAIN_CAR,)
#: The PPO libraries the summary sets BA2C against.
LIBRARIES = {"sb3": "SB3 PPO", "rllib": "RLlib PPO", "dopamine": "Dopamine PPO"}
#: "Early" in the summary: each run's curve at this fraction of the run (64k of 256k).
EARLY_FRACTION = 0.25

_DEFAULTS = BA2CConfig()


def _at_default(key: str, value: object) -> bool:
    default = getattr(_DEFAULTS, key, None)
    if isinstance(value, bool) or isinstance(default, bool):
        return value == default
    if isinstance(value, int | float) and isinstance(default, int | float):
        return bool(np.isclose(value, default, rtol=1e-9, atol=0.0))
    return value == default


def sweep_defaults(spec: ExperimentSpec) -> set[str]:
    """The labels of ``spec`` that are the paper's default of a sweep: where BA2C variants
    differ in a config setting other than the networks, the variant whose swept settings
    (and networks, if those differ too) are all at the config's defaults."""
    variants = [v for v in spec.variants if v.algorithm == "ba2c"]
    keys = {key for v in variants for key in v.overrides}
    swept = {
        key
        for key in keys
        if len({repr(v.overrides.get(key, getattr(_DEFAULTS, key, None))) for v in variants}) > 1
    }
    if not swept - {"actor", "critic"}:
        return set()
    return {
        v.label
        for v in variants
        if all(
            _at_default(key, v.overrides.get(key, getattr(_DEFAULTS, key, None))) for key in swept
        )
    }


def collect(
    spec: ExperimentSpec,
    results: Path | None,
    seeds: int | None = None,
    steps: int | None = None,
    data: Path | None = None,
) -> list[LabelResult]:
    """Curves (kept every 256 env steps) and records of the finished runs of ``spec``, per
    label and environment, from the records in ``data`` and the run folders in
    ``results`` (a record first). Each label gets its own colour (the paper's where it
    has one) and the paper's default of a sweep is marked (:func:`sweep_defaults`)."""
    runs = expand(spec, seeds, steps)
    colours = distinct_colours(
        [
            colour_of(v.label, v.algorithm, dict(v.overrides), index)
            for index, v in enumerate(spec.variants)
        ]
    )
    defaults = sweep_defaults(spec)
    by_label: dict[str, LabelResult] = {}
    for variant, colour in zip(spec.variants, colours, strict=True):
        by_label[variant.label] = LabelResult(
            variant.label,
            variant.algorithm,
            dict(variant.overrides),
            colour,
            default=variant.label in defaults,
        )
    for run in runs:
        entry = by_label[run.label]
        entry.planned[run.env] = entry.planned.get(run.env, 0) + 1
        if not is_finished(results, run, data):
            continue
        entry.runs.setdefault(run.env, []).append(run)
        entry.records.setdefault(run.env, []).append(load_run(results, run, data))
    for entry in by_label.values():
        for env, records in entry.records.items():
            shortest = min(records, key=lambda record: len(record.curve))
            length = len(shortest.curve)
            entry.curves[env] = np.stack([record.curve[:length] for record in records])
            entry.steps[env] = shortest.curve_steps
    return list(by_label.values())


@dataclass
class SummaryRow:
    """One label's line of an environment's table, as numbers: None where a level was
    never reached or a run is shorter than a checkpoint (formatted only when rendered)."""

    label: str
    seeds: int
    steps_to_levels: list[int | None]
    values_at: list[float | None]
    final: float
    iqm_final: float
    iqm_ci: tuple[float, float]
    settles: int | None = None
    """Env steps until the reward per step settles (:data:`SETTLING_ENVS` only)."""


@dataclass
class Improvement:
    """P(reference > other) of the final values, with its 95% CI."""

    reference: str
    other: str
    probability: float
    ci: tuple[float, float]


def summary_rows(
    labels: list[LabelResult], env: str, levels: tuple[float, ...], checkpoints: list[int]
) -> list[SummaryRow]:
    """The statistics of each label with runs on ``env``; final values are each run's
    mean over the last tenth of its curve (:func:`~ba2c.experiments.claims.finals`)."""
    rows = []
    for entry in labels:
        if env not in entry.curves:
            continue
        curves, steps = entry.curves[env], entry.steps_of(env)
        values = finals(curves)[:, None]
        low, high = stratified_bootstrap_ci(iqm, values)
        settles = None
        if env in SETTLING_ENVS:
            settles = settle_step(*settling(entry, env))
        rows.append(
            SummaryRow(
                entry.label,
                len(curves),
                [steps_to_level(curves, level, steps) for level in levels],
                [median_value_at(curves, c, steps) for c in checkpoints],
                float(np.median(values)),
                float(iqm(values)),
                (float(low), float(high)),
                settles,
            )
        )
    return rows


def reference_of(labels: Sequence[LabelResult]) -> LabelResult:
    """The configuration the other labels of a figure are compared with: the paper's
    default of its sweep, else plain BA2C (no overrides), else the first label."""
    return next(
        (e for e in labels if e.default),
        next((e for e in labels if e.algorithm == "ba2c" and not e.overrides), labels[0]),
    )


def improvements(labels: list[LabelResult], env: str) -> list[Improvement]:
    """P(the figure's default configuration > each other label) on ``env``
    (:func:`reference_of`), on the final values, with bootstrap 95% CIs."""
    present = [entry for entry in labels if env in entry.curves]
    if len(present) < 2:
        return []
    reference = reference_of(present)
    found = []
    for entry in present:
        if entry is reference:
            continue
        x, y = finals(reference.curves[env])[:, None], finals(entry.curves[env])[:, None]
        low, high = stratified_bootstrap_ci(probability_of_improvement, x, y)
        found.append(
            Improvement(
                reference.label,
                entry.label,
                float(probability_of_improvement(x, y)),
                (float(low), float(high)),
            )
        )
    return found


def _fmt_steps(value: int | None) -> str:
    return "never" if value is None else f"{value / 1000:.0f}k"


def wall_time(labels: list[LabelResult]) -> tuple[float, int, int]:
    """``(seconds, runs, runs without a wall time)``: the sum of the recorded wall times of
    an experiment's finished runs (each run once)."""
    runs = {
        record.key: record
        for entry in labels
        for records in entry.records.values()
        for record in records
    }
    seconds = [record.seconds for record in runs.values() if record.seconds is not None]
    return float(sum(seconds)), len(runs), len(runs) - len(seconds)


def _fmt_wall_time(labels: list[LabelResult]) -> str:
    seconds, runs, unknown = wall_time(labels)
    text = (
        f"Measured wall time: {seconds:,.0f} s ({seconds / 3600:.2f} h) over {runs} runs "
        "(the sum of the runs' recorded wall times)"
    )
    return text + (f"; {unknown} runs recorded none" if unknown else "") + "."


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or math.isnan(value):
        return "n/a"
    return f"{value:.{digits}f}"


def digits_for(values: Sequence[float | None]) -> int:
    """Decimals that show what the claims see: 2, or 4 where every value is within 0.1 of
    0 (MountainCar's rewards per step differ in the thousandths)."""
    shown = [abs(v) for v in values if v is not None and not math.isnan(v)]
    return 4 if shown and max(shown) < 0.1 else 2


def _render_row(row: SummaryRow, digits: int = 2, settles: bool = False) -> str:
    cells = [row.label, str(row.seeds)]
    cells += [_fmt_steps(value) for value in row.steps_to_levels]
    if settles:
        cells.append("at once" if row.settles == 0 else _fmt_steps(row.settles))
    cells += [_fmt(value, digits) for value in row.values_at]
    cells += [
        _fmt(row.final, digits),
        f"{_fmt(row.iqm_final, digits)} [{_fmt(row.iqm_ci[0], digits)}, "
        f"{_fmt(row.iqm_ci[1], digits)}]",
    ]
    return "| " + " | ".join(cells) + " |"


def _anchor(name: str) -> str:
    return f'<a id="{name}"></a>'


def _panels(present: list[LabelResult], envs: Sequence[str]) -> dict[str, list[dict]]:
    panels = {
        env: [
            {
                "label": e.label,
                "curves": e.curves[env],
                "steps": e.steps_of(env),
                "colour": e.colour,
                "default": e.default,
            }
            for e in present
            if env in e.curves
        ]
        for env in envs
    }
    return {env: entries for env, entries in panels.items() if entries}


def experiment_section(
    spec: ExperimentSpec,
    results: Path | None,
    figures: Path,
    seeds: int | None = None,
    steps: int | None = None,
    data: Path | None = None,
) -> tuple[list[str], list[str], list[LabelResult]]:
    """One experiment's Markdown: its figures (and metric figures) and its detailed tables
    (wall time and per environment the statistics), and its collected results."""
    labels = collect(spec, results, seeds, steps, data)
    heading = f"### {spec.name}: {spec.title}"
    present = [entry for entry in labels if entry.curves]
    if not present:
        hint = f"No finished runs yet: `ba2c experiment run {spec.name}`."
        return [heading, "", hint, ""], [], labels
    panels = _panels(present, spec.envs)
    paths = plot_experiment(spec.title, panels, figures / spec.name)
    figure_lines = [
        _anchor(f"figure-{spec.name}"),
        "",
        heading,
        "",
        f"![{spec.name}]({paths[0].relative_to(figures.parent).as_posix()}) "
        f"([PDF]({paths[1].relative_to(figures.parent).as_posix()}); "
        f"[tables](#tables-{spec.name}))",
        "",
    ]
    table_lines = [
        _anchor(f"tables-{spec.name}"),
        "",
        heading,
        "",
        _fmt_wall_time(present),
        "",
    ]
    for metric in spec.metric_figures:
        shown, table = metric_section(spec, present, metric, figures)
        figure_lines += shown
        table_lines += table
    checkpoints = [c for c in CHECKPOINTS if c <= (steps or spec.steps)]
    for env in panels:
        levels = LEVELS.get(env, ())
        settles = env in SETTLING_ENVS
        header = [
            "label",
            "seeds",
            *(f"to {lv:g}" for lv in levels),
            *(["reward per step settles"] if settles else []),
            *(f"@{c / 1000:g}k" for c in checkpoints),
            "final",
            "IQM final [95% CI]",
        ]
        rows = summary_rows(present, env, levels, checkpoints)
        digits = digits_for([v for row in rows for v in (*row.values_at, row.final)])
        table_lines += [
            f"**{env}** — median over seeds (levels: env steps until the median curve "
            f"first reaches them, exact to {CURVE_EVERY} steps; final: each run's mean over "
            f"the last {FINAL_FRACTION:.0%} of its curve"
            + ("; settles: the reward per step, read without the curve's lag" if settles else "")
            + ")",
            "",
            "| " + " | ".join(header) + " |",
            "|---" * len(header) + "|",
        ]
        table_lines += [_render_row(row, digits, settles) for row in rows]
        found = improvements(present, env)
        if found:
            table_lines += [
                "",
                f"P({found[0].reference} > other), final values, [95% CI]:",
                "",
            ]
            table_lines += [
                f"- vs {item.other}: {item.probability:.2f} [{item.ci[0]:.2f}, {item.ci[1]:.2f}]"
                for item in found
            ]
        table_lines.append("")
    missing = [f"{e.label} ({e.algorithm})" for e in labels if not e.curves]
    if missing:
        table_lines += ["Not run (no finished runs): " + ", ".join(missing), ""]
    return figure_lines, table_lines, labels


def metric_curves(records: list[RunData], metric: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The per-update ``metric`` of ``records`` as (runs, bins) means per
    :data:`~ba2c.run_folder.METRICS_EVERY` env steps (cut to the shortest run) and the env
    step at the end of each bin; None when no run kept it."""
    kept = [record for record in records if metric in record.metrics]
    if not kept:
        return None
    length = min(len(record.metrics[metric][0]) for record in kept)
    last = min(record.steps for record in kept)  # the last bin ends with the run
    return (
        np.stack([record.metrics[metric][0][:length] for record in kept]),
        np.minimum(METRICS_EVERY * np.arange(1, length + 1), last),
    )


def metric_section(
    spec: ExperimentSpec, labels: list[LabelResult], metric: str, figures: Path
) -> tuple[list[str], list[str]]:
    """Markdown lines of one metric figure of ``spec`` (median and min-max band over seeds
    per label, log scale; the paper's Fig. 10 for the critic's MSE) and of a table of the
    metric's mean over all updates and seeds per label."""
    panels: dict[str, list[dict]] = {}
    rows: list[str] = []
    for env in spec.envs:
        for entry in labels:
            found = metric_curves(entry.records.get(env, []), metric)
            if found is None:
                continue
            curves, steps = found
            panels.setdefault(env, []).append(
                {
                    "label": entry.label,
                    "curves": curves,
                    "steps": steps,
                    "colour": entry.colour,
                    "default": entry.default,
                }
            )
            means = [record.metric_mean(metric) for record in entry.records[env]]
            means = [value for value in means if value is not None]
            rows.append(f"| {env} | {entry.label} | {len(means)} | {np.mean(means):.4g} |")
    if not panels:
        return [], [f"No run of {spec.name} kept `{metric}`.", ""]
    name = metric.replace("/", "-")
    paths = plot_experiment(
        f"{spec.title}: {metric}",
        panels,
        figures / f"{spec.name}-{name}",
        ylabel=metric,
        log_y=True,
    )
    shown = [
        f"![{spec.name} {metric}]({paths[0].relative_to(figures.parent).as_posix()}) "
        f"([PDF]({paths[1].relative_to(figures.parent).as_posix()}))",
        "",
    ]
    return shown, [
        f"`{metric}`, mean over all updates and seeds:",
        "",
        "| environment | label | seeds | mean |",
        "|---|---|---|---|",
        *rows,
        "",
    ]


def claims_rows(
    collected: dict[str, list[LabelResult]], specs: dict[str, ExperimentSpec] | None = None
) -> list[ClaimRow]:
    """The paper's claims beside what these runs measured: for each collected experiment
    (in order), the claims its spec names (in order), one or more rows each; one row per
    finding (:func:`~ba2c.experiments.claims.judge_report`). ``specs`` maps experiment
    names to their specs (default: the built-in experiments)."""
    claims_of = {}
    for name in collected:
        spec = (specs or {}).get(name) or EXPERIMENTS.get(name)
        if spec is None:
            raise ValueError(
                f"claims of experiment {name!r}: no spec by that name; pass its "
                "spec in specs={name: spec}"
            )
        claims_of[name] = spec.claims
    return judge_report(collected, claims_of)


def _fmt_p(row: ClaimRow) -> str:
    return "" if row.probability is None else f"{row.probability:.2f}"


def _fmt_verdict(row: ClaimRow) -> str:
    return f"{row.verdict} (provisional)" if row.provisional else row.verdict


def claims_table(
    collected: dict[str, list[LabelResult]],
    specs: dict[str, ExperimentSpec] | None = None,
    rows: list[ClaimRow] | None = None,
) -> list[str]:
    """The claims check as Markdown lines (none when no collected experiment names a
    claim); ``rows``: the :func:`claims_rows` of ``collected``, if already judged."""
    rows = claims_rows(collected, specs) if rows is None else rows
    if not rows:
        return []
    low = 1.0 - DECISIVE
    lines = [
        _anchor("claims"),
        "",
        "## Claims check",
        "",
        "Each experiment's spec names the claims checked on it; a row is one finding (the "
        "same runs read by several figures are one row, naming them all). P is the "
        "bootstrap probability over seeds that the paper's direction holds (the seeds of "
        "each configuration resampled with replacement): consistent at "
        f"P >= {DECISIVE:.1f}, not consistent at P <= {low:.1f}, inconclusive in between "
        "(five other seeds could reverse it) or when the runs cannot decide (the measured "
        f"column says what is missing). A row resting on fewer seeds than the paper's "
        f"{PAPER_SEEDS} is marked provisional. A run's final value is its curve's mean "
        f"over the last {FINAL_FRACTION:.0%} of the run, here and in the tables. The runs "
        "column gives the finished runs of all the row's experiments plan.",
        "",
        verdict_counts(rows),
        "",
        "| claim | paper | measured here | P | verdict | runs |",
        "|---|---|---|---|---|---|",
    ]
    done = {name: finished_of_planned(labels) for name, labels in collected.items()}
    for row in rows:
        runs = ", ".join(done[e] for e in row.experiments if e in done)
        measured = row.measured + (f" — provisional: {row.provisional}" if row.provisional else "")
        lines.append(
            f"| {row.claim} | {row.paper} | {measured} | {_fmt_p(row)} | "
            f"{_fmt_verdict(row)} | {runs} |"
        )
    return lines + [""] + disagreements(rows)


def verdict_counts(rows: list[ClaimRow]) -> str:
    """``"In all, N findings: a consistent, b not consistent, c inconclusive (d of them
    provisional: ...)."``"""
    counts = ", ".join(
        f"{sum(row.verdict == verdict for row in rows)} {verdict}" for verdict in VERDICTS
    )
    provisional = sum(bool(row.provisional) for row in rows)
    text = f"In all, {len(rows)} finding{'' if len(rows) == 1 else 's'}: {counts}"
    if provisional:
        text += (
            f" ({provisional} of them provisional: resting on fewer seeds than the "
            f"paper's {PAPER_SEEDS})"
        )
    return text + "."


def claims_summary(rows: list[ClaimRow]) -> list[str]:
    """The claims check in a few terminal lines: the verdict counts, then each claim the
    runs contradict with what was measured (none when no claim was checked)."""
    if not rows:
        return []
    lines = [f"Claims check: {verdict_counts(rows)}"]
    contradicted = [row for row in rows if row.verdict == NOT_CONSISTENT]
    if contradicted:
        lines.append(
            "Findings not consistent with the claim they check "
            "(the report says what bears on each):"
        )
        lines += [f"  - {row.claim}: measured {row.measured}" for row in contradicted]
    return lines


def finished_of_planned(labels: list[LabelResult]) -> str:
    """``"finished/planned"`` runs of one experiment's collected labels."""
    finished = sum(len(runs) for entry in labels for runs in entry.runs.values())
    planned = sum(sum(entry.planned.values()) for entry in labels)
    return f"{finished}/{planned}"


def disagreements(rows: list[ClaimRow]) -> list[str]:
    """Markdown lines for the claims judged "not consistent": each with the documented
    differences between these runs and the paper's that bear on it by what it measured
    (:data:`~ba2c.experiments.claims.DIFFERENCES`, chosen by
    :func:`~ba2c.experiments.claims.base.bearing_of`), each difference spelled out once
    below the list. None when the runs contradict no
    claim."""
    contradicted = [row for row in rows if row.verdict == NOT_CONSISTENT]
    if not contradicted:
        return []
    lines = [
        "### The claims these runs contradict, and what bears on them",
        "",
        "Each claim judged not consistent above, with the documented differences between "
        "these runs and the paper's (or, for this project's own goals, where the project "
        "discusses them) that can bear on it by what it measured: five other seeds only "
        "where P is undecided or the row is provisional, the learning-rate floor only in "
        "runs long enough for it to bind, termination only where episodes terminate, the "
        "libraries only where a library is compared. None named: the direction is decided "
        "over seeds and no documented difference applies; the finding stands as measured.",
        "",
    ]
    named: list[str] = []
    for row in contradicted:
        reasons = ", ".join(f"**{key}**" for key in row.bearing) or "none"
        p = "" if row.probability is None else f" (P = {row.probability:.2f})"
        lines.append(
            f"- {row.claim}: paper {row.paper}; measured {row.measured}{p}. "
            f"Bearing on it: {reasons}."
        )
        named += [key for key in row.bearing if key not in named]
    if named:
        lines += ["", "The differences:", ""]
        lines += [f"- **{key}**: {DIFFERENCES[key]}." for key in named]
    return lines + [""]


# --- the summary ---------------------------------------------------------------------------


@dataclass
class PhaseScore:
    """One algorithm's scores on one environment at one phase (early or late)."""

    name: str
    seeds: int
    iqm: float
    ci: tuple[float, float]
    scores: np.ndarray


def _phase_scores(entry: LabelResult, env: str, name: str) -> tuple[PhaseScore, PhaseScore]:
    """``(early, late)``: each run's curve at :data:`EARLY_FRACTION` of the run, and its
    final value; their IQM with a bootstrap 95% CI."""
    curves, steps = entry.curves[env], entry.steps_of(env)
    at = int(np.flatnonzero(steps <= EARLY_FRACTION * steps[-1])[-1:].max(initial=0))
    found = []
    for scores in (curves[:, at], finals(curves)):
        low, high = stratified_bootstrap_ci(iqm, scores[:, None])
        found.append(PhaseScore(name, len(curves), iqm(scores), (low, high), scores))
    return found[0], found[1]


def environment_summary(collected: dict[str, list[LabelResult]]) -> list[str]:
    """Markdown lines of the one-table summary: per environment, BA2C (the FG pair at the
    paper's defaults; in a preset's grid the preset, named in its cells) against the best
    PPO library early (each run's curve at :data:`EARLY_FRACTION` of the run) and late (its
    final value), as IQM over seeds with a bootstrap 95% CI, and the probability of improvement
    of BA2C over that library. Each environment is read from the first experiment that
    ran BA2C and the most libraries there."""
    chosen: dict[str, tuple[int, str, LabelResult, list[LabelResult]]] = {}
    for experiment, labels in collected.items():
        for env in {env for e in labels for env in e.curves}:
            candidates = [e for e in labels if e.algorithm == "ba2c" and env in e.curves]
            ba2c = next(
                (e for e in candidates if "preset" in e.overrides),
                next((e for e in candidates if not e.overrides), None),
            )
            libraries = [e for e in labels if e.algorithm in LIBRARIES and env in e.curves]
            if ba2c is None or not libraries:
                continue
            if env not in chosen or len(libraries) > chosen[env][0]:
                chosen[env] = (len(libraries), experiment, ba2c, libraries)
    if not chosen:
        return []
    lines = [
        "| environment | from | BA2C early | best library early | P(BA2C > it) early "
        "| BA2C late | best library late | P(BA2C > it) late |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for env in sorted(chosen, key=lambda e: list(LEVELS).index(e) if e in LEVELS else 99):
        _, experiment, ba2c, libraries = chosen[env]
        own = _phase_scores(ba2c, env, ba2c.label if ba2c.overrides else "")
        others = [_phase_scores(e, env, LIBRARIES[e.algorithm]) for e in libraries]
        cells = [env, f"[{experiment}](#figure-{experiment})"]
        for phase in (0, 1):
            mine = own[phase]
            best = max((o[phase] for o in others), key=lambda s: s.iqm)
            digits = digits_for([mine.iqm, best.iqm])
            p = probability_of_improvement(mine.scores[:, None], best.scores[:, None])
            named = f"{mine.name} " if mine.name else ""
            cells += [
                f"{named}{mine.iqm:.{digits}f} [{mine.ci[0]:.{digits}f}, "
                f"{mine.ci[1]:.{digits}f}] (n={mine.seeds})",
                f"{best.name} {best.iqm:.{digits}f} [{best.ci[0]:.{digits}f}, "
                f"{best.ci[1]:.{digits}f}] (n={best.seeds})",
                f"{p:.2f}",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _sources(results: Path | None, data: Path | None) -> str:
    """Where the report's runs come from, for its header line."""
    found = [
        f"the run records in `{data}`" if data is not None else "",
        f"the run folders in `{results}`" if results is not None else "",
    ]
    return " and ".join(text for text in found if text)


def write_report(
    names: list[str],
    results: Path | None,
    out: Path,
    seeds: int | None = None,
    steps: int | None = None,
    notes: list[str] | None = None,
    data: Path | None = None,
    claims: list[ClaimRow] | None = None,
) -> Path:
    """Write ``out/report.md`` and ``out/report.html`` (figures in ``out/figures``) from
    the records in ``data`` and the run folders in ``results`` (either may be None).
    ``claims``, if given, receives the claims check's rows (e.g. for
    :func:`claims_summary`)."""
    if results is None and data is None:
        raise ValueError("write_report: give a results folder, a data folder or both")
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    collected: dict[str, list[LabelResult]] = {}
    specs: dict[str, ExperimentSpec] = {}
    figure_lines: list[str] = []
    table_lines: list[str] = []
    for name in names:
        spec = get_spec(name)
        shown, tables, labels = experiment_section(spec, results, figures, seeds, steps, data)
        collected[spec.name], specs[spec.name] = labels, spec
        figure_lines += shown
        table_lines += tables
    rows = claims_rows(collected, specs)
    if claims is not None:
        claims.extend(rows)
    summary = environment_summary(collected)
    lines = [
        "# BA2C experiment report",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M')} from {_sources(results, data)}; "
        f"curves kept every {CURVE_EVERY} env steps (steps to a level are exact to "
        f"{CURVE_EVERY} steps).",
        "",
        *(notes or []),
    ]
    if rows:
        lines += [f"**Claims check: {verdict_counts(rows)}** ([the table](#claims))", ""]
    if summary:
        lines += [
            _anchor("summary"),
            "",
            "## Summary: BA2C against the best PPO library",
            "",
            "IQM over seeds [bootstrap 95% CI] of each run's curve at the first "
            f"{EARLY_FRACTION:.0%} of the run (early) and of its final value (late: its "
            f"mean over the last {FINAL_FRACTION:.0%}); the best library is the one with "
            "the highest IQM at that phase; P(BA2C > it): the probability that a BA2C run "
            "beats a run of that library (rliable's probability of improvement).",
            "",
            *summary,
            "",
        ]
    contents = [f"- [{name}: {specs[name].title}](#figure-{name})" for name in collected]
    lines += [
        "## Contents",
        "",
        *(["- [Summary](#summary)"] if summary else []),
        "- [Figures](#figures)",
        *(f"    {line}" for line in contents),
        *(["- [Claims check](#claims)"] if rows else []),
        "- [Detailed tables](#tables)",
        *(f"    - [{name}](#tables-{name})" for name in collected),
        "",
        _anchor("figures"),
        "",
        "## Figures",
        "",
        "Median over seeds and min-max band; each panel's title gives its seed counts; the "
        "paper's default of a sweep is drawn thicker.",
        "",
        *figure_lines,
    ]
    lines += claims_table(collected, specs, rows)
    lines += [_anchor("tables"), "", "## Detailed tables", "", *table_lines]
    markdown = "\n".join(lines) + "\n"
    write_atomically(out / "report.md", markdown)
    write_atomically(out / "report.html", markdown_to_html(markdown))
    return out / "report.md"


#: The report page's style: readable tables and figures that fit the page; verdict cells
#: coloured (consistent green, not consistent red, inconclusive grey, provisional hatched).
STYLE = (
    "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;"
    "line-height:1.4;}table{border-collapse:collapse;margin:1em 0;}"
    "td,th{border:1px solid #ccc;padding:3px 8px;font-size:88%;vertical-align:top;}"
    "th{background:#f2f2f2;}img{max-width:100%;}h3{margin-top:2em;}"
    "td.v-consistent{background:#d4edda;}td.v-not-consistent{background:#f8d7da;}"
    "td.v-inconclusive{background:#e9ecef;}"
    "td.provisional{background-image:repeating-linear-gradient(45deg,transparent,"
    "transparent 6px,rgba(0,0,0,.06) 6px,rgba(0,0,0,.06) 12px);}"
)


def _colour_verdicts(body: str) -> str:
    """Give each verdict cell of the HTML its class (:data:`STYLE`)."""

    def cell(match: re.Match) -> str:
        verdict, provisional = match.group(1), match.group(2)
        classes = "v-" + verdict.replace(" ", "-") + (" provisional" if provisional else "")
        return f'<td class="{classes}">{match.group(0)[4:]}'

    pattern = "|".join(re.escape(v) for v in sorted(VERDICTS, key=len, reverse=True))
    return re.sub(rf"<td>({pattern})( \(provisional\))?</td>", cell, body)


def markdown_to_html(markdown: str) -> str:
    """The report's Markdown as a standalone HTML page (Python-Markdown with tables),
    verdict cells coloured."""
    import markdown as python_markdown

    body = _colour_verdicts(python_markdown.markdown(markdown, extensions=["tables"]))
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>BA2C report</title>"
        f"<style>{STYLE}</style></head><body>\n" + body + "\n</body></html>\n"
    )

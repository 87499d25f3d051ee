"""The report: figures, tables and a claims check for finished experiment runs.

``write_report`` reads the finished runs of each experiment — their compact records in a
data folder (``docs/results/data``, the committed runs), their run folders in a results
folder, or both — and writes ``report.md`` and ``report.html`` with one figure (PNG + PDF)
per experiment, a table of env steps until the median curve reaches each level, the median
curve at fixed steps, the IQM of each run's final curve value with a stratified-bootstrap
95% CI, the probability that BA2C beats each other label, and a table that sets each claim
of the paper that an experiment's spec names beside what was measured here (the checks are
in :mod:`ba2c.experiments.claims`), followed by the claims the runs contradict, each with the
documented differences between these runs and the paper's that bear on it.

Every run is read as its compact record (:class:`ba2c.run_folder.RunData`; a run folder is
read through the same record), so the curves are kept at every 256th env step and the
report of a record and of its run folder are the same: steps to a level are exact to 256
steps, the curve is tabulated at multiples of 256 steps (:data:`CHECKPOINTS`), finals are
the runs' last values. Each experiment's section gives its runs' measured wall time (the
sum of their records' ``seconds``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import write_atomically
from ..run_folder import CURVE_EVERY, METRICS_EVERY, RunData
from .claims import (  # noqa: F401
    BARELY,
    DIFFERENCES,
    FINAL_FRACTION,
    INITIAL_STEPS,
    NOT_CONSISTENT,
    VERDICTS,
    ClaimRow,
    LabelResult,
    critic_mse,
    judge_report,
)
from .plots import colour_of, plot_experiment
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


def collect(
    spec: ExperimentSpec,
    results: Path | None,
    seeds: int | None = None,
    steps: int | None = None,
    data: Path | None = None,
) -> list[LabelResult]:
    """Curves (kept every 256 env steps) and records of the finished runs of ``spec``, per
    label and environment, from the records in ``data`` and the run folders in
    ``results`` (a record first)."""
    runs = expand(spec, seeds, steps)
    by_label: dict[str, LabelResult] = {}
    for index, variant in enumerate(spec.variants):
        by_label[variant.label] = LabelResult(
            variant.label,
            variant.algorithm,
            dict(variant.overrides),
            colour_of(variant.label, variant.algorithm, dict(variant.overrides), index),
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


@dataclass
class Improvement:
    """P(reference > other) of the final curve values, with its 95% CI."""

    reference: str
    other: str
    probability: float
    ci: tuple[float, float]


def summary_rows(
    labels: list[LabelResult], env: str, levels: tuple[float, ...], checkpoints: list[int]
) -> list[SummaryRow]:
    """The statistics of each label with runs on ``env``."""
    rows = []
    for entry in labels:
        if env not in entry.curves:
            continue
        curves, steps = entry.curves[env], entry.steps_of(env)
        finals = curves[:, -1:]
        low, high = stratified_bootstrap_ci(iqm, finals)
        rows.append(
            SummaryRow(
                entry.label,
                len(curves),
                [steps_to_level(curves, level, steps) for level in levels],
                [median_value_at(curves, c, steps) for c in checkpoints],
                float(np.median(finals)),
                float(iqm(finals)),
                (float(low), float(high)),
            )
        )
    return rows


def improvements(labels: list[LabelResult], env: str) -> list[Improvement]:
    """P(first label > each other label) on ``env``, final curve values."""
    present = [entry for entry in labels if env in entry.curves]
    if len(present) < 2:
        return []
    reference, others = present[0], present[1:]
    found = []
    for entry in others:
        x, y = reference.curves[env][:, -1:], entry.curves[env][:, -1:]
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


def _render_row(row: SummaryRow) -> str:
    cells = [row.label, str(row.seeds)]
    cells += [_fmt_steps(value) for value in row.steps_to_levels]
    cells += [_fmt(value) for value in row.values_at]
    cells += [
        _fmt(row.final),
        f"{_fmt(row.iqm_final)} [{_fmt(row.iqm_ci[0])}, {_fmt(row.iqm_ci[1])}]",
    ]
    return "| " + " | ".join(cells) + " |"


def experiment_section(
    spec: ExperimentSpec,
    results: Path | None,
    figures: Path,
    seeds: int | None = None,
    steps: int | None = None,
    data: Path | None = None,
) -> tuple[list[str], list[LabelResult]]:
    """Markdown lines of one experiment (figure, wall time and tables) and its collected
    results."""
    labels = collect(spec, results, seeds, steps, data)
    lines = [f"## {spec.name}: {spec.title}", ""]
    present = [entry for entry in labels if entry.curves]
    if not present:
        hint = f"No finished runs yet: `ba2c experiment run {spec.name}`."
        return lines + [hint, ""], labels
    panels = {
        env: [
            {
                "label": e.label,
                "curves": e.curves[env],
                "steps": e.steps_of(env),
                "colour": e.colour,
            }
            for e in present
            if env in e.curves
        ]
        for env in spec.envs
    }
    panels = {env: entries for env, entries in panels.items() if entries}
    paths = plot_experiment(spec.title, panels, figures / spec.name)
    lines += [
        f"![{spec.name}]({paths[0].relative_to(figures.parent).as_posix()}) "
        f"([PDF]({paths[1].relative_to(figures.parent).as_posix()}))",
        "",
        _fmt_wall_time(present),
        "",
    ]
    for metric in spec.metric_figures:
        lines += metric_section(spec, present, metric, figures)
    checkpoints = [c for c in CHECKPOINTS if c <= (steps or spec.steps)]
    for env in panels:
        levels = LEVELS.get(env, ())
        header = [
            "label",
            "seeds",
            *(f"to {lv:g}" for lv in levels),
            *(f"@{c / 1000:g}k" for c in checkpoints),
            "final",
            "IQM final [95% CI]",
        ]
        lines += [
            f"**{env}** — median over seeds (levels: env steps until the median curve "
            f"first reaches them, exact to {CURVE_EVERY} steps)",
            "",
            "| " + " | ".join(header) + " |",
            "|---" * len(header) + "|",
        ]
        lines += [_render_row(row) for row in summary_rows(present, env, levels, checkpoints)]
        found = improvements(present, env)
        if found:
            lines += ["", f"P({found[0].reference} > other), final curve value, [95% CI]:", ""]
            lines += [
                f"- vs {item.other}: {item.probability:.2f} [{item.ci[0]:.2f}, {item.ci[1]:.2f}]"
                for item in found
            ]
        lines.append("")
    missing = [f"{e.label} ({e.algorithm})" for e in labels if not e.curves]
    if missing:
        lines += ["Not run (no finished runs): " + ", ".join(missing), ""]
    return lines, labels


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
) -> list[str]:
    """Markdown lines of one metric figure of ``spec`` (median and min-max band over seeds
    per label, log scale; the paper's Fig. 10 for the critic's MSE) and a table of the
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
                {"label": entry.label, "curves": curves, "steps": steps, "colour": entry.colour}
            )
            means = [record.metric_mean(metric) for record in entry.records[env]]
            means = [value for value in means if value is not None]
            rows.append(f"| {env} | {entry.label} | {len(means)} | {np.mean(means):.4g} |")
    if not panels:
        return [f"No run of {spec.name} kept `{metric}`.", ""]
    name = metric.replace("/", "-")
    paths = plot_experiment(
        f"{spec.title}: {metric}",
        panels,
        figures / f"{spec.name}-{name}",
        ylabel=metric,
        log_y=True,
    )
    return [
        f"![{spec.name} {metric}]({paths[0].relative_to(figures.parent).as_posix()}) "
        f"([PDF]({paths[1].relative_to(figures.parent).as_posix()}))",
        "",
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
    (in order), the claims its spec names (in order), one or more
    ``(claim, paper, measured, verdict)`` rows each. ``specs`` maps experiment names to
    their specs (default: the built-in experiments)."""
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
    lines = [
        "## Claims check",
        "",
        "Each experiment's spec names the claims checked on it. Verdicts: consistent, "
        "not consistent, inconclusive (the runs cannot decide; the measured column says "
        "what is missing). A claim's final value of a run is its curve's mean over the "
        f'last {FINAL_FRACTION:.0%} of the run (median over seeds); the tables\' "final" '
        "column is the curve's last value. A claim is judged on the runs finished so far: "
        "the runs column gives its experiment's finished runs of all it plans (each "
        "figure's tables give each label's seeds).",
        "",
        verdict_counts(rows),
        "",
        "| claim | paper | measured here | verdict | runs |",
        "|---|---|---|---|---|",
    ]
    done = {f"{name}: ": finished_of_planned(labels) for name, labels in collected.items()}
    lines += [
        f"| {row.claim} | {row.paper} | {row.measured} | {row.verdict} | "
        f"{next((runs for name, runs in done.items() if row.claim.startswith(name)), '')} |"
        for row in rows
    ]
    return lines + [""] + disagreements(rows)


def verdict_counts(rows: list[ClaimRow]) -> str:
    """``"In all, N checks: a consistent, b not consistent, c inconclusive."``"""
    counts = ", ".join(
        f"{sum(row.verdict == verdict for row in rows)} {verdict}" for verdict in VERDICTS
    )
    return f"In all, {len(rows)} check{'' if len(rows) == 1 else 's'}: {counts}."


def claims_summary(rows: list[ClaimRow]) -> list[str]:
    """The claims check in a few terminal lines: the verdict counts, then each claim the
    runs contradict with what was measured (none when no claim was checked)."""
    if not rows:
        return []
    lines = [f"Claims check: {verdict_counts(rows)}"]
    contradicted = [row for row in rows if row.verdict == NOT_CONSISTENT]
    if contradicted:
        lines.append("Not consistent with the paper (the report says what bears on each):")
        lines += [f"  - {row.claim}: measured {row.measured}" for row in contradicted]
    return lines


def finished_of_planned(labels: list[LabelResult]) -> str:
    """``"finished/planned"`` runs of one experiment's collected labels."""
    finished = sum(len(runs) for entry in labels for runs in entry.runs.values())
    planned = sum(sum(entry.planned.values()) for entry in labels)
    return f"{finished}/{planned}"


def disagreements(rows: list[ClaimRow]) -> list[str]:
    """Markdown lines for the claims judged "not consistent": each with the documented
    differences between these runs and the paper's that bear on it
    (:data:`~ba2c.experiments.claims.DIFFERENCES`), the likely reasons, each difference
    spelled out once below the list. None when the runs contradict no claim."""
    contradicted = [row for row in rows if row.verdict == NOT_CONSISTENT]
    if not contradicted:
        return []
    lines = [
        "### The claims these runs contradict, and why they may",
        "",
        "Each claim judged not consistent above, with what is documented to bear on it "
        "(the differences between these runs and the paper's; for this project's own goals, "
        "where the project discusses them): the likely reasons, not a proof.",
        "",
    ]
    named: list[str] = []
    for row in contradicted:
        reasons = ", ".join(f"**{key}**" for key in row.bearing) or "none documented"
        lines.append(
            f"- {row.claim}: paper {row.paper}; measured {row.measured}. Bearing on it: {reasons}."
        )
        named += [key for key in row.bearing if key not in named]
    lines += ["", "The differences:", ""]
    lines += [f"- **{key}**: {DIFFERENCES[key]}." for key in named]
    return lines + [""]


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
    lines = [
        "# BA2C experiment report",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M')} from {_sources(results, data)}; "
        f"curves kept every {CURVE_EVERY} env steps (steps to a level are exact to "
        f"{CURVE_EVERY} steps).",
        "",
    ]
    lines += list(notes or [])
    collected: dict[str, list[LabelResult]] = {}
    specs: dict[str, ExperimentSpec] = {}
    sections: list[str] = []
    for name in names:
        spec = get_spec(name)
        section, labels = experiment_section(spec, results, figures, seeds, steps, data)
        collected[spec.name], specs[spec.name] = labels, spec
        sections += section
    rows = claims_rows(collected, specs)
    if claims is not None:
        claims.extend(rows)
    lines += claims_table(collected, specs, rows)
    lines += sections
    markdown = "\n".join(lines) + "\n"
    write_atomically(out / "report.md", markdown)
    write_atomically(out / "report.html", markdown_to_html(markdown))
    return out / "report.md"


#: The report page's style: readable tables and figures that fit the page.
STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;}"
    "table{border-collapse:collapse;margin:1em 0;}td,th{border:1px solid #ccc;"
    "padding:3px 8px;font-size:90%;}img{max-width:100%;}"
)


def markdown_to_html(markdown: str) -> str:
    """The report's Markdown as a standalone HTML page (Python-Markdown with tables)."""
    import markdown as python_markdown

    body = python_markdown.markdown(markdown, extensions=["tables"])
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>BA2C report</title>"
        f"<style>{STYLE}</style></head><body>\n" + body + "\n</body></html>\n"
    )

"""The report: figures, tables and a claims check for finished experiment runs.

``write_report`` reads the finished runs of each experiment from the results folder and
writes ``report.md`` and ``report.html`` with one figure (PNG + PDF) per experiment, a
table of env steps until the median curve reaches each level, the median curve at fixed
steps, the IQM of each run's final curve value with a stratified-bootstrap 95% CI, the
probability that BA2C beats each other label, and a table that sets each claim of the paper
that an experiment's spec names beside what was measured here (the checks are in
:mod:`ba2c.experiments.claims`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..files import write_atomically
from .claims import BARELY, INITIAL_STEPS, ClaimRow, critic_mse, run_claims  # noqa: F401
from .plots import colour_of, plot_experiment
from .runner import RunSpec, expand, is_finished, load_curve
from .specs import EXPERIMENTS, LEVELS, ExperimentSpec, get_spec
from .stats import (
    iqm,
    median_value_at,
    probability_of_improvement,
    steps_to_level,
    stratified_bootstrap_ci,
)

CHECKPOINTS = (25_000, 50_000, 100_000, 256_000)


@dataclass
class LabelResult:
    label: str
    algorithm: str
    overrides: dict
    colour: str
    curves: dict[str, np.ndarray] = field(default_factory=dict)  # env -> (seeds, steps)
    runs: dict[str, list[RunSpec]] = field(default_factory=dict)


def collect(spec: ExperimentSpec, results: Path, seeds: int | None = None,
            steps: int | None = None) -> list[LabelResult]:
    """Curves of the finished runs of ``spec``, per label and environment."""
    runs = expand(spec, seeds, steps)
    by_label: dict[str, LabelResult] = {}
    for index, variant in enumerate(spec.variants):
        by_label[variant.label] = LabelResult(
            variant.label, variant.algorithm, dict(variant.overrides),
            colour_of(variant.label, variant.algorithm, dict(variant.overrides), index))
    for run in runs:
        if not is_finished(results, run):
            continue
        entry = by_label[run.label]
        entry.runs.setdefault(run.env, []).append(run)
    for entry in by_label.values():
        for env, env_runs in entry.runs.items():
            curves = [load_curve(results, run) for run in env_runs]
            length = min(len(c) for c in curves)
            entry.curves[env] = np.stack([c[:length] for c in curves])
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


def summary_rows(labels: list[LabelResult], env: str, levels: tuple[float, ...],
                 checkpoints: list[int]) -> list[SummaryRow]:
    """The statistics of each label with runs on ``env``."""
    rows = []
    for entry in labels:
        if env not in entry.curves:
            continue
        curves = entry.curves[env]
        finals = curves[:, -1:]
        low, high = stratified_bootstrap_ci(iqm, finals)
        rows.append(SummaryRow(entry.label, len(curves),
                               [steps_to_level(curves, level) for level in levels],
                               [median_value_at(curves, c) for c in checkpoints],
                               float(np.median(finals)), float(iqm(finals)),
                               (float(low), float(high))))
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
        found.append(Improvement(reference.label, entry.label,
                                 float(probability_of_improvement(x, y)),
                                 (float(low), float(high))))
    return found


def _fmt_steps(value: int | None) -> str:
    return "never" if value is None else f"{value / 1000:.0f}k"


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or math.isnan(value):
        return "n/a"
    return f"{value:.{digits}f}"


def _render_row(row: SummaryRow) -> str:
    cells = [row.label, str(row.seeds)]
    cells += [_fmt_steps(value) for value in row.steps_to_levels]
    cells += [_fmt(value) for value in row.values_at]
    cells += [_fmt(row.final), f"{_fmt(row.iqm_final)} [{_fmt(row.iqm_ci[0])}, "
              f"{_fmt(row.iqm_ci[1])}]"]
    return "| " + " | ".join(cells) + " |"


def experiment_section(spec: ExperimentSpec, results: Path, figures: Path,
                       seeds: int | None = None, steps: int | None = None
                       ) -> tuple[list[str], list[LabelResult]]:
    """Markdown lines of one experiment (figure and tables) and its collected results."""
    labels = collect(spec, results, seeds, steps)
    lines = [f"## {spec.name}: {spec.title}", ""]
    present = [entry for entry in labels if entry.curves]
    if not present:
        hint = f"No finished runs yet: `ba2c experiment run {spec.name}`."
        return lines + [hint, ""], labels
    panels = {env: [{"label": e.label, "curves": e.curves[env], "colour": e.colour}
                    for e in present if env in e.curves] for env in spec.envs}
    panels = {env: entries for env, entries in panels.items() if entries}
    paths = plot_experiment(spec.title, panels, figures / spec.name)
    lines += [f"![{spec.name}]({paths[0].relative_to(figures.parent).as_posix()}) "
              f"([PDF]({paths[1].relative_to(figures.parent).as_posix()}))", ""]
    checkpoints = [c for c in CHECKPOINTS if c <= (steps or spec.steps)]
    for env in panels:
        levels = LEVELS.get(env, ())
        header = ["label", "seeds", *(f"to {lv:g}" for lv in levels),
                  *(f"@{c // 1000}k" for c in checkpoints), "final", "IQM final [95% CI]"]
        lines += [f"**{env}** — median over seeds (levels: env steps until the median curve "
                  "first reaches them)", "", "| " + " | ".join(header) + " |",
                  "|---" * len(header) + "|"]
        lines += [_render_row(row) for row in summary_rows(present, env, levels, checkpoints)]
        found = improvements(present, env)
        if found:
            lines += ["", f"P({found[0].reference} > other), final curve value, [95% CI]:", ""]
            lines += [f"- vs {item.other}: {item.probability:.2f} [{item.ci[0]:.2f}, "
                      f"{item.ci[1]:.2f}]" for item in found]
        lines.append("")
    missing = [f"{e.label} ({e.algorithm})" for e in labels if not e.curves]
    if missing:
        lines += ["Not run (no finished runs): " + ", ".join(missing), ""]
    return lines, labels


def claims_rows(collected: dict[str, list[LabelResult]], results: Path,
                specs: dict[str, ExperimentSpec] | None = None) -> list[ClaimRow]:
    """The paper's claims beside what these runs measured: for each collected experiment
    (in order), the claims its spec names (in order), one or more
    ``(claim, paper, measured, verdict)`` rows each. ``specs`` maps experiment names to
    their specs (default: the built-in experiments)."""
    rows: list[ClaimRow] = []
    for name, labels in collected.items():
        spec = (specs or {}).get(name) or EXPERIMENTS.get(name)
        if spec is None:
            raise ValueError(f"claims of experiment {name!r}: no spec by that name; pass its "
                             "spec in specs={name: spec}")
        rows += run_claims(spec.name, spec.claims, labels, results)
    return rows


def claims_table(collected: dict[str, list[LabelResult]], results: Path,
                 specs: dict[str, ExperimentSpec] | None = None) -> list[str]:
    """The claims check as Markdown lines (none when no collected experiment names a
    claim)."""
    rows = claims_rows(collected, results, specs)
    if not rows:
        return []
    lines = ["## Claims check", "",
             "Each experiment's spec names the claims checked on it. Verdicts: consistent, "
             "not consistent, inconclusive (the runs cannot decide; the measured column says "
             "what is missing).", "",
             "| claim | paper | measured here | verdict |", "|---|---|---|---|"]
    lines += [f"| {claim} | {paper} | {measured} | {verdict} |"
              for claim, paper, measured, verdict in rows]
    return lines + [""]


def write_report(names: list[str], results: Path, out: Path, seeds: int | None = None,
                 steps: int | None = None, notes: list[str] | None = None) -> Path:
    """Write ``out/report.md`` and ``out/report.html`` (figures in ``out/figures``)."""
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    lines = ["# BA2C experiment report", "",
             f"Generated {time.strftime('%Y-%m-%d %H:%M')} from `{results}`.", ""]
    lines += list(notes or [])
    collected: dict[str, list[LabelResult]] = {}
    specs: dict[str, ExperimentSpec] = {}
    sections: list[str] = []
    for name in names:
        spec = get_spec(name)
        section, labels = experiment_section(spec, results, figures, seeds, steps)
        collected[spec.name], specs[spec.name] = labels, spec
        sections += section
    lines += claims_table(collected, results, specs)
    lines += sections
    markdown = "\n".join(lines) + "\n"
    write_atomically(out / "report.md", markdown)
    write_atomically(out / "report.html", markdown_to_html(markdown))
    return out / "report.md"


#: The report page's style: readable tables and figures that fit the page.
STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;}"
         "table{border-collapse:collapse;margin:1em 0;}td,th{border:1px solid #ccc;"
         "padding:3px 8px;font-size:90%;}img{max-width:100%;}")


def markdown_to_html(markdown: str) -> str:
    """The report's Markdown as a standalone HTML page (Python-Markdown with tables)."""
    import markdown as python_markdown

    body = python_markdown.markdown(markdown, extensions=["tables"])
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>BA2C report</title>"
            f"<style>{STYLE}</style></head><body>\n" + body + "\n</body></html>\n")

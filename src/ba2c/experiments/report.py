"""The report: figures, tables and a claims check for finished experiment runs.

``write_report`` reads the finished runs of each experiment from the results folder and
writes ``report.md`` and ``report.html`` with one figure (PNG + PDF) per experiment, a
table of env steps until the median curve reaches each level, the median curve at fixed
steps, the IQM of each run's final curve value with a stratified-bootstrap 95% CI, the
probability that BA2C beats each other label, and a table that sets each claim of the paper
beside what was measured here.
"""

from __future__ import annotations

import csv
import html
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..agent.curve import base_case, rewards_from_curve
from .plots import colour_of, plot_experiment
from .runner import RunSpec, expand, is_finished, load_curve, run_folder
from .specs import LEVELS, ExperimentSpec, get_spec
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


def _fmt_steps(value: int | None) -> str:
    return "never" if value is None else f"{value / 1000:.0f}k"


def _fmt(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def critic_mse(results: Path, runs: list[RunSpec]) -> float | None:
    """Mean over updates and seeds of the critic's MSE to its TD targets (BA2C runs)."""
    values = []
    for run in runs:
        path = run_folder(results, run) / "metrics.csv"
        if not path.exists():
            continue
        with open(path, newline="") as handle:
            column = [float(row["critic/mse_value_vs_td_target"]) for row in csv.DictReader(handle)
                      if row.get("critic/mse_value_vs_td_target")]
        if column:
            values.append(np.mean(column))
    return float(np.mean(values)) if values else None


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
        reference = next((e for e in present if env in e.curves), None)
        for entry in present:
            if env not in entry.curves:
                continue
            curves = entry.curves[env]
            finals = curves[:, -1:]
            low, high = stratified_bootstrap_ci(iqm, finals)
            cells = [entry.label, str(len(curves))]
            cells += [_fmt_steps(steps_to_level(curves, lv)) for lv in levels]
            cells += [_fmt(median_value_at(curves, c)) for c in checkpoints]
            cells += [_fmt(float(np.median(finals))), f"{iqm(finals):.2f} [{low:.2f}, {high:.2f}]"]
            lines.append("| " + " | ".join(cells) + " |")
        others = [e for e in present if e is not reference and env in e.curves]
        if reference is not None and others:
            lines += ["", f"P({reference.label} > other), final curve value, [95% CI]:", ""]
            for entry in others:
                x, y = reference.curves[env][:, -1:], entry.curves[env][:, -1:]
                p = probability_of_improvement(x, y)
                low, high = stratified_bootstrap_ci(probability_of_improvement, x, y)
                lines.append(f"- vs {entry.label}: {p:.2f} [{low:.2f}, {high:.2f}]")
        lines.append("")
    missing = [f"{e.label} ({e.algorithm})" for e in labels if not e.curves]
    if missing:
        lines += ["Not run (no finished runs): " + ", ".join(missing), ""]
    return lines, labels


def _label(labels: list[LabelResult], algorithm: str, **overrides) -> LabelResult | None:
    for entry in labels:
        if entry.algorithm == algorithm and all(entry.overrides.get(k) == v
                                                for k, v in overrides.items()) and (
                overrides or not entry.overrides):
            return entry
    return None


#: The untrained policy's level: the mean reward over a run's first env steps (10 episodes
#: of Pendulum), recovered from the curve; the curve's base case is a fixed number instead.
INITIAL_STEPS = 2000
#: "Barely improves": less than this fraction of BA2C's improvement over the same steps.
BARELY = 0.25


def claims_rows(collected: dict[str, list[LabelResult]], results: Path
                ) -> list[tuple[str, str, str, str]]:
    """The paper's headline claims beside what these runs measured:
    ``(claim, paper, measured, verdict)`` per claim whose experiment was collected."""
    rows = []
    env = "Pendulum-v1"

    def steps_of(entry: LabelResult | None, level: float) -> int | str | None:
        if entry is None or env not in entry.curves:
            return "not run"
        return steps_to_level(entry.curves[env], level)

    def improvement(entry: LabelResult | None) -> float | None:
        """Median final curve minus the median mean reward of the first steps."""
        if entry is None or env not in entry.curves:
            return None
        curves = entry.curves[env]
        initial = [rewards_from_curve(c[:INITIAL_STEPS], base_case(env)).mean() for c in curves]
        return float(np.median(curves[:, -1]) - np.median(initial))

    fig1d = collected.get("fig1d")
    if fig1d is not None:
        ba2c, sb3 = _label(fig1d, "ba2c"), _label(fig1d, "sb3")
        b3, s3 = steps_of(ba2c, -3.0), steps_of(sb3, -3.0)
        rows.append(("Pendulum: BA2C's median reaches -3 after ~80k steps", "~80k",
                     _show(b3), _verdict(b3, lambda v: v <= 120_000)))
        rows.append(("Pendulum: SB3 PPO's median reaches -3 after ~160k steps", "~160k",
                     _show(s3), _verdict(s3, lambda v: v >= 100_000)))
        b4, s4 = steps_of(ba2c, -4.0), steps_of(sb3, -4.0)
        ratio = (s4 / b4) if isinstance(b4, int) and isinstance(s4, int) else None
        rows.append(("Pendulum: at -4, SB3 needs up to 3x BA2C's samples", "up to 3x",
                     "n/a" if ratio is None else f"{ratio:.1f}x ({_show(s4)} vs {_show(b4)})",
                     "not measured" if ratio is None else
                     ("consistent" if ratio > 1 else "not reproduced")))
        if ba2c is not None and sb3 is not None and env in ba2c.curves and env in sb3.curves:
            fb, fs = np.median(ba2c.curves[env][:, -1]), np.median(sb3.curves[env][:, -1])
            rows.append(("Pendulum: SB3 wins late (higher curve at the end)", "SB3 > BA2C",
                         f"SB3 {fs:.2f}, BA2C {fb:.2f}",
                         "consistent" if fs > fb else "not reproduced"))
        ba2c_rise = improvement(ba2c)
        for library, name in (("rllib", "RLlib"), ("dopamine", "Dopamine")):
            rise = improvement(_label(fig1d, library))
            claim = f"Pendulum: {name} PPO barely improves"
            if rise is None or ba2c_rise is None:
                rows.append((claim, "flat", "not run", "not measured"))
            else:
                rows.append((claim, "flat",
                             f"{rise:+.2f} reward per step vs its first {INITIAL_STEPS:,} steps "
                             f"(BA2C {ba2c_rise:+.2f})",
                             "consistent" if rise < BARELY * ba2c_rise else "not reproduced"))
    for name in ("fig1a", "fig9"):
        labels = collected.get(name)
        if labels is None:
            continue
        fg = [e for e in labels if e.overrides.get("critic", "fg") == "fg" and env in e.curves]
        torch = [e for e in labels if e.overrides.get("critic") == "torch" and env in e.curves]
        fg_mse = critic_mse(results, [r for e in fg for r in e.runs.get(env, [])])
        torch_mse = critic_mse(results, [r for e in torch for r in e.runs.get(env, [])])
        measured = ("n/a" if fg_mse is None or torch_mse is None else
                    f"FG {fg_mse:.3g} vs PyTorch {torch_mse:.3g} ({torch_mse / fg_mse:.1f}x)")
        verdict = ("not measured" if fg_mse is None or torch_mse is None else
                   "consistent" if torch_mse >= 10 * fg_mse else
                   "partly (lower, not 10x)" if torch_mse > fg_mse else "not reproduced")
        rows.append((f"{name}: FG-BNN critic's MSE to its TD targets an order of magnitude "
                     "below the PyTorch critic's", ">= 10x lower", measured, verdict))
        fgfg, tt = _label(labels, "ba2c"), _label(labels, "ba2c", actor="torch", critic="torch")
        a, b = steps_of(fgfg, -3.0), steps_of(tt, -3.0)
        rows.append((f"{name}: FG actor and critic reach -3 before PyTorch actor and critic",
                     "FG faster", f"FG {_show(a)}, PyTorch {_show(b)}",
                     _compare_faster(a, b)))
    return rows


def claims_table(collected: dict[str, list[LabelResult]], results: Path) -> list[str]:
    """The claims check as Markdown lines (none when no claim's experiment was run)."""
    rows = claims_rows(collected, results)
    if not rows:
        return []
    lines = ["## Claims check", "", "| claim (paper) | paper | measured here | verdict |",
             "|---|---|---|---|"]
    lines += [f"| {claim} | {paper} | {measured} | {verdict} |"
              for claim, paper, measured, verdict in rows]
    return lines + [""]


def _show(value) -> str:
    if isinstance(value, str):
        return value
    return _fmt_steps(value)


def _verdict(value, ok) -> str:
    if isinstance(value, str):
        return "not measured"
    if value is None:
        return "not reproduced (not reached within the run)"
    return "consistent" if ok(value) else "not reproduced"


def _compare_faster(a, b) -> str:
    if isinstance(a, str) or isinstance(b, str):
        return "not measured"
    if a is None:
        return "not reproduced"
    return "consistent" if b is None or a < b else "not reproduced"


def write_report(names: list[str], results: Path, out: Path, seeds: int | None = None,
                 steps: int | None = None, notes: list[str] | None = None) -> Path:
    """Write ``out/report.md`` and ``out/report.html`` (figures in ``out/figures``)."""
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    lines = ["# BA2C experiment report", "",
             f"Generated {time.strftime('%Y-%m-%d %H:%M')} from `{results}`.", ""]
    lines += list(notes or [])
    collected: dict[str, list[LabelResult]] = {}
    sections: list[str] = []
    for name in names:
        spec = get_spec(name)
        section, labels = experiment_section(spec, results, figures, seeds, steps)
        collected[spec.name] = labels
        sections += section
    lines += claims_table(collected, results)
    lines += sections
    markdown = "\n".join(lines) + "\n"
    (out / "report.md").write_text(markdown)
    (out / "report.html").write_text(markdown_to_html(markdown))
    return out / "report.md"


def markdown_to_html(markdown: str) -> str:
    """The small Markdown subset the report uses (headings, tables, images, lists) as a
    standalone HTML page."""
    body: list[str] = []
    table: list[list[str]] = []

    def flush_table() -> None:
        if not table:
            return
        body.append("<table>")
        for index, cells in enumerate(table):
            tag = "th" if index == 0 else "td"
            body.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells)
                        + "</tr>")
        body.append("</table>")
        table.clear()

    for line in markdown.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= {"-"} for c in cells):
                table.append(cells)
            continue
        flush_table()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif line.startswith("- "):
            body.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush_table()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;}"
             "table{border-collapse:collapse;margin:1em 0;}td,th{border:1px solid #ccc;"
             "padding:3px 8px;font-size:90%;}img{max-width:100%;}")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>BA2C report</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def _inline(text: str) -> str:
    import re

    escaped = html.escape(text, quote=False)
    escaped = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r"<img alt='\1' src='\2'>", escaped)
    escaped = re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r"<a href='\2'>\1</a>", escaped)
    escaped = re.sub(r"`([^`]+)`", r"<code>\1</code>", escaped)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", escaped)

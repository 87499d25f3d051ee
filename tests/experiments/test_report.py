"""The report's data and rendering: numbers (None where a level is never reached) in the
data, formatted only in the Markdown; the HTML page from the Markdown."""

from __future__ import annotations

import numpy as np

from ba2c.experiments import ExperimentSpec, Variant
from ba2c.experiments.report import (
    LabelResult,
    _render_row,
    collect,
    finished_of_planned,
    improvements,
    markdown_to_html,
    summary_rows,
)

ENV = "Pendulum-v1"


def _label(name: str, finals: list[float]) -> LabelResult:
    entry = LabelResult(name, "ba2c", {}, "#000000")
    entry.curves[ENV] = np.stack([np.linspace(-7.0, final, 30_000) for final in finals])
    return entry


def test_summary_rows_hold_numbers_and_none():
    labels = [_label("fast", [-2.0, -2.5, -3.5]), _label("slow", [-5.0, -5.5, -6.0])]
    rows = summary_rows(labels, ENV, (-4.0, -3.0), [25_000, 50_000])
    fast, slow = rows
    assert fast.seeds == 3 and slow.steps_to_levels == [None, None]
    assert isinstance(fast.steps_to_levels[0], int) and fast.steps_to_levels[0] < 30_000
    assert fast.values_at[1] is None  # the runs are shorter than 50k
    assert fast.final == -2.5 and fast.iqm_ci[0] <= fast.iqm_final <= fast.iqm_ci[1]
    line = _render_row(slow)
    assert line.startswith("| slow | 3 | never | never | ") and "| n/a |" in line
    found = improvements(labels, ENV)
    assert [(f.reference, f.other, f.probability) for f in found] == [("fast", "slow", 1.0)]


def test_html_from_markdown():
    page = markdown_to_html(
        "# T\n\n**bold** `x` ![f](figures/a.png)\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n- item\n"
    )
    assert page.startswith("<!DOCTYPE html>") and "<h1>T</h1>" in page
    assert "<strong>bold</strong>" in page and "<code>x</code>" in page
    assert 'src="figures/a.png"' in page and page.count("<td>") == 2
    assert "<li>item</li>" in page


def test_collect_counts_the_runs_an_experiment_plans_and_those_finished(tmp_path):
    spec = ExperimentSpec(
        "plans", "Plans", (Variant("A", "ba2c", {}), Variant("B", "sb3", {})), seeds=3
    )
    labels = collect(spec, tmp_path / "no-results")
    assert [entry.planned for entry in labels] == [{ENV: 3}, {ENV: 3}]
    assert finished_of_planned(labels) == "0/6"
    labels[0].runs[ENV] = ["a run", "another"]  # as collect files finished runs
    assert finished_of_planned(labels) == "2/6"

"""Compact run records end to end on a tiny grid: the grid writes each run's record into a
data folder, the report from the records alone (no results folder) has the same tables as
the report from the run folders, a grid with only the records runs nothing, and the
command line exports, runs and reports with --data."""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ba2c import run_folder as rf
from ba2c.agent.curve import base_case, rewards_from_curve
from ba2c.cli import main
from ba2c.experiments import ExperimentSpec, Variant, expand, load_spec_file, run_grid
from ba2c.experiments.report import write_report
from ba2c.experiments.runner import RunSpec, estimate_seconds, is_finished, load_curve, run_folder

TINY = {"n_envs": 8, "pre_execution_factor": 1}
STEPS = 1000  # not a multiple of 256: the last value is kept too
SPEC = ExperimentSpec(
    "records",
    "Records grid",
    (
        Variant("BA2C", "ba2c", TINY),
        Variant("BA2C torch critic", "ba2c", {**TINY, "critic": "torch"}),
    ),
    steps=STEPS,
    seeds=2,
)


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> tuple[Path, Path]:
    """The tiny grid run once with a data folder: (results, data)."""
    base = tmp_path_factory.mktemp("grid")
    results, data = base / "results", base / "data"
    counts = run_grid(expand(SPEC), results, log=lambda m: None, data=data)
    assert counts == {"skipped": 0, "ran": 4, "failed": 0, "busy": 0}
    return results, data


@pytest.fixture
def registered(monkeypatch):
    import ba2c.experiments.specs as specs

    monkeypatch.setitem(specs.EXPERIMENTS, SPEC.name, SPEC)


def _tables(report: Path) -> list[str]:
    """The report's lines without its header line (date and sources)."""
    return [line for line in report.read_text().splitlines() if not line.startswith("Generated ")]


def test_each_run_has_a_record_that_keeps_what_the_report_needs(grid):
    results, data = grid
    for run in expand(SPEC):
        folder = run_folder(results, run)
        path = rf.data_path(data, run.key)
        assert path.name == f"{run.key}.json.gz"
        record = json.loads(gzip.decompress(path.read_bytes()))
        assert record["format"] == rf.DATA_FORMAT and record["key"] == run.key
        assert record["run"]["seed"] == run.seed and record["config"] == run.full_config()
        assert record["provenance"]["libraries"]["numpy"] == np.__version__
        assert record["seconds"] > 0
        loaded = rf.RunData.read(path)
        curve = load_curve(results, run)
        # the curve at env steps 256, 512, 768 and the last one (1000), to 1e-6
        np.testing.assert_array_equal(loaded.curve_steps, [256, 512, 768, 1000])
        np.testing.assert_allclose(loaded.curve, curve[[255, 511, 767, 999]], rtol=0, atol=5e-7)
        # the untrained level: the mean of the first 1000 (< 2000) rewards
        assert loaded.initial_steps == STEPS
        assert loaded.initial_reward == pytest.approx(
            rewards_from_curve(curve, base_case("Pendulum-v1")).mean(), abs=1e-9
        )
        episodes = rf.read_episodes(folder)
        np.testing.assert_array_equal(loaded.episodes[:, [0, 2]], episodes[:, [0, 2]])
        np.testing.assert_allclose(loaded.episodes[:, 1], episodes[:, 1], rtol=1e-7)
        _, count = loaded.metrics["critic/mse_value_vs_td_target"]
        assert count.sum() == len(rf.read_metrics(folder)["step"]) == STEPS // 8
        assert loaded.metric_mean("critic/mse_value_vs_td_target") == pytest.approx(
            rf.read_metrics(folder)["critic/mse_value_vs_td_target"].mean(), rel=1e-6
        )
        # a run folder read as its record gives the same record
        assert rf.export_record(folder) == record


def test_the_report_from_the_records_alone_equals_the_report_from_the_run_folders(
    grid, tmp_path, registered
):
    results, data = grid
    from_folders = write_report([SPEC.name], results, tmp_path / "folders")
    records = tmp_path / "data"
    shutil.copytree(data, records)
    from_records = write_report([SPEC.name], None, tmp_path / "records", data=records)
    both = write_report([SPEC.name], results, tmp_path / "both", data=records)
    assert _tables(from_records) == _tables(from_folders) == _tables(both)
    text = from_records.read_text()
    assert f"from the run records in `{records}`; curves kept every 256 env steps" in text
    assert "| BA2C | 2 |" in text and "| BA2C torch critic | 2 |" in text
    assert "exact to 256 steps" in text
    seconds = sum(rf.RunData.read(path).seconds for path in records.glob("*.json.gz"))
    assert f"Measured wall time: {seconds:,.0f} s" in text and "over 4 runs" in text
    assert (tmp_path / "records" / "figures" / "records.png").stat().st_size > 5000


def test_a_grid_with_only_the_records_runs_nothing(grid, tmp_path):
    _, data = grid
    fresh = tmp_path / "fresh-clone-results"
    messages: list[str] = []
    counts = run_grid(expand(SPEC), fresh, log=messages.append, data=data)
    assert counts == {"skipped": 4, "ran": 0, "failed": 0, "busy": 0}
    assert "4 of 4 runs already finished: skipped" in messages
    assert not (fresh / "runs").exists()
    assert all(is_finished(None, run, data) for run in expand(SPEC))
    assert not any(is_finished(fresh, run) for run in expand(SPEC))


def test_a_grid_run_with_data_exports_the_runs_finished_before(grid, tmp_path):
    results, _ = grid
    data = tmp_path / "data"
    messages: list[str] = []
    assert run_grid(expand(SPEC), results, log=messages.append, data=data)["skipped"] == 4
    assert "4 runs finished before: records written to" in messages[0]
    assert sorted(p.name for p in data.iterdir()) == sorted(
        f"{run.key}.json.gz" for run in expand(SPEC)
    )


def test_the_command_line_exports_and_reports_from_the_records(grid, tmp_path, registered, capsys):
    results, data = grid
    exported = tmp_path / "exported"
    assert main(["experiment", "export", "--results", str(results), "--data", str(exported)]) == 0
    assert "Exported 4 finished runs" in capsys.readouterr().out
    for path in exported.iterdir():  # the same run gives the same bytes
        assert path.read_bytes() == (data / path.name).read_bytes()
    assert main(["experiment", "export", "--results", str(results), "--data", str(exported)]) == 0
    assert "Exported 0 finished runs" in capsys.readouterr().out
    out = tmp_path / "report"
    assert main(["report", SPEC.name, "--data", str(exported), "--out", str(out)]) == 0
    assert "| BA2C | 2 |" in (out / "report.md").read_text()
    # without --out, a report from records alone has nowhere to go by default
    assert main(["report", SPEC.name, "--data", str(exported)]) == 2
    assert "--out DIR" in capsys.readouterr().err
    assert main(["report", "--data", str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert f"--data {tmp_path / 'missing'}: no such folder" in capsys.readouterr().err


def test_experiment_run_with_data_skips_recorded_runs(grid, tmp_path, capsys):
    _, data = grid
    spec_path = tmp_path / "records.toml"
    spec_path.write_text(
        'name = "records"\nsteps = 1000\nseeds = 2\n'
        '[[variants]]\nlabel = "BA2C"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
        '[[variants]]\nlabel = "BA2C torch critic"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1, "
        'critic = "torch" }\n'
    )
    results = tmp_path / "results"
    assert (
        main(
            [
                "experiment",
                "run",
                str(spec_path),
                "--results",
                str(results),
                "--data",
                str(data),
                "--progress-every",
                "0",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "ran 0, skipped 4 finished" in out
    assert f"--data {data}" in out.split("Report: ")[1]


def test_an_unreadable_or_foreign_record_is_a_one_line_error(tmp_path):
    path = tmp_path / "0123456789abcdef.json.gz"
    path.write_bytes(b"not gzip")
    with pytest.raises(
        ValueError,
        match=r"cannot read the run record .*; delete it, then write it again: "
        r"'ba2c experiment export'",
    ):
        rf.RunData.read(path)
    path.write_bytes(gzip.compress(json.dumps({"format": 99, "key": "x"}).encode()))
    with pytest.raises(ValueError, match="run record of format 99, this ba2c reads format 1"):
        rf.read_data(path)


def test_a_metric_figure_is_drawn_from_the_records(grid, tmp_path, monkeypatch):
    """Fig. 10's kind of figure: the critic's MSE per 2,048 env steps, from records alone,
    with the mean over updates and seeds per label (that of the records' bins)."""
    import ba2c.experiments.specs as specs

    _, data = grid
    metric = "critic/mse_value_vs_td_target"
    spec = ExperimentSpec(
        SPEC.name, SPEC.title, SPEC.variants, steps=STEPS, seeds=2, metric_figures=(metric,)
    )
    monkeypatch.setitem(specs.EXPERIMENTS, spec.name, spec)
    out = tmp_path / "report"
    write_report([spec.name], None, out, data=data)
    text = (out / "report.md").read_text()
    assert (out / "figures" / "records-critic-mse_value_vs_td_target.png").stat().st_size > 0
    means = {}
    for run in expand(spec):
        means.setdefault(run.label, []).append(
            rf.RunData.read(rf.data_path(data, run.key)).metric_mean(metric)
        )
    for label, values in means.items():
        assert f"| Pendulum-v1 | {label} | 2 | {np.mean(values):.4g} |" in text
    with pytest.raises(ValueError, match="not kept in run records"):
        ExperimentSpec("x", "x", SPEC.variants, metric_figures=("actor/fallbacks",))


def test_run_time_estimates_come_from_the_most_alike_finished_runs():
    def run(algorithm, env, steps=1000, **overrides):
        return RunSpec("x", algorithm, env, 0, steps, overrides)

    measured = [
        ({"algorithm": "ba2c", "env": "A", "steps": 1000, "overrides": {}}, 10.0),
        ({"algorithm": "ba2c", "env": "A", "steps": 1000, "overrides": {}}, 30.0),
        ({"algorithm": "ba2c", "env": "A", "steps": 2000, "overrides": {"critic": "torch"}}, 8.0),
        ({"algorithm": "ba2c", "env": "B", "steps": 1000, "overrides": {}}, 100.0),
        ({"algorithm": "sb3", "env": "A", "steps": 1000}, 50.0),
        ({"algorithm": "ba2c"}, 1e6),  # a record without its run's description: ignored
    ]
    estimates = estimate_seconds(
        [
            run("ba2c", "A"),  # its own configuration: median of 10 and 30 s per 1000 steps
            run("ba2c", "A", 4000, critic="torch"),  # 4 ms per step
            run("ba2c", "A", 1000, alpha=0.07),  # its approximators (FG) on A: median 10, 30
            run("ba2c", "A", 1000, critic="torch", lr=0.1),  # a torch critic on A: 4 ms
            run("ba2c", "A", 1000, actor="ivon"),  # same algorithm on A: median of 10, 30, 4
            run("ba2c", "C", 500),  # same algorithm anywhere: median of 10, 30, 4, 100 per 1000
            run("sb3", "B", 2000),  # SB3 anywhere
            run("rllib", "A"),  # nothing to go by
        ],
        measured,
    )
    assert estimates == pytest.approx(
        [20.0, 16.0, 20.0, 4.0, 10.0, 10.0, 100.0, None], nan_ok=False
    )


def test_experiment_status_counts_what_is_left_and_estimates_it(grid, tmp_path, capsys):
    results, data = grid
    spec_path = tmp_path / "records.toml"
    spec_path.write_text(  # the grid's two configurations, with a third seed
        'name = "records"\nsteps = 1000\nseeds = 3\n'
        '[[variants]]\nlabel = "BA2C"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
        '[[variants]]\nlabel = "BA2C torch critic"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1, "
        'critic = "torch" }\n'
    )
    fresh = tmp_path / "no-results"
    args = ["experiment", "status", str(spec_path), "--results", str(fresh), "--data", str(data)]
    assert main([*args, "--workers", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    # each pending run takes the median time of its own configuration's finished seeds
    seconds = {}
    for path in data.iterdir():
        record = rf.read_data(path)
        seconds.setdefault(record["run"]["label"], []).append(record["seconds"])
    expected = sum(float(np.median(values)) for values in seconds.values()) / 3600
    assert out[0] == f"records: 4 of 6 runs finished, 2 left, about {expected:.1f} h of run time"
    assert out[1].startswith("  Pendulum-v1: 4 of 6 finished")
    assert out[2].startswith("In all: 4 of 6 distinct runs finished, 2 left")
    assert f"about {expected / 2:.1f} h on 2 worker(s)" in out[3]
    assert out[4] == (
        f"Run the rest: ba2c experiment run {spec_path} --results {fresh} --data {data} --workers 2"
    )
    assert not fresh.exists()  # it only reads
    # a pending run killed mid-way continues from its checkpoint: said, counted in full
    pending = [run for run in expand(load_spec_file(spec_path)) if not is_finished(None, run, data)]
    (run_folder(fresh, pending[0])).mkdir(parents=True)
    (run_folder(fresh, pending[0]) / rf.CHECKPOINT).write_bytes(b"")
    assert main(args) == 0
    assert (
        f"  1 of those left have a checkpoint in {fresh}/runs/ and continue from it"
        in capsys.readouterr().out
    )
    # the run folders count as finished as well, and with every run finished nothing is left
    assert (
        main(["experiment", "status", str(spec_path), "--results", str(results), "--seeds", "2"])
        == 0
    )
    assert capsys.readouterr().out.splitlines() == [
        "records: 4 of 4 runs finished",
        "In all: 4 of 4 distinct runs finished",
    ]
    assert main([*args[:-1], str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err

"""``ba2c experiment add`` and the other experiment commands end to end with tiny runs: a
run trained by hand is filed under the key the grid gives the same configuration, so the
grid skips it and the report counts it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ba2c import run_folder as rf
from ba2c.cli import main
from ba2c.experiments import expand, load_spec_file, run_grid
from ba2c.experiments.runner import is_finished, run_folder

TRAIN = [
    "train",
    "--n-envs",
    "8",
    "--steps",
    "16",
    "--pre-execution-factor",
    "1",
    "--no-progress",
    "--no-tensorboard",
    "--seed",
    "1",
]
SPEC = (
    'name = "by-hand"\nsteps = 16\nseeds = 2\n[[variants]]\nlabel = "BA2C"\n'
    "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
)


@pytest.fixture(scope="module")
def hand_run(tmp_path_factory) -> Path:
    runs = tmp_path_factory.mktemp("runs")
    assert main([*TRAIN, "--runs-dir", str(runs), "--name", "hand"]) == 0
    return runs / "hand"


def test_a_hand_run_is_filed_where_the_grid_looks_and_reported(hand_run, tmp_path, capsys):
    spec_path = tmp_path / "by-hand.toml"
    spec_path.write_text(SPEC)
    results = tmp_path / "results"
    assert main(["experiment", "add", str(hand_run), "--results", str(results)]) == 0
    assert "Added" in capsys.readouterr().out
    runs = expand(load_spec_file(spec_path))
    assert [is_finished(results, run) for run in runs] == [False, True]  # seed 1 only
    filed = run_folder(results, runs[1])
    record = rf.read_record(filed)
    assert record["key"] == runs[1].key and record["provenance"]["ba2c"]
    assert record["extra"]["added_from"] == str(hand_run.resolve())
    # the grid skips the filed run and runs the other seed
    assert (
        main(
            [
                "experiment",
                "run",
                str(spec_path),
                "--results",
                str(results),
                "--progress-every",
                "0",
            ]
        )
        == 0
    )
    assert "ran 1, skipped 1 finished" in capsys.readouterr().out
    # the filed run is the run the grid would have made
    reference = tmp_path / "reference"
    assert run_grid(runs[1:], reference, log=lambda m: None)["ran"] == 1
    grid_folder = run_folder(reference, runs[1])
    for name in (rf.CURVE, rf.EPISODES):
        assert (filed / name).read_bytes() == (grid_folder / name).read_bytes(), name
    assert main(["report", str(spec_path), "--results", str(results)]) == 0
    assert "| BA2C | 2 |" in (results / "report" / "report.md").read_text()


def test_adding_twice_or_an_unfinished_run_is_refused(hand_run, tmp_path, capsys):
    results = tmp_path / "results"
    assert main(["experiment", "add", str(hand_run), "--results", str(results)]) == 0
    assert main(["experiment", "add", str(hand_run), "--results", str(results)]) == 2
    assert "already holds a finished run of this configuration" in capsys.readouterr().err
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    saved = json.loads((hand_run / rf.CONFIG).read_text())
    (unfinished / rf.CONFIG).write_text(json.dumps({**saved, "total_steps": 32}))
    rf.write_curve(unfinished, rf.read_curve(hand_run))
    rf.write_episodes(unfinished, [])
    assert main(["experiment", "add", str(unfinished), "--results", str(results)]) == 2
    err = capsys.readouterr().err
    assert "its curve has 16 of its 32 steps" in err and f"--resume {unfinished}" in err
    assert main(["experiment", "add", str(tmp_path / "nope")]) == 2
    assert "has no config.json" in capsys.readouterr().err


def test_report_reads_old_grid_results(tmp_path, monkeypatch):
    """Grid results of older versions: episodes.csv with only returns, run.json without
    format or provenance."""
    import ba2c.experiments.specs as specs
    from ba2c.experiments.report import write_report

    spec_path = tmp_path / "old.toml"
    spec_path.write_text(SPEC.replace("by-hand", "old"))
    spec = load_spec_file(spec_path)
    monkeypatch.setitem(specs.EXPERIMENTS, "old", spec)
    for run in expand(spec):
        folder = run_folder(tmp_path, run)
        folder.mkdir(parents=True)
        curve = np.linspace(-7.0, -6.0, 16) + run.seed
        (folder / "curve.csv").write_text(
            "env_step,curve\n"
            + "".join(f"{step},{value!r}\n" for step, value in enumerate(curve.tolist(), 1))
        )
        (folder / "episodes.csv").write_text("return\n-100.5\n")
        (folder / "run.json").write_text(json.dumps({"run": run.__dict__, "key": run.key}))
        np.testing.assert_array_equal(rf.read_curve(folder), curve)
        np.testing.assert_array_equal(rf.read_episodes(folder), [[np.nan, -100.5, np.nan]])
    text = write_report(["old"], tmp_path, tmp_path / "report").read_text()
    assert "| BA2C | 2 |" in text and "-5.50" in text  # median final of -6 and -5


def test_experiment_list_names_every_experiment(capsys):
    from ba2c.experiments.specs import EXPERIMENTS

    assert main(["experiment", "list"]) == 0
    out = capsys.readouterr().out
    assert all(f"{name} " in out for name in EXPERIMENTS)
    # and what a spec file's variant can run, SB3's SAC included
    assert "sb3 (Stable-Baselines3 PPO)" in out and "sb3_sac (Stable-Baselines3 SAC)" in out

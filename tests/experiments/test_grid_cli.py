"""``ba2c experiment run`` as a user meets it: bad counts are one-line errors, only complete
runs count as finished, the printed hints work, progress is shown, Ctrl-C keeps every
finished run and stops the workers, and a Ray address without a cluster fails fast."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from ba2c.cli import main
from ba2c.experiments import ExperimentSpec, Variant, expand, load_spec_file, run_grid
from ba2c.experiments.runner import (
    GridJob,
    IncompleteRunError,
    execute_run,
    is_finished,
    run_folder,
    store_result,
)

TINY = {"n_envs": 8, "pre_execution_factor": 1}


def _spec_file(folder: Path, steps: int, seeds: int = 1, name: str = "mine") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nsteps = {steps}\nseeds = {seeds}\n'
        '[[variants]]\nlabel = "BA2C"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
    )
    return path


@pytest.mark.parametrize(
    ("flag", "value"), [("--steps", "-5"), ("--steps", "0"), ("--seeds", "0"), ("--workers", "0")]
)
def test_counts_below_one_are_refused(tmp_path, flag, value, capsys):
    results = tmp_path / "results"
    assert main(["experiment", "run", "fig1a", flag, value, "--results", str(results)]) == 2
    err = capsys.readouterr().err
    assert err == f"ba2c experiment run: error: {flag} {value}: must be >= 1\n"
    assert not results.exists()


def test_expand_uses_given_counts_and_rejects_zero():
    spec = ExperimentSpec("s", "s", (Variant("BA2C", "ba2c", TINY),), steps=100, seeds=3)
    assert [(r.seed, r.steps) for r in expand(spec)] == [(0, 100), (1, 100), (2, 100)]
    assert [(r.seed, r.steps) for r in expand(spec, 1, 7)] == [(0, 7)]
    for seeds, steps in ((0, None), (None, 0), (None, -5)):
        with pytest.raises(ValueError, match="must be an integer >= 1"):
            expand(spec, seeds, steps)


def test_an_incomplete_curve_is_never_stored_as_finished(tmp_path):
    spec = ExperimentSpec("s", "s", (Variant("BA2C", "ba2c", TINY),), steps=16, seeds=1)
    run = expand(spec)[0]
    payload = execute_run(GridJob(run, run_folder(tmp_path, run)))
    assert len(payload["curve"]) == 16
    for curve in (payload["curve"][:10], [], payload["curve"][:15] + [float("nan")]):
        with pytest.raises(IncompleteRunError, match="not stored as finished"):
            store_result(tmp_path, {**payload, "curve": curve})
        assert not is_finished(tmp_path, run)
    store_result(tmp_path, payload)
    assert is_finished(tmp_path, run)


def test_a_failing_run_is_an_error_for_that_run_only(tmp_path):
    spec = ExperimentSpec(
        "s",
        "s",
        (Variant("BA2C", "ba2c", TINY),),
        envs=("Pendulum-v1", "NoSuchEnv-v1"),
        steps=16,
        seeds=1,
    )
    messages: list[str] = []
    good, bad = expand(spec)
    counts = run_grid([good, bad], tmp_path, log=messages.append)
    assert counts == {"skipped": 0, "ran": 1, "failed": 1, "busy": 0}
    assert is_finished(tmp_path, good) and not is_finished(tmp_path, bad)
    assert any(
        "NoSuchEnv-v1 | seed 0: FAILED: UsageError: cannot create environment" in m
        for m in messages
    )
    assert "Traceback" in (run_folder(tmp_path, bad) / "error.txt").read_text()


def test_the_report_hint_repeats_the_flags_and_names_the_spec_file(tmp_path, capsys):
    spec = _spec_file(tmp_path, steps=400)
    results = tmp_path / "my results"
    assert (
        main(
            [
                "experiment",
                "run",
                str(spec),
                "--steps",
                "24",
                "--seeds",
                "2",
                "--results",
                str(results),
                "--progress-every",
                "0",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    hint = out.split("Report: ")[1].strip()
    assert hint.startswith(f"ba2c report {spec} --seeds 2 --steps 24 --results ")
    assert main(shlex.split(hint)[1:]) == 0
    text = (results / "report" / "report.md").read_text()
    assert "## mine:" in text and "| BA2C | 2 |" in text


def test_progress_lines_show_steps_and_curve(tmp_path, capsys):
    spec = _spec_file(tmp_path, steps=8 * 30)
    assert (
        main(
            [
                "experiment",
                "run",
                str(spec),
                "--results",
                str(tmp_path / "r"),
                "--progress-every",
                "0.000001",
            ]
        )
        == 0
    )
    lines = [
        line
        for line in capsys.readouterr().out.splitlines()
        if line.startswith("  BA2C | Pendulum-v1 | seed 0: ")
    ]
    assert len(lines) >= 10
    assert "/240 steps (" in lines[-1] and ", curve -" in lines[-1]


def _start_grid(spec: Path, results: Path, *flags: str) -> tuple[subprocess.Popen, str]:
    marker = uuid.uuid4().hex
    env = {**os.environ, "BA2C_TEST_MARKER": marker}
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ba2c",
            "experiment",
            "run",
            str(spec),
            "--results",
            str(results),
            *flags,
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    return process, marker


def _processes_with(marker: str) -> list[int]:
    """Live processes started (directly or not) by the tested command."""
    found = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if marker.encode() in environ.read_bytes():
                found.append(int(environ.parent.name))
        except OSError:
            continue
    return found


def _wait_for(condition, process: subprocess.Popen, what: str, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"the grid ended before {what}: {process.communicate()}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_keeps_finished_runs_and_says_how_to_continue(tmp_path, workers):
    spec_path = _spec_file(tmp_path, steps=8 * 5000, seeds=2)
    spec = load_spec_file(spec_path)
    results = tmp_path / "results"
    short = expand(spec, 1, 16)
    assert run_grid(short, results, log=lambda m: None)["ran"] == 1  # finished earlier
    process, marker = _start_grid(spec_path, results, "--workers", workers)
    runs = expand(spec)
    checkpoints = [run_folder(results, run) / "checkpoint.zip" for run in runs]
    needed = checkpoints if workers == "2" else checkpoints[:1]
    _wait_for(lambda: all(c.exists() for c in needed), process, "the checkpoints")
    os.killpg(process.pid, signal.SIGINT)  # as Ctrl-C in a terminal: the whole group
    stopped = time.monotonic()
    out, err = process.communicate(timeout=60)
    assert time.monotonic() - stopped < 30
    assert process.returncode == 130, (out, err)
    assert "Traceback" not in err and "Traceback" not in out
    assert f"Continue with: ba2c experiment run {spec_path} --results {results}" in err
    assert is_finished(results, short[0])
    for run, checkpoint in zip(runs, checkpoints, strict=True):
        assert not is_finished(results, run)
        if checkpoint in needed:
            assert checkpoint.exists()
    time.sleep(0.5)
    assert _processes_with(marker) == []


@pytest.mark.parametrize("address", ["127.0.0.1:1", "ray://127.0.0.1:1", "auto"])
def test_a_ray_address_without_a_cluster_fails_fast(tmp_path, address):
    pytest.importorskip("ray")
    if address == "auto":
        from ray._private.services import canonicalize_bootstrap_address

        try:
            if canonicalize_bootstrap_address("auto") is not None:
                pytest.skip("a Ray cluster is running on this machine")
        except ConnectionError:
            pass
    spec = _spec_file(tmp_path, steps=16)
    started = time.monotonic()
    process, marker = _start_grid(spec, tmp_path / "results", "--ray-address", address)
    try:
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert time.monotonic() - started < 30
    assert process.returncode == 2, (out, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"ba2c experiment run: error: --ray-address {address}: ")
    assert "ray start --head" in err and "--ray-address local" in err
    assert _processes_with(marker) == []
    assert not list((tmp_path / "results").glob("runs/*/run.json"))


def test_run_json_is_written_only_for_the_runs_requested(tmp_path):
    spec = _spec_file(tmp_path, steps=16, seeds=2)
    assert (
        main(
            [
                "experiment",
                "run",
                str(spec),
                "--results",
                str(tmp_path / "r"),
                "--progress-every",
                "0",
            ]
        )
        == 0
    )
    metas = [json.loads(p.read_text()) for p in (tmp_path / "r").glob("runs/*/run.json")]
    assert sorted(m["run"]["seed"] for m in metas) == [0, 1]
    assert all(m["run"]["steps"] == 16 for m in metas)


def test_several_experiments_run_as_one_grid_and_report_together(tmp_path, capsys):
    """``ba2c experiment run A B``: one grid over both (a shared run runs once), and the
    printed report hint works as it is."""
    spec = tmp_path / "one.toml"
    spec.write_text(
        'name = "one"\nsteps = 64\nseeds = 1\n[[variants]]\nlabel = "a"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
    )
    other = tmp_path / "two.toml"
    other.write_text(
        'name = "two"\nsteps = 64\nseeds = 1\n[[variants]]\nlabel = "same"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
        '[[variants]]\nlabel = "b"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1, alpha = 0.07 }\n"
    )
    results = tmp_path / "res"
    code = main(
        [
            "experiment",
            "run",
            str(spec),
            str(other),
            "--results",
            str(results),
            "--progress-every",
            "0",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "one, two: 3 runs" in out and "2 runs to do" in out
    assert len(list((results / "runs").iterdir())) == 2
    hint = out.split("Report: ba2c ")[1].split()
    assert main(hint) == 0
    assert "## two" in (results / "report" / "report.md").read_text()


def test_all_names_every_experiment_of_the_paper_once():
    from ba2c.experiments.commands import experiment_names
    from ba2c.experiments.specs import EXPERIMENTS, PAPER_EXPERIMENTS

    # BOAC, the presets' reported grids
    beyond_the_paper = ("offpolicy", "tuned", "annealed", "boac-scaled", "boac-quick")
    paper = [name for name in EXPERIMENTS if name not in beyond_the_paper]
    assert paper == [
        f"fig{n}"
        for n in ("1a", "1b", "1c", "1d", *map(str, (2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)))
    ]
    assert experiment_names(["all"]) == paper == list(PAPER_EXPERIMENTS)
    for name in beyond_the_paper:
        assert name in EXPERIMENTS and name not in experiment_names(["all"])
    assert experiment_names(["fig1d", "all"])[0] == "fig1d"
    assert len(experiment_names(["fig1d", "all"])) == len(paper)
    assert experiment_names(["offpolicy", "all"]) == ["offpolicy", *paper]

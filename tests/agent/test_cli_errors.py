"""``ba2c train/eval/render`` on bad input: a one-line error (exit code 2) that names the
problem, never a traceback, and never a lost or half-written run."""

from __future__ import annotations

import json
import os
import shutil
import signal
from pathlib import Path

import pytest

import ba2c.run_folder as run_folder
from ba2c import BA2C
from ba2c.cli import main

TINY = ["--n-envs", "4", "--steps", "16", "--pre-execution-factor", "1", "--no-progress"]


def _files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.fixture
def run(tmp_path) -> Path:
    assert main(["train", *TINY, "--runs-dir", str(tmp_path / "runs"), "--name", "old"]) == 0
    return tmp_path / "runs" / "old"


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--env", "NoSuchEnv-v1"], "cannot create environment 'NoSuchEnv-v1'"),
        (["--gamma", "2"], "gamma=2.0 is invalid"),
        (["--steps", "0"], "--steps 0: must be >= 1"),
    ],
)
def test_failing_overwrite_keeps_the_old_run(run, flags, message, capsys):
    before = _files(run)
    args = ["train", *TINY, "--runs-dir", str(run.parent), "--name", "old", "--overwrite"]
    assert main([*args, *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert _files(run) == before


def test_overwrite_replaces_the_run_and_its_tensorboard_logs(run):
    old_events = {p.name for p in (run / "tensorboard").iterdir()}
    assert old_events
    assert (
        main(
            [
                "train",
                *TINY,
                "--runs-dir",
                str(run.parent),
                "--name",
                "old",
                "--overwrite",
                "--seed",
                "7",
            ]
        )
        == 0
    )
    new_events = {p.name for p in (run / "tensorboard").iterdir()}
    assert len(new_events) == 1 and not new_events & old_events
    assert json.loads((run / "config.json").read_text())["seed"] == 7


def test_existing_run_error_names_the_resume_command(run, capsys):
    assert main(["train", *TINY, "--runs-dir", str(run.parent), "--name", "old"]) == 2
    assert f"--resume {run}" in capsys.readouterr().err


def test_resume_refuses_flags_it_would_ignore(run, capsys):
    before = _files(run)
    assert (
        main(
            [
                "train",
                "--resume",
                str(run),
                "--env",
                "HalfCheetah-v5",
                "--seed",
                "3",
                "--n-envs",
                "8",
                "--alpha",
                "0.1",
                "--name",
                "x",
                "--overwrite",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    for flag in ("--env", "--seed", "--n-envs", "--alpha", "--name", "--overwrite"):
        assert flag in err
    assert _files(run) == before


@pytest.mark.parametrize("steps", [None, "8", "16"])
def test_resuming_a_complete_run_says_so_and_leaves_it(run, steps, capsys):
    before = _files(run)
    extra = [] if steps is None else ["--steps", steps]
    assert main(["train", "--resume", str(run), "--no-progress", *extra]) == 0
    out = capsys.readouterr().out
    assert f"{run} is complete: it has 16 steps" in out and "larger --steps" in out
    assert "Resuming" not in out
    assert _files(run) == before


def test_resume_with_more_steps_raises_the_stored_total(run, capsys):
    assert main(["train", "--resume", str(run), "--steps", "24", "--no-progress"]) == 0
    assert "raises the run's total from 16" in capsys.readouterr().out
    assert json.loads((run / "config.json").read_text())["total_steps"] == 24
    assert len((run / "curve.csv").read_text().splitlines()) == 25


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"env": "Pendulum-v1"', "config.json is not valid JSON"),
        ('{"env": "Pendulum-v1"}', "config.json has no 'total_steps' key"),
        ('{"total_steps": 16}', "config.json has no 'env' key"),
        ('{"env": "Pendulum-v1", "total_steps": "many"}', "config.json has total_steps='many'"),
        ("[1, 2]", "holds list, expected a JSON object"),
    ],
)
def test_resume_with_a_bad_config_json_names_file_and_key(run, content, message, capsys):
    (run / "config.json").write_text(content)
    before = _files(run)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and str(run / "config.json") in err and err.count("\n") == 1
    assert _files(run) == before


def test_folder_below_a_file_is_a_clear_error(run, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    assert main(["train", *TINY, "--runs-dir", str(blocker / "runs")]) == 2
    assert main(["render", str(run), "--out", str(blocker / "v.gif")]) == 2
    assert (
        main(["experiment", "run", "fig1a", "--steps", "8", "--results", str(blocker / "res")]) == 2
    )
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 3
    for line, flag in zip(lines, ("--runs-dir", "--out", "--results"), strict=True):
        assert f"{blocker} is a file, not a folder" in line and f"with {flag}" in line


def test_read_only_folder_is_a_clear_error(run, tmp_path, monkeypatch, capsys):
    """Permission denied (as a non-root user gets in a read-only folder; simulated, since
    the tests may run as root, who may write anywhere)."""
    read_only = tmp_path / "read-only"
    real_mkdir = os.mkdir

    def mkdir(path, *args, **kwargs):
        if str(path).startswith(str(read_only)):
            raise PermissionError(13, "Permission denied", str(path))
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", mkdir)
    assert main(["train", *TINY, "--runs-dir", str(read_only / "runs")]) == 2
    assert main(["render", str(run), "--out", str(read_only / "v.gif")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and all("Permission denied" in line for line in lines)
    assert not read_only.exists()


@pytest.mark.parametrize(
    "args",
    [
        ["eval", "--episodes", "0"],
        ["render", "--episodes", "0"],
        ["render", "--fps", "0"],
        ["render", "--fps", "-5"],
        ["render", "--max-steps", "0"],
    ],
)
def test_counts_below_one_are_clear_errors(run, tmp_path, args, capsys):
    out = tmp_path / "v.gif"
    command, flag, value = args
    extra = ["--out", str(out)] if command == "render" else []
    assert main([command, str(run), flag, value, *extra]) == 2
    assert f"{flag} {value}: must be >= 1" in capsys.readouterr().err
    assert not out.exists()


def test_ctrl_c_while_the_final_files_are_written_finishes_them(tmp_path, monkeypatch, capsys):
    real = run_folder.write_curve

    def interrupted_write(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # the handler runs right here
        return real(*args, **kwargs)

    monkeypatch.setattr(run_folder, "write_curve", interrupted_write)
    assert main(["train", *TINY, "--runs-dir", str(tmp_path), "--name", "r"]) == 130
    err = capsys.readouterr().err
    assert "writing the run's files first" in err and "complete" in err
    for name in ("model.zip", "curve.csv", "curve.png", "episodes.csv"):
        assert (tmp_path / "r" / name).stat().st_size > 0, name
    assert len((tmp_path / "r" / "curve.csv").read_text().splitlines()) == 17
    assert not list((tmp_path / "r").glob(".*tmp*"))


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (
            ["--algo", "boac", "--critic", "torch"],
            "--critic is a setting of BA2C (--algo ba2c), not of BOAC (--algo boac); drop it",
        ),
        (
            ["--algo", "boac", "--pre-execution-factor", "1", "--ignore-std"],
            "--pre-execution-factor, --ignore-std are settings of BA2C (--algo ba2c), "
            "not of BOAC (--algo boac); drop them",
        ),
        (
            ["--buffer-size", "4096"],
            "--buffer-size is a setting of BOAC (--algo boac), not of BA2C (--algo ba2c)",
        ),
    ],
)
def test_a_flag_of_the_other_algorithm_is_a_one_line_error(tmp_path, flags, message, capsys):
    assert main(["train", "--n-envs", "4", "--runs-dir", str(tmp_path), *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not any(tmp_path.iterdir())


def test_a_run_folder_without_an_algorithm_resumes_as_ba2c(run, capsys):
    """Run folders of earlier versions: config.json names no algorithm."""
    config = json.loads((run / "config.json").read_text())
    assert config.pop("algorithm") == "ba2c"
    (run / "config.json").write_text(json.dumps(config))
    assert main(["train", "--resume", str(run), "--steps", "24", "--no-progress"]) == 0
    assert "Resuming at step 16 of BA2C (fg actor, fg critic)" in capsys.readouterr().out
    assert json.loads((run / "config.json").read_text())["algorithm"] == "ba2c"
    assert len((run / "curve.csv").read_text().splitlines()) == 25


def test_a_run_folder_of_an_unknown_algorithm_is_refused(run, capsys):
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "algorithm": "a3c"}))
    before = _files(run)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "config.json has algorithm='a3c', expected one of ba2c, boac" in err
    assert err.count("\n") == 1 and _files(run) == before
    assert main(["train", "--resume", str(run), "--algo", "boac"]) == 2
    assert "it cannot apply --algo" in capsys.readouterr().err


def test_resume_takes_threads_and_continues_the_run_as_it_would_have(run, tmp_path):
    """--threads never changes a run's result (it is not in the run's key): a resume may
    set it, and the run goes on as the one resumed without it."""
    twin = tmp_path / "twin"
    shutil.copytree(run, twin)
    args = ["train", "--steps", "32"]
    assert main([*args, "--resume", str(run), "--threads", "2"]) == 0
    assert main([*args, "--resume", str(twin)]) == 0
    assert (run / "curve.csv").read_text() == (twin / "curve.csv").read_text()
    assert BA2C.load(run / "checkpoint.zip").config.threads == 2

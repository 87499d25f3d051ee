"""The small manners of the command line: each mistake is one line naming the flag and
the fix, and no note a user needs is left out."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from ba2c import BA2C, BOAC
from ba2c.agent.config import BA2CConfig
from ba2c.cli import main
from ba2c.errors import UsageError
from ba2c.offpolicy.config import BOACConfig

TINY = ["--n-envs", "4", "--pre-execution-factor", "1", "--no-progress", "--no-tensorboard"]


def _err(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--steps", "abc"], "argument --steps: invalid int value: 'abc'"),
        (["--steps", "1e3"], "argument --steps: invalid int value: '1e3'"),
        (["--n-envs", "1.5"], "argument --n-envs: invalid int value: '1.5'"),
        (
            ["--algo", "sac"],
            "argument --algo: invalid choice: 'sac' (choose from 'ba2c', 'boac')",
        ),
    ],
)
def test_a_bad_flag_value_is_one_line_without_the_usage_block(capsys, flags, message):
    with pytest.raises(SystemExit) as exit_:
        main(["train", *flags])
    assert exit_.value.code == 2
    err = _err(capsys)
    assert err == f"ba2c train: error: {message} (see 'ba2c train --help')\n"


@pytest.mark.parametrize(
    ("flags", "wanted", "unwanted"),
    [
        (
            ["--algo", "boac", "--env", "CartPole-v1"],
            "BA2C and BOAC need a continuous action space",
            "BA2C needs",
        ),
        (["--env", "Pendulum-v9"], "Check the id", "ba2c[mujoco]"),
        (["--env", "ALE/Pong-v5"], "registers the 'ALE' environments", "ba2c[mujoco]"),
        (["--env", "CarRacing-v3"], "which 'ba2c train' cannot change. From Python", "Wrap it"),
    ],
)
def test_environment_errors_give_the_fix_that_applies(tmp_path, capsys, flags, wanted, unwanted):
    args = ["--n-envs", "4", "--no-progress", "--steps", "8", "--runs-dir", str(tmp_path)]
    assert main(["train", *args, *flags]) == 2
    err = _err(capsys)
    assert wanted in err and unwanted not in err


def test_curve_base_none_is_accepted_as_the_help_offers(tmp_path):
    args = ["--steps", "8", "--runs-dir", str(tmp_path), "--name", "r", "--curve-base", "None"]
    assert main(["train", *TINY, *args]) == 0
    assert json.loads((tmp_path / "r" / "config.json").read_text())["curve_base"] is None


@pytest.fixture
def run(tmp_path) -> Path:
    assert main(["train", *TINY, "--steps", "8", "--runs-dir", str(tmp_path), "--name", "r"]) == 0
    return tmp_path / "r"


def test_resume_says_which_file_is_missing(run, tmp_path, capsys):
    (run / "checkpoint.zip").unlink()
    (run / "model.zip").unlink()
    assert main(["train", "--resume", str(run)]) == 2
    err = _err(capsys)
    assert "it has no checkpoint.zip: the run stopped before its first checkpoint" in err
    only_checkpoint = tmp_path / "c"
    only_checkpoint.mkdir()
    (only_checkpoint / "checkpoint.zip").write_bytes(b"")
    assert main(["train", "--resume", str(only_checkpoint)]) == 2
    err = _err(capsys)
    assert "it has no config.json (is it a run folder" in err and "checkpoint.zip" not in err
    assert main(["train", "--resume", str(tmp_path / "nowhere")]) == 2
    assert f"--resume {tmp_path / 'nowhere'}: no such folder" in _err(capsys)


def test_an_existing_run_without_checkpoint_is_not_offered_to_resume(run, capsys):
    (run / "checkpoint.zip").unlink()
    assert main(["train", *TINY, "--steps", "8", "--runs-dir", str(run.parent), "--name", "r"]) == 2
    err = _err(capsys)
    assert "already exists" in err and "--resume" not in err and "--overwrite" in err


def test_steps_that_are_not_whole_updates_get_a_note(tmp_path, capsys):
    args = ["--n-envs", "8", "--steps", "12", "--runs-dir", str(tmp_path), "--name", "r"]
    assert main(["train", *TINY[2:], *args]) == 0
    assert "trains whole updates of 8 env steps, so it runs 16 steps for the 12" in (
        capsys.readouterr().out
    )


@pytest.mark.parametrize("value", ["nan", "inf", "-1"])
def test_progress_every_must_be_a_finite_number(tmp_path, capsys, value):
    assert (
        main(["experiment", "run", "fig1a", "--results", str(tmp_path), "--progress-every", value])
        == 2
    )
    assert f"--progress-every {float(value)}: must be >= 0" in _err(capsys)


def test_a_report_with_no_finished_runs_is_an_error(tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    out = tmp_path / "out"
    assert main(["report", "fig1a", "--data", str(data), "--out", str(out)]) == 2
    assert "no finished runs of fig1a" in _err(capsys)
    assert not out.exists()


@pytest.mark.parametrize("command", ["eval", "render"])
def test_a_negative_seed_names_the_flag(run, tmp_path, capsys, command):
    extra = ["--out", str(tmp_path / "v.gif")] if command == "render" else []
    assert main([command, str(run), "--seed", "-1", *extra]) == 2
    assert "--seed -1: must be an integer >= 0" in _err(capsys)


def test_loading_with_the_wrong_class_names_the_right_one(run, tmp_path):
    with pytest.raises(UsageError, match=r"it is a BA2C model: load it with BA2C\.load"):
        BOAC.load(run / "model.zip")
    boac = BOAC("Pendulum-v1", config=BOACConfig(n_envs=2))
    boac.save(tmp_path / "boac.zip")
    with pytest.raises(UsageError, match=r"it is a BOAC model: load it with BOAC\.load"):
        BA2C.load(tmp_path / "boac.zip")
    boac.close()


@pytest.mark.parametrize("value", ["4", 1, 1.5])
def test_n_envs_names_its_real_minimum(value):
    with pytest.raises(ValueError, match=r"n_envs=.* is invalid: allowed an int >= 2"):
        BA2CConfig(n_envs=value).validate()
    assert not math.isnan(2.0)

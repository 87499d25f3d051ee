"""The ``ba2c`` command end to end with tiny settings."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ba2c import BA2C, BOAC
from ba2c.cli import main
from ba2c.training import RUN_FILES

TINY = ["--n-envs", "4", "--steps", "16", "--pre-execution-factor", "1", "--no-progress"]
BOAC_TINY = [
    "--algo",
    "boac",
    "--n-envs",
    "4",
    "--block-size",
    "32",
    "--buffer-size",
    "128",
    "--warmup-steps",
    "64",
    "--hidden-sizes",
    "8",
    "8",
    "--no-progress",
    "--no-tensorboard",
    "--seed",
    "5",
]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    assert (
        main(
            [
                "train",
                *TINY,
                "--runs-dir",
                str(runs),
                "--name",
                "tiny",
                "--seed",
                "3",
                "--kappa",
                "1.0",
            ]
        )
        == 0
    )
    return runs / "tiny"


def test_train_writes_every_output(run_dir):
    for name in RUN_FILES:
        assert (run_dir / name).stat().st_size > 0, name
    assert any((run_dir / "tensorboard").iterdir())
    config = json.loads((run_dir / "config.json").read_text())
    assert config["env"] == "Pendulum-v1" and config["kappa"] == 1.0 and config["seed"] == 3
    with open(run_dir / "curve.csv") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["env_step", "curve"] and len(rows) == 17
    with open(run_dir / "metrics.csv") as handle:
        metrics = list(csv.DictReader(handle))
    assert len(metrics) == 4 and "pseudo_target/shift_clipped/p50" in metrics[0]
    model = BA2C.load(run_dir / "model.zip")
    np.testing.assert_allclose(model.curve, [float(r[1]) for r in rows[1:]], atol=1e-8)
    assert (run_dir / "curve.png").read_bytes()[:4] == b"\x89PNG"


def test_existing_run_is_not_overwritten(run_dir, capsys):
    before = (run_dir / "model.zip").read_bytes()
    assert main(["train", *TINY, "--runs-dir", str(run_dir.parent), "--name", "tiny"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (run_dir / "model.zip").read_bytes() == before


def test_eval_prints_both_policies(run_dir, capsys):
    assert main(["eval", str(run_dir), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "deterministic" in out and "stochastic" in out and "+-" in out


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_render_writes_a_video(run_dir, tmp_path, suffix):
    out = tmp_path / f"video{suffix}"
    assert main(["render", str(run_dir), "--out", str(out), "--max-steps", "20"]) == 0
    assert out.stat().st_size > 1000
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.fixture(scope="module")
def boac_run(tmp_path_factory):
    runs = tmp_path_factory.mktemp("boac")
    assert main(["train", *BOAC_TINY, "--steps", "96", "--runs-dir", str(runs), "--name", "b"]) == 0
    return runs / "b"


def test_train_boac_writes_a_complete_run_folder(boac_run, capsys):
    for name in (*RUN_FILES, "checkpoint.zip"):
        assert (boac_run / name).stat().st_size > 0, name
    config = json.loads((boac_run / "config.json").read_text())
    assert config["algorithm"] == "boac" and config["total_steps"] == 96
    assert config["block_size"] == 32 and config["hidden_sizes"] == [8, 8]
    assert "critic" not in config and "ignore_std" not in config  # BOAC's config, not BA2C's
    model = BOAC.load(boac_run / "model.zip")
    assert model.num_timesteps == 96 and model.blocks_trained > 0  # learnt past the warm-up
    curve = np.loadtxt(boac_run / "curve.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(curve[:, 1], model.curve)
    record = json.loads((boac_run / "run.json").read_text())
    assert record["run"]["algorithm"] == "boac" and record["config"]["algorithm"] == "boac"
    header = (boac_run / "metrics.csv").read_text().splitlines()[0]
    assert "critic/mse_value_vs_td_target" in header and "pseudo_target/shift/p50" in header


def test_train_boac_prints_its_name(tmp_path, capsys):
    args = ["train", *BOAC_TINY, "--steps", "8", "--runs-dir", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "Training BOAC on Pendulum-v1: 8 steps with 4 envs, seed 5" in out
    (folder,) = tmp_path.iterdir()
    assert folder.name.startswith("Pendulum-v1-boac-s5-")


def test_a_resumed_boac_run_equals_an_uninterrupted_one(boac_run, tmp_path, capsys):
    resumed = tmp_path / "resumed"
    shutil.copytree(boac_run, resumed)
    assert main(["train", "--resume", str(resumed), "--steps", "192", "--no-progress"]) == 0
    assert "Resuming at step 96 of BOAC on Pendulum-v1: 192 steps" in capsys.readouterr().out
    whole = ["train", *BOAC_TINY, "--steps", "192", "--runs-dir", str(tmp_path), "--name", "w"]
    assert main(whole) == 0
    # the checkpoint holds networks, sites, targets, buffer, streams and Pendulum itself
    for name in ("curve.csv", "episodes.csv", "metrics.csv"):
        assert (resumed / name).read_bytes() == (tmp_path / "w" / name).read_bytes(), name
    obs = np.random.default_rng(0).normal(size=(16, 3))
    np.testing.assert_array_equal(
        BOAC.load(resumed / "model.zip").predict(obs, deterministic=True)[0],
        BOAC.load(tmp_path / "w" / "model.zip").predict(obs, deterministic=True)[0],
    )


def test_eval_and_render_read_a_boac_run(boac_run, tmp_path, capsys):
    assert main(["eval", str(boac_run), "--episodes", "1"]) == 0
    out = capsys.readouterr().out
    assert "BOAC model trained for 96 steps" in out and "deterministic" in out
    video = tmp_path / "boac.gif"
    model = str(boac_run / "model.zip")
    assert main(["render", model, "--out", str(video), "--max-steps", "5"]) == 0
    assert video.stat().st_size > 1000


def test_missing_run_folder_is_a_clear_error(tmp_path, capsys):
    assert main(["eval", str(tmp_path / "nope")]) == 2
    assert "no trained model" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "nope"), "--out", str(tmp_path / "x.avi")]) == 2


def test_bad_config_flag_value_is_a_clear_error(tmp_path, capsys):
    assert main(["train", *TINY, "--runs-dir", str(tmp_path), "--gamma", "2"]) == 2
    assert "gamma=2.0 is invalid" in capsys.readouterr().err


@pytest.mark.parametrize("command", [[], ["train"], ["eval"], ["render"]])
def test_help_of_every_command(command):
    result = subprocess.run(
        [sys.executable, "-m", "ba2c", *command, "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "usage: ba2c" in result.stdout
    if command == ["train"]:
        for flag in (
            "--env",
            "--steps",
            "--actor",
            "--critic",
            "--seed",
            "--n-envs",
            "--pseudo-target",
            "--bootstrap-on-terminal",
            "--ignore-std",
        ):
            assert flag in result.stdout


def test_a_bug_names_its_traceback_log_and_debug_shows_it(tmp_path, monkeypatch, capsys):
    import ba2c.evaluation

    def broken(*args, **kwargs):
        raise TypeError("a bug")

    monkeypatch.setattr(ba2c.evaluation, "evaluate", broken)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "logs"))
    (tmp_path / "logs").mkdir()
    assert main(["eval", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ba2c eval: internal error: TypeError: a bug (the traceback is in ")
    log = err.split("the traceback is in ")[1].split(";")[0]
    assert log.startswith(str(tmp_path / "logs" / "ba2c-eval-error-"))
    text = Path(log).read_text()
    assert "Traceback" in text and "a bug" in text
    with pytest.raises(TypeError, match="a bug"):
        main(["--debug", "eval", str(tmp_path)])
    with pytest.raises(TypeError, match="a bug"):
        main(["eval", "--debug", str(tmp_path)])


def test_debug_shows_the_traceback_of_a_user_error_too(tmp_path):
    assert main(["eval", str(tmp_path / "nope")]) == 2
    with pytest.raises(FileNotFoundError, match="no trained model"):
        main(["eval", str(tmp_path / "nope"), "--debug"])

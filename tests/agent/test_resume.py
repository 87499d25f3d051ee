"""Checkpoints: a run killed with SIGKILL and resumed equals an uninterrupted run; Ctrl-C
leaves a loadable run; damaged checkpoints give a clear error and are never overwritten."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ba2c import BA2C
from ba2c.cli import main

ARGS = [
    "--n-envs",
    "16",
    "--steps",
    str(16 * 300),
    "--pre-execution-factor",
    "1",
    "--checkpoint-every",
    "10",
    "--no-progress",
    "--no-tensorboard",
    "--seed",
    "4",
]


def _updates_in_checkpoint(path: Path) -> int:
    try:
        with zipfile.ZipFile(path) as archive:
            return json.loads(archive.read("metadata.json"))["num_updates"]
    except (OSError, KeyError, zipfile.BadZipFile):
        return 0


def _start(runs: Path, name: str, args: list[str] = ARGS) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ba2c", "train", *args, "--runs-dir", str(runs), "--name", name],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_checkpoint(process: subprocess.Popen, path: Path, updates: int) -> int:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done = _updates_in_checkpoint(path) if path.exists() else 0
        if done >= updates:
            return done
        if process.poll() is not None:
            pytest.fail(f"training ended before it could be interrupted: {process.stderr.read()}")
        time.sleep(0.01)
    pytest.fail("no checkpoint appeared")


def _train(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ba2c", "train", *args], capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    """The reference run. Every run of these tests is a separate process, as a user's runs
    are, so all of them use the kernels compiled into numba's cache: a tiny first run fills
    the cache (a process that compiles a kernel itself, rather than loading it, can differ
    from one that loads it in the last bits; see the README)."""
    runs = tmp_path_factory.mktemp("full")
    warm = _train(
        "--n-envs",
        "4",
        "--steps",
        "8",
        "--no-progress",
        "--no-tensorboard",
        "--runs-dir",
        str(runs),
        "--name",
        "warm-up",
    )
    assert warm.returncode == 0, warm.stderr
    done = _train(*ARGS, "--runs-dir", str(runs), "--name", "run")
    assert done.returncode == 0, done.stderr
    return runs / "run"


def _read(path: Path) -> str:
    return path.read_text()


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted_run(uninterrupted, tmp_path):
    process = _start(tmp_path, "run")
    folder = tmp_path / "run"
    done = _wait_for_checkpoint(process, folder / "checkpoint.zip", 20)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert done < 300
    assert not (folder / "model.zip").exists()  # killed: no final outputs, only the checkpoint
    resumed = _train("--resume", str(folder), "--no-progress", "--no-tensorboard")
    assert resumed.returncode == 0, resumed.stderr
    # Pendulum's state is pickled into the checkpoint, so the resumed run is bit-identical.
    assert _read(folder / "curve.csv") == _read(uninterrupted / "curve.csv")
    assert _read(folder / "episodes.csv") == _read(uninterrupted / "episodes.csv")
    assert _read(folder / "metrics.csv") == _read(uninterrupted / "metrics.csv")
    obs = np.random.default_rng(0).normal(size=(32, 3))
    np.testing.assert_array_equal(
        BA2C.load(folder / "model.zip").predict(obs)[0],
        BA2C.load(uninterrupted / "model.zip").predict(obs)[0],
    )


@pytest.mark.slow
def test_ctrl_c_saves_a_loadable_run_that_resumes(uninterrupted, tmp_path):
    process = _start(tmp_path, "run")
    folder = tmp_path / "run"
    _wait_for_checkpoint(process, folder / "checkpoint.zip", 10)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "SIGINT: finishing the current update" in err
    assert f"Continue with: ba2c train --resume {folder}" in out
    model = BA2C.load(folder / "model.zip")
    assert 0 < model.num_timesteps < 16 * 300
    assert len(_read(folder / "curve.csv").splitlines()) == model.num_timesteps + 1
    resumed = _train("--resume", str(folder), "--no-progress", "--no-tensorboard")
    assert resumed.returncode == 0, resumed.stderr
    assert _read(folder / "curve.csv") == _read(uninterrupted / "curve.csv")


@pytest.fixture
def run_with_checkpoint(tmp_path) -> Path:
    assert (
        main(
            [
                "train",
                "--n-envs",
                "4",
                "--steps",
                "40",
                "--pre-execution-factor",
                "0",
                "--checkpoint-every",
                "5",
                "--no-progress",
                "--no-tensorboard",
                "--runs-dir",
                str(tmp_path),
                "--name",
                "r",
            ]
        )
        == 0
    )
    return tmp_path / "r"


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "random":
        path.write_bytes(os.urandom(len(data)))
    else:  # wrong version
        with zipfile.ZipFile(path) as archive:
            entries = {name: archive.read(name) for name in archive.namelist()}
        meta = json.loads(entries["metadata.json"])
        meta["version"] = 999
        entries["metadata.json"] = json.dumps(meta).encode()
        with zipfile.ZipFile(path, "w") as archive:
            for name, content in entries.items():
                archive.writestr(name, content)


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("truncated", "truncated or damaged"),
        ("random", "truncated or damaged"),
        ("version", "version 999"),
    ],
)
def test_damaged_checkpoint_is_a_clear_error_and_untouched(
    run_with_checkpoint, how, message, capsys
):
    checkpoint = run_with_checkpoint / "checkpoint.zip"
    _damage(checkpoint, how)
    before = {p.name: p.read_bytes() for p in run_with_checkpoint.iterdir() if p.is_file()}
    assert (
        main(["train", "--resume", str(run_with_checkpoint), "--steps", "80", "--no-progress"]) == 2
    )
    err = capsys.readouterr().err
    assert "checkpoint.zip" in err and message in err
    after = {p.name: p.read_bytes() for p in run_with_checkpoint.iterdir() if p.is_file()}
    assert after == before


def test_checkpoint_of_another_environment_is_rejected(run_with_checkpoint, capsys):
    config = json.loads((run_with_checkpoint / "config.json").read_text())
    config["env"] = "MountainCarContinuous-v0"
    (run_with_checkpoint / "config.json").write_text(json.dumps(config))
    assert main(["train", "--resume", str(run_with_checkpoint), "--no-progress"]) == 2
    assert "inconsistent" in capsys.readouterr().err


def test_resume_without_checkpoint(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path), "--no-progress"]) == 2
    assert "cannot resume" in capsys.readouterr().err


def test_resume_raises_the_total(run_with_checkpoint):
    assert (
        main(
            [
                "train",
                "--resume",
                str(run_with_checkpoint),
                "--steps",
                "80",
                "--no-progress",
                "--no-tensorboard",
            ]
        )
        == 0
    )
    assert BA2C.load(run_with_checkpoint / "model.zip").num_timesteps == 80


# One environment of each other family, in real processes killed with SIGKILL. A small
# network keeps the updates fast; the kernels come from the cache the reference run filled.


def _family_args(env: str) -> list[str]:
    """The arguments of a short run of ``env`` (the same for every family but the env)."""
    return [
        "--env",
        env,
        "--n-envs",
        "8",
        "--steps",
        str(8 * 300),
        "--pre-execution-factor",
        "1",
        "--hidden-sizes",
        "16",
        "--checkpoint-every",
        "10",
        "--no-progress",
        "--no-tensorboard",
        "--seed",
        "5",
    ]


MUJOCO_ARGS = _family_args("Reacher-v5")
BOX2D_ARGS = _family_args("LunarLanderContinuous-v3")


def _kill_after_checkpoint(runs: Path, args: list[str], updates: int = 20) -> Path:
    process = _start(runs, "run", args)
    folder = runs / "run"
    done = _wait_for_checkpoint(process, folder / "checkpoint.zip", updates)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert done < 300
    assert not (folder / "model.zip").exists()
    return folder


def _resume(folder: Path) -> subprocess.CompletedProcess:
    resumed = _train("--resume", str(folder), "--no-progress", "--no-tensorboard")
    assert resumed.returncode == 0, resumed.stderr
    return resumed


def _checkpoint_entries(path: Path) -> list[str]:
    with zipfile.ZipFile(path) as archive:
        return archive.namelist()


@pytest.mark.slow
def test_mujoco_sigkill_then_resume_equals_uninterrupted_run(uninterrupted, tmp_path):
    # `uninterrupted` ran first: numba's cache is filled.
    reference = _train(*MUJOCO_ARGS, "--runs-dir", str(tmp_path / "full"), "--name", "run")
    assert reference.returncode == 0, reference.stderr
    assert "Note:" not in reference.stdout  # MuJoCo's state is saved: nothing to warn of
    folder = _kill_after_checkpoint(tmp_path, MUJOCO_ARGS)
    assert "envs.pkl" in _checkpoint_entries(folder / "checkpoint.zip")
    _resume(folder)
    full = tmp_path / "full" / "run"
    for name in ("curve.csv", "episodes.csv", "metrics.csv"):
        assert _read(folder / name) == _read(full / name), name
    obs = np.random.default_rng(0).normal(size=(32, 10))
    np.testing.assert_array_equal(
        BA2C.load(folder / "model.zip").predict(obs)[0],
        BA2C.load(full / "model.zip").predict(obs)[0],
    )


@pytest.mark.slow
def test_box2d_sigkill_then_resume_works_and_is_reproducible(uninterrupted, tmp_path):
    folder = _kill_after_checkpoint(tmp_path, BOX2D_ARGS)
    assert "envs.pkl" not in _checkpoint_entries(folder / "checkpoint.zip")
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    first = _resume(folder)
    assert "cannot be saved: its Box2D world cannot be stored" in first.stdout
    assert "reproducible" in first.stdout
    _resume(copy)
    # Both resumes restarted the environments the same way: identical runs to the end.
    assert len(_read(folder / "curve.csv").splitlines()) == 8 * 300 + 1
    for name in ("curve.csv", "episodes.csv", "metrics.csv"):
        assert _read(folder / name) == _read(copy / name), name
    obs = np.random.default_rng(0).normal(size=(32, 8))
    np.testing.assert_array_equal(
        BA2C.load(folder / "model.zip").predict(obs)[0],
        BA2C.load(copy / "model.zip").predict(obs)[0],
    )

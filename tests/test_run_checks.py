"""Every signal honoured, a resumed run's whole wall time recorded, a resume that cannot
write or would shrink the run refused up front, one verdict on a damaged run record, and
MuJoCo's rendering backends as one-line errors (real processes where it matters)."""

from __future__ import annotations

import gzip
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ba2c.run_folder as rf
from ba2c import BA2C
from ba2c.agent.config import BA2CConfig
from ba2c.cli import main

TINY = ["--n-envs", "4", "--pre-execution-factor", "1", "--no-progress"]


def _train(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ba2c", "train", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


# ---------------------------------------------------------------------------- signals
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_first_seconds_stops_the_run(tmp_path, signum):
    """The signal comes as soon as the run has started (before its first update): it
    stops the run there instead of being forgotten when training begins."""
    runs = tmp_path / "runs"
    process = subprocess.Popen(
        [sys.executable, "-m", "ba2c", "train", *TINY, "--steps", str(4 * 100_000)]
        + ["--runs-dir", str(runs), "--name", "r"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert process.stdout.readline().startswith("Training BA2C")
    process.send_signal(signum)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, (out, err)
    assert f"{signal.Signals(signum).name}:" in err
    assert "Finished" not in out
    assert "ontinue with: ba2c train --resume" in out + err
    checkpoint = BA2C.load(runs / "r" / "checkpoint.zip")
    assert checkpoint.num_timesteps < 4 * 1000  # it stopped, far from the 400,000 steps


def test_a_stop_requested_before_learn_is_honoured_and_then_forgotten():
    model = BA2C("Pendulum-v1", config=BA2CConfig(n_envs=2, pre_execution_factor=1))
    model.request_stop()
    model.learn(8)
    assert model.num_timesteps == 0 and model.stop_requested
    model.learn(8)  # the request ended the call before; this one runs
    assert model.num_timesteps == 8 and not model.stop_requested
    model.close()


# ---------------------------------------------------------------------------- wall time
def test_a_resumed_run_records_its_total_wall_time(tmp_path):
    runs = tmp_path / "runs"
    args = [*TINY, "--steps", str(4 * 400), "--checkpoint-every", "20", "--no-tensorboard"]
    process = subprocess.Popen(
        [sys.executable, "-m", "ba2c", "train", *args, "--runs-dir", str(runs), "--name", "r"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    segments = runs / "r" / rf.SEGMENTS
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
        segments.exists()
        and rf.read_segments(runs / "r")
        and rf.read_segments(runs / "r")[-1]["to"] >= 160
    ):
        assert process.poll() is None, "the run ended before it could be killed"
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    (killed,) = rf.read_segments(runs / "r")
    done = _train("--resume", str(runs / "r"), "--no-progress")
    assert done.returncode == 0, done.stderr
    record = rf.read_record(runs / "r")
    parts = record["extra"]["segments"]
    assert [(part["from"], part["to"]) for part in parts] == [
        (0, killed["to"]),
        (killed["to"], 1600),
    ]
    assert parts[0]["seconds"] == pytest.approx(killed["seconds"])
    assert record["seconds"] == pytest.approx(parts[0]["seconds"] + parts[1]["seconds"])
    assert record["extra"]["resumed_at"] == killed["to"]


def test_segments_of_a_lost_attempt_are_dropped(tmp_path):
    rf.write_segments(
        tmp_path,
        [{"from": 0, "to": 100, "seconds": 1.0}, {"from": 100, "to": 300, "seconds": 2.0}],
    )
    target = rf.RunCheckpoint(tmp_path)
    target.begin(100)  # the checkpoint is at step 100: the second attempt's later work is lost
    segments = target.current(250)
    assert [(s["from"], s["to"]) for s in segments] == [(0, 100), (100, 250)]


# ---------------------------------------------------------------------------- resume
@pytest.fixture
def unfinished(tmp_path) -> Path:
    """A run with a checkpoint at step 64 of a total of 128."""
    runs = tmp_path / "runs"
    assert main(["train", *TINY, "--steps", "64", "--runs-dir", str(runs), "--name", "r"]) == 0
    config = runs / "r" / "config.json"
    config.write_text(json.dumps({**json.loads(config.read_text()), "total_steps": 128}))
    return runs / "r"


def test_resume_refuses_a_total_below_the_run_s_own(unfinished, capsys):
    before = {p.name: p.read_bytes() for p in unfinished.iterdir() if p.is_file()}
    assert main(["train", "--resume", str(unfinished), "--steps", "96", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--steps 96 is below the run's total of 128 steps" in err and err.count("\n") == 1
    assert {p.name: p.read_bytes() for p in unfinished.iterdir() if p.is_file()} == before
    assert main(["train", "--resume", str(unfinished), "--no-progress"]) == 0
    assert rf.read_record(unfinished)["done"] == 128


def _mount_tmpfs(where: Path, size: str) -> None:
    where.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")


@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="needs root to mount")
def test_resume_on_a_read_only_folder_is_refused_up_front(unfinished, tmp_path, capsys):
    where = tmp_path / "ro"
    _mount_tmpfs(where, "20m")
    try:
        shutil.copytree(unfinished, where / "r")
        subprocess.run(["mount", "-o", "remount,ro", str(where)], check=True)
        assert main(["train", "--resume", str(where / "r"), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert f"cannot resume {where / 'r'}: the run folder is not writable" in err
        assert "Read-only file system" in err and "resume the copy" in err
        assert err.count("\n") == 1 and "Traceback" not in err
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="needs root to mount")
def test_a_really_full_disk_names_the_file(tmp_path):
    where = tmp_path / "full"
    _mount_tmpfs(where, "64k")
    try:
        done = _train(*TINY, "--steps", "64", "--runs-dir", str(where), "--name", "r")
        assert done.returncode == 2, done.stderr
        assert f"ba2c train: error: No space left on device: {where / 'r'}" in done.stderr
        assert "free space on that disk" in done.stderr and "Traceback" not in done.stderr
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


# ---------------------------------------------------------------------------- records
@pytest.fixture
def grid_with_record(tmp_path) -> tuple[Path, Path, Path]:
    spec = tmp_path / "one.toml"
    spec.write_text(
        'name = "one"\nsteps = 32\nseeds = 1\n'
        '[[variants]]\nlabel = "a"\noverrides = { n_envs = 8, pre_execution_factor = 1 }\n'
    )
    results, data = tmp_path / "results", tmp_path / "data"
    assert (
        main(["experiment", "run", str(spec), "--data", str(data), "--results", str(results)]) == 0
    )
    return spec, results, data


def test_a_truncated_record_gets_one_verdict_everywhere(grid_with_record, capsys):
    spec, results, data = grid_with_record
    (record,) = data.glob("*.json.gz")
    record.write_bytes(record.read_bytes()[:-20])
    capsys.readouterr()
    fresh = results.parent / "fresh"  # a clone: only the data folder holds the run
    for command in (
        ["experiment", "run", str(spec), "--data", str(data), "--results", str(fresh)],
        ["experiment", "status", str(spec), "--data", str(data), "--results", str(fresh)],
        ["report", str(spec), "--data", str(data), "--out", str(fresh / "report")],
    ):
        assert main(command) == 2, command
        err = capsys.readouterr().err
        assert f"cannot read the run record {record}" in err, command
        assert "delete it, then write it again" in err and err.count("\n") == 1
    assert not (fresh / "runs").exists() or not any((fresh / "runs").iterdir())
    record.unlink()
    assert main(["experiment", "export", "--results", str(results), "--data", str(data)]) == 0
    assert rf.read_data(record)["key"] == record.name.removesuffix(".json.gz")
    with gzip.open(record) as handle:
        assert json.load(handle)["format"] == rf.DATA_FORMAT


# ---------------------------------------------------------------------------- rendering
@pytest.fixture(scope="module")
def mujoco_run(tmp_path_factory) -> Path:
    pytest.importorskip("mujoco")
    runs = tmp_path_factory.mktemp("runs")
    done = _train(
        *TINY,
        "--env",
        "InvertedPendulum-v5",
        "--steps",
        "16",
        "--runs-dir",
        str(runs),
        "--name",
        "ip",
    )
    assert done.returncode == 0, done.stderr
    return runs / "ip"


def _render(run: Path, out: Path, backend: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ba2c", "render", str(run), "--out", str(out), "--max-steps", "3"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": backend},
    )


def test_an_unknown_mujoco_backend_is_a_one_line_error(mujoco_run, tmp_path):
    done = _render(mujoco_run, tmp_path / "v.mp4", "glx")
    assert done.returncode == 2
    assert done.stderr == (
        "ba2c render: error: MUJOCO_GL=glx: MuJoCo renders with egl, osmesa, glfw; headless, "
        "use MUJOCO_GL=egl (the default when it is not set)\n"
    )


def test_a_backend_that_cannot_work_here_names_mujoco_gl_egl(mujoco_run, tmp_path):
    done = _render(mujoco_run, tmp_path / "v.mp4", "osmesa")
    if done.returncode == 0:
        pytest.skip("OSMesa is installed here: it renders")
    assert done.returncode == 2, done.stderr
    assert "cannot be rendered with MUJOCO_GL=osmesa on this machine" in done.stderr
    assert "use MUJOCO_GL=egl" in done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr
    assert not (tmp_path / "v.mp4").exists()

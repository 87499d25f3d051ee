"""Nothing lost when a run is replaced or a results folder is shared: ``--overwrite`` keeps
the old run until the new one has a checkpoint (real processes killed with SIGKILL), a
run's lock keeps two processes from writing it (two real grids at once), and a damaged
run folder is an error naming the file and the fix."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ba2c.run_folder as rf
from ba2c.cli import main
from ba2c.errors import RunBusyError, UsageError

TINY = ["--n-envs", "4", "--pre-execution-factor", "1", "--no-progress"]


def _files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _ba2c(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ba2c", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        **kwargs,
    )


def _wait_for(condition, process: subprocess.Popen, what: str, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        if process.poll() is not None:
            pytest.fail(f"the process ended before {what}: {process.communicate()}")
        time.sleep(0.02)
    process.kill()
    pytest.fail(f"timed out waiting for {what}")


def _rows(path: Path) -> int:
    return len(path.read_text().splitlines()) if path.exists() else 0


@pytest.fixture
def old_run(tmp_path) -> Path:
    runs = tmp_path / "runs"
    assert main(["train", *TINY, "--steps", "32", "--runs-dir", str(runs), "--name", "r"]) == 0
    return runs / "r"


# ---------------------------------------------------------------------------- overwrite
def test_overwrite_killed_before_its_first_checkpoint_keeps_the_old_run(old_run):
    before = _files(old_run)
    stage = old_run.parent / ".r.new"
    process = _ba2c(
        "train",
        *TINY,
        "--steps",
        str(4 * 5000),
        "--checkpoint-every",
        "100000",
        "--seed",
        "7",
        "--runs-dir",
        str(old_run.parent),
        "--name",
        "r",
        "--overwrite",
    )
    _wait_for(lambda: _rows(stage / "metrics.csv") > 3, process, "the new run trained")
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert _files(old_run) == before  # every file of the old run, TensorBoard's too
    # the old run still works, and the next replacement clears what the killed one left
    assert main(["eval", str(old_run), "--episodes", "1"]) == 0
    again = ["--steps", "16", "--seed", "8", "--runs-dir", str(old_run.parent), "--name", "r"]
    assert main(["train", *TINY, *again, "--overwrite"]) == 0
    assert not stage.exists() and not (old_run.parent / ".r.old").exists()
    assert json.loads((old_run / "config.json").read_text())["seed"] == 8


def test_overwrite_killed_after_its_first_checkpoint_leaves_the_new_run_resumable(old_run):
    process = _ba2c(
        "train",
        *TINY,
        "--steps",
        str(4 * 5000),
        "--checkpoint-every",
        "5",
        "--seed",
        "7",
        "--no-tensorboard",
        "--runs-dir",
        str(old_run.parent),
        "--name",
        "r",
        "--overwrite",
    )
    config = old_run / "config.json"
    _wait_for(
        lambda: json.loads(config.read_text())["seed"] == 7 and _rows(old_run / "metrics.csv") > 8,
        process,
        "the new run replaced the old one",
    )
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (old_run / "run.json").exists()  # the old run's files are gone with it
    assert not (old_run.parent / ".r.new").exists() and not (old_run.parent / ".r.old").exists()
    checkpoint = old_run / "checkpoint.zip"
    assert checkpoint.exists()
    done = subprocess.run(
        [sys.executable, "-m", "ba2c", "train", "--resume", str(old_run), "--steps", "64"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    # --steps below the run's total (20,000) is refused, naming both totals
    assert done.returncode == 2
    assert "--steps 64 is below the run's total of 20,000 steps" in done.stderr


def test_an_interrupted_swap_puts_the_old_run_back(tmp_path):
    """Without an atomic exchange a replacement moves the old run aside first: a kill
    between the two renames leaves it as ``.<name>.old``, which the next use restores."""
    folder = tmp_path / "r"
    (tmp_path / ".r.old").mkdir()
    (tmp_path / ".r.old" / "config.json").write_text("{}")
    (tmp_path / ".r.new").mkdir()
    rf.clean_replacements(folder)
    assert (folder / "config.json").read_text() == "{}"
    assert not (tmp_path / ".r.old").exists() and not (tmp_path / ".r.new").exists()


def test_replacement_commit_swaps_and_abandon_keeps(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "old.txt").write_text("old")
    kept = rf.Replacement(folder)
    (kept.start() / "new.txt").write_text("new")
    kept.abandon()
    assert [p.name for p in tmp_path.iterdir()] == ["r"]
    assert (folder / "old.txt").read_text() == "old"
    replaced = rf.Replacement(folder)
    (replaced.start() / "new.txt").write_text("new")
    assert replaced.commit() == folder
    assert [p.name for p in folder.iterdir()] == ["new.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


# ---------------------------------------------------------------------------- locks
def test_a_run_lock_names_its_holder_and_is_released(tmp_path):
    folder = tmp_path / "runs" / "r"
    with rf.RunLock(folder):
        other = rf.RunLock(folder)
        assert not other.try_acquire()
        with pytest.raises(RunBusyError, match=rf"process {os.getpid()} on .*is writing this run"):
            other.acquire("resume")
        assert rf.lock_path(folder).exists()
    assert not rf.lock_path(folder).exists()
    assert rf.RunLock(folder).try_acquire()


def test_a_lock_dies_with_its_process(tmp_path):
    folder = tmp_path / "r"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time, ba2c.run_folder as rf; from pathlib import Path; "
            "rf.RunLock(Path(sys.argv[1])).acquire(); print('held', flush=True); "
            "time.sleep(600)",
            str(folder),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    lock = rf.RunLock(folder)
    assert not lock.try_acquire()
    assert f"process {holder.pid} on" in lock.holder()
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert lock.try_acquire()  # no stale lock after kill -9
    lock.release()


def test_train_refuses_a_run_another_process_writes(old_run, capsys):
    before = _files(old_run)
    with rf.RunLock(old_run):
        assert main(["train", "--resume", str(old_run), "--steps", "64", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert f"cannot resume {old_run}: process {os.getpid()} on" in err
        assert "wait until it has finished or stop it" in err and err.count("\n") == 1
        args = ["train", *TINY, "--steps", "16", "--runs-dir", str(old_run.parent), "--name", "r"]
        assert main([*args, "--overwrite"]) == 2
        assert "is writing this run" in capsys.readouterr().err
    assert _files(old_run) == before


def _spec(folder: Path) -> Path:
    path = folder / "two.toml"
    path.write_text(
        'name = "two"\nsteps = 960\nseeds = 2\n'
        '[[variants]]\nlabel = "a"\noverrides = { n_envs = 8, pre_execution_factor = 1 }\n'
        '[[variants]]\nlabel = "b"\n'
        "overrides = { n_envs = 8, pre_execution_factor = 1, beta_actor = 0.04 }\n"
    )
    return path


@pytest.mark.slow
def test_two_grids_on_the_same_folders_share_the_runs(tmp_path):
    """Two ``ba2c experiment run`` at once on the same results and data: each run is run
    by one of them (the other says which process runs it), every file is whole, and both
    end with the grid complete."""
    spec = _spec(tmp_path)
    results, data = tmp_path / "results", tmp_path / "data"
    args = ["experiment", "run", str(spec), "--results", str(results), "--data", str(data)]
    first, second = _ba2c(*args), _ba2c(*args)
    outputs = [process.communicate(timeout=600) for process in (first, second)]
    assert [process.returncode for process in (first, second)] == [0, 0], outputs
    ran = [int(out.split(": ran ")[1].split(",")[0]) for out, _ in outputs]
    assert sum(ran) == 4, outputs  # no run twice
    text = "".join(out for out, _ in outputs)
    assert sum(ran) + text.count("is running it") + text.count("finished by another") >= 4
    for folder in (results / "runs").iterdir():
        lines = (folder / "metrics.csv").read_text().splitlines()
        assert sum(line.startswith("step,") for line in lines) == 1
        assert len(lines) == 1 + 960 // 8
    assert not list((results / "runs").glob(".*.lock"))
    status = subprocess.run(
        [
            sys.executable,
            "-m",
            "ba2c",
            "experiment",
            "status",
            str(spec),
            "--results",
            str(results),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "two: 4 of 4 runs finished" in status.stdout
    assert main(["experiment", "export", "--results", str(results), "--data", str(data)]) == 0


# ---------------------------------------------------------------------------- damage
@pytest.fixture
def finished_grid_run(tmp_path) -> Path:
    spec = tmp_path / "one.toml"
    spec.write_text(
        'name = "one"\nsteps = 64\nseeds = 1\n'
        '[[variants]]\nlabel = "a"\noverrides = { n_envs = 8, pre_execution_factor = 1 }\n'
    )
    results = tmp_path / "results"
    assert main(["experiment", "run", str(spec), "--results", str(results)]) == 0
    (folder,) = (results / "runs").iterdir()
    return folder


@pytest.mark.parametrize(
    ("name", "damage"),
    [
        ("metrics.csv", lambda text: text + text),  # a second writer's header inside
        ("curve.csv", lambda text: text[: len(text) // 2] + "x,y\n"),
        ("episodes.csv", lambda text: text + "1,abc,2\n"),
        ("run.json", lambda text: text[:10]),
    ],
)
def test_a_damaged_run_folder_is_named_with_the_fix(finished_grid_run, name, damage, capsys):
    path = finished_grid_run / name
    path.write_text(damage(path.read_text()))
    results = finished_grid_run.parent.parent
    data = results.parent / "data"
    assert main(["experiment", "export", "--results", str(results), "--data", str(data)]) == 2
    err = capsys.readouterr().err
    assert f"{path} is damaged or unreadable" in err
    assert f"delete the run folder {finished_grid_run} and run it again" in err
    assert err.count("\n") == 1
    with pytest.raises(UsageError):
        rf.RunData.from_folder(finished_grid_run)


def test_adding_a_run_a_grid_holds_is_refused(old_run, tmp_path):
    from ba2c.agent.config import BA2CConfig
    from ba2c.experiments.commands import add_run
    from ba2c.experiments.runner import RunSpec, run_folder
    from ba2c.training import run_identity

    saved = rf.read_config(old_run)
    config = BA2CConfig.from_dict(rf.config_settings(saved))
    spec = RunSpec(**run_identity(saved["env"], config, saved["total_steps"], "r"))
    target = run_folder(tmp_path / "results", spec)
    busy = pytest.raises(RunBusyError, match=f"cannot add a run to {target}: process")
    with rf.RunLock(target), busy:
        add_run(str(old_run), str(tmp_path / "results"))
    assert add_run(str(old_run), str(tmp_path / "results")) == target

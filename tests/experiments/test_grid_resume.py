"""A grid killed with SIGKILL while a Box2D run is under way finishes when it is run again
(the Box2D run resumes from its checkpoint with restarted environments)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

STEPS = 4 * 160  # 160 updates of 4 envs: checkpoints after 50, 100 and 150 updates

SPEC = """
name = "grid-resume"
envs = ["Pendulum-v1", "BipedalWalker-v3"]
[[variants]]
label = "small"
overrides = {n_envs = 4, pre_execution_factor = 1, hidden_sizes = [16]}
"""


def _experiment(spec: Path, results: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "ba2c",
        "experiment",
        "run",
        str(spec),
        "--steps",
        str(STEPS),
        "--seeds",
        "1",
        "--results",
        str(results),
    ]


def _checkpointed_updates(results: Path) -> int:
    for path in results.glob("runs/*/checkpoint.zip"):
        try:
            with zipfile.ZipFile(path) as archive:
                meta = json.loads(archive.read("metadata.json"))
        except (OSError, KeyError, zipfile.BadZipFile):
            continue
        if meta["env_id"] == "BipedalWalker-v3":
            return meta["num_updates"]
    return 0


def _runs(results: Path) -> dict[str, dict]:
    runs = {}
    for path in results.glob("runs/*/run.json"):
        meta = json.loads(path.read_text())
        runs[meta["run"]["env"]] = meta
    return runs


@pytest.mark.slow
def test_grid_with_a_box2d_run_finishes_after_sigkill(tmp_path):
    spec, results = tmp_path / "grid.toml", tmp_path / "results"
    spec.write_text(SPEC)
    process = subprocess.Popen(
        _experiment(spec, results), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while _checkpointed_updates(results) < 50:
        if process.poll() is not None:
            pytest.fail(f"the grid ended before it could be killed: {process.stderr.read()}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail("no checkpoint of the BipedalWalker run appeared")
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert "BipedalWalker-v3" not in _runs(results)  # killed before it finished
    rerun = subprocess.run(_experiment(spec, results), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert "1 of 2 runs already finished: skipped" in rerun.stdout
    runs = _runs(results)
    walker = runs["BipedalWalker-v3"]
    assert walker["extra"]["resumed_at"] >= 4 * 50  # continued from its checkpoint
    folder = results / "runs" / walker["key"]
    assert len((folder / "curve.csv").read_text().splitlines()) == STEPS + 1
    assert not (folder / "checkpoint.zip").exists()

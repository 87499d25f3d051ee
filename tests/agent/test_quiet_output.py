"""No noise from the libraries below: no ALSA lines from ``ba2c render``, no MuJoCo
deprecation line per environment, no MUJOCO_LOG.TXT in the user's folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import ba2c
from ba2c.agent import quiet
from ba2c.cli import main

# the tested package, also from another current folder
ENV = {**os.environ, "PYTHONPATH": str(Path(ba2c.__file__).resolve().parents[1])}


def test_render_prints_no_audio_messages(tmp_path):
    runs = tmp_path / "runs"
    assert (
        main(
            [
                "train",
                "--n-envs",
                "4",
                "--steps",
                "8",
                "--pre-execution-factor",
                "1",
                "--no-progress",
                "--no-tensorboard",
                "--runs-dir",
                str(runs),
                "--name",
                "r",
            ]
        )
        == 0
    )
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "ba2c",
            "render",
            str(runs / "r"),
            "--out",
            str(tmp_path / "v.gif"),
            "--max-steps",
            "3",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=ENV,
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr == "" and "ALSA" not in result.stdout
    assert result.stdout.startswith("Wrote ")


def test_many_mujoco_envs_are_quiet_and_leave_no_log_file(tmp_path):
    pytest.importorskip("mujoco")
    code = (
        "from ba2c.agent.envs import make_env\n"
        "envs = [make_env('HalfCheetah-v5') for _ in range(20)]\n"
        "print('made', len(envs))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=ENV,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout == "made 20\n"
    assert "settotalmass" not in result.stderr and "WARNING" not in result.stderr
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_other_mujoco_warnings_are_shown_once(capsys):
    quiet._handle_warning(quiet.SETTOTALMASS_WARNING + " and will be removed")
    quiet._handle_warning("Nan, Inf or huge value in QACC at DOF 0.")
    quiet._handle_warning("Nan, Inf or huge value in QACC at DOF 0.")
    quiet._shown.clear()
    assert capsys.readouterr().err == "MuJoCo warning: Nan, Inf or huge value in QACC at DOF 0.\n"

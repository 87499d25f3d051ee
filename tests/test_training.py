"""Training into a run folder: the files, the record and the defaults of ``ba2c train``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ba2c import BA2C
from ba2c import run_folder as rf
from ba2c.agent.config import BA2CConfig
from ba2c.cli import build_parser
from ba2c.experiments.runner import RunSpec
from ba2c.training import CHECKPOINT_EVERY, RUN_FILES, run_identity, train

TINY = {"n_envs": 4, "pre_execution_factor": 1}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    assert (
        train(
            config_changes={**TINY, "seed": 2},
            steps=18,
            name="t",
            runs_dir=str(runs),
            tensorboard=False,
            progress=False,
        )
        == 0
    )
    return runs / "t"


def test_a_run_folder_and_its_record(folder):
    for name in RUN_FILES:
        assert (folder / name).exists(), name
    record = rf.read_record(folder)
    assert record["run"] == {
        "label": "t",
        "algorithm": "ba2c",
        "env": "Pendulum-v1",
        "seed": 2,
        "steps": 18,
        "overrides": TINY,
    }
    assert record["key"] == RunSpec(**record["run"]).key
    assert record["done"] == 20 and record["seconds"] > 0  # 5 updates of 4 envs
    assert record["provenance"]["libraries"]["numpy"] == np.__version__
    model = BA2C.load(folder / rf.MODEL)
    np.testing.assert_array_equal(rf.read_curve(folder), model.curve)
    np.testing.assert_array_equal(
        rf.read_episodes(folder).reshape(-1, 3),
        np.array(model.episodes, dtype=float).reshape(-1, 3),
    )


def test_run_identity_keeps_only_the_changed_fields():
    config = BA2CConfig().replace(alpha=0.1, seed=4, hidden_sizes=(64,))
    run = run_identity("Swimmer-v5", config, 100, "x")
    assert run["overrides"] == {"alpha": 0.1, "hidden_sizes": [64]} and run["seed"] == 4
    assert RunSpec(**run).full_config()["settings"] == config.to_dict()


def test_the_command_line_defaults_are_the_configs(capsys):
    args = build_parser().parse_args(["train"])
    assert args.checkpoint_every == CHECKPOINT_EVERY
    for field in dataclasses.fields(BA2CConfig):
        if field.name not in ("extra", "num_batches"):
            assert getattr(args, field.name) is None, field.name  # the dataclass decides
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 256)" in text and "--n-envs" in text


def test_bad_counts_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="--checkpoint-every -1: must be >= 0"):
        train(config_changes={}, checkpoint_every=-1, runs_dir=str(tmp_path))
    with pytest.raises(ValueError, match="--steps 0: must be >= 1"):
        train(config_changes={}, steps=0, runs_dir=str(tmp_path))
    assert not any(tmp_path.iterdir())

"""Training into a run folder: the files, the record and the defaults of ``ba2c train``."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

from ba2c import BA2C, BOAC, BOACConfig, algorithms
from ba2c import run_folder as rf
from ba2c.agent.config import BA2CConfig
from ba2c.cli import build_parser
from ba2c.experiments.runner import RunSpec
from ba2c.training import (
    CHECKPOINT_EVERY,
    RUN_FILES,
    TrainOptions,
    default_name,
    run_identity,
    train,
)

TINY = {"n_envs": 4, "pre_execution_factor": 1}
BOAC_TINY = {
    "n_envs": 2,  # not BOAC's default (4): a record lists it among the overrides
    "block_size": 32,
    "buffer_size": 128,
    "warmup_steps": 64,
    "hidden_sizes": (8, 8),
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    assert (
        train(
            TrainOptions(
                config_changes={**TINY, "seed": 2},
                steps=18,
                name="t",
                runs_dir=str(runs),
                tensorboard=False,
                progress=False,
            )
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
    # the run's settings are its key's: every field but those added later at their default
    assert RunSpec(**run).full_config()["settings"] == config.key_dict()


def test_the_command_line_defaults_are_the_configs(capsys):
    args = build_parser().parse_args(["train"])
    assert args.checkpoint_every is None and args.algo is None  # the algorithm's defaults
    for config_class in (BA2CConfig, BOACConfig):
        for field in dataclasses.fields(config_class):
            if field.name not in ("extra", "num_batches"):
                assert getattr(args, field.name) is None, field.name  # the dataclass decides
    # a field both configs have is one flag: it must take the same values in both
    ba2c, boac = typing.get_type_hints(BA2CConfig), typing.get_type_hints(BOACConfig)
    shared = set(ba2c) & set(boac)
    assert {"n_envs", "gamma", "alpha", "hidden_sizes", "seed"} <= shared
    assert {name: ba2c[name] for name in shared} == {name: boac[name] for name in shared}
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 256; BOAC: 4)" in text and "--n-envs" in text
    assert "BOAC only (--algo boac): --warmup-steps" in text


def test_bad_counts_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="--checkpoint-every -1: must be >= 0"):
        train(TrainOptions(config_changes={}, checkpoint_every=-1, runs_dir=str(tmp_path)))
    with pytest.raises(ValueError, match="--steps 0: must be >= 1"):
        train(TrainOptions(config_changes={}, steps=0, runs_dir=str(tmp_path)))
    assert not any(tmp_path.iterdir())


@pytest.fixture(scope="module")
def boac_folder(tmp_path_factory):
    runs = tmp_path_factory.mktemp("boac")
    code = train(
        TrainOptions(
            config_changes={**BOAC_TINY, "seed": 2},
            steps=80,
            name="b",
            runs_dir=str(runs),
            tensorboard=False,
            progress=False,
            algorithm="boac",
        )
    )
    assert code == 0
    return runs / "b"


def test_a_boac_run_folder_and_its_record(boac_folder):
    for name in RUN_FILES:
        assert (boac_folder / name).exists(), name
    record = rf.read_record(boac_folder)
    assert record["run"] == {
        "label": "b",
        "algorithm": "boac",
        "env": "Pendulum-v1",
        "seed": 2,
        "steps": 80,
        "overrides": {**BOAC_TINY, "hidden_sizes": [8, 8]},
    }
    assert record["key"] == RunSpec(**record["run"]).key
    config = BOACConfig().replace(**BOAC_TINY, seed=2)
    assert record["config"]["settings"] == config.key_dict() and record["done"] == 80
    model = BOAC.load(boac_folder / rf.MODEL)
    assert model.config == config
    np.testing.assert_array_equal(rf.read_curve(boac_folder), model.curve)
    assert rf.read_config(boac_folder)["algorithm"] == "boac"


def test_a_boac_run_joins_a_grid_under_the_grids_key(boac_folder, tmp_path):
    from ba2c.experiments.commands import add_run

    target = add_run(str(boac_folder), str(tmp_path))
    grid_run = RunSpec("any label", "boac", "Pendulum-v1", 2, 80, dict(BOAC_TINY))
    assert target.name == grid_run.key
    assert rf.read_record(target)["run"]["algorithm"] == "boac"


def test_run_names_and_identities_follow_the_algorithm():
    assert default_name("Pendulum-v1", BOACConfig(seed=3)).startswith("Pendulum-v1-boac-s3-")
    ba2c = BA2CConfig().replace(actor="torch", seed=1)
    assert default_name("Swimmer-v5", ba2c).startswith("Swimmer-v5-torch-fg-s1-")
    run = run_identity("Pendulum-v1", BOACConfig().replace(critic_window=4), 10, "x")
    assert run["algorithm"] == "boac" and run["overrides"] == {"critic_window": 4}


def test_the_checkpoint_default_is_the_algorithms(tmp_path, monkeypatch):
    """No --checkpoint-every: every K updates of the run's algorithm (BA2C: 50)."""
    assert algorithms.AGENTS["ba2c"].checkpoint_every == CHECKPOINT_EVERY == 50
    monkeypatch.setattr(BOAC, "CHECKPOINT_EVERY", 10)
    assert algorithms.AGENTS["boac"].checkpoint_every == 10
    saved: list[int] = []
    real_save = BOAC.save

    def save(model, path, include_envs=False):
        if include_envs:
            saved.append(model.num_updates)
        return real_save(model, path, include_envs)

    monkeypatch.setattr(BOAC, "save", save)
    changes = {**BOAC_TINY, "warmup_steps": 200}  # warm-up only: fast
    assert (
        train(
            TrainOptions(
                config_changes=changes,
                steps=96,
                runs_dir=str(tmp_path),
                tensorboard=False,
                progress=False,
                algorithm="boac",
            )
        )
        == 0
    )
    assert saved == [10, 20, 30, 40, 48]  # 48 updates of 2 envs; the last at the end

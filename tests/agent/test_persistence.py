"""Saved models (ba2c.agent.persistence): the zip of plain members, round trips, damaged
files, and the files of earlier versions (fixtures in ``data/``, written by the ba2c of
format version 2, see ``data/make_old_models.py``)."""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ba2c import BA2C, CorruptRunError
from ba2c.agent.persistence import read_model
from ba2c.fg import FactorGraphNet

DATA = Path(__file__).resolve().parent / "data"
SMALL = {"n_envs": 8, "pre_execution_factor": 1}
TINY = {"n_envs": 4, "pre_execution_factor": 1, "hidden_sizes": (8,)}


@pytest.fixture(scope="module")
def expected() -> dict[str, np.ndarray]:
    with np.load(DATA / "model_v2_expected.npz") as arrays:
        return {name: arrays[name] for name in arrays.files}


def _rewrite(source: Path, target: Path, edit) -> None:
    """Copy a model file, passing its metadata through ``edit``."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            data = old.read(name)
            if name == "metadata.json":
                data = json.dumps(edit(json.loads(data))).encode()
            new.writestr(name, data)


@pytest.mark.parametrize(("actor", "critic"), [("fg", "fg"), ("torch", "ivon")])
def test_save_load_round_trip(tmp_path, actor, critic):
    model = BA2C("Pendulum-v1", actor=actor, critic=critic, seed=5, **SMALL).learn(8 * 4)
    obs = np.random.default_rng(0).normal(size=(20, 3))
    before = model.predict(obs, deterministic=True)[0]
    path = model.save(tmp_path / "model")
    assert path.name == "model.zip"
    loaded = BA2C.load(tmp_path / "model")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], before)
    np.testing.assert_array_equal(loaded.curve, model.curve)
    assert loaded.config == model.config
    loaded.learn(8 * 2)  # continues training
    assert loaded.num_timesteps == 48 and loaded.curve.shape == (48,)
    assert not np.array_equal(loaded.predict(obs, deterministic=True)[0], before)


def test_the_file_is_a_zip_of_plain_members(tmp_path):
    model = BA2C("Pendulum-v1", seed=1, independent_networks=False, critic="torch", **TINY)
    model.learn(4 * 3)
    path = model.save(tmp_path / "checkpoint.zip", include_envs=True)
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        assert names == {
            "metadata.json",
            "config.json",
            "actor/net0.npz",
            "critic/state.pt",
            "curve.npy",
            "episodes.npy",
            "envs.pkl",
        }
        metadata = json.loads(archive.read("metadata.json"))
        config = json.loads(archive.read("config.json"))
        curve = np.load(io.BytesIO(archive.read("curve.npy")))
        actor = FactorGraphNet.from_bytes(archive.read("actor/net0.npz"))
    assert metadata["version"] == BA2C.MODEL_VERSION and metadata["num_updates"] == 3
    assert config["critic"] == "torch" and config["hidden_sizes"] == [8]
    np.testing.assert_array_equal(curve, model.curve)
    obs = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_array_equal(actor.predict(obs)[0], model.actor.predict(obs)[0])


def test_one_member_per_independent_network(tmp_path):
    model = BA2C("BipedalWalker-v3", seed=0, independent_networks=True, **TINY)
    path = model.save(tmp_path / "m")
    with zipfile.ZipFile(path) as archive:
        assert sorted(n for n in archive.namelist() if n.startswith("actor/")) == [
            f"actor/net{j}.npz" for j in range(4)
        ]
    loaded = BA2C.load(path)
    obs = np.random.default_rng(0).normal(size=(3, 24))
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


def test_corrupt_and_missing_model_files(tmp_path):
    path = BA2C("Pendulum-v1", seed=0, **SMALL).save(tmp_path / "m.zip")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(CorruptRunError, match="m.zip"):
        BA2C.load(path)
    with pytest.raises(FileNotFoundError, match="no such model"):
        BA2C.load(tmp_path / "absent.zip")


def test_a_missing_member_is_a_corrupt_run(tmp_path):
    path = BA2C("Pendulum-v1", seed=0, **TINY).save(tmp_path / "m.zip")
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    for missing, message in (
        ("curve.npy", "truncated or damaged"),
        ("critic/net0.npz", "cannot restore the approximators"),
    ):
        with zipfile.ZipFile(tmp_path / "broken.zip", "w") as archive:
            for name, data in entries.items():
                if name != missing:
                    archive.writestr(name, data)
        with pytest.raises(CorruptRunError, match=message):
            BA2C.load(tmp_path / "broken.zip")


@pytest.mark.parametrize(
    ("name", "tolerance"),
    [
        ("model_v2", 1e-12),
        # float32 networks: PyTorch picks its CPU kernels by the CPU's vector width (AVX2 or
        # AVX-512), which changes the last bit of float32 sums; a wrongly restored network
        # or random stream would differ by far more than a few float32 roundings
        ("model_v2_torch_ivon", 1e-6),
    ],
)
def test_a_version_2_model_loads_as_it_was_saved(name, tolerance, expected):
    loaded = BA2C.load(DATA / f"{name}.zip")
    # the ba2c that wrote the file predicted these (the same kernels: equal to rounding)
    np.testing.assert_allclose(
        loaded.predict(expected["obs"], deterministic=True)[0],
        expected[f"{name}/action"],
        rtol=tolerance,
        atol=tolerance,
    )
    np.testing.assert_allclose(
        np.stack(loaded.critic.predict(expected["obs"])),
        expected[f"{name}/value"],
        rtol=tolerance,
        atol=tolerance,
    )
    assert loaded.num_updates == 2 and loaded.curve.shape == (8,)
    assert (loaded.envs is not None) is (name == "model_v2")  # the checkpoint's envs
    loaded.learn(4 * 2)
    np.testing.assert_allclose(
        loaded.curve, expected[f"{name}/continued_curve"], rtol=tolerance, atol=tolerance
    )


def test_a_version_2_model_saved_again_is_version_3(tmp_path):
    old = BA2C.load(DATA / "model_v2.zip")
    new = BA2C.load(old.save(tmp_path / "again.zip", include_envs=True))
    saved = read_model(tmp_path / "again.zip", BA2C.MODEL_FORMAT, BA2C.READABLE_VERSIONS, "BA2C")
    assert saved.metadata["version"] == BA2C.MODEL_VERSION
    old.learn(4 * 2)
    new.learn(4 * 2)
    np.testing.assert_array_equal(new.curve, old.curve)
    assert new.episodes == old.episodes


def test_a_version_1_model_still_loads(tmp_path):
    """Models saved before the named random streams (format version 1, one generator)
    load: predictions are the same and training continues."""
    model = BA2C.load(DATA / "model_v2.zip")
    old = tmp_path / "old.zip"

    def to_version_1(metadata):
        states = metadata.pop("rng_states")
        metadata.pop("env_spec")
        metadata.update(version=1, rng_state=states["rng"])
        return metadata

    _rewrite(DATA / "model_v2.zip", old, to_version_1)
    loaded = BA2C.load(old)
    obs = np.random.default_rng(0).normal(size=(4, 3))
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    assert loaded.rng.bit_generator.state == model.rng.bit_generator.state
    assert loaded.envs is None  # version 1 environments are started afresh
    loaded.learn(4)
    assert loaded.num_timesteps == 12


@pytest.mark.parametrize("source", ["new", "model_v2"])
def test_a_future_version_is_a_clear_error(tmp_path, source):
    path = (
        BA2C("Pendulum-v1", seed=0, **TINY).save(tmp_path / "new.zip")
        if source == "new"
        else shutil.copy(DATA / "model_v2.zip", tmp_path / "old.zip")
    )
    _rewrite(path, tmp_path / "future.zip", lambda metadata: {**metadata, "version": 7})
    with pytest.raises(CorruptRunError, match="version 7; this ba2c reads versions 1, 2"):
        BA2C.load(tmp_path / "future.zip")


def test_another_format_is_named(tmp_path):
    path = BA2C("Pendulum-v1", seed=0, **TINY).save(tmp_path / "m.zip")
    _rewrite(path, tmp_path / "other.zip", lambda metadata: {**metadata, "format": "x.Y"})
    with pytest.raises(CorruptRunError, match="holds 'x.Y', expected a 'ba2c.BA2C' file"):
        BA2C.load(tmp_path / "other.zip")

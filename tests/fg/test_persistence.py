"""Save/load: identical predictions and continued training; clear errors on bad files."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from ba2c.fg import CorruptModelFileError, FactorGraphNet, LeakyReLU, Linear, Regression


@pytest.fixture
def trained():
    rng = np.random.default_rng(0)
    net = FactorGraphNet(3, [Linear(8), LeakyReLU(0.1), Linear(2), Regression(0.1)], seed=4)
    for _ in range(2):
        X = rng.normal(size=(32, 3))
        net.train_batch(X, np.stack([np.sin(X[:, 0]), X[:, 1] * X[:, 2]], axis=1))
    return net, rng


def test_round_trip_predictions_and_continued_training_are_identical(tmp_path, trained):
    net, rng = trained
    path = net.save(tmp_path / "net")
    assert path.name == "net.npz" and path.exists()
    loaded = FactorGraphNet.load(tmp_path / "net")
    X = rng.normal(size=(40, 3))
    for a, b in zip(net.predict(X), loaded.predict(X), strict=True):
        np.testing.assert_array_equal(a, b)
    Y = rng.normal(size=(40, 2))
    net.train_batch(X, Y)  # default order: drawn from each net's RNG, restored by load
    loaded.train_batch(X, Y)
    for a, b in zip(net.predict(X), loaded.predict(X), strict=True):
        np.testing.assert_array_equal(a, b)
    assert loaded.num_batches_trained == net.num_batches_trained == 3
    assert [type(layer) for layer in loaded.layers] == [type(layer) for layer in net.layers]


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path, trained):
    net, _ = trained
    net.save(tmp_path / "a.npz")
    net.save(tmp_path / "a.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]


def test_truncated_file_names_the_file(tmp_path, trained):
    net, _ = trained
    path = net.save(tmp_path / "m.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CorruptModelFileError, match=r"m\.npz.*truncated or damaged"):
        FactorGraphNet.load(path)


def test_random_bytes_file(tmp_path):
    path = tmp_path / "noise.npz"
    path.write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(CorruptModelFileError, match="noise.npz"):
        FactorGraphNet.load(path)


def test_foreign_npz_without_metadata(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, weights=np.zeros(3))
    with pytest.raises(CorruptModelFileError, match="no 'metadata'"):
        FactorGraphNet.load(path)


def _rewrite_metadata(path, change):
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    meta = json.loads(str(arrays["metadata"]))
    change(meta)
    arrays["metadata"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def test_other_version_and_other_format(tmp_path, trained):
    net, _ = trained
    path = net.save(tmp_path / "v.npz")
    _rewrite_metadata(path, lambda meta: meta.update(version=99))
    with pytest.raises(CorruptModelFileError, match="version 99"):
        FactorGraphNet.load(path)
    path = net.save(tmp_path / "f.npz")
    _rewrite_metadata(path, lambda meta: meta.update(format="something.else"))
    with pytest.raises(CorruptModelFileError, match="something.else"):
        FactorGraphNet.load(path)


def test_arrays_that_do_not_fit_the_architecture(tmp_path, trained):
    net, _ = trained
    path = net.save(tmp_path / "arch.npz")
    _rewrite_metadata(path, lambda meta: meta["layers"][0].update(out_dim=9))
    with pytest.raises(CorruptModelFileError, match="expected"):
        FactorGraphNet.load(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing_here"):
        FactorGraphNet.load(tmp_path / "nothing_here.npz")


def test_file_is_a_zip_with_json_metadata(tmp_path, trained):
    net, _ = trained
    path = net.save(tmp_path / "z.npz")
    with zipfile.ZipFile(path) as archive:
        assert "metadata.npy" in archive.namelist()
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["metadata"]))
    assert meta["format"] == "ba2c.fg.FactorGraphNet" and meta["in_dim"] == 3

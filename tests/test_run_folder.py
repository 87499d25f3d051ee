"""The run folder's files: written atomically, read back exactly, older results read."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ba2c import run_folder as rf


def test_curve_reads_back_bit_for_bit(tmp_path):
    curve = np.random.default_rng(0).normal(-5.0, 1.0, 1000) / 3.0
    rf.write_curve(tmp_path, curve)
    lines = (tmp_path / rf.CURVE).read_text().splitlines()
    assert lines[0] == "env_step,curve" and lines[1].startswith("1,") and len(lines) == 1001
    np.testing.assert_array_equal(rf.read_curve(tmp_path), curve)
    assert not list(tmp_path.glob(".*tmp*"))


def test_episodes_have_step_return_and_length(tmp_path):
    rf.write_episodes(tmp_path, [(200, -1234.5, 200), (np.int64(390), np.float64(-0.25), 190)])
    assert (tmp_path / rf.EPISODES).read_text().splitlines() == [
        "env_step,return,length", "200,-1234.5,200", "390,-0.25,190"]
    np.testing.assert_array_equal(rf.read_episodes(tmp_path),
                                  [[200, -1234.5, 200], [390, -0.25, 190]])
    rf.write_episodes(tmp_path, [])
    assert rf.read_episodes(tmp_path).shape == (0, 3)


def test_old_episodes_with_only_returns_read_with_nan_steps(tmp_path):
    (tmp_path / rf.EPISODES).write_text("return\n-3.5\n-2.0\n")
    np.testing.assert_array_equal(rf.read_episodes(tmp_path),
                                  [[np.nan, -3.5, np.nan], [np.nan, -2.0, np.nan]])


def test_metrics_read_by_column(tmp_path):
    assert rf.read_metrics(tmp_path) == {}
    (tmp_path / rf.METRICS).write_text("step,critic/mse,lr\n8,0.5,\n16,0.25,0.1\n")
    metrics = rf.read_metrics(tmp_path)
    np.testing.assert_array_equal(metrics["step"], [8, 16])
    np.testing.assert_array_equal(metrics["critic/mse"], [0.5, 0.25])
    assert np.isnan(metrics["lr"][0]) and metrics["lr"][1] == 0.1


def test_record_holds_provenance_and_format(tmp_path):
    assert not rf.has_record(tmp_path)
    rf.write_record(tmp_path, {"run": {"env": "Pendulum-v1"}, "provenance": rf.provenance(),
                               "seconds": 1.5})
    record = rf.read_record(tmp_path)
    assert rf.has_record(tmp_path) and record["format"] == rf.RECORD_FORMAT
    provenance = record["provenance"]
    from ba2c import __version__

    assert provenance["ba2c"] == __version__
    assert provenance["libraries"]["numpy"] == np.__version__
    # the tests run from a git checkout: the commit is a 40-digit hash
    assert provenance["git_commit"] is None or len(provenance["git_commit"]) == 40
    assert isinstance(provenance["python"], str) and record["seconds"] == 1.5


def test_config_errors_name_the_file_and_the_key(tmp_path):
    rf.write_config(tmp_path, "Pendulum-v1", 64, {"seed": 3})
    assert json.loads((tmp_path / rf.CONFIG).read_text()) == {
        "env": "Pendulum-v1", "total_steps": 64, "seed": 3}
    assert rf.read_config(tmp_path)["seed"] == 3
    (tmp_path / rf.CONFIG).write_text('{"env": "Pendulum-v1"}')
    with pytest.raises(ValueError, match="cannot add .*has no 'total_steps' key"):
        rf.read_config(tmp_path, action="add")


def test_model_path_and_writable_folder_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no trained model at"):
        rf.model_path(tmp_path)
    (tmp_path / rf.MODEL).write_bytes(b"x")
    assert rf.model_path(tmp_path) == tmp_path / rf.MODEL
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match=f"{blocker} is a file, not a folder; choose a "
                                         "writable folder with --out"):
        rf.require_writable(blocker / "sub", "--out")


def test_curve_plot_is_a_png(tmp_path):
    path = rf.write_curve_plot(tmp_path, np.linspace(-7, -3, 500), "a run")
    assert path == tmp_path / rf.CURVE_PLOT and path.read_bytes()[:4] == b"\x89PNG"

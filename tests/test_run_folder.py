"""The run folder's files: written atomically, read back exactly, older results read."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ba2c import run_folder as rf
from ba2c.agent.persistence import model_file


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
        "env_step,return,length",
        "200,-1234.5,200",
        "390,-0.25,190",
    ]
    np.testing.assert_array_equal(
        rf.read_episodes(tmp_path), [[200, -1234.5, 200], [390, -0.25, 190]]
    )
    rf.write_episodes(tmp_path, [])
    assert rf.read_episodes(tmp_path).shape == (0, 3)


def test_old_episodes_with_only_returns_read_with_nan_steps(tmp_path):
    (tmp_path / rf.EPISODES).write_text("return\n-3.5\n-2.0\n")
    np.testing.assert_array_equal(
        rf.read_episodes(tmp_path), [[np.nan, -3.5, np.nan], [np.nan, -2.0, np.nan]]
    )


def test_metrics_read_by_column(tmp_path):
    assert rf.read_metrics(tmp_path) == {}
    (tmp_path / rf.METRICS).write_text("step,critic/mse,lr\n8,0.5,\n16,0.25,0.1\n")
    metrics = rf.read_metrics(tmp_path)
    np.testing.assert_array_equal(metrics["step"], [8, 16])
    np.testing.assert_array_equal(metrics["critic/mse"], [0.5, 0.25])
    assert np.isnan(metrics["lr"][0]) and metrics["lr"][1] == 0.1


def test_record_holds_provenance_and_format(tmp_path):
    assert not rf.has_record(tmp_path)
    rf.write_record(
        tmp_path, {"run": {"env": "Pendulum-v1"}, "provenance": rf.provenance(), "seconds": 1.5}
    )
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
        "env": "Pendulum-v1",
        "algorithm": "ba2c",
        "total_steps": 64,
        "seed": 3,
    }
    assert rf.read_config(tmp_path)["seed"] == 3
    rf.write_config(tmp_path, "Pendulum-v1", 64, {"seed": 3}, "boac")
    saved = rf.read_config(tmp_path)
    assert saved["algorithm"] == "boac" and rf.config_settings(saved) == {"seed": 3}
    (tmp_path / rf.CONFIG).write_text('{"env": "Pendulum-v1"}')
    with pytest.raises(ValueError, match="cannot add .*has no 'total_steps' key"):
        rf.read_config(tmp_path, action="add")


def test_model_file_and_writable_folder_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no trained model at"):
        model_file(tmp_path)
    (tmp_path / rf.MODEL).write_bytes(b"x")
    assert model_file(tmp_path) == tmp_path / rf.MODEL
    assert model_file(tmp_path / "model") == tmp_path / rf.MODEL  # .zip added
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(
        ValueError, match=f"{blocker} is a file, not a folder; choose a writable folder with --out"
    ):
        rf.require_writable(blocker / "sub", "--out")


# ---------------------------------------------------------------------------- compact record
def _finished_run(folder, steps: int, episode_length: int = 200, n_envs: int = 8, seed: int = 0):
    """A finished run folder like a Pendulum grid run of ``steps`` env steps: its curve
    from noisy rewards, one episode per ``episode_length`` steps of each env, one update
    (critic MSE) per ``n_envs`` steps."""
    from ba2c.agent.curve import LearningCurve
    from ba2c.experiments.runner import RunSpec

    rng = np.random.default_rng(seed)
    rewards = np.linspace(-6.0, -1.0, steps) + rng.normal(0.0, 2.0, steps)
    curve = LearningCurve(-7.0)
    curve.extend(rewards)
    rf.write_curve(folder, curve.values())
    ends = np.arange(episode_length * n_envs, steps + 1, episode_length * n_envs)
    rf.write_episodes(
        folder,
        [
            (end - env, rng.normal(-800.0, 300.0), episode_length)
            for end in ends
            for env in range(n_envs)
        ],
    )
    updates = np.arange(n_envs, steps + 1, n_envs)
    (folder / rf.METRICS).write_text(
        "step,critic/mse_value_vs_td_target,actor/p50\n"
        + "".join(
            f"{step},{mse!r},0.5\n"
            for step, mse in zip(
                updates.tolist(), np.exp(rng.normal(0.0, 1.0, len(updates))).tolist(), strict=True
            )
        )
    )
    run = RunSpec("BA2C", "ba2c", "Pendulum-v1", seed, steps, {"n_envs": n_envs})
    rf.write_record(
        folder,
        {
            "run": run.__dict__,
            "key": run.key,
            "config": run.full_config(),
            "provenance": rf.provenance(),
            "seconds": 470.0,
            "done": steps,
            "extra": {"resumed_at": 0},
        },
    )
    return curve.values(), run


def test_downsample_keeps_every_256th_value_and_the_last():
    curve = np.arange(1.0, 1001.0)
    steps, values = rf.downsample(curve)
    np.testing.assert_array_equal(steps, [256, 512, 768, 1000])
    np.testing.assert_array_equal(values, [256.0, 512.0, 768.0, 1000.0])
    steps, values = rf.downsample(curve[:768])
    np.testing.assert_array_equal(steps, [256, 512, 768])
    np.testing.assert_array_equal(rf.downsample(curve[:100])[0], [100])


def test_a_record_of_256k_steps_is_small(tmp_path):
    import gzip

    _finished_run(tmp_path, 256_000)
    path = rf.export_run(tmp_path, tmp_path / "data")
    size = path.stat().st_size
    record = rf.read_data(path)
    assert len(record["curve"]["delta"]) == 1000 and len(record["episodes"]["return"]) == 1280
    assert len(record["metrics"]["critic/mse_value_vs_td_target"]["mean"]) == 125
    # the bound from the format: the rest of the record (config, provenance) as it
    # compresses, plus at most 4 bytes per curve value (a difference of integers of 1e-6),
    # 5 per episode (a return to 0.01; step differences and lengths repeat) and 6 per
    # metric bin (a float32)
    rest = {**record, "curve": {}, "episodes": {}, "metrics": {}}
    bound = len(gzip.compress(json.dumps(rest).encode(), 9)) + 4 * 1000 + 5 * 1280 + 6 * 125
    assert size < bound < rf.DATA_BYTES_PER_256K, (size, bound)
    assert rf.export_run(tmp_path, tmp_path / "data") is None  # already there: kept
    again = rf.write_data(tmp_path / "again", rf.export_record(tmp_path))
    assert again.read_bytes() == path.read_bytes()  # the same run gives the same bytes
    assert not list((tmp_path / "data").glob(".*tmp*"))


def test_an_old_run_folder_exports_with_unknown_steps(tmp_path):
    (tmp_path / rf.CURVE).write_text(
        "env_step,curve\n" + "".join(f"{step},{-7.0 + step / 1000!r}\n" for step in range(1, 601))
    )
    (tmp_path / rf.EPISODES).write_text("return\n-100.5\n")
    (tmp_path / rf.RECORD).write_text(
        json.dumps({"run": {"env": "Pendulum-v1"}, "key": "0123456789abcdef"})
    )
    data = rf.RunData.read(rf.export_run(tmp_path, tmp_path / "data"))
    assert data.seconds is None and data.metrics == {} and data.steps == 600
    np.testing.assert_array_equal(data.curve_steps, [256, 512, 600])
    np.testing.assert_array_equal(data.episodes, [[np.nan, -100.5, np.nan]])

"""Metric summaries and sinks."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from ba2c.agent.metrics import PERCENTILES, MetricsLogger, percentiles, summarize


def test_summarize_arrays_and_scalars():
    row = summarize({"a": np.arange(11.0), "b": 2.5})
    assert row["a/mean"] == 5.0 and row["a/p10"] == 1.0 and row["a/p50"] == 5.0
    assert row["a/p90"] == 9.0 and row["b"] == 2.5
    assert set(row) == {"a/mean", "a/p10", "a/p25", "a/p50", "a/p75", "a/p90", "b"}


@pytest.mark.filterwarnings("ignore:invalid value encountered")  # inf - inf, as NumPy's
def test_percentiles_are_numpys_bit_for_bit():
    rng = np.random.default_rng(0)
    for n in [1, 2, 3, 4, 5, 7, 10, 11, 63, 64, 65, 255, 256, 257, 1536]:
        for kind in range(7):
            x = rng.normal(size=n) * 10.0 ** rng.uniform(-5, 5)
            if kind == 1:
                x = np.round(x, 1)  # ties
            elif kind == 2:
                x[rng.integers(0, n, max(1, n // 5))] = np.inf
            elif kind == 3:
                x[rng.integers(0, n, max(1, n // 5))] = -np.inf
            elif kind == 4:
                x[rng.integers(0, n)] = np.nan
            elif kind == 5:
                x[:] = 3.0
            elif kind == 6:
                x = rng.choice([0.0, -0.0, 1.0], size=n)  # equal up to a zero's sign
            expected = np.percentile(x, PERCENTILES)
            assert np.array_equal(percentiles(x), expected, equal_nan=True), (n, kind)
    # an empty metric is NaN (NumPy's percentile raises)
    with pytest.warns(RuntimeWarning, match="Mean of empty slice"):
        row = summarize({"e": np.array([])})
    assert len(row) == 6 and all(np.isnan(value) for value in row.values())


def test_csv_and_tensorboard_sinks(tmp_path):
    logger = MetricsLogger(tmp_path, tensorboard=True)
    logger.log(8, {"x/mean": 1.0})
    logger.log(16, {"x/mean": 2.0})
    logger.close()
    with open(tmp_path / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["step"] for r in rows] == ["8", "16"] and rows[1]["x/mean"] == "2.0"
    assert any(
        p.name.startswith("events.out.tfevents") for p in (tmp_path / "tensorboard").iterdir()
    )


def test_tensorboard_holds_every_metric_of_every_row_at_its_step(tmp_path):
    """All of a row's scalars go into one event: TensorBoard still reads each metric as
    its own series, with the row's step and value."""
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    rows = {
        8: {"a/mean": 1.5, "a/p50": -2.0, "b": 3.25},
        16: {"a/mean": 0.5, "a/p50": 4.0, "b": 7.0},
    }
    logger = MetricsLogger(tmp_path, tensorboard=True)
    for step, row in rows.items():
        logger.log(step, row)
    logger.close()
    board = EventAccumulator(str(tmp_path / "tensorboard"))
    board.Reload()
    assert sorted(board.Tags()["scalars"]) == ["a/mean", "a/p50", "b"]
    for name in ("a/mean", "a/p50", "b"):
        assert [(e.step, e.value) for e in board.Scalars(name)] == [
            (step, row[name]) for step, row in rows.items()
        ]


def test_a_metric_logged_later_or_after_a_resume_gets_its_column(tmp_path):
    """BOAC logs its update metrics only after its warm-up; a resumed run appends to the
    file of the run before: no metric is dropped and every row keeps its columns."""
    logger = MetricsLogger(tmp_path, tensorboard=False)
    logger.log(4, {"a": 1.0})
    logger.log(8, {"a": 2.0, "b": 3.0})  # a new column: the file is extended
    logger.close()
    resumed = MetricsLogger(tmp_path, tensorboard=False, resume_step=8)
    resumed.log(12, {"c": 5.0, "a": 4.0})  # another, in another order
    resumed.close()
    with open(tmp_path / "metrics.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows == [
        ["step", "a", "b", "c"],
        ["4", "1.0", "", ""],
        ["8", "2.0", "3.0", ""],
        ["12", "4.0", "", "5.0"],
    ]


@pytest.mark.slow
def test_wandb_sink_offline(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    logger = MetricsLogger(
        tmp_path, tensorboard=False, wandb=True, run_name="t", config={"alpha": 0.05}
    )
    logger.log(8, {"x/mean": 1.0})
    logger.close()
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert runs and any(p.suffix == ".wandb" for p in runs[0].iterdir())


def test_merged_updates_concatenate_arrays_and_average_scalars():
    from ba2c.agent.metrics import merge_updates

    merged = merge_updates(
        [
            {"a": np.array([[1.0], [2.0]]), "s": 1.0},
            {"a": np.array([[3.0], [5.0]]), "s": 4.0, "late": 2.0},
        ]
    )
    np.testing.assert_array_equal(merged["a"], [1.0, 2.0, 3.0, 5.0])
    assert merged["s"] == 2.5
    assert merged["late"] == 2.0  # logged by one update: its value
    assert merge_updates([]) == {}

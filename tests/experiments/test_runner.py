"""The grid runner: finished runs are skipped, killed BA2C runs resume from their
checkpoint, baselines yield the paper's curve, plots and reports are produced, and the
Ray path runs on a real local Ray instance."""

from __future__ import annotations

import json
import multiprocessing
import time
from pathlib import Path

import numpy as np
import pytest

from ba2c import BOACConfig
from ba2c.baselines.common import unavailable_reason
from ba2c.experiments import ExperimentSpec, Variant, expand, run_grid
from ba2c.experiments.report import write_report
from ba2c.experiments.runner import GridJob, RunSpec, execute_run, load_curve, run_folder
from ba2c.experiments.specs import get_spec

TINY = {"n_envs": 8, "pre_execution_factor": 1}
SPEC = ExperimentSpec(
    "tiny",
    "Tiny grid",
    (
        Variant("BA2C", "ba2c", TINY),
        Variant("BA2C torch", "ba2c", {**TINY, "actor": "torch", "critic": "torch"}),
        Variant("SB3 PPO", "sb3"),
    ),
    steps=400,
    seeds=2,
)


def test_grid_runs_then_skips_finished_runs(tmp_path):
    messages: list[str] = []
    runs = expand(SPEC)
    first = run_grid(runs, tmp_path, log=messages.append)
    assert first == {"skipped": 0, "ran": 6, "failed": 0, "busy": 0}
    for run in runs:
        meta = json.loads((run_folder(tmp_path, run) / "run.json").read_text())
        assert meta["key"] == run.key and meta["run"]["seed"] == run.seed
        assert load_curve(tmp_path, run).shape == (400,)
    stamps = {run.key: (run_folder(tmp_path, run) / "run.json").stat().st_mtime_ns for run in runs}
    second = run_grid(runs, tmp_path, log=messages.append)
    assert second == {"skipped": 6, "ran": 0, "failed": 0, "busy": 0}
    assert stamps == {
        run.key: (run_folder(tmp_path, run) / "run.json").stat().st_mtime_ns for run in runs
    }
    assert any("6 of 6 runs already finished" in m for m in messages)


def test_report_and_plots_are_written(tmp_path, monkeypatch):
    import ba2c.experiments.report as report
    import ba2c.experiments.specs as specs

    monkeypatch.setitem(specs.EXPERIMENTS, "tiny", SPEC)
    assert run_grid(expand(SPEC), tmp_path, log=lambda m: None)["failed"] == 0
    path = write_report(["tiny"], tmp_path, tmp_path / "report")
    text = path.read_text()
    assert "## tiny: Tiny grid" in text and "| BA2C | 2 |" in text and "P(BA2C > other)" in text
    for suffix in (".png", ".pdf"):
        assert (tmp_path / "report" / "figures" / f"tiny{suffix}").stat().st_size > 5000
    html = (tmp_path / "report" / "report.html").read_text()
    assert "<table>" in html and "figures/tiny.png" in html
    assert report.markdown_to_html("# T\n| a | b |\n|---|---|\n| 1 | 2 |").count("<td>") == 2


def test_run_keys_of_existing_runs_are_unchanged():
    # committed results and running grids are filed under these keys: they must not move
    assert RunSpec("x", "ba2c", "Pendulum-v1", 0, 256_000).key == "7c79db628abba1ca"
    assert RunSpec("x", "sb3", "Pendulum-v1", 0, 256_000).key == "550d011654ffd6f1"
    # BOAC runs recorded before n_step existed (one-step targets; 8 environments and
    # action clip 0.9, the defaults then) keep their keys
    earlier = {"n_envs": 8, "action_clip": 0.9}
    one_step = RunSpec("x", "boac", "Pendulum-v1", 0, 50_000, {**earlier, "n_step": 1})
    assert one_step.key == "927fbc0c8e4376e6"
    window_16 = RunSpec(
        "x", "boac", "Pendulum-v1", 0, 50_000, {**earlier, "actor_window": 16, "n_step": 1}
    )
    assert window_16.key == "7c180ec6090c7c19"
    three = RunSpec("x", "boac", "Pendulum-v1", 0, 50_000, {**earlier, "n_step": 3})
    assert three.key != one_step.key


def test_a_field_added_later_is_left_out_of_the_key_and_read_back_at_its_old_value():
    config = BOACConfig(n_step=1)
    assert "n_step" not in config.key_dict() and "n_step" in config.to_dict()
    assert BOACConfig(n_step=5).key_dict()["n_step"] == 5
    assert "target_std_penalty" not in BOACConfig().key_dict()  # added at its default, 0
    assert BOACConfig(target_std_penalty=1.0).key_dict()["target_std_penalty"] == 1.0
    # a config saved before the field existed did what n_step=1 does, whatever the default
    saved = {k: v for k, v in BOACConfig(n_step=1).to_dict().items() if k != "n_step"}
    assert BOACConfig.from_dict(saved).n_step == 1


def test_a_sac_run_has_its_overrides_alone_as_settings():
    sac = RunSpec("x", "sb3_sac", "Pendulum-v1", 0, 256_000, {"learning_starts": 1000})
    assert sac.full_config()["settings"] == {"learning_starts": 1000}  # no gamma, batch_size
    assert RunSpec("x", "sb3_sac", "Pendulum-v1", 0, 256_000).full_config()["settings"] == {}
    assert sac.key != RunSpec("x", "sb3", "Pendulum-v1", 0, 256_000, sac.overrides).key


@pytest.mark.slow
def test_a_spec_file_sac_variant_runs_through_the_grid_and_reports(tmp_path):
    reason = unavailable_reason("sb3_sac")
    if reason:
        pytest.skip(reason)
    path = tmp_path / "sac.toml"
    path.write_text(
        'name = "sac"\nsteps = 150\nseeds = 1\n[[variants]]\nlabel = "SB3 SAC"\n'
        'algorithm = "sb3_sac"\noverrides = { learning_starts = 100, buffer_size = 1000 }\n'
    )
    runs = expand(get_spec(str(path)))
    results = tmp_path / "results"
    assert run_grid(runs, results, log=lambda m: None) == {
        "skipped": 0,
        "ran": 1,
        "failed": 0,
        "busy": 0,
    }
    meta = json.loads((run_folder(results, runs[0]) / "run.json").read_text())
    assert meta["key"] == runs[0].key and meta["run"]["algorithm"] == "sb3_sac"
    assert meta["config"]["settings"] == {"learning_starts": 100, "buffer_size": 1000}
    assert meta["extra"]["library"] == "stable-baselines3" and "gamma" not in meta["extra"]
    assert load_curve(results, runs[0]).shape == (150,)
    assert run_grid(runs, results, log=lambda m: None)["skipped"] == 1
    text = write_report([str(path)], results, tmp_path / "report").read_text()
    assert "| SB3 SAC | 1 |" in text


BOAC_TINY = {
    "n_envs": 4,
    "block_size": 32,
    "buffer_size": 128,
    "warmup_steps": 64,
    "hidden_sizes": [8, 8],
}


def test_a_spec_file_boac_variant_runs_through_the_grid_then_skips(tmp_path):
    from ba2c import BOACConfig

    path = tmp_path / "boac.json"
    variant = {"label": "BOAC", "algorithm": "boac", "overrides": BOAC_TINY}
    path.write_text(json.dumps({"name": "boac", "steps": 160, "seeds": 1, "variants": [variant]}))
    runs = expand(get_spec(str(path)))
    results = tmp_path / "results"
    messages: list[str] = []
    assert run_grid(runs, results, log=messages.append) == {
        "skipped": 0,
        "ran": 1,
        "failed": 0,
        "busy": 0,
    }
    folder = run_folder(results, runs[0])
    meta = json.loads((folder / "run.json").read_text())
    assert meta["key"] == runs[0].key and meta["run"]["algorithm"] == "boac"
    assert meta["config"]["settings"] == BOACConfig().replace(**BOAC_TINY, seed=0).key_dict()
    assert meta["extra"]["resumed_at"] == 0
    segments = meta["extra"]["segments"]
    assert [(s["from"], s["to"]) for s in segments] == [(0, 160)]
    assert meta["seconds"] == pytest.approx(segments[0]["seconds"])
    assert load_curve(results, runs[0]).shape == (160,)
    assert "critic/mse_value_vs_td_target" in (folder / "metrics.csv").read_text()
    assert not (folder / "checkpoint.zip").exists()
    stamp = (folder / "run.json").stat().st_mtime_ns
    assert run_grid(runs, results, log=messages.append) == {
        "skipped": 1,
        "ran": 0,
        "failed": 0,
        "busy": 0,
    }
    assert (folder / "run.json").stat().st_mtime_ns == stamp
    assert not any("skipping" in m for m in messages)  # an agent, never an unavailable baseline


def test_a_boac_grid_run_resumes_from_its_checkpoint_exactly(tmp_path):
    from ba2c import BOAC, BOACConfig

    run = RunSpec("BOAC", "boac", "Pendulum-v1", 1, 160, BOAC_TINY)
    folder = run_folder(tmp_path, run)
    folder.mkdir(parents=True)
    # a killed attempt: 96 of the 160 steps done, its checkpoint left in the run folder
    config = BOACConfig().replace(**BOAC_TINY, seed=1)
    first = BOAC("Pendulum-v1", config=config, log_dir=folder, tensorboard=False)
    first.learn(96, checkpoint_path=folder / "checkpoint.zip")
    first.close()
    assert run_grid([run], tmp_path, log=lambda m: None)["ran"] == 1
    assert json.loads((folder / "run.json").read_text())["extra"]["resumed_at"] == 96
    reference = tmp_path / "reference"
    assert run_grid([run], reference, log=lambda m: None)["ran"] == 1
    # one process, one set of compiled kernels: bit for bit
    np.testing.assert_array_equal(load_curve(tmp_path, run), load_curve(reference, run))
    for name in ("episodes.csv", "metrics.csv"):
        assert (folder / name).read_bytes() == (run_folder(reference, run) / name).read_bytes()


def _run_and_die(run: RunSpec, folder: Path) -> None:  # in a child process
    execute_run(GridJob(run, folder))


@pytest.mark.slow
def test_killed_ba2c_run_restarts_from_its_checkpoint(tmp_path):
    spec = ExperimentSpec(
        "long",
        "One longer run",
        (Variant("BA2C", "ba2c", {**TINY, "n_envs": 16}),),
        steps=16 * 400,
        seeds=1,
    )
    run = expand(spec)[0]
    folder = run_folder(tmp_path, run)
    context = multiprocessing.get_context("spawn")
    child = context.Process(target=_run_and_die, args=(run, folder))
    child.start()
    checkpoint = folder / "checkpoint.zip"
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and time.monotonic() < deadline and child.is_alive():
        time.sleep(0.01)
    time.sleep(0.3)
    child.kill()
    child.join()
    assert checkpoint.exists(), "the run finished or failed before a checkpoint was written"
    assert run_grid([run], tmp_path, log=lambda m: None)["ran"] == 1
    meta = json.loads((folder / "run.json").read_text())
    assert 0 < meta["extra"]["resumed_at"] < 16 * 400
    assert not checkpoint.exists()
    # Pendulum resumes exactly; the killed part ran in another process, which may have
    # compiled the kernels itself (last-bit differences, see the README), hence the
    # documented tolerance
    reference = tmp_path / "reference"
    assert run_grid([run], reference, log=lambda m: None)["ran"] == 1
    np.testing.assert_allclose(
        load_curve(tmp_path, run), load_curve(reference, run), rtol=1e-6, atol=1e-9
    )


@pytest.mark.slow
def test_ray_path_on_a_local_ray_instance(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        runs = expand(SPEC)[:2]
        counts = run_grid(runs, tmp_path, ray_address="auto", log=lambda m: None)
    finally:
        ray.shutdown()
    assert counts == {"skipped": 0, "ran": 2, "failed": 0, "busy": 0}
    local = Path(tmp_path / "local")
    assert run_grid(runs, local, log=lambda m: None)["ran"] == 2
    for run in runs:
        np.testing.assert_array_equal(load_curve(tmp_path, run), load_curve(local, run))

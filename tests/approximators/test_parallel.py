"""Trainings on several threads: the thread rule, the pool's results and errors, and runs
bit-identical to the sequential order (BA2C fg/fg, BOAC, across a resume); the option is
not part of a run's key."""

from __future__ import annotations

import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from ba2c import BA2C, BOAC, BA2CConfig, BOACConfig
from ba2c.approximators import parallel
from ba2c.approximators.parallel import (
    TrainingThreads,
    physical_cores,
    resolve_threads,
    set_default_threads,
)
from ba2c.experiments.runner import RunSpec
from tests.conftest import FaultyPendulum


def _sysfs(root: Path, cores: dict[int, tuple[int, int]]) -> Path:
    """A fake ``/sys/devices/system/cpu``: CPU -> (package, core id)."""
    for cpu, (package, core) in cores.items():
        topology = root / f"cpu{cpu}" / "topology"
        topology.mkdir(parents=True)
        (topology / "physical_package_id").write_text(f"{package}\n")
        (topology / "core_id").write_text(f"{core}\n")
    return root


def test_physical_cores_counts_hyperthreads_of_one_core_once(tmp_path):
    two_cores = _sysfs(tmp_path / "a", {0: (0, 0), 1: (0, 1)})
    one_core = _sysfs(tmp_path / "b", {0: (0, 0), 1: (0, 0)})
    two_packages = _sysfs(tmp_path / "c", {0: (0, 0), 1: (1, 0), 2: (0, 0)})
    assert physical_cores([0, 1], two_cores) == 2
    assert physical_cores([0, 1], one_core) == 1
    assert physical_cores([0, 1, 2], two_packages) == 2
    assert physical_cores([1], two_cores) == 1  # only the CPUs this process may use
    assert physical_cores([0, 5], two_cores) == 1  # unreadable topology: one thread


def test_resolve_threads_prefers_the_setting_then_the_process_default(monkeypatch):
    monkeypatch.setattr(parallel, "physical_cores", lambda: 7)
    assert resolve_threads(None) == 7
    assert resolve_threads(3) == 3
    try:
        set_default_threads(1)
        assert resolve_threads(None) == 1
        assert resolve_threads(2) == 2
    finally:
        set_default_threads(None)
    assert resolve_threads(None) == 7
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads="):
            resolve_threads(bad)
        with pytest.raises(ValueError, match="threads="):
            set_default_threads(bad)


def test_jobs_run_on_two_threads_and_return_in_order():
    pool = TrainingThreads(2)
    barrier = threading.Barrier(2, timeout=10)  # both jobs must be running at once
    seen: list[str] = []

    def job(value: int):
        barrier.wait()
        seen.append(threading.current_thread().name)
        return value

    assert pool.run([lambda: job(1), lambda: job(2)]) == [1, 2]
    assert len(set(seen)) == 2
    assert pool.run([lambda: 5]) == [5]  # reused pool, one job
    pool.close()


@pytest.mark.parametrize("threads", [1, 2])
def test_every_job_runs_and_the_first_error_in_order_is_raised(threads):
    pool = TrainingThreads(threads)
    ran: list[int] = []

    def fails(index: int):
        ran.append(index)
        raise ValueError(f"job {index}")

    with pytest.raises(ValueError, match="job 0"):
        pool.run([lambda: fails(0), lambda: fails(1), lambda: ran.append(2)])
    assert sorted(ran) == [0, 1, 2]


def test_threads_is_left_out_of_run_keys_and_precision_only_where_it_differs():
    config = BA2CConfig(threads=2)
    assert "threads" not in config.key_dict() and "precision" not in config.key_dict()
    assert config.to_dict()["threads"] == 2
    assert BA2CConfig.from_dict(config.key_dict()).threads is None
    assert BA2CConfig(precision="float32").key_dict()["precision"] == "float32"
    assert "threads" not in BOACConfig(threads=1).key_dict()
    keys = {
        RunSpec("x", "ba2c", "Pendulum-v1", 0, 256, overrides).key
        for overrides in ({}, {"threads": 1}, {"threads": 2}, {"precision": "float64"})
    }
    assert len(keys) == 1
    float32 = RunSpec("x", "ba2c", "Pendulum-v1", 0, 256, {"precision": "float32"}).key
    assert float32 not in keys
    for bad in (0, 1.5, "2"):
        with pytest.raises(ValueError, match="threads"):
            BA2CConfig(threads=bad).validate()
    with pytest.raises(ValueError, match="precision"):
        BOACConfig(precision="float16").validate()


def _ba2c_fingerprint(model) -> list[np.ndarray]:
    obs = np.random.default_rng(0).normal(size=(16, model.obs_dim))
    return [
        np.asarray(model.curve),
        *model.actor.predict(obs),
        *model.critic.predict(obs),
    ]


def _boac_fingerprint(model) -> list[np.ndarray]:
    obs = np.random.default_rng(0).normal(size=(16, model.obs_dim))
    inputs = np.concatenate([obs, np.zeros((16, model.action_dim))], axis=1)
    return [
        np.asarray(model.curve),
        *model.actor.net.predict(obs),
        *(part for critic in model.critics for part in critic.net.predict(inputs)),
    ]


def _assert_same(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def _assert_same_metrics(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def _ba2c(threads: int) -> BA2C:
    return BA2C("Pendulum-v1", seed=7, n_envs=16, hidden_sizes=(16, 16), threads=threads)


def test_ba2c_on_two_threads_equals_the_sequential_run_across_a_resume(tmp_path):
    sequential = _ba2c(1)
    sequential.learn(16 * 12)
    threaded = _ba2c(2)
    assert threaded._trainer.threads == 2
    threaded.learn(16 * 6, checkpoint_path=tmp_path / "ckpt.zip")
    threaded.close()
    resumed = BA2C.load(tmp_path / "ckpt.zip")
    assert resumed.config.threads == 2 and resumed._trainer.threads == 2
    resumed.learn(16 * 6)
    _assert_same(_ba2c_fingerprint(sequential), _ba2c_fingerprint(resumed))
    _assert_same_metrics(sequential.last_metrics, resumed.last_metrics)
    assert "critic/fallbacks" in resumed.last_metrics  # the FG diagnostics are there too
    # the realised shifts, predicted on the training threads, are those predicted after
    assert resumed._trainer.side_by_side([resumed.critic, resumed.actor])
    assert not sequential._trainer.side_by_side([sequential.critic, sequential.actor])
    assert any(name.startswith("critic/realised_shift") for name in resumed.last_metrics)


def test_boac_on_two_threads_equals_the_sequential_run_across_a_resume(tmp_path):
    small = {
        "n_envs": 4,
        "block_size": 32,
        "buffer_size": 128,
        "warmup_steps": 64,
        "critic_window": 3,
        "actor_window": 2,
        "hidden_sizes": (8, 8),
    }
    sequential = BOAC("Pendulum-v1", seed=5, threads=1, **small).learn(320)
    threaded = BOAC("Pendulum-v1", seed=5, threads=2, **small)
    threaded.learn(160, checkpoint_path=tmp_path / "ckpt.zip")
    threaded.close()
    resumed = BOAC.load(tmp_path / "ckpt.zip")
    assert resumed._trainer.threads == 2
    resumed.learn(160)
    _assert_same(_boac_fingerprint(sequential), _boac_fingerprint(resumed))
    _assert_same_metrics(sequential.last_metrics, resumed.last_metrics)
    assert sequential.skipped_updates == resumed.skipped_updates == 0


def test_grid_pool_workers_train_on_one_thread(monkeypatch):
    import signal

    from ba2c.experiments import runner

    monkeypatch.setattr(parallel, "physical_cores", lambda: 2)
    previous = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(runner, "_STOP", runner._STOP)  # restored afterwards
    try:
        runner._init_worker(threading.Event())
        assert resolve_threads(None) == 1
        assert resolve_threads(2) == 2  # a config that says so still gets its threads
    finally:
        set_default_threads(None)
        signal.signal(signal.SIGINT, previous)


def test_ba2c_with_dropped_transitions_on_two_threads_equals_the_sequential_run():
    """The critic's values at the inputs are predicted beside the environment step on two
    threads; where a fault drops transitions they are predicted again at the kept ones."""

    def faulty() -> gym.Env:
        return FaultyPendulum("nan_obs", every=5)

    settings = {"n_envs": 6, "hidden_sizes": (8, 8), "on_env_error": "reset", "seed": 3}
    sequential = BA2C(faulty, threads=1, **settings).learn(6 * 8)
    threaded = BA2C(faulty, threads=2, **settings).learn(6 * 8)
    assert threaded._trainer.side_by_side([threaded.critic])
    assert sequential.envs.fault_count == threaded.envs.fault_count > 0
    _assert_same(_ba2c_fingerprint(sequential), _ba2c_fingerprint(threaded))
    _assert_same_metrics(sequential.last_metrics, threaded.last_metrics)
    threaded.close()


@pytest.mark.parametrize("threads", [1, 2])
def test_a_started_job_returns_its_result_or_raises_its_error_when_waited_for(threads):
    trainer = TrainingThreads(threads)
    ran_on = []
    wait = trainer.start(lambda: ran_on.append(threading.current_thread()) or 7)
    assert wait() == 7
    assert (ran_on[0] is threading.main_thread()) == (threads == 1)
    failing = trainer.start(lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        failing()
    trainer.close()

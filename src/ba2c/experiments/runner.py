"""Run an experiment grid: locally on K worker processes or as Ray tasks on a cluster.

Every run of a grid (variant x environment x seed) is keyed by a hash of its complete
configuration (algorithm, environment, steps, seed and every BA2C config field, or the
baseline's settings), so a finished run is never run twice — not even when another
experiment asks for the same configuration. Results live in ``RESULTS/runs/<key>/``:
``curve.csv`` (one row per env step: the columnar result), ``episodes.csv``,
``metrics.csv`` (BA2C's per-update metrics) and ``run.json`` (written last; its presence
marks the run finished). A BA2C run checkpoints into its folder every 50 updates, so a
grid killed mid-way continues each unfinished run from its checkpoint, not from zero.
PPO baselines have no checkpoints and restart an unfinished run.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..agent.config import BA2CConfig
from ..baselines.common import PAPER_PPO_SETTINGS
from .specs import ExperimentSpec

CHECKPOINT_EVERY = 50


@dataclass(frozen=True)
class RunSpec:
    """One run of a grid."""

    label: str
    algorithm: str
    env: str
    seed: int
    steps: int
    overrides: dict[str, Any] = field(default_factory=dict)

    def full_config(self) -> dict[str, Any]:
        """Everything that determines the run's result."""
        if self.algorithm == "ba2c":
            settings = BA2CConfig().replace(**self.overrides, seed=self.seed).to_dict()
        else:
            settings = {**PAPER_PPO_SETTINGS, **self.overrides}
        return {"algorithm": self.algorithm, "env": self.env, "seed": self.seed,
                "steps": self.steps, "settings": settings}

    @property
    def key(self) -> str:
        text = json.dumps(self.full_config(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def expand(spec: ExperimentSpec, seeds: int | None = None, steps: int | None = None
           ) -> list[RunSpec]:
    """Every run of ``spec`` (``seeds``/``steps`` override the spec's)."""
    return [RunSpec(variant.label, variant.algorithm, env, seed, steps or spec.steps,
                    dict(variant.overrides))
            for env in spec.envs for variant in spec.variants
            for seed in range(seeds or spec.seeds)]


def run_folder(results: Path, run: RunSpec) -> Path:
    return results / "runs" / run.key


def is_finished(results: Path, run: RunSpec) -> bool:
    return (run_folder(results, run) / "run.json").exists()


def _write_csv(path: Path, header: Iterable[str], rows: Iterable[Iterable]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
    os.replace(tmp, path)


def execute_run(run: dict[str, Any], folder: str) -> dict[str, Any]:
    """Run one grid entry (in a worker process or a Ray task) and return its results.

    BA2C resumes from ``folder/checkpoint.zip`` if a killed attempt left one.
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    spec = RunSpec(**run)
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if spec.algorithm == "ba2c":
        from ..agent.ba2c import BA2C

        checkpoint = path / "checkpoint.zip"
        if checkpoint.exists():
            model = BA2C.load(checkpoint, log_dir=path, tensorboard=False)
        else:
            config = BA2CConfig().replace(**spec.overrides, seed=spec.seed)
            model = BA2C(spec.env, config=config, log_dir=path, tensorboard=False)
        resumed_at = model.num_timesteps
        model.learn(max(0, spec.steps - model.num_timesteps), checkpoint_path=checkpoint,
                    checkpoint_every=CHECKPOINT_EVERY)
        model.close()
        curve, episodes = model.curve[:spec.steps], [r for _, r, _ in model.episodes]
        extra = {"resumed_at": resumed_at}
    else:
        from ..baselines import run_baseline

        result = run_baseline(spec.algorithm, spec.env, spec.steps, spec.seed, **spec.overrides)
        curve, episodes, extra = result.curve, list(result.episode_returns), result.settings
    return {"run": asdict(spec), "key": spec.key, "curve": np.asarray(curve).tolist(),
            "episodes": [float(r) for r in episodes],
            "seconds": time.perf_counter() - started, "extra": extra}


def store_result(results: Path, payload: dict[str, Any]) -> None:
    """Write a run's result files on the driver; ``run.json`` last (marks it finished)."""
    folder = results / "runs" / payload["key"]
    folder.mkdir(parents=True, exist_ok=True)
    curve = payload["curve"]
    _write_csv(folder / "curve.csv", ["env_step", "curve"],
               zip(range(1, len(curve) + 1), curve, strict=True))
    _write_csv(folder / "episodes.csv", ["return"], ([r] for r in payload["episodes"]))
    meta = {key: payload[key] for key in ("run", "key", "seconds", "extra")}
    meta["config"] = RunSpec(**payload["run"]).full_config()
    tmp = folder / ".run.json.tmp"
    tmp.write_text(json.dumps(meta, indent=1, default=str))
    os.replace(tmp, folder / "run.json")
    (folder / "checkpoint.zip").unlink(missing_ok=True)


def load_curve(results: Path, run: RunSpec) -> np.ndarray:
    """The stored curve of a finished run."""
    data = np.loadtxt(run_folder(results, run) / "curve.csv", delimiter=",", skiprows=1,
                      ndmin=2)
    return data[:, 1]


def run_grid(
    runs: list[RunSpec],
    results: Path,
    workers: int = 1,
    ray_address: str | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, int]:
    """Run every unfinished run; returns counts of ``skipped`` (finished before) and
    ``ran``. Locally with ``workers`` processes (1 = in this process), or with
    ``ray_address`` ('auto', 'local' or 'ray://host:port') as Ray tasks whose results are
    gathered and written here on the driver."""
    from ..baselines.common import unavailable_reason

    results.mkdir(parents=True, exist_ok=True)
    reasons = {run.algorithm: unavailable_reason(run.algorithm) for run in runs}
    for algorithm, reason in reasons.items():
        if reason:
            count = sum(run.algorithm == algorithm for run in runs)
            log(f"skipping {count} {algorithm} runs: {reason}")
    runs = [run for run in runs if not reasons[run.algorithm]]
    todo = [run for run in runs if not is_finished(results, run)]
    skipped = len(runs) - len(todo)
    if skipped:
        log(f"{skipped} of {len(runs)} runs already finished: skipped")
    unique = {run.key: run for run in todo}
    if not unique:
        return {"skipped": skipped, "ran": 0}
    log(f"{len(unique)} runs to do")

    def report(payload: dict[str, Any], index: int) -> None:
        store_result(results, payload)
        run = payload["run"]
        curve = payload["curve"]
        log(f"[{index}/{len(unique)}] {run['label']} | {run['env']} | seed {run['seed']}: "
            f"final curve {curve[-1]:.3f} in {payload['seconds']:.0f} s")

    jobs = [(asdict(run), str(run_folder(results, run))) for run in unique.values()]
    if ray_address is not None:
        _run_on_ray(jobs, ray_address, report)
    elif workers <= 1:
        for index, job in enumerate(jobs, 1):
            report(execute_run(*job), index)
    else:
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(execute_run, *job) for job in jobs]
            for index, future in enumerate(as_completed(futures), 1):
                report(future.result(), index)
    return {"skipped": skipped, "ran": len(unique)}


def _run_on_ray(jobs: list[tuple[dict, str]], address: str,
                report: Callable[[dict[str, Any], int], None]) -> None:
    try:
        import ray
    except ImportError as error:
        raise ImportError("--ray-address needs Ray: pip install 'ray>=2.40'") from error
    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(execute_run)
    pending = [remote.remote(*job) for job in jobs]
    index = 0
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            index += 1
            report(ray.get(done[0]), index)
    finally:
        if started_here:
            ray.shutdown()

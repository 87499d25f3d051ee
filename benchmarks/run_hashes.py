"""Fingerprints of a few short runs: the same code gives the same hashes, bit for bit.

A behaviour-preserving change (a refactoring) must leave every line unchanged: run this
before and after and compare. Each line hashes, for one short run, the learning curve,
the per-update metrics, the episodes and the trained actor's and critic's predictions on
fixed inputs; the command-line runs hash the files ``ba2c train`` and
``ba2c experiment run`` write (``curve.csv``, ``metrics.csv``, ``episodes.csv``).

Run: ``python benchmarks/run_hashes.py [--out hashes.txt]``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from ba2c import BA2C
from ba2c.cli import main as cli

RUNS = {
    "pendulum fg/fg": ("Pendulum-v1", {"n_envs": 16, "seed": 0}, 16 * 210),  # with episodes
    "pendulum torch/ivon": (
        "Pendulum-v1",
        {"actor": "torch", "critic": "ivon", "n_envs": 8, "seed": 1},
        8 * 10,
    ),
    "pendulum options": (
        "Pendulum-v1",
        {
            "n_envs": 8,
            "seed": 2,
            "ignore_std": True,
            "pseudo_target": "paper",
            "bootstrap_on_terminal": True,
            "lr_floor": 0.0,
            "normalize_advantages": False,
        },
        8 * 10,
    ),
    "bipedal fg/torch independent": (
        "BipedalWalker-v3",
        {
            "critic": "torch",
            "n_envs": 4,
            "seed": 3,
            "pre_execution_factor": 1,
            "independent_networks": True,
        },
        4 * 8,
    ),
    "inverted pendulum fg/fg": ("InvertedPendulum-v5", {"n_envs": 8, "seed": 4}, 8 * 10),
}


def digest(*parts: object) -> str:
    hasher = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            hasher.update(np.ascontiguousarray(part, dtype=np.float64).tobytes())
        elif isinstance(part, bytes):
            hasher.update(part)
        else:
            hasher.update(json.dumps(part, sort_keys=True, default=str).encode())
    return hasher.hexdigest()[:16]


def model_hashes(model: BA2C) -> dict[str, str]:
    obs = np.random.default_rng(0).normal(size=(32, model.obs_dim))
    actor = model.actor.predict(obs)
    critic = model.critic.predict(obs)
    return {
        "curve": digest(model.curve),
        "metrics": digest(model.last_metrics),
        "episodes": digest(model.episodes),
        "actor": digest(*actor),
        "critic": digest(*critic),
    }


def file_hashes(folder: Path, names: tuple[str, ...]) -> dict[str, str]:
    return {
        name: digest((folder / name).read_bytes()) for name in names if (folder / name).exists()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="also write the lines to this file")
    args = parser.parse_args()
    lines = []
    for name, (env, options, steps) in RUNS.items():
        model = BA2C(env, **options).learn(steps)
        model.close()
        lines.append(f"{name}: {json.dumps(model_hashes(model), sort_keys=True)}")
    with tempfile.TemporaryDirectory() as tmp:
        cli(
            [
                "train",
                "--n-envs",
                "8",
                "--steps",
                "80",
                "--seed",
                "5",
                "--no-progress",
                "--no-tensorboard",
                "--runs-dir",
                tmp,
                "--name",
                "run",
            ]
        )
        lines.append(
            "cli train: "
            + json.dumps(
                file_hashes(Path(tmp) / "run", ("curve.csv", "metrics.csv", "episodes.csv")),
                sort_keys=True,
            )
        )
        spec = Path(tmp) / "grid.toml"
        spec.write_text(
            'name = "hashes"\nsteps = 64\nseeds = 1\nenvs = ["Pendulum-v1"]\n'
            '[[variants]]\nlabel = "small"\n'
            "overrides = { n_envs = 8, pre_execution_factor = 1 }\n"
        )
        results = Path(tmp) / "results"
        cli(["experiment", "run", str(spec), "--results", str(results), "--progress-every", "0"])
        for folder in sorted((results / "runs").iterdir()):
            lines.append(
                "cli grid: "
                + json.dumps(
                    file_hashes(folder, ("curve.csv", "metrics.csv", "episodes.csv")),
                    sort_keys=True,
                )
            )
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()

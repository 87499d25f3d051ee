"""Speed of the FG-BNN against PyTorch on the same work (issue: FG-BNN at hardware speed).

For the 3-64-64-1 and 17-64-64-6 shapes it prints the ratios

- ``train_batch`` (256 examples, 3 EP passes) / one Adam step of the same-shape float32
  PyTorch MLP (64-64 tanh, MSE) on the same 256-row batch, and
- ``predict`` (256 rows) / that MLP's forward pass on 256 rows under ``no_grad``,

plus the absolute median times. PyTorch runs on one thread. The timings are interleaved
(one FG call, one torch call, one FG predict, one torch forward, repeated), so drift of the
shared machine's speed hits both sides alike; each ratio is the median of the per-round
ratios. Run: ``python benchmarks/fg_speed.py [--rounds N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import torch

from ba2c.fg import FactorGraphNet, default_layers

BATCH = 256
SHAPES = [(3, 1), (17, 6)]
#: Ratios of the issue: required and goal, for train_batch/Adam and predict/forward.
REQUIRED = {"train": 5.0, "predict": 2.0}
GOAL = {"train": 3.0, "predict": 1.5}
#: Forward passes timed per round (one is too short for the clock), likewise predicts.
INNER_PREDICT = 20


def _clock(fn, calls: int = 1) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls


def measure(in_dim: int, out_dim: int, rounds: int, rng: np.random.Generator) -> dict:
    """Interleaved timings of one shape; returns medians (ms) and median per-round ratios."""
    net = FactorGraphNet(in_dim, default_layers(out_dim, 0.05), seed=0)
    X = rng.normal(size=(BATCH, in_dim))
    Y = np.tanh(X[:, :1] + X[:, -1:]) * np.ones((1, out_dim))
    Y_std = np.full_like(Y, 0.1)
    model = torch.nn.Sequential(
        torch.nn.Linear(in_dim, 64),
        torch.nn.Tanh(),
        torch.nn.Linear(64, 64),
        torch.nn.Tanh(),
        torch.nn.Linear(64, out_dim),
    )
    optimizer = torch.optim.Adam(model.parameters(), lr=0.003)
    inputs = torch.from_numpy(X.astype(np.float32))
    targets = torch.from_numpy(Y.astype(np.float32))

    def adam_step() -> None:
        optimizer.zero_grad()
        loss = torch.nn.functional.mse_loss(model(inputs), targets)
        loss.backward()
        optimizer.step()

    def forward() -> None:
        with torch.no_grad():
            model(inputs)

    def train() -> None:
        net.train_batch(X, Y, Y_std)

    def predict() -> None:
        net.predict(X)

    for _ in range(3):  # JIT compilation / cache load, allocator and torch warm-up
        train(), adam_step(), predict(), forward()
    times: dict[str, list[float]] = {"train": [], "adam": [], "predict": [], "forward": []}
    for _ in range(rounds):
        times["train"].append(_clock(train))
        times["adam"].append(_clock(adam_step))
        times["predict"].append(_clock(predict, INNER_PREDICT))
        times["forward"].append(_clock(forward, INNER_PREDICT))
    result = {name: 1e3 * statistics.median(values) for name, values in times.items()}
    result["train_ratio"] = statistics.median(
        a / b for a, b in zip(times["train"], times["adam"], strict=True)
    )
    result["predict_ratio"] = statistics.median(
        a / b for a, b in zip(times["predict"], times["forward"], strict=True)
    )
    return result


def _status(name: str, ratio: float) -> str:
    if ratio <= GOAL[name]:
        return "meets goal"
    return "meets requirement" if ratio <= REQUIRED[name] else "TOO SLOW"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=60)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    print(
        f"{'shape':<12}{'train ms':>10}{'Adam ms':>9}{'train/Adam':>12}"
        f"{'predict ms':>12}{'fwd ms':>8}{'predict/fwd':>13}"
    )
    results = {}
    for in_dim, out_dim in SHAPES:
        r = measure(in_dim, out_dim, args.rounds, rng)
        results[(in_dim, out_dim)] = r
        print(
            f"{f'{in_dim}-64-64-{out_dim}':<12}{r['train']:10.2f}{r['adam']:9.3f}"
            f"{r['train_ratio']:12.1f}{r['predict']:12.3f}{r['forward']:8.3f}"
            f"{r['predict_ratio']:13.2f}"
        )
    for name in ("train", "predict"):
        worst = max(r[f"{name}_ratio"] for r in results.values())
        print(
            f"{name} ratio, worst shape: {worst:.2f} (required <= {REQUIRED[name]}, "
            f"goal <= {GOAL[name]}): {_status(name, worst)}"
        )


if __name__ == "__main__":
    main()

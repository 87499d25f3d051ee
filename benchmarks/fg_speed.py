"""Speed of the FG-BNN against PyTorch on the same work (issue: FG-BNN at hardware speed).

For the 3-64-64-1 and 17-64-64-6 shapes it prints the ratios

- ``train_batch`` (256 examples, 3 EP passes) / one Adam step of the same-shape float32
  PyTorch MLP (64-64 tanh, MSE) on the same 256-row batch, and
- ``predict`` (256 rows) / that MLP's forward pass on 256 rows under ``no_grad``,

plus the absolute median times, and the same ``train_batch`` with ``precision='float32'``
(its ratio to the Adam step and float64's time over float32's), that ratio again with
each timed call right after an untimed one of the same network (its arrays in the caches,
where the interleaved calls above evict them), and for the 3-64-64-1 net without its
LeakyReLU layers.
PyTorch runs on one thread. The timings are interleaved (one FG call, one torch call, one
FG predict, one torch forward, repeated), so drift of the shared machine's speed hits
both sides alike; each ratio is the median of the per-round ratios.

Then the rows for the threads of :mod:`ba2c.approximators.parallel`: two fresh 3-64-64-1
nets trained on one batch, one after the other, on two threads and on two plain Python
threads, with each training's CPU time alone and beside the other (more CPU time beside
the other: contention in the hardware; wall time beyond it: waiting); and a whole default
BA2C update on Pendulum-v1 (256 envs, fg/fg: acting, env step, targets, both trainings,
metrics) in four forms, float64 or float32, one thread or two, each round one update of
each, reported against the sequential float64 update.

Run: ``python benchmarks/fg_speed.py [--rounds N] [--updates N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import threading
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import torch

from ba2c import BA2C
from ba2c.approximators.parallel import TrainingThreads, physical_cores
from ba2c.fg import FactorGraphNet, Linear, Regression, default_layers

BATCH = 256
SHAPES = [(3, 1), (17, 6)]
#: Ratios of the issue: required and goal, for train_batch/Adam and predict/forward.
REQUIRED = {"train": 5.0, "predict": 2.0}
GOAL = {"train": 3.0, "predict": 1.5}
#: Required float64/float32 ratio of ``train_batch`` (issue 28).
FLOAT32_REQUIRED = 1.5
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
    net32 = FactorGraphNet(in_dim, default_layers(out_dim, 0.05), seed=0, precision="float32")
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

    def train32() -> None:
        net32.train_batch(X, Y, Y_std)

    def predict() -> None:
        net.predict(X)

    for _ in range(3):  # JIT compilation / cache load, allocator and torch warm-up
        train(), train32(), adam_step(), predict(), forward()
    times: dict[str, list[float]] = {
        "train": [],
        "train32": [],
        "adam": [],
        "predict": [],
        "forward": [],
    }
    for _ in range(rounds):
        times["train"].append(_clock(train))
        times["adam"].append(_clock(adam_step))
        times["train32"].append(_clock(train32))
        times["predict"].append(_clock(predict, INNER_PREDICT))
        times["forward"].append(_clock(forward, INNER_PREDICT))
    result = {name: 1e3 * statistics.median(values) for name, values in times.items()}
    result["train_ratio"] = statistics.median(
        a / b for a, b in zip(times["train"], times["adam"], strict=True)
    )
    result["predict_ratio"] = statistics.median(
        a / b for a, b in zip(times["predict"], times["forward"], strict=True)
    )
    result["train32_ratio"] = statistics.median(
        a / b for a, b in zip(times["train32"], times["adam"], strict=True)
    )
    result["float32_speedup"] = statistics.median(
        a / b for a, b in zip(times["train"], times["train32"], strict=True)
    )
    return result


def measure_linear_only(rounds: int, rng: np.random.Generator) -> tuple[float, float, float]:
    """``train_batch`` of a 3-64-64-1 net without its LeakyReLU layers (three Linear
    layers and the regression) in float64 and float32, interleaved: median ms of each and
    the median per-round float64/float32 ratio; against the full net's ratio it shows what
    the LeakyReLU layers' float32 messages add or take away."""
    layers = [Linear(64), Linear(64), Linear(1), Regression(0.05)]
    nets = [FactorGraphNet(3, layers, seed=0, precision=p) for p in ("float64", "float32")]
    X = rng.normal(size=(BATCH, 3))
    Y = np.tanh(X[:, :1])
    Y_std = np.full_like(Y, 0.1)
    for net in nets:
        net.train_batch(X, Y, Y_std)
    times: list[list[float]] = [[], []]
    for _ in range(rounds):
        for net, values in zip(nets, times, strict=True):
            values.append(_clock(lambda net=net: net.train_batch(X, Y, Y_std)))
    ratio = statistics.median(a / b for a, b in zip(*times, strict=True))
    return 1e3 * statistics.median(times[0]), 1e3 * statistics.median(times[1]), ratio


def measure_two_trainings(rounds: int, rng: np.random.Generator) -> dict[str, float]:
    """Two fresh 3-64-64-1 nets' ``train_batch`` on one 256-row batch: one after the
    other, on the two threads of :class:`TrainingThreads` and on two plain
    ``threading.Thread`` s, interleaved. Returns median ms of each form (``one``,
    ``pool``, ``plain``), the median per-round ratios of ``one`` to the threaded forms,
    and each training's own CPU time (``time.thread_time``, median ms) alone and beside
    the other on the pool: a training that takes more CPU time beside the other meets
    contention in the hardware (caches, memory, clock), a threaded form whose wall time
    exceeds its trainings' CPU time waits (for the GIL or a thread)."""
    nets = [FactorGraphNet(3, default_layers(1, 0.05), seed=seed) for seed in (0, 1)]
    X = rng.normal(size=(BATCH, 3))
    Y = np.tanh(X[:, :1])
    cpu: list[float] = [0.0, 0.0]

    def job(k: int) -> None:
        start = time.thread_time()
        nets[k].train_batch(X, Y)
        cpu[k] = time.thread_time() - start

    jobs = [lambda k=k: job(k) for k in (0, 1)]
    sequential, threaded = TrainingThreads(1), TrainingThreads(2)

    def plain() -> None:
        started = [threading.Thread(target=fn) for fn in jobs]
        for thread in started:
            thread.start()
        for thread in started:
            thread.join()

    for _ in range(3):
        sequential.run(jobs), threaded.run(jobs), plain()
    times: dict[str, list[float]] = {"one": [], "pool": [], "plain": []}
    cpu_alone: list[float] = []
    cpu_beside: list[float] = []
    for _ in range(rounds):
        times["one"].append(_clock(lambda: sequential.run(jobs)))
        cpu_alone += cpu
        times["pool"].append(_clock(lambda: threaded.run(jobs)))
        cpu_beside += cpu
        times["plain"].append(_clock(plain))
    threaded.close()
    result = {name: 1e3 * statistics.median(values) for name, values in times.items()}
    for name in ("pool", "plain"):
        result[f"{name}_ratio"] = statistics.median(
            a / b for a, b in zip(times["one"], times[name], strict=True)
        )
    result["cpu_alone"] = 1e3 * statistics.median(cpu_alone)
    result["cpu_beside"] = 1e3 * statistics.median(cpu_beside)
    return result


#: The BA2C update forms: (precision, threads).
UPDATE_FORMS = [("float64", 1), ("float64", 2), ("float32", 1), ("float32", 2)]


def measure_updates(updates: int) -> dict[tuple[str, int], tuple[float, float]]:
    """Median ms of one default BA2C Pendulum update in each of :data:`UPDATE_FORMS`
    (models of the same seed, updated in turn), and the median per-round ratio of the
    sequential float64 update's time to it."""
    models = {
        form: BA2C("Pendulum-v1", seed=0, precision=form[0], threads=form[1])
        for form in UPDATE_FORMS
    }
    steps = models[UPDATE_FORMS[0]].config.n_envs
    for model in models.values():  # compile / load, first environments
        model.learn(3 * steps)
    times: dict[tuple[str, int], list[float]] = {form: [] for form in UPDATE_FORMS}
    for _ in range(updates):
        for form, model in models.items():
            times[form].append(_clock(lambda model=model: model.learn(steps)))
    for model in models.values():
        model.close()
    base = times[UPDATE_FORMS[0]]
    return {
        form: (
            1e3 * statistics.median(values),
            statistics.median(a / b for a, b in zip(base, values, strict=True)),
        )
        for form, values in times.items()
    }


def _status(name: str, ratio: float) -> str:
    if ratio <= GOAL[name]:
        return "meets goal"
    return "meets requirement" if ratio <= REQUIRED[name] else "TOO SLOW"


def measure_float32_warm(
    in_dim: int, out_dim: int, rounds: int, rng: np.random.Generator
) -> tuple[float, float, float]:
    """float64 and float32 ``train_batch`` of one shape, each timed right after an untimed
    call of the same network on the same batch, so that the timed call finds the network's
    own arrays in the caches as far as they fit (in :func:`measure` every call follows
    other work, which evicts them: both rows are printed). Rounds alternate the two
    precisions (drift hits both); returns the median ms of each and the median per-round
    float64/float32 ratio."""
    nets = [
        FactorGraphNet(in_dim, default_layers(out_dim, 0.05), seed=0, precision=p)
        for p in ("float64", "float32")
    ]
    X = rng.normal(size=(BATCH, in_dim))
    Y = np.tanh(X[:, :1] + X[:, -1:]) * np.ones((1, out_dim))
    Y_std = np.full_like(Y, 0.1)
    times: list[list[float]] = [[], []]
    for _ in range(rounds):
        for net, values in zip(nets, times, strict=True):
            net.train_batch(X, Y, Y_std)
            values.append(_clock(lambda net=net: net.train_batch(X, Y, Y_std)))
    ratio = statistics.median(a / b for a, b in zip(*times, strict=True))
    return 1e3 * statistics.median(times[0]), 1e3 * statistics.median(times[1]), ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=60)
    parser.add_argument("--updates", type=int, default=30, help="BA2C updates of each form")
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
    print()
    print(f"{'float32 train_batch':<20}{'ms':>8}{'/Adam':>8}{'float64/float32':>17}")
    for (in_dim, out_dim), r in results.items():
        print(
            f"{f'{in_dim}-64-64-{out_dim}':<20}{r['train32']:8.2f}{r['train32_ratio']:8.1f}"
            f"{r['float32_speedup']:17.2f}"
        )
    worst = min(r["float32_speedup"] for r in results.values())
    print(
        f"float32 speed-up, worst shape: {worst:.2f} (required >= {FLOAT32_REQUIRED}): "
        + ("meets requirement" if worst >= FLOAT32_REQUIRED else "NOT MET")
    )
    for in_dim, out_dim in SHAPES:
        ms64, ms32, ratio = measure_float32_warm(in_dim, out_dim, args.rounds, rng)
        print(
            f"{in_dim}-64-64-{out_dim} right after a call of the same net: {ms64:.2f} ms "
            f"float64, {ms32:.2f} ms float32: {ratio:.2f}x"
        )
    ms64, ms32, ratio = measure_linear_only(args.rounds, rng)
    print(
        f"3-64-64-1 without its LeakyReLU layers: {ms64:.2f} ms float64, {ms32:.2f} ms "
        f"float32: {ratio:.2f}x"
    )
    print()
    print(f"physical cores available: {physical_cores()}")
    two = measure_two_trainings(args.rounds, rng)
    print(
        f"two 3-64-64-1 train_batch: {two['one']:.2f} ms one after the other, "
        f"{two['pool']:.2f} ms on two threads: {two['pool_ratio']:.2f}x "
        f"(two plain threads {two['plain']:.2f} ms: {two['plain_ratio']:.2f}x)"
    )
    print(
        f"CPU time of one train_batch: {two['cpu_alone']:.2f} ms alone, "
        f"{two['cpu_beside']:.2f} ms beside the other"
    )
    print(f"{'BA2C Pendulum update':<24}{'ms':>8}{'speed-up':>10}")
    for (precision, threads), (ms, speedup) in measure_updates(args.updates).items():
        print(f"{f'{precision}, {threads} thread(s)':<24}{ms:8.1f}{speedup:10.2f}")


if __name__ == "__main__":
    main()

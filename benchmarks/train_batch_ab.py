"""A/B of ``FactorGraphNet.train_batch`` between two source trees, on the same machine.

For a change of the FG kernels that must leave their speed alone (a refactoring): each
tree's ``src`` is timed in its own process, the two in turn (A B, B A, A B, ...), so that
a drift of the machine's speed during the call moves both alike, and the ratio A/B is
taken pair by pair. Each process times ``--calls`` calls of ``train_batch`` (256 rows,
after 3 warm-up calls) of fresh 3-64-64-1 and 17-64-64-6 networks in float64 and float32,
interleaved over the four, and reports each one's median.

Run: ``python benchmarks/train_batch_ab.py --a NEW/src --b OLD/src [--pairs 12]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

#: (inputs, outputs, precision) of the networks timed.
SHAPES = ((3, 1, "float64"), (17, 6, "float64"), (3, 1, "float32"), (17, 6, "float32"))


def name_of(in_dim: int, out_dim: int, precision: str) -> str:
    return f"{in_dim}-64-64-{out_dim} {precision}"


def time_here(calls: int) -> dict[str, float]:
    """Median milliseconds of ``train_batch`` per network, in this process's ba2c."""
    import numpy as np

    from ba2c.fg import FactorGraphNet, default_layers

    batches = {}
    for in_dim, out_dim, precision in SHAPES:
        rng = np.random.default_rng(0)
        net = FactorGraphNet(in_dim, default_layers(out_dim, 0.05), seed=0, precision=precision)
        x = rng.normal(size=(256, in_dim))
        y = np.tanh(x[:, :1] + x[:, -1:]) * np.ones((1, out_dim))
        batch = (x, y, np.full_like(y, 0.1))
        for _ in range(3):
            net.train_batch(*batch)
        batches[name_of(in_dim, out_dim, precision)] = (net, batch)
    times: dict[str, list[float]] = {name: [] for name in batches}
    for _ in range(calls):
        for name, (net, batch) in batches.items():
            started = time.perf_counter()
            net.train_batch(*batch)
            times[name].append(time.perf_counter() - started)
    return {name: 1e3 * statistics.median(values) for name, values in times.items()}


def time_tree(src: str, calls: int) -> dict[str, float]:
    """:func:`time_here` in a fresh process that imports ba2c from ``src``."""
    env = {**os.environ, "PYTHONPATH": src, "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, __file__, "--worker", "--calls", str(calls)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--a", help="the src folder of tree A (the new one)")
    parser.add_argument("--b", help="the src folder of tree B (the baseline)")
    parser.add_argument("--pairs", type=int, default=12)
    parser.add_argument("--calls", type=int, default=30)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(time_here(args.calls)))
        return 0
    if not args.a or not args.b or args.pairs < 1 or args.calls < 1:
        parser.error("give --a and --b (two src folders), --pairs >= 1 and --calls >= 1")
    runs: dict[str, list[dict[str, float]]] = {"A": [], "B": []}
    trees = {"A": args.a, "B": args.b}
    for pair in range(args.pairs):
        for side in ("A", "B") if pair % 2 == 0 else ("B", "A"):
            runs[side].append(time_tree(trees[side], args.calls))
    print(f"A = {args.a}\nB = {args.b}\n{args.pairs} pairs, {args.calls} calls each")
    print("| network | A median ms | B median ms | A/B per pair: median (min, max) |")
    print("|---|---|---|---|")
    for name in runs["A"][0]:
        ratios = [a[name] / b[name] for a, b in zip(runs["A"], runs["B"], strict=True)]
        a_ms = statistics.median(run[name] for run in runs["A"])
        b_ms = statistics.median(run[name] for run in runs["B"])
        print(
            f"| {name} | {a_ms:.3f} | {b_ms:.3f} | {statistics.median(ratios):.3f} "
            f"({min(ratios):.3f}, {max(ratios):.3f}) |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

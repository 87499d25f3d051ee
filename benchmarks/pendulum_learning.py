"""Sample efficiency of the default BA2C on Pendulum over several seeds.

Full default runs (256 envs x 1000 updates, fg/fg); prints for each seed and the median:
env steps until the learning curve first reaches -4 and -3, and the curve at 50k, 100k and
256k steps. The paper reports the median reaching -3 after about 80k steps (SB3 PPO about
160k). Run: ``python benchmarks/pendulum_learning.py --seeds 5``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from ba2c import BA2C
from ba2c.agent.curve import steps_to_reach, value_at

LEVELS = (-4.0, -3.0)
CHECKPOINTS = (50_000, 100_000, 256_000)


def fmt(value: float | None, digits: int = 0) -> str:
    if value is None:
        return "never" if digits == 0 else "n/a"
    return f"{value:,.{digits}f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=256_000)
    args = parser.parse_args()
    header = (
        f"{'seed':>6}{'to -4':>10}{'to -3':>10}"
        + "".join(f"{'@' + str(c // 1000) + 'k':>10}" for c in CHECKPOINTS)
        + f"{'time s':>9}"
    )
    print(header)
    rows = []
    for seed in range(args.seeds):
        started = time.perf_counter()
        model = BA2C("Pendulum-v1", seed=seed).learn(args.steps)
        curve = model.curve
        model.close()
        row = [steps_to_reach(curve, level) for level in LEVELS] + [
            value_at(curve, c) for c in CHECKPOINTS
        ]
        rows.append(row)
        print(
            f"{seed:>6}{fmt(row[0]):>10}{fmt(row[1]):>10}"
            + "".join(f"{fmt(v, 3):>10}" for v in row[2:])
            + f"{time.perf_counter() - started:9.1f}",
            flush=True,
        )

    def median(column: int) -> float | None:
        values = [r[column] for r in rows]
        if column < len(LEVELS):  # a seed that never reaches the level counts as infinite
            ranked = sorted(v if v is not None else np.inf for v in values)
            value = float(np.median(ranked))
            return None if not np.isfinite(value) else value
        finite = [v for v in values if v is not None]
        return float(np.median(finite)) if finite else None

    print(
        f"{'median':>6}{fmt(median(0)):>10}{fmt(median(1)):>10}"
        + "".join(f"{fmt(median(i), 3):>10}" for i in range(2, 2 + len(CHECKPOINTS)))
    )
    to_3 = median(1)
    ok = to_3 is not None and to_3 <= 120_000
    print(
        f"median steps to -3: {fmt(to_3)} (required <= 120,000; paper ~80k): "
        + ("meets requirement" if ok else "NOT MET")
    )


if __name__ == "__main__":
    main()

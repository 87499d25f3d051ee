"""Soak test: the full default BA2C (fg/fg, 256 envs, 256k steps) on all 8 environments of
the paper, one seed each.

Prints per environment the wall time, the final learning-curve value, the count of
non-finite events (must be 0: FG-BNN batches skipped for numerical health plus environment
faults) and of the LeakyReLU fallbacks and precision floors the FG-BNNs took. The runs use
``on_numerical_error='skip'`` and ``on_env_error='reset'`` so that such events are counted
instead of ending the run. Run: ``python benchmarks/soak.py [--steps N] [--envs ID ...]``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from ba2c import BA2C
from ba2c.agent.curve import BASE_CASES


def soak(env_id: str, steps: int, seed: int) -> dict[str, float]:
    totals = {"fallbacks": 0.0, "floors": 0.0}

    def count(model: BA2C, info: dict) -> None:
        metrics = model.last_metrics
        for role in ("actor", "critic"):
            totals["fallbacks"] += metrics.get(f"{role}/fallbacks", 0.0)
            totals["floors"] += metrics.get(f"{role}/precision_floors", 0.0)

    started = time.perf_counter()
    model = BA2C(env_id, seed=seed, on_numerical_error="skip", on_env_error="reset")
    model.learn(steps, callback=count)
    elapsed = time.perf_counter() - started
    skipped = model.actor.skipped_batches + model.critic.skipped_batches
    faults = model.envs.fault_count
    model.close()
    return {
        "time": elapsed,
        "final": model.curve_value,
        "nonfinite": skipped + faults,
        "fallbacks": totals["fallbacks"],
        "floors": totals["floors"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=256_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", nargs="+", default=list(BASE_CASES))
    args = parser.parse_args()
    print(
        f"{'environment':<28}{'wall s':>9}{'final curve':>13}{'non-finite':>12}"
        f"{'fallbacks':>13}{'floors':>13}",
        flush=True,
    )
    total_nonfinite = 0
    for env_id in args.envs:
        row = soak(env_id, args.steps, args.seed)
        total_nonfinite += row["nonfinite"]
        print(
            f"{env_id:<28}{row['time']:9.1f}{row['final']:13.3f}{row['nonfinite']:12.0f}"
            f"{row['fallbacks']:13,.0f}{row['floors']:13,.0f}",
            flush=True,
        )
    print(
        f"non-finite events in total: {total_nonfinite:.0f} (must be 0): "
        + ("OK" if total_nonfinite == 0 else "FAILED")
    )


if __name__ == "__main__":
    main()

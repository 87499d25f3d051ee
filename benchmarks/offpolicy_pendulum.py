"""Sample efficiency of BOAC against Stable-Baselines3's SAC (and BA2C) on Pendulum-v1.

For every seed and algorithm: env steps until the paper's learning curve first reaches -2
and -1, the curve at 10k, 20k and 50k steps, and the wall time; then the medians (a seed
that never reaches a level counts as infinitely late), how many seeds reach each level and
the range of the curve over seeds at each step. BOAC and SAC run ``--steps``
(default 50k) steps with their defaults; BA2C, the on-policy reference of the requirement
(the median BOAC reaches -2 before BA2C does), runs its paper length of 256k steps unless
``--no-ba2c``. Run: ``python benchmarks/offpolicy_pendulum.py --seeds 5``.

``--boac "gamma=0.97 critic_window=128"`` (repeatable) runs BOAC with those config
overrides instead of its defaults, one row label per variant (a study of BOAC's settings
over seeds); ``--no-sac`` skips SAC.
"""

from __future__ import annotations

import argparse
import ast
import functools
import os
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from ba2c import BA2C, BOAC
from ba2c.agent.curve import steps_to_reach, value_at
from ba2c.baselines import run_baseline

ENV = "Pendulum-v1"
LEVELS = (-2.0, -1.0)
CHECKPOINTS = (10_000, 20_000, 50_000)


def _boac(seed: int, steps: int, **overrides: Any) -> np.ndarray:
    model = BOAC(ENV, seed=seed, **overrides).learn(steps)
    model.close()
    return model.curve


def _sac(seed: int, steps: int) -> np.ndarray:
    return run_baseline("sb3_sac", ENV, steps, seed).curve


def _ba2c(seed: int, steps: int) -> np.ndarray:
    model = BA2C(ENV, seed=seed).learn(max(steps, 256_000))
    model.close()
    return model.curve


def overrides_of(text: str) -> dict[str, Any]:
    """``"gamma=0.97 critic_window=128"`` as config overrides (values as Python literals)."""
    overrides = {}
    for item in text.split():
        name, _, value = item.partition("=")
        if not value:
            raise SystemExit(f"--boac {text!r}: expected name=value items, got {item!r}")
        try:
            overrides[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            overrides[name] = value
    return overrides


def fmt(value: float | None, digits: int = 0) -> str:
    if value is None:
        return "never" if digits == 0 else "n/a"
    return f"{value:,.{digits}f}"


def median(values: list[float | None], level: bool) -> float | None:
    """Median over seeds; for steps-to-level, a seed that never reached it is infinite."""
    if level:
        value = float(np.median([v if v is not None else np.inf for v in values]))
        return value if np.isfinite(value) else None
    finite = [v for v in values if v is not None]
    return float(np.median(finite)) if finite else None


def spread(values: tuple[float | None, ...]) -> str:
    """``best..worst`` of a curve value over seeds, as the note's tables give it."""
    finite = [v for v in values if v is not None]
    return f"{max(finite):.2f}..{min(finite):.2f}" if finite else "n/a"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--no-ba2c", action="store_true", help="skip the BA2C reference runs")
    parser.add_argument("--no-sac", action="store_true", help="skip the SB3 SAC runs")
    parser.add_argument(
        "--boac",
        action="append",
        metavar="OVERRIDES",
        help='BOAC config overrides, e.g. "gamma=0.97 critic_window=128" (repeatable)',
    )
    args = parser.parse_args()
    checkpoints = [c for c in CHECKPOINTS if c < args.steps] + [args.steps]
    algorithms: dict[str, Callable[[int, int], np.ndarray]] = {}
    for number, text in enumerate(args.boac or [""]):
        name = "BOAC" if not text else f"BOAC {number + 1}"
        if text:
            print(f"{name}: {overrides_of(text)}")
        algorithms[name] = functools.partial(_boac, **overrides_of(text))
    if not args.no_sac:
        algorithms["SB3 SAC"] = _sac
    if not args.no_ba2c:
        algorithms["BA2C"] = _ba2c
    header = (
        f"{'algorithm':<10}{'seed':>6}"
        + "".join(f"{'to ' + str(level):>10}" for level in LEVELS)
        + "".join(f"{'@' + f'{c / 1000:g}' + 'k':>10}" for c in checkpoints)
        + f"{'time s':>9}"
    )
    print(header)
    rows: dict[str, list[list[float | None]]] = {name: [] for name in algorithms}
    for seed in range(args.seeds):  # interleaved: the machine's drift hits all alike
        for name, run in algorithms.items():
            started = time.perf_counter()
            curve = run(seed, args.steps)
            elapsed = time.perf_counter() - started
            row = [steps_to_reach(curve, level) for level in LEVELS]
            row += [value_at(curve, c) for c in checkpoints] + [elapsed]
            rows[name].append(row)
            print(
                f"{name:<10}{seed:>6}"
                + "".join(f"{fmt(v):>10}" for v in row[: len(LEVELS)])
                + "".join(f"{fmt(v, 3):>10}" for v in row[len(LEVELS) : -1])
                + f"{elapsed:9.1f}",
                flush=True,
            )
    medians = {}
    for name, table in rows.items():
        columns = list(zip(*table, strict=True))
        medians[name] = [median(list(c), i < len(LEVELS)) for i, c in enumerate(columns)]
        values = medians[name]
        print(
            f"{name:<10}{'median':>6}"
            + "".join(f"{fmt(v):>10}" for v in values[: len(LEVELS)])
            + "".join(f"{fmt(v, 3):>10}" for v in values[len(LEVELS) : -1])
            + f"{values[-1]:9.1f}"
        )
    print(f"over the {args.seeds} seeds: how many reach each level, the range at each step")
    for name, table in rows.items():
        columns = list(zip(*table, strict=True))
        print(
            f"{name:<10}"
            + "".join(
                f"  to {level}: {sum(v is not None for v in columns[i])}"
                for i, level in enumerate(LEVELS)
            )
            + "".join(
                f"  @{c / 1000:g}k {spread(columns[len(LEVELS) + i])}"
                for i, c in enumerate(checkpoints)
            )
        )
    if "BOAC" not in medians or "SB3 SAC" not in medians:
        return  # a study of BOAC variants: no verdicts
    boac_to_2 = medians["BOAC"][0]
    if "BA2C" in medians:
        ba2c_to_2 = medians["BA2C"][0]
        ok = boac_to_2 is not None and (ba2c_to_2 is None or boac_to_2 < ba2c_to_2)
        print(
            f"required: BOAC's median reaches -2 before BA2C's ({fmt(boac_to_2)} vs "
            f"{fmt(ba2c_to_2)}): " + ("met" if ok else "NOT MET")
        )
    column = {c: len(LEVELS) + i for i, c in enumerate(checkpoints)}

    def at(name: str, step: int) -> float | None:
        return medians[name][column[step]] if step in column else None

    at_20k, sac_10k, boac_10k = at("BOAC", 20_000), at("SB3 SAC", 10_000), at("BOAC", 10_000)
    goal_20k = at_20k is not None and at_20k >= -1.0
    goal_10k = None not in (boac_10k, sac_10k) and boac_10k > sac_10k
    print(
        f"goal: curve >= -1.0 at 20k ({fmt(at_20k, 3)}): {'met' if goal_20k else 'not met'}; "
        f"ahead of SB3 SAC at 10k ({fmt(boac_10k, 3)} vs {fmt(sac_10k, 3)}): "
        + ("met" if goal_10k else "not met")
    )


if __name__ == "__main__":
    main()

"""The measures the claim checks share: final values, drops, settling, humps, the levels a
median curve reaches, the untrained level and the improvement on it, and the comparisons
"A ends above B", "A is less stable than B", "A works best" built from them."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ...agent.curve import base_case
from ...run_folder import DATA_METRICS, INITIAL_STEPS, RunData, initial_reward
from ..stats import median_curve
from .base import (
    CONSISTENT,
    FG_FG,
    INCONCLUSIVE,
    NOT_CONSISTENT,
    PENDULUM,
    ClaimContext,
    ClaimRow,
    LabelResult,
    Role,
)

# INITIAL_STEPS (from ba2c.run_folder): the untrained policy's level is the mean reward over
# a run's first 2,000 env steps (10 episodes of Pendulum), kept in each run's record; the
# curve's base case is a fixed number instead.
CRITIC_MSE = DATA_METRICS[0]
#: "Barely improves": less than this fraction of BA2C's improvement over the same steps.
BARELY = 0.25


def critic_mse(records: Sequence[RunData]) -> float | None:
    """Mean over seeds of each run's mean over updates of the critic's MSE to its TD
    targets (BA2C runs; None when no run has it)."""
    values = [
        mean for mean in (record.metric_mean(CRITIC_MSE) for record in records) if mean is not None
    ]
    return float(np.mean(values)) if values else None


def steps_k(steps: int | None, length: int) -> str:
    """Env steps as ``"57k"``, or ``"never within 256k"``."""
    return f"never within {length / 1000:.0f}k" if steps is None else f"{steps / 1000:.0f}k"


def within(steps: int | None, length: int, low: float, high: float) -> str:
    """Verdict of "the median reaches the level after ``low``..``high`` env steps"; a level
    never reached contradicts it only if the run lasted past ``high``."""
    if steps is None:
        return NOT_CONSISTENT if length >= high else INCONCLUSIVE
    return CONSISTENT if low <= steps <= high else NOT_CONSISTENT


def faster(a: int | None, b: int | None) -> str:
    """Verdict of "A reaches the level before B" (steps, None: never within the run)."""
    if a is None:
        return INCONCLUSIVE if b is None else NOT_CONSISTENT
    return CONSISTENT if b is None or a < b else NOT_CONSISTENT


def first_to(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    level: float,
    a: tuple[Role, str],
    b: tuple[Role, str],
) -> ClaimRow:
    """ "A reaches ``level`` before B" (each a role and its short name): the env steps until
    each median curve first reaches it, judged by :func:`faster`."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    (x, xl), (y, yl) = ctx.reached(a[0], level), ctx.reached(b[0], level)
    return ctx.row(claim, paper, f"{a[1]} {steps_k(x, xl)}, {b[1]} {steps_k(y, yl)}", faster(x, y))


def initial_levels(entry: LabelResult, env: str = PENDULUM) -> np.ndarray:
    """The mean reward of each run's first :data:`INITIAL_STEPS` env steps: from the runs'
    records, or (curves made in memory, one value per step) recovered from the curves."""
    if entry.records.get(env):
        return np.array(
            [
                np.nan if record.initial_reward is None else record.initial_reward
                for record in entry.records[env]
            ]
        )
    if not np.array_equal(entry.steps_of(env), np.arange(1, entry.curves[env].shape[1] + 1)):
        raise ValueError(
            f"{entry.label} on {env}: curves kept every few steps without the "
            "runs' records; the initial level needs them"
        )
    return np.array([initial_reward(curve, base_case(env)) for curve in entry.curves[env]])


def improvement(entry: LabelResult, env: str = PENDULUM) -> float:
    """Median final curve value minus the median mean reward of the first
    :data:`INITIAL_STEPS` env steps (the untrained policy's level)."""
    return float(np.median(entry.curves[env][:, -1]) - np.median(initial_levels(entry, env)))


def barely(ctx: ClaimContext, claim: str, paper: str, role: Role) -> ClaimRow:
    """ "``role`` barely improves": its :func:`improvement` below :data:`BARELY` of the FG
    pair's; inconclusive when the FG pair did not improve either."""
    missing = ctx.missing(role, FG_FG)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    rise = improvement(ctx.entry(role), ctx.env)
    ba2c_rise = improvement(ctx.entry(FG_FG), ctx.env)
    measured = (
        f"{rise:+.2f} reward per step vs its first {INITIAL_STEPS:,} steps (BA2C {ba2c_rise:+.2f})"
    )
    verdict = (
        INCONCLUSIVE
        if ba2c_rise <= 0
        else CONSISTENT
        if rise < BARELY * ba2c_rise
        else NOT_CONSISTENT
    )
    return ctx.row(claim, paper, measured, verdict)


#: The "final" value of a run: its curve's mean over the last tenth of the run (a single
#: last point of a 5-seed grid moves too much to rank close hyperparameters).
FINAL_FRACTION = 0.1
#: "Works best" / "near the best": within this many reward per step of the best variant's
#: final value (the seed-to-seed spread of the final values of 5 Pendulum runs is ~0.1-0.3).
NEAR_BEST = 0.1
#: "Competitive" / "the same performance": final values at most this far below (reward per
#: step, about the seed spread of Pendulum's final values).
COMPETITIVE = 0.25


def finals(curves: np.ndarray) -> np.ndarray:
    """Each seed's final value: its mean over the last :data:`FINAL_FRACTION` of the run."""
    tail = max(1, round(curves.shape[1] * FINAL_FRACTION))
    return curves[:, -tail:].mean(axis=1)


def final(curves: np.ndarray) -> float:
    """Median over seeds of :func:`finals`."""
    return float(np.median(finals(curves)))


def largest_drop(curves: np.ndarray) -> float:
    """Instability: the largest fall of the median curve below its running maximum."""
    median = median_curve(curves)
    return float(np.max(np.maximum.accumulate(median) - median))


def mean_from(curves: np.ndarray, steps: np.ndarray, start: int) -> float | None:
    """Mean of the median curve over the env steps >= ``start`` (None: the run is shorter)."""
    keep = steps >= start
    return float(median_curve(curves)[keep].mean()) if keep.any() else None


def settle_step(curves: np.ndarray, steps: np.ndarray) -> int | None:
    """Env steps until the median curve first covers 90% of its rise from its first value
    to its final value (None: it did not rise)."""
    median = median_curve(curves)
    first, last = float(median[0]), final(curves)
    if last <= first:
        return None
    return int(steps[np.flatnonzero(median >= first + 0.9 * (last - first))[0]])


def present(ctx: ClaimContext, roles: Sequence[Role]) -> list[Role]:
    return [role for role in roles if ctx.curves(role) is not None]


def best_of(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    best: Role,
    others: Sequence[Role],
    near: float | Callable[[float], float] = NEAR_BEST,
) -> list[ClaimRow]:
    """ "``best`` works best": its final value within ``near`` (default :data:`NEAR_BEST`;
    a function: of the best final value) of the best of ``best`` and those of ``others``
    that ran (at least one must)."""
    missing = ctx.missing(best)
    ran = present(ctx, others)
    if missing or not ran:
        return [
            ctx.row(claim, paper, missing or f"no other variant run on {ctx.env}", INCONCLUSIVE)
        ]
    values = {role.name: final(ctx.curves(role)) for role in (best, *ran)}
    top = max(values, key=values.get)
    measured = f"{best.name} {values[best.name]:.2f}, best {top} {values[top]:.2f}"
    tolerance = near(values[top]) if callable(near) else near
    ok = values[best.name] >= values[top] - tolerance
    return [ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT)]


def above(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    a: Role,
    b: Role,
    margin: float = 0.0,
    digits: int = 2,
) -> ClaimRow:
    """ "A ends above B": A's final value above B's minus ``margin`` (shown to ``digits``
    decimals)."""
    missing = ctx.missing(a, b)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    fa, fb = final(ctx.curves(a)), final(ctx.curves(b))
    ok = fa > fb - margin
    measured = f"{ctx.name(a)} {fa:.{digits}f}, {ctx.name(b)} {fb:.{digits}f}"
    return ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT)


def less_stable(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    a: tuple[Role, str],
    b: tuple[Role, str],
    digits: int = 2,
) -> ClaimRow:
    """ "A less stable than B" (each a role and its short name): A's :func:`largest_drop` of
    the median curve larger than B's (shown to ``digits`` decimals)."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    da, db = largest_drop(ctx.curves(a[0])), largest_drop(ctx.curves(b[0]))
    measured = f"largest drop of the median: {a[1]} {da:.{digits}f}, {b[1]} {db:.{digits}f}"
    return ctx.row(claim, paper, measured, CONSISTENT if da > db else NOT_CONSISTENT)


#: A hump: within the first half of the run the median curve rises to a peak and then falls
#: back by at least this fraction of that rise (first value to peak).
HUMP_FALL = 0.25


def has_hump(curves: np.ndarray, steps: np.ndarray) -> tuple[bool, str]:
    """Whether the median curve shows an early hump (:data:`HUMP_FALL`), and its numbers.

    App. F(g) describes a rise and fall "at relatively early training"; what the curve
    does afterwards is not part of it (on HalfCheetah learning goes on and the curve can
    end above the hump's top). So the peak and the fall are both looked for in the first
    half of the run, and the final value is shown but not judged. ``steps`` gives the
    env step of each column of ``curves``."""
    median = median_curve(curves)
    half = max(median.size // 2, 1)
    peak_at = int(np.argmax(median[:half]))
    trough_at = peak_at + int(np.argmin(median[peak_at:half]))
    first, peak, trough = (float(median[i]) for i in (0, peak_at, trough_at))
    rise, fall = peak - first, peak - trough
    hump = rise > 0 and fall >= HUMP_FALL * rise
    fell = f" ({fall / rise:.0%} of the rise)" if rise > 0 else ""
    return hump, (
        f"first {first:.2f}, peak {peak:.2f} at {steps_k(int(steps[peak_at]), 0)}, down to "
        f"{trough:.2f} at {steps_k(int(steps[trough_at]), 0)}{fell}, final {final(curves):.2f}"
    )

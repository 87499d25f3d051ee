"""The measures the claim checks share, and the comparisons built from them.

- **Final value** of a run: its curve's mean over the last :data:`FINAL_FRACTION` of the run
  (:func:`finals`); the report's tables use the same definition.
- **Untrained level**: the mean reward of a run's first 2,000 env steps, kept in its record
  (``initial.mean_reward``); improvements and humps are measured from it, not from the
  curve's fixed start (its base case).
- **Reward per step without the curve's lag** (:func:`reward_rates`): the curve is an
  exponential average of the rewards with weight ``w = 0.0003`` per step, which takes
  thousands of steps to follow a change; between two kept points ``k`` steps apart the
  average of the rewards in between (weighted as the curve weighs them) is
  ``(L_t - (1 - w)^k L_{t-k}) / (1 - (1 - w)^k)``, exact up to the stored rounding.
- **Direction probability** (:func:`probability`): every A-versus-B comparison is repeated
  on the seeds resampled with replacement (each side independently, :data:`BOOTSTRAP_REPS`
  times); the fraction of resamples in which the paper's direction holds is the row's
  probability, and :func:`decide` turns it into a verdict: at least
  :data:`~ba2c.experiments.claims.base.DECISIVE` consistent, at most ``1 - DECISIVE`` not
  consistent, in between inconclusive (five other seeds could reverse it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...agent.curve import CURVE_WEIGHT, base_case
from ...run_folder import DATA_METRICS, INITIAL_STEPS, RunData, initial_reward
from ..stats import median_curve, steps_to_level
from .base import (
    CONSISTENT,
    DECISIVE,
    FG_FG,
    INCONCLUSIVE,
    NOT_CONSISTENT,
    PENDULUM,
    ClaimContext,
    ClaimRow,
    LabelResult,
    Role,
)

CRITIC_MSE = DATA_METRICS[0]
#: "Barely improves": less than this fraction of BA2C's improvement over the same steps.
BARELY = 0.25
#: Resamples of the seeds behind each direction probability.
BOOTSTRAP_REPS = 1000

# --- the bootstrap -----------------------------------------------------------------------------


def probability(
    holds: Callable[..., bool | None],
    *samples: np.ndarray,
    reps: int = BOOTSTRAP_REPS,
    seed: int = 0,
) -> float:
    """The probability that ``holds(*resampled)`` is true when each of ``samples`` (first
    axis: seeds) is resampled over its seeds with replacement, independently of the others:
    true counts 1, None (the resample cannot decide, e.g. neither curve reaches a level)
    counts 1/2, false 0. Deterministic (a fixed ``seed``)."""
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(s) for s in samples]
    # Every measure is symmetric in the seeds: a resample is a multiset of distinct seed
    # values (seeds with equal values are one), and each multiset is judged once.
    kinds = [_kinds(a) for a in arrays]
    judged: dict[tuple, float] = {}
    total = 0.0
    for _ in range(reps):
        drawn = [rng.integers(0, len(a), len(a)) for a in arrays]
        key = tuple(tuple(np.sort(kind[d])) for kind, d in zip(kinds, drawn, strict=True))
        if key not in judged:
            result = holds(*(a[np.sort(d)] for a, d in zip(arrays, drawn, strict=True)))
            judged[key] = 0.5 if result is None else float(bool(result))
        total += judged[key]
    return total / reps


def _kinds(sample: np.ndarray) -> np.ndarray:
    """For each seed, the first seed with the same values (equal seeds are one kind)."""
    kinds = np.arange(len(sample))
    for i in range(1, len(sample)):
        for j in range(i):
            if kinds[j] == j and np.array_equal(sample[i], sample[j]):
                kinds[i] = j
                break
    return kinds


def decide(p: float) -> str:
    """The verdict of a direction that holds with bootstrap probability ``p``."""
    if p >= DECISIVE:
        return CONSISTENT
    return NOT_CONSISTENT if p <= 1.0 - DECISIVE else INCONCLUSIVE


def truth(verdict: str) -> bool | None:
    """A point verdict as the truth value :func:`probability` counts."""
    return None if verdict == INCONCLUSIVE else verdict == CONSISTENT


# --- finals, levels, drops -----------------------------------------------------------------

#: The "final" value of a run: its curve's mean over the last tenth of the run (a single
#: last point of a 5-seed grid moves too much to rank close hyperparameters).
FINAL_FRACTION = 0.1
#: "Works best" / "near the best": within this many reward per step of the best variant's
#: final value (the seed-to-seed spread of the final values of 5 Pendulum runs is ~0.1-0.3).
NEAR_BEST = 0.1
#: "Competitive" / "the same performance": final values at most this far apart (reward per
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


def critic_mse(records: Sequence[RunData]) -> float | None:
    """Mean over seeds of each run's mean over updates of the critic's MSE to its TD
    targets (BA2C runs; None when no run has it)."""
    values = critic_mses(records)
    return float(np.mean(values)) if values.size else None


def critic_mses(records: Sequence[RunData]) -> np.ndarray:
    """Each run's mean over updates of the critic's MSE to its TD targets (runs that kept it)."""
    means = (record.metric_mean(CRITIC_MSE) for record in records)
    return np.array([mean for mean in means if mean is not None], dtype=np.float64)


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


# --- the untrained level and the reward per step -------------------------------------------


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
    """Median final value (:func:`finals`) minus the median mean reward of the first
    :data:`INITIAL_STEPS` env steps (the untrained policy's level)."""
    return _rise(np.column_stack([finals(entry.curves[env]), initial_levels(entry, env)]))


def _rise(pairs: np.ndarray) -> float:
    """Median final minus median untrained level of ``(seeds, 2)`` pairs."""
    return float(np.median(pairs[:, 0]) - np.median(pairs[:, 1]))


#: The reward per step is read in windows of this many env steps (8 kept points).
RATE_WINDOW = 2048


def reward_rates(curves: np.ndarray, steps: np.ndarray, start: float) -> np.ndarray:
    """Per seed and kept point, the mean reward of the env steps since the previous kept
    point (weighted as the curve weighs them): the curve's exponential average undone
    (module docstring). ``start``: the curve's value before the first step."""
    curves = np.asarray(curves, dtype=np.float64)
    previous = np.concatenate([np.full((len(curves), 1), start), curves[:, :-1]], axis=1)
    keep = (1.0 - CURVE_WEIGHT) ** np.diff(np.concatenate([[0], np.asarray(steps)]))
    return (curves - keep * previous) / (1.0 - keep)


def windowed_rates(
    curves: np.ndarray, steps: np.ndarray, start: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(rates (seeds, windows), the env step at the end of each window)``: the reward per
    step of :func:`reward_rates` averaged over windows of :data:`RATE_WINDOW` env steps."""
    steps = np.asarray(steps)
    rates = reward_rates(curves, steps, start)
    gaps = np.diff(np.concatenate([[0], steps])).astype(np.float64)
    window = (steps - 1) // RATE_WINDOW
    ends = np.unique(window, return_index=True)[1]
    sums = np.add.reduceat(rates * gaps, ends, axis=1)
    return sums / np.add.reduceat(gaps, ends), steps[np.r_[ends[1:] - 1, len(steps) - 1]]


#: "Finds the 0-policy" / settles: the reward per step has covered this fraction of its
#: rise from the untrained level to its final level.
SETTLED = 0.9


#: Settled means staying settled for this many windows (8,192 env steps): a passing blip of
#: one window does not count.
SETTLE_HOLD = 4


def settle_step(rates: np.ndarray, ends: np.ndarray, untrained: np.ndarray) -> int | None:
    """Env steps until the median over seeds of the windowed reward per step
    (:func:`windowed_rates`) has covered :data:`SETTLED` of its rise from the median
    untrained level to its final level (its mean over the last tenth of the windows) for
    :data:`SETTLE_HOLD` windows in a row; the band below the final level is never narrower
    than twice the median's own fluctuation over that last tenth (a rise smaller than the
    noise would otherwise never settle). 0 when it does not rise by more than that noise
    (it starts at its final level); None when it never settles."""
    median = np.median(rates, axis=0)
    first = float(np.median(untrained))
    tail = max(1, round(median.size * FINAL_FRACTION))
    last = float(median[-tail:].mean())
    noise = 2.0 * float(median[-tail:].std())
    if not last - first > noise:
        return 0
    band = max((1.0 - SETTLED) * (last - first), noise)
    ok = median >= last - band
    hold = min(SETTLE_HOLD, ok.size)
    runs = np.convolve(ok, np.ones(hold, dtype=int), mode="valid") == hold
    found = np.flatnonzero(runs)
    return int(ends[found[0]]) if found.size else None


def settling(entry: LabelResult, env: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(windowed rates, window ends, untrained levels)`` of ``entry``'s runs on ``env``,
    what :func:`settle_step` reads (the curves start at the env's base case)."""
    rates, ends = windowed_rates(entry.curves[env], entry.steps_of(env), base_case(env))
    return rates, ends, initial_levels(entry, env)


# --- the comparisons -------------------------------------------------------------------------


def present(ctx: ClaimContext, roles: Sequence[Role]) -> list[Role]:
    return [role for role in roles if ctx.curves(role) is not None]


@dataclass(frozen=True)
class Race:
    """Two roles' median curves against one level (:func:`race`)."""

    a: int | None
    """Env steps until A's median curve first reaches the level (None: never)."""
    a_length: int
    """The length of A's runs."""
    b: int | None
    b_length: int
    verdict: str
    """The verdict on the medians, made sure by :attr:`p` (inconclusive stays so)."""
    p: float
    """The probability over seeds that the verdict holds."""


#: A verdict on the env steps until A and B reach a level (None: never) and B's run length.
LevelJudge = Callable[[int | None, int | None, int], str]


def race(ctx: ClaimContext, level: float, a: Role, b: Role, judge: LevelJudge) -> Race:
    """How the median curves of ``a`` and ``b`` (both must have run) reach ``level``, and
    ``judge``'s verdict on them: on the medians the point verdict, decided by the
    probability over seeds (:func:`probability`) that it holds; an inconclusive point
    verdict stays inconclusive."""
    (x, x_length), (y, y_length) = ctx.reached(a, level), ctx.reached(b, level)
    sa, sb = ctx.steps(a), ctx.steps(b)

    def holds(ca: np.ndarray, cb: np.ndarray) -> bool | None:
        return truth(judge(steps_to_level(ca, level, sa), steps_to_level(cb, level, sb), y_length))

    p = probability(holds, ctx.curves(a), ctx.curves(b))
    point = judge(x, y, y_length)
    return Race(x, x_length, y, y_length, INCONCLUSIVE if point == INCONCLUSIVE else decide(p), p)


def first_to(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    level: float,
    a: tuple[Role, str],
    b: tuple[Role, str],
) -> ClaimRow:
    """ "A reaches ``level`` before B" (each a role and its short name): the env steps until
    each median curve first reaches it, judged by :func:`faster`; the verdict by the
    probability over seeds that A's median gets there first (inconclusive when neither
    median reaches it)."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    r = race(ctx, level, a[0], b[0], lambda x, y, _: faster(x, y))
    measured = f"{a[1]} {steps_k(r.a, r.a_length)}, {b[1]} {steps_k(r.b, r.b_length)}"
    return ctx.row(claim, paper, measured, r.verdict, r.p)


def barely(ctx: ClaimContext, claim: str, paper: str, role: Role) -> ClaimRow:
    """ "``role`` barely improves": its :func:`improvement` below :data:`BARELY` of the FG
    pair's (the probability over seeds that it is); inconclusive when the FG pair did not
    improve either."""
    missing = ctx.missing(role, FG_FG)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    pairs = [
        np.column_stack([finals(ctx.curves(r)), initial_levels(ctx.entry(r), ctx.env)])
        for r in (role, FG_FG)
    ]
    rise, ba2c_rise = _rise(pairs[0]), _rise(pairs[1])

    def holds(x: np.ndarray, y: np.ndarray) -> bool | None:
        base = _rise(y)
        return None if base <= 0 else _rise(x) < BARELY * base

    p = probability(holds, *pairs)
    measured = (
        f"{rise:+.2f} reward per step vs its first {INITIAL_STEPS:,} steps (BA2C {ba2c_rise:+.2f})"
    )
    return ctx.row(claim, paper, measured, INCONCLUSIVE if ba2c_rise <= 0 else decide(p), p)


def best_of(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    best: Role,
    others: Sequence[Role],
    near: float | Callable[[float], float] = NEAR_BEST,
) -> list[ClaimRow]:
    """ "``best`` works best": its final value within ``near`` (default :data:`NEAR_BEST`;
    a function: of the best final value; 0: strictly the best) of the best of ``best`` and
    those of ``others`` that ran (at least one must); the verdict by the probability over
    seeds that it is."""
    missing = ctx.missing(best)
    ran = present(ctx, others)
    if missing or not ran:
        return [
            ctx.row(claim, paper, missing or f"no other variant run on {ctx.env}", INCONCLUSIVE)
        ]
    roles = (best, *ran)
    samples = [finals(ctx.curves(role)) for role in roles]

    def holds(*values: np.ndarray) -> bool:
        medians = [float(np.median(v)) for v in values]
        top = max(medians)
        return medians[0] >= top - (near(top) if callable(near) else near)

    values = {role.name: float(np.median(s)) for role, s in zip(roles, samples, strict=True)}
    top = max(values, key=values.get)
    measured = f"{best.name} {values[best.name]:.2f}, best {top} {values[top]:.2f}"
    p = probability(holds, *samples)
    return [ctx.row(claim, paper, measured, decide(p), p)]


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
    decimals); the verdict by the probability over seeds that it is."""
    missing = ctx.missing(a, b)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    xa, xb = finals(ctx.curves(a)), finals(ctx.curves(b))
    p = probability(lambda x, y: np.median(x) > np.median(y) - margin, xa, xb)
    fa, fb = float(np.median(xa)), float(np.median(xb))
    measured = f"{ctx.name(a)} {fa:.{digits}f}, {ctx.name(b)} {fb:.{digits}f}"
    return ctx.row(claim, paper, measured, decide(p), p)


def same_level(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    a: Role,
    b: Role,
    tolerance: float = COMPETITIVE,
) -> ClaimRow:
    """ "A ends at B's level", read both ways: the final values at most ``tolerance``
    apart, above or below; the verdict by the probability over seeds that they are."""
    missing = ctx.missing(a, b)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    xa, xb = finals(ctx.curves(a)), finals(ctx.curves(b))
    p = probability(lambda x, y: abs(np.median(x) - np.median(y)) <= tolerance, xa, xb)
    fa, fb = float(np.median(xa)), float(np.median(xb))
    measured = (
        f"{ctx.name(a)} {fa:.2f}, {ctx.name(b)} {fb:.2f} "
        f"(difference {fa - fb:+.2f}, tolerance {tolerance:.2f})"
    )
    return ctx.row(claim, paper, measured, decide(p), p)


def less_stable(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    a: tuple[Role, str],
    b: tuple[Role, str],
    digits: int = 2,
    late: bool = False,
    what: str = "largest drop of the median",
) -> ClaimRow:
    """ "A less stable than B" (each a role and its short name): A's :func:`largest_drop` of
    the median curve larger than B's (over the second half of the runs with ``late``;
    shown to ``digits`` decimals); the verdict by the probability over seeds that it is."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    ca, cb = ctx.curves(a[0]), ctx.curves(b[0])
    if late:
        ca, cb = ca[:, ca.shape[1] // 2 :], cb[:, cb.shape[1] // 2 :]
    p = probability(lambda x, y: largest_drop(x) > largest_drop(y), ca, cb)
    da, db = largest_drop(ca), largest_drop(cb)
    measured = f"{what}: {a[1]} {da:.{digits}f}, {b[1]} {db:.{digits}f}"
    return ctx.row(claim, paper, measured, decide(p), p)


# --- the hump --------------------------------------------------------------------------------

#: A hump: within the first half of the run the median curve rises from the untrained level
#: to a peak and then falls back by at least this fraction of that rise.
HUMP_FALL = 0.25


def hump_of(curve: np.ndarray, untrained: float) -> tuple[float, float, int, int]:
    """``(rise, fall, peak index, trough index)`` of a curve's early hump: its peak in the
    first half of the run, its rise from ``untrained``, its fall to the lowest point
    between the peak and the half."""
    half = max(curve.size // 2, 1)
    peak_at = int(np.argmax(curve[:half]))
    trough_at = peak_at + int(np.argmin(curve[peak_at:half]))
    return (
        float(curve[peak_at]) - untrained,
        float(curve[peak_at] - curve[trough_at]),
        peak_at,
        trough_at,
    )


def humps(curves: np.ndarray, untrained: np.ndarray) -> bool:
    """Whether the median curve shows an early hump measured from the median untrained
    level (:data:`HUMP_FALL`)."""
    rise, fall, _, _ = hump_of(median_curve(curves), float(np.median(untrained)))
    return rise > 0 and fall >= HUMP_FALL * rise


def has_hump(curves: np.ndarray, steps: np.ndarray, untrained: np.ndarray) -> tuple[bool, str]:
    """Whether the median curve shows an early hump (:data:`HUMP_FALL`) measured from the
    untrained level (median over seeds of ``untrained``, each run's mean reward of its
    first 2,000 steps), and its numbers, with how many seeds show one on their own.

    App. F(g) describes a rise and fall "at relatively early training"; what the curve
    does afterwards is not part of it (on HalfCheetah learning goes on and the curve can
    end above the hump's top). So the peak and the fall are both looked for in the first
    half of the run, and the final value is shown but not judged. ``steps`` gives the
    env step of each column of ``curves``."""
    level = float(np.median(untrained))
    median = median_curve(curves)
    rise, fall, peak_at, trough_at = hump_of(median, level)
    hump = rise > 0 and fall >= HUMP_FALL * rise
    fell = f" ({fall / rise:.0%} of the rise)" if rise > 0 else ""
    seeds = sum(
        r > 0 and f >= HUMP_FALL * r
        for r, f, _, _ in (hump_of(c, u) for c, u in zip(curves, untrained, strict=True))
    )
    return hump, (
        f"untrained {level:.3f}, peak {median[peak_at]:.3f} at "
        f"{steps_k(int(steps[peak_at]), 0)}, down to {median[trough_at]:.3f} at "
        f"{steps_k(int(steps[trough_at]), 0)}{fell}, {seeds} of {len(curves)} seeds fall "
        f"{HUMP_FALL:.0%} or more, final {final(curves):.3f}"
    )


def _never_verdict(a: int | None, b: int | None) -> str:
    """Verdict of "A never reaches the level while B does" (steps, None: never)."""
    return NOT_CONSISTENT if a is not None else INCONCLUSIVE if b is None else CONSISTENT


def never_reaches(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    level: float,
    a: tuple[Role, str],
    b: tuple[Role, str],
) -> ClaimRow:
    """ "A never reaches ``level`` while B does" (each a role and its short name), by the
    median curves; the verdict by the probability over seeds that it holds (inconclusive
    when B's median does not reach it either)."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    r = race(ctx, level, a[0], b[0], lambda x, y, _: _never_verdict(x, y))
    measured = (
        f"{level:g} reached: {a[1]} {steps_k(r.a, r.a_length)}, {b[1]} {steps_k(r.b, r.b_length)}"
    )
    return ctx.row(claim, paper, measured, r.verdict, r.p)

"""The claims of the paper's App. F (Figs. 11-14): the other environments."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..stats import probability_of_improvement
from .base import (
    BIPEDAL,
    CONSISTENT,
    DOPAMINE,
    DOUBLE_PENDULUM,
    FG_FG,
    FG_TORCH,
    FIXED_STD,
    HALF_CHEETAH,
    INCONCLUSIVE,
    INVERTED_PENDULUM,
    IVON_IVON,
    MOUNTAIN_CAR,
    NOT_CONSISTENT,
    REACHER,
    RLLIB,
    SB3,
    SB3_ANYWHERE,
    SWIMMER,
    TORCH_FG,
    TORCH_TORCH,
    ClaimContext,
    ClaimRow,
    claim_check,
)
from .measures import (
    COMPETITIVE,
    above,
    best_of,
    decide,
    final,
    finals,
    first_to,
    has_hump,
    humps,
    initial_levels,
    less_stable,
    mean_from,
    present,
    probability,
    settle_step,
    settling,
    steps_k,
    truth,
)

#: "Significantly longer": at least this many times BA2C's env steps.
SIGNIFICANTLY = 2.0
#: Inverted Pendulum pays 1 per step alive: "basically optimal" is a final value >= 0.95.
NEAR_OPTIMAL = 0.95


@claim_check(
    "mountaincar_ba2c_zero_fastest", "App. F(b), Fig. 14(b)", ("seeds", "R-3", "baselines")
)
def mountaincar_ba2c_zero_fastest(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(b), Fig. 14(b): "BA2C is the fastest algorithm to discovering the 0-policy, and
    achieves this policy practically instantaneous. Dopamine and SB3 take significantly
    longer."

    BA2C's final level is lower (its forced exploration costs), so the time to the 0-policy
    is each algorithm's own settling time (:func:`settle_step`: 90% of the rise of its
    reward per step from its untrained level to its final level, read without the
    curve's smoothing lag). One row per library: consistent when it settles at least
    :data:`SIGNIFICANTLY` times later than BA2C (and later at all), by the
    probability over seeds that it does."""
    ctx = ctx.on(MOUNTAIN_CAR)
    rows = []
    for role, name in ((SB3, "SB3"), (DOPAMINE, "Dopamine")):
        claim = f"{name} PPO finds the 0-policy on MountainCar significantly later than BA2C"
        paper = ">= 2x later"
        missing = ctx.missing(FG_FG, role)
        if missing:
            rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
            continue
        (rb, eb, ub), (ro, eo, uo) = (
            settling(ctx.entry(FG_FG), ctx.env),
            settling(ctx.entry(role), ctx.env),
        )

        def verdict_of(b: int | None, o: int | None) -> str:
            if b is None:
                return INCONCLUSIVE if o is None else NOT_CONSISTENT
            return CONSISTENT if o is None or (o >= SIGNIFICANTLY * b and o > b) else NOT_CONSISTENT

        def holds(xb: np.ndarray, xo: np.ndarray, eb=eb, eo=eo) -> bool:
            return truth(
                verdict_of(
                    settle_step(xb[:, :-1], eb, xb[:, -1]), settle_step(xo[:, :-1], eo, xo[:, -1])
                )
            )

        b, o = settle_step(rb, eb, ub), settle_step(ro, eo, uo)
        p = probability(holds, np.column_stack([rb, ub]), np.column_stack([ro, uo]))
        shown = f"reward per step settles: BA2C {_settled(b)}, {name} {_settled(o)}"
        point = verdict_of(b, o)
        rows.append(
            ctx.row(claim, paper, shown, INCONCLUSIVE if point == INCONCLUSIVE else decide(p), p)
        )
    return rows


def _settled(step: int | None) -> str:
    """A :func:`settle_step` as text."""
    return "never" if step is None else "at once" if step == 0 else steps_k(step, 0)


#: "Very quickly": within this fraction of the run (BA2C's "practically instantaneous").
QUICKLY = 0.1


@claim_check(
    "mountaincar_ba2c_variants_quick", "App. F(b), Figs. 11-13(b)", ("seeds", "R-3"), pooled=True
)
def mountaincar_ba2c_variants_quick(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(b): "Our BA2C algorithms all find out about this [the 0-policy] very quickly.
    There are only marginal differences between the different networks and options within
    BA2C."

    Consistent when every BA2C variant that ran on MountainCar settles (:func:`settle_step`,
    the reward per step without the curve's lag) within the first :data:`QUICKLY` of its
    run, by the probability over seeds that all do. Pooled: one finding over the BA2C
    variants of every figure naming it."""
    ctx = ctx.on(MOUNTAIN_CAR)
    claim, paper = "every BA2C variant finds the 0-policy on MountainCar quickly", "very quickly"
    ran = [ctx.read(e) for e in ctx.labels if e.algorithm == "ba2c" and ctx.env in e.curves]
    if not ran:
        return [ctx.row(claim, paper, f"no BA2C variant run on {ctx.env}", INCONCLUSIVE)]
    slow, shown, samples, windows = [], [], [], []
    for entry in ran:
        rates, ends, untrained = settling(entry, ctx.env)
        settled = settle_step(rates, ends, untrained)
        if settled is None or settled > QUICKLY * ends[-1]:
            slow.append(entry.label)
        shown.append(f"{entry.label} {_settled(settled)}")
        samples.append(np.column_stack([rates, untrained]))
        windows.append(ends)

    def holds(*xs: np.ndarray) -> bool:
        for x, ends in zip(xs, windows, strict=True):
            settled = settle_step(x[:, :-1], ends, x[:, -1])
            if settled is None or settled > QUICKLY * ends[-1]:
                return False
        return True

    p = probability(holds, *samples)
    measured = "reward per step settles: " + ", ".join(shown)
    if slow:
        measured = f"not within the first {QUICKLY:.0%} of the run: {', '.join(slow)} ({measured})"
    return [ctx.row(claim, paper, measured, decide(p), p)]


@claim_check("mountaincar_ba2c_lower_final", "App. F(b), Fig. 14(b)", ("seeds", "R-3", "baselines"))
def mountaincar_ba2c_lower_final(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(b), Fig. 14(b): "The reason for the lower final-performance of the Bayesian A2C
    is its forced level of higher exploration, causing costs for the taken actions."

    One row per library (SB3, Dopamine: those the paper compares there): consistent when its
    final value is above BA2C's (four decimals: the 0-policy pays 0, exploring costs
    thousandths per step)."""
    ctx = ctx.on(MOUNTAIN_CAR)
    return [
        above(ctx, f"{r.name} ends above BA2C on MountainCar", "BA2C lower", r, FG_FG, digits=4)
        for r in (SB3, DOPAMINE)
    ]


@claim_check("inverted_pendulum_libraries", "App. F(d), Fig. 14(d)", ("seeds", "R-3", "baselines"))
def inverted_pendulum_libraries(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 14(d): "BA2C achieves basically optimal performance [...] SB3 [...]
    achieves optimal performance most reliably, while Ray RLlib is fast in the beginning but
    not all runs get optimal. Dopamine also improves performance but does not get to a
    competitive level."

    Three rows: BA2C's final value >= :data:`NEAR_OPTIMAL` (1 per step is optimal); SB3's
    worst seed's final value at least RLlib's and BA2C's (reliability = the worst seed);
    Dopamine's final value below :data:`NEAR_OPTIMAL` and below BA2C's, SB3's and RLlib's
    (those that ran; at least one must)."""
    ctx = ctx.on(INVERTED_PENDULUM)
    rows = []
    claim, paper = "BA2C near optimal on InvertedPendulum", ">= 0.95"
    missing = ctx.missing(FG_FG)
    if missing:
        rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
    else:
        values = finals(ctx.curves(FG_FG))
        p = probability(lambda x: np.median(x) >= NEAR_OPTIMAL, values)
        rows.append(ctx.row(claim, paper, f"BA2C {np.median(values):.3f}", decide(p), p))
    claim, paper = "SB3 PPO most reliable at the end on InvertedPendulum", "best worst seed"
    missing = ctx.missing(SB3, RLLIB, FG_FG)
    if missing:
        rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
    else:
        roles = (SB3, RLLIB, FG_FG)
        samples = [finals(ctx.curves(r)) for r in roles]
        worst = {r.name: float(s.min()) for r, s in zip(roles, samples, strict=True)}
        p = probability(lambda s, *o: s.min() >= max(x.min() for x in o), *samples)
        measured = "worst seed: " + ", ".join(f"{k} {v:.3f}" for k, v in worst.items())
        rows.append(ctx.row(claim, paper, measured, decide(p), p))
    claim, paper = "Dopamine PPO not competitive on InvertedPendulum", "below the others"
    others = present(ctx, (FG_FG, SB3, RLLIB))
    missing = ctx.missing(DOPAMINE)
    if missing or not others:
        rows.append(ctx.row(claim, paper, missing or "no other variant run", INCONCLUSIVE))
    else:
        samples = [finals(ctx.curves(r)) for r in (DOPAMINE, *others)]

        def holds(d: np.ndarray, *o: np.ndarray) -> bool:
            dop = np.median(d)
            return dop < NEAR_OPTIMAL and dop < min(np.median(x) for x in o)

        dop, best = np.median(samples[0]), max(np.median(s) for s in samples[1:])
        measured = f"Dopamine {dop:.3f}, best other {best:.3f}"
        p = probability(holds, *samples)
        rows.append(ctx.row(claim, paper, measured, decide(p), p))
    return rows


@claim_check(
    "inverted_pendulum_rllib_fast_start", "App. F(d), Fig. 14(d)", ("seeds", "R-3", "baselines")
)
def inverted_pendulum_rllib_fast_start(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 14(d): "SB3 is slightly behind in the beginning but achieves optimal
    performance most reliably, while Ray RLlib is fast in the beginning but not all runs get
    optimal."

    Two rows: RLlib's median curve reaches :data:`NEAR_OPTIMAL` before SB3's
    (:func:`faster`); not every RLlib run ends optimal, i.e. its worst seed's final value
    is below :data:`NEAR_OPTIMAL`."""
    ctx = ctx.on(INVERTED_PENDULUM)
    claim = "RLlib PPO reaches 0.95 on InvertedPendulum before SB3 PPO"
    pair = ((RLLIB, "RLlib"), (SB3, "SB3"))
    rows = [first_to(ctx, claim, "RLlib fast start", NEAR_OPTIMAL, *pair)]
    claim, paper = "not every RLlib PPO run ends optimal on InvertedPendulum", "not all optimal"
    missing = ctx.missing(RLLIB)
    if missing:
        rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
    else:
        values = finals(ctx.curves(RLLIB))
        measured = f"RLlib's seeds end {values.min():.3f}..{values.max():.3f}"
        p = probability(lambda x: x.min() < NEAR_OPTIMAL, values)
        rows.append(ctx.row(claim, paper, measured, decide(p), p))
    return rows


#: App. F(d) states these findings on InvertedPendulum; App. F(e): "We see a picture with
#: very similar findings when testing Inverted Double Pendulum".
BALANCING = ((INVERTED_PENDULUM, "InvertedPendulum"), (DOUBLE_PENDULUM, "InvertedDoublePendulum"))
#: "Works best" on the balancing tasks: within this fraction of the best final value
#: (InvertedPendulum pays 1 per step alive, so 0.05 there: the gap between a reliably
#: balancing agent and one that falls now and then; InvertedDoublePendulum pays up to ~9.4
#: per step, so about 0.46 there).
BALANCING_NEAR_BEST = 0.05


def _near_best(value: float) -> float:
    """The :data:`BALANCING_NEAR_BEST` tolerance below a final value ``value``."""
    return BALANCING_NEAR_BEST * abs(value)


@claim_check("inverted_pendulums_fg_best", "App. F(d)-(e), Fig. 11(d)-(e)", ("seeds", "R-3"))
def inverted_pendulums_fg_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 11(d): "Within the different options of implementing BA2C, we can
    confirm our findings from Pendulum: FG-BNNs work best" (App. F(e): the same on
    InvertedDoublePendulum).

    One row per task: consistent when the FG pair's final value is within
    :data:`BALANCING_NEAR_BEST` of the best final value of the actor/critic combinations
    that ran."""
    return [
        row
        for env, name in BALANCING
        for row in best_of(
            ctx.on(env),
            f"FG actor and critic end best of the combinations on {name}",
            "FG best",
            FG_FG,
            [TORCH_FG, FG_TORCH, TORCH_TORCH],
            _near_best,
        )
    ]


@claim_check(
    "inverted_pendulums_fixed_std_unstable", "App. F(d)-(e), Fig. 12(d)-(e)", ("seeds", "R-3")
)
def inverted_pendulums_fixed_std_unstable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 12(d): "missing out on uncertainty-driven exploration hurts
    stability" (App. F(e): the same on InvertedDoublePendulum).

    Instability is the largest drop of the median curve below its running maximum
    (:func:`largest_drop`); one row per task: consistent when the fixed-std variant's is
    larger than BA2C's."""
    # three decimals: near the task's maximum the drops can differ in the third
    return [
        less_stable(
            ctx.on(env),
            f"fixed-std exploration less stable than BA2C on {name}",
            "less stable",
            (FIXED_STD, "fixed std"),
            (FG_FG, "BA2C"),
            digits=3,
        )
        for env, name in BALANCING
    ]


@claim_check(
    "inverted_pendulums_ivon_acceptable", "App. F(d)-(e), Fig. 13(d)-(e)", ("seeds", "R-3")
)
def inverted_pendulums_ivon_acceptable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 13(d): "IVON gives acceptable but non-optimal performance" (App.
    F(e): the same on InvertedDoublePendulum).

    One row per task. Acceptable: the IVON pair's final value is at least half of the way
    from its untrained level to the FG pair's final value; non-optimal: below the FG pair's
    final value by more than :data:`BALANCING_NEAR_BEST` of it; by the probability over
    seeds that both hold."""
    rows = []
    for env, name in BALANCING:
        here = ctx.on(env)
        claim = f"IVON acceptable but below BA2C on {name}"
        paper = "acceptable, not optimal"
        missing = here.missing(IVON_IVON, FG_FG)
        if missing:
            rows.append(here.row(claim, paper, missing, INCONCLUSIVE))
            continue
        curves, fg_curves = here.curves(IVON_IVON), here.curves(FG_FG)
        untrained = initial_levels(here.entry(IVON_IVON), env)

        def holds(x: np.ndarray, f: np.ndarray) -> bool:
            first, ivon, fg = np.median(x[:, 1]), np.median(x[:, 0]), np.median(f)
            return first + 0.5 * (fg - first) <= ivon < fg - _near_best(fg)

        ivon_pairs = np.column_stack([finals(curves), untrained])
        first, ivon, fg = float(np.median(untrained)), final(curves), final(fg_curves)
        p = probability(holds, ivon_pairs, finals(fg_curves))
        measured = f"IVON untrained {first:.2f} -> {ivon:.2f}, BA2C {fg:.2f}"
        rows.append(here.row(claim, paper, measured, decide(p), p))
    return rows


#: App. F(c) states its finding on "the horizon of 50,000 steps".
BIPEDAL_HORIZON = 50_000
#: "A clear winner": it beats each other algorithm in a random pair of runs with at least
#: this probability.
CLEAR = 0.8


@claim_check("bipedal_no_clear_winner", "App. F(c), Fig. 14(c)", ("seeds", "R-3", "baselines"))
def bipedal_no_clear_winner(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(c), Fig. 14(c): "On the horizon of 50,000 steps, there is no clear winner."

    Each seed's final value over the first 50,000 steps (the mean of the last tenth of
    them). A clear winner beats every other algorithm in a random pair of their runs with
    probability at least :data:`CLEAR` (the probability of improvement, rliable's
    ``P(X > Y)``), read both ways by the bootstrap: the row's probability is that of no
    clear winner over resampled seeds, consistent at 0.8 or more, not consistent at 0.2 or
    less. Among BA2C and the libraries that ran (at least two must; runs shorter than
    50k: inconclusive)."""
    ctx = ctx.on(BIPEDAL)
    claim, paper = "no clear winner on BipedalWalker within 50k steps", "no clear winner"
    ran = present(ctx, (FG_FG, SB3, RLLIB, DOPAMINE))
    if len(ran) < 2:
        return [ctx.row(claim, paper, f"fewer than two algorithms run on {BIPEDAL}", INCONCLUSIVE)]
    if any(ctx.steps(r)[-1] < BIPEDAL_HORIZON for r in ran):
        return [ctx.row(claim, paper, f"runs shorter than {BIPEDAL_HORIZON:,} steps", INCONCLUSIVE)]
    samples = [finals(ctx.curves(r)[:, ctx.steps(r) <= BIPEDAL_HORIZON]) for r in ran]

    def beats_all(values: Sequence[np.ndarray]) -> list[float]:
        return [
            min(probability_of_improvement(x, y) for j, y in enumerate(values) if j != i)
            for i, x in enumerate(values)
        ]

    shares = beats_all(samples)
    top = int(np.argmax(shares))
    p = probability(lambda *xs: max(beats_all(xs)) < CLEAR, *samples)
    medians = ", ".join(f"{r.name} {np.median(s):.2f}" for r, s in zip(ran, samples, strict=True))
    measured = (
        f"final at 50k: {medians}; the best, {ran[top].name}, beats each other algorithm "
        f"with probability at least {shares[top]:.2f}"
    )
    return [ctx.row(claim, paper, measured, decide(p), p)]


#: App. F(c)'s "much longer horizon" lies beyond the 256k steps of the paper's plots
#: (docs/algorithm.md §3.4: 256k steps unless noted): at least twice that.
BIPEDAL_LONG_HORIZON = 512_000


@claim_check("bipedal_sb3_improves_later", "App. F(c), Fig. 14(c)", ("seeds", "R-3", "baselines"))
def bipedal_sb3_improves_later(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(c): "(On a much longer horizon, SB3 is able to improve significantly)" — past
    the 50,000 steps on which the paper compares the algorithms, and past its plots' 256k.

    SB3's final value over the whole run against its final value over the first 50,000
    steps: consistent when the gain exceeds the larger of the two spreads between seeds
    (standard deviation of the seeds' values; "significantly": beyond the seed spread).
    Runs shorter than :data:`BIPEDAL_LONG_HORIZON` have no "much longer horizon":
    inconclusive, with the numbers measured so far."""
    ctx = ctx.on(BIPEDAL)
    claim, paper = "SB3 PPO improves significantly past 50k steps on BipedalWalker", "improves"
    missing = ctx.missing(SB3)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    curves, steps = ctx.curves(SB3), ctx.steps(SB3)
    if steps[-1] <= BIPEDAL_HORIZON:
        shown = f"runs of {steps[-1]:,} steps, not past {BIPEDAL_HORIZON:,}"
        return [ctx.row(claim, paper, shown, INCONCLUSIVE)]
    early, late = finals(curves[:, steps <= BIPEDAL_HORIZON]), finals(curves)
    gain = float(np.median(late) - np.median(early))
    spread = max(float(early.std()), float(late.std()))
    measured = (
        f"SB3 {np.median(early):.2f} at 50k, {np.median(late):.2f} at {steps[-1] / 1000:.0f}k "
        f"(seed spread {spread:.2f})"
    )
    if steps[-1] < BIPEDAL_LONG_HORIZON:
        measured += f"; runs shorter than {BIPEDAL_LONG_HORIZON / 1000:.0f}k"
        return [ctx.row(claim, paper, measured, INCONCLUSIVE)]
    verdict = CONSISTENT if gain > spread else NOT_CONSISTENT
    return [ctx.row(claim, paper, measured, verdict)]


#: App. F(e): BA2C ahead of RLlib after ~4,000 samples, SB3 better after 12,500.
RLLIB_AFTER, SB3_AFTER = 4_000, 12_500


@claim_check("double_pendulum_libraries", "App. F(e), Fig. 14(e)", ("seeds", "R-3", "baselines"))
def double_pendulum_libraries(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(e), Fig. 14(e): "RLlib is a touch faster than BA2C in the very beginning, but
    BA2C outperforms RLlib after around 4,000 samples. Stable Baselines 3 is significantly
    slower, but achieves significantly better performance after 12,500 steps."

    Two rows, each comparing the means of the median curves over the env steps from the
    stated point to the end: BA2C above RLlib from 4,000 steps; SB3 above BA2C from
    12,500 steps."""
    ctx = ctx.on(DOUBLE_PENDULUM)
    rows = []
    for a, b, start, claim in (
        (FG_FG, RLLIB, RLLIB_AFTER, "BA2C ahead of RLlib PPO after ~4k steps"),
        (SB3, FG_FG, SB3_AFTER, "SB3 PPO ahead of BA2C after 12.5k steps"),
    ):
        claim, paper = f"{claim} on InvertedDoublePendulum", "ahead"
        missing = ctx.missing(a, b)
        if missing:
            rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
            continue
        ma = mean_from(ctx.curves(a), ctx.steps(a), start)
        mb = mean_from(ctx.curves(b), ctx.steps(b), start)
        if ma is None or mb is None:
            rows.append(ctx.row(claim, paper, f"runs shorter than {start:,} steps", INCONCLUSIVE))
            continue
        measured = f"mean from {start:,} steps: {a.name} {ma:.2f}, {b.name} {mb:.2f}"
        sa, sb = ctx.steps(a), ctx.steps(b)
        p = probability(
            lambda x, y, sa=sa, sb=sb, n=start: mean_from(x, sa, n) > mean_from(y, sb, n),
            ctx.curves(a),
            ctx.curves(b),
        )
        rows.append(ctx.row(claim, paper, measured, decide(p), p))
    return rows


#: Reacher's steps-to-level tables use -0.6 (specs.LEVELS).
REACHER_LEVEL = -0.6


@claim_check("reacher_ba2c_fastest", "App. F(f), Fig. 14(f)", ("seeds", "baselines"))
def reacher_ba2c_fastest(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(f), Fig. 14(f): "On the Reacher environment, BA2C is clearly faster than all
    PPO libraries."

    One row per library: consistent when BA2C's median curve reaches Reacher's level -0.6
    first (:func:`faster`; inconclusive when neither does)."""
    ctx = ctx.on(REACHER)
    return [
        first_to(
            ctx,
            f"BA2C reaches -0.6 on Reacher before {name} PPO",
            "BA2C faster",
            REACHER_LEVEL,
            (FG_FG, "BA2C"),
            (role, name),
        )
        for role, name in ((SB3, "SB3"), (RLLIB, "RLlib"), (DOPAMINE, "Dopamine"))
    ]


@claim_check("reacher_other_actor_better", "App. F(f), Figs. 11(f), 13(f)")
def reacher_other_actor_better(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(f), Figs. 11(f), 13(f): "the choice of FG-BNNs for both actor and critic is not
    optimal [...] the selection of PyTorch neural networks for the actor results in better
    performance, and so does IVON".

    A row for each of the PyTorch actor (FG critic) and IVON variants in the grid (one
    inconclusive row if neither is): consistent when its final value is above the FG pair's."""
    ctx = ctx.on(REACHER)
    roles = [r for r in (TORCH_FG, IVON_IVON) if ctx.entry(r) is not None]
    if not roles:
        claim = "a PyTorch or IVON actor ends above the FG actor on Reacher"
        missing = f"no PyTorch-actor or IVON variant in {ctx.experiment}"
        return [ctx.row(claim, "better", missing, INCONCLUSIVE)]
    return [
        above(ctx, f"{r.name} ends above the FG pair on Reacher", "better", r, FG_FG) for r in roles
    ]


@claim_check("early_hump", "App. F(g)-(h), Figs. 11-14(g)-(h)", pooled=True)
def early_hump(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(g): "The plot for Swimmer (Figure 14(g)) shows a remarkable hump at relatively
    early training for all variants of BA2C"; App. F(h): "On Half Cheetah, we see a similar
    hump like on Swimmer".

    A hump (:func:`has_hump`): in the first half of the run the median curve rises from
    the runs' untrained level to a peak and falls back by at least :data:`HUMP_FALL` of
    that rise. One row per environment, pooled over the BA2C variants of every figure
    naming it (one finding): consistent when every BA2C variant that ran there shows it,
    by the probability over seeds that all do."""
    rows = []
    for env, name in ((SWIMMER, "Swimmer"), (HALF_CHEETAH, "HalfCheetah")):
        here = ctx.on(env)
        claim, paper = f"every BA2C variant shows an early hump on {name}", "hump"
        ran = [here.read(e) for e in ctx.labels if e.algorithm == "ba2c" and env in e.curves]
        if not ran:
            rows.append(here.row(claim, paper, f"no BA2C variant run on {env}", INCONCLUSIVE))
            continue
        untrained = [initial_levels(e, env) for e in ran]
        found = [
            (e.label, *has_hump(e.curves[env], e.steps_of(env), u))
            for e, u in zip(ran, untrained, strict=True)
        ]
        without = [label for label, hump, _ in found if not hump]
        measured = "; ".join(f"{label}: {text}" for label, _, text in found)
        if without:
            measured = f"no hump: {', '.join(without)} ({measured})"
        samples = [np.column_stack([e.curves[env], u]) for e, u in zip(ran, untrained, strict=True)]
        p = probability(lambda *xs: all(humps(x[:, :-1], x[:, -1]) for x in xs), *samples)
        rows.append(here.row(claim, paper, measured, decide(p), p))
    return rows


@claim_check("halfcheetah_libraries_ahead", "App. F(h), Fig. 14(h)", ("seeds", "baselines"))
def halfcheetah_libraries_ahead(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(h), Fig. 14(h): "we see Half Cheetah being outperformed by the libraries Stable
    Baselines 3 and RLlib".

    One row per library: consistent when its final value is above BA2C's."""
    ctx = ctx.on(HALF_CHEETAH)
    return [
        above(ctx, f"{r.name} ends above BA2C on HalfCheetah", "library ahead", r, FG_FG)
        for r in (SB3, RLLIB)
    ]


@claim_check(
    "halfcheetah_torch_actor_competitive", "App. F(h), Figs. 11(h), 14(h)", ("seeds", "baselines")
)
def halfcheetah_torch_actor_competitive(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(h), Fig. 11(h): "we see remarkable performance of the combination of a Bayesian
    critic with a PyTorch actor in Figure 11(h) which is competitive to Stable Baselines 3".

    Two rows: the PyTorch actor (FG critic) ends above the FG pair; it ends at most
    :data:`COMPETITIVE` below SB3. The paper compares across figures, and so does the
    check: the built-in fig11 has no SB3, so its SB3 comes from another experiment of the
    report that ran SB3 on HalfCheetah as long (fig14; the measured column names it)."""
    ctx = ctx.on(HALF_CHEETAH)
    return [
        above(
            ctx,
            "PyTorch actor, FG critic ends above the FG pair on HalfCheetah",
            "remarkable",
            TORCH_FG,
            FG_FG,
        ),
        above(
            ctx,
            "PyTorch actor, FG critic competitive with SB3 PPO on HalfCheetah",
            "competitive",
            TORCH_FG,
            SB3_ANYWHERE,
            COMPETITIVE,
        ),
    ]

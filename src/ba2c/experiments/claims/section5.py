"""The claims of the paper's §5 (Fig. 1): FG-BNNs against PyTorch networks (§5.1),
uncertainty-driven exploration (§5.2), IVON (§5.3), BA2C against the PPO libraries (§5.4)."""

from __future__ import annotations

from ..stats import steps_to_level
from .base import (
    CONSISTENT,
    DOPAMINE,
    FG_FG,
    FG_TORCH,
    FIXED_STD,
    INCONCLUSIVE,
    IVON_IVON,
    NOT_CONSISTENT,
    RLLIB,
    SB3,
    TORCH_FG,
    TORCH_TORCH,
    ClaimContext,
    ClaimRow,
    claim_check,
)
from .measures import (
    above,
    barely,
    critic_mses,
    decide,
    first_to,
    less_stable,
    never_reaches,
    probability,
    race,
    same_level,
    steps_k,
    truth,
    within,
)

#: BA2C's -3 "after ~80k": consistent up to 1.5 x 80k (reaching it sooner is consistent:
#: the claim is BA2C's early speed). SB3's "~160k": consistent from 100k to 1.5 x 160k.
BA2C_MINUS3_MAX = 120_000
SB3_MINUS3 = (100_000, 240_000)


@claim_check("pendulum_minus3", "§5.4, Fig. 1d", ("seeds", "baselines"))
def pendulum_minus3(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: SB3's PPO "reaches the level of -3 after around 160,000 steps, which is
    around double the amount compared to the median of BA2C" (so BA2C: ~80k).

    Env steps until each median curve first reaches -3. BA2C is consistent at <= 120k,
    SB3 at 100k..240k; never reaching -3 is "not consistent" if the run was longer than
    that bound, else "inconclusive"."""
    rows = []
    for role, claim, paper, low, high in (
        (
            FG_FG,
            "BA2C's median reaches -3 on Pendulum after ~80k steps",
            "~80k",
            0,
            BA2C_MINUS3_MAX,
        ),
        (SB3, "SB3 PPO's median reaches -3 on Pendulum after ~160k steps", "~160k", *SB3_MINUS3),
    ):
        if ctx.curves(role) is None:
            rows.append(ctx.row(claim, paper, ctx.missing(role), INCONCLUSIVE))
            continue
        steps, length = ctx.reached(role, -3.0)
        where = ctx.steps(role)
        p = probability(
            lambda c, w=where, n=length, lo=low, hi=high: truth(
                within(steps_to_level(c, -3.0, w), n, lo, hi)
            ),
            ctx.curves(role),
        )
        point = within(steps, length, low, high)
        verdict = INCONCLUSIVE if point == INCONCLUSIVE else decide(p)
        rows.append(ctx.row(claim, paper, steps_k(steps, length), verdict, p))
    return rows


#: "Even stronger [than about double at -3], where SB3 needs up to three times as many
#: samples", read both ways: the ratio at -4 above 2 and at most 3 give or take a quarter.
UP_TO_3X = (2.0, 3.75)


def _ratio_verdict(b: int | None, s: int | None, sb3_length: int) -> str:
    """Verdict of "SB3 needs UP_TO_3X times BA2C's steps" (None: never reached); a ratio
    bounded only from below decides only when the bound is above the band."""
    low, high = UP_TO_3X
    if b is None:
        return INCONCLUSIVE if s is None else NOT_CONSISTENT
    if s is None:
        return NOT_CONSISTENT if sb3_length / b > high else INCONCLUSIVE
    return CONSISTENT if low <= s / b <= high else NOT_CONSISTENT


@claim_check("pendulum_minus4_ratio", "§5.4, Fig. 1d", ("seeds", "baselines"))
def pendulum_minus4_ratio(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "When looking at the level of -4, the advantage of BA2C is even stronger,
    where SB3 needs up to three times as many samples" (at -3: "around double").

    Ratio of the env steps until SB3's and BA2C's median curves first reach -4, read in
    both directions: consistent within :data:`UP_TO_3X` (more than the double of -3, about
    three times), by the probability over seeds that it is. If only BA2C reaches -4 the
    ratio is only bounded from below: not consistent if the bound is above the band, else
    inconclusive."""
    claim, paper = "at -4, SB3 PPO needs up to 3x BA2C's samples on Pendulum", "up to 3x"
    missing = ctx.missing(FG_FG, SB3)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    r = race(ctx, -4.0, FG_FG, SB3, _ratio_verdict)
    b4, s4, sb3_length, verdict, p = r.a, r.b, r.b_length, r.verdict, r.p
    shown = f"(SB3 {steps_k(s4, sb3_length)} vs BA2C {steps_k(b4, r.a_length)})"
    if b4 is None:
        return [ctx.row(claim, paper, f"BA2C never reaches -4 {shown}", verdict, p)]
    if s4 is None:
        return [ctx.row(claim, paper, f"> {sb3_length / b4:.1f}x {shown}", verdict, p)]
    return [ctx.row(claim, paper, f"{s4 / b4:.1f}x {shown}", verdict, p)]


@claim_check("sb3_wins_late", "§5.4, Fig. 1d", ("seeds", "baselines"))
def sb3_wins_late(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "However, in the later phase of training, SB3 outperforms our Bayesian
    Agent in terms of peak-performance."

    Consistent when SB3's final value is above BA2C's (:func:`above`)."""
    claim, paper = "SB3 PPO wins late on Pendulum (higher final value)", "SB3 > BA2C"
    return [above(ctx, claim, paper, SB3, FG_FG)]


@claim_check("rllib_dopamine_flat", "§5.4, Fig. 1d", ("seeds", "baselines"))
def rllib_dopamine_flat(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "Ray RLlib and Dopamine mostly fail to improve compared to the initial
    level."

    One row per library: its improvement (median final curve value minus the untrained
    policy's level, see :func:`improvement`) is consistent with "barely" when it is below
    :data:`BARELY` of BA2C's improvement; inconclusive when BA2C itself did not improve."""
    return [
        barely(ctx, f"{name} PPO barely improves on Pendulum", "flat", role)
        for role, name in ((RLLIB, "RLlib"), (DOPAMINE, "Dopamine"))
    ]


# --- §5.1, Fig. 1a and App. E, Figs. 9-10: FG-BNN against PyTorch networks ----------------

#: "An order of magnitude": the PyTorch critics' MSE at least this many times the FG's.
MSE_FACTOR = 10.0


@claim_check("critic_mse_lower", "§5.1; App. E, Fig. 10")
def critic_mse_lower(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1: "the MSE is orders of magnitudes higher in both configurations with a normal NN
    as critic"; App. E, Fig. 10: "this mean squared error is smaller by an order of magnitude
    for Bayesian critics".

    Mean critic MSE to its TD targets (``metrics.csv``, kept in the runs' records), pooled
    over the BA2C runs with an FG critic and over those with a PyTorch critic; consistent
    when the PyTorch critics' is >= 10x the FG critics'."""
    claim = "FG-BNN critic's MSE to its TD targets an order of magnitude below the PyTorch critic's"
    paper = ">= 10x lower"
    groups, problems = {}, []
    for critic, name in (("fg", "FG"), ("torch", "PyTorch")):
        entries = [
            e
            for e in ctx.labels
            if e.algorithm == "ba2c" and e.overrides.get("critic", "fg") == critic
        ]
        ran = [ctx.read(e) for e in entries if ctx.env in e.curves]
        mses = critic_mses([r for e in ran for r in e.records.get(ctx.env, [])])
        if not entries:
            problems.append(f"no {name}-critic variant in {ctx.experiment}")
        elif not ran:
            problems.append(f"{name}-critic variants not run on {ctx.env}")
        elif not mses.size:
            problems.append(f"no critic MSE in the records of the {name}-critic runs")
        else:
            groups[critic] = mses
    if problems:
        return [ctx.row(claim, paper, "; ".join(problems), INCONCLUSIVE)]
    fg, torch = float(groups["fg"].mean()), float(groups["torch"].mean())
    measured = f"FG {fg:.3g} vs PyTorch {torch:.3g} ({torch / fg:.1f}x)"
    if fg < torch < MSE_FACTOR * fg:
        measured += ", lower but not 10x"
    p = probability(lambda f, t: t.mean() >= MSE_FACTOR * f.mean(), groups["fg"], groups["torch"])
    return [ctx.row(claim, paper, measured, decide(p), p)]


@claim_check("pendulum_fg_faster", "§5.1, Fig. 1a; App. E, Fig. 9")
def pendulum_fg_faster(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "Clearly, the agent improves its performance the fastest, if the factor
    graph NNs are used for both actor and critic (blue). [...] If standard NNs are used for
    both actor and critic, the training gets significantly slower and less stable (green)";
    App. E, Fig. 9 shows the same over 640k steps.

    Consistent when the FG actor and critic's median curve reaches -3 first (also when the
    PyTorch pair never does); inconclusive when neither reaches -3."""
    claim = "FG actor and critic reach -3 on Pendulum before PyTorch actor and critic"
    pair = ((FG_FG, "FG"), (TORCH_TORCH, "PyTorch"))
    return [first_to(ctx, claim, "FG faster", -3.0, *pair)]


#: "Around the double amount of samples": the ratio is consistent within 1.5..3. The band
#: is wide on purpose: -2 lies close to where the FG pair's curve levels off (about -1.8
#: at 256k), so with 5 seeds the step at which a median curve crosses it moves a lot.
TWICE = (1.5, 3.0)


#: The levels around -2 at which the ratio is shown too (the FG pair's median stalls near
#: -2, so the ratio at -2 alone can mislead).
NEIGHBOURS = (-4.0, -3.0, -2.5, -2.2, -2.1, -2.0, -1.9)


def _twice_verdict(f: int | None, t: int | None, torch_length: int) -> str:
    """Verdict of "the PyTorch actor needs TWICE the FG actor's steps" (None: never)."""
    low, high = TWICE
    if f is None:
        return INCONCLUSIVE if t is None else NOT_CONSISTENT
    if t is None:
        return NOT_CONSISTENT if torch_length / f > high else INCONCLUSIVE
    return CONSISTENT if low <= t / f <= high else NOT_CONSISTENT


@claim_check("pendulum_torch_actor_twice", "§5.1, Fig. 1a")
def pendulum_torch_actor_twice(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "If the actor gets a normal NN instead, the learning gets significantly
    slower, taking around the double amount of samples to reach a level of -2 (yellow)" —
    the PyTorch actor with the FG critic against the FG actor with the FG critic.

    Env steps until each median curve first reaches -2 and their ratio (PyTorch actor /
    FG actor); consistent for a ratio in :data:`TWICE`, by the probability over seeds that
    it is. If only the FG actor reaches -2, the ratio is at least ``run length / FG
    steps``: not consistent if that bound is above 3, else inconclusive; if neither
    reaches -2, inconclusive. The measured column also gives the ratio at the
    :data:`NEIGHBOURS` levels (where the curves stall, one level moves the ratio a lot)."""
    claim = (
        "PyTorch actor (FG critic) needs about twice the FG actor's samples to reach -2 on Pendulum"
    )
    paper = "~2x"
    missing = ctx.missing(FG_FG, TORCH_FG)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    r = race(ctx, -2.0, FG_FG, TORCH_FG, _twice_verdict)
    f, fg_length, t, torch_length, verdict, p = r.a, r.a_length, r.b, r.b_length, r.verdict, r.p
    ratios = []
    for level in NEIGHBOURS:
        a, b = ctx.reached(FG_FG, level)[0], ctx.reached(TORCH_FG, level)[0]
        shown = "n/a" if a is None or b is None else f"{b / a:.1f}x"
        ratios.append(f"{level:g}: {shown}")
    around = f"; the ratio by level: {', '.join(ratios)}"
    shown = f"(PyTorch actor {steps_k(t, torch_length)} vs FG {steps_k(f, fg_length)})"
    if f is None:
        measured = f"FG actor never reaches -2 {shown}"
    elif t is None:
        measured = f"> {torch_length / f:.1f}x {shown}"
    else:
        measured = f"{t / f:.1f}x at -2 {shown}"
    return [ctx.row(claim, paper, measured + around, verdict, p)]


#: The acceptable Pendulum level of the steps-to-level tables (App. D, Fig. 3: "no
#: acceptable performance").
ACCEPTABLE = -4.0


@claim_check("fg_actor_torch_critic_fails", "§5.1, Fig. 1a")
def fg_actor_torch_critic_fails(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "Interestingly, the variant with a BNN as actor and a normal NN as
    critic does not improve to an acceptable level" (the actor "runs away" from the critic).

    Acceptable is the Pendulum level :data:`ACCEPTABLE` (-4): consistent when the FG actor
    with the PyTorch critic never reaches it while the FG pair does; inconclusive when
    neither does."""
    claim = "FG actor, PyTorch critic never reaches an acceptable -4 on Pendulum"
    return [
        never_reaches(
            ctx,
            claim,
            "not acceptable",
            ACCEPTABLE,
            (FG_TORCH, "FG actor, PyTorch critic"),
            (FG_FG, "FG pair"),
        )
    ]


@claim_check("torch_actor_same_level", "§5.1, Fig. 1a")
def torch_actor_same_level(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a, of the PyTorch actor with the FG critic: "the training is still very
    stable, maxing out at practically the same level as the option with both [FG-BNNs]".

    Read both ways (:func:`same_level`): the two final values at most :data:`COMPETITIVE`
    apart, above or below."""
    claim = "PyTorch actor, FG critic ends at the FG pair's level on Pendulum"
    return [same_level(ctx, claim, "same level", TORCH_FG, FG_FG)]


@claim_check("torch_pair_less_stable", "§5.1, Fig. 1a")
def torch_pair_less_stable(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "If standard NNs are used for both actor and critic, the training gets
    significantly slower and less stable" (the speed: :func:`pendulum_fg_faster`).

    Instability is the largest drop of the median curve below its running maximum
    (:func:`largest_drop`, the measure of App. D's stability claims); consistent when the
    PyTorch pair's is larger than the FG pair's."""
    claim, paper = (
        "PyTorch actor and critic less stable than the FG pair on Pendulum",
        "less stable",
    )
    return [less_stable(ctx, claim, paper, (TORCH_TORCH, "PyTorch"), (FG_FG, "FG"))]


# --- §5.2, Fig. 1b: uncertainty-driven against fixed-std exploration ------------------------


@claim_check("uncertainty_exploration_faster", "§5.2, Fig. 1b")
def uncertainty_exploration_faster(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.2, Fig. 1b: "learning speed is clearly better if the uncertainties are used for
    exploration. Nevertheless, BNNs still outperform normal NNs when no uncertainty-driven
    exploration happens."

    Two rows, each by the env steps until the median curve first reaches -3 (the measure of
    §5.1's speed claims, :func:`faster`): BA2C before BA2C with fixed std; BA2C with fixed
    std before the PyTorch actor and critic (which explore with a fixed std too)."""
    return [
        first_to(ctx, claim, paper, -3.0, (a, a.name), (b, b.name))
        for claim, paper, a, b in (
            (
                "BA2C reaches -3 on Pendulum before BA2C with fixed std",
                "uncertainty faster",
                FG_FG,
                FIXED_STD,
            ),
            (
                "BA2C with fixed std reaches -3 on Pendulum before PyTorch",
                "BNNs still faster",
                FIXED_STD,
                TORCH_TORCH,
            ),
        )
    ]


# --- §5.3, Fig. 1c: IVON ------------------------------------------------------------------------


@claim_check("ivon_does_not_improve", "§5.3, Fig. 1c")
def ivon_does_not_improve(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.3, Fig. 1c: "With IVON for actor and critic, [...] the algorithm does not improve
    for Pendulum."

    The measure of §5.4's "barely improves" (:func:`improvement`): consistent when the IVON
    pair's improvement on its untrained level is below :data:`BARELY` of the FG pair's;
    inconclusive when the FG pair did not improve either."""
    claim = "IVON actor and critic barely improve on Pendulum"
    return [barely(ctx, claim, "no improvement", IVON_IVON)]

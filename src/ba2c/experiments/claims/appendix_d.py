"""The claims of the paper's App. D (Figs. 2-8): BA2C's hyperparameters on Pendulum."""

from __future__ import annotations

import numpy as np

from ..stats import median_curve, steps_to_level
from .base import (
    INCONCLUSIVE,
    IVON_IVON,
    ClaimContext,
    ClaimRow,
    Role,
    claim_check,
    setting,
)
from .measures import (
    best_of,
    decide,
    less_stable,
    never_reaches,
    present,
    probability,
    same_level,
    steps_k,
)

ALPHAS = (0.03, 0.04, 0.05, 0.06, 0.07)


@claim_check("alpha_speed", "App. D, Fig. 2")
def alpha_speed(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 2: "A lower learning rate tends to lead to slower learning, while the
    highest learning rate showed the highest initial training speed."

    Initial speed: the mean of the median curve over the first quarter of the run. Consistent
    when alpha 0.07 has the highest of the alphas that ran and 0.03 is below 0.05."""
    claim, paper = "higher alpha learns faster early on Pendulum (0.07 fastest)", "0.07 fastest"
    roles = [setting(f"alpha {a}", "alpha", a) for a in ALPHAS]
    missing = ctx.missing(roles[0], roles[2], roles[-1])
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    ran = present(ctx, roles)
    quarters = [ctx.curves(r)[:, ctx.steps(r) <= ctx.steps(r)[-1] / 4] for r in ran]
    names = [r.name for r in ran]

    def holds(*curves: np.ndarray) -> bool:
        speed = dict(zip(names, (float(median_curve(c).mean()) for c in curves), strict=True))
        return (
            max(speed, key=speed.get) == "alpha 0.07" and speed["alpha 0.03"] < speed["alpha 0.05"]
        )

    speed = {n: float(median_curve(c).mean()) for n, c in zip(names, quarters, strict=True)}
    p = probability(holds, *quarters)
    measured = "mean of the first quarter: " + ", ".join(f"{k} {v:.2f}" for k, v in speed.items())
    return [ctx.row(claim, paper, measured, decide(p), p)]


@claim_check("alpha_007_less_stable", "App. D, Fig. 2")
def alpha_007_less_stable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 2: "the learning curves with a learning rate of 0.07 already tend to be
    more instable. This justifies our selection of 0.05".

    Instability is measured as the largest drop of the median curve below its running
    maximum (:func:`largest_drop`); consistent when alpha 0.07's is larger than 0.05's."""
    claim, paper = "alpha 0.07 less stable than 0.05 on Pendulum", "0.07 more instable"
    a, b = setting("alpha 0.07", "alpha", 0.07), setting("alpha 0.05", "alpha", 0.05)
    return [less_stable(ctx, claim, paper, (a, "0.07"), (b, "0.05"))]


def _decay(d: float) -> Role:
    return setting(f"decay {d}" if d < 1 else "no decay", "lr_decay", d)


@claim_check("decay_0999_best", "App. D, Fig. 3")
def decay_0999_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 3: "Our standard parameter of 0.999 performs great in these experiments."

    Consistent when decay 0.999's final value is within :data:`NEAR_BEST` of the best
    decay's (0.99, 0.9999, none)."""
    return best_of(
        ctx,
        "learning-rate decay 0.999 ends best on Pendulum",
        "0.999 best",
        _decay(0.999),
        [_decay(d) for d in (0.99, 0.9999, 1.0)],
    )


@claim_check("decay_099_fails", "App. D, Fig. 3")
def decay_099_fails(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 3: "If the learning rate is decreased faster, the initial learning rate
    will be too small, and no acceptable performance can be achieved."

    Acceptable is the Pendulum level -4 of the steps-to-level tables: consistent when decay
    0.99's median curve never reaches -4 while decay 0.999's does; inconclusive when
    neither does."""
    claim, paper = "learning-rate decay 0.99 never reaches an acceptable -4 on Pendulum", "fails"
    pair = ((_decay(0.99), "0.99"), (_decay(0.999), "0.999"))
    return [never_reaches(ctx, claim, paper, -4.0, *pair)]


@claim_check("no_decay_unstable", "App. D, Fig. 3")
def no_decay_unstable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 3: "the algorithm gets problems with stability if the learning rate
    remains unchanged, especially during later phases of training."

    Instability: the largest drop of the median curve (:func:`largest_drop`) over the second
    half of the run; consistent when the constant learning rate's is larger than decay
    0.999's."""
    claim, paper = "a constant learning rate is less stable late on Pendulum", "unstable late"
    pair = ((_decay(1.0), "no decay"), (_decay(0.999), "0.999"))
    return [less_stable(ctx, claim, paper, *pair, late=True, what="largest late drop")]


LEARNING_RATES = (1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.03, 0.1, 0.3, 1.0)


@claim_check("adam_lr_0003_best", "App. D, Fig. 4", ("seeds", "R-2"))
def adam_lr_0003_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 4: "the chosen 0.003 clearly gives the best performance" (PyTorch actor
    and critic trained by Adam, learning rates 1e-4..1).

    "Clearly the best" is strict: consistent when Adam lr 0.003 has the highest final value
    of the learning rates that ran."""
    claim, paper = "Adam lr 0.003 ends best for PyTorch actor and critic on Pendulum", "0.003 best"

    def role(lr: float) -> Role:
        return setting(f"Adam lr {lr:g}", "torch_lr", lr, actor="torch", critic="torch")

    best, others = role(3e-3), [role(lr) for lr in LEARNING_RATES if lr != 3e-3]
    return best_of(ctx, claim, paper, best, others, near=0.0)


@claim_check("ivon_no_lr_works", "App. D, Fig. 5", ("seeds", "R-2"))
def ivon_no_lr_works(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 5: "no learning rate worked for IVON on Pendulum" (§5.3: "the algorithm
    does not improve for Pendulum").

    Working is reaching the acceptable Pendulum level -4: consistent when no IVON variant's
    median curve reaches it; inconclusive when no IVON variant ran."""
    claim, paper = "no IVON learning rate reaches -4 on Pendulum", "none works"
    ran = [e for e in ctx.labels if IVON_IVON.matches(e) and ctx.env in e.curves]
    if not ran:
        return [ctx.row(claim, paper, f"no IVON variant run on {ctx.env}", INCONCLUSIVE)]
    hits = [(e.label, steps_to_level(e.curves[ctx.env], -4.0, e.steps_of(ctx.env))) for e in ran]
    working = [f"{label} at {steps_k(s, 0)}" for label, s in hits if s is not None]
    measured = "reached -4: " + (", ".join(working) if working else f"none of {len(ran)}")
    where = [ctx.read(e).steps_of(ctx.env) for e in ran]
    p = probability(
        lambda *curves: all(
            steps_to_level(c, -4.0, w) is None for c, w in zip(curves, where, strict=True)
        ),
        *(e.curves[ctx.env] for e in ran),
    )
    return [ctx.row(claim, paper, measured, decide(p), p)]


@claim_check("advantage_norm_no_difference", "App. D, Fig. 6", ("seeds", "R-2"))
def advantage_norm_no_difference(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 6: "We analyzed the impact of this normalization on Pendulum and found no
    significant difference, when the rest of the configuration stays the same."

    No significant difference, read both ways (:func:`same_level`): the final values of
    normalised and raw advantages at most :data:`COMPETITIVE` apart (a fixed tolerance: one
    that grew with the seeds' spread would make a noisier pair easier to call the same)."""
    claim, paper = "advantage normalisation makes no significant difference on Pendulum", "same"
    norm = setting("normalised advantages", "normalize_advantages", True)
    raw = setting("raw advantages", "normalize_advantages", False)
    return [same_level(ctx, claim, paper, norm, raw)]


@claim_check("beta_actor_005_best", "App. D, Fig. 7", ("seeds", "exploration"))
def beta_actor_005_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 7: "We tested a few parameters [...] higher and lower, and found that the
    standard selection [beta_actor 0.05] works best."

    Consistent when beta_actor 0.05's final value is within :data:`NEAR_BEST` of the best."""
    return best_of(
        ctx,
        "beta_actor 0.05 ends best on Pendulum",
        "0.05 best",
        setting("beta_actor 0.05", "beta_actor", 0.05),
        [setting(f"beta_actor {b}", "beta_actor", b) for b in (0.025, 0.03, 0.04, 0.06, 0.07)],
    )


@claim_check("expansion_4_good", "App. D, Fig. 8", ("seeds", "exploration"))
def expansion_4_good(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 8: "The standard choice of 4.0 is not backed by theoretic findings, but by
    empiric results. Figure 8 shows a few different selections of this parameter around 4.0."

    Consistent when expansion 4.0's final value is within :data:`NEAR_BEST` of the best."""
    return best_of(
        ctx,
        "expansion 4.0 ends near the best on Pendulum",
        "4.0 (empirical)",
        setting("expansion 4.0", "expansion", 4.0),
        [setting(f"expansion {e}", "expansion", e) for e in (3.0, 3.5, 4.5, 5.0)],
    )

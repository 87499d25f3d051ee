"""The claims of the paper's App. D (Figs. 2-8): BA2C's hyperparameters on Pendulum."""

from __future__ import annotations

import numpy as np

from ..stats import median_curve, steps_to_level
from .base import (
    CONSISTENT,
    INCONCLUSIVE,
    IVON_IVON,
    NOT_CONSISTENT,
    ClaimContext,
    ClaimRow,
    Role,
    claim_check,
    setting,
)
from .measures import (
    COMPETITIVE,
    best_of,
    final,
    finals,
    largest_drop,
    less_stable,
    present,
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
    speed = {}
    for role in present(ctx, roles):
        curves, steps = ctx.curves(role), ctx.steps(role)
        speed[role.name] = float(median_curve(curves)[steps <= steps[-1] / 4].mean())
    ok = max(speed, key=speed.get) == "alpha 0.07" and speed["alpha 0.03"] < speed["alpha 0.05"]
    measured = "mean of the first quarter: " + ", ".join(f"{k} {v:.2f}" for k, v in speed.items())
    return [ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT)]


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
    fast, standard = _decay(0.99), _decay(0.999)
    missing = ctx.missing(fast, standard)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    (f, fl), (s, sl) = ctx.reached(fast, -4.0), ctx.reached(standard, -4.0)
    measured = f"-4 reached: 0.99 {steps_k(f, fl)}, 0.999 {steps_k(s, sl)}"
    verdict = NOT_CONSISTENT if f is not None else INCONCLUSIVE if s is None else CONSISTENT
    return [ctx.row(claim, paper, measured, verdict)]


@claim_check("no_decay_unstable", "App. D, Fig. 3")
def no_decay_unstable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 3: "the algorithm gets problems with stability if the learning rate
    remains unchanged, especially during later phases of training."

    Instability: the largest drop of the median curve (:func:`largest_drop`) over the second
    half of the run; consistent when the constant learning rate's is larger than decay
    0.999's."""
    claim, paper = "a constant learning rate is less stable late on Pendulum", "unstable late"
    const, standard = _decay(1.0), _decay(0.999)
    missing = ctx.missing(const, standard)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    drops = []
    for role in (const, standard):
        curves = ctx.curves(role)
        drops.append(largest_drop(curves[:, curves.shape[1] // 2 :]))
    measured = f"largest late drop: no decay {drops[0]:.2f}, 0.999 {drops[1]:.2f}"
    return [ctx.row(claim, paper, measured, CONSISTENT if drops[0] > drops[1] else NOT_CONSISTENT)]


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
    missing, ran = ctx.missing(best), present(ctx, others)
    if missing or not ran:
        return [ctx.row(claim, paper, missing or f"no other rate run on {ctx.env}", INCONCLUSIVE)]
    values = {r.name: final(ctx.curves(r)) for r in (best, *ran)}
    top = max(values, key=values.get)
    measured = f"0.003 {values[best.name]:.2f}, best {top} {values[top]:.2f}"
    return [ctx.row(claim, paper, measured, CONSISTENT if top == best.name else NOT_CONSISTENT)]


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
    return [ctx.row(claim, paper, measured, NOT_CONSISTENT if working else CONSISTENT)]


@claim_check("advantage_norm_no_difference", "App. D, Fig. 6", ("seeds", "R-2"))
def advantage_norm_no_difference(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 6: "We analyzed the impact of this normalization on Pendulum and found no
    significant difference, when the rest of the configuration stays the same."

    No significant difference: the final values of normalised and raw advantages differ by
    at most the larger of the two spreads between seeds (standard deviation of the seeds'
    final values) or :data:`COMPETITIVE`, whichever is larger."""
    claim, paper = "advantage normalisation makes no significant difference on Pendulum", "same"
    norm = setting("normalised advantages", "normalize_advantages", True)
    raw = setting("raw advantages", "normalize_advantages", False)
    missing = ctx.missing(norm, raw)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    fn, fr = finals(ctx.curves(norm)), finals(ctx.curves(raw))
    bound = max(float(fn.std()), float(fr.std()), COMPETITIVE)
    diff = float(np.median(fn) - np.median(fr))
    measured = f"normalised - raw {diff:+.2f} (tolerance {bound:.2f})"
    return [ctx.row(claim, paper, measured, CONSISTENT if abs(diff) <= bound else NOT_CONSISTENT)]


@claim_check("beta_actor_005_best", "App. D, Fig. 7")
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


@claim_check("expansion_4_good", "App. D, Fig. 8")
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

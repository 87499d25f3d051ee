"""Beyond the paper: BOAC against SB3's SAC and BA2C (docs/offpolicy.md §8)."""

from __future__ import annotations

import numpy as np

from ..stats import median_value_at
from .base import (
    FG_FG,
    INCONCLUSIVE,
    PENDULUM,
    ClaimContext,
    ClaimRow,
    Role,
    claim_check,
)
from .measures import (
    decide,
    finals,
    first_to,
    probability,
)
from .presets import boac_preset, preset_name

BOAC_ROLE = Role("BOAC", "boac")
SAC = Role("SB3 SAC", "sb3_sac")
#: The level of each environment of ``offpolicy`` that BOAC must reach before BA2C: -2 on
#: Pendulum (docs/offpolicy.md §8), the steps-to-level table's level elsewhere.
OFFPOLICY_LEVELS = {PENDULUM: -2.0, "InvertedPendulum-v5": 0.95, "HalfCheetah-v5": 0.5}
#: "Ahead of SAC early": the median curves compared at this env step.
EARLY_STEP = 10_000


def _offpolicy_envs(ctx: ClaimContext) -> list[str]:
    """The environments of :data:`OFFPOLICY_LEVELS` that the experiment ran (all of them
    when it ran none, so that each says it is missing)."""
    ran = {env for entry in ctx.labels for env in entry.curves}
    return [env for env in OFFPOLICY_LEVELS if env in ran] or list(OFFPOLICY_LEVELS)


@claim_check("boac_before_ba2c", "docs/offpolicy.md §8", ("goal",))
def boac_before_ba2c(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/offpolicy.md §8, BOAC's requirement: "BOAC's median reaches -2 before BA2C's"
    (with replay it needs fewer samples than on-policy BA2C), here on every environment of
    the grid. One row per environment: consistent when BOAC's median curve reaches the level of
    :data:`OFFPOLICY_LEVELS` first (:func:`faster`; inconclusive when neither does)."""
    rows = []
    for env in _offpolicy_envs(ctx):
        here, level = ctx.on(env), OFFPOLICY_LEVELS[env]
        claim = f"BOAC reaches {level:g} on {env} before BA2C"
        missing = here.missing(BOAC_ROLE, FG_FG)
        if missing:
            rows.append(here.row(claim, "fewer samples", missing, INCONCLUSIVE))
            continue
        pair = ((BOAC_ROLE, "BOAC"), (FG_FG, "BA2C"))
        rows.append(first_to(here, claim, "fewer samples", level, *pair))
    return rows


@claim_check("boac_vs_sac", "docs/offpolicy.md §8", ("goal",))
def boac_vs_sac(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/offpolicy.md §8, BOAC's goal against SB3's SAC: "ahead of SB3 SAC at 10k", and
    here also not behind it at the end. Two rows per environment: BOAC's median curve at
    :data:`EARLY_STEP` env steps at least SAC's; BOAC's final value (:func:`final`) at
    least SAC's. Either verdict is a finding:
    "not consistent" says where SAC is better."""
    rows = []
    # a preset's grid names its BOAC by the preset (the role is found by the algorithm)
    boac = boac_preset(ctx) if preset_name(ctx, "boac") else BOAC_ROLE
    for env in _offpolicy_envs(ctx):
        here = ctx.on(env)
        early = f"{boac.name} at or above SB3 SAC at {EARLY_STEP // 1000}k steps on {env}"
        late = f"{boac.name} ends at or above SB3 SAC on {env}"
        missing = here.missing(boac, SAC)
        if missing:
            rows += [here.row(claim, "goal", missing, INCONCLUSIVE) for claim in (early, late)]
            continue
        cb, cs = here.curves(boac), here.curves(SAC)
        wb, ws = here.steps(boac), here.steps(SAC)
        b = median_value_at(cb, EARLY_STEP, wb, True)
        s = median_value_at(cs, EARLY_STEP, ws, True)
        if b is None or s is None:
            rows.append(here.row(early, "goal", "runs shorter than the step", INCONCLUSIVE))
        else:
            p = probability(
                lambda x, y, wb=wb, ws=ws: (
                    median_value_at(x, EARLY_STEP, wb, True)
                    >= median_value_at(y, EARLY_STEP, ws, True)
                ),
                cb,
                cs,
            )
            measured = f"{boac.name} {b:.3f}, SAC {s:.3f}"
            rows.append(here.row(early, "goal", measured, decide(p), p))
        # three decimals: near a task's maximum reward (InvertedPendulum's 1 per step) the
        # two differ in the third
        xb, xs = finals(cb), finals(cs)
        p = probability(lambda x, y: np.median(x) >= np.median(y), xb, xs)
        b, s = float(np.median(xb)), float(np.median(xs))
        rows.append(here.row(late, "goal", f"{boac.name} {b:.3f}, SAC {s:.3f}", decide(p), p))
    return rows

"""Beyond the paper: the presets' bars (docs/presets.md §4), judged on their reported grids.

The BA2C preset against SB3 PPO at the end and against the paper's BA2C at 25.6k steps on
each environment, and its HalfCheetah level; the BOAC preset's HalfCheetah level (its
comparisons with SAC are :mod:`.offpolicy`'s ``boac_vs_sac``). Levels are IQMs over seeds,
as the bars are stated; the verdicts are the bootstrap probability that the bar holds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..stats import iqm
from .base import (
    FG_FG,
    INCONCLUSIVE,
    SB3,
    ClaimContext,
    ClaimRow,
    Role,
    claim_check,
)
from .measures import decide, finals, probability

#: The preset judged where an experiment names none among its variants (its rows then
#: say what is missing); each preset's own grid is judged on its own preset
#: (:func:`ba2c_preset`).
PRESET = "tuned"
#: The environments of the BA2C preset's bars, the step of its start bar, the level of its
#: HalfCheetah bar (also BOAC's, at the end of its 50k steps).
EARLY_STEP = 25_600
HALFCHEETAH = "HalfCheetah-v5"
HALFCHEETAH_LEVEL = 0.5
#: "At or above" a reference counts a tie: within this fraction of its size plus
#: :data:`TIE_ABSOLUTE` (a final of -0.001 against SB3's -0.000 on MountainCar is a tie).
TIE_RELATIVE = 0.005
TIE_ABSOLUTE = 0.002


def tie_or_above(value: float, reference: float) -> bool:
    """``value`` at or above ``reference``, or within the tie margin below it."""
    return value >= reference - (TIE_RELATIVE * abs(reference) + TIE_ABSOLUTE)


def values_at(curves: np.ndarray, steps: np.ndarray, step: int) -> np.ndarray:
    """Each seed's curve at the last kept env step at or before ``step``."""
    return curves[:, np.flatnonzero(steps <= step)[-1]]


def preset_name(ctx: ClaimContext, algorithm: str) -> str | None:
    """The preset of the experiment's first ``algorithm`` variant that names one (its
    ``preset`` override), None if none does."""
    for entry in ctx.labels:
        name = entry.overrides.get("preset")
        if entry.algorithm == algorithm and name is not None:
            return str(name)
    return None


def ba2c_preset(ctx: ClaimContext) -> Role:
    """The role of the experiment's BA2C preset variant (:data:`PRESET` if it has none)."""
    name = preset_name(ctx, "ba2c") or PRESET
    return Role(f"BA2C, preset {name}", settings=(("preset", name),))


def boac_preset(ctx: ClaimContext) -> Role:
    """The role of the experiment's BOAC variant, named after its preset (any BOAC variant
    plays it, as BOAC's roles are found by the algorithm alone)."""
    return Role(f"BOAC, preset {preset_name(ctx, 'boac') or PRESET}", "boac")


def _environments(ctx: ClaimContext, role: Role) -> list[str]:
    """The environments ``role`` ran in this experiment (sorted; none: the experiment's
    own, so that each says what is missing)."""
    entry = ctx.entry(role)
    return sorted(entry.curves) if entry is not None and entry.curves else [ctx.env]


def _iqm_bar(
    ctx: ClaimContext,
    claim: str,
    bar: str,
    a: Role,
    b: Role,
    measure: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> ClaimRow:
    """``a``'s IQM of ``measure`` (per seed, from curves and steps) at or above ``b``'s
    (:func:`tie_or_above`), decided by the probability over resampled seeds."""
    missing = ctx.missing(a, b)
    if missing:
        return ctx.row(claim, bar, missing, INCONCLUSIVE)
    xa = measure(ctx.curves(a), ctx.steps(a))
    xb = measure(ctx.curves(b), ctx.steps(b))
    p = probability(lambda x, y: tie_or_above(iqm(x), iqm(y)), xa, xb)
    measured = f"{ctx.name(a)} {iqm(xa):.3f}, {ctx.name(b)} {iqm(xb):.3f}"
    return ctx.row(claim, bar, measured, decide(p), p)


def _final_values(curves: np.ndarray, steps: np.ndarray) -> np.ndarray:
    return finals(curves)


def _early_values(curves: np.ndarray, steps: np.ndarray) -> np.ndarray:
    return values_at(curves, steps, EARLY_STEP)


@claim_check("preset_vs_ppo", "docs/presets.md §4", ("goal",))
def preset_vs_ppo(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/presets.md §4, the BA2C preset's first bar: "at or above SB3 PPO on at least 4 of
    the 8 environments" (IQM final over seeds; a tie: within 0.5% of |SB3| + 0.002). One
    row per environment the preset ran."""
    preset = ba2c_preset(ctx)
    return [
        _iqm_bar(
            ctx.on(env),
            f"the BA2C preset ends at or above SB3 PPO on {env}",
            "at or above on 4 of 8",
            preset,
            SB3,
            _final_values,
        )
        for env in _environments(ctx, preset)
    ]


@claim_check("preset_keeps_start", "docs/presets.md §4", ("goal",))
def preset_keeps_start(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/presets.md §4, the BA2C preset's start: "keeps the paper BA2C's level at 25.6k on
    at least 6 of 8" (IQM over seeds of the curve at 25.6k env steps, the same tie rule as
    :func:`preset_vs_ppo`). One row per environment the preset ran."""
    preset = ba2c_preset(ctx)
    return [
        _iqm_bar(
            ctx.on(env),
            f"the BA2C preset at or above the paper's BA2C at 25.6k on {env}",
            "at or above on 6 of 8",
            preset,
            FG_FG,
            _early_values,
        )
        for env in _environments(ctx, preset)
    ]


def _halfcheetah_row(ctx: ClaimContext, role: Role, steps: str) -> ClaimRow:
    here = ctx.on(HALFCHEETAH)
    claim = f"{role.name} ends at {HALFCHEETAH_LEVEL:g} or above on {HALFCHEETAH} ({steps})"
    bar = f">= {HALFCHEETAH_LEVEL:g}"
    missing = here.missing(role)
    if missing:
        return here.row(claim, bar, missing, INCONCLUSIVE)
    values = finals(here.curves(role))
    p = probability(lambda x: iqm(x) >= HALFCHEETAH_LEVEL, values)
    return here.row(claim, bar, f"IQM {iqm(values):.3f}", decide(p), p)


@claim_check("preset_halfcheetah", "docs/presets.md §4", ("goal",))
def preset_halfcheetah(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/presets.md §4, the bars on HalfCheetah: "the BA2C preset ends >= 0.5 at 256k" and
    "the BOAC preset ends >= 0.5 at 50k" (IQM final over seeds). One row for whichever
    preset the experiment ran."""
    rows = []
    ba2c, boac = ba2c_preset(ctx), boac_preset(ctx)
    if ctx.entry(ba2c) is not None:
        rows.append(_halfcheetah_row(ctx, ba2c, "256k steps"))
    if ctx.entry(boac) is not None:
        rows.append(_halfcheetah_row(ctx, boac, "50k steps"))
    return rows or [
        ctx.row("a preset ends >= 0.5 on HalfCheetah", ">= 0.5", "no preset run", INCONCLUSIVE)
    ]

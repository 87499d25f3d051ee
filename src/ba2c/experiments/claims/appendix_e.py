"""The claims of the paper's App. E (Fig. 9): the actor/critic combinations over 640k steps."""

from __future__ import annotations

from .base import (
    FG_FG,
    TORCH_FG,
    TORCH_TORCH,
    ClaimContext,
    ClaimRow,
    claim_check,
)
from .measures import (
    COMPETITIVE,
    above,
)

# --- App. E, Fig. 9 -----------------------------------------------------------------------------


@claim_check("torch_pair_catches_up", "App. E, Fig. 9", ("seeds", "R-2"))
def torch_pair_catches_up(ctx: ClaimContext) -> list[ClaimRow]:
    """App. E, Fig. 9: the curves over 640,000 samples "illustrate the ability of the
    combination with two PyTorch networks to achieve competitive performance when more steps
    are granted" (§5.1: "eventually reaching the same performance on a longer training
    horizon").

    Consistent when the PyTorch pair's final value is at most :data:`COMPETITIVE` below the
    FG pair's."""
    return [
        above(
            ctx,
            "PyTorch actor and critic end competitive with FG on Pendulum",
            "competitive",
            TORCH_TORCH,
            FG_FG,
            COMPETITIVE,
        )
    ]


@claim_check("normal_actor_better_asymptote", "§5.1; App. E, Fig. 9", ("seeds", "R-2"))
def normal_actor_better_asymptote(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1: "Notably, variants with a normal actor have a better asymptotic performance.
    They outperform the Bayesian variant at a certain point, but take longer to achieve this
    performance" (the 640k-step runs of App. E, Fig. 9, show the asymptote).

    One row per PyTorch-actor variant (FG and PyTorch critic): consistent when its final
    value is above the FG pair's."""
    return [
        above(
            ctx, f"{role.name} ends above the FG pair on Pendulum", "better asymptote", role, FG_FG
        )
        for role in (TORCH_FG, TORCH_TORCH)
    ]

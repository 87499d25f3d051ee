"""The paper's claims as named checks, run by the report for the experiments that name them.

An :class:`~ba2c.experiments.specs.ExperimentSpec` lists the claims it tests by name
(``claims = (...)``; a user's TOML/JSON spec file may carry ``claims = [...]`` too). Each
name is one small check function in :data:`CLAIMS`, documented with the paper's statement
and where the paper makes it. A check gets the experiment's collected results and returns
one or more :class:`ClaimRow`\\ s ``(claim, paper, measured, verdict)`` (:func:`run_claims`
adds the claim's place in the paper to ``paper`` and, as ``bearing``, the documented
differences between these runs and the paper's that bear on it, :data:`DIFFERENCES`: the
report gives them beside each claim the runs contradict); the verdict is always one of
:data:`VERDICTS`:

- ``"consistent"``: the measured numbers agree with the statement (within the documented
  tolerance);
- ``"not consistent"``: they contradict it;
- ``"inconclusive"``: the runs cannot decide it — a configuration was not run, or a level
  was never reached within a run too short for that to contradict the statement. The
  measured column then says what is missing.

The checks read the runs as the report keeps them (:class:`ba2c.run_folder.RunData`):
curves every 256 env steps (steps to a level exact to 256 steps), the mean reward of each
run's first 2,000 steps from its record, the critic's MSE from its per-bin means.

The §5 and App. D-E claims are Pendulum claims; the App. F claims name their environment
(a check reads that environment's curves; not in the grid: inconclusive). A check finds
the configurations it compares by what they are (algorithm, actor and critic, config
settings, see :class:`Role`), not by their labels, so a user's grid with other labels can
name them too. Where the paper is qualitative ("less stable", "works best"), the check's
docstring defines the measure and the tolerance.
"""

from __future__ import annotations

from ...run_folder import INITIAL_STEPS

# the checks register themselves on import, in the paper's order (isort would sort them)
# isort: off
from . import section5, appendix_d, appendix_e, appendix_f, offpolicy, presets  # noqa: F401

# isort: on
from .base import (
    CLAIMS,
    CONSISTENT,
    DIFFERENCES,
    INCONCLUSIVE,
    NOT_CONSISTENT,
    PENDULUM,
    VERDICTS,
    Claim,
    ClaimContext,
    ClaimRow,
    LabelResult,
    Role,
    check_claim_names,
    claim_check,
    judge_report,
    merge_rows,
    run_claims,
)
from .measures import BARELY, COMPETITIVE, FINAL_FRACTION, NEAR_BEST, critic_mse, final, finals

__all__ = [
    "BARELY",
    "CLAIMS",
    "COMPETITIVE",
    "CONSISTENT",
    "DIFFERENCES",
    "FINAL_FRACTION",
    "INCONCLUSIVE",
    "INITIAL_STEPS",
    "NEAR_BEST",
    "NOT_CONSISTENT",
    "PENDULUM",
    "VERDICTS",
    "Claim",
    "ClaimContext",
    "ClaimRow",
    "LabelResult",
    "Role",
    "check_claim_names",
    "claim_check",
    "critic_mse",
    "final",
    "finals",
    "judge_report",
    "merge_rows",
    "run_claims",
]

"""The paper's claims as named checks, run by the report for the experiments that name them.

An :class:`~ba2c.experiments.specs.ExperimentSpec` lists the claims it tests by name
(``claims = (...)``; a user's TOML/JSON spec file may carry ``claims = [...]`` too). Each
name is one small check function in :data:`CLAIMS`, documented with the paper's statement
and where the paper makes it. A check gets the experiment's collected results and returns
one or more :class:`ClaimRow`\\ s ``(claim, paper, measured, verdict)`` (:func:`run_claims`
adds the claim's place in the paper to ``paper``); the verdict is always one of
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

Claims are Pendulum claims (the paper states its numbers for Pendulum only). A check finds
the configurations it compares by what they are (algorithm, actor and critic, see
:class:`Role`), not by their labels, so a user's grid with other labels can name them too.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..agent.curve import base_case
from ..run_folder import DATA_METRICS, INITIAL_STEPS, RunData, initial_reward
from .stats import steps_to_level

if TYPE_CHECKING:
    from .report import LabelResult

PENDULUM = "Pendulum-v1"
CONSISTENT, NOT_CONSISTENT, INCONCLUSIVE = "consistent", "not consistent", "inconclusive"
VERDICTS = (CONSISTENT, NOT_CONSISTENT, INCONCLUSIVE)

# INITIAL_STEPS (from ba2c.run_folder): the untrained policy's level is the mean reward over
# a run's first 2,000 env steps (10 episodes of Pendulum), kept in each run's record; the
# curve's base case is a fixed number instead.
CRITIC_MSE = DATA_METRICS[0]
#: "Barely improves": less than this fraction of BA2C's improvement over the same steps.
BARELY = 0.25


class ClaimRow(NamedTuple):
    """One line of the claims table."""

    claim: str
    """``"<experiment>: <what is checked>"``."""
    paper: str
    """What the paper reports, and where."""
    measured: str
    """What these runs measured, or what is missing."""
    verdict: str
    """One of :data:`VERDICTS`."""


@dataclass(frozen=True)
class Role:
    """A configuration a claim compares, found among an experiment's variants by its
    algorithm and (for BA2C) its actor and critic approximators."""

    name: str
    algorithm: str = "ba2c"
    actor: str = "fg"
    critic: str = "fg"

    def matches(self, entry: LabelResult) -> bool:
        if entry.algorithm != self.algorithm:
            return False
        return self.algorithm != "ba2c" or (
            entry.overrides.get("actor", "fg"),
            entry.overrides.get("critic", "fg"),
        ) == (self.actor, self.critic)


FG_FG = Role("BA2C (FG actor, FG critic)")
TORCH_FG = Role("PyTorch actor, FG critic", actor="torch")
TORCH_TORCH = Role("PyTorch actor, PyTorch critic", actor="torch", critic="torch")
SB3 = Role("SB3 PPO", "sb3")
RLLIB = Role("RLlib PPO", "rllib")
DOPAMINE = Role("Dopamine PPO", "dopamine")


@dataclass(frozen=True)
class ClaimContext:
    """What a check sees: one experiment's collected results (curves per label and
    environment, and the finished runs for their metrics)."""

    experiment: str
    labels: Sequence[LabelResult]
    env: str = PENDULUM

    def entry(self, role: Role) -> LabelResult | None:
        """The variant playing ``role``: of those that match, the one with the fewest other
        overrides (the plain configuration), the first in the spec on a tie."""
        matching = [e for e in self.labels if role.matches(e)]
        return min(
            matching, key=lambda e: len(set(e.overrides) - {"actor", "critic"}), default=None
        )

    def curves(self, role: Role) -> np.ndarray | None:
        """``(seeds, steps)`` curves of ``role`` on the claim's environment, if it ran."""
        entry = self.entry(role)
        return None if entry is None else entry.curves.get(self.env)

    def steps(self, role: Role) -> np.ndarray:
        """The env step of each column of :meth:`curves` (``role`` must have run)."""
        return self.entry(role).steps_of(self.env)

    def reached(self, role: Role, level: float) -> tuple[int | None, int]:
        """Env steps until ``role``'s median curve first reaches ``level`` (None: never)
        and the length of its runs (``role`` must have run)."""
        entry = self.entry(role)
        steps = entry.steps_of(self.env)
        return steps_to_level(entry.curves[self.env], level, steps), int(steps[-1])

    def missing(self, *roles: Role) -> str | None:
        """What keeps ``roles`` from being compared (None: all ran)."""
        problems = []
        for role in roles:
            entry = self.entry(role)
            if entry is None:
                problems.append(f"no {role.name} variant in {self.experiment}")
            elif self.env not in entry.curves:
                problems.append(f"{role.name} not run on {self.env}")
        return "; ".join(problems) or None

    def row(self, claim: str, paper: str, measured: str, verdict: str) -> ClaimRow:
        return ClaimRow(f"{self.experiment}: {claim}", paper, measured, verdict)


@dataclass(frozen=True)
class Claim:
    """A named check of one statement of the paper."""

    name: str
    where: str
    check: Callable[[ClaimContext], list[ClaimRow]]


CLAIMS: dict[str, Claim] = {}


def _claim(
    name: str, where: str
) -> Callable[[Callable[[ClaimContext], list[ClaimRow]]], Callable[[ClaimContext], list[ClaimRow]]]:
    def register(
        check: Callable[[ClaimContext], list[ClaimRow]],
    ) -> Callable[[ClaimContext], list[ClaimRow]]:
        CLAIMS[name] = Claim(name, where, check)
        return check

    return register


def check_claim_names(experiment: str, names: Iterable[str]) -> None:
    """Raise ValueError naming the first unknown (or repeated) claim and the known ones."""
    seen: set[str] = set()
    for name in names:
        if name not in CLAIMS:
            raise ValueError(
                f"experiment {experiment!r}: unknown claim {name!r}; known claims: "
                f"{', '.join(CLAIMS)}"
            )
        if name in seen:
            raise ValueError(f"experiment {experiment!r}: claim {name!r} is listed twice")
        seen.add(name)


def run_claims(
    experiment: str, names: Sequence[str], labels: Sequence[LabelResult]
) -> list[ClaimRow]:
    """The rows of the claims ``names`` (in that order) on one experiment's results."""
    check_claim_names(experiment, names)
    context = ClaimContext(experiment, labels)
    rows: list[ClaimRow] = []
    for name in names:
        claim = CLAIMS[name]
        rows += [row._replace(paper=f"{row.paper} ({claim.where})") for row in claim.check(context)]
    return rows


def critic_mse(records: Sequence[RunData]) -> float | None:
    """Mean over seeds of each run's mean over updates of the critic's MSE to its TD
    targets (BA2C runs; None when no run has it)."""
    values = [
        mean for mean in (record.metric_mean(CRITIC_MSE) for record in records) if mean is not None
    ]
    return float(np.mean(values)) if values else None


def _k(steps: int | None, length: int) -> str:
    """Env steps as ``"57k"``, or ``"never within 256k"``."""
    return f"never within {length / 1000:.0f}k" if steps is None else f"{steps / 1000:.0f}k"


def _within(steps: int | None, length: int, low: float, high: float) -> str:
    """Verdict of "the median reaches the level after ``low``..``high`` env steps"; a level
    never reached contradicts it only if the run lasted past ``high``."""
    if steps is None:
        return NOT_CONSISTENT if length >= high else INCONCLUSIVE
    return CONSISTENT if low <= steps <= high else NOT_CONSISTENT


def _faster(a: int | None, b: int | None) -> str:
    """Verdict of "A reaches the level before B" (steps, None: never within the run)."""
    if a is None:
        return INCONCLUSIVE if b is None else NOT_CONSISTENT
    return CONSISTENT if b is None or a < b else NOT_CONSISTENT


# --- §5.4, Fig. 1d: BA2C against the PPO libraries ---------------------------------------

#: BA2C's -3 "after ~80k": consistent up to 1.5 x 80k (reaching it sooner is consistent:
#: the claim is BA2C's early speed). SB3's "~160k": consistent from 100k to 1.5 x 160k.
BA2C_MINUS3_MAX = 120_000
SB3_MINUS3 = (100_000, 240_000)


@_claim("pendulum_minus3", "§5.4, Fig. 1d")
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
            rows.append(ctx.row(claim, f"{paper}", ctx.missing(role), INCONCLUSIVE))
            continue
        steps, length = ctx.reached(role, -3.0)
        rows.append(
            ctx.row(claim, f"{paper}", _k(steps, length), _within(steps, length, low, high))
        )
    return rows


@_claim("pendulum_minus4_ratio", "§5.4, Fig. 1d")
def pendulum_minus4_ratio(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "When looking at the level of -4, the advantage of BA2C is even stronger,
    where SB3 needs up to three times as many samples."

    Ratio of the env steps until SB3's and BA2C's median curves first reach -4; consistent
    when SB3 needs more (ratio > 1). If only BA2C reaches -4 the ratio is only bounded from
    below, which cannot place it against "up to 3x": inconclusive."""
    claim, paper = "at -4, SB3 PPO needs up to 3x BA2C's samples on Pendulum", "up to 3x"
    missing = ctx.missing(FG_FG, SB3)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    (b4, ba2c_length), (s4, sb3_length) = ctx.reached(FG_FG, -4.0), ctx.reached(SB3, -4.0)
    shown = f"(SB3 {_k(s4, sb3_length)} vs BA2C {_k(b4, ba2c_length)})"
    if b4 is None:
        verdict = INCONCLUSIVE if s4 is None else NOT_CONSISTENT
        return [ctx.row(claim, paper, f"BA2C never reaches -4 {shown}", verdict)]
    if s4 is None:
        return [ctx.row(claim, paper, f"> {sb3_length / b4:.1f}x {shown}", INCONCLUSIVE)]
    ratio = s4 / b4
    return [
        ctx.row(claim, paper, f"{ratio:.1f}x {shown}", CONSISTENT if ratio > 1 else NOT_CONSISTENT)
    ]


@_claim("sb3_wins_late", "§5.4, Fig. 1d")
def sb3_wins_late(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "However, in the later phase of training, SB3 outperforms our Bayesian
    Agent in terms of peak-performance."

    Consistent when SB3's median final curve value is above BA2C's."""
    claim, paper = "SB3 PPO wins late on Pendulum (higher curve at the end)", "SB3 > BA2C"
    missing = ctx.missing(FG_FG, SB3)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    fb, fs = np.median(ctx.curves(FG_FG)[:, -1]), np.median(ctx.curves(SB3)[:, -1])
    return [
        ctx.row(
            claim, paper, f"SB3 {fs:.2f}, BA2C {fb:.2f}", CONSISTENT if fs > fb else NOT_CONSISTENT
        )
    ]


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


@_claim("rllib_dopamine_flat", "§5.4, Fig. 1d")
def rllib_dopamine_flat(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "Ray RLlib and Dopamine mostly fail to improve compared to the initial
    level."

    One row per library: its improvement (median final curve value minus the untrained
    policy's level, see :func:`improvement`) is consistent with "barely" when it is below
    :data:`BARELY` of BA2C's improvement; inconclusive when BA2C itself did not improve."""
    rows = []
    for role, name in ((RLLIB, "RLlib"), (DOPAMINE, "Dopamine")):
        claim, paper = f"{name} PPO barely improves on Pendulum", "flat"
        missing = ctx.missing(role, FG_FG)
        if missing:
            rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
            continue
        rise, ba2c_rise = (
            improvement(ctx.entry(role), ctx.env),
            improvement(ctx.entry(FG_FG), ctx.env),
        )
        measured = (
            f"{rise:+.2f} reward per step vs its first {INITIAL_STEPS:,} steps "
            f"(BA2C {ba2c_rise:+.2f})"
        )
        verdict = (
            INCONCLUSIVE
            if ba2c_rise <= 0
            else CONSISTENT
            if rise < BARELY * ba2c_rise
            else NOT_CONSISTENT
        )
        rows.append(ctx.row(claim, paper, measured, verdict))
    return rows


# --- §5.1, Fig. 1a and App. E, Figs. 9-10: FG-BNN against PyTorch networks ----------------

#: "An order of magnitude": the PyTorch critics' MSE at least this many times the FG's.
MSE_FACTOR = 10.0


@_claim("critic_mse_lower", "§5.1; App. E, Fig. 10")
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
        ran = [e for e in entries if ctx.env in e.curves]
        mse = critic_mse([r for e in ran for r in e.records.get(ctx.env, [])])
        if not entries:
            problems.append(f"no {name}-critic variant in {ctx.experiment}")
        elif not ran:
            problems.append(f"{name}-critic variants not run on {ctx.env}")
        elif mse is None:
            problems.append(f"no critic MSE in the records of the {name}-critic runs")
        else:
            groups[critic] = mse
    if problems:
        return [ctx.row(claim, paper, "; ".join(problems), INCONCLUSIVE)]
    fg, torch = groups["fg"], groups["torch"]
    measured = f"FG {fg:.3g} vs PyTorch {torch:.3g} ({torch / fg:.1f}x)"
    if fg < torch < MSE_FACTOR * fg:
        measured += ", lower but not 10x"
    return [
        ctx.row(claim, paper, measured, CONSISTENT if torch >= MSE_FACTOR * fg else NOT_CONSISTENT)
    ]


@_claim("pendulum_fg_faster", "§5.1, Fig. 1a; App. E, Fig. 9")
def pendulum_fg_faster(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "Clearly, the agent improves its performance the fastest, if the factor
    graph NNs are used for both actor and critic (blue). [...] If standard NNs are used for
    both actor and critic, the training gets significantly slower and less stable (green)";
    App. E, Fig. 9 shows the same over 640k steps.

    Consistent when the FG actor and critic's median curve reaches -3 first (also when the
    PyTorch pair never does); inconclusive when neither reaches -3."""
    claim = "FG actor and critic reach -3 on Pendulum before PyTorch actor and critic"
    paper = "FG faster"
    missing = ctx.missing(FG_FG, TORCH_TORCH)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    (a, fg_length), (b, torch_length) = ctx.reached(FG_FG, -3.0), ctx.reached(TORCH_TORCH, -3.0)
    return [
        ctx.row(
            claim, paper, f"FG {_k(a, fg_length)}, PyTorch {_k(b, torch_length)}", _faster(a, b)
        )
    ]


#: "Around the double amount of samples": the ratio is consistent within 1.5..3. The band
#: is wide on purpose: -2 lies close to where the FG pair's curve levels off (about -1.8
#: at 256k), so with 5 seeds the step at which a median curve crosses it moves a lot.
TWICE = (1.5, 3.0)


@_claim("pendulum_torch_actor_twice", "§5.1, Fig. 1a")
def pendulum_torch_actor_twice(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "If the actor gets a normal NN instead, the learning gets significantly
    slower, taking around the double amount of samples to reach a level of -2 (yellow)" —
    the PyTorch actor with the FG critic against the FG actor with the FG critic.

    Env steps until each median curve first reaches -2 and their ratio (PyTorch actor /
    FG actor); consistent for a ratio in :data:`TWICE`. If only the FG actor reaches -2,
    the ratio is at least ``run length / FG steps``: not consistent if that bound is above
    3, else inconclusive; if neither reaches -2, inconclusive."""
    claim = (
        "PyTorch actor (FG critic) needs about twice the FG actor's samples to reach -2 on Pendulum"
    )
    paper = "~2x"
    missing = ctx.missing(FG_FG, TORCH_FG)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    (f, fg_length), (t, torch_length) = ctx.reached(FG_FG, -2.0), ctx.reached(TORCH_FG, -2.0)
    shown = f"(PyTorch actor {_k(t, torch_length)} vs FG {_k(f, fg_length)})"
    low, high = TWICE
    if f is None:
        verdict = INCONCLUSIVE if t is None else NOT_CONSISTENT
        return [ctx.row(claim, paper, f"FG actor never reaches -2 {shown}", verdict)]
    if t is None:
        bound = torch_length / f
        return [
            ctx.row(
                claim,
                paper,
                f"> {bound:.1f}x {shown}",
                NOT_CONSISTENT if bound > high else INCONCLUSIVE,
            )
        ]
    ratio = t / f
    return [
        ctx.row(
            claim,
            paper,
            f"{ratio:.1f}x {shown}",
            CONSISTENT if low <= ratio <= high else NOT_CONSISTENT,
        )
    ]

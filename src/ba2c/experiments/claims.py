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

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..agent.config import BA2CConfig
from ..agent.curve import base_case
from ..run_folder import DATA_METRICS, INITIAL_STEPS, RunData, initial_reward
from .stats import median_curve, median_value_at, steps_to_level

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
    bearing: tuple[str, ...] = ()
    """Keys of :data:`DIFFERENCES` that bear on the claim (set by :func:`run_claims`)."""


@dataclass(frozen=True)
class Role:
    """A configuration a claim compares, found among an experiment's variants by its
    algorithm and (for BA2C) its actor and critic approximators and ``settings``, config
    values it must have (given as overrides or the config's defaults)."""

    name: str
    algorithm: str = "ba2c"
    actor: str = "fg"
    critic: str = "fg"
    settings: tuple[tuple[str, Any], ...] = ()
    borrow: bool = False
    """When the experiment has no such variant, take it from another experiment of the same
    report that ran it on the claim's environment (the same configuration: the same runs,
    by their keys). For claims the paper makes across figures (Fig. 11(h) against Fig.
    14(h)'s SB3)."""

    def matches(self, entry: LabelResult) -> bool:
        if entry.algorithm != self.algorithm:
            return False
        if self.algorithm != "ba2c":
            return True
        if (entry.overrides.get("actor", "fg"), entry.overrides.get("critic", "fg")) != (
            self.actor,
            self.critic,
        ):
            return False
        return all(
            _same(entry.overrides.get(key, getattr(DEFAULTS, key)), value)
            for key, value in self.settings
        )


DEFAULTS = BA2CConfig()


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, int | float):
        return a == b
    return isinstance(b, int | float) and bool(np.isclose(a, b, rtol=1e-9, atol=0.0))


def setting(name: str, key: str, value: Any, actor: str = "fg", critic: str = "fg") -> Role:
    """The BA2C variant with config ``key`` at ``value``."""
    return Role(name, actor=actor, critic=critic, settings=((key, value),))


FG_FG = Role("BA2C (FG actor, FG critic)")
TORCH_FG = Role("PyTorch actor, FG critic", actor="torch")
TORCH_TORCH = Role("PyTorch actor, PyTorch critic", actor="torch", critic="torch")
SB3 = Role("SB3 PPO", "sb3")
RLLIB = Role("RLlib PPO", "rllib")
DOPAMINE = Role("Dopamine PPO", "dopamine")
#: SB3 PPO, from another experiment of the report if need be (:attr:`Role.borrow`).
SB3_ANYWHERE = replace(SB3, borrow=True)
IVON_IVON = Role("IVON actor, IVON critic", actor="ivon", critic="ivon")
FG_TORCH = Role("FG actor, PyTorch critic", critic="torch")
FIXED_STD = setting("BA2C, fixed std", "ignore_std", True)


@dataclass(frozen=True)
class ClaimContext:
    """What a check sees: one experiment's collected results (curves per label and
    environment, and the finished runs for their metrics)."""

    experiment: str
    labels: Sequence[LabelResult]
    env: str = PENDULUM
    others: Mapping[str, Sequence[LabelResult]] = field(default_factory=dict)
    """The report's other experiments, by name (for roles with ``borrow``)."""

    def entry(self, role: Role) -> LabelResult | None:
        """The variant playing ``role``: of those that match, the one with the fewest other
        overrides (the plain configuration), the first in the spec on a tie; for a role
        with ``borrow`` that this experiment lacks, the same from the first other
        experiment that ran it on the claim's environment (:meth:`source` names it)."""
        return self._found(role)[0]

    def source(self, role: Role) -> str | None:
        """The other experiment ``role``'s variant is borrowed from (None: this one)."""
        return self._found(role)[1]

    def name(self, role: Role) -> str:
        """``role``'s name, with the experiment it is borrowed from, if any."""
        source = self.source(role)
        return role.name if source is None else f"{role.name} (from {source})"

    def _found(self, role: Role) -> tuple[LabelResult | None, str | None]:
        fixed = {"actor", "critic"} | {key for key, _ in role.settings}

        def plainest(entries: Iterable[LabelResult]) -> LabelResult | None:
            matching = [e for e in entries if role.matches(e)]
            return min(matching, key=lambda e: len(set(e.overrides) - fixed), default=None)

        here = plainest(self.labels)
        if here is not None or not role.borrow:
            return here, None
        # only runs as long as this experiment's on the environment (if it has any there)
        lengths = {e.length(self.env) for e in self.labels if self.env in e.curves}
        for experiment, labels in self.others.items():
            there = plainest(
                e
                for e in labels
                if self.env in e.curves and (not lengths or e.length(self.env) in lengths)
            )
            if experiment != self.experiment and there is not None:
                return there, experiment
        return None, None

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
                problems.append(
                    f"no {role.name} variant in {self.experiment}"
                    + (" nor in the report's other experiments" if role.borrow else "")
                )
            elif self.env not in entry.curves:
                problems.append(f"{role.name} not run on {self.env}")
        return "; ".join(problems) or None

    def row(self, claim: str, paper: str, measured: str, verdict: str) -> ClaimRow:
        return ClaimRow(f"{self.experiment}: {claim}", paper, measured, verdict)

    def on(self, env: str) -> ClaimContext:
        """The same results, read on ``env``."""
        return replace(self, env=env)


#: The documented differences between these runs and the paper's that can explain a
#: claim the runs contradict (docs/algorithm.md §5.1-§5.4; the README's "Fidelity to the paper"
#: and "Baselines"). Each claim names those that bear on it (:class:`Claim`); the report
#: lists them beside every claim judged "not consistent". R-1 (observations read after the
#: pre-execution) changes only the first update and R-4 is the reference's form, which
#: produced the paper's figures: neither is named.
DIFFERENCES: dict[str, str] = {
    "seeds": (
        "five seeds on each side: the paper's curves are medians of five runs too, but of "
        "other seeds; where the margin a claim needs is within the spread of five runs "
        "(see the probability of improvement and its CI in the figure's section), five "
        "other seeds can reverse the verdict"
    ),
    "R-2": (
        "R-2, the learning-rate floor: here the actor's step size levels off at alpha/10, "
        "which binds after 2,302 updates at the default decay 0.999 (589k env steps with "
        "256 environments); the reference's floor never binds, so its rate keeps decaying. "
        "Only runs longer than 589k steps differ, in their last updates: the 640k-step runs "
        "of App. D and E other than Fig. 3's (which run without the floor, as the "
        "reference did)"
    ),
    "R-3": (
        "R-3, termination: here TD targets do not bootstrap through a terminal state (the "
        "reference's do, as if the episode went on). This changes the critic wherever "
        "episodes terminate: the pole falls (InvertedPendulum, InvertedDoublePendulum), the "
        "walker falls (BipedalWalker), the car reaches the goal (MountainCar)"
    ),
    "baselines": (
        "the PPO libraries: they run with the paper's gamma 0.9 and batch size 256 and "
        "otherwise the installed versions' defaults (each record's provenance names the "
        "versions), which need not be the versions and defaults of the paper's runs"
    ),
    "goal": (
        "a goal of this project's (docs/offpolicy.md §8), not a statement of the paper: "
        "docs/offpolicy.md discusses where BOAC misses it and why"
    ),
}


@dataclass(frozen=True)
class Claim:
    """A named check of one statement of the paper, with the :data:`DIFFERENCES` that bear
    on it."""

    name: str
    where: str
    check: Callable[[ClaimContext], list[ClaimRow]]
    bearing: tuple[str, ...] = ()


CLAIMS: dict[str, Claim] = {}


def _claim(
    name: str, where: str, bearing: tuple[str, ...] = ("seeds",)
) -> Callable[[Callable[[ClaimContext], list[ClaimRow]]], Callable[[ClaimContext], list[ClaimRow]]]:
    unknown = [key for key in bearing if key not in DIFFERENCES]
    if unknown:
        raise ValueError(
            f"claim {name!r}: unknown differences {unknown}; known: {list(DIFFERENCES)}"
        )

    def register(
        check: Callable[[ClaimContext], list[ClaimRow]],
    ) -> Callable[[ClaimContext], list[ClaimRow]]:
        CLAIMS[name] = Claim(name, where, check, bearing)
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
    experiment: str,
    names: Sequence[str],
    labels: Sequence[LabelResult],
    others: Mapping[str, Sequence[LabelResult]] | None = None,
) -> list[ClaimRow]:
    """The rows of the claims ``names`` (in that order) on one experiment's results;
    ``others``: the report's experiments, by name, for roles a claim may borrow."""
    check_claim_names(experiment, names)
    context = ClaimContext(experiment, labels, others=others or {})
    rows: list[ClaimRow] = []
    for name in names:
        claim = CLAIMS[name]
        rows += [
            row._replace(paper=f"{row.paper} ({claim.where})", bearing=claim.bearing)
            for row in claim.check(context)
        ]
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


def _first_to(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    level: float,
    a: tuple[Role, str],
    b: tuple[Role, str],
) -> ClaimRow:
    """ "A reaches ``level`` before B" (each a role and its short name): the env steps until
    each median curve first reaches it, judged by :func:`_faster`."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    (x, xl), (y, yl) = ctx.reached(a[0], level), ctx.reached(b[0], level)
    return ctx.row(claim, paper, f"{a[1]} {_k(x, xl)}, {b[1]} {_k(y, yl)}", _faster(x, y))


# --- §5.4, Fig. 1d: BA2C against the PPO libraries ---------------------------------------

#: BA2C's -3 "after ~80k": consistent up to 1.5 x 80k (reaching it sooner is consistent:
#: the claim is BA2C's early speed). SB3's "~160k": consistent from 100k to 1.5 x 160k.
BA2C_MINUS3_MAX = 120_000
SB3_MINUS3 = (100_000, 240_000)


@_claim("pendulum_minus3", "§5.4, Fig. 1d", ("seeds", "baselines"))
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


@_claim("pendulum_minus4_ratio", "§5.4, Fig. 1d", ("seeds", "baselines"))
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


@_claim("sb3_wins_late", "§5.4, Fig. 1d", ("seeds", "baselines"))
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


@_claim("rllib_dopamine_flat", "§5.4, Fig. 1d", ("seeds", "baselines"))
def rllib_dopamine_flat(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.4, Fig. 1d: "Ray RLlib and Dopamine mostly fail to improve compared to the initial
    level."

    One row per library: its improvement (median final curve value minus the untrained
    policy's level, see :func:`improvement`) is consistent with "barely" when it is below
    :data:`BARELY` of BA2C's improvement; inconclusive when BA2C itself did not improve."""
    return [
        _barely(ctx, f"{name} PPO barely improves on Pendulum", "flat", role)
        for role, name in ((RLLIB, "RLlib"), (DOPAMINE, "Dopamine"))
    ]


def _barely(ctx: ClaimContext, claim: str, paper: str, role: Role) -> ClaimRow:
    """ "``role`` barely improves": its :func:`improvement` below :data:`BARELY` of the FG
    pair's; inconclusive when the FG pair did not improve either."""
    missing = ctx.missing(role, FG_FG)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    rise = improvement(ctx.entry(role), ctx.env)
    ba2c_rise = improvement(ctx.entry(FG_FG), ctx.env)
    measured = (
        f"{rise:+.2f} reward per step vs its first {INITIAL_STEPS:,} steps (BA2C {ba2c_rise:+.2f})"
    )
    verdict = (
        INCONCLUSIVE
        if ba2c_rise <= 0
        else CONSISTENT
        if rise < BARELY * ba2c_rise
        else NOT_CONSISTENT
    )
    return ctx.row(claim, paper, measured, verdict)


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


#: The acceptable Pendulum level of the steps-to-level tables (App. D, Fig. 3: "no
#: acceptable performance").
ACCEPTABLE = -4.0


@_claim("fg_actor_torch_critic_fails", "§5.1, Fig. 1a")
def fg_actor_torch_critic_fails(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a: "Interestingly, the variant with a BNN as actor and a normal NN as
    critic does not improve to an acceptable level" (the actor "runs away" from the critic).

    Acceptable is the Pendulum level :data:`ACCEPTABLE` (-4): consistent when the FG actor
    with the PyTorch critic never reaches it while the FG pair does; inconclusive when
    neither does."""
    claim = "FG actor, PyTorch critic never reaches an acceptable -4 on Pendulum"
    paper = "not acceptable"
    missing = ctx.missing(FG_TORCH, FG_FG)
    if missing:
        return [ctx.row(claim, paper, missing, INCONCLUSIVE)]
    (f, fl), (b, bl) = ctx.reached(FG_TORCH, ACCEPTABLE), ctx.reached(FG_FG, ACCEPTABLE)
    measured = f"-4 reached: FG actor, PyTorch critic {_k(f, fl)}, FG pair {_k(b, bl)}"
    verdict = NOT_CONSISTENT if f is not None else INCONCLUSIVE if b is None else CONSISTENT
    return [ctx.row(claim, paper, measured, verdict)]


@_claim("torch_actor_same_level", "§5.1, Fig. 1a")
def torch_actor_same_level(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1, Fig. 1a, of the PyTorch actor with the FG critic: "the training is still very
    stable, maxing out at practically the same level as the option with both [FG-BNNs]".

    Consistent when its final value is at most :data:`COMPETITIVE` below the FG pair's."""
    return [
        _above(
            ctx,
            "PyTorch actor, FG critic ends at the FG pair's level on Pendulum",
            "same level",
            TORCH_FG,
            FG_FG,
            COMPETITIVE,
        )
    ]


@_claim("torch_pair_less_stable", "§5.1, Fig. 1a")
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
    return [_less_stable(ctx, claim, paper, (TORCH_TORCH, "PyTorch"), (FG_FG, "FG"))]


# --- §5.2, Fig. 1b: uncertainty-driven against fixed-std exploration ------------------------


@_claim("uncertainty_exploration_faster", "§5.2, Fig. 1b")
def uncertainty_exploration_faster(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.2, Fig. 1b: "learning speed is clearly better if the uncertainties are used for
    exploration. Nevertheless, BNNs still outperform normal NNs when no uncertainty-driven
    exploration happens."

    Two rows, each by the env steps until the median curve first reaches -3 (the measure of
    §5.1's speed claims, :func:`_faster`): BA2C before BA2C with fixed std; BA2C with fixed
    std before the PyTorch actor and critic (which explore with a fixed std too)."""
    return [
        _first_to(ctx, claim, paper, -3.0, (a, a.name), (b, b.name))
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


@_claim("ivon_does_not_improve", "§5.3, Fig. 1c")
def ivon_does_not_improve(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.3, Fig. 1c: "With IVON for actor and critic, [...] the algorithm does not improve
    for Pendulum."

    The measure of §5.4's "barely improves" (:func:`improvement`): consistent when the IVON
    pair's improvement on its untrained level is below :data:`BARELY` of the FG pair's;
    inconclusive when the FG pair did not improve either."""
    claim = "IVON actor and critic barely improve on Pendulum"
    return [_barely(ctx, claim, "no improvement", IVON_IVON)]


# --- measures of the App. D-F claims ---------------------------------------------------------

#: The "final" value of a run: its curve's mean over the last tenth of the run (a single
#: last point of a 5-seed grid moves too much to rank close hyperparameters).
FINAL_FRACTION = 0.1
#: "Works best" / "near the best": within this many reward per step of the best variant's
#: final value (the seed-to-seed spread of the final values of 5 Pendulum runs is ~0.1-0.3).
NEAR_BEST = 0.1
#: "Competitive" / "the same performance": final values at most this far below (reward per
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


def settle_step(curves: np.ndarray, steps: np.ndarray) -> int | None:
    """Env steps until the median curve first covers 90% of its rise from its first value
    to its final value (None: it did not rise)."""
    median = median_curve(curves)
    first, last = float(median[0]), final(curves)
    if last <= first:
        return None
    return int(steps[np.flatnonzero(median >= first + 0.9 * (last - first))[0]])


def _present(ctx: ClaimContext, roles: Sequence[Role]) -> list[Role]:
    return [role for role in roles if ctx.curves(role) is not None]


def _best_of(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    best: Role,
    others: Sequence[Role],
    near: float | Callable[[float], float] = NEAR_BEST,
) -> list[ClaimRow]:
    """ "``best`` works best": its final value within ``near`` (default :data:`NEAR_BEST`;
    a function: of the best final value) of the best of ``best`` and those of ``others``
    that ran (at least one must)."""
    missing = ctx.missing(best)
    ran = _present(ctx, others)
    if missing or not ran:
        return [
            ctx.row(claim, paper, missing or f"no other variant run on {ctx.env}", INCONCLUSIVE)
        ]
    values = {role.name: final(ctx.curves(role)) for role in (best, *ran)}
    top = max(values, key=values.get)
    measured = f"{best.name} {values[best.name]:.2f}, best {top} {values[top]:.2f}"
    tolerance = near(values[top]) if callable(near) else near
    ok = values[best.name] >= values[top] - tolerance
    return [ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT)]


def _above(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    a: Role,
    b: Role,
    margin: float = 0.0,
    digits: int = 2,
) -> ClaimRow:
    """ "A ends above B": A's final value above B's minus ``margin`` (shown to ``digits``
    decimals)."""
    missing = ctx.missing(a, b)
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    fa, fb = final(ctx.curves(a)), final(ctx.curves(b))
    ok = fa > fb - margin
    measured = f"{ctx.name(a)} {fa:.{digits}f}, {ctx.name(b)} {fb:.{digits}f}"
    return ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT)


def _less_stable(
    ctx: ClaimContext,
    claim: str,
    paper: str,
    a: tuple[Role, str],
    b: tuple[Role, str],
    digits: int = 2,
) -> ClaimRow:
    """ "A less stable than B" (each a role and its short name): A's :func:`largest_drop` of
    the median curve larger than B's (shown to ``digits`` decimals)."""
    missing = ctx.missing(a[0], b[0])
    if missing:
        return ctx.row(claim, paper, missing, INCONCLUSIVE)
    da, db = largest_drop(ctx.curves(a[0])), largest_drop(ctx.curves(b[0]))
    measured = f"largest drop of the median: {a[1]} {da:.{digits}f}, {b[1]} {db:.{digits}f}"
    return ctx.row(claim, paper, measured, CONSISTENT if da > db else NOT_CONSISTENT)


# --- App. D, Figs. 2-8: BA2C's hyperparameters on Pendulum -------------------------------------

ALPHAS = (0.03, 0.04, 0.05, 0.06, 0.07)


@_claim("alpha_speed", "App. D, Fig. 2")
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
    for role in _present(ctx, roles):
        curves, steps = ctx.curves(role), ctx.steps(role)
        speed[role.name] = float(median_curve(curves)[steps <= steps[-1] / 4].mean())
    ok = max(speed, key=speed.get) == "alpha 0.07" and speed["alpha 0.03"] < speed["alpha 0.05"]
    measured = "mean of the first quarter: " + ", ".join(f"{k} {v:.2f}" for k, v in speed.items())
    return [ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT)]


@_claim("alpha_007_less_stable", "App. D, Fig. 2")
def alpha_007_less_stable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 2: "the learning curves with a learning rate of 0.07 already tend to be
    more instable. This justifies our selection of 0.05".

    Instability is measured as the largest drop of the median curve below its running
    maximum (:func:`largest_drop`); consistent when alpha 0.07's is larger than 0.05's."""
    claim, paper = "alpha 0.07 less stable than 0.05 on Pendulum", "0.07 more instable"
    a, b = setting("alpha 0.07", "alpha", 0.07), setting("alpha 0.05", "alpha", 0.05)
    return [_less_stable(ctx, claim, paper, (a, "0.07"), (b, "0.05"))]


def _decay(d: float) -> Role:
    return setting(f"decay {d}" if d < 1 else "no decay", "lr_decay", d)


@_claim("decay_0999_best", "App. D, Fig. 3")
def decay_0999_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 3: "Our standard parameter of 0.999 performs great in these experiments."

    Consistent when decay 0.999's final value is within :data:`NEAR_BEST` of the best
    decay's (0.99, 0.9999, none)."""
    return _best_of(
        ctx,
        "learning-rate decay 0.999 ends best on Pendulum",
        "0.999 best",
        _decay(0.999),
        [_decay(d) for d in (0.99, 0.9999, 1.0)],
    )


@_claim("decay_099_fails", "App. D, Fig. 3")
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
    measured = f"-4 reached: 0.99 {_k(f, fl)}, 0.999 {_k(s, sl)}"
    verdict = NOT_CONSISTENT if f is not None else INCONCLUSIVE if s is None else CONSISTENT
    return [ctx.row(claim, paper, measured, verdict)]


@_claim("no_decay_unstable", "App. D, Fig. 3")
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


@_claim("adam_lr_0003_best", "App. D, Fig. 4", ("seeds", "R-2"))
def adam_lr_0003_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 4: "the chosen 0.003 clearly gives the best performance" (PyTorch actor
    and critic trained by Adam, learning rates 1e-4..1).

    "Clearly the best" is strict: consistent when Adam lr 0.003 has the highest final value
    of the learning rates that ran."""
    claim, paper = "Adam lr 0.003 ends best for PyTorch actor and critic on Pendulum", "0.003 best"

    def role(lr: float) -> Role:
        return setting(f"Adam lr {lr:g}", "torch_lr", lr, actor="torch", critic="torch")

    best, others = role(3e-3), [role(lr) for lr in LEARNING_RATES if lr != 3e-3]
    missing, ran = ctx.missing(best), _present(ctx, others)
    if missing or not ran:
        return [ctx.row(claim, paper, missing or f"no other rate run on {ctx.env}", INCONCLUSIVE)]
    values = {r.name: final(ctx.curves(r)) for r in (best, *ran)}
    top = max(values, key=values.get)
    measured = f"0.003 {values[best.name]:.2f}, best {top} {values[top]:.2f}"
    return [ctx.row(claim, paper, measured, CONSISTENT if top == best.name else NOT_CONSISTENT)]


@_claim("ivon_no_lr_works", "App. D, Fig. 5", ("seeds", "R-2"))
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
    working = [f"{label} at {_k(s, 0)}" for label, s in hits if s is not None]
    measured = "reached -4: " + (", ".join(working) if working else f"none of {len(ran)}")
    return [ctx.row(claim, paper, measured, NOT_CONSISTENT if working else CONSISTENT)]


@_claim("advantage_norm_no_difference", "App. D, Fig. 6", ("seeds", "R-2"))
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


@_claim("beta_actor_005_best", "App. D, Fig. 7")
def beta_actor_005_best(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 7: "We tested a few parameters [...] higher and lower, and found that the
    standard selection [beta_actor 0.05] works best."

    Consistent when beta_actor 0.05's final value is within :data:`NEAR_BEST` of the best."""
    return _best_of(
        ctx,
        "beta_actor 0.05 ends best on Pendulum",
        "0.05 best",
        setting("beta_actor 0.05", "beta_actor", 0.05),
        [setting(f"beta_actor {b}", "beta_actor", b) for b in (0.025, 0.03, 0.04, 0.06, 0.07)],
    )


@_claim("expansion_4_good", "App. D, Fig. 8")
def expansion_4_good(ctx: ClaimContext) -> list[ClaimRow]:
    """App. D, Fig. 8: "The standard choice of 4.0 is not backed by theoretic findings, but by
    empiric results. Figure 8 shows a few different selections of this parameter around 4.0."

    Consistent when expansion 4.0's final value is within :data:`NEAR_BEST` of the best."""
    return _best_of(
        ctx,
        "expansion 4.0 ends near the best on Pendulum",
        "4.0 (empirical)",
        setting("expansion 4.0", "expansion", 4.0),
        [setting(f"expansion {e}", "expansion", e) for e in (3.0, 3.5, 4.5, 5.0)],
    )


# --- App. E, Fig. 9 -----------------------------------------------------------------------------


@_claim("torch_pair_catches_up", "App. E, Fig. 9", ("seeds", "R-2"))
def torch_pair_catches_up(ctx: ClaimContext) -> list[ClaimRow]:
    """App. E, Fig. 9: the curves over 640,000 samples "illustrate the ability of the
    combination with two PyTorch networks to achieve competitive performance when more steps
    are granted" (§5.1: "eventually reaching the same performance on a longer training
    horizon").

    Consistent when the PyTorch pair's final value is at most :data:`COMPETITIVE` below the
    FG pair's."""
    return [
        _above(
            ctx,
            "PyTorch actor and critic end competitive with FG on Pendulum",
            "competitive",
            TORCH_TORCH,
            FG_FG,
            COMPETITIVE,
        )
    ]


@_claim("normal_actor_better_asymptote", "§5.1; App. E, Fig. 9", ("seeds", "R-2"))
def normal_actor_better_asymptote(ctx: ClaimContext) -> list[ClaimRow]:
    """§5.1: "Notably, variants with a normal actor have a better asymptotic performance.
    They outperform the Bayesian variant at a certain point, but take longer to achieve this
    performance" (the 640k-step runs of App. E, Fig. 9, show the asymptote).

    One row per PyTorch-actor variant (FG and PyTorch critic): consistent when its final
    value is above the FG pair's."""
    return [
        _above(
            ctx, f"{role.name} ends above the FG pair on Pendulum", "better asymptote", role, FG_FG
        )
        for role in (TORCH_FG, TORCH_TORCH)
    ]


# --- App. F, Figs. 11-14: the other environments -------------------------------------------------

MOUNTAIN_CAR = "MountainCarContinuous-v0"
INVERTED_PENDULUM = "InvertedPendulum-v5"
DOUBLE_PENDULUM = "InvertedDoublePendulum-v5"
REACHER = "Reacher-v5"
SWIMMER = "Swimmer-v5"
HALF_CHEETAH = "HalfCheetah-v5"
#: "Significantly longer": at least this many times BA2C's env steps.
SIGNIFICANTLY = 2.0
#: Inverted Pendulum pays 1 per step alive: "basically optimal" is a final value >= 0.95.
NEAR_OPTIMAL = 0.95


@_claim("mountaincar_ba2c_zero_fastest", "App. F(b), Fig. 14(b)", ("seeds", "R-3", "baselines"))
def mountaincar_ba2c_zero_fastest(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(b), Fig. 14(b): "BA2C is the fastest algorithm to discovering the 0-policy, and
    achieves this policy practically instantaneous. Dopamine and SB3 take significantly
    longer."

    BA2C's final level is lower (its forced exploration costs), so the time to the 0-policy
    is each median curve's own settling time (:func:`settle_step`: 90% of its rise from
    its first to its final value). One row per library: consistent when it settles at
    least :data:`SIGNIFICANTLY` times later than BA2C (or never rises while BA2C does)."""
    ctx = ctx.on(MOUNTAIN_CAR)
    rows = []
    for role, name in ((SB3, "SB3"), (DOPAMINE, "Dopamine")):
        claim = f"{name} PPO finds the 0-policy on MountainCar significantly later than BA2C"
        paper = ">= 2x later"
        missing = ctx.missing(FG_FG, role)
        if missing:
            rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
            continue
        b = settle_step(ctx.curves(FG_FG), ctx.steps(FG_FG))
        o = settle_step(ctx.curves(role), ctx.steps(role))
        shown = f"settles: BA2C {'never' if b is None else _k(b, 0)}, "
        shown += f"{name} {'never' if o is None else _k(o, 0)}"
        if b is None:
            verdict = NOT_CONSISTENT if o is not None else INCONCLUSIVE
        else:
            verdict = CONSISTENT if o is None or o >= SIGNIFICANTLY * b else NOT_CONSISTENT
        rows.append(ctx.row(claim, paper, shown, verdict))
    return rows


#: "Very quickly": within this fraction of the run (BA2C's "practically instantaneous").
QUICKLY = 0.1


@_claim("mountaincar_ba2c_variants_quick", "App. F(b), Figs. 11-13(b)", ("seeds", "R-3"))
def mountaincar_ba2c_variants_quick(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(b): "Our BA2C algorithms all find out about this [the 0-policy] very quickly.
    There are only marginal differences between the different networks and options within
    BA2C."

    Consistent when every BA2C variant that ran on MountainCar settles (:func:`settle_step`)
    within the first :data:`QUICKLY` of its run."""
    ctx = ctx.on(MOUNTAIN_CAR)
    claim, paper = "every BA2C variant finds the 0-policy on MountainCar quickly", "very quickly"
    ran = [e for e in ctx.labels if e.algorithm == "ba2c" and ctx.env in e.curves]
    if not ran:
        return [ctx.row(claim, paper, f"no BA2C variant run on {ctx.env}", INCONCLUSIVE)]
    slow, shown = [], []
    for entry in ran:
        steps = entry.steps_of(ctx.env)
        settled = settle_step(entry.curves[ctx.env], steps)
        if settled is None or settled > QUICKLY * steps[-1]:
            slow.append(entry.label)
        shown.append(f"{entry.label} {'never' if settled is None else _k(settled, 0)}")
    measured = "settles: " + ", ".join(shown)
    if slow:
        measured = f"not within the first {QUICKLY:.0%} of the run: {', '.join(slow)} ({measured})"
    return [ctx.row(claim, paper, measured, NOT_CONSISTENT if slow else CONSISTENT)]


@_claim("mountaincar_ba2c_lower_final", "App. F(b), Fig. 14(b)", ("seeds", "R-3", "baselines"))
def mountaincar_ba2c_lower_final(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(b), Fig. 14(b): "The reason for the lower final-performance of the Bayesian A2C
    is its forced level of higher exploration, causing costs for the taken actions."

    One row per library (SB3, Dopamine: those the paper compares there): consistent when its
    final value is above BA2C's (four decimals: the 0-policy pays 0, exploring costs
    thousandths per step)."""
    ctx = ctx.on(MOUNTAIN_CAR)
    return [
        _above(ctx, f"{r.name} ends above BA2C on MountainCar", "BA2C lower", r, FG_FG, digits=4)
        for r in (SB3, DOPAMINE)
    ]


@_claim("inverted_pendulum_libraries", "App. F(d), Fig. 14(d)", ("seeds", "R-3", "baselines"))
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
        value = final(ctx.curves(FG_FG))
        verdict = CONSISTENT if value >= NEAR_OPTIMAL else NOT_CONSISTENT
        rows.append(ctx.row(claim, paper, f"BA2C {value:.2f}", verdict))
    claim, paper = "SB3 PPO most reliable at the end on InvertedPendulum", "best worst seed"
    missing = ctx.missing(SB3, RLLIB, FG_FG)
    if missing:
        rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
    else:
        worst = {r.name: float(finals(ctx.curves(r)).min()) for r in (SB3, RLLIB, FG_FG)}
        ok = worst[SB3.name] >= max(worst.values())
        measured = "worst seed: " + ", ".join(f"{k} {v:.2f}" for k, v in worst.items())
        rows.append(ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT))
    claim, paper = "Dopamine PPO not competitive on InvertedPendulum", "below the others"
    others = _present(ctx, (FG_FG, SB3, RLLIB))
    missing = ctx.missing(DOPAMINE)
    if missing or not others:
        rows.append(ctx.row(claim, paper, missing or "no other variant run", INCONCLUSIVE))
    else:
        dop = final(ctx.curves(DOPAMINE))
        best = max(final(ctx.curves(r)) for r in others)
        ok = dop < NEAR_OPTIMAL and dop < min(final(ctx.curves(r)) for r in others)
        measured = f"Dopamine {dop:.2f}, best other {best:.2f}"
        rows.append(ctx.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT))
    return rows


@_claim(
    "inverted_pendulum_rllib_fast_start", "App. F(d), Fig. 14(d)", ("seeds", "R-3", "baselines")
)
def inverted_pendulum_rllib_fast_start(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 14(d): "SB3 is slightly behind in the beginning but achieves optimal
    performance most reliably, while Ray RLlib is fast in the beginning but not all runs get
    optimal."

    Two rows: RLlib's median curve reaches :data:`NEAR_OPTIMAL` before SB3's
    (:func:`_faster`); not every RLlib run ends optimal, i.e. its worst seed's final value
    is below :data:`NEAR_OPTIMAL`."""
    ctx = ctx.on(INVERTED_PENDULUM)
    claim = "RLlib PPO reaches 0.95 on InvertedPendulum before SB3 PPO"
    pair = ((RLLIB, "RLlib"), (SB3, "SB3"))
    rows = [_first_to(ctx, claim, "RLlib fast start", NEAR_OPTIMAL, *pair)]
    claim, paper = "not every RLlib PPO run ends optimal on InvertedPendulum", "not all optimal"
    missing = ctx.missing(RLLIB)
    if missing:
        rows.append(ctx.row(claim, paper, missing, INCONCLUSIVE))
    else:
        values = finals(ctx.curves(RLLIB))
        measured = f"RLlib's seeds end {values.min():.2f}..{values.max():.2f}"
        verdict = CONSISTENT if values.min() < NEAR_OPTIMAL else NOT_CONSISTENT
        rows.append(ctx.row(claim, paper, measured, verdict))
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


@_claim("inverted_pendulums_fg_best", "App. F(d)-(e), Fig. 11(d)-(e)", ("seeds", "R-3"))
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
        for row in _best_of(
            ctx.on(env),
            f"FG actor and critic end best of the combinations on {name}",
            "FG best",
            FG_FG,
            [TORCH_FG, FG_TORCH, TORCH_TORCH],
            _near_best,
        )
    ]


@_claim("inverted_pendulums_fixed_std_unstable", "App. F(d)-(e), Fig. 12(d)-(e)", ("seeds", "R-3"))
def inverted_pendulums_fixed_std_unstable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 12(d): "missing out on uncertainty-driven exploration hurts
    stability" (App. F(e): the same on InvertedDoublePendulum).

    Instability is the largest drop of the median curve below its running maximum
    (:func:`largest_drop`); one row per task: consistent when the fixed-std variant's is
    larger than BA2C's."""
    # three decimals: near the task's maximum the drops can differ in the third
    return [
        _less_stable(
            ctx.on(env),
            f"fixed-std exploration less stable than BA2C on {name}",
            "less stable",
            (FIXED_STD, "fixed std"),
            (FG_FG, "BA2C"),
            digits=3,
        )
        for env, name in BALANCING
    ]


@_claim("inverted_pendulums_ivon_acceptable", "App. F(d)-(e), Fig. 13(d)-(e)", ("seeds", "R-3"))
def inverted_pendulums_ivon_acceptable(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(d), Fig. 13(d): "IVON gives acceptable but non-optimal performance" (App.
    F(e): the same on InvertedDoublePendulum).

    One row per task. Acceptable: the IVON pair's final value is at least half of the way
    from its median curve's first value to the FG pair's final value; non-optimal: below
    the FG pair's final value by more than :data:`BALANCING_NEAR_BEST` of it."""
    rows = []
    for env, name in BALANCING:
        here = ctx.on(env)
        claim = f"IVON acceptable but below BA2C on {name}"
        paper = "acceptable, not optimal"
        missing = here.missing(IVON_IVON, FG_FG)
        if missing:
            rows.append(here.row(claim, paper, missing, INCONCLUSIVE))
            continue
        curves = here.curves(IVON_IVON)
        first, ivon, fg = float(median_curve(curves)[0]), final(curves), final(here.curves(FG_FG))
        ok = first + 0.5 * (fg - first) <= ivon < fg - _near_best(fg)
        measured = f"IVON {first:.2f} -> {ivon:.2f}, BA2C {fg:.2f}"
        rows.append(here.row(claim, paper, measured, CONSISTENT if ok else NOT_CONSISTENT))
    return rows


BIPEDAL = "BipedalWalker-v3"
#: App. F(c) states its finding on "the horizon of 50,000 steps".
BIPEDAL_HORIZON = 50_000


@_claim("bipedal_no_clear_winner", "App. F(c), Fig. 14(c)", ("seeds", "R-3", "baselines"))
def bipedal_no_clear_winner(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(c), Fig. 14(c): "On the horizon of 50,000 steps, there is no clear winner."

    Each seed's final value over the first 50,000 steps (the mean of the last tenth of
    them); a clear winner is an algorithm whose worst seed is above every other algorithm's
    best seed. Consistent when there is none among BA2C and the libraries that ran (at
    least two must; runs shorter than 50k: inconclusive)."""
    ctx = ctx.on(BIPEDAL)
    claim, paper = "no clear winner on BipedalWalker within 50k steps", "no clear winner"
    ran = _present(ctx, (FG_FG, SB3, RLLIB, DOPAMINE))
    if len(ran) < 2:
        return [ctx.row(claim, paper, f"fewer than two algorithms run on {BIPEDAL}", INCONCLUSIVE)]
    if any(ctx.steps(r)[-1] < BIPEDAL_HORIZON for r in ran):
        return [ctx.row(claim, paper, f"runs shorter than {BIPEDAL_HORIZON:,} steps", INCONCLUSIVE)]
    bands = {}
    for role in ran:
        values = finals(ctx.curves(role)[:, ctx.steps(role) <= BIPEDAL_HORIZON])
        bands[role.name] = (float(values.min()), float(values.max()))
    winners = [
        name
        for name, (low, _) in bands.items()
        if all(low > high for other, (_, high) in bands.items() if other != name)
    ]
    measured = ", ".join(f"{k} {lo:.2f}..{hi:.2f}" for k, (lo, hi) in bands.items())
    if winners:
        measured = f"clear winner {winners[0]} ({measured})"
    return [ctx.row(claim, paper, measured, NOT_CONSISTENT if winners else CONSISTENT)]


#: App. F(c)'s "much longer horizon" lies beyond the 256k steps of the paper's plots
#: (docs/algorithm.md §3.4: 256k steps unless noted): at least twice that.
BIPEDAL_LONG_HORIZON = 512_000


@_claim("bipedal_sb3_improves_later", "App. F(c), Fig. 14(c)", ("seeds", "R-3", "baselines"))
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
    return [ctx.row(claim, paper, measured, CONSISTENT if gain > spread else NOT_CONSISTENT)]


#: App. F(e): BA2C ahead of RLlib after ~4,000 samples, SB3 better after 12,500.
RLLIB_AFTER, SB3_AFTER = 4_000, 12_500


@_claim("double_pendulum_libraries", "App. F(e), Fig. 14(e)", ("seeds", "R-3", "baselines"))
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
        rows.append(ctx.row(claim, paper, measured, CONSISTENT if ma > mb else NOT_CONSISTENT))
    return rows


#: Reacher's steps-to-level tables use -0.6 (specs.LEVELS).
REACHER_LEVEL = -0.6


@_claim("reacher_ba2c_fastest", "App. F(f), Fig. 14(f)", ("seeds", "baselines"))
def reacher_ba2c_fastest(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(f), Fig. 14(f): "On the Reacher environment, BA2C is clearly faster than all
    PPO libraries."

    One row per library: consistent when BA2C's median curve reaches Reacher's level -0.6
    first (:func:`_faster`; inconclusive when neither does)."""
    ctx = ctx.on(REACHER)
    return [
        _first_to(
            ctx,
            f"BA2C reaches -0.6 on Reacher before {name} PPO",
            "BA2C faster",
            REACHER_LEVEL,
            (FG_FG, "BA2C"),
            (role, name),
        )
        for role, name in ((SB3, "SB3"), (RLLIB, "RLlib"), (DOPAMINE, "Dopamine"))
    ]


@_claim("reacher_other_actor_better", "App. F(f), Figs. 11(f), 13(f)")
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
        _above(ctx, f"{r.name} ends above the FG pair on Reacher", "better", r, FG_FG)
        for r in roles
    ]


#: A hump: within the first half of the run the median curve rises to a peak and then falls
#: back by at least this fraction of that rise (first value to peak).
HUMP_FALL = 0.25


def has_hump(curves: np.ndarray, steps: np.ndarray) -> tuple[bool, str]:
    """Whether the median curve shows an early hump (:data:`HUMP_FALL`), and its numbers.

    App. F(g) describes a rise and fall "at relatively early training"; what the curve
    does afterwards is not part of it (on HalfCheetah learning goes on and the curve can
    end above the hump's top). So the peak and the fall are both looked for in the first
    half of the run, and the final value is shown but not judged. ``steps`` gives the
    env step of each column of ``curves``."""
    median = median_curve(curves)
    half = max(median.size // 2, 1)
    peak_at = int(np.argmax(median[:half]))
    trough_at = peak_at + int(np.argmin(median[peak_at:half]))
    first, peak, trough = (float(median[i]) for i in (0, peak_at, trough_at))
    rise, fall = peak - first, peak - trough
    hump = rise > 0 and fall >= HUMP_FALL * rise
    fell = f" ({fall / rise:.0%} of the rise)" if rise > 0 else ""
    return hump, (
        f"first {first:.2f}, peak {peak:.2f} at {_k(int(steps[peak_at]), 0)}, down to "
        f"{trough:.2f} at {_k(int(steps[trough_at]), 0)}{fell}, final {final(curves):.2f}"
    )


@_claim("early_hump", "App. F(g)-(h), Figs. 11-14(g)-(h)")
def early_hump(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(g): "The plot for Swimmer (Figure 14(g)) shows a remarkable hump at relatively
    early training for all variants of BA2C"; App. F(h): "On Half Cheetah, we see a similar
    hump like on Swimmer".

    A hump (:func:`has_hump`): in the first half of the run the median curve rises to a
    peak and falls back by at least :data:`HUMP_FALL` of that rise. One row per environment:
    consistent when every BA2C variant that ran there shows it."""
    rows = []
    for env, name in ((SWIMMER, "Swimmer"), (HALF_CHEETAH, "HalfCheetah")):
        claim, paper = f"every BA2C variant shows an early hump on {name}", "hump"
        ran = [e for e in ctx.labels if e.algorithm == "ba2c" and env in e.curves]
        if not ran:
            rows.append(ctx.row(claim, paper, f"no BA2C variant run on {env}", INCONCLUSIVE))
            continue
        found = [(e.label, *has_hump(e.curves[env], e.steps_of(env))) for e in ran]
        without = [label for label, hump, _ in found if not hump]
        measured = "; ".join(f"{label}: {text}" for label, _, text in found)
        if without:
            measured = f"no hump: {', '.join(without)} ({measured})"
        rows.append(ctx.row(claim, paper, measured, NOT_CONSISTENT if without else CONSISTENT))
    return rows


@_claim("halfcheetah_libraries_ahead", "App. F(h), Fig. 14(h)", ("seeds", "baselines"))
def halfcheetah_libraries_ahead(ctx: ClaimContext) -> list[ClaimRow]:
    """App. F(h), Fig. 14(h): "we see Half Cheetah being outperformed by the libraries Stable
    Baselines 3 and RLlib".

    One row per library: consistent when its final value is above BA2C's."""
    ctx = ctx.on(HALF_CHEETAH)
    return [
        _above(ctx, f"{r.name} ends above BA2C on HalfCheetah", "library ahead", r, FG_FG)
        for r in (SB3, RLLIB)
    ]


@_claim(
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
        _above(
            ctx,
            "PyTorch actor, FG critic ends above the FG pair on HalfCheetah",
            "remarkable",
            TORCH_FG,
            FG_FG,
        ),
        _above(
            ctx,
            "PyTorch actor, FG critic competitive with SB3 PPO on HalfCheetah",
            "competitive",
            TORCH_FG,
            SB3_ANYWHERE,
            COMPETITIVE,
        ),
    ]


# --- Beyond the paper: BOAC against SB3's SAC and BA2C (docs/offpolicy.md §8) ----------------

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


@_claim("boac_before_ba2c", "docs/offpolicy.md §8", ("goal",))
def boac_before_ba2c(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/offpolicy.md §8, BOAC's requirement: "BOAC's median reaches -2 before BA2C's"
    (with replay it needs fewer samples than on-policy BA2C), here on every environment of
    the grid. One row per environment: consistent when BOAC's median curve reaches the level of
    :data:`OFFPOLICY_LEVELS` first (:func:`_faster`; inconclusive when neither does)."""
    rows = []
    for env in _offpolicy_envs(ctx):
        here, level = ctx.on(env), OFFPOLICY_LEVELS[env]
        claim = f"BOAC reaches {level:g} on {env} before BA2C"
        missing = here.missing(BOAC_ROLE, FG_FG)
        if missing:
            rows.append(here.row(claim, "fewer samples", missing, INCONCLUSIVE))
            continue
        (b, bl), (a, al) = here.reached(BOAC_ROLE, level), here.reached(FG_FG, level)
        measured = f"BOAC {_k(b, bl)}, BA2C {_k(a, al)}"
        rows.append(here.row(claim, "fewer samples", measured, _faster(b, a)))
    return rows


@_claim("boac_vs_sac", "docs/offpolicy.md §8", ("goal",))
def boac_vs_sac(ctx: ClaimContext) -> list[ClaimRow]:
    """docs/offpolicy.md §8, BOAC's goal against SB3's SAC: "ahead of SB3 SAC at 10k", and
    here also not behind it at the end. Two rows per environment: BOAC's median curve at
    :data:`EARLY_STEP` env steps at least SAC's; BOAC's final value (:func:`final`) at
    least SAC's. Either verdict is a finding:
    "not consistent" says where SAC is better."""
    rows = []
    for env in _offpolicy_envs(ctx):
        here = ctx.on(env)
        early = f"BOAC at or above SB3 SAC at {EARLY_STEP // 1000}k steps on {env}"
        late = f"BOAC ends at or above SB3 SAC on {env}"
        missing = here.missing(BOAC_ROLE, SAC)
        if missing:
            rows += [here.row(claim, "goal", missing, INCONCLUSIVE) for claim in (early, late)]
            continue
        b = median_value_at(here.curves(BOAC_ROLE), EARLY_STEP, here.steps(BOAC_ROLE), True)
        s = median_value_at(here.curves(SAC), EARLY_STEP, here.steps(SAC), True)
        if b is None or s is None:
            rows.append(here.row(early, "goal", "runs shorter than the step", INCONCLUSIVE))
        else:
            verdict = CONSISTENT if b >= s else NOT_CONSISTENT
            rows.append(here.row(early, "goal", f"BOAC {b:.3f}, SAC {s:.3f}", verdict))
        # three decimals: near a task's maximum reward (InvertedPendulum's 1 per step) the
        # two differ in the third
        b, s = final(here.curves(BOAC_ROLE)), final(here.curves(SAC))
        verdict = CONSISTENT if b >= s else NOT_CONSISTENT
        rows.append(here.row(late, "goal", f"BOAC {b:.3f}, SAC {s:.3f}", verdict))
    return rows

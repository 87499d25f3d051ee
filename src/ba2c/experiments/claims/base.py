"""What a claim check is and what it sees: verdicts, rows, the collected results of an
experiment (:class:`LabelResult`), the configurations a check compares (:class:`Role`), the
context a check reads them through (:class:`ClaimContext`), the documented differences from
the paper's runs, and the registry of checks (:data:`CLAIMS`)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from ...agent.config import BA2CConfig
from ...run_folder import RunData
from ..stats import steps_to_level

PENDULUM = "Pendulum-v1"
CONSISTENT, NOT_CONSISTENT, INCONCLUSIVE = "consistent", "not consistent", "inconclusive"
VERDICTS = (CONSISTENT, NOT_CONSISTENT, INCONCLUSIVE)
#: The paper's curves are medians of five runs: a row resting on fewer is provisional.
PAPER_SEEDS = 5
#: A direction that holds with at least this bootstrap probability over seeds decides the
#: verdict; its opposite, at most ``1 - DECISIVE``; in between, five other seeds could
#: reverse it: inconclusive. 0.8: the direction holds in four of five resamples.
DECISIVE = 0.8
#: R-2: BA2C's learning-rate floor binds after this many env steps at the defaults
#: (2,302 updates of 256 environments).
FLOOR_BINDS = 589_000
#: R-3: environments whose episodes terminate (the pole or the walker falls, the car
#: reaches the goal).
TERMINATING = (
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "BipedalWalker-v3",
    "MountainCarContinuous-v0",
)
LIBRARIES = ("sb3", "rllib", "dopamine")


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
    probability: float | None = None
    """The bootstrap probability over seeds that the paper's direction holds (None: the
    check compares nothing that resampling can move, or a configuration is missing)."""
    provisional: str = ""
    """Non-empty when the row rests on fewer seeds than the paper's :data:`PAPER_SEEDS`:
    which configuration has how many."""
    experiments: tuple[str, ...] = ()
    """The experiments (figures) whose runs the row covers."""
    basis: tuple[tuple[str, str, str, int, int, bool], ...] = ()
    """What the row rests on: ``(label, algorithm, env, seeds, env steps, floor binds)``
    per variant read (what decides which :data:`DIFFERENCES` can bear on it)."""


@dataclass
class LabelResult:
    """One label (variant) of an experiment as the report collected it: its configuration,
    and per environment its runs' curves, the env step of each curve column, its finished
    runs' records and the number of runs the spec plans. It lives here, below the report,
    so that the claim checks can read it without importing the report."""

    label: str
    algorithm: str
    overrides: dict
    colour: str
    curves: dict[str, np.ndarray] = field(default_factory=dict)  # env -> (seeds, points)
    runs: dict[str, list[Any]] = field(default_factory=dict)  # env -> the finished RunSpecs
    steps: dict[str, np.ndarray] = field(default_factory=dict)  # env -> step of each point
    records: dict[str, list[RunData]] = field(default_factory=dict)  # env -> the runs
    planned: dict[str, int] = field(default_factory=dict)  # env -> runs the spec asks for
    default: bool = False
    """The paper's default configuration of its experiment's sweep (marked in figures)."""

    def steps_of(self, env: str) -> np.ndarray:
        """The env step of each column of ``curves[env]`` (default 1, 2, ...: one value
        per step, as for curves made in memory)."""
        if env in self.steps:
            return self.steps[env]
        return np.arange(1, self.curves[env].shape[1] + 1)

    def length(self, env: str) -> int:
        """Env steps of the runs on ``env`` (the last column's step)."""
        return int(self.steps_of(env)[-1])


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
    used: list[tuple[LabelResult, str]] = field(default_factory=list)
    """The variants (and environments) read since the last :meth:`row`: the row made next
    rests on them (its seeds, see :attr:`ClaimRow.provisional`). Shared by the contexts
    :meth:`on` makes."""

    def entry(self, role: Role) -> LabelResult | None:
        """The variant playing ``role``: of those that match, the one with the fewest other
        overrides (the plain configuration), the first in the spec on a tie; for a role
        with ``borrow`` that this experiment lacks, the same from the first other
        experiment that ran it on the claim's environment (:meth:`source` names it)."""
        found = self._found(role)[0]
        if found is not None:
            self.read(found)
        return found

    def read(self, entry: LabelResult, env: str | None = None) -> LabelResult:
        """Note that the next row rests on ``entry``'s runs on ``env`` (default: the
        context's environment); returns ``entry``."""
        env = env or self.env
        if env in entry.curves and not any(e is entry and v == env for e, v in self.used):
            self.used.append((entry, env))
        return entry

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

    def row(
        self,
        claim: str,
        paper: str,
        measured: str,
        verdict: str,
        probability: float | None = None,
    ) -> ClaimRow:
        """The row ``claim`` of this experiment; it rests on the variants read since the
        last row (provisional if one has fewer than :data:`PAPER_SEEDS` seeds)."""
        basis = tuple(
            (
                entry.label,
                entry.algorithm,
                env,
                len(entry.curves[env]),
                entry.length(env),
                entry.algorithm == "ba2c"
                and entry.length(env) > FLOOR_BINDS
                and entry.overrides.get("lr_floor") != 0.0,
            )
            for entry, env in self.used
        )
        self.used.clear()
        few = [f"{b[0]} n={b[3]}" for b in basis if b[3] < PAPER_SEEDS]
        provisional = f"{', '.join(few)} of the paper's {PAPER_SEEDS} seeds" if few else ""
        return ClaimRow(
            f"{self.experiment}: {claim}",
            paper,
            measured,
            verdict,
            probability=probability,
            provisional=provisional,
            experiments=tuple(self.experiment.split(", ")),
            basis=basis,
        )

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
        "other seeds. Named where the bootstrap probability over seeds (the P column) is "
        "between 0.2 and 0.8, or the row rests on fewer seeds than the paper's: five other "
        "seeds could reverse such a verdict"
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
    "exploration": (
        "the exploration std S = expansion x s and the pseudo targets' clip kappa x S "
        "grow with both beta_actor and expansion: the actor's predicted std s sits just "
        "above beta_actor for most of a run (measured on Pendulum, docs/results/README.md, "
        "'fig7 and fig8'), so beta_actor 0.07 and expansion 5.0 both explore about a "
        "quarter to two fifths wider than the default. The reference implementation forms "
        "s, S and the clip the same way (read against its code: no deviation), so the "
        "sweep's optimum moving to more exploration is a finding of these runs"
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
    pooled: bool = False
    """Judged once for the whole report on the union of the variants of every experiment
    that names it (the same runs are one finding, not one per figure)."""


CLAIMS: dict[str, Claim] = {}


def claim_check(
    name: str, where: str, bearing: tuple[str, ...] = ("seeds",), pooled: bool = False
) -> Callable[[Callable[[ClaimContext], list[ClaimRow]]], Callable[[ClaimContext], list[ClaimRow]]]:
    unknown = [key for key in bearing if key not in DIFFERENCES]
    if unknown:
        raise ValueError(
            f"claim {name!r}: unknown differences {unknown}; known: {list(DIFFERENCES)}"
        )

    def register(
        check: Callable[[ClaimContext], list[ClaimRow]],
    ) -> Callable[[ClaimContext], list[ClaimRow]]:
        CLAIMS[name] = Claim(name, where, check, bearing, pooled)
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


def bearing_of(row: ClaimRow, candidates: Sequence[str]) -> tuple[str, ...]:
    """The :data:`DIFFERENCES` among ``candidates`` that can bear on ``row`` by what it
    measured: seeds where its probability is undecided (or unknown) or it is provisional;
    R-2 where a BA2C run it rests on is long enough for the floor to bind; R-3 where it
    rests on BA2C runs of an environment whose episodes terminate; the baselines where it
    rests on a PPO library; the others always."""
    p = row.probability
    measured = {
        "seeds": p is None or 1.0 - DECISIVE < p < DECISIVE or bool(row.provisional),
        "R-2": any(b[5] for b in row.basis),
        "R-3": any(b[1] == "ba2c" and b[2] in TERMINATING for b in row.basis),
        "baselines": any(b[1] in LIBRARIES for b in row.basis),
    }
    return tuple(key for key in candidates if measured.get(key, True))


def _judged(claim: Claim, rows: list[ClaimRow]) -> list[ClaimRow]:
    return [
        row._replace(paper=f"{row.paper} ({claim.where})", bearing=bearing_of(row, claim.bearing))
        for row in rows
    ]


def run_claims(
    experiment: str,
    names: Sequence[str],
    labels: Sequence[LabelResult],
    others: Mapping[str, Sequence[LabelResult]] | None = None,
) -> list[ClaimRow]:
    """The rows of the claims ``names`` (in that order) on one experiment's results;
    ``others``: the report's experiments, by name, for roles a claim may borrow. A pooled
    claim is judged on this experiment alone here (:func:`judge_report` pools it)."""
    check_claim_names(experiment, names)
    context = ClaimContext(experiment, labels, others=others or {})
    rows: list[ClaimRow] = []
    for name in names:
        rows += _judged(CLAIMS[name], CLAIMS[name].check(context))
    return rows


def _runs_of(entry: LabelResult) -> frozenset:
    """What makes two collected variants the same runs: their records' keys (else the
    label and configuration, for curves made in memory)."""
    keys = frozenset(r.key for records in entry.records.values() for r in records)
    return keys or frozenset(
        [(entry.label, entry.algorithm, repr(sorted(entry.overrides.items())))]
    )


def judge_report(
    collected: Mapping[str, Sequence[LabelResult]],
    claims_of: Mapping[str, Sequence[str]],
) -> list[ClaimRow]:
    """The rows of every experiment's claims (``claims_of``: the names each experiment's
    spec lists), in the experiments' order. A pooled claim (:attr:`Claim.pooled`) gives one
    row set at the first experiment naming it, judged on the variants of all of them (each
    set of runs once); rows of different experiments that measured the same thing the same
    way (the same runs) are merged into one row listing the experiments."""
    rows: list[ClaimRow] = []
    pooled_done: set[str] = set()
    for experiment, labels in collected.items():
        names = list(claims_of.get(experiment, ()))
        check_claim_names(experiment, names)
        for name in names:
            claim = CLAIMS[name]
            if not claim.pooled:
                rows += run_claims(experiment, [name], labels, collected)
                continue
            if name in pooled_done:
                continue
            pooled_done.add(name)
            sharing = [e for e in collected if name in claims_of.get(e, ())]
            union: list[LabelResult] = []
            seen: set[frozenset] = set()
            for other in sharing:
                for entry in collected[other]:
                    runs = _runs_of(entry)
                    if entry.curves and runs not in seen:
                        seen.add(runs)
                        union.append(entry)
            context = ClaimContext(", ".join(sharing), union, others=collected)
            rows += _judged(claim, claim.check(context))
    return merge_rows(rows)


def merge_rows(rows: Sequence[ClaimRow]) -> list[ClaimRow]:
    """One row per finding: rows of different experiments with the same check, measured
    numbers and verdict (the same runs, read again by another figure) become one, listing
    the experiments, at the place of the first."""
    merged: list[ClaimRow] = []
    index: dict[tuple, int] = {}
    for row in rows:
        what = row.claim.split(": ", 1)[-1]
        key = (what, row.measured, row.verdict, row.basis)
        if key in index:
            first = merged[index[key]]
            experiments = first.experiments + tuple(
                e for e in row.experiments if e not in first.experiments
            )
            merged[index[key]] = first._replace(
                claim=f"{', '.join(experiments)}: {what}", experiments=experiments
            )
        else:
            index[key] = len(merged)
            merged.append(row)
    return merged


MOUNTAIN_CAR = "MountainCarContinuous-v0"
INVERTED_PENDULUM = "InvertedPendulum-v5"
DOUBLE_PENDULUM = "InvertedDoublePendulum-v5"
REACHER = "Reacher-v5"
SWIMMER = "Swimmer-v5"
HALF_CHEETAH = "HalfCheetah-v5"


BIPEDAL = "BipedalWalker-v3"

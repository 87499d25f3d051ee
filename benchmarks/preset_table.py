"""The presets against the paper's BA2C and the libraries, from the committed run records.

Reads every record in ``docs/results/data`` (or ``--data``) and prints, per environment,
the IQM over seeds of the final level (each seed's mean over the last tenth of its curve)
with its 95% stratified-bootstrap CI, the IQM of the curve at 25.6k steps (10k for BOAC),
the env steps until the median curve reaches the environment's level, and the probability
of improvement P(preset > SB3 PPO) (BOAC: > SB3 SAC). Then the counts of issue's bars:
environments where the BA2C preset ends at or above SB3 PPO (a tie: within 0.5% of |SB3|
+ 0.002), HalfCheetah's final level, and environments where it keeps the paper BA2C's
level at 25.6k (the same tie rule).

Run: ``python benchmarks/preset_table.py [--data DIR] [--experiment NAME] [--boac-experiment
NAME]``: the grids of the newest frozen presets by default, or the grid ``NAME`` of an
earlier one (``tuned``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ba2c.experiments.claims.presets import HALFCHEETAH_LEVEL, tie_or_above
from ba2c.experiments.runner import expand
from ba2c.experiments.specs import (
    ALL_ENVS,
    BOAC_PRESET_GRIDS,
    EXPERIMENTS,
    LEVELS,
    OFFPOLICY,
    PRESET_GRIDS,
)
from ba2c.experiments.stats import (
    iqm,
    probability_of_improvement,
    steps_to_level,
    stratified_bootstrap_ci,
)
from ba2c.run_folder import RunData, data_path

ROOT = Path(__file__).resolve().parents[1]
#: The BA2C presets' grids are the experiments of PRESET_GRIDS, the BOAC presets' those of
#: BOAC_PRESET_GRIDS (``boac-NAME``), each labelled by its first variant; a grid not run
#: yet leaves the preset's cells at "-".
PAPER_BA2C = "BA2C (FG actor, FG critic)"
PPO = ("SB3 PPO", "RLlib PPO", "Dopamine PPO")


def final_level(run: RunData) -> float:
    """The run's final level: the mean of the last tenth of its curve."""
    return float(np.mean(run.curve[int(len(run.curve) * 0.9) :]))


def value_at(run: RunData, step: int) -> float:
    """The curve at the last kept env step at or before ``step``."""
    return float(run.curve[np.flatnonzero(run.curve_steps <= step)[-1]])


class Records:
    """The records of ``data`` found by the runs of the built-in experiments (each run's
    key is the hash of its complete configuration, so a record is exactly that run)."""

    def __init__(self, data: Path) -> None:
        self.data = data

    def runs(self, experiment: str, label: str, env: str) -> list[RunData]:
        if experiment not in EXPERIMENTS:
            return []
        found = []
        for run in expand(EXPERIMENTS[experiment]):
            path = data_path(self.data, run.key)
            if run.label == label and run.env == env and path.exists():
                found.append(RunData.read(path))
        return found


def summary(runs: list[RunData], early: int) -> dict[str, object]:
    finals = np.array([final_level(r) for r in runs])
    low, high = stratified_bootstrap_ci(iqm, finals[:, None])
    return {
        "n": len(runs),
        "finals": finals,
        "final": iqm(finals),
        "ci": (low, high),
        "early": iqm(np.array([value_at(r, early) for r in runs])),
        "curves": np.stack([r.curve for r in runs]),
        "steps": runs[0].curve_steps,
    }


def _cell(s: dict[str, object] | None) -> str:
    if s is None:
        return "-"
    low, high = s["ci"]  # type: ignore[misc]
    return f"{s['final']:.3f} [{low:.3f}, {high:.3f}] (n={s['n']})"


def _reach(s: dict[str, object] | None, level: float) -> str:
    if s is None:
        return "-"
    step = steps_to_level(s["curves"], level, s["steps"])  # type: ignore[arg-type]
    return "never" if step is None else f"{step / 1000:.0f}k"


def ba2c_table(
    records: Records, experiment: str, steps: int = 256_000, early: int = 25_600
) -> list[str]:
    """The BA2C preset of the grid ``experiment`` (its first variant) per environment."""
    preset_label = EXPERIMENTS[experiment].variants[0].label
    lines = [
        f"{preset_label} ({steps:,} steps): IQM final [95% CI], IQM at "
        f"{early / 1000:.1f}k, steps to the level (median curve), P(preset > SB3 PPO)",
        "",
        "| env | preset | paper BA2C | SB3 PPO | RLlib PPO | Dopamine PPO | at 25.6k: "
        "preset / paper / SB3 | to level: preset / paper / SB3 | P(> SB3) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    above = keeps = judged = 0
    cheetah = None
    for env in ALL_ENVS:
        found = {
            preset_label: records.runs(experiment, preset_label, env),
            **{label: records.runs("fig14", label, env) for label in (PAPER_BA2C, *PPO)},
        }
        get = {label: summary(runs, early) if runs else None for label, runs in found.items()}
        preset, paper, sb3 = get[preset_label], get[PAPER_BA2C], get["SB3 PPO"]
        level = LEVELS[env][-1]
        p = (
            f"{probability_of_improvement(preset['finals'][:, None], sb3['finals'][:, None]):.2f}"
            if preset and sb3
            else "-"
        )
        early_cells = " / ".join(f"{s['early']:.3f}" if s else "-" for s in (preset, paper, sb3))
        reach = " / ".join(_reach(s, level) for s in (preset, paper, sb3))
        lines.append(
            f"| {env} | {_cell(preset)} | {_cell(paper)} | {_cell(sb3)} | "
            f"{_cell(get['RLlib PPO'])} | {_cell(get['Dopamine PPO'])} | {early_cells} | "
            f"{reach} (level {level:g}) | {p} |"
        )
        if preset and sb3 and paper:
            judged += 1
            above += tie_or_above(preset["final"], sb3["final"])  # type: ignore[arg-type]
            keeps += tie_or_above(preset["early"], paper["early"])  # type: ignore[arg-type]
        if env == "HalfCheetah-v5" and preset:
            cheetah = preset["final"]
    lines += [
        "",
        f"at or above SB3 PPO at the end: {above} of {judged} environments (required: 4 of 8)",
        f"HalfCheetah-v5 final: {'-' if cheetah is None else f'{cheetah:.3f}'} (required: >= 0.5)",
        f"keeps the paper BA2C's level at 25.6k: {keeps} of {judged} (required: 6 of 8)",
    ]
    return lines


def boac_table(records: Records, experiment: str, early: int = 10_000) -> list[str]:
    """The BOAC preset of the grid ``experiment`` (its first variant) per environment,
    beside offpolicy's default BOAC and SB3 SAC, and the bars: at or above SAC at 10k on
    Pendulum, >= 0.5 at the end on HalfCheetah (IQMs over seeds; the tie rule of BA2C's)."""
    preset_label = EXPERIMENTS[experiment].variants[0].label
    lines = [
        f"{preset_label} ({OFFPOLICY.steps:,} steps): IQM at {early / 1000:.0f}k and "
        "IQM final [95% CI]",
        "",
        "| env | at 10k: preset / BOAC / SAC | final: preset | BOAC | SAC | P(final > SAC) |",
        "|---|---|---|---|---|---|",
    ]
    bars = {}
    for env in OFFPOLICY.envs:
        found = {
            preset_label: records.runs(experiment, preset_label, env),
            **{label: records.runs("offpolicy", label, env) for label in ("BOAC", "SB3 SAC")},
        }
        get = {label: summary(runs, early) if runs else None for label, runs in found.items()}
        preset, sac = get[preset_label], get["SB3 SAC"]
        bars[env] = (preset, sac)
        p = (
            f"{probability_of_improvement(preset['finals'][:, None], sac['finals'][:, None]):.2f}"
            if preset and sac
            else "-"
        )
        early_cells = " / ".join(f"{s['early']:.3f}" if s else "-" for s in get.values())
        lines.append(
            f"| {env} | {early_cells} | {_cell(preset)} | {_cell(get['BOAC'])} | "
            f"{_cell(sac)} | {p} |"
        )
    preset, sac = bars["Pendulum-v1"]
    pendulum = "-"
    if preset and sac:
        ahead = tie_or_above(float(preset["early"]), float(sac["early"]))  # type: ignore[arg-type]
        pendulum = f"{preset['early']:.3f} against SB3 SAC's {sac['early']:.3f}: " + (
            "met" if ahead else "NOT MET"
        )
    preset = bars["HalfCheetah-v5"][0]
    cheetah = "-"
    if preset:
        final = float(preset["final"])  # type: ignore[arg-type]
        cheetah = f"{final:.3f}: " + ("met" if final >= HALFCHEETAH_LEVEL else "NOT MET")
    return [
        *lines,
        "",
        f"Pendulum-v1 at {early / 1000:.0f}k: {pendulum} (required: at or above)",
        f"HalfCheetah-v5 final: {cheetah} (required: >= {HALFCHEETAH_LEVEL:g})",
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT / "docs" / "results" / "data")
    parser.add_argument(
        "--experiment",
        choices=PRESET_GRIDS,
        default=PRESET_GRIDS[-1],
        help="the BA2C preset's grid (default: the newest preset's)",
    )
    parser.add_argument(
        "--boac-experiment",
        choices=[f"boac-{name}" for name in BOAC_PRESET_GRIDS],
        default=f"boac-{BOAC_PRESET_GRIDS[-1]}",
        help="the BOAC preset's grid (default: the newest preset's)",
    )
    args = parser.parse_args(argv)
    records = Records(args.data)
    print(
        "\n".join(
            [*ba2c_table(records, args.experiment), "", *boac_table(records, args.boac_experiment)]
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

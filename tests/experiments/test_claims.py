"""The claims check: each experiment's spec names the claims the report checks, each claim
gives "consistent" / "not consistent" / "inconclusive" on synthetic curves made to agree with
the paper, to contradict it, or to leave it undecided; "barely improves" is measured from the
untrained policy's level, which the check recovers from the curve (the curve's base case is a
fixed number, not the policy's)."""

from __future__ import annotations

import csv
import json
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ba2c import run_folder as rf
from ba2c.agent.curve import LearningCurve, base_case, rewards_from_curve
from ba2c.cli import main
from ba2c.experiments import EXPERIMENTS, ExperimentSpec, Variant, get_spec, load_spec_file
from ba2c.experiments.claims import CLAIMS, DIFFERENCES, VERDICTS, ClaimRow, claim_check
from ba2c.experiments.report import (
    INITIAL_STEPS,
    LabelResult,
    claims_rows,
    claims_summary,
    claims_table,
    disagreements,
    write_report,
)
from ba2c.experiments.runner import RunSpec
from ba2c.experiments.specs import PAPER_EXPERIMENTS

STEPS = 6000
ENV = "Pendulum-v1"
#: The verdicts each claim check gave in this module's tests (see the last test).
PRODUCED: dict[str, set[str]] = {}


def _curve(first: float, last: float, seed: int) -> np.ndarray:
    """A Pendulum-like curve whose rewards move linearly from ``first`` to ``last``."""
    noise = np.random.default_rng(seed).normal(0.0, 0.5, STEPS)
    curve = LearningCurve(-7.0)
    curve.extend(np.linspace(first, last, STEPS) + noise)
    return curve.values()


def _label(algorithm: str, first: float, last: float) -> LabelResult:
    entry = LabelResult(algorithm, algorithm, {}, "#000000")
    entry.curves[ENV] = np.stack([_curve(first, last, s) for s in range(3)])
    return entry


def _rows(rllib_last: float) -> dict[str, tuple]:
    fig1d = [
        _label("ba2c", -6.0, -1.0),
        _label("sb3", -6.0, -2.0),
        _label("rllib", -6.0, rllib_last),
        _label("dopamine", -6.0, -6.0),
    ]
    rows = claims_rows({"fig1d": fig1d})
    return {row[0]: row for row in rows}


def test_rewards_are_recovered_from_the_curve():
    rewards = np.random.default_rng(1).normal(-6.0, 3.0, 5000)
    curve = LearningCurve(-7.0)
    curve.extend(rewards)
    np.testing.assert_allclose(rewards_from_curve(curve.values(), -7.0), rewards, atol=1e-10)


def test_a_flat_learner_barely_improves_and_a_learning_one_does_not():
    rows = _rows(rllib_last=-3.0)
    flat = rows["fig1d: Dopamine PPO barely improves on Pendulum"]
    assert flat[3] == "consistent"
    # the untrained level is about -6 (not the base case -7): a flat learner gains ~0
    assert f"vs its first {INITIAL_STEPS:,} steps" in flat[2]
    assert abs(float(flat[2].split()[0])) < 0.5
    assert rows["fig1d: RLlib PPO barely improves on Pendulum"][3] == "not consistent"


def test_claims_that_were_not_run_say_so():
    fig1d = [_label("ba2c", -6.0, -1.0)]
    rows = {row[0]: row for row in claims_rows({"fig1d": fig1d})}
    assert rows["fig1d: RLlib PPO barely improves on Pendulum"][2:4] == (
        "no RLlib PPO variant in fig1d",
        "inconclusive",
    )
    # a variant of the spec without finished runs
    fig1d.append(LabelResult("RLlib PPO", "rllib", {}, "#000000"))
    rows = {row[0]: row for row in claims_rows({"fig1d": fig1d})}
    assert rows["fig1d: RLlib PPO barely improves on Pendulum"][2:4] == (
        "RLlib PPO not run on Pendulum-v1",
        "inconclusive",
    )


# --- synthetic curves that reach given levels at given steps --------------------------------


def _reaching(length: int, seeds: int = 3, final: float | None = None, **levels: int) -> np.ndarray:
    """Curves ``(seeds, length)`` at -7 that first reach each level (``m4=40_000``: -4 at
    40k steps, ``m3``: -3, ``m2``: -2) at the given env step; ``final`` sets the last value."""
    curve = np.full(length, -7.0)
    for key, step in levels.items():
        curve[step - 1 :] = np.maximum(curve[step - 1 :], -int(key[1:]) + 0.01)
    if final is not None:
        curve[-1] = final
    return np.stack([curve] * seeds)


def _entry(
    label: str, algorithm: str = "ba2c", curves: np.ndarray | None = None, **overrides
) -> LabelResult:
    entry = LabelResult(label, algorithm, overrides, "#000000")
    if curves is not None:
        entry.curves[ENV] = curves
    return entry


def _check(name: str, labels: list[LabelResult]) -> list[tuple[str, str, str, str]]:
    spec = ExperimentSpec(
        "mine",
        "mine",
        tuple(Variant(e.label, e.algorithm, e.overrides) for e in labels),
        claims=(name,),
    )
    rows = claims_rows({"mine": labels}, {"mine": spec})
    assert rows and all(row.verdict in VERDICTS for row in rows)
    PRODUCED.setdefault(name, set()).update(row.verdict for row in rows)
    return rows


def _verdicts(name: str, labels: list[LabelResult]) -> list[str]:
    return [row.verdict for row in _check(name, labels)]


N = 256_000


def test_pendulum_minus3():
    def verdicts(ba2c, sb3, length=N):
        return _verdicts(
            "pendulum_minus3",
            [
                _entry("BA2C", curves=_reaching(length, **({"m3": ba2c} if ba2c else {}))),
                _entry("SB3", "sb3", _reaching(length, **({"m3": sb3} if sb3 else {}))),
            ],
        )

    assert verdicts(80_000, 160_000) == ["consistent", "consistent"]
    assert verdicts(150_000, 50_000) == ["not consistent", "not consistent"]
    assert verdicts(None, None) == ["not consistent", "not consistent"]  # never within 256k
    # never within a 100k run contradicts neither "by 120k" nor "by 240k"
    assert verdicts(None, None, length=100_000) == ["inconclusive", "inconclusive"]
    rows = _check(
        "pendulum_minus3",
        [_entry("BA2C", curves=_reaching(N, m3=57_000)), _entry("SB3", "sb3", _reaching(N))],
    )
    assert [row.measured for row in rows] == ["57k", "never within 256k"]


def test_pendulum_minus4_ratio():
    def rows(ba2c, sb3):
        return _check(
            "pendulum_minus4_ratio",
            [
                _entry("BA2C", curves=_reaching(N, **({"m4": ba2c} if ba2c else {}))),
                _entry("SB3", "sb3", _reaching(N, **({"m4": sb3} if sb3 else {}))),
            ],
        )

    consistent = rows(48_000, 138_000)[0]
    assert consistent.verdict == "consistent" and consistent.measured.startswith("2.9x")
    assert rows(100_000, 60_000)[0].verdict == "not consistent"
    # read both ways: 1.25x is not the "even stronger" advantage of up to three times
    assert rows(48_000, 60_000)[0].verdict == "not consistent"
    assert rows(30_000, 200_000)[0].verdict == "not consistent"  # 6.7x: far more than 3x
    assert rows(None, 60_000)[0].verdict == "not consistent"
    # SB3 never within 256k: at least 4.3x, beyond the band; at least 2.6x: could be in it
    assert rows(60_000, None)[0].verdict == "not consistent"
    assert rows(100_000, None)[0].verdict == "inconclusive"
    assert rows(None, None)[0].verdict == "inconclusive"


def test_sb3_wins_late():
    def verdict(ba2c_final, sb3_final):
        return _verdicts(
            "sb3_wins_late",
            [
                _entry("BA2C", curves=_reaching(1000, final=ba2c_final)),
                _entry("SB3", "sb3", _reaching(1000, final=sb3_final)),
            ],
        )

    assert verdict(-1.77, -0.98) == ["consistent"]
    assert verdict(-0.98, -1.77) == ["not consistent"]


def test_rllib_dopamine_flat_is_inconclusive_when_ba2c_does_not_learn_either():
    labels = [
        _label("ba2c", -6.0, -6.0),
        _label("rllib", -6.0, -6.0),
        _label("dopamine", -6.0, -6.0),
    ]
    assert _verdicts("rllib_dopamine_flat", labels) == ["inconclusive", "inconclusive"]


def _with_mse(entry: LabelResult, mse: float | None) -> LabelResult:
    """Give ``entry`` two run records whose metrics.csv logged a critic MSE of ``mse / 2``
    and ``3 mse / 2`` (per-update means ~``mse``; no MSE column for None), read through
    the compact record of real run folders."""
    for seed in range(2):
        folder = Path(tempfile.mkdtemp())
        run = RunSpec(entry.label, entry.algorithm, ENV, seed, 4096, dict(entry.overrides))
        rf.write_curve(folder, np.linspace(-7.0, -3.0, 4096))
        rf.write_episodes(folder, [])
        with open(folder / rf.METRICS, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["step", "critic/mse_value_vs_td_target" if mse else "other"])
            # three updates in the first 2048-step bin, one in the second
            writer.writerows(
                [
                    [8, 0.5 * (mse or 1)],
                    [16, 0.5 * (mse or 1)],
                    [2048, 1.5 * (mse or 1)],
                    [4096, 1.5 * (mse or 1)],
                ]
            )
        rf.write_record(
            folder,
            {"run": run.__dict__, "key": run.key, "config": run.full_config(), "seconds": 1.0},
        )
        entry.records.setdefault(ENV, []).append(rf.RunData.from_folder(folder))
    return entry


def test_critic_mse_lower():
    def rows(fg_mse, torch_mse):
        fg = _with_mse(_entry("FG", curves=_reaching(1000)), fg_mse)
        torch = _with_mse(
            _entry("PyTorch critic", curves=_reaching(1000), critic="torch"), torch_mse
        )
        return _check("critic_mse_lower", [fg, torch])

    consistent = rows(0.658, 10.5)[0]
    assert consistent.verdict == "consistent"
    assert consistent.measured == "FG 0.658 vs PyTorch 10.5 (16.0x)"
    lower = rows(1.0, 3.0)[0]
    assert lower.verdict == "not consistent" and lower.measured.endswith("lower but not 10x")
    assert rows(1.0, 0.5)[0].verdict == "not consistent"
    missing = rows(None, None)[0]
    assert missing.verdict == "inconclusive" and "no critic MSE" in missing.measured


def test_the_critic_mse_is_the_mean_over_updates_from_the_bins():
    record = _with_mse(_entry("FG", curves=_reaching(1000)), 2.0).records[ENV][0]
    mean, count = record.metrics["critic/mse_value_vs_td_target"]
    np.testing.assert_array_equal(count, [3, 1])
    np.testing.assert_allclose(mean, [(1.0 + 1.0 + 3.0) / 3, 3.0], rtol=1e-7)
    # the mean of the four updates (1, 1, 3, 3), not the mean of the two bins
    assert record.metric_mean("critic/mse_value_vs_td_target") == pytest.approx(2.0, rel=1e-7)


def test_pendulum_fg_faster():
    def verdict(fg, torch):
        return _verdicts(
            "pendulum_fg_faster",
            [
                _entry("FG", curves=_reaching(N, **({"m3": fg} if fg else {}))),
                _entry(
                    "Torch",
                    curves=_reaching(N, **({"m3": torch} if torch else {})),
                    actor="torch",
                    critic="torch",
                ),
            ],
        )

    assert verdict(57_000, 150_000) == ["consistent"]
    assert verdict(57_000, None) == ["consistent"]
    assert verdict(150_000, 57_000) == ["not consistent"]
    assert verdict(None, 57_000) == ["not consistent"]
    assert verdict(None, None) == ["inconclusive"]


def test_pendulum_torch_actor_twice():
    def rows(fg, torch, length=N):
        return _check(
            "pendulum_torch_actor_twice",
            [
                _entry("FG", curves=_reaching(length, **({"m2": fg} if fg else {}))),
                # the PyTorch pair must not be taken for the PyTorch actor with the FG critic
                _entry(
                    "Torch pair", curves=_reaching(length, m2=1000), actor="torch", critic="torch"
                ),
                _entry(
                    "Torch actor",
                    curves=_reaching(length, **({"m2": torch} if torch else {})),
                    actor="torch",
                ),
            ],
        )

    twice = rows(90_000, 180_000)[0]
    assert twice.verdict == "consistent"
    assert twice.measured.startswith("2.0x at -2 (PyTorch actor 180k vs FG 90k); the ratio by ")
    assert rows(90_000, 100_000)[0].verdict == "not consistent"  # 1.1x: about the same
    assert rows(40_000, 200_000)[0].verdict == "not consistent"  # 5x: far more than double
    assert rows(200_000, 90_000)[0].verdict == "not consistent"  # PyTorch actor faster
    assert rows(None, 90_000)[0].verdict == "not consistent"
    # the PyTorch actor never reaches -2: at least 256k/50k = 5.1x, more than "about twice"
    assert rows(50_000, None)[0].verdict == "not consistent"
    # at least 256k/150k = 1.7x: could still be about twice
    bounded = rows(150_000, None)[0]
    assert bounded.verdict == "inconclusive" and bounded.measured.startswith("> 1.7x")
    assert rows(None, None)[0].verdict == "inconclusive"


# --- the registry and the specs -------------------------------------------------------------


def test_every_claim_is_documented_with_the_papers_statement_and_place():
    assert set(CLAIMS) >= {
        "pendulum_minus3",
        "pendulum_minus4_ratio",
        "sb3_wins_late",
        "rllib_dopamine_flat",
        "critic_mse_lower",
        "pendulum_fg_faster",
        "pendulum_torch_actor_twice",
    }
    for claim in CLAIMS.values():
        doc = claim.check.__doc__ or ""
        assert "§" in claim.where or "App." in claim.where, claim.name
        assert '"' in doc and ("§" in doc or "App." in doc), claim.name


def test_every_claim_names_the_documented_differences_that_bear_on_it():
    for claim in CLAIMS.values():
        assert claim.bearing and set(claim.bearing) <= set(DIFFERENCES), claim.name
    # termination (R-3) matters only where episodes terminate
    assert "R-3" in CLAIMS["inverted_pendulum_libraries"].bearing
    assert "R-3" in CLAIMS["mountaincar_ba2c_zero_fastest"].bearing
    assert "R-3" not in CLAIMS["pendulum_minus3"].bearing
    assert "R-3" not in CLAIMS["early_hump"].bearing  # Swimmer, HalfCheetah: no termination
    # Fig. 3 runs without the R-2 floor, as the reference did; Fig. 6 runs 640k steps with it
    assert "R-2" not in CLAIMS["decay_099_fails"].bearing
    assert "R-2" in CLAIMS["advantage_norm_no_difference"].bearing
    assert CLAIMS["boac_vs_sac"].bearing == ("goal",)
    assert "baselines" in CLAIMS["sb3_wins_late"].bearing
    with pytest.raises(ValueError, match="unknown differences"):
        claim_check("x", "§5", ("no such difference",))


def test_contradicted_claims_are_listed_with_what_bears_on_them():
    agree = ClaimRow("e: a", "p", "m", "consistent", ("seeds",))
    contradicted = ClaimRow("e: b", "~2x (§5.1)", "1.1x", "not consistent", ("seeds", "R-3"))
    undecided = ClaimRow("e: c", "p", "not run", "inconclusive", ("baselines",))
    assert disagreements([agree, undecided]) == []
    lines = disagreements([agree, contradicted, undecided])
    text = "\n".join(lines)
    assert "- e: b: paper ~2x (§5.1); measured 1.1x. Bearing on it: **seeds**, **R-3**." in text
    assert "e: a" not in text and "e: c" not in text
    # each named difference spelled out once, the others not at all
    assert text.count(DIFFERENCES["R-3"]) == 1 and text.count(DIFFERENCES["seeds"]) == 1
    assert DIFFERENCES["baselines"] not in text


def test_the_claims_summary_counts_verdicts_and_names_the_contradicted_claims():
    agree = ClaimRow("e: a", "p", "m", "consistent")
    contradicted = ClaimRow("e: b", "~2x (§5.1)", "1.1x", "not consistent", ("seeds",))
    undecided = ClaimRow("e: c", "p", "not run", "inconclusive")
    assert claims_summary([]) == []
    assert claims_summary([agree, undecided]) == [
        "Claims check: In all, 2 findings: 1 consistent, 0 not consistent, 1 inconclusive."
    ]
    assert claims_summary([agree, contradicted, undecided]) == [
        "Claims check: In all, 3 findings: 1 consistent, 1 not consistent, 1 inconclusive.",
        "Findings not consistent with the claim they check (the report says what bears on each):",
        "  - e: b: measured 1.1x",
    ]


def test_the_claims_table_ends_with_the_contradicted_claims_and_their_reasons():
    fig1d = [
        _label("ba2c", -6.0, -1.0),
        _label("sb3", -6.0, -2.0),
        _label("rllib", -6.0, -6.0),
        _label("dopamine", -6.0, -6.0),
    ]
    lines = claims_table({"fig1d": fig1d})
    text = "\n".join(lines)
    # SB3 ends below BA2C here: the paper's "SB3 wins late" is contradicted
    assert "| fig1d: SB3 PPO wins late on Pendulum (higher final value) |" in text
    verdicts = [
        line.split(" | ")[-2].removesuffix(" (provisional)")
        for line in lines
        if line.startswith("| fig1d: ")
    ]
    assert len(verdicts) == 6 and verdicts.count("not consistent") == 1  # 4 claims, 6 rows
    tally = (
        f"In all, 6 findings: {verdicts.count('consistent')} consistent, 1 not consistent, "
        f"{verdicts.count('inconclusive')} inconclusive (6 of them provisional: resting on "
        "fewer seeds than the paper's 5)."
    )
    assert tally in lines
    section = text[text.index("### The claims these runs contradict") :]
    assert "fig1d: SB3 PPO wins late on Pendulum" in section
    assert "**seeds**, **baselines**" in section and DIFFERENCES["baselines"] in section


def test_every_claim_is_checked_by_a_built_in_figure_and_listed_in_the_readme():
    used = {name for spec in EXPERIMENTS.values() for name in spec.claims}
    assert used == set(CLAIMS)
    # the paper's claims are tabulated in the README (BOAC's goals: docs/offpolicy.md §8)
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    paper = {name for figure in PAPER_EXPERIMENTS for name in EXPERIMENTS[figure].claims}
    for name in paper:
        assert f"| `{name}` |" in readme, name
    # the presets' bars are tabulated beside their studies
    presets = (Path(__file__).parents[2] / "docs" / "presets.md").read_text()
    for name in {*EXPERIMENTS["tuned"].claims} - {*EXPERIMENTS["offpolicy"].claims}:
        assert f"| `{name}` |" in presets, name
    assert EXPERIMENTS["fig1d"].claims[:4] == (
        "pendulum_minus3",
        "pendulum_minus4_ratio",
        "sb3_wins_late",
        "rllib_dopamine_flat",
    )


def test_every_paper_figure_names_its_claims():
    for name in EXPERIMENTS:
        if name.startswith("fig"):
            assert EXPERIMENTS[name].claims, name
    for name in ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9"):
        assert EXPERIMENTS[name].claims, name
    for name in ("fig11", "fig12", "fig13", "fig14"):
        assert "early_hump" in EXPERIMENTS[name].claims, name
    assert set(EXPERIMENTS["fig14"].claims) >= {
        "mountaincar_ba2c_zero_fastest",
        "inverted_pendulum_libraries",
        "double_pendulum_libraries",
        "reacher_ba2c_fastest",
        "halfcheetah_libraries_ahead",
    }


def test_every_built_in_claim_resolves_and_says_what_is_missing_when_nothing_ran():
    for spec in EXPERIMENTS.values():
        assert set(spec.claims) <= set(CLAIMS), spec.name
        labels = [
            LabelResult(v.label, v.algorithm, dict(v.overrides), "#000000") for v in spec.variants
        ]
        rows = claims_rows({spec.name: labels})
        assert len(rows) >= len(spec.claims)
        for row in rows:
            assert row.claim.startswith(f"{spec.name}: ")
            assert row.verdict == "inconclusive", row
            assert "run on " in row.measured or "no SB3 PPO variant" in row.measured, row


def test_rows_follow_the_order_of_the_specs_claims():
    labels = [
        _entry("BA2C", curves=_reaching(N, m4=40_000, m3=60_000)),
        _entry("SB3", "sb3", _reaching(N, m4=100_000, m3=150_000)),
    ]
    for claims, expected in (
        (("sb3_wins_late", "pendulum_minus4_ratio"), ("wins late", "at -4")),
        (("pendulum_minus4_ratio", "sb3_wins_late"), ("at -4", "wins late")),
    ):
        spec = ExperimentSpec(
            "mine", "mine", (Variant("BA2C"), Variant("SB3", "sb3")), claims=claims
        )
        rows = claims_rows({"mine": labels}, {"mine": spec})
        assert [text in row.claim for row, text in zip(rows, expected, strict=True)] == [True] * 2
    with pytest.raises(ValueError, match="no spec by that name"):
        claims_rows({"unknown": labels})


def test_unknown_claim_names_raise_at_spec_construction():
    with pytest.raises(
        ValueError, match="unknown claim 'pendulum_fastest'; known claims: pendulum_minus3, "
    ):
        ExperimentSpec("mine", "mine", (Variant("BA2C"),), claims=("pendulum_fastest",))
    with pytest.raises(ValueError, match="listed twice"):
        ExperimentSpec(
            "mine", "mine", (Variant("BA2C"),), claims=("sb3_wins_late", "sb3_wins_late")
        )
    with pytest.raises(ValueError, match="claims must be a list"):
        ExperimentSpec("mine", "mine", (Variant("BA2C"),), claims="sb3_wins_late")


def test_spec_files_with_claims(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\nsteps = 1000\nseeds = 2\n'
        'claims = ["pendulum_fg_faster", "critic_mse_lower"]\n'
        '[[variants]]\nlabel = "FG"\n'
        '[[variants]]\nlabel = "Torch"\noverrides = {actor = "torch", '
        'critic = "torch"}\n'
    )
    spec = get_spec(str(path))
    assert spec.claims == ("pendulum_fg_faster", "critic_mse_lower")
    bad = tmp_path / "bad.json"
    bad.write_text(
        json.dumps({"name": "x", "claims": ["fg_fastest"], "variants": [{"label": "a"}]})
    )
    with pytest.raises(
        ValueError,
        match=r"bad\.json: experiment 'x': unknown claim "
        r"'fg_fastest'; known claims: ",
    ):
        load_spec_file(bad)
    bad.write_text(
        json.dumps({"name": "x", "claims": "sb3_wins_late", "variants": [{"label": "a"}]})
    )
    with pytest.raises(ValueError, match="claims must be a list"):
        load_spec_file(bad)


def test_the_report_checks_a_spec_files_claims(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\nsteps = 1000\nseeds = 1\nclaims = ["pendulum_fg_faster"]\n'
        '[[variants]]\nlabel = "FG"\n'
        '[[variants]]\nlabel = "Torch"\noverrides = {actor = "torch", '
        'critic = "torch"}\n'
    )
    rows: list[ClaimRow] = []
    report = write_report([str(path)], tmp_path / "results", tmp_path / "out", claims=rows)
    text = report.read_text()
    assert [row.verdict for row in rows] == ["inconclusive"]  # the rows of the table below
    assert (
        "| mine: FG actor and critic reach -3 on Pendulum before PyTorch actor and critic "
        "| FG faster (§5.1, Fig. 1a; App. E, Fig. 9) | BA2C (FG actor, FG critic) not run on "
        "Pendulum-v1; PyTorch actor, PyTorch critic not run on Pendulum-v1 |  | inconclusive "
        "| 0/2 |"  # none of the experiment's two runs has finished
    ) in text
    html = (tmp_path / "out" / "report.html").read_text()
    assert '<td class="v-inconclusive">inconclusive</td>' in html
    # the command prints the claims check's verdict counts under the files it wrote
    from ba2c.experiments.report import claims_summary

    assert claims_summary(rows)[-1] == (
        "Claims check: In all, 1 finding: 0 consistent, 0 not consistent, 1 inconclusive."
    )
    # with no finished run at all, the command writes no empty report: it says so
    command = ["report", str(path), "--results", str(tmp_path / "results")]
    assert main([*command, "--out", str(tmp_path / "cli")]) == 2
    assert "no finished runs of" in capsys.readouterr().err
    assert not (tmp_path / "cli").exists()


# --- App. D-F claims ------------------------------------------------------------------------


def _ramp(first: float, last: float, length: int = 400, seeds: int = 3) -> np.ndarray:
    return np.stack([np.linspace(first, last, length)] * seeds)


def _on(entry: LabelResult, env: str, curves: np.ndarray) -> LabelResult:
    entry.curves[env] = curves
    return entry


def _untrained(entry: LabelResult, env: str, levels: float | list[float]) -> LabelResult:
    """Give ``entry`` records on ``env`` that hold only the runs' untrained levels (the
    mean reward of their first 2,000 steps), one per seed of its curves there."""
    count = len(entry.curves[env])
    levels = [levels] * count if isinstance(levels, int | float) else levels
    entry.records[env] = [
        SimpleNamespace(initial_reward=level, key=f"{entry.label}-{env}-{seed}")
        for seed, level in enumerate(levels)
    ]
    return entry


def _from_rewards(env: str, rewards: np.ndarray, every: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Curves ``(seeds, steps / every)`` of per-step ``rewards`` (seeds, steps) as a record
    keeps them (every ``every``-th env step), and their env steps."""
    curves = []
    for row in rewards:
        curve = LearningCurve(base_case(env))
        curve.extend(row)
        curves.append(curve.values()[every - 1 :: every])
    return np.stack(curves), np.arange(every, rewards.shape[1] + 1, every)


def _rewarded(entry: LabelResult, env: str, rewards: np.ndarray) -> LabelResult:
    """``entry`` with the curves of ``rewards`` on ``env`` and their untrained levels."""
    entry.curves[env], entry.steps[env] = _from_rewards(env, rewards)
    return _untrained(entry, env, list(rewards[:, :2000].mean(axis=1)))


def test_alpha_claims():
    def labels(top_fast, wobble):
        out = []
        for a in (0.03, 0.05, 0.07):
            speed = {0.03: -5.0, 0.05: -4.0, 0.07: -3.0 if top_fast else -4.5}[a]
            curves = _ramp(speed, -1.0)
            if a == 0.07 and wobble:
                curves[:, 300:320] -= 2.0
            out.append(_entry(f"alpha {a}", curves=curves, alpha=a))
        return out

    assert _verdicts("alpha_speed", labels(True, True)) == ["consistent"]
    assert _verdicts("alpha_speed", labels(False, True)) == ["not consistent"]
    assert _verdicts("alpha_007_less_stable", labels(True, True)) == ["consistent"]
    assert _verdicts("alpha_007_less_stable", labels(True, False)) == ["not consistent"]
    assert _verdicts("alpha_speed", labels(True, True)[:2]) == ["inconclusive"]


def test_decay_claims():
    def labels(fast_final, const_wobble):
        const = _ramp(-6.0, -1.0)
        if const_wobble:
            const[:, 350:360] -= 3.0
        return [
            _entry("d99", curves=_ramp(-7.0, fast_final), lr_decay=0.99),
            _entry("d999", curves=_ramp(-6.0, -1.0)),
            _entry("const", curves=const, lr_decay=1.0),
        ]

    assert _verdicts("decay_099_fails", labels(-5.0, True)) == ["consistent"]
    assert _verdicts("decay_099_fails", labels(-2.0, True)) == ["not consistent"]
    assert _verdicts("no_decay_unstable", labels(-5.0, True)) == ["consistent"]
    assert _verdicts("no_decay_unstable", labels(-5.0, False)) == ["not consistent"]
    assert _verdicts("decay_0999_best", labels(-5.0, True)) == ["consistent"]
    assert _verdicts("decay_0999_best", labels(0.0, True)) == ["not consistent"]


def test_best_of_grid_claims():
    def adam(best):
        return [
            _entry(f"lr {lr}", curves=_ramp(-6.0, last), actor="torch", critic="torch", torch_lr=lr)
            for lr, last in ((0.003, -1.0 if best else -2.0), (0.01, -1.5))
        ]

    assert _verdicts("adam_lr_0003_best", adam(True)) == ["consistent"]
    assert _verdicts("adam_lr_0003_best", adam(False)) == ["not consistent"]

    def beta(last):
        return [
            _entry("b05", curves=_ramp(-6.0, -1.0)),
            _entry("b07", curves=_ramp(-6.0, last), beta_actor=0.07),
        ]

    assert _verdicts("beta_actor_005_best", beta(-1.05)) == ["consistent"]  # within 0.1
    assert _verdicts("beta_actor_005_best", beta(-0.5)) == ["not consistent"]
    assert _verdicts("beta_actor_005_best", beta(-0.5)[:1]) == ["inconclusive"]
    expansion = [
        _entry("e4", curves=_ramp(-6.0, -1.0)),
        _entry("e3", curves=_ramp(-6.0, -2.0), expansion=3.0),
    ]
    assert _verdicts("expansion_4_good", expansion) == ["consistent"]
    assert _verdicts(
        "expansion_4_good", expansion[::-1][:1] + [_entry("e4", curves=_ramp(-6.0, -3.0))]
    ) == ["not consistent"]


def test_ivon_and_advantage_normalisation():
    def ivon(last):
        return [_entry("ivon", curves=_ramp(-7.0, last), actor="ivon", critic="ivon")]

    assert _verdicts("ivon_no_lr_works", ivon(-6.0)) == ["consistent"]
    assert _verdicts("ivon_no_lr_works", ivon(-2.0)) == ["not consistent"]
    assert _verdicts("ivon_no_lr_works", [_entry("fg", curves=_ramp(-7, -1))]) == ["inconclusive"]

    def norm(raw_last):
        return [
            _entry("norm", curves=_ramp(-6.0, -1.0)),
            _entry("raw", curves=_ramp(-6.0, raw_last), normalize_advantages=False),
        ]

    assert _verdicts("advantage_norm_no_difference", norm(-1.1)) == ["consistent"]
    assert _verdicts("advantage_norm_no_difference", norm(-3.0)) == ["not consistent"]


def test_torch_pair_catches_up():
    def verdict(last):
        return _verdicts(
            "torch_pair_catches_up",
            [
                _entry("FG", curves=_ramp(-6.0, -1.0)),
                _entry("T", curves=_ramp(-7.0, last), actor="torch", critic="torch"),
            ],
        )

    assert verdict(-1.1) == ["consistent"]
    assert verdict(-2.0) == ["not consistent"]


MC, IP, IDP = "MountainCarContinuous-v0", "InvertedPendulum-v5", "InvertedDoublePendulum-v5"


def _zero_policy(
    at: int, length: int = 102_400, final: float = -0.004, seeds: int = 3
) -> np.ndarray:
    """Per-step MountainCar rewards: exploring costs -0.04 a step until ``at``, then the
    0-policy's ``final`` (a little noise per seed)."""
    rewards = np.full((seeds, length), -0.04)
    rewards[:, at:] = final
    return rewards + np.random.default_rng(at).normal(0.0, 0.001, rewards.shape)


def _settling(at: int, length: int = 400) -> np.ndarray:
    curve = np.full(length, -0.5)
    curve[at:] = -0.05
    return np.stack([curve] * 3)


def test_mountaincar_zero_policy():
    def rows(ba2c, sb3, dopamine, sb3_seeds=None):
        sb3_rewards = _zero_policy(sb3)
        if sb3_seeds is not None:  # seeds that find the 0-policy at different steps
            sb3_rewards = np.concatenate([_zero_policy(at, seeds=1) for at in sb3_seeds])
        return _check(
            "mountaincar_ba2c_zero_fastest",
            [
                _rewarded(_entry("BA2C"), MC, _zero_policy(ba2c)),
                _rewarded(_entry("SB3", "sb3"), MC, sb3_rewards),
                _rewarded(_entry("Dop", "dopamine"), MC, _zero_policy(dopamine)),
            ],
        )

    fast = rows(2_000, 30_000, 20_000)
    assert [row.verdict for row in fast] == ["consistent", "consistent"]
    # read without the curve's lag: BA2C's rewards change at 2k, the curve takes ~8k
    assert fast[0].measured == "reward per step settles: BA2C 4k, SB3 33k"
    assert [row.verdict for row in rows(2_000, 3_000, 1_000)] == ["not consistent"] * 2
    # SB3's seeds split: two find the 0-policy at once, three late (and the median follows
    # whichever resample has more): inconclusive
    split = rows(2_000, 0, 20_000, sb3_seeds=[1_000, 1_000, 60_000, 60_000, 60_000])
    assert split[0].verdict == "inconclusive" and 0.2 < split[0].probability < 0.8
    # Pendulum curves only: MountainCar not in the grid
    rows = _check("mountaincar_ba2c_zero_fastest", [_entry("BA2C", curves=_ramp(-6, -1))])
    assert {row.verdict for row in rows} == {"inconclusive"}


def test_inverted_pendulum_libraries():
    def rows(sb3_worst, dopamine, sb3_bad=2):
        sb3 = _ramp(0.5, 1.0)
        sb3[:sb3_bad] = np.linspace(0.5, sb3_worst, 400)
        rllib = _ramp(0.8, 1.0)
        rllib[:2] = np.linspace(0.8, 0.7, 400)  # two of its three seeds fall back
        return _verdicts(
            "inverted_pendulum_libraries",
            [
                _on(_entry("BA2C"), IP, _ramp(0.5, 0.98)),
                _on(_entry("SB3", "sb3"), IP, sb3),
                _on(_entry("RLlib", "rllib"), IP, rllib),
                _on(_entry("Dop", "dopamine"), IP, _ramp(0.1, dopamine)),
            ],
        )

    assert rows(1.0, 0.5) == ["consistent", "consistent", "consistent"]
    assert rows(0.3, 1.0) == ["consistent", "not consistent", "not consistent"]
    # one bad SB3 seed of three: the resamples without it (about 30%) make SB3 the most
    # reliable: inconclusive
    assert rows(0.3, 1.0, sb3_bad=1)[1] == "inconclusive"


def test_double_pendulum_libraries():
    n = 100  # one column per 256 steps: 25.6k steps

    def rows(ba2c_last):
        labels = [
            _on(_entry("BA2C"), IDP, _ramp(1.0, ba2c_last, n)),
            _on(_entry("SB3", "sb3"), IDP, _ramp(0.0, 9.0, n)),
            _on(_entry("RLlib", "rllib"), IDP, _ramp(2.0, 4.0, n)),
        ]
        for entry in labels:
            entry.steps[IDP] = np.arange(1, n + 1) * 256
        return _verdicts("double_pendulum_libraries", labels)

    assert rows(7.0) == ["consistent", "consistent"]
    assert rows(3.0) == ["not consistent", "consistent"]
    assert rows(12.0) == ["consistent", "not consistent"]


def test_reacher_claims():
    def reach(at, length=400):
        curve = np.full(length, -2.0)
        curve[at:] = -0.5
        return np.stack([curve] * 3)

    env = "Reacher-v5"
    libs = [
        _on(_entry("SB3", "sb3"), env, reach(100)),
        _on(_entry("RLlib", "rllib"), env, reach(200)),
        _on(_entry("Dop", "dopamine"), env, np.full((3, 400), -2.0)),
    ]
    fast = _verdicts("reacher_ba2c_fastest", [_on(_entry("BA2C"), env, reach(50)), *libs])
    assert fast == ["consistent"] * 3
    slow = _verdicts("reacher_ba2c_fastest", [_on(_entry("BA2C"), env, reach(150)), *libs])
    assert slow == ["not consistent", "consistent", "consistent"]

    def actors(torch_last):
        return _verdicts(
            "reacher_other_actor_better",
            [
                _on(_entry("FG"), env, _ramp(-2.0, -0.5)),
                _on(_entry("T", actor="torch"), env, _ramp(-2.0, torch_last)),
            ],
        )

    assert actors(-0.2) == ["consistent"]
    assert actors(-1.0) == ["not consistent"]


def test_early_hump_and_half_cheetah():
    hump = np.stack([np.concatenate([np.linspace(0, 1, 100), np.full(300, 0.3)])] * 3)
    rising = _ramp(0.0, 1.0)
    sw, hc = "Swimmer-v5", "HalfCheetah-v5"

    def verdicts(curves, untrained=None):
        entry = _entry("BA2C")
        entry.curves[sw] = entry.curves[hc] = curves
        for env in (sw, hc):  # the untrained level: the curve's start unless given
            _untrained(entry, env, list(curves[:, 0]) if untrained is None else untrained)
        return _verdicts("early_hump", [entry])

    assert verdicts(hump) == ["consistent", "consistent"]
    assert verdicts(rising) == ["not consistent", "not consistent"]
    # measured from the untrained level, not from the curve's start: a curve starting at
    # 0 whose runs began at -2 rises 3 to its peak, so a fall of 0.7 is no hump
    assert verdicts(hump, untrained=-2.0) == ["not consistent", "not consistent"]
    # seeds split between a hump and none: the resampled medians go either way
    split = np.concatenate([hump[:2], rising[:2], np.stack([hump[0] * 0.9])])
    rows = _check(
        "early_hump",
        [_untrained(_untrained(_on(_on(_entry("B"), sw, split), hc, split), sw, 0.0), hc, 0.0)],
    )
    assert [row.verdict for row in rows] == ["inconclusive"] * 2
    # HalfCheetah's shape: an early hump, then learning that ends above the hump's top
    recovers = np.stack([np.concatenate([hump[0], np.linspace(0.3, 2.0, 400)])] * 3)
    assert verdicts(recovers) == ["consistent", "consistent"]
    # a dip of a fifth of the rise is no hump; one of a quarter is (HUMP_FALL)
    for fall, verdict in ((0.2, "not consistent"), (0.25, "consistent")):
        dip = np.concatenate([np.linspace(0, 1, 100), np.full(100, 1.0 - fall), np.ones(200)])
        assert verdicts(np.stack([dip] * 3)) == [verdict] * 2, fall
    # a late collapse is not an early hump
    late = np.concatenate([np.linspace(0, 1, 200), np.full(200, 0.1)])
    assert verdicts(np.stack([late] * 3)) == ["not consistent"] * 2

    def cheetah(sb3_last, torch_last):
        return _verdicts(
            "halfcheetah_libraries_ahead",
            [
                _on(_entry("BA2C"), hc, _ramp(0.0, 1.0)),
                _on(_entry("SB3", "sb3"), hc, _ramp(0.0, sb3_last)),
                _on(_entry("RLlib", "rllib"), hc, _ramp(0.0, 2.0)),
            ],
        ), _verdicts(
            "halfcheetah_torch_actor_competitive",
            [
                _on(_entry("BA2C"), hc, _ramp(0.0, 1.0)),
                _on(_entry("T", actor="torch"), hc, _ramp(0.0, torch_last)),
                _on(_entry("SB3", "sb3"), hc, _ramp(0.0, sb3_last)),
            ],
        )

    assert cheetah(3.0, 2.9) == (["consistent", "consistent"], ["consistent", "consistent"])
    assert cheetah(0.5, 0.8) == (
        ["not consistent", "consistent"],
        ["not consistent", "consistent"],  # below the FG pair, above SB3
    )
    assert cheetah(3.0, 1.5)[1] == ["consistent", "not consistent"]  # 1.5 well below SB3's 3
    # the built-in fig11 has no SB3: alone, that row says so
    fig11 = [_on(_entry("BA2C"), hc, _ramp(0.0, 1.0)), _on(_entry("T", actor="torch"), hc, rising)]
    rows = _check("halfcheetah_torch_actor_competitive", fig11)
    assert rows[1].verdict == "inconclusive"
    assert rows[1].measured == "no SB3 PPO variant in mine nor in the report's other experiments"
    # in a report with fig14, the paper's comparison across figures: fig14's SB3 runs
    fig14 = [
        _on(_entry("SB3", "sb3"), hc, _ramp(0.0, 1.1)),
        _on(_entry("BA2C"), hc, _ramp(0.0, 2.0)),
    ]
    rows = {row.claim: row for row in claims_rows({"fig11": fig11, "fig14": fig14})}
    competitive = rows["fig11: PyTorch actor, FG critic competitive with SB3 PPO on HalfCheetah"]
    assert competitive.verdict == "consistent"
    assert competitive.measured == "PyTorch actor, FG critic 0.95, SB3 PPO (from fig14) 1.05"
    # runs of another length are not borrowed, and nothing else is
    fig14[0] = _on(_entry("SB3", "sb3"), hc, _ramp(0.0, 1.1, length=200))
    rows = {row.claim: row for row in claims_rows({"fig11": fig11, "fig14": fig14})}
    competitive = rows["fig11: PyTorch actor, FG critic competitive with SB3 PPO on HalfCheetah"]
    assert competitive.verdict == "inconclusive"
    # fig14's FG pair is not borrowed: fig11 has its own
    above = rows["fig11: PyTorch actor, FG critic ends above the FG pair on HalfCheetah"]
    assert above.measured == "PyTorch actor, FG critic 0.95, BA2C (FG actor, FG critic) 0.95"
    # before fig11 has run there, only its own roles are missing
    fig14[0] = _on(_entry("SB3", "sb3"), hc, _ramp(0.0, 1.1))
    empty = [_entry("BA2C"), _entry("T", actor="torch")]
    rows = {row.claim: row for row in claims_rows({"fig11": empty, "fig14": fig14})}
    waiting = rows["fig11: PyTorch actor, FG critic competitive with SB3 PPO on HalfCheetah"]
    assert waiting.measured == "PyTorch actor, FG critic not run on HalfCheetah-v5"


def _balancing(entries: dict[str, tuple[dict, np.ndarray]], scale: float = 1.0) -> list:
    """Entries (label: (overrides, InvertedPendulum curves)) with the same curves times
    ``scale`` on InvertedDoublePendulum."""
    return [
        _on(_on(_entry(label, **overrides), IP, curves), IDP, scale * curves)
        for label, (overrides, curves) in entries.items()
    ]


#: InvertedDoublePendulum pays up to ~9.4 per step: the tolerances scale with the values.
IDP_SCALE = 9.3


def test_inverted_pendulums_options_on_both_tasks():
    def fg_best(fg_last, torch_last):
        labels = _balancing(
            {
                "FG": ({}, _ramp(0.2, fg_last)),
                "T": ({"actor": "torch", "critic": "torch"}, _ramp(0.2, torch_last)),
            },
            IDP_SCALE,
        )
        rows = _check("inverted_pendulums_fg_best", labels)
        assert [row.claim.split(" on ")[-1] for row in rows] == [
            "InvertedPendulum",
            "InvertedDoublePendulum",
        ]
        return [row.verdict for row in rows]

    assert fg_best(0.98, 0.95) == ["consistent"] * 2
    assert fg_best(0.98, 1.0) == ["consistent"] * 2  # within 5% of the best
    assert fg_best(0.7, 1.0) == ["not consistent"] * 2
    # InvertedDoublePendulum alone not run: its row says so
    only_ip = [
        _on(_entry("FG"), IP, _ramp(0.2, 1.0)),
        _on(_entry("T", actor="torch"), IP, _ramp(0.2, 0.9)),
    ]
    rows = _check("inverted_pendulums_fg_best", only_ip)
    assert [row.verdict for row in rows] == ["consistent", "inconclusive"]
    assert rows[1].measured == "BA2C (FG actor, FG critic) not run on InvertedDoublePendulum-v5"

    def fixed(wobble):
        curves = _ramp(0.2, 1.0)
        if wobble:
            curves[:, 300:320] = 0.3
        labels = _balancing(
            {"FG": ({}, _ramp(0.2, 1.0)), "F": ({"ignore_std": True}, curves)}, IDP_SCALE
        )
        return _verdicts("inverted_pendulums_fixed_std_unstable", labels)

    assert fixed(True) == ["consistent"] * 2
    assert fixed(False) == ["not consistent"] * 2

    def ivon(last, untrained=0.1):
        labels = _balancing(
            {
                "FG": ({}, _ramp(0.1, 1.0)),
                "I": ({"actor": "ivon", "critic": "ivon"}, _ramp(0.1, last)),
            },
            IDP_SCALE,
        )
        _untrained(_untrained(labels[1], IP, untrained), IDP, untrained * IDP_SCALE)
        return _verdicts("inverted_pendulums_ivon_acceptable", labels)

    assert ivon(0.8) == ["consistent"] * 2
    assert ivon(0.2) == ["not consistent"] * 2  # not acceptable
    assert ivon(0.97) == ["not consistent"] * 2  # within 5% of BA2C: optimal
    # acceptable is measured from the untrained level: from 0.7, ending at 0.8 is not
    # half of the way to BA2C's 0.99
    assert ivon(0.8, untrained=0.7) == ["not consistent"] * 2


def test_bipedal_no_clear_winner():
    env, n = "BipedalWalker-v3", 400  # 400 columns every 256 steps: 102.4k steps

    def verdict(sb3_low, sb3_high):
        ba2c = _ramp(-1.0, 0.0, n)
        ba2c[0] = np.linspace(-1.0, -0.5, n)
        sb3 = _ramp(-1.0, sb3_high, n)
        sb3[0] = np.linspace(-1.0, sb3_low, n)
        labels = [_on(_entry("BA2C"), env, ba2c), _on(_entry("SB3", "sb3"), env, sb3)]
        for entry in labels:
            entry.steps[env] = np.arange(1, n + 1) * 256
        return _verdicts("bipedal_no_clear_winner", labels)

    # min-max bands over seeds at 50k steps overlap: no winner
    assert verdict(-0.9, 0.0) == ["consistent"]
    # SB3's worst seed above BA2C's best within 50k: a clear winner
    assert verdict(5.0, 5.0) == ["not consistent"]
    short = [
        _on(_entry("BA2C"), env, _ramp(0, 1, 10)),
        _on(_entry("S", "sb3"), env, _ramp(0, 1, 10)),
    ]
    assert _verdicts("bipedal_no_clear_winner", short) == ["inconclusive"]


def test_offpolicy_claims_compare_boac_with_ba2c_and_sac_on_each_environment():
    steps = np.arange(1, 201) * 256  # 51.2k env steps

    def labels(boac_level_at, boac_early, boac_last):
        boac = np.full((3, 200), -6.0)
        boac[:, boac_level_at:] = -1.9
        boac[:, 38] = boac_early  # step 9,984: the last column at or before 10k
        boac[:, -40:] = boac_last
        entries = [
            _on(_entry("BOAC", "boac"), ENV, boac),
            _on(_entry("SAC", "sb3_sac"), ENV, _ramp(-6.0, -1.0, 200)),
            _on(_entry("BA2C"), ENV, _ramp(-7.0, -2.5, 200)),  # never reaches -2
        ]
        for entry in entries:
            entry.steps[ENV] = steps
        return _check("boac_before_ba2c", entries), _check("boac_vs_sac", entries)

    before, versus = labels(boac_level_at=80, boac_early=-2.5, boac_last=-0.5)
    assert [row.verdict for row in before] == ["consistent"]
    assert "BOAC 21k, BA2C never within 51k" in before[0].measured  # step 81 x 256
    # SAC's ramp: about -5.05 at 10k, -1.24 over its last 20 columns (its final value)
    assert [row.verdict for row in versus] == ["consistent", "consistent"]
    behind = labels(boac_level_at=80, boac_early=-5.5, boac_last=-1.6)[1]
    assert [row.verdict for row in behind] == ["not consistent", "not consistent"]
    # environments the grid did not run are not checked; with none run, each says so
    assert all("Pendulum-v1" in row.claim for row in versus)
    nothing = _check("boac_vs_sac", [_entry("BOAC", "boac"), _entry("SAC", "sb3_sac")])
    assert len(nothing) == 6 and {row.verdict for row in nothing} == {"inconclusive"}


def test_a_boac_preset_grid_judges_the_preset_against_sac_by_its_name():
    steps = np.arange(1, 201) * 256
    preset = np.full((3, 200), -1.0)
    entries = [
        _on(_entry("BOAC, preset scaled", "boac", preset="scaled"), ENV, preset),
        _on(_entry("SAC", "sb3_sac"), ENV, _ramp(-6.0, -1.5, 200)),
    ]
    for entry in entries:
        entry.steps[ENV] = steps
    rows = _check("boac_vs_sac", entries)
    assert [row.verdict for row in rows] == ["consistent", "consistent"]
    assert rows[0].claim == "mine: BOAC, preset scaled at or above SB3 SAC at 10k steps on " + ENV
    assert rows[1].measured.startswith("BOAC, preset scaled -1.000, SAC ")


# --- the claims of §5.1-5.3 and App. F(b)-(d) beside the figures' headline claims ----------


def test_fg_actor_with_a_torch_critic_fails_and_a_torch_actor_keeps_up():
    def labels(fg_torch_m4, torch_fg_final):
        return [
            _entry("FG", curves=_reaching(N, m4=40_000, m3=60_000, final=-1.8)),
            _entry(
                "FT",
                curves=_reaching(N, **({"m4": fg_torch_m4} if fg_torch_m4 else {})),
                critic="torch",
            ),
            _entry("TF", curves=_reaching(N, m4=60_000, final=torch_fg_final), actor="torch"),
        ]

    rows = _check("fg_actor_torch_critic_fails", labels(None, -1.8))
    assert [row.verdict for row in rows] == ["consistent"]
    assert rows[0].measured == "-4 reached: FG actor, PyTorch critic never within 256k, FG pair 40k"
    assert _verdicts("fg_actor_torch_critic_fails", labels(90_000, -1.8)) == ["not consistent"]
    # the FG pair never reaching -4 either decides nothing
    flat = [_entry("FG", curves=_reaching(N)), _entry("FT", curves=_reaching(N), critic="torch")]
    assert _verdicts("fg_actor_torch_critic_fails", flat) == ["inconclusive"]
    # final values are the mean of the last tenth: the last column alone moves them by 1/10
    same = [
        _entry("FG", curves=_ramp(-6.0, -1.8)),
        _entry("TF", curves=_ramp(-6.0, -2.0), actor="torch"),
    ]
    assert _verdicts("torch_actor_same_level", same) == ["consistent"]  # within 0.25
    same[1].curves[ENV] = _ramp(-6.0, -2.5)
    assert _verdicts("torch_actor_same_level", same) == ["not consistent"]


def test_torch_pair_less_stable():
    def verdict(wobble):
        torch = _ramp(-7.0, -2.0)
        torch[:, 200:220] -= wobble
        return _verdicts(
            "torch_pair_less_stable",
            [
                _entry("FG", curves=_ramp(-6.0, -1.0)),
                _entry("T", curves=torch, actor="torch", critic="torch"),
            ],
        )

    assert verdict(1.0) == ["consistent"]
    assert verdict(0.0) == ["not consistent"]  # a straight ramp never drops


def test_uncertainty_driven_exploration_is_faster_and_bnns_beat_torch_without_it():
    def verdicts(fixed_m3, torch_m3):
        return _verdicts(
            "uncertainty_exploration_faster",
            [
                _entry("FG", curves=_reaching(N, m3=60_000)),
                _entry(
                    "F",
                    curves=_reaching(N, **({"m3": fixed_m3} if fixed_m3 else {})),
                    ignore_std=True,
                ),
                _entry(
                    "T",
                    curves=_reaching(N, **({"m3": torch_m3} if torch_m3 else {})),
                    actor="torch",
                    critic="torch",
                ),
            ],
        )

    assert verdicts(100_000, 200_000) == ["consistent", "consistent"]
    assert verdicts(50_000, 80_000) == ["not consistent", "consistent"]
    assert verdicts(100_000, 90_000) == ["consistent", "not consistent"]
    assert verdicts(None, None) == ["consistent", "inconclusive"]


def test_ivon_does_not_improve_on_pendulum():
    def verdict(ivon_last, ba2c_last=-1.0):
        return _verdicts(
            "ivon_does_not_improve",
            [
                _label("ba2c", -6.0, ba2c_last),
                _entry(
                    "I",
                    curves=_label("ba2c", -6.0, ivon_last).curves[ENV],
                    actor="ivon",
                    critic="ivon",
                ),
            ],
        )

    assert verdict(-6.0) == ["consistent"]
    assert verdict(-3.0) == ["not consistent"]
    assert verdict(-6.0, ba2c_last=-6.0) == ["inconclusive"]


def test_normal_actors_end_above_the_fg_pair():
    def verdicts(torch_fg, torch_torch):
        return _verdicts(
            "normal_actor_better_asymptote",
            [
                _entry("FG", curves=_ramp(-6.0, -1.5)),
                _entry("TF", curves=_ramp(-7.0, torch_fg), actor="torch"),
                _entry("TT", curves=_ramp(-7.0, torch_torch), actor="torch", critic="torch"),
            ],
        )

    assert verdicts(-1.0, -1.2) == ["consistent", "consistent"]
    assert verdicts(-1.0, -2.0) == ["consistent", "not consistent"]


def test_mountaincar_every_ba2c_variant_quick_and_ba2c_lower_final():
    def quick(torch_at, torch_seeds=None):
        torch = _zero_policy(torch_at)
        if torch_seeds is not None:
            torch = np.concatenate([_zero_policy(at, seeds=1) for at in torch_seeds])
        labels = [
            _rewarded(_entry("BA2C"), MC, _zero_policy(2_000)),
            _rewarded(_entry("T", actor="torch"), MC, torch),
        ]
        return _check("mountaincar_ba2c_variants_quick", labels)

    rows = quick(6_000)  # 102.4k steps: a tenth is 10,240
    assert [row.verdict for row in rows] == ["consistent"]
    assert rows[0].measured == "reward per step settles: BA2C 4k, T 8k"  # 2,048-step windows
    slow = quick(40_000)
    assert [row.verdict for row in slow] == ["not consistent"]
    assert slow[0].measured.startswith("not within the first 10% of the run: T (")
    # two of the PyTorch actor's seeds quick, two slow, one between: a coin flip
    split = quick(0, torch_seeds=[2_000, 2_000, 9_000, 40_000, 40_000])
    assert split[0].verdict == "inconclusive"
    # a variant at its final level from the start settles at once
    start = np.full((3, 102_400), -0.004) + np.random.default_rng(0).normal(0, 0.001, (3, 102_400))
    labels = [
        _rewarded(_entry("BA2C"), MC, _zero_policy(2_000)),
        _rewarded(_entry("F", ignore_std=True), MC, start),
    ]
    rows = _check("mountaincar_ba2c_variants_quick", labels)
    assert rows[0].verdict == "consistent" and "F at once" in rows[0].measured
    assert _verdicts("mountaincar_ba2c_variants_quick", [_entry("BA2C")]) == ["inconclusive"]

    def lower(ba2c_final):
        ba2c = _settling(10)
        ba2c[:, -40:] = ba2c_final
        return _verdicts(
            "mountaincar_ba2c_lower_final",
            [
                _on(_entry("BA2C"), MC, ba2c),
                _on(_entry("SB3", "sb3"), MC, _settling(100)),
                _on(_entry("Dop", "dopamine"), MC, _settling(50)),
            ],
        )

    assert lower(-0.1) == ["consistent", "consistent"]  # the libraries end at -0.05
    assert lower(0.0) == ["not consistent", "not consistent"]


def test_inverted_pendulum_rllib_fast_start_not_all_optimal():
    def rows(rllib_worst):
        rllib = _ramp(0.5, 1.0)
        rllib[:, 20:] = 1.0  # at 0.95 from column 21 on
        rllib[:2, -40:] = rllib_worst  # two of its three seeds
        return _check(
            "inverted_pendulum_rllib_fast_start",
            [_on(_entry("RL", "rllib"), IP, rllib), _on(_entry("SB3", "sb3"), IP, _ramp(0.5, 1.0))],
        )

    fast = rows(0.6)
    assert [row.verdict for row in fast] == ["consistent", "consistent"]
    assert fast[1].measured == "RLlib's seeds end 0.600..1.000"
    assert [row.verdict for row in rows(0.99)] == ["consistent", "not consistent"]
    sb3_only = _check(
        "inverted_pendulum_rllib_fast_start", [_on(_entry("SB3", "sb3"), IP, _ramp(0, 1))]
    )
    assert [row.verdict for row in sb3_only] == ["inconclusive", "inconclusive"]


def test_bipedal_sb3_improves_on_the_longer_horizon():
    env = "BipedalWalker-v3"

    def rows(late, n=2100):
        sb3 = np.full((3, n), -0.5)
        sb3 += np.arange(3)[:, None] * 0.01  # a small seed spread
        sb3[:, n // 2 :] = late
        entry = _on(_entry("SB3", "sb3"), env, sb3)
        entry.steps[env] = np.arange(1, n + 1) * 256
        return _check("bipedal_sb3_improves_later", [entry])

    improved = rows(0.5)  # 537.6k steps, SB3 gains 1.0
    assert [row.verdict for row in improved] == ["consistent"]
    assert improved[0].measured == "SB3 -0.49 at 50k, 0.50 at 538k (seed spread 0.01)"
    assert [row.verdict for row in rows(-0.49)] == ["not consistent"]  # within the spread
    # the paper's plots end at 256k: a run of that length shows its numbers, decides nothing
    short = rows(0.5, n=1000)
    assert [row.verdict for row in short] == ["inconclusive"]
    assert short[0].measured.endswith("at 256k (seed spread 0.01); runs shorter than 512k")
    assert rows(0.5, n=100)[0].measured == "runs of 25,600 steps, not past 50,000"


# --- coin flips: where five seeds cannot decide, the bootstrap says so ------------------------

OFFSETS = (-2.0, -1.0, 0.0, 1.0, 2.0)


def _spread(center: float, width: float = 1.0, length: int = 400) -> np.ndarray:
    """Five seeds of constant curves at ``center + width * (-2, -1, 0, 1, 2)``: any two
    configurations with the same spread are a coin flip."""
    return np.stack([np.full(length, center + width * k) for k in OFFSETS])


def _dips(length: int = 400, late: bool = False) -> np.ndarray:
    """Five seeds of flat curves, each with a dip of another depth (0.2 .. 1.0), early or
    in the second half of the run."""
    at = 3 * length // 4 if late else length // 4
    curves = np.zeros((5, length))
    for seed, depth in enumerate((0.2, 0.4, 0.6, 0.8, 1.0)):
        curves[seed, at : at + 10] -= depth
    return curves


def _reach_each(steps: tuple[int | None, ...], length: int, level: float) -> np.ndarray:
    """One seed per entry of ``steps``: at -7, reaching just above ``level`` at that env
    step (None: never); kept every 256 steps, as records keep them (:func:`_spaced`)."""
    curves = np.full((len(steps), length // 256), -7.0)
    for seed, step in enumerate(steps):
        if step is not None:
            curves[seed, step // 256 - 1 :] = level + 0.01
    return curves


def _spaced(entry: LabelResult, env: str = ENV) -> LabelResult:
    """``entry``'s curves on ``env`` taken as kept every 256 env steps."""
    entry.steps[env] = np.arange(1, entry.curves[env].shape[1] + 1) * 256
    return entry


def _both(entry: LabelResult, curves: np.ndarray, scale: float = IDP_SCALE) -> LabelResult:
    return _on(_on(entry, IP, curves), IDP, scale * curves)


EACH = (20_480, 40_960, 61_440, 81_920, 102_400)
COIN_FLIPS = {
    "sb3_wins_late": lambda: [
        _entry("BA2C", curves=_spread(-2.0)),
        _entry("SB3", "sb3", _spread(-2.0)),
    ],
    "torch_actor_same_level": lambda: [
        _entry("FG", curves=_spread(-2.0, 0.5)),
        _entry("T", curves=_spread(-2.2, 0.5), actor="torch"),
    ],
    "torch_pair_less_stable": lambda: [
        _entry("FG", curves=_dips()),
        _entry("TT", curves=_dips(), actor="torch", critic="torch"),
    ],
    "alpha_007_less_stable": lambda: [
        _entry("a5", curves=_dips(), alpha=0.05),
        _entry("a7", curves=_dips(), alpha=0.07),
    ],
    "decay_0999_best": lambda: [
        _entry("d999", curves=_spread(-2.0, 0.3), lr_decay=0.999),
        _entry("d99", curves=_spread(-1.9, 0.3), lr_decay=0.99),
    ],
    "decay_099_fails": lambda: [
        _spaced(
            _entry(
                "d99",
                curves=_reach_each((10_240, 20_480, 30_720, None, None), N, -4.0),
                lr_decay=0.99,
            )
        ),
        _spaced(_entry("d999", curves=_reach_each((51_200,), N, -4.0), lr_decay=0.999)),
    ],
    "no_decay_unstable": lambda: [
        _entry("const", curves=_dips(late=True), lr_decay=1.0),
        _entry("d999", curves=_dips(late=True), lr_decay=0.999),
    ],
    "adam_lr_0003_best": lambda: [
        _entry("3e-3", curves=_spread(-2.0, 0.3), actor="torch", critic="torch", torch_lr=3e-3),
        _entry("1e-2", curves=_spread(-2.0, 0.3), actor="torch", critic="torch", torch_lr=1e-2),
    ],
    "advantage_norm_no_difference": lambda: [
        _entry("norm", curves=_spread(-2.0, 0.5)),
        _entry("raw", curves=_spread(-2.3, 0.5), normalize_advantages=False),
    ],
    "expansion_4_good": lambda: [
        _entry("e4", curves=_spread(-2.0, 0.3), expansion=4.0),
        _entry("e5", curves=_spread(-1.9, 0.3), expansion=5.0),
    ],
    "torch_pair_catches_up": lambda: [
        _entry("FG", curves=_spread(-2.0, 0.5)),
        _entry("TT", curves=_spread(-2.25, 0.5), actor="torch", critic="torch"),
    ],
    "normal_actor_better_asymptote": lambda: [
        _entry("FG", curves=_spread(-2.0)),
        _entry("TF", curves=_spread(-2.0), actor="torch"),
        _entry("TT", curves=_spread(-2.0), actor="torch", critic="torch"),
    ],
    "mountaincar_ba2c_lower_final": lambda: [
        _on(_entry("BA2C"), MC, _spread(-0.004, 0.001)),
        _on(_entry("SB3", "sb3"), MC, _spread(-0.004, 0.001)),
        _on(_entry("Dop", "dopamine"), MC, _spread(-0.004, 0.001)),
    ],
    "inverted_pendulums_fixed_std_unstable": lambda: [
        _both(_entry("FG"), 1.0 + _dips() * 0.1),
        _both(_entry("F", ignore_std=True), 1.0 + _dips() * 0.1),
    ],
    "inverted_pendulums_ivon_acceptable": lambda: [
        _both(_entry("FG"), _spread(1.0, 0.02)),
        _untrained(
            _untrained(
                _both(_entry("I", actor="ivon", critic="ivon"), _spread(0.95, 0.02)), IP, 0.1
            ),
            IDP,
            0.1 * IDP_SCALE,
        ),
    ],
    "double_pendulum_libraries": lambda: [
        _spaced(_on(_entry("BA2C"), IDP, _spread(9.0, 0.1, 100)), IDP),
        _spaced(_on(_entry("SB3", "sb3"), IDP, _spread(9.0, 0.1, 100)), IDP),
        _spaced(_on(_entry("RLlib", "rllib"), IDP, _spread(9.0, 0.1, 100)), IDP),
    ],
    "reacher_ba2c_fastest": lambda: [
        _spaced(
            _on(_entry(name, algorithm), "Reacher-v5", _reach_each(EACH, N, -0.6)), "Reacher-v5"
        )
        for name, algorithm in (("BA2C", "ba2c"), ("S", "sb3"), ("R", "rllib"), ("D", "dopamine"))
    ],
    "reacher_other_actor_better": lambda: [
        _on(_entry("FG"), "Reacher-v5", _spread(-0.3, 0.05)),
        _on(_entry("T", actor="torch"), "Reacher-v5", _spread(-0.3, 0.05)),
    ],
    "halfcheetah_libraries_ahead": lambda: [
        _on(_entry(name, algorithm), "HalfCheetah-v5", _spread(0.3, 0.1))
        for name, algorithm in (("BA2C", "ba2c"), ("S", "sb3"), ("R", "rllib"))
    ],
    "boac_before_ba2c": lambda: [
        _spaced(_entry("BOAC", "boac", _reach_each(EACH, N, -2.0))),
        _spaced(_entry("BA2C", curves=_reach_each(EACH, N, -2.0))),
    ],
    "rllib_dopamine_flat": lambda: [
        _entry("BA2C", curves=_spread(-2.0)),
        _entry("R", "rllib", _spread(-5.0)),
        _entry("D", "dopamine", _spread(-5.0)),
    ],
}


@pytest.mark.parametrize("name", sorted(COIN_FLIPS))
def test_coin_flips_are_inconclusive(name):
    labels = COIN_FLIPS[name]()
    if name == "rllib_dopamine_flat":  # the libraries start at -6, BA2C at -7
        for entry, level in zip(labels, (-7.0, -5.75, -5.75), strict=True):
            _untrained(entry, ENV, level)
    rows = _check(name, labels)
    for row in rows:
        assert row.verdict == "inconclusive", row
        assert row.probability is not None and 0.2 < row.probability < 0.8, row


def test_a_flat_library_and_one_that_learns_by_the_check_itself():
    def verdicts(rllib_last):
        labels = [
            _untrained(_entry("BA2C", curves=_spread(-2.0, 0.1)), ENV, -7.0),
            _untrained(_entry("R", "rllib", _spread(rllib_last, 0.1)), ENV, -6.0),
            _untrained(_entry("D", "dopamine", _spread(-5.9, 0.1)), ENV, -6.0),
        ]
        return _verdicts("rllib_dopamine_flat", labels)

    assert verdicts(-5.9) == ["consistent", "consistent"]
    assert verdicts(-3.0) == ["not consistent", "consistent"]


def test_boac_behind_ba2c():
    labels = [
        _entry("BOAC", "boac", _reaching(N, m2=90_000)),
        _entry("BA2C", curves=_reaching(N, m2=40_000)),
    ]
    assert _verdicts("boac_before_ba2c", labels) == ["not consistent"]


def _preset_grid(
    preset_final: float, preset_early: float, spread: float = 0.01, preset: str = "tuned"
) -> list:
    """The BA2C preset ``preset``, the paper's BA2C and SB3 PPO on HalfCheetah: flat curves
    at -0.1 until 25.6k steps (the preset at ``preset_early`` there), ending at 0.3
    (paper), 0.6 (SB3) and ``preset_final`` (last tenth), five seeds ``spread`` apart."""
    env = "HalfCheetah-v5"
    steps = np.arange(1, 1001) * 256

    def curves(early: float, last: float) -> np.ndarray:
        rows = []
        for seed in range(5):
            curve = np.full(1000, early + seed * spread)
            curve[100:] = np.linspace(early, last, 900) + seed * spread
            curve[-100:] = last + (seed - 2) * spread
            rows.append(curve)
        return np.stack(rows)

    entries = [
        _on(
            _entry(f"BA2C, preset {preset}", preset=preset),
            env,
            curves(preset_early, preset_final),
        ),
        _on(_entry("BA2C"), env, curves(-0.1, 0.3)),
        _on(_entry("SB3", "sb3"), env, curves(-0.1, 0.6)),
    ]
    for entry in entries:
        entry.steps[env] = steps
    return entries


def test_preset_bars_compare_iqms_with_the_tie_rule():
    ahead = _preset_grid(preset_final=0.8, preset_early=0.0)
    assert _verdicts("preset_vs_ppo", ahead) == ["consistent"]
    assert _verdicts("preset_keeps_start", ahead) == ["consistent"]
    assert _verdicts("preset_halfcheetah", ahead) == ["consistent"]
    rows = _check("preset_vs_ppo", ahead)
    assert "HalfCheetah-v5" in rows[0].claim and "0.800" in rows[0].measured
    # within 0.5% of |SB3| + 0.002 below it is a tie, beyond it is behind
    assert _verdicts("preset_vs_ppo", _preset_grid(0.6 - 0.004, 0.0, spread=0.0)) == ["consistent"]
    behind = _preset_grid(preset_final=0.4, preset_early=-0.3)
    assert _verdicts("preset_vs_ppo", behind) == ["not consistent"]
    assert _verdicts("preset_keeps_start", behind) == ["not consistent"]
    assert _verdicts("preset_halfcheetah", behind) == ["not consistent"]
    # seeds that straddle the bar decide nothing
    assert _verdicts("preset_halfcheetah", _preset_grid(0.5, 0.0, spread=0.2)) == ["inconclusive"]
    # without SB3 or the paper's BA2C, the comparison says what is missing
    alone = _preset_grid(0.8, 0.0)[:1]
    assert _verdicts("preset_vs_ppo", alone) == ["inconclusive"]
    assert _verdicts("preset_keeps_start", alone) == ["inconclusive"]
    assert "no SB3 PPO variant" in _check("preset_vs_ppo", alone)[0].measured


def test_each_preset_grid_is_judged_on_its_own_preset():
    """The grid of a later preset names that preset in its rows, and a grid whose preset
    variant is behind is judged behind, whatever the other preset would have done."""
    ahead = _preset_grid(preset_final=0.8, preset_early=0.0, preset="annealed")
    for claim in ("preset_vs_ppo", "preset_keeps_start", "preset_halfcheetah"):
        assert _verdicts(claim, ahead) == ["consistent"], claim
    assert "BA2C, preset annealed 0.800" in _check("preset_vs_ppo", ahead)[0].measured
    assert "BA2C, preset annealed" in _check("preset_halfcheetah", ahead)[0].claim
    behind = _preset_grid(preset_final=0.4, preset_early=-0.3, preset="annealed")
    assert _verdicts("preset_vs_ppo", behind) == ["not consistent"]


def test_the_boac_preset_has_its_halfcheetah_bar():
    boac = np.full((5, 200), -0.1)
    boac[:, -20:] = np.linspace(0.6, 0.7, 5)[:, None]
    entries = [_on(_entry("BOAC, preset tuned", "boac"), "HalfCheetah-v5", boac)]
    rows = _check("preset_halfcheetah", entries)
    assert [row.verdict for row in rows] == ["consistent"]
    assert "BOAC, preset tuned" in rows[0].claim and "50k" in rows[0].claim


def test_every_claim_check_gave_each_of_its_verdicts(request):
    """The tests above made every claim check give each verdict from synthetic curves
    (checked when the whole module ran)."""
    here = [item for item in request.session.items if item.module is request.module]
    everything = [name for name in dir(request.module) if name.startswith("test_")]
    if len(here) < len(everything):
        pytest.skip("only some of the module's tests ran")
    missing = {
        name: sorted(set(VERDICTS) - PRODUCED.get(name, set()))
        for name in CLAIMS
        if set(VERDICTS) - PRODUCED.get(name, set())
    }
    assert not missing, missing

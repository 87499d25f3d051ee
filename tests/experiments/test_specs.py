"""Every experiment spec matches the paper's configuration list."""

from __future__ import annotations

import json

import pytest

from ba2c.experiments import EXPERIMENTS, expand, get_spec, load_spec_file
from ba2c.experiments.specs import ALL_ENVS, BOAC_PRESET_GRIDS, Variant
from ba2c.offpolicy.config import BOACConfig

PAPER_ENVS = {
    "Pendulum-v1",
    "MountainCarContinuous-v0",
    "BipedalWalker-v3",
    "Swimmer-v5",
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "HalfCheetah-v5",
    "Reacher-v5",
}


def _combos(spec):
    return {
        (v.algorithm, v.overrides.get("actor", "fg"), v.overrides.get("critic", "fg"))
        for v in spec.variants
    }


def test_all_paper_experiments_exist():
    names = {f"fig1{c}" for c in "abcd"} | {f"fig{i}" for i in range(2, 15) if i != 10}
    assert names <= set(EXPERIMENTS)


def test_fig1_specs():
    assert _combos(EXPERIMENTS["fig1a"]) == {
        ("ba2c", "fg", "fg"),
        ("ba2c", "torch", "fg"),
        ("ba2c", "fg", "torch"),
        ("ba2c", "torch", "torch"),
    }
    b = EXPERIMENTS["fig1b"].variants
    assert [v.overrides for v in b] == [
        {},
        {"ignore_std": True},
        {"actor": "torch", "critic": "torch"},
    ]
    assert ("ba2c", "ivon", "ivon") in _combos(EXPERIMENTS["fig1c"])
    assert [v.algorithm for v in EXPERIMENTS["fig1d"].variants] == [
        "ba2c",
        "sb3",
        "rllib",
        "dopamine",
    ]
    for name in ("fig1a", "fig1b", "fig1c", "fig1d"):
        spec = EXPERIMENTS[name]
        assert spec.envs == ("Pendulum-v1",) and spec.steps == 256_000 and spec.seeds == 5


def test_appendix_d_ablations():
    def values(name, key):
        return [v.overrides[key] for v in EXPERIMENTS[name].variants]

    assert values("fig2", "alpha") == [0.03, 0.04, 0.05, 0.06, 0.07]
    assert values("fig3", "lr_decay") == [0.99, 0.999, 0.9999, 1.0]
    assert EXPERIMENTS["fig3"].steps == EXPERIMENTS["fig4"].steps == 640_000
    assert min(values("fig4", "torch_lr")) == 1e-4 and max(values("fig4", "torch_lr")) == 1.0
    assert all(v.overrides["actor"] == "torch" for v in EXPERIMENTS["fig4"].variants)
    assert all(v.overrides["actor"] == "ivon" for v in EXPERIMENTS["fig5"].variants)
    assert [v.overrides for v in EXPERIMENTS["fig6"].variants] == [
        {},
        {"normalize_advantages": False},
    ]
    assert min(values("fig7", "beta_actor")) == 0.025 and max(values("fig7", "beta_actor")) == 0.07
    assert values("fig8", "expansion") == [3.0, 3.5, 4.0, 4.5, 5.0]


RATES = [1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.03, 0.1, 0.3, 1.0]


def test_appendix_d_grids_as_the_reference_ran_them():
    def values(name, key):
        return [v.overrides[key] for v in EXPERIMENTS[name].variants]

    assert values("fig4", "torch_lr") == RATES
    assert values("fig5", "ivon_lr") == RATES
    assert all(v.overrides["critic"] == "torch" for v in EXPERIMENTS["fig4"].variants)
    assert all(v.overrides["critic"] == "ivon" for v in EXPERIMENTS["fig5"].variants)
    assert [v.label for v in EXPERIMENTS["fig4"].variants] == [
        "Adam lr 0.0001",
        "Adam lr 0.0003",
        "Adam lr 0.001",
        "Adam lr 0.003",
        "Adam lr 0.01",
        "Adam lr 0.03",
        "Adam lr 0.1",
        "Adam lr 0.3",
        "Adam lr 1",
    ]
    assert [v.label for v in EXPERIMENTS["fig5"].variants][:2] == [
        "IVON lr 0.0001",
        "IVON lr 0.0003",
    ]
    assert values("fig7", "beta_actor") == [0.025, 0.03, 0.04, 0.05, 0.06, 0.07]
    assert [v.label for v in EXPERIMENTS["fig7"].variants][1] == "beta_actor 0.03"
    for name in ("fig3", "fig4", "fig5", "fig6", "fig9"):
        assert EXPERIMENTS[name].steps == 640_000, name
    for name in ("fig2", "fig7", "fig8"):
        assert EXPERIMENTS[name].steps == 256_000, name


def test_fig3_runs_without_the_learning_rate_floor_and_says_so():
    spec = EXPERIMENTS["fig3"]
    assert [v.overrides for v in spec.variants] == [
        {"lr_decay": d, "lr_floor": 0.0} for d in (0.99, 0.999, 0.9999, 1.0)
    ]
    assert "lr_floor=0, as the reference" in spec.title
    assert [v.label for v in spec.variants] == [
        "decay 0.99",
        "decay 0.999",
        "decay 0.9999",
        "no decay",
    ]
    # the floor is in the run's configuration, so these are not the default-floor runs
    default = expand(EXPERIMENTS["fig9"])[0]
    decay = next(r for r in expand(spec) if r.overrides["lr_decay"] == 0.999)
    assert decay.full_config()["settings"]["lr_floor"] == 0.0
    assert default.full_config()["settings"]["lr_floor"] == 0.1


def test_appendix_f_repeats_fig1_on_all_eight_environments():
    assert set(ALL_ENVS) == PAPER_ENVS
    for name, base in (
        ("fig11", "fig1a"),
        ("fig12", "fig1b"),
        ("fig13", "fig1c"),
        ("fig14", "fig1d"),
    ):
        assert set(EXPERIMENTS[name].envs) == PAPER_ENVS
        assert EXPERIMENTS[name].variants == EXPERIMENTS[base].variants


def test_expand_and_keys():
    runs = expand(EXPERIMENTS["fig1a"])
    assert len(runs) == 4 * 5 and len({r.key for r in runs}) == 20
    # the default configuration is the same run in fig1a and fig1d
    assert expand(EXPERIMENTS["fig1a"])[0].key == expand(EXPERIMENTS["fig1d"])[0].key
    assert len(expand(EXPERIMENTS["fig14"], seeds=2)) == 4 * 8 * 2


def test_user_spec_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\nsteps = 1000\nseeds = 2\nenvs = ["Pendulum-v1"]\n'
        '[[variants]]\nlabel = "fast"\noverrides = {alpha = 0.07}\n'
        '[[variants]]\nlabel = "ppo"\nalgorithm = "sb3"\n'
    )
    spec = get_spec(str(path))
    assert spec.name == "mine" and [v.label for v in spec.variants] == ["fast", "ppo"]
    bad = tmp_path / "bad.json"
    bad.write_text(
        json.dumps({"name": "x", "variants": [{"label": "a", "overrides": {"gama": 1}}]})
    )
    with pytest.raises(ValueError, match="unknown config field"):
        load_spec_file(bad)
    with pytest.raises(ValueError, match="unknown experiment"):
        get_spec("fig99")


def test_a_variant_can_be_sb3_sac_and_a_wrong_algorithm_names_the_known_ones():
    assert Variant("SB3 SAC", "sb3_sac", {"learning_starts": 1000}).algorithm == "sb3_sac"
    with pytest.raises(ValueError, match="'sac' is not one of .*'dopamine', 'sb3_sac'"):
        Variant("SAC", "sac")


def test_a_boac_variant_is_validated_against_its_own_config():
    assert Variant("BOAC", "boac", {"critic_window": 4}).overrides == {"critic_window": 4}
    with pytest.raises(ValueError, match=r"unknown config field\(s\) \['critic'\]"):
        Variant("BOAC", "boac", {"critic": "torch"})  # a BA2C field
    with pytest.raises(ValueError, match="actor='ivon' is invalid"):
        Variant("BOAC", "boac", {"actor": "ivon"})  # BA2C's approximator, not BOAC's
    with pytest.raises(ValueError, match="critic_window=0 is invalid"):
        Variant("BOAC", "boac", {"critic_window": 0})
    with pytest.raises(ValueError, match=r"unknown config field\(s\) \['buffer_size'\]"):
        Variant("BA2C", "ba2c", {"buffer_size": 4096})  # a BOAC field


def test_offpolicy_runs_boac_sac_and_the_papers_ba2c():
    spec = EXPERIMENTS["offpolicy"]
    # BOAC's defaults before the study of docs/offpolicy.md §8, with one-step targets
    earlier = {"n_envs": 8, "action_clip": 0.9, "n_step": 1}
    assert (
        spec.claims == ("boac_before_ba2c", "boac_vs_sac")
        and spec.steps == 50_000
        and spec.seeds == 5
    )
    assert spec.envs == ("Pendulum-v1", "InvertedPendulum-v5", "HalfCheetah-v5")
    assert [(v.label, v.algorithm, v.overrides) for v in spec.variants] == [
        ("BOAC", "boac", {}),
        ("SB3 SAC", "sb3_sac", {}),
        ("BA2C (FG actor, FG critic)", "ba2c", {}),
        ("BOAC, one-step targets", "boac", earlier),
        ("BOAC, actor window 16", "boac", {**earlier, "actor_window": 16}),
    ]
    runs = expand(spec)
    assert len(runs) == 5 * 3 * 5 and len({r.key for r in runs}) == 75
    # the ablations are BOAC's earlier defaults, so their records are the runs made with
    # them (a key hashes the whole config, not the overrides that gave it)
    defaults = BOACConfig()
    assert (defaults.actor_window, defaults.n_step, defaults.n_envs, defaults.action_clip) == (
        64,
        8,
        4,
        1.0,
    )
    for overrides in (earlier, {**earlier, "actor_window": 16}):
        ablation = next(r for r in runs if r.overrides == overrides)
        assert (
            ablation.full_config()["settings"]
            == BOACConfig(seed=ablation.seed, **overrides).key_dict()
        )
    # ... and their keys are those of the committed records (seed 0, Pendulum-v1)
    first = {r.label: r.key for r in expand(spec, seeds=1) if r.env == "Pendulum-v1"}
    assert (first["BOAC, one-step targets"], first["BOAC, actor window 16"]) == (
        "927fbc0c8e4376e6",
        "7c180ec6090c7c19",
    )
    assert {r.steps for r in runs} == {50_000}
    boac = [r for r in runs if r.algorithm == "boac"]
    # BOACConfig's defaults, with the run's seed
    assert boac[0].full_config()["settings"] == BOACConfig(seed=boac[0].seed).key_dict()
    # its BA2C runs are fig1a's FG/FG runs (at the same steps: the same keys)
    fg_fg = EXPERIMENTS["fig1a"].variants[0]
    assert spec.variants[2] is fg_fg
    for steps in (50_000, None):
        ours = expand(spec, steps=steps or EXPERIMENTS["fig1a"].steps)
        theirs = expand(EXPERIMENTS["fig1a"], steps=steps)
        assert [r.key for r in ours if r.algorithm == "ba2c" and r.env == "Pendulum-v1"] == [
            r.key for r in theirs if r.label == fg_fg.label
        ]
    at_256k = expand(spec, seeds=1, steps=256_000)
    assert [r.key for r in at_256k if r.algorithm == "ba2c" and r.env == "Pendulum-v1"] == [
        "7c79db628abba1ca"  # fig1a's BA2C run of seed 0, as committed
    ]


def test_each_later_preset_grid_is_the_same_grid_with_its_own_preset():
    tuned, annealed = EXPERIMENTS["tuned"], EXPERIMENTS["annealed"]
    assert (annealed.envs, annealed.steps, annealed.seeds) == (
        tuned.envs,
        tuned.steps,
        tuned.seeds,
    )
    assert annealed.claims == tuned.claims
    assert annealed.variants[0].overrides == {"preset": "annealed"}
    assert annealed.variants[1:] == tuned.variants[1:]
    runs = expand(annealed)
    preset = [r for r in runs if r.label == "BA2C, preset annealed"]
    tuned_keys = {r.key for r in expand(tuned)}
    assert len(preset) == 40 and not {r.key for r in preset} & tuned_keys
    assert {r.key for r in runs if r not in preset} <= tuned_keys
    settings = preset[0].full_config()["settings"]
    assert (settings["actor"], settings["n_step"], settings["expansion_decay"]) == (
        "torch",
        3,
        0.999,
    )


@pytest.mark.parametrize(
    ("name", "settings"),
    [
        ("scaled", {"value_scale": 1.0, "expansion": 4.0}),
        ("quick", {"value_scale": 1.0, "alpha": 1.0, "updates_per_step": 2, "expansion": 3.0}),
    ],
)
def test_a_boac_preset_grid_runs_the_preset_beside_offpolicys_sac(name, settings):
    spec, offpolicy = EXPERIMENTS[f"boac-{name}"], EXPERIMENTS["offpolicy"]
    assert (spec.envs, spec.steps, spec.seeds) == (offpolicy.envs, 50_000, 5)
    assert spec.claims == ("boac_vs_sac", "preset_halfcheetah")
    assert [(v.label, v.algorithm, v.overrides) for v in spec.variants] == [
        (f"BOAC, preset {name}", "boac", {"preset": name}),
        ("SB3 SAC", "sb3_sac", {}),
    ]
    runs = expand(spec)
    offpolicy_keys = {r.key for r in expand(offpolicy)}
    preset = [r for r in runs if r.label == f"BOAC, preset {name}"]
    assert {r.key for r in runs if r not in preset} <= offpolicy_keys
    assert len(preset) == 15 and not {r.key for r in preset} & offpolicy_keys
    saved = preset[0].full_config()["settings"]
    assert saved["preset"] == name
    assert {key: saved[key] for key in settings} == settings


def test_the_boac_preset_grids_are_listed_in_the_order_frozen():
    assert BOAC_PRESET_GRIDS == ("scaled", "quick")
    assert [name for name in EXPERIMENTS if name.startswith("boac-")] == [
        f"boac-{name}" for name in BOAC_PRESET_GRIDS
    ]


def test_the_preset_grid_runs_the_preset_beside_fig14s_runs():
    spec = EXPERIMENTS["tuned"]
    assert spec.envs == ALL_ENVS and spec.steps == 256_000 and spec.seeds == 5
    assert spec.claims == ("preset_vs_ppo", "preset_keeps_start", "preset_halfcheetah")
    assert [(v.label, v.algorithm, v.overrides) for v in spec.variants] == [
        ("BA2C, preset tuned", "ba2c", {"preset": "tuned"}),
        ("BA2C (FG actor, FG critic)", "ba2c", {}),
        ("SB3 PPO", "sb3", {}),
        ("Dopamine PPO", "dopamine", {}),
    ]
    runs = expand(spec)
    fig14 = {r.key for r in expand(EXPERIMENTS["fig14"])}
    preset = [r for r in runs if r.label == "BA2C, preset tuned"]
    # every other run is one of fig14's (the same configuration, the same key) ...
    assert {r.key for r in runs if r.label != "BA2C, preset tuned"} <= fig14
    # ... and the preset's are new: its settings, expanded, are in each run's config
    assert len(preset) == 40 and not {r.key for r in preset} & fig14
    settings = preset[0].full_config()["settings"]
    assert (settings["normalize_observations"], settings["n_step"]) == (True, 3)
    assert settings["preset"] == "tuned"
    # the fields the preset leaves at their added defaults stay out of the key
    assert "observation_stats_updates" not in settings and "normalize_rewards" not in settings

"""The paper's experiments as data (paper §5, Appendices D-F; docs/algorithm.md §3.4).

An :class:`ExperimentSpec` names an experiment, its environments, its labelled
configurations, the number of steps and seeds, and the paper's claims the report checks on
it (names of :data:`ba2c.experiments.claims.CLAIMS`). A :class:`Variant` is one labelled
configuration: an agent of ba2c with config overrides (BA2C, ``ba2c``, or its off-policy
counterpart BOAC, ``boac``), or a baseline (a PPO library, or SB3's SAC: ``sb3_sac``, for
off-policy comparisons). Users add their own experiments as a TOML or JSON file of the same
shape (:func:`load_spec_file`).

The built-in experiments are the paper's figures (:data:`PAPER_EXPERIMENTS`, what ``all``
names) and, beyond the paper, ``offpolicy``: BOAC against SB3's SAC and BA2C (the paper
makes no claims about it; its checks are BOAC's requirement and goals, docs/offpolicy.md
§8).

The App. D grids are the ones the reference ran: Adam and IVON learning rates over nine
rates 1e-4..1, beta_actor 0.025..0.07, advantage normalisation and the learning-rate decay
over 640k steps, the decay without the R-2 floor (``lr_floor=0``).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..agent.curve import BASE_CASES
from ..agent.env_source import check_spaces, make_env
from ..algorithms import AGENTS
from ..errors import MissingFileError, UsageError
from ..run_folder import DATA_METRICS
from .claims import check_claim_names

#: What a variant can run: the agents of :data:`ba2c.algorithms.AGENTS`, then the baselines.
ALGORITHMS = ("ba2c", "boac", "sb3", "rllib", "dopamine", "sb3_sac")
PENDULUM = "Pendulum-v1"
ALL_ENVS = tuple(BASE_CASES)

#: A sensible "good enough" level per environment for the steps-to-level tables (Pendulum's
#: -4 and -3 are the paper's; the others sit between the base case and a solved task).
LEVELS: dict[str, tuple[float, ...]] = {
    "Pendulum-v1": (-4.0, -3.0),
    "MountainCarContinuous-v0": (0.0,),
    "BipedalWalker-v3": (-0.2,),
    "Swimmer-v5": (0.1,),
    "InvertedPendulum-v5": (0.95,),
    "InvertedDoublePendulum-v5": (8.5,),
    "HalfCheetah-v5": (0.5,),
    "Reacher-v5": (-0.6,),
}


@dataclass(frozen=True)
class Variant:
    """One labelled configuration of an experiment."""

    label: str
    algorithm: str = "ba2c"
    overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise UsageError(
                f"variant {self.label!r}: algorithm {self.algorithm!r} is not one of {ALGORITHMS}"
            )
        if self.algorithm in AGENTS:  # validates names and values
            AGENTS[self.algorithm].config_class().replace(**self.overrides)


@dataclass(frozen=True)
class ExperimentSpec:
    """A grid: every variant on every environment, for ``seeds`` seeds of ``steps``;
    ``claims`` names the paper's claims the report checks on it, in that order;
    ``metric_figures`` names per-update metrics (of those a run record keeps) the report
    draws over env steps beside the learning curves (Fig. 10: the critic's MSE)."""

    name: str
    title: str
    variants: tuple[Variant, ...]
    envs: tuple[str, ...] = (PENDULUM,)
    steps: int = 256_000
    seeds: int = 5
    claims: tuple[str, ...] = ()
    metric_figures: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        labels = [v.label for v in self.variants]
        if len(set(labels)) != len(labels):
            raise UsageError(f"experiment {self.name!r}: labels must be unique, got {labels}")
        if self.steps < 1 or self.seeds < 1:
            raise UsageError(f"experiment {self.name!r}: steps and seeds must be >= 1")
        if isinstance(self.claims, str) or not all(isinstance(c, str) for c in self.claims):
            raise UsageError(
                f"experiment {self.name!r}: claims must be a list of claim "
                f"names, got {self.claims!r}"
            )
        object.__setattr__(self, "claims", tuple(self.claims))
        check_claim_names(self.name, self.claims)
        if isinstance(self.metric_figures, str):
            raise UsageError(
                f"experiment {self.name!r}: metric_figures must be a list of "
                f"metric names, got {self.metric_figures!r}"
            )
        object.__setattr__(self, "metric_figures", tuple(self.metric_figures))
        unknown = [name for name in self.metric_figures if name not in DATA_METRICS]
        if unknown:
            raise UsageError(
                f"experiment {self.name!r}: metric_figures {unknown} are not "
                f"kept in run records; known: {', '.join(DATA_METRICS)}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _ba2c(label: str, **overrides: Any) -> Variant:
    return Variant(label, "ba2c", overrides)


FG_FG = _ba2c("BA2C (FG actor, FG critic)")
TORCH_TORCH = _ba2c("PyTorch actor, PyTorch critic", actor="torch", critic="torch")
COMBINATIONS = (
    FG_FG,
    _ba2c("PyTorch actor, FG critic", actor="torch"),
    _ba2c("FG actor, PyTorch critic", critic="torch"),
    TORCH_TORCH,
)
UNCERTAINTY = (FG_FG, _ba2c("BA2C, fixed std", ignore_std=True), TORCH_TORCH)
IVON = (FG_FG, _ba2c("IVON actor, IVON critic", actor="ivon", critic="ivon"), TORCH_TORCH)
LIBRARIES = (
    FG_FG,
    Variant("SB3 PPO", "sb3"),
    Variant("RLlib PPO", "rllib"),
    Variant("Dopamine PPO", "dopamine"),
)
#: Adam (Fig. 4) and IVON (Fig. 5) learning rates, "from 0.0001 to 1", as the reference ran.
LEARNING_RATES = (1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.03, 0.1, 0.3, 1.0)
BETA_ACTORS = (0.025, 0.03, 0.04, 0.05, 0.06, 0.07)
LR_DECAYS = (0.99, 0.999, 0.9999, 1.0)


def _paper_specs() -> list[ExperimentSpec]:
    return [
        ExperimentSpec(
            "fig1a",
            "FG-BNN and PyTorch actor/critic combinations (Fig. 1a)",
            COMBINATIONS,
            claims=(
                "critic_mse_lower",
                "pendulum_fg_faster",
                "pendulum_torch_actor_twice",
                "torch_pair_less_stable",
                "torch_actor_same_level",
                "fg_actor_torch_critic_fails",
            ),
        ),
        ExperimentSpec(
            "fig1b",
            "Uncertainty-driven vs fixed-std exploration (Fig. 1b)",
            UNCERTAINTY,
            claims=("uncertainty_exploration_faster",),
        ),
        ExperimentSpec(
            "fig1c",
            "BA2C with IVON networks (Fig. 1c)",
            IVON,
            claims=("ivon_does_not_improve",),
        ),
        ExperimentSpec(
            "fig1d",
            "BA2C vs PPO of SB3, RLlib and Dopamine (Fig. 1d)",
            LIBRARIES,
            claims=(
                "pendulum_minus3",
                "pendulum_minus4_ratio",
                "sb3_wins_late",
                "rllib_dopamine_flat",
            ),
        ),
        ExperimentSpec(
            "fig2",
            "Learning rate alpha (App. D, Fig. 2)",
            tuple(_ba2c(f"alpha {a}", alpha=a) for a in (0.03, 0.04, 0.05, 0.06, 0.07)),
            claims=("alpha_speed", "alpha_007_less_stable"),
        ),
        # The paper's curves need the reference's schedule: with the R-2 floor (alpha/10),
        # decay 0.99 levels off at 0.005 after ~230 updates instead of falling to ~2e-6 by
        # 256k steps.
        ExperimentSpec(
            "fig3",
            "Learning-rate decay over 640k steps (App. D, Fig. 3; lr_floor=0, as the reference)",
            tuple(
                _ba2c(f"decay {d}" if d < 1 else "no decay", lr_decay=d, lr_floor=0.0)
                for d in LR_DECAYS
            ),
            steps=640_000,
            claims=("decay_0999_best", "decay_099_fails", "no_decay_unstable"),
        ),
        ExperimentSpec(
            "fig4",
            "Adam learning rate of PyTorch actor and critic (App. D, Fig. 4)",
            tuple(
                _ba2c(f"Adam lr {lr:g}", actor="torch", critic="torch", torch_lr=lr)
                for lr in LEARNING_RATES
            ),
            steps=640_000,
            claims=("adam_lr_0003_best",),
        ),
        ExperimentSpec(
            "fig5",
            "IVON learning rate (App. D, Fig. 5)",
            tuple(
                _ba2c(f"IVON lr {lr:g}", actor="ivon", critic="ivon", ivon_lr=lr)
                for lr in LEARNING_RATES
            ),
            steps=640_000,
            claims=("ivon_no_lr_works",),
        ),
        ExperimentSpec(
            "fig6",
            "Advantage normalisation over 640k steps (App. D, Fig. 6)",
            (_ba2c("normalised advantages"), _ba2c("raw advantages", normalize_advantages=False)),
            steps=640_000,
            claims=("advantage_norm_no_difference",),
        ),
        ExperimentSpec(
            "fig7",
            "beta_actor (App. D, Fig. 7)",
            tuple(_ba2c(f"beta_actor {b}", beta_actor=b) for b in BETA_ACTORS),
            claims=("beta_actor_005_best",),
        ),
        ExperimentSpec(
            "fig8",
            "Exploration std expansion factor (App. D, Fig. 8)",
            tuple(_ba2c(f"expansion {e}", expansion=e) for e in (3.0, 3.5, 4.0, 4.5, 5.0)),
            claims=("expansion_4_good",),
        ),
        ExperimentSpec(
            "fig9",
            "Combinations over 640k steps, critic MSE (App. E, Figs. 9-10)",
            COMBINATIONS,
            steps=640_000,
            claims=(
                "critic_mse_lower",
                "pendulum_fg_faster",
                "torch_pair_catches_up",
                "normal_actor_better_asymptote",
            ),
            metric_figures=("critic/mse_value_vs_td_target",),
        ),
        ExperimentSpec(
            "fig11",
            "Combinations on all 8 environments (App. F, Fig. 11)",
            COMBINATIONS,
            envs=ALL_ENVS,
            claims=(
                "mountaincar_ba2c_variants_quick",
                "inverted_pendulums_fg_best",
                "reacher_other_actor_better",
                "early_hump",
                "halfcheetah_torch_actor_competitive",
            ),
        ),
        ExperimentSpec(
            "fig12",
            "Uncertainty vs fixed std on all 8 environments (Fig. 12)",
            UNCERTAINTY,
            envs=ALL_ENVS,
            claims=(
                "mountaincar_ba2c_variants_quick",
                "inverted_pendulums_fixed_std_unstable",
                "early_hump",
            ),
        ),
        ExperimentSpec(
            "fig13",
            "IVON on all 8 environments (App. F, Fig. 13)",
            IVON,
            envs=ALL_ENVS,
            claims=(
                "mountaincar_ba2c_variants_quick",
                "inverted_pendulums_ivon_acceptable",
                "reacher_other_actor_better",
                "early_hump",
            ),
        ),
        ExperimentSpec(
            "fig14",
            "BA2C vs PPO libraries on all 8 environments (Fig. 14)",
            LIBRARIES,
            envs=ALL_ENVS,
            claims=(
                "mountaincar_ba2c_zero_fastest",
                "mountaincar_ba2c_lower_final",
                "bipedal_no_clear_winner",
                "bipedal_sb3_improves_later",
                "inverted_pendulum_libraries",
                "inverted_pendulum_rllib_fast_start",
                "double_pendulum_libraries",
                "reacher_ba2c_fastest",
                "early_hump",
                "halfcheetah_libraries_ahead",
            ),
        ),
    ]


#: Beyond the paper: off-policy learning (docs/offpolicy.md). The BA2C variant is the
#: paper's FG_FG, so at equal steps its runs are those of fig1a etc. (same keys). BOAC's
#: earlier defaults stay as ablations beside its defaults: one-step TD targets (before
#: the n-step study of docs/offpolicy.md §3) and, with them, the actor window of 16
#: (before the window study of §2), both with the 8 environments and BA2C's action clip
#: of 0.9 they ran with (before the study of §8). Their records are the runs made with
#: those defaults.
_EARLIER_BOAC = {"n_envs": 8, "action_clip": 0.9, "n_step": 1}
OFFPOLICY = ExperimentSpec(
    "offpolicy",
    "BOAC vs SB3 SAC and BA2C (beyond the paper)",
    (
        Variant("BOAC", "boac"),
        Variant("SB3 SAC", "sb3_sac"),
        FG_FG,
        Variant("BOAC, one-step targets", "boac", _EARLIER_BOAC),
        Variant("BOAC, actor window 16", "boac", {**_EARLIER_BOAC, "actor_window": 16}),
    ),
    envs=(PENDULUM, "InvertedPendulum-v5", "HalfCheetah-v5"),
    steps=50_000,
    seeds=5,
    claims=("boac_before_ba2c", "boac_vs_sac"),
)


def _preset_grid(preset: str) -> ExperimentSpec:
    """Beyond the paper: a BA2C preset's reported grid (docs/presets.md §4, §5), run on
    seeds 0-4 once the preset was frozen in a commit. The paper's BA2C and the PPO
    libraries are the same configurations as in fig14, so their runs are fig14's (the
    same keys): the comparison reads the committed records. RLlib PPO is left out (a grid
    would run its missing seeds with Ray's pins); preset_table reads its records from
    fig14."""
    return ExperimentSpec(
        preset,
        f"BA2C preset {preset!r} vs the paper's BA2C and the PPO libraries (beyond the paper)",
        (
            _ba2c(f"BA2C, preset {preset}", preset=preset),
            *(variant for variant in LIBRARIES if variant.algorithm != "rllib"),
        ),
        envs=ALL_ENVS,
        claims=("preset_vs_ppo", "preset_keeps_start", "preset_halfcheetah"),
    )


#: The presets with a reported grid, in the order they were frozen.
PRESET_GRIDS = ("tuned", "annealed")
TUNED, ANNEALED = (_preset_grid(preset) for preset in PRESET_GRIDS)


def _boac_preset_grid(preset: str) -> ExperimentSpec:
    """Beyond the paper: a BOAC preset's reported grid (docs/presets.md §6, §7), run on seeds 0-4
    once the preset was frozen in a commit, on offpolicy's environments and steps. SB3 SAC
    is offpolicy's configuration (the same keys: its committed records); the default BOAC
    is left out so that the claims' BOAC is the preset (a role with the fewest overrides
    wins), and preset_table reads it from offpolicy."""
    return ExperimentSpec(
        f"boac-{preset}",
        f"BOAC preset {preset!r} vs SB3 SAC (beyond the paper)",
        (
            Variant(f"BOAC, preset {preset}", "boac", {"preset": preset}),
            Variant("SB3 SAC", "sb3_sac"),
        ),
        envs=OFFPOLICY.envs,
        steps=OFFPOLICY.steps,
        seeds=OFFPOLICY.seeds,
        claims=("boac_vs_sac", "preset_halfcheetah"),
    )


#: The BOAC presets with a reported grid (experiment ``boac-NAME``), in the order frozen.
BOAC_PRESET_GRIDS = ("scaled", "quick")
BOAC_PRESET_SPECS = tuple(_boac_preset_grid(preset) for preset in BOAC_PRESET_GRIDS)

_PAPER = _paper_specs()
#: The paper's experiments (its figures), in order: what ``all`` names.
PAPER_EXPERIMENTS: tuple[str, ...] = tuple(spec.name for spec in _PAPER)
#: Every built-in experiment: the paper's, then those beyond it.
EXPERIMENTS: dict[str, ExperimentSpec] = {
    spec.name: spec for spec in (*_PAPER, OFFPOLICY, TUNED, ANNEALED, *BOAC_PRESET_SPECS)
}


def get_spec(name: str) -> ExperimentSpec:
    """A built-in experiment by name, or a user spec file (``.toml`` / ``.json``)."""
    if name in EXPERIMENTS:
        return EXPERIMENTS[name]
    path = Path(name)
    if path.suffix in (".toml", ".json"):
        if not path.is_file():
            raise MissingFileError(
                f"spec file {path}: no such file; give the path of a .toml/.json spec file, "
                f"or a built-in experiment ({', '.join(EXPERIMENTS)})"
            )
        return load_spec_file(path)
    raise UsageError(
        f"unknown experiment {name!r}; built-in: {', '.join(EXPERIMENTS)}, or give "
        "the path of a .toml/.json spec file"
    )


#: The keys of a spec file, and those of each of its variants.
SPEC_KEYS = ("name", "title", "envs", "steps", "seeds", "claims", "metric_figures", "variants")
VARIANT_KEYS = ("label", "algorithm", "overrides")


def _unknown_keys(where: str, table: dict[str, Any], known: tuple[str, ...]) -> None:
    unknown = [key for key in table if key not in known]
    if unknown:
        import difflib

        hints = [
            f"{key!r} (did you mean {close[0]!r}?)" if close else repr(key)
            for key in unknown
            for close in [difflib.get_close_matches(key, known, n=1)]
        ]
        raise UsageError(
            f"{where}: unknown key {', '.join(hints)}; the known keys are {', '.join(known)}"
        )


def _count(where: str, data: dict[str, Any], key: str, default: int) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise UsageError(f"{key}={value!r}: must be an integer >= 1")
    return value


def check_env(env: str, algorithm: str) -> None:
    """A spec's environment must be registered with Gymnasium and, for an agent of ba2c
    (BA2C, BOAC), have the continuous actions and flat observations it needs: checked when
    the spec is read, not one failed run per seed later."""
    import gymnasium as gym

    try:
        gym.spec(env)
    except gym.error.Error as error:
        raise UsageError(
            f"unknown environment {env!r} ({' '.join(str(error).split())}); the paper's are "
            f"{', '.join(ALL_ENVS)}"
        ) from error
    if algorithm in AGENTS:
        made = make_env(env)
        try:
            check_spaces(made)
        except UsageError as error:
            raise UsageError(f"{env}: {AGENTS[algorithm].title} cannot run it: {error}") from error
        finally:
            made.close()


def load_spec_file(path: str | Path) -> ExperimentSpec:
    """Read a user experiment: ``name``, ``title``, ``envs``, ``steps``, ``seeds``, optional
    ``claims`` (names of claims to check), optional ``metric_figures`` (per-update metrics to
    draw) and a list of ``variants`` (``label``, ``algorithm``, ``overrides``). The whole
    spec is checked here (unknown keys, counts, every environment, every override), so a
    mistake is one error naming the file and the key, before any run starts."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or error
        raise UsageError(f"spec file {path}: cannot read it: {reason}") from error
    try:
        data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as error:
        raise UsageError(
            f"{path}: not a valid {path.suffix[1:].upper()} file ({error}); see "
            "'ba2c experiment list' and the README for the format"
        ) from error
    try:
        if not isinstance(data, dict):
            raise UsageError(f"expected a table of {', '.join(SPEC_KEYS)}")
        _unknown_keys("spec", data, SPEC_KEYS)
        if not isinstance(data.get("name"), str) or not data["name"]:
            raise UsageError('name: give the experiment a name (name = "...")')
        given = data.get("variants")
        if not isinstance(given, list) or not given:
            raise UsageError(
                "variants: the spec has no variants, so it would run nothing; add at least "
                'one ([[variants]] with label = "..." in TOML)'
            )
        variants = []
        for number, variant in enumerate(given, 1):
            where = f"variant {number}"
            if not isinstance(variant, dict):
                raise UsageError(f"{where}: expected a table of {', '.join(VARIANT_KEYS)}")
            _unknown_keys(where, variant, VARIANT_KEYS)
            if not isinstance(variant.get("label"), str):
                raise UsageError(f'{where}: label: give it a label (label = "...")')
            overrides = variant.get("overrides", {})
            if not isinstance(overrides, dict):
                raise UsageError(f"{where}: overrides must be a table, got {overrides!r}")
            if "seed" in overrides:
                raise UsageError(
                    f"{where}: overrides cannot set seed: a grid runs seeds 0 to seeds - 1 "
                    "of every variant; set seeds = N at the top of the spec instead"
                )
            try:
                variants.append(
                    Variant(variant["label"], variant.get("algorithm", "ba2c"), overrides)
                )
            except (TypeError, ValueError) as error:
                raise UsageError(f"{where} ({variant['label']!r}): {error}") from error
        envs = data.get("envs", [PENDULUM])
        if isinstance(envs, str) or not isinstance(envs, list) or not envs:
            raise UsageError(f"envs must be a non-empty list of environment ids, got {envs!r}")
        for env in envs:
            if not isinstance(env, str):
                raise UsageError(f"envs: {env!r} is not an environment id")
            for algorithm in dict.fromkeys(variant.algorithm for variant in variants):
                check_env(env, algorithm)
        claims = data.get("claims", [])
        if not isinstance(claims, list):
            raise UsageError(f"claims must be a list of claim names, got {claims!r}")
        metric_figures = data.get("metric_figures", [])
        if not isinstance(metric_figures, list):
            raise UsageError(f"metric_figures must be a list, got {metric_figures!r}")
        title = data.get("title", data["name"])
        if not isinstance(title, str):
            raise UsageError(f"title must be a string, got {title!r}")
        return ExperimentSpec(
            name=data["name"],
            title=title,
            variants=tuple(variants),
            envs=tuple(envs),
            steps=_count("spec", data, "steps", 256_000),
            seeds=_count("spec", data, "seeds", 5),
            claims=tuple(claims),
            metric_figures=tuple(metric_figures),
        )
    except (KeyError, TypeError, ValueError) as error:
        message = str(error) if isinstance(error, ValueError) else repr(error)
        raise UsageError(f"{path}: {message}") from error

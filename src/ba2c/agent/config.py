"""BA2C configuration: Table 1 of the paper and every option of docs/algorithm.md §2.

Each field's default is the paper's (Table 1) or the paper's intent where the published
implementation differs (R-1..R-4, docs/algorithm.md §5). :meth:`BA2CConfig.validate`
names the field, the value and the allowed range of anything impossible.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from ..errors import UsageError

APPROXIMATORS = ("fg", "torch", "ivon")
#: The FG-BNNs' ``precision`` settings (:class:`ba2c.fg.FactorGraphNet`).
PRECISIONS = ("float64", "float32")


def is_int(value: Any) -> bool:
    """An int, not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_real(value: Any) -> bool:
    """A finite int or float, not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


class ConfigFields:
    """What every agent's config dataclass shares: a validation message naming the field,
    the value and the allowed range, and the dict round trip of saved models."""

    hidden_sizes: tuple[int, ...]

    #: Fields added after runs were recorded, each with the value that does what runs did
    #: before the field existed. A saved config without such a field reads as that value,
    #: and a run's key (:meth:`key_dict`) leaves the field out at that value, so that every
    #: run recorded before keeps its key and counts as finished.
    ADDED_FIELDS: ClassVar[dict[str, Any]] = {"precision": "float64"}
    #: Fields that never change a run's result (how many threads train it): never part of
    #: a run's key, so that a run counts as the same run whatever they are.
    KEY_NEUTRAL_FIELDS: ClassVar[tuple[str, ...]] = ("threads",)

    def validate(self) -> Any:  # pragma: no cover - every config defines its own
        raise NotImplementedError

    def _check(self, name: str, ok: bool, allowed: str) -> None:
        if not ok:
            raise UsageError(
                f"config field {name}={getattr(self, name)!r} is invalid: allowed {allowed}"
            )

    def _check_counts(self, *names: str) -> None:
        """Each field an int >= 1."""
        for name in names:
            value = getattr(self, name)
            self._check(name, is_int(value) and value >= 1, "an int >= 1")

    def _check_positive(self, *names: str) -> None:
        """Each field a finite number > 0."""
        for name in names:
            value = getattr(self, name)
            self._check(name, is_real(value) and value > 0, "a finite number > 0")

    def _check_shared(self) -> None:
        """The checks of the fields every agent's config has (the pseudo-target step and
        its clips, the networks, error policies, the curve and the seed); normalises
        ``hidden_sizes`` to a tuple."""
        check = self._check
        cfg: Any = self
        check("lr_decay", is_real(cfg.lr_decay) and 0 < cfg.lr_decay <= 1, "(0, 1]")
        check("lr_floor", is_real(cfg.lr_floor) and 0 <= cfg.lr_floor <= 1, "[0, 1]")
        check("action_clip", is_real(cfg.action_clip) and 0 < cfg.action_clip <= 1, "(0, 1]")
        self._check_positive(
            "alpha", "expansion", "kappa", "beta_actor", "beta_critic", "curve_weight"
        )
        check("curve_weight", cfg.curve_weight < 1, "(0, 1)")
        check("leak", is_real(cfg.leak) and 0 < cfg.leak < 1, "(0, 1)")
        check("on_env_error", cfg.on_env_error in ("raise", "reset"), "'raise' or 'reset'")
        check(
            "on_numerical_error", cfg.on_numerical_error in ("raise", "skip"), "'raise' or 'skip'"
        )
        check(
            "hidden_sizes",
            isinstance(cfg.hidden_sizes, tuple | list)
            and all(is_int(w) and w >= 1 for w in cfg.hidden_sizes),
            "a sequence of ints >= 1",
        )
        check(
            "curve_base",
            cfg.curve_base is None or is_real(cfg.curve_base),
            "None or a finite number",
        )
        check("seed", is_int(cfg.seed) and cfg.seed >= 0, "an int >= 0")
        check(
            "threads",
            cfg.threads is None or (is_int(cfg.threads) and cfg.threads >= 1),
            "None (the machine's physical cores) or an int >= 1",
        )
        check("precision", cfg.precision in PRECISIONS, f"one of {PRECISIONS}")
        self.hidden_sizes = tuple(cfg.hidden_sizes)

    def _check_scale_options(self) -> None:
        """The checks of the normalisation options and the preset's name, which every
        agent's config has (docs/presets.md)."""
        cfg: Any = self
        self._check_positive("observation_clip", "reward_clip")
        self._check(
            "observation_stats_updates",
            is_int(cfg.observation_stats_updates) and cfg.observation_stats_updates >= 0,
            "an int >= 0 (0: never frozen)",
        )
        self._check("preset", cfg.preset is None or isinstance(cfg.preset, str), "None or a name")
        for name in ("normalize_observations", "normalize_rewards"):
            self._check(name, isinstance(getattr(self, name), bool), "True or False")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field."""
        data = dataclasses.asdict(self)  # type: ignore[call-overload]
        data["hidden_sizes"] = list(self.hidden_sizes)
        return data

    def key_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the :data:`ADDED_FIELDS` at the value they were added
        with and without the :data:`KEY_NEUTRAL_FIELDS`: what a run's key hashes."""
        data = self.to_dict()
        for name, value in self.ADDED_FIELDS.items():
            if data[name] == value:
                del data[name]
        for name in self.KEY_NEUTRAL_FIELDS:
            data.pop(name, None)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        """Inverse of :meth:`to_dict` (and of :meth:`key_dict`: an absent field of
        :data:`ADDED_FIELDS` is the value it was added with); unknown keys are an error
        naming them."""
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - names)
        if unknown:
            raise UsageError(f"unknown config field(s) {unknown}; valid fields: {sorted(names)}")
        values = {**cls.ADDED_FIELDS, **data}
        if "hidden_sizes" in values:
            values["hidden_sizes"] = tuple(values["hidden_sizes"])
        return cls(**values).validate()

    #: Named presets: a bundle of field values, the same on every environment
    #: (docs/presets.md). Setting the field ``preset`` to a name applies its values.
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {}

    def replace(self, **changes: Any) -> Any:
        """A validated copy with some fields changed (unknown names are an error).

        Changing ``preset`` to a name first sets every field of that preset
        (:data:`PRESETS`), then the other ``changes``: ``replace(preset="scaled", alpha=0.1)``
        is the preset with alpha changed. An unknown preset is an error listing them."""
        base = self.to_dict()
        name = changes.get("preset")
        if name is not None and name != base.get("preset"):
            if name not in self.PRESETS:
                known = ", ".join(self.PRESETS) or "none"
                raise UsageError(f"unknown preset {name!r}; known presets: {known}")
            base.update(self.PRESETS[name])
        return type(self).from_dict({**base, **changes})


@dataclass
class BA2CConfig(ConfigFields):
    """All hyperparameters and options of BA2C (docs/algorithm.md §2.1, paper Table 1)."""

    ADDED_FIELDS: ClassVar[dict[str, Any]] = {
        **ConfigFields.ADDED_FIELDS,
        "normalize_observations": False,
        "observation_clip": 10.0,
        "observation_stats_updates": 0,
        "normalize_rewards": False,
        "reward_clip": 10.0,
        "actor_prior_std": 0.0,
        "torch_steps": 1,
        "n_step": 1,
        "pseudo_target_base": "sampled",
        "actor_window": 0,
        "critic_window": 0,
        "expansion_decay": 1.0,
        "expansion_floor": 0.25,
        "decay_target_std": True,
        "preset": None,
    }
    #: BA2C's presets (docs/presets.md §4, §5). ``tuned``: observations standardised by
    #: their running statistics and three-step TD targets, the bundle the studies of
    #: docs/presets.md §3 support on every environment. ``annealed``: ``tuned`` with the
    #: PyTorch actor (the paper's best actor, Fig. 1a) and its exploration narrowing by
    #: 0.1% per update, to 0.37 of its width after the 1,000 updates of 256k steps
    #: (docs/presets.md §5).
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {
        "tuned": {"normalize_observations": True, "n_step": 3},
        "annealed": {
            "normalize_observations": True,
            "n_step": 3,
            "actor": "torch",
            "expansion_decay": 0.999,
        },
    }

    # --- the batch of environments (Table 1: batch size = number of environments)
    n_envs: int = 256
    """Environments stepped together; one BA2C update per step of all of them."""
    num_batches: int = 1000
    """Updates to run when ``learn`` is given no step count (1000 x 256 = 256k steps)."""
    p_reset: float = 0.005
    """Probability of resetting an environment at random after each step."""
    pre_execution_factor: int = 3
    """Pre-execution: env ``i`` (0-based) first takes ``factor * (i + 1)`` random actions."""
    observe_after_preexecution: bool = True
    """R-1: read the first observations after pre-execution (False: the reference's bug,
    which reads them before)."""

    on_env_error: Literal["raise", "reset"] = "raise"
    """An environment that raises or returns NaN/inf: 'raise' stops with an error naming
    the env, the step and the value; 'reset' resets it, drops the transition from the
    batch, counts it in the metrics and goes on."""

    # --- return and advantage
    gamma: float = 0.9
    """Discount factor."""
    bootstrap_on_terminal: bool = False
    """R-3: False bootstraps only through truncation (correct); True also through
    termination (the reference)."""
    normalize_advantages: bool = True
    """Scale advantages by ``min(1 / (std(A) + 1e-8), max_advantage_scale)``."""
    max_advantage_scale: float = 10.0
    """Cap of the advantage scaling factor (docs/algorithm.md §2.4, step 5)."""

    # --- actor update (pseudo targets)
    alpha: float = 0.05
    """The Bayesian "learning rate": scale of the pseudo-target shift."""
    lr_decay: float = 0.999
    """Per-update multiplicative decay of alpha (1.0 = constant)."""
    lr_floor: float = 0.1
    """R-2: alpha never falls below ``lr_floor * alpha`` (0 reproduces the reference,
    whose floor never binds)."""
    expansion: float = 4.0
    """Exploration std = expansion x the actor's predicted std."""
    kappa: float = 1.25
    """Pseudo-target means are clipped to ``mu +- kappa * S``."""
    action_clip: float = 0.9
    """Action means and pseudo targets are clipped to this fraction of the bounds."""
    pseudo_target: Literal["reference", "paper"] = "reference"
    """R-4: 'reference' (the published code, produced the paper's figures) or 'paper'
    (eqs. 11-13: un-expanded std, 1/(2 s^2), variance form)."""
    ignore_std: bool = False
    """Fixed-std ablation (Fig. 1b): use beta_actor / beta_critic instead of the
    predicted stds."""

    # --- function approximators
    actor: Literal["fg", "torch", "ivon"] = "fg"
    """Actor approximator: FG-BNN, PyTorch MLP with Adam, or IVON MLP."""
    critic: Literal["fg", "torch", "ivon"] = "fg"
    """Critic approximator (chosen independently of the actor)."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of actor and critic."""
    leak: float = 0.1
    """LeakyReLU slope of the FG-BNNs."""
    beta_actor: float = 0.05
    """Minimum std of the actor (FG regression noise; the torch/IVON fixed std)."""
    beta_critic: float = 0.4
    """Minimum std of the critic."""
    num_iterations: int = 3
    """EP passes per FG-BNN batch (Table 1: graph iterations)."""
    on_numerical_error: Literal["raise", "skip"] = "raise"
    """A non-finite FG-BNN message or a non-positive precision: 'raise' stops with a
    diagnostic (layer, factor, example, values); 'skip' drops that batch and counts it."""
    independent_networks: bool = False
    """FG actor: one single-output network per action dimension."""
    precision: Literal["float64", "float32"] = "float64"
    """FG-BNN arithmetic: 'float64' (the reference), or 'float32' for the per-example
    messages and the sweeps, the posterior's sums kept in float64 (faster; its learning
    check, benchmarks/fg_float32_learning.py, passes on Pendulum and not on HalfCheetah:
    docs/algorithm.md §5.12)."""
    threads: int | None = None
    """Threads that train the actor and the critic of an update side by side (results are
    bit-identical for any value): None is the machine's physical cores; 1 for grids whose
    worker processes already use every core."""
    torch_lr: float = 0.003
    """Adam learning rate of the PyTorch MLPs."""
    ivon_lr: float = 0.1
    """IVON learning rate."""
    ivon_ess: float = 256000.0
    """IVON effective sample size."""
    ivon_actor_train_samples: int = 1
    """IVON Monte-Carlo samples per actor update."""
    ivon_critic_train_samples: int = 10
    """IVON Monte-Carlo samples per critic update."""
    ivon_predict_samples: int = 10
    """IVON posterior samples per prediction (mean and std over them, plus beta)."""

    # --- beyond the paper, all off by default (docs/algorithm.md §2.11, docs/presets.md)
    normalize_observations: bool = False
    """Feed actor and critic observations shifted by their running mean and divided by
    their running std, clipped to +-observation_clip (VecNormalize's transform)."""
    observation_clip: float = 10.0
    """Clip of the normalised observations."""
    observation_stats_updates: int = 0
    """Updates whose observations update the normalisation statistics, which are frozen
    after them (0: updated for the whole run)."""
    normalize_rewards: bool = False
    """Train the critic on rewards divided by the running std of the discounted return
    (the curve keeps the environment's rewards)."""
    reward_clip: float = 10.0
    """Clip of the scaled rewards."""
    actor_prior_std: float = 0.0
    """> 0: scale the FG actor's output-layer prior so that a fresh actor's std beyond
    beta_actor, on unit-scale inputs, is this fraction of each action's half-range
    (0: the paper's prior)."""
    torch_steps: int = 1
    """Adam steps of the PyTorch MLPs per update on each batch."""
    n_step: int = 1
    """TD targets of n steps: each transition's target is its environment's next n
    rewards (fewer where its episode ends first) plus gamma^n times the critic's value
    there; the update trains the transitions completed by this step (1: the paper)."""
    pseudo_target_base: Literal["sampled", "current"] = "sampled"
    """With n_step > 1: the pseudo targets step from the mean the action was drawn around
    ('sampled') or from the actor's mean at that state now ('current'), which has moved
    over the n - 1 updates since; the same with one-step targets."""
    actor_window: int = 0
    """> 0: the FG actor's posterior is its prior times the EP messages of the last this
    many batches only (a sliding window of sites, as BOAC's), so that it keeps following
    pseudo targets that move; 0: of every batch (the paper)."""
    critic_window: int = 0
    """The same for the FG critic, whose TD targets move as it learns."""
    expansion_decay: float = 1.0
    """Per-update multiplicative decay of the exploration factor, as ``lr_decay`` is of
    alpha: the exploration std is ``max(expansion * expansion_decay^t, expansion_floor *
    expansion)`` times the actor's std, so that exploration narrows late in a run, where
    the actor's std has reached its floor beta_actor (1.0: a constant factor, the paper;
    docs/algorithm.md §2.11)."""
    expansion_floor: float = 0.25
    """With expansion_decay < 1: the exploration factor never falls below this fraction
    of ``expansion``."""
    decay_target_std: bool = True
    """With expansion_decay < 1: the pseudo targets' std (the noise the actor's regression
    is given) narrows with the exploration std (True), or starts from the undecayed
    ``expansion x s`` (False), so that only the sampling narrows."""
    preset: str | None = None
    """A named preset (BA2CConfig.PRESETS, listed by --help): its settings first, then
    the other changes; recorded with the run."""

    # --- bookkeeping
    seed: int = 0
    """The run's seed: every random stream of the run (approximators, exploration noise,
    each environment's reset and pre-execution seeds, random resets) is derived from it
    with ``numpy.random.SeedSequence`` (:mod:`ba2c.agent.seeding`)."""
    curve_weight: float = 0.0003
    """Weight of each reward in the learning curve's exponential moving average."""
    curve_base: float | None = None
    """Starting value of the learning curve; None = the environment's base case."""
    log_realised_shift: bool = True
    """Predict again after each update to log the realised actor/critic shift."""

    extra: dict[str, Any] = field(default_factory=dict, repr=False)
    """Free-form user annotations stored with the run (not used by the algorithm)."""

    def validate(self) -> BA2CConfig:
        """Raise ``ValueError`` naming the field, the value and the allowed range."""
        check = self._check
        self._check_shared()
        check(
            "n_envs",
            is_int(self.n_envs) and self.n_envs >= 2,
            "an int >= 2 (advantages are normalised over them)",
        )
        self._check_counts(
            "num_batches",
            "num_iterations",
            "ivon_actor_train_samples",
            "ivon_critic_train_samples",
            "ivon_predict_samples",
        )
        check(
            "pre_execution_factor",
            is_int(self.pre_execution_factor) and self.pre_execution_factor >= 0,
            "an int >= 0",
        )
        check("p_reset", is_real(self.p_reset) and 0 <= self.p_reset <= 1, "[0, 1]")
        check("gamma", is_real(self.gamma) and 0 <= self.gamma <= 1, "[0, 1]")
        self._check_positive("torch_lr", "ivon_lr", "ivon_ess", "max_advantage_scale")
        check("actor", self.actor in APPROXIMATORS, f"one of {APPROXIMATORS}")
        check("critic", self.critic in APPROXIMATORS, f"one of {APPROXIMATORS}")
        check(
            "pseudo_target", self.pseudo_target in ("reference", "paper"), "'reference' or 'paper'"
        )
        check(
            "independent_networks",
            not self.independent_networks or self.actor == "fg",
            "True only with actor='fg' (one FG-BNN per action dimension)",
        )
        self._check_counts("torch_steps", "n_step")
        check(
            "pseudo_target_base",
            self.pseudo_target_base in ("sampled", "current"),
            "'sampled' or 'current'",
        )
        for name in ("actor_window", "critic_window"):
            check(
                name,
                is_int(getattr(self, name)) and getattr(self, name) >= 0,
                "an int >= 0 (0: every batch, the paper)",
            )
        self._check_scale_options()
        check(
            "expansion_decay",
            is_real(self.expansion_decay) and 0 < self.expansion_decay <= 1,
            "(0, 1] (1: a constant exploration factor, the paper)",
        )
        check(
            "expansion_floor",
            is_real(self.expansion_floor) and 0 < self.expansion_floor <= 1,
            "(0, 1]",
        )
        check(
            "actor_prior_std",
            is_real(self.actor_prior_std) and self.actor_prior_std >= 0,
            "a finite number >= 0 (0: the paper's prior)",
        )
        for name in (
            "observe_after_preexecution",
            "bootstrap_on_terminal",
            "normalize_advantages",
            "ignore_std",
            "independent_networks",
            "log_realised_shift",
            "decay_target_std",
        ):
            check(name, isinstance(getattr(self, name), bool), "True or False")
        return self


def field_docs(config_class: type = BA2CConfig) -> dict[str, str]:
    """Each field's one-line documentation (the string under it) of a config dataclass
    (default :class:`BA2CConfig`), for ``--help``."""
    import ast
    import inspect
    import itertools

    tree = ast.parse(inspect.getsource(config_class))
    docs: dict[str, str] = {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    for node, following in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
        ):
            docs[node.target.id] = " ".join(str(following.value.value).split())
    return docs

"""BOAC configuration: every default of the design note (docs/offpolicy.md, §6).

The defaults that BOAC shares with BA2C (kappa, expansion, the betas, the networks' shape)
keep BA2C's values (paper Table 1) unless the note gives a reason to change them (alpha,
action_clip, n_envs: §4, §8); :meth:`BOACConfig.validate` names the field, the value and
the allowed range of anything impossible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from ..agent.config import ConfigFields, is_int, is_real


@dataclass
class BOACConfig(ConfigFields):
    """All hyperparameters and options of BOAC (docs/offpolicy.md)."""

    ADDED_FIELDS: ClassVar[dict[str, Any]] = {
        "n_step": 1,
        "target_std_penalty": 0.0,
        "precision": "float64",
        "normalize_observations": False,
        "observation_clip": 10.0,
        "observation_stats_updates": 0,
        "normalize_rewards": False,
        "reward_clip": 10.0,
        "preset": None,
        "optimism": 0.0,
        "actor": "fg",
        "torch_lr": 0.003,
    }

    #: Named presets (docs/presets.md §6, §7), the same on every environment.
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {
        "scaled": {"value_scale": 1.0},
        "quick": {"value_scale": 1.0, "alpha": 1.0, "updates_per_step": 2, "expansion": 3.0},
    }

    # --- environments and data
    n_envs: int = 4
    """Environments stepped together; one round of updates per step of all of them, so
    fewer environments are more updates per sample (docs/offpolicy.md §8)."""
    warmup_steps: int = 1024
    """Env steps (over all environments) of uniformly random actions before learning."""
    buffer_size: int = 100_000
    """Replay buffer capacity in transitions (whole blocks of ``block_size``)."""
    block_size: int = 256
    """Transitions per replay block: the unit of one FG-BNN ``train_batch``."""
    updates_per_step: int = 1
    """Block updates (critics and actor) per env step of all environments."""
    on_env_error: Literal["raise", "reset"] = "raise"
    """An environment that raises or returns NaN/inf: 'raise' stops with an error naming
    it, 'reset' resets it and drops the transition."""

    # --- critic
    gamma: float = 0.9
    """Discount factor."""
    value_scale: float | None = None
    """The critics learn ``value_scale * Q`` (targets ``value_scale * r + gamma Q'``), so
    that values stay in the range of one reward whatever gamma; None means ``1 - gamma``.
    Where one reward is small against ``beta_critic`` that default hides the action's
    effect on the value from the critics and the actor gets no direction; the preset
    ``scaled`` sets 1, the critics learning Q itself (docs/offpolicy.md §3, docs/presets.md
    §6)."""
    n_critics: int = 2
    """Critics: with 2, the TD target is the minimum of both target critics (clipped
    double Q); 1 uses the single critic's own target."""
    critic_window: int = 64
    """EP sites of each critic: the posterior holds the messages of the last this many
    trained blocks (a block trained again replaces its own message)."""
    n_step: int = 8
    """Steps of a TD target: ``n`` rewards of the same environment and the target critic
    at the state ``n`` steps on (fewer where the episode ends first); 1 is the one-step
    target. A reward reaches the values ``n`` steps back in one backup instead of ``n``
    (docs/offpolicy.md §3; the study of ``n``: §8)."""
    target_std_penalty: float = 0.0
    """Pessimism from the posterior's own spread: a target critic's value at the next
    state counts as its mean minus this many of its std before the lower of the critics is
    taken (docs/offpolicy.md §3); with ``n_critics=1`` it stands in for clipped double Q.
    0 is the plain posterior mean: no penalty, with one critic or two, came up to two
    critics without one (docs/offpolicy.md §8)."""
    target_every: int = 8
    """Updates between copies of the critics' posteriors into the target critics."""
    replay_iterations: int = 1
    """EP passes over a block each time it is trained (every replay is another pass)."""

    # --- actor
    actor_window: int = 64
    """EP sites of the actor: the posterior holds the last this many pseudo-target blocks
    (as many as a critic's: smaller windows learned more slowly, docs/offpolicy.md §2)."""
    optimism: float = 0.0
    """The actor's pseudo targets move along ``d(E[Q] + optimism * sd[Q]) / da``, the
    critics' mean predictive value plus this many of its std, both differentiated in
    closed form (docs/algorithm.md §4.4): the actor is drawn toward actions whose value
    the critics are unsure of (0: the mean alone)."""
    actor: Literal["fg", "torch", "ivon"] = "fg"
    """Actor approximator: the FG-BNN (a posterior of EP sites, its std the exploration's
    base) or a PyTorch MLP (docs/algorithm.md §2.8) fitted to each block's pseudo targets
    by one Adam step on their squared error, its std the fixed ``beta_actor``, so that its
    exploration std is ``expansion * beta_actor`` (docs/offpolicy.md §4). The type is
    BA2C's field's (one ``--actor`` flag for both); BOAC has no IVON actor."""
    torch_lr: float = 0.003
    """Adam learning rate of the PyTorch actor (``actor='torch'``)."""
    actor_target_std: Literal["exploration", "actor"] = "exploration"
    """Std of the actor's pseudo targets: the exploration std ``S`` (as BA2C's reference
    pseudo targets) or the actor's own std ``s``."""
    alpha: float = 0.5
    """Pseudo-target step: ``alpha`` times the normalised ``S^2 dQ/da``."""
    lr_decay: float = 1.0
    """Per-update multiplicative decay of alpha (1.0 = constant)."""
    lr_floor: float = 0.1
    """alpha never falls below ``lr_floor * alpha``."""
    max_step_scale: float = 10.0
    """Cap of the normalisation factor of the pseudo-target steps."""
    expansion: float = 4.0
    """Exploration std = expansion x the actor's predicted std."""
    kappa: float = 1.25
    """Pseudo-target means are clipped to ``mu +- kappa * S``."""
    action_clip: float = 1.0
    """Action means and pseudo targets are clipped to this fraction of the bounds (BA2C's
    0.9 keeps the greedy policy from the full action range; docs/offpolicy.md §8)."""

    # --- networks
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of actor and critics."""
    leak: float = 0.1
    """LeakyReLU slope of the FG-BNNs."""
    beta_actor: float = 0.05
    """Minimum std of the actor (its FG regression noise)."""
    beta_critic: float = 0.4
    """Minimum std of the critics, in units of ``value_scale * Q``."""
    on_numerical_error: Literal["raise", "skip"] = "raise"
    """A non-finite FG-BNN message: 'raise' stops with a diagnostic, 'skip' drops the
    block's update and counts it."""
    precision: Literal["float64", "float32"] = "float64"
    """FG-BNN arithmetic: 'float64' (the reference), or 'float32' for the per-example
    messages and the sweeps, the posterior's sums kept in float64."""
    threads: int | None = None
    """Threads that train the critics of an update side by side (results are
    bit-identical for any value): None is the machine's physical cores; 1 for grids whose
    worker processes already use every core."""

    # --- scale, off by default (docs/algorithm.md §2.11, docs/presets.md)
    normalize_observations: bool = False
    """Feed actor and critics observations shifted by their running mean and divided by
    their running std, clipped to +-observation_clip; the buffer keeps raw observations
    and they are normalised when used."""
    observation_clip: float = 10.0
    """Clip of the normalised observations."""
    observation_stats_updates: int = 0
    """Env steps of all environments whose observations update the normalisation
    statistics, which are frozen after them (0: updated for the whole run)."""
    normalize_rewards: bool = False
    """Divide the rewards of the TD targets by the std of the discounted return measured
    over the warm-up's random actions (then fixed, so the critics' units never move)."""
    reward_clip: float = 10.0
    """Clip of the scaled rewards."""
    preset: str | None = None
    """A named preset (BOACConfig.PRESETS, listed by --help): its settings first, then
    the other changes; recorded with the run."""

    # --- bookkeeping
    seed: int = 0
    """The run's seed; every random stream derives from it (:mod:`ba2c.agent.seeding`)."""
    curve_weight: float = 0.0003
    """Weight of each reward in the learning curve's exponential moving average."""
    curve_base: float | None = None
    """Starting value of the learning curve; None = the environment's base case."""
    extra: dict[str, Any] = field(default_factory=dict, repr=False)
    """Free-form user annotations stored with the run (not used by the algorithm)."""

    @property
    def buffer_blocks(self) -> int:
        """Blocks the replay buffer holds."""
        return self.buffer_size // self.block_size

    @property
    def critic_scale(self) -> float:
        """The factor of Q that the critics learn (``value_scale`` resolved)."""
        return 1.0 - self.gamma if self.value_scale is None else self.value_scale

    def validate(self) -> BOACConfig:
        """Raise ``ValueError`` naming the field, the value and the allowed range."""
        check = self._check
        self._check_shared()
        self._check_counts(
            "n_envs",
            "block_size",
            "buffer_size",
            "updates_per_step",
            "critic_window",
            "actor_window",
            "target_every",
            "replay_iterations",
            "n_step",
        )
        check("block_size", self.block_size >= 2, "an int >= 2 (steps are normalised over it)")
        check(
            "buffer_size",
            self.buffer_size >= 2 * self.block_size,
            f"an int >= 2 * block_size = {2 * self.block_size} (two blocks)",
        )
        check("warmup_steps", is_int(self.warmup_steps) and self.warmup_steps >= 0, "an int >= 0")
        check("n_critics", self.n_critics in (1, 2), "1 or 2")
        check("gamma", is_real(self.gamma) and 0 <= self.gamma < 1, "[0, 1)")
        check(
            "value_scale",
            self.value_scale is None or (is_real(self.value_scale) and self.value_scale > 0),
            "None (1 - gamma) or a finite number > 0",
        )
        self._check_positive("max_step_scale")
        check(
            "target_std_penalty",
            is_real(self.target_std_penalty) and self.target_std_penalty >= 0,
            "a finite number >= 0 (0: the posterior mean)",
        )
        check(
            "optimism",
            is_real(self.optimism) and self.optimism >= 0,
            "a finite number >= 0 (0: the critics' mean alone)",
        )
        self._check_scale_options()
        check("actor", self.actor in ("fg", "torch"), "'fg' or 'torch' (BOAC has no IVON actor)")
        self._check_positive("torch_lr")
        check(
            "actor_target_std",
            self.actor_target_std in ("exploration", "actor"),
            "'exploration' or 'actor'",
        )
        return self

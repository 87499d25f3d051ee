"""BOAC: a Bayesian off-policy actor-critic on FG-BNNs (docs/offpolicy.md).

The off-policy counterpart of BA2C that the paper's §6 asks for. Every transition goes
into a replay buffer of fixed blocks; each update trains a block — the newest complete
block first, else one drawn at random from the buffer — into two FG-BNN critics
``Q(s, a)`` with Bayesian TD targets of lagged target critics (clipped double Q), and into
the FG-BNN actor with pseudo targets moved along ``S^2 dQ/da`` (the closed-form input
gradient of the critics' predictive mean). Each network's posterior is a product of EP
sites, one per recently trained block (:class:`ba2c.fg.SiteNet`): a block trained again
replaces its own message, so no transition is ever counted twice, and the window of the
last ``critic_window`` / ``actor_window`` blocks lets the posteriors follow targets that
move as the critics learn. Exploration is the actor's own uncertainty, as in BA2C; with
the option ``actor='torch'`` the actor is a PyTorch MLP fitted to the same pseudo targets
(one Adam step per block) and explores with the fixed std ``expansion * beta_actor``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ..agent.base import Agent
from ..agent.env_source import EnvSource
from ..agent.envs import EnvBatch
from ..agent.metrics import merge_updates
from ..agent.normalization import ReturnScaler
from ..agent.nstep import NStepAccumulator
from ..agent.persistence import SavedModel, npz_bytes, read_arrays
from ..agent.seeding import generator, integer_seed
from ..agent.targets import learning_rate
from ..approximators.parallel import TrainingThreads
from ..fg import FactorGraphNet, SiteNet, default_layers
from .actors import SiteActor, TorchActor
from .config import BOACConfig
from .replay import BlockBuffer

if TYPE_CHECKING:
    from ..approximators.torch_mlp import TorchMLPApproximator

__all__ = ["BOAC"]

Callback = Callable[["BOAC", dict[str, Any]], bool | None]
#: Updates between checkpoints of :meth:`BOAC.learn`.
CHECKPOINT_EVERY = 200
#: Env steps of :meth:`BOAC.learn` when none are given.
DEFAULT_STEPS = 50_000


class BOAC(Agent):
    """Bayesian Off-policy Actor-Critic.

    Args:
        env: a Gymnasium id, a factory returning a new environment, or an environment
            made by ``gymnasium.make``; BOAC creates ``n_envs`` of them. Needs a ``Box``
            action space and flat ``Box`` observations.
        seed: the run's seed; every random stream derives from it
            (:mod:`ba2c.agent.seeding`).
        config: a :class:`BOACConfig`; keyword ``overrides`` change single fields of it.
        preset: the name of a preset (:attr:`BOACConfig.PRESETS`) applied to ``config``
            before ``overrides``; None: BOAC's defaults.
        log_dir: folder for the metrics CSV (and TensorBoard / W&B); None logs nothing.

    ``learn`` (default: 50,000 env steps), ``save`` and ``load`` are the agent base's
    (:class:`~ba2c.agent.base.Agent`): a checkpoint holds the complete training state, so
    a resumed run continues bit for bit where the environments' state can be saved
    (classic control, MuJoCo; see :mod:`ba2c.agent.env_state`). A model file holds,
    besides what every agent's does (:mod:`ba2c.agent.persistence`)::

        actor/net.npz          the actor network (the FG-BNN file format)
        actor/sites.npz        its sites: the sites' prior and one message row per block
                               (with ``actor='torch'``: actor/state.pt, the MLP's
                               parameters and Adam state)
        critic0/..., critic1/  each critic, the same two members
        target0/net.npz, ...   the target critics
        replay.npz             the replay buffer (transitions, their discounts and the
                               count stored) and the n-step transitions still pending

    and in ``metadata.json`` the blocks trained, the skipped updates and, per network, the
    block ids of its EP sites (oldest first).

    Example:
        >>> model = BOAC("Pendulum-v1", seed=0)
        >>> model.learn(total_timesteps=20_000, progress_bar=True)
        >>> action, _ = model.predict(obs, deterministic=True)
    """

    config_class = BOACConfig
    MODEL_FORMAT = "ba2c.BOAC"
    MODEL_VERSION = 1
    READABLE_VERSIONS = (1,)
    SAVED_STREAMS = ("rng", "replay_rng", "reset_rng", "evaluation_rng")
    CHECKPOINT_EVERY = CHECKPOINT_EVERY

    def __init__(
        self,
        env: EnvSource | gym.Env,
        seed: int | None = None,
        config: BOACConfig | None = None,
        *,
        preset: str | None = None,
        log_dir: str | os.PathLike[str] | None = None,
        tensorboard: bool = True,
        wandb: bool = False,
        **overrides: Any,
    ) -> None:
        config = config or BOACConfig()
        changes = {
            name: value for name, value in (("preset", preset), ("seed", seed)) if value is not None
        }
        self.config = config.replace(**changes, **overrides)
        self._start(env, log_dir, tensorboard, wandb)
        cfg = self.config
        #: Which buffered block an update trains.
        self.replay_rng = generator(cfg.seed, "replay")
        #: The actor of option ``actor`` behind one interface (:mod:`.actors`).
        self._actor_role: SiteActor | TorchActor = self._actor()
        critic_in = self.obs_dim + self.action_dim
        self.critics = [
            SiteNet(self._network("critic", critic_in, 1, j), cfg.critic_window)
            for j in range(cfg.n_critics)
        ]
        self.target_critics = [
            self._network("critic", critic_in, 1, j) for j in range(cfg.n_critics)
        ]
        self.buffer = BlockBuffer(
            cfg.buffer_blocks, cfg.block_size, self.obs_dim, self.action_dim, cfg.gamma
        )
        #: Each environment's transitions until their ``n_step`` steps are done.
        self.nstep = NStepAccumulator(cfg.n_step, cfg.gamma, self.obs_dim, self.action_dim)
        #: Blocks trained at least once (new data is trained before any replay).
        self.blocks_trained = 0
        self.skipped_updates = 0
        #: Trains the critics side by side (option ``threads``; same results).
        self._trainer = TrainingThreads(cfg.threads)
        #: Option ``normalize_rewards``: the return's scale, measured over the warm-up.
        self.reward_scaler = (
            ReturnScaler(cfg.n_envs, cfg.gamma, cfg.reward_clip) if cfg.normalize_rewards else None
        )

    @property
    def actor(self) -> SiteNet | TorchMLPApproximator:
        """The actor's model: a :class:`SiteNet` (``actor='fg'``) or a PyTorch MLP
        (``'torch'``)."""
        return self._actor_role.model

    def _actor(self) -> SiteActor | TorchActor:
        """The actor of option ``actor``: an FG-BNN with its window of EP sites, or a PyTorch
        MLP of the same hidden sizes whose predicted std is ``beta_actor``."""
        cfg = self.config
        if cfg.actor == "fg":
            network = self._network("actor", self.obs_dim, self.action_dim)
            return SiteActor(SiteNet(network, cfg.actor_window), self._fit)
        # PyTorch is an optional dependency, and heavy to import: only a torch actor loads it
        from ..approximators.torch_mlp import TorchMLPApproximator

        return TorchActor(
            TorchMLPApproximator(
                self.obs_dim,
                self.action_dim,
                cfg.beta_actor,
                integer_seed(cfg.seed, "actor", 0),
                cfg.hidden_sizes,
                lr=cfg.torch_lr,
            )
        )

    def _network(self, role: str, in_dim: int, out_dim: int, index: int = 0) -> FactorGraphNet:
        cfg = self.config
        beta = cfg.beta_actor if role == "actor" else cfg.beta_critic
        layers = default_layers(out_dim, beta, cfg.hidden_sizes, cfg.leak)
        seed = integer_seed(cfg.seed, role, index)
        return FactorGraphNet(in_dim, layers, seed=seed, precision=cfg.precision)

    # ------------------------------------------------------------------ acting
    def _scaled(self, action: np.ndarray) -> np.ndarray:
        """Actions mapped from the bounds to ``[-1, 1]`` (the critics' action input)."""
        return 2.0 * (action - self.action_low) / (self.action_high - self.action_low) - 1.0

    def _policy(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The actor's mean (clipped to ``action_clip`` of the bounds) and std."""
        cfg = self.config
        mean, std = self._actor_role.predict(obs)
        mean = np.clip(mean, cfg.action_clip * self.action_low, cfg.action_clip * self.action_high)
        return mean, std

    def _acting(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``predict``'s action means and exploration stds ``S`` (:meth:`Agent.predict`)."""
        mean, std = self._policy(obs)
        return mean, self.config.expansion * std

    # ------------------------------------------------------------------ learning
    def _default_updates(self) -> int:
        """The updates of :data:`DEFAULT_STEPS` env steps."""
        return -(-DEFAULT_STEPS // self.config.n_envs)

    def _environment_options(self) -> tuple[float, int, bool]:
        """No random resets and no pre-execution: the replay buffer mixes the episodes'
        phases."""
        return 0.0, 0, True

    def _update(self, envs: EnvBatch) -> dict[str, Any]:
        """One env step of all environments, its transitions stored, then
        ``updates_per_step`` block updates once the warm-up is over."""
        cfg = self.config
        obs = envs.obs
        if self.obs_normalizer is not None:
            self.obs_normalizer.update(obs)
        if self.num_timesteps < cfg.warmup_steps:
            action = self.rng.uniform(
                self.action_low, self.action_high, (cfg.n_envs, self.action_dim)
            )
        else:
            mean, exploration_std = self._acting(self._inputs(obs))
            noise = self.rng.standard_normal(mean.shape)
            action = np.clip(mean + exploration_std * noise, self.action_low, self.action_high)
        result = envs.step(action)
        for env in np.flatnonzero(~result.valid):
            self._store(*self.nstep.cut(int(env), obs[env]))
        ended = result.terminated | result.truncated
        if self.reward_scaler is not None and self.num_timesteps < cfg.warmup_steps:
            self.reward_scaler(result.rewards, ended)  # measures the return's scale
        self._store(
            *self.nstep.add(
                *result.kept(
                    np.arange(cfg.n_envs),
                    obs,
                    action,
                    result.rewards,
                    result.next_obs,
                    result.terminated,
                    ended,
                )
            )
        )
        self._record_step(envs, result, result.rewards)
        metrics: dict[str, Any] = {"reward/step": result.rewards}
        if self.num_timesteps >= cfg.warmup_steps and self.buffer.complete_blocks > 0:
            metrics.update(
                merge_updates(
                    [
                        self._train_block(self.num_updates * cfg.updates_per_step + k)
                        for k in range(cfg.updates_per_step)
                    ]
                )
            )
        self.num_updates += 1
        metrics["reward/sliding"] = self._curve.value
        metrics["env/faults"] = float(result.dropped)
        metrics["replay/blocks"] = float(len(self.buffer.held_blocks()))
        metrics["train/skipped_updates"] = float(self.skipped_updates)
        return metrics

    def _store(self, *transitions: np.ndarray) -> None:
        """Transitions into the buffer; the EP messages of the blocks they evict removed
        first."""
        for block in self.buffer.add(*transitions):
            for network in self._site_networks().values():
                if block in network:
                    network.remove(block)

    def _next_block(self) -> int:
        """The block to train: the oldest complete block never trained, else a uniform
        draw over the buffer."""
        held = self.buffer.held_blocks()
        self.blocks_trained = max(self.blocks_trained, held.start)
        if self.blocks_trained < held.stop:
            self.blocks_trained += 1
            return self.blocks_trained - 1
        return int(held.start + self.replay_rng.integers(len(held)))

    def _train_block(self, index: int) -> dict[str, Any]:
        """Train one block into the critics and the actor (docs/offpolicy.md §2-4);
        ``index`` counts the updates (``updates_per_step`` per env step of all
        environments, warm-up steps included) for alpha's decay and the target copies."""
        cfg = self.config
        block = self._next_block()
        obs, action, reward, next_obs, terminated, discount = self.buffer.block(block)
        obs, next_obs = self._inputs(obs), self._inputs(next_obs)
        if self.reward_scaler is not None:
            reward = np.clip(reward / self.reward_scaler.scale, -cfg.reward_clip, cfg.reward_clip)
        td_mean, td_std = self._td_targets(reward, next_obs, terminated, discount)
        inputs = np.concatenate([obs, self._scaled(action)], axis=1)
        value = self.critics[0].net.predict(inputs)[0][:, 0]
        fits = [
            (critic, block, inputs, td_mean[:, None], td_std[:, None]) for critic in self.critics
        ]
        self.skipped_updates += sum(self._trainer.run([lambda f=f: self._fit(*f) for f in fits]))
        lr = learning_rate(cfg.alpha, cfg.lr_decay, index + 1, cfg.lr_floor)
        mean, std, target = self._pseudo_targets(obs, lr)
        target_std = cfg.expansion * std if cfg.actor_target_std == "exploration" else std
        self.skipped_updates += self._actor_role.train(block, obs, target, target_std)
        if (index + 1) % cfg.target_every == 0:
            self.update_targets()
        scale = cfg.critic_scale
        return {
            "critic/td_target_mean": td_mean / scale,
            "critic/td_target_std": td_std / scale,
            "critic/mse_value_vs_td_target": float(np.mean((value - td_mean) ** 2)) / scale**2,
            "action/mean": mean,
            "action/std": std,
            "pseudo_target/shift": target - mean,
            "train/learning_rate": lr,
            "replay/block_age": float(self.buffer.complete_blocks - 1 - block),
        }

    def _fit(
        self, network: SiteNet, block: int, X: np.ndarray, mean: np.ndarray, std: np.ndarray
    ) -> bool:
        """Train ``block`` into ``network``; whether the batch was skipped."""
        result = network.fit(
            block,
            X,
            mean,
            std,
            num_iterations=self.config.replay_iterations,
            on_numerical_error=self.config.on_numerical_error,
        )
        return result.skipped

    def _td_targets(
        self,
        reward: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        discount: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bayesian TD targets in the critics' units: mean ``c R + gamma^m Q'(s', mu(s'))``
        and std ``gamma^m sd'(s', mu(s'))`` of the target critic with the lower value
        (clipped double Q), ``R`` the transition's discounted return over its ``m`` steps
        and ``gamma^m`` its ``discount`` (``m = 1`` unless ``n_step > 1``, :mod:`ba2c.agent.nstep`);
        a terminated transition does not bootstrap. A critic's value is its mean, less
        ``target_std_penalty`` of its std when that is set."""
        cfg = self.config
        next_action, _ = self._policy(next_obs)
        inputs = np.concatenate([next_obs, self._scaled(next_action)], axis=1)
        predictions = [target.predict(inputs) for target in self.target_critics]
        stds = np.stack([std[:, 0] for _, std in predictions])
        means = np.stack([mean[:, 0] for mean, _ in predictions])
        if cfg.target_std_penalty:
            means = means - cfg.target_std_penalty * stds
        lowest = np.argmin(means, axis=0)
        rows = np.arange(reward.size)
        keep = discount * (1.0 - terminated.astype(np.float64))
        return cfg.critic_scale * reward + keep * means[lowest, rows], keep * stds[lowest, rows]

    def _pseudo_targets(
        self, obs: np.ndarray, lr: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actor targets ``mu + lr c S^2 dQ/da`` (docs/offpolicy.md §4): ``dQ/da`` of the
        critics' mean predictive value at the actor's mean (with option ``optimism``,
        of that value plus ``optimism`` of its std), ``c`` normalising the steps over the
        block, clipped to ``mu +- kappa S`` and the action bounds."""
        cfg = self.config
        mean, std = self._policy(obs)
        inputs = np.concatenate([obs, self._scaled(mean)], axis=1)
        # d scaled-action / d action = 2 / (high - low)
        gradient = np.mean(
            [self._value_gradient(critic.net, inputs) for critic in self.critics], axis=0
        ) * (2.0 / (self.action_high - self.action_low))
        exploration = cfg.expansion * std
        step = exploration**2 * gradient
        scale = min(1.0 / (float(np.std(step)) + 1e-8), cfg.max_step_scale)
        target = mean + lr * scale * step
        target = np.clip(target, mean - cfg.kappa * exploration, mean + cfg.kappa * exploration)
        target = np.clip(
            target, cfg.action_clip * self.action_low, cfg.action_clip * self.action_high
        )
        return mean, std, target

    def _value_gradient(self, critic: FactorGraphNet, inputs: np.ndarray) -> np.ndarray:
        """``d(mean + optimism * std) / d(scaled action)`` of one critic at ``inputs``, from
        the closed-form gradients of its predictive mean and variance (``d std = d var /
        (2 std)``)."""
        optimism = self.config.optimism
        if optimism == 0.0:
            return critic.input_gradient(inputs, output=0)[:, self.obs_dim :]
        d_mean, d_var = critic.input_gradient(inputs, output=0, return_variance=True)
        std = critic.predict(inputs)[1][:, :1]
        return (d_mean + optimism * d_var / (2.0 * std))[:, self.obs_dim :]

    def update_targets(self) -> None:
        """Copy the critics' posteriors into the target critics."""
        for critic, target in zip(self.critics, self.target_critics, strict=True):
            target.set_posterior_natural(*critic.net.posterior_natural())

    # ------------------------------------------------------------------ persistence
    def _site_networks(self) -> dict[str, SiteNet]:
        """The site networks by member folder (the actor's only when it is an FG-BNN)."""
        critics = {f"critic{j}": c for j, c in enumerate(self.critics)}
        return {**self._actor_role.site_networks(), **critics}

    def _state_members(self) -> dict[str, bytes]:
        """The actor, critics and target critics with their EP sites (a PyTorch actor: its
        parameters and optimiser), and the replay buffer with the pending n-step
        transitions."""
        members = self._actor_role.state_members()
        for folder, network in self._site_networks().items():
            members[f"{folder}/net.npz"] = network.net.to_bytes()
            members[f"{folder}/sites.npz"] = npz_bytes(network.state_arrays())
        for j, target in enumerate(self.target_critics):
            members[f"target{j}/net.npz"] = target.to_bytes()
        members["replay.npz"] = npz_bytes(
            {**self.buffer.state_arrays(), **self.nstep.state_arrays()}
        )
        return members

    def _saved_metadata(self) -> dict[str, Any]:
        return {
            "blocks_trained": self.blocks_trained,
            "skipped_updates": self.skipped_updates,
            "sites": {
                folder: [int(k) for k in network]
                for folder, network in self._site_networks().items()
            },
        }

    def _restore_state(self, saved: SavedModel) -> None:
        members, metadata = saved.members, saved.metadata
        self._actor_role.load_state_members(members)
        for folder, network in self._site_networks().items():
            network.net = FactorGraphNet.from_bytes(members[f"{folder}/net.npz"], folder)
            network.load_state_arrays(
                metadata["sites"][folder], read_arrays(members[f"{folder}/sites.npz"])
            )
        self.target_critics = [
            FactorGraphNet.from_bytes(members[f"target{j}/net.npz"], f"target{j}")
            for j in range(self.config.n_critics)
        ]
        replay = read_arrays(members["replay.npz"])
        self.buffer.load_state_arrays(replay)
        self.nstep.load_state_arrays(replay)
        self.blocks_trained = int(metadata["blocks_trained"])
        self.skipped_updates = int(metadata["skipped_updates"])

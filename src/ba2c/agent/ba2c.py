"""BA2C: Bayesian Advantage Actor Critic (docs/algorithm.md §2), with a Stable-Baselines3-style API.

One update per environment step of all N environments: the actor proposes an action
distribution, the batch of environments steps once, the critic gives TD targets and
advantages, the critic is trained on the TD targets and the actor on pseudo targets —
Gaussian targets shifted along the policy gradient (paper §3.2). Actor and critic are any
of the interchangeable approximators (FG-BNN, PyTorch MLP, IVON MLP).
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from ..approximators import ROLES, Approximator
from ..approximators.factor_graph import FactorGraphApproximator
from ..approximators.parallel import TrainingJob, TrainingThreads
from .base import Agent
from .config import BA2CConfig
from .env_source import EnvSource
from .envs import EnvBatch, StepResult
from .networks import make_approximator
from .normalization import ReturnScaler
from .nstep import NStepAccumulator
from .persistence import (
    CONFIG_MEMBER,
    CURVE_MEMBER,
    ENVS_MEMBER,
    EPISODES_MEMBER,
    CorruptRunError,
    SavedModel,
    npz_bytes,
    read_arrays,
)
from .targets import advantage_scale, advantages, learning_rate, pseudo_targets, td_targets

__all__ = ["BA2C", "Callback", "CorruptRunError"]

Callback = Callable[["BA2C", dict[str, Any]], bool | None]
#: Updates between checkpoints of :meth:`BA2C.learn` (and of ``ba2c train`` and the grids).
CHECKPOINT_EVERY = 50
#: The pending n-step transitions (option ``n_step``) in a model file.
NSTEP_MEMBER = "nstep.npz"


class BA2C(Agent):
    """Bayesian Advantage Actor Critic.

    Args:
        env: a Gymnasium id (e.g. ``"Pendulum-v1"``), a factory returning a new
            environment, or an environment made by ``gymnasium.make`` (its spec, wrappers
            included, is used to make the copies); BA2C creates ``n_envs`` of them. Needs a
            ``Box`` action space and flat ``Box`` observations.
        actor, critic: approximator of each, ``"fg"`` (default), ``"torch"`` or ``"ivon"``.
        seed: the run's seed; every random stream (actor, critic, exploration noise, each
            environment's reset seed, pre-execution, random resets) derives from it
            (:mod:`ba2c.agent.seeding`).
        config: a :class:`BA2CConfig`; keyword ``overrides`` change single fields of it.
        preset: the name of a preset (:attr:`BA2CConfig.PRESETS`, listed by ``ba2c train
            --help``) applied to ``config`` before ``overrides``; None: the paper's
            settings.
        log_dir: folder for the metrics CSV (and TensorBoard / W&B); None logs nothing.
        tensorboard, wandb: enable those sinks (when ``log_dir`` is set).

    ``learn`` (default: ``num_batches`` updates), ``save`` and ``load`` are the agent
    base's (:class:`~ba2c.agent.base.Agent`). A model file holds, besides what every
    agent's does (:mod:`ba2c.agent.persistence`), ``actor/...`` and ``critic/...``: each
    approximator's state members (``actor/net0.npz`` per FG-BNN, in the network's own file
    format, or ``actor/state.pt`` for torch and IVON), and with option ``n_step`` the
    pending transitions ``nstep.npz``. Files of format versions 1 (before the named random
    streams) and 2 (the approximators' state as opaque blobs ``actor.bin`` /
    ``critic.bin``, the curve in ``history.npz``) still load.

    Example:
        >>> model = BA2C("Pendulum-v1", actor="fg", critic="fg", seed=0)
        >>> model.learn(total_timesteps=256_000, progress_bar=True)
        >>> action, _ = model.predict(obs, deterministic=True)
    """

    config_class = BA2CConfig
    MODEL_FORMAT = "ba2c.BA2C"
    MODEL_VERSION = 3
    #: Version 1 (before the named random streams) still loads: its single generator
    #: becomes the exploration stream, and its environments are started afresh. Version 2
    #: holds the same state as version 3 in nested members.
    READABLE_VERSIONS = (1, 2, 3)
    SAVED_STREAMS = ("rng", "reset_rng", "evaluation_rng")
    CHECKPOINT_EVERY = CHECKPOINT_EVERY

    def __init__(
        self,
        env: EnvSource | gym.Env,
        actor: str | None = None,
        critic: str | None = None,
        seed: int | None = None,
        config: BA2CConfig | None = None,
        *,
        preset: str | None = None,
        log_dir: str | os.PathLike[str] | None = None,
        tensorboard: bool = True,
        wandb: bool = False,
        **overrides: Any,
    ) -> None:
        config = config or BA2CConfig()
        changes = {
            name: value
            for name, value in (
                ("preset", preset),
                ("actor", actor),
                ("critic", critic),
                ("seed", seed),
            )
            if value is not None
        }
        self.config = config.replace(**changes, **overrides)
        self._start(env, log_dir, tensorboard, wandb)
        cfg = self.config
        self.actor: Approximator = make_approximator(cfg, "actor", self.obs_dim, self.action_dim)
        self.critic: Approximator = make_approximator(cfg, "critic", self.obs_dim, 1)
        #: Trains critic and actor side by side (option ``threads``; same results).
        self._trainer = TrainingThreads(cfg.threads)
        if cfg.actor_prior_std > 0 and isinstance(self.actor, FactorGraphApproximator):
            half_range = (self.action_high - self.action_low) / 2.0
            self.actor.scale_output_prior(cfg.actor_prior_std * half_range)
        #: Option ``normalize_rewards``: the critic's reward scale.
        self.reward_scaler = (
            ReturnScaler(cfg.n_envs, cfg.gamma, cfg.reward_clip) if cfg.normalize_rewards else None
        )
        #: Option ``n_step``: each environment's pending transitions, and the previous
        #: step's next observations (to see the random resets after it).
        self.nstep = (
            NStepAccumulator(cfg.n_step, cfg.gamma, self.obs_dim, 4 * self.action_dim)
            if cfg.n_step > 1
            else None
        )
        self._previous_next_obs: np.ndarray | None = None

    # ------------------------------------------------------------------ acting
    def _action_distribution(
        self, obs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step 2 (docs/algorithm.md §2.3): ``(raw mean, clipped mean mu, std s, exploration
        std S)``."""
        cfg = self.config
        raw_mean, std = self.actor.predict(obs)
        if cfg.ignore_std:
            std = np.full_like(raw_mean, cfg.beta_actor)
        mean = np.clip(
            raw_mean, cfg.action_clip * self.action_low, cfg.action_clip * self.action_high
        )
        return raw_mean, mean, std, self._expansion() * std

    def _expansion(self) -> float:
        """The exploration factor of the next update: ``expansion``, decayed by the option
        ``expansion_decay`` as alpha is by ``lr_decay`` (docs/algorithm.md §2.11)."""
        cfg = self.config
        if cfg.expansion_decay == 1.0:
            return cfg.expansion
        return learning_rate(
            cfg.expansion, cfg.expansion_decay, self.num_updates + 1, cfg.expansion_floor
        )

    def _acting(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``predict``'s action means and exploration stds (:meth:`Agent.predict`)."""
        _, mean, _, exploration_std = self._action_distribution(obs)
        return mean, exploration_std

    # ------------------------------------------------------------------ learning
    def _default_updates(self) -> int:
        """``num_batches`` updates (Table 1)."""
        return self.config.num_batches

    def _environment_options(self) -> tuple[float, int, bool]:
        cfg = self.config
        return cfg.p_reset, cfg.pre_execution_factor, cfg.observe_after_preexecution

    def _update(self, envs: EnvBatch) -> dict[str, Any]:
        """One BA2C update (docs/algorithm.md §2.3-§2.7); returns the batch's raw metrics."""
        cfg = self.config
        lr = learning_rate(cfg.alpha, cfg.lr_decay, self.num_updates + 1, cfg.lr_floor)  # 1
        if self.obs_normalizer is not None:
            self.obs_normalizer.update(envs.obs)
        inputs = self._inputs(envs.obs)
        raw_mean, mean, std, exploration_std = self._action_distribution(inputs)  # 2
        action = np.clip(
            mean + exploration_std * self.rng.standard_normal(mean.shape),
            self.action_low,
            self.action_high,
        )
        values_at_inputs = self._start_values(inputs)  # 4's first half, beside the step
        try:
            result = envs.step(action)  # 3
        finally:
            early_values = values_at_inputs()
        learning_rewards = (
            result.rewards
            if self.reward_scaler is None
            else self.reward_scaler(result.rewards, result.terminated | result.truncated)
        )
        # the transitions of faulted environments (on_env_error='reset') are dropped
        obs, raw_mean, mean, std, exploration_std, action, rewards, learning_rewards = result.kept(
            inputs, raw_mean, mean, std, exploration_std, action, result.rewards, learning_rewards
        )
        if self.nstep is None:
            next_obs, terminated = result.kept(self._inputs(result.next_obs), result.terminated)
            discount: float | np.ndarray = cfg.gamma
        else:
            (
                obs,
                action,
                mean,
                std,
                exploration_std,
                learning_rewards,
                next_obs,
                terminated,
                discount,
            ) = self._nstep_transitions(
                envs.obs, result, action, mean, std, exploration_std, learning_rewards
            )
        if len(obs) < 2:  # nothing to learn from (advantages need two transitions)
            return self._bookkeeping(envs, result, rewards, self._fault_metrics(envs, result))
        v_mean, v_std, v_next, v_next_std = self._values(  # 4
            obs, next_obs, early_values if not result.dropped else None
        )
        td_mean, td_std = td_targets(
            learning_rewards, v_next, v_next_std, terminated, discount, cfg.bootstrap_on_terminal
        )
        adv_mean, adv_std = advantages(td_mean, td_std, v_mean, v_std)
        scale = (
            advantage_scale(adv_mean, cfg.max_advantage_scale)  # 5
            if cfg.normalize_advantages
            else 1.0
        )
        adv_mean, adv_std = adv_mean * scale, adv_std * scale
        # 7 before 6: the pseudo targets do not depend on the critic's training
        target_mean, target_std, unclipped = pseudo_targets(  # 7
            action,
            mean,
            std,
            exploration_std,
            adv_mean,
            adv_std,
            lr=lr,
            kappa=cfg.kappa,
            action_clip=cfg.action_clip,
            low=self.action_low,
            high=self.action_high,
            variant=cfg.pseudo_target,
            base=self._target_base(obs, mean),
            std_base=None if cfg.decay_target_std else cfg.expansion * std,
        )
        trained = self._train(  # 6 and 8, in this order or side by side
            obs, td_mean[:, None], td_std[:, None], target_mean, target_std
        )
        metrics = {
            "action/mean": raw_mean,
            "action/std": std,
            "action/deviation": np.abs(action - mean),
            "pseudo_target/mean": target_mean,
            "pseudo_target/std": target_std,
            "pseudo_target/shift_unclipped": unclipped - mean,
            "pseudo_target/shift_clipped": target_mean - mean,
            "critic/td_target_mean": td_mean,
            "critic/td_target_std": td_std,
            "critic/value_mean": v_mean,
            "critic/value_std": v_std,
            "critic/mse_value_vs_td_target": float(np.mean((v_mean - td_mean) ** 2)),
            "advantage/mean": adv_mean,
            "advantage/scaling_factor": scale,
            "train/learning_rate": lr,
            "reward/step": rewards,
            **(
                {"reward/scale": self.reward_scaler.scale} if self.reward_scaler is not None else {}
            ),
            **self._fault_metrics(envs, result),
            **(
                self._realised_shift(obs, mean, target_mean, v_mean, td_mean, trained)
                if cfg.log_realised_shift
                else {}
            ),
            **self._diagnostics(),
        }
        return self._bookkeeping(envs, result, rewards, metrics)  # 9

    def _train(
        self,
        obs: np.ndarray,
        td_mean: np.ndarray,
        td_std: np.ndarray,
        target_mean: np.ndarray,
        target_std: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Steps 6 and 8: the critic trained on the TD targets, the actor on the pseudo
        targets (:class:`~ba2c.approximators.parallel.TrainingThreads`).

        Side by side, each thread also predicts its network's new means at ``obs`` right
        after training it, when the option ``log_realised_shift`` needs them: returns
        ``(critic's new means, actor's new means)``, else None (:meth:`_realised_shift`
        then predicts, actor first, as it always did for approximators that run in
        order). These predictions draw no random numbers, so where they run does not
        change them."""
        jobs = [
            TrainingJob(self.critic, obs, td_mean, td_std),
            TrainingJob(self.actor, obs, target_mean, target_std),
        ]
        if not (
            self.config.log_realised_shift and self._trainer.side_by_side([self.critic, self.actor])
        ):
            self._trainer.train(jobs)
            return None

        def train_and_predict(job: TrainingJob) -> np.ndarray:
            job.run()
            return job.approximator.predict(job.X)[0]

        new_value, new_mean = self._trainer.run(
            [lambda job=job: train_and_predict(job) for job in jobs]
        )
        return new_value, new_mean

    def _target_base(self, obs: np.ndarray, mean: np.ndarray) -> np.ndarray | None:
        """The mean the actor's pseudo targets step from: the one the action was drawn
        around (None), or with ``pseudo_target_base='current'`` and n-step targets the
        actor's mean at those states now (it has moved since, over ``n - 1`` updates)."""
        if self.nstep is None or self.config.pseudo_target_base == "sampled":
            return None
        return self._action_distribution(obs)[1]

    def _nstep_transitions(
        self,
        step_obs: np.ndarray,
        result: StepResult,
        action: np.ndarray,
        mean: np.ndarray,
        std: np.ndarray,
        exploration_std: np.ndarray,
        rewards: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """Option ``n_step``: this step's valid transitions (``step_obs``, the raw
        observations the step started from, and the rows of the kept arrays) go into each
        environment's pending ``n``-step transitions (:mod:`ba2c.agent.nstep`); returns
        those completed by this step, ``(inputs, action, mean, std, exploration std, n-step
        reward, bootstrap inputs, terminated, discount gamma^m)``. The action, mean and
        stds are those the action was drawn with. Pending transitions of an environment
        that faulted, or that was reset at random after the previous step (its
        observation is not that step's next observation), end early, bootstrapping at its
        last observation."""
        assert self.nstep is not None
        done = []
        previous = self._previous_next_obs
        if previous is not None:  # random resets (docs/algorithm.md §2.7) of the last step
            moved = np.flatnonzero(np.any(step_obs != previous, axis=1))
            done += [self.nstep.cut(int(i), previous[i]) for i in moved]
        done += [self.nstep.cut(int(i), step_obs[i]) for i in np.flatnonzero(~result.valid)]
        ended = result.terminated | result.truncated
        payload = np.concatenate([action, mean, std, exploration_std], axis=1)
        done.append(
            self.nstep.add(
                *result.kept(np.arange(self.config.n_envs), step_obs),
                payload,
                rewards,
                *result.kept(result.next_obs, result.terminated, ended),
            )
        )
        self._previous_next_obs = result.next_obs.copy()
        obs, payload, returns, next_obs, terminated, discount = (
            np.concatenate(parts) for parts in zip(*done, strict=True)
        )
        return (
            self._inputs(obs),
            *np.split(payload, 4, axis=1),
            returns,
            self._inputs(next_obs),
            terminated.astype(bool),
            discount,
        )

    def _start_values(
        self, inputs: np.ndarray
    ) -> Callable[[], tuple[np.ndarray, np.ndarray] | None]:
        """The critic's prediction at this step's inputs (step 4's ``mV, sV``), started
        on a training thread so that it runs while the environments step: where the
        trainings run side by side (the FG-BNN's prediction draws no random numbers and
        releases the GIL) and the transitions' states are these inputs (no n-step
        targets). Returns a function that waits for it: the prediction, or None where
        :meth:`_values` predicts itself (also if this prediction raised: it then raises
        there, where it always did)."""
        if self.nstep is not None or not self._trainer.side_by_side([self.critic]):
            return lambda: None
        wait = self._trainer.start(lambda: self.critic.predict(inputs))

        def prediction() -> tuple[np.ndarray, np.ndarray] | None:
            try:
                return wait()
            except Exception:
                return None

        return prediction

    def _values(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        at_obs: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, ...]:
        """Step 4's critic predictions ``(mV, sV, mV', sV')`` at s and s'
        (docs/algorithm.md §2.4, §5.9); ``at_obs``: the critic's prediction at ``obs`` if
        :meth:`_start_values` made it. They are two predictions: a sampling critic (IVON)
        draws separate posterior samples for them, as the reference does."""
        if at_obs is None:
            at_obs = self.critic.predict(obs)
        v_mean, v_std = (column[:, 0] for column in at_obs)
        v_next, v_next_std = (column[:, 0] for column in self.critic.predict(next_obs))
        if self.config.ignore_std:
            v_std = np.full_like(v_mean, self.config.beta_critic)
            v_next_std = np.full_like(v_next, self.config.beta_critic)
        return v_mean, v_std, v_next, v_next_std

    @staticmethod
    def _fault_metrics(envs: EnvBatch, result: StepResult) -> dict[str, float]:
        return {"env/faults": float(result.dropped), "env/faults_total": float(envs.fault_count)}

    def _realised_shift(
        self,
        obs: np.ndarray,
        mean: np.ndarray,
        target_mean: np.ndarray,
        v_mean: np.ndarray,
        td_mean: np.ndarray,
        trained: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> dict[str, np.ndarray]:
        """How far the update moved the actor's mean and the critic's value, absolute and
        relative to the targets' shift (option ``log_realised_shift``). ``trained``: the
        critic's and the actor's new means at ``obs`` if :meth:`_train` predicted them."""
        cfg = self.config
        if trained is None:
            actor_mean = self.actor.predict(obs)[0]
            critic_mean = self.critic.predict(obs)[0]
        else:
            critic_mean, actor_mean = trained
        new_mean = np.clip(
            actor_mean, cfg.action_clip * self.action_low, cfg.action_clip * self.action_high
        )
        new_value = critic_mean[:, 0]
        actor_shift = np.abs(new_mean - mean)
        critic_shift = np.abs(new_value - v_mean)
        return {
            "actor/realised_shift": actor_shift,
            "actor/realised_shift_relative": actor_shift / (np.abs(target_mean - mean) + 1e-8),
            "critic/realised_shift": critic_shift,
            "critic/realised_shift_relative": critic_shift / (np.abs(td_mean - v_mean) + 1e-8),
        }

    def _diagnostics(self) -> dict[str, float]:
        """The approximators' own metrics of this update (FG-BNN: fallbacks, floors,
        skipped batches), as ``actor/...`` and ``critic/...``."""
        return {
            f"{role}/{key}": value
            for role, approximator in (("actor", self.actor), ("critic", self.critic))
            for key, value in approximator.diagnostics().items()
        }

    def _bookkeeping(
        self, envs: EnvBatch, result: StepResult, rewards: np.ndarray, metrics: dict[str, Any]
    ) -> dict[str, Any]:
        """Step 9 (docs/algorithm.md §2.7) and the counters: the rewards into the curve, the
        ended episodes recorded, ended and randomly chosen environments reset."""
        self._record_step(envs, result, rewards)
        self.num_updates += 1
        metrics["reward/sliding"] = self._curve.value
        return metrics

    # ------------------------------------------------------------------ persistence
    def _state_members(self) -> dict[str, bytes]:
        """Both approximators' complete state and, with option ``n_step``, the pending
        transitions and the last step's next observations."""
        members = {
            f"{role}/{name}": data
            for role, approximator in (("actor", self.actor), ("critic", self.critic))
            for name, data in approximator.state_members().items()
        }
        if self.nstep is not None:
            arrays = self.nstep.state_arrays()
            if self._previous_next_obs is not None:
                arrays["previous_next_obs"] = self._previous_next_obs
            members[NSTEP_MEMBER] = npz_bytes(arrays)
        return members

    def _restore_state(self, saved: SavedModel) -> None:
        approximators = {
            role: {
                name[len(role) + 1 :]: data
                for name, data in saved.members.items()
                if name.startswith(role + "/")
            }
            for role in ROLES
        }
        try:
            self.actor.load_state_members(approximators["actor"])
            self.critic.load_state_members(approximators["critic"])
        except Exception as error:
            raise CorruptRunError(
                f"{saved.path}: cannot restore the approximators: {error}"
            ) from error
        if self.nstep is not None and NSTEP_MEMBER in saved.members:
            try:
                arrays = read_arrays(saved.members[NSTEP_MEMBER])
            except (OSError, ValueError, EOFError) as error:
                raise CorruptRunError(
                    f"{saved.path}: cannot read {NSTEP_MEMBER}: {error!r}"
                ) from error
            self.nstep.load_state_arrays(arrays)
            self._previous_next_obs = arrays.get("previous_next_obs")

    @classmethod
    def _upgrade(
        cls, metadata: dict[str, Any], members: dict[str, bytes]
    ) -> tuple[dict[str, Any], dict[str, bytes]]:
        """Versions 1 and 2 as version 3: the config was inside the metadata, each
        approximator's state one blob (FG: an ``.npz`` of the networks' files as uint8
        arrays; torch, IVON: the ``torch.save`` file that is now ``state.pt``), curve and
        episodes in ``history.npz``. Version 1 has one generator (``rng_state``) and
        environment state that is not restored (its environments were seeded the old
        way)."""
        if metadata["version"] == cls.MODEL_VERSION:
            return metadata, members
        metadata = dict(metadata)
        config = metadata.pop("config")
        if "rng_states" not in metadata:
            metadata["rng_states"] = {"rng": metadata.pop("rng_state")}
        history = read_arrays(members["history.npz"])
        current = {
            CONFIG_MEMBER: json.dumps(config).encode(),
            CURVE_MEMBER: _npy(history["curve"]),
            EPISODES_MEMBER: _npy(history["episodes"]),
        }
        for role in ROLES:
            kind = config.get(role, "fg")
            for name, data in _legacy_state(kind, members[f"{role}.bin"]).items():
                current[f"{role}/{name}"] = data
        if metadata["version"] == 2 and ENVS_MEMBER in members:
            current[ENVS_MEMBER] = members[ENVS_MEMBER]
        return metadata, current


def _npy(array: np.ndarray) -> bytes:
    """``array`` as ``.npy`` bytes, its dtype kept."""
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _legacy_state(kind: str, blob: bytes) -> dict[str, bytes]:
    """The state members of an approximator saved as one blob (versions 1 and 2)."""
    if kind != "fg":
        return {"state.pt": blob}
    with np.load(io.BytesIO(blob), allow_pickle=False) as archive:
        return {f"{name}.npz": archive[name].tobytes() for name in archive.files}

"""What every agent of the package (``BA2C``, ``BOAC``) shares around its algorithm, as
Stable-Baselines3's ``BaseAlgorithm`` does for its algorithms.

The environment probe and space check, the random streams that are not the algorithm's own
(exploration noise, random resets, evaluation samples; :mod:`ba2c.agent.seeding`), the
learning curve (docs/algorithm.md §3), the episode records and counters, acting with
Stable-Baselines3's ``predict`` signature, the training loop (``learn``: updates, metrics
and their sinks, progress, stop requests, checkpoints), the model file (``save``,
``load``: :mod:`ba2c.agent.persistence`) and the resume guarantee. One place for them, so
that both agents behave identically wherever their algorithms do not differ.

An agent writes only its algorithm and its state, in these hooks: :meth:`Agent._acting`
(the policy), :meth:`Agent._update` (one update), :meth:`Agent._default_updates`,
:meth:`Agent._environment_options`, and for its file :meth:`Agent._state_members`,
:meth:`Agent._saved_metadata`, :meth:`Agent._restore_state` (and
:meth:`Agent._upgrade` for files of its earlier versions); with the class attributes
naming its config, file format and checkpoint interval.
"""

from __future__ import annotations

import os
import pickle
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Self

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

from ..approximators.parallel import TrainingThreads
from ..errors import UsageError
from . import persistence
from .curve import LearningCurve, base_case
from .env_source import EnvSource, check_spaces, env_id_of, env_source_of, make_env
from .env_state import EnvStateError, ResumeGuarantee, resume_guarantee
from .envs import EnvBatch, StepResult
from .loop import CheckpointTarget, RunLogs, load_numba_blas, updates_for
from .metrics import summarize
from .normalization import ObservationNormalizer
from .persistence import CorruptRunError, SavedModel
from .seeding import generator

#: ``callback(model, info)`` of :meth:`Agent.learn`, after every update; False stops.
Callback = Callable[[Any, dict[str, Any]], bool | None]


class Agent:
    """Base of the package's agents (see the module docstring).

    A subclass sets ``self.config`` (a validated config with ``seed``, ``n_envs``,
    ``curve_base`` and ``curve_weight``), calls :meth:`_start` in its constructor and fills
    the hooks.
    """

    config: Any
    #: Option ``normalize_rewards``: the agent's reward scale (set by the agent; None: off).
    reward_scaler: Any = None
    #: The agent's config class (``from_dict`` reads a saved model's ``config.json``).
    config_class: ClassVar[type]
    #: The ``format`` and ``version`` of its model files, and the versions it reads.
    MODEL_FORMAT: ClassVar[str]
    MODEL_VERSION: ClassVar[int]
    READABLE_VERSIONS: ClassVar[tuple[int, ...]]
    #: Its random generators saved with the model, by attribute.
    SAVED_STREAMS: ClassVar[tuple[str, ...]]
    #: Default updates between checkpoints of :meth:`learn`.
    CHECKPOINT_EVERY: ClassVar[int]

    def _start(
        self,
        env: EnvSource | gym.Env,
        log_dir: str | os.PathLike[str] | None,
        tensorboard: bool,
        wandb: bool,
    ) -> None:
        """Probe the environment (its spaces must be a ``Box`` of actions and flat ``Box``
        observations), derive the shared random streams from ``config.seed`` and start
        the curve, the counters and the episode records empty."""
        cfg = self.config
        self.env_source = env_source_of(env)
        self.env_id = env_id_of(self.env_source)
        probe = make_env(self.env_source)
        try:
            self.obs_dim, self.action_low, self.action_high = check_spaces(probe)
        finally:
            probe.close()
        self.action_dim = self.action_low.size
        #: Exploration noise of training (docs/algorithm.md §2.3; BOAC's warm-up actions too).
        self.rng = generator(cfg.seed, "exploration")
        #: Random resets (docs/algorithm.md §2.7).
        self.reset_rng = generator(cfg.seed, "p_reset")
        #: Sampled actions of ``predict`` without an ``rng``: never the training streams.
        self.evaluation_rng = generator(cfg.seed, "evaluation")
        start = cfg.curve_base if cfg.curve_base is not None else base_case(self.env_id)
        self._curve = LearningCurve(start, cfg.curve_weight)
        self.num_timesteps = 0
        self.num_updates = 0
        self.episodes: list[tuple[int, float, int]] = []  # (env step, return, length)
        self.envs: EnvBatch | None = None
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self._tensorboard = tensorboard
        self._wandb = wandb
        self.last_metrics: dict[str, float] = {}
        self._stop_requested = False
        #: Whether the stop request that ended the last :meth:`learn` is still set: the
        #: next ``learn`` forgets it.
        self._stop_consumed = False
        #: Option ``normalize_observations``: what the networks see of an observation.
        self.obs_normalizer = (
            ObservationNormalizer(self.obs_dim, cfg.observation_clip, cfg.observation_stats_updates)
            if cfg.normalize_observations
            else None
        )

    def _inputs(self, obs: np.ndarray) -> np.ndarray:
        """The networks' inputs for raw observations ``obs`` (n, obs_dim): normalised
        with the current statistics (option ``normalize_observations``), else ``obs``."""
        return obs if self.obs_normalizer is None else self.obs_normalizer(obs)

    # ------------------------------------------------------------------ results
    @property
    def curve(self) -> np.ndarray:
        """The learning curve so far: one value per env step (docs/algorithm.md §3.1)."""
        return self._curve.values()

    @property
    def curve_value(self) -> float:
        """The current ("sliding") value of the learning curve."""
        return self._curve.value

    @property
    def episode_returns(self) -> np.ndarray:
        """Returns of the completed episodes, in the order they ended."""
        return np.array([ret for _, ret, _ in self.episodes], dtype=np.float64)

    # ------------------------------------------------------------------ acting
    def _acting(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The action means (clipped as in training) and exploration stds for a batch of
        observations ``(n, obs_dim)``."""
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Action(s) for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``, with
        Stable-Baselines3's signature and shapes (so ``evaluate_policy`` works).

        Deterministic: the action mean (clipped to ``action_clip`` of the bounds, as in
        training). Otherwise a sample of the exploration distribution ``N(mu, S^2)``
        clipped to the bounds, drawn from ``rng`` or else from the model's evaluation
        stream, never from the training streams (evaluating between two ``learn`` calls
        leaves the later curve unchanged). The policy is not recurrent: ``state`` and
        ``episode_start`` are accepted for compatibility and ``state`` is returned as
        given. Returns ``(action, state)``: ``(action_dim,)`` for one observation,
        ``(n, action_dim)`` for a batch.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.obs_dim:
            raise ValueError(
                f"observation has shape {obs.shape}, expected ({self.obs_dim},) "
                f"or (n, {self.obs_dim})"
            )
        mean, exploration_std = self._acting(self._inputs(batch))
        if deterministic:
            action = mean
        else:
            noise = (rng or self.evaluation_rng).standard_normal(mean.shape)
            action = np.clip(mean + exploration_std * noise, self.action_low, self.action_high)
        return (action[0] if single else action), state

    # ------------------------------------------------------------------ learning
    def _record_step(self, envs: EnvBatch, result: StepResult, rewards: np.ndarray) -> None:
        """Step 9's bookkeeping (docs/algorithm.md §2.7): the rewards into the curve, the ended
        episodes recorded, ended and randomly chosen environments reset, the env steps
        counted."""
        self._curve.extend(rewards)
        for index, ret, length in envs.advance(result):
            self.episodes.append((self.num_timesteps + index + 1, ret, length))
        self.num_timesteps += self.config.n_envs

    def request_stop(self) -> None:
        """Ask ``learn`` to stop after the current update (safe from a signal handler: the
        training state stays consistent, and is checkpointed if enabled)."""
        self._stop_requested = True

    @property
    def stop_requested(self) -> bool:
        """Whether :meth:`request_stop` ended the last ``learn``."""
        return self._stop_requested

    def _update(self, envs: EnvBatch) -> dict[str, Any]:
        """One update of the algorithm (env steps of all ``n_envs`` environments included);
        returns its raw metrics (:func:`~ba2c.agent.metrics.summarize` condenses them)."""
        raise NotImplementedError

    def _default_updates(self) -> int:
        """Updates of :meth:`learn` when no step count is given."""
        raise NotImplementedError

    def _environment_options(self) -> tuple[float, int, bool]:
        """``(p_reset, pre_execution_factor, observe_after_preexecution)`` of the agent's
        environments (docs/algorithm.md §2.2, §2.7)."""
        raise NotImplementedError

    def _ensure_envs(self) -> EnvBatch:
        """The environments, made and started on first use (also after load)."""
        if self.envs is None:
            cfg = self.config
            p_reset, pre_execution_factor, observe_after = self._environment_options()
            self.envs = EnvBatch(
                self.env_source,
                cfg.n_envs,
                cfg.seed,
                p_reset,
                self.reset_rng,
                on_error=cfg.on_env_error,
            )
            # A fresh start (also after load): the seeds are keyed by the updates done so
            # far, so a continued run does not replay the episodes it began with.
            self.envs.start(pre_execution_factor, observe_after, restart=self.num_updates)
        return self.envs

    def learn(
        self,
        total_timesteps: int | None = None,
        callback: Callback | None = None,
        progress_bar: bool = False,
        checkpoint_path: str | os.PathLike[str] | None = None,
        checkpoint_every: int | None = None,
    ) -> Self:
        """Train for ``total_timesteps`` more env steps (rounded up to whole updates of all
        ``n_envs``; default: the agent's own, :meth:`_default_updates`). Continues from
        where the model is.

        After every update its metrics are summarised and logged (CSV / TensorBoard / W&B
        under ``log_dir``) and ``callback(model, info)`` is called (returning False stops).
        With ``checkpoint_path``, the complete training state (see :meth:`save` with
        ``include_envs``) is written there every ``checkpoint_every`` updates (default
        :attr:`CHECKPOINT_EVERY`), when a stop is requested (:meth:`request_stop`, e.g.
        from a signal handler: the current update is finished first) and at the end; a
        :class:`~ba2c.agent.loop.CheckpointTarget` is told of each, and may move the run.
        A stop requested before the call (e.g. by a signal while the environments were
        being made) ends it before the first update, with a checkpoint; the request that
        ended the previous call does not end the next one. NumPy's BLAS runs on one thread
        meanwhile (restored after). Returns self.
        """
        every = self.CHECKPOINT_EVERY if checkpoint_every is None else checkpoint_every
        steps_per_update = self.config.n_envs
        updates = updates_for(total_timesteps, steps_per_update, self._default_updates())
        if every < 1:
            raise UsageError(f"checkpoint_every={every!r}: must be >= 1")
        envs = self._ensure_envs()
        if self._stop_consumed:
            self._stop_requested = False
        self._stop_consumed = False
        logs = RunLogs(
            self.log_dir, self._tensorboard, self._wandb, self.config.to_dict(), self.num_timesteps
        )
        bar = None
        if progress_bar:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=updates * steps_per_update,
                unit="step",
                unit_scale=True,
                dynamic_ncols=True,
                desc=type(self).__name__,
            )
        started = time.perf_counter()
        # NumPy's BLAS would split every small matrix product of the networks over all cores
        # and spin-wait between them: much slower than one thread when the machine is busy
        # (the threads wait for cores that other work holds), and never faster (the products
        # are too small to share)
        load_numba_blas()
        blas = threadpool_limits(limits=1, user_api="blas")
        try:
            stop = self._stop_requested
            if stop:  # requested before the first update: nothing more to do but save
                if checkpoint_path is not None:
                    self._checkpoint(checkpoint_path, logs)
            else:
                for _ in range(updates):
                    row = summarize(self._update(envs))
                    self.last_metrics = row
                    logs.log(self.num_timesteps, row)
                    if bar is not None:
                        bar.update(steps_per_update)
                        bar.set_postfix(reward=f"{self.curve_value:.3f}", refresh=False)
                    stop = self._stop_requested
                    if callback is not None:
                        info = {
                            "update": self.num_updates,
                            "timesteps": self.num_timesteps,
                            "curve": self.curve_value,
                            "metrics": row,
                            "elapsed": time.perf_counter() - started,
                        }
                        stop = callback(self, info) is False or stop
                    if checkpoint_path is not None and (stop or self.num_updates % every == 0):
                        self._checkpoint(checkpoint_path, logs)
                    if stop:
                        break
                else:
                    if checkpoint_path is not None:
                        self._checkpoint(checkpoint_path, logs)
            self._stop_consumed = self._stop_requested
        finally:
            blas.restore_original_limits()
            logs.close()
            if bar is not None:
                bar.close()
        return self

    def _checkpoint(self, path: str | os.PathLike[str], logs: RunLogs) -> None:
        """Write a checkpoint (the logs flushed first) and, for a :class:`CheckpointTarget`,
        follow it: move the run where it asks (the logs closed around the move) and tell it."""
        logs.flush()
        self.save(path, include_envs=True)
        if isinstance(path, CheckpointTarget):
            if path.wants_move(self):
                logs.detach()
                self.log_dir = path.move()
                logs.move_to(self.log_dir)
            path.written(self)

    # ------------------------------------------------------------------ persistence
    def _state_members(self) -> dict[str, bytes]:
        """The agent's own state as members of its model file, by member name."""
        raise NotImplementedError

    def _saved_metadata(self) -> dict[str, Any]:
        """What the agent records of itself in ``metadata.json`` beyond what every agent
        does (none by default)."""
        return {}

    def _restore_state(self, saved: SavedModel) -> None:
        """Put the agent's own state of ``saved`` (:meth:`_state_members`,
        :meth:`_saved_metadata`) into this new agent; a missing or unfitting member raises
        ``KeyError`` / ``ValueError`` (or :class:`CorruptRunError` naming the problem)."""
        raise NotImplementedError

    @classmethod
    def _upgrade(
        cls, metadata: dict[str, Any], members: dict[str, bytes]
    ) -> tuple[dict[str, Any], dict[str, bytes]]:
        """The metadata and members of a file of an earlier version of the format, as
        today's version has them (the file's own by default: one version only)."""
        return metadata, members

    def save(self, path: str | os.PathLike[str], include_envs: bool = False) -> Path:
        """Write the model to one ``.zip`` file (:mod:`ba2c.agent.persistence`), atomically
        (an older file at ``path`` stays intact until the new one is complete): config,
        the agent's networks and buffers, the curve, episodes, counters and random streams.
        With ``include_envs`` (a checkpoint) also the environments' state where it can be
        saved (see :attr:`resume_guarantee`), so that :meth:`load` resumes exactly. Returns
        the path written (``.zip`` added if missing)."""
        metadata = {
            "format": self.MODEL_FORMAT,
            "version": self.MODEL_VERSION,
            "env_id": self.env_source if isinstance(self.env_source, str) else None,
            "env_spec": persistence.env_spec_json(self.env_source),
            "obs_dim": self.obs_dim,
            "action_low": self.action_low.tolist(),
            "action_high": self.action_high.tolist(),
            "num_timesteps": self.num_timesteps,
            "num_updates": self.num_updates,
            **(
                {"normalizers": {name: n.state() for name, n in self._normalizers().items()}}
                if self._normalizers()
                else {}
            ),
            **self._saved_metadata(),
            "curve_start": self._curve.start,
            "rng_states": {
                name: getattr(self, name).bit_generator.state for name in self.SAVED_STREAMS
            },
        }
        envs = self.envs.snapshot() if include_envs and self.envs is not None else None
        saved = SavedModel(
            persistence.with_zip_suffix(path),
            metadata,
            self.config.to_dict(),
            self._state_members(),
            self.curve,
            np.array(self.episodes, dtype=np.float64).reshape(-1, 3),
            envs,
        )
        return persistence.write_model(path, saved)

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], env: EnvSource | None = None, **kwargs: Any
    ) -> Self:
        """Read a model written by :meth:`save` (or by an earlier ba2c, where the agent
        reads earlier versions). ``path``: the file, with or without ``.zip``, or a run
        folder holding ``model.zip`` (:func:`~ba2c.agent.persistence.model_file`). ``env``
        is needed only when the model was trained on an environment factory (an id or spec
        is stored). ``kwargs`` go to the constructor (e.g. ``log_dir``). ``predict`` after
        load equals ``predict`` before save; ``learn`` continues training: with the
        environments as they were in a checkpoint that holds their state (bit for bit),
        else with freshly started ones."""
        saved = persistence.read_model(
            path, cls.MODEL_FORMAT, cls.READABLE_VERSIONS, cls.__name__, cls._upgrade
        )
        path = saved.path
        source = persistence.env_source(saved.metadata, env, path, cls.__name__)
        try:
            config = cls.config_class.from_dict(saved.config)
        except (KeyError, TypeError, ValueError) as error:
            raise CorruptRunError(
                f"{path}: config.json does not fit {cls.__name__}: {error}"
            ) from error
        model = cls(source, config=config, **kwargs)
        model._restore(saved)
        return model

    def _restore(self, saved: SavedModel) -> None:
        """Write the saved state into this agent, built from the saved config and
        environment; :class:`CorruptRunError` naming the file if it does not fit."""
        path, metadata = saved.path, saved.metadata
        try:
            if self.obs_dim != metadata["obs_dim"] or self.action_dim != len(
                metadata["action_low"]
            ):
                raise CorruptRunError(
                    f"{path}: the model expects {metadata['obs_dim']} observations and "
                    f"{len(metadata['action_low'])} actions; the environment has "
                    f"{self.obs_dim} and {self.action_dim}"
                )
            self._restore_state(saved)
            self._restore_normalizers(metadata, path)
            for name, state in metadata["rng_states"].items():
                getattr(self, name).bit_generator.state = state
            self.num_timesteps = int(metadata["num_timesteps"])
            self.num_updates = int(metadata["num_updates"])
            self._curve = LearningCurve.from_values(
                metadata["curve_start"], saved.curve, self.config.curve_weight
            )
            self.episodes = [(int(s), float(r), int(n)) for s, r, n in saved.episodes]
        except CorruptRunError:
            raise
        except (KeyError, TypeError, ValueError, EOFError, OSError) as error:
            raise CorruptRunError(
                f"{path}: not a readable {type(self).__name__} model file (truncated or "
                f"damaged?): {error!r}"
            ) from error
        # else learn() starts the environments afresh
        if saved.envs is not None:
            self.envs = self._restored_envs(saved.envs, path)

    def _normalizers(self) -> dict[str, Any]:
        """The agent's running input and reward statistics (options
        ``normalize_observations``, ``normalize_rewards``) by name; empty when it uses
        neither."""
        found = {
            "observations": self.obs_normalizer,
            "rewards": self.reward_scaler,
        }
        return {name: normalizer for name, normalizer in found.items() if normalizer is not None}

    def _restore_normalizers(self, metadata: dict[str, Any], path: Path) -> None:
        """Give the normalisers the statistics saved in ``metadata`` (a
        :class:`CorruptRunError` naming ``path`` if they are missing or do not fit)."""
        saved = metadata.get("normalizers", {})
        for name, normalizer in self._normalizers().items():
            try:
                normalizer.load_state(saved[name])
            except (KeyError, TypeError, ValueError) as error:
                raise CorruptRunError(
                    f"{path}: cannot restore the {name} normalisation statistics: {error!r}"
                ) from error

    def _restored_envs(self, state: bytes, path: Path) -> EnvBatch:
        """The environments of a checkpoint's ``envs.pkl``; anything unreadable is a
        :class:`CorruptRunError` naming ``path``."""
        p_reset = self._environment_options()[0]
        try:
            return EnvBatch.restore(
                state, self.env_source, self.config.seed, p_reset, self.reset_rng
            )
        except (
            EnvStateError,
            pickle.UnpicklingError,
            EOFError,
            KeyError,
            TypeError,
            ValueError,
        ) as error:
            raise CorruptRunError(
                f"{path}: cannot restore the environments' state: {error}"
            ) from error

    @property
    def resume_guarantee(self) -> ResumeGuarantee:
        """What a checkpoint of this model preserves (known before its environments
        exist): their complete state (classic control, MuJoCo: a resume is bit-identical)
        or none (Box2D: a resume restarts them, reproducibly)."""
        return resume_guarantee(self.env_source)

    @property
    def resumes_exactly(self) -> bool:
        """Whether a checkpoint of this model holds its environments' complete state, so
        that a resumed run is bit-identical to an uninterrupted one."""
        return self.resume_guarantee.exact

    def use_threads(self, threads: int | None) -> None:
        """Train on ``threads`` threads from now on (the option ``threads``; ``None``:
        as many as the machine has physical cores, :mod:`ba2c.approximators.parallel`).
        A run's result does not depend on it and it is not part of the run's key, so a
        resumed run may change it (``ba2c train --resume RUN --threads N``)."""
        self.config = self.config.replace(threads=threads)
        self._trainer.close()
        self._trainer = TrainingThreads(self.config.threads)

    def close(self) -> None:
        """Close the environments."""
        if self.envs is not None:
            self.envs.close()
            self.envs = None

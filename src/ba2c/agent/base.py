"""What every agent of the package (``BA2C``, ``BOAC``) shares around its algorithm.

The environment probe and space check, the random streams that are not the algorithm's own
(exploration noise, random resets, evaluation samples; :mod:`ba2c.agent.seeding`), the
learning curve (docs/algorithm.md §3), the episode records and counters, the logging sinks,
acting with Stable-Baselines3's ``predict`` signature, stop requests and the resume
guarantee. One place for them, so that both agents behave identically wherever their
algorithms do not differ: an agent supplies its config, its networks and
:meth:`Agent._acting`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ..approximators.parallel import TrainingThreads
from .curve import LearningCurve, base_case
from .env_state import ResumeGuarantee, resume_guarantee
from .envs import EnvBatch, EnvSource, StepResult, check_spaces, env_id_of, env_source_of, make_env
from .normalization import ObservationNormalizer
from .seeding import generator


class Agent:
    """Base of the package's agents (see the module docstring).

    A subclass sets ``self.config`` (a validated config with ``seed``, ``curve_base`` and
    ``curve_weight``), calls :meth:`_start` in its constructor and defines :meth:`_acting`.
    """

    config: Any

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
        #: Option ``normalize_observations``: what the networks see of an observation.
        self.obs_normalizer = (
            ObservationNormalizer(self.obs_dim, cfg.observation_clip, cfg.observation_stats_updates)
            if getattr(cfg, "normalize_observations", False)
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
        return getattr(self, "_stop_requested", False)

    # ------------------------------------------------------------------ persistence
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

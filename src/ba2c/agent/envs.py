"""The batch of Gymnasium environments BA2C steps together (spec §2, "Start" and step 9).

N independent environments from an id or a factory. Env ``i``'s first reset and its
pre-execution actions are seeded from the run's seed through :mod:`.seeding` (streams
``environments`` and ``pre_execution``, keyed by the restart and ``i``), so no two
environments, and no two runs, share a seed. Pre-execution gives every environment a
different episode phase: env ``i`` takes ``factor * (i + 1)`` uniform random actions,
resetting when an episode ends. After each step, an environment whose episode ended — or,
with probability ``p_reset`` (drawn from the ``p_reset`` stream), any environment — is reset.
"""

from __future__ import annotations

import pickle
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np

from .env_state import PICKLE, EnvStateError, apply, capture, resume_guarantee
from .seeding import env_seeds, pre_execution_seeds

EnvSource = str | Callable[[], gym.Env]
"""Where the environments come from: a Gymnasium id or a factory returning a new env."""

#: Version of the environment snapshot (``envs.pkl`` of a checkpoint).
SNAPSHOT_FORMAT = 2
#: Batch attributes a snapshot does not hold: the environments (saved by kind), what the
#: constructor gets again and what it derives from the environments' spaces.
_NOT_IN_SNAPSHOT = frozenset({"source", "envs", "seed", "p_reset", "rng", "obs_dim", "low",
                              "high", "action_dim"})


class EnvironmentFaultError(RuntimeError):
    """An environment returned a non-finite value or raised during ``step``/``reset``."""


@dataclass
class StepResult:
    """One step of all environments (arrays over the batch)."""

    next_obs: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    valid: np.ndarray
    """False where the environment faulted (``on_error='reset'``): the transition is
    dropped and the environment was reset (``next_obs`` is its new first observation)."""
    faults: list[str]


@dataclass(frozen=True)
class SpecFactory:
    """Makes new copies of an environment from its :class:`gymnasium.envs.registration.EnvSpec`
    (id, keyword arguments and the wrappers applied after ``gymnasium.make``); picklable,
    and stored in saved models as the spec's JSON."""

    spec: gym.envs.registration.EnvSpec

    def __call__(self) -> gym.Env:
        return gym.make(self.spec)


def env_source_of(env: EnvSource | gym.Env) -> EnvSource:
    """The source BA2C creates its environments from, given what the user passed.

    An id or a factory is used as it is. An environment *instance* is accepted when new
    copies can be made from its spec (``gymnasium.make`` recorded how it was built): BA2C
    needs ``n_envs`` fresh environments and never steps the instance itself. Its
    ``render_mode`` is left out of the copies (training renders nothing). An instance
    equal to ``gymnasium.make(id)`` becomes that id.
    """
    if not isinstance(env, gym.Env):
        return env
    spec = env.spec
    if spec is None:
        raise ValueError(
            f"BA2C cannot make copies of this {type(env).__name__} instance: it was not "
            "created by gymnasium.make, so it has no spec. Pass its id, or a factory "
            "such as BA2C(lambda: MyEnv(...))."
        )
    kwargs = {key: value for key, value in spec.kwargs.items() if key != "render_mode"}
    spec = replace(spec, kwargs=kwargs)
    try:
        if not spec.additional_wrappers and spec == gym.spec(spec.id):
            return spec.id
    except gym.error.Error:  # not registered under its id (anymore): use the spec itself
        pass
    factory = SpecFactory(spec)
    try:
        factory().close()
    except Exception as error:
        raise ValueError(
            f"BA2C cannot make copies of this {spec.id} instance from its spec: {error} "
            "Pass a factory that builds the wrapped environment instead, e.g. "
            "BA2C(lambda: MyWrapper(gymnasium.make(...)))."
        ) from error
    return factory


def env_id_of(source: EnvSource) -> str | None:
    """The registered id of ``source`` if it has one (used for the curve's base case)."""
    if isinstance(source, SpecFactory):
        return source.spec.id
    return source if isinstance(source, str) else None


def make_env(source: EnvSource, **kwargs) -> gym.Env:
    """Create one environment from an id or a factory, with a clear error if it fails.
    MuJoCo's per-model deprecation warning about Gymnasium's XML files is dropped (see
    :mod:`ba2c.agent.quiet`)."""
    import sys

    from .quiet import quiet_mujoco

    if isinstance(source, str):
        try:
            entry_point = gym.spec(source).entry_point
        except gym.error.Error:
            entry_point = None
        if isinstance(entry_point, str) and "mujoco" in entry_point:
            quiet_mujoco()
        try:
            return gym.make(source, **kwargs)
        except gym.error.Error as error:
            raise ValueError(
                f"cannot create environment {source!r}: {error}. Is its extra "
                "installed (e.g. pip install 'ba2c[mujoco]' or 'ba2c[box2d]')?"
            ) from error
    if callable(source):
        if "mujoco" in sys.modules:
            quiet_mujoco()
        env = source()
        if not isinstance(env, gym.Env):
            raise TypeError(
                f"the environment factory returned {type(env).__name__}, expected a gymnasium.Env"
            )
        return env
    raise TypeError(
        f"env must be a Gymnasium id or a factory returning an env, got {type(source).__name__}"
    )


def check_spaces(env: gym.Env) -> tuple[int, np.ndarray, np.ndarray]:
    """Require a continuous ``Box`` action space and a flat ``Box`` observation space.

    Returns ``(obs_dim, action_low, action_high)``.
    """
    action_space, obs_space = env.action_space, env.observation_space
    if not isinstance(action_space, gym.spaces.Box):
        raise ValueError(
            f"BA2C needs a continuous action space (gymnasium.spaces.Box); this environment "
            f"has {action_space}. For discrete actions use another algorithm, or wrap the "
            "environment so it takes continuous actions."
        )
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise ValueError(
            f"BA2C needs finite action bounds; got {action_space}. Wrap the "
            "environment (e.g. gymnasium.wrappers.RescaleAction) to give it bounds."
        )
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(
            f"BA2C needs flat vector observations (a 1-D gymnasium.spaces.Box); this "
            f"environment has {obs_space}. Wrap it, e.g. with "
            "gymnasium.wrappers.FlattenObservation."
        )
    low = np.asarray(action_space.low, dtype=np.float64).ravel()
    high = np.asarray(action_space.high, dtype=np.float64).ravel()
    return int(obs_space.shape[0]), low, high


class EnvBatch:
    """N environments stepped in lockstep with per-environment resets."""

    def __init__(
        self,
        source: EnvSource,
        n_envs: int,
        seed: int,
        p_reset: float,
        rng: np.random.Generator,
        on_error: str = "raise",
    ) -> None:
        """``seed`` is the run's seed (the environments' seeds derive from it); ``rng`` is
        the generator of the random resets (the agent owns and saves it)."""
        self.source = source
        self.envs = [make_env(source) for _ in range(n_envs)]
        self.obs_dim, self.low, self.high = check_spaces(self.envs[0])
        self.action_dim = self.low.size
        self.seed = seed
        self.p_reset = p_reset
        self.rng = rng
        self.on_error = on_error
        self.fault_count = 0
        self.step_count = 0
        self.obs = np.zeros((n_envs, self.obs_dim))
        self.episode_return = np.zeros(n_envs)
        self.episode_length = np.zeros(n_envs, dtype=np.int64)

    @property
    def n_envs(self) -> int:
        return len(self.envs)

    def _observation(self, index: int, obs, where: str) -> np.ndarray:
        value = np.asarray(obs, dtype=np.float64).ravel()
        if value.size != self.obs_dim:
            raise EnvironmentFaultError(
                f"env {index} returned an observation of size {value.size} "
                f"in {where}, expected {self.obs_dim}"
            )
        if not np.all(np.isfinite(value)):
            raise EnvironmentFaultError(
                f"env {index} returned a non-finite observation in {where} at step "
                f"{self.step_count}: {value.tolist()}"
            )
        return value

    def _reset_one(self, index: int, seed: int | None = None) -> None:
        try:
            obs, _ = self.envs[index].reset(seed=seed)
        except Exception as error:
            raise EnvironmentFaultError(
                f"env {index} raised in reset at step {self.step_count}: {error!r}"
            ) from error
        self.obs[index] = self._observation(index, obs, "reset")
        self.episode_return[index] = 0.0
        self.episode_length[index] = 0

    def start(
        self,
        pre_execution_factor: int,
        observe_after_preexecution: bool = True,
        restart: int = 0,
    ) -> None:
        """Reset every env with its derived seed, then pre-execute (spec §2).

        ``restart`` keys the seeds: 0 for a new run; the number of updates done when the
        environments are started again (after :meth:`BA2C.load` without their state), so
        a continued run does not replay the episodes it began with.

        With ``observe_after_preexecution=False`` (R-1, the reference's bug) the batch
        keeps the observations read before pre-execution although the environments moved
        on.
        """
        reset_seeds = env_seeds(self.seed, self.n_envs, restart)
        action_seeds = pre_execution_seeds(self.seed, self.n_envs, restart)
        for i, env in enumerate(self.envs):
            env.action_space.seed(action_seeds[i])
            self._reset_one(i, seed=reset_seeds[i])
        stale = self.obs.copy()
        for i, env in enumerate(self.envs):
            for _ in range(pre_execution_factor * (i + 1)):
                try:
                    obs, reward, terminated, truncated, _ = self._checked_step(
                        i, env.action_space.sample(), "pre-execution"
                    )
                except EnvironmentFaultError:
                    if self.on_error != "reset":
                        raise
                    self.fault_count += 1
                    self._reset_one(i)
                    continue
                # Episodes begun in pre-execution count from their true start.
                self.episode_return[i] += reward
                self.episode_length[i] += 1
                if terminated or truncated:
                    self._reset_one(i)
                else:
                    self.obs[i] = obs
        if not observe_after_preexecution:
            self.obs = stale

    def _checked_step(self, index: int, action, where: str):
        """``env.step`` with its faults (exceptions, non-finite values) as
        :class:`EnvironmentFaultError` naming the env index, the step and the value."""
        try:
            obs, reward, terminated, truncated, info = self.envs[index].step(action)
        except Exception as error:
            raise EnvironmentFaultError(
                f"env {index} raised in {where} at step {self.step_count}: {error!r}"
            ) from error
        obs = self._observation(index, obs, where)
        reward = float(reward)
        if not np.isfinite(reward):
            raise EnvironmentFaultError(
                f"env {index} returned a non-finite reward {reward} in {where} at step "
                f"{self.step_count}"
            )
        return obs, reward, bool(terminated), bool(truncated), info

    def step(self, actions: np.ndarray) -> StepResult:
        """Step every env with its action; rewards/flags as arrays. Ended episodes are not
        reset here (see :meth:`advance`). A faulting environment raises
        :class:`EnvironmentFaultError`, or with ``on_error='reset'`` is reset at once and
        its transition marked invalid."""
        n = self.n_envs
        next_obs = np.empty((n, self.obs_dim))
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        valid = np.ones(n, dtype=bool)
        faults: list[str] = []
        for i, env in enumerate(self.envs):
            try:
                obs, reward, terminated[i], truncated[i], _ = env.step(actions[i])
                next_obs[i] = np.asarray(obs, dtype=np.float64).reshape(self.obs_dim)
                rewards[i] = reward
            except Exception as error:  # the env raised, or returned something unusable
                fault = EnvironmentFaultError(
                    f"env {i} raised in step at step {self.step_count}: {error!r}")
                if self.on_error != "reset":
                    raise fault from error
                self._drop(i, str(fault), valid, faults, next_obs)
        # Non-finite values are found for the whole batch at once (cheap when there are none).
        for i in np.flatnonzero(~(np.isfinite(next_obs).all(axis=1) & np.isfinite(rewards))):
            if not valid[i]:
                continue
            if not np.isfinite(rewards[i]):
                message = (f"env {i} returned a non-finite reward {rewards[i]} in step at step "
                           f"{self.step_count}")
            else:
                message = (f"env {i} returned a non-finite observation in step at step "
                           f"{self.step_count}: {next_obs[i].tolist()}")
            if self.on_error != "reset":
                raise EnvironmentFaultError(message)
            self._drop(int(i), message, valid, faults, next_obs)
            rewards[i] = 0.0
        self.step_count += 1
        self.episode_return[valid] += rewards[valid]
        self.episode_length[valid] += 1
        return StepResult(next_obs, rewards, terminated, truncated, valid, faults)

    def _drop(self, index: int, message: str, valid: np.ndarray, faults: list[str],
              next_obs: np.ndarray) -> None:
        """``on_error='reset'``: count the fault, reset the env, mark its transition."""
        faults.append(message)
        valid[index] = False
        self.fault_count += 1
        self._reset_one(index)
        next_obs[index] = self.obs[index]

    def advance(self, result: StepResult) -> list[tuple[int, float, int]]:
        """Move to the next observations and reset ended or randomly chosen envs (spec §2
        step 9). Returns ``(env index, return, length)`` of each completed episode."""
        self.obs = result.next_obs
        ended = (result.terminated | result.truncated) & result.valid
        random_reset = (self.rng.random(self.n_envs) < self.p_reset) & result.valid
        finished = [
            (int(i), float(self.episode_return[i]), int(self.episode_length[i]))
            for i in np.flatnonzero(ended)
        ]
        for i in np.flatnonzero(ended | random_reset):
            self._reset_one(int(i))
        return finished

    def snapshot(self) -> bytes | None:
        """The environments' complete state for an exact resume (see
        :mod:`ba2c.agent.env_state`: pickled for classic control, MuJoCo's integration
        state for MuJoCo), or None when it cannot be saved (Box2D; anything failing the
        checks there): a resume then restarts the environments."""
        guarantee = resume_guarantee(self.source)
        if not guarantee.exact:
            return None
        try:
            envs = capture(self.envs, guarantee.kind)
            return pickle.dumps({
                "format": SNAPSHOT_FORMAT, "kind": guarantee.kind, "envs": envs,
                "batch": {key: value for key, value in vars(self).items()
                          if key not in _NOT_IN_SNAPSHOT},
            })
        except Exception as error:  # never store a partial state: restart on resume
            warnings.warn(f"the environments' state could not be saved ({error}); a resume "
                          "from this checkpoint restarts them", RuntimeWarning, stacklevel=2)
            return None

    @classmethod
    def restore(
        cls, data: bytes, source: EnvSource, seed: int, p_reset: float, rng: np.random.Generator
    ) -> EnvBatch | None:
        """Inverse of :meth:`snapshot` (``rng`` is the agent's generator, saved apart):
        fresh environments from ``source`` with the saved state written in. None (the run
        then restarts its environments) for a snapshot of an older ba2c that holds no
        genuine state (MuJoCo and Box2D environments pickled by their constructor), or of
        a kind that no longer fits ``source``."""
        # Only checkpoints this program wrote are loaded (pickle runs code: trust needed).
        state = pickle.loads(data)
        guarantee = resume_guarantee(source)
        if "format" not in state:  # written before the format had a version
            if guarantee.kind != PICKLE:
                return None
            state = {"format": SNAPSHOT_FORMAT, "kind": PICKLE,
                     "envs": pickle.dumps(state.pop("envs")), "batch": state}
        if state["format"] != SNAPSHOT_FORMAT:
            raise EnvStateError(f"environment state format {state['format']!r}; this ba2c "
                                f"reads format {SNAPSHOT_FORMAT}")
        if state["kind"] != guarantee.kind:  # e.g. another Gymnasium: restart, say so
            warnings.warn(f"the checkpoint holds environment state of kind {state['kind']}, "
                          f"but {source!r} is now of kind {guarantee.kind}: the resumed run "
                          "restarts its environments", RuntimeWarning, stacklevel=2)
            return None
        saved = state["batch"]
        n_envs = len(saved["obs"])
        batch = cls(source, n_envs, seed, p_reset, rng, on_error=saved.get("on_error", "raise"))
        try:
            batch.envs = apply(batch.envs, state["envs"], state["kind"])
        except BaseException:
            batch.close()
            raise
        vars(batch).update(saved)
        return batch

    def close(self) -> None:
        for env in self.envs:
            env.close()

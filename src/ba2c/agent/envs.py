"""The batch of Gymnasium environments BA2C steps together (docs/algorithm.md §2.2, §2.7).

N independent environments from an id or a factory. Env ``i``'s first reset and its
pre-execution actions are seeded from the run's seed through :mod:`.seeding` (streams
``environments`` and ``pre_execution``, keyed by the restart and ``i``), so no two
environments, and no two runs, share a seed. Pre-execution gives every environment a
different episode phase: env ``i`` takes ``factor * (i + 1)`` uniform random actions,
resetting when an episode ends. After each step, an environment whose episode ended — or,
with probability ``p_reset`` (drawn from the ``p_reset`` stream), any environment — is reset.

Everything the batch changes as it runs is one :class:`BatchState` (observations, episode
returns and lengths, step and fault counters): the constructor makes a fresh one, a
snapshot saves it and :meth:`EnvBatch.restore` puts it back. What the environments return
passes one validator (sizes in :meth:`EnvBatch._observation`, non-finite observations and
rewards in :meth:`EnvBatch._faults`), in reset, in pre-execution and in the batch step
alike, and one fault policy (:meth:`EnvBatch._fault`).

Why not Gymnasium's ``SyncVectorEnv`` (with ``autoreset_mode=DISABLED`` and
``reset(options={"reset_mask": ...})``)? It steps the environments in the same Python
loop, so it is no faster: it adds a copy of all observations into its buffer on every
step and every masked reset, cast to the observation space's dtype (which would also
change the values of an environment that returns float64 observations in a float32
space). And it does not fit what the batch must do: pre-execution gives each environment
a different number of steps, the fault policy ``'reset'`` must drop one environment's
transition and keep the others' (a vector step that raises loses the whole step and does
not name the culprit), and checkpoints save the individual environments' state. The
batch would reach past the vector env into its ``envs[i]`` for all of these, so it keeps
its own list.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from .env_source import EnvSource, check_spaces, make_env
from .env_state import PICKLE, EnvStateError, apply, capture, resume_guarantee
from .seeding import env_seeds, pre_execution_seeds

#: Version of the environment snapshot (``envs.pkl`` of a checkpoint).
SNAPSHOT_FORMAT = 2


def presampled_actions(space: gym.Space, count: int) -> np.ndarray | None:
    """``count`` consecutive ``space.sample()`` results drawn in one call, bit for bit
    the same values and leaving ``space``'s random stream where the ``count`` calls
    would; ``None`` for a space this does not cover (the caller then calls ``sample``).

    Covered: a plain :class:`gymnasium.spaces.Box` of a floating type and at least one
    dimension, bounded on every side: every continuous-control action space. Its
    ``sample`` draws one ``uniform(low, high)`` double per coordinate, in C order, and
    casts the vector to the space's type; one ``uniform`` call over ``(count, *shape)``
    draws the same doubles in the same order (``tests/agent/test_envs.py`` checks it
    against ``sample``). Why: pre-execution takes up to ``factor * n_envs`` random actions per
    environment, and Gymnasium's ``sample`` costs more per call than the step itself.
    The actions are drawn before the steps they feed, so an environment must not draw
    from its action space's stream inside ``step`` (none of Gymnasium's do)."""
    if type(space) is not gym.spaces.Box or space.dtype.kind != "f" or space.shape == ():
        return None  # (a scalar Box samples 0-d arrays, which a row of draws is not)
    if not (np.all(space.bounded_below) and np.all(space.bounded_above)):
        return None
    draws = space.np_random.uniform(
        low=space.low.ravel(), high=space.high.ravel(), size=(count, space.low.size)
    )
    return draws.reshape((count, *space.shape)).astype(space.dtype)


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

    @property
    def dropped(self) -> int:
        """Transitions dropped for faults."""
        return int(self.valid.size - self.valid.sum())

    def kept(self, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        """The rows of ``arrays`` (over the batch) of the valid transitions (the arrays
        themselves when none was dropped)."""
        if not self.dropped:
            return arrays
        return tuple(array[self.valid] for array in arrays)


@dataclass
class BatchState:
    """What the batch changes as it runs: saved in a checkpoint, restored on resume."""

    obs: np.ndarray
    """Current observation of each environment (n, obs_dim)."""
    episode_return: np.ndarray
    """Return of each environment's running episode so far (n,)."""
    episode_length: np.ndarray
    """Steps of each environment's running episode (n,), pre-execution included."""
    step_count: int = 0
    """Batch steps done (named in fault messages)."""
    fault_count: int = 0
    """Faults met with ``on_error='reset'``, over the batch's life."""

    @classmethod
    def fresh(cls, n_envs: int, obs_dim: int) -> BatchState:
        return cls(np.zeros((n_envs, obs_dim)), np.zeros(n_envs), np.zeros(n_envs, dtype=np.int64))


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
        self.state = BatchState.fresh(n_envs, self.obs_dim)

    @property
    def n_envs(self) -> int:
        return len(self.envs)

    @property
    def obs(self) -> np.ndarray:
        """Current observation of each environment (n, obs_dim)."""
        return self.state.obs

    @property
    def episode_return(self) -> np.ndarray:
        return self.state.episode_return

    @property
    def episode_length(self) -> np.ndarray:
        return self.state.episode_length

    @property
    def step_count(self) -> int:
        return self.state.step_count

    @property
    def fault_count(self) -> int:
        return self.state.fault_count

    # ------------------------------------------------------------------ validation
    def _observation(self, index: int, obs, where: str) -> np.ndarray:
        """``obs`` as a flat float64 vector; a fault if it has the wrong size."""
        value = np.asarray(obs, dtype=np.float64).ravel()
        if value.size != self.obs_dim:
            raise EnvironmentFaultError(
                f"env {index} returned an observation of size {value.size} "
                f"in {where}, expected {self.obs_dim}"
            )
        return value

    def _faults(
        self, indices, obs: np.ndarray, rewards: np.ndarray, where: str
    ) -> list[tuple[int, str]]:
        """The one check of what environments return: ``(index, message)`` for each env
        ``indices[j]`` whose observation ``obs[j]`` or reward ``rewards[j]`` is not finite,
        in env order (found for the whole batch at once: cheap when there are none)."""
        faults = []
        for row in np.flatnonzero(~(np.isfinite(obs).all(axis=1) & np.isfinite(rewards))):
            index = int(indices[row])
            if not np.all(np.isfinite(obs[row])):
                message = (
                    f"env {index} returned a non-finite observation in {where} at "
                    f"step {self.state.step_count}: {obs[row].tolist()}"
                )
            else:
                message = (
                    f"env {index} returned a non-finite reward {rewards[row]} in "
                    f"{where} at step {self.state.step_count}"
                )
            faults.append((index, message))
        return faults

    def _raised(self, index: int, where: str, error: Exception) -> EnvironmentFaultError:
        return EnvironmentFaultError(
            f"env {index} raised in {where} at step {self.state.step_count}: {error!r}"
        )

    def _call(self, index: int, where: str, call: Callable[[], tuple]) -> tuple:
        """``call()`` (a reset or step of env ``index``) with its exception as a fault;
        the observation (first element) checked for its size."""
        try:
            output = call()
        except Exception as error:
            raise self._raised(index, where, error) from error
        return (self._observation(index, output[0], where), *output[1:])

    def _checked(self, index: int, where: str, call: Callable[[], tuple]) -> tuple:
        """:meth:`_call` of one environment, with its observation and reward (second
        element, 0 for a reset) validated: a non-finite value raises
        :class:`EnvironmentFaultError` naming the env index, the step and the value."""
        output = self._call(index, where, call)
        if len(output) == 2:  # reset: (obs, info)
            reward, checked = 0.0, output
        else:  # step: (obs, reward, terminated, truncated, info)
            obs, reward, terminated, truncated, info = output
            reward = float(reward)
            checked = (obs, reward, bool(terminated), bool(truncated), info)
        # A cheap probe first (one sum, finite if every value is; it can overflow only
        # for huge finite values, which the exact check then clears; Python's float sum
        # overflows without a warning): this runs once per pre-execution step, where the
        # exact check's array work cost more than the step.
        if not math.isfinite(reward + sum(output[0].tolist())):
            for _, message in self._faults([index], output[0][None], np.array([reward]), where):
                raise EnvironmentFaultError(message)
        return checked

    # ------------------------------------------------------------------ running
    def _reset_one(self, index: int, seed: int | None = None) -> None:
        obs, _ = self._checked(index, "reset", lambda: self.envs[index].reset(seed=seed))
        self.state.obs[index] = obs
        self.state.episode_return[index] = 0.0
        self.state.episode_length[index] = 0

    def start(
        self,
        pre_execution_factor: int,
        observe_after_preexecution: bool = True,
        restart: int = 0,
    ) -> None:
        """Reset every env with its derived seed, then pre-execute (docs/algorithm.md §2.2).

        ``restart`` keys the seeds: 0 for a new run; the number of updates done when the
        environments are started again (after :meth:`BA2C.load` without their state), so
        a continued run does not replay the episodes it began with.

        With ``observe_after_preexecution=False`` (R-1, the reference's bug) the batch
        keeps the observations read before pre-execution although the environments moved
        on.
        """
        state = self.state
        reset_seeds = env_seeds(self.seed, self.n_envs, restart)
        action_seeds = pre_execution_seeds(self.seed, self.n_envs, restart)
        for i, env in enumerate(self.envs):
            env.action_space.seed(action_seeds[i])
            self._reset_one(i, seed=reset_seeds[i])
        stale = state.obs.copy()
        for i, env in enumerate(self.envs):
            count = pre_execution_factor * (i + 1)
            actions = presampled_actions(env.action_space, count)
            for step in range(count):
                action = env.action_space.sample() if actions is None else actions[step]
                try:
                    obs, reward, terminated, truncated, _ = self._checked(
                        i, "pre-execution", lambda env=env, action=action: env.step(action)
                    )
                except EnvironmentFaultError:
                    if self.on_error != "reset":
                        raise
                    state.fault_count += 1
                    self._reset_one(i)
                    continue
                # Episodes begun in pre-execution count from their true start.
                state.episode_return[i] += reward
                state.episode_length[i] += 1
                if terminated or truncated:
                    self._reset_one(i)
                else:
                    state.obs[i] = obs
        if not observe_after_preexecution:
            state.obs = stale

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
                obs, rewards[i], terminated[i], truncated[i], _ = self._call(
                    i, "step", lambda env=env, action=actions[i]: env.step(action)
                )
                next_obs[i] = obs
            except EnvironmentFaultError as fault:
                self._fault(i, fault, valid, faults, next_obs)
            except Exception as error:  # it returned something unusable
                self._fault(i, self._raised(i, "step", error), valid, faults, next_obs)
        for i, message in self._faults(range(n), next_obs, rewards, "step"):
            if valid[i]:
                self._fault(i, EnvironmentFaultError(message), valid, faults, next_obs)
                rewards[i] = 0.0
        state = self.state
        state.step_count += 1
        state.episode_return[valid] += rewards[valid]
        state.episode_length[valid] += 1
        return StepResult(next_obs, rewards, terminated, truncated, valid, faults)

    def _fault(
        self,
        index: int,
        fault: EnvironmentFaultError,
        valid: np.ndarray,
        faults: list[str],
        next_obs: np.ndarray,
    ) -> None:
        """The fault policy: raise ``fault``, or with ``on_error='reset'`` count it, reset
        the env and mark its transition invalid."""
        if self.on_error != "reset":
            raise fault
        faults.append(str(fault))
        valid[index] = False
        self.state.fault_count += 1
        self._reset_one(index)
        next_obs[index] = self.state.obs[index]

    def advance(self, result: StepResult) -> list[tuple[int, float, int]]:
        """Move to the next observations and reset ended or randomly chosen envs
        (docs/algorithm.md §2.7). Returns ``(env index, return, length)`` of each completed
        episode."""
        state = self.state
        state.obs = result.next_obs
        ended = (result.terminated | result.truncated) & result.valid
        random_reset = (self.rng.random(self.n_envs) < self.p_reset) & result.valid
        finished = [
            (int(i), float(state.episode_return[i]), int(state.episode_length[i]))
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
            return pickle.dumps(
                {
                    "format": SNAPSHOT_FORMAT,
                    "kind": guarantee.kind,
                    "envs": envs,
                    "batch": {"on_error": self.on_error, **vars(self.state)},
                }
            )
        except Exception as error:  # never store a partial state: restart on resume
            warnings.warn(
                f"the environments' state could not be saved ({error}); a resume "
                "from this checkpoint restarts them",
                RuntimeWarning,
                stacklevel=2,
            )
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
            state = {
                "format": SNAPSHOT_FORMAT,
                "kind": PICKLE,
                "envs": pickle.dumps(state.pop("envs")),
                "batch": state,
            }
        if state["format"] != SNAPSHOT_FORMAT:
            raise EnvStateError(
                f"environment state format {state['format']!r}; this ba2c "
                f"reads format {SNAPSHOT_FORMAT}"
            )
        if state["kind"] != guarantee.kind:  # e.g. another Gymnasium: restart, say so
            warnings.warn(
                f"the checkpoint holds environment state of kind {state['kind']}, "
                f"but {source!r} is now of kind {guarantee.kind}: the resumed run "
                "restarts its environments",
                RuntimeWarning,
                stacklevel=2,
            )
            return None
        saved = state["batch"]
        n_envs = len(saved["obs"])
        batch = cls(source, n_envs, seed, p_reset, rng, on_error=saved.get("on_error", "raise"))
        try:
            batch.envs = apply(batch.envs, state["envs"], state["kind"])
        except BaseException:
            batch.close()
            raise
        batch.state = BatchState(
            **{field.name: saved[field.name] for field in dataclasses.fields(BatchState)}
        )
        return batch

    def close(self) -> None:
        for env in self.envs:
            env.close()

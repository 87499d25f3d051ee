"""Saving and restoring the state of Gymnasium environments, for checkpoints that resume
a run exactly.

Whether an environment's state can be saved depends on its simulator, so every
environment source is classified (:func:`resume_guarantee`) into one of three kinds:

- ``pickle`` (classic control: Pendulum, MountainCarContinuous, and any environment that
  pickles genuinely): the environment, wrappers included, is pickled as it is.
- ``mujoco`` (every Gymnasium ``MujocoEnv``): these pickle by rebuilding themselves from
  their constructor arguments (``EzPickle``), which would store a fresh, un-reset
  simulator. Their real state is saved instead: MuJoCo's full integration state
  (``mj_getState`` with ``mjSTATE_INTEGRATION``: time, qpos, qvel, act, warm start, ...),
  the quantities the last ``mj_step`` derived from it (body positions and the like,
  which some environments read before they step again), the environment's own
  attributes (its ``np_random``, spaces, e.g. Reacher's goal) and the state of every
  wrapper of the chain. A wrapper whose state is not known here makes the environment
  unsaveable rather than saved incompletely. Restoring builds fresh environments from
  the source and writes that state into them.
- ``none`` (Box2D, whose world cannot be saved, and anything else that fails the checks):
  a checkpoint holds no environment state; a resumed run restarts its environments
  (re-seeded from the run's seed and the update count), which is reproducible but not
  identical to an uninterrupted run.

A kind is only granted after a test: a probe environment is stepped, saved, restored
into a second one, and both must then give bit-identical steps.
"""

from __future__ import annotations

import contextlib
import io
import pickle
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.ezpickle import EzPickle
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from .env_source import make_env

PICKLE, MUJOCO, NONE = "pickle", "mujoco", "none"

#: Wrappers of the default ``gym.make`` stack. Their whole state is in plain attributes
#: (TimeLimit: ``_elapsed_steps``; OrderEnforcing: ``_has_reset``; PassiveEnvChecker:
#: ``checked_reset``, ``checked_step``, ``checked_render``, ``close_called``), saved
#: together with their plain configuration. Any other wrapper is refused.
KNOWN_WRAPPERS: tuple[type, ...] = (TimeLimit, OrderEnforcing, PassiveEnvChecker)

#: Attributes of a MujocoEnv that are not saved as attributes: the simulator (saved
#: through MuJoCo's own state functions), the renderer (no simulation state) and what
#: the constructor rebuilds identically (spec, constructor arguments).
_MUJOCO_SKIPPED = frozenset(
    {"model", "data", "mujoco_renderer", "spec", "_ezpickle_args", "_ezpickle_kwargs"}
)


class EnvStateError(RuntimeError):
    """An environment's state cannot be saved or restored (the message says why)."""


@dataclass(frozen=True)
class ResumeGuarantee:
    """What a checkpoint of an environment preserves.

    ``kind`` is ``pickle``/``mujoco`` (the state is saved: a resume is bit-identical to
    an uninterrupted run) or ``none`` (a resume restarts the environments: reproducible,
    not identical); ``family`` names the simulator; ``reason`` says why a ``none``
    environment cannot be saved.
    """

    kind: str
    family: str
    reason: str = ""

    @property
    def exact(self) -> bool:
        """Whether a resumed run is bit-identical to an uninterrupted one."""
        return self.kind != NONE

    def describe(self, name: str = "this environment") -> str:
        """One sentence on what a resume of ``name`` gives."""
        if self.exact:
            return (
                f"the state of {name} ({self.family}) is saved in every checkpoint; a "
                "resumed run is bit-identical to an uninterrupted one."
            )
        return (
            f"the state of {name} ({self.family}) cannot be saved: {self.reason}. A "
            "resumed run restarts its environments, re-seeded from the seed and the "
            "update count: reproducible (the same checkpoint always resumes to the "
            "same run), but not identical to an uninterrupted run."
        )


def _chain(env: gym.Env) -> list[gym.Env]:
    """The wrapper chain from the outermost wrapper to the unwrapped environment."""
    chain = [env]
    while isinstance(chain[-1], gym.Wrapper):
        chain.append(chain[-1].env)
    return chain


def _name(obj: Any) -> str:
    kind = type(obj)
    return f"{kind.__module__}.{kind.__qualname__}"


def _is_mujoco(env: gym.Env) -> bool:
    try:
        from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
    except ImportError:  # mujoco not installed: no environment can be one
        return False
    return isinstance(env, MujocoEnv)


def env_family(env: gym.Env) -> str:
    """The simulator family of ``env``: MuJoCo, Box2D, classic control or other."""
    base = _chain(env)[-1]
    module = type(base).__module__
    if _is_mujoco(base):
        return "MuJoCo"
    if module.startswith("gymnasium.envs.box2d"):
        return "Box2D"
    if module.startswith("gymnasium.envs.classic_control"):
        return "classic control"
    return "other"


# ---------------------------------------------------------------------------- pickle kind
class _RebuiltOnLoadError(Exception):
    def __init__(self, obj: Any) -> None:
        super().__init__(type(obj).__name__)
        self.obj = obj


class _GenuinePickler(pickle.Pickler):
    """A pickler that refuses objects which pickle as their constructor arguments
    (``EzPickle``): unpickling them would build a fresh object, not restore it."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, EzPickle):
            raise _RebuiltOnLoadError(obj)
        return NotImplemented


def genuine_dumps(obj: Any) -> bytes:
    """``pickle.dumps(obj)``, refusing anything that would be rebuilt on load rather than
    restored (raises :class:`EnvStateError` naming it)."""
    buffer = io.BytesIO()
    try:
        _GenuinePickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    except _RebuiltOnLoadError as error:
        raise EnvStateError(
            f"{error} pickles by rebuilding itself from its constructor arguments "
            "(EzPickle), which loses its state"
        ) from None
    except Exception as error:
        raise EnvStateError(f"it cannot be pickled: {error!r}") from error
    return buffer.getvalue()


# ---------------------------------------------------------------------------- mujoco kind
def _is_plain(value: Any) -> bool:
    """Data whose pickle is its complete state (numbers, strings, arrays that own their
    memory, RNGs, Gymnasium spaces, and containers of these)."""
    if value is None or isinstance(
        value,
        bool
        | int
        | float
        | complex
        | str
        | bytes
        | np.generic
        | np.random.Generator
        | gym.spaces.Space
        | EnvSpec,
    ):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype != object and value.base is None
    if isinstance(value, list | tuple):
        return all(_is_plain(item) for item in value)
    if isinstance(value, dict):
        return all(_is_plain(key) and _is_plain(item) for key, item in value.items())
    return False


def _wrapper_state(wrapper: gym.Wrapper) -> dict[str, Any]:
    if type(wrapper) not in KNOWN_WRAPPERS:
        raise EnvStateError(f"the state of its wrapper {_name(wrapper)} is not known")
    state = {key: value for key, value in vars(wrapper).items() if key != "env"}
    for key, value in state.items():
        if not _is_plain(value):
            raise EnvStateError(
                f"its wrapper {type(wrapper).__name__} holds {key} of type "
                f"{type(value).__name__}, whose state is not known"
            )
    return state


def _derived_arrays(model: Any, data: Any) -> dict[str, np.ndarray]:
    """The arrays of ``data`` whose size depends only on the model (positions, frames,
    inertias, forces, ...: what ``mj_step`` derived from the state). Arrays sized by the
    current contacts and constraints are left out: the next ``mj_step`` recomputes them
    before it reads them, and no environment reads them before stepping."""
    import mujoco

    fresh = mujoco.MjData(model)
    arrays = {}
    for name in dir(data):
        if name.startswith("_"):
            continue
        try:
            value, reference = getattr(data, name), getattr(fresh, name)
        except Exception:  # a property that is not data
            continue
        if (
            isinstance(value, np.ndarray)
            and isinstance(reference, np.ndarray)
            and value.size
            and value.shape == reference.shape
        ):
            arrays[name] = np.array(value)
    return arrays


def _capture_mujoco(env: gym.Env) -> dict[str, Any]:
    import mujoco

    *wrappers, base = _chain(env)
    if not _is_mujoco(base):
        raise EnvStateError(f"{_name(base)} is not a MuJoCo environment")
    attributes = {}
    for key, value in vars(base).items():
        if key in _MUJOCO_SKIPPED:
            continue
        if not _is_plain(value):
            raise EnvStateError(
                f"{type(base).__name__}.{key} is of type "
                f"{type(value).__name__}, whose state is not known"
            )
        attributes[key] = value
    model, data = base.model, base.data
    integration = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, integration, mujoco.mjtState.mjSTATE_INTEGRATION)
    return {
        "chain": [_name(link) for link in (*wrappers, base)],
        "wrappers": [_wrapper_state(wrapper) for wrapper in wrappers],
        "attributes": attributes,
        "integration": integration,
        "derived": _derived_arrays(model, data),
    }


def _apply_mujoco(env: gym.Env, state: dict[str, Any]) -> None:
    """Write a state of :func:`_capture_mujoco` into ``env``, a fresh environment built
    from the same source."""
    import mujoco

    *wrappers, base = _chain(env)
    chain = [_name(link) for link in (*wrappers, base)]
    if chain != state["chain"]:
        raise EnvStateError(
            f"the saved environment was {' > '.join(state['chain'])}, "
            f"this one is {' > '.join(chain)}"
        )
    model, data = base.model, base.data
    integration = np.asarray(state["integration"], dtype=np.float64)
    signature = mujoco.mjtState.mjSTATE_INTEGRATION
    if integration.size != mujoco.mj_stateSize(model, signature):
        raise EnvStateError(
            f"the saved MuJoCo state has {integration.size} numbers, this "
            f"model's has {mujoco.mj_stateSize(model, signature)}"
        )
    for wrapper, saved in zip(wrappers, state["wrappers"], strict=True):
        vars(wrapper).update(saved)
    for key, value in state["attributes"].items():
        setattr(base, key, value)
    mujoco.mj_setState(model, data, integration, signature)
    # Contacts and constraints consistent with the restored state, then the derived
    # quantities exactly as the saved run had them (from the start of its last step).
    mujoco.mj_forward(model, data)
    for name, saved in state["derived"].items():
        target = getattr(data, name, None)
        if not isinstance(target, np.ndarray) or target.shape != saved.shape:
            raise EnvStateError(f"the saved MuJoCo data {name} does not fit this model")
        target[...] = saved
    mujoco.mj_setState(model, data, integration, signature)


# ---------------------------------------------------------------------------- either kind
def capture(envs: list[gym.Env], kind: str) -> Any:
    """The saved state of ``envs`` (all from one source) of kind ``kind``: picklable data
    for :func:`apply`. Raises :class:`EnvStateError` when it cannot be saved."""
    if kind == PICKLE:
        return genuine_dumps(envs)
    if kind == MUJOCO:
        return [_capture_mujoco(env) for env in envs]
    raise EnvStateError(f"environments of kind {kind!r} have no saveable state")


def apply(fresh: list[gym.Env], state: Any, kind: str) -> list[gym.Env]:
    """The environments of a :func:`capture`, given as many fresh ones built from the
    same source (closed if replaced). Returns the restored environments."""
    if kind == PICKLE:
        # Only checkpoints this program wrote are loaded (pickle runs code: trust needed).
        envs = pickle.loads(state)
        if len(envs) != len(fresh):
            raise EnvStateError(
                f"the saved state holds {len(envs)} environments, expected {len(fresh)}"
            )
        for env in fresh:
            env.close()
        return envs
    if kind == MUJOCO:
        if len(state) != len(fresh):
            raise EnvStateError(
                f"the saved state holds {len(state)} environments, expected {len(fresh)}"
            )
        for env, saved in zip(fresh, state, strict=True):
            _apply_mujoco(env, saved)
        return fresh
    raise EnvStateError(f"environments of kind {kind!r} have no saveable state")


def _candidate_kind(env: gym.Env) -> str:
    """``pickle`` or ``mujoco`` by the structure of ``env``; raises
    :class:`EnvStateError` naming why it is neither."""
    if _is_mujoco(_chain(env)[-1]):
        _capture_mujoco(env)  # raises on unknown wrappers or attributes
        return MUJOCO
    genuine_dumps(env)
    return PICKLE


def _same_obs(first: Any, second: Any) -> bool:
    first, second = np.asarray(first), np.asarray(second)
    return (
        first.dtype == second.dtype
        and first.shape == second.shape
        and first.tobytes() == second.tobytes()
    )


def _same_step(first: tuple, second: tuple) -> bool:
    """Bit-identical observations and rewards, equal flags (``info`` is not compared)."""
    return (
        _same_obs(first[0], second[0])
        and np.float64(first[1]).tobytes() == np.float64(second[1]).tobytes()
        and bool(first[2]) == bool(second[2])
        and bool(first[3]) == bool(second[3])
    )


def _verify(make: Callable[[], gym.Env], kind: str, before: int = 5, after: int = 12) -> None:
    """Step a probe, save it, restore the state into a fresh environment and require both
    to step bit-identically afterwards (resetting on episode ends, which exercises the
    saved ``np_random``). Raises :class:`EnvStateError` if they differ or fail."""
    probe = make()
    copy = None
    try:
        space = probe.action_space
        rng = np.random.default_rng(12345)

        def action() -> np.ndarray:
            return rng.uniform(space.low, space.high).astype(space.dtype)

        probe.reset(seed=12345)
        for _ in range(before):
            _, _, terminated, truncated, _ = probe.step(action())
            if terminated or truncated:
                probe.reset()
        state = pickle.loads(pickle.dumps(capture([probe], kind)))
        copy = make()
        copy = apply([copy], state, kind)[0]
        for step in range(after):
            act = action()
            first, second = probe.step(act), copy.step(act)
            if not _same_step(first, second):
                raise EnvStateError(
                    f"a restored copy steps differently from the original "
                    f"({step + 1} steps after restoring)"
                )
            if (first[2] or first[3]) and not _same_obs(probe.reset()[0], copy.reset()[0]):
                raise EnvStateError("a restored copy resets differently from the original")
    except EnvStateError:
        raise
    except Exception as error:
        raise EnvStateError(f"a restored copy fails: {error!r}") from error
    finally:
        probe.close()
        if copy is not None:
            copy.close()


_GUARANTEES: dict[Any, ResumeGuarantee] = {}


def resume_guarantee(source: Any) -> ResumeGuarantee:
    """Classify the environments of ``source`` (an id or a factory, as given to
    :class:`~ba2c.agent.envs.EnvBatch`): whether their state can be saved, and how (see
    the module docstring). Known before any environment of a run exists, so that a run
    can say up front what a resume will give; it builds three probe environments once,
    and the answer is cached per source."""
    try:
        cached = _GUARANTEES.get(source)
    except TypeError:  # an unhashable source
        cached = None
    if cached is not None:
        return cached

    def make() -> gym.Env:
        return make_env(source)

    probe = make()
    try:
        family = env_family(probe)
        try:
            kind = _candidate_kind(probe)
        except EnvStateError as error:
            guarantee = ResumeGuarantee(NONE, family, _reason(family, str(error)))
        else:
            guarantee = ResumeGuarantee(kind, family)
    finally:
        probe.close()
    if guarantee.exact:
        try:
            _verify(make, guarantee.kind)
        except EnvStateError as error:
            guarantee = ResumeGuarantee(NONE, guarantee.family, str(error))
    with contextlib.suppress(TypeError):  # an unhashable source is not cached
        _GUARANTEES[source] = guarantee
    return guarantee


def _reason(family: str, detail: str) -> str:
    return "its Box2D world cannot be stored" if family == "Box2D" else detail

"""Where a run's environments come from: a Gymnasium id, a factory, or an instance made by
``gymnasium.make`` (copied from its spec), and the spaces BA2C and BOAC accept.

Below both :mod:`.envs` (the batch of environments) and :mod:`.env_state` (whether and how
their state is saved), which both make environments from a source.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np

from ..errors import UsageError
from .quiet import quiet_mujoco

EnvSource = str | Callable[[], gym.Env]
"""Where the environments come from: a Gymnasium id or a factory returning a new env."""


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
        raise UsageError(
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
        raise UsageError(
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
            reason = " ".join(str(error).split())
            end = "" if reason.endswith((".", "?", "!")) else "."
            unknown = (gym.error.NameNotFound, gym.error.VersionNotFound)
            if isinstance(error, gym.error.NamespaceNotFound):
                hint = (
                    f" Install and import the package that registers the "
                    f"{source.split('/')[0]!r} environments."
                )
            elif isinstance(error, unknown):
                hint = " Check the id (gymnasium.pprint_registry() lists those registered)."
            else:
                hint = " Is its extra installed (e.g. pip install 'ba2c[mujoco]' or 'ba2c[box2d]')?"
            raise UsageError(
                f"cannot create environment {source!r}: {reason}{end}{hint}"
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
        raise UsageError(
            f"BA2C and BOAC need a continuous action space (gymnasium.spaces.Box); this "
            f"environment has {action_space}. For discrete actions use another algorithm, or "
            "(from Python) pass a factory that wraps the environment so it takes continuous "
            "actions."
        )
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise UsageError(
            f"BA2C and BOAC need finite action bounds; got {action_space}. From Python, pass "
            "a factory that wraps the environment (e.g. gymnasium.wrappers.RescaleAction) "
            "to give it bounds."
        )
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise UsageError(
            f"BA2C and BOAC need flat vector observations (a 1-D gymnasium.spaces.Box); "
            f"this environment has {obs_space}, which 'ba2c train' cannot change. From "
            "Python, pass a factory that wraps it (e.g. with "
            "gymnasium.wrappers.FlattenObservation for a Dict or small Box space)."
        )
    low = np.asarray(action_space.low, dtype=np.float64).ravel()
    high = np.asarray(action_space.high, dtype=np.float64).ravel()
    return int(obs_space.shape[0]), low, high

"""Running a baseline by name: the dispatcher over the adapters.

Each adapter is imported only when its baseline runs: importing it imports its library
(Stable-Baselines3, Ray RLlib, Dopamine's JAX), each an optional dependency, and a run
of one baseline needs none of the others.
"""

from __future__ import annotations

from ..errors import MissingDependencyError, UsageError
from .common import BaselineResult, unavailable_reason


def _sb3(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    from .sb3 import run_sb3_ppo  # Stable-Baselines3, an optional dependency

    return run_sb3_ppo(env_id, steps, seed, **settings)


def _rllib(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    from .rllib import run_rllib_ppo  # Ray, an optional dependency

    return run_rllib_ppo(env_id, steps, seed, **settings)


def _dopamine(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    from .dopamine import run_dopamine_ppo  # JAX and gin, optional dependencies

    return run_dopamine_ppo(env_id, steps, seed, **settings)


def _sb3_sac(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    from .sb3 import run_sb3_sac  # Stable-Baselines3, an optional dependency

    return run_sb3_sac(env_id, steps, seed, **settings)


#: Baseline name -> runner(env_id, steps, seed, **settings).
BASELINES = {"sb3": _sb3, "rllib": _rllib, "dopamine": _dopamine, "sb3_sac": _sb3_sac}


#: Baseline name -> runner(env_id, steps, seed, **settings).
BASELINES = {"sb3": _sb3, "rllib": _rllib, "dopamine": _dopamine, "sb3_sac": _sb3_sac}


def run_baseline(library: str, env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """Run the baseline ``library`` with :data:`PAPER_SETTINGS` (PPO: the paper's; SAC: the
    library's defaults); ``settings`` override them."""
    if library not in BASELINES:
        raise UsageError(f"unknown baseline {library!r}; available: {', '.join(sorted(BASELINES))}")
    reason = unavailable_reason(library)
    if reason is not None:
        raise MissingDependencyError(reason)
    return BASELINES[library](env_id, steps, seed, **settings)

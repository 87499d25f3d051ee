"""What every baseline adapter returns, and the dispatcher over them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The paper's PPO settings (gamma 0.9, batch 256); everything else is library default.
PAPER_PPO_SETTINGS = {"gamma": 0.9, "batch_size": 256}


@dataclass
class BaselineResult:
    """A baseline run: the learning curve (one value per env step) and episode returns."""

    curve: np.ndarray
    episode_returns: np.ndarray
    settings: dict = field(default_factory=dict)


def _sb3(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    from .sb3 import run_sb3_ppo

    return run_sb3_ppo(env_id, steps, seed, **settings)


BASELINES = {"sb3": _sb3}


def unavailable_reason(algorithm: str) -> str | None:
    """Why ``algorithm`` cannot run here (None if it can)."""
    if algorithm == "ba2c":
        return None
    if algorithm not in BASELINES:
        return f"the {algorithm} PPO adapter is not implemented yet"
    try:
        if algorithm == "sb3":
            import stable_baselines3  # noqa: F401
    except ImportError:
        return "Stable-Baselines3 is not installed: pip install 'ba2c[sb3]'"
    return None


def run_baseline(library: str, env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """Run PPO of ``library`` with the paper's settings (``settings`` override them)."""
    if library not in BASELINES:
        available = ", ".join(sorted(BASELINES))
        raise ValueError(f"unknown or unavailable PPO baseline {library!r}; available: "
                         f"{available} (RLlib and Dopamine adapters are not implemented yet)")
    return BASELINES[library](env_id, steps, seed, **settings)

"""What every baseline adapter shares: its result, the reward tape that makes the paper's
curve of its rewards, the settings it runs with and what it needs installed.

The adapters (:mod:`.sb3`, :mod:`.rllib`, :mod:`.dopamine`) import this module; the
dispatcher over them is :mod:`.dispatch`."""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field

import numpy as np

from ..agent.curve import CURVE_WEIGHT, LearningCurve, base_case
from ..agent.envs import EnvironmentFaultError

#: The paper's PPO settings (gamma 0.9, batch 256); everything else is library default.
PAPER_PPO_SETTINGS = {"gamma": 0.9, "batch_size": 256}


@dataclass
class BaselineResult:
    """A baseline run: the learning curve (one value per env step), the episode returns
    and, per episode, ``(env step at its end, return, length)`` as a run folder stores
    them."""

    curve: np.ndarray
    episode_returns: np.ndarray
    settings: dict = field(default_factory=dict)
    episodes: list[tuple[int, float, int]] = field(default_factory=list)


class RewardTape:
    """Every reward of a baseline's single environment, in env order, and episode returns.

    Adapters call :meth:`record` once per env step; :meth:`result` turns the tape into the
    paper's curve (docs/algorithm.md §3.3: the base case, then the EMA over every reward),
    cut to exactly the requested steps, since PPO libraries collect whole rollouts and
    overshoot.
    """

    def __init__(self, env_id: str) -> None:
        self.env_id = env_id
        self.rewards: list[float] = []
        self.episode_returns: list[float] = []
        self._episode_ends: list[int] = []
        self._episode_return = 0.0

    @property
    def steps(self) -> int:
        """Env steps recorded so far."""
        return len(self.rewards)

    def record(self, reward: float, episode_over: bool) -> None:
        """One env step's reward; ``episode_over`` when the episode terminated or truncated.

        A non-finite reward would poison the curve for good, so it stops the run."""
        if not np.isfinite(reward):
            raise EnvironmentFaultError(
                f"{self.env_id} returned the reward {reward} at env step {self.steps + 1}; "
                f"the baseline cannot learn from it (fix or wrap the environment)"
            )
        self.rewards.append(reward)
        self._episode_return += reward
        if episode_over:
            self.episode_returns.append(self._episode_return)
            self._episode_ends.append(len(self.rewards))
            self._episode_return = 0.0

    def result(self, steps: int, settings: dict) -> BaselineResult:
        """The curve of the first ``steps`` rewards and the returns of episodes in them."""
        if self.steps < steps:
            raise RuntimeError(
                f"the baseline recorded {self.steps} env steps, fewer than the {steps} requested"
            )
        curve = LearningCurve(base_case(self.env_id), CURVE_WEIGHT)
        curve.extend(np.asarray(self.rewards[:steps], dtype=np.float64))
        within = np.asarray(self._episode_ends, dtype=np.int64) <= steps
        returns = np.asarray(self.episode_returns, dtype=np.float64)[within]
        ends = self._episode_ends[: int(within.sum())]
        starts = [0, *ends][: len(ends)]
        episodes = [
            (end, float(ret), end - start)
            for start, end, ret in zip(starts, ends, returns, strict=True)
        ]
        return BaselineResult(curve.values(), returns, settings, episodes)


#: Baseline name -> what it runs, for messages (the names of every baseline).
TITLES = {
    "sb3": "Stable-Baselines3 PPO",
    "rllib": "RLlib PPO",
    "dopamine": "Dopamine PPO",
    "sb3_sac": "Stable-Baselines3 SAC",
}
#: The settings each baseline runs with before a run's own (``settings`` override them):
#: the paper's for PPO; none for SAC, which the paper does not run, so it keeps every
#: library default. A run's key hashes these with its overrides.
PAPER_SETTINGS: dict[str, dict] = {
    "sb3": PAPER_PPO_SETTINGS,
    "rllib": PAPER_PPO_SETTINGS,
    "dopamine": PAPER_PPO_SETTINGS,
    "sb3_sac": {},
}
#: What each baseline's adapter imports, and the command that installs it.
_REQUIREMENTS = {
    "sb3": (("stable_baselines3",), "pip install 'ba2c[sb3]'"),
    "sb3_sac": (("stable_baselines3",), "pip install 'ba2c[sb3]'"),
    "rllib": (("ray.rllib",), "pip install 'ba2c[rllib]'"),
    "dopamine": (
        ("dopamine.jax.agents.ppo.ppo_agent", "jax", "gin"),
        "./scripts/setup.sh --baselines",
    ),
}


#: Environment variables each library reads at import: RLlib skips importing TensorFlow
#: (installed by Dopamine's extra, unused by RLlib's torch stack); JAX stays on the CPU.
IMPORT_ENVIRONMENT = {
    "rllib": {"RLLIB_TEST_NO_TF_IMPORT": "1"},
    "dopamine": {"JAX_PLATFORMS": "cpu", "TF_CPP_MIN_LOG_LEVEL": "2"},
}


def prepare_import(library: str) -> None:
    """Set ``library``'s import-time environment variables unless the user set them."""
    for name, value in IMPORT_ENVIRONMENT.get(library, {}).items():
        os.environ.setdefault(name, value)


def unavailable_reason(algorithm: str) -> str | None:
    """Why ``algorithm`` cannot run here (None if it can), naming the install command."""
    if algorithm == "ba2c":
        return None
    if algorithm not in TITLES:
        return f"there is no baseline called {algorithm!r} (known: {', '.join(TITLES)})"
    modules, command = _REQUIREMENTS[algorithm]
    prepare_import(algorithm)
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as error:
            return (
                f"{algorithm} ({TITLES[algorithm]}) needs {module!r}, which does not import "
                f"({error}): {command}"
            )
    return None

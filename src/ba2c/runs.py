"""A run's identity: what ran (algorithm, environment, seed, steps, overrides) and the key
that names its results.

``ba2c train`` records it in a run's ``run.json`` and the experiment grids key their run
folders by it, so a run trained by hand and the same run of a grid have the same key. It
sits below both: neither needs the other to name a run.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from .algorithms import AGENTS, of_config
from .baselines.common import PAPER_SETTINGS


@dataclass(frozen=True)
class RunSpec:
    """One run of a grid."""

    label: str
    algorithm: str
    env: str
    seed: int
    steps: int
    overrides: dict[str, Any] = field(default_factory=dict)

    def full_config(self) -> dict[str, Any]:
        """Everything that determines the run's result: an agent's settings are its whole
        config (the overrides on its defaults; fields added later only where they differ
        from what runs did before them, ``ConfigFields.key_dict``), a baseline's those it
        runs with (:data:`~ba2c.baselines.common.PAPER_SETTINGS`: the paper's for PPO, none
        for SAC) and the run's overrides."""
        if self.algorithm in AGENTS:
            config = AGENTS[self.algorithm].config_class()
            settings = config.replace(**self.overrides, seed=self.seed).key_dict()
        else:
            settings = {**PAPER_SETTINGS.get(self.algorithm, {}), **self.overrides}
        return {
            "algorithm": self.algorithm,
            "env": self.env,
            "seed": self.seed,
            "steps": self.steps,
            "settings": settings,
        }

    @property
    def key(self) -> str:
        """The first 16 hex digits of the SHA-256 of :meth:`full_config` as sorted JSON:
        the name of the run's folder in a grid's results and of its compact record."""
        text = json.dumps(self.full_config(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_identity(env: str, config: Any, total_steps: int, label: str) -> dict[str, Any]:
    """The ``run`` entry of a run's record (the algorithm is the config's): as a grid
    would describe the same run (the overrides are the fields that differ from the
    algorithm's defaults, the seed aside)."""
    algorithm = of_config(config)
    defaults = algorithm.config_class().to_dict()
    overrides = {
        name: value
        for name, value in config.to_dict().items()
        if name != "seed" and value != defaults[name]
    }
    return {
        "label": label,
        "algorithm": algorithm.name,
        "env": env,
        "seed": config.seed,
        "steps": total_steps,
        "overrides": overrides,
    }

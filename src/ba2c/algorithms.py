"""The algorithms ba2c implements itself, in one place: BA2C (on-policy, :mod:`ba2c.agent`)
and BOAC (off-policy, :mod:`ba2c.offpolicy`).

Both agents have one interface (constructor, ``learn`` with checkpoints, ``save`` /
``load``, ``curve``, ``episodes``, ``request_stop``, ...), so ``ba2c train`` (its config
flags, run names and run folders), ``ba2c eval`` / ``render`` (which class reads a model
file) and the experiment grids (which variants are agents, with checkpoints and resume,
and which config validates their overrides) are written once against an
:class:`Algorithm` of :data:`AGENTS`. A new agent is one more entry here.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .agent import ba2c as _ba2c
from .agent.config import BA2CConfig
from .agent.persistence import model_file
from .errors import UsageError
from .offpolicy import agent as _boac
from .offpolicy.config import BOACConfig

#: The algorithm of a run folder whose config.json names none (runs of older versions).
DEFAULT = "ba2c"
#: Env steps of a BOAC run when none are given (``BOAC.learn``'s default).
BOAC_DEFAULT_STEPS = _boac.DEFAULT_STEPS


@dataclass(frozen=True)
class Algorithm:
    """One agent: its names, its class and what ``ba2c train`` needs to know of it."""

    name: str
    """``--algo``, a grid variant's ``algorithm``, and ``run.json``'s ``algorithm``."""
    title: str
    """Its name in printed lines and plot titles."""
    summary: str
    """What it is, in a few words."""
    model_class: type
    """The agent's class (a :class:`~ba2c.agent.base.Agent`)."""
    default_steps: Callable[[Any], int]
    """Env steps of a ``ba2c train`` run of this config when ``--steps`` is not given."""
    name_part: Callable[[Any], str]
    """The part of a run's default name between env and seed (``fg-fg``, ``boac``)."""
    details: Callable[[Any], str]
    """The config's distinguishing settings for printed lines (may be empty)."""

    @property
    def config_class(self) -> type:
        """The class of its config."""
        return self.model_class.config_class

    @property
    def model_format(self) -> str:
        """The ``format`` in the ``metadata.json`` of its model files and checkpoints."""
        return self.model_class.MODEL_FORMAT

    @property
    def checkpoint_every(self) -> int:
        """Default updates between checkpoints."""
        return self.model_class.CHECKPOINT_EVERY

    @property
    def field_names(self) -> tuple[str, ...]:
        """The fields of its config."""
        return tuple(field.name for field in dataclasses.fields(self.config_class))


def _ba2c_steps(config: BA2CConfig) -> int:
    """``num_batches`` updates of all ``n_envs`` environments (Table 1)."""
    return config.num_batches * config.n_envs


def _ba2c_name_part(config: BA2CConfig) -> str:
    return f"{config.actor}-{config.critic}"


def _ba2c_details(config: BA2CConfig) -> str:
    return f"{config.actor} actor, {config.critic} critic"


def _boac_steps(config: BOACConfig) -> int:
    """``BOAC.learn``'s default, whatever the config."""
    return BOAC_DEFAULT_STEPS


def _boac_name_part(config: BOACConfig) -> str:
    return "boac"


def _boac_details(config: BOACConfig) -> str:
    """None: BOAC has one kind of network."""
    return ""


AGENTS: dict[str, Algorithm] = {
    "ba2c": Algorithm(
        name="ba2c",
        title="BA2C",
        summary="Bayesian Advantage Actor Critic",
        model_class=_ba2c.BA2C,
        default_steps=_ba2c_steps,
        name_part=_ba2c_name_part,
        details=_ba2c_details,
    ),
    "boac": Algorithm(
        name="boac",
        title="BOAC",
        summary="Bayesian Off-policy Actor-Critic",
        model_class=_boac.BOAC,
        default_steps=_boac_steps,
        name_part=_boac_name_part,
        details=_boac_details,
    ),
}


def get(name: str) -> Algorithm:
    """The algorithm called ``name``; a one-line error naming the known ones."""
    if name not in AGENTS:
        raise UsageError(f"unknown algorithm {name!r}; known: {', '.join(AGENTS)}")
    return AGENTS[name]


def of_config(config: Any) -> Algorithm:
    """The algorithm whose config ``config`` is."""
    for algorithm in AGENTS.values():
        if isinstance(config, algorithm.config_class):
            return algorithm
    raise TypeError(f"{type(config).__name__} is the config of no algorithm of {list(AGENTS)}")


def of_run_config(saved: Mapping[str, Any], folder: Path, action: str) -> Algorithm:
    """The algorithm a run folder's ``config.json`` (read as ``saved``) names, BA2C when it
    names none (runs of older versions); a one-line error naming the file when it names an
    unknown one (``action``: what could not be done, for the message)."""
    name = saved.get("algorithm", DEFAULT)
    if not isinstance(name, str) or name not in AGENTS:
        raise UsageError(
            f"cannot {action} {folder}: {folder / 'config.json'} has algorithm={name!r}, "
            f"expected one of {', '.join(AGENTS)}; restore the file or start a new run"
        )
    return AGENTS[name]


def of_model_file(path: str | os.PathLike[str]) -> Algorithm:
    """The algorithm that wrote the model file (or checkpoint) ``path``, by the ``format``
    of its ``metadata.json``. A file that cannot be read, or of an unknown format, gives
    BA2C, whose loader then raises the error that names the problem."""
    try:
        with zipfile.ZipFile(model_file(path)) as archive:
            found = json.loads(archive.read("metadata.json")).get("format")
    except (OSError, zipfile.BadZipFile, KeyError, ValueError, AttributeError, EOFError):
        return AGENTS[DEFAULT]
    for algorithm in AGENTS.values():
        if algorithm.model_format == found:
            return algorithm
    return AGENTS[DEFAULT]


def load_model(path: str | os.PathLike[str], **kwargs: Any) -> Any:
    """The model in file ``path``, read by the class of the algorithm that wrote it
    (``kwargs`` go to its ``load``)."""
    return of_model_file(path).model_class.load(path, **kwargs)


def foreign_settings(algorithm: Algorithm, names: list[str]) -> str | None:
    """The one-line error for config fields ``names`` given to ``algorithm`` that are not
    its own, naming each as its flag and the algorithm(s) it belongs to; None if all are
    its own."""
    own = set(algorithm.field_names)
    foreign = [name for name in names if name not in own]
    if not foreign:
        return None
    owners: dict[tuple[str, ...], list[str]] = {}
    for name in foreign:
        of = tuple(a.name for a in AGENTS.values() if name in a.field_names)
        owners.setdefault(of, []).append("--" + name.replace("_", "-"))
    parts = []
    for of, flags in owners.items():
        one = len(flags) == 1
        what = f"{', '.join(flags)} {'is' if one else 'are'}"
        if of:
            whose = " and ".join(f"{AGENTS[n].title} (--algo {n})" for n in of)
            parts.append(f"{what} {'a setting' if one else 'settings'} of {whose}")
        else:
            parts.append(f"{what} {'a setting' if one else 'settings'} of no algorithm")
    return (
        f"{'; '.join(parts)}, not of {algorithm.title} (--algo {algorithm.name}); "
        f"drop {'it' if len(foreign) == 1 else 'them'}"
    )

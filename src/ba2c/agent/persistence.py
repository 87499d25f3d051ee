"""The saved-model file of a BA2C agent: one zip whose members are plain files.

A model (``BA2C.save``) or a checkpoint (``include_envs=True``) is a zip, readable with
``unzip -l``::

    metadata.json      format, version, environment (id or spec), spaces, counters,
                       the curve's start and the agent's random streams
    config.json        the BA2CConfig (BA2CConfig.to_dict)
    actor/...          the actor's state members: actor/net0.npz per FG-BNN (each in the
    critic/...         network's own file format), or actor/state.pt (torch, IVON)
    curve.npy          the learning curve, one float64 per env step
    episodes.npy       (n, 3) float64: env step at the end, return, length
    envs.pkl           checkpoints only: the environments' state (EnvBatch.snapshot)

The members are written by :func:`write_model` and read by :func:`read_model`, which also
reads the two earlier formats of the same file (version 1, before the named random
streams, and version 2, which nested the approximators' state as opaque blobs
``actor.bin`` / ``critic.bin`` and the curve in ``history.npz``). :func:`capture` and
:func:`restore` move the state between a :class:`~ba2c.agent.ba2c.BA2C` and a
:class:`SavedModel`.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ..errors import DamagedRunError, MissingFileError, UsageError
from ..files import write_atomically
from .curve import LearningCurve
from .env_source import EnvSource, SpecFactory
from .env_state import EnvStateError
from .envs import EnvBatch

if TYPE_CHECKING:
    from .ba2c import BA2C

MODEL_FORMAT = "ba2c.BA2C"
MODEL_VERSION = 3
#: Version 1 (before the named random streams) still loads: its single generator becomes
#: the exploration stream, and its environments are started afresh. Version 2 holds the
#: same state as version 3 in nested members.
READABLE_VERSIONS = (1, 2, 3)
#: The agent's own generators (saved with the model), by attribute and stream name.
AGENT_STREAMS = {"rng": "exploration", "reset_rng": "p_reset", "evaluation_rng": "evaluation"}
ROLES = ("actor", "critic")
ENVS_MEMBER = "envs.pkl"
NSTEP_MEMBER = "nstep.npz"


class CorruptRunError(DamagedRunError):
    """A saved model that is truncated, damaged, or of another format or version."""


@dataclass
class SavedModel:
    """The content of a saved-model file, member by member."""

    metadata: dict[str, Any]
    config: dict[str, Any]
    approximators: dict[str, dict[str, bytes]]
    """Per role ('actor', 'critic'): the approximator's state members by name."""
    curve: np.ndarray
    episodes: np.ndarray
    envs: bytes | None = None
    """The environments' state (checkpoints of environments whose state can be saved)."""
    nstep: bytes | None = None
    """Option ``n_step``: the pending n-step transitions (an ``.npz``)."""


# ---------------------------------------------------------------------- the file
def with_zip_suffix(path: str | os.PathLike[str]) -> Path:
    """The file ``save`` writes for ``path``: ``path`` with ``.zip`` added when it has
    another suffix or none."""
    path = Path(path)
    return path if path.suffix == ".zip" else path.with_name(path.name + ".zip")


def existing_model_file(path: str | os.PathLike[str]) -> Path:
    """The saved model at ``path``, or at ``path`` + ``.zip``; ``FileNotFoundError`` if
    neither exists."""
    path = Path(path)
    if not path.exists() and with_zip_suffix(path).exists():
        path = with_zip_suffix(path)
    if not path.exists():
        raise MissingFileError(f"{path}: no such model file")
    return path


def npy_bytes(array: np.ndarray) -> bytes:
    """``array`` as float64 ``.npy`` bytes (a zip member)."""
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(array, dtype=np.float64), allow_pickle=False)
    return buffer.getvalue()


def write_model(path: str | os.PathLike[str], saved: SavedModel) -> Path:
    """Write ``saved`` to ``path`` (``.zip`` added if missing) atomically: an older file
    there stays intact until the new one is complete. Returns the path written."""
    path = with_zip_suffix(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("metadata.json", json.dumps(saved.metadata, indent=1))
        archive.writestr("config.json", json.dumps(saved.config, indent=1))
        for role in ROLES:
            for name, data in saved.approximators[role].items():
                archive.writestr(f"{role}/{name}", data)
        archive.writestr("curve.npy", npy_bytes(saved.curve))
        archive.writestr("episodes.npy", npy_bytes(saved.episodes.reshape(-1, 3)))
        if saved.envs is not None:
            archive.writestr(ENVS_MEMBER, saved.envs)
        if saved.nstep is not None:
            archive.writestr(NSTEP_MEMBER, saved.nstep)
    write_atomically(path, buffer.getvalue())
    return path


def read_archive(
    path: str | os.PathLike[str], expected_format: str, readable_versions: tuple[int, ...]
) -> tuple[Path, dict[str, Any], dict[str, bytes]]:
    """``(path, metadata, members)`` of a saved-model zip of ``expected_format`` in one of
    ``readable_versions``. Raises ``FileNotFoundError`` if it is missing and
    :class:`CorruptRunError` naming the file if it is truncated, damaged, or of another
    format or version."""
    path = existing_model_file(path)
    try:
        with zipfile.ZipFile(path) as archive:
            members = {name: archive.read(name) for name in archive.namelist()}
        metadata = json.loads(members["metadata.json"])
        if not isinstance(metadata, dict):
            raise ValueError("metadata.json holds no JSON object")
    except (
        zipfile.BadZipFile,
        KeyError,
        json.JSONDecodeError,
        OSError,
        ValueError,
        EOFError,
    ) as error:
        raise CorruptRunError(
            f"{path}: not a readable {expected_format} model file (truncated or damaged?): {error}"
        ) from error
    if metadata.get("format") != expected_format:
        found = metadata.get("format")
        hint = (
            f"; it is a {found[5:]} model: load it with {found[5:]}.load (or with "
            "ba2c.algorithms.load_model, which picks the class)"
            if isinstance(found, str) and found.startswith("ba2c.")
            else ""
        )
        raise CorruptRunError(f"{path}: holds {found!r}, expected a {expected_format!r} file{hint}")
    version = metadata.get("version")
    if version not in readable_versions:
        raise CorruptRunError(
            f"{path}: model format version {version!r}; this ba2c reads "
            f"versions {', '.join(map(str, readable_versions))}"
        )
    return path, metadata, members


def read_model(path: str | os.PathLike[str]) -> SavedModel:
    """Read a file of :func:`write_model` (or of an earlier version). Raises
    ``FileNotFoundError`` if it is missing and :class:`CorruptRunError` naming the file
    if it is truncated, damaged, or of another format or version."""
    path, metadata, members = read_archive(path, MODEL_FORMAT, READABLE_VERSIONS)
    try:
        return (_from_members if metadata["version"] == MODEL_VERSION else _from_legacy_members)(
            metadata, members
        )
    except (KeyError, json.JSONDecodeError, OSError, ValueError, EOFError) as error:
        raise CorruptRunError(
            f"{path}: not a readable BA2C model file (truncated or damaged?): {error!r}"
        ) from error


def _array(data: bytes) -> np.ndarray:
    return np.load(io.BytesIO(data), allow_pickle=False)


def _from_members(metadata: dict[str, Any], members: Mapping[str, bytes]) -> SavedModel:
    approximators = {
        role: {
            name[len(role) + 1 :]: data
            for name, data in members.items()
            if name.startswith(role + "/")
        }
        for role in ROLES
    }
    return SavedModel(
        metadata,
        json.loads(members["config.json"]),
        approximators,
        _array(members["curve.npy"]),
        _array(members["episodes.npy"]),
        members.get(ENVS_MEMBER),
        members.get(NSTEP_MEMBER),
    )


def _from_legacy_members(metadata: dict[str, Any], members: Mapping[str, bytes]) -> SavedModel:
    """Versions 1 and 2: the config inside the metadata, each approximator's state one
    blob (FG: an ``.npz`` of the networks' files as uint8 arrays; torch, IVON: the
    ``torch.save`` file that is now ``state.pt``), curve and episodes in ``history.npz``.
    Version 1 has one generator (``rng_state``) and environment state that is not
    restored (its environments were seeded the old way)."""
    metadata = dict(metadata)
    config = metadata.pop("config")
    if "rng_states" not in metadata:
        metadata["rng_states"] = {"rng": metadata.pop("rng_state")}
    kinds = {"actor": config.get("actor", "fg"), "critic": config.get("critic", "fg")}
    approximators = {role: _legacy_state(kinds[role], members[f"{role}.bin"]) for role in ROLES}
    with np.load(io.BytesIO(members["history.npz"]), allow_pickle=False) as history:
        curve, episodes = history["curve"], history["episodes"]
    envs = members.get(ENVS_MEMBER) if metadata["version"] == 2 else None
    return SavedModel(metadata, config, approximators, curve, episodes, envs)


def _legacy_state(kind: str, blob: bytes) -> dict[str, bytes]:
    """The state members of an approximator saved as one blob (versions 1 and 2)."""
    if kind != "fg":
        return {"state.pt": blob}
    with np.load(io.BytesIO(blob), allow_pickle=False) as archive:
        return {f"{name}.npz": archive[name].tobytes() for name in archive.files}


# ---------------------------------------------------------------------- the agent
def agent_metadata(model: Any) -> dict[str, Any]:
    """What every agent's model file records of its environment and progress: the env id
    (only when the environments are made from it, not from an instance's spec, whose
    wrappers the id would lose) or spec, the spaces and the counters."""
    return {
        "env_id": model.env_source if isinstance(model.env_source, str) else None,
        "env_spec": env_spec_json(model.env_source),
        "obs_dim": model.obs_dim,
        "action_low": model.action_low.tolist(),
        "action_high": model.action_high.tolist(),
        "num_timesteps": model.num_timesteps,
        "num_updates": model.num_updates,
        **(
            {"normalizers": {name: n.state() for name, n in normalizers(model).items()}}
            if normalizers(model)
            else {}
        ),
    }


def normalizers(model: Any) -> dict[str, Any]:
    """The agent's running input and reward statistics (options ``normalize_observations``,
    ``normalize_rewards``) by name; empty when it uses neither."""
    found = {
        "observations": getattr(model, "obs_normalizer", None),
        "rewards": getattr(model, "reward_scaler", None),
    }
    return {name: normalizer for name, normalizer in found.items() if normalizer is not None}


def restore_normalizers(model: Any, metadata: dict[str, Any], path: Path) -> None:
    """Give ``model``'s normalisers the statistics saved in ``metadata`` (a
    :class:`CorruptRunError` naming ``path`` if they are missing or do not fit)."""
    saved = metadata.get("normalizers", {})
    for name, normalizer in normalizers(model).items():
        try:
            normalizer.load_state(saved[name])
        except (KeyError, TypeError, ValueError) as error:
            raise CorruptRunError(
                f"{path}: cannot restore the {name} normalisation statistics: {error!r}"
            ) from error


def capture(model: BA2C, include_envs: bool) -> SavedModel:
    """Everything ``load`` needs to continue ``model``; with ``include_envs`` also the
    environments' state where it can be saved (None otherwise: a resume restarts them)."""
    metadata = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        **agent_metadata(model),
        "curve_start": model._curve.start,
        "rng_states": {
            attribute: getattr(model, attribute).bit_generator.state for attribute in AGENT_STREAMS
        },
    }
    envs = model.envs.snapshot() if include_envs and model.envs is not None else None
    return SavedModel(
        metadata,
        model.config.to_dict(),
        {"actor": model.actor.state_members(), "critic": model.critic.state_members()},
        model.curve,
        np.array(model.episodes, dtype=np.float64).reshape(-1, 3),
        envs,
        _nstep_member(model),
    )


def _nstep_member(model: BA2C) -> bytes | None:
    """The pending n-step transitions and the last step's next observations (option
    ``n_step``), as an ``.npz``; None without the option."""
    if model.nstep is None:
        return None
    arrays = model.nstep.state_arrays()
    if model._previous_next_obs is not None:
        arrays["previous_next_obs"] = model._previous_next_obs
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def env_spec_json(source: EnvSource) -> str | None:
    """The spec of environments made from an instance's spec, as JSON (None otherwise,
    or when its arguments cannot be written as JSON: ``load`` then needs ``env``)."""
    if not isinstance(source, SpecFactory):
        return None
    try:
        return source.spec.to_json()
    except (ValueError, TypeError):
        return None


def env_source(
    metadata: dict[str, Any], env: EnvSource | None, path: Path, algorithm: str = "BA2C"
) -> EnvSource:
    """Where the loaded model's environments come from: ``env`` if given, else the saved
    spec or id (of the ``metadata``); an error asking for ``env`` when the model was
    trained on a factory."""
    if env is not None:
        return env
    if metadata.get("env_spec"):
        return SpecFactory(gym.envs.registration.EnvSpec.from_json(metadata["env_spec"]))
    source = metadata.get("env_id")
    if source is None:
        raise UsageError(
            f"{path} was trained on environments from a factory (or an "
            "instance whose spec is not JSON): pass it again, "
            f"{algorithm}.load(path, env=...)"
        )
    return source


def restore(model: BA2C, saved: SavedModel, path: Path) -> None:
    """Write the saved state into ``model``, a new agent built from the saved config and
    environment. Raises :class:`CorruptRunError` naming ``path`` if it does not fit."""
    metadata = saved.metadata
    if model.obs_dim != metadata["obs_dim"] or model.action_dim != len(metadata["action_low"]):
        raise CorruptRunError(
            f"{path}: the model expects {metadata['obs_dim']} observations and "
            f"{len(metadata['action_low'])} actions; the environment has "
            f"{model.obs_dim} and {model.action_dim}"
        )
    try:
        model.actor.load_state_members(saved.approximators["actor"])
        model.critic.load_state_members(saved.approximators["critic"])
    except Exception as error:
        raise CorruptRunError(f"{path}: cannot restore the approximators: {error}") from error
    restore_normalizers(model, metadata, path)
    for attribute, state in metadata["rng_states"].items():
        getattr(model, attribute).bit_generator.state = state
    model.num_timesteps = int(metadata["num_timesteps"])
    model.num_updates = int(metadata["num_updates"])
    model._curve = LearningCurve.from_values(
        metadata["curve_start"], saved.curve, model.config.curve_weight
    )
    model.episodes = [(int(s), float(r), int(n)) for s, r, n in saved.episodes]
    if model.nstep is not None and saved.nstep is not None:
        try:
            with np.load(io.BytesIO(saved.nstep), allow_pickle=False) as archive:
                arrays = {name: archive[name] for name in archive.files}
        except (OSError, ValueError, EOFError) as error:
            raise CorruptRunError(f"{path}: cannot read {NSTEP_MEMBER}: {error!r}") from error
        model.nstep.load_state_arrays(arrays)
        model._previous_next_obs = arrays.get("previous_next_obs")
    # else learn() restarts the environments
    if saved.envs is not None:
        model.envs = restore_envs(saved.envs, model, model.config.p_reset, path)


def restore_envs(state: bytes, model: Any, p_reset: float, path: Path) -> EnvBatch:
    """The environments of a checkpoint's ``envs`` member, for ``model`` (its env source,
    seed and reset stream); anything unreadable is a :class:`CorruptRunError` naming
    ``path``."""
    try:
        return EnvBatch.restore(
            state, model.env_source, model.config.seed, p_reset, model.reset_rng
        )
    except (
        EnvStateError,
        pickle.UnpicklingError,
        EOFError,
        KeyError,
        TypeError,
        ValueError,
    ) as error:
        raise CorruptRunError(f"{path}: cannot restore the environments' state: {error}") from error

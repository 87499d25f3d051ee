"""The saved-model file of every agent of the package: one zip whose members are plain files.

A model (``save``) or a checkpoint (``save(..., include_envs=True)``) of BA2C or BOAC is a
zip, readable with ``unzip -l``::

    metadata.json      format (``ba2c.BA2C``, ``ba2c.BOAC``), version, environment (id or
                       spec), spaces, counters, the curve's start, the agent's random
                       streams and what else the agent records of itself
    config.json        the agent's config (``to_dict``)
    ...                the agent's own state: its networks, buffers and pending transitions
                       (listed by each agent: :class:`~ba2c.agent.ba2c.BA2C`,
                       :class:`~ba2c.offpolicy.agent.BOAC`)
    curve.npy          the learning curve, one float64 per env step
    episodes.npy       (n, 3) float64: env step at the end, return, length
    envs.pkl           checkpoints only: the environments' state (EnvBatch.snapshot)

This module reads and writes the file (:func:`write_model`, :func:`read_model`) and knows
no agent: what goes into it and back into an agent is the agent base's
(:meth:`ba2c.agent.base.Agent.save`, :meth:`~ba2c.agent.base.Agent.load`), with the hooks
each agent fills for its own state. :func:`model_file` is the one place a path given by the
user becomes a model file.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ..errors import DamagedRunError, MissingFileError, UsageError
from ..files import write_atomically
from .env_source import EnvSource, SpecFactory

#: The model file of a run folder written by ``ba2c train``.
MODEL_FILE = "model.zip"
METADATA_MEMBER, CONFIG_MEMBER = "metadata.json", "config.json"
CURVE_MEMBER, EPISODES_MEMBER, ENVS_MEMBER = "curve.npy", "episodes.npy", "envs.pkl"
#: The members every agent's file has, besides its own state (and ``envs.pkl``).
COMMON_MEMBERS = (METADATA_MEMBER, CONFIG_MEMBER, CURVE_MEMBER, EPISODES_MEMBER, ENVS_MEMBER)


class CorruptRunError(DamagedRunError):
    """A saved model that is truncated, damaged, or of another format or version."""


@dataclass
class SavedModel:
    """The content of a saved-model file, member by member."""

    path: Path
    """The file it was read from (or is written to)."""
    metadata: dict[str, Any]
    config: dict[str, Any]
    members: dict[str, bytes]
    """The agent's own state, by member name (``actor/net0.npz``, ``replay.npz``, ...)."""
    curve: np.ndarray
    episodes: np.ndarray
    envs: bytes | None = None
    """The environments' state (checkpoints of environments whose state can be saved)."""


# ---------------------------------------------------------------------- the path
def with_zip_suffix(path: str | os.PathLike[str]) -> Path:
    """The file ``save`` writes for ``path``: ``path`` with ``.zip`` added when it has
    another suffix or none."""
    path = Path(path)
    return path if path.suffix == ".zip" else path.with_name(path.name + ".zip")


def model_file(path: str | os.PathLike[str]) -> Path:
    """The saved model that ``path`` names: the ``model.zip`` of a run folder, else the file
    at ``path`` or at ``path`` + ``.zip``; a one-line ``FileNotFoundError`` naming what
    was looked for when there is none."""
    path = Path(path)
    if path.is_dir():
        path = path / MODEL_FILE
    elif not path.exists() and with_zip_suffix(path).exists():
        path = with_zip_suffix(path)
    if not path.exists():
        raise MissingFileError(
            f"no trained model at {path}: no such model file (with or without .zip), nor a "
            f"run folder written by 'ba2c train' (it holds {MODEL_FILE})"
        )
    return path


# ---------------------------------------------------------------------- members
def npy_bytes(array: np.ndarray) -> bytes:
    """``array`` as float64 ``.npy`` bytes (a zip member)."""
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(array, dtype=np.float64), allow_pickle=False)
    return buffer.getvalue()


def read_array(data: bytes) -> np.ndarray:
    """The array of an ``.npy`` member."""
    return np.load(io.BytesIO(data), allow_pickle=False)


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """Named arrays as ``.npz`` bytes (a zip member)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def read_arrays(data: bytes) -> dict[str, np.ndarray]:
    """The named arrays of an ``.npz`` member."""
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


# ---------------------------------------------------------------------- the file
def write_model(path: str | os.PathLike[str], saved: SavedModel) -> Path:
    """Write ``saved`` to ``path`` (``.zip`` added if missing) atomically: an older file
    there stays intact until the new one is complete. Returns the path written."""
    path = with_zip_suffix(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(METADATA_MEMBER, json.dumps(saved.metadata, indent=1))
        archive.writestr(CONFIG_MEMBER, json.dumps(saved.config, indent=1))
        for name, data in saved.members.items():
            archive.writestr(name, data)
        archive.writestr(CURVE_MEMBER, npy_bytes(saved.curve))
        archive.writestr(EPISODES_MEMBER, npy_bytes(saved.episodes.reshape(-1, 3)))
        if saved.envs is not None:
            archive.writestr(ENVS_MEMBER, saved.envs)
    write_atomically(path, buffer.getvalue())
    return path


def read_archive(
    path: str | os.PathLike[str], expected_format: str, readable_versions: tuple[int, ...]
) -> tuple[Path, dict[str, Any], dict[str, bytes]]:
    """``(path, metadata, members)`` of a saved-model zip of ``expected_format`` in one of
    ``readable_versions``. Raises ``FileNotFoundError`` if it is missing and
    :class:`CorruptRunError` naming the file if it is truncated, damaged, or of another
    format or version."""
    path = model_file(path)
    try:
        with zipfile.ZipFile(path) as archive:
            members = {name: archive.read(name) for name in archive.namelist()}
        metadata = json.loads(members[METADATA_MEMBER])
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


#: Turns the metadata and members of a file of an earlier version into today's.
Upgrade = Callable[[dict[str, Any], dict[str, bytes]], tuple[dict[str, Any], dict[str, bytes]]]


def _as_they_are(
    metadata: dict[str, Any], members: dict[str, bytes]
) -> tuple[dict[str, Any], dict[str, bytes]]:
    return metadata, members


def read_model(
    path: str | os.PathLike[str],
    expected_format: str,
    readable_versions: tuple[int, ...],
    title: str,
    upgrade: Upgrade = _as_they_are,
) -> SavedModel:
    """Read a file of :func:`write_model` of ``expected_format`` (``title``: the agent's
    name, for messages); ``upgrade`` turns an earlier version's metadata and members into
    today's. Raises ``FileNotFoundError`` if it is missing and :class:`CorruptRunError`
    naming the file if it is truncated, damaged, or of another format or version."""
    path, metadata, members = read_archive(path, expected_format, readable_versions)
    try:
        metadata, members = upgrade(metadata, members)
        return SavedModel(
            path,
            metadata,
            json.loads(members[CONFIG_MEMBER]),
            {name: data for name, data in members.items() if name not in COMMON_MEMBERS},
            read_array(members[CURVE_MEMBER]),
            read_array(members[EPISODES_MEMBER]),
            members.get(ENVS_MEMBER),
        )
    except (KeyError, json.JSONDecodeError, OSError, ValueError, EOFError) as error:
        raise CorruptRunError(
            f"{path}: not a readable {title} model file (truncated or damaged?): {error!r}"
        ) from error


# ---------------------------------------------------------------------- the environment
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
    metadata: dict[str, Any], env: EnvSource | None, path: Path, algorithm: str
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

"""The saved-model file of a BOAC agent: one zip of plain members, as BA2C's.

::

    metadata.json          format ``ba2c.BOAC``, version, environment (id or spec), spaces,
                           counters, the curve's start, the random streams and, per
                           network, the block ids of its EP sites (oldest first)
    config.json            the BOACConfig
    actor/net.npz          the actor network (the FG-BNN file format)
    actor/sites.npz        its sites: the sites' prior and one message row per block
    critic0/..., critic1/  each critic, the same two members
    target0/net.npz, ...   the target critics
    replay.npz             the replay buffer (transitions, their discounts and the count
                           stored) and the n-step transitions still pending
    curve.npy              the learning curve, one float64 per env step
    episodes.npy           (n, 3) float64: env step at the end, return, length
    envs.pkl               checkpoints only: the environments' state

A checkpoint holds the complete training state, so a resumed run continues bit for bit
where the environments' state can be saved (classic control, MuJoCo; see
:mod:`ba2c.agent.env_state`).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..agent.curve import LearningCurve
from ..agent.persistence import (
    ENVS_MEMBER,
    CorruptRunError,
    agent_metadata,
    env_source,
    npy_bytes,
    read_archive,
    restore_envs,
    with_zip_suffix,
)
from ..fg import FactorGraphNet
from ..files import write_atomically

if TYPE_CHECKING:
    from .agent import BOAC

MODEL_FORMAT = "ba2c.BOAC"
MODEL_VERSION = 1
STREAMS = ("rng", "replay_rng", "reset_rng", "evaluation_rng")


def _npz(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _networks(model: BOAC) -> dict[str, Any]:
    """The model's site networks by member folder."""
    return {"actor": model.actor, **{f"critic{j}": c for j, c in enumerate(model.critics)}}


def save(model: BOAC, path: str | os.PathLike[str], include_envs: bool) -> Path:
    """Write ``model`` to ``path`` (``.zip`` added if missing) atomically."""
    networks = _networks(model)
    metadata = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        **agent_metadata(model),
        "blocks_trained": model.blocks_trained,
        "skipped_updates": model.skipped_updates,
        "curve_start": model._curve.start,
        "rng_states": {name: getattr(model, name).bit_generator.state for name in STREAMS},
        "sites": {folder: [int(k) for k in network] for folder, network in networks.items()},
    }
    path = with_zip_suffix(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("metadata.json", json.dumps(metadata, indent=1))
        archive.writestr("config.json", json.dumps(model.config.to_dict(), indent=1))
        for folder, network in networks.items():
            archive.writestr(f"{folder}/net.npz", network.net.to_bytes())
            archive.writestr(f"{folder}/sites.npz", _npz(network.state_arrays()))
        for j, target in enumerate(model.target_critics):
            archive.writestr(f"target{j}/net.npz", target.to_bytes())
        archive.writestr(
            "replay.npz", _npz({**model.buffer.state_arrays(), **model.nstep.state_arrays()})
        )
        archive.writestr("curve.npy", npy_bytes(model.curve))
        archive.writestr(
            "episodes.npy", npy_bytes(np.array(model.episodes, dtype=np.float64).reshape(-1, 3))
        )
        if include_envs and model.envs is not None:
            snapshot = model.envs.snapshot()
            if snapshot is not None:
                archive.writestr(ENVS_MEMBER, snapshot)
    write_atomically(path, buffer.getvalue())
    return path


def _load_arrays(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def load(cls: type[BOAC], path: str | os.PathLike[str], env: Any, kwargs: dict) -> BOAC:
    """Read a file of :func:`save` into a new ``cls`` agent (see ``BOAC.load``)."""
    from .config import BOACConfig

    path, metadata, members = read_archive(path, MODEL_FORMAT, (MODEL_VERSION,))
    try:
        config = BOACConfig.from_dict(json.loads(members["config.json"]))
        source = env_source(metadata, env, path, "BOAC")
        model = cls(source, config=config, **kwargs)
        if model.obs_dim != metadata["obs_dim"] or model.action_dim != len(metadata["action_low"]):
            raise CorruptRunError(
                f"{path}: the model expects {metadata['obs_dim']} observations and "
                f"{len(metadata['action_low'])} actions; the environment has "
                f"{model.obs_dim} and {model.action_dim}"
            )
        for folder, network in _networks(model).items():
            network.net = FactorGraphNet.from_bytes(members[f"{folder}/net.npz"], folder)
            network.load_state_arrays(
                metadata["sites"][folder], _load_arrays(members[f"{folder}/sites.npz"])
            )
        model.target_critics = [
            FactorGraphNet.from_bytes(members[f"target{j}/net.npz"], f"target{j}")
            for j in range(config.n_critics)
        ]
        replay = _load_arrays(members["replay.npz"])
        model.buffer.load_state_arrays(replay)
        model.nstep.load_state_arrays(replay)
        for name, state in metadata["rng_states"].items():
            getattr(model, name).bit_generator.state = state
        model.num_timesteps = int(metadata["num_timesteps"])
        model.num_updates = int(metadata["num_updates"])
        model.blocks_trained = int(metadata["blocks_trained"])
        model.skipped_updates = int(metadata["skipped_updates"])
        model._curve = LearningCurve.from_values(
            metadata["curve_start"],
            np.load(io.BytesIO(members["curve.npy"]), allow_pickle=False),
            config.curve_weight,
        )
        episodes = np.load(io.BytesIO(members["episodes.npy"]), allow_pickle=False)
        model.episodes = [(int(s), float(r), int(n)) for s, r, n in episodes]
    except CorruptRunError:
        raise
    except (KeyError, TypeError, ValueError, EOFError, OSError) as error:
        raise CorruptRunError(
            f"{path}: not a readable BOAC model file (truncated or damaged?): {error!r}"
        ) from error
    if ENVS_MEMBER in members:
        model.envs = restore_envs(members[ENVS_MEMBER], model, 0.0, path)
    return model

"""Every random stream of a BA2C run, derived from the run's seed in one place.

A run's integer ``seed`` is the entropy of a :class:`numpy.random.SeedSequence`; each
stream is the child of that sequence with a fixed spawn key (the stream's index in
:data:`STREAMS`, then sub-keys), which is what ``SeedSequence.spawn`` would produce, but
stateless, so a stream can be rebuilt on its own (after ``load``, or for env ``i`` of a
restart). Children of different seeds are statistically independent, and the 64-bit seeds
drawn from them for the environments practically never coincide (two runs share an env
seed with probability about ``(N_envs * restarts)^2 / 2^64``), so the paper's
"5 independent agents" are independent: seed 0 and seed 1 start from different episodes in
every environment, where ``seed + i`` shared 255 of 256 environment seeds.

The streams:

- ``actor``, ``critic``: the approximators' initialisation and internal randomness (FG-BNN
  prior means and example orders, torch initial weights, IVON's posterior samples);
- ``exploration``: the action noise of training (docs/algorithm.md §2.3, step 2);
- ``environments``: the reset seed of env ``i`` at the start (and at each restart) of the
  batch, keyed by ``(restart, i)``; the restart number is the count of updates done when
  the environments were started, so a continued run does not replay its first episodes;
- ``pre_execution``: the seed of env ``i``'s action space for its random pre-execution
  actions, keyed the same way;
- ``p_reset``: the random resets of step 9;
- ``evaluation``: actions sampled by ``predict(deterministic=False)`` without an explicit
  ``rng``, so that evaluating a model never moves the training streams;
- ``replay``: which buffered block an off-policy update trains (BOAC).
"""

from __future__ import annotations

import numpy as np

#: The named streams, in spawn-key order (never reorder: it would change every run).
STREAMS = (
    "actor",
    "critic",
    "exploration",
    "environments",
    "pre_execution",
    "p_reset",
    "evaluation",
    "replay",
)


def stream(seed: int, name: str, *keys: int) -> np.random.SeedSequence:
    """The seed sequence of stream ``name`` of the run seeded ``seed`` (sub-keyed by ``keys``)."""
    if name not in STREAMS:
        raise ValueError(f"unknown random stream {name!r}; the streams are {STREAMS}")
    return np.random.SeedSequence(int(seed), spawn_key=(STREAMS.index(name), *map(int, keys)))


def generator(seed: int, name: str, *keys: int) -> np.random.Generator:
    """A fresh generator of stream ``name``."""
    return np.random.Generator(np.random.PCG64(stream(seed, name, *keys)))


def integer_seed(seed: int, name: str, *keys: int) -> int:
    """A 64-bit integer seed from stream ``name``, for code that takes an int (Gymnasium's
    ``reset(seed=...)``, ``torch.manual_seed``, ``FactorGraphNet(seed=...)``)."""
    return int(stream(seed, name, *keys).generate_state(1, dtype=np.uint64)[0])


def env_seeds(seed: int, n_envs: int, restart: int = 0) -> list[int]:
    """Reset seed of each of the ``n_envs`` environments at start number ``restart``."""
    return [integer_seed(seed, "environments", restart, i) for i in range(n_envs)]


def pre_execution_seeds(seed: int, n_envs: int, restart: int = 0) -> list[int]:
    """Action-space seed of each environment's pre-execution at start number ``restart``."""
    return [integer_seed(seed, "pre_execution", restart, i) for i in range(n_envs)]

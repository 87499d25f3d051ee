"""Writes the saved-model fixtures of ``tests/agent/test_persistence.py``.

Run once with the ba2c that wrote model format version 2 (commit 57d8484, before the
persistence module): ``PYTHONPATH=src python tests/agent/data/make_old_models.py``. The
files are committed; running this with a newer ba2c would write the newer format.

- ``model_v2.zip``: FG actor and critic, a checkpoint (environment state included) of a
  4-env Pendulum run after 2 updates.
- ``model_v2_torch_ivon.zip``: torch actor, IVON critic, the same run, no environment state.
- ``model_v2_expected.npz``: what that ba2c computed from them: deterministic actions and
  critic predictions on fixed observations, and the curve after 2 more updates of the
  loaded checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ba2c import BA2C

HERE = Path(__file__).resolve().parent
SMALL = {"n_envs": 4, "pre_execution_factor": 1, "hidden_sizes": (8,), "seed": 7}
OBS = np.random.default_rng(0).normal(size=(6, 3))


def main() -> None:
    expected = {"obs": OBS}
    for name, options in (
        ("model_v2", {}),
        ("model_v2_torch_ivon", {"actor": "torch", "critic": "ivon"}),
    ):
        model = BA2C("Pendulum-v1", **SMALL, **options).learn(4 * 2)
        model.save(HERE / f"{name}.zip", include_envs=not options)
        loaded = BA2C.load(HERE / f"{name}.zip")
        expected[f"{name}/action"] = loaded.predict(OBS, deterministic=True)[0]
        expected[f"{name}/value"] = np.stack(loaded.critic.predict(OBS))
        loaded.learn(4 * 2)
        expected[f"{name}/continued_curve"] = loaded.curve
        model.close()
        loaded.close()
    np.savez(HERE / "model_v2_expected.npz", **expected)


if __name__ == "__main__":
    main()

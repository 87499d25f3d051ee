"""Ray RLlib PPO (new API stack, PyTorch) with the paper's settings and learning curve.

The paper (§5.4) runs RLlib's PPO in its PyTorch configuration with the library's defaults,
except gamma 0.9 and batch size 256. RLlib's batch size is ``train_batch_size_per_learner``
(env steps per training iteration); its minibatch size, epochs, learning rate and network
keep RLlib's defaults.

Sampling happens in this process (``num_env_runners=0``) and learning too
(``num_learners=0``), so a wrapper around the single environment sees every reward in env
order and feeds the curve (docs/algorithm.md §3.3).
"""

from __future__ import annotations

import itertools
from typing import Any

from .common import PAPER_PPO_SETTINGS, BaselineResult, RewardTape, prepare_import

prepare_import("rllib")
try:
    import gymnasium as gym
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError("the RLlib baseline needs Ray RLlib: pip install 'ba2c[rllib]'") from error

#: Name under which the recording environment is registered with RLlib.
RECORDING_ENV = "ba2c-recorded-env"
#: Open tapes by token: RLlib builds the environment from a (pickled) config, so the wrapper
#: finds its tape through this module rather than through a captured object.
_TAPES: dict[int, RewardTape] = {}
_tokens = itertools.count()


class _RecordedEnv(gym.Wrapper):
    """Passes every reward of the wrapped environment to the tape named in its config."""

    def __init__(self, env_id: str, token: int) -> None:
        super().__init__(gym.make(env_id))
        self._tape = _TAPES[token]

    def step(self, action: Any):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._tape.record(float(reward), bool(terminated or truncated))
        return observation, reward, terminated, truncated, info


def _make_recorded_env(config: dict) -> gym.Env:
    return _RecordedEnv(config["env_id"], config["token"])


def run_rllib_ppo(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """RLlib PPO on one ``env_id`` environment for ``steps`` env steps, one torch thread.

    ``settings`` override the paper's (``gamma`` 0.9, ``batch_size`` 256 =
    ``train_batch_size_per_learner``); other keys go to ``PPOConfig.training``.
    """
    import torch

    torch.set_num_threads(1)
    options = {**PAPER_PPO_SETTINGS, **settings}
    training = dict(options)
    batch_size = training.pop("batch_size")  # an explicit RLlib name wins over the alias
    training.setdefault("train_batch_size_per_learner", batch_size)
    token = next(_tokens)
    tape = _TAPES[token] = RewardTape(env_id)
    started_ray = not ray.is_initialized()
    if started_ray:
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False)
    register_env(RECORDING_ENV, _make_recorded_env)
    config = (
        PPOConfig()
        .framework("torch")
        .environment(RECORDING_ENV, env_config={"env_id": env_id, "token": token})
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(**training)
        .debugging(seed=seed, log_level="ERROR")
    )
    algorithm = config.build_algo()
    try:
        while tape.steps < steps:
            before = tape.steps
            algorithm.train()
            if tape.steps == before:
                raise RuntimeError(
                    "RLlib sampled no steps through the recording wrapper: "
                    "its env runner must run in this process"
                )
    finally:
        algorithm.stop()
        del _TAPES[token]
        if started_ray:
            ray.shutdown()
    return tape.result(
        steps,
        {
            "library": "ray[rllib]",
            "version": ray.__version__,
            "api_stack": "new",
            "framework": "torch",
            **options,
        },
    )

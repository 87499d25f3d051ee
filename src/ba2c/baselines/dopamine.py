"""Dopamine PPO (JAX) with the paper's settings and the paper's learning curve.

Dopamine's PPO agent is configured by gin. Its standard configuration is the library's
``jax/agents/ppo/configs/ppo.gin`` (not shipped in the wheel, so its values are bound here
one by one: 2x64 tanh actor-critic, Adam 3e-4 with eps 1e-5 annealed over 160k gradient
steps, 2048-step rollouts, 10 epochs, GAE 0.95, clip 0.2, a 2048-transition buffer), plus
its PPO preprocessing of the environment (actions clipped, observations normalised and
clipped to +-10, rewards normalised and clipped to +-10). The paper (§5.4) changes gamma to
0.9 and the batch size (``PPOAgent.batch_size``, the minibatch) to 256.

This module drives the agent's own episode interface (``begin_episode``, ``step``,
``end_episode``) on a Gymnasium environment with its time limit, as for the other
libraries, and records the raw rewards before any preprocessing for the curve (spec §2).
"""

from __future__ import annotations

from importlib.metadata import version

import numpy as np

from .common import PAPER_PPO_SETTINGS, BaselineResult, RewardTape, prepare_import

prepare_import("dopamine")
try:
    import gin
    import gymnasium as gym
    import jax
    from dopamine.jax.agents.ppo import ppo_agent
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError("the Dopamine baseline needs dopamine-rl with its JAX pins: run "
                      "'./scripts/setup.sh --baselines'") from error

#: Dopamine's standard PPO configuration (its ppo.gin), gamma and batch size aside.
STANDARD_BINDINGS: dict[str, object] = {
    "PPOAgent.num_layers": 2,
    "PPOAgent.hidden_units": 64,
    "PPOAgent.activation": "tanh",
    "PPOAgent.update_period": 2048,
    "PPOAgent.optimizer": "adam",
    "PPOAgent.max_gradient_norm": 0.5,
    "PPOAgent.num_epochs": 10,
    "PPOAgent.lambda_": 0.95,
    "PPOAgent.epsilon": 0.2,
    "PPOAgent.vf_coefficient": 0.5,
    "PPOAgent.entropy_coefficient": 0.0,
    "PPOAgent.clip_critic_loss": True,
    "create_optimizer.learning_rate": 3e-4,
    "create_optimizer.eps": 1e-5,
    "create_optimizer.anneal_learning_rate": True,
    "create_optimizer.anneal_steps": 160_000,
    "ReplayBuffer.max_capacity": 2048,
    "ReplayBuffer.batch_size": 2048,
}
#: Bound limit of the preprocessing's observation and reward clipping (ppo.gin).
PREPROCESSING_CLIP = 10.0


class _RecordRewards(gym.Wrapper):
    """Records the environment's raw rewards on the tape, below any preprocessing."""

    def __init__(self, env: gym.Env, tape: RewardTape) -> None:
        super().__init__(env)
        self._tape = tape

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._tape.record(float(reward), bool(terminated or truncated))
        return observation, reward, terminated, truncated, info


def _preprocessed_env(env_id: str, tape: RewardTape, gamma: float) -> gym.Env:
    """``env_id`` with the recorder inside and Dopamine's PPO preprocessing outside."""
    from gymnasium import wrappers

    base = gym.make(env_id)
    if not isinstance(base.action_space, gym.spaces.Box):
        base.close()
        raise ValueError(f"Dopamine's PPO agent needs a continuous (Box) action space; "
                         f"{env_id} has {base.action_space}")
    env = _RecordRewards(base, tape)
    env = wrappers.ClipAction(env)
    env = wrappers.NormalizeObservation(env)
    env = wrappers.TransformObservation(
        env, lambda obs: np.clip(obs, -PREPROCESSING_CLIP, PREPROCESSING_CLIP),
        env.observation_space)
    env = wrappers.NormalizeReward(env, gamma=gamma)
    return wrappers.TransformReward(
        env, lambda reward: float(np.clip(reward, -PREPROCESSING_CLIP, PREPROCESSING_CLIP)))


def run_dopamine_ppo(env_id: str, steps: int, seed: int, **settings) -> BaselineResult:
    """Dopamine's PPO agent on one ``env_id`` environment for ``steps`` env steps.

    ``settings`` override the paper's (``gamma`` 0.9, ``batch_size`` 256); other keys are
    gin bindings such as ``{"PPOAgent.num_epochs": 5}``.
    """
    options = {**PAPER_PPO_SETTINGS, **settings}
    gamma = float(options["gamma"])
    bindings = {**STANDARD_BINDINGS, "PPOAgent.gamma": gamma,
                "PPOAgent.batch_size": int(options["batch_size"]), "PPOAgent.seed": seed,
                **{key: value for key, value in options.items()
                   if key not in PAPER_PPO_SETTINGS}}
    tape = RewardTape(env_id)
    env = _preprocessed_env(env_id, tape, gamma)
    space = env.unwrapped.action_space  # ClipAction widens the wrapper's space to +-inf
    gin.clear_config()
    try:
        for name, value in bindings.items():
            gin.bind_parameter(name, value)
        agent = ppo_agent.PPOAgent(action_shape=space.shape,
                                   observation_shape=env.observation_space.shape,
                                   action_limits=(space.low, space.high))
        observation, _ = env.reset(seed=seed)
        space.seed(seed)
        action = agent.begin_episode(observation)
        while tape.steps < steps:
            observation, reward, terminated, truncated, _ = env.step(np.asarray(action))
            if terminated or truncated:
                agent.end_episode(float(reward), bool(terminated))
                observation, _ = env.reset()
                action = agent.begin_episode(observation)
            else:
                action = agent.step(float(reward), observation)
    finally:
        gin.clear_config()
        env.close()
    return tape.result(steps, {"library": "dopamine-rl", "version": version("dopamine-rl"),
                               "jax": jax.__version__, **options})

"""Dopamine PPO (JAX) with the paper's settings and the paper's learning curve.

Dopamine's PPO agent is configured by gin. The paper (§5.4) runs every library with its
defaults except gamma 0.9 and batch size 256 (``PPOAgent.batch_size``, the minibatch), so
the default ``configuration="defaults"`` binds only those two, the seed, and what the agent
cannot run without: its ``ReplayBuffer`` holds one rollout (``max_capacity`` and
``batch_size`` = ``PPOAgent.update_period``, 2048). Everything else keeps the values in
Dopamine's code: a 2x64 tanh actor-critic, 10 epochs, GAE 0.95, clip 0.2, and Adam as
``create_optimizer`` makes it (learning rate 6.25e-5, eps 1.5e-4), on the raw environment.

``configuration="ppo.gin"`` uses instead the library's MuJoCo PPO file
(``jax/agents/ppo/configs/ppo.gin``, not shipped in the wheel, so its values are bound here):
Adam 3e-4 with eps 1e-5 annealed over 160k gradient steps, and its PPO preprocessing
(actions clipped, observations normalised and clipped to +-10, rewards normalised and
clipped to +-10); gamma and batch size are still the paper's.

This module drives the agent's own episode interface (``begin_episode``, ``step``,
``end_episode``) on a Gymnasium environment with its time limit, as for the other
libraries, and records the raw rewards before any preprocessing for the curve
(docs/algorithm.md §3.3).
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
    raise ImportError(
        "the Dopamine baseline needs dopamine-rl with its JAX pins: run "
        "'./scripts/setup.sh --baselines'"
    ) from error

#: Rollout length of Dopamine's PPO agent (``PPOAgent.update_period``, its default).
ROLLOUT = 2048
#: What the agent needs bound to run at all: a buffer that holds exactly one rollout.
REQUIRED_BINDINGS: dict[str, object] = {
    "ReplayBuffer.max_capacity": ROLLOUT,
    "ReplayBuffer.batch_size": ROLLOUT,
}
#: Dopamine's MuJoCo PPO configuration (its ppo.gin), gamma and batch size aside.
PPO_GIN_BINDINGS: dict[str, object] = {
    "PPOAgent.num_layers": 2,
    "PPOAgent.hidden_units": 64,
    "PPOAgent.activation": "tanh",
    "PPOAgent.update_period": ROLLOUT,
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
    **REQUIRED_BINDINGS,
}
#: ``configuration`` name -> (gin bindings, whether the environment gets PPO preprocessing).
CONFIGURATIONS: dict[str, tuple[dict[str, object], bool]] = {
    "defaults": (REQUIRED_BINDINGS, False),
    "ppo.gin": (PPO_GIN_BINDINGS, True),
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


def _make_env(env_id: str, tape: RewardTape, gamma: float, preprocessing: bool) -> gym.Env:
    """``env_id`` with the recorder inside and, if asked, Dopamine's PPO preprocessing
    outside."""
    from gymnasium import wrappers

    base = gym.make(env_id)
    if not isinstance(base.action_space, gym.spaces.Box):
        base.close()
        raise ValueError(
            f"Dopamine's PPO agent needs a continuous (Box) action space; "
            f"{env_id} has {base.action_space}"
        )
    env = _RecordRewards(base, tape)
    if not preprocessing:
        return env
    env = wrappers.ClipAction(env)
    env = wrappers.NormalizeObservation(env)
    env = wrappers.TransformObservation(
        env,
        lambda obs: np.clip(obs, -PREPROCESSING_CLIP, PREPROCESSING_CLIP),
        env.observation_space,
    )
    env = wrappers.NormalizeReward(env, gamma=gamma)
    return wrappers.TransformReward(
        env, lambda reward: float(np.clip(reward, -PREPROCESSING_CLIP, PREPROCESSING_CLIP))
    )


def run_dopamine_ppo(
    env_id: str, steps: int, seed: int, configuration: str = "defaults", **settings
) -> BaselineResult:
    """Dopamine's PPO agent on one ``env_id`` environment for ``steps`` env steps.

    ``configuration`` is ``"defaults"`` (the paper's reading: library defaults) or
    ``"ppo.gin"`` (Dopamine's MuJoCo PPO file and preprocessing). ``settings`` override the
    paper's ``gamma`` 0.9 and ``batch_size`` 256; other keys are gin bindings such as
    ``{"PPOAgent.num_epochs": 5}``.
    """
    if configuration not in CONFIGURATIONS:
        raise ValueError(
            f"unknown Dopamine configuration {configuration!r}; choose one of "
            f"{', '.join(CONFIGURATIONS)}"
        )
    base_bindings, preprocessing = CONFIGURATIONS[configuration]
    options = {**PAPER_PPO_SETTINGS, **settings}
    gamma = float(options["gamma"])
    bindings = {
        **base_bindings,
        "PPOAgent.gamma": gamma,
        "PPOAgent.batch_size": int(options["batch_size"]),
        "PPOAgent.seed": seed,
        **{key: value for key, value in options.items() if key not in PAPER_PPO_SETTINGS},
    }
    tape = RewardTape(env_id)
    env = _make_env(env_id, tape, gamma, preprocessing)
    space = env.unwrapped.action_space  # ClipAction widens the wrapper's space to +-inf
    gin.clear_config()
    try:
        for name, value in bindings.items():
            gin.bind_parameter(name, value)
        agent = ppo_agent.PPOAgent(
            action_shape=space.shape,
            observation_shape=env.observation_space.shape,
            action_limits=(space.low, space.high),
        )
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
    return tape.result(
        steps,
        {
            "library": "dopamine-rl",
            "version": version("dopamine-rl"),
            "jax": jax.__version__,
            "configuration": configuration,
            **options,
        },
    )

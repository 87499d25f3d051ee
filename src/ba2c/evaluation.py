"""Using a trained run: episode returns of its policies (``ba2c eval``) and videos of it
(``ba2c render``). Both read the model of a run folder through :mod:`ba2c.run_folder`, with
the class of the algorithm that wrote it (BA2C or BOAC, told by the file's format)."""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

import numpy as np

from . import run_folder as rf
from .agent.env_source import make_env
from .agent.persistence import model_file
from .algorithms import load_model, of_model_file
from .errors import UsageError
from .files import atomic_path


def _require_positive(**values: int) -> None:
    """Counts given on the command line must be >= 1 (the error names the flag)."""
    for name, value in values.items():
        if value < 1:
            raise UsageError(f"--{name.replace('_', '-')} {value}: must be >= 1")


def _require_seed(seed: int) -> None:
    """A seed of the episodes is an int >= 0 (NumPy's and Gymnasium's seeds are)."""
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise UsageError(f"--seed {seed}: must be an integer >= 0")


def run_episodes(
    model,
    env,
    episodes: int,
    seed: int,
    deterministic: bool,
    frames: list | None = None,
    max_steps: int | None = None,
) -> list[float]:
    """Returns of ``episodes`` full episodes of ``model`` in ``env`` (episode ``i`` reset
    with seed ``seed + i``); ``frames`` collects ``env.render()`` after every step, and
    ``max_steps`` cuts each episode."""
    rng = np.random.default_rng(seed)
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, done, steps = 0.0, False, 0
        while not done:
            action, _ = model.predict(obs, deterministic=deterministic, rng=rng)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated or (max_steps is not None and steps >= max_steps)
            if frames is not None:
                frames.append(env.render())
        returns.append(total)
    return returns


def evaluate(run: str, episodes: int = 10, seed: int = 12345) -> dict[str, np.ndarray]:
    """Returns of ``episodes`` episodes of the deterministic (mean) and of the stochastic
    (exploration) policy of the run folder (or model file) ``run``; prints mean, std, min
    and max of each."""
    _require_positive(episodes=episodes)
    _require_seed(seed)
    path = model_file(run)
    algorithm = of_model_file(path)
    model = algorithm.model_class.load(path)
    env = make_env(model.env_source)
    print(
        f"{model.env_id}: {episodes} episodes per policy "
        f"({algorithm.title} model trained for {model.num_timesteps:,} steps)"
    )
    results = {}
    try:
        for label, deterministic in (("deterministic", True), ("stochastic", False)):
            returns = np.array(run_episodes(model, env, episodes, seed, deterministic))
            results[label] = returns
            print(
                f"  {label:<13} return {returns.mean():10.2f} +- {returns.std():.2f} "
                f"(min {returns.min():.2f}, max {returns.max():.2f})"
            )
    finally:
        env.close()
    return results


#: The values of ``MUJOCO_GL`` MuJoCo knows (``egl``: headless, the default here).
MUJOCO_BACKENDS = ("egl", "osmesa", "glfw")


def _first_frame(env, env_id: str, seed: int) -> None:
    """Render one frame before the episodes, so that a rendering backend that cannot work
    here (``MUJOCO_GL=osmesa`` without OSMesa, ``glfw`` without a display) is one error
    naming ``MUJOCO_GL`` and the fix, not a traceback from OpenGL."""
    env.reset(seed=seed)
    try:
        with warnings.catch_warnings(record=True) as caught:  # the backend's, if it fails
            warnings.simplefilter("always")
            frame = env.render()
        for warning in caught:
            warnings.warn_explicit(
                warning.message, warning.category, warning.filename, warning.lineno
            )
    except Exception as error:
        if "mujoco" not in str(getattr(env.unwrapped.spec, "entry_point", "")):
            raise
        _quiet_broken_viewers()
        backend = os.environ.get("MUJOCO_GL", "")
        reason = " ".join(str(error).split()) or type(error).__name__
        raise UsageError(
            f"{env_id} cannot be rendered with MUJOCO_GL={backend} on this machine "
            f"({type(error).__name__}: {reason[:300]}); use MUJOCO_GL=egl (headless, the "
            "default), or install what that backend needs (osmesa: the OSMesa library, "
            "e.g. libosmesa6; glfw: a display)"
        ) from None
    if frame is None:
        raise UsageError(f"{env_id} renders no frames (render_mode='rgb_array' gave None)")


def _quiet_broken_viewers() -> None:
    """A MuJoCo viewer whose OpenGL context failed to start raises again in its
    ``__del__``; those second errors of the same failure are not printed."""
    previous = sys.unraisablehook

    def hook(unraisable) -> None:
        module = type(unraisable.object).__module__ if unraisable.object is not None else ""
        owner = getattr(unraisable.object, "__module__", "") or module
        if "mujoco" in str(owner) or "mujoco" in str(unraisable.object):
            return
        previous(unraisable)

    sys.unraisablehook = hook


def render(
    run: str,
    out: str,
    episodes: int = 1,
    max_steps: int = 1000,
    fps: int = 30,
    seed: int = 0,
    stochastic: bool = False,
) -> list[float]:
    """Write a video (``.mp4`` or ``.gif``) of ``episodes`` episodes of the run's policy
    (the mean, or sampled with ``stochastic``), headless; returns the episode returns."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    backend = os.environ["MUJOCO_GL"]
    if backend.lower() not in MUJOCO_BACKENDS:
        raise UsageError(
            f"MUJOCO_GL={backend}: MuJoCo renders with {', '.join(MUJOCO_BACKENDS)}; "
            "headless, use MUJOCO_GL=egl (the default when it is not set)"
        )
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")  # headless: no ALSA messages
    path = Path(out)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise UsageError(f"--out {path}: the file must end in .mp4 or .gif")
    _require_positive(episodes=episodes, max_steps=max_steps, fps=fps)
    _require_seed(seed)
    rf.require_writable(path.parent, "--out", out)
    model = load_model(model_file(run))
    if model.env_id is None:
        raise UsageError(
            "this run was trained on an environment factory; render it from "
            "Python with the same factory"
        )
    env = make_env(model.env_id, render_mode="rgb_array")
    frames: list = []
    try:
        _first_frame(env, model.env_id, seed)
        returns = run_episodes(model, env, episodes, seed, not stochastic, frames, max_steps)
    finally:
        env.close()
    import imageio.v2 as imageio

    with atomic_path(path) as temp:
        if path.suffix.lower() == ".gif":
            imageio.mimsave(temp, frames, duration=1000 / fps, loop=0)
        else:
            imageio.mimsave(temp, frames, fps=fps, macro_block_size=1)
    print(
        f"Wrote {path}: {len(frames)} frames, episode returns "
        + ", ".join(f"{r:.2f}" for r in returns)
    )
    return returns

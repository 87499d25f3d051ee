"""Evaluating and rendering a trained run."""

from __future__ import annotations

import numpy as np
import pytest

from ba2c.evaluation import evaluate, render, run_episodes
from ba2c.training import TrainOptions, train


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    assert (
        train(
            TrainOptions(
                config_changes={"n_envs": 4, "pre_execution_factor": 1},
                steps=8,
                name="e",
                runs_dir=str(runs),
                tensorboard=False,
                progress=False,
            )
        )
        == 0
    )
    return runs / "e"


def test_evaluate_returns_both_policies_and_is_seeded(folder, capsys):
    first = evaluate(str(folder), episodes=2, seed=7)
    again = evaluate(str(folder / "model.zip"), episodes=2, seed=7)
    assert set(first) == {"deterministic", "stochastic"}
    for label, returns in first.items():
        assert returns.shape == (2,) and np.all(returns < 0)  # Pendulum's rewards are <= 0
        np.testing.assert_array_equal(returns, again[label])
    assert "deterministic" in capsys.readouterr().out


def test_run_episodes_cuts_at_max_steps_and_collects_frames(folder):
    from ba2c import BA2C
    from ba2c.agent.envs import make_env

    model = BA2C.load(folder / "model.zip")
    env = make_env("Pendulum-v1", render_mode="rgb_array")
    frames: list = []
    returns = run_episodes(model, env, 2, 0, True, frames, max_steps=5)
    env.close()
    assert len(returns) == 2 and len(frames) == 10 and frames[0].ndim == 3


def test_render_checks_its_arguments_first(folder, tmp_path):
    with pytest.raises(ValueError, match=r"--out .*x\.avi: the file must end in \.mp4 or"):
        render(str(folder), str(tmp_path / "x.avi"))
    with pytest.raises(ValueError, match="--max-steps 0: must be >= 1"):
        render(str(folder), str(tmp_path / "x.gif"), max_steps=0)
    returns = render(str(folder), str(tmp_path / "x.gif"), max_steps=4)
    assert len(returns) == 1 and (tmp_path / "x.gif").stat().st_size > 0

"""The learning-curve figures: the report's panels and a single run's curve."""

from __future__ import annotations

import numpy as np

from ba2c.plots import (
    PAPER_COLOURS,
    _seed_counts,
    colour_of,
    distinct_colours,
    plot_experiment,
    plot_run,
)


def test_paper_colours_by_configuration():
    assert colour_of("x", "sb3", {}, 0) == PAPER_COLOURS["sb3"]
    assert colour_of("x", "sb3_sac", {}, 0) == PAPER_COLOURS["sb3_sac"] != PAPER_COLOURS["sb3"]
    assert colour_of("x", "ba2c", {}, 0) == PAPER_COLOURS["ba2c"]
    assert colour_of("x", "ba2c", {"actor": "torch", "critic": "torch"}, 0) == "#2ca02c"
    assert colour_of("x", "ba2c", {"actor": "ivon", "critic": "ivon"}, 0) == "#17becf"
    assert colour_of("x", "ba2c", {"ignore_std": True}, 0) == PAPER_COLOURS["sb3"]
    assert colour_of("a", "ba2c", {"alpha": 0.1}, 0) != colour_of("b", "ba2c", {"alpha": 0.2}, 1)
    boac = colour_of("x", "boac", {}, 0)
    assert boac == PAPER_COLOURS["boac"]
    assert boac not in {colour for name, colour in PAPER_COLOURS.items() if name != "boac"}
    assert colour_of("a", "boac", {"alpha": 0.1}, 0) != colour_of("b", "boac", {"alpha": 0.2}, 1)


def test_experiment_figure_as_png_and_pdf(tmp_path):
    curves = np.cumsum(np.random.default_rng(0).normal(size=(3, 5000)), axis=1)
    panels = {
        env: [
            {"label": "BA2C", "curves": curves, "colour": "#1f77b4"},
            {"label": "one seed", "curves": curves[:1], "colour": "#d62728"},
        ]
        for env in ("Pendulum-v1", "Swimmer-v5")
    }
    paths = plot_experiment("title", panels, tmp_path / "fig")
    assert [p.name for p in paths] == ["fig.png", "fig.pdf"]
    assert paths[0].read_bytes()[:4] == b"\x89PNG" and paths[1].read_bytes()[:4] == b"%PDF"
    assert not list(tmp_path.glob(".*tmp*"))
    # no creation date in the PDF: redrawn from the same runs, a figure is the same file
    assert b"/CreationDate" not in paths[1].read_bytes()
    again = plot_experiment("title", panels, tmp_path / "again")
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in paths]


def test_run_figure(tmp_path):
    path = plot_run(np.linspace(-7.0, -2.0, 300), "one run", tmp_path / "curve.png")
    assert path.stat().st_size > 5000 and path.read_bytes()[:4] == b"\x89PNG"


def test_every_label_of_a_figure_gets_its_own_colour():
    # nine learning rates of the PyTorch pair all have the paper's green
    colours = [
        colour_of(f"lr {i}", "ba2c", {"actor": "torch", "critic": "torch"}, i) for i in range(9)
    ]
    assert len(set(colours)) == 1
    distinct = distinct_colours(colours)
    assert distinct[0] == PAPER_COLOURS["torch"] and len(set(distinct)) == 9
    # the paper's colours stay where they are not repeated
    assert distinct_colours(["#1f77b4", "#d62728"]) == ["#1f77b4", "#d62728"]


def test_each_panel_names_its_seed_counts():
    assert _seed_counts({"BA2C": 5, "SB3": 5}) == "n=5"
    assert _seed_counts({"BA2C": 5, "SB3": 5, "RLlib PPO": 2}) == "n=5; RLlib PPO n=2"

"""Plots like the paper's: per label the median curve over seeds and the min-max band.

Every learning-curve figure is drawn here: the report's (:func:`plot_experiment`) and a
single run's ``curve.png`` (:func:`plot_run`, one seed: the band is the curve itself).

Colours follow the paper: BA2C blue, SB3 red, RLlib yellow, Dopamine purple, PyTorch
networks green, IVON turquoise; beyond the paper, SB3's SAC dark red and BOAC (ba2c's
off-policy agent) black; other labels (ablations, BOAC with overrides) take the remaining
colours.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import atomic_path

PAPER_COLOURS = {
    "ba2c": "#1f77b4",
    "sb3": "#d62728",
    "rllib": "#e6b800",
    "dopamine": "#9467bd",
    "sb3_sac": "#800000",
    "boac": "#000000",
    "torch": "#2ca02c",
    "ivon": "#17becf",
}
OTHER_COLOURS = ("#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#393b79")


def colour_of(label: str, algorithm: str, overrides: dict, index: int) -> str:
    """The paper's colour for a configuration, else one of the remaining colours."""
    if algorithm == "boac":
        return OTHER_COLOURS[index % len(OTHER_COLOURS)] if overrides else PAPER_COLOURS["boac"]
    if algorithm != "ba2c":
        return PAPER_COLOURS[algorithm]
    actor, critic = overrides.get("actor", "fg"), overrides.get("critic", "fg")
    if actor == critic == "ivon":
        return PAPER_COLOURS["ivon"]
    if actor == critic == "torch":
        return PAPER_COLOURS["torch"]
    if not overrides:
        return PAPER_COLOURS["ba2c"]
    if overrides.get("ignore_std"):
        return PAPER_COLOURS["sb3"]
    return OTHER_COLOURS[index % len(OTHER_COLOURS)]


def _draw(
    axis, curves: np.ndarray, colour: str, label: str, steps: np.ndarray | None = None
) -> None:
    """The median over seeds of ``curves`` (seeds, points) and the min-max band;
    ``steps``: the env step of each point (default 1, 2, ...: one per step)."""
    steps = np.arange(1, curves.shape[1] + 1) if steps is None else np.asarray(steps)
    stride = max(1, len(steps) // 2000)  # keep files small; curves are smooth
    axis.plot(
        steps[::stride],
        np.median(curves, axis=0)[::stride],
        color=colour,
        label=label,
        linewidth=1.4,
        marker="o" if len(steps) <= 50 else None,
        markersize=3,
    )
    if len(curves) > 1:
        axis.fill_between(
            steps[::stride],
            curves.min(axis=0)[::stride],
            curves.max(axis=0)[::stride],
            color=colour,
            alpha=0.18,
            linewidth=0,
        )


def _label_axes(axis, ylabel: str = "learning curve", log_y: bool = False) -> None:
    axis.set_xlabel("environment steps")
    axis.set_ylabel(ylabel)
    if log_y:
        axis.set_yscale("log")
    axis.grid(alpha=0.3)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure, paths: list[Path], dpi: int) -> list[Path]:
    """Write ``figure`` to each path; a PDF without its creation date, so that a figure
    redrawn from the same runs is the same file (committed figures change only with
    their data)."""
    for path in paths:
        metadata = {"CreationDate": None} if path.suffix.lower() == ".pdf" else None
        with atomic_path(path) as temp:
            figure.savefig(temp, dpi=dpi, metadata=metadata)
    _pyplot().close(figure)
    return paths


def plot_run(
    curve: np.ndarray,
    title: str,
    path: Path,
    label: str = "BA2C",
    colour: str = PAPER_COLOURS["ba2c"],
) -> Path:
    """One run's learning curve (one value per env step) as ``path`` (PNG or PDF)."""
    figure, axis = _pyplot().subplots(figsize=(7, 4))
    _draw(axis, np.asarray(curve, dtype=np.float64)[None, :], colour, label)
    axis.set_title(title)
    _label_axes(axis)
    axis.legend()
    figure.tight_layout()
    return _save(figure, [path], dpi=120)[0]


def plot_experiment(
    title: str,
    panels: dict[str, list[dict]],
    out_base: Path,
    ylabel: str = "learning curve",
    log_y: bool = False,
) -> list[Path]:
    """One panel per environment; each entry of a panel is
    ``{"label", "curves" (seeds, points), "colour"}`` and optionally ``"steps"`` (the env
    step of each point; default one point per step). Writes PNG and PDF; returns paths.
    ``ylabel`` and ``log_y`` serve the metric figures (e.g. the critic's MSE, Fig. 10)."""
    plt = _pyplot()
    count = len(panels)
    columns = min(count, 4)
    rows = -(-count // columns)
    figure, axes = plt.subplots(
        rows, columns, figsize=(max(7.0, 4.6 * columns), 3.6 * rows), squeeze=False
    )
    for axis, (env, entries) in zip(axes.ravel(), panels.items(), strict=False):
        for entry in entries:
            _draw(
                axis,
                np.asarray(entry["curves"]),
                entry["colour"],
                f"{entry['label']} (n={len(entry['curves'])})",
                entry.get("steps"),
            )
        axis.set_title(env, fontsize=10)
        _label_axes(axis, ylabel, log_y)
    for axis in axes.ravel()[count:]:
        axis.set_visible(False)
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    columns_of_legend = 2 if count == 1 else min(4, len(labels))
    legend_rows = -(-len(labels) // columns_of_legend)
    figure.legend(
        handles, labels, loc="lower center", ncol=columns_of_legend, fontsize=8, frameon=False
    )
    figure.suptitle(title, fontsize=11)
    figure.tight_layout(rect=(0, 0.035 * legend_rows / rows + 0.02, 1, 0.95))
    return _save(figure, [out_base.with_suffix(suffix) for suffix in (".png", ".pdf")], dpi=130)

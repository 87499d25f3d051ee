"""Plots like the paper's: per label the median curve over seeds and the min-max band.

Every learning-curve figure is drawn here: the report's (:func:`plot_experiment`) and a
single run's ``curve.png`` (:func:`plot_run`, one seed: the band is the curve itself).

Colours follow the paper: BA2C blue, SB3 red, RLlib yellow, Dopamine purple, PyTorch
networks green, IVON turquoise; beyond the paper, SB3's SAC dark red and BOAC (ba2c's
off-policy agent) black; other labels (ablations, BOAC with overrides) take the remaining
colours.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from .files import atomic_path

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
#: Colours for labels whose configuration's colour another label of the figure already
#: has (a sweep of nine learning rates of one network): distinct hues first, then their
#: lighter and darker shades (matplotlib's tab20 and tab20b).
SPARE_COLOURS = (
    "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#393b79", "#9467bd", "#17becf",
    "#2ca02c", "#d62728", "#1f77b4", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5",
    "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5", "#637939", "#8c6d31", "#843c39", "#7b4173",
)  # fmt: skip
#: The y axis of the learning-curve figures: what the paper's curve is.
CURVE_YLABEL = "learning curve: smoothed reward per step"


def distinct_colours(colours: list[str]) -> list[str]:
    """``colours`` with every repeat after the first replaced by the first spare colour not
    yet used (:data:`SPARE_COLOURS`), so that each label of a figure has its own colour."""
    used: set[str] = set()
    out = []
    for colour in colours:
        if colour in used:
            colour = next((c for c in SPARE_COLOURS if c not in used and c not in colours), colour)
        used.add(colour)
        out.append(colour)
    return out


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
    axis,
    curves: np.ndarray,
    colour: str,
    label: str,
    steps: np.ndarray | None = None,
    emphasis: bool = False,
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
        linewidth=2.6 if emphasis else 1.4,
        zorder=3 if emphasis else 2,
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


def _label_axes(axis, ylabel: str = CURVE_YLABEL, log_y: bool = False) -> None:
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
    ylabel: str = CURVE_YLABEL,
    log_y: bool = False,
) -> list[Path]:
    """One panel per environment; each entry of a panel is
    ``{"label", "curves" (seeds, points), "colour"}`` and optionally ``"steps"`` (the env
    step of each point; default one point per step) and ``"default"`` (True: the paper's
    default of a sweep, drawn thicker and named so in the legend). Each panel's title gives
    its seed counts (one ``n`` when all its labels have the same, else each label's); the
    legend lies below the panels, clear of their axis labels; a long title is wrapped.
    Writes PNG and PDF; returns paths. ``ylabel`` and ``log_y`` serve the metric figures
    (e.g. the critic's MSE, Fig. 10)."""
    plt = _pyplot()
    count = len(panels)
    columns = min(count, 4)
    rows = -(-count // columns)
    width = max(7.0, 4.6 * columns)
    figure = plt.figure(figsize=(width, 3.7 * rows + 0.9), layout="constrained")
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False)).ravel()
    legend: dict[str, object] = {}
    for axis, (env, entries) in zip(axes, panels.items(), strict=False):
        counts = {}
        for entry in entries:
            name = entry["label"] + (" (paper's default)" if entry.get("default") else "")
            _draw(
                axis,
                np.asarray(entry["curves"]),
                entry["colour"],
                name,
                entry.get("steps"),
                bool(entry.get("default")),
            )
            counts[entry["label"]] = len(entry["curves"])
        for handle, name in zip(*axis.get_legend_handles_labels(), strict=True):
            legend.setdefault(name, handle)
        axis.set_title(f"{env} ({_seed_counts(counts)})", fontsize=9)
        _label_axes(axis, ylabel, log_y)
    for axis in axes[count:]:
        axis.set_visible(False)
    figure.legend(
        list(legend.values()),
        list(legend),
        loc="outside lower center",
        ncol=min(3 if count == 1 else 4, len(legend)),
        fontsize=8,
        frameon=False,
    )
    figure.suptitle(textwrap.fill(title, width=int(11 * width)), fontsize=11)
    return _save(figure, [out_base.with_suffix(suffix) for suffix in (".png", ".pdf")], dpi=130)


def _seed_counts(counts: dict[str, int]) -> str:
    """``"n=5"`` when every label of a panel has 5 seeds, else ``"n=5; RLlib PPO n=2"``
    (the most common count, then the labels with another)."""
    values = list(counts.values())
    common = max(set(values), key=values.count)
    others = [f"{label} n={n}" for label, n in counts.items() if n != common]
    return "; ".join([f"n={common}", *others])

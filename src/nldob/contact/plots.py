"""A figure of the events on the torque traces: one panel per joint, thresholds as a band, events shaded.

Drawn with matplotlib's Agg backend (no display) and saved atomically
(:func:`nldob.plots.save_figure`), so a failed plot leaves no file.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from nldob.contact.event import ContactEvent
from nldob.model import RobotModel
from nldob.plots import plot_format, save_figure
from nldob.typing import Matrix, Vector
from nldob.units import effort_units

#: Shading of each kind of event.
COLORS = {"contact": "tab:orange", "collision": "tab:red"}


def panel_labels(robot: RobotModel) -> list[str]:
    """Each joint panel's y label: the coordinate's name and its effort's unit (:func:`nldob.units.effort_units`)."""
    return [f"{name}\n[{unit}]" for name, unit in zip(robot.dof_names, effort_units(robot), strict=True)]


def plot_events(
    path: str | os.PathLike[str],
    robot: RobotModel,
    t: Vector,
    residual: Matrix,
    threshold: Matrix,
    events: Sequence[ContactEvent],
    title: str | None = None,
) -> Path:
    """Save the figure: each joint's residual, its threshold band ``±T`` and the events shaded and labelled.

    Args:
        path: The image file (PNG, or any extension matplotlib knows).
        robot: The robot (joint names and units).
        t: Sample times (N,).
        residual: External-torque estimate (N, nv).
        threshold: Contact threshold per sample (N, nv).
        events: The events to shade.
        title: Figure title.

    Returns:
        The path written.
    """
    plot_format(path)  # an unknown image format is refused before any drawing
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    ylabels = panel_labels(robot)
    n = len(ylabels)
    columns = 2 if n > 4 else 1
    rows = -(-n // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(7 * columns, 1.8 * rows + 1.2), sharex=True, squeeze=False)
    flat = axes.ravel(order="F")
    for j in range(n):
        ax = flat[j]
        ax.fill_between(t, -threshold[:, j], threshold[:, j], color="0.85", lw=0, label="contact threshold ±T")
        ax.plot(t, residual[:, j], color="tab:blue", lw=0.8, label="residual r (estimated external torque)")
        for event in events:
            ax.axvspan(event.start, event.end, color=COLORS[event.kind], alpha=0.3, lw=0)
        ax.set_ylabel(ylabels[j], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in flat[n:]:
        ax.set_visible(False)
    top = flat[0]
    for number, event in enumerate(events, start=1):
        force = f"{event.peak_force:.0f} N" if event.peak_force >= 10 else f"{event.peak_force:.2g} N"
        top.annotate(
            f"{number}: {event.link}, {force}",
            xy=(event.peak_time, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 2 + 9 * (number % 2)),
            textcoords="offset points",
            fontsize=7,
            ha="center",
            va="bottom",
            color=COLORS[event.kind],
        )
    handles, labels = top.get_legend_handles_labels()
    handles += [Patch(color=COLORS[kind], alpha=0.3) for kind in COLORS]
    labels += [f"{kind} event" for kind in COLORS]
    figure.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if columns == 2 and n % 2:
        axes[-2, 1].tick_params(labelbottom=True)
        axes[-2, 1].set_xlabel("t [s]")
    heading = f"{len(events)} event(s): contact links and peak forces labelled on the first panel"
    figure.suptitle((title + "\n" if title else "") + heading, fontsize=10)
    figure.tight_layout(rect=(0, 0.05, 1, 1))
    try:
        return save_figure(figure, path, dpi=110)
    finally:
        plt.close(figure)

"""Plots of an estimate: one panel per joint against time, and the wrench when there is one.

Figures are :class:`matplotlib.figure.Figure` objects drawn straight to files
(:func:`new_figure`): no pyplot, no display, and the caller's matplotlib
backend is left alone. They are saved atomically
(:func:`nldob.io.writers.atomic_path`), so a failed plot leaves no file.
matplotlib is imported by these functions, not with :mod:`nldob`: it is slower
to import than the rest of the library (``docs/architecture.md``; ``tests/test_layers.py``
keeps it out).

The conventions every figure of the package follows: a label with its unit on
each axis, tick labels on every panel (:func:`tick_labels_everywhere`, shared
axes included), legends outside the data, known values drawn over estimates.
:func:`shade_samples` shades the spans of flagged samples (a wrench damped near
a singularity; hatched: a force or moment axis the joints do not observe,
:attr:`nldob.Estimate.observable`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nldob import _checks
from nldob.estimation import Estimate
from nldob.exceptions import InvalidParameterError
from nldob.io.writers import Inputs, atomic_path
from nldob.typing import ArrayLike

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def new_figure(**options: Any) -> Figure:
    """A matplotlib figure that draws to files only; ``options`` go to :class:`matplotlib.figure.Figure`."""
    from matplotlib.figure import Figure

    return Figure(**options)


def save_figure(figure: Figure, path: str | os.PathLike[str], dpi: float, inputs: Inputs = ()) -> Path:
    """Save ``figure`` to ``path`` atomically (:func:`nldob.io.writers.atomic_path`, never over ``inputs``)."""
    with atomic_path(path, inputs) as temporary:
        figure.savefig(temporary, dpi=dpi, format=Path(path).suffix.lstrip(".").lower() or None)
    return Path(path)


def plot_format(path: str | os.PathLike[str]) -> str:
    """The image format of ``path`` by extension (``"png"``, ``"pdf"``, ``"svg"``...), or raise before any work."""
    from matplotlib.backend_bases import FigureCanvasBase

    suffix = Path(path).suffix.lower().lstrip(".")
    supported = FigureCanvasBase.get_supported_filetypes()
    if suffix not in supported:
        raise InvalidParameterError(f"cannot plot to {path}: use one of .{', .'.join(sorted(supported))}")
    return suffix


#: Colours of the x, y and z components of a wrench: RViz's axis colours.
AXIS_COLORS = {"x": "tab:red", "y": "tab:green", "z": "tab:blue"}
#: How samples whose wrench is damped near a singularity are shaded.
DAMPED_SHADING = {"color": "0.55", "alpha": 0.25, "lw": 0}
#: How samples with an axis the joints do not observe are shaded (the force or the moment panel).
UNOBSERVABLE_SHADING = {"facecolor": "none", "edgecolor": "tab:orange", "hatch": "//", "lw": 0}


def tick_labels_everywhere(axes: Any) -> None:
    """Show the tick labels of both axes on every panel, shared axes included (matplotlib hides inner ones)."""
    for ax in np.ravel(axes):
        ax.tick_params(labelbottom=True, labelleft=True)


def sample_runs(mask: ArrayLike) -> list[tuple[int, int]]:
    """The runs of consecutive true samples of ``mask``, as (first, last) indices."""
    flags = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist(), strict=True))


def shade_samples(
    ax: Any, t: ArrayLike, mask: ArrayLike, label: str | None = None, style: dict[str, Any] | None = None
) -> Any:
    """Shade the time spans of ``ax`` where ``mask`` is true (half a step beyond each end sample).

    ``style`` is :data:`DAMPED_SHADING` unless given; returns the first span (``None`` without any).
    """
    times = np.asarray(t, dtype=np.float64)
    half = 0.5 * float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    first_span = None
    for number, (first, last) in enumerate(sample_runs(mask)):
        span = ax.axvspan(
            times[first] - half, times[last] + half, **(style or DAMPED_SHADING), label=label if number == 0 else None
        )
        first_span = span if first_span is None else first_span
    return first_span


def plot_estimate(
    estimate: Estimate,
    path: str | os.PathLike[str],
    truth: ArrayLike | None = None,
    wrench_truth: ArrayLike | None = None,
    title: str | None = None,
    inputs: Inputs = (),
) -> Path:
    """Save :func:`estimate_figure` of the joint estimates (and the force and torque at the frame).

    Args:
        estimate: The estimate to draw.
        path: The image file (PNG, or any extension matplotlib knows).
        truth: Optional known external joint torques (N, nv), drawn dashed.
        wrench_truth: Optional known wrench (N, 6), drawn dashed.
        title: Optional figure title.
        inputs: Files that must not be overwritten (:func:`nldob.io.writers.check_output`).

    Returns:
        The path written.

    Raises:
        InvalidParameterError: An image format matplotlib cannot write.
        DimensionError: ``truth`` or ``wrench_truth`` not one row per sample.
    """
    plot_format(path)  # before any drawing
    figure = estimate_figure(estimate, truth, wrench_truth, title)
    return save_figure(figure, path, 110, inputs)


def estimate_figure(
    estimate: Estimate,
    truth: ArrayLike | None = None,
    wrench_truth: ArrayLike | None = None,
    title: str | None = None,
) -> Figure:
    """The figure of the joint estimates (and the force and torque at the frame).

    One panel per joint, labelled with its name and unit (N m, or N on linear joints, from
    ``estimate.effort_units``), and, with a frame, a force and a torque panel whose x, y, z
    components are red, green and blue; known values are drawn dashed on top, samples where the
    wrench is damped near a singularity (``estimate.singular``) are shaded, and those where an axis of
    the panel is not observable (``estimate.observable``) hatched. Every panel has its
    tick labels; the legend sits below the panels, clear of the data.

    Args:
        estimate: The estimate to draw.
        truth: Optional known external joint torques (N, nv), drawn dashed.
        wrench_truth: Optional known wrench (N, 6), drawn dashed.
        title: Optional figure title.

    Raises:
        DimensionError: ``truth`` or ``wrench_truth`` not one row per sample.
    """
    names = estimate.joint_names
    units = estimate.effort_units or ("N m or N",) * len(names)
    known = None if truth is None else _checks.samples("truth", truth, len(names), len(estimate.t))
    known_wrench = None if wrench_truth is None else _checks.samples("wrench_truth", wrench_truth, 6, len(estimate.t))
    panels = len(names) + (2 if estimate.wrench is not None else 0)
    columns = 2 if panels > 3 else 1
    rows = -(-panels // columns)
    figure = new_figure(figsize=(6.5 * columns, 2.1 * rows + 1.2), layout="constrained")
    axes = figure.subplots(rows, columns, sharex=True, squeeze=False)
    flat = axes.ravel()
    legend: dict[str, Any] = {}
    for j, (name, unit) in enumerate(zip(names, units, strict=True)):
        ax = flat[j]
        (legend["estimate"],) = ax.plot(estimate.t, estimate.external_effort[:, j], color="tab:purple", lw=1.0)
        if known is not None:
            (legend["known"],) = ax.plot(estimate.t, known[:, j], "k--", lw=1.0)
        ax.set_ylabel(f"{name}\n[{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    if estimate.wrench is not None:
        damped = estimate.singular if estimate.singular is not None and np.any(estimate.singular) else None
        for p, (start, unit, kind) in enumerate(((0, "N", "force"), (3, "N m", "torque"))):
            ax = flat[len(names) + p]
            if damped is not None:
                shade_samples(ax, estimate.t, damped)
            if estimate.observable is not None:
                unseen = ~np.asarray(estimate.observable, dtype=bool)[:, start : start + 3].all(axis=1)
                span = shade_samples(ax, estimate.t, unseen, style=UNOBSERVABLE_SHADING)
                if span is not None:
                    legend[f"{kind} not observable (columns observable.*)"] = span
            for i, (axis, color) in enumerate(AXIS_COLORS.items()):
                # x widest, z narrowest: components that coincide (a planar arm's) stay visible as stripes
                width = 1.8 - 0.5 * i
                (legend[f"force / torque {axis}"],) = ax.plot(
                    estimate.t, estimate.wrench[:, start + i], color=color, lw=width
                )
                if known_wrench is not None:
                    ax.plot(estimate.t, known_wrench[:, start + i], "--", color="k", lw=0.8, dashes=(3, 2))
            ax.set_ylabel(f"{kind} at {estimate.frame}\n[{unit}]", fontsize=8)
            ax.grid(alpha=0.3)
        if damped is not None:
            legend["wrench damped (near singular)"] = flat[len(names)].patches[0]  # the first span drawn there
    for ax in flat[panels:]:
        ax.set_visible(False)
    for ax in flat[:panels]:
        ax.set_xlabel("t [s]", fontsize=8)
    tick_labels_everywhere(flat[:panels])
    figure.legend(list(legend.values()), list(legend), loc="outside lower center", ncol=min(len(legend), 6), fontsize=8)
    heading = "estimated external joint torques" + (
        f" and the wrench at {estimate.frame}" if estimate.wrench is not None else ""
    )
    figure.suptitle((title + "\n" if title else "") + heading, fontsize=10)
    return figure

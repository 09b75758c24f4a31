"""The report's PNG figures, drawn with matplotlib's Agg backend from :class:`~nldob.apps.paper.results.Results`.

Limits that are not finite are drawn as arrows at the edge of the axes, never
as bars: an upward arrow at the top for "no vibration up to the searched
maximum", a downward one at the bottom for "unstable at every stiffness".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from nldob.apps.paper.controllers import CONTROLLERS
from nldob.apps.paper.experiments.stability import PAPER_GRID, grid_interval
from nldob.apps.paper.report.summary import PAPER
from nldob.apps.paper.results import EstimationCase, Results
from nldob.apps.paper.transparency import rigid_open_loop
from nldob.plots import save_figure

LABELS = {"open_loop": "open loop (OL)", "closed_loop": "closed loop (CL)", "observer": "observer-based (DO)"}
HAND_LABELS = {
    "none": "no hand",
    "kuchenbecker_joystick": "joystick grasp (Kuchenbecker)",
    "fu_cavusoglu_x": "pen grasp X (Fu & Cavusoglu)",
    "fu_cavusoglu_y": "pen grasp Y (Fu & Cavusoglu)",
    "fu_cavusoglu_z": "pen grasp Z (Fu & Cavusoglu)",
    "van_beek_arm_compliant": "arm behind a grip (van Beek)",
    "arm": "arm bolted on (rigid limit)",
}
COLORS = {"open_loop": "C0", "closed_loop": "C1", "observer": "C2"}
#: Time window of Figs. 2-3 [s].
WINDOW_S = (2.0, 8.0)
#: Vertical range of the limit plots [N/m].
LIMIT_AXIS = (100.0, 1.0e5)
DPI = 120


def _save(fig: Figure, path: Path) -> None:
    fig.tight_layout()
    save_figure(fig, path, dpi=DPI)
    plt.close(fig)


def _limits(ax: Axes, x: Sequence[float], values: Sequence[float], **style: Any) -> None:
    """Plot stability limits on a log axis; non-finite ones as arrows at the top, zeros at the bottom."""
    low, high = LIMIT_AXIS
    finite_x = [xi for xi, v in zip(x, values, strict=True) if math.isfinite(v) and v > 0]
    finite_v = [v for v in values if math.isfinite(v) and v > 0]
    ax.plot(finite_x, finite_v, **style)
    color = style.get("color", style.get("c", "k"))
    for xi, v in zip(x, values, strict=True):
        if not math.isfinite(v):
            ax.annotate("", (xi, high), (xi, high / 2.2), arrowprops={"arrowstyle": "->", "color": color})
        elif v <= 0:
            ax.annotate("", (xi, low), (xi, low * 2.2), arrowprops={"arrowstyle": "->", "color": color})


def _limit_axes(*axes: Axes) -> None:
    """Log axes over the limit range, with grid and legend."""
    for ax in axes:
        ax.set_yscale("log")
        ax.set_ylim(*LIMIT_AXIS)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)


def estimation_figure(case: EstimationCase, gain: float, title: str, path: Path) -> None:
    """Measured (dashed, on top) and estimated (solid) force over time, as the paper's Figs. 2-3."""
    t = case.t
    keep = (t >= WINDOW_S[0]) & (t <= WINDOW_S[1])
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t[keep], case.estimate[keep], "C0-", lw=0.8, alpha=0.6, label=f"estimated (observer, c = {gain:.3g} N s/m)")
    ax.plot(t[keep], case.sensed[keep], "k--", lw=1.6, label="measured (force sensor)", zorder=3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("contact force [N]")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def transparency_figure(results: Results, path: Path) -> None:
    """``|T|`` with the ±3 dB band and the coherence, one column per controller (the paper's Fig. 4)."""
    trans = results.transparency
    params = results.params
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for j, kind in enumerate(CONTROLLERS):
        run = trans.runs[kind]
        f = run.frequency
        keep = (f >= 0.3) & (f <= 20.0)
        ax = axes[0, j]
        ax.semilogx(f[keep], 20 * np.log10(np.abs(run.ratio[keep])), "C0", label="simulated (Welch)")
        if kind == "open_loop":
            device, K = params.device, params.control.wall_stiffness
            analytic = rigid_open_loop(f[keep], device.mass, device.viscous, K)
            ax.semilogx(f[keep], 20 * np.log10(np.abs(analytic)), "k:", label="analytic rigid device")
        ax.axhspan(-3, 3, color="0.9", zorder=0, label="±3 dB")
        valid = run.valid_bandwidths_hz
        if math.isfinite(run.bandwidth_hz):
            label = f"bandwidth {run.bandwidth_hz:.2f} Hz (median of {len(valid)} unsaturated)"
            ax.axvline(run.bandwidth_hz, color="C3", lw=1, label=label)
        if len(valid) > 1:
            low, high = min(valid), max(valid)
            ax.axvspan(low, high, color="C3", alpha=0.12, label=f"runs {low:.2f}-{high:.2f} Hz")
        if kind == "closed_loop":
            ideal = trans.analytic_hz * math.sqrt(1.0 + trans.closed_loop_force_gain)
            ax.axvline(ideal, color="k", ls=":", lw=1, label=f"ideal force loop {ideal:.2f} Hz")
        elif kind == "observer":
            model = trans.observer_model_hz
            ax.axvline(model, color="k", ls=":", lw=1, label=f"low-pass observer model {model:.2f} Hz")
        paper = PAPER["transparency_hz"][kind]
        ax.axvline(paper, color="C2", lw=1, ls="--", label=f"paper {paper} Hz")
        gain = ""
        if kind == "closed_loop":
            gain = f", Kf = {trans.closed_loop_force_gain:g}"
        elif kind == "observer":
            gain = f", Kf = {params.control.observer_force_gain:g}"
        ax.set_title(f"({'abc'[j]}) {LABELS[kind]}{gain}")
        ax.set_ylim(-15, 15)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="lower left")
        axes[1, j].semilogx(f[keep], run.coherence[keep], "C1")
        axes[1, j].set_ylim(0, 1.05)
        axes[1, j].set_xlabel("frequency [Hz]")
        axes[1, j].grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("|T| = |Z_cl / Z_d| [dB]")
    axes[1, 0].set_ylabel("coherence")
    hand = HAND_LABELS[trans.hand]
    fig.suptitle(f"Transparency at K = {params.control.wall_stiffness:g} N/m, {hand} (cf. the paper's Fig. 4)")
    _save(fig, path)


def stability_figure(results: Results, path: Path) -> None:
    """Every limit per controller and hand, the paper's grid interval shaded, 2b/T as a reference line."""
    stab = results.stability
    hands = list(stab.nonlinear)
    fig, ax = plt.subplots(figsize=(12, 5))
    width = 0.8 / len(hands)
    for i, kind in enumerate(CONTROLLERS):
        low, high = grid_interval(PAPER["stability_n_per_m"][kind])
        ax.fill_between([i - 0.45, i + 0.45], max(low, LIMIT_AXIS[0]), high or LIMIT_AXIS[1], color="C2", alpha=0.15)
        for j, hand in enumerate(hands):
            x = i - 0.4 + width * (j + 0.5)
            _limits(ax, [x - 0.2 * width], [stab.linear[hand][kind]], color="C0", marker="o", ls="none", mfc="none")
            _limits(ax, [x + 0.2 * width], [stab.nonlinear[hand][kind].limit], color="C3", marker="s", ls="none")
            ax.annotate(
                HAND_LABELS[hand],
                (x, 0),
                xycoords=("data", "axes fraction"),
                xytext=(0, -3),
                textcoords="offset points",
                ha="center",
                va="top",
                fontsize=7,
                rotation=90,
            )
        _limits(ax, [i + 0.47], [stab.linear_device_alone[kind]], color="k", marker="_", ms=14, ls="none")
    ax.axhline(stab.checks.passivity_bound, color="k", ls=":", lw=1)
    for K in PAPER_GRID:
        ax.axhline(K, color="C2", lw=0.5, alpha=0.5)
    ax.plot([], [], "C0o", mfc="none", label="linearised loop")
    ax.plot([], [], "C3s", label="nonlinear loop (identified friction)")
    ax.plot([], [], "k_", ms=14, label="linearised, device alone, ideal amplifier")
    ax.fill_between([], [], color="C2", alpha=0.15, label="paper's interval on its grid (thin lines)")
    ax.plot([], [], "k:", label=f"2b/T = {stab.checks.passivity_bound:,.0f} N/m")
    ax.plot([], [], "k", marker=r"$\uparrow$", ls="none", label="no vibration up to the search's maximum")
    ax.plot([], [], "k", marker=r"$\downarrow$", ls="none", label="unstable at every stiffness")
    ax.set_yscale("log")
    ax.set_ylim(*LIMIT_AXIS)
    ax.set_xlim(-0.5, len(CONTROLLERS) - 0.5)
    ax.set_xticks(range(len(CONTROLLERS)), [LABELS[k] for k in CONTROLLERS])
    ax.tick_params(axis="x", length=0, pad=52)
    ax.set_ylabel("smallest K with sustained vibration [N/m]")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3, axis="y", which="both")
    _save(fig, path)


def friction_figure(results: Results, path: Path) -> None:
    """Nonlinear limits (lowest across hands, each point labelled with its hand) against Coulomb friction.

    A vertical bar runs from each limit to the highest stiffness above it whose run did not vibrate: the range in
    which the vibration flips on and off with K, where a grid-and-bisection limit can land anywhere.
    """
    friction = results.friction
    x = [max(c, 1e-3) for c in friction.coulomb_n]
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for offset, kind in zip((0.9, 1.0, 1.1), CONTROLLERS, strict=True):
        color = COLORS[kind]
        xs = [offset * xi for xi in x]
        values = friction.by_coulomb[kind]
        _limits(ax, xs, values, color=color, marker="o", label=f"{LABELS[kind]}, nonlinear")
        for xi, v, top, hand in zip(
            xs, values, friction.quiet_above_by_coulomb[kind], friction.hands_by_coulomb[kind], strict=True
        ):
            if math.isfinite(v) and v > 0:
                if math.isfinite(top):
                    ax.plot([xi, xi], [v, top], color=color, lw=3, alpha=0.35)
                ax.annotate(
                    HAND_LABELS[hand].split(" (")[0],
                    (xi, v),
                    fontsize=6,
                    color=color,
                    xytext=(3, -8),
                    textcoords="offset points",
                )
        ax.axhline(PAPER["stability_n_per_m"][kind], color=color, ls=":", lw=1.5, label=f"{LABELS[kind]}, paper")
    ax.plot([], [], color="0.5", lw=3, alpha=0.35, label="on/off range (quiet again up to the bar's top)")
    ax.set_xscale("log")
    ax.set_xlim(min(x) / 2.0, max(x) * 2.0)
    ax.set_yscale("log")
    ax.set_ylim(*LIMIT_AXIS)
    ax.set_xlabel("Coulomb friction f_c [N] (0 drawn at 1 mN)")
    ax.set_ylabel("lowest K with sustained vibration [N/m]")
    ax.set_title("Friction at micro-motion: lowest limit across hands, the hand giving each point")
    ax.legend(fontsize=7, loc="upper left", ncols=2)
    ax.grid(alpha=0.3, which="both")
    _save(fig, path)


def timing_figure(results: Results, path: Path) -> None:
    """Each hand's observer-based limit against the torque timing (linear axis), and against the DAC delay."""
    timing = results.timing
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    for i, (hand, values) in enumerate(timing.observer_by_timing.items()):
        finite = [(w, v) for w, v in zip(timing.timings, values, strict=True) if math.isfinite(v)]
        left.plot(*zip(*finite, strict=True), marker="o", ms=3, color=f"C{i}", label=HAND_LABELS[hand])
    alone = timing.observer_alone_by_timing
    left.plot(timing.timings, alone, "k--", marker=".", label="device alone, ideal amplifier")
    left.axvline(results.params.torque_timing, color="0.5", ls=":", lw=1)
    left.set_xlabel("torque timing w (fed w u_k + (1 - w) u_k-1; dotted: 1/2 - tau/T)")
    left.set_ylabel("observer-based limit, linearised [N/m] (linear axis)")
    left.set_ylim(bottom=0.0)
    left.grid(alpha=0.3)
    left.legend(fontsize=7)
    for i, (hand, per) in enumerate(timing.by_dac_delay.items()):
        _limits(right, timing.dac_delays_ms, per.observer, color=f"C{i}", marker="o", label=HAND_LABELS[hand])
    right.set_xlabel("DAC delay after the sample instant [ms]")
    right.set_ylabel("observer-based limit per hand, linearised [N/m]")
    _limit_axes(right)
    _save(fig, path)


def tradeoff_figure(results: Results, path: Path) -> bool:
    """Noise, tracking and total error against the observer gain; ``False`` (nothing drawn) if the gain was given."""
    rows = results.tradeoff.rows
    if not rows:
        return False
    c = [r.gain for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(c, [r.noise_rms_n for r in rows], "C3-o", ms=3, label="quantization noise")
    ax.loglog(c, [r.predicted_noise_n for r in rows], "C3:", label="c σ_v (velocity noise times c)")
    ax.loglog(c, [r.tracking_rms_n for r in rows], "C0-o", ms=3, label="tracking error (ideal encoder)")
    ax.loglog(c, [r.total_rms_n for r in rows], "k-", lw=2, label="total error")
    ax.axvline(results.observer_gain, color="C2", label=f"chosen c = {results.observer_gain:.3g} N s/m")
    ax.set_xlabel("observer gain c [N s/m]")
    ax.set_ylabel("RMS error vs true hand force [N]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    _save(fig, path)
    return True


def sensitivity_figure(results: Results, path: Path) -> None:
    """The observer-based limit per hand against the observer gain, and every limit against the amplifier lag."""
    sens = results.sensitivity
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for i, (hand, values) in enumerate(sens.gain_sweep.by_hand.items()):
        label = HAND_LABELS.get(hand, hand)
        style = {"color": "k", "ls": "--"} if hand not in HAND_LABELS else {"color": f"C{i + 4}"}
        _limits(left, sens.gain_sweep.gains, values, marker=".", label=label, **style)
    left.axvline(results.observer_gain, color="0.5", ls=":", lw=1)
    left.set_xscale("log")
    left.set_xlabel("observer gain c [N s/m] (dotted: chosen)")
    left.set_ylabel("observer-based limit, linearised [N/m]")
    headline = results.stability.vibration.hand
    for kind in CONTROLLERS:
        values = sens.by_lag[headline][kind]
        _limits(
            right,
            sens.lags_ms,
            values,
            color=COLORS[kind],
            marker="o",
            label=f"{LABELS[kind]}, {HAND_LABELS[headline]}",
        )
        _limits(
            right,
            sens.lags_ms,
            sens.by_lag["none"][kind],
            color=COLORS[kind],
            ls="--",
            label=f"{LABELS[kind]}, no hand",
        )
    right.set_xlabel("amplifier lag [ms]")
    right.set_ylabel("limit, linearised [N/m]")
    _limit_axes(left, right)
    _save(fig, path)


def figures(results: Results, out: Path) -> list[Path]:
    """Write every figure into ``out``; return the paths written."""
    paths = {
        "fig2": out / "fig2_free_space.png",
        "fig3": out / "fig3_wall.png",
        "fig4": out / "fig4_transparency.png",
        "stability": out / "stability.png",
        "friction": out / "friction.png",
        "timing": out / "timing.png",
        "tradeoff": out / "observer_gain_tradeoff.png",
        "sensitivity": out / "sensitivity.png",
    }
    gain, K = results.observer_gain, results.params.control.wall_stiffness
    limit = results.params.control.observer_limit
    free_title = "Free space: measured (dashed) and estimated (solid) force (cf. Fig. 2)"
    estimation_figure(results.estimation.free, gain, free_title, paths["fig2"])
    wall_title = f"Virtual wall K = {K:g} N/m, observer limited to ±{limit:g} N (cf. Fig. 3)"
    estimation_figure(results.estimation.wall, gain, wall_title, paths["fig3"])
    transparency_figure(results, paths["fig4"])
    stability_figure(results, paths["stability"])
    friction_figure(results, paths["friction"])
    timing_figure(results, paths["timing"])
    drawn = tradeoff_figure(results, paths["tradeoff"])
    sensitivity_figure(results, paths["sensitivity"])
    return [path for name, path in paths.items() if drawn or name != "tradeoff"]

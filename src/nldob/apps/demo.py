r"""The built-in demonstration: the paper's slider pushed by a known force.

The slider of ``robots/slider_1dof.urdf`` (m = 0.416 kg, b = 1.272 N s/m,
f_c = 0.24 N) is held by a virtual spring-damper :math:`\tau = -K x - B \dot x`
(K = 200 N/m, B = 2 N s/m) while a hand pushes it with a known force: smooth
presses of 1.5 to 3 N, a 2 Hz shake and a sharp tap. The simulation
(:func:`nldob.simulate`, RK4 at 10 kHz inside a 1 kHz zero-order hold) gives
ideal position and velocity samples; the NDOB and the momentum observer get the same samples and
the applied torques, with the same cut-off (30 Hz):

- nonlinear disturbance observer, :math:`c = 2\pi\,30\,\mathrm{Hz}\cdot m`;
- momentum observer, :math:`K = 2\pi\,30\,\mathrm{Hz}`.

In 1-DOF both are the same first-order low-pass of the true force, so the
table should show the same numbers up to their discretizations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nldob.metrics import ErrorSummary, summarize
from nldob.observers import MomentumObserver, NonlinearDisturbanceObserver
from nldob.plots import new_figure, save_figure, tick_labels_everywhere
from nldob.robots import load_robot
from nldob.simulation import Trajectory, simulate
from nldob.typing import Vector

SPRING_N_PER_M = 200.0
DAMPER_NS_PER_M = 2.0
CUTOFF_HZ = 30.0


def hand_force(t: float) -> float:
    """The known push, in N: presses, a 2 Hz shake and a tap (smooth, zero at t = 0)."""

    def press(start: float, width: float, height: float) -> float:
        phase = (t - start) / width
        return height * math.sin(math.pi * phase) ** 2 if 0.0 <= phase <= 1.0 else 0.0

    shake = 1.0 * math.sin(2 * math.pi * 2.0 * (t - 2.0)) if 2.0 <= t <= 3.5 else 0.0
    return press(0.2, 0.8, 2.0) + press(1.2, 0.5, -1.5) + shake + press(4.0, 0.08, 3.0)


@dataclass(frozen=True)
class DemoResult:
    """What the demo computed.

    Attributes:
        trajectory: The simulated log.
        estimates: Estimated force per observer name, (N,).
        summaries: Error summary per observer name.
    """

    trajectory: Trajectory
    estimates: dict[str, Vector]
    summaries: dict[str, ErrorSummary]


def run(duration: float = 5.0, cutoff_hz: float = CUTOFF_HZ, dt: float = 1e-3) -> DemoResult:
    """Simulate the pushed slider and estimate the push with the NDOB and the momentum observer."""
    robot = load_robot("slider")
    mass = float(robot.inertia(robot.neutral())[0, 0])
    omega = 2.0 * math.pi * cutoff_hz

    def spring(t: float, q: Vector, v: Vector) -> Vector:
        return -SPRING_N_PER_M * q - DAMPER_NS_PER_M * v

    trajectory = simulate(robot, spring, lambda t: np.array([hand_force(t)]), [0.0], [0.0], duration, dt)
    observers = {
        "nonlinear DOB": NonlinearDisturbanceObserver(robot, gain=omega * mass, dt=dt),
        "momentum": MomentumObserver(robot, gain=omega, dt=dt),
    }
    estimates = {
        name: obs.estimate(trajectory.q, trajectory.v, trajectory.tau)[:, 0] for name, obs in observers.items()
    }
    truth = trajectory.d[:, 0]
    summaries = {name: summarize(estimate, truth, dt) for name, estimate in estimates.items()}
    return DemoResult(trajectory, estimates, summaries)


def table(result: DemoResult) -> str:
    """The error table as aligned text."""
    lines = [f"{'observer':<16}{'RMS error [N]':>15}{'peak error [N]':>16}{'lag [ms]':>10}"]
    for name, s in result.summaries.items():
        lines.append(f"{name:<16}{s.rms:>15.4f}{s.peak:>16.4f}{1e3 * s.lag_s:>10.2f}")
    truth_rms = next(iter(result.summaries.values())).truth_rms
    lines.append(
        f"(true force RMS {truth_rms:.3f} N; first-order lag 1/(2 pi {CUTOFF_HZ:g} Hz) = "
        f"{1e3 / (2 * math.pi * CUTOFF_HZ):.2f} ms)"
    )
    return "\n".join(lines)


def plot(result: DemoResult, path: Path) -> Path:
    """Save estimate-vs-truth and error plots to ``path`` (PNG); the legend sits below the panels."""
    t = result.trajectory.t
    truth = result.trajectory.d[:, 0]
    fig = new_figure(figsize=(9, 6.4), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for k, (name, estimate) in enumerate(result.estimates.items()):
        width = 1.8 - 0.8 * k  # the first wider: where the observers agree, both stay visible
        (line,) = top.plot(t, estimate, lw=width, label=f"{name} (estimate; error below)")
        bottom.plot(t, estimate - truth, lw=width, color=line.get_color())
    top.plot(t, truth, "k--", lw=1.2, label="true push")  # on top, so the estimates do not hide it
    top.set_ylabel("slider force [N]")
    top.set_title(f"Slider pushed by a known force: observers at {CUTOFF_HZ:g} Hz cut-off")
    bottom.set_ylabel("estimate - truth [N]")
    for ax in (top, bottom):
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    tick_labels_everywhere((top, bottom))
    fig.legend(*top.get_legend_handles_labels(), loc="outside lower center", ncol=3)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=120)
    return path

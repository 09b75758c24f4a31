r"""``nldob compare``: the observer family on one benchmark, at equal bandwidth.

The plant is the validation studies' UR5 (2 kg payload, viscous friction, the
model the observers use), tracking slow sines (:func:`~nldob.apps.validation.studies.run_plant`)
while a known external torque of per-joint height :data:`HEIGHTS` acts on every joint:

- ``step``: :math:`d = H\,\mathbb 1(t \ge t_0)`;
- ``ramp``: :math:`d = (H/T_r)\max(t - t_0, 0)`, still rising at the end;
- ``sine``: :math:`d = H \sin(2\pi f_s t)`, :math:`f_s` = :data:`SINE_HZ`.

Each log is read exactly and through the studies' worst sensors (20-bit encoders with
differenced velocity, white torque noise). Every observer gets the same bandwidth
(``--bandwidth``): the NDOB's slowest direction, :math:`K = \omega` for the momentum
observer, all poles at :math:`-\omega` for the higher-order one, the Kalman filter's
steady-state cut-off (:func:`~nldob.observers.kalman.rate_for_bandwidth`, told the true
noise figures). The super-twisting observer has no bandwidth: it gets the gain rule for
the largest :math:`|\dot d|` of the ramp and the sine.

Measured, per observer: the step's lag (median over joints of the time to 90 %), the
ramp's steady error expressed as a lag (error / slope, mean of the last fifth), the
sine's relative RMS error, the noise RMS (the estimate from the noisy sensors minus the
one from exact samples, all joints and scenarios), and the cost per sample of
``update`` and of ``estimate`` as a ratio to one ``pinocchio.aba`` timed in the same run.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from nldob.apps.bench.timing import per_sample
from nldob.apps.progress_bar import ProgressBar, Stages
from nldob.apps.validation.studies import ENCODER_BITS, POSTURE, TORQUE_NOISE_NM, plant, run_plant, sensor_cases
from nldob.apps.vocabulary import add_out_dir, add_quiet
from nldob.bandwidth import gain_for_bandwidth
from nldob.io.writers import write_text
from nldob.model import RobotModel
from nldob.observers import (
    HigherOrderDisturbanceObserver,
    KalmanDisturbanceObserver,
    MomentumObserver,
    NonlinearDisturbanceObserver,
    Observer,
    SlidingModeObserver,
    super_twisting_gains,
)
from nldob.observers.kalman import rate_for_bandwidth
from nldob.plots import save_figure
from nldob.simulation import Trajectory
from nldob.typing import Matrix, Vector

#: Height of the external torque per joint (N m), as in the validation studies' push.
HEIGHTS = np.array([6.0, -8.0, 5.0, 2.0, -1.5, 1.0])
#: When the step and the ramp start (s), the ramp's time to reach H (s), and the sine's frequency (Hz).
START, RAMP_TIME, SINE_HZ = 0.3, 0.5, 2.0
#: The noisy sensors: the studies' finest encoder with differenced velocity, plus torque noise.
NOISY = f"{ENCODER_BITS[-1]}-bit + torque noise"
#: The velocity noise of a differenced quantized encoder: step/sqrt(6)/dt (two uniform errors).
ENCODER_STEP = 2.0 * math.pi / 2 ** ENCODER_BITS[-1]
#: The joint drawn in the figure (the shoulder lift, the largest push).
SHOWN = 1

Factory = Callable[[RobotModel, float], Observer]


@dataclass(frozen=True)
class Row:
    """One observer's figures (module docstring)."""

    observer: str
    step_lag_ms: float
    ramp_lag_ms: float
    sine_error: float
    noise_rms_nm: float
    update_aba: float
    estimate_aba: float


def scenarios() -> dict[str, Callable[[float], Vector]]:
    """The external torques by name."""
    return {
        "step": lambda t: HEIGHTS * float(t >= START),
        "ramp": lambda t: HEIGHTS / RAMP_TIME * max(t - START, 0.0),
        "sine": lambda t: HEIGHTS * math.sin(2.0 * math.pi * SINE_HZ * t),
    }


def family(
    robot: RobotModel,
    bandwidth: float,
    dt: float,
    inertia: Matrix,
    noise: tuple[float, float],
    rate_bound: Vector,
) -> dict[str, Factory]:
    """Every observer at ``bandwidth`` Hz, by name (module docstring).

    Args:
        robot: The model (for the NDOB's gain).
        bandwidth: The common bandwidth (Hz).
        dt: The sample period the Kalman filter's rates are for.
        inertia: The inertia matrix the Kalman filter's bandwidth rule uses.
        noise: The Kalman filter's (velocity, torque) noise figures.
        rate_bound: The bound on ``|d'|`` per joint the super-twisting gains follow (N m/s).
    """
    omega = 2.0 * math.pi * bandwidth
    ndob_gain = gain_for_bandwidth(robot, bandwidth, dt).gain
    velocity_noise, torque_noise = noise
    rates = rate_for_bandwidth(inertia, bandwidth, velocity_noise, torque_noise, dt)
    bound = np.maximum(rate_bound, 1e-6 * rate_bound.max())  # joints with no push still get positive gains
    k1, k2 = super_twisting_gains(1.0)
    return {
        "ndob": lambda r, h: NonlinearDisturbanceObserver(r, h, gain=ndob_gain),
        "momentum": lambda r, h: MomentumObserver(r, h, gain=omega),
        "higher_order 2": lambda r, h: HigherOrderDisturbanceObserver(r, h, bandwidth_hz=bandwidth, order=2),
        "higher_order 3": lambda r, h: HigherOrderDisturbanceObserver(r, h, bandwidth_hz=bandwidth, order=3),
        "kalman": lambda r, h: KalmanDisturbanceObserver(
            r, h, torque_noise=torque_noise, velocity_noise=velocity_noise, disturbance_rate=rates
        ),
        "sliding_mode": lambda r, h: SlidingModeObserver(r, h, k1=k1 * np.sqrt(bound), k2=k2 * bound),
    }


def observers(robot: RobotModel, bandwidth: float, dt: float) -> dict[str, Factory]:
    """The family of the comparison: the noisy sensors' figures, the scenarios' largest ``|d'|``."""
    noise = (ENCODER_STEP / math.sqrt(6.0) / dt, TORQUE_NOISE_NM)
    bound = np.abs(HEIGHTS) * max(1.0 / RAMP_TIME, 2.0 * math.pi * SINE_HZ)
    return family(robot, bandwidth, dt, robot.inertia(POSTURE), noise, bound)


def step_lag(t: Vector, estimate: Matrix) -> float:
    """Median over joints of the time from START until the estimate first reaches 90 % of the step (s)."""
    lags = []
    for j, height in enumerate(HEIGHTS):
        reached = np.flatnonzero((t >= START) & (estimate[:, j] / height >= 0.9))
        lags.append(t[reached[0]] - START if len(reached) else math.inf)
    return float(np.median(lags))


def ramp_lag(t: Vector, truth: Matrix, estimate: Matrix) -> float:
    """Median over joints of the steady ramp error over the slope (s), mean over the last fifth of the log."""
    tail = t >= t[-1] - 0.2 * (t[-1] - START)
    slopes = HEIGHTS / RAMP_TIME
    return float(np.median(np.mean(truth[tail] - estimate[tail], axis=0) / slopes))


def relative_rms(truth: Matrix, estimate: Matrix, since: float, t: Vector) -> float:
    """RMS of the error over RMS of the truth, all joints, from ``since`` on."""
    keep = t >= since
    return float(np.sqrt(np.mean((estimate[keep] - truth[keep]) ** 2) / np.mean(truth[keep] ** 2)))


def costs(
    robot: RobotModel, factories: dict[str, Factory], log: Trajectory, repeat: int
) -> dict[str, tuple[float, float]]:
    """Per-sample cost of ``update`` and of ``estimate`` for each observer, over one ``pinocchio.aba``, in one run."""
    data = robot.model.createData()
    n = len(log.t)
    dt = float(log.t[1] - log.t[0])

    def aba() -> None:
        for q, v, tau in zip(log.q, log.v, log.tau, strict=True):
            pin.aba(robot.model, data, q, v, tau)

    runs: list[tuple[str, Callable[[], object]]] = [("aba", aba)]
    for name, make in factories.items():
        obs = make(robot, dt)

        def updates(obs: Observer = obs) -> None:
            obs.reset()
            for q, v, tau in zip(log.q, log.v, log.tau, strict=True):
                obs.update(q, v, tau)

        def batch(obs: Observer = obs) -> None:
            obs.estimate(log.q, log.v, log.tau)

        runs.append((f"{name} update", updates))
        runs.append((f"{name} estimate", batch))
    timings = {timing.name: timing.median for timing in per_sample(runs, n, repeat)}
    unit = timings["aba"]
    return {name: (timings[f"{name} update"] / unit, timings[f"{name} estimate"] / unit) for name in factories}


def compare(
    bandwidth: float = 5.0, quick: bool = False, seed: int = 0, progress: Stages | None = None
) -> dict[str, Any]:
    """Run every observer on every scenario and sensor case; the figures, the traces for the figure.

    ``progress`` is told as each stage starts: the simulated logs, the timings, then one per observer.
    """
    tell = progress or (lambda name, done, total: None)
    tell("simulated logs", 0, None)
    duration = 1.2 if quick else 2.5
    robot = plant()
    logs = {name: run_plant(robot, duration, external) for name, external in scenarios().items()}
    dt = float(logs["step"].t[1] - logs["step"].t[0])
    factories = observers(robot, bandwidth, dt)
    traces: dict[str, dict[str, list[float]]] = {name: {} for name in logs}
    rows = []
    total = 2 + len(factories)
    tell("timings", 1, total)
    cost = costs(robot, factories, logs["step"], 2 if quick else 5)
    for done, (name, make) in enumerate(factories.items(), start=2):
        tell(name, done, total)
        exact: dict[str, Matrix] = {}
        noise = []
        for scenario, log in logs.items():
            exact[scenario] = make(robot, dt).estimate(log.q, log.v, log.tau)
            q, v, tau = sensor_cases(log, seed)[NOISY]
            noise.append(make(robot, dt).estimate(q, v, tau) - exact[scenario])
            traces[scenario][name] = exact[scenario][:, SHOWN].tolist()
        t = logs["step"].t
        rows.append(
            Row(
                name,
                1e3 * step_lag(t, exact["step"]),
                1e3 * ramp_lag(t, logs["ramp"].d, exact["ramp"]),
                relative_rms(logs["sine"].d, exact["sine"], 0.5, t),
                float(np.sqrt(np.mean(np.concatenate(noise) ** 2))),
                *cost[name],
            )
        )
    tell("done", total, total)
    for scenario, log in logs.items():
        traces[scenario]["truth"] = log.d[:, SHOWN].tolist()
    return {
        "bandwidth_hz": bandwidth,
        "duration_s": duration,
        "noisy_sensors": NOISY,
        "rows": [asdict(row) for row in rows],
        "t": logs["step"].t.tolist(),
        "traces": traces,
    }


def table(result: dict[str, Any]) -> str:
    """The figures as a Markdown table."""
    lines = [
        f"At {result['bandwidth_hz']:g} Hz; noise: {result['noisy_sensors']}.",
        "",
        "| observer | step lag (90 %) [ms] | ramp lag [ms] | sine rel. RMS error | noise RMS [N m] "
        "| update / aba | estimate / aba |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in result["rows"]:
        lines.append(
            f"| {row['observer']} | {row['step_lag_ms']:.1f} | {row['ramp_lag_ms']:.2f} | {row['sine_error']:.3f} "
            f"| {row['noise_rms_nm']:.3f} | {row['update_aba']:.1f} | {row['estimate_aba']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def figure(result: dict[str, Any], path: Path) -> Path:
    """Step, ramp and sine on the shoulder joint (exact samples), and noise RMS against ramp lag."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(result["t"])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for ax, scenario in zip(axes.ravel()[:3], ("step", "ramp", "sine"), strict=True):
        traces = result["traces"][scenario]
        truth = np.array(traces["truth"])
        if scenario != "ramp":
            ax.plot(t, truth, "k--", lw=1.2, label="true")
        for name, trace in traces.items():
            if name != "truth":
                ax.plot(t, truth - trace if scenario == "ramp" else trace, lw=1.0, label=name)
        kind = "error d - estimate" if scenario == "ramp" else "external torque"
        ax.set_title(f"{scenario}, joint {SHOWN + 1} (exact samples)", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{kind} [N m]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_xlim(START - 0.05, START + 0.25)
    axes[0, 0].legend(fontsize=7)
    ax = axes[1, 1]
    for row in result["rows"]:
        ax.loglog(max(abs(row["ramp_lag_ms"]), 1e-3), row["noise_rms_nm"], "o")
        ax.annotate(row["observer"], (max(abs(row["ramp_lag_ms"]), 1e-3), row["noise_rms_nm"]), fontsize=7)
    ax.set_xlabel("|ramp lag| [ms] (floor 1e-3)")
    ax.set_ylabel(f"noise RMS [N m] ({result['noisy_sensors']})")
    ax.set_title(f"trade-off at {result['bandwidth_hz']:g} Hz", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compare`` on the CLI's subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "compare", help="the observer family on simulated UR5 steps, ramps and sines: lag, noise, cost"
    )
    add_out_dir(parser, "directory for compare.md, compare.json and compare.png")
    parser.add_argument("--bandwidth", type=float, default=5.0, help="common bandwidth [Hz] (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="shorter logs, fewer timing repeats")
    add_quiet(parser)
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the comparison and write compare.md, compare.json and compare.png into ``args.out``."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    bar = ProgressBar("compare", unit="stages", quiet=args.quiet)
    try:
        result = compare(args.bandwidth, args.quick, progress=bar.stage)
    finally:
        bar.close()
    command = f"nldob compare --out-dir {args.out} --bandwidth {args.bandwidth:g}" + (" --quick" if args.quick else "")
    text = table(result)
    write_text(
        out / "compare.md", f"# Observer comparison\n\n`{command}` ({time.perf_counter() - start:.0f} s)\n\n{text}"
    )
    summary = {key: value for key, value in result.items() if key not in ("t", "traces")}
    write_text(out / "compare.json", json.dumps(summary, indent=2) + "\n")
    figure(result, out / "compare.png")
    print(text, end="")
    return 0

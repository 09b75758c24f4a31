"""Accuracy of both observers on simulated robots pushed by a known external torque.

Each robot (the slider, a UR5, a Panda, a continuous-joint double pendulum and
a floating-base Solo-12) tracks a slow joint-space sine under PD + gravity
control for 2 s, simulated by ``nldob.simulate`` (RK4 at 10 kHz, 1 kHz samples,
friction included), while an external joint torque ``d(t) = d0 + d1 sin(2 pi 1.5 t)``
acts, sized per joint by its inertia. The observers get ideal samples:

- NDOB, backward Euler (default) and exact, gain for >= 5 Hz in every direction;
- momentum observer, cut-off 2 pi 5 rad/s in every joint.

It prints the RMS error after the first 0.5 s, relative to the RMS of the
true torque, per robot and observer, and the same at 100x the forward-Euler
gain limits (NDOB: 200 lambda_min / dt; momentum: K = 200 / dt), where the
estimates approach each observer's finite-difference residual. Run: ``python examples/robots_closed_loop_accuracy.py``.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pinocchio as pin

import nldob

ROBOTS = [("slider", False), ("ur5", False), ("panda", False), ("double_pendulum_continuous", False), ("solo12", True)]
BANDWIDTH_HZ = 5.0
DT = 1e-3


def pushed_log(robot: nldob.RobotModel, seed: int = 0) -> nldob.Trajectory:
    """Two seconds of PD + gravity tracking under a known external torque."""
    rng = np.random.default_rng(seed)
    q_home = robot.random_configuration(rng)
    weights = np.diag(robot.inertia(q_home))
    d0 = 5.0 * weights * rng.choice([-1.0, 1.0], robot.nv)
    d1 = 3.0 * weights * rng.uniform(0.5, 1.0, robot.nv)
    wobble = rng.normal(size=robot.nv)
    actuated = np.ones(robot.nv)
    if robot.floating_base:
        actuated[:6] = 0.0

    def control(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        target = pin.integrate(robot.model, q_home, 0.2 * math.sin(2.0 * t) * wobble)
        pd = weights * (400.0 * pin.difference(robot.model, q, target) - 40.0 * v)
        return actuated * (robot.gravity(q) + pd)

    def push(t: float) -> np.ndarray:
        return d0 + d1 * math.sin(2 * math.pi * 1.5 * t)

    return nldob.simulate(robot, control, push, q_home, np.zeros(robot.nv), 2.0, DT)


def relative_rms(estimate: np.ndarray, truth: np.ndarray, settled: np.ndarray) -> float:
    """RMS of the error over RMS of the truth, in percent, after the transient."""
    error = estimate[settled] - truth[settled]
    return 100.0 * float(np.sqrt(np.mean(error**2)) / np.sqrt(np.mean(truth[settled] ** 2)))


def main() -> int:
    """Print the accuracy table."""
    header = (
        f"{'robot':<28}{'NDOB be %':>11}{'NDOB exact %':>14}{'momentum %':>12}"
        f"{'NDOB be 100x %':>16}{'momentum 100x %':>17}{'gain c':>9}"
    )
    print(header)
    for source, floating in ROBOTS:
        robot = nldob.load_robot(source, floating_base=floating)
        log = pushed_log(robot)
        settled = log.t >= 0.5
        choice = nldob.gain_for_bandwidth(robot, BANDWIDTH_HZ, samples=50)
        omega = 2 * math.pi * BANDWIDTH_HZ
        runs = [
            nldob.NonlinearDisturbanceObserver(robot, DT, gain=choice.gain),
            nldob.NonlinearDisturbanceObserver(robot, DT, gain=choice.gain, discretization="exact"),
            nldob.MomentumObserver(robot, DT, gain=omega),
            nldob.NonlinearDisturbanceObserver(robot, DT, gain=100 * choice.euler_max_gain),
            nldob.MomentumObserver(robot, DT, gain=100 * 2.0 / DT),
        ]
        errors = [relative_rms(obs.estimate(log.q, log.v, log.tau), log.d, settled) for obs in runs]
        name = source + (" (floating)" if floating else "")
        cells = "".join(f"{e:>{w}.3f}" for e, w in zip(errors, (11, 14, 12, 16, 17)))
        print(f"{name:<28}{cells}{choice.gain:>9.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

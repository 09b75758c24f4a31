r"""A UR5 pushed at its tool by a known force, recorded to CSV and estimated end to end.

1. Simulate (``nldob.simulate``) a UR5 following a slow joint-space motion
   under a PD + gravity-compensation controller while a known force
   :math:`f(t)` pushes at ``tool0``: the external joint torque is
   :math:`d = J(q)^\top f` with the ``LOCAL_WORLD_ALIGNED`` Jacobian, taken at
   the configuration of the last sample (held over the 1 ms sample period).
2. Write the samples as a ``sensor_msgs/JointState``-style CSV log
   (``t, position.J, velocity.J, effort.J``), the way a real robot's log looks.
3. Run ``nldob estimate LOG --robot ur5 --gain C --frame tool0 --plot PNG -o OUT``
   (the command-line entry point, in-process) and compare the joint estimate
   and the tool force with the known ones.

Run: ``python examples/ur5_pushed_at_tool.py [OUTPUT_DIR] [--duration S]``
(default: a temporary directory, 4 s).
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

import nldob
from nldob.apps.cli import main as nldob_main

DT = 1e-3
BANDWIDTH_HZ = 10.0  # slowest direction of the NDOB; see nldob.gain_for_bandwidth
OMEGA = 2 * math.pi * 3.0  # PD natural frequency [rad/s], critically damped, scaled by D(q)
Q0 = np.array([0.0, -1.2, 1.4, -1.8, -1.571, 0.0])  # elbow bent, wrist_2 away from 0: no singularity


def smooth_pulse(t: float, start: float, stop: float, ramp: float = 0.3) -> float:
    """0 -> 1 -> 0 with raised-cosine ramps of ``ramp`` seconds."""
    if t <= start or t >= stop:
        return 0.0
    rise = min(1.0, (t - start) / ramp)
    fall = min(1.0, (stop - t) / ramp)
    return 0.5 * (1 - math.cos(math.pi * min(rise, fall)))


def push(t: float) -> np.ndarray:
    """The known force at tool0 [N], world axes: a 30 N press down, then a 15 N shove along x."""
    return np.array([15.0 * smooth_pulse(t, 2.2, 3.6), 0.0, -30.0 * smooth_pulse(t, 0.5, 2.0)])


def reference(t: float) -> np.ndarray:
    """The joint motion the controller tracks: slow sines around Q0 (rad)."""
    return Q0 + 0.2 * np.sin(2 * math.pi * 0.25 * t + np.arange(6))


def simulate(robot: nldob.RobotModel, duration: float) -> tuple[nldob.Trajectory, np.ndarray]:
    """The pushed UR5 and the known force at each sample (N, 3)."""
    frame = robot.model.getFrameId("tool0")
    data = robot.model.createData()
    held = {"J": np.zeros((6, 6))}

    def controller(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        held["J"] = pin.computeFrameJacobian(robot.model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        return robot.gravity(q) + robot.inertia(q) @ (OMEGA**2 * (reference(t) - q) - 2 * OMEGA * v)

    def external(t: float) -> np.ndarray:
        # simulate() calls the controller at sample k before external(t_k): J is that of q_k
        return held["J"].T @ push(t)

    trajectory = nldob.simulate(robot, controller, external, Q0, np.zeros(6), duration, dt=DT)
    forces = np.array([push(t) for t in trajectory.t])
    return trajectory, forces


def run(directory: Path, duration: float = 4.0) -> dict[str, float]:
    """Simulate, write the log, estimate with the CLI; return the errors."""
    robot = nldob.load_robot("ur5")
    trajectory, forces = simulate(robot, duration)
    log_path = nldob.write_log(directory / "ur5_pushed.csv", trajectory.to_log(robot, "ur5_pushed.csv"))
    gain = nldob.gain_for_bandwidth(robot, BANDWIDTH_HZ, dt=DT).gain
    out, png = directory / "ur5_estimate.csv", directory / "ur5_estimate.png"
    argv = ["estimate", str(log_path), "--robot", "ur5", "--gain", f"{gain:.6g}", "--frame", "tool0"]
    code = nldob_main([*argv, "--plot", str(png), "-o", str(out)])
    if code != 0:
        raise SystemExit(code)
    lines = [line for line in out.read_text().splitlines() if not line.startswith("#")]  # '# units: ...' first
    header = lines[0].split(",")
    table = dict(zip(header, np.loadtxt(lines[1:], delimiter=",").T, strict=True))
    estimate = np.column_stack([table[f"external_effort.{name}"] for name in robot.dof_names])
    force = np.column_stack([table[f"force.{axis}"] for axis in "xyz"])
    settled = trajectory.t > 0.2  # leave out the observer's start-up
    joint_error = estimate[settled] - trajectory.d[settled]
    force_error = force[settled] - forces[settled]
    errors = {
        "joint torque RMS error [N m]": float(np.sqrt(np.mean(joint_error**2))),
        "joint torque peak |d| [N m]": float(np.abs(trajectory.d).max()),
        "tool force RMS error [N]": float(np.sqrt(np.mean(np.sum(force_error**2, axis=1)))),
        "tool force peak error [N]": float(np.linalg.norm(force_error, axis=1).max()),
        "tool force peak |f| [N]": float(np.linalg.norm(forces, axis=1).max()),
    }
    print(f"gain c = {gain:.4g} (>= {BANDWIDTH_HZ:g} Hz in every direction)")
    for name, value in errors.items():
        print(f"{name:<32} {value:8.3f}")
    print(f"log {log_path}\nestimate {out}\nplot {png}")
    return errors


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", nargs="?", default=None, help="where to write (default: a temporary directory)")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds (default: %(default)s)")
    arguments = parser.parse_args()
    target = Path(arguments.directory or tempfile.mkdtemp(prefix="nldob-ur5-"))
    target.mkdir(parents=True, exist_ok=True)
    run(target, arguments.duration)

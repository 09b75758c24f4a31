r"""Cross-validation scenarios: robots simulated by MuJoCo, estimated by nldob's observers.

Each scenario moves a robot under a joint PD controller plus MuJoCo's own bias
force (:meth:`~nldob.apps.validation.mujoco_robot.MujocoRobot.gravity_pd`), tracking
slow sinusoids around a fixed posture, while a smooth three-axis force pushes
a point on a distal body. The observers get MuJoCo's exact joint samples and
the applied torques; they are compared with

(a) the truth :math:`d = J^\top f` (MuJoCo's Jacobian): the error is the
    filtering lag, bounded after the transient by the input-to-state bounds
    :math:`|r_i - d_i| \le \sup|\dot d_i| / K` (momentum observer, per
    coordinate) and :math:`\lVert \hat d - d\rVert \le \lambda_{\max}(D)
    \sup\lVert\dot d\rVert / c` (nonlinear DOB, with :math:`\hat d(0) = d(0) = 0`);
(b) the ideal continuous-time response (:mod:`nldob.apps.validation.ideal`): the
    error is the observer's discretization error plus any model mismatch
    between the engines, the quantity that would expose a wrong sign or a
    missed term.

Errors are reported relative to the RMS of :math:`\lVert d\rVert` over the run. The floating
Solo12 has no contacts: it falls under gravity while its legs move, which exercises the
free-joint conversion with large base velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nldob.apps.validation.ideal import momentum_response, nonlinear_response
from nldob.apps.validation.mujoco_robot import MujocoRobot
from nldob.apps.validation.mujoco_sim import ForceLaw, MujocoRun, Push, simulate_mujoco
from nldob.bandwidth import gain_for_bandwidth
from nldob.estimation import make_observer
from nldob.model import RobotModel
from nldob.robots import load_robot
from nldob.typing import Discretization, Matrix, ObserverName, Vector

#: The observers cross-checked here (the family has its own check, :mod:`nldob.apps.validation.family`).
COMPARED: tuple[ObserverName, ...] = ("ndob", "momentum")


@dataclass(frozen=True)
class Scenario:
    """One robot, its posture, motion and push.

    Attributes:
        name: Label in reports.
        robot: ``load_robot`` source.
        floating_base: Free-flyer root joint (MuJoCo free joint).
        posture: Centre of the joint motion, one angle per 1-DoF joint (Pinocchio order).
        body: Link pushed.
        point: Point of application in that link's frame (m).
        force_n: Peak of each force component (N).
        amplitude: Amplitude of the joint sinusoids (rad, or m for prismatic joints).
    """

    name: str
    robot: str
    floating_base: bool
    posture: tuple[float, ...]
    body: str
    point: tuple[float, float, float]
    force_n: float
    amplitude: float = 0.3
    prismatic_amplitude: float = 0.005

    def load(self) -> RobotModel:
        """The Pinocchio model of the scenario's robot."""
        return load_robot(self.robot, floating_base=self.floating_base)


#: The validation robots: three fixed-base arms (one with continuous joints) and a floating quadruped.
SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("ur5", "ur5", False, (0.0, -1.2, 1.5, -1.0, -1.57, 0.0), "wrist_3_link", (0.0, 0.1, 0.0), 20.0),
        Scenario(
            "panda",
            "panda",
            False,
            (0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8),  # the arm; its hand's fingers are locked closed
            "panda_link7",
            (0.0, 0.0, 0.1),
            10.0,
        ),
        Scenario(
            "double_pendulum_continuous",
            "double_pendulum_continuous",
            False,
            (0.5, -0.3),
            "link2",
            (0.0, 0.0, 0.2),
            0.2,
        ),
        Scenario("solo12", "solo12", True, (0.0, 0.8, -1.6) * 4, "FL_LOWER_LEG", (0.0, 0.0, -0.16), 2.0),
    )
}


def push_force(peak: float) -> ForceLaw:
    """A smooth world-frame force (N): presses along x and y and a 2 Hz shake along z, zero at t = 0."""

    def press(t: float, start: float, width: float) -> float:
        phase = (t - start) / width
        return math.sin(math.pi * phase) ** 2 if 0.0 <= phase <= 1.0 else 0.0

    def force(t: float) -> Vector:
        shake = math.sin(2.0 * math.pi * 2.0 * t) * press(t, 0.1, 1.0)
        return peak * np.array([press(t, 0.1, 0.6), -press(t, 0.4, 0.5), shake], dtype=np.float64)

    return force


@dataclass(frozen=True)
class Comparison:
    """One observer on one run, against the truth and against its ideal response.

    Attributes:
        observer: ``"ndob"`` or ``"momentum"``.
        gain: The observer gain (c or K).
        discretization: The observer's discretization.
        estimate: Estimates at the samples (N, nv).
        ideal: Ideal continuous-time response at the samples (N, nv).
        vs_truth: RMS of the error to the truth over RMS of the truth.
        vs_ideal: RMS of the error to the ideal response over RMS of the truth.
        peak_vs_ideal: Largest error norm to the ideal over the largest truth norm.
        peak_vs_truth: Largest error norm to the truth (N m).
        bound: The input-to-state bound on that error (N m), see the module docstring.
    """

    observer: ObserverName
    gain: float
    discretization: str
    estimate: Matrix = field(repr=False)
    ideal: Matrix = field(repr=False)
    vs_truth: float
    vs_ideal: float
    peak_vs_ideal: float
    peak_vs_truth: float
    bound: float


def scenario_gains(robot: RobotModel, bandwidth_hz: float, dt: float = 1e-3) -> dict[str, float]:
    """Gains giving ``bandwidth_hz``: NDOB ``c`` from :func:`~nldob.gain_for_bandwidth`, momentum ``K = 2 pi f``."""
    return {"ndob": gain_for_bandwidth(robot, bandwidth_hz, dt).gain, "momentum": 2.0 * math.pi * bandwidth_hz}


def simulate_scenario(
    scenario: Scenario, duration: float = 1.2, dt: float = 1e-3, substeps: int = 10, force: ForceLaw | None = None
) -> tuple[MujocoRobot, MujocoRun]:
    """Build the MuJoCo model of ``scenario`` and simulate it for ``duration`` seconds (``force``: another push)."""
    robot = scenario.load()
    sim = MujocoRobot(robot, timestep=dt / substeps)
    prismatic = np.array([robot.model.joints[i].shortname() == "JointModelPZ" for i in range(1, robot.model.njoints)])
    joints = [i for i in range(1, robot.model.njoints) if robot.model.joints[i].nv == 1]
    posture = np.array(scenario.posture, dtype=np.float64)
    amplitude = np.where(prismatic[[i - 1 for i in joints]], scenario.prismatic_amplitude, scenario.amplitude)
    frequency = 0.4 + 0.15 * np.arange(posture.size)  # Hz, distinct per joint
    if robot.floating_base:
        q0 = np.concatenate([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], posture])
    else:
        q0 = robot.from_joint_angles(posture)
    v0 = np.zeros(robot.nv)
    v0[robot.nv - posture.size :] = amplitude * 2.0 * math.pi * frequency

    def reference(t: float) -> tuple[Vector, Vector]:
        phase = 2.0 * math.pi * frequency * t
        return posture + amplitude * np.sin(phase), amplitude * 2.0 * math.pi * frequency * np.cos(phase)

    # PD gains from the joint-space inertia at the start: a 3 Hz, critically damped joint servo.
    diagonal = np.diag(robot.inertia(q0))[robot.nv - posture.size :]
    omega = 2.0 * math.pi * 3.0
    torque = sim.gravity_pd(reference, kp=omega**2 * diagonal, kd=2.0 * omega * diagonal)
    push = Push(scenario.body, np.array(scenario.point), force or push_force(scenario.force_n))
    return sim, simulate_mujoco(sim, torque, push, q0, v0, duration, dt)


def _norms(x: Matrix) -> Vector:
    return np.asarray(np.linalg.norm(x, axis=1))


def compare(
    robot: RobotModel, run: MujocoRun, observer: ObserverName, gain: float, discretization: Discretization | None = None
) -> Comparison:
    """Run one observer on ``run`` and measure it against the truth and the ideal response.

    Args:
        robot: The observer's model (the scenario's, or a perturbed one).
        run: The MuJoCo run.
        observer: ``"ndob"`` or ``"momentum"``.
        gain: c or K.
        discretization: ``None`` for the observer's default.
    """
    traj = run.trajectory
    dt = float(traj.t[1] - traj.t[0])
    h = float(run.fine_t[1] - run.fine_t[0])
    obs = make_observer(robot, gain, dt, observer, discretization)
    if observer == "ndob":
        ideal_fine = nonlinear_response(run.fine_d, run.fine_inertia, h, gain)
    else:
        ideal_fine = momentum_response(run.fine_d, h, gain)
    estimate = obs.estimate(traj.q, traj.v, traj.tau)
    ideal = ideal_fine[:: run.substeps]
    truth_rms = float(np.sqrt(np.mean(_norms(traj.d) ** 2)))
    rate = _norms(np.diff(run.fine_d, axis=0)) / h
    if observer == "ndob":
        lambda_max = float(max(np.linalg.eigvalsh(D)[-1] for D in run.fine_inertia[:: run.substeps]))
        bound = lambda_max * float(rate.max()) / gain
    else:
        bound = math.sqrt(robot.nv) * float(np.abs(np.diff(run.fine_d, axis=0)).max()) / h / gain
    return Comparison(
        observer=observer,
        gain=gain,
        discretization=obs.discretization,
        estimate=estimate,
        ideal=ideal,
        vs_truth=float(np.sqrt(np.mean(_norms(estimate - traj.d) ** 2))) / truth_rms,
        vs_ideal=float(np.sqrt(np.mean(_norms(estimate - ideal) ** 2))) / truth_rms,
        peak_vs_ideal=float(_norms(estimate - ideal).max() / _norms(traj.d).max()),
        peak_vs_truth=float(_norms(estimate - traj.d).max()),
        bound=bound,
    )


def error_model(sim: MujocoRobot, run: MujocoRun, observer: ObserverName, discretization: str) -> float:
    r"""Leading-order discrepancy between a discrete observer and its ideal response, relative to RMS truth.

    Two first-order (in :math:`\Delta t`) effects, computed from MuJoCo's own terms, not nldob's:

    - the nonlinear DOB's forward-Euler step (the paper's) freezes :math:`D`, :math:`C\dot q + G`
      and :math:`F` at the start of the step, missing :math:`\tfrac12\Delta(D\bar a + n + F)` per
      step (:math:`\bar a` the mean acceleration); its stable steps take them at the step's
      midpoint and the momentum observer's residual is trapezoidal: both second order;
    - a ``"backward_euler"`` or ``"euler"`` filter step lags (or leads) the exact one by about
      :math:`\Delta t/2`, an error :math:`\tfrac{\Delta t}2\dot d`.

    They are roughly orthogonal, so the model is the root sum of squares of their RMS values.
    """
    traj = run.trajectory
    dt = float(traj.t[1] - traj.t[0])
    truth_rms = float(np.sqrt(np.mean(_norms(traj.d) ** 2)))
    lead = 0.0
    if observer == "ndob" and discretization == "euler":
        D = run.fine_inertia[:: run.substeps]
        terms = np.array(
            [sim.nonlinear_effects(q, v) + sim.friction(v, q) for q, v in zip(traj.q, traj.v, strict=True)]
        )
        acceleration = np.diff(traj.v, axis=0) / dt
        missed = 0.5 * (np.einsum("kij,kj->ki", D[1:] - D[:-1], acceleration) + np.diff(terms, axis=0))
        lead = float(np.sqrt(np.mean(_norms(missed) ** 2))) / truth_rms
    lag = 0.0
    if discretization in ("backward_euler", "euler"):
        rate = np.diff(run.fine_d, axis=0) / float(run.fine_t[1] - run.fine_t[0])
        lag = 0.5 * dt * float(np.sqrt(np.mean(_norms(rate) ** 2))) / truth_rms
    return math.hypot(lead, lag)


def cross_validate(
    duration: float = 1.2, bandwidths_hz: tuple[float, ...] = (10.0, 100.0), names: tuple[str, ...] | None = None
) -> dict[str, Any]:
    """Every scenario, the NDOB and the momentum observer (default steps), each bandwidth: the report's numbers.

    Returns:
        ``{"duration_s", "bandwidths_hz", "scenarios": {name: {"nv", "truth_rms_nm", "runs": [...]}}}``;
        each run has the observer, bandwidth, gain, discretization, the errors of :class:`Comparison`,
        the error model and whether the ISS bound held. The ``"samples"`` entry keeps the UR5 run
        (time, truth, estimates, ideals, joint names) for the report's figure.
    """
    out: dict[str, Any] = {"duration_s": duration, "bandwidths_hz": list(bandwidths_hz), "scenarios": {}}
    for name in names or tuple(SCENARIOS):
        scenario = SCENARIOS[name]
        sim, run = simulate_scenario(scenario, duration=duration)
        robot = scenario.load()
        entry: dict[str, Any] = {
            "robot": scenario.robot,
            "floating_base": scenario.floating_base,
            "nv": robot.nv,
            "truth_rms_nm": float(np.sqrt(np.mean(_norms(run.trajectory.d) ** 2))),
            "runs": [],
        }
        for bandwidth in bandwidths_hz:
            gains = scenario_gains(robot, bandwidth)
            for observer in COMPARED:
                result = compare(robot, run, observer, gains[observer])
                ideal_error = float(_norms(result.ideal - run.trajectory.d).max())
                exact = compare(robot, run, "ndob", result.gain, "exact").vs_ideal if observer == "ndob" else None
                entry["runs"].append(
                    {
                        "observer": observer,
                        "bandwidth_hz": bandwidth,
                        "gain": result.gain,
                        "discretization": result.discretization,
                        "vs_truth": result.vs_truth,
                        "vs_ideal": result.vs_ideal,
                        "peak_vs_ideal": result.peak_vs_ideal,
                        "error_model": error_model(sim, run, observer, result.discretization),
                        "peak_vs_truth_nm": result.peak_vs_truth,
                        "iss_bound_nm": result.bound,
                        "ideal_within_bound": ideal_error <= 1.02 * result.bound,
                        "exact_vs_ideal": exact,
                    }
                )
                if name == "ur5" and bandwidth == bandwidths_hz[0]:
                    samples = entry.setdefault(
                        "samples", {"t": run.trajectory.t, "truth": run.trajectory.d, "joint_names": robot.dof_names}
                    )
                    samples[observer] = result.estimate
                    samples[f"{observer}_ideal"] = result.ideal
        out["scenarios"][name] = entry
    return out

r"""Contact events evaluated on MuJoCo: detection, false alarms, isolation, localization and force.

The plant is the robot's URDF simulated by MuJoCo
(:class:`~nldob.apps.validation.mujoco_sim.MujocoRobot`, RK4), with joint
friction (viscous and Coulomb, MuJoCo's ``frictionloss``) the observers'
model only knows approximately; the detector's model has every link's mass
and rotational inertia scaled by an independent factor in
:math:`1 \pm` ``mass_error`` and the friction scaled by ``friction_factor``.
The robot tracks random smooth joint motions (a sum of three sinusoids per
joint, frequencies 0.05–0.5 Hz, faded in and out by a smooth gate so that
the robot rests about 30 % of the time) under PD plus MuJoCo's own bias force. The logged samples carry encoder
quantization (``encoder_bits`` per revolution), white velocity noise and
white torque noise.

- *Calibration* and *validation* logs are contact-free, with independent
  motions and noise. The detector is calibrated on the first for a
  false-alarm rate; every event it finds in the second is a false alarm.
- *Contact* logs each carry one push: a force at a point drawn uniformly on
  the collision surface of a link drawn at random, pointing into the
  surface within a 20° cone about the inward normal, of a magnitude drawn
  in ``force_range_n``, ramping up over 20 ms, held 0.2–0.5 s, ramping down.

The scores are in :mod:`~nldob.apps.validation.contact_scores`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from nldob.apps.validation.mujoco_robot import MujocoRobot
from nldob.apps.validation.mujoco_sim import Push, simulate_mujoco
from nldob.contact.geometry import CollisionGeometry
from nldob.io import JointLog
from nldob.model import RobotModel
from nldob.robots import load_robot
from nldob.simulation import Trajectory
from nldob.typing import ObserverName, Vector

#: Samples per second of every log.
SAMPLE_RATE = 1000
#: Rise and fall time of a push (s).
RAMP_S = 0.02


@dataclass(frozen=True)
class ContactStudy:
    """Sizes and conditions of the evaluation.

    Attributes:
        robot: ``load_robot`` name.
        posture: Centre of the joint motion (rad), one per joint.
        links: Links that may be pushed.
        bandwidth_hz: Observer bandwidth.
        observer: ``"ndob"`` or ``"momentum"``.
        calibration_s: Seconds of contact-free calibration motion (in logs of ``free_log_s``).
        validation_s: Seconds of contact-free held-out motion.
        free_log_s: Length of each contact-free log.
        pushes: Number of contact logs (one push each).
        push_log_s: Length of each contact log.
        force_range_n: Push magnitudes (N), drawn uniformly.
        rates_per_minute: False-alarm rates the detector is calibrated for.
        viscous: Plant viscous friction of every joint (N m s/rad), an assumed order of magnitude.
        coulomb: Plant Coulomb friction of every joint (N m), likewise (MuJoCo ``frictionloss``).
        mass_error: Half-width of the relative link mass and inertia error of the detector's model.
        friction_factor: The model's friction over the plant's.
        encoder_bits: Encoder resolution (bits per revolution).
        velocity_noise: Standard deviation of the velocity noise (rad/s).
        torque_noise: Standard deviation of the torque noise (N m).
        amplitude: Amplitude of each of the three sinusoids of a joint (rad).
        seed: Seed of every draw.
    """

    robot: str = "ur5"
    posture: tuple[float, ...] = (0.0, -1.2, 1.5, -1.0, -1.57, 0.0)
    links: tuple[str, ...] = ("upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
    bandwidth_hz: float = 10.0
    observer: ObserverName = "ndob"
    calibration_s: float = 300.0
    validation_s: float = 600.0
    free_log_s: float = 30.0
    pushes: int = 60
    push_log_s: float = 3.0
    force_range_n: tuple[float, float] = (20.0, 60.0)
    rates_per_minute: tuple[float, ...] = (0.1, 1.0)
    viscous: float = 0.5
    coulomb: float = 0.5
    mass_error: float = 0.05
    friction_factor: float = 0.8
    encoder_bits: int = 20
    velocity_noise: float = 5e-4
    torque_noise: float = 0.1
    amplitude: float = 0.15
    seed: int = 0

    @classmethod
    def flange(cls) -> ContactStudy:
        """Pushes on the Panda's hand (about four minutes): 1 min of calibration, 16 pushes, none held out.

        The pushes the last joint may hardly feel (a force near joint 7's axis), where link 6 explains the
        torques as well (docs/contact-events.md).
        """
        return cls(
            robot="panda",
            posture=(0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8),  # the arm; its fingers are locked closed
            links=("panda_hand",),
            calibration_s=60.0,
            validation_s=0.0,
            free_log_s=30.0,
            pushes=16,
            push_log_s=2.5,
            rates_per_minute=(1.0,),
            seed=1,
        )

    @classmethod
    def quick(cls) -> ContactStudy:
        """A short run (about a minute): 1 min of calibration, 1 min held out, 8 pushes."""
        return cls(
            calibration_s=60.0, validation_s=60.0, free_log_s=30.0, pushes=8, push_log_s=2.5, rates_per_minute=(1.0,)
        )


# ---------------------------------------------------------------- the plant
def plant(study: ContactStudy) -> RobotModel:
    """The simulated robot: the URDF with the assumed joint friction."""
    robot = load_robot(study.robot)
    robot.set_friction(viscous=study.viscous, coulomb=study.coulomb)
    return robot


def detector_model(study: ContactStudy, rng: np.random.Generator) -> RobotModel:
    """The detector's model: link masses and inertias off by up to ``mass_error``, friction scaled."""
    robot = load_robot(study.robot)
    model = robot.model.copy()
    for joint in range(1, model.njoints):
        factor = 1.0 + study.mass_error * (2.0 * rng.random() - 1.0)
        inertia = model.inertias[joint]
        model.inertias[joint] = pin.Inertia(factor * inertia.mass, inertia.lever, factor * inertia.inertia)
    perturbed = RobotModel(model, robot.source, name=robot.name)
    perturbed.set_friction(viscous=study.friction_factor * study.viscous, coulomb=study.friction_factor * study.coulomb)
    return perturbed


def reference_motion(study: ContactStudy, nv: int, rng: np.random.Generator) -> Any:
    """Random smooth joint references ``reference(t) -> (angles, rates)``: three sinusoids per joint, gated."""
    frequency = rng.uniform(0.05, 0.5, size=(3, nv))
    phase = rng.uniform(0.0, 2.0 * math.pi, size=(3, nv))
    posture = np.array(study.posture, dtype=np.float64)
    gate_frequency = rng.uniform(0.05, 0.1)

    def reference(t: float) -> tuple[Vector, Vector]:
        # the gate g = smoothstep((w - 0.2) / 0.6), w = (1 - cos 2 pi f_g t) / 2: still while w < 0.2
        w = 0.5 - 0.5 * math.cos(2.0 * math.pi * gate_frequency * t)
        x = min(1.0, max(0.0, (w - 0.2) / 0.6))
        g = x * x * (3.0 - 2.0 * x)
        dw = 0.5 * 2.0 * math.pi * gate_frequency * math.sin(2.0 * math.pi * gate_frequency * t)
        dg = 6.0 * x * (1.0 - x) * dw / 0.6
        phase_t = 2.0 * math.pi * frequency * t + phase
        waves = np.sin(phase_t).sum(axis=0)
        angles = posture + study.amplitude * g * waves
        rates = study.amplitude * (g * (2.0 * math.pi * frequency * np.cos(phase_t)).sum(axis=0) + dg * waves)
        return angles, rates

    return reference


def _simulate(
    study: ContactStudy, sim: MujocoRobot, push: Push, duration: float, rng: np.random.Generator
) -> Trajectory:
    robot = sim.robot
    reference = reference_motion(study, robot.nv, rng)
    q0 = robot.from_joint_angles(reference(0.0)[0])
    diagonal = np.diag(robot.inertia(q0))
    omega = 2.0 * math.pi * 3.0
    torque = sim.gravity_pd(reference, kp=omega**2 * diagonal, kd=2.0 * omega * diagonal)
    return simulate_mujoco(sim, torque, push, q0, reference(0.0)[1], duration, dt=1.0 / SAMPLE_RATE).trajectory


def measured(
    study: ContactStudy, trajectory: Trajectory, names: tuple[str, ...], rng: np.random.Generator, source: str
) -> JointLog:
    """The log a robot would record: quantized angles, noisy velocities and torques."""
    lsb = 2.0 * math.pi / 2**study.encoder_bits
    position = np.round(trajectory.q / lsb) * lsb
    velocity = trajectory.v + rng.normal(0.0, study.velocity_noise, trajectory.v.shape)
    effort = trajectory.tau + rng.normal(0.0, study.torque_noise, trajectory.tau.shape)
    return JointLog(trajectory.t.copy(), position, velocity, effort, names, source=source)


def no_push(link: str) -> Push:
    """A push of zero force (a contact-free run)."""
    return Push(link, np.zeros(3), lambda t: np.zeros(3))


@dataclass(frozen=True)
class TruePush:
    """A push of a contact log: link, point (link frame), onset, end, and the force law's peak vector."""

    link: str
    point: Vector
    onset: float
    end: float
    force: Vector


def random_push(
    study: ContactStudy, geometry: CollisionGeometry, robot: RobotModel, rng: np.random.Generator
) -> TruePush:
    """A push at a uniform point of a random link's surface, into it within a 20° cone (see the module docstring)."""
    link = study.links[int(rng.integers(len(study.links)))]
    surfaces = [s for s in geometry.surfaces if s.link == link]
    areas = np.concatenate(
        [
            0.5
            * np.linalg.norm(
                np.cross(s.triangles[:, 1] - s.triangles[:, 0], s.triangles[:, 2] - s.triangles[:, 0]), axis=1
            )
            for s in surfaces
        ]
    )
    triangles = np.concatenate([s.triangles for s in surfaces])
    normals = np.concatenate([s.normals for s in surfaces])
    k = int(rng.choice(len(areas), p=areas / areas.sum()))
    u, v = rng.random(2)
    if u + v > 1.0:
        u, v = 1.0 - u, 1.0 - v
    point_joint = triangles[k, 0] + u * (triangles[k, 1] - triangles[k, 0]) + v * (triangles[k, 2] - triangles[k, 0])
    frame = robot.model.frames[robot.model.getFrameId(link)]
    to_link = frame.placement.inverse()
    point = np.asarray(to_link.act(point_joint))
    inward = -np.asarray(to_link.rotation @ normals[k])
    tilt, turn = math.radians(20.0) * math.sqrt(rng.random()), 2.0 * math.pi * rng.random()
    side = np.cross(inward, [1.0, 0.0, 0.0] if abs(inward[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    other = np.cross(inward, side)
    direction_link = math.cos(tilt) * inward + math.sin(tilt) * (math.cos(turn) * side + math.sin(turn) * other)
    onset = float(rng.uniform(1.0, study.push_log_s - 1.0))
    hold = float(rng.uniform(0.2, 0.5))
    magnitude = float(rng.uniform(*study.force_range_n))
    return TruePush(link, point, onset, onset + hold + 2.0 * RAMP_S, magnitude * direction_link)


def push_shape(push: TruePush, t: float) -> float:
    """The push's magnitude over its peak at time ``t``: raised-cosine ramps of :data:`RAMP_S` at both ends."""
    if t < push.onset or t > push.end:
        return 0.0
    rise = min(1.0, (t - push.onset) / RAMP_S, (push.end - t) / RAMP_S)
    return 0.5 - 0.5 * math.cos(math.pi * rise)


def push_law(push: TruePush, sim: MujocoRobot) -> Push:
    """The MuJoCo push of ``push``: the link-frame force turned into the world frame at every step."""
    body = sim.body_id(push.link)
    data = sim.data

    def force(t: float) -> Vector:
        return np.asarray(push_shape(push, t) * (data.xmat[body].reshape(3, 3) @ push.force))

    return Push(push.link, push.point, force)


# ------------------------------------------------------------------ the runs
@dataclass(frozen=True)
class PushLog:
    """A contact log, its push and the true external torque ``J^T f`` (MuJoCo's ``mj_jac``) per sample."""

    log: JointLog
    push: TruePush
    torque: np.ndarray


@dataclass(frozen=True)
class Logs:
    """Every log of a study."""

    calibration: list[JointLog]
    validation: list[JointLog]
    pushes: list[PushLog]
    plant: RobotModel
    model: RobotModel
    geometry: CollisionGeometry


def simulate_logs(study: ContactStudy, progress: Any = None) -> Logs:
    """Simulate the calibration, validation and contact logs of ``study`` (see the module docstring)."""
    rng = np.random.default_rng(study.seed)
    robot = plant(study)
    sim = MujocoRobot(robot, timestep=0.5 / SAMPLE_RATE)
    model = detector_model(study, rng)
    geometry = CollisionGeometry(model)
    names = robot.dof_names

    def free(seconds: float, label: str) -> list[JointLog]:
        count = max(1, math.ceil(seconds / study.free_log_s - 1e-9))
        out = []
        for i in range(count):
            trajectory = _simulate(study, sim, no_push(study.links[-1]), seconds / count, rng)
            out.append(measured(study, trajectory, names, rng, f"{label}{i}"))
            if progress is not None:
                progress(f"{label} log {i + 1}/{count}")
        return out

    calibration = free(study.calibration_s, "calibration")
    validation = free(study.validation_s, "validation") if study.validation_s > 0 else []
    pushes = []
    for i in range(study.pushes):
        truth = random_push(study, geometry, robot, rng)
        trajectory = _simulate(study, sim, push_law(truth, sim), study.push_log_s, rng)
        pushes.append(PushLog(measured(study, trajectory, names, rng, f"push{i}"), truth, trajectory.d))
        if progress is not None and (i + 1) % 10 == 0:
            progress(f"contact log {i + 1}/{study.pushes}")
    return Logs(calibration, validation, pushes, robot, model, geometry)

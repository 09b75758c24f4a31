r"""Identify a robot's dynamics, or only its payload, from contact-free logs.

:func:`identify_dynamics` puts the pieces together:

1. the logs become filtered mid-interval samples of (q, v, a, tau)
   (:mod:`nldob.fit_samples`);
2. Pinocchio's joint-torque regressor of the bodies identified: every moving
   body, or (``only_payload``) only a payload at a frame, whose columns are
   those of its joint's body moved by the frame's placement, :math:`Y_j A(X)`
   (:func:`nldob.inertial.transform`); the bodies kept as
   they are contribute their torque :math:`Y\pi^0` as known;
3. the base parameters of those columns (:mod:`nldob.identification.regressor`);
4. the physically consistent fit with friction and offsets, regularized
   toward the URDF (:mod:`nldob.identification.fit`).

Priors. A link's prior is its URDF inertia with a relative uncertainty
``prior_uncertainty`` (default :data:`PRIOR_UNCERTAINTY`: CAD inertias are
commonly off by tens of percent). A payload is unknown: its prior is *no
payload* with a wide uncertainty (:data:`PAYLOAD_SCALE` times
:data:`PAYLOAD_UNCERTAINTY`), so the logs decide its mass and centre of
mass, and an inertia they do not excite shrinks toward that of a point mass.
When links and payload are identified together, what the logs see of the
end body is shared between them as the priors say: the link stays near its
URDF, the payload takes the rest.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nldob import _checks, inertial
from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning
from nldob.fit_samples import Samples, concatenate, log_samples
from nldob.friction import DEFAULT_CUTOFF_HZ, DEFAULT_MIN_SPEED, FrictionModel
from nldob.identification import regressor
from nldob.identification.fit import BodyPrior, Fit, Problem, solve
from nldob.identification.urdf import write_urdf
from nldob.io.log import JointLog
from nldob.io.writers import Inputs
from nldob.model import RobotModel
from nldob.payload import Payload, frame_placement
from nldob.timing import VelocityScheme
from nldob.typing import Vector

#: Relative uncertainty of the URDF's link inertias.
PRIOR_UNCERTAINTY = 0.3
#: Typical payload: 1 kg, 10 cm (scales of the mass, first moments and inertias).
PAYLOAD_SCALE = np.array([1.0, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
#: Relative uncertainty of the payload prior (no payload): tens of kilograms are not excluded.
PAYLOAD_UNCERTAINTY = 10.0
#: Shortest length scale of a body's prior [m].
MIN_LENGTH = 0.02


@dataclass(frozen=True)
class Identification:
    """The identified model.

    Attributes:
        robot: The identified robot (links, payload and friction), ready for the observers.
        links: The identified robot without the payload.
        payload: The identified payload, or ``None``.
        fit: The fit and its quality (:class:`~nldob.identification.fit.Fit`).
        friction: Viscous, Coulomb and offset per joint, with the fit's R^2 and RMS; its
            offsets are what ``estimate_log(..., friction=...)`` removes from the effort.
        only_payload: Whether the links were kept as in the URDF.
        notes: What was done to the logs.
    """

    robot: RobotModel
    links: RobotModel
    payload: Payload | None
    fit: Fit
    friction: FrictionModel
    only_payload: bool
    notes: tuple[str, ...] = field(default=())

    def write_urdf(self, path: str | os.PathLike[str], inputs: Inputs = ()) -> Path:
        """Write the identified URDF (same kinematics; identified inertials, friction and payload link).

        Never over the URDF it was identified from, nor over one of ``inputs`` (the logs).
        """
        what = "payload and joint friction" if self.only_payload else "link inertials and joint friction"
        comment = f"{what} identified by nldob from {self.fit.samples} samples; kinematics of {self.links.source}"
        rewrite = None if self.only_payload else True  # kept links are rewritten only if not the URDF's own
        return write_urdf(path, self.links, self.payload, rewrite_links=rewrite, comment=comment, inputs=inputs)

    def report(self) -> str:
        """The fit table, the payload (if any) and the joint offsets, as text."""
        lines = [self.fit.table()]
        if self.payload is not None:
            lines.append(str(self.payload))
        return "\n".join(lines)


def identify_dynamics(
    robot: RobotModel,
    logs: JointLog | Sequence[JointLog],
    payload_frame: str | None = None,
    only_payload: bool = False,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    velocity: VelocityScheme = "sampled",
    prior_uncertainty: float = PRIOR_UNCERTAINTY,
    min_speed: float = DEFAULT_MIN_SPEED,
) -> Identification:
    """Identify the inertial parameters (or only a payload) and the joint friction from contact-free logs.

    Args:
        robot: The nominal robot (its URDF gives the kinematics and the prior).
        logs: One or more logs aligned to ``robot`` (:func:`nldob.read_log` with the robot),
            recorded with nothing touching the robot.
        payload_frame: Identify a rigid payload attached at this frame (e.g. ``"tool0"``).
        only_payload: Keep the URDF's links; identify only the payload (needs ``payload_frame``).
        cutoff_hz: Zero-phase low-pass cut-off for velocity and torque [Hz].
        velocity: How the logs' velocities were obtained (:data:`nldob.timing.VELOCITY_SCHEMES`):
            ``"central_difference"`` for logs whose velocities :func:`nldob.read_log` differentiated.
        prior_uncertainty: Relative uncertainty of the URDF's link inertias.
        min_speed: A joint's equation of a sample is fitted only while it moves faster than this
            [rad/s or m/s] (at rest its Coulomb friction is indeterminate), as in :func:`nldob.identify_friction`.

    Returns:
        The identification (:class:`Identification`).

    Raises:
        InvalidParameterError: A floating-base or multi-DoF robot, ``only_payload`` without a
            frame, a bad cut-off or uncertainty, or logs in which no joint moves (``min_speed``).
        UnknownRobotError: No such frame.
        LogFormatError: A log not aligned to the robot, or too short.
    """
    if robot.floating_base or not robot.accepts_joint_angles:
        raise InvalidParameterError(f"identification needs a fixed-base robot with one-DoF joints; {robot!r} is not")
    if only_payload and payload_frame is None:
        raise InvalidParameterError("only_payload needs a payload_frame (e.g. 'tool0')")
    uncertainty = _checks.positive("prior_uncertainty", prior_uncertainty)
    slowest = _checks.positive("min_speed", min_speed)
    log_list = [logs] if isinstance(logs, JointLog) else list(logs)
    if not log_list or not all(isinstance(log, JointLog) for log in log_list):
        raise LogFormatError("logs must be one or more JointLog (nldob.read_log(path, robot))")
    data = concatenate([log_samples(robot, log, cutoff_hz, velocity) for log in log_list])
    moving = np.abs(data.v) >= slowest
    if not moving.any():
        sources = ", ".join(str(log.source) for log in log_list)
        raise InvalidParameterError(
            f"{sources}: no joint of {robot.name} moves faster than {slowest:g} rad/s or m/s: neither friction nor "
            "inertia can be fitted from no motion; record the robot moving (nldob excitation makes a trajectory)"
        )
    for j in np.flatnonzero(~moving.any(axis=0)):
        warnings.warn(
            f"{robot.dof_names[j]} never moves faster than {slowest:g}: its friction is the URDF's, not fitted",
            LogWarning,
            stacklevel=2,
        )
    model = robot.model
    links = regressor.body_names(model)
    nominal = np.array([inertial.parameters(model.inertias[i]) for i in range(1, model.njoints)])
    full = regressor.torque_regressor(model, data.q, data.v, data.a)
    Q, V, A = regressor.random_states(robot, np.random.default_rng(0), full.shape[1] + 10)
    random_full = regressor.torque_regressor(model, Q, V, A)
    columns, random_columns, bodies, known = [], [], [], np.zeros(full.shape[0])
    if only_payload:
        known = full @ nominal.reshape(-1)
    else:
        columns, random_columns = [full], [random_full]
        bodies = [_link_prior(name, pi, uncertainty) for name, pi in zip(links, nominal, strict=True)]
    if payload_frame is not None:
        joint, placement = frame_placement(model, payload_frame)
        move = inertial.transform(placement)
        block = slice(10 * (joint - 1), 10 * joint)
        columns.append(full[:, block] @ move)
        random_columns.append(random_full[:, block] @ move)
        bodies.append(BodyPrior("payload", np.zeros(10), PAYLOAD_SCALE, PAYLOAD_UNCERTAINTY))
    names = regressor.body_parameter_names([body.name for body in bodies])
    problem = Problem(
        regressor=np.hstack(columns),
        known=known,
        torque=data.tau,
        velocity=data.v,
        sign=data.sign,
        used=moving,
        bodies=tuple(bodies),
        base=regressor.base_parameters(np.hstack(random_columns), names),
        joint_names=robot.dof_names,
        friction_prior=np.vstack([robot.viscous, robot.coulomb]),
    )
    fit = solve(problem)
    return _result(robot, fit, payload_frame, only_payload, data)


def _link_prior(name: str, pi: Vector, uncertainty: float) -> BodyPrior:
    """A link's prior: its URDF parameters, scaled by its mass and a length (com distance or gyration radius)."""
    mass = max(float(pi[0]), 1e-3)
    centre = np.linalg.norm(pi[1:4]) / mass
    gyration = math.sqrt(max(pi[4] + pi[6] + pi[9], 0.0) / (2.0 * mass))
    length = max(centre, gyration, MIN_LENGTH)
    scale = np.array([mass, *([mass * length] * 3), *([mass * length**2] * 6)])
    return BodyPrior(name, pi.copy(), scale, uncertainty)


def _result(
    robot: RobotModel, fit: Fit, payload_frame: str | None, only_payload: bool, data: Samples
) -> Identification:
    """The identified robot, payload and friction model from the fit."""
    model = robot.model.copy()
    if not only_payload:
        for joint in range(1, model.njoints):
            model.inertias[joint] = inertial.inertia(fit.parameters[joint - 1])
    model.damping = fit.viscous.copy()
    model.friction = fit.coulomb.copy()
    links = RobotModel(model, robot.source, name=robot.name, floating_base=False)
    links.variant = robot.variant  # the URDF written is the variant's (nldob.robots.urdf_as_loaded)
    payload = None
    identified = links
    if payload_frame is not None:
        mass, com, rotational = inertial.inertia_about_com(fit.parameters[-1])
        payload = Payload(payload_frame, mass, com, rotational)
        identified = links.with_payload(payload_frame, mass, com, rotational)
    friction = FrictionModel(
        joint_names=robot.dof_names,
        viscous=fit.viscous.copy(),
        coulomb=fit.coulomb.copy(),
        offset=fit.offset.copy(),
        r2=fit.r2.copy(),
        rms=fit.rms.copy(),
        samples=(fit.samples,) * robot.nv,
        robot=robot.name,
        notes=("identified with the rigid-body model by nldob.identify_dynamics",),
    )
    return Identification(identified, links, payload, fit, friction, only_payload, (*data.notes, *fit.notes))

r"""Robot models: the rigid-body dynamics terms of a URDF, and what the observers need of them.

The library works with the manipulator equation (Gupta & O'Malley, Eq. 1,
with joint friction made explicit)

.. math::

    D(q)\,\ddot q + C(q,\dot q)\,\dot q + G(q) + F(\dot q) = \tau + d

where :math:`\tau` is the applied actuator torque and :math:`d` the external
(contact) joint torque, :math:`d = J(q)^\top f` for a force :math:`f` at a point
with Jacobian :math:`J`. The terms come from Pinocchio:

- :math:`D(q)`: ``pinocchio.crba`` (symmetrized; ``model.armature`` on the diagonal);
- :math:`C(q,\dot q)\dot q + G(q)`: ``pinocchio.nonLinearEffects`` (RNEA, :math:`\ddot q = 0`);
  :math:`G(q)`: ``pinocchio.computeGeneralizedGravity``;
- :math:`C(q,\dot q)`: ``pinocchio.computeCoriolisMatrix`` (Christoffel form: :math:`\dot D - 2C` skew).

Pinocchio's RNEA/ABA/CRBA do not include joint friction; here
:math:`F(\dot q) = b \odot \dot q + f_c \odot \operatorname{sgn}(\dot q)` with
the viscous ``b`` and Coulomb ``f_c`` coefficients read from the URDF's
``<dynamics damping="..." friction="..."/>`` tags (``model.damping`` and
``model.friction``), overridable per joint with :meth:`RobotModel.set_friction`.

For the observers, on input checked once: the unit blocks of ``q`` and their normalization,
a step's midpoint, friction and D(q) (the model folded for a step is the NDOB's:
:func:`nldob.observers.ndob_steps.fold`). Robots are loaded by :func:`nldob.robots.load_robot`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob import payload as payloads
from nldob.exceptions import DimensionError, InvalidParameterError, RobotFileError, UnknownRobotError
from nldob.robot_variants import RobotVariant
from nldob.typing import ArrayLike, Matrix, Vector

_UNIT_NORM_TOLERANCE = 1e-3  # quaternions and (cos, sin) pairs as logged in float32 pass
_Coefficients = ArrayLike | Mapping[str, float]  # friction: a scalar, one value per coordinate, or by joint name


class RobotModel:
    """A rigid-body robot with its dynamics terms and joint friction.

    Build one with :func:`nldob.load_robot`. Every method takes the configuration
    ``q`` either as a Pinocchio configuration (``nq`` entries: a continuous
    joint as (cos, sin), a free flyer as position + unit quaternion x, y, z, w)
    or, for robots whose joints are all one-dimensional, as ``nv`` joint
    angles, which is what ``sensor_msgs/JointState`` logs.

    Attributes:
        model: The Pinocchio model (its ``damping``/``friction`` are the URDF's).
        data: A Pinocchio data owned by this object (not shared with observers).
        name: The robot's name.
        source: Path of the URDF the model was built from.
        floating_base: Whether a free-flyer root joint was added.
        joint_names: Names of the model's joints in Pinocchio order (the root
            joint first when ``floating_base``), without ``"universe"``.
        dof_names: One label per velocity coordinate (``nv`` of them): the joint
            name for one-dimensional joints, ``"<joint>.<k>"`` for the others.
        variant: How the URDF's robot was changed on loading (joints locked, subtrees
            removed, inertias repaired; :mod:`nldob.robot_variants`).
        notes: What was done on loading, one sentence each (joints locked, the repair table).
    """

    model: pin.Model
    data: pin.Data
    name: str
    source: Path
    floating_base: bool
    joint_names: tuple[str, ...]
    dof_names: tuple[str, ...]
    variant: RobotVariant
    notes: tuple[str, ...]

    def __init__(self, model: pin.Model, source: Path, name: str | None = None, floating_base: bool = False) -> None:
        """Wrap a Pinocchio model; prefer :func:`nldob.load_robot`."""
        if model.nv == 0:
            raise RobotFileError(f"{source} describes no movable joint: nothing to observe")
        self.model = model
        self.data = model.createData()
        self.name = name or model.name
        self.source = source
        self.floating_base = floating_base
        self.variant = RobotVariant()
        self.notes = ()
        joints = list(model.joints)[1:]
        self.joint_names = tuple(model.names[1:])
        dof_names: list[str] = []
        for joint_name, joint in zip(self.joint_names, joints):
            dof_names += [joint_name] if joint.nv == 1 else [f"{joint_name}.{k}" for k in range(joint.nv)]
        self.dof_names = tuple(dof_names)
        self._one_dof_joints = all(joint.nv == 1 for joint in joints)
        self._unit_blocks = tuple(
            [(int(joint.idx_q), 2) for joint in joints if joint.nq == 2 and joint.nv == 1]  # continuous: (cos, sin)
            + [(int(joint.idx_q) + 3, 4) for joint in joints if joint.nq == 7 and joint.nv == 6]  # free flyer
        )
        self._angle_joints = [(joint.idx_q, joint.idx_v, joint.nq) for joint in joints]
        self._vector_space = model.nq == model.nv  # no unit block: the midpoint is the mean
        self._half = np.full(model.nq, 0.5)  # array * array is faster than float * array
        self._viscous: Vector = np.array(model.damping, dtype=np.float64)
        self._coulomb: Vector = np.array(model.friction, dtype=np.float64)
        self._friction_kind = _friction_kind(self._viscous, self._coulomb)
        self._check_inertia()

    @property
    def locked_joints(self) -> dict[str, float]:
        """The joints locked on loading, with their values in rad or m (:attr:`variant`; read by ``read_log``)."""
        return dict(self.variant.lock_joints)

    @property
    def nq(self) -> int:
        """Size of a Pinocchio configuration."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of velocity coordinates (degrees of freedom)."""
        return int(self.model.nv)

    @property
    def accepts_joint_angles(self) -> bool:
        """Whether ``q`` may also be given as ``nv`` joint angles (all joints one-dimensional)."""
        return self._one_dof_joints

    @property
    def unit_blocks(self) -> tuple[tuple[int, int], ...]:
        """``(start, size)`` of each unit-norm block of ``q``: (cos, sin) pairs, a free flyer's quaternion."""
        return self._unit_blocks

    def __repr__(self) -> str:
        """Name, sizes and source, e.g. ``RobotModel('ur5', nq=6, nv=6, ...)``."""
        base = ", floating_base=True" if self.floating_base else ""
        return f"RobotModel({self.name!r}, nq={self.nq}, nv={self.nv}{base}, source='{self.source}')"

    def configuration(self, q: ArrayLike, name: str = "q") -> Vector:
        """Return ``q`` as a normalized Pinocchio configuration (``nq``,).

        Args:
            q: ``nq`` Pinocchio coordinates, or ``nv`` joint angles when
                :attr:`accepts_joint_angles` (continuous joints as angles).
            name: Argument name used in error messages.

        Raises:
            DimensionError: Wrong length, or a quaternion / (cos, sin) pair far
                from unit norm.
            NonFiniteError: NaN or infinity in ``q``.
        """
        array = q if isinstance(q, np.ndarray) and q.dtype == np.float64 else _checks.real_array(name, q)
        if array.shape == (self.nq,) and array.dtype == np.float64:
            if not np.isfinite(array).all():
                _checks.vector(name, array, self.nq)  # raises with the position of the bad entry
            if not self._unit_blocks:
                return array
            return self.normalized(array, name)
        if self.nq != self.nv and self._one_dof_joints and array.shape == (self.nv,):
            return self.from_joint_angles(_checks.vector(name, array, self.nv))
        if array.shape == (self.nq,):
            return self.configuration(_checks.vector(name, array, self.nq), name)
        accepted = f"({self.nq},)" + (
            f" or ({self.nv},) joint angles" if self.nq != self.nv and self._one_dof_joints else ""
        )
        raise DimensionError(f"{name} has shape {array.shape}, expected {accepted}")

    def normalized(self, q: Vector, name: str = "q") -> Vector:
        r"""A copy of a finite (``nq``,) float ``q`` with each unit block divided by its norm.

        Each block :math:`b` of :attr:`unit_blocks` becomes :math:`b/\|b\|` once
        :math:`|\|b\| - 1| \le 10^{-3}` (float32 logs pass); shape and finiteness are the caller's
        checks. :math:`\|b\|^2` is summed left to right in Python floats, the order
        :meth:`normalized_rows` uses column by column: a log and its samples agree to the last bit.

        Raises:
            DimensionError: A block whose norm is far from 1 (the message names it).
        """
        out: Vector = q.copy()
        for start, size in self._unit_blocks:
            square = 0.0
            for x in out[start : start + size].tolist():
                square += x * x
            norm = math.sqrt(square)
            if abs(norm - 1.0) > _UNIT_NORM_TOLERANCE:
                raise DimensionError(
                    f"{name}[{start}:{start + size}] has norm {norm:.6g}; "
                    "a quaternion or (cos, sin) pair must have norm 1"
                )
            out[start : start + size] /= norm
        return out

    def normalized_rows(self, Q: Matrix, name: str = "Q") -> Matrix:
        """:meth:`normalized` for every row of a finite (N, ``nq``) array (``Q`` itself if it has no unit block).

        Raises:
            DimensionError: A row with a unit block far from norm 1 (named in the message).
        """
        if not self._unit_blocks:
            return Q
        out: Matrix = np.array(Q, dtype=np.float64, order="C")
        for start, size in self._unit_blocks:
            block = out[:, start : start + size]
            square = np.zeros(out.shape[0])
            for column in block.T:
                square += column * column
            norms = np.sqrt(square)
            bad = np.abs(norms - 1.0) > _UNIT_NORM_TOLERANCE
            if bad.any():
                k = int(np.argmax(bad))
                self.configuration(Q[k], name=f"{name}[{k}]")  # raises, naming the row
            block /= norms[:, np.newaxis]
        return out

    def from_joint_angles(self, angles: ArrayLike) -> Vector:
        """Turn ``nv`` joint angles (continuous joints included) into a configuration."""
        if not self._one_dof_joints:
            raise DimensionError(f"{self.name} has multi-DoF joints; give q as a ({self.nq},) configuration")
        values = _checks.vector("joint angles", angles, self.nv)
        q = np.empty(self.nq)
        for idx_q, idx_v, nq in self._angle_joints:
            if nq == 2:
                q[idx_q], q[idx_q + 1] = np.cos(values[idx_v]), np.sin(values[idx_v])
            else:
                q[idx_q] = values[idx_v]
        return q

    def joint_angles(self, q: ArrayLike) -> Vector:
        """Inverse of :meth:`from_joint_angles`: one angle per joint, continuous ones in (-pi, pi]."""
        config = self.configuration(q)
        if not self._one_dof_joints:
            raise DimensionError(f"{self.name} has multi-DoF joints, which have no single angle")
        angles = np.empty(self.nv)
        for idx_q, idx_v, nq in self._angle_joints:
            angles[idx_v] = np.arctan2(config[idx_q + 1], config[idx_q]) if nq == 2 else config[idx_q]
        return angles

    def velocity(self, v: ArrayLike, name: str = "v") -> Vector:
        """Return ``v`` as a finite (``nv``,) float vector or raise."""
        if isinstance(v, np.ndarray) and v.shape == (self.nv,) and v.dtype == np.float64 and np.isfinite(v).all():
            return v
        return _checks.vector(name, v, self.nv)

    def inertia(self, q: ArrayLike) -> Matrix:
        """Joint-space inertia matrix D(q), symmetric positive definite (nv, nv); CRBA."""
        return _symmetric(pin.crba(self.model, self.data, self.configuration(q)))

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> Vector:
        """C(q, v) v + G(q), (nv,); RNEA with zero acceleration."""
        return np.array(pin.nonLinearEffects(self.model, self.data, self.configuration(q), self.velocity(v)))

    def coriolis(self, q: ArrayLike, v: ArrayLike) -> Vector:
        """Coriolis and centrifugal torque C(q, v) v, (nv,)."""
        config = self.configuration(q)
        nle = pin.nonLinearEffects(self.model, self.data, config, self.velocity(v))
        return np.array(nle - pin.computeGeneralizedGravity(self.model, self.data, config))

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> Matrix:
        """Coriolis matrix C(q, v) in Christoffel form (D-dot minus 2C is skew-symmetric), (nv, nv)."""
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, self.configuration(q), self.velocity(v)))

    def gravity(self, q: ArrayLike) -> Vector:
        """Generalized gravity G(q), (nv,)."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q)))

    def friction(self, v: ArrayLike) -> Vector:
        """Joint friction F(v) = b * v + f_c * sign(v), (nv,); sign(0) = 0."""
        velocity = self.velocity(v)
        return self._viscous * velocity + self._coulomb * np.sign(velocity)

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> Vector:
        """Torque D(q) a + C(q, v) v + G(q) + F(v) needed for acceleration ``a`` (no external torque)."""
        acc = _checks.vector("a", a, self.nv)
        torque: Vector = np.array(pin.rnea(self.model, self.data, self.configuration(q), self.velocity(v), acc))
        torque += self.friction(v)
        return torque

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike, d: ArrayLike | None = None) -> Vector:
        """Acceleration D(q)^-1 (tau + d - C(q, v) v - G(q) - F(v)), (nv,); ABA."""
        effort = _checks.vector("tau", tau, self.nv) - self.friction(v)
        if d is not None:
            effort = effort + _checks.vector("d", d, self.nv)
        return np.array(pin.aba(self.model, self.data, self.configuration(q), self.velocity(v), effort))

    def midpoint(self, q0: Vector, q1: Vector) -> Vector:
        r"""The configuration halfway between two checked configurations, (``nq``,).

        :math:`q_0 \oplus \tfrac12 (q_1 \ominus q_0)` (``pinocchio.interpolate``): the geodesic
        midpoint for quaternions and (cos, sin) pairs, the mean when ``nq == nv``.
        """
        if self._vector_space:
            return self._half * (q0 + q1)
        return np.asarray(pin.interpolate(self.model, q0, q1, 0.5), dtype=np.float64)

    def midpoints(self, Q: Matrix) -> Matrix:
        """:meth:`midpoint` of consecutive rows of ``Q``, (len(Q) - 1, ``nq``); the same bits as row by row."""
        if self._vector_space:
            return self._half * (Q[:-1] + Q[1:])
        return np.array([self.midpoint(q0, q1) for q0, q1 in itertools.pairwise(Q)]).reshape(-1, self.nq)

    def friction_unchecked(self, v: Vector) -> Vector | None:
        r""":math:`F(\dot q) = b \odot \dot q + f_c \odot \operatorname{sgn}(\dot q)` of checked ``v`` (a row or rows).

        Terms whose coefficients are all zero are left out (they add exactly
        zero, so no result changes); ``None`` when the robot has no friction,
        so that an observer can skip the subtraction too.
        """
        kind = self._friction_kind
        if kind == _VISCOUS:
            return self._viscous * v
        if kind == _NONE:
            return None
        if kind == _COULOMB:
            return self._coulomb * np.sign(v)
        return self._viscous * v + self._coulomb * np.sign(v)

    def friction_terms(self) -> tuple[Vector | None, Vector | None]:
        """The viscous and Coulomb coefficients :meth:`friction_unchecked` uses, ``None`` for a term it leaves out.

        The arrays themselves, not copies (do not write into them): a compiled kernel
        forms the same terms from them in the same order.
        """
        kind = self._friction_kind
        return (self._viscous if kind & _VISCOUS else None, self._coulomb if kind & _COULOMB else None)

    def inertia_unchecked(self, data: pin.Data, q: Vector) -> Matrix:
        """D(q) for a checked, normalized configuration, computed in ``data`` (a data of :attr:`model`).

        CRBA; symmetrized only if this Pinocchio's Python ``crba`` fills the
        upper triangle alone (older versions; checked once, at construction).
        """
        M: Matrix = pin.crba(self.model, data, q)
        return M if self._crba_full else _symmetric(M)

    def with_payload(self, frame: str, mass: float, com: ArrayLike, inertia: ArrayLike | None = None) -> RobotModel:
        """This robot carrying a rigid payload at ``frame`` (see :func:`nldob.payload.make_payload`); same source."""
        payload = payloads.make_payload(frame, mass, com, inertia)
        out = RobotModel(payloads.attach(self.model, payload), self.source, self.name, self.floating_base)
        out.set_friction(viscous=self._viscous, coulomb=self._coulomb)
        out.variant, out.notes = self.variant, self.notes
        return out

    @property
    def viscous(self) -> Vector:
        """Viscous friction coefficients b per velocity coordinate (a copy)."""
        return np.copy(self._viscous)

    @property
    def coulomb(self) -> Vector:
        """Coulomb friction levels f_c per velocity coordinate (a copy)."""
        return np.copy(self._coulomb)

    def set_friction(self, viscous: _Coefficients | None = None, coulomb: _Coefficients | None = None) -> None:
        """Override the URDF's joint friction.

        Args:
            viscous: Viscous coefficients (N s/m or N m s/rad): a scalar for every
                coordinate, an (nv,) array, or a mapping from joint name to value
                (joints not named keep their value).
            coulomb: Coulomb friction levels (N or N m), same forms.

        Raises:
            DimensionError: Wrong array length.
            UnknownRobotError: A joint name the robot does not have.
            InvalidParameterError: A negative or non-finite coefficient.
        """
        if viscous is not None:
            self._viscous = self._coefficients("viscous", viscous, self._viscous)
        if coulomb is not None:
            self._coulomb = self._coefficients("coulomb", coulomb, self._coulomb)
        self._friction_kind = _friction_kind(self._viscous, self._coulomb)

    def _coefficients(self, name: str, value: Any, current: Vector) -> Vector:
        out: Vector
        if isinstance(value, Mapping):
            out = np.copy(current)
            for joint, coefficient in value.items():
                if joint not in self.dof_names:
                    raise UnknownRobotError(
                        f"{name} friction names joint {joint!r}; {self.name} has {list(self.dof_names)}"
                    )
                out[self.dof_names.index(joint)] = _checks.scalar(f"{name}[{joint!r}]", coefficient)
        else:
            array = _checks.real_array(name, value)
            out = np.full(self.nv, float(array)) if array.ndim == 0 else np.copy(_checks.vector(name, array, self.nv))
        if not np.isfinite(out).all() or (out < 0).any():
            raise InvalidParameterError(f"{name} friction must be finite and >= 0, got {out}")
        return out

    def neutral(self) -> Vector:
        """The neutral configuration (zero angles, identity base orientation)."""
        return np.array(pin.neutral(self.model))

    def random_configuration(self, rng: np.random.Generator) -> Vector:
        """A configuration drawn uniformly within the joint limits.

        Unbounded limits (continuous joints, a free flyer's position) are replaced by [-pi, pi]
        (in m for a position: the inertia does not depend on it); orientations are uniform on
        SO(3). Draws from ``rng`` only, so seeded generators give reproducible configurations.
        """
        if not isinstance(rng, np.random.Generator):
            raise InvalidParameterError(
                f"rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), got {type(rng).__name__}"
            )
        lower = np.array(self.model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(self.model.upperPositionLimit, dtype=np.float64)
        span_ok = (np.abs(lower) < 1e6) & (np.abs(upper) < 1e6)  # URDFs mark "unbounded" with huge values
        lower = np.where(span_ok, lower, -np.pi)
        upper = np.where(span_ok, upper, np.pi)
        q = lower + (upper - lower) * rng.random(self.nq)
        for start, size in self._unit_blocks:
            block = rng.normal(size=size)
            q[start : start + size] = block / np.linalg.norm(block)
        return q

    def _check_inertia(self) -> None:
        upper = pin.crba(self.model, self.data, self.random_configuration(np.random.default_rng(1)))
        self._crba_full = bool(np.array_equal(upper, upper.T))
        rng = np.random.default_rng(0)
        for q in (self.neutral(), self.random_configuration(rng)):
            eigenvalues = np.linalg.eigvalsh(self.inertia(q))
            if not np.isfinite(eigenvalues).all() or eigenvalues[0] <= 0.0:
                raise RobotFileError(
                    f"{self.source}: the inertia matrix is not positive definite (smallest eigenvalue "
                    f"{eigenvalues[0]:.3g}); some moving link has no mass or inertia"
                )


def inertia_eigenvalue_range(robot: RobotModel, samples: int = 200, seed: int = 0) -> tuple[float, float]:
    """Smallest and largest eigenvalue of D(q) over the neutral and ``samples`` random configurations.

    The workspace's extremes that the NDOB's gain for a bandwidth and its cut-offs follow
    (:mod:`nldob.bandwidth`); configurations drawn within the joint limits, seeded.
    """
    if not isinstance(robot, RobotModel):
        raise TypeError(f"robot must be a RobotModel from nldob.load_robot, got {type(robot).__name__}")
    rng = np.random.default_rng(_checks.count("seed", seed))
    samples = _checks.count("samples", samples)
    configurations = [robot.neutral()] + [robot.random_configuration(rng) for _ in range(samples)]
    smallest, largest = math.inf, 0.0
    for q in configurations:
        eigenvalues = np.linalg.eigvalsh(robot.inertia(q))
        smallest, largest = min(smallest, float(eigenvalues[0])), max(largest, float(eigenvalues[-1]))
    return smallest, largest


_NONE, _VISCOUS, _COULOMB, _BOTH = 0, 1, 2, 3


def _friction_kind(viscous: Vector, coulomb: Vector) -> int:
    """Which friction terms are non-zero: ``_NONE``, ``_VISCOUS``, ``_COULOMB`` or ``_BOTH``."""
    return (_VISCOUS if viscous.any() else _NONE) | (_COULOMB if coulomb.any() else _NONE)


def _symmetric(upper: Matrix) -> Matrix:
    """The symmetric matrix whose upper triangle is that of ``upper`` (CRBA fills it)."""
    symmetric: Matrix = np.triu(upper) + np.triu(upper, 1).T
    return symmetric

r"""The robot of a URDF simulated by MuJoCo, an engine independent of Pinocchio.

Pinocchio computing both the simulation and the observers' model cannot catch
a wrong sign or a missed term; MuJoCo shares no code with it. This module
builds a MuJoCo model from the *same* URDF, simulates it under a controller
while a known force pushes a body, and logs what the observers need in
Pinocchio's coordinates, with the truth :math:`d = J^\top f` from MuJoCo's own
Jacobian (``mj_jac`` at the point of application).

Model. The URDF with its ``<visual>``/``<collision>`` elements removed and a
``<mujoco><compiler discardvisual="true" fusestatic="false"
balanceinertia="false"/></mujoco>`` block is compiled by MuJoCo's URDF parser
(``mujoco.MjSpec.from_string``): it keeps the inertias as written and reads
``<dynamics damping>`` into ``dof_damping``. With ``floating_base`` a free
joint is added to the root link's body. ``dof_damping``, ``dof_frictionloss``
and ``dof_armature`` are then set from the :class:`~nldob.model.RobotModel`
(viscous, Coulomb, armature) so both engines describe the same plant; a
coefficient MuJoCo already read from the URDF is checked to agree. Contacts,
joint limits and equality constraints (the Panda's mimic finger) are
disabled, since the observers model none of them. MuJoCo's
``frictionloss`` is a regularized constraint, not the exact
:math:`f_c\,\mathrm{sgn}(\dot q)` law; the validation robots have none.

Coordinates. Joints are matched by name. A Pinocchio continuous joint stores
:math:`(\cos\theta, \sin\theta)`, MuJoCo's hinge :math:`\theta`. For the free
joint MuJoCo's ``qpos`` is :math:`(p, w, x, y, z)` and its ``qvel`` is
:math:`(v_{world}, \omega_{body})`, while Pinocchio's configuration is
:math:`(p, x, y, z, w)` and its free-flyer tangent :math:`(v_{body},
\omega_{body})`, :math:`v_{body} = R^\top v_{world}`. With
:math:`T = \mathrm{diag}(R, I, I, \dots)`,

.. math::

    \dot q_{mj} = T\,\dot q_{pin}, \qquad f_{pin} = T^\top f_{mj} \ \text{(equal power)}, \qquad
    D_{pin} = T^\top M_{mj} T, \qquad
    n_{pin} = T^\top\big(b_{mj} + M_{mj}\,\dot T \dot q_{pin}\big),

where :math:`b_{mj}` is ``qfrc_bias`` and :math:`\dot T\dot q_{pin} =
(\omega_{world}\times v_{world}, 0)` because :math:`\ddot q_{mj} = T\ddot q_{pin}
+ \dot T\dot q_{pin}`.

The simulation itself is :mod:`nldob.apps.validation.mujoco_sim`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError, RobotFileError, UnknownRobotError
from nldob.model import RobotModel
from nldob.robot_variants import RobotVariant, remove_subtrees
from nldob.simulation import TorqueLaw
from nldob.typing import ArrayLike, Matrix, Vector


def import_mujoco() -> Any:
    """Import MuJoCo, or explain how to install the optional ``validate`` extra."""
    try:
        import mujoco
    except ImportError as error:
        raise ImportError(
            "the MuJoCo cross-validation needs the optional 'validate' extra: pip install 'nldob[validate]' "
            "(it installs mujoco>=3.2 from PyPI)"
        ) from error
    return mujoco


def urdf_for_mujoco(text: str, variant: RobotVariant | None = None) -> str:
    """The URDF ``text`` without visuals and collisions, with the MuJoCo compiler options added.

    With a robot's ``variant``, its subtrees are removed (as :func:`nldob.load_robot` does) and its
    locked joints made fixed, which is the same robot for joints locked at 0 (others are refused).
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise RobotFileError(f"cannot parse the URDF for MuJoCo: {error}") from error
    if variant is not None:
        remove_subtrees(root, variant.remove_subtrees, "the URDF for MuJoCo")
        locks = dict(variant.lock_joints)
        for joint in root.iter("joint"):
            name = joint.get("name")
            if name in locks and locks[name] != 0.0:
                raise InvalidParameterError(f"the MuJoCo model cannot lock joint {name!r} away from 0")
            if name in locks:
                joint.set("type", "fixed")
                for tag in ("mimic", "axis", "limit", "dynamics"):
                    for element in joint.findall(tag):
                        joint.remove(element)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    block = root.find("mujoco")
    if block is None:
        block = ET.SubElement(root, "mujoco")
    compiler = block.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(block, "compiler")
    compiler.attrib.update({"discardvisual": "true", "fusestatic": "false", "balanceinertia": "false"})
    return ET.tostring(root, encoding="unicode")


def _root_link(text: str) -> str:
    root = ET.fromstring(text)
    children = {joint.find("child").get("link") for joint in root.iter("joint") if joint.find("child") is not None}  # type: ignore[union-attr]
    roots = [link.get("name") for link in root.iter("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise RobotFileError(f"a URDF needs exactly one root link, found {roots}")
    return str(roots[0])


class MujocoRobot:
    """A :class:`~nldob.model.RobotModel`'s URDF compiled and simulated by MuJoCo.

    Args:
        robot: The model whose URDF, friction and armature are used.
        timestep: MuJoCo's integration step in seconds.

    Attributes:
        robot: The Pinocchio-side model.
        mujoco: The ``mujoco`` module (imported on construction: an optional dependency).
        model: The ``mujoco.MjModel``.
        data: The ``mujoco.MjData`` stepped by :func:`~nldob.apps.validation.mujoco_sim.simulate_mujoco`.

    MuJoCo ships no type information, so its objects are typed ``Any`` here.
    """

    robot: RobotModel
    mujoco: Any
    model: Any
    data: Any

    def __init__(self, robot: RobotModel, timestep: float = 1e-4) -> None:
        """Compile the model and map the coordinates; see the class docstring."""
        self.mujoco = mujoco = import_mujoco()
        self.robot = robot
        text = robot.source.read_text()
        spec = mujoco.MjSpec.from_string(urdf_for_mujoco(text, robot.variant))
        if robot.floating_base:
            name = _root_link(text)
            body = spec.body(name) if hasattr(spec, "body") else spec.find_body(name)
            body.add_freejoint()
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self.model.opt.timestep = _checks.positive("timestep", timestep)
        self.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        off = mujoco.mjtDisableBit
        self.model.opt.disableflags |= off.mjDSBL_CONTACT | off.mjDSBL_LIMIT | off.mjDSBL_EQUALITY
        self._map_coordinates()
        self._copy_friction()

    # ------------------------------------------------------------ mapping
    def _map_coordinates(self) -> None:
        mujoco, m, pin_model = self.mujoco, self.model, self.robot.model
        self._qpos_index = np.zeros(self.robot.nv, dtype=int)  # MuJoCo qpos of each 1-DoF joint
        self._dof_index = np.zeros(self.robot.nv, dtype=int)  # MuJoCo dof of each Pinocchio velocity coordinate
        self._angles: list[tuple[int, int, int]] = []  # (pin idx_q, pin nq, mj qpos) of 1-DoF joints
        self._free: tuple[int, int, int, int] | None = None  # pin idx_q, pin idx_v, mj qpos adr, mj dof adr
        for joint, name in zip(list(pin_model.joints)[1:], self.robot.joint_names, strict=True):
            if joint.nv == 6:
                free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
                if len(free) != 1:
                    raise RobotFileError(f"MuJoCo model of {self.robot.name} has {len(free)} free joints, expected 1")
                adr, dof = int(m.jnt_qposadr[free[0]]), int(m.jnt_dofadr[free[0]])
                self._free = (joint.idx_q, joint.idx_v, adr, dof)
                self._dof_index[joint.idx_v : joint.idx_v + 6] = np.arange(dof, dof + 6)
                continue
            if joint.nv != 1:
                raise RobotFileError(f"joint {name!r} has {joint.nv} DoF; the MuJoCo bridge maps 1-DoF and free joints")
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise UnknownRobotError(f"MuJoCo model of {self.robot.name} has no joint {name!r}")
            self._dof_index[joint.idx_v] = int(m.jnt_dofadr[j])
            self._angles.append((joint.idx_q, joint.nq, int(m.jnt_qposadr[j])))
        if sorted(self._dof_index) != list(range(m.nv)):
            raise RobotFileError(f"MuJoCo has {m.nv} DoF for the {self.robot.nv} of {self.robot.name}")

    def _copy_friction(self) -> None:
        m, robot = self.model, self.robot
        urdf_damping = np.array(m.dof_damping)[self._dof_index]
        viscous, coulomb = robot.viscous, robot.coulomb
        armature = np.array(robot.model.armature, dtype=np.float64)
        if self._free is not None:
            base = slice(self._free[1], self._free[1] + 3)
            for label, values in (("viscous", viscous), ("armature", armature)):
                if np.ptp(values[base]) > 0:
                    raise InvalidParameterError(
                        f"{label} on the base's linear coordinates must be equal for MuJoCo (world frame), "
                        f"got {values[base]}"
                    )
        joints = np.ones(robot.nv, dtype=bool)
        if self._free is not None:
            joints[self._free[1] : self._free[1] + 6] = False
        model_damping = np.array(robot.model.damping, dtype=np.float64)
        if not np.allclose(urdf_damping[joints], model_damping[joints], rtol=1e-9, atol=1e-12):
            raise RobotFileError(f"MuJoCo read damping {urdf_damping} from the URDF, Pinocchio {model_damping}")
        m.dof_damping[self._dof_index] = viscous
        m.dof_frictionloss[self._dof_index] = coulomb
        m.dof_armature[self._dof_index] = armature
        if not coulomb.any():
            m.opt.disableflags |= self.mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS

    # -------------------------------------------------------- conversions
    def to_mujoco(self, q: ArrayLike, v: ArrayLike) -> tuple[Vector, Vector]:
        """MuJoCo ``(qpos, qvel)`` of a Pinocchio configuration and velocity."""
        config, velocity = self.robot.configuration(q), self.robot.velocity(v)
        qpos, qvel = np.zeros(self.model.nq), np.zeros(self.model.nv)
        for idx_q, nq, adr in self._angles:
            qpos[adr] = np.arctan2(config[idx_q + 1], config[idx_q]) if nq == 2 else config[idx_q]
        qvel[self._dof_index] = velocity
        if self._free is not None:
            idx_q, idx_v, adr, dof = self._free
            qpos[adr : adr + 3] = config[idx_q : idx_q + 3]
            x, y, z, w = config[idx_q + 3 : idx_q + 7]
            qpos[adr + 3 : adr + 7] = (w, x, y, z)
            qvel[dof : dof + 3] = self._rotation(config) @ velocity[idx_v : idx_v + 3]
        return qpos, qvel

    def to_pinocchio(self, qpos: ArrayLike, qvel: ArrayLike) -> tuple[Vector, Vector]:
        """Pinocchio ``(q, v)`` of a MuJoCo state."""
        qpos = _checks.vector("qpos", qpos, self.model.nq)
        qvel = _checks.vector("qvel", qvel, self.model.nv)
        q = np.zeros(self.robot.nq)
        for idx_q, nq, adr in self._angles:
            if nq == 2:
                q[idx_q], q[idx_q + 1] = np.cos(qpos[adr]), np.sin(qpos[adr])
            else:
                q[idx_q] = qpos[adr]
        v = qvel[self._dof_index].copy()
        if self._free is not None:
            idx_q, idx_v, adr, dof = self._free
            q[idx_q : idx_q + 3] = qpos[adr : adr + 3]
            w, x, y, z = qpos[adr + 3 : adr + 7] / np.linalg.norm(qpos[adr + 3 : adr + 7])
            q[idx_q + 3 : idx_q + 7] = (x, y, z, w)
            v[idx_v : idx_v + 3] = self._rotation(q).T @ qvel[dof : dof + 3]
        return q, v

    def _rotation(self, q: Vector) -> Matrix:
        """Base rotation R (body to world) of a Pinocchio configuration (identity without a free flyer)."""
        if self._free is None:
            return np.eye(3)
        x, y, z, w = q[self._free[0] + 3 : self._free[0] + 7]
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )

    def transform(self, q: Vector) -> Matrix:
        """T (MuJoCo dof order rows, Pinocchio coordinate columns) with ``qvel = T v``."""
        T = np.zeros((self.model.nv, self.robot.nv))
        T[self._dof_index, np.arange(self.robot.nv)] = 1.0
        if self._free is not None:
            idx_v, dof = self._free[1], self._free[3]
            T[dof : dof + 3, idx_v : idx_v + 3] = self._rotation(q)
        return T

    def generalized_force(self, q: ArrayLike, force: ArrayLike) -> Vector:
        """A MuJoCo generalized force (``qfrc``, MuJoCo dof order) in Pinocchio coordinates, ``T^T f``."""
        generalized: Vector = self.transform(self.robot.configuration(q)).T @ _checks.vector(
            "force", force, self.model.nv
        )
        return generalized

    def mujoco_force(self, q: ArrayLike, force: ArrayLike) -> Vector:
        """A Pinocchio generalized force as a MuJoCo ``qfrc`` (``T f``; T is orthogonal)."""
        return self.transform(self.robot.configuration(q)) @ _checks.vector("force", force, self.robot.nv)

    # ------------------------------------------------- dynamics from MuJoCo
    def _forward(self, q: ArrayLike, v: ArrayLike) -> Any:
        mujoco, data = self.mujoco, self._scratch
        data.qpos[:], data.qvel[:] = self.to_mujoco(q, v)
        data.qfrc_applied[:] = 0.0
        data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, data)
        return data

    def full_inertia(self, data: Any) -> Matrix:
        """MuJoCo's dense inertia matrix (MuJoCo dof order) of a ``mujoco.MjData`` after ``mj_forward``."""
        M = np.zeros((self.model.nv, self.model.nv))
        if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
            self.mujoco.mj_fullM(self.model, M, data.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            self.mujoco.mj_fullM(self.model, data, M)
        return M

    def inertia(self, q: ArrayLike) -> Matrix:
        """MuJoCo's joint-space inertia (``mj_fullM``) in Pinocchio coordinates, ``T^T M T``."""
        config = self.robot.configuration(q)
        data = self._forward(config, np.zeros(self.robot.nv))
        T = self.transform(config)
        inertia: Matrix = T.T @ self.full_inertia(data) @ T
        return inertia

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> Vector:
        """MuJoCo's bias force (``qfrc_bias``) in Pinocchio coordinates, ``T^T (b + M Tdot v)``."""
        config, velocity = self.robot.configuration(q), self.robot.velocity(v)
        data = self._forward(config, velocity)
        T = self.transform(config)
        bias = np.array(data.qfrc_bias)
        if self._free is not None:
            dof = self._free[3]
            omega_world = T[dof : dof + 3, self._free[1] : self._free[1] + 3] @ data.qvel[dof + 3 : dof + 6]
            drift = np.zeros(self.model.nv)
            drift[dof : dof + 3] = np.cross(omega_world, data.qvel[dof : dof + 3])
            bias = bias + self.full_inertia(data) @ drift
        effects: Vector = T.T @ bias
        return effects

    def friction(self, v: ArrayLike, q: ArrayLike | None = None) -> Vector:
        """MuJoCo's joint damping force as friction, ``-T^T qfrc_damper`` (at ``q``, neutral if not given)."""
        config = self.robot.neutral() if q is None else self.robot.configuration(q)
        data = self._forward(config, v)
        friction: Vector = -(self.transform(config).T @ np.array(data.qfrc_damper))
        return friction

    def gravity_pd(
        self, reference: Callable[[float], tuple[ArrayLike, ArrayLike]], kp: ArrayLike, kd: ArrayLike
    ) -> TorqueLaw:
        """A joint PD controller plus MuJoCo's own bias force ``qfrc_bias``, on the actuated joints.

        Args:
            reference: ``reference(t) -> (angles, rates)`` of the 1-DoF joints, in Pinocchio order
                (continuous joints as angles).
            kp: Stiffness (N m/rad), a scalar or one per 1-DoF joint.
            kd: Damping (N m s/rad), likewise.

        Returns:
            ``torque(t, q, v)`` in Pinocchio coordinates, zero on a free flyer.
        """
        joints = np.ones(self.robot.nv, dtype=bool)
        if self._free is not None:
            joints[self._free[1] : self._free[1] + 6] = False
        stiffness, damping = np.asarray(kp, dtype=np.float64), np.asarray(kd, dtype=np.float64)

        def torque(t: float, q: Vector, v: Vector) -> Vector:
            qpos, _ = self.to_mujoco(q, v)
            angles = np.array([qpos[adr] for _, _, adr in self._angles])
            target, rate = (np.asarray(x, dtype=np.float64) for x in reference(t))
            error = np.angle(np.exp(1j * (target - angles)))  # wrap, for continuous joints
            tau = np.zeros(self.robot.nv)
            bias = self.generalized_force(q, self._forward(q, v).qfrc_bias)
            tau[joints] = bias[joints] + stiffness * error + damping * (rate - v[joints])
            return tau

        return torque

    # ------------------------------------------------------------ the push
    def body_id(self, body: str) -> int:
        """MuJoCo id of a URDF link."""
        index = int(self.mujoco.mj_name2id(self.model, self.mujoco.mjtObj.mjOBJ_BODY, body))
        if index <= 0:
            raise UnknownRobotError(f"MuJoCo model of {self.robot.name} has no moving body {body!r}")
        return index

    def apply_push(self, data: Any, body: int, point: Vector, force: Vector) -> Vector:
        """Set ``data.xfrc_applied`` for a world-frame ``force`` at the body-fixed ``point``; return the world point."""
        world: Vector = data.xpos[body] + data.xmat[body].reshape(3, 3) @ point
        data.xfrc_applied[:] = 0.0
        data.xfrc_applied[body, :3] = force
        data.xfrc_applied[body, 3:] = np.cross(world - data.xipos[body], force)
        return world

    def push_torque(self, data: Any, body: int, point: Vector, force: Vector, q: Vector) -> Vector:
        """The truth ``J^T f``: MuJoCo's ``mj_jac`` at the body-fixed ``point``, in Pinocchio coordinates."""
        world = data.xpos[body] + data.xmat[body].reshape(3, 3) @ point
        jacp = np.zeros((3, self.model.nv))
        self.mujoco.mj_jac(self.model, data, jacp, None, world.reshape(3, 1), body)
        torque: Vector = self.transform(q).T @ (jacp.T @ force)
        return torque

r"""The Cartesian wrench at a frame that explains an external joint-torque estimate.

A wrench :math:`w = (f, m)` applied at the origin of a frame, with axes
aligned to the world, produces the joint torque :math:`d = J(q)^\top w`, where
:math:`J` is the frame's 6 x nv Jacobian in ``pinocchio.LOCAL_WORLD_ALIGNED``
(linear rows first; ``pinocchio.computeFrameJacobian``). Given an estimate
:math:`\hat d`, the wrench is the damped least-squares solution

.. math::

    \hat w = \arg\min_w \|J^\top w - \hat d\|^2 + \lambda^2 \|w\|^2
           = (J J^\top + \lambda^2 I)^{-1} J\,\hat d
           = \sum_i \frac{\sigma_i}{\sigma_i^2 + \lambda^2}\, u_i\, v_i^\top \hat d,

computed from the SVD :math:`J = \sum_i \sigma_i u_i v_i^\top` over its
:math:`r = \min(6, n_v)` singular values. The damping is the singular-region
rule of Nakamura & Hanafusa (1986) and Chiaverini (1997):

.. math::

    \lambda^2 = \begin{cases} 0 & \sigma_{\min} \ge \varepsilon \\
                \lambda_{\max}^2\,\big(1 - (\sigma_{\min}/\varepsilon)^2\big) & \sigma_{\min} < \varepsilon \end{cases}

so away from singularities the result is the exact least-squares wrench
(:math:`J^{-\top}\hat d` for a 6-joint arm) and near one the badly observed
direction is damped instead of amplified. Defaults: :data:`SINGULAR_THRESHOLD`
:math:`\varepsilon` = 0.01 and :data:`MAX_DAMPING` :math:`\lambda_{\max}` =
0.01, in the Jacobian's units (m per rad for the linear rows, rad per rad for
the angular ones). :math:`\sigma < 0.01` is a direction in which the tool
moves less than 1 cm per radian of joint motion, where the undamped solution
would amplify joint-torque errors more than 100 times; with the damping the
gain :math:`\sigma/(\sigma^2+\lambda^2)` stays below :math:`1/(2\lambda_{\max})` = 50.
For scale: over 2000 uniformly drawn configurations (seed 0) the smallest
singular value of the UR5's ``tool0`` Jacobian is below 0.01 in about 12 %
of them (median 0.074), the Panda's ``panda_hand_tcp`` in about 6 %
(median 0.091). A :class:`~nldob.exceptions.SingularityWarning` is issued
when :math:`\sigma_{\min} < \varepsilon`, and :func:`contact_wrench_result` marks
those samples (``singular``), so that a damped value is not read as a measurement.

With fewer than 6 joints, :math:`J^\top` has a null space of wrenches that no
joint feels; the minimum-norm wrench is returned (components in that null
space are zero, not estimated).

**Observable directions.** Joint-torque noise of standard deviation
:math:`\sigma_\tau` per joint maps onto the wrench along the left singular
vector :math:`u_i` as :math:`\sigma_\tau/\sigma_i`. Direction :math:`u_i` is
*observable* when that is at most a stated force noise :math:`f_n`,

.. math::

    \sigma_i \ge \sigma_\tau / f_n ,

with defaults :data:`TORQUE_NOISE` :math:`\sigma_\tau` = 0.1 N m and
:data:`FORCE_NOISE` :math:`f_n` = 5 N (:math:`\sigma_i \ge` 0.02 m per rad);
directions missing altogether (fewer joints than wrench components) are
unobservable. Choose :math:`\sigma_\tau` as the contact-free residual's
standard deviation (the estimate over a log with nothing touching the robot)
and :math:`f_n` as the smallest force that matters to you. An *axis* of the
result (``fx`` ... ``mz``) is observable when at least :data:`AXIS_SHARE` of
it (squared) lies in the span of the observable directions
(:attr:`WrenchResult.observable`): a figure along an unobservable axis is
noise, a damped value or, with fewer than six joints, the minimum-norm
solution's guess, not a measurement. In the 6-D solve a moment direction's
singular value is per radian and is compared with the same threshold (a
moment read as the force at 1 m).

**Force only** (``mode="force"``). With fewer than six joints the 6-D
minimum-norm wrench spreads a pure force over force and moment components;
if the contact is known to be a pure force at the frame's origin, solving
:math:`\hat d = J_v^\top f` with the three linear rows only (the same damped
least squares on :math:`J_v`'s singular values) recovers it wherever
:math:`J_v` has rank 3, and its moment columns are reported as zero (and
unobservable). A force direction no joint feels at all (a singular value
below :data:`ZERO_SINGULAR` of the largest, e.g. normal to a planar arm's
plane) is reported as zero and unobservable and takes no part in the
damping rule, so the force in the plane stays the exact least-squares one.

The wrench is in world-aligned axes. :attr:`WrenchResult.rotation` is the
frame's orientation :math:`R_{wf}` at each sample (``oMf`` of Pinocchio's
forward kinematics), and :func:`nldob.io.ros_output.in_frame_axes` gives the same wrench in the
frame's own axes, :math:`(R_{wf}^\top f, R_{wf}^\top m)`, as a
``WrenchStamped`` with ``frame_id`` = the frame must carry it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError, SingularityWarning
from nldob.model import RobotModel
from nldob.typing import Mask, Matrix, Vector

#: Smallest singular value of J below which damping starts and a warning is issued.
SINGULAR_THRESHOLD = 0.01
#: Damping at an exact singularity.
MAX_DAMPING = 0.01
#: Default joint-torque noise (N m, standard deviation) of the observability rule.
TORQUE_NOISE = 0.1
#: Default force noise (N) a direction may carry and still count as observable.
FORCE_NOISE = 5.0
#: Share (squared) of an axis that must lie in the observable directions for the axis to count as observable.
AXIS_SHARE = 0.9
#: Force only: singular values below this fraction of the largest are no joint's (a planar arm's normal force).
ZERO_SINGULAR = 1e-12
#: What :func:`contact_wrench` solves for: the 6-D wrench or the force alone.
WRENCH_MODES: tuple[str, ...] = ("full", "force")


def frame_id(robot: RobotModel, frame: str) -> int:
    """Index of a named frame (link, joint or fixed frame such as ``tool0``) or raise."""
    if not isinstance(frame, str) or not robot.model.existFrame(frame):
        names = [f.name for f in robot.model.frames if f.name != "universe"]
        raise InvalidParameterError(f"{robot.name} has no frame {frame!r}; frames: {', '.join(names)}")
    return int(robot.model.getFrameId(frame))


@dataclass(frozen=True)
class WrenchResult:
    r"""The wrench at a frame, and where the damped least squares was active.

    Attributes:
        wrench: ``(fx, fy, fz, mx, my, mz)`` (6,), or (N, 6) for N samples.
        singular: Whether the damping was active, :math:`\sigma_{\min} < \varepsilon` (a bool
            array of shape () or (N,)): the wrench there is a damped value, not the exact
            least-squares one, and its component along the badly observed direction is shrunk.
        sigma_min: The smallest singular value of the frame's Jacobian (shape () or (N,)).
        rotation: The frame's orientation in the world, :math:`R_{wf}` (3, 3) or (N, 3, 3), at each sample
            (``None`` where not known): :func:`nldob.io.ros_output.in_frame_axes` turns the wrench into the
            frame's axes with it.
        observable: Per axis ``fx, fy, fz, mx, my, mz``, whether the joints observe it (6,) or (N, 6)
            (see the module docstring; ``None`` where not computed).
    """

    wrench: Vector | Matrix
    singular: Mask
    sigma_min: Vector
    rotation: np.ndarray | None = None
    observable: Mask | None = None


def contact_wrench(
    robot: RobotModel,
    q: Any,
    d_hat: Any,
    frame: str,
    threshold: float = SINGULAR_THRESHOLD,
    max_damping: float = MAX_DAMPING,
    mode: str = "full",
    torque_noise: float = TORQUE_NOISE,
    force_noise: float = FORCE_NOISE,
) -> Vector | Matrix:
    r"""Force and torque at ``frame`` that explain the joint estimate ``d_hat``.

    :func:`contact_wrench_result` gives the same wrench with the samples where it is damped.

    Args:
        robot: The robot.
        q: Configuration (``nq`` or ``nv`` joint angles), or one row per sample (N, ...).
        d_hat: External joint torque (``nv``,), or (N, nv) with one ``q`` row per sample.
        frame: Name of a frame of the robot's model (e.g. ``"tool0"``).
        threshold: :math:`\varepsilon`, see the module docstring.
        max_damping: :math:`\lambda_{\max}`, see the module docstring.
        mode: ``"full"`` (the 6-D wrench) or ``"force"`` (the force alone, moments zero).
        torque_noise: :math:`\sigma_\tau` of the observability rule (N m).
        force_noise: :math:`f_n` of the observability rule (N).

    Returns:
        ``(fx, fy, fz, mx, my, mz)`` (6,), or (N, 6): force [N] and torque [N m]
        at the frame's origin, axes aligned with the world.

    Warns:
        SingularityWarning: Once per call, when J is within ``threshold`` of a singularity.
    """
    return _result(robot, q, d_hat, frame, threshold, max_damping, mode, torque_noise, force_noise, 4).wrench


def contact_wrench_result(
    robot: RobotModel,
    q: Any,
    d_hat: Any,
    frame: str,
    threshold: float = SINGULAR_THRESHOLD,
    max_damping: float = MAX_DAMPING,
    mode: str = "full",
    torque_noise: float = TORQUE_NOISE,
    force_noise: float = FORCE_NOISE,
) -> WrenchResult:
    """:func:`contact_wrench`, with the samples where the damping was active and the smallest singular values.

    Takes the arguments of :func:`contact_wrench` and warns as it does.
    """
    return _result(robot, q, d_hat, frame, threshold, max_damping, mode, torque_noise, force_noise, 4)


def _result(
    robot: RobotModel,
    q: Any,
    d_hat: Any,
    frame: str,
    threshold: float,
    max_damping: float,
    mode: str,
    torque_noise: float,
    force_noise: float,
    stacklevel: int,
) -> WrenchResult:
    solver = FrameWrench(robot, frame, threshold, max_damping, mode, torque_noise, force_noise)
    eps = solver.threshold
    D = np.asarray(d_hat, dtype=np.float64)
    if D.ndim == 1:
        wrench, sigma, rotation, seen = solver.solve(robot.configuration(q), _checks.vector("d_hat", D, robot.nv))
        _check_finite(wrench[None], D[None])
        _warn(robot, frame, [sigma], eps, stacklevel)
        return WrenchResult(wrench, np.asarray(sigma < eps), np.asarray(sigma), rotation, seen)
    D = _checks.samples("d_hat", D, robot.nv)
    Q = np.asarray(q, dtype=np.float64)
    if Q.ndim != 2 or Q.shape[0] != D.shape[0]:
        raise DimensionError(f"q has shape {Q.shape}, expected one row per row of d_hat ({D.shape[0]})")
    out = np.empty((D.shape[0], 6))
    rotations = np.empty((D.shape[0], 3, 3))
    observable = np.empty((D.shape[0], 6), dtype=bool)
    sigmas = []
    for k in range(D.shape[0]):
        configuration = robot.configuration(Q[k], name=f"q[{k}]")
        out[k], sigma, rotations[k], observable[k] = solver.solve(configuration, D[k])
        sigmas.append(sigma)
    _check_finite(out, D)
    _warn(robot, frame, sigmas, eps, stacklevel)
    smallest = np.array(sigmas, dtype=np.float64)
    return WrenchResult(out, smallest < eps, smallest, rotations, observable)


def _check_finite(wrenches: Matrix, d_hat: Matrix) -> None:
    """Raise :class:`~nldob.exceptions.NonFiniteError` at the first sample whose wrench overflowed."""
    bad = np.flatnonzero(~np.isfinite(wrenches).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise NonFiniteError(
            f"the wrench of sample {k} is not finite: the least-squares solve overflows for d_hat = "
            f"{np.array2string(d_hat[k], precision=4)} (largest {np.abs(d_hat[k]).max():.4g})"
        )


def frame_jacobian(robot: RobotModel, q: Any, frame: str) -> Matrix:
    """The 6 x nv Jacobian of ``frame`` in ``LOCAL_WORLD_ALIGNED`` (linear rows first)."""
    data = robot.model.createData()
    return np.array(
        pin.computeFrameJacobian(
            robot.model, data, robot.configuration(q), frame_id(robot, frame), pin.LOCAL_WORLD_ALIGNED
        )
    ).reshape(6, robot.nv)  # Pinocchio returns a 6 x 1 Jacobian as a vector


class FrameWrench:
    r"""The damped least-squares wrench at one frame, one sample at a time (the module docstring's solve).

    The parameters and the frame are checked once; each :meth:`solve` is one Pinocchio frame Jacobian,
    its orientation and one LAPACK ``dgesdd`` SVD of the Jacobian's rows (called directly: numpy's
    ``linalg.svd`` wrapper adds about three quarters to the 6 x 6 decomposition's cost, docs/speed.md).
    :func:`contact_wrench` runs the same solver on every row, so a control loop and a log get the same
    wrench.

    Args:
        robot: The robot.
        frame: Name of a frame of the robot's model.
        threshold: :math:`\varepsilon`.
        max_damping: :math:`\lambda_{\max}`.
        mode: ``"full"`` or ``"force"``.
        torque_noise: :math:`\sigma_\tau` of the observability rule (N m).
        force_noise: :math:`f_n` of the observability rule (N).
    """

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        threshold: float = SINGULAR_THRESHOLD,
        max_damping: float = MAX_DAMPING,
        mode: str = "full",
        torque_noise: float = TORQUE_NOISE,
        force_noise: float = FORCE_NOISE,
    ) -> None:
        """Check the parameters and find the frame."""
        from scipy.linalg import lapack  # imported by the first solver, not with nldob

        self.robot = robot
        self.threshold = _checks.positive("threshold", threshold)
        self.max_damping = _checks.positive("max_damping", max_damping)
        self.rows = 3 if _checks.choice("mode", mode, WRENCH_MODES) == "force" else 6
        self.floor = _checks.positive("torque_noise", torque_noise) / _checks.positive("force_noise", force_noise)
        self.frame = frame
        self.fid = frame_id(robot, frame)
        self._gesdd = lapack.dgesdd
        self._all = np.ones(min(self.rows, robot.nv), dtype=bool)

    def solve(self, q: Vector, d: Vector) -> tuple[Vector, float, Matrix, Mask]:
        """The wrench (6,) for a checked configuration (``nq``,) and estimate (``nv``,).

        Also returns the smallest singular value, the frame's orientation :math:`R_{wf}` and the observable axes.
        """
        robot, rows = self.robot, self.rows
        J = pin.computeFrameJacobian(robot.model, robot.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, robot.nv)
        rotation = np.array(pin.updateFramePlacement(robot.model, robot.data, self.fid).rotation)  # oMi: the Jacobian's
        U, s, Vt, info = self._gesdd(J[:rows], compute_uv=1, full_matrices=0)
        if info != 0:  # only a non-finite Jacobian fails to converge; q is checked finite
            raise NonFiniteError(f"the SVD of the {self.frame} Jacobian did not converge (LAPACK dgesdd info {info})")
        felt = s > ZERO_SINGULAR * s[0] if rows == 3 else self._all  # force only: see the module docstring
        smallest = float(s[felt][-1]) if felt.any() else 0.0
        eps = self.threshold
        damping2 = 0.0 if smallest >= eps else self.max_damping**2 * (1.0 - (smallest / eps) ** 2)
        seen = U[:, s >= self.floor]
        observable = np.zeros(6, dtype=bool)
        observable[:rows] = np.einsum("ki,ki->k", seen, seen) >= AXIS_SHARE
        # s / (s^2 + damping^2) where s > 0 (0 elsewhere: no division by zero, so no errstate needed)
        gain = np.divide(s, s * s + damping2, out=np.zeros_like(s), where=s > 0.0)
        wrench = np.zeros(6)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused by _check_finite or the
            wrench[:rows] = U @ (gain * (Vt @ d))  # caller in one line, without numpy's warning (about 1 us)
        return wrench, smallest, rotation, observable


def _warn(robot: RobotModel, frame: str, sigmas: list[float], eps: float, stacklevel: int) -> None:
    near = [k for k, sigma in enumerate(sigmas) if sigma < eps]
    if not near:
        return
    k = near[0]
    where = f" at sample {k}" if len(sigmas) > 1 else ""
    warnings.warn(
        f"{robot.name} is near a singularity{where} (smallest singular value of the {frame} Jacobian "
        f"{sigmas[k]:.3g} < {eps:g}; {len(near)} of {len(sigmas)} samples): the wrench is damped there",
        SingularityWarning,
        stacklevel=stacklevel,
    )

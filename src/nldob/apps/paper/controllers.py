r"""The virtual wall and the three controllers of the paper (Sec. 4).

Wall at :math:`x = 0`, penetrated for :math:`x > 0`: the desired force on the
hand is :math:`F_d = -K \tilde x` while :math:`\tilde x > 0`, else 0.
With :math:`F_s` the force of the hand on the handle (so the device exerts
:math:`-F_s` on the hand), the force error is :math:`F_d - (-F_s)` and

.. math::

    \text{open loop:}\; u = F_d, \qquad
    \text{closed loop:}\; u = F_d + K_f (F_d + \tilde F_s), \qquad
    \text{observer:}\; u = F_d + K_f (F_d + \hat d),

with :math:`\tilde F_s` the force-sensor reading and :math:`\hat d` the
estimate of :class:`nldob.NonlinearDisturbanceObserver` on
``load_robot("slider")`` (with the device's rigid model, which sees the hand
force as the external force :math:`d`). Statically every controller renders
:math:`K`; dynamically the force loop divides the device's mass and damping
by :math:`1 + K_f`, which is why its wall limit is about
:math:`2b/((1+K_f)T)`.

Torque timing. The observer's step to sample :math:`k+1` uses the
backward-difference velocities :math:`\tilde v_{k+1}` and :math:`\tilde v_k`,
means over :math:`[t_k, t_{k+1}]` and :math:`[t_{k-1}, t_k]`, so
:math:`m(\tilde v_{k+1} - \tilde v_k)/T` is the force averaged with a
triangular weight centred on :math:`t_k` and, under a zero-order hold of the
saturated commands, equals :math:`(u_k + u_{k-1})/2` exactly for a pure mass.
The observer is therefore fed :func:`aligned_torque`,
:math:`w\,u_k + (1-w)\,u_{k-1}` with :math:`w = 1/2` (``torque_timing``):
:math:`w = 1` (the last interval's torque alone) is half a sample early,
:math:`w = 0` half a sample late.
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np

from nldob.apps.paper.parameters import CONSISTENT_TIMING, Parameters
from nldob.model import RobotModel
from nldob.observers.nonlinear import NonlinearDisturbanceObserver
from nldob.robots import load_robot
from nldob.typing import Vector

#: The three controllers of the paper, in the order the report lists them.
ControllerKind = Literal["open_loop", "closed_loop", "observer"]
CONTROLLERS: tuple[ControllerKind, ...] = ("open_loop", "closed_loop", "observer")


class VirtualWall:
    """A unilateral spring at x = 0.

    Args:
        stiffness: K [N/m].
    """

    def __init__(self, stiffness: float) -> None:
        """Store the stiffness."""
        self.stiffness = stiffness

    def force(self, x: float) -> float:
        """Desired force on the hand, -K x inside the wall (x > 0), else 0."""
        return -self.stiffness * x if x > 0.0 else 0.0


class Controller:
    """Base class: a wall rendered from the encoder (and a force measurement)."""

    name = "controller"

    def __init__(self, wall: VirtualWall) -> None:
        """Render ``wall``."""
        self.wall = wall

    def command(self, x: float, v: float, force: float) -> float:
        """Command at this sample from position, velocity and the force-sensor reading."""
        raise NotImplementedError

    def applied(self, tau: float) -> None:
        """Learn the (saturated) torque applied until the next sample."""

    @property
    def estimate(self) -> float:
        """The controller's force estimate (observer only; NaN otherwise)."""
        return float("nan")


class OpenLoop(Controller):
    """Open-loop impedance control, u = F_d."""

    name = "open_loop"

    def command(self, x: float, v: float, force: float) -> float:
        """U = F_d(x)."""
        return self.wall.force(x)


class ForceFeedback(Controller):
    """Closed-loop force feedback with the force sensor, u = F_d + Kf (F_d + F_s).

    Args:
        wall: The wall.
        force_gain: Kf.
    """

    name = "closed_loop"

    def __init__(self, wall: VirtualWall, force_gain: float) -> None:
        """Store the gain."""
        super().__init__(wall)
        self.force_gain = force_gain

    def command(self, x: float, v: float, force: float) -> float:
        """U = F_d + Kf (F_d + F_s)."""
        desired = self.wall.force(x)
        return desired + self.force_gain * (desired + force)


class ObserverBased(Controller):
    """Observer-based force feedback, u = F_d + Kf (F_d + d̂).

    Args:
        wall: The wall.
        force_gain: Kf.
        robot: The observer's model (``load_robot("slider")``).
        gain: Observer constant c [N s/m].
        period: Sample period [s].
        limit: Observer output limit [N] (``None``: none).
        timing: Weight of the latest applied torque in the torque fed (:func:`aligned_torque`).
    """

    name = "observer"

    def __init__(
        self,
        wall: VirtualWall,
        force_gain: float,
        robot: RobotModel,
        gain: float,
        period: float,
        limit: float | None = None,
        timing: float = CONSISTENT_TIMING,
    ) -> None:
        """Create the observer."""
        super().__init__(wall)
        self.force_gain = force_gain
        self.observer = NonlinearDisturbanceObserver(robot, gain=gain, dt=period, limit=limit)
        self.timing = timing
        self._last = 0.0
        self._estimate = 0.0
        self._q = np.zeros(1)
        self._v = np.zeros(1)
        self._tau = np.zeros(1)

    def command(self, x: float, v: float, force: float) -> float:
        """Update the observer with this sample, then u = F_d + Kf (F_d + d̂)."""
        self._q[0], self._v[0] = x, v
        self._estimate = float(self.observer.update(self._q, self._v)[0])  # its torque follows in applied()
        desired = self.wall.force(x)
        return desired + self.force_gain * (desired + self._estimate)

    def applied(self, tau: float) -> None:
        """Feed the observer's next step the aligned torque of ``tau`` (applied from now) and the one before."""
        self._tau[0] = aligned_torque(tau, self._last, self.timing)
        self.observer.apply(self._tau)
        self._last = tau

    @property
    def estimate(self) -> float:
        """The latest (limited) observer estimate d̂ [N]."""
        return self._estimate


@overload
def aligned_torque(latest: float, previous: float, timing: float = CONSISTENT_TIMING) -> float: ...
@overload
def aligned_torque(latest: Vector, previous: Vector, timing: float = CONSISTENT_TIMING) -> Vector: ...
def aligned_torque(
    latest: float | Vector, previous: float | Vector, timing: float = CONSISTENT_TIMING
) -> float | Vector:
    """The torque to feed the observer's next step: ``timing * latest + (1 - timing) * previous``.

    ``latest`` is the saturated command applied from this sample on, ``previous`` the one before; floats,
    arrays and the rows of the linearised loop all go through here. (The library's observers will take
    ``velocity="backward_difference"`` and do this themselves; the paper app then passes the raw torque.)
    """
    torque: float | Vector = timing * latest + (1.0 - timing) * previous
    return torque


def observer_model(params: Parameters) -> RobotModel:
    """The observer's model: ``load_robot("slider")`` with the device's viscous and Coulomb friction."""
    robot = load_robot("slider")
    robot.set_friction(viscous=params.device.viscous, coulomb=params.device.coulomb)
    return robot


def make_controller(
    kind: ControllerKind,
    stiffness: float,
    params: Parameters,
    gain: float,
    force_gain: float | None = None,
) -> Controller:
    """A fresh controller of ``kind`` rendering a wall of ``stiffness``.

    Args:
        kind: Which controller.
        stiffness: Wall stiffness K [N/m].
        params: Gains (Kf of each controller), period and amplifier limit.
        gain: Observer constant c [N s/m] (observer-based controller only).
        force_gain: Kf instead of the parameters' value for this controller.
    """
    wall = VirtualWall(stiffness)
    if kind == "open_loop":
        return OpenLoop(wall)
    if kind == "closed_loop":
        kf = params.control.closed_loop_force_gain if force_gain is None else force_gain
        return ForceFeedback(wall, kf)
    kf = params.control.observer_force_gain if force_gain is None else force_gain
    return ObserverBased(
        wall,
        kf,
        observer_model(params),
        gain,
        params.control.period,
        limit=params.sensors.saturation,
        timing=params.torque_timing,
    )

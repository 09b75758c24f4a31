r"""The interface every observer shares: ``reset``, ``update`` and ``estimate``.

Timing convention. Sample :math:`k` provides :math:`q_k, \dot q_k` and the
torque :math:`\tau_k` that is applied from sample :math:`k` until sample
:math:`k+1`. ``update(q_k, v_k, tau_k)`` returns the estimate at sample
:math:`k`; it may use everything up to :math:`\dot q_k` and the torques up to
:math:`\tau_{k-1}`, so :math:`\tau_k` only enters the next update. The first
update after :meth:`Observer.reset` returns the initial estimate (zero unless
given). ``estimate`` row :math:`k` equals the :math:`k`-th ``update``.

Subclasses implement one step from sample :math:`k-1` to :math:`k`
(:meth:`Observer._advance`); the base class checks every input and keeps the
previous sample.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import DimensionError, InvalidParameterError
from nldob.model import RobotModel
from nldob.typing import Matrix, Vector


class Observer(ABC):
    """Base class of the external-torque observers.

    Attributes:
        robot: The robot model whose dynamics the observer inverts.
        dt: The default sample period in seconds.
        limit: Output saturation per coordinate (``None``: no limit).
    """

    robot: RobotModel
    dt: float
    limit: Vector | None

    def __init__(self, robot: RobotModel, dt: float = 1e-3, limit: Any = None) -> None:
        """Check the common parameters; see the subclasses for the rest."""
        if not isinstance(robot, RobotModel):
            raise TypeError(f"robot must be a RobotModel from nldob.load_robot, got {type(robot).__name__}")
        self.robot = robot
        self.dt = _checks.positive("dt", dt)
        self.limit = None if limit is None else _checks.positive_vector("limit", limit, robot.nv)
        self._model = robot.model
        self._data = robot.model.createData()  # never shared with the robot or another observer
        self._state = np.zeros(robot.nv)
        self._initial = np.zeros(robot.nv)
        self._previous: tuple[Vector, Vector, Vector] | None = None

    # ------------------------------------------------------------- interface
    @property
    def value(self) -> Vector:
        """The current estimate (after output saturation), a copy."""
        return self._output()

    def reset(self, q: Any = None, v: Any = None, d0: Any = None) -> None:
        """Forget the past: the next ``update`` is sample 0 and returns ``d0``.

        Args:
            q: Optional configuration at sample 0, checked against the robot
                (so a log of another robot fails here, not later).
            v: Optional velocity at sample 0, checked likewise.
            d0: Initial estimate (nv,); zero if not given.
        """
        if q is not None:
            self.robot.configuration(q)
        if v is not None:
            self.robot.velocity(v)
        self._initial = np.zeros(self.robot.nv) if d0 is None else _checks.vector("d0", d0, self.robot.nv).copy()
        self._state = self._initial.copy()
        self._previous = None
        self._on_reset()

    def update(self, q: Any, v: Any, tau: Any, dt: float | None = None) -> Vector:
        """Take sample k and return the estimate at sample k, (nv,).

        Args:
            q: Configuration at sample k (``nq``, or ``nv`` joint angles).
            v: Joint velocity at sample k (``nv``).
            tau: Torque applied from sample k until sample k+1 (``nv``); it
                enters the next update.
            dt: Time since the previous sample, if not the observer's ``dt``.

        Returns:
            The external-torque estimate at sample k (saturated to ``limit``).
        """
        config = self.robot.configuration(q)
        velocity = self.robot.velocity(v)
        torque = self.robot.velocity(tau, name="tau")
        step = self.dt if dt is None else _checks.positive("dt", dt)
        return self._take(config, velocity, torque, step)

    def estimate(self, Q: Any, V: Any, TAU: Any, t: Any = None) -> Matrix:
        """Run the observer over a whole log, resetting at its first sample.

        Args:
            Q: Configurations (N, nq), or joint angles (N, nv) where accepted.
            V: Velocities (N, nv).
            TAU: Applied torques (N, nv); row k acts from sample k to k+1.
            t: Optional sample times (N,), strictly increasing; the steps then
                come from ``t`` instead of ``dt`` (irregular sampling).

        Returns:
            Estimates (N, nv); row k equals the k-th call of :meth:`update`.
        """
        robot = self.robot
        widths = (robot.nq, robot.nv) if robot.accepts_joint_angles else (robot.nq,)
        configs = _checks.samples("Q", Q, widths)
        n = configs.shape[0]
        velocities = _checks.samples("V", V, robot.nv, n)
        torques = _checks.samples("TAU", TAU, robot.nv, n)
        steps = np.full(n, self.dt) if t is None else _time_steps(t, n)
        if configs.shape[1] != robot.nq:
            configs = np.array([robot.from_joint_angles(row) for row in configs]).reshape(n, robot.nq)
        else:
            configs = np.array([robot.configuration(row, name=f"Q[{k}]") for k, row in enumerate(configs)])
            configs = configs.reshape(n, robot.nq)
        self.reset()
        out = np.empty((n, robot.nv))
        for k in range(n):
            out[k] = self._take(configs[k], velocities[k], torques[k], float(steps[k]))
        return out

    # ----------------------------------------------------------- internals
    def _take(self, q: Vector, v: Vector, tau: Vector, dt: float) -> Vector:
        if self._previous is None:
            self._state = self._initial.copy()
            self._first(q, v)
        else:
            self._state = self._advance(q, v, dt)
        self._previous = (q.copy(), v.copy(), tau.copy())  # callers may reuse their buffers
        return self._output()

    def _output(self) -> Vector:
        if self.limit is None:
            return self._state.copy()
        return np.clip(self._state, -self.limit, self.limit)

    def _on_reset(self) -> None:  # noqa: B027 - optional hook
        """Hook for subclasses that keep more state than the estimate."""

    def _first(self, q: Vector, v: Vector) -> None:  # noqa: B027 - optional hook
        """Hook called with sample 0 (nothing to step from yet)."""

    @abstractmethod
    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        """Return the estimate at sample k from ``self._previous`` (sample k-1) and sample k."""


def _time_steps(t: Any, n: int) -> Vector:
    """Steps dt_k = t_k - t_{k-1} (dt_0 unused), checking that ``t`` increases."""
    times = _checks.vector("t", t, n) if np.ndim(t) == 1 else None
    if times is None:
        raise DimensionError(f"t has shape {np.shape(t)}, expected ({n},)")
    steps = np.empty(n)
    steps[0] = 1.0
    steps[1:] = np.diff(times)
    if n > 1 and (steps[1:] <= 0).any():
        k = int(np.flatnonzero(steps[1:] <= 0)[0]) + 1
        raise InvalidParameterError(f"t must increase strictly: t[{k}] = {times[k]!r} follows t[{k - 1}] = {times[k - 1]!r}")
    return steps

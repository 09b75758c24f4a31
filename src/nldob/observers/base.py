r"""The interface every observer shares: ``reset``, ``update`` and ``estimate``.

Timing convention. Sample :math:`k` provides :math:`q_k, \dot q_k` and the
torque :math:`\tau_k` that is applied from sample :math:`k` until sample
:math:`k+1`. ``update(q_k, v_k, tau_k)`` returns the estimate at sample
:math:`k`; it may use everything up to :math:`\dot q_k` and the torques up to
:math:`\tau_{k-1}`, so :math:`\tau_k` only enters the next update. The first
update after :meth:`Observer.reset` returns the initial estimate (zero unless
given). ``estimate`` row :math:`k` equals the :math:`k`-th ``update``.

In a control loop the torque of sample :math:`k` is computed from the
estimate of sample :math:`k`: call ``update(q_k, v_k)`` without it, then
``apply(tau_k)`` with the torque actually applied (after saturation) before
the next update; ``apply`` may also replace a ``tau`` given too early.

Subclasses implement one step from sample :math:`k-1` to :math:`k`
(:meth:`Observer._advance`); the base class checks every input and keeps the
previous sample (copied: callers may reuse their buffers).

Cost. The checks are cheap, not absent: float64 arrays of the right shape
are accepted after attribute tests and one finiteness test of
:math:`q\cdot q + \dot q\cdot\dot q + \tau\cdot\tau` (a NaN or infinity
anywhere makes it non-finite, without a numpy warning; an overflow of huge
finite values falls back to the full element-wise check). Anything else goes
through the full checks, which raise the library's error naming the bad entry.
A subclass may then take a shortcut for the common case
(:meth:`Observer._fast_step`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
import pinocchio as pin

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
        self._pending = False  # update(q, v) without tau: apply(tau) must come before the next update
        self._no_torque = np.zeros(robot.nv)  # stands for the torque apply() will give
        self._pools: dict[int, pin.ModelPool] = {}  # for batched Pinocchio calls, by id of a model this object owns
        self._q_shape = (robot.nq,)
        self._v_shape = (robot.nv,)
        self._normalizes = bool(robot._unit_blocks)  # quaternions or (cos, sin) pairs to normalize

    # ------------------------------------------------------------- interface
    @property
    def dt(self) -> float:
        """The default sample period in seconds (may be reassigned; checked)."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self._dt = _checks.positive("dt", value)
        self._parameters_changed()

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
        self._pending = False
        self._on_reset()

    def update(self, q: Any, v: Any, tau: Any = None, dt: float | None = None) -> Vector:
        """Take sample k and return the estimate at sample k, (nv,).

        Args:
            q: Configuration at sample k (``nq``, or ``nv`` joint angles).
            v: Joint velocity at sample k (``nv``).
            tau: Torque applied from sample k until sample k+1 (``nv``); it
                enters the next update. In a control loop whose torque depends
                on this estimate, leave it out and call :meth:`apply` with the
                torque actually applied before the next update.
            dt: Time since the previous sample, if not the observer's ``dt``.

        Returns:
            The external-torque estimate at sample k (saturated to ``limit``).

        Raises:
            InvalidParameterError: The previous ``update`` had no ``tau`` and
                :meth:`apply` was not called since.
        """
        if self._pending:
            raise InvalidParameterError(
                "the previous update() was given no tau: call apply(tau) with the torque applied since then first"
            )
        if tau is None:
            estimate = self.update(q, v, self._no_torque, dt)
            self._pending = True
            return estimate
        if (
            type(q) is _ndarray
            and type(v) is _ndarray
            and type(tau) is _ndarray
            and _F64 is q.dtype is v.dtype is tau.dtype
            and q.shape == self._q_shape
            and v.shape == tau.shape == self._v_shape
            and math.isfinite(q.dot(q) + v.dot(v) + tau.dot(tau))  # squares: NaN or inf give no numpy warning
        ):
            if dt is None and self._previous is not None:
                fast = self._fast_step(q, v, tau)
                if fast is not None:
                    return fast
            config = self.robot._normalized(q, "q") if self._normalizes else q
            return self._take(config, v, tau, self.dt if dt is None else _checks.positive("dt", dt))
        config = self.robot.configuration(q)
        velocity = self.robot.velocity(v)
        torque = self.robot.velocity(tau, name="tau")
        return self._take(config, velocity, torque, self.dt if dt is None else _checks.positive("dt", dt))

    def apply(self, tau: Any) -> None:
        """Record ``tau`` as the torque applied from the last sample until the next one.

        It replaces the ``tau`` given to the last :meth:`update` (or supplies the
        one left out): pass what the actuators really applied, after saturation
        or a safety clamp. Observers need the applied torque of each interval;
        feeding the freshly computed command of the next one is a one-sample
        misalignment that changes closed-loop stability.

        Raises:
            InvalidParameterError: No sample has been taken since the last reset.
            DimensionError, NonFiniteError: ``tau`` is not a finite (nv,) vector.
        """
        torque = self.robot.velocity(tau, name="tau")
        if self._previous is None:
            raise InvalidParameterError("apply(tau) needs a sample first: call update(q, v) before it")
        q, v, _ = self._previous
        self._previous = (q, v, torque.copy())
        self._pending = False

    def estimate(self, Q: Any, V: Any, TAU: Any, t: Any = None) -> Matrix:
        """Run the observer over a whole log, resetting at its first sample.

        Args:
            Q: Configurations (N, nq), or joint angles (N, nv) where accepted.
            V: Velocities (N, nv).
            TAU: Applied torques (N, nv); row k acts from sample k to k+1.
            t: Optional sample times (N,), strictly increasing; the steps then
                come from ``t`` instead of ``dt`` (irregular sampling).

        Returns:
            Estimates (N, nv); row k equals the k-th call of :meth:`update`
            (bit for bit: a batch performs the same arithmetic), and the
            observer is left as after those N updates.
        """
        configs, velocities, torques, steps = self._checked_log(Q, V, TAU, t)
        self.reset()
        if configs.shape[0] == 0:
            return np.empty((0, self.robot.nv))
        return self._run(configs, velocities, torques, steps, regular=t is None)

    # ----------------------------------------------------------- internals
    def _checked_log(self, Q: Any, V: Any, TAU: Any, t: Any) -> tuple[Matrix, Matrix, Matrix, Vector]:
        """The log as checked float arrays: normalized configurations (N, nq), V, TAU and the steps (N,)."""
        robot = self.robot
        widths = (robot.nq, robot.nv) if robot.accepts_joint_angles else (robot.nq,)
        configs = _checks.samples("Q", Q, widths)
        n = configs.shape[0]
        velocities = _checks.samples("V", V, robot.nv, n)
        torques = _checks.samples("TAU", TAU, robot.nv, n)
        steps = np.broadcast_to(self.dt, (n,)) if t is None else _time_steps(t, n)  # a view: no memory per sample
        if configs.shape[1] != robot.nq:  # row by row: vectorised cos/sin may round differently from update's
            configs = np.array([robot.from_joint_angles(row) for row in configs]).reshape(n, robot.nq)
        else:
            configs = robot._normalized_rows(configs, "Q")
        return configs, velocities, torques, steps

    def _run(self, Q: Matrix, V: Matrix, TAU: Matrix, steps: Vector, regular: bool) -> Matrix:
        """Estimates for a checked log, after :meth:`reset`; one :meth:`_take` per sample.

        Subclasses may batch the work, as long as row k and the final state
        are those of the k-th update. ``regular`` says every step is ``dt``.
        """
        out = np.empty((Q.shape[0], self.robot.nv))
        for k in range(Q.shape[0]):
            out[k] = self._take(Q[k], V[k], TAU[k], float(steps[k]))
        return out

    def _batched_rnea(self, model: pin.Model, Q: Matrix, V: Matrix, A: Matrix) -> Matrix:
        """RNEA of ``model`` at every row of (Q, V, A), by ``pinocchio.rneaInParallel`` (ModelPool made once)."""
        n, nv = V.shape
        pool = self._pools.get(id(model))
        if pool is None:
            pool = self._pools[id(model)] = pin.ModelPool(model, _THREADS)
        # (nv, N) result; eigenpy returns a 1-D array when nv = 1, hence the reshape
        return pin.rneaInParallel(_THREADS, pool, Q.T, V.T, A.T).T.reshape(n, nv)

    def _saturated(self, estimates: Matrix) -> Matrix:
        """Rows clipped to ``limit`` (in place), as :meth:`_output` does for one estimate."""
        if self.limit is not None:
            np.clip(estimates, -self.limit, self.limit, out=estimates)
        return estimates

    def _take(self, q: Vector, v: Vector, tau: Vector, dt: float) -> Vector:
        if self._previous is None:
            self._state = self._initial.copy()
            self._first(q, v)
        else:
            self._state = self._advance(q, v, dt)
        self._previous = self._remember(q, v, tau)
        return self._output()

    def _remember(self, q: Vector, v: Vector, tau: Vector) -> tuple[Vector, Vector, Vector]:
        """What the next step needs of this sample, as arrays the caller cannot change (copies)."""
        return (q.copy(), v.copy(), tau.copy())  # callers may reuse their buffers

    def _fast_step(self, q: Vector, v: Vector, tau: Vector) -> Vector | None:
        """Optional shortcut for :meth:`update` at the default step, after sample 0.

        ``q``, ``v`` and ``tau`` are finite float64 arrays of the right shapes
        (``q`` not yet normalized). Return the estimate, or ``None`` to leave
        the sample to :meth:`_take`; raise only before changing any state.
        The default has no shortcut.
        """
        return None

    def _output(self) -> Vector:
        if self.limit is None:
            return self._state.copy()
        return np.clip(self._state, -self.limit, self.limit)

    def _parameters_changed(self) -> None:  # noqa: B027 - optional hook
        """Hook called when ``dt`` (or a subclass's gain) is assigned: re-derive cached constants."""

    def _on_reset(self) -> None:  # noqa: B027 - optional hook
        """Hook for subclasses that keep more state than the estimate."""

    def _first(self, q: Vector, v: Vector) -> None:  # noqa: B027 - optional hook
        """Hook called with sample 0 (nothing to step from yet)."""

    @abstractmethod
    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        """Return the estimate at sample k from ``self._previous`` (sample k-1) and sample k."""


_THREADS = 1  # threads of pinocchio's batched calls: 2 were measured no faster on a shared 2-core machine
#: Samples per block of a batch ``estimate``'s temporaries (bounded memory beside the output).
BLOCK = 1024
_ndarray = np.ndarray
_F64 = np.dtype(np.float64)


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
        raise InvalidParameterError(
            f"t must increase strictly: t[{k}] = {times[k]!r} follows t[{k - 1}] = {times[k - 1]!r}"
        )
    return steps

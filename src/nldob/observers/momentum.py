r"""Generalized-momentum observer (De Luca & Mattone 2003; Haddadin et al. 2017).

The industry baseline that Franka and KUKA controllers expose. With the
generalized momentum :math:`p = D(q)\,\dot q` and the Christoffel-form
Coriolis matrix (:math:`\dot D = C + C^\top`),

.. math::

    \dot p = \tau + d - F(\dot q) + C^\top(q,\dot q)\,\dot q - G(q),

and the residual :math:`r = K\big(p(t) - p(0) - \int_0^t (\tau - F + C^\top\dot q - G + r)\,ds\big)`
obeys :math:`\dot r = K (d - r)`: a first-order low-pass of the external torque
with the same cut-off :math:`K` (rad/s) in every joint, whatever the inertia.

Discrete time. Over the step from sample :math:`k-1` to :math:`k` the
measured momentum balance gives the residual

.. math::

    \bar d_k = \frac{p_k - p_{k-1}}{\Delta t} - \tau_{k-1} - \tfrac12\big(\beta_{k-1} + \beta_k\big),
    \qquad \beta = C^\top(q,\dot q)\,\dot q - G(q) - F(\dot q).

The momentum difference is the exact integral of :math:`\dot p` and the held
torque is exactly :math:`\tau_{k-1}`; only :math:`\beta` needs a quadrature,
and the trapezoidal rule (free: :math:`\beta_k` is computed for :math:`p_k`
anyway) makes :math:`\bar d_k` a second-order accurate mean of :math:`d` over
the step.

and :math:`r_k = r_{k-1} + g\,(\bar d_k - r_{k-1})` with, per coordinate,

- ``"exact"`` (default): :math:`g = 1 - e^{-K\Delta t}` (the zero-order-hold step);
- ``"backward_euler"``: :math:`g = K\Delta t / (1 + K\Delta t)`;
- ``"euler"``: :math:`g = K\Delta t`, stable only for :math:`K\Delta t < 2` (checked).

All three stay consistent as :math:`K\Delta t \to \infty` except forward Euler,
whose bound is enforced. Pinocchio calls per sample: ``rnea`` of a
gravity-free copy of the model at zero velocity and acceleration
:math:`\dot q` (which is :math:`p = D(q)\,\dot q`, cheaper than ``crba`` and a
product), ``computeCoriolisMatrix`` (then :math:`C^\top\dot q`) and
``computeGeneralizedGravity``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import StabilityError, StabilityWarning
from nldob.model import RobotModel
from nldob.observers.base import BLOCK, Observer
from nldob.typing import Matrix, Vector

Discretization = Literal["exact", "backward_euler", "euler"]
DISCRETIZATIONS: tuple[str, ...] = ("exact", "backward_euler", "euler")


class MomentumObserver(Observer):
    """Generalized-momentum residual observer.

    Args:
        robot: The robot model.
        gain: The cut-off K in rad/s, a scalar or one value per coordinate.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        discretization: ``"exact"`` (default), ``"backward_euler"`` or ``"euler"``.
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: With ``"euler"``: ``"raise"`` (default) or ``"warn"`` when
            ``K * dt >= 2``.

    Attributes:
        gain: The per-coordinate cut-off K (rad/s).
        discretization: The discretization in use.
    """

    discretization: str

    def __init__(
        self,
        robot: RobotModel,
        gain: Any,
        dt: float = 1e-3,
        discretization: Discretization = "exact",
        limit: Any = None,
        on_unstable: Literal["raise", "warn"] = "raise",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        super().__init__(robot, dt, limit)
        self._gain = _checks.positive_vector("gain", gain, robot.nv)
        self.discretization = _checks.choice("discretization", discretization, DISCRETIZATIONS)
        self.on_unstable = _checks.choice("on_unstable", on_unstable, ("raise", "warn"))
        self._gain_dt = math.nan
        self._filter_gain = np.zeros(robot.nv)
        self._momentum = np.zeros(robot.nv)
        self._balance = np.zeros(robot.nv)
        self._inertial = robot.model.copy()
        self._inertial.gravity = pin.Motion.Zero()
        self._inertial_data = self._inertial.createData()
        self._zero = np.zeros(robot.nv)
        self._half = np.full(robot.nv, 0.5)
        self._step_vector = np.full(robot.nv, self.dt)
        self._filter_for(self.dt)

    @property
    def gain(self) -> Vector:
        """The per-coordinate cut-off K (rad/s); may be reassigned (a scalar or one value per coordinate)."""
        return self._gain

    @gain.setter
    def gain(self, value: Any) -> None:
        self._gain = _checks.positive_vector("gain", value, self.robot.nv)
        self._parameters_changed()
        self._filter_for(self.dt)  # forward Euler's bound is checked now, as in the constructor

    def _parameters_changed(self) -> None:
        """Forget the filter gains cached for a step: they derive from the gain."""
        self._gain_dt = math.nan

    def __repr__(self) -> str:
        """Gain, step and discretization."""
        gain = f"{self.gain[0]:g}" if np.all(self.gain == self.gain[0]) else np.array2string(self.gain)
        return (
            f"MomentumObserver({self.robot.name!r}, gain={gain}, dt={self.dt:g}, "
            f"discretization={self.discretization!r})"
        )

    def _filter_for(self, dt: float) -> Vector:
        if dt == self._gain_dt:
            return self._filter_gain
        kdt = self.gain * dt
        if self.discretization == "exact":
            gain = -np.expm1(-kdt)
        elif self.discretization == "backward_euler":
            gain = kdt / (1.0 + kdt)
        else:
            worst = float(kdt.max())
            if worst >= 2.0:
                message = (
                    f"forward Euler is unstable: gain * dt = {worst:.3g} >= 2 (keep gain below {2 / dt:.4g} rad/s, "
                    f"or use discretization='exact', stable for every gain)"
                )
                if self.on_unstable == "raise":
                    raise StabilityError(message)
                warnings.warn(message, StabilityWarning, stacklevel=5)
            gain = kdt
        self._gain_dt, self._filter_gain = dt, gain
        self._step_vector = np.full(self.robot.nv, dt)
        return gain

    def _terms(self, q: Vector, v: Vector) -> tuple[Vector, Vector]:
        """Momentum D(q) v and the balance terms C(q, v)^T v - G(q) - F(v) at one sample."""
        model, data = self._model, self._data
        momentum = pin.rnea(self._inertial, self._inertial_data, q, self._zero, v)  # D v + C(q, 0) 0 + 0
        balance = v.dot(pin.computeCoriolisMatrix(model, data, q, v))  # (C^T v)_j = sum_i v_i C_ij
        balance -= pin.computeGeneralizedGravity(model, data, q)
        friction = self.robot._friction_unchecked(v)
        if friction is not None:
            balance -= friction
        return momentum, balance

    def _first(self, q: Vector, v: Vector) -> None:
        self._momentum, self._balance = self._terms(q, v)

    def _remember(self, q: Vector, v: Vector, tau: Vector) -> tuple[Vector, Vector, Vector]:
        """Only tau_k is needed of sample k (p_k and beta_k are kept apart); a copy."""
        return (_UNUSED, _UNUSED, tau.copy())

    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        tau_prev = self._previous[2]  # type: ignore[index]
        momentum, balance = self._terms(q, v)
        gain = self._filter_for(dt)
        # numpy multiplies array by array faster than by a Python float: dt and 1/2 as vectors
        residual = (momentum - self._momentum) / self._step_vector - tau_prev - self._half * (self._balance + balance)
        self._momentum, self._balance = momentum, balance
        return self._state + gain * (residual - self._state)

    def _fast_step(self, q: Vector, v: Vector, tau: Vector) -> Vector | None:
        """:meth:`_advance`, :meth:`_remember` and the output inlined, at the default step."""
        if self._gain_dt != self.dt:
            return None
        if self._normalizes:
            q = self.robot._normalized(q, "q")  # may raise: before any change
        momentum, balance = self._terms(q, v)
        tau_prev = self._previous[2]  # type: ignore[index]
        residual = (momentum - self._momentum) / self._step_vector - tau_prev - self._half * (self._balance + balance)
        self._state = self._state + self._filter_gain * (residual - self._state)
        self._momentum, self._balance = momentum, balance
        self._previous = (_UNUSED, _UNUSED, tau.copy())
        return self._state.copy() if self.limit is None else self._output()

    # ------------------------------------------------------------ batch run
    def _run(self, Q: Matrix, V: Matrix, TAU: Matrix, steps: Vector, regular: bool) -> Matrix:
        r"""The same steps for a regularly sampled log, a block of samples at a time.

        :math:`p_k` (RNEA of the gravity-free model at zero velocity and
        acceleration :math:`\dot q_k`) comes from ``pinocchio.rneaInParallel``
        for the whole block; :math:`C_k^\top \dot q_k` and :math:`G_k` need one
        ``computeCoriolisMatrix`` and ``computeGeneralizedGravity`` per sample
        (no batched versions), reduced to vectors at once so no matrix is kept
        per sample; the residuals are whole-array operations; the filter
        :math:`r_k = r_{k-1} + g\,(\bar d_k - r_{k-1})` runs per sample. Every
        operation is the one :meth:`update` performs, so row k is bit for bit
        the k-th update; memory is the output plus a block.
        """
        n, nv = V.shape
        if not regular or n < 2:
            return super()._run(Q, V, TAU, steps, regular)
        gain = self._filter_for(self.dt)
        out = np.empty((n, nv))
        out[0] = self._initial
        momentum, balance = self._momentum, self._balance
        for a in range(0, n, BLOCK):  # samples a .. b - 1, and the last one of the previous block
            b = min(a + BLOCK, n)
            block_momentum, block_balance = self._batch_terms(Q[a:b], V[a:b])
            if a == 0:
                momentum, balance = block_momentum[0], block_balance[0]
            momentum = np.concatenate((momentum[np.newaxis], block_momentum))
            balance = np.concatenate((balance[np.newaxis], block_balance))
            first = max(a, 1) - a  # row 0 has no residual
            residual = (
                np.diff(momentum[first:], axis=0) / self._step_vector
                - TAU[a + first - 1 : b - 1]
                - self._half * (balance[first:-1] + balance[first + 1 :])
            )
            r = out[a + first - 1]
            for target, row in zip(residual, out[a + first : b], strict=True):
                np.add(r, gain * (target - r), out=row)
                r = row
            momentum, balance = momentum[-1], balance[-1]
        self._state = out[-1].copy()
        self._momentum, self._balance = momentum.copy(), balance.copy()
        self._previous = self._remember(Q[-1], V[-1], TAU[-1])
        return self._saturated(out)

    def _batch_terms(self, Q: Matrix, V: Matrix) -> tuple[Matrix, Matrix]:
        """:meth:`_terms` for every row, (N, nv) each: one batched RNEA, per-sample Coriolis and gravity."""
        n, nv = V.shape
        zero = np.zeros((n, nv))
        momentum = self._batched_rnea(self._inertial, Q, zero, V)  # D v
        balance, gravity = np.empty((n, nv)), np.empty((n, nv))
        model, data = self._model, self._data
        coriolis, generalized_gravity = pin.computeCoriolisMatrix, pin.computeGeneralizedGravity
        for q, v, row, g in zip(Q, V, balance, gravity, strict=True):
            v.dot(coriolis(model, data, q, v), row)  # C^T v into its row
            g[...] = generalized_gravity(model, data, q)
        balance -= gravity
        friction = self.robot._friction_unchecked(V)
        if friction is not None:
            balance -= friction
        return momentum, balance


_UNUSED = np.empty(0)  # placeholder for q_k, v_k, which the momentum observer does not keep

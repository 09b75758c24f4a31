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
whose bound is enforced. Pinocchio calls per sample: ``crba`` (for
:math:`p_k`), ``computeCoriolisMatrix`` and ``computeGeneralizedGravity``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import InvalidParameterError, StabilityError, StabilityWarning
from nldob.model import RobotModel
from nldob.observers.base import Observer
from nldob.typing import Vector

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

    gain: Vector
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
        self.gain = _checks.positive_vector("gain", gain, robot.nv)
        if discretization not in DISCRETIZATIONS:
            raise InvalidParameterError(f"discretization {discretization!r} is not one of {DISCRETIZATIONS}")
        if on_unstable not in ("raise", "warn"):
            raise InvalidParameterError(f"on_unstable must be 'raise' or 'warn', got {on_unstable!r}")
        self.discretization = discretization
        self.on_unstable = on_unstable
        self._gain_dt = math.nan
        self._filter_gain = np.zeros(robot.nv)
        self._momentum = np.zeros(robot.nv)
        self._balance = np.zeros(robot.nv)
        self._filter_for(self.dt)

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
        return gain

    def _terms(self, q: Vector, v: Vector) -> tuple[Vector, Vector]:
        """Momentum D(q) v and the balance terms C(q, v)^T v - G(q) - F(v) at one sample."""
        model, data = self._model, self._data
        D = pin.crba(model, data, q)
        D = np.triu(D) + np.triu(D, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, v)
        G = pin.computeGeneralizedGravity(model, data, q)
        return D @ v, C.T @ v - G - self.robot.friction(v)

    def _first(self, q: Vector, v: Vector) -> None:
        self._momentum, self._balance = self._terms(q, v)

    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        tau_prev = self._previous[2]  # type: ignore[index]
        momentum, balance = self._terms(q, v)
        residual = (momentum - self._momentum) / dt - tau_prev - 0.5 * (self._balance + balance)
        self._momentum, self._balance = momentum, balance
        gain = self._filter_for(dt)
        return self._state + gain * (residual - self._state)

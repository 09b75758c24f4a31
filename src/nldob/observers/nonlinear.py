r"""Chen's nonlinear disturbance observer, as used by Gupta & O'Malley (Sec. 2).

Continuous time. With the auxiliary state :math:`z = \hat d - c\,\dot q`
(Eq. 2, 11) and :math:`L = c\,D(q)^{-1}` (Eq. 12),

.. math::

    \dot z = -L z + L\,(C\dot q + G + F - \tau - c\,\dot q), \qquad \hat d = z + c\,\dot q,

which is the same as :math:`\dot{\hat d} = c\,D(q)^{-1}(d - \hat d)`: the error
:math:`e = d - \hat d` obeys :math:`\dot e = \dot d - c\,D^{-1} e` and, with
:math:`V = \tfrac12 e^\top e`, :math:`\dot V = -c\,e^\top D^{-1} e + e^\top\dot d`
(Eq. 13-14). The rate is :math:`c/\lambda` along each eigenvector of
:math:`D` (see :mod:`nldob.bandwidth`).

Discrete time. Over the step from sample :math:`k-1` to :math:`k` the
measurements determine the finite-difference inverse-dynamics residual

.. math::

    \bar d_k = D_{k-1}\,\frac{\dot q_k - \dot q_{k-1}}{\Delta t} + C\dot q_{k-1} + G_{k-1} + F_{k-1} - \tau_{k-1},

and :math:`\hat d` is a first-order filter of it, stepped with :math:`D`
frozen at sample :math:`k-1` (:math:`\alpha = c\,\Delta t`):

- ``"backward_euler"`` (default): :math:`(D + \alpha I)(\hat d_k - \hat d_{k-1}) = \alpha(\bar d_k - \hat d_{k-1})`.
  Error contraction :math:`\lambda/(\lambda + \alpha) < 1` for every gain and step;
  :math:`\hat d_k \to \bar d_k` as :math:`\alpha/\lambda \to \infty`. Computed with
  one ABA call on a copy of the model whose armature is raised by
  :math:`\alpha` and whose gravity is scaled by :math:`\alpha`, evaluated at
  velocity :math:`\sqrt\alpha\,\dot q_{k-1}`, which returns
  :math:`(D+\alpha I)^{-1}(u - \alpha(C\dot q + G))` in O(n).
- ``"exact"``: :math:`\hat d_k = \hat d_{k-1} + (I - A)(\bar d_k - \hat d_{k-1})`,
  :math:`A = \exp(-\alpha D^{-1}) = U \exp(-\alpha\Lambda^{-1}) U^\top` from the
  eigendecomposition :math:`D = U\Lambda U^\top` (CRBA + ``numpy.linalg.eigh``).
  Contraction :math:`e^{-\alpha/\lambda}`, the continuous-time rate exactly.
- ``"euler"``: forward Euler, :math:`\hat d_k = \hat d_{k-1} + \alpha D^{-1}(\bar d_k - \hat d_{k-1})`.
  This is algebraically the same as the paper's forward-Euler step of
  :math:`z`. Its error contraction :math:`1 - \alpha/\lambda` leaves the unit
  circle when :math:`c\,\Delta t/\lambda_{\min}(D) \ge 2`: this is checked at
  construction (neutral configuration) and at every step, raising
  :class:`~nldob.exceptions.StabilityError` (or warning, if asked).

Only velocity differences enter, each multiplied by a bounded filter gain, so
no acceleration is measured or differentiated.

Output saturation (``limit``, the paper limits the estimate to ±4 N) clips
the returned value only. The internal estimate is not clipped and cannot
wind up: it is a stable low-pass of the measured residual, not an integrator
of the clipped output, so once the true torque is back within the limit the
output rejoins it with the observer's own time constant.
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

Discretization = Literal["backward_euler", "exact", "euler"]
DISCRETIZATIONS: tuple[str, ...] = ("backward_euler", "exact", "euler")


class NonlinearDisturbanceObserver(Observer):
    """Nonlinear disturbance observer with :math:`p(\\dot q) = c\\,\\dot q` (Chen et al. 2000).

    Args:
        robot: The robot model.
        gain: The observer constant ``c`` > 0 (N s/m or N m s/rad); the error
            decays at ``c / lambda`` along each eigenvector of D(q). See
            :func:`nldob.gain_for_bandwidth` to choose it.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        discretization: ``"backward_euler"`` (default), ``"exact"`` or ``"euler"``.
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: With ``"euler"``: ``"raise"`` (default) or ``"warn"`` when
            ``c * dt / lambda_min(D) >= 2``.

    Attributes:
        gain: The observer constant c.
        discretization: The discretization in use.
    """

    gain: float
    discretization: str

    def __init__(
        self,
        robot: RobotModel,
        gain: float,
        dt: float = 1e-3,
        discretization: Discretization = "backward_euler",
        limit: Any = None,
        on_unstable: Literal["raise", "warn"] = "raise",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        super().__init__(robot, dt, limit)
        self.gain = _checks.positive("gain", gain)
        if discretization not in DISCRETIZATIONS:
            raise InvalidParameterError(f"discretization {discretization!r} is not one of {DISCRETIZATIONS}")
        if on_unstable not in ("raise", "warn"):
            raise InvalidParameterError(f"on_unstable must be 'raise' or 'warn', got {on_unstable!r}")
        self.discretization = discretization
        self.on_unstable = on_unstable
        self._warned = False
        self._shifted = robot.model.copy()
        self._shifted_data = self._shifted.createData()
        self._shift_alpha = math.nan
        self._armature = np.array(robot.model.armature, dtype=np.float64)
        self._gravity = np.array(robot.model.gravity.vector, dtype=np.float64)
        self._step = {"backward_euler": self._backward_euler, "exact": self._exact, "euler": self._euler}[discretization]
        if discretization == "euler":
            self._check_euler_bound(robot.neutral(), self.dt, where="at the neutral configuration")

    def __repr__(self) -> str:
        """Gain, step and discretization."""
        return (
            f"NonlinearDisturbanceObserver({self.robot.name!r}, gain={self.gain:g}, dt={self.dt:g}, "
            f"discretization={self.discretization!r})"
        )

    def _on_reset(self) -> None:
        self._warned = False

    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        del q  # D, C and G are frozen at the previous sample
        q_prev, v_prev, tau_prev = self._previous  # type: ignore[misc]
        return self._step(q_prev, v_prev, tau_prev, v - v_prev, dt)

    # --------------------------------------------------------- the three steps
    def _backward_euler(self, q: Vector, v: Vector, tau: Vector, dv: Vector, dt: float) -> Vector:
        alpha = self.gain * dt
        if alpha != self._shift_alpha:
            self._shifted.armature = self._armature + alpha
            self._shifted.gravity = pin.Motion(self._gravity * alpha)
            self._shift_alpha = alpha
        c_dv = self.gain * dv
        u = alpha * (tau + self._state + c_dv - self.robot.friction(v))
        # -aba = (D + alpha I)^-1 (alpha (C v + G) + alpha (F - tau - d_hat - c dv))
        solve = pin.aba(self._shifted, self._shifted_data, q, math.sqrt(alpha) * v, u)
        return self._state + c_dv - solve

    def _exact(self, q: Vector, v: Vector, tau: Vector, dv: Vector, dt: float) -> Vector:
        D = pin.crba(self._model, self._data, q)
        D = np.triu(D) + np.triu(D, 1).T
        nle = pin.nonLinearEffects(self._model, self._data, q, v)
        residual = D @ dv / dt + nle + self.robot.friction(v) - tau
        eigenvalues, U = np.linalg.eigh(D)
        keep = np.exp(-self.gain * dt / eigenvalues)
        innovation = residual - self._state
        return self._state + U @ ((1.0 - keep) * (U.T @ innovation))

    def _euler(self, q: Vector, v: Vector, tau: Vector, dv: Vector, dt: float) -> Vector:
        self._check_euler_bound(q, dt, where="at the previous sample")
        # aba(u) = D^-1 (u - C v - G); with u = tau - F + d_hat it is -D^-1 (residual-part - d_hat)
        solve = pin.aba(self._model, self._data, q, v, tau - self.robot.friction(v) + self._state)
        return self._state + self.gain * dv - self.gain * dt * solve

    def _check_euler_bound(self, q: Vector, dt: float, where: str) -> None:
        D = pin.crba(self._model, self._data, q)
        smallest = float(np.linalg.eigvalsh(np.triu(D) + np.triu(D, 1).T)[0])
        ratio = self.gain * dt / smallest
        if ratio < 2.0:
            return
        message = (
            f"forward Euler is unstable {where}: gain * dt / lambda_min(D) = {self.gain:g} * {dt:g} / "
            f"{smallest:.4g} = {ratio:.3g} >= 2 (keep gain below {2 * smallest / dt:.4g}, or use "
            f"discretization='backward_euler', stable for every gain)"
        )
        if self.on_unstable == "raise":
            raise StabilityError(message)
        if not self._warned:
            warnings.warn(message, StabilityWarning, stacklevel=4)
            self._warned = True

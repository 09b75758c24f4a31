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

    \bar d_k = D(\tilde q_k)\,\frac{\dot q_k - \dot q_{k-1}}{\Delta t} + C(\tilde q_k, \tilde v_k)\tilde v_k
    + G(\tilde q_k) + F(\tilde v_k) - \tau_{k-1},

with every term taken at the step's midpoint, :math:`\tilde q_k = q_{k-1} \oplus \tfrac12 (q_k \ominus q_{k-1})`
(``pinocchio.interpolate``; the mean for robots whose configuration is a vector) and
:math:`\tilde v_k = \tfrac12(\dot q_{k-1} + \dot q_k)`. Since
:math:`(\dot q_k - \dot q_{k-1})/\Delta t` is the mean acceleration, :math:`\bar d_k` is the
midpoint rule for the mean of :math:`d` over the step: second-order accurate, where terms
at the start of the step would be first order, at the same cost (measured against MuJoCo on
a floating Solo-12 at 10 Hz: 4.5 % of the RMS truth from the ideal response with
start-of-step terms; at the midpoint 0.42 % with backward Euler, 0.08 % with the exact step).
:math:`\hat d` is a first-order filter of :math:`\bar d`, stepped with :math:`D`
frozen at the midpoint (:math:`\alpha = c\,\Delta t`):

- ``"backward_euler"`` (default): :math:`(D + \alpha I)(\hat d_k - \hat d_{k-1}) = \alpha(\bar d_k - \hat d_{k-1})`.
  Error contraction :math:`\lambda/(\lambda + \alpha) < 1` for every gain and step;
  :math:`\hat d_k \to \bar d_k` as :math:`\alpha/\lambda \to \infty`. Its rate
  along an eigenvector is :math:`\ln(1 + \alpha/\lambda)/\Delta t`, a little
  below :math:`c/\lambda` (9 % at :math:`\alpha/\lambda = 0.2`, 76 % at 10): use
  ``"exact"`` where the continuous-time rate matters in the fast directions. Computed with
  one ABA call on a copy of the model whose armature is raised by
  :math:`\alpha`, which returns :math:`(D+\alpha I)^{-1}(u - C\dot q - G)` in O(n):
  with :math:`y = \hat d_{k-1} + c\,(\dot q_k - \dot q_{k-1})`,
  :math:`\hat d_k = y - \alpha\,(D+\alpha I)^{-1}(\tau_{k-1} - F + y - C\dot q - G)`, terms at the midpoint
  (substitute :math:`c\,D\,\Delta\dot q = c\,(D+\alpha I)\Delta\dot q - \alpha c\,\Delta\dot q`).
- ``"exact"``: :math:`\hat d_k = \hat d_{k-1} + (I - A)(\bar d_k - \hat d_{k-1})`,
  :math:`A = \exp(-\alpha D^{-1}) = U \exp(-\alpha\Lambda^{-1}) U^\top` from the
  eigendecomposition :math:`D = U\Lambda U^\top` (CRBA + ``numpy.linalg.eigh``).
  Contraction :math:`e^{-\alpha/\lambda}`, the continuous-time rate exactly.
- ``"euler"``: forward Euler, :math:`\hat d_k = \hat d_{k-1} + \alpha D^{-1}(\bar d_k - \hat d_{k-1})`.
  With every term at the previous sample (:math:`\tilde q_k = q_{k-1}`, :math:`\tilde v_k = \dot q_{k-1}`)
  this is algebraically the paper's forward-Euler step of :math:`z`, and is kept as such. Its
  error contraction :math:`1 - \alpha/\lambda` leaves the unit circle when
  :math:`c\,\Delta t/\lambda_{\min}(D) \ge 2`: this is checked at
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

import itertools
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

Discretization = Literal["backward_euler", "exact", "euler"]
DISCRETIZATIONS: tuple[str, ...] = ("backward_euler", "exact", "euler")


class NonlinearDisturbanceObserver(Observer):
    r"""Nonlinear disturbance observer with :math:`p(\dot q) = c\,\dot q` (Chen et al. 2000).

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
        self._gain = math.nan
        self.gain = gain  # checked, and the derived constants made, by the setter
        self.discretization = _checks.choice("discretization", discretization, DISCRETIZATIONS)
        self.on_unstable = _checks.choice("on_unstable", on_unstable, ("raise", "warn"))
        self._warned = False
        self._shifted = robot.model.copy()
        self._shifted_data = self._shifted.createData()
        self._shift_alpha = math.nan
        self._armature = np.array(robot.model.armature, dtype=np.float64)
        self._alpha_vector = np.zeros(robot.nv)
        self._batch_key = (math.nan, math.nan)
        self._batch: tuple[pin.Model, pin.Data] = (self._shifted, self._shifted_data)
        self._root_vector = np.zeros(robot.nv)
        self._backward = discretization == "backward_euler"
        self._linear_midpoint = robot.nq == robot.nv  # no quaternion / (cos, sin) joint: the midpoint is the mean
        self._x: Vector | None = None  # backward Euler: x_k of the last folded step (None: start from the estimate)
        self._last_effort: Vector | None = None  # ... and the effort E_{k-1} it used
        self._u = np.zeros(robot.nv)  # the ABA input carried from one block of a batch to the next
        self._step = {"backward_euler": self._backward_euler, "exact": self._exact, "euler": self._euler}[
            discretization
        ]
        if discretization == "euler":
            self._check_euler_bound(robot.neutral(), self.dt, where="at the neutral configuration")

    @property
    def gain(self) -> float:
        """The observer constant c (may be reassigned; checked)."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        self._gain = _checks.positive("gain", value)
        self._parameters_changed()

    def _parameters_changed(self) -> None:
        """Constants derived from the gain and the default step (called when either is assigned)."""
        gain = getattr(self, "_gain", math.nan)  # the base class sets dt before the gain exists
        self._gain_vector = np.full(self.robot.nv, gain)  # array * array is faster than float * array
        self._default_alpha = gain * self.dt
        self._fast_key = (self._default_alpha, 1.0)  # the folded model the fast path may use

    def __repr__(self) -> str:
        """Gain, step and discretization."""
        return (
            f"NonlinearDisturbanceObserver({self.robot.name!r}, gain={self.gain:g}, dt={self.dt:g}, "
            f"discretization={self.discretization!r})"
        )

    def _on_reset(self) -> None:
        self._warned = False
        self._x = None
        self._last_effort = None

    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        q_prev, v_prev, tau_prev = self._previous  # type: ignore[misc]
        if self.discretization == "euler":  # the paper's step: every term at the previous sample
            q_eval, v_eval = q_prev, v_prev
        else:  # the step's midpoint: the residual is then a second-order mean over the step
            q_eval, v_eval = self._midpoint(q_prev, q), 0.5 * (v_prev + v)
        friction = self.robot._friction_unchecked(v_eval)
        effort = tau_prev if friction is None else tau_prev - friction  # E = tau - F(v) where the terms are taken
        return self._step(q_eval, v_eval, effort, v - v_prev, dt)

    def _midpoint(self, q0: Vector, q1: Vector) -> Vector:
        """The configuration halfway between two samples (geodesic for quaternions and (cos, sin) pairs)."""
        if self._linear_midpoint:
            return 0.5 * (q0 + q1)
        return np.asarray(pin.interpolate(self._model, q0, q1, 0.5))

    def _midpoints(self, Q: Matrix) -> Matrix:
        """Midpoints of consecutive rows of ``Q``, (len(Q) - 1, nq)."""
        if self._linear_midpoint:
            return 0.5 * (Q[:-1] + Q[1:])
        return np.array([self._midpoint(q0, q1) for q0, q1 in itertools.pairwise(Q)]).reshape(-1, Q.shape[1])

    def _fast_step(self, q: Vector, v: Vector, tau: Vector) -> Vector | None:
        """Backward Euler at the default step: :meth:`_advance` and :meth:`_folded_backward_euler` inlined."""
        if not self._backward or self._batch_key != self._fast_key:  # the folded model is built on the first step
            return None
        q_prev, v_prev, tau_prev = self._previous  # type: ignore[misc]
        config = self.robot._normalized(q, "q") if self._normalizes else q.copy()  # may raise: before any change
        q_mid, v_mid = self._midpoint(q_prev, config), 0.5 * (v_prev + v)
        friction = self.robot._friction_unchecked(v_mid)
        effort = tau_prev if friction is None else tau_prev - friction
        model, data = self._batch
        step, x = self._gain_vector * (v - v_prev), self._x
        u = (effort + self._state) + step if x is None else x + ((effort - self._last_effort) + step)  # type: ignore[operator]
        x = u - pin.aba(model, data, q_mid, self._root_vector * v_mid, u)
        self._x, self._last_effort = x, effort
        self._previous = (config, v.copy(), tau.copy())
        self._state = x - effort
        return self._state.copy() if self.limit is None else self._output()

    # ------------------------------------------------------------ batch run
    def _run(self, Q: Matrix, V: Matrix, TAU: Matrix, steps: Vector, regular: bool) -> Matrix:
        """Backward or forward Euler over a regularly sampled log, a block of samples at a time.

        The per-sample terms that do not depend on the estimate are computed
        with whole-array numpy operations for a block (memory: the output plus
        a block); what is left per sample is one ABA and two or three vector
        additions, the same arithmetic as :meth:`update` (so row k is bit for
        bit the k-th update). ``"exact"`` and irregular steps go sample by sample.
        """
        if self.discretization == "exact" or not regular or Q.shape[0] < 2:
            return super()._run(Q, V, TAU, steps, regular)
        out = np.empty_like(V)
        out[0] = self._initial
        for a in range(1, Q.shape[0], BLOCK):  # steps k = a .. b - 1 use samples j = a - 1 .. b - 1
            self._run_block(Q, V, TAU, out, a, min(a + BLOCK, Q.shape[0]))
        self._state = out[-1].copy()
        self._previous = self._remember(Q[-1], V[-1], TAU[-1])
        return self._saturated(out)

    def _run_block(self, Q: Matrix, V: Matrix, TAU: Matrix, out: Matrix, a: int, b: int) -> None:
        """Steps ``a .. b-1`` of :meth:`_folded_backward_euler` or of forward Euler, written into ``out``."""
        alpha = self.gain * self.dt
        if self._backward:
            self._backward_block(Q, V, TAU, out, a, b, *self._scaled_model(alpha, 1.0))
            return
        samples = slice(a - 1, b - 1)
        self._check_euler_block(Q[samples], alpha)
        model, data = self._scaled_model(alpha, 0.0)
        friction = self.robot._friction_unchecked(V[samples])
        E = TAU[samples] if friction is None else TAU[samples] - friction  # E[i] = tau - F at sample a - 1 + i
        W = self._gain_vector * (V[a:b] - V[samples])  # c (v_k - v_{k-1}), as update computes it
        aba, add = pin.aba, np.add
        d_hat = out[a - 1]
        for q, v, w, e, row in zip(Q[samples], self._root_vector * V[samples], W, E, out[a:b], strict=True):
            u = e + d_hat
            add(u - aba(model, data, q, v, u) - e, w, row)
            d_hat = row

    def _backward_block(
        self, Q: Matrix, V: Matrix, TAU: Matrix, out: Matrix, a: int, b: int, model: pin.Model, data: pin.Data
    ) -> None:
        """Steps ``a .. b-1`` of :meth:`_folded_backward_euler`: per sample one ABA and two vector operations."""
        n = Q.shape[0]
        last = min(b, n - 1)  # steps a .. last: the block's steps and (if any) the next one, for its increment
        window = slice(a - 1, last + 1)  # samples a - 1 .. last
        V_mid = 0.5 * (V[window][1:] + V[window][:-1])  # V_mid[i]: midpoint velocity of step a + i
        friction = self.robot._friction_unchecked(V_mid)
        E = TAU[a - 1 : last] if friction is None else TAU[a - 1 : last] - friction  # E[i] is E_{a+i}
        W = self._gain_vector * (V[window][1:] - V[window][:-1])  # W[i] is W_{a+i}
        m, valid = b - a, last - a  # steps, and those with a successor
        R = np.zeros((m, V.shape[1]))
        R[:valid] = (E[1 : valid + 1] - E[:valid]) + W[1 : valid + 1]  # u_{k+1} - x_k
        u = (E[0] + self._initial) + W[0] if a == 1 else self._u
        aba, subtract = pin.aba, np.subtract
        Q_mid = self._midpoints(Q[a - 1 : b])
        for q, v, increment, x in zip(Q_mid, self._root_vector * V_mid[:m], R, out[a:b], strict=True):
            subtract(u, aba(model, data, q, v, u), x)  # x_k, in its row of out until E is subtracted below
            u = x + increment
        self._u = u
        if b == n:
            self._x, self._last_effort = out[-1].copy(), E[m - 1].copy()  # x_{N-1} and the E_{N-1} it used
        out[a:b] -= E[:m]

    def _check_euler_block(self, Q: Matrix, alpha: float) -> None:
        """The forward-Euler bound at every configuration of ``Q``: one batched Cholesky of D - alpha/2 I.

        ``alpha / lambda_min < 2`` exactly when ``D - alpha/2 I`` is positive
        definite; only if the Cholesky fails are the eigenvalues computed, by
        :meth:`_check_euler_bound` (which raises or warns once) at the first
        configuration that violates the bound.
        """
        if self._warned:
            return
        D = np.empty((Q.shape[0], self.robot.nv, self.robot.nv))
        for q, row in zip(Q, D, strict=True):
            row[...] = self.robot._inertia_unchecked(self._data, q)
        try:
            np.linalg.cholesky(D - 0.5 * alpha * np.eye(self.robot.nv))
        except np.linalg.LinAlgError:
            smallest = np.linalg.eigvalsh(D)[:, 0]
            for q, lam in zip(Q, smallest, strict=True):
                if alpha / lam >= 2.0:
                    self._check_euler_bound(q, self.dt, where="at the previous sample")
                    return

    def _scaled_model(self, alpha: float, shift: float) -> tuple[pin.Model, pin.Data]:
        r"""A model whose ABA at velocity sqrt(alpha) v is :math:`\alpha (D + s\alpha I)^{-1}(u - C\dot q - G)`.

        Inertias scaled by :math:`1/\alpha`, armature :math:`a/\alpha + s`
        (shift :math:`s` = 1 for backward Euler, 0 for forward Euler), gravity
        :math:`\alpha g`: then :math:`D' = D/\alpha + s I` and the bias terms at the
        scaled velocity are :math:`C\dot q + G` again. Made once per (alpha, shift).
        """
        if self._batch_key != (alpha, shift):
            model = self._model.copy()
            for i in range(1, model.njoints):
                model.inertias[i] = pin.Inertia.FromDynamicParameters(model.inertias[i].toDynamicParameters() / alpha)
            model.armature = self._armature / alpha + shift
            model.gravity = pin.Motion(np.array(self._model.gravity.vector) * alpha)
            self._batch, self._batch_key = (model, model.createData()), (alpha, shift)
            self._root_vector = np.full(self.robot.nv, math.sqrt(alpha))
        return self._batch

    # --------------------------------------------------------- the three steps
    def _backward_euler(self, q: Vector, v: Vector, effort: Vector, dv: Vector, dt: float) -> Vector:
        if dt == self.dt:
            return self._folded_backward_euler(q, v, effort, dv)
        self._x = None  # the next folded step starts from the estimate
        self._shift_to(self.gain * dt)
        y = self._state + self._gain_vector * dv
        # aba = (D + alpha I)^-1 (tau - F + y - C v - G), see the module docstring
        return y - self._alpha_vector * pin.aba(self._shifted, self._shifted_data, q, v, effort + y)

    def _folded_backward_euler(self, q: Vector, v: Vector, effort: Vector, dv: Vector) -> Vector:
        r"""The backward-Euler step at the default ``dt``, with :math:`\alpha` folded into the model.

        With :math:`E_j = \tau_j - F_j`, :math:`W_k = c\,(\dot q_k - \dot q_{k-1})` and the
        ABA input :math:`u_k = E_{k-1} + \hat d_{k-1} + W_k`,

        .. math::

            x_k = u_k - \alpha (D + \alpha I)^{-1}(u_k - C\dot q - G), \quad
            \hat d_k = x_k - E_{k-1}, \quad
            u_{k+1} = x_k + \big((E_k - E_{k-1}) + W_{k+1}\big),

        the same value as :meth:`_backward_euler` to rounding. Carrying
        :math:`x_k` leaves the batch in :meth:`_run` two vector operations per
        sample, and this update performs exactly its arithmetic.
        """
        model, data = self._scaled_model(self._default_alpha, 1.0)
        step, x = self._gain_vector * dv, self._x
        u = (effort + self._state) + step if x is None else x + ((effort - self._last_effort) + step)  # type: ignore[operator]
        self._x, self._last_effort = u - pin.aba(model, data, q, self._root_vector * v, u), effort
        return self._x - effort

    def _shift_to(self, alpha: float) -> None:
        """Raise the shifted model's armature to ``armature + alpha`` (if not already)."""
        if alpha != self._shift_alpha:
            self._shifted.armature = self._armature + alpha
            self._alpha_vector = np.full(self.robot.nv, alpha)
            self._shift_alpha = alpha

    def _exact(self, q: Vector, v: Vector, effort: Vector, dv: Vector, dt: float) -> Vector:
        D = self.robot._inertia_unchecked(self._data, q)
        nle = pin.nonLinearEffects(self._model, self._data, q, v)
        residual = D @ (dv / dt) + nle - effort
        eigenvalues, U = np.linalg.eigh(D)
        gain = -np.expm1(-self.gain * dt / eigenvalues)  # 1 - exp(-alpha / lambda)
        return self._state + U @ (gain * ((residual - self._state) @ U))

    def _euler(self, q: Vector, v: Vector, effort: Vector, dv: Vector, dt: float) -> Vector:
        self._check_euler_bound(q, dt, where="at the previous sample")
        if dt == self.dt:  # alpha folded into the model: u - alpha D^-1 (u - C v - G), as the batch computes it
            model, data = self._scaled_model(self.gain * dt, 0.0)
            u = effort + self._state
            return (u - pin.aba(model, data, q, self._root_vector * v, u) - effort) + self._gain_vector * dv
        # aba(u) = D^-1 (u - C v - G); with u = tau - F + d_hat it is -D^-1 (residual-part - d_hat)
        solve = pin.aba(self._model, self._data, q, v, effort + self._state)
        return self._state + self._gain_vector * dv - (self.gain * dt) * solve

    def _check_euler_bound(self, q: Vector, dt: float, where: str) -> None:
        smallest = float(np.linalg.eigvalsh(pin.crba(self._model, self._data, q), UPLO="U")[0])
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

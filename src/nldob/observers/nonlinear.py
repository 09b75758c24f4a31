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
  :math:`\alpha`, which returns :math:`(D+\alpha I)^{-1}(u - C\dot q - G)` in O(n):
  with :math:`y = \hat d_{k-1} + c\,(\dot q_k - \dot q_{k-1})`,
  :math:`\hat d_k = y - \alpha\,(D+\alpha I)^{-1}(\tau_{k-1} - F_{k-1} + y - C\dot q - G)`
  (substitute :math:`c\,D\,\Delta\dot q = c\,(D+\alpha I)\Delta\dot q - \alpha c\,\Delta\dot q`).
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
from nldob.observers.base import BLOCK, Observer
from nldob.typing import Matrix, Vector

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
        self._gain_vector = np.full(robot.nv, self.gain)  # array * array is twice as fast as float * array
        self._alpha_vector = np.zeros(robot.nv)
        self._batch_key = (math.nan, math.nan)
        self._next_input = np.zeros(robot.nv)  # the ABA input carried from one block of a batch to the next
        self._default_alpha = self.gain * self.dt if discretization == "backward_euler" else math.nan
        if discretization == "backward_euler":
            self._shift_to(self._default_alpha)
        self._batch: tuple[pin.Model, pin.Data] = (self._shifted, self._shifted_data)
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

    def _remember(self, q: Vector, v: Vector, tau: Vector) -> tuple[Vector, Vector, Vector]:
        """Sample k-1 as the steps use it: q, v (copies) and the effort tau - F(v) (a new array)."""
        friction = self.robot._friction_unchecked(v)
        return (q.copy(), v.copy(), tau.copy() if friction is None else tau - friction)

    def _advance(self, q: Vector, v: Vector, dt: float) -> Vector:
        del q  # D, C and G are frozen at the previous sample
        q_prev, v_prev, effort_prev = self._previous  # type: ignore[misc]
        return self._step(q_prev, v_prev, effort_prev, v, dt)

    def _fast_step(self, q: Vector, v: Vector, tau: Vector) -> Vector | None:
        """Backward Euler at the default step: :meth:`_backward_euler` and :meth:`_remember` inlined."""
        if self._shift_alpha != self._default_alpha:  # another discretization, or the last step had its own dt
            return None
        q_prev, v_prev, effort_prev = self._previous  # type: ignore[misc]
        config = self.robot._normalized(q, "q") if self._normalizes else q.copy()  # may raise: before any change
        y = self._state + self._gain_vector * (v - v_prev)
        d_hat = y - self._alpha_vector * pin.aba(self._shifted, self._shifted_data, q_prev, v_prev, effort_prev + y)
        friction = self.robot._friction_unchecked(v)
        self._previous = (config, v.copy(), tau.copy() if friction is None else tau - friction)
        self._state = d_hat
        return d_hat.copy() if self.limit is None else self._output()

    # ------------------------------------------------------------ batch run
    def _run(self, Q: Matrix, V: Matrix, TAU: Matrix, steps: Vector, regular: bool) -> Matrix:
        """A regularly sampled log, a block of samples at a time (memory: the output plus a block).

        Backward Euler and forward Euler need one ABA per sample
        (:meth:`_run_aba`); ``"exact"`` batches CRBA, RNEA and ``eigh`` over
        each block and leaves one matrix-vector product per sample
        (:meth:`_run_exact`). Irregular steps go sample by sample.
        """
        if not regular or Q.shape[0] < 2:
            return super()._run(Q, V, TAU, steps, regular)
        out = np.empty_like(V)
        out[0] = self._initial
        run = self._run_exact if self.discretization == "exact" else self._run_aba
        for a in range(1, Q.shape[0], BLOCK):  # steps k = a .. b - 1 use samples j = a - 1 .. b
            run(Q, V, TAU, out, a, min(a + BLOCK, Q.shape[0]))
        self._state = out[-1].copy()
        self._previous = self._remember(Q[-1], V[-1], TAU[-1])
        return self._saturated(out)

    def _block(self, V: Matrix, TAU: Matrix, a: int, b: int) -> tuple[Matrix, Matrix]:
        """E_j = tau_j - F(v_j) for j = a - 1 .. b and W_k = c (v_k - v_{k-1}) for k = a .. b (clipped to the log)."""
        window = slice(a - 1, min(b + 1, V.shape[0]))
        friction = self.robot._friction_unchecked(V[window])
        effort = TAU[window] if friction is None else TAU[window] - friction
        return effort, self.gain * np.diff(V[window], axis=0)

    def _run_aba(self, Q: Matrix, V: Matrix, TAU: Matrix, out: Matrix, a: int, b: int) -> None:
        r"""Steps ``a .. b-1`` of backward or forward Euler, one ABA per sample and two vector additions.

        With :math:`E_j = \tau_j - F(\dot q_j)`, :math:`W_k = c\,(\dot q_k - \dot q_{k-1})`
        and the ABA input :math:`u_k`, the steps of the module docstring are the linear recursions

        .. math::

            \text{backward Euler:}\quad & u_k = E_{k-1} + \hat d_{k-1} + W_k, &
                x_k &= u_k - \alpha (D + \alpha I)^{-1}(u_k - C\dot q - G), &
                \hat d_k &= x_k - E_{k-1}, \\
            \text{forward Euler:}\quad & u_k = E_{k-1} + \hat d_{k-1}, &
                x_k &= u_k - \alpha D^{-1}(u_k - C\dot q - G), &
                \hat d_k &= x_k - E_{k-1} + W_k,

        (dynamics at sample :math:`k-1`), so :math:`u_{k+1} = x_k + R_k` with
        :math:`R_k` known in advance. The factor :math:`\alpha` is folded into
        the model: with inertias scaled by :math:`1/\alpha`, armature
        :math:`a/\alpha + 1` (backward) or :math:`a/\alpha` (forward), gravity
        :math:`\alpha g` and velocity :math:`\sqrt\alpha\,\dot q`, ABA returns
        the subtracted term itself. Forward Euler's stability bound is checked
        for the block first, as every update does.
        """
        alpha = self.gain * self.dt
        backward = self.discretization == "backward_euler"
        if not backward:
            self._check_euler_block(Q[a - 1 : b - 1], alpha)
        model, data = self._scaled_model(alpha, shift=1.0 if backward else 0.0)
        E, W = self._block(V, TAU, a, b)  # E[i] is E_{a-1+i}, W[i] is W_{a+i}
        n, m = V.shape[0], b - a
        valid = min(b, n - 1) - a  # steps with a successor
        R = np.zeros((m, V.shape[1]))
        if backward:
            R[:valid] = E[1 : valid + 1] - E[:valid] + W[1 : valid + 1]
        else:
            R[:valid] = E[1 : valid + 1] - E[:valid] + W[:valid]
        u = self._next_input if a > 1 else E[0] + self._initial + (W[0] if backward else 0.0)
        aba, subtract = pin.aba, np.subtract
        for q, v, increment, x in zip(Q[a - 1 : b - 1], math.sqrt(alpha) * V[a - 1 : b - 1], R, out[a:b], strict=True):
            subtract(u, aba(model, data, q, v, u), x)  # x_k, written into its row of out
            u = x + increment
        self._next_input = u
        out[a:b] -= E[:m]
        if not backward:
            out[a:b] += W[:m]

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

    def _run_exact(self, Q: Matrix, V: Matrix, TAU: Matrix, out: Matrix, a: int, b: int) -> None:
        r"""Steps ``a .. b-1`` of the exact step with the per-sample terms batched.

        For the block: ``crba`` per sample into a stack, :math:`C\dot q + G` by
        ``pinocchio.rneaInParallel``, the residuals :math:`\bar d_k`, one
        batched ``numpy.linalg.eigh`` and the gains
        :math:`M_j = U (I - e^{-\alpha\Lambda^{-1}}) U^\top`; then per sample
        :math:`\hat d_k = \hat d_{k-1} + M_{k-1}(\bar d_k - \hat d_{k-1})`.
        """
        nv = V.shape[1]
        E, _ = self._block(V, TAU, a, b)
        samples = slice(a - 1, b - 1)
        D = np.empty((b - a, nv, nv))
        for q, row in zip(Q[samples], D, strict=True):
            row[...] = self.robot._inertia_unchecked(self._data, q)
        nle = self._batched_rnea(self._model, Q[samples], V[samples], np.zeros_like(V[samples]))
        dv = (V[a:b] - V[samples]) / self.dt
        residual = np.einsum("kij,kj->ki", D, dv) + nle - E[: b - a]
        eigenvalues, U = np.linalg.eigh(D)
        gain = -np.expm1(-self.gain * self.dt / eigenvalues)
        M = np.matmul(U * gain[:, np.newaxis, :], U.transpose(0, 2, 1))
        d_hat = out[a - 1]
        for gains, target, x in zip(M, residual, out[a:b], strict=True):
            np.add(d_hat, gains.dot(target - d_hat), out=x)
            d_hat = x

    def _scaled_model(self, alpha: float, shift: float = 1.0) -> tuple[pin.Model, pin.Data]:
        """The model whose ABA gives alpha (D + shift alpha I)^-1 (u - C v - G) at velocity sqrt(alpha) v (cached)."""
        if self._batch_key != (alpha, shift):
            model = self._model.copy()
            for i in range(1, model.njoints):
                model.inertias[i] = pin.Inertia.FromDynamicParameters(model.inertias[i].toDynamicParameters() / alpha)
            model.armature = self._armature / alpha + shift
            model.gravity = pin.Motion(np.array(self._model.gravity.vector) * alpha)
            self._batch, self._batch_key = (model, model.createData()), (alpha, shift)
        return self._batch

    # --------------------------------------------------------- the three steps
    def _backward_euler(self, q: Vector, v: Vector, effort: Vector, v_next: Vector, dt: float) -> Vector:
        self._shift_to(self.gain * dt)
        y = self._state + self._gain_vector * (v_next - v)
        # aba = (D + alpha I)^-1 (tau - F + y - C v - G), see the module docstring
        return y - self._alpha_vector * pin.aba(self._shifted, self._shifted_data, q, v, effort + y)

    def _shift_to(self, alpha: float) -> None:
        """Raise the shifted model's armature to ``armature + alpha`` (if not already)."""
        if alpha != self._shift_alpha:
            self._shifted.armature = self._armature + alpha
            self._alpha_vector = np.full(self.robot.nv, alpha)
            self._shift_alpha = alpha

    def _exact(self, q: Vector, v: Vector, effort: Vector, v_next: Vector, dt: float) -> Vector:
        D = self.robot._inertia_unchecked(self._data, q)
        nle = pin.nonLinearEffects(self._model, self._data, q, v)
        residual = D @ ((v_next - v) / dt) + nle - effort
        eigenvalues, U = np.linalg.eigh(D)
        gain = -np.expm1(-self.gain * dt / eigenvalues)  # 1 - exp(-alpha / lambda)
        return self._state + U @ (gain * ((residual - self._state) @ U))

    def _euler(self, q: Vector, v: Vector, effort: Vector, v_next: Vector, dt: float) -> Vector:
        self._check_euler_bound(q, dt, where="at the previous sample")
        # aba(u) = D^-1 (u - C v - G); with u = tau - F + d_hat it is -D^-1 (residual-part - d_hat)
        solve = pin.aba(self._model, self._data, q, v, effort + self._state)
        return self._state + self._gain_vector * (v_next - v) - (self.gain * dt) * solve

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

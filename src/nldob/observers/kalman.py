r"""Kalman momentum observer: the disturbance a random walk, the generalized momentum the measurement.

Model (continuous time, per coordinate intensities): :math:`\dot p = \tau + \beta + d`
(:mod:`nldob.observers.momentum_steps`), :math:`\dot d = w` with white :math:`w` of
intensity :math:`q = \sigma_{\dot d}^2` (``disturbance_rate`` :math:`\sigma_{\dot d}` in
N m/s/√Hz: :math:`\operatorname{Var}(d(t) - d(0)) = q\,t`). The logged torque is the
applied one plus white noise of standard deviation :math:`\sigma_\tau` (``torque_noise``)
held over the step; the measured velocity carries white noise :math:`\sigma_v`
(``velocity_noise``), so the measured momentum :math:`z_k = D(q_k)\,\dot q_k` has the
time-varying covariance :math:`R_k = D_k \Sigma_v D_k` (:math:`\Sigma_v = \operatorname{diag}\sigma_v^2`),
evaluated at every sample (the noise of :math:`\dot q` inside :math:`\beta` is neglected).

Discrete time, exactly: with :math:`x = (p, d)` and the step's known input
:math:`u_k = \tau_{k-1} + \tfrac12(\beta_{k-1}+\beta_k)` (the trapezoidal momentum balance),

.. math::

    \hat p^- = \hat p + \Delta t\,(u_k + \hat d), \quad \hat d^- = \hat d, \quad
    P^- = F P F^\top + \begin{pmatrix} q\Delta t^3/3 + \sigma_\tau^2\Delta t^2 & q\Delta t^2/2 \\
    q\Delta t^2/2 & q\Delta t \end{pmatrix}\otimes I,\quad F = \begin{pmatrix} I & \Delta t I\\ 0 & I\end{pmatrix},

then the update with :math:`S = P^-_{pp} + R_k`, :math:`K = P^-_{\cdot p} S^{-1}` on the
innovation :math:`z_k - \hat p^-`. The (nv, nv) blocks are kept apart (the joints couple
only through :math:`R_k`). :attr:`KalmanDisturbanceObserver.covariance` is :math:`P_{dd}`.
Sample 0 sets :math:`\hat p = z_0`, :math:`P_{pp} = R_0`, :math:`P_{pd} = 0`,
:math:`P_{dd} = \sigma_0^2 I` (``initial_std``).

The compiled backend (``backend=``, :mod:`nldob.observers.backends`) runs the steps after sample 0 in C++
(``kernels/src/kalman.cpp``: the momentum kernel's one-pass terms, CRBA, the blocks' predict and
update with a Cholesky solve of :math:`S`), one function for ``update`` and a block run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import DimensionError, InvalidParameterError
from nldob.model import RobotModel
from nldob.observers import backends
from nldob.observers.base import UNKEPT, Observer
from nldob.observers.momentum import has_mimic_joints
from nldob.observers.momentum_steps import MomentumTerms
from nldob.observers.spec import ObserverSpec, Parameter, gain_or_bandwidth
from nldob.timing import VelocityScheme
from nldob.typing import ArrayLike, Backend, Discretization, Matrix, OnUnstable, Vector


def rate_for_bandwidth(
    inertia: Matrix, bandwidth: float, velocity_noise: ArrayLike, torque_noise: ArrayLike, dt: float
) -> Vector:
    r"""The ``disturbance_rate`` per coordinate that puts the steady-state filter's -3 dB cut-off at ``bandwidth`` Hz.

    Per coordinate of inertia :math:`\lambda` (the diagonal of ``inertia``: the joints taken apart), the
    momentum is measured with white noise of intensity :math:`r = \sigma_v^2\lambda^2\Delta t` and the held
    torque noise drives it with intensity :math:`N = \sigma_\tau^2\Delta t`. The steady-state Kalman-Bucy
    filter of :math:`\dot p = d + u + w_\tau`, :math:`\dot d = w` (intensity :math:`q`) passes :math:`d`
    through :math:`\omega_n^2/(s^2 + l_1 s + \omega_n^2)` with :math:`\omega_n^2 = \sqrt{q/r}` and
    :math:`l_1 = \sqrt{2\omega_n^2 + N/r}` (the Riccati equation in closed form), whose cut-off is
    :math:`\omega_c` when :math:`q = \omega_c^2(r\,\omega_c^2 + N)`. Returns :math:`\sqrt q`,
    :math:`\omega_c = 2\pi f`. Its steady ramp error is :math:`l_1/\omega_n^2` times the slope
    (:math:`\sqrt2/\omega_c` without torque noise): the random walk is a constant-disturbance model.
    """
    omega = 2.0 * math.pi * _checks.positive("bandwidth", bandwidth)
    size = inertia.shape[0]
    step = _checks.positive("dt", dt)
    velocity = _checks.positive_vector("velocity_noise", velocity_noise, size)
    torque = _standard_deviations("torque_noise", torque_noise, size)
    r = velocity**2 * np.diag(inertia) ** 2 * step
    rate: Vector = omega * np.sqrt(r * omega**2 + torque**2 * step)
    return rate


#: The default prior standard deviation of the disturbance at sample 0 (N m): uninformative at arm scale.
INITIAL_STD = 100.0


class KalmanCovariance:
    """The covariance blocks P_pp, P_pd, P_dd of (momentum, disturbance) and their step."""

    def __init__(self, torque_noise: Vector, velocity_noise: Vector, disturbance_rate: Vector) -> None:
        """Noise figures per coordinate (standard deviations, and the random walk's intensity root)."""
        self.torque_variance = torque_noise**2
        self.velocity_variance = velocity_noise**2
        self.intensity = disturbance_rate**2
        nv = velocity_noise.size
        self.pp, self.pd, self.dd = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nv))
        self.diagonal = np.diag_indices(nv)

    def figures(self) -> tuple[Vector, Vector, Vector]:
        """The variances of the torque and velocity noise and the random walk's intensity, per coordinate."""
        return self.torque_variance, self.velocity_variance, self.intensity

    def measurement(self, inertia: Matrix) -> Matrix:
        r""":math:`R = D\,\Sigma_v D` for the momentum measured through :math:`D\dot q`."""
        noise: Matrix = (inertia * self.velocity_variance) @ inertia
        return noise

    def start(self, inertia: Matrix, initial_variance: float) -> None:
        """Sample 0: the momentum measured, the disturbance's prior."""
        nv = inertia.shape[0]
        self.pp = self.measurement(inertia)
        self.pd = np.zeros((nv, nv))
        self.dd = np.eye(nv) * initial_variance

    def gains(self, inertia: Matrix, dt: float) -> tuple[Matrix, Matrix]:
        """Predict over ``dt``, update with the measurement at ``inertia``; the gains (K_p, K_d), (nv, nv) each."""
        q, diagonal = self.intensity, self.diagonal
        pp = self.pp + dt * (self.pd + self.pd.T) + (dt * dt) * self.dd
        pp[diagonal] += q * dt**3 / 3.0 + self.torque_variance * dt * dt
        pd = self.pd + dt * self.dd
        pd[diagonal] += q * dt * dt / 2.0
        dd = self.dd.copy()
        dd[diagonal] += q * dt
        innovation = pp + self.measurement(inertia)
        solved = np.linalg.solve(innovation, np.hstack((pp, pd)))  # S^-1 [P_pp, P_pd], S symmetric
        nv = pp.shape[0]
        gain_p, gain_d = solved[:, :nv].T, solved[:, nv:].T  # P_pp S^-1, P_dp S^-1
        new_pp = pp - gain_p @ pp
        new_dd = dd - gain_d @ pd
        self.pp = 0.5 * (new_pp + new_pp.T)
        self.pd = pd - gain_p @ pd
        self.dd = 0.5 * (new_dd + new_dd.T)
        return gain_p, gain_d


class KalmanDisturbanceObserver(Observer):
    """Kalman filter of (generalized momentum, disturbance) with a random-walk disturbance.

    Args:
        robot: The robot model.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        velocity_noise: Standard deviation of the measured velocity's noise (rad/s or m/s), > 0.
        disturbance_rate: Intensity of the disturbance's random walk (N m/s/√Hz), > 0.
        bandwidth_hz: Instead of ``disturbance_rate``: the steady-state filter's cut-off in Hz at the
            neutral configuration (:func:`rate_for_bandwidth` with the diagonal of D there).
        torque_noise: Standard deviation of the logged torque's noise (N m), >= 0,
            a scalar or one value per coordinate.
        initial_std: Prior standard deviation of the disturbance at sample 0 (N m).
        discretization: ``"exact"``, its one.
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: Accepted for the common shape; the exact step is stable at every step.
        velocity: How ``v`` was obtained (:mod:`nldob.timing`), as for the other observers.
        backend: Which kernels run the steps (:mod:`nldob.observers.backends`): ``"auto"`` (default: the
            compiled ones of ``pip install ./kernels`` when usable, else Python), ``"python"`` or
            ``"compiled"`` (not for a model with mimic joints). The compiled step
            (``kernels/src/kalman.cpp``) does the same math with Eigen's products and Cholesky solve
            instead of BLAS and LAPACK's LU, so the estimates and covariances differ from Python's in the
            last bits (``tests/test_kernels_family.py``); ``update`` and a block run still agree bit for
            bit on either backend.
    """

    #: What a step replaces, restored after a rejected call (the covariances are added by :meth:`_history`).
    HISTORY = (*Observer.HISTORY, "_momentum_estimate", "_balance")

    def _history(self) -> tuple[object, ...]:
        """The base's history and the covariance blocks (replaced, never written into, by a step)."""
        noise = self._noise
        return (*super()._history(), noise.pp, noise.pd, noise.dd)

    def _restore(self, history: tuple[object, ...]) -> None:
        """Undo everything since :meth:`_history`, covariances included."""
        *base, pp, pd, dd = history
        super()._restore(tuple(base))
        self._noise.pp, self._noise.pd, self._noise.dd = pp, pd, dd  # type: ignore[assignment]

    def __init__(
        self,
        robot: RobotModel,
        dt: float = 1e-3,
        *,
        velocity_noise: ArrayLike | None = None,
        disturbance_rate: ArrayLike | None = None,
        bandwidth_hz: float | None = None,
        torque_noise: ArrayLike = 0.0,
        initial_std: float = INITIAL_STD,
        discretization: Discretization = "exact",
        limit: ArrayLike | None = None,
        on_unstable: OnUnstable = "raise",
        velocity: VelocityScheme = "sampled",
        backend: Backend = "auto",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        compiled = backends.resolve(backend, compiled=not has_mimic_joints(robot))
        super().__init__(robot, dt, limit, discretization, ("exact",), on_unstable, velocity)
        if velocity_noise is None:
            raise InvalidParameterError(
                "KalmanDisturbanceObserver needs velocity_noise and disturbance_rate (or bandwidth_hz)"
            )
        figures = {"velocity_noise": velocity_noise, "torque_noise": torque_noise}
        rate = gain_or_bandwidth(
            type(self).__name__,
            "disturbance_rate",
            disturbance_rate,
            bandwidth_hz,
            lambda hz: _from_bandwidth(robot, hz, self._dt, figures)["disturbance_rate"],
        )
        self._noise = KalmanCovariance(
            _standard_deviations("torque_noise", torque_noise, robot.nv),
            _checks.positive_vector("velocity_noise", velocity_noise, robot.nv),
            _checks.positive_vector("disturbance_rate", rate, robot.nv),
        )
        self._initial_variance = _checks.positive("initial_std", initial_std) ** 2
        self._terms = MomentumTerms(robot, compiled)
        self._momentum_estimate = np.zeros(robot.nv)
        self._balance = np.zeros(robot.nv)
        self._noise.start(np.eye(robot.nv), self._initial_variance)
        self._backend = "python" if compiled is None else "compiled"
        self._kernel: Any = None
        if compiled is not None:
            self._kernel = compiled.Kalman(self._model, self._data, *self._noise.figures())

    @property
    def backend(self) -> str:
        """The kernels that run the steps: ``"compiled"`` or ``"python"`` (what ``backend="auto"`` chose)."""
        return self._backend

    @property
    def covariance(self) -> Matrix:
        """The (nv, nv) covariance of the disturbance estimate after the last update, a copy."""
        covariance: Matrix = self._noise.dd.copy()
        return covariance

    def __repr__(self) -> str:
        """Noise figures and step."""
        torque, velocity, rate = (float(np.sqrt(x[0])) for x in self._noise.figures())
        return (
            f"KalmanDisturbanceObserver({self.robot.name!r}, dt={self.dt:g}, torque_noise={torque:g}, "
            f"velocity_noise={velocity:g}, disturbance_rate={rate:g})"
        )

    def _start(self, q: Vector, v: Vector) -> None:
        momentum, self._balance = self._terms.at(q, v)
        self._momentum_estimate = momentum
        self._noise.start(self.robot.inertia_unchecked(self._data, q), self._initial_variance)

    def _remember(self, q: Vector, v: Vector, tau: Vector) -> tuple[Vector, Vector, Vector]:
        """Only tau_k is needed of sample k; a copy."""
        return (UNKEPT, UNKEPT, tau.copy())

    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        if self._kernel is not None:  # the block run's kernel, one step
            stepped = np.empty(self.robot.nv)
            self._run(q, v, previous[2], np.full(1, dt), stepped)
            return stepped
        momentum, balance = self._terms.at(q, v)
        inertia = self.robot.inertia_unchecked(self._data, q)
        predicted = self._momentum_estimate + dt * (previous[2] + 0.5 * (self._balance + balance) + self._state)
        innovation = momentum - predicted
        gain_p, gain_d = self._noise.gains(inertia, dt)  # the covariance changes only once nothing can fail
        self._momentum_estimate = predicted + gain_p @ innovation
        self._balance = balance
        estimate: Vector = self._state + gain_d @ innovation
        return estimate

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        """The compiled kernel's steps for a block (sample 0 as :meth:`_start`); Python: the base's loop."""
        if self._kernel is None:
            super()._advance(Q, V, paired, steps, out, row)
            return
        Q, V, paired, steps, out, row = self._start_block(Q, V, paired, steps, out, row)
        if steps.size:
            self._run(Q, V, paired, steps, out)

    def _run(self, Q: Matrix, V: Matrix, T: Matrix, steps: Vector, out: Matrix) -> None:
        """The compiled kernel's steps from the current state into ``out``; the state replaced (never written into)."""
        noise, nv = self._noise, self.robot.nv
        momentum, balance = np.empty(nv), np.empty(nv)
        pp, pd, dd = np.empty((nv, nv)), np.empty((nv, nv)), np.empty((nv, nv))
        friction = self.robot.friction_unchecked(V)
        self._kernel.run(
            self._momentum_estimate, self._balance, self._state, noise.pp, noise.pd, noise.dd,
            Q, V, friction, T, steps, out, momentum, balance, pp, pd, dd,
        )  # fmt: skip
        self._momentum_estimate, self._balance = momentum, balance
        noise.pp, noise.pd, noise.dd = pp, pd, dd


def _standard_deviations(name: str, value: ArrayLike, size: int) -> Vector:
    """A scalar or per-coordinate standard deviation as a vector of ``size`` finite numbers >= 0."""
    array = _checks.real_array(name, value).astype(np.float64)
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise DimensionError(f"{name} has shape {array.shape}, expected a scalar or ({size},)")
    if not np.isfinite(array).all() or (array < 0.0).any():
        raise InvalidParameterError(f"{name} must be finite and >= 0, got {array}")
    return array


def _from_bandwidth(robot: RobotModel, bandwidth_hz: float, dt: float, parameters: Mapping[str, Any]) -> dict[str, Any]:
    """The ``disturbance_rate`` of :func:`rate_for_bandwidth` at the neutral configuration's inertia."""
    if parameters.get("velocity_noise") is None:
        raise InvalidParameterError("the kalman observer needs velocity_noise= (rad/s) to map a bandwidth to its rate")
    inertia = robot.inertia(robot.neutral())
    noise = parameters["velocity_noise"], parameters.get("torque_noise", 0.0)
    return {"disturbance_rate": rate_for_bandwidth(inertia, bandwidth_hz, *noise, dt)}


def _cutoffs(robot: RobotModel, keywords: Mapping[str, Any]) -> tuple[float, float]:
    r"""The steady-state cut-offs (Hz) per joint at the neutral configuration, slowest and fastest.

    :func:`rate_for_bandwidth` inverted: :math:`r\omega_c^4 + N\omega_c^2 - q = 0`.
    """
    inertia = robot.inertia(robot.neutral())
    size, step = robot.nv, float(keywords["dt"])
    velocity = _checks.positive_vector("velocity_noise", keywords["velocity_noise"], size)
    torque = _standard_deviations("torque_noise", keywords.get("torque_noise", 0.0), size)
    q = _checks.positive_vector("disturbance_rate", keywords["disturbance_rate"], size) ** 2
    r, n = velocity**2 * np.diag(inertia) ** 2 * step, torque**2 * step
    hz = np.sqrt((np.sqrt(n * n + 4.0 * r * q) - n) / (2.0 * r)) / (2.0 * math.pi)
    return float(hz.min()), float(hz.max())


SPEC = ObserverSpec(
    name="kalman",
    cls=KalmanDisturbanceObserver,
    parameters=(
        Parameter("velocity_noise", "rad/s", "standard deviation of the measured velocity's noise", linear_unit="m/s"),
        Parameter("disturbance_rate", "N m/s/√Hz", "intensity of the disturbance's random walk", linear_unit="N/s/√Hz"),
        Parameter("torque_noise", "N m", "standard deviation of the logged torque's noise", 0.0, linear_unit="N"),
        Parameter(
            "initial_std",
            "N m",
            "prior standard deviation of the disturbance at sample 0",
            INITIAL_STD,
            linear_unit="N",
        ),
        backends.PARAMETER,
    ),
    discretizations=("exact",),
    from_bandwidth=_from_bandwidth,
    cutoffs=_cutoffs,
    disturbance="random walk",
    summary="optimal for the given noise figures; `.covariance` of the estimate",
    block_kernel=False,
    contact=False,
    needs_gain=False,
)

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

A bandwidth :math:`f` sets one direction's cut-off, :math:`c = 2\pi f\,\lambda^*`
(:func:`bandwidth_eigenvalue`, ``bandwidth_direction``): ``"slowest"`` (default),
:math:`\lambda^* = \max_q\lambda_{\max}(D(q))`, the heaviest direction over the workspace
reaches :math:`f` and every other is faster; ``"fastest"``,
:math:`\lambda^* = \min_q\lambda_{\min}(D(q))`, the lightest direction runs at :math:`f` and
no direction anywhere is faster (no more noise than a momentum observer at :math:`f`, slower
elsewhere); ``"neutral"``, :math:`\lambda^* = \lambda_{\max}(D(q_0))`, the heaviest direction
at the neutral configuration :math:`q_0` reaches :math:`f`.

Discrete time. Over the step from sample :math:`k-1` to :math:`k` the
measurements determine the finite-difference inverse-dynamics residual

.. math::

    \bar d_k = D(\tilde q_k)\,\frac{\dot q_k - \dot q_{k-1}}{\Delta t} + C(\tilde q_k, \tilde v_k)\tilde v_k
    + G(\tilde q_k) + F(\tilde v_k) - \tau_{k-1},

with every term taken at the step's midpoint (:meth:`~nldob.model.RobotModel.midpoint`,
:math:`\tilde v_k = \tfrac12(\dot q_{k-1} + \dot q_k)`). Since
:math:`(\dot q_k - \dot q_{k-1})/\Delta t` is the mean acceleration, :math:`\bar d_k` is the
midpoint rule for the mean of :math:`d` over the step: second-order accurate, where terms
at the start of the step would be first order, at the same cost (measured against MuJoCo in
``docs/validation.md``). :math:`\hat d` is a first-order filter of :math:`\bar d`, stepped with
:math:`D` frozen at the midpoint (:math:`\alpha = c\,\Delta t`), by one kernel per
discretization (:mod:`nldob.observers.ndob_steps`):

- ``"backward_euler"`` (default, :class:`~nldob.observers.ndob_steps.BackwardEuler`):
  :math:`(D + \alpha I)(\hat d_k - \hat d_{k-1}) = \alpha(\bar d_k - \hat d_{k-1})`, contraction
  :math:`\lambda/(\lambda + \alpha) < 1` for every gain and step, and
  :math:`\hat d_k \to \bar d_k` as :math:`\alpha/\lambda \to \infty`. Its rate along an
  eigenvector, :math:`\ln(1 + \alpha/\lambda)/\Delta t`, is a little below :math:`c/\lambda`
  (9 % at :math:`\alpha/\lambda = 0.2`, 76 % at 10): use ``"exact"`` where the
  continuous-time rate matters in the fast directions. One ABA per sample.
- ``"exact"`` (:class:`~nldob.observers.ndob_steps.Exact`): the zero-order-hold step,
  :math:`\hat d_k = \hat d_{k-1} + (I - e^{-\alpha D^{-1}})(\bar d_k - \hat d_{k-1})`,
  contraction :math:`e^{-\alpha/\lambda}`, the continuous-time rate exactly.
- ``"euler"`` (:class:`~nldob.observers.ndob_steps.ForwardEuler`):
  :math:`\hat d_k = \hat d_{k-1} + \alpha D^{-1}(\bar d_k - \hat d_{k-1})` with every term at
  the previous sample: the paper's forward-Euler step of :math:`z`. Its contraction
  :math:`1 - \alpha/\lambda` leaves the unit circle when :math:`c\,\Delta t/\lambda_{\min}(D) \ge 2`:
  checked at construction (neutral configuration) and at every step, raising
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
import operator
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel, inertia_eigenvalue_range
from nldob.observers import backends, samples
from nldob.observers.base import SteppedObserver, steppable
from nldob.observers.ndob_steps import BackwardEuler, Exact, ForwardEuler
from nldob.observers.spec import ObserverSpec, Parameter, gain_or_bandwidth
from nldob.timing import VelocityScheme
from nldob.typing import ArrayLike, Backend, BandwidthDirection, Discretization, Matrix, OnUnstable, Vector

#: What a kernel carries from step to step (replaced by each step, never written into).
_KERNEL_HISTORY = ("carry", "last_effort", "warned")
#: The NDOB's discretizations (the first is the default).
DISCRETIZATIONS: tuple[Discretization, ...] = ("backward_euler", "exact", "euler")
#: The directions a bandwidth can be set for (the first is the default; module docstring).
BANDWIDTH_DIRECTIONS: tuple[BandwidthDirection, ...] = ("slowest", "fastest", "neutral")


class NonlinearDisturbanceObserver(SteppedObserver):
    r"""Nonlinear disturbance observer with :math:`p(\dot q) = c\,\dot q` (Chen et al. 2000).

    Args:
        robot: The robot model.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        gain: The observer constant ``c`` > 0 (N s/m or N m s/rad); the error
            decays at ``c / lambda`` along each eigenvector of D(q).
        bandwidth_hz: Instead of ``gain``: the cut-off in Hz of the direction ``bandwidth_direction``
            (``c`` of :func:`nldob.gain_for_bandwidth`).
        bandwidth_direction: With ``bandwidth_hz``: the direction whose cut-off it is, ``"slowest"``
            (default: the heaviest direction over the workspace), ``"fastest"`` (the lightest over the
            workspace) or ``"neutral"`` (the heaviest at the neutral configuration); see
            :func:`bandwidth_eigenvalue`.
        discretization: ``"backward_euler"`` (default), ``"exact"`` or ``"euler"``.
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: With ``"euler"``: ``"raise"`` (default) or ``"warn"`` when
            ``c * dt / lambda_min(D) >= 2``.
        velocity: How ``v`` was obtained: ``"sampled"`` (default: measured at the sample), ``"backward_difference"``
            ((q_k - q_{k-1}) / dt) or ``"central_difference"`` ((q_{k+1} - q_{k-1}) / 2 dt); each step is then paired
            with the torque that matches it (:mod:`nldob.timing`), not tau_{k-1} alone.
        backend: Which kernels run the steps (:mod:`nldob.observers.backends`): ``"auto"`` (default: the
            compiled ones of ``pip install ./kernels`` when usable, else Python), ``"python"`` or
            ``"compiled"``. Every discretization has compiled kernels, and ``update`` in one C++ call with
            sampled velocities on robots without unit blocks; they give the same bits either way,
            ``"exact"`` the same to round-off (Eigen's eigensolver, not LAPACK's).

    """

    def __init__(
        self,
        robot: RobotModel,
        dt: float = 1e-3,
        *,
        gain: float | None = None,
        bandwidth_hz: float | None = None,
        bandwidth_direction: BandwidthDirection | None = None,
        discretization: Discretization = "backward_euler",
        limit: ArrayLike | None = None,
        on_unstable: OnUnstable = "raise",
        velocity: VelocityScheme = "sampled",
        backend: Backend = "auto",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        super().__init__(robot, dt, limit, discretization, DISCRETIZATIONS, on_unstable, velocity)
        if bandwidth_direction is not None and bandwidth_hz is None:
            raise InvalidParameterError(
                f"NonlinearDisturbanceObserver takes bandwidth_direction={bandwidth_direction!r} "
                "only with bandwidth_hz="
            )
        direction = {"bandwidth_direction": bandwidth_direction}
        mapped = gain_or_bandwidth(
            type(self).__name__,
            "gain",
            gain,
            bandwidth_hz,
            lambda hz: _from_bandwidth(robot, hz, self._dt, direction)["gain"],
        )
        self._gain = _checks.positive("gain", mapped)
        name = self._discretization
        compiled = backends.resolve(backend)
        self._backend = "python" if compiled is None else "compiled"
        self._kernel: BackwardEuler | Exact | ForwardEuler
        if name == "backward_euler":
            self._kernel = BackwardEuler(robot, self._gain, self._dt, compiled)
        elif name == "exact":
            self._kernel = Exact(robot, self._gain, self._dt, compiled)
        else:
            self._kernel = ForwardEuler(robot, self._gain, self._dt, self._on_unstable, compiled)
            self._kernel.check(robot.neutral(), self._dt, where="at the neutral configuration")
        # what the kernel carries from step to step (the carry of backward Euler, forward Euler's warned flag)
        self._kernel_names = tuple(name for name in _KERNEL_HISTORY if hasattr(self._kernel, name))
        self._kernel_history = _getter(self._kernel_names)
        self._stepper = _stepper(self, compiled)

    @property
    def backend(self) -> str:
        """The kernels that run the steps: ``"compiled"`` or ``"python"`` (what ``backend="auto"`` chose)."""
        return self._backend

    @property
    def gain(self) -> float:
        """The observer constant c (may be reassigned; checked)."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        self._gain = _checks.positive("gain", value)
        self._parameters_changed()

    def __repr__(self) -> str:
        """Gain, step and discretization."""
        return (
            f"NonlinearDisturbanceObserver({self.robot.name!r}, gain={self.gain:g}, dt={self.dt:g}, "
            f"discretization={self.discretization!r})"
        )

    def _parameters_changed(self) -> None:
        self._kernel.configure(self._gain, self._dt)
        if isinstance(self._kernel, ForwardEuler):
            self._kernel.on_unstable = self._on_unstable

    def _start(self, q: Vector, v: Vector) -> None:
        self._kernel.start()

    def _history(self) -> tuple[object, ...]:
        return (super()._history(), self._kernel_history(self._kernel))

    def _restore(self, history: tuple[object, ...]) -> None:
        base, carried = history
        for name, value in zip(self._kernel_names, carried, strict=True):  # type: ignore[call-overload]
            setattr(self._kernel, name, value)
        super()._restore(base)  # type: ignore[arg-type]

    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        q0, v0, tau0 = previous
        return self._kernel.step(q0, q, v0, v, tau0, dt, self._state)

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        """The kernel over a block, any step lengths (``"exact"`` in Python goes sample by sample).

        The kernel computes the terms that do not depend on the estimate for the
        block and calls, per sample, the function its :meth:`update` step calls.
        """
        kernel = self._kernel
        if isinstance(kernel, Exact) and kernel.kernel is None:
            super()._advance(Q, V, paired, steps, out, row)
            return
        previous = self._previous
        if previous is None:  # row 0 is sample 0: the steps are those into rows 1 ..
            out[0] = self._initial
            kernel.start()
            if Q.shape[0] > 1:
                kernel.run(Q, V, paired[1:], steps[1:], self._initial, out[1:])
            return
        Q = np.concatenate((previous[0][np.newaxis], Q))
        V = np.concatenate((previous[1][np.newaxis], V))
        kernel.run(Q, V, paired, steps, self._state, out)


def bandwidth_eigenvalue(
    robot: RobotModel, direction: BandwidthDirection = "slowest", samples: int = 200, seed: int = 0
) -> float:
    r"""The eigenvalue :math:`\lambda^*` of D(q) whose direction a bandwidth sets: :math:`c = 2\pi f\,\lambda^*`.

    Along an eigenvector of D with eigenvalue :math:`\lambda` the error decays at :math:`c/\lambda`,
    so the direction with :math:`\lambda^*` has the cut-off :math:`f`.

    Args:
        robot: The robot model.
        direction: ``"slowest"``: :math:`\max_q\lambda_{\max}(D(q))` (every direction everywhere at least
            :math:`f`); ``"fastest"``: :math:`\min_q\lambda_{\min}(D(q))` (none faster than :math:`f`);
            ``"neutral"``: :math:`\lambda_{\max}(D(q_0))` at the neutral configuration.
        samples: Random configurations examined besides the neutral one (:func:`nldob.inertia_eigenvalue_range`).
        seed: Seed of that draw.

    Raises:
        InvalidParameterError: An unknown direction.
    """
    if direction not in BANDWIDTH_DIRECTIONS:
        offered = ", ".join(BANDWIDTH_DIRECTIONS)
        raise InvalidParameterError(f"bandwidth_direction {direction!r} is not one of {offered}")
    if direction == "neutral":
        return float(np.linalg.eigvalsh(robot.inertia(robot.neutral()))[-1])
    smallest, largest = inertia_eigenvalue_range(robot, samples, seed)
    return largest if direction == "slowest" else smallest


def _from_bandwidth(robot: RobotModel, bandwidth_hz: float, dt: float, parameters: Mapping[str, Any]) -> dict[str, Any]:
    r""":math:`c = 2\pi f\,\lambda^*` (:func:`bandwidth_eigenvalue` of ``parameters["bandwidth_direction"]``)."""
    direction = parameters.get("bandwidth_direction") or BANDWIDTH_DIRECTIONS[0]
    return {"gain": 2.0 * math.pi * bandwidth_hz * bandwidth_eigenvalue(robot, direction)}


def _cutoffs(robot: RobotModel, keywords: Mapping[str, Any]) -> tuple[float, float]:
    r""":math:`c/(2\pi\lambda)` of the heaviest and the lightest direction over the workspace, in Hz."""
    smallest, largest = inertia_eigenvalue_range(robot)
    gain = float(keywords["gain"])
    return gain / largest / (2.0 * math.pi), gain / smallest / (2.0 * math.pi)


def _stepper(observer: NonlinearDisturbanceObserver, compiled: ModuleType | None) -> Any:
    """The compiled per-sample update (``nldob_kernels.NdobStepper``, ``ExactStepper``) where it applies, else ``None``.

    Paths of ``update``: every discretization with sampled velocities on a robot without unit blocks
    takes the sample in C++ (``kernels/src/update.cpp``, ``exact.cpp``: they read and replace this
    observer's attributes, one state); forward Euler's stability check per step stays Python's where a
    Cholesky does not prove the step stable. Derived velocities (the matched torque of
    :meth:`Observer._update_derived`) and unit blocks (``RobotModel.normalized``, ``pin.interpolate``
    midpoints) run the Python path (with the compiled kernels' steps), and so does a subclass that
    overrides a method of the sample's path (its own step or output).
    """
    kernel = observer._kernel
    if compiled is None or not steppable(observer, NonlinearDisturbanceObserver):
        return None
    if isinstance(kernel, Exact):  # its step: the compiled Exact the kernel holds (None: a build without it)
        exact = getattr(compiled, "ExactStepper", None)
        return (
            None
            if exact is None or kernel.kernel is None
            else exact(kernel, observer.robot, kernel.model, samples.SAME_STEP)
        )
    make = getattr(compiled, "NdobStepper", None)  # None: a build without it
    if make is None:
        return None
    if isinstance(kernel, ForwardEuler):
        return make(kernel, observer.robot, kernel.model, kernel.data, samples.SAME_STEP, True)
    return make(kernel, observer.robot, kernel.unfolded, kernel.unfolded_data, samples.SAME_STEP, False)


def _getter(names: tuple[str, ...]) -> Callable[[object], tuple[object, ...]]:
    """A function returning the attributes ``names`` of an object as a tuple (``()`` for none)."""
    if not names:
        return lambda _: ()
    if len(names) == 1:
        one = operator.attrgetter(names[0])
        return lambda kernel: (one(kernel),)
    getter: Callable[[object], tuple[object, ...]] = operator.attrgetter(*names)
    return getter


SPEC = ObserverSpec(
    name="ndob",
    cls=NonlinearDisturbanceObserver,
    parameters=(
        Parameter(
            "gain",
            "N m s/rad",
            "the observer constant c; the error decays at c / lambda along each eigenvector of D(q)",
            linear_unit="N s/m",
        ),
        backends.PARAMETER,
        Parameter(
            "bandwidth_direction",
            "1",
            "with bandwidth_hz: the direction whose cut-off it sets, slowest (None), fastest or neutral",
            default=None,
            kind=str,
            with_bandwidth=True,
        ),
    ),
    discretizations=DISCRETIZATIONS,
    from_bandwidth=_from_bandwidth,
    cutoffs=_cutoffs,
    disturbance="constant",
    summary="`ḋ̂ = c D⁻¹ (d − d̂)`: bandwidth varies with the inertia",
    block_kernel=True,
    contact=True,
    needs_gain=True,
)

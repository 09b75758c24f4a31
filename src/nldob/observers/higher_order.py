r"""Higher-order generalized-momentum observer: a polynomial disturbance model, no lag to a ramp.

The first-order momentum observer assumes a constant disturbance and lags a
rising one by :math:`1/K`. Modelling :math:`d` as a polynomial of degree
:math:`n-1` (:math:`d^{(n)} = 0`, :math:`n` = ``order``) and placing the
:math:`n` poles of the error dynamics all at :math:`-\omega`
(:math:`\omega = 2\pi\,` bandwidth) in every joint gives the estimate

.. math::

    \hat d = H(s)\,d, \qquad H(s) = 1 - \Big(\frac{s}{s+\omega}\Big)^{n}
    = \frac{(s+\omega)^n - s^n}{(s+\omega)^n},

whatever the inertia: the momentum balance :math:`\dot p = \tau + \beta + d`
makes :math:`d = \dot p - \tau - \beta` measurable through :math:`p`, and
:math:`H(s)\,s` is proper, so no derivative is taken. (In state form: a momentum
estimate :math:`\hat p` with :math:`\dot{\hat p} = \tau + \beta + \hat d` and
:math:`\hat d = l_1 e + z_1`, :math:`\dot z_i = l_{i+1} e + z_{i+1}`, :math:`e = p - \hat p`,
:math:`l_i = \binom{n}{i}\omega^i`.) The error :math:`d - \hat d = (s/(s+\omega))^n d`
vanishes in steady state for every polynomial of degree below :math:`n`: for
:math:`n \ge 2` a ramp is tracked without error; :math:`n = 1` is the
first-order observer with :math:`K = \omega`.

Discrete time: the filter :math:`H` is driven by the step's momentum residual
:math:`\bar d_k` (:mod:`nldob.observers.residual`), held over the step, and
discretized exactly (zero-order hold): in the time scale :math:`\omega t` the
controllable companion form of :math:`(s'+1)^n` has fixed binomial
coefficients, so :math:`\Phi = e^{A_1 h}` and
:math:`\Gamma = \int_0^h e^{A_1 u}du\,B_1` (:math:`h = \omega\Delta t`, computed once per step
length as a finite sum, :func:`zero_order_hold`) are well conditioned at every bandwidth.
The eigenvalues of :math:`\Phi` are
:math:`e^{-h}`: stable for every bandwidth and step, and as :math:`h \to \infty`
:math:`\hat d_k \to \bar d_k` (:math:`\Phi \to 0`, :math:`C\Gamma \to H(0) = 1`).
For ``order=1`` the step is the momentum observer's own exact filter
(:func:`~nldob.observers.momentum_steps.filtered`), so the two agree bit for bit.

The compiled backend (``backend=``, :mod:`nldob.observers.backends`) runs the steps in C++: the terms,
residual and filter of ``kernels/src/higher_order.cpp`` (order 1: the momentum kernel's run), one call
for ``update`` and for each run of equal steps of a block.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from functools import lru_cache
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.observers import backends
from nldob.observers.momentum import has_mimic_joints, rate_cutoffs, rate_gain
from nldob.observers.momentum_steps import filter_gain, filtered
from nldob.observers.residual import ResidualObserver
from nldob.observers.spec import ObserverSpec, Parameter, gain_or_bandwidth
from nldob.timing import VelocityScheme
from nldob.typing import ArrayLike, Backend, Discretization, Matrix, OnUnstable, Vector

#: The largest order offered: beyond it the companion form loses digits (binomials up to 924) for no use.
MAX_ORDER = 6


@lru_cache(maxsize=64)
def zero_order_hold(order: int, h: float) -> tuple[Matrix, Vector, Vector]:
    r"""(:math:`\Phi, \Gamma, C`) of :math:`H` in the time scale :math:`\omega t`, for :math:`h = \omega\Delta t`.

    Controllable companion form of :math:`(s'+1)^n = s'^n + \sum_i a_i s'^i`,
    :math:`a_i = \binom{n}{i}`: :math:`A_1` has ones above the diagonal and last
    row :math:`-a`, :math:`B_1 = e_n`, and :math:`C = a` (the numerator
    :math:`(s'+1)^n - s'^n`). :math:`x_k = \Phi x_{k-1} + \Gamma \bar d_k`,
    :math:`\hat d_k = C x_k`. The exponential is a finite sum: :math:`N = A_1 + I` is
    nilpotent (Cayley-Hamilton, :math:`N^n = 0`), so
    :math:`\Phi = e^{-h}\sum_{j<n} N^j h^j/j!` and
    :math:`\Gamma = \sum_{j<n} N^j B_1\,P(j+1, h)`, with :math:`P(j+1, h) = \int_0^h e^{-u}u^j/j!\,du`
    the regularized incomplete gamma function (:func:`_incomplete_gamma`).
    """
    a = np.array([math.comb(order, i) for i in range(order)], dtype=np.float64)
    nilpotent = np.eye(order, k=1) + np.eye(order)
    nilpotent[order - 1, :] -= a
    phi, gamma = np.zeros((order, order)), np.zeros(order)
    power = np.eye(order)
    decay = math.exp(-h)
    for j in range(order):
        phi += (decay * h**j / math.factorial(j)) * power
        gamma += _incomplete_gamma(j, h) * power[:, order - 1]
        power = power @ nilpotent
    for array in (phi, gamma, a):
        array.flags.writeable = False  # cached: shared by every observer of this order and step
    return phi, gamma, a


def _incomplete_gamma(j: int, h: float) -> float:
    r""":math:`P(j+1, h) = 1 - e^{-h}\sum_{i \le j} h^i/i!`, without cancellation.

    For :math:`h \le 30` as the positive series :math:`e^{-h}\sum_{i > j} h^i/i!` (terms below
    :math:`e^{30}`, summed until negligible); beyond, the complement is below :math:`e^{-30} h^j`
    relative to 1, and the direct form is exact to rounding.
    """
    if h > 30.0:
        return 1.0 - math.exp(-h) * sum(h**i / math.factorial(i) for i in range(j + 1))
    term = math.exp(-h) * h ** (j + 1) / math.factorial(j + 1)
    total, i = 0.0, j + 1
    while term > 1e-18 * total or i <= h:
        total += term
        i += 1
        term *= h / i
    return total


class HigherOrderDisturbanceObserver(ResidualObserver):
    """Generalized-momentum observer with a polynomial disturbance model of degree ``order - 1``.

    Args:
        robot: The robot model.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        gain: The pole omega in rad/s: all ``order`` poles at -omega in every joint.
        bandwidth_hz: Instead of ``gain``: omega = 2 pi bandwidth_hz.
        order: The number of poles, 1 to 6 (1: the first-order momentum observer).
        discretization: ``"exact"``, its one (the zero-order hold of the filter).
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: Accepted for the common shape; the exact step is stable at every step.
        velocity: How ``v`` was obtained (:mod:`nldob.timing`), as for the other observers.
        backend: Which kernels run the steps (:mod:`nldob.observers.backends`): ``"auto"`` (default: the
            compiled ones of ``pip install ./kernels`` when usable, else Python), ``"python"`` or
            ``"compiled"`` (not for a model with mimic joints). The compiled step computes the terms in
            one O(n) pass and the filter's sums in order where Python calls BLAS, so the estimates differ
            from Python's in the last bits (``tests/test_kernels_family.py``); ``update`` and a block run
            still agree bit for bit on either backend (order 1: the compiled momentum observer's bits).
    """

    #: What a step replaces, restored after a rejected call: the filter state too.
    HISTORY = (*ResidualObserver.HISTORY, "_x")

    def __init__(
        self,
        robot: RobotModel,
        dt: float = 1e-3,
        *,
        gain: float | None = None,
        bandwidth_hz: float | None = None,
        order: int = 2,
        discretization: Discretization = "exact",
        limit: ArrayLike | None = None,
        on_unstable: OnUnstable = "raise",
        velocity: VelocityScheme = "sampled",
        backend: Backend = "auto",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        compiled = backends.resolve(backend, compiled=not has_mimic_joints(robot))
        super().__init__(robot, dt, limit, discretization, ("exact",), on_unstable, velocity, compiled)
        mapped = gain_or_bandwidth(
            type(self).__name__, "gain", gain, bandwidth_hz, lambda hz: rate_gain(robot, hz, self._dt, {})["gain"]
        )
        self._omega = _checks.positive("gain", mapped)
        self._bandwidth = self._omega / (2.0 * math.pi) if bandwidth_hz is None else float(bandwidth_hz)
        self._order = _checks.count("order", order, minimum=1)
        if self._order > MAX_ORDER:
            raise InvalidParameterError(f"order must be at most {MAX_ORDER}, got {order!r}")
        self._x = np.zeros((self._order, robot.nv))  # the filter state, one column per coordinate
        self._coefficients_dt = math.nan
        self._coefficients: tuple[Matrix, Matrix, Vector] = (np.eye(1), np.zeros((1, 1)), np.ones(1))
        self._backend = "python" if compiled is None else "compiled"
        self._kernel: Any = None  # order 1: the momentum kernel (self._terms.kernel) runs the steps
        if compiled is not None and self._order > 1:
            self._kernel = compiled.HigherOrder(self._terms.model, self._terms.data, self._order)

    @property
    def backend(self) -> str:
        """The kernels that run the steps: ``"compiled"`` or ``"python"`` (what ``backend="auto"`` chose)."""
        return self._backend

    @property
    def bandwidth(self) -> float:
        """The bandwidth in Hz (omega = 2 pi bandwidth)."""
        return self._bandwidth

    @property
    def gain(self) -> float:
        """The pole omega in rad/s."""
        return self._omega

    @property
    def order(self) -> int:
        """The number of poles (the disturbance model is a polynomial of degree order - 1)."""
        return self._order

    def __repr__(self) -> str:
        """Bandwidth, order and step."""
        return (
            f"HigherOrderDisturbanceObserver({self.robot.name!r}, bandwidth_hz={self._bandwidth:g}, "
            f"dt={self.dt:g}, order={self._order})"
        )

    def _step_coefficients(self, dt: float) -> tuple[Matrix, Matrix, Vector]:
        r"""(:math:`\Phi`, :math:`\Gamma` as a column, :math:`C`) for a step ``dt``, or for order 1 (g, 1 - g, -)."""
        if dt != self._coefficients_dt:
            if self._order == 1:
                gain = filter_gain("exact", np.full(self.robot.nv, self._omega), dt, "raise")
                self._coefficients = (gain, 1.0 - gain, gain)  # g and 1 - g, as the momentum observer's filter
            else:
                phi, gamma, c = zero_order_hold(self._order, self._omega * dt)
                self._coefficients = (phi, gamma[:, np.newaxis], c)
            self._coefficients_dt = dt
        return self._coefficients

    def _reset_filter(self, estimate: Vector) -> None:
        """The steady state of output ``estimate``: x = (d0, 0, ..., 0) (a_0 = 1)."""
        self._x = np.zeros((self._order, self.robot.nv))
        self._x[0] = estimate

    def _filtered(self, dt: float, steps: Iterable[tuple[Vector, Vector | None]]) -> Vector:
        phi, gamma, c = self._step_coefficients(dt)
        if self._order == 1:  # the momentum observer's exact filter, the same bits
            keep = gamma
            last = filtered(self._x[0], ((phi * target, keep, out) for target, out in steps))
            self._x = last[np.newaxis].copy()
            return last
        x = self._x
        estimate = c @ x
        for target, out in steps:
            x = phi @ x + gamma * target
            estimate = np.dot(c, x, out)
        self._x = x
        return estimate

    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        if self._backend == "python":
            return super()._step(previous, q, v, dt)
        estimate = np.empty(self.robot.nv)
        self._run(q, v, previous[2], np.full(1, dt), estimate)
        return estimate

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        """The compiled kernel over each run of equal steps (sample 0 as :meth:`_start`); Python: the family's."""
        if self._backend == "python":
            super()._advance(Q, V, paired, steps, out, row)
            return
        Q, V, paired, steps, out, row = self._start_block(Q, V, paired, steps, out, row)
        edges = [0, *(np.flatnonzero(steps[1:] != steps[:-1]) + 1).tolist(), steps.size]
        for a, b in itertools.pairwise(edges):
            if b > a:
                self._run(Q[a:b], V[a:b], paired[a:b], steps[a:b], out[a:b])

    def _run(self, Q: Matrix, V: Matrix, T: Matrix, steps: Vector, out: Matrix) -> None:
        """The compiled steps of one step length from the current state; the state replaced (never written into)."""
        nv = self.robot.nv
        phi, gamma, c = self._step_coefficients(float(steps[0]))
        momentum, balance = np.empty(nv), np.empty(nv)
        friction = self._terms.robot.friction_unchecked(V)
        if self._kernel is None:  # order 1: the momentum kernel, gain phi and keep gamma (_step_coefficients)
            self._terms.kernel.run(
                self._momentum, self._balance, self._x[0], Q, V, friction, T, steps, phi, gamma, out, momentum, balance
            )
            x = out[-1][np.newaxis].copy() if out.ndim == 2 else out[np.newaxis].copy()
        else:
            x = np.empty((self._order, nv))
            self._kernel.run(
                self._momentum, self._balance, self._x, Q, V, friction, T, steps, phi, gamma.ravel(), c, out,
                momentum, balance, x,
            )  # fmt: skip
        self._momentum, self._balance, self._x = momentum, balance, x


SPEC = ObserverSpec(
    name="higher_order",
    cls=HigherOrderDisturbanceObserver,
    parameters=(
        Parameter("gain", "1/s", "the pole omega (rad/s): all order poles of the error dynamics at -omega"),
        Parameter(
            "order", "1", f"the number of poles, 1 to {MAX_ORDER} (the disturbance model's degree + 1)", 2, kind=int
        ),
        backends.PARAMETER,
    ),
    discretizations=("exact",),
    from_bandwidth=rate_gain,
    cutoffs=rate_cutoffs,
    disturbance="polynomial of degree `order − 1`",
    summary="`[1 − (s/(s+ω))^order] d`, `ω = 2π·bandwidth`",
    block_kernel=True,
    contact=False,
    needs_gain=True,
)

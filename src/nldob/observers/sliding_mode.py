r"""Super-twisting (second-order sliding-mode) momentum observer (Garofalo et al. 2019).

With the momentum error :math:`e = p - \hat p` and the momentum estimate
:math:`\dot{\hat p} = \tau + \beta + k_1 |e|^{1/2}\operatorname{sgn} e + \sigma`,
:math:`\dot\sigma = k_2 \operatorname{sgn} e` (per coordinate), the momentum balance
:math:`\dot p = \tau + \beta + d` gives the super-twisting error dynamics

.. math::

    \dot e = -k_1 |e|^{1/2}\operatorname{sgn} e + (d - \sigma), \qquad
    \frac{d}{dt}(d - \sigma) = -k_2 \operatorname{sgn} e + \dot d .

For :math:`|\dot d| \le L` they reach :math:`e = 0`, :math:`\sigma = d` in finite
time; the estimate is the continuous integral term :math:`\sigma`, not the
discontinuous injection. Gain rule (Moreno & Osorio 2012, after Levant):
:math:`k_1 = 1.5\sqrt L`, :math:`k_2 = 1.1 L` (:func:`super_twisting_gains`);
:math:`L` is in N m/s, :math:`k_1` in :math:`\sqrt{\mathrm{N\,m/s}}`, :math:`k_2` in N m/s.

Discrete time: the implicit (backward) Euler step of Brogliato, Polyakov &
Efimov (2020), driven by the step's momentum residual :math:`\bar d_k`
(:mod:`nldob.observers.residual`), with :math:`s_k \in \operatorname{Sgn}(e_k)`
set-valued at 0:

.. math::

    e_k + \Delta t\,k_1 |e_k|^{1/2}\operatorname{sgn} e_k + \Delta t^2 k_2 s_k = a_k
    := e_{k-1} + \Delta t(\bar d_k - \sigma_{k-1}), \qquad \sigma_k = \sigma_{k-1} + \Delta t\,k_2 s_k .

Its unique solution in closed form: if :math:`|a_k| \le \Delta t^2 k_2` then
:math:`e_k = 0`, :math:`s_k = a_k/(\Delta t^2 k_2)`; otherwise
:math:`s_k = \operatorname{sgn} a_k`, :math:`e_k = s_k x^2` with
:math:`x = 2c/(\Delta t k_1 + \sqrt{\Delta t^2 k_1^2 + 4c})`, :math:`c = |a_k| - \Delta t^2 k_2`.
Chattering bound: :math:`|\sigma_k - \sigma_{k-1}| \le k_2\Delta t` at every step (a slew-rate
limit), and once :math:`e = 0` is reached with :math:`|\bar d_k - \bar d_{k-1}| \le k_2 \Delta t` it
stays there with :math:`\sigma_k = \bar d_k` exactly: no chattering (unlike explicit Euler,
whose :math:`\sigma` oscillates by :math:`O(k_2\Delta t)`), stable at every step.

The compiled backend (``backend=``, :mod:`nldob.observers.backends`) runs the steps in C++: the terms,
residual and implicit step in ``kernels/src/sliding_mode.cpp``, one call
for ``update`` and for a block (any step lengths).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError, NonFiniteError
from nldob.model import RobotModel
from nldob.observers import backends
from nldob.observers.momentum import has_mimic_joints
from nldob.observers.residual import ResidualObserver, check_terms
from nldob.observers.spec import ObserverSpec, Parameter
from nldob.timing import VelocityScheme
from nldob.typing import ArrayLike, Backend, Discretization, Matrix, OnUnstable, Vector

#: The Moreno-Osorio factors: k1 = 1.5 sqrt(L), k2 = 1.1 L.
K1_FACTOR, K2_FACTOR = 1.5, 1.1


def super_twisting_gains(rate_bound: float) -> tuple[float, float]:
    r"""The gains :math:`k_1 = 1.5\sqrt L`, :math:`k_2 = 1.1 L` for disturbances with :math:`|\dot d| \le L` (N m/s)."""
    bound = _checks.positive("rate_bound", rate_bound)
    return K1_FACTOR * math.sqrt(bound), K2_FACTOR * bound


def super_twisting_step(
    error: Vector, sigma: Vector, target: Vector, dt: float, k1: Vector, k2: Vector
) -> tuple[Vector, Vector]:
    """The implicit step (module docstring): (e_k, sigma_k) from (e_{k-1}, sigma_{k-1}) and the residual."""
    a = error + dt * (target - sigma)
    size = np.abs(a)
    floor = dt * dt * k2
    inside = size <= floor
    excess = np.where(inside, 0.0, size - floor)
    root = 2.0 * excess / (dt * k1 + np.sqrt((dt * k1) ** 2 + 4.0 * excess))
    sign = np.sign(a)
    new_error = np.where(inside, 0.0, sign * root * root)
    switch = np.where(inside, a / floor, sign)
    return new_error, sigma + dt * k2 * switch


class SlidingModeObserver(ResidualObserver):
    """Super-twisting momentum observer; the estimate is the integral term sigma.

    Its gains come from exactly one of: ``rate_bound`` (:func:`super_twisting_gains`), ``k1`` with ``k2``,
    or ``bandwidth_hz`` with ``amplitude`` (the bound ``2 pi bandwidth_hz amplitude`` on ``|d'|`` of a sine of
    that amplitude and frequency: followed without slew limiting).

    Args:
        robot: The robot model.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        rate_bound: The bound L on ``|d'|`` (N m/s), a scalar or one value per coordinate.
        k1: The root gain in sqrt(N m/s), a scalar or one value per coordinate.
        k2: The integral gain in N m/s (above the bound on ``|d'|``), likewise.
        bandwidth_hz: The frequency in Hz of the fastest sine of ``amplitude`` to follow.
        amplitude: With ``bandwidth_hz``: that sine's amplitude (N m).
        discretization: ``"backward_euler"``, its one (implicit: stable at every step).
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: Accepted for the common shape; the implicit step is stable at every step.
        velocity: How ``v`` was obtained (:mod:`nldob.timing`), as for the other observers.
        backend: Which kernels run the steps (:mod:`nldob.observers.backends`): ``"auto"`` (default: the
            compiled ones of ``pip install ./kernels`` when usable, else Python), ``"python"`` or
            ``"compiled"`` (not for a model with mimic joints). The compiled terms differ from Python's in
            the last bits, so the estimates do (``tests/test_kernels_family.py``); ``update`` and a block
            run still agree bit for bit on either backend.
    """

    #: What a step replaces, restored after a rejected call: the super-twisting states too.
    HISTORY = (*ResidualObserver.HISTORY, "_error", "_sigma")

    def __init__(
        self,
        robot: RobotModel,
        dt: float = 1e-3,
        *,
        rate_bound: ArrayLike | None = None,
        k1: ArrayLike | None = None,
        k2: ArrayLike | None = None,
        bandwidth_hz: float | None = None,
        amplitude: ArrayLike | None = None,
        discretization: Discretization = "backward_euler",
        limit: ArrayLike | None = None,
        on_unstable: OnUnstable = "raise",
        velocity: VelocityScheme = "sampled",
        backend: Backend = "auto",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        compiled = backends.resolve(backend, compiled=not has_mimic_joints(robot))
        super().__init__(robot, dt, limit, discretization, ("backward_euler",), on_unstable, velocity, compiled)
        given = [name for name, value in (("rate_bound", rate_bound), ("k1", k1), ("k2", k2)) if value is not None]
        if bandwidth_hz is not None:
            given.append("bandwidth_hz")
            if amplitude is None:
                raise InvalidParameterError("SlidingModeObserver needs amplitude= (N m) with bandwidth_hz=")
            rate_bound = _from_bandwidth(
                robot, _checks.positive("bandwidth_hz", bandwidth_hz), self._dt, {"amplitude": amplitude}
            )["rate_bound"]
        elif amplitude is not None:
            raise InvalidParameterError("SlidingModeObserver takes amplitude= only with bandwidth_hz=")
        if given not in (["rate_bound"], ["bandwidth_hz"], ["k1", "k2"]):
            raise InvalidParameterError(
                "SlidingModeObserver needs exactly one of rate_bound=, k1= with k2=, bandwidth_hz= with amplitude=; "
                f"got {', '.join(given) or 'none'}"
            )
        if rate_bound is not None:
            bound = _checks.positive_vector("rate_bound", rate_bound, robot.nv)
            k1, k2 = K1_FACTOR * np.sqrt(bound), K2_FACTOR * bound
        self._k1 = _checks.positive_vector("k1", k1, robot.nv)  # type: ignore[arg-type]  # given, or from the bound
        self._k2 = _checks.positive_vector("k2", k2, robot.nv)  # type: ignore[arg-type]
        self._error = np.zeros(robot.nv)  # e = p - p_hat
        self._sigma = np.zeros(robot.nv)
        self._backend = "python" if compiled is None else "compiled"
        self._kernel: Any = None
        if compiled is not None:
            self._kernel = compiled.SlidingMode(self._model, self._terms.data, self._k1, self._k2)

    @property
    def backend(self) -> str:
        """The kernels that run the steps: ``"compiled"`` or ``"python"`` (what ``backend="auto"`` chose)."""
        return self._backend

    @property
    def k1(self) -> Vector:
        """The root gain per coordinate."""
        return self._k1

    @property
    def k2(self) -> Vector:
        """The integral gain per coordinate (its slew-rate limit, N m/s)."""
        return self._k2

    def __repr__(self) -> str:
        """Gains and step."""
        return f"SlidingModeObserver({self.robot.name!r}, dt={self.dt:g}, k1={self._k1[0]:g}, k2={self._k2[0]:g})"

    def _reset_filter(self, estimate: Vector) -> None:
        """Sliding at the estimate: e = 0, sigma = d0."""
        self._error = np.zeros(self.robot.nv)
        self._sigma = estimate.copy()

    def _filtered(self, dt: float, steps: Iterable[tuple[Vector, Vector | None]]) -> Vector:
        error, sigma = self._error, self._sigma
        k1, k2 = self._k1, self._k2
        for target, out in steps:
            error, sigma = super_twisting_step(error, sigma, target, dt, k1, k2)
            if out is not None:
                out[:] = sigma
        self._error, self._sigma = error, sigma
        estimate: Vector = sigma.copy()
        return estimate

    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        if self._kernel is None:
            return super()._step(previous, q, v, dt)
        estimate = np.empty(self.robot.nv)
        self._run(q[np.newaxis], v[np.newaxis], previous[2][np.newaxis], np.full(1, dt), estimate[np.newaxis], None)
        return estimate

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        """The compiled kernel over the block, any step lengths (sample 0 as :meth:`_start`); Python: the family's."""
        if self._kernel is None:
            super()._advance(Q, V, paired, steps, out, row)
            return
        Q, V, paired, steps, out, row = self._start_block(Q, V, paired, steps, out, row)
        if steps.size:
            self._run(Q, V, paired, steps, out, row)

    def _run(self, Q: Matrix, V: Matrix, T: Matrix, steps: Vector, out: Matrix, row: int | None) -> None:
        """The compiled steps from the current state; the state replaced (never written into), or the call refused.

        A row whose terms are not finite stops the kernel: :func:`~nldob.observers.residual.check_terms` names it.
        """
        nv = self.robot.nv
        momentum, balance, error, sigma = np.empty(nv), np.empty(nv), np.empty(nv), np.empty(nv)
        friction = self._terms.robot.friction_unchecked(V)
        done = self._kernel.run(
            self._momentum, self._balance, self._error, self._sigma, Q, V, friction, T, steps, out,
            momentum, balance, error, sigma,
        )  # fmt: skip
        if done < Q.shape[0]:
            where = "this sample" if row is None else f"row {row + done}"
            check_terms(*self._terms.at(Q[done], V[done]), V[done], where)
            raise NonFiniteError(f"the momentum terms of {where} are not finite")  # check_terms raised already
        self._momentum, self._balance, self._error, self._sigma = momentum, balance, error, sigma


def _from_bandwidth(robot: RobotModel, bandwidth_hz: float, dt: float, parameters: Mapping[str, Any]) -> dict[str, Any]:
    r"""The rate bound :math:`L = 2\pi f A` of a sine of amplitude :math:`A` (``amplitude``) at :math:`f` Hz."""
    if parameters.get("amplitude") is None:
        raise InvalidParameterError("the sliding_mode observer needs amplitude= (N m) to map a bandwidth to its gains")
    amplitude = _checks.positive_vector("amplitude", parameters["amplitude"], robot.nv)
    return {"rate_bound": 2.0 * math.pi * bandwidth_hz * amplitude}


SPEC = ObserverSpec(
    name="sliding_mode",
    cls=SlidingModeObserver,
    parameters=(
        Parameter("rate_bound", "N m/s", "the bound L on |d'| the gains follow (k1 = 1.5 sqrt L, k2 = 1.1 L)"),
        Parameter("k1", "sqrt(N m/s)", "the root gain (instead of rate_bound, with k2)", None),
        Parameter("k2", "N m/s", "the integral gain, its slew-rate limit (instead of rate_bound, with k1)", None),
        Parameter(
            "amplitude",
            "N m",
            "with bandwidth_hz: the amplitude of the fastest sine to follow",
            None,
            with_bandwidth=True,
        ),
        backends.PARAMETER,
    ),
    discretizations=("backward_euler",),
    from_bandwidth=_from_bandwidth,
    cutoffs=None,
    disturbance="`|ḋ| ≤ L`",
    summary="super-twisting: `σ = d` after a finite time",
    block_kernel=True,
    contact=False,
    needs_gain=False,
)

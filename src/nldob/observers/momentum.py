r"""Generalized-momentum observer (De Luca & Mattone 2003; Haddadin et al. 2017).

The industry baseline that Franka and KUKA controllers expose. With the
generalized momentum :math:`p = D(q)\,\dot q` and the Christoffel-form
Coriolis matrix (:math:`\dot D = C + C^\top`),

.. math::

    \dot p = \tau + d - F(\dot q) + C^\top(q,\dot q)\,\dot q - G(q),

and the residual :math:`r = K\big(p(t) - p(0) - \int_0^t (\tau - F + C^\top\dot q - G + r)\,ds\big)`
obeys :math:`\dot r = K (d - r)`: a first-order low-pass of the external torque
with the same cut-off :math:`K` (rad/s) in every joint, whatever the inertia.

Discrete time: :mod:`nldob.observers.momentum_steps` holds the step (the
second-order momentum residual of each step and its filter, one gain per
discretization: ``"exact"``, the default, ``"backward_euler"`` and ``"euler"``). The compiled
backend (``backend=``, :mod:`nldob.observers.backends`) runs the same step in C++ for every
discretization, its terms from one O(n) recursion (``kernels/src/momentum.cpp``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from types import ModuleType
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import StabilityError
from nldob.model import RobotModel
from nldob.observers import backends, samples
from nldob.observers.base import SAMPLE_PATH, UNKEPT, SteppedObserver, steppable
from nldob.observers.momentum_steps import (
    DISCRETIZATIONS,
    filter_gain,
    filtered,
    residual,
    step_residuals,
)
from nldob.observers.residual import ResidualObserver, check_terms
from nldob.observers.spec import ObserverSpec, Parameter, gain_or_bandwidth
from nldob.timing import VelocityScheme
from nldob.typing import ArrayLike, Backend, Discretization, Matrix, OnUnstable, Vector


class MomentumObserver(SteppedObserver, ResidualObserver):
    """Generalized-momentum residual observer.

    Args:
        robot: The robot model.
        dt: Sample period in seconds (per-step values may be passed to ``update``).
        gain: The cut-off K in rad/s, a scalar or one value per coordinate.
        bandwidth_hz: Instead of ``gain``: the cut-off in Hz (K = 2 pi bandwidth_hz in every joint).
        discretization: ``"exact"`` (default), ``"backward_euler"`` or ``"euler"``.
        limit: Optional output saturation, a scalar or one value per coordinate.
        on_unstable: With ``"euler"``: ``"raise"`` (default) or ``"warn"`` when
            ``K * dt >= 2``.
        velocity: How ``v`` was obtained: ``"sampled"`` (default: measured at the sample), ``"backward_difference"``
            ((q_k - q_{k-1}) / dt) or ``"central_difference"`` ((q_{k+1} - q_{k-1}) / 2 dt); each step is then paired
            with the torque that matches it (:mod:`nldob.timing`), not tau_{k-1} alone.
        backend: Which kernels run the steps (:mod:`nldob.observers.backends`): ``"auto"`` (default: the
            compiled ones of ``pip install ./kernels`` when usable, else Python), ``"python"`` or
            ``"compiled"``, for every discretization (not for a model with mimic joints). The compiled
            kernel computes p and beta in one O(n) pass (``kernels/src/momentum.cpp``): the same math,
            other roundings, so the estimates differ from Python's in the last bits
            (``tests/test_kernels_momentum.py``); ``update`` and a block run still agree bit for bit on
            either backend. With sampled velocities on a robot without unit blocks, ``update`` is one C++
            call (:func:`_stepper`).
    """

    def __init__(
        self,
        robot: RobotModel,
        dt: float = 1e-3,
        *,
        gain: ArrayLike | None = None,
        bandwidth_hz: float | None = None,
        discretization: Discretization = "exact",
        limit: ArrayLike | None = None,
        on_unstable: OnUnstable = "raise",
        velocity: VelocityScheme = "sampled",
        backend: Backend = "auto",
    ) -> None:
        """Create the observer; see the class docstring for the arguments."""
        compiled = backends.resolve(backend, compiled=not has_mimic_joints(robot))
        super().__init__(robot, dt, limit, discretization, DISCRETIZATIONS, on_unstable, velocity, compiled)
        self._backend = "python" if compiled is None else "compiled"
        self._kernel = self._terms.kernel
        mapped = gain_or_bandwidth(
            type(self).__name__, "gain", gain, bandwidth_hz, lambda hz: rate_gain(robot, hz, self._dt, {})["gain"]
        )
        self._gain = _checks.positive_vector("gain", mapped, robot.nv)
        self._filter_dt = math.nan  # the step the cached filter gain is for
        self._filter, self._keep = np.zeros(robot.nv), np.ones(robot.nv)  # g and 1 - g for the cached step
        self._step_vector = np.full(robot.nv, self._dt)
        self._filter_for(self._dt)  # forward Euler's bound is checked now
        self._stepper = _stepper(self, compiled)

    @property
    def backend(self) -> str:
        """The kernels that run the steps: ``"compiled"`` or ``"python"`` (what ``backend="auto"`` chose)."""
        return self._backend

    @property
    def gain(self) -> Vector:
        """The per-coordinate cut-off K (rad/s); may be reassigned (a scalar or one value per coordinate)."""
        return self._gain

    @gain.setter
    def gain(self, value: ArrayLike) -> None:
        previous, self._gain = self._gain, _checks.positive_vector("gain", value, self.robot.nv)
        self._parameters_changed()
        try:
            self._filter_for(self._dt)  # forward Euler's bound is checked now, as in the constructor
        except StabilityError:
            self._gain = previous  # a refused gain changes nothing
            self._parameters_changed()
            raise

    def __repr__(self) -> str:
        """Gain, step and discretization."""
        gain = f"{self.gain[0]:g}" if np.all(self.gain == self.gain[0]) else np.array2string(self.gain)
        return (
            f"MomentumObserver({self.robot.name!r}, gain={gain}, dt={self.dt:g}, "
            f"discretization={self.discretization!r})"
        )

    def _parameters_changed(self) -> None:
        """Forget the filter gain cached for a step: it derives from the gain (and checks forward Euler's bound)."""
        self._filter_dt = math.nan

    def _filter_for(self, dt: float) -> tuple[Vector, Vector, Vector]:
        """The filter gain g for a step ``dt``, 1 - g, and ``dt`` as a vector (cached for the last step seen)."""
        if dt != self._filter_dt:
            self._filter = filter_gain(self._discretization, self._gain, dt, self._on_unstable)
            self._keep = 1.0 - self._filter
            self._step_vector = np.full(self.robot.nv, dt)
            self._filter_dt = dt
        return self._filter, self._keep, self._step_vector

    def _reset_filter(self, estimate: Vector) -> None:
        """The first-order filter's state is its output: nothing else to set."""

    def _filtered(self, dt: float, steps: Iterable[tuple[Vector, Vector | None]]) -> Vector:
        """The first-order low-pass over residuals of one step length (the family's interface)."""
        gain, keep, _ = self._filter_for(dt)
        return filtered(self._state, ((gain * target, keep, out) for target, out in steps))

    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        if dt == self._filter_dt:
            gain, keep, step = self._filter, self._keep, self._step_vector
        else:
            gain, keep, step = self._filter_for(dt)
        if self._kernel is not None:  # the block run's kernel, one step
            nv = self.robot.nv
            estimate, momentum, balance = np.empty(nv), np.empty(nv), np.empty(nv)
            friction = self._terms.robot.friction_unchecked(v)
            self._kernel.run(
                self._momentum, self._balance, self._state, q, v, friction, previous[2], step[:1], gain, keep,
                estimate, momentum, balance,
            )  # fmt: skip
            self._momentum, self._balance = momentum, balance
            return estimate
        momentum, balance = self._terms.at(q, v)
        target = residual(self._momentum, momentum, self._balance, balance, previous[2], step, self._half)
        self._momentum, self._balance = momentum, balance
        return filtered(self._state, ((gain * target, keep, None),))

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        r"""The same steps for a block, any step lengths.

        :math:`p` and :math:`\beta` (:meth:`~MomentumTerms.rows`), the residuals and
        the filter gains are computed for the block; the filter runs per sample. The compiled kernel
        (:meth:`_run`) computes p, beta and the filter sample by sample.
        """
        if self._kernel is not None:
            self._run(Q, V, paired, steps, out, row)
            return
        momentum, balance = self._terms.rows(Q, V, self._batched_rnea)
        before: tuple[Vector, Vector] | None = (self._momentum, self._balance)
        state = self._state
        if self._previous is None:  # row 0 is sample 0: the steps are those into rows 1 ..
            check_terms(momentum[0], balance[0], V[0], f"row {row}")
            out[0] = state = self._initial
            before, paired, steps, out = None, paired[1:], steps[1:], out[1:]
        if steps.size and (steps == steps[0]).all():  # the cached gain (forward Euler's bound may raise: no change yet)
            gain, keep, _ = self._filter_for(float(steps[0]))
            keeps: Iterable[Vector] = itertools.repeat(keep)
        else:
            gain = filter_gain(self._discretization, self._gain, steps[:, np.newaxis], self._on_unstable)
            keeps = 1.0 - gain
        driven = gain * step_residuals(momentum, balance, before, paired, steps, self._half)
        filtered(state, zip(driven, keeps, out))
        self._momentum, self._balance = momentum[-1].copy(), balance[-1].copy()

    def _run(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        """:meth:`_advance` by the compiled kernel: the filter gains of the steps, then its loop over them."""
        momentum, balance, state = self._momentum, self._balance, self._state
        if self._previous is None:  # row 0 is sample 0: the steps are those into rows 1 ..
            momentum, balance = self._terms.at(Q[0], V[0])
            check_terms(momentum, balance, V[0], f"row {row}")
            out[0] = state = self._initial
            Q, V, paired, steps, out = Q[1:], V[1:], paired[1:], steps[1:], out[1:]
        if steps.size:
            gain, keep = self._gains(steps)
            last = np.empty(self.robot.nv), np.empty(self.robot.nv)
            friction = self._terms.robot.friction_unchecked(V)
            self._kernel.run(momentum, balance, state, Q, V, friction, paired, steps, gain, keep, out, *last)
            momentum, balance = last
        self._momentum, self._balance = momentum, balance

    def _gains(self, steps: Vector) -> tuple[Vector | Matrix, Vector | Matrix]:
        """The filter gain and 1 - gain of each step: the cached ones if all are equal, else a row per step."""
        if (steps == steps[0]).all():  # forward Euler's bound may raise: nothing changed yet
            gain, keep, _ = self._filter_for(float(steps[0]))
            return gain, keep
        gains = filter_gain(self._discretization, self._gain, steps[:, np.newaxis], self._on_unstable)
        return gains, 1.0 - gains


def _stepper(observer: MomentumObserver, compiled: ModuleType | None) -> Any:
    """The compiled per-sample update (``nldob_kernels.MomentumStepper``) where it applies, else ``None``.

    Every discretization with sampled velocities on a robot without unit blocks takes the sample in C++
    (``kernels/src/momentum.cpp``, which reads and replaces this observer's attributes: one state); a step
    of a new length gets its filter gain from :meth:`MomentumObserver._filter_for`, and forward Euler's past
    its bound (``K dt >= 2``) goes to Python, which raises or warns. Derived velocities, unit blocks and a
    subclass overriding a method of the sample's path (its own step or filter) run the Python path.
    """
    make = getattr(compiled, "MomentumStepper", None)  # None: no kernels, or a build without it
    if make is None or not steppable(observer, MomentumObserver, _SAMPLE_PATH):
        return None
    euler = observer.discretization == "euler"
    return make(observer._kernel, observer.robot, UNKEPT, samples.SAME_STEP, euler)


#: The methods a sample of ``update`` passes through in Python: the base's and the filter's.
_SAMPLE_PATH = (*SAMPLE_PATH, "_filter_for", "_filtered", "_reset_filter")


def has_mimic_joints(robot: RobotModel) -> bool:
    """Whether the model has a mimic joint: the compiled kernel's recursion does not model one (Python runs).

    ``False`` for anything but a :class:`~nldob.model.RobotModel`, which the constructor then refuses.
    """
    return isinstance(robot, RobotModel) and any("Mimic" in joint.shortname() for joint in robot.model.joints)


def rate_gain(robot: RobotModel, bandwidth_hz: float, dt: float, parameters: Mapping[str, Any]) -> dict[str, Any]:
    r"""A rate observer's gain for a bandwidth: :math:`K = 2\pi f` (the same cut-off in every joint)."""
    return {"gain": 2.0 * math.pi * bandwidth_hz}


def rate_cutoffs(robot: RobotModel, keywords: Mapping[str, Any]) -> tuple[float, float]:
    r"""The cut-offs :math:`K/2\pi` in Hz of a rate observer's gain, slowest and fastest joint."""
    rates = np.atleast_1d(np.asarray(keywords["gain"], dtype=np.float64)) / (2.0 * math.pi)
    return float(rates.min()), float(rates.max())


SPEC = ObserverSpec(
    name="momentum",
    cls=MomentumObserver,
    parameters=(
        Parameter("gain", "1/s", "the cut-off K of the residual's first-order low-pass, in every joint"),
        backends.PARAMETER,
    ),
    discretizations=DISCRETIZATIONS,
    from_bandwidth=rate_gain,
    cutoffs=rate_cutoffs,
    disturbance="constant",
    summary="`ω/(s+ω) d` in every joint",
    block_kernel=True,
    contact=True,
    needs_gain=True,
)

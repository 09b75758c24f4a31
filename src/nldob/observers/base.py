r"""The interface every observer shares: ``reset``, ``update``, ``apply`` and ``estimate``.

Timing convention. Sample :math:`k` provides :math:`q_k, \dot q_k` and the
torque :math:`\tau_k` that is applied from sample :math:`k` until sample
:math:`k+1`. ``update(q_k, v_k, tau_k)`` returns the estimate at sample
:math:`k`; it may use everything up to :math:`\dot q_k` and the torques up to
:math:`\tau_{k-1}`, so :math:`\tau_k` only enters the next update. The first
update after :meth:`Observer.reset` returns the initial estimate (zero unless
given). ``estimate`` row :math:`k` equals the :math:`k`-th ``update``, bit for bit.

In a control loop the torque of sample :math:`k` is computed from the
estimate of sample :math:`k`: call ``update(q_k, v_k)`` without it, then
``apply(tau_k)`` with the torque actually applied (after saturation) before
the next update; ``apply`` may also replace a ``tau`` given too early.

Checks. Float64 arrays of the right shape are accepted after attribute tests
and one finiteness test: of the sum of all their entries in Python floats for
small robots, of :math:`q\cdot q + \dot q\cdot\dot q + \tau\cdot\tau` for
larger ones (whichever is cheaper). A NaN or infinity anywhere makes either
non-finite, without a numpy warning (Python float arithmetic never warns, and
squares cannot cancel); an overflow of huge finite values falls back to the
full element-wise check. Anything else goes through the full checks, which
raise the library's error naming the bad entry. Nothing is changed before the
checks pass.

Adding an observer. The math of one step lives in a *kernel*: a function or
small class that advances the estimate by one step from precomputed terms
(``ndob_steps`` and ``momentum_steps`` hold the two observers' kernels, one per
discretization). An observer is a subclass of :class:`Observer` in its own
module that

- checks its parameters in ``__init__`` (the base checks ``robot``, ``dt``, ``limit``,
  ``discretization`` and ``on_unstable``);
- implements :meth:`Observer._start` (sample 0) and :meth:`Observer._step`
  (one step, calling its kernel), and :meth:`Observer._remember` if it keeps
  other things of a sample than the base's copies of :math:`q, \dot q, \tau`;
- may override :meth:`Observer._advance` to batch a block of samples (what
  :meth:`Observer.update_block` and ``estimate`` run, with a step length per
  sample): compute the terms that do not depend on the estimate for the block
  and hand them to the same kernel function as ``_step`` does, so that a block
  equals the updates by construction;
- lists in ``HISTORY`` the attributes of its own that a step replaces (never
  writes into), so that a rejected call can restore them (:meth:`Observer._history`).

An observer with one discretization keeps its kernel at the top of its module;
one with several keeps them in a ``<name>_steps`` module beside it. The timing
convention is the base's: :meth:`Observer._step` receives what
:meth:`Observer._remember` kept of sample k-1, whose torque acts over the step
(:meth:`Observer.apply` replaces it), and a block pairs step k with row k-1 of
``TAU`` likewise (:meth:`Observer._paired`, derived velocities' matched torque included).
"""

from __future__ import annotations

import math
import operator
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import InvalidParameterError, NonFiniteError
from nldob.model import RobotModel
from nldob.observers import samples
from nldob.timing import TORQUE_WEIGHTS, VELOCITY_SCHEMES, VelocityScheme
from nldob.typing import ArrayLike, Discretization, Matrix, OnUnstable, Vector

#: Samples per block of a batch ``estimate``'s temporaries (bounded memory beside the output).
BLOCK = 1024
#: What :meth:`Observer._remember` keeps of q_k and v_k for an observer that needs neither (only tau_k).
UNKEPT = np.empty(0)
#: The methods a sample of ``update`` passes through in Python: what a compiled stepper does instead of them.
SAMPLE_PATH = ("_update_one", "_take", "_start", "_step", "_remember", "_output", "_history", "_restore")
#: Threads of Pinocchio's batched calls: 2 were measured no faster on a shared 2-core machine.
THREADS = 1


class Observer(ABC):
    """Base class of the external-torque observers.

    An observer is not thread-safe: it holds the state of one stream of
    samples and a Pinocchio ``Data`` it writes into, so two threads calling
    :meth:`update` on one observer interleave their samples. Use one observer
    per thread or a lock around each ``update``/``apply``. Observers of one
    ``RobotModel`` have their own ``Data`` and may run in parallel while no
    thread changes the robot's friction or calls its methods (which use the
    robot's ``Data``). A lock inside would cost every caller at control rate
    and still not order the threads' samples. A call that raises leaves the
    observer exactly as before it (:meth:`_history`).

    Attributes:
        robot: The robot model whose dynamics the observer inverts.
        limit: Output saturation per coordinate (``None``: no limit).
    """

    robot: RobotModel
    limit: Vector | None

    def __init__(
        self,
        robot: RobotModel,
        dt: float,
        limit: ArrayLike | None,
        discretization: Discretization,
        discretizations: tuple[Discretization, ...],
        on_unstable: OnUnstable,
        velocity: VelocityScheme = "sampled",
    ) -> None:
        """Check the common parameters (``discretization`` among the subclass's ``discretizations``)."""
        if not isinstance(robot, RobotModel):
            raise TypeError(f"robot must be a RobotModel from nldob.load_robot, got {type(robot).__name__}")
        self.robot = robot
        self._dt = _checks.positive("dt", dt)
        self.limit = None if limit is None else _checks.positive_vector("limit", limit, robot.nv)
        self._discretization: Discretization = _checks.choice("discretization", discretization, discretizations)  # type: ignore[assignment]
        self._on_unstable: OnUnstable = _checks.choice("on_unstable", on_unstable, _ON_UNSTABLE)  # type: ignore[assignment]
        self._velocity: VelocityScheme = _checks.choice("velocity", velocity, VELOCITY_SCHEMES)  # type: ignore[assignment]
        self._weights = TORQUE_WEIGHTS[self._velocity]
        self._tau_before: Vector | None = None  # derived velocities: the raw torque of sample k-2 at update k
        self._model = robot.model
        self._data = robot.model.createData()  # never shared with the robot or another observer
        self._state: Vector = np.zeros(robot.nv)
        self._initial: Vector = np.zeros(robot.nv)
        self._previous: tuple[Vector, Vector, Vector] | None = None
        self._pending = False  # update(q, v) without tau: apply(tau) must come before the next update
        self._no_torque = np.zeros(robot.nv)  # stands for the torque apply() will give
        self._pools: dict[int, pin.ModelPool] = {}  # for batched Pinocchio calls, by id of a model this object owns
        self._q_shape = (robot.nq,)
        self._v_shape = (robot.nv,)
        self._few = robot.nq + 2 * robot.nv <= _FEW  # sum the entries in Python floats, else numpy dot products
        self._normalizes = bool(robot.unit_blocks)  # quaternions or (cos, sin) pairs to normalize

    # ------------------------------------------------------------- interface
    @property
    def dt(self) -> float:
        """The default sample period in seconds (may be reassigned; checked)."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self._dt = _checks.positive("dt", value)
        self._parameters_changed()

    @property
    def discretization(self) -> Discretization:
        """The discretization of the observer's filter."""
        return self._discretization

    @property
    def velocity(self) -> VelocityScheme:
        """How the velocities were obtained; it sets the torque each step is paired with (:mod:`nldob.timing`)."""
        return self._velocity

    @property
    def on_unstable(self) -> OnUnstable:
        """What a forward-Euler step does past its stability bound: ``"raise"`` or ``"warn"`` (may be reassigned)."""
        return self._on_unstable

    @on_unstable.setter
    def on_unstable(self, value: OnUnstable) -> None:
        self._on_unstable = _checks.choice("on_unstable", value, _ON_UNSTABLE)  # type: ignore[assignment]
        self._parameters_changed()

    @property
    def value(self) -> Vector:
        """The current estimate (after output saturation), a copy."""
        return self._output(self._state)

    def reset(self, q: ArrayLike | None = None, v: ArrayLike | None = None, d0: ArrayLike | None = None) -> None:
        """Forget the past: the next ``update`` is sample 0 and returns ``d0``.

        Args:
            q: Optional configuration at sample 0, checked against the robot
                (so a log of another robot fails here, not later).
            v: Optional velocity at sample 0, checked likewise.
            d0: Initial estimate (nv,); zero if not given.
        """
        if q is not None:
            self.robot.configuration(q)
        if v is not None:
            self.robot.velocity(v)
        self._initial = np.zeros(self.robot.nv) if d0 is None else _checks.vector("d0", d0, self.robot.nv).copy()
        self._state = self._initial.copy()
        self._previous = None
        self._pending = False
        self._tau_before = None

    def update(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike | None = None, dt: float | None = None) -> Vector:
        """Take sample k and return the estimate at sample k, (nv,).

        Args:
            q: Configuration at sample k (``nq``, or ``nv`` joint angles).
            v: Joint velocity at sample k (``nv``).
            tau: Torque applied from sample k until sample k+1 (``nv``); it
                enters the next update. In a control loop whose torque depends
                on this estimate, leave it out and call :meth:`apply` with the
                torque actually applied before the next update.
            dt: Time since the previous sample, if not the observer's ``dt``.

        Returns:
            The external-torque estimate at sample k (saturated to ``limit``).

        Raises:
            InvalidParameterError: The previous ``update`` had no ``tau`` and
                :meth:`apply` was not called since.
        """
        if self._pending:
            raise InvalidParameterError(_PENDING)
        if tau is None:
            if self._weights[2]:
                raise InvalidParameterError(
                    "velocity='central_difference' pairs the step to sample k with tau_k: give tau to update() "
                    "(a central-difference velocity at sample k needs q_{k+1}: that update runs a sample late anyway)"
                )
            estimate = self.update(q, v, self._no_torque, dt)
            self._pending = True
            return estimate
        if self._velocity != "sampled":
            return self._update_derived(q, v, tau, dt)
        return self._update_one(q, v, tau, dt)

    def _update_one(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike, dt: float | None) -> Vector:
        """Check one sample (cheaply for float64 arrays of the right shapes) and take it."""
        if (
            type(q) is _ndarray
            and type(v) is _ndarray
            and type(tau) is _ndarray
            and _F64 is q.dtype is v.dtype is tau.dtype
            and q.shape == self._q_shape
            and v.shape == tau.shape == self._v_shape
            and (
                math.isfinite(sum(q.tolist(), sum(v.tolist(), sum(tau.tolist()))))
                if self._few
                else math.isfinite(q.dot(q) + v.dot(v) + tau.dot(tau))
            )
        ):
            config, velocity, torque = self.robot.normalized(q) if self._normalizes else q, v, tau
        else:
            config = self.robot.configuration(q)
            velocity = self.robot.velocity(v)
            torque = self.robot.velocity(tau, name="tau")
        return self._take(config, velocity, torque, self._dt if dt is None else samples.nominal(dt, self._dt))

    def _update_derived(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike, dt: float | None) -> Vector:
        r"""``update`` for derived velocities: the step to sample k takes the matched torque of sample k-1.

        That is :math:`w_-\tau_{k-2} + w_0\tau_{k-1} + w_+\tau_k` (weights of
        :data:`nldob.timing.TORQUE_WEIGHTS`, :math:`\tau_{-1} = \tau_0`), the expression
        :func:`nldob.timing.matched_torque` evaluates for a batch, so ``estimate`` still equals the updates.
        """
        torque = self.robot.velocity(tau, name="tau")
        previous = self._previous
        if previous is None:
            estimate = self._update_one(q, v, torque, dt)
            self._tau_before = None  # tau_{-1} = tau_0, whatever apply() makes of tau_0
            return estimate
        before, here, after = self._weights
        raw = previous[2]
        earlier = raw if self._tau_before is None else self._tau_before  # None at the step from sample 0
        self._previous = (previous[0], previous[1], before * earlier + here * raw + after * torque)
        try:
            estimate = self._update_one(q, v, torque, dt)
        except BaseException:
            self._previous = previous  # a rejected sample changes nothing
            raise
        self._tau_before = raw
        return estimate

    def update_block(self, Q: ArrayLike, V: ArrayLike, TAU: ArrayLike, dt: ArrayLike | None = None) -> Matrix:
        """Take a block of m samples, continuing from the observer's state; the estimates (m, nv).

        This is what a pipeline calls chunk after chunk: row k equals the k-th call
        ``update(Q[k], V[k], TAU[k], dt=dt[k])`` bit for bit, and the observer is
        left as after those m updates (``update`` and ``update_block`` may follow
        each other in any order, derived velocities' matched torque included).

        Args:
            Q: Configurations (m, nq), or joint angles (m, nv) where accepted.
            V: Velocities (m, nv).
            TAU: Applied torques (m, nv); row k acts from sample k to k+1.
            dt: ``None`` (the observer's ``dt`` for every step), one step for
                all, or the steps (m,): ``dt[k]`` is the time from the sample
                before row k to row k (``dt[0]`` is unused, and not checked,
                when no sample was taken since the last reset).

        Returns:
            Estimates (m, nv), saturated to ``limit`` like :meth:`update`'s.

        Raises:
            InvalidParameterError: The previous ``update`` had no ``tau`` and
                :meth:`apply` was not called since, or a step is not positive.
            NonFiniteError: A non-finite input, or an estimate that overflows
                (naming its row). A call that raises leaves the observer as before it.
        """
        if self._pending:
            raise InvalidParameterError(_PENDING)
        configs, velocities, raw = samples.checked(self.robot, Q, V, TAU)
        steps = samples.block_steps(dt, self._dt, configs.shape[0], stepped_to=self._previous is not None)
        history = self._history()
        try:
            return self._block(configs, velocities, raw, steps)
        except BaseException:
            self._restore(history)
            raise

    def apply(self, tau: ArrayLike) -> None:
        """Record ``tau`` as the torque applied from the last sample until the next one.

        It replaces the ``tau`` given to the last :meth:`update` (or supplies the
        one left out): pass what the actuators really applied, after saturation
        or a safety clamp. Observers need the applied torque of each interval;
        feeding the freshly computed command of the next one is a one-sample
        misalignment that changes closed-loop stability.

        Raises:
            InvalidParameterError: No sample has been taken since the last reset.
            DimensionError, NonFiniteError: ``tau`` is not a finite (nv,) vector.
        """
        torque = self.robot.velocity(tau, name="tau")
        if self._previous is None:
            raise InvalidParameterError("apply(tau) needs a sample first: call update(q, v) before it")
        q, v, _ = self._previous
        self._previous = (q, v, torque.copy())
        self._pending = False

    def estimate(self, Q: ArrayLike, V: ArrayLike, TAU: ArrayLike, t: ArrayLike | None = None) -> Matrix:
        """Run the observer over a whole log, resetting at its first sample.

        Args:
            Q: Configurations (N, nq), or joint angles (N, nv) where accepted.
            V: Velocities (N, nv).
            TAU: Applied torques (N, nv); row k acts from sample k to k+1.
            t: Optional sample times (N,), strictly increasing; the steps then
                come from ``t`` instead of ``dt`` (irregular sampling).

        Returns:
            Estimates (N, nv); row k equals the k-th call of :meth:`update`
            (bit for bit: a batch calls the same kernel), and the observer is
            left as after those N updates.
        """
        configs, velocities, raw = samples.checked(self.robot, Q, V, TAU)
        n = configs.shape[0]
        steps = np.broadcast_to(self._dt, (n,)) if t is None else samples.time_steps(t, n)  # a view: no memory
        history = self._history()
        try:  # a call that raises part-way (an unstable step, an overflow) leaves the observer as before it
            self.reset()
            return self._block(configs, velocities, raw, steps)
        except BaseException:
            self._restore(history)
            raise

    # ------------------------------------------------------- for subclasses
    @abstractmethod
    def _start(self, q: Vector, v: Vector) -> None:
        """Take sample 0 (nothing to step from): ``self._state`` already holds the initial estimate."""

    @abstractmethod
    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        """The estimate at sample k from ``previous`` (what :meth:`_remember` kept of sample k-1) and sample k.

        ``q`` is normalized, everything is checked; ``dt`` is the step from
        sample k-1. Raise only before changing any state.
        """

    def _remember(self, q: Vector, v: Vector, tau: Vector) -> tuple[Vector, Vector, Vector]:
        """What the next step needs of this sample, as arrays the caller cannot change (copies)."""
        return (q.copy(), v.copy(), tau.copy())  # callers may reuse their buffers

    def _block(self, Q: Matrix, V: Matrix, TAU: Matrix, steps: Vector) -> Matrix:
        """The estimates (saturated) of checked samples with raw torques, continuing from the current state.

        :data:`BLOCK` rows at a time (memory: the output plus a block): the
        torque each step is paired with (:meth:`_paired`), then
        :meth:`_advance`, then what ``update`` leaves of the block's last
        sample. The caller restores the observer if this raises.
        """
        n, nv = V.shape
        out = np.empty((n, nv))
        steps = samples.nominal_steps(steps, self._dt)
        for a in range(0, n, BLOCK):
            b = min(a + BLOCK, n)
            previous = self._previous
            paired, tau_before = self._paired(TAU[a:b])
            self._advance(Q[a:b], V[a:b], paired, steps[a:b], out[a:b], a)
            bad = np.flatnonzero(~np.isfinite(out[a:b]).all(axis=1))
            if bad.size:  # a batched kernel's overflow (the per-sample loop raises at the step itself)
                k = int(bad[0])
                q, v = (previous[0], previous[1]) if k == 0 and previous is not None else (Q[a + k - 1], V[a + k - 1])
                raise NonFiniteError(samples.overflow(a + k, (Q[a + k], V[a + k]), (q, v, paired[k])))
            self._state = out[b - 1].copy()
            self._previous = self._remember(Q[b - 1], V[b - 1], TAU[b - 1])
            self._tau_before = tau_before
        return out if self.limit is None else np.clip(out, -self.limit, self.limit, out=out)

    def _paired(self, TAU: Matrix) -> tuple[Matrix, Vector | None]:
        r"""Row k: the torque paired with the step into row k of the block; and ``_tau_before`` after the block.

        :math:`\tau_{k-1}` for sampled velocities; for derived ones the matched torque
        :math:`w_-\tau_{k-2} + w_0\tau_{k-1} + w_+\tau_k` as :meth:`_update_derived`
        forms it (elementwise: the same bits), from the raw torques kept of the
        samples before the block. Row 0 is not used when no sample was taken yet.
        """
        previous = self._previous
        last = TAU[0] if previous is None else previous[2]  # tau_{-1}: the raw torque of the sample before
        if self._velocity == "sampled":
            paired = np.empty_like(TAU)
            paired[0] = last
            paired[1:] = TAU[:-1]
            return paired, None
        earlier = last if previous is None or self._tau_before is None else self._tau_before
        raw = np.concatenate((earlier[np.newaxis], last[np.newaxis], TAU))
        before, here, after = self._weights
        m = TAU.shape[0]
        tau_before = None if previous is None and m == 1 else raw[m].copy()
        matched: Matrix = before * raw[:-2] + here * raw[1:-1] + after * raw[2:]
        return matched, tau_before

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        """Take checked samples into ``out`` (unsaturated), row k stepped with ``paired[k]`` over ``steps[k]``.

        Row 0 starts the run if no sample was taken since the reset. The base
        takes the rows one by one (:meth:`_start`, :meth:`_step`, :meth:`_remember`);
        a subclass that batches the work (what does not depend on the estimate,
        for the whole block) leaves its own state as the steps would; the base
        then sets ``_state`` and ``_previous``. ``row`` is the block's first row
        in the caller's numbering, for messages.
        """
        previous = self._previous
        for k in range(Q.shape[0]):
            if previous is None:
                self._state = self._initial.copy()
                try:
                    self._start(Q[k], V[k])
                except NonFiniteError as error:  # its terms overflowed: say which row
                    raise NonFiniteError(f"row {row + k}: {error}") from None
            else:
                before = (previous[0], previous[1], paired[k])
                try:
                    state = self._step(before, Q[k], V[k], float(steps[k]))
                except NonFiniteError as error:
                    raise NonFiniteError(f"row {row + k}: {error}") from None
                if not math.isfinite(sum(state.tolist())) and not np.isfinite(state).all():
                    raise NonFiniteError(samples.overflow(row + k, (Q[k], V[k]), before))
                self._state = state
            previous = self._remember(Q[k], V[k], paired[k])  # its torque: replaced by the next row's paired one
            out[k] = self._state

    def _start_block(
        self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int
    ) -> tuple[Matrix, Matrix, Matrix, Vector, Matrix, int]:
        """Row 0 as sample 0 (:meth:`_start`) if no sample was taken yet; the rest of the block and its first row.

        For a subclass whose kernel runs a block's steps itself (the compiled ones): it steps on from here.
        """
        if self._previous is not None:
            return Q, V, paired, steps, out, row
        self._state = self._initial.copy()
        try:
            self._start(Q[0], V[0])
        except NonFiniteError as error:  # its terms overflowed: say which row
            raise NonFiniteError(f"row {row}: {error}") from None
        out[0] = self._state
        return Q[1:], V[1:], paired[1:], steps[1:], out[1:], row + 1

    def _take(self, q: Vector, v: Vector, tau: Vector, dt: float, row: int | None = None) -> Vector:
        """One checked sample: start or step, remember it, return the output.

        A step whose estimate is not finite (huge finite inputs overflowing in
        the dynamics) is rejected with :class:`~nldob.exceptions.NonFiniteError`
        and the observer left as before it (:meth:`_history`).
        """
        previous = self._previous
        if previous is None:
            self._state = self._initial.copy()
            self._start(q, v)
        else:
            history = self._history()
            state = self._step(previous, q, v, dt)
            if not math.isfinite(sum(state.tolist())) and not np.isfinite(state).all():  # Python sums never warn
                self._restore(history)
                raise NonFiniteError(samples.overflow(row, (q, v), previous))
            self._state = state
        self._previous = self._remember(q, v, tau)
        return self._output(self._state)

    #: The attributes that hold what the observer has seen; a subclass with more adds its own.
    HISTORY: tuple[str, ...] = ("_state", "_initial", "_previous", "_pending", "_tau_before")

    def _history(self) -> tuple[object, ...]:
        """What the observer has seen, by reference (steps replace these arrays, never write into them).

        :meth:`_restore` puts them back after a rejected call; a subclass whose
        kernel carries more extends both. One ``attrgetter`` call: this runs on
        every update.
        """
        history: tuple[object, ...] = _HISTORY_GETTERS[type(self)](self)
        return history

    def _restore(self, history: tuple[object, ...]) -> None:
        """Undo everything since :meth:`_history` returned ``history``."""
        for name, value in zip(self.HISTORY, history, strict=True):
            setattr(self, name, value)

    def __init_subclass__(cls, **kwargs: object) -> None:
        """Build the subclass's getter of :attr:`HISTORY` once."""
        super().__init_subclass__(**kwargs)
        _HISTORY_GETTERS[cls] = operator.attrgetter(*cls.HISTORY)

    def _parameters_changed(self) -> None:  # noqa: B027 - optional hook
        """Hook called when ``dt``, ``on_unstable`` (or a subclass's gain) is assigned: re-derive cached constants."""

    def _batched_rnea(self, model: pin.Model, Q: Matrix, V: Matrix, A: Matrix) -> Matrix:
        """RNEA of ``model`` at every row of (Q, V, A), by ``pinocchio.rneaInParallel`` (ModelPool made once)."""
        n, nv = V.shape
        pool = self._pools.get(id(model))
        if pool is None:
            pool = self._pools[id(model)] = pin.ModelPool(model, THREADS)
        result: Matrix = pin.rneaInParallel(THREADS, pool, Q.T, V.T, A.T).T.reshape(n, nv)  # (nv, N); 1-D if nv = 1
        return result

    def _output(self, estimate: Vector) -> Vector:
        """The estimate as returned: a copy, clipped to ``limit``."""
        if self.limit is None:
            copy: Vector = estimate.copy()
            return copy
        return np.clip(estimate, -self.limit, self.limit)


_ON_UNSTABLE: tuple[OnUnstable, ...] = ("raise", "warn")
_PENDING = "the previous update() was given no tau: call apply(tau) with the torque applied since then first"
_HISTORY_GETTERS: dict[type, Callable[[object], tuple[object, ...]]] = {}  # by class: attrgetter of its HISTORY
_ndarray = np.ndarray
_F64 = np.dtype(np.float64)
_FEW = 48  # entries of (q, v, tau) up to which Python's sum of them is cheaper than numpy's dot products


class SteppedObserver(Observer):
    """An observer whose samples a compiled stepper (``_stepper``) may take in one C++ call each.

    A stepper (``nldob_kernels.NdobStepper``, ``MomentumStepper``: ``kernels/src/stepper.hpp``) works on the
    observer's own state, reading and replacing its attributes as the Python path does, and declines
    (returning ``None``, changing nothing) whatever that path has more to do than the step: a pending
    :meth:`apply`, inputs that are not finite float64 arrays of the robot's shapes, a ``dt`` that is not a
    float, a step that overflows or is past a stability bound. The Python path then runs, with its checks
    and errors: the same bits and the same messages. ``_stepper`` is ``None`` (the Python path always) unless
    the subclass sets one (:func:`steppable`).
    """

    _stepper: Any = None

    def update(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike | None = None, dt: float | None = None) -> Vector:
        """:meth:`Observer.update`: in one C++ call when the stepper takes the sample, else in Python."""
        stepper = self._stepper
        if stepper is not None:
            estimate: Vector | None = stepper.update(self, q, v, tau, dt)
            if estimate is not None:
                return estimate
        return super().update(q, v, tau, dt)

    def apply(self, tau: ArrayLike) -> None:
        """:meth:`Observer.apply`: in C++ for a finite float64 ``tau`` after a sample, else in Python."""
        if self._stepper is None or not self._stepper.apply(self, tau):
            super().apply(tau)


def steppable(observer: Observer, cls: type[Observer], path: tuple[str, ...] = SAMPLE_PATH) -> bool:
    """Whether a compiled stepper may take ``observer``'s samples: what it does is all the Python path does.

    Sampled velocities (derived ones pair each step with a matched torque: :meth:`Observer._update_derived`),
    a robot without unit blocks (``RobotModel.normalized``, ``pin.interpolate``), and no method of ``path``
    (the sample's path through ``cls``) overridden by a subclass of ``cls`` (its own step or output).
    """
    return (
        observer.velocity == "sampled"
        and not observer.robot.unit_blocks
        and all(getattr(type(observer), name) is getattr(cls, name) for name in path)
    )

r"""One step of Chen's observer for each discretization: the math every path of the NDOB runs.

Each kernel advances the estimate from sample :math:`k-1` to :math:`k`. Its
:meth:`step` serves ``update``; its :meth:`run` serves a block
(``update_block``, ``estimate``): it computes the terms that do not depend on
the estimate for the whole block with elementwise numpy (the same bits as for
one step) and hands them to the same function as :meth:`step` does
(:func:`_backward`, :func:`_forward`), which iterates over the steps it is
given. So row :math:`k` of a block is the :math:`k`-th ``update`` by
construction, and a block pays no Python call per sample beyond the ABA.

Step lengths. The solve :math:`(D + \alpha I)^{-1}` (backward Euler) or
:math:`D^{-1}` (forward Euler) of a step at the default :math:`\Delta t` is one ABA
of the model folded for :math:`\alpha = c\,\Delta t` (:func:`fold`); a step of
another length :math:`\Delta t_k` is :math:`\alpha_k = c\,\Delta t_k` times the ABA of
the plain model (forward Euler) or of a copy whose armature is set to
:math:`a + \alpha_k` before it (backward Euler). A block runs each stretch of
default steps folded and the others unfolded, their armatures and scales
computed for the stretch at once; only :math:`\alpha` depends on the step
(:math:`W_k` and :math:`E_k` do not).

Terms of step :math:`k`, at the point :math:`(\tilde q_k, \tilde v_k)` where
the dynamics are evaluated: the step's midpoint
:math:`\tilde q_k = q_{k-1} \oplus \tfrac12 (q_k \ominus q_{k-1})`,
:math:`\tilde v_k = \tfrac12(\dot q_{k-1} + \dot q_k)`, or sample :math:`k-1`
for forward Euler; the effort :math:`E_k = \tau_{k-1} - F(\tilde v_k)`; and
:math:`W_k = c\,(\dot q_k - \dot q_{k-1})`. With them the residual of the step is
:math:`\bar d_k = D\,W_k/\alpha + C\tilde v_k + G - E_k` (:math:`\alpha = c\,\Delta t`,
:math:`D, C, G` at the evaluation point), and each kernel steps the filter
:math:`\dot{\hat d} = c\,D^{-1}(\bar d - \hat d)` with :math:`D` frozen.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Iterable, Iterator
from types import ModuleType

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import InvalidParameterError, StabilityError, StabilityWarning
from nldob.model import RobotModel
from nldob.typing import Matrix, Vector


def _effort(robot: RobotModel, tau: Vector, v: Vector) -> Vector:
    """E = tau - F(v), for one sample or a block of rows (tau itself when the robot has no friction)."""
    friction = robot.friction_unchecked(v)
    return tau if friction is None else tau - friction


def fold(model: pin.Model, alpha: float, shift: float = 1.0) -> pin.Model:
    r"""A copy of ``model`` whose ABA at velocity :math:`\sqrt\alpha\,\dot q` solves with :math:`D + s\alpha I`.

    Every link inertia is divided by :math:`\alpha`, the armature :math:`a`
    becomes :math:`a/\alpha + s` and gravity :math:`\alpha g`. Then
    :math:`D' = D/\alpha + s I`, and since :math:`C(q,\dot q)\dot q` is linear in
    the inertias and quadratic in :math:`\dot q`, and :math:`G` linear in the
    masses and in :math:`g`, the bias at the scaled velocity is unchanged:

    .. math::

        \operatorname{ABA}'(q, \sqrt\alpha\,\dot q, u)
        = \alpha\,\big(D(q) + s\alpha I\big)^{-1}\big(u - C(q,\dot q)\dot q - G(q)\big).

    One O(n) call then does a backward-Euler solve (:math:`s = 1`) or a forward-Euler one
    (:math:`s = 0`) with the step folded in. ``alpha`` > 0 (a gain times a step), ``shift`` >= 0.

    Raises:
        InvalidParameterError: ``alpha`` is not a positive finite number, or ``shift`` not a finite one >= 0.
    """
    alpha = _checks.positive("alpha", alpha)
    if not (math.isfinite(shift) and shift >= 0.0):
        raise InvalidParameterError(f"shift must be a finite number >= 0, got {shift!r}")
    folded = model.copy()
    for i in range(1, folded.njoints):
        folded.inertias[i] = pin.Inertia.FromDynamicParameters(folded.inertias[i].toDynamicParameters() / alpha)
    folded.armature = np.array(model.armature, dtype=np.float64) / alpha + shift
    folded.gravity = pin.Motion(np.array(model.gravity.vector) * alpha)
    return folded


#: The precomputed terms of one step, and where its result goes (``None``: a new array). ``a``: the armature
#: to set before the ABA (``None``: the model's, e.g. folded); ``s``: the scale of its result (``None``: 1).
_BackwardStep = tuple[Vector, Vector, Vector, Vector | None, Vector | None, Vector | None]  # q, w, r, a, s, out
_ForwardStep = tuple[Vector, Vector, Vector, Vector, Vector | None, Vector | None]  # q, w, E, W, s, out


def _stretches(steps: Vector, dt: float) -> Iterator[tuple[int, int, bool]]:
    """(start, stop, default) of each stretch of consecutive steps that are (or are not) ``dt``."""
    default = steps == dt
    edges = [0, *(np.flatnonzero(default[1:] != default[:-1]) + 1).tolist(), steps.size]
    for a, b in itertools.pairwise(edges):
        yield a, b, bool(default[a])


class _FirstOrder:
    """What backward and forward Euler share: the gain, the step, and the model folded for their alpha."""

    shift = 1.0

    def __init__(self, robot: RobotModel, gain: float, dt: float, compiled: ModuleType | None = None) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.compiled = compiled  # nldob_kernels (its loops instead of _backward, _forward), or None
        self.half = np.full(robot.nv, 0.5)
        self.current: tuple[pin.Model, pin.Data] | None = None  # the folded model and its data, for this alpha
        self._folded_alpha = math.nan
        self.root = np.zeros(robot.nv)
        self.configure(gain, dt)

    def configure(self, gain: float, dt: float) -> None:
        """Take the observer's gain c and default step; the folded model follows on the next default step."""
        self.gain, self.dt = gain, dt
        self.gain_vector = np.full(self.robot.nv, gain)  # array * array is faster than float * array
        if gain * dt != self._folded_alpha:
            self.current = None

    def folded(self) -> tuple[pin.Model, pin.Data]:
        """:func:`fold` for alpha = c dt and this kernel's shift, made once per alpha."""
        if self.current is None:
            alpha = self.gain * self.dt
            model = fold(self.robot.model, alpha, self.shift)
            self.current = (model, model.createData())
            self._folded_alpha = alpha
            self.root = np.full(self.robot.nv, math.sqrt(alpha))
        return self.current

    def effort(self, tau: Vector, v: Vector) -> Vector:
        """E = tau - F(v), for one sample or a block of rows."""
        return _effort(self.robot, tau, v)


class BackwardEuler(_FirstOrder):
    r"""Backward Euler: :math:`(D + \alpha I)(\hat d_k - \hat d_{k-1}) = \alpha(\bar d_k - \hat d_{k-1})`.

    Stable for every gain and step (error contraction :math:`\lambda/(\lambda+\alpha)`
    along an eigenvector of :math:`D`). Substituting
    :math:`c\,D\,\Delta\dot q = c\,(D+\alpha I)\Delta\dot q - \alpha c\,\Delta\dot q` and
    carrying :math:`x_k = \hat d_k + E_k`,

    .. math::

        u_k = x_{k-1} + \big((E_k - E_{k-1}) + W_k\big), \quad
        x_k = u_k - S_k(u_k), \quad \hat d_k = x_k - E_k,

    with :math:`S(u) = \alpha\,(D + \alpha I)^{-1}(u - C\tilde v - G)` (one ABA of the
    model folded for :math:`\alpha`, :func:`fold`; for another step
    :math:`\alpha` times the ABA of a copy whose armature is raised by :math:`\alpha`)
    and, after a reset, :math:`u_1 = (E_1 + \hat d_0) + W_1`. Per sample a batch then does one
    ABA and two vector operations.
    """

    def __init__(self, robot: RobotModel, gain: float, dt: float, compiled: ModuleType | None = None) -> None:
        """Kernel for ``robot`` with gain c and default step ``dt``, with no step taken yet.

        ``compiled``: the compiled kernels' module (:mod:`nldob.observers.backends`), whose loop then runs the steps.
        """
        super().__init__(robot, gain, dt, compiled)
        self.carry: Vector | None = None  # x_{k-1}; None: start from the estimate
        self.last_effort = np.zeros(robot.nv)  # E_{k-1}
        self.unfolded = robot.model.copy()  # armature raised by alpha before each step other than dt
        self.unfolded_data = self.unfolded.createData()
        self.armature = np.array(robot.model.armature, dtype=np.float64)

    def start(self) -> None:
        """Forget the carry: the next step starts from the estimate."""
        self.carry = None

    def step(self, q0: Vector, q1: Vector, v0: Vector, v1: Vector, tau0: Vector, dt: float, d0: Vector) -> Vector:
        """The estimate at sample k from samples k-1 (``q0, v0, tau0``), k and the estimate ``d0`` at k-1."""
        q_mid, v_mid = self.robot.midpoint(q0, q1), self.half * (v0 + v1)
        friction = self.robot.friction_unchecked(v_mid)
        effort = tau0 if friction is None else tau0 - friction  # _effort, inlined: update's hot path
        step = self.gain_vector * (v1 - v0)
        carry = self.carry
        if carry is None:
            x, r = effort + d0, step
        else:
            x, r = carry, (effort - self.last_effort) + step
        if self.compiled is not None:
            alphas = None if dt == self.dt else np.array([self.gain * dt])
            x = self._compiled_run(self.compiled, x, q_mid, v_mid, r, alphas, np.empty(self.robot.nv))
        elif dt == self.dt:
            model, data = self.current or self.folded()
            x = _backward(model, data, x, ((q_mid, self.root * v_mid, r, None, None, None),))
        else:
            alpha = self.gain * dt
            step_terms = (q_mid, v_mid, r, self.armature + alpha, np.full(self.robot.nv, alpha), None)
            x = _backward(self.unfolded, self.unfolded_data, x, (step_terms,))
        self.carry, self.last_effort = x, effort
        return x - effort

    def run(self, Q: Matrix, V: Matrix, T: Matrix, steps: Vector, d0: Vector, out: Matrix) -> None:
        """The s steps between the s + 1 rows of (Q, V) into ``out`` (s rows), from the estimate ``d0``.

        Step i goes from row i to row i + 1 of ``Q``, ``V`` over ``steps[i]`` with
        the torque ``T[i]``; the carry is the kernel's, from the steps before.
        """
        V_mid = self.half * (V[:-1] + V[1:])  # row i: step i
        E = self.effort(T, V_mid)
        W = self.gain_vector * (V[1:] - V[:-1])
        R = np.empty_like(W)
        R[1:] = (E[1:] - E[:-1]) + W[1:]
        if self.carry is None:
            x, R[0] = E[0] + d0, W[0]
        else:
            x, R[0] = self.carry, (E[0] - self.last_effort) + W[0]
        Q_mid, none = self.robot.midpoints(Q), itertools.repeat(None)
        for a, b, default in _stretches(steps, self.dt):
            terms = (Q_mid[a:b], V_mid[a:b], R[a:b])
            if self.compiled is not None:
                x = self._compiled_run(self.compiled, x, *terms, None if default else self.gain * steps[a:b], out[a:b])
            elif default:
                model, data = self.folded()
                x = _backward(model, data, x, zip(terms[0], self.root * terms[1], terms[2], none, none, out[a:b]))
            else:
                alpha = self.gain * steps[a:b, np.newaxis]  # (b - a, 1): the same bits as gain * dt per step
                shape = (b - a, self.robot.nv)
                armatures, scales = self.armature + alpha, np.broadcast_to(alpha, shape)
                x = _backward(self.unfolded, self.unfolded_data, x, zip(*terms, armatures, scales, out[a:b]))
        self.carry, self.last_effort = x.copy(), E[-1].copy()  # E may be a view of T
        out -= E

    def _compiled_run(
        self, compiled: ModuleType, x: Vector, Q: Matrix, V: Matrix, R: Matrix, alpha: Vector | None, out: Matrix
    ) -> Vector:
        """Steps (rows, or one step's vectors) through the compiled loop into ``out``; the last x.

        Folded when ``alpha`` is ``None``, else the unfolded copy with each step's alpha (its armature
        set to ``a + alpha_k`` and the result scaled by it, in C++): :func:`_backward`'s steps.
        """
        if alpha is None:
            model, data = self.current or self.folded()
            compiled.backward(model, data, x, Q, self.root * V, R, None, None, out)
        else:
            compiled.backward(self.unfolded, self.unfolded_data, x, Q, V, R, alpha, self.armature, out)
        return out[-1] if out.ndim == 2 else out


def _backward(model: pin.Model, data: pin.Data, x: Vector, steps: Iterable[_BackwardStep]) -> Vector:
    """x_k = u - S(u), u = x_{k-1} + r_k, for each step (q, w, r_k, armature, scale, out) in turn; the last x_k.

    One ABA at (q, w) per step, after setting the model's armature if one is given
    (an unfolded step), its result times ``scale`` if one is given; x_k goes into
    ``out`` (a row of the block's output) or a new array (``None``). ``update`` passes
    one step, a block many: the loop is here once, not a call per sample.
    """
    aba, subtract = pin.aba, np.subtract
    for q, w, r, armature, scale, out in steps:
        if armature is not None:
            model.armature = armature
        u = x + r
        solved: Vector = aba(model, data, q, w, u)
        x = subtract(u, solved if scale is None else scale * solved, out)
    return x


class ForwardEuler(_FirstOrder):
    r"""Forward Euler: :math:`\hat d_k = \hat d_{k-1} + \alpha D^{-1}(\bar d_k - \hat d_{k-1})`, terms at sample k-1.

    Every term taken at the previous sample (:math:`\tilde q_k = q_{k-1}`,
    :math:`\tilde v_k = \dot q_{k-1}`), this is algebraically the paper's
    forward-Euler step of :math:`z = \hat d - c\,\dot q`. With
    :math:`u_k = E_k + \hat d_{k-1}`,

    .. math::

        \hat d_k = \big(u_k - S^0_k(u_k) - E_k\big) + W_k, \qquad
        S^0(u) = \alpha\,D^{-1}(u - C\dot q - G),

    one ABA of the model folded with shift 0 (or :math:`\alpha` times the plain ABA for
    another step). The error contraction :math:`1 - \alpha/\lambda` leaves the unit circle
    when :math:`\alpha/\lambda_{\min}(D) \ge 2`: checked at every step (:meth:`check`),
    raising :class:`~nldob.exceptions.StabilityError` or warning once.
    """

    shift = 0.0

    def __init__(
        self, robot: RobotModel, gain: float, dt: float, on_unstable: str, compiled: ModuleType | None = None
    ) -> None:
        """Kernel for ``robot`` with gain c and default step ``dt``; ``on_unstable`` is ``"raise"`` or ``"warn"``.

        ``compiled``: the compiled kernels' module (:mod:`nldob.observers.backends`), whose loop then runs the steps.
        """
        super().__init__(robot, gain, dt, compiled)
        self.on_unstable = on_unstable
        self.warned = False

    def start(self) -> None:
        """A new run warns again."""
        self.warned = False

    def step(self, q0: Vector, q1: Vector, v0: Vector, v1: Vector, tau0: Vector, dt: float, d0: Vector) -> Vector:
        """The estimate at sample k from samples k-1 (``q0, v0, tau0``), k and the estimate ``d0`` at k-1."""
        self.check(q0, dt, where="at the previous sample")
        effort, step = self.effort(tau0, v0), self.gain_vector * (v1 - v0)
        if self.compiled is not None:
            out = np.empty(self.robot.nv)
            alphas = None if dt == self.dt else np.array([self.gain * dt])
            return self._compiled_run(self.compiled, d0, q0, v0, effort, step, alphas, out)
        if dt == self.dt:
            model, data = self.folded()
            return _forward(model, data, d0, ((q0, self.root * v0, effort, step, None, None),))
        alpha = np.full(self.robot.nv, self.gain * dt)
        return _forward(self.model, self.data, d0, ((q0, v0, effort, step, alpha, None),))

    def run(self, Q: Matrix, V: Matrix, T: Matrix, steps: Vector, d0: Vector, out: Matrix) -> None:
        """The s steps between the s + 1 rows of (Q, V) into ``out`` (s rows), from the estimate ``d0``.

        Step i goes from row i to row i + 1 over ``steps[i]`` with the torque ``T[i]``,
        every term at row i (after :meth:`check_rows` of the whole block).
        """
        Q0, V0 = Q[:-1], V[:-1]  # the samples the steps are evaluated at
        self.check_rows(Q0, steps)
        E = self.effort(T, V0)
        W = self.gain_vector * (V[1:] - V0)
        d, none = d0, itertools.repeat(None)
        for a, b, default in _stretches(steps, self.dt):
            terms = (Q0[a:b], V0[a:b], E[a:b], W[a:b])
            if self.compiled is not None:
                d = self._compiled_run(self.compiled, d, *terms, None if default else self.gain * steps[a:b], out[a:b])
            elif default:
                model, data = self.folded()
                d = _forward(model, data, d, zip(terms[0], self.root * terms[1], *terms[2:], none, out[a:b]))
            else:
                scales = np.broadcast_to(self.gain * steps[a:b, np.newaxis], (b - a, self.robot.nv))
                d = _forward(self.model, self.data, d, zip(*terms, scales, out[a:b]))

    def _compiled_run(
        self,
        compiled: ModuleType,
        d: Vector,
        Q: Matrix,
        V: Matrix,
        E: Matrix,
        W: Matrix,
        alpha: Vector | None,
        out: Matrix,
    ) -> Vector:
        """Steps (rows, or one step's vectors) through the compiled loop into ``out``; the last d.

        Folded when ``alpha`` is ``None``, else the plain model's ABA times each step's alpha: :func:`_forward`'s.
        """
        if alpha is None:
            model, data = self.current or self.folded()
            compiled.forward(model, data, d, Q, self.root * V, E, W, None, out)
        else:
            compiled.forward(self.model, self.data, d, Q, V, E, W, alpha, out)
        return out[-1] if out.ndim == 2 else out

    def check(self, q: Vector, dt: float, where: str) -> None:
        """Raise (or warn once) if gain * dt / lambda_min(D(q)) >= 2."""
        smallest = float(np.linalg.eigvalsh(pin.crba(self.model, self.data, q), UPLO="U")[0])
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
        if not self.warned:
            warnings.warn(message, StabilityWarning, stacklevel=6)
            self.warned = True

    def check_rows(self, Q: Matrix, steps: Vector) -> None:
        """:meth:`check` at every row of ``Q`` with its step: one batched Cholesky of D - alpha_k/2 I.

        ``alpha / lambda_min < 2`` exactly when ``D - alpha/2 I`` is positive
        definite; only if the Cholesky fails are the eigenvalues computed, and
        :meth:`check` raises or warns at the first row that violates the bound.
        With the compiled kernels, C++ proves each row stable by a Cholesky of
        D - (alpha_k/2 + delta) I (``nldob_kernels.forward_unproven``: a margin
        delta that LAPACK's eigenvalues cannot cross) and the eigenvalues are
        computed for the rows it cannot prove alone: the same decisions.
        """
        if self.warned:
            return
        first = None
        unproven = getattr(self.compiled, "forward_unproven", None)  # None: no kernels, or a build without it
        if unproven is not None:
            rows = unproven(self.model, self.data, Q, self.gain * steps)
            if rows:
                first = self._first_unstable(Q[rows], steps[rows], self._inertias(Q[rows]))
        else:
            D = self._inertias(Q)
            half_alpha = (0.5 * self.gain * steps)[:, np.newaxis, np.newaxis]
            try:
                np.linalg.cholesky(D - half_alpha * np.eye(self.robot.nv))
            except np.linalg.LinAlgError:
                first = self._first_unstable(Q, steps, D)
        if first is not None:  # called from here: check's warning points at the caller of update_block / estimate
            self.check(*first, where="at the previous sample")

    def _inertias(self, Q: Matrix) -> Matrix:
        """D(q) at every row of ``Q``, (m, nv, nv)."""
        D = np.empty((Q.shape[0], self.robot.nv, self.robot.nv))
        for q, row in zip(Q, D, strict=True):
            row[...] = self.robot.inertia_unchecked(self.data, q)
        return D

    def _first_unstable(self, Q: Matrix, steps: Vector, D: Matrix) -> tuple[Vector, float] | None:
        """The first row (q, dt) whose ratio by a batched ``eigvalsh`` of ``D`` is 2 or more, if any."""
        smallest = np.linalg.eigvalsh(D)[:, 0]
        for q, lam, dt in zip(Q, smallest, steps.tolist(), strict=True):
            if self.gain * dt / lam >= 2.0:
                return q, dt
        return None


def _forward(model: pin.Model, data: pin.Data, d: Vector, steps: Iterable[_ForwardStep]) -> Vector:
    """d_k = (u - S0(u) - E_k) + W_k, u = E_k + d_{k-1}, for each step (q, w, E_k, W_k, scale, out) in turn.

    As :func:`_backward`: one ABA at (q, w) per step, times ``scale`` when not folded, d_k into ``out`` or a
    new array; the last d_k.
    """
    aba, add = pin.aba, np.add
    for q, w, e, step, scale, out in steps:
        u = e + d
        solved: Vector = aba(model, data, q, w, u)
        d = add(u - (solved if scale is None else scale * solved) - e, step, out)
    return d


class Exact:
    r"""The zero-order-hold step: :math:`\hat d_k = \hat d_{k-1} + (I - A)(\bar d_k - \hat d_{k-1})`.

    :math:`A = \exp(-\alpha D^{-1}) = U \exp(-\alpha\Lambda^{-1}) U^\top` from the
    eigendecomposition :math:`D = U\Lambda U^\top` at the midpoint (CRBA and
    ``numpy.linalg.eigh``): contraction :math:`e^{-\alpha/\lambda}`, the continuous-time
    rate exactly. In Python sample by sample also in a batch (a batched ``eigh`` may round
    differently), so a block is the loop of :meth:`step`. With the compiled kernels
    (``nldob_kernels.Exact``) both :meth:`step` and :meth:`run` call one C++ step (CRBA,
    ``nonLinearEffects`` and Eigen's symmetric eigensolver), so update and block are the same
    bits there, and the Python kernel's to round-off (Eigen's eigensolver and products are not
    LAPACK's and BLAS's).
    """

    def __init__(self, robot: RobotModel, gain: float, dt: float, compiled: ModuleType | None = None) -> None:
        """Kernel for ``robot`` with gain c and default step ``dt``.

        ``compiled``: the compiled kernels' module (:mod:`nldob.observers.backends`), whose step then runs.
        """
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.half = np.full(robot.nv, 0.5)
        self.compiled = compiled
        self.kernel = None if compiled is None else compiled.Exact(self.model, self.data)  # its work space
        self.configure(gain, dt)

    def configure(self, gain: float, dt: float) -> None:
        """Take the observer's gain c and default step."""
        self.gain, self.dt = gain, dt

    def start(self) -> None:
        """Nothing is carried from step to step but the estimate."""

    def step(self, q0: Vector, q1: Vector, v0: Vector, v1: Vector, tau0: Vector, dt: float, d0: Vector) -> Vector:
        """The estimate at sample k from samples k-1 (``q0, v0, tau0``), k and the estimate ``d0`` at k-1."""
        q = self.robot.midpoint(q0, q1)
        if self.kernel is not None:
            out = np.empty(self.robot.nv)
            self.kernel.step(d0, q, v0, v1, tau0, dt, self.gain, *self.robot.friction_terms(), out)
            return out
        v = self.half * (v0 + v1)
        effort = _effort(self.robot, tau0, v)
        D = self.robot.inertia_unchecked(self.data, q)
        residual = D @ ((v1 - v0) / dt) + pin.nonLinearEffects(self.model, self.data, q, v) - effort
        eigenvalues, U = np.linalg.eigh(D)
        gain = -np.expm1(-self.gain * dt / eigenvalues)  # 1 - exp(-alpha / lambda)
        estimate: Vector = d0 + U @ (gain * ((residual - d0) @ U))
        return estimate

    def run(self, Q: Matrix, V: Matrix, T: Matrix, steps: Vector, d0: Vector, out: Matrix) -> None:
        """The s steps between the s + 1 rows of (Q, V) into ``out`` (s rows), from the estimate ``d0``.

        Step i goes from row i to row i + 1 over ``steps[i]`` with the torque ``T[i]``:
        the loop of :meth:`step`, in C++ with the compiled kernels.
        """
        if self.kernel is None:
            d = d0
            for i in range(steps.size):
                d = out[i] = self.step(Q[i], Q[i + 1], V[i], V[i + 1], T[i], float(steps[i]), d)
            return
        viscous, coulomb = self.robot.friction_terms()
        Q_mid = self.robot.midpoints(Q)
        self.kernel.run(d0, Q_mid, V[:-1], V[1:], T, steps, self.gain, viscous, coulomb, out)

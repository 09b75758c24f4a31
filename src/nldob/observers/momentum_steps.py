r"""One step of the generalized-momentum observer: its terms, its residual and its filter.

With the generalized momentum :math:`p = D(q)\,\dot q` and
:math:`\beta = C^\top(q,\dot q)\,\dot q - G(q) - F(\dot q)` (Christoffel-form
:math:`C`, so :math:`\dot p = \tau + d + \beta`), the residual of the step from
sample :math:`k-1` to :math:`k` is

.. math::

    \bar d_k = \frac{p_k - p_{k-1}}{\Delta t} - \tau_{k-1} - \tfrac12\big(\beta_{k-1} + \beta_k\big)

(the momentum difference integrates :math:`\dot p` exactly, the held torque is
exactly :math:`\tau_{k-1}`, and the trapezoidal rule for :math:`\beta` makes
:math:`\bar d_k` a second-order mean of :math:`d` over the step), and the
estimate is the first-order filter :math:`r_k = r_{k-1} + g\,(\bar d_k - r_{k-1})`,
per coordinate, with :math:`g` from the discretization (:func:`filter_gain`).

``update`` calls :meth:`MomentumTerms.at`, :func:`residual` and :func:`filtered`
once per sample; a block (``update_block``, ``estimate``) calls
:meth:`MomentumTerms.rows`, :func:`step_residuals` and :func:`filter_gain` for
the block (elementwise numpy: the same bits as per sample, whatever the step
lengths) and :func:`filtered` per sample, so row :math:`k` is the :math:`k`-th update.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from nldob.exceptions import StabilityError, StabilityWarning
from nldob.model import RobotModel
from nldob.typing import Discretization, Matrix, OnUnstable, Vector

#: The momentum observer's discretizations of its filter (the first is the default).
DISCRETIZATIONS: tuple[Discretization, ...] = ("exact", "backward_euler", "euler")


class MomentumTerms:
    r""":math:`p = D(q)\dot q` and :math:`\beta = C^\top(q,\dot q)\dot q - G(q) - F(\dot q)` at a sample.

    :math:`p` is the RNEA of a gravity-free copy of the model at zero velocity and
    acceleration :math:`\dot q` (:math:`D\dot q + C(q, 0)\,0`: cheaper than CRBA and
    a product, and batched by ``pinocchio.rneaInParallel``); :math:`C^\top\dot q` is
    :math:`\dot q \cdot C` from ``computeCoriolisMatrix``, :math:`G` from
    ``computeGeneralizedGravity``.
    """

    def __init__(self, robot: RobotModel, compiled: ModuleType | None = None) -> None:
        """Terms of ``robot``, computed in data of its own.

        ``compiled``: the compiled kernels' module (:mod:`nldob.observers.backends`); its ``Momentum``
        (:attr:`kernel`, on this model and data) then computes :meth:`at` and runs the observer's steps.
        """
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.inertial = robot.model.copy()
        self.inertial.gravity = pin.Motion.Zero()
        self.inertial_data = self.inertial.createData()
        self.zero = np.zeros(robot.nv)
        self.kernel: Any = None if compiled is None else compiled.Momentum(self.model, self.data)

    def at(self, q: Vector, v: Vector) -> tuple[Vector, Vector]:
        """(p, beta) at one checked sample (by the compiled kernel if there is one: the same to rounding)."""
        if self.kernel is not None:
            terms = np.empty(self.robot.nv), np.empty(self.robot.nv)
            self.kernel.terms(q, v, self.robot.friction_unchecked(v), *terms)
            return terms
        model, data = self.model, self.data
        momentum: Vector = pin.rnea(self.inertial, self.inertial_data, q, self.zero, v)
        balance: Vector = v.dot(pin.computeCoriolisMatrix(model, data, q, v))  # (C^T v)_j = sum_i v_i C_ij
        balance -= pin.computeGeneralizedGravity(model, data, q)
        friction = self.robot.friction_unchecked(v)
        if friction is not None:
            balance -= friction
        return momentum, balance

    def rows(
        self, Q: Matrix, V: Matrix, rnea: Callable[[pin.Model, Matrix, Matrix, Matrix], Matrix]
    ) -> tuple[Matrix, Matrix]:
        r"""(p, beta) at every row, (N, nv) each: the same numbers as :meth:`at` row by row.

        ``rnea(model, Q, V, A)`` is the batched RNEA; :math:`C^\top\dot q` and :math:`G`
        need one call per row (no batched versions), reduced to vectors at once.
        """
        n, nv = V.shape
        momentum = rnea(self.inertial, Q, np.zeros((n, nv)), V)
        balance = np.empty((n, nv))
        model, data = self.model, self.data
        coriolis, generalized_gravity = pin.computeCoriolisMatrix, pin.computeGeneralizedGravity
        for q, v, row in zip(Q, V, balance, strict=True):
            v.dot(coriolis(model, data, q, v), row)  # C^T v into its row
        balance -= np.array([generalized_gravity(model, data, q) for q in Q]).reshape(n, nv)
        friction = self.robot.friction_unchecked(V)
        if friction is not None:
            balance -= friction
        return momentum, balance


def residual(p0: Vector, p1: Vector, beta0: Vector, beta1: Vector, tau0: Vector, dt: Vector, half: Vector) -> Vector:
    r""":math:`\bar d_k = (p_k - p_{k-1})/\Delta t - \tau_{k-1} - \tfrac12(\beta_{k-1} + \beta_k)`, one step or rows.

    ``dt`` and ``half`` are vectors (numpy multiplies array by array faster than by a float).
    """
    return (p1 - p0) / dt - tau0 - half * (beta0 + beta1)


def step_residuals(
    momentum: Matrix,
    balance: Matrix,
    before: tuple[Vector, Vector] | None,
    torques: Matrix,
    steps: Vector,
    half: Vector,
) -> Matrix:
    r""":func:`residual` of each step into a row of a block from (p, beta) of its rows, (s, nv).

    ``before``: (p, beta) of the sample before the block, the s = m steps into its m
    rows; ``None``: row 0 is sample 0, the s = m - 1 steps into rows 1 .. m - 1.
    ``torques`` and ``steps`` (s rows) are those of the steps.
    """
    if before is not None:
        momentum = np.concatenate((before[0][np.newaxis], momentum))
        balance = np.concatenate((before[1][np.newaxis], balance))
    dt = np.broadcast_to(steps[:, np.newaxis], torques.shape)  # divides as update's np.full(nv, dt) does
    return residual(momentum[:-1], momentum[1:], balance[:-1], balance[1:], torques, dt, half)


def filtered(r: Vector, steps: Iterable[tuple[Vector, Vector, Vector | None]]) -> Vector:
    r"""The filter :math:`r_k = (1 - g_k)\,r_{k-1} + g_k\bar d_k` over each step (driven, keep, out); the last r_k.

    A step gives :math:`g_k\bar d_k` (``driven``: a block computes it for all its
    steps at once) and :math:`1 - g_k` (``keep``), so the loop does two vector
    operations per step; :math:`r_k` goes into ``out`` (a row of the block's output)
    or a new array (``None``). ``update`` passes one step, a block many: the loop is
    here once, not a call per sample.
    """
    add, multiply = np.add, np.multiply
    for driven, keep, out in steps:
        r = add(multiply(keep, r), driven, out)
    return r


def filter_gain(discretization: Discretization, gain: Vector, dt: float | Matrix, on_unstable: OnUnstable) -> Vector:
    r"""The filter gain :math:`g` for the cut-off :math:`K` (``gain``, per coordinate) and the step :math:`\Delta t`.

    ``dt`` is one step, or a column (s, 1) of steps for the gains (s, nv) of a block
    (elementwise: each row the same bits as for its step alone).

    - ``"exact"``: :math:`g = 1 - e^{-K\Delta t}`, the zero-order-hold step of :math:`\dot r = K(d - r)`;
    - ``"backward_euler"``: :math:`g = K\Delta t/(1 + K\Delta t)`;
    - ``"euler"``: :math:`g = K\Delta t`, stable only for :math:`K\Delta t < 2`: beyond it
      :class:`~nldob.exceptions.StabilityError` is raised, or a warning issued.

    All three stay consistent as :math:`K\Delta t \to \infty` except forward Euler.
    """
    kdt = gain * dt
    if discretization == "exact":  # math.expm1 per entry: numpy's may round by vector width
        return -np.array([math.expm1(-x) for x in kdt.ravel().tolist()]).reshape(kdt.shape)
    if discretization == "backward_euler":
        return kdt / (1.0 + kdt)
    rows = kdt.reshape(-1, gain.size)
    unstable = np.flatnonzero(rows.max(axis=1) >= 2.0)
    if unstable.size:
        k = int(unstable[0])
        worst, dt = float(rows[k].max()), float(np.ravel(dt)[k])
        message = (
            f"forward Euler is unstable: gain * dt = {worst:.3g} >= 2 (keep gain below {2 / dt:.4g} rad/s, "
            f"or use discretization='exact', stable for every gain)"
        )
        if on_unstable == "raise":
            raise StabilityError(message)
        warnings.warn(message, StabilityWarning, stacklevel=5)
    return kdt

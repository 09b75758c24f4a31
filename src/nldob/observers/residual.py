r"""Observers that filter the step's momentum-balance residual: the shared sampling of the momentum family.

The generalized-momentum observers differ only in the filter they run on the
residual of each step (:func:`nldob.observers.momentum_steps.residual`),

.. math::

    \bar d_k = \frac{p_k - p_{k-1}}{\Delta t} - \tau_{k-1} - \tfrac12\big(\beta_{k-1} + \beta_k\big),

the mean external torque over the step to second order (exact momentum
difference, exact held torque, trapezoidal :math:`\beta`). A
:class:`ResidualObserver` computes :math:`\bar d_k` with
:class:`~nldob.observers.momentum_steps.MomentumTerms`, one sample at a time in
``update`` and a block at a time in a batch ``estimate`` (elementwise numpy:
the same bits), and hands each residual to its subclass's filter, whose state
it does not know. The higher-order and the sliding-mode observers are such
filters; so is the first-order momentum observer.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Iterable
from types import ModuleType

import numpy as np

from nldob.exceptions import NonFiniteError
from nldob.model import RobotModel
from nldob.observers.base import UNKEPT, Observer
from nldob.observers.momentum_steps import MomentumTerms, residual, step_residuals
from nldob.timing import VelocityScheme
from nldob.typing import ArrayLike, Discretization, Matrix, OnUnstable, Vector


class ResidualObserver(Observer):
    r"""An observer whose estimate is a causal filter of the momentum residuals :math:`\bar d_k`.

    Subclasses implement :meth:`_reset_filter` (the filter state for an initial
    estimate) and :meth:`_filtered` (the filter over a run of residuals).
    """

    #: What a step replaces, restored after a rejected call (see :meth:`Observer._history`): p and beta.
    HISTORY = (*Observer.HISTORY, "_momentum", "_balance")

    def __init__(
        self,
        robot: RobotModel,
        dt: float,
        limit: ArrayLike | None,
        discretization: Discretization,
        discretizations: tuple[Discretization, ...],
        on_unstable: OnUnstable = "raise",
        velocity: VelocityScheme = "sampled",
        compiled: ModuleType | None = None,
    ) -> None:
        """Check the common parameters and prepare the momentum terms (``compiled``: see :class:`MomentumTerms`)."""
        super().__init__(robot, dt, limit, discretization, discretizations, on_unstable, velocity)
        self._terms = MomentumTerms(robot, compiled)
        self._momentum, self._balance = np.zeros(robot.nv), np.zeros(robot.nv)  # p and beta of the last sample
        self._half = np.full(robot.nv, 0.5)

    @abstractmethod
    def _reset_filter(self, estimate: Vector) -> None:
        """Put the filter in the steady state whose output is ``estimate`` (sample 0)."""

    @abstractmethod
    def _filtered(self, dt: float, steps: Iterable[tuple[Vector, Vector | None]]) -> Vector:
        """Advance the filter over each (residual, out) in turn with step ``dt``; return the last estimate.

        Each estimate goes into ``out`` (a row of the batch's output) or a new array (``None``).
        """

    def _start(self, q: Vector, v: Vector) -> None:
        momentum, balance = self._terms.at(q, v)
        check_terms(momentum, balance, v)
        self._momentum, self._balance = momentum, balance
        self._reset_filter(self._state)

    def _remember(self, q: Vector, v: Vector, tau: Vector) -> tuple[Vector, Vector, Vector]:
        """Only tau_k is needed of sample k (p_k and beta_k are kept apart); a copy."""
        return (UNKEPT, UNKEPT, tau.copy())

    def _step(self, previous: tuple[Vector, Vector, Vector], q: Vector, v: Vector, dt: float) -> Vector:
        momentum, balance = self._terms.at(q, v)
        check_terms(momentum, balance, v)  # a filter that bounds its steps (super-twisting) would hide an overflow
        step = np.full(self.robot.nv, dt)
        target = residual(self._momentum, momentum, self._balance, balance, previous[2], step, self._half)
        estimate = self._filtered(dt, ((target, None),))  # may raise: nothing changed yet
        self._momentum, self._balance = momentum, balance
        return estimate

    def _advance(self, Q: Matrix, V: Matrix, paired: Matrix, steps: Vector, out: Matrix, row: int) -> None:
        r"""The same steps for a block of equal steps (otherwise sample by sample).

        :math:`p`, :math:`\beta` and the residuals are computed for the block; the
        filter runs per sample.
        """
        start = self._previous is None
        stepped = steps[1:] if start else steps
        if not stepped.size or not (stepped == stepped[0]).all():
            super()._advance(Q, V, paired, steps, out, row)
            return
        momentum, balance = self._terms.rows(Q, V, self._batched_rnea)
        if not (np.isfinite(momentum).all() and np.isfinite(balance).all()):
            k = int(np.flatnonzero(~(np.isfinite(momentum) & np.isfinite(balance)).all(axis=1))[0])
            check_terms(momentum[k], balance[k], V[k], f"row {row + k}")  # raises; the caller restores the observer
        before: tuple[Vector, Vector] | None = (self._momentum, self._balance)
        if start:
            self._reset_filter(self._initial)
            out[0] = self._initial
            before, paired, out = None, paired[1:], out[1:]
        targets = step_residuals(momentum, balance, before, paired, stepped, self._half)
        self._filtered(float(stepped[0]), zip(targets, out, strict=True))
        self._momentum, self._balance = momentum[-1].copy(), balance[-1].copy()


def check_terms(momentum: Vector, balance: Vector, v: Vector, where: str = "this sample") -> None:
    """Refuse a sample whose momentum p = D v or balance beta = C^T v - G - F overflowed (before any change)."""
    if not math.isfinite(sum(momentum.tolist()) + sum(balance.tolist())):  # Python sums never warn
        j = int(np.argmax(np.abs(v)))
        raise NonFiniteError(
            f"the momentum terms of {where} are not finite: the dynamics overflow (largest velocity "
            f"v[{j}] = {v[j]:.6g}); the call is rejected and the observer left as before it"
        )

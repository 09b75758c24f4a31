r"""Pinocchio's joint-torque regressor and the base parameters a motion can identify.

The rigid-body torque is linear in the bodies' inertial parameters
(:mod:`nldob.inertial`),

.. math::

    \tau = D(q)\ddot q + C(q,\dot q)\dot q + G(q) = Y(q, \dot q, \ddot q)\,\pi ,

with :math:`Y` (nv x 10 per body) from ``pinocchio.computeJointTorqueRegressor``.
Not every column of :math:`Y` is independent: the base's parameters never
move a joint, a body turning about one axis shows only some of its moments,
and bodies in a chain share combinations (a distal mass acts through the
proximal joints as part of a lumped first moment). The *base parameters*
:math:`\beta = \pi_I + K\pi_D` are the combinations any motion determines:
the columns of a stack of regressors at random states are reduced by QR
with column pivoting (Gautier 1990), after scaling each column to unit norm
so that units do not decide. The rank is the number of diagonal entries of
:math:`R` above ``1e-8`` of the largest; the independent columns :math:`I`
are those the pivoting picked first, and :math:`K = R_{11}^{-1}R_{12}`
expresses the others, so :math:`Y\pi = Y_I\beta` for every state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from nldob.inertial import PARAMETER_NAMES
from nldob.model import RobotModel
from nldob.typing import Matrix

#: Relative size of R's diagonal below which a column is dependent.
RANK_TOLERANCE = 1e-8
#: Regressor rows per parameter in the stack of random states.
ROWS_PER_PARAMETER = 4


def body_names(model: pin.Model) -> tuple[str, ...]:
    """The link moved by each joint (the first body frame on it), joints 1 to njoints - 1."""
    names = []
    for joint in range(1, model.njoints):
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint]
        names.append(bodies[0] if bodies else model.names[joint])
    return tuple(names)


def body_parameter_names(bodies: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """``"<body>.<parameter>"`` for the ten parameters of each named body, in order."""
    return tuple(f"{body}.{name}" for body in bodies for name in PARAMETER_NAMES)


def torque_regressor(model: pin.Model, Q: Matrix, V: Matrix, A: Matrix) -> Matrix:
    """The regressor of every sample, stacked: (N * nv, 10 * (njoints - 1)); row ``k * nv + j`` is joint j at k.

    Columns ``10 (i - 1)`` to ``10 i - 1`` are the parameters of joint i's body (joint 0 is the universe).

    Args:
        model: The Pinocchio model.
        Q: Configurations (N, nq), already normalized.
        V: Velocities (N, nv).
        A: Accelerations (N, nv).
    """
    data = model.createData()
    n, nv = V.shape
    out = np.empty((n * nv, 10 * (model.njoints - 1)))
    for k in range(n):
        out[k * nv : (k + 1) * nv] = pin.computeJointTorqueRegressor(model, data, Q[k], V[k], A[k])
    return out


@dataclass(frozen=True)
class BaseParameters:
    r"""The identifiable combinations :math:`\beta = \pi_I + K\pi_D` of a set of parameters.

    Attributes:
        names: Names of the standard parameters (p).
        independent: Indices of the standard parameters kept, one per base parameter (r).
        dependent: Indices of the others (p - r).
        K: How the dependent ones enter (r, p - r).
    """

    names: tuple[str, ...]
    independent: tuple[int, ...]
    dependent: tuple[int, ...]
    K: Matrix

    @property
    def rank(self) -> int:
        """Number of base parameters."""
        return len(self.independent)

    @property
    def matrix(self) -> Matrix:
        r"""T (r, p) with :math:`\beta = T\pi`."""
        T = np.zeros((self.rank, len(self.names)))
        T[np.arange(self.rank), list(self.independent)] = 1.0
        if self.dependent:
            T[:, list(self.dependent)] = self.K
        return T

    def describe(self, i: int, terms: int = 3) -> str:
        """Base parameter ``i`` as its leading standard parameter plus its largest dependent terms."""
        text = self.names[self.independent[i]]
        if self.dependent:
            row = self.K[i]
            order = [j for j in np.argsort(-np.abs(row)) if abs(row[j]) > 1e-9][:terms]
            for j in order:
                text += f" {'+' if row[j] > 0 else '-'} {abs(row[j]):.3g} {self.names[self.dependent[j]]}"
            if np.count_nonzero(np.abs(row) > 1e-9) > terms:
                text += " + ..."
        return text


def base_parameters(stack: Matrix, names: tuple[str, ...]) -> BaseParameters:
    """The base parameters of the columns of ``stack`` (a regressor over many random states).

    Args:
        stack: Regressor rows (M, p), M well above p, at states that excite everything
            the model allows (see :func:`random_states`).
        names: The p parameter names.
    """
    import scipy.linalg  # imported here, as in nldob.friction: scipy takes ~0.3 s to import

    norms = np.linalg.norm(stack, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    _, R, pivots = scipy.linalg.qr(stack / scale, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R))
    rank = int(np.count_nonzero(diagonal > RANK_TOLERANCE * diagonal[0])) if diagonal.size else 0
    kept, rest = pivots[:rank], pivots[rank:]
    K_scaled = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:])
    K = K_scaled / scale[kept][:, np.newaxis] * scale[rest][np.newaxis, :]
    order = np.argsort(kept)  # base parameters in the order of their standard parameter
    return BaseParameters(
        names=tuple(names),
        independent=tuple(int(i) for i in kept[order]),
        dependent=tuple(int(i) for i in rest),
        K=np.asarray(K[order], dtype=np.float64),
    )


def random_states(robot: RobotModel, rng: np.random.Generator, columns: int) -> tuple[Matrix, Matrix, Matrix]:
    """Random states (q, v, a) to find the base parameters of ``columns`` parameters.

    Configurations within the limits, unit normal velocities and accelerations;
    :data:`ROWS_PER_PARAMETER` regressor rows per column, at least 50 states.
    """
    samples = max(50, math.ceil(ROWS_PER_PARAMETER * columns / robot.nv))
    Q = np.array([robot.random_configuration(rng) for _ in range(samples)])
    return Q, rng.normal(size=(samples, robot.nv)), rng.normal(size=(samples, robot.nv))


def friction_regressor(velocity: Matrix, sign: Matrix) -> Matrix:
    r"""Friction columns, (S * nv, 3 nv) with rows as :func:`torque_regressor`: :math:`b_j\dot q_j + f_{c,j}s_j + o_j`.

    Column ``j`` is joint j's viscous term, ``nv + j`` its Coulomb term (``sign``
    is :math:`\operatorname{sgn}\dot q`, or its filtered version) and ``2 nv + j``
    its offset; each row touches its own joint only.
    """
    samples, nv = velocity.shape
    out = np.zeros((samples * nv, 3 * nv))
    rows, joints = np.arange(samples * nv), np.tile(np.arange(nv), samples)
    out[rows, joints] = velocity.reshape(-1)
    out[rows, nv + joints] = sign.reshape(-1)
    out[rows, 2 * nv + joints] = 1.0
    return out


def condition_number(regressor: Matrix) -> float:
    """2-norm condition number of ``regressor`` with its columns scaled to unit norm (units do not matter).

    From the eigenvalues of the scaled Gram matrix (columns x columns, fast),
    or from the singular values when that squares a condition above 1e6
    beyond double precision.
    """
    norms = np.linalg.norm(regressor, axis=0)
    if regressor.size == 0 or not (norms > 0).all():
        return float("inf")
    scaled = regressor / norms
    eigenvalues = np.linalg.eigvalsh(scaled.T @ scaled)
    if eigenvalues[0] > 1e-12 * eigenvalues[-1]:
        return float(np.sqrt(eigenvalues[-1] / eigenvalues[0]))
    singular = np.linalg.svd(scaled, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")

r"""A rigid body's ten inertial parameters and their physical consistency (the pseudo-inertia matrix).

The parameters are Pinocchio's (``pinocchio.Inertia.toDynamicParameters``), in
the body's frame, about its origin:

.. math::

    \pi = (m,\; m c_x,\; m c_y,\; m c_z,\; I_{xx},\; I_{xy},\; I_{yy},\; I_{xz},\; I_{yz},\; I_{zz}),
    \qquad I = I_c + m\,[c]_\times^\top [c]_\times ,

linear in the joint torques (:mod:`nldob.identification.regressor`). A
parameter vector is *physically consistent* when it is the inertia of some
mass distribution: :math:`m > 0` and the rotational inertia about the centre
of mass satisfies the triangle inequalities. Both hold exactly when the
pseudo-inertia matrix

.. math::

    J(\pi) = \begin{pmatrix} \Sigma & m c \\ m c^\top & m \end{pmatrix},
    \qquad \Sigma = \tfrac12 \operatorname{tr}(I)\,\mathbf 1 - I ,

is positive definite (Wensing, Kim & Slotine 2018). :math:`J` is linear in
:math:`\pi` (Pinocchio's ``PseudoInertia``), so the consistent bodies form a
convex cone: the fit (:mod:`nldob.identification.fit`) keeps every body in it
with a log-determinant barrier, :math:`-\log\det J(\pi)`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.typing import Matrix, Vector

#: Names of the ten parameters, in Pinocchio's order.
PARAMETER_NAMES: tuple[str, ...] = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def parameters(inertia: pin.Inertia) -> Vector:
    """The ten parameters of a Pinocchio inertia (see the module docstring)."""
    return np.array(inertia.toDynamicParameters(), dtype=np.float64)


def inertia(values: Any) -> pin.Inertia:
    """The Pinocchio inertia of ten parameters (the mass must be positive)."""
    pi = _checks.vector("inertial parameters", values, 10)
    if not pi[0] > 0.0:
        raise InvalidParameterError(f"a body's mass must be positive, got {pi[0]!r}")
    return pin.Inertia.FromDynamicParameters(pi)


def pseudo_inertia(values: Any) -> Matrix:
    """The 4 x 4 pseudo-inertia J(pi) (``pinocchio.PseudoInertia``); positive definite exactly when consistent."""
    pi = _checks.vector("inertial parameters", values, 10)
    return np.array(pin.PseudoInertia.FromDynamicParameters(pi).toMatrix(), dtype=np.float64)


#: J(pi) = sum_k pi_k PSEUDO_INERTIA_BASIS[k]: the pseudo-inertia of each unit parameter (10, 4, 4).
PSEUDO_INERTIA_BASIS: np.ndarray = np.array([pseudo_inertia(unit) for unit in np.eye(10)])


def consistency_margin(values: Any) -> float:
    """The smallest eigenvalue of J(pi): positive for a physically consistent body."""
    return float(np.linalg.eigvalsh(pseudo_inertia(values))[0])


def nearest_consistent(values: Any, floor: float = 1e-6) -> Vector:
    """``values`` if J(pi) has every eigenvalue above ``floor`` times its largest, else the body with them raised there.

    Used for the fit's starting point: a URDF may hold a point mass or
    inertias that break a triangle inequality, which are on or beyond the
    boundary of the consistent bodies.
    """
    J = pseudo_inertia(values)
    eigenvalues, vectors = np.linalg.eigh(J)
    lowest = floor * max(float(eigenvalues[-1]), 1e-300)
    if eigenvalues[0] >= lowest:
        return np.array(values, dtype=np.float64)
    raised = (vectors * np.maximum(eigenvalues, lowest)) @ vectors.T
    return np.array(pin.PseudoInertia.FromMatrix(raised).toDynamicParameters(), dtype=np.float64)


def transform(placement: pin.SE3) -> Matrix:
    r"""The 10 x 10 matrix A with pi_parent = A pi_child for a body placed at ``placement`` in a parent frame.

    The pseudo-inertia moves as :math:`J' = T J T^\top` with :math:`T` the
    placement's homogeneous matrix (``SE3.homogeneous``), linear in :math:`\pi`:
    A is that map applied to the ten unit parameters.
    """
    T = np.array(placement.homogeneous)
    columns = [pin.PseudoInertia.FromMatrix(T @ J @ T.T).toDynamicParameters() for J in PSEUDO_INERTIA_BASIS]
    return np.asarray(np.array(columns, dtype=np.float64).T, dtype=np.float64)


def inertia_about_com(values: Any) -> tuple[float, Vector, Matrix]:
    """Mass, centre of mass (3,) and rotational inertia about it (3, 3) of ten parameters."""
    body = inertia(values)
    return float(body.mass), np.array(body.lever), np.array(body.inertia)

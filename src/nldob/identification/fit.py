r"""The physically consistent, regularized least-squares fit of inertial parameters and joint friction.

Model, per sample :math:`s` and joint :math:`j` (no contact):

.. math::

    \tau_{s,j} = \big(Y_s\,\pi\big)_j + y^{known}_{s,j} + b_j\,\dot q_{s,j}
        + f_{c,j}\,\operatorname{sgn}(\dot q_{s,j}) + o_j ,

with :math:`\pi` the parameters of the bodies being identified, each
physically consistent (its pseudo-inertia :math:`J(\pi_i) \succ 0`,
:mod:`nldob.inertial`), :math:`y^{known}` the torque of the
bodies kept as they are, and per joint a viscous
:math:`b_j \ge 0`, a Coulomb :math:`f_{c,j} \ge 0` and an offset :math:`o_j`.
The fit is a maximum a posteriori estimate with Gaussian errors and a
Gaussian prior centred on the URDF's values:

.. math::

    \min_{\pi,\,b,\,f_c,\,o}\;
    \sum_{s,j} \frac{r_{s,j}^2}{\sigma_j^2}
    + \sum_i \Big\lVert \frac{\pi_i - \pi_i^0}{\kappa_i\,s_i} \Big\rVert^2
    + \sum_j \Big\lVert \frac{\phi_j - \phi_j^0}{\kappa_f\,s_{f,j}} \Big\rVert^2 ,

subject to :math:`J(\pi_i) \succ 0`, :math:`b, f_c \ge 0`: a convex quadratic
over a convex set, minimized by a log-determinant barrier method
(:func:`_barrier_minimize`). :math:`\sigma_j` is each
joint's residual RMS after an unconstrained fit of the base parameters
(Gautier's weighted least squares); :math:`s_i` the typical size of each of a
body's parameters (its URDF mass :math:`m^0`, :math:`m^0\ell`, :math:`m^0\ell^2`
with :math:`\ell` its centre-of-mass distance or radius of gyration, at least
2 cm) and :math:`\kappa_i` the prior's relative uncertainty. Where the logs
excite a direction, the data's weight (thousands of samples) overwhelms the
prior; where they do not, the prior keeps the URDF's value.

Reported: per joint :math:`R^2 = 1 - \sum r^2/\sum (\tau - \bar\tau)^2` and the
residual RMS; the condition number of the base regressor with the friction
columns (columns scaled to unit norm); and the *unexcited* parameters: in the
linearized problem over the base parameters :math:`\beta = T\pi` and the
friction, those whose posterior standard deviation is more than
:data:`UNEXCITED_RATIO` of their prior one (the logs removed less than half of
the uncertainty), with the prior covariance :math:`T\,\mathrm{diag}(\kappa s)^2 T^\top`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nldob.exceptions import InvalidParameterError
from nldob.identification.regressor import BaseParameters, condition_number, friction_regressor
from nldob.inertial import PSEUDO_INERTIA_BASIS, nearest_consistent
from nldob.typing import Matrix, Vector

#: A parameter is unexcited when the logs leave more than this fraction of its prior standard deviation.
UNEXCITED_RATIO = 0.5
#: Relative prior uncertainty of friction: a Coulomb level or offset as large as the joint's RMS torque,
#: a viscous coefficient that gives that torque at :data:`FRICTION_SPEED`.
FRICTION_UNCERTAINTY = 1.0
#: Speed of the viscous prior's scale [rad/s or m/s].
FRICTION_SPEED = 1.0
FRICTION_TERMS: tuple[str, ...] = ("viscous", "coulomb", "offset")
#: The barrier method stops at this duality gap (the objective is half a chi-square).
DUALITY_GAP = 1e-3


@dataclass(frozen=True)
class BodyPrior:
    """What is assumed of a body before the logs: the prior of the fit.

    Attributes:
        name: The body (its URDF link, or ``"payload"``).
        parameters: Prior mean, the ten inertial parameters (:mod:`~nldob.inertial`).
        scale: Typical size of each parameter (10,).
        uncertainty: Relative standard deviation of the prior.
    """

    name: str
    parameters: Vector
    scale: Vector
    uncertainty: float


@dataclass(frozen=True)
class Problem:
    r"""The data of a fit, rows sample-major (row ``s * nv + j`` is joint j of sample s).

    Attributes:
        regressor: Columns of the identified bodies' parameters (S * nv, 10 B).
        known: Torque of the parameters not identified (S * nv,).
        torque: Applied torque (S, nv).
        velocity: Velocity (S, nv).
        sign: Filtered sgn(velocity) (S, nv).
        used: Which (sample, joint) equations are fitted (S, nv): those of a joint moving faster
            than the identification's ``min_speed`` (at rest, Coulomb friction is anywhere in
            :math:`[-f_c, f_c]`, not :math:`f_c\operatorname{sgn}\dot q`).
        bodies: One prior per identified body (B).
        base: The base parameters of the regressor's columns (from random states).
        joint_names: One per velocity coordinate.
        friction_prior: Prior viscous and Coulomb coefficients (2, nv).
    """

    regressor: Matrix
    known: Vector
    torque: Matrix
    velocity: Matrix
    sign: Matrix
    used: np.ndarray
    bodies: tuple[BodyPrior, ...]
    base: BaseParameters
    joint_names: tuple[str, ...]
    friction_prior: Matrix


@dataclass(frozen=True)
class Fit:
    """The result of :func:`solve`.

    Attributes:
        parameters: Identified parameters of each body (B, 10), physically consistent.
        viscous: Viscous coefficient per joint (nv,).
        coulomb: Coulomb level per joint (nv,).
        offset: Torque offset per joint (nv,).
        r2: Coefficient of determination per joint (nv,); ``nan`` for a joint never fitted.
        rms: Residual RMS per joint (nv,), on the equations fitted.
        noise: The per-joint error level sigma the rows were weighted by (nv,).
        condition_number: Of the base regressor and friction columns, columns scaled to unit norm.
        base: The base parameters; ``base_values`` are their identified values.
        base_values: (r,).
        unexcited: The base parameters and friction terms the logs left to the prior, described.
        samples: Samples fitted (equations per joint: ``used`` of the problem).
        joint_names: One per joint.
        notes: How the optimizer ended.
    """

    parameters: Matrix
    viscous: Vector
    coulomb: Vector
    offset: Vector
    r2: Vector
    rms: Vector
    noise: Vector
    condition_number: float
    base: BaseParameters
    base_values: Vector
    unexcited: tuple[str, ...]
    samples: int
    joint_names: tuple[str, ...]
    notes: tuple[str, ...] = field(default=())

    def table(self) -> str:
        """Per joint: R^2, residual RMS and the friction terms; then the condition number and the unexcited."""
        width = max([5, *(len(name) for name in self.joint_names)])
        lines = [f"{'joint':<{width}}  {'R^2':>7}  {'RMS':>9}  {'viscous':>9}  {'coulomb':>9}  {'offset':>9}"]
        for j, name in enumerate(self.joint_names):
            lines.append(
                f"{name:<{width}}  {self.r2[j]:>7.4f}  {self.rms[j]:>9.3g}  {self.viscous[j]:>9.4g}  "
                f"{self.coulomb[j]:>9.4g}  {self.offset[j]:>9.4g}"
            )
        lines.append(f"condition number of the base regressor: {self.condition_number:.4g} ({self.samples} samples)")
        unidentifiable = len(self.base.names) - self.base.rank
        lines.append(
            f"base parameters: {self.base.rank} of {len(self.base.names)} (the other {unidentifiable} combinations "
            "move no joint: left at the prior)"
        )
        if self.unexcited:
            lines.append(f"unexcited by the logs (left near the URDF's values): {len(self.unexcited)}")
            lines += [f"  {name}" for name in self.unexcited]
        else:
            lines.append("unexcited by the logs: none")
        return "\n".join(lines)


def solve(problem: Problem) -> Fit:
    """The maximum a posteriori fit of :class:`Problem` (see the module docstring)."""
    samples, nv = problem.torque.shape
    use = problem.used.reshape(-1).astype(np.float64)
    target = problem.torque.reshape(-1) - problem.known
    friction = friction_regressor(problem.velocity, problem.sign)
    base_columns = problem.regressor[:, list(problem.base.independent)]
    noise = _noise(base_columns, friction, target, use, nv)
    weights = np.tile(1.0 / noise, samples) * use  # rows left out weigh nothing
    counts = np.maximum(problem.used.sum(axis=0), 1)
    every_row = np.sqrt(np.mean(target.reshape(samples, nv) ** 2, axis=0))
    used_rows = np.sqrt(np.sum((target * use).reshape(samples, nv) ** 2, axis=0) / counts)
    torque_scale = np.where(problem.used.any(axis=0), used_rows, every_row) + 1e-9  # a still joint: all its rows
    friction_scale = np.concatenate([torque_scale / FRICTION_SPEED, torque_scale, torque_scale]) * FRICTION_UNCERTAINTY
    friction_mean = np.concatenate([problem.friction_prior[0], problem.friction_prior[1], np.zeros(nv)])
    body_mean = np.concatenate([body.parameters for body in problem.bodies])
    body_scale = np.concatenate([body.scale * body.uncertainty for body in problem.bodies])
    count = len(problem.bodies)
    data = np.hstack([problem.regressor, friction]) * weights[:, np.newaxis]
    scale = np.concatenate([body_scale, friction_scale])
    mean = np.concatenate([body_mean, friction_mean])
    gram = data.T @ data + np.diag(1.0 / scale**2)  # the objective is 1/2 z^T gram z - linear^T z + constant
    linear = data.T @ (target * weights) + mean / scale**2
    constant = 0.5 * float(np.sum((target * weights) ** 2) + np.sum((mean / scale) ** 2))
    z, outcome = _barrier_minimize(gram, linear, constant, count, nv, friction_scale[: 2 * nv])
    pi, phi = z[: 10 * count], z[10 * count :]
    error = (target - problem.regressor @ pi - friction @ phi).reshape(samples, nv) * problem.used
    mean_torque = np.sum(problem.torque * problem.used, axis=0) / counts
    spread = np.sum(((problem.torque - mean_torque) * problem.used) ** 2, axis=0)
    fitted = problem.used.sum(axis=0) > 0
    r2 = np.where(fitted & (spread > 0), 1.0 - np.sum(error**2, axis=0) / np.where(spread > 0, spread, 1.0), np.nan)
    excited = np.linalg.norm(friction, axis=0) > 0
    unexcited = _unexcited(problem, base_columns, friction, weights, body_scale, friction_scale)
    return Fit(
        parameters=pi.reshape(count, 10),
        viscous=phi[:nv].copy(),
        coulomb=phi[nv : 2 * nv].copy(),
        offset=phi[2 * nv :].copy(),
        r2=r2,
        rms=np.where(fitted, np.sqrt(np.sum(error**2, axis=0) / counts), np.nan),
        noise=noise,
        condition_number=condition_number(np.hstack([base_columns, friction[:, excited]])),
        base=problem.base,
        base_values=problem.base.matrix @ pi,
        unexcited=unexcited,
        samples=samples,
        joint_names=problem.joint_names,
        notes=(outcome,),
    )


def _barrier_minimize(
    gram: Matrix, linear: Vector, constant: float, count: int, nv: int, friction_scale: Vector
) -> tuple[Vector, str]:
    r"""Minimize the convex quadratic over consistent bodies and non-negative friction: a barrier method.

    The unconstrained minimum :math:`G^{-1}g` is the answer when its bodies are
    consistent and its friction positive (the constraints are then inactive).
    Otherwise it is moved into the domain (each body to the nearest one whose
    pseudo-inertia has eigenvalues above 1e-3 of its largest, friction to at
    least 1e-3 of its prior scale) to start from, with the barrier weight
    :math:`t_0 = m / (f(z_0) - f(G^{-1}g))` set by how far that start can be
    from the optimum.

    The unknowns are :math:`z = (\pi_1, \dots, \pi_B, b, f_c, o)`. For a
    barrier weight :math:`t`, Newton's method with a backtracking line search
    (that never leaves the domain) minimizes

    .. math::

        t\,\big(\tfrac12 z^\top G z - g^\top z\big) - \sum_i \log\det J(\pi_i)
            - \sum_j \log b_j - \sum_j \log f_{c,j} ,

    whose gradient and Hessian for a body are :math:`-\operatorname{tr}(J^{-1}E_k)`
    and :math:`\operatorname{tr}(J^{-1}E_k J^{-1}E_l)`, with :math:`J = \sum_k \pi_k E_k`
    (:data:`~nldob.inertial.PSEUDO_INERTIA_BASIS`). :math:`t`
    grows tenfold until the duality gap :math:`m/t` (:math:`m = 4B + 2n` the
    barrier's degree) is below :data:`DUALITY_GAP` (Boyd & Vandenberghe 2004,
    Sec. 11.3). The objective is half a chi-square, so a gap of 1e-3 moves no
    parameter by more than a small fraction of its uncertainty; the problem is
    convex, so this is its global minimum, with every body strictly consistent.
    """
    import scipy.linalg  # imported here, as in nldob.friction: scipy takes ~0.3 s to import

    degree = 4 * count + 2 * nv
    bounded = slice(10 * count, 10 * count + 2 * nv)
    basis = PSEUDO_INERTIA_BASIS

    def objective(z: Vector) -> float:
        return float(0.5 * z @ gram @ z - linear @ z + constant)

    def barrier(z: Vector, derivatives: bool) -> tuple[float, Vector, Matrix]:
        value, gradient, hessian = 0.0, np.zeros(z.size), np.zeros((z.size, z.size))
        for i in range(count):
            J = np.tensordot(z[10 * i : 10 * i + 10], basis, axes=1)
            try:
                L = np.linalg.cholesky(J)
            except np.linalg.LinAlgError:
                return math.inf, gradient, hessian
            value -= 2.0 * float(np.sum(np.log(np.diag(L))))
            if derivatives:
                M = np.linalg.solve(J, basis.transpose(1, 0, 2).reshape(4, 40)).reshape(4, 10, 4).transpose(1, 0, 2)
                block = slice(10 * i, 10 * i + 10)
                gradient[block] = -np.trace(M, axis1=1, axis2=2)
                hessian[block, block] = np.einsum("kij,lji->kl", M, M)
        positive = z[bounded]
        if (positive <= 0).any():
            return math.inf, gradient, hessian
        value -= float(np.sum(np.log(positive)))
        gradient[bounded] = -1.0 / positive
        hessian[bounded, bounded] = np.diag(1.0 / positive**2)
        return value, gradient, hessian

    diagonal = 1.0 / np.sqrt(np.diag(gram))  # Jacobi scaling of the Newton systems
    free = diagonal * np.linalg.lstsq(gram * diagonal[:, None] * diagonal[None, :], diagonal * linear, rcond=None)[0]
    if math.isfinite(barrier(free, False)[0]):
        return free, "the unconstrained optimum is physically consistent"
    bodies = [nearest_consistent(free[10 * i : 10 * i + 10], 1e-3) for i in range(count)]
    z = np.concatenate([*bodies, np.maximum(free[bounded], 1e-3 * friction_scale), free[10 * count + 2 * nv :]])
    if not math.isfinite(barrier(z, False)[0]):
        raise InvalidParameterError("the fit's starting point is not strictly consistent")  # pragma: no cover
    t = degree / max(objective(z) - objective(free), DUALITY_GAP)
    newton = 0
    while True:
        for _ in range(100):
            value, gradient, hessian = barrier(z, True)
            gradient = t * (gram @ z - linear) + gradient
            scaled = (t * gram + hessian) * diagonal[:, None] * diagonal[None, :]
            try:  # Cholesky; a noise-free log makes the system ill-conditioned across (not along) the data
                step = -diagonal * scipy.linalg.cho_solve(scipy.linalg.cho_factor(scaled), diagonal * gradient)
            except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
                step = -diagonal * np.linalg.lstsq(scaled, diagonal * gradient, rcond=None)[0]
            decrement = float(-gradient @ step)
            newton += 1
            if decrement < 1e-6:  # t f - log det is within 1e-6 of its minimum for this t
                break
            slope, curvature = float((gram @ z - linear) @ step), float(step @ gram @ step)
            size = 1.0  # Armijo backtracking; the quadratic's change is computed exactly (no cancellation)
            while size > 1e-12:
                change = barrier(z + size * step, False)[0] - value
                if change + t * (size * slope + 0.5 * size**2 * curvature) <= -0.25 * size * decrement:
                    break
                size *= 0.5
            z = z + size * step
        if degree / t < DUALITY_GAP:
            return z, f"barrier method: duality gap {degree / t:.2g} after {newton} Newton steps"
        t *= 10.0


def _noise(base_columns: Matrix, friction: Matrix, target: Vector, use: Vector, nv: int) -> Vector:
    """Per-joint residual RMS of the unconstrained base-parameter fit on the rows used.

    Floored at 1e-6 of the joint's RMS torque (and 1e-12), so noise-free
    simulated logs do not give infinite weights.
    """
    X = np.hstack([base_columns, friction]) * use[:, np.newaxis]
    solution, *_ = np.linalg.lstsq(X, target * use, rcond=None)
    residual = ((target - X @ solution) * use).reshape(-1, nv)
    rows = use.reshape(-1, nv).sum(axis=0)
    dof = X.shape[1] / nv  # parameters per joint, on average
    rms = np.sqrt(np.sum(residual**2, axis=0) / np.maximum(rows - dof, 1.0))
    floor = 1e-6 * np.sqrt(np.sum((target * use).reshape(-1, nv) ** 2, axis=0) / np.maximum(rows, 1.0)) + 1e-12
    return np.asarray(np.maximum(rms, floor), dtype=np.float64)


def _unexcited(
    problem: Problem,
    base_columns: Matrix,
    friction: Matrix,
    weights: Vector,
    body_scale: Vector,
    friction_scale: Vector,
) -> tuple[str, ...]:
    """Base parameters and friction terms whose posterior std is above UNEXCITED_RATIO of the prior's."""
    T = problem.base.matrix
    prior = np.zeros((T.shape[0] + friction.shape[1],) * 2)
    prior[: T.shape[0], : T.shape[0]] = (T * body_scale**2) @ T.T
    prior[T.shape[0] :, T.shape[0] :] = np.diag(friction_scale**2)
    X = np.hstack([base_columns, friction]) * weights[:, np.newaxis]
    information = X.T @ X + np.linalg.inv(prior)
    posterior = np.linalg.inv(information)
    ratio = np.sqrt(np.clip(np.diag(posterior) / np.diag(prior), 0.0, None))
    names = [problem.base.describe(i) for i in range(T.shape[0])]
    names += [f"{joint}.{term}" for term in FRICTION_TERMS for joint in problem.joint_names]
    return tuple(
        f"{name} (posterior/prior std {r:.2f})" for name, r in zip(names, ratio, strict=True) if r > UNEXCITED_RATIO
    )

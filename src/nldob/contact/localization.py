r"""The contact point and force: the single point force on a link's surface that best explains the residual.

A force :math:`f` (world frame) at a world point :math:`p` of the body moved
by joint :math:`i` produces the joint torque

.. math::

    \tau_l = f\cdot\big(J_{v,l} + J_{\omega,l}\times(p - o_i)\big),

with the joint's Jacobian :math:`J = (J_v; J_\omega)` at its origin
:math:`o_i` in world-aligned axes (``pinocchio.computeJointJacobians``,
``getJointJacobian`` in ``LOCAL_WORLD_ALIGNED``). Weighting each joint by the
inverse of its threshold, :math:`W = \mathrm{diag}(1/T_j)` (a joint is
trusted in proportion to how quiet it is without contact; the weights are
clipped to within :data:`WEIGHT_SPAN` of the largest, which keeps the least
squares well conditioned when some threshold is nearly zero), the force at a
candidate point is the least-squares solution of :math:`W A_p f \approx W r`
(:math:`A_p` the nv x 3 map above), constrained to the friction cone
:math:`\lVert f_t\rVert \le \mu\,(-f\cdot n_p)` about the inward normal
(:math:`n_p` the outward normal: a contact pushes, and its tangential part is
bounded by friction), with a generous :data:`FRICTION` :math:`\mu = 1` that
ordinary materials stay within. The cone is what tells apart the points that
would explain the torques with a force along or out of the surface, a
frequent ambiguity when the torques fix the point only up to a few isolated
solutions. The fit's residual is
:math:`\rho = \lVert W(A_p f - r)\rVert / \lVert W r\rVert`.

1. *How many joints fix the point.* A point on a surface and a force are
   five unknowns; the joints supporting a body give as many independent
   equations as the rank :math:`\rho` of its Jacobian :math:`J` (singular
   values above :data:`RANK_TOLERANCE` of the largest): six away from
   singularities for a six-joint chain, fewer for a link with fewer joints.
2. *Each candidate body* (:mod:`nldob.contact.isolation`) is fitted on its
   surfaces (:mod:`nldob.contact.geometry`). Every surface sample is scored;
   where :math:`\rho \ge 5`, around the :data:`STARTS` best samples at least two spacings apart, the
   surface within 1.5 spacings is sampled again :data:`REFINE` times finer, and the
   best of those is polished by least squares (``scipy.optimize.least_squares``)
   over offsets in its tangent plane, within one spacing, then projected back
   onto the mesh along its normal. Where :math:`\rho = 6` the torques fix the
   whole wrench, the weighted least-squares :math:`(f, m)` at :math:`o_i`, and
   its central axis :math:`p_0 + t f`, :math:`p_0 = o_i + f\times m/\lvert
   f\rvert^2`, is the line of action; its first entry into the body's
   triangles along :math:`f` (Möller–Trumbore, :math:`f\cdot n < 0`: a push
   from outside reaches it first) is the body's point, unless a refined
   sample explains the torques better by more than :data:`NOISE_ALLOWANCE`
   (other intersections of the line explain them just as well). Otherwise
   the body's point is its best refined sample. A body without a surface gets the point of the line of
   action nearest :math:`o_i` (``method="line"``), if the wrench is fixed.
3. *The body.* Every candidate body (the body of the most distal significant
   joint and every body after it) is fitted, and those whose fit explains the
   torques as well as the best body's to within :data:`NOISE_ALLOWANCE` (in
   squared thresholds: with :math:`W = 1/T`, a misfit of one threshold) are
   the *candidates* the torques cannot tell apart (:attr:`Localization.candidates`,
   most proximal first). The reported link is the most proximal of them. A
   more distal body seldom explains the torques worse (a six-joint wrist can
   produce almost any torque pattern with a suitable line of action), so the
   proximal preference keeps a push on the forearm from being put on the
   wrist because the wrist joints' small residuals are noise: the isolation
   rule of Haddadin et al. (the most distal significant joint) made
   quantitative. The comparison is made after the refinement, since a force
   of tens of newtons a centimetre off the true point misfits the torques by
   several thresholds. The reverse happens too: a force through the last
   joint's axis puts no torque on it, and its parent body explains the
   torques as well, at the point where the same line of action enters the
   parent, or off the line with a larger force. So

   - the *point* is given only where it is pinned down: the candidates'
     points (on a line of action, its entries into the candidates' bodies)
     lie within :data:`POINT_SPREAD` of each other (``point_status``
     ``"fixed"``); otherwise the point is open along the line by the
     candidates' spread (:attr:`Localization.spread`), more than that, and no
     point is given (``"open"``);
   - the *force* is then the best-fitting candidate's (the one whose torques
     match the residual best), not the proximal one's.

4. Where :math:`\rho \le 4` a curve or more of the surface explains the
   torques: no point is reported (``method="none"``) and the force is the
   smallest among the samples that explain the torques as well as the best
   one to within :data:`NOISE_ALLOWANCE`, a lower bound on the contact force.

Non-convex links can have several entries, or several isolated solutions,
that explain the torques equally; the first entry along the force (a push
from outside reaches it first) or the best sample is taken.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.optimize

from nldob.contact.geometry import CollisionGeometry, LinkSurface, surface_samples
from nldob.model import RobotModel
from nldob.typing import Matrix, Vector

#: Relative singular value of a joint's Jacobian below which it counts as rank-deficient.
RANK_TOLERANCE = 1e-3
#: Largest ratio between two joints' weights (a joint 1000 times quieter than another counts 1000 times more).
WEIGHT_SPAN = 1e3
#: Friction coefficient of the cone a contact force must lie in (45 degrees about the inward normal).
FRICTION = 1.0
#: Directions on the cone's boundary tried when the unconstrained force leaves it (11 degrees apart).
CONE_DIRECTIONS = 32
#: Weighted squared misfit (in squared thresholds) within which a point "explains the torques as well".
NOISE_ALLOWANCE = 1.0
#: How much finer the second, local sampling of step 2 is.
REFINE = 4
#: Best coarse samples refined per surface.
STARTS = 3
#: Largest distance (m) between the candidate bodies' points for a point to be given (step 3).
POINT_SPREAD = 0.05


@dataclass(frozen=True)
class Localization:
    r"""The single point force that best explains a residual.

    Attributes:
        link: URDF link of the contact.
        joint: Pinocchio joint moving that link.
        point: Contact point, world frame (3,), or ``None`` where the torques do not fix it.
        force: Contact force, world frame (3,), N.
        residual: :math:`\rho`, the weighted residual of the fit relative to the weighted torque (0: exact).
        method: ``"surface"`` (on the collision geometry), ``"line"`` (on the line of action, no geometry)
            or ``"none"`` (no point).
        candidates: The links whose fits explain the torques equally well (within :data:`NOISE_ALLOWANCE`),
            most proximal first; ``link`` is the first.
        spread: Largest distance between the candidates' points (m): 0 for a single candidate, ``inf`` where
            one of them fixes no point, ``None`` where none does.
        point_status: ``"fixed"`` (a point is given), ``"open"`` (the candidates' points are more than
            :data:`POINT_SPREAD` apart: no point) or ``"none"`` (the torques fix no point on the body).
    """

    link: str
    joint: int
    point: Vector | None
    force: Vector
    residual: float
    method: str
    candidates: tuple[str, ...] = ()
    spread: float | None = None
    point_status: str = "none"


@dataclass(frozen=True)
class _Fit:
    """Point forces at many candidate points of one surface."""

    surface: LinkSurface
    points: Matrix
    normals: Matrix
    forces: Matrix
    squared: Vector  # weighted squared residuals


@dataclass(frozen=True)
class _Frame:
    """A joint's Jacobian at its origin (world axes), its origin and orientation, and the weighted data."""

    joint: int
    jacobian: Matrix
    origin: Vector
    rotation: Matrix
    weights: Vector
    y: Vector


class Localizer:
    """Finds the point force on the candidate links (see the module docstring).

    Args:
        robot: The robot.
        geometry: Its collision surfaces (``None``: lines of action only).
    """

    def __init__(self, robot: RobotModel, geometry: CollisionGeometry | None) -> None:
        """Keep a Pinocchio data of its own."""
        self.robot = robot
        self.geometry = geometry
        self._data = robot.model.createData()

    def localize(self, q: Vector, residual: Vector, weights: Vector, candidates: Sequence[int]) -> Localization | None:
        """The point force on the candidate joints' links (``None`` without candidates or any fit).

        Args:
            q: Configuration (nq,), checked.
            residual: The estimated external joint torque r (nv,).
            weights: :math:`1/T_j` per joint (nv,).
            candidates: Pinocchio joints whose links may carry the contact, most proximal first
                (:class:`~nldob.contact.isolation.KinematicTree`).
        """
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        weights = np.clip(weights, weights.max() / WEIGHT_SPAN, None)  # bounded conditioning
        y = weights * residual
        reference = float(y @ y) or 1.0
        fits = []
        for joint in candidates:
            frame = _Frame(
                joint,
                np.array(pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)),
                np.array(data.oMi[joint].translation),
                np.array(data.oMi[joint].rotation),
                weights,
                y,
            )
            found = self._on_body(frame, reference)
            if found is not None:
                fits.append(found)
        if not fits:
            return None
        return _choose(fits)

    # ------------------------------------------------------------ one body
    def _on_body(self, frame: _Frame, reference: float) -> tuple[float, Localization] | None:
        """The best point force on one joint's body and its weighted squared misfit."""
        surfaces = self.geometry.on_joint(frame.joint) if self.geometry is not None else []
        line = self._line_of_action(frame)
        if not surfaces:
            if line is None:
                return None
            point, force = line
            squared = float(_misfits(self._design(frame, point[None]), force[None], frame.y)[0])
            link = _link_name(self.robot, frame.joint)
            return squared, Localization(link, frame.joint, point, force, _relative(squared, reference), "line")
        coarse = [self._fit(frame, s, s.points, s.point_normals) for s in surfaces]
        rank = self._rank(frame)
        if rank <= 4:  # a curve of exact solutions passes near the samples: no refinement needed, no point given
            fit = min(coarse, key=lambda f: float(f.squared.min()))
            squared = float(fit.squared.min())
            near = [(f, np.flatnonzero(f.squared <= squared + NOISE_ALLOWANCE)) for f in coarse]
            sizes = [(float(np.linalg.norm(f.forces[k])), f, int(k)) for f, index in near for k in index]
            _, weakest, k = min(sizes, key=lambda item: item[0])
            residual = _relative(float(weakest.squared[k]), reference)
            return squared, Localization(weakest.surface.link, frame.joint, None, weakest.forces[k], residual, "none")
        options = [self._refine(frame, fit, k) for fit in coarse for k in _starts(fit, self.geometry)]
        squared, point, force, link = min(options, key=lambda option: option[0])
        hit = None if line is None else _entry(line[0], line[1], surfaces, frame.rotation, frame.origin)
        if hit is not None:  # the first entry of the line of action, unless a point explains the torques better
            entry, normal, surface = hit
            forces, misfit = _pushing_least_squares(self._design(frame, entry[None]), frame.y, normal[None])
            if misfit[0] <= squared + NOISE_ALLOWANCE:
                squared, point, force, link = float(misfit[0]), entry, forces[0], surface.link
        return squared, Localization(link, frame.joint, point, force, _relative(squared, reference), "surface")

    def _fit(self, frame: _Frame, surface: LinkSurface, points: Matrix, normals: Matrix) -> _Fit:
        """Pushing point forces at joint-frame ``points`` of ``surface`` (moved to the world here)."""
        world = points @ frame.rotation.T + frame.origin
        outward = normals @ frame.rotation.T
        forces, squared = _pushing_least_squares(self._design(frame, world), frame.y, outward)
        return _Fit(surface, world, outward, forces, squared)

    @staticmethod
    def _design(frame: _Frame, points: Matrix) -> np.ndarray:
        r""":math:`W A_p` for every point (P, nv, 3): row l is :math:`w_l (J_{v,l} + J_{\omega,l} \times (p - o))`."""
        linear, angular = frame.jacobian[:3].T, frame.jacobian[3:].T  # (nv, 3)
        arms = points - frame.origin
        return np.asarray(frame.weights[None, :, None] * (linear[None] + np.cross(angular[None], arms[:, None, :])))

    @staticmethod
    def _rank(frame: _Frame) -> int:
        """Numerical rank of the joint's 6 x nv Jacobian (singular values above :data:`RANK_TOLERANCE` of the top)."""
        s = np.linalg.svd(frame.jacobian, compute_uv=False)
        return int(np.sum(s > RANK_TOLERANCE * s[0])) if len(s) and s[0] > 0.0 else 0

    def _line_of_action(self, frame: _Frame) -> tuple[Vector, Vector] | None:
        """The point of the wrench's central axis nearest the joint origin and the force, if the wrench is fixed."""
        if self._rank(frame) < 6:
            return None
        U, s, Vt = np.linalg.svd(frame.weights[:, None] * frame.jacobian.T, full_matrices=False)
        wrench = Vt.T @ ((U.T @ frame.y) / s)
        force, moment = wrench[:3], wrench[3:]
        size = float(force @ force)
        if size == 0.0:
            return None
        return frame.origin + np.cross(force, moment) / size, force

    def _refine(self, frame: _Frame, fit: _Fit, k: int) -> tuple[float, Vector, Vector, str]:
        """Finer samples of the triangles near coarse sample ``k``, the best polished: (misfit, point, force, link)."""
        surface, spacing = fit.surface, self.geometry.spacing if self.geometry is not None else 0.0
        start = (float(fit.squared[k]), fit.points[k], fit.forces[k], surface.link)
        local = frame.rotation.T @ (fit.points[k] - frame.origin)
        centroids = surface.triangles.mean(axis=1)
        radii = np.linalg.norm(surface.triangles - centroids[:, None], axis=2).max(axis=1)
        near = np.linalg.norm(centroids - local, axis=1) <= 2.0 * spacing + radii
        points, normals = surface_samples(surface.triangles[near], surface.normals[near], spacing / REFINE)
        close = np.linalg.norm(points - local, axis=1) <= 1.5 * spacing  # the coarse sample's neighbourhood
        fine = self._fit(frame, surface, points[close], normals[close])
        best = int(np.argmin(fine.squared))
        if fine.squared[best] >= fit.squared[k]:
            return start
        point, normal = fine.points[best], fine.normals[best]
        tangent = np.linalg.svd(normal[None])[2][1:]  # two unit vectors orthogonal to the normal

        def misfit(offset: Vector) -> Vector:
            A = self._design(frame, (point + offset @ tangent)[None])
            force = _pushing_least_squares(A, frame.y, normal[None])[0]
            return np.asarray(np.einsum("ik,k->i", A[0], force[0]) - frame.y)

        step = scipy.optimize.least_squares(misfit, np.zeros(2), bounds=(-spacing, spacing), x_scale=spacing)
        moved = point + step.x @ tangent
        triangles = surface.triangles[near] @ frame.rotation.T + frame.origin
        t, hit = _intersections(moved, normal, triangles)  # back onto the mesh along the normal
        if hit.any():
            moved = moved + t[hit][np.argmin(np.abs(t[hit]))] * normal
            forces, squared = _pushing_least_squares(self._design(frame, moved[None]), frame.y, normal[None])
            if squared[0] < fine.squared[best]:
                return float(squared[0]), moved, forces[0], surface.link
        return float(fine.squared[best]), point, fine.forces[best], surface.link


def _choose(fits: list[tuple[float, Localization]]) -> Localization:
    """Step 3: the candidates among the bodies' fits (proximal first), the reported link, point and force."""
    good_enough = min(squared for squared, _ in fits) + NOISE_ALLOWANCE
    tied = [found for squared, found in fits if squared <= good_enough]
    chosen, best = tied[0], min(fits, key=lambda item: item[0])[1]  # the best fit is one of the tied
    names = tuple(dict.fromkeys(found.link for found in tied))
    points = [found.point for found in tied if found.point is not None]
    if not points:
        return dataclasses.replace(chosen, candidates=names, spread=None, point_status="none")
    spread = math.inf if len(points) < len(tied) else _diameter(np.array(points))
    if spread <= POINT_SPREAD:
        return dataclasses.replace(chosen, candidates=names, spread=spread, point_status="fixed")
    return dataclasses.replace(
        chosen,
        point=None,
        force=best.force,
        residual=best.residual,
        method="none",
        candidates=names,
        spread=spread,
        point_status="open",
    )


def _diameter(points: Matrix) -> float:
    """Largest distance between two of the points (0 for one)."""
    return float(np.linalg.norm(points[:, None] - points[None], axis=2).max())


def _starts(fit: _Fit, geometry: CollisionGeometry | None) -> list[int]:
    """The :data:`STARTS` best samples of a fit at least two sample spacings apart."""
    spacing = geometry.spacing if geometry is not None else 0.0
    chosen: list[int] = []
    for k in np.argsort(fit.squared)[: 50 * STARTS]:
        if all(np.linalg.norm(fit.points[k] - fit.points[j]) >= 2.0 * spacing for j in chosen):
            chosen.append(int(k))
            if len(chosen) == STARTS:
                break
    return chosen


def _misfits(A: np.ndarray, forces: Matrix, y: Vector) -> Vector:
    misfit = np.einsum("pik,pk->pi", A, forces) - y
    return np.asarray(np.einsum("pi,pi->p", misfit, misfit))


def _relative(squared: float, reference: float) -> float:
    return float(np.sqrt(max(squared, 0.0) / reference))


def _link_name(robot: RobotModel, joint: int) -> str:
    for frame in robot.model.frames:
        if frame.type == pin.FrameType.BODY and int(frame.parentJoint) == joint:
            return str(frame.name)
    return str(robot.model.names[joint])


def _pushing_least_squares(A: np.ndarray, y: Vector, normals: Matrix) -> tuple[Matrix, Vector]:
    r"""Least-squares forces :math:`A_p f \approx y` inside the friction cone of each point, and their misfits.

    Where the unconstrained solution leaves the cone, the optimum is on its boundary: for each of
    :data:`CONE_DIRECTIONS` unit directions :math:`u` of the boundary the best magnitude is
    :math:`s = \max(0, u\cdot b)/(u^\top G u)` (:math:`G = A^\top A`, :math:`b = A^\top y`), which lowers the
    squared misfit by :math:`s\,(u\cdot b)`; the best direction is kept (the apex, :math:`f = 0`, if none helps).
    """
    G = np.einsum("pik,pil->pkl", A, A)
    b = np.einsum("pik,i->pk", A, y)
    ridge = 1e-10 * np.trace(G, axis1=1, axis2=2)[:, None, None] + 1e-300
    forces = np.einsum("pkl,pl->pk", np.linalg.inv(G + ridge * np.eye(3)), b)
    inward = -normals
    cosine = 1.0 / np.sqrt(1.0 + FRICTION**2)
    outside = np.einsum("pk,pk->p", forces, inward) < cosine * np.linalg.norm(forces, axis=1)
    if outside.any():
        n = inward[outside]
        helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        first = np.cross(n, helper)
        first /= np.linalg.norm(first, axis=1, keepdims=True)
        second = np.cross(n, first)
        phi = 2.0 * np.pi * np.arange(CONE_DIRECTIONS) / CONE_DIRECTIONS
        sine = FRICTION * cosine
        u = cosine * n[:, None] + sine * (
            np.cos(phi)[None, :, None] * first[:, None] + np.sin(phi)[None, :, None] * second[:, None]
        )
        ub = np.einsum("pak,pk->pa", u, b[outside])
        uGu = np.einsum("pak,pkl,pal->pa", u, G[outside], u)
        size = np.maximum(ub, 0.0) / np.maximum(uGu, 1e-300)
        best = np.argmax(size * ub, axis=1)
        rows = np.arange(len(best))
        forces[outside] = size[rows, best, None] * u[rows, best]
    return forces, _misfits(A, forces, y)


def _entry(
    point: Vector, direction: Vector, surfaces: list[LinkSurface], rotation: Matrix, origin: Vector
) -> tuple[Vector, Vector, LinkSurface] | None:
    """First entry of the line ``point + t direction`` into the surfaces' triangles along ``direction`` (f.n < 0)."""
    best: tuple[float, Vector, Vector, LinkSurface] | None = None
    unit = direction / np.linalg.norm(direction)
    for surface in surfaces:
        triangles = surface.triangles @ rotation.T + origin
        normals = surface.normals @ rotation.T
        facing = normals @ unit < 0.0
        if not facing.any():
            continue
        t, hit = _intersections(point, unit, triangles[facing])
        if hit.any():
            k = int(np.argmin(np.where(hit, t, np.inf)))
            if best is None or t[k] < best[0]:
                best = (float(t[k]), point + t[k] * unit, normals[facing][k], surface)
    return None if best is None else (best[1], best[2], best[3])


def _intersections(point: Vector, unit: Vector, triangles: np.ndarray) -> tuple[Vector, np.ndarray]:
    """Möller–Trumbore: line parameter of the intersection with each triangle, and whether it hits inside."""
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    h = np.cross(unit, e2)
    det = np.einsum("tk,tk->t", e1, h)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = point - v0
    u = inv * np.einsum("tk,tk->t", s, h)
    qv = np.cross(s, e1)
    v = inv * (qv @ unit)
    t = inv * np.einsum("tk,tk->t", e2, qv)
    return t, ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0)

r"""Excitation trajectories: finite Fourier series chosen for a well-conditioned regressor.

Each joint follows a finite Fourier series (Swevers, Ganseman, Tükel, De
Schutter & Van Brussel 1997) of fundamental :math:`\omega_f = 2\pi/T` and
:math:`L` harmonics,

.. math::

    q_j(t) = c_j + \alpha_j \sum_{l=1}^{L} \Big(\frac{a_{jl}}{l\omega_f}\sin(l\omega_f t)
        - \frac{b_{jl}}{l\omega_f}\cos(l\omega_f t)\Big),

periodic over :math:`T` (so a log of several periods can be averaged, and
it ends as it starts). Eliminating :math:`a_{j1} = -\sum_{l>1} a_{jl}` and
:math:`b_{j1} = -\sum_{l>1} l\,b_{jl}` makes the velocity and the
acceleration zero at :math:`t = 0` and at every multiple of :math:`T`: the
robot starts and stops at rest. For given coefficients the amplitude
:math:`\alpha_j` and the centre :math:`c_j` are the largest that keep the
joint within its position range (the URDF's limits, and at most
``excursion`` from ``center``) and below ``speed`` times its URDF velocity
limit, checked on a grid of :data:`GRID_PER_PERIOD` points per period, so
every candidate is feasible.

The coefficients minimize the condition number of the base regressor with
the friction columns (:func:`nldob.identification.regressor.condition_number`,
columns scaled to unit norm) over :data:`SAMPLES_PER_PERIOD` instants:
``scipy.optimize.minimize`` (L-BFGS-B, finite-difference gradients) from the
best of a few random draws. The condition number is local (a different seed
gives a different, similar trajectory); what it guarantees is that every
base parameter is excited.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.identification import regressor
from nldob.io.writers import atomic_path
from nldob.model import RobotModel
from nldob.typing import Matrix, Vector

#: Longest period of one repetition [s] (a fundamental of 0.1 Hz, as in Swevers et al.).
MAX_PERIOD = 10.0
#: Points per period on which the limits are checked.
GRID_PER_PERIOD = 2000
#: Instants per period at which the regressor's condition number is evaluated.
SAMPLES_PER_PERIOD = 120
#: Random draws of coefficients before the local optimization.
DRAWS = 8
#: The amplitudes keep this fraction of the limits (the limits are checked on a grid, not everywhere).
MARGIN = 0.99
#: Longest excitation [s]: a day (identification runs last minutes).
MAX_DURATION = 86_400.0
#: Most harmonics per joint (each adds two free coefficients per joint to the optimization).
MAX_HARMONICS = 50
#: Most rows of :meth:`FourierTrajectory.write_csv` (a day at 500 Hz is 43.2 million).
MAX_ROWS = 50_000_000
#: Rows computed and written at a time by :meth:`FourierTrajectory.write_csv` (bounded memory).
CSV_BLOCK = 100_000


@dataclass(frozen=True)
class FourierTrajectory:
    """A joint trajectory given by finite Fourier series (see the module docstring).

    Attributes:
        joint_names: One per joint.
        period: T [s].
        duration: Length of the trajectory [s], a whole number of periods.
        center: c_j (nv,).
        sine: Velocity coefficients a_jl, amplitudes included (nv, L).
        cosine: Velocity coefficients b_jl, amplitudes included (nv, L).
        condition_number: Of the base regressor with friction over one period.
    """

    joint_names: tuple[str, ...]
    period: float
    duration: float
    center: Vector
    sine: Matrix
    cosine: Matrix
    condition_number: float

    def evaluate(self, t: Any) -> tuple[Matrix, Matrix, Matrix]:
        """Positions, velocities and accelerations at times ``t`` (N,), each (N, nv)."""
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        return _evaluate(self.center, self.sine, self.cosine, 2.0 * math.pi / self.period, times)

    def write_csv(self, path: str | os.PathLike[str], rate: float = 500.0) -> Path:
        """Write ``t`` and ``position.J``, ``velocity.J``, ``acceleration.J`` per joint at ``rate`` Hz (atomically).

        The rows are computed and written :data:`CSV_BLOCK` at a time, so memory stays bounded.

        Raises:
            InvalidParameterError: A rate that is not positive, or more than :data:`MAX_ROWS` rows.
        """
        step = 1.0 / _checks.positive("rate", rate)
        rows = self.duration / step + 1.0
        if not rows <= MAX_ROWS:
            raise InvalidParameterError(
                f"{self.duration:g} s at {rate:g} Hz is {rows:.3g} rows, more than the {MAX_ROWS} written at most; "
                "lower the rate or the duration"
            )
        count = round(self.duration / step) + 1
        header = [
            "t",
            *(f"{field}.{name}" for field in ("position", "velocity", "acceleration") for name in self.joint_names),
        ]
        with atomic_path(path) as temporary, Path(temporary).open("w", encoding="utf-8") as handle:
            handle.write(",".join(header) + "\n")
            for start in range(0, count, CSV_BLOCK):
                times = step * np.arange(start, min(start + CSV_BLOCK, count))
                q, v, a = self.evaluate(times)
                np.savetxt(handle, np.column_stack([times, q, v, a]), delimiter=",")
        return Path(path)


def optimize_excitation(
    robot: RobotModel,
    duration: float,
    harmonics: int = 5,
    period: float | None = None,
    center: Any = None,
    excursion: float = 1.0,
    speed: float = 0.5,
    seed: int = 0,
    iterations: int = 60,
    progress: Callable[[int, int], None] | None = None,
) -> FourierTrajectory:
    """A Fourier-series excitation within the robot's limits, chosen for a well-conditioned regressor.

    Args:
        robot: A fixed-base robot with one-DoF joints and position and velocity limits.
        duration: Length [s]; rounded up to a whole number of periods.
        harmonics: L, harmonics per joint (>= 2).
        period: T [s]; default the duration split into periods of at most :data:`MAX_PERIOD`.
        center: Central joint angles (nv,); default the middle of the position limits.
        excursion: Largest distance from ``center`` per joint [rad or m].
        speed: Fraction of the URDF velocity limit allowed, in (0, 1].
        seed: Seed of the random starting coefficients.
        iterations: Iterations of the local optimization (0: the best random draw).
        progress: Called with (steps done, steps in all) after each random draw and each
            iteration of the local optimization (it may stop early: the last call is then all done).

    Raises:
        InvalidParameterError: A bad argument, a floating base, joints without limits, or a
            ``center`` outside the limits.
    """
    if robot.floating_base or not robot.accepts_joint_angles:
        raise InvalidParameterError(f"excitation needs a fixed-base robot with one-DoF joints; {robot!r} is not")
    length = _checks.positive("duration", duration)
    if length > MAX_DURATION:
        raise InvalidParameterError(
            f"duration must be at most {MAX_DURATION:g} s (a day), got {length:g}; an excitation repeats its "
            "period: record it several times instead"
        )
    count = _checks.count("harmonics", harmonics, 2, MAX_HARMONICS)
    if period is None:
        periods = math.ceil(length / MAX_PERIOD)
        cycle = length / periods
    else:
        cycle = _checks.positive("period", period)
        periods = max(1, math.ceil(length / cycle - 1e-9))
    fraction = _checks.positive("speed", speed)
    if fraction > 1.0:
        raise InvalidParameterError(f"speed is a fraction of the URDF velocity limit, at most 1, got {speed!r}")
    lower, upper, middle = _position_range(robot, center, _checks.positive("excursion", excursion))
    velocity_limit = fraction * np.array(robot.model.velocityLimit, dtype=np.float64)
    if not (np.isfinite(velocity_limit) & (velocity_limit > 0)).all():
        raise InvalidParameterError(f"{robot.name}'s URDF needs a positive velocity limit for every joint")
    omega = 2.0 * math.pi / cycle
    grid = np.linspace(0.0, cycle, GRID_PER_PERIOD, endpoint=False)
    instants = np.linspace(0.0, cycle, SAMPLES_PER_PERIOD, endpoint=False)
    Q, V, A = regressor.random_states(robot, np.random.default_rng(seed), 10 * (int(robot.model.njoints) - 1))
    names = regressor.body_parameter_names(regressor.body_names(robot.model))
    base = regressor.base_parameters(regressor.torque_regressor(robot.model, Q, V, A), names)

    half_range = np.minimum(middle - lower, upper - middle)

    def feasible(free: Vector) -> tuple[Vector, Matrix, Matrix]:
        sine, cosine = _coefficients(free.reshape(2, robot.nv, count - 1))
        q, v, _ = _evaluate(np.zeros(robot.nv), sine, cosine, omega, grid)
        low, high = q.min(axis=0), q.max(axis=0)
        scale = MARGIN * np.minimum(2.0 * half_range / (high - low), velocity_limit / np.abs(v).max(axis=0))
        return middle - scale * 0.5 * (low + high), sine * scale[:, None], cosine * scale[:, None]

    def cost(free: Vector, smooth: bool = True) -> float:
        centre, sine, cosine = feasible(free)
        q, v, a = _evaluate(centre, sine, cosine, omega, instants)
        sign = np.tanh(v / (0.05 * velocity_limit)) if smooth else np.sign(v)
        return math.log(_condition(robot, base.independent, q, v, a, sign))

    rng = np.random.default_rng(seed)
    draws = [rng.normal(size=2 * robot.nv * (count - 1)) for _ in range(DRAWS)]
    steps, done = DRAWS + max(0, iterations), 0

    def step(*_: object) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(min(done, steps), steps)

    costs = []
    for draw in draws:
        costs.append(cost(draw))
        step()
    best = draws[int(np.argmin(costs))]
    if iterations > 0:
        import scipy.optimize  # imported here, as in nldob.friction: scipy takes ~0.5 s to import

        options = {"maxiter": iterations}
        best = scipy.optimize.minimize(cost, best, method="L-BFGS-B", options=options, callback=step).x
    if progress is not None:
        progress(steps, steps)
    centre, sine, cosine = feasible(best)
    return FourierTrajectory(
        joint_names=robot.dof_names,
        period=cycle,
        duration=periods * cycle,
        center=centre,
        sine=sine,
        cosine=cosine,
        condition_number=math.exp(cost(best, smooth=False)),
    )


def _position_range(robot: RobotModel, center: Any, excursion: float) -> tuple[Vector, Vector, Vector]:
    """Lower and upper bounds and the centre of each joint's motion."""
    lower = np.array(robot.model.lowerPositionLimit, dtype=np.float64)
    upper = np.array(robot.model.upperPositionLimit, dtype=np.float64)
    if robot.nq != robot.nv:  # continuous joints: no position limit
        lower, upper = np.full(robot.nv, -np.inf), np.full(robot.nv, np.inf)
    bounded = (np.abs(lower) < 1e6) & (np.abs(upper) < 1e6)
    middle = np.where(bounded, 0.5 * (lower + upper), 0.0)
    if center is not None:
        middle = _checks.vector("center", center, robot.nv).copy()
        outside = (middle < lower) | (middle > upper)
        if outside.any():
            j = int(np.flatnonzero(outside)[0])
            raise InvalidParameterError(
                f"center of {robot.dof_names[j]} is {middle[j]:g}, outside its limits [{lower[j]:g}, {upper[j]:g}]"
            )
    low = np.where(bounded, np.maximum(lower, middle - excursion), middle - excursion)
    high = np.where(bounded, np.minimum(upper, middle + excursion), middle + excursion)
    return low, high, middle


def _coefficients(free: np.ndarray) -> tuple[Matrix, Matrix]:
    """Sine and cosine coefficients (nv, L) from those of harmonics 2..L, with v(0) = a(0) = 0."""
    sine_rest, cosine_rest = free[0], free[1]
    harmonics = np.arange(2, sine_rest.shape[1] + 2)
    sine = np.column_stack([-sine_rest.sum(axis=1), sine_rest])
    cosine = np.column_stack([-(cosine_rest * harmonics).sum(axis=1), cosine_rest])
    return sine, cosine


def _evaluate(center: Vector, sine: Matrix, cosine: Matrix, omega: float, t: Vector) -> tuple[Matrix, Matrix, Matrix]:
    """q, v, a of the series at times t, each (N, nv)."""
    frequencies = omega * np.arange(1, sine.shape[1] + 1)
    phase = np.multiply.outer(t, frequencies)  # (N, L)
    s, c = np.sin(phase), np.cos(phase)
    q = center + (s / frequencies) @ sine.T - (c / frequencies) @ cosine.T
    v = c @ sine.T + s @ cosine.T
    a = (-s * frequencies) @ sine.T + (c * frequencies) @ cosine.T
    return q, v, a


def _condition(robot: RobotModel, independent: tuple[int, ...], q: Matrix, v: Matrix, a: Matrix, sign: Matrix) -> float:
    """Condition number of the base regressor and friction columns of the samples (q as joint angles)."""
    configurations = np.array([robot.from_joint_angles(row) for row in q])
    rigid = regressor.torque_regressor(robot.model, configurations, v, a)[:, list(independent)]
    return regressor.condition_number(np.hstack([rigid, regressor.friction_regressor(v, sign)]))

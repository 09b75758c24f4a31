r"""Choosing the observer constant from a wanted bandwidth.

The nonlinear disturbance observer's error obeys :math:`\dot e = -c\,D(q)^{-1} e`
(constant disturbance). Along each eigenvector of :math:`D(q)` with eigenvalue
:math:`\lambda` it is a first-order low-pass with cut-off :math:`c/\lambda`
rad/s: fast on light distal joints, slow on heavy proximal ones, and changing
with the configuration. A gain that gives at least the wanted bandwidth
:math:`\omega = 2\pi f` in every direction and everywhere is therefore

.. math::

    c = \omega\,\max_q \lambda_{\max}(D(q)),

and the fastest direction then runs at :math:`c / \min_q \lambda_{\min}(D(q))`.
The forward-Euler step is stable only for :math:`c < 2\min_q\lambda_{\min}/\Delta t`.
The extremes are estimated from configurations drawn within the joint limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nldob import _checks
from nldob.model import RobotModel


@dataclass(frozen=True)
class GainChoice:
    """A gain for the nonlinear disturbance observer and what it implies.

    Attributes:
        gain: The observer constant c (N s/m or N m s/rad).
        bandwidth_hz: The bandwidth asked for (the slowest direction's cut-off).
        lambda_min: Smallest eigenvalue of D(q) seen over the samples.
        lambda_max: Largest eigenvalue of D(q) seen over the samples.
        fastest_hz: Cut-off of the fastest direction, ``gain / lambda_min / 2 pi``.
        euler_max_gain: Largest gain the forward-Euler step tolerates at ``dt``.
        dt: The sample period used for ``euler_max_gain``.
        samples: Number of configurations examined.
    """

    gain: float
    bandwidth_hz: float
    lambda_min: float
    lambda_max: float
    fastest_hz: float
    euler_max_gain: float
    dt: float
    samples: int

    def __str__(self) -> str:
        """One line per fact, for printing."""
        return (
            f"gain c = {self.gain:.4g} for >= {self.bandwidth_hz:g} Hz in every direction\n"
            f"eigenvalues of D(q) over {self.samples} configurations: [{self.lambda_min:.4g}, {self.lambda_max:.4g}]\n"
            f"bandwidth range: {self.bandwidth_hz:.4g} Hz (heaviest direction) to {self.fastest_hz:.4g} Hz (lightest)\n"
            f"forward Euler at dt = {self.dt:g} s needs gain < {self.euler_max_gain:.4g}"
        )


def inertia_eigenvalue_range(robot: RobotModel, samples: int = 200, seed: int = 0) -> tuple[float, float]:
    """Smallest and largest eigenvalue of D(q) over the neutral and ``samples`` random configurations."""
    if not isinstance(robot, RobotModel):
        raise TypeError(f"robot must be a RobotModel from nldob.load_robot, got {type(robot).__name__}")
    rng = np.random.default_rng(_checks.count("seed", seed))
    samples = _checks.count("samples", samples)
    configurations = [robot.neutral()] + [robot.random_configuration(rng) for _ in range(samples)]
    smallest, largest = math.inf, 0.0
    for q in configurations:
        eigenvalues = np.linalg.eigvalsh(robot.inertia(q))
        smallest, largest = min(smallest, float(eigenvalues[0])), max(largest, float(eigenvalues[-1]))
    return smallest, largest


def gain_for_bandwidth(
    robot: RobotModel, bandwidth_hz: float, dt: float = 1e-3, samples: int = 200, seed: int = 0
) -> GainChoice:
    """The smallest observer gain whose slowest direction reaches ``bandwidth_hz``.

    Args:
        robot: The robot model.
        bandwidth_hz: Wanted cut-off of the slowest direction, in Hz.
        dt: Sample period, for the forward-Euler bound.
        samples: Random configurations examined (plus the neutral one).
        seed: Seed of the configuration draw.

    Returns:
        The gain and the range of bandwidths it gives over the workspace.
    """
    frequency = _checks.positive("bandwidth_hz", bandwidth_hz)
    step = _checks.positive("dt", dt)
    smallest, largest = inertia_eigenvalue_range(robot, samples, seed)
    gain = 2.0 * math.pi * frequency * largest
    return GainChoice(
        gain=gain,
        bandwidth_hz=frequency,
        lambda_min=smallest,
        lambda_max=largest,
        fastest_hz=gain / smallest / (2.0 * math.pi),
        euler_max_gain=2.0 * smallest / step,
        dt=step,
        samples=samples + 1,
    )

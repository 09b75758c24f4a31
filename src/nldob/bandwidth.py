r"""Choosing the observer constant from a wanted bandwidth.

The nonlinear disturbance observer's error obeys :math:`\dot e = -c\,D(q)^{-1} e`
(constant disturbance). Along each eigenvector of :math:`D(q)` with eigenvalue
:math:`\lambda` it is a first-order low-pass with cut-off :math:`c/\lambda`
rad/s: fast on light distal joints, slow on heavy proximal ones, and changing
with the configuration. A bandwidth :math:`\omega = 2\pi f` therefore
sets the cut-off of one stated direction, :math:`c = \omega\,\lambda^*`
(``direction``, :func:`nldob.observers.nonlinear.bandwidth_eigenvalue`):

- ``"slowest"`` (the default): :math:`\lambda^* = \max_q \lambda_{\max}(D(q))`, the
  heaviest direction over the workspace reaches :math:`f`, so every direction everywhere has at
  least :math:`f`; the fastest then runs at :math:`c / \min_q \lambda_{\min}(D(q))`.
- ``"fastest"``: :math:`\lambda^* = \min_q \lambda_{\min}(D(q))`, the lightest direction runs
  at :math:`f` and no direction anywhere is faster: the noise of a momentum observer at
  :math:`f` at most, with the heavy directions slower.
- ``"neutral"``: :math:`\lambda^* = \lambda_{\max}(D(q_0))`, the heaviest direction at the
  neutral configuration reaches :math:`f` (elsewhere it may be slower).

The forward-Euler step is stable only for :math:`c < 2\min_q\lambda_{\min}/\Delta t`.
The extremes are estimated from configurations drawn within the joint limits.

The momentum observer's residual obeys :math:`\dot r = K(d - r)` in every
joint and configuration, so its gain for a bandwidth :math:`f` is
:math:`K = 2\pi f` (1/s), and its forward-Euler step needs :math:`K\Delta t < 2`.
:func:`observer_gain` is the one place where a command turns ``--gain`` or
``--bandwidth`` into the gain of the observer it runs, with the gain's unit
(:mod:`nldob.units`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel, inertia_eigenvalue_range
from nldob.observers.nonlinear import BANDWIDTH_DIRECTIONS, bandwidth_eigenvalue
from nldob.observers.registry import observer_spec
from nldob.typing import BandwidthDirection, ObserverName
from nldob.units import gain_unit

__all__ = ["GainChoice", "ObserverGain", "gain_for_bandwidth", "inertia_eigenvalue_range", "observer_gain"]


@dataclass(frozen=True)
class GainChoice:
    """A gain for the nonlinear disturbance observer and what it implies.

    Attributes:
        gain: The observer constant c (N s/m or N m s/rad).
        bandwidth_hz: The bandwidth asked for (the cut-off of ``direction``).
        lambda_min: Smallest eigenvalue of D(q) seen over the samples.
        lambda_max: Largest eigenvalue of D(q) seen over the samples.
        fastest_hz: Cut-off of the fastest direction, ``gain / lambda_min / 2 pi``.
        euler_max_gain: Largest gain the forward-Euler step tolerates at ``dt``.
        dt: The sample period used for ``euler_max_gain``.
        samples: Number of configurations examined.
        unit: The unit of ``gain`` (:func:`nldob.units.gain_unit`).
        direction: The direction whose cut-off is ``bandwidth_hz`` (:data:`~nldob.typing.BandwidthDirection`).
    """

    gain: float
    bandwidth_hz: float
    lambda_min: float
    lambda_max: float
    fastest_hz: float
    euler_max_gain: float
    dt: float
    samples: int
    unit: str = "N m s/rad"
    direction: BandwidthDirection = "slowest"

    @property
    def slowest_hz(self) -> float:
        """Cut-off of the slowest direction over the workspace, ``gain / lambda_max / 2 pi``."""
        return self.gain / self.lambda_max / (2.0 * math.pi)

    def __str__(self) -> str:
        """One line per fact, for printing."""
        return (
            f"gain c = {self.gain:.4g} {self.unit} for {_DIRECTIONS[self.direction].format(self.bandwidth_hz)}\n"
            f"eigenvalues of D(q) over {self.samples} configurations: [{self.lambda_min:.4g}, {self.lambda_max:.4g}]\n"
            f"bandwidth range: {self.slowest_hz:.4g} Hz (heaviest direction) to {self.fastest_hz:.4g} Hz (lightest)\n"
            f"forward Euler at dt = {self.dt:g} s needs gain < {self.euler_max_gain:.4g}"
        )


#: How :class:`GainChoice` names each direction.
_DIRECTIONS: dict[str, str] = {
    "slowest": ">= {:g} Hz in every direction",  # the slowest direction over the workspace at f
    "fastest": "{:g} Hz in the fastest direction (no direction anywhere faster)",
    "neutral": "{:g} Hz in the slowest direction at the neutral configuration",
}


def gain_for_bandwidth(
    robot: RobotModel,
    bandwidth_hz: float,
    dt: float = 1e-3,
    samples: int = 200,
    seed: int = 0,
    direction: BandwidthDirection = "slowest",
) -> GainChoice:
    """The observer gain whose ``direction`` has the cut-off ``bandwidth_hz`` (module docstring).

    Args:
        robot: The robot model.
        bandwidth_hz: Wanted cut-off of ``direction``, in Hz.
        dt: Sample period, for the forward-Euler bound.
        samples: Random configurations examined (plus the neutral one).
        seed: Seed of the configuration draw.
        direction: ``"slowest"`` (default: the smallest gain with every direction at least at
            ``bandwidth_hz``), ``"fastest"`` (the largest with none faster) or ``"neutral"`` (the
            slowest direction at the neutral configuration).

    Returns:
        The gain and the range of bandwidths it gives over the workspace.

    Raises:
        InvalidParameterError: A bandwidth or step that is not positive, an unknown direction.
    """
    frequency = _checks.positive("bandwidth_hz", bandwidth_hz)
    step = _checks.positive("dt", dt)
    if direction not in BANDWIDTH_DIRECTIONS:
        raise InvalidParameterError(f"direction {direction!r} is not one of {', '.join(BANDWIDTH_DIRECTIONS)}")
    smallest, largest = inertia_eigenvalue_range(robot, samples, seed)
    gain = 2.0 * math.pi * frequency * bandwidth_eigenvalue(robot, direction, samples, seed)
    return GainChoice(
        gain=gain,
        bandwidth_hz=frequency,
        lambda_min=smallest,
        lambda_max=largest,
        fastest_hz=gain / smallest / (2.0 * math.pi),
        euler_max_gain=2.0 * smallest / step,
        dt=step,
        samples=samples + 1,
        unit=gain_unit(robot, "ndob"),
        direction=direction,
    )


@dataclass(frozen=True)
class ObserverGain:
    """The gain an observer runs with: its value, its unit and where it came from.

    Attributes:
        observer: ``"ndob"`` (the gain is c) or ``"momentum"`` (the gain is K).
        gain: The value.
        unit: Its unit (:func:`nldob.units.gain_unit`).
        bandwidth_hz: The bandwidth it was chosen for, or ``None`` for a gain given as such.
        range_hz: The cut-offs it gives, slowest and fastest over the workspace (equal for the
            momentum observer, whose rate is K everywhere).
        euler_max_gain: The largest gain the forward-Euler step tolerates at ``dt``.
        dt: The sample period of ``euler_max_gain``.
        choice: The NDOB's workspace analysis (:func:`gain_for_bandwidth`), ``None`` for momentum.
    """

    observer: ObserverName
    gain: float
    unit: str
    bandwidth_hz: float | None
    range_hz: tuple[float, float]
    euler_max_gain: float
    dt: float
    choice: GainChoice | None = None

    @property
    def symbol(self) -> str:
        """How the papers write the gain: ``c`` for the NDOB, ``K`` for the momentum observer."""
        return "c" if self.observer == "ndob" else "K"

    def __str__(self) -> str:
        """One line: the gain with its unit, and what it gives (e.g. for a command's output)."""
        origin = "given" if self.bandwidth_hz is None else f"for {self.bandwidth_hz:g} Hz"
        slow, fast = self.range_hz
        if self.observer == "momentum":
            rates = f"{slow:.4g} Hz in every joint"
        else:
            rates = (
                f"{slow:.4g} Hz"
                if f"{slow:.4g}" == f"{fast:.4g}"
                else f"{slow:.4g} to {fast:.4g} Hz over the workspace"
            )
        return f"{self.observer} gain {self.symbol} = {self.gain:.6g} {self.unit}; {origin}, cut-off {rates}"

    def report(self) -> str:
        """Several lines: the NDOB's :class:`GainChoice`, or the momentum observer's gain and Euler bound."""
        if self.choice is not None:
            return str(self.choice)
        return (
            f"gain K = {self.gain:.4g} {self.unit} for {self.range_hz[0]:g} Hz in every joint "
            "and configuration (K = 2 pi f)\n"
            f"forward Euler at dt = {self.dt:g} s needs K < {self.euler_max_gain:.4g} {self.unit}"
        )


def observer_gain(
    robot: RobotModel,
    observer: ObserverName,
    bandwidth_hz: float | None = None,
    dt: float = 1e-3,
    *,
    gain: float | None = None,
    samples: int = 200,
    seed: int = 0,
    direction: BandwidthDirection = "slowest",
) -> ObserverGain:
    r"""The gain of ``observer`` for a bandwidth, or a gain given as such, with its unit and what it gives.

    Exactly one of ``bandwidth_hz`` and ``gain``: the NDOB's c for a bandwidth is
    :func:`gain_for_bandwidth`'s (``direction`` reaches it: by default the slowest over the workspace),
    the momentum observer's is :math:`K = 2\pi f`. Every command that takes a gain calls this.

    Args:
        robot: The robot model.
        observer: ``"ndob"`` or ``"momentum"``.
        bandwidth_hz: The wanted cut-off in Hz.
        dt: The sample period, for the forward-Euler bound.
        gain: A gain given directly (c or K), instead of a bandwidth.
        samples: Random configurations examined for the NDOB (plus the neutral one).
        seed: Seed of that draw.
        direction: The NDOB's direction whose cut-off ``bandwidth_hz`` is (:func:`gain_for_bandwidth`);
            ignored by the other observers, whose rate is the same in every direction.

    Returns:
        The gain, its unit and the cut-offs it gives.

    Raises:
        InvalidParameterError: Neither or both of ``bandwidth_hz`` and ``gain``, a value that is
            not positive, an unknown observer.
    """
    spec = observer_spec(observer)
    name = spec.name
    step = _checks.positive("dt", dt)
    unit = gain_unit(robot, observer)  # refuses the observers without a single gain
    if (bandwidth_hz is None) == (gain is None):
        raise InvalidParameterError("give either a bandwidth (Hz) or a gain, not both and not neither")
    frequency = None if bandwidth_hz is None else _checks.positive("bandwidth_hz", bandwidth_hz)
    if name == "ndob":  # the workspace analysis, over ``samples`` configurations
        if frequency is not None:
            choice = gain_for_bandwidth(robot, frequency, dt=step, samples=samples, seed=seed, direction=direction)
            span = (choice.slowest_hz, choice.fastest_hz)
            return ObserverGain("ndob", choice.gain, unit, frequency, span, choice.euler_max_gain, step, choice)
        value = _checks.positive("gain", gain)  # type: ignore[arg-type]
        smallest, largest = inertia_eigenvalue_range(robot, samples, seed)
        span = (value / largest / (2.0 * math.pi), value / smallest / (2.0 * math.pi))
        return ObserverGain("ndob", value, unit, None, span, 2.0 * smallest / step, step)
    # a rate (K, or the higher-order observer's pole): its spec maps the bandwidth and gives the cut-offs
    if frequency is not None:
        value = float(spec.from_bandwidth(robot, frequency, step, {})["gain"])
    else:
        value = _checks.positive("gain", gain)  # type: ignore[arg-type]
    span = spec.cutoffs(robot, {"gain": value, "dt": step}) if spec.cutoffs is not None else (math.nan, math.nan)
    return ObserverGain(observer, value, unit, frequency, span, 2.0 / step, step)

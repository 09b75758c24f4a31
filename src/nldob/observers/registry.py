"""Every observer in one place: :data:`OBSERVERS`, by command-line name, and :func:`make_observer`.

Each observer module declares its :class:`~nldob.observers.spec.ObserverSpec` next to its class;
this module only collects them. Everything that needs to know the observers (their names in
:data:`nldob.typing.ObserverName`, the gains of :mod:`nldob.bandwidth` and their units in
:mod:`nldob.units`, the command line's options, the contact detector's choice, the docs' table)
reads them here.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.observers import higher_order, kalman, momentum, nonlinear, sliding_mode
from nldob.observers.base import Observer
from nldob.observers.spec import COMMON, ObserverSpec, Parameter
from nldob.timing import VelocityScheme
from nldob.typing import Backend, BandwidthDirection, Discretization, OnUnstable

#: The observers by their command-line name (``--observer``), in the order the docs list them.
OBSERVERS: dict[str, ObserverSpec] = {
    spec.name: spec for spec in (nonlinear.SPEC, momentum.SPEC, higher_order.SPEC, kalman.SPEC, sliding_mode.SPEC)
}
#: The observers without a gain (``--gain``): their figures are parameters.
GAINLESS: tuple[str, ...] = tuple(name for name, spec in OBSERVERS.items() if not spec.needs_gain)
#: The observers the contact detector runs.
CONTACT_OBSERVERS: tuple[str, ...] = tuple(name for name, spec in OBSERVERS.items() if spec.contact)


def observer_spec(name: str) -> ObserverSpec:
    """The spec of the observer ``name``.

    Raises:
        InvalidParameterError: No observer has that name (the message lists the names).
    """
    spec = OBSERVERS.get(name) if isinstance(name, str) else None
    if spec is None:
        raise InvalidParameterError(f"observer {name!r} is not one of {', '.join(OBSERVERS)}")
    return spec


def parameters() -> dict[str, tuple[Parameter, tuple[str, ...]]]:
    """Every observer's own parameter by name (``gain`` aside), with the observers that take it.

    A name two observers share has one meaning and unit in both (checked by ``tests/test_registry.py``);
    the first observer's :class:`~nldob.observers.spec.Parameter` stands for it.
    """
    found: dict[str, tuple[Parameter, tuple[str, ...]]] = {}
    for spec in OBSERVERS.values():
        for parameter in spec.parameters:
            if parameter.name == "gain":
                continue
            first, owners = found.get(parameter.name, (parameter, ()))
            found[parameter.name] = (first, (*owners, spec.name))
    return found


def make_observer(
    robot: RobotModel,
    name: str,
    dt: float,
    *,
    gain: Any = None,
    bandwidth_hz: float | None = None,
    discretization: Discretization | None = None,
    velocity: VelocityScheme = "sampled",
    on_unstable: OnUnstable = "raise",
    **parameters: Any,
) -> Observer:
    """The observer ``name`` built from its spec: ``spec.cls(robot, dt, **keywords)``.

    Args:
        robot: The robot model.
        name: The observer's command-line name (:data:`OBSERVERS`).
        dt: The sample period in seconds.
        gain: The observers with a gain: it (the NDOB's c, the momentum observer's K, the
            higher-order observer's pole in rad/s).
        bandwidth_hz: Instead of ``gain`` (or of the Kalman observer's ``disturbance_rate``, the
            sliding-mode observer's ``rate_bound``): a bandwidth in Hz, mapped through the spec.
        discretization: One of the observer's (``None``: its default).
        velocity: How the velocities were obtained (:mod:`nldob.timing`).
        on_unstable: What a forward-Euler step past its bound does.
        **parameters: The observer's own parameters (``order``, ``velocity_noise``, ...) and ``limit``.

    Raises:
        TypeError: A keyword that no observer takes.
        InvalidParameterError: An unknown observer; a gain given to one without; a parameter of another
            observer (the message says whose it is); a bad value (from the constructor).
    """
    spec = observer_spec(name)
    known = _all_parameters()
    for keyword in parameters:
        if keyword == "limit" or keyword in spec.names:
            continue
        if keyword not in known:
            raise TypeError(f"make_observer() got an unexpected keyword argument {keyword!r}")
        owners = ", ".join(known[keyword])
        raise InvalidParameterError(
            f"{keyword} is a parameter of {owners}, not of the {name} observer "
            f"(whose own are {', '.join(spec.names) or 'none'})"
        )
    if gain is not None and not spec.needs_gain:
        raise InvalidParameterError(
            f"the {name} observer has no gain: give its {', '.join(p.name for p in spec.parameters if p.required)} "
            "or bandwidth_hz"
        )
    if discretization is not None and discretization not in spec.discretizations:
        offered = spec.discretizations
        which = f"one discretization, {offered[0]!r}" if len(offered) == 1 else f"the discretizations {offered}"
        raise InvalidParameterError(f"the {name} observer has {which}, not {discretization!r}")
    keywords: dict[str, Any] = {**parameters, "velocity": velocity, "on_unstable": on_unstable}
    keywords["discretization"] = spec.default_discretization if discretization is None else discretization
    if spec.needs_gain:
        keywords["gain"] = gain
    keywords["bandwidth_hz"] = bandwidth_hz
    return spec.cls(robot, dt, **keywords)


@dataclass(frozen=True)
class ObserverOptions:
    """The observer family's figures beyond the gain, as one value (the command line's options).

    :meth:`for_observer` keeps those the chosen observer takes; :func:`make_observer` takes them as keywords.

    Attributes:
        order: Poles of ``"higher_order"`` (its disturbance model has degree order - 1).
        torque_noise: ``"kalman"``: standard deviation of the logged torque's noise (N m).
        velocity_noise: ``"kalman"``: standard deviation of the velocity's noise (rad/s), required.
        disturbance_rate: ``"kalman"``: random-walk intensity of the disturbance (N m/s/√Hz), required.
        rate_bound: ``"sliding_mode"``: the bound L on ``|d'|`` (N m/s) its gains follow.
        initial_std: ``"kalman"``: prior standard deviation of the disturbance (N m); ``None``: its default.
        k1: ``"sliding_mode"``: the root gain, with ``k2``, instead of ``rate_bound``.
        k2: ``"sliding_mode"``: the integral gain, with ``k1``.
        amplitude: ``"sliding_mode"``: with a bandwidth, the amplitude of the fastest sine to follow (N m).
        bandwidth_direction: ``"ndob"``: with a bandwidth, the direction whose cut-off it sets
            (``"slowest"``, ``"fastest"`` or ``"neutral"``; ``None``: ``"slowest"``).
        backend: every observer's kernels that run its steps, ``"auto"``, ``"python"`` or ``"compiled"``
            (:mod:`nldob.observers.backends`; ``None``: ``"auto"``).
    """

    order: int = 2
    torque_noise: float = 0.0
    velocity_noise: float | None = None
    disturbance_rate: float | None = None
    rate_bound: float | None = None
    initial_std: float | None = None
    k1: float | None = None
    k2: float | None = None
    amplitude: float | None = None
    bandwidth_direction: BandwidthDirection | None = None
    backend: Backend | None = None

    def for_observer(self, name: str) -> dict[str, Any]:
        """The figures the observer ``name`` takes, those given (not ``None``), as keywords."""
        spec = observer_spec(name)
        given = {field.name: getattr(self, field.name) for field in fields(self)}
        return {key: value for key, value in given.items() if key in spec.names and value is not None}


def _all_parameters() -> dict[str, tuple[str, ...]]:
    """Each parameter name of any observer (``gain`` included) with the observers that take it."""
    owners: dict[str, tuple[str, ...]] = {}
    for spec in OBSERVERS.values():
        for keyword in spec.names:
            owners[keyword] = (*owners.get(keyword, ()), spec.name)
    return owners


__all__ = [
    "COMMON",
    "CONTACT_OBSERVERS",
    "GAINLESS",
    "OBSERVERS",
    "ObserverOptions",
    "make_observer",
    "observer_spec",
]

r"""What the package knows of an observer, declared next to its class: :class:`ObserverSpec`.

Each observer module declares one ``SPEC``; :mod:`nldob.observers.registry` collects them. A spec
names the observer (the command line's ``--observer`` value), its class, its own parameters (with
unit, description and default), its discretizations (the first is the default), how a bandwidth
:math:`f` in Hz maps to the constructor's gains, the cut-offs (Hz, slowest and fastest over the
robot) that the constructor's gains give, and what the rest of the package may do with it.

The constructors share one shape, ``Observer(robot, dt, *, gain=... | bandwidth_hz=...,
discretization=..., limit=..., on_unstable=..., velocity=..., <its own>)``; :func:`gain_or_bandwidth`
is their one check that exactly one of a gain and a bandwidth is given.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.typing import Discretization

if TYPE_CHECKING:
    from nldob.observers.base import Observer

#: The keywords every constructor takes beside its own parameters.
COMMON: tuple[str, ...] = ("gain", "bandwidth_hz", "discretization", "limit", "on_unstable", "velocity")
#: ``(robot, bandwidth_hz, dt, parameters) -> keywords``: the constructor's gains for a bandwidth in Hz.
FromBandwidth = Callable[[RobotModel, float, float, Mapping[str, Any]], dict[str, Any]]
#: ``(robot, keywords) -> (slowest, fastest)``: the cut-offs in Hz the constructor's keywords (and ``dt``) give.
Cutoffs = Callable[[RobotModel, Mapping[str, Any]], tuple[float, float]]


class _Required:
    """The default of a parameter that must be given."""

    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a required parameter.
REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Parameter:
    """One keyword of an observer's constructor.

    Attributes:
        name: The keyword (``--name-with-dashes`` on the command line).
        unit: Its unit on angular degrees of freedom (``"1"`` for a pure number).
        description: One line.
        default: Its default, or :data:`REQUIRED`.
        linear_unit: Its unit on linear degrees of freedom where it differs (the NDOB's gain: N s/m).
        kind: ``int`` or ``float`` (the command line's type).
        with_bandwidth: Only taken with ``bandwidth_hz`` (the command line, whose ``--bandwidth`` is a gain's
            alternative, does not offer it).
    """

    name: str
    unit: str
    description: str
    default: Any = REQUIRED
    linear_unit: str | None = None
    kind: type = float
    with_bandwidth: bool = False

    @property
    def required(self) -> bool:
        """Whether the constructor needs it."""
        return self.default is REQUIRED


@dataclass(frozen=True)
class ObserverSpec:
    """An observer's entry in :data:`nldob.observers.registry.OBSERVERS` (module docstring).

    Attributes:
        name: The ``--observer`` value.
        cls: The class; built as ``cls(robot, dt, **keywords)``.
        parameters: Its constructor's parameters beyond :data:`COMMON`, and its ``gain`` if it has one.
        discretizations: Those it offers; the first is the default.
        from_bandwidth: The constructor's gains for a bandwidth in Hz (:data:`FromBandwidth`).
        cutoffs: The cut-offs the constructor's keywords give (:data:`Cutoffs`), ``None`` for a nonlinear
            observer without one (the super-twisting observer).
        disturbance: The model of the disturbance, for the docs' table (Markdown).
        summary: What the estimate is in continuous time, for the docs' table (Markdown).
        block_kernel: Whether a batch ``estimate`` runs blocks of samples through its kernel.
        contact: Whether the contact detector (:mod:`nldob.contact.detector`) runs it.
        needs_gain: Whether it takes ``gain`` (``--gain``); without, its figures are parameters.
    """

    name: str
    cls: type[Observer]
    parameters: tuple[Parameter, ...]
    discretizations: tuple[Discretization, ...]
    from_bandwidth: FromBandwidth
    cutoffs: Cutoffs | None
    disturbance: str
    summary: str
    block_kernel: bool
    contact: bool
    needs_gain: bool

    @property
    def default_discretization(self) -> Discretization:
        """The discretization used when none is asked for."""
        return self.discretizations[0]

    @property
    def names(self) -> tuple[str, ...]:
        """The names of its parameters."""
        return tuple(parameter.name for parameter in self.parameters)

    def parameter(self, name: str) -> Parameter:
        """The parameter ``name``.

        Raises:
            InvalidParameterError: It has none of that name.
        """
        for parameter in self.parameters:
            if parameter.name == name:
                return parameter
        raise InvalidParameterError(f"the {self.name} observer has no parameter {name!r}; it has {self.names}")


def gain_or_bandwidth(
    owner: str, name: str, value: Any, bandwidth_hz: float | None, mapped: Callable[[float], Any]
) -> Any:
    """``value`` of the gain ``name``, or ``mapped(bandwidth_hz)``: exactly one of the two must be given.

    Raises:
        InvalidParameterError: Both or neither (naming ``owner``, the class), a bandwidth not > 0.
    """
    if (value is None) == (bandwidth_hz is None):
        given = "both" if value is not None else "neither"
        raise InvalidParameterError(f"{owner} needs exactly one of {name}= and bandwidth_hz= (Hz), got {given}")
    return value if bandwidth_hz is None else mapped(_checks.positive("bandwidth_hz", bandwidth_hz))

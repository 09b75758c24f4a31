r"""The physical units of a robot's degrees of freedom, of its external efforts and of the observer gains.

A degree of freedom is *linear* (a prismatic joint, the translation of a
free flyer or a planar joint: effort in N, velocity in m/s) or *angular*
(revolute, continuous, spherical, helical, the rotation of a free flyer:
effort in N m, velocity in rad/s), read from the Pinocchio joint type.

The gains have different units for the observers (each observer's spec,
:mod:`nldob.observers.registry`, gives its parameters' units). The nonlinear
disturbance observer's error decays as :math:`\dot e = -c\,D(q)^{-1} e`,
so :math:`c` has the units of :math:`D` per second: N m s/rad on angular
degrees of freedom (kg m²/s), N s/m on linear ones (kg/s). On a robot with
both (a prismatic axis, a floating base) the one number :math:`c` is read in
each direction's own unit. The momentum observer's residual obeys
:math:`\dot r = K (d - r)`, so :math:`K` is a rate in 1/s on every joint.
"""

from __future__ import annotations

from typing import Literal

from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.observers.registry import observer_spec
from nldob.observers.spec import Parameter

#: A degree of freedom moves along a line (effort in N) or turns (effort in N m).
DofKind = Literal["linear", "angular"]
#: The unit of an external effort on each kind of degree of freedom.
EFFORT_UNITS: dict[DofKind, str] = {"linear": "N", "angular": "N m"}
#: Pinocchio joint types (``JointModel.shortname()``) whose degrees of freedom are not all angular.
_LINEAR_JOINTS: dict[str, tuple[DofKind, ...]] = {
    "JointModelPX": ("linear",),
    "JointModelPY": ("linear",),
    "JointModelPZ": ("linear",),
    "JointModelPrismaticUnaligned": ("linear",),
    "JointModelTranslation": ("linear", "linear", "linear"),
    "JointModelPlanar": ("linear", "linear", "angular"),
    "JointModelFreeFlyer": ("linear", "linear", "linear", "angular", "angular", "angular"),
}


def dof_kinds(robot: RobotModel) -> tuple[DofKind, ...]:
    """Whether each velocity coordinate (``robot.dof_names`` order) is linear or angular."""
    if not isinstance(robot, RobotModel):
        raise TypeError(f"robot must be a RobotModel from nldob.load_robot, got {type(robot).__name__}")
    kinds: list[DofKind] = []
    for joint in list(robot.model.joints)[1:]:
        kinds += _LINEAR_JOINTS.get(joint.shortname(), ("angular",) * joint.nv)
    return tuple(kinds)


def effort_units(robot: RobotModel) -> tuple[str, ...]:
    """The unit of the external effort on each degree of freedom: ``"N m"`` or ``"N"``."""
    return tuple(EFFORT_UNITS[kind] for kind in dof_kinds(robot))


def gain_unit(robot: RobotModel, observer: str) -> str:
    """The unit of ``observer``'s gain on ``robot``, from its spec's ``gain`` parameter.

    The NDOB's c is read in each direction's own unit (N m s/rad, N s/m or both); the momentum
    observer's K and the higher-order observer's pole are rates (1/s); the Kalman and sliding-mode
    observers have no single gain.

    Raises:
        InvalidParameterError: An unknown observer name, or one without a gain.
    """
    spec = observer_spec(observer)
    if not spec.needs_gain:
        figures = ", ".join(parameter.name for parameter in spec.parameters if parameter.required)
        raise InvalidParameterError(f"the {spec.name} observer has no single gain: give its {figures} instead")
    return parameter_unit(robot, spec.parameter("gain"))


def parameter_unit(robot: RobotModel, parameter: Parameter) -> str:
    """The unit of an observer's parameter on ``robot``: its angular unit, linear unit, or both."""
    kinds = set(dof_kinds(robot))
    if parameter.linear_unit is None or kinds == {"angular"}:
        return parameter.unit
    if kinds == {"linear"}:
        return parameter.linear_unit
    return f"{parameter.unit} ({parameter.linear_unit} on linear joints)"

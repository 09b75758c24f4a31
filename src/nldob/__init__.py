"""nldob: external joint torques from a robot's model and its joint data, without a force sensor.

The nonlinear disturbance observer of Gupta & O'Malley (after Chen et al.
2000) and the generalized-momentum observer, for any URDF, with the
dynamics terms D(q), C(q, v) v and G(q) from Pinocchio.

Example:
    >>> import nldob
    >>> robot = nldob.load_robot("slider")
    >>> obs = nldob.NonlinearDisturbanceObserver(robot, gain=80.0, dt=1e-3)
"""

from nldob.bandwidth import GainChoice, gain_for_bandwidth, inertia_eigenvalue_range
from nldob.exceptions import (
    DimensionError,
    InvalidParameterError,
    NldobError,
    NonFiniteError,
    RobotFileError,
    RobotFileNotFoundError,
    SingularityWarning,
    StabilityError,
    StabilityWarning,
    UnknownRobotError,
)
from nldob.model import RobotModel, example_robot_names, load_robot
from nldob.observers import MomentumObserver, NonlinearDisturbanceObserver, Observer
from nldob.simulation import Trajectory, simulate

__version__ = "0.1.0"

__all__ = [
    "DimensionError",
    "GainChoice",
    "InvalidParameterError",
    "MomentumObserver",
    "NldobError",
    "NonFiniteError",
    "NonlinearDisturbanceObserver",
    "Observer",
    "RobotFileError",
    "RobotFileNotFoundError",
    "RobotModel",
    "SingularityWarning",
    "StabilityError",
    "StabilityWarning",
    "Trajectory",
    "UnknownRobotError",
    "__version__",
    "example_robot_names",
    "gain_for_bandwidth",
    "inertia_eigenvalue_range",
    "load_robot",
    "simulate",
]

"""nldob: external joint torques from a robot's model and its joint data, without a force sensor.

The nonlinear disturbance observer of Gupta & O'Malley (after Chen et al.
2000) and the generalized-momentum observer, for any URDF, with the
dynamics terms D(q), C(q, v) v and G(q) from Pinocchio.

Example:
    >>> import nldob
    >>> robot = nldob.load_robot("slider")
    >>> obs = nldob.NonlinearDisturbanceObserver(robot, gain=80.0, dt=1e-3)
"""

import importlib
from typing import Any

from nldob._version import installed_version
from nldob.bandwidth import GainChoice, ObserverGain, gain_for_bandwidth, inertia_eigenvalue_range, observer_gain
from nldob.estimation import Estimate, ObserverOptions, estimate_log, write_estimate
from nldob.exceptions import (
    BackendWarning,
    DimensionError,
    InvalidParameterError,
    LogFileNotFoundError,
    LogFormatError,
    LogWarning,
    NldobError,
    NonFiniteError,
    OutputFileError,
    RobotFileError,
    RobotFileNotFoundError,
    SingularityWarning,
    StabilityError,
    StabilityWarning,
    UnknownRobotError,
)
from nldob.friction import FrictionModel, identify_friction, load_friction, save_friction
from nldob.identification.identify import Identification, identify_dynamics
from nldob.io import JointLog, read_log, write_log
from nldob.model import RobotModel
from nldob.observers import MomentumObserver, NonlinearDisturbanceObserver, Observer
from nldob.observers.higher_order import HigherOrderDisturbanceObserver
from nldob.observers.kalman import KalmanDisturbanceObserver
from nldob.observers.sliding_mode import SlidingModeObserver
from nldob.plots import plot_estimate
from nldob.robots import example_robot_names, load_robot
from nldob.simulation import Trajectory, simulate
from nldob.wrench import WrenchResult, contact_wrench, contact_wrench_result

#: The installed version (package metadata); ``"0+unknown"`` for a source checkout that is not installed.
__version__ = installed_version()


def __getattr__(name: str) -> Any:
    """Names imported on first use, so that ``import nldob`` stays light.

    ``estimate_many`` (:mod:`nldob.batch`: Dask, pyarrow) and ``ContactDetector`` and ``ContactEvent``
    (:mod:`nldob.contact`: scipy's optimize, stats and ndimage, slow to import).
    """
    if name == "estimate_many":
        return importlib.import_module("nldob.batch").estimate_many
    if name in ("ContactDetector", "ContactEvent"):
        return getattr(importlib.import_module("nldob.contact"), name)
    raise AttributeError(f"module 'nldob' has no attribute {name!r}")


__all__ = [
    "BackendWarning",
    "DimensionError",
    "Estimate",
    "FrictionModel",
    "GainChoice",
    "HigherOrderDisturbanceObserver",
    "Identification",
    "InvalidParameterError",
    "JointLog",
    "KalmanDisturbanceObserver",
    "LogFileNotFoundError",
    "LogFormatError",
    "LogWarning",
    "MomentumObserver",
    "NldobError",
    "NonFiniteError",
    "NonlinearDisturbanceObserver",
    "Observer",
    "ObserverGain",
    "ObserverOptions",
    "OutputFileError",
    "RobotFileError",
    "RobotFileNotFoundError",
    "RobotModel",
    "SingularityWarning",
    "SlidingModeObserver",
    "StabilityError",
    "StabilityWarning",
    "Trajectory",
    "UnknownRobotError",
    "WrenchResult",
    "__version__",
    "contact_wrench",
    "contact_wrench_result",
    "estimate_log",
    "example_robot_names",
    "gain_for_bandwidth",
    "identify_dynamics",
    "identify_friction",
    "inertia_eigenvalue_range",
    "load_friction",
    "load_robot",
    "observer_gain",
    "plot_estimate",
    "read_log",
    "save_friction",
    "simulate",
    "write_estimate",
    "write_log",
]
__all__ += ["ContactDetector", "ContactEvent"]  # contact events (nldob.contact)

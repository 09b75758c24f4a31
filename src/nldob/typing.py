"""Type aliases shared by the package: arrays, and the names of observers and discretizations."""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

#: A one-dimensional float array (a configuration, a velocity, a torque).
Vector = npt.NDArray[np.float64]
#: A two-dimensional float array (an inertia matrix, a log of samples).
Matrix = npt.NDArray[np.float64]
#: A boolean array, one flag per sample (e.g. where a wrench was damped).
Mask = npt.NDArray[np.bool_]
#: Anything numpy can turn into a float array.
ArrayLike = npt.ArrayLike
#: An observer by its command-line name, for typing: the keys of :data:`nldob.observers.registry.OBSERVERS`
#: (``tests/test_registry.py`` checks that they are equal).
ObserverName = Literal["ndob", "momentum", "higher_order", "kalman", "sliding_mode"]
#: A discretization of an observer's continuous-time filter (each observer's docstring says which are offered).
Discretization = Literal["backward_euler", "exact", "euler"]
#: The direction of joint space whose cut-off the NDOB's bandwidth sets
#: (:func:`nldob.observers.nonlinear.bandwidth_eigenvalue`).
BandwidthDirection = Literal["slowest", "fastest", "neutral"]
#: What a forward-Euler step does past its stability bound.
OnUnstable = Literal["raise", "warn"]
#: Which kernels run an observer's steps (:mod:`nldob.observers.backends`): the compiled ones when usable
#: (``"auto"``), nldob's Python ones, or the compiled ones (an error when they are not installed).
Backend = Literal["auto", "python", "compiled"]

"""Array type aliases shared by the package."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: A one-dimensional float array (a configuration, a velocity, a torque).
Vector = npt.NDArray[np.float64]
#: A two-dimensional float array (an inertia matrix, a log of samples).
Matrix = npt.NDArray[np.float64]
#: Anything numpy can turn into a float array.
ArrayLike = npt.ArrayLike

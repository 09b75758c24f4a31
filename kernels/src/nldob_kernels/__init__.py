"""nldob's compiled kernels: the NDOB's backward-Euler, forward-Euler and exact steps and per-sample updates,
the momentum observer's steps (``Momentum``) and per-sample update (``MomentumStepper``), the Kalman
observer's (``Kalman``), the higher-order observer's (``HigherOrder``) and the sliding-mode observer's
(``SlidingMode``) in C++.

Optional: nldob uses them when this package is installed and was built for the installed ``pin``
(:mod:`nldob.observers.backends`), and its Python kernels otherwise. ``pinocchio`` is imported first:
it loads ``libpinocchio_default`` and registers the ``pin.Model`` and ``pin.Data`` the kernels take.
"""

import pinocchio  # noqa: F401  (before _core: the libraries and boost.python's converters)

from nldob_kernels._core import (
    PINOCCHIO_VERSION,
    Exact,
    ExactStepper,
    HigherOrder,
    Kalman,
    Momentum,
    MomentumStepper,
    NdobStepper,
    SlidingMode,
    backward,
    forward,
    forward_unproven,
    nv,
)

__all__ = [
    "PINOCCHIO_VERSION",
    "Exact",
    "ExactStepper",
    "HigherOrder",
    "Kalman",
    "Momentum",
    "MomentumStepper",
    "NdobStepper",
    "SlidingMode",
    "backward",
    "forward",
    "forward_unproven",
    "nv",
]

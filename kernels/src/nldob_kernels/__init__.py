"""nldob's compiled kernels: the NDOB's backward-Euler, forward-Euler and exact steps, its per-sample updates,
and the momentum observer's steps (``Momentum``) and per-sample update (``MomentumStepper``) in C++.

Optional: nldob uses them when this package is installed and was built for the installed ``pin``
(:mod:`nldob.observers.backends`), and its Python kernels otherwise. ``pinocchio`` is imported first:
it loads ``libpinocchio_default`` and registers the ``pin.Model`` and ``pin.Data`` the kernels take.
"""

import pinocchio  # noqa: F401  (before _core: the libraries and boost.python's converters)

from nldob_kernels._core import (
    PINOCCHIO_VERSION,
    Exact,
    ExactStepper,
    Momentum,
    MomentumStepper,
    NdobStepper,
    forward_unproven,
    backward,
    forward,
    forward_unproven,
    nv,
)

__all__ = [
    "PINOCCHIO_VERSION",
    "Exact",
    "ExactStepper",
    "Momentum",
    "MomentumStepper",
    "NdobStepper",
    "backward",
    "forward",
    "forward_unproven",
    "nv",
]

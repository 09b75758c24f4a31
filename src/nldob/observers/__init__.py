"""External-torque observers: a shared base, one module per observer, and their kernels.

- :mod:`~nldob.observers.base`: the interface and timing convention every observer shares;
- :mod:`~nldob.observers.nonlinear` with :mod:`~nldob.observers.ndob_steps`: Chen's
  nonlinear disturbance observer and its three discretizations;
- :mod:`~nldob.observers.momentum` with :mod:`~nldob.observers.momentum_steps`: the
  generalized-momentum observer, its residual and filter;
- :mod:`~nldob.observers.residual`: the momentum family's sampling of the step residual;
- :mod:`~nldob.observers.higher_order`: the higher-order momentum observer (no lag to a ramp);
- :mod:`~nldob.observers.kalman`: the Kalman momentum observer (random-walk disturbance);
- :mod:`~nldob.observers.sliding_mode`: the super-twisting momentum observer;
- :mod:`~nldob.observers.spec` and :mod:`~nldob.observers.registry`: what each observer module declares
  of its observer (:class:`~nldob.observers.spec.ObserverSpec`) and the one place that collects them
  (:data:`~nldob.observers.registry.OBSERVERS`, :func:`~nldob.observers.registry.make_observer`).
"""

from nldob.observers.base import Observer
from nldob.observers.higher_order import HigherOrderDisturbanceObserver
from nldob.observers.kalman import KalmanDisturbanceObserver
from nldob.observers.momentum import MomentumObserver
from nldob.observers.nonlinear import NonlinearDisturbanceObserver
from nldob.observers.sliding_mode import SlidingModeObserver, super_twisting_gains
from nldob.typing import Discretization, ObserverName, OnUnstable

__all__ = [
    "Discretization",
    "HigherOrderDisturbanceObserver",
    "KalmanDisturbanceObserver",
    "MomentumObserver",
    "NonlinearDisturbanceObserver",
    "Observer",
    "ObserverName",
    "OnUnstable",
    "SlidingModeObserver",
    "super_twisting_gains",
]

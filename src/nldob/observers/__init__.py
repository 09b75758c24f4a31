"""External-torque observers: a shared base and one module per observer."""

from nldob.observers.base import Observer
from nldob.observers.momentum import MomentumObserver
from nldob.observers.nonlinear import NonlinearDisturbanceObserver

__all__ = ["MomentumObserver", "NonlinearDisturbanceObserver", "Observer"]

"""What the observer tests share: every (observer, discretization) pair, stable observers, short simulated logs."""

from __future__ import annotations

import numpy as np

import nldob
from nldob.observers import Discretization

DT = 1e-3

OBSERVERS: list[tuple[str, Discretization]] = [
    ("ndob", "backward_euler"),
    ("ndob", "exact"),
    ("ndob", "euler"),
    ("momentum", "exact"),
    ("momentum", "backward_euler"),
    ("momentum", "euler"),
]


def make(kind: str, discretization: Discretization, robot: nldob.RobotModel, **kwargs) -> nldob.Observer:
    """An observer with a gain that is stable for every discretization on every test robot."""
    if kind == "ndob":
        lam_min = nldob.inertia_eigenvalue_range(robot, samples=10)[0]
        return nldob.NonlinearDisturbanceObserver(
            robot, DT, gain=0.5 * lam_min / DT, discretization=discretization, **kwargs
        )
    return nldob.MomentumObserver(robot, DT, gain=30.0, discretization=discretization, **kwargs)


def held(value: np.ndarray):
    """The external law d(t) = ``value``."""
    return lambda t: value


def simulated_logs(robots: dict[str, nldob.RobotModel]) -> dict[str, nldob.Trajectory]:
    """A short log per robot: sinusoidal torques about gravity, a constant push."""
    out = {}
    for name, robot in robots.items():
        rng = np.random.default_rng(1)
        q0 = robot.random_configuration(rng)
        scale = np.diag(robot.inertia(q0))
        phase = rng.uniform(0, 2 * np.pi, robot.nv)
        push = 3.0 * scale

        def torque(t, q, v, scale=scale, phase=phase, robot=robot):
            tau = robot.gravity(q) + scale * 5.0 * np.sin(4 * t + phase) - 2.0 * scale * v
            if robot.floating_base:
                tau[:6] = 0.0
            return tau

        out[name] = nldob.simulate(robot, torque, held(push), q0, np.zeros(robot.nv), 0.3, DT)
    return out

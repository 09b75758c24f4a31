r"""The straightforward default observer: what a user would write, timed as the baseline.

Per step ``crba``, ``computeCoriolisMatrix``, ``computeGeneralizedGravity`` and
``numpy.linalg.solve`` of

.. math::

    (D + \alpha I)(\hat d_k - \hat d_{k-1})
    = \alpha\big(D\,\Delta\dot q/\Delta t + C\dot q + G + F - \tau - \hat d_{k-1}\big),

terms at the step's midpoint: the same update rule and timing convention as
``NonlinearDisturbanceObserver(robot, dt, gain=gain)`` (backward Euler), without input checks.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from nldob.model import RobotModel
from nldob.typing import Vector


class Straightforward:
    """The default observer written the plain way: dense terms and ``numpy.linalg.solve`` every step.

    It symmetrizes ``crba`` (Pinocchio documents only its upper triangle) and
    calls ``robot.friction``. With ``lean=True`` it skips the symmetrization (the
    Python ``crba`` of recent Pinocchio returns the full matrix) and computes the
    friction inline: a tighter baseline.
    """

    def __init__(self, robot: RobotModel, gain: float, dt: float, lean: bool = False) -> None:
        """Store the robot, the gain and the step."""
        self.robot, self.gain, self.dt, self.lean = robot, gain, dt, lean
        self.model, self.data = robot.model, robot.model.createData()
        self.identity = np.eye(robot.nv)
        self.viscous, self.coulomb = robot.viscous, robot.coulomb
        self.d_hat = np.zeros(robot.nv)
        self.previous: tuple[Vector, Vector, Vector] | None = None

    def update(self, q: Vector, v: Vector, tau: Vector) -> Vector:
        """One sample, as ``NonlinearDisturbanceObserver.update``."""
        if self.previous is not None:
            q_prev, v_prev, tau0 = self.previous
            q0, v0 = pin.interpolate(self.model, q_prev, q, 0.5), 0.5 * (v_prev + v)  # the step's midpoint
            D = pin.crba(self.model, self.data, q0)
            C = pin.computeCoriolisMatrix(self.model, self.data, q0, v0)
            G = pin.computeGeneralizedGravity(self.model, self.data, q0)
            if self.lean:
                friction = self.viscous * v0 + self.coulomb * np.sign(v0)
            else:
                D = np.triu(D) + np.triu(D, 1).T
                friction = self.robot.friction(v0)
            residual = D @ (v - v_prev) / self.dt + C @ v0 + G + friction - tau0
            alpha = self.gain * self.dt
            self.d_hat = self.d_hat + np.linalg.solve(D + alpha * self.identity, alpha * (residual - self.d_hat))
        self.previous = (q.copy(), v.copy(), tau.copy())
        estimate: Vector = self.d_hat.copy()
        return estimate
